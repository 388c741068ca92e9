//! Essential-matrix decomposition G = h × R: the decomposability test, the optimal resolution of a
//! noisy G into a unit translation and a rotation, the twisted pair of solutions and the choice
//! among the four candidates of ±G by positive depths. Method: K. Kanatani, *Analysis of 3-D
//! Rotation Fitting*, IEEE TPAMI 16(5), 1994, §III–IV (Theorem 4, Corollaries 1–3, Props. 1–4,
//! Problems 4–6, eqs 22–47).
//!
//! # Convention (Kanatani's)
//!
//! The second camera is at h, rotated by R, in the first camera's frame. A scene point seen along
//! x̃ = (x, y, 1) from the first camera and x̃′ from the second satisfies
//!
//! ```text
//! Z x̃ = h + Z′ R x̃′,        (x̃, G x̃′) = 0,        G = h × R = [h]× R = (h × r₁, h × r₂, h × r₃)   [eq 40]
//! ```
//!
//! # Method
//!
//! ```text
//! P_h = I − h hᵀ            projection onto the plane ⟂ h                                  [eq 22]
//! J_h = h hᵀ + [h]×         quarter-rotation about h;  h × = P_h J_h                       [eq 43]
//! I_h = J_h² = 2 h hᵀ − I   half-rotation about h                                           [Cor. 2]
//!
//! G = P_h (J_h R) = P_h R̃,  R = J_hᵀ R̃                                             [Prop. 2, eqs 42, 44–45]
//! decomposable  ⇔  σ(G) = (1, 1, 0)  ⇔  det G = 0, ‖G‖ = ‖G Gᵀ‖ = √2          [Prop. 3, Cor. 3, eq 46]
//!
//! optimal resolution (Problem 4, used for Problem 6):
//!   h  = unit eigenvector of G Gᵀ for the smallest eigenvalue:  (h, G Gᵀ h) → min         [eq 35]
//!   R̃  = the rotation with tr(R̃ᵀ P_h G) → max  (Theorem 1 on P_h G)                     [eq 37]
//!   R  = J_hᵀ R̃                                                                            [eq 45]
//! twisted pair: (h, R) and (−h, J_{−h}ᵀ R̃) = (−h, J_h R̃) = (−h, I_h R)                [Prop. 4, eq 47]
//! the other sign: −G = [h]× (I_h R) = [−h]× R, so the four candidates of ±G are
//!   from  G: (h, R), (−h, I_h R);      from −G: (h, I_h R), (−h, R)
//! ```
//!
//! With a tolerance τ, Corollary 3 is first order in σ₃ (|det G| = σ₁σ₂σ₃) but second order in
//! σ₁ − σ₂ (‖GGᵀ‖ − √2 ≈ (σ₁ − σ₂)²/√2 at ‖G‖ = √2), so singular values (1 + d, 1 − d, 0) with
//! d ≲ √τ still pass; `singular_values` lets a caller judge that directly.
//!
//! The paper replaces (37) by tr(R̃ᵀ G) → max (34), since P_h G and G share their singular vectors
//! (eq 39). This module keeps the literal (37): it is the same rotation whenever σ₂ > σ₃, and it
//! stays tied to the computed h when σ₂ = σ₃ (a far-from-essential G), where two independent
//! decompositions could pick different bases of the degenerate plane.
//!
//! # Computation (departures from the paper, for speed and accuracy)
//!
//! Matrices are first scaled by their largest entry (so no square over- or underflows) and, with
//! `normalize` (the default), to ‖G‖_F = √2, the norm of h × R for a unit h.
//!
//! * Fast path (any G with σ₂/σ₁ ≥ 0.1 and σ₃/σ₂ ≤ 0.5, so every G near an essential matrix;
//!   no SVD, a few hundred flops): h by Rayleigh-quotient iteration on S = G Gᵀ,
//!   started from the longest cross product of two columns of G (∥ h when rank G = 2), each step
//!   h ← adj(S − μI) h, μ = (h, S h), which is inverse iteration without a division; then, in an
//!   orthonormal basis {a, b = h × a} of the plane ⟂ h, the 2 × 3 matrix N = (aᵀG; bᵀG), the
//!   closed-form inverse square root of the 2 × 2 matrix M = N Nᵀ and
//!
//!   ```text
//!   (w₁; w₂) = M^{−1/2} N,   M^{−1/2} = adj(M + σ₁σ₂ I) / (σ₁σ₂ (σ₁ + σ₂)),   σ₁², σ₂² = eig M
//!   R̃ = a w₁ᵀ + b w₂ᵀ + h (w₁ × w₂)ᵀ
//!   ```
//!
//!   which is exactly Theorem 1's V diag(1, 1, det VUᵀ) Uᵀ for P_h G = (a b) N [eq 13, eq 39], with
//!   det R̃ = +1 by construction; σ₃ = |det G| / (σ₁σ₂), which is accurate to rounding where
//!   √λ₃ would lose half the digits. The fast path certifies itself (h is an eigenvector to
//!   rounding, its eigenvalue is well below σ₂², and σ₂/σ₁ is not small); otherwise
//! * the general path: a full SVD of G (h = the left singular vector of the smallest singular
//!   value, i.e. the eigenvector of G Gᵀ, without squaring the condition number; the one-sided
//!   Jacobi SVD of [`crate::geometry::linalg::svd3`], which returns the singular values sorted)
//!   and R̃ = [`crate::geometry::fit::nearest_rotation`]`(P_h G)`. The tests check both paths
//!   agree.
//!
//! The order of the two solutions is canonical: the first has the largest-magnitude component of
//! h positive (the first such component on an exact tie), so it depends neither on the SVD's sign
//! choices nor on the scale of G.
//!
//! # Selection by positive depths
//!
//! With correspondences, each point's depths solve Z x̃ − Z′ R x̃′ = h in least squares:
//!
//! ```text
//! a = x̃, b = R x̃′:   Z = (h × b, a × b) / ‖a × b‖²,   Z′ = (h × a, a × b) / ‖a × b‖²
//! ```
//!
//! (−h flips both). A point counts for a candidate when Z > 0 and Z′ > 0; a point whose rays are
//! parallel to within a sine of 1e-12 (on the baseline or at infinity) counts for none. The
//! candidate with the most points wins; ties go to the first in the order (h, R₁), (−h, R₂) from G
//! (sign +1), then (h, R₂), (−h, R₁) from −G (sign −1), where (h, R₁), (−h, R₂) are the canonical
//! solutions: the matrix as given is trusted first.

use std::f64::consts::SQRT_2;
use std::fmt;

use nalgebra::{Matrix3, Vector3};

use crate::geometry::fit::nearest_rotation;
use crate::geometry::linalg::{any_perpendicular, canonical_sign, svd3};
use crate::geometry::location::Location;

/// Default of [`EssentialOptions::tolerance`]: the largest accepted |det G|, |‖G‖_F − √2| and
/// |‖G Gᵀ‖_F − √2| for `decomposable`. 1e-6 passes an exact h × R written to 7 significant
/// digits or computed in single precision (errors ≲ 1e-7 per entry) and fails any visibly noisy
/// matrix.
pub const DEFAULT_TOLERANCE: f64 = 1e-6;

/// Rayleigh-quotient steps of the fast path. The start is off by about σ₃/σ₂ and each step cubes
/// the error, so three steps reach rounding from σ₃/σ₂ = 0.5; a start that does not converge is
/// caught by the certification and handed to the SVD path.
const RQI_STEPS: usize = 3;

/// The Rayleigh-quotient iteration stops early once ‖S h − μ h‖ ≤ this × tr S (a few roundings of
/// S h; tr S = ‖G‖² ≥ λ₁).
const RQI_CONVERGED: f64 = 4.0 * f64::EPSILON;

/// The fast path needs λ₂ ≥ this × λ₁ for the eigenvalues λ₁ ≥ λ₂ of G Gᵀ on the plane ⟂ h
/// (σ₂/σ₁ ≥ 0.1): the 2 × 2 inverse square root then loses at most two digits. Essential matrices
/// have λ₂ = λ₁.
const FAST_MIN_PLANE_RATIO: f64 = 1e-2;

/// The fast path needs the eigenvalue of h to be at most this × λ₂ (σ₃/σ₂ ≤ 0.5), so that h is
/// the eigenvector of the smallest eigenvalue with a clear gap. Essential matrices have λ₃ = 0.
const FAST_MAX_AXIS_RATIO: f64 = 0.25;

/// The fast path needs ‖S h − μ h‖ ≤ this × λ₁: h is then an eigenvector of S = G Gᵀ to a few
/// dozen roundings, which a converged iteration reaches (≈ 1e-16 relative).
const FAST_MAX_EIGEN_RESIDUAL: f64 = 64.0 * f64::EPSILON;

/// A correspondence whose rays x̃ and R x̃′ make an angle with sine below this has no measurable
/// parallax: its depths are undetermined (a point at infinity or on the baseline) and it counts as
/// in front for no candidate. Rounding alone gives sines of about 1e-16, real parallax is far above.
const MIN_PARALLAX_SINE: f64 = 1e-12;

/// Normalised image coordinates (x, y) of one point; x̃ = (x, y, 1).
pub type ImagePoint = [f64; 2];

/// The input of a decomposition an error is about: the matrix G, one of the two point lists of
/// [`validate_correspondences`], or [`EssentialOptions::tolerance`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EssentialField {
    /// The matrix G (indices: row, column).
    Matrix,
    /// The first view's points x̃ (indices: point, coordinate).
    Points,
    /// The second view's points x̃′ (indices: point, coordinate).
    PointsPrime,
    /// The decomposability tolerance.
    Tolerance,
}

impl fmt::Display for EssentialField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            EssentialField::Matrix => "matrix",
            EssentialField::Points => "points",
            EssentialField::PointsPrime => "points_prime",
            EssentialField::Tolerance => "tolerance",
        })
    }
}

/// Options of [`decompose_essential`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EssentialOptions {
    /// Scale G to ‖G‖_F = √2 (a unit translation) before everything else. Default `true`.
    pub normalize: bool,
    /// Tolerance of the decomposability test (Corollary 3). Default [`DEFAULT_TOLERANCE`].
    pub tolerance: f64,
}

impl Default for EssentialOptions {
    fn default() -> Self {
        Self {
            normalize: true,
            tolerance: DEFAULT_TOLERANCE,
        }
    }
}

/// A camera motion: the second camera is at `translation` (h, a unit vector here), rotated by
/// `rotation` (R, a proper rotation), in the first camera's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// h, the position of the second camera in the first camera's frame (unit length).
    pub translation: Vector3<f64>,
    /// R, the orientation of the second camera in the first camera's frame.
    pub rotation: Matrix3<f64>,
}

/// The candidate chosen by the positive-depth test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Selected {
    /// The chosen motion.
    pub motion: Motion,
    /// How many correspondences it puts in front of both cameras (Z > 0 and Z′ > 0).
    pub points_in_front: usize,
    /// +1 when the motion decomposes G as given, −1 when it decomposes −G.
    pub sign: i8,
}

/// Result of [`decompose_essential`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decomposition {
    /// Corollary 3 within the tolerance (on the normalised G when `normalize` is set).
    pub decomposable: bool,
    /// Singular values of G (after the optional normalisation), descending.
    pub singular_values: [f64; 3],
    /// ‖G − h × R‖_F (after the optional normalisation); the same for both solutions.
    pub residual: f64,
    /// The twisted pair (h, R), (−h, I_h R) of Proposition 4, in canonical order: the first
    /// solution's h has its largest-magnitude component positive.
    pub solutions: [Motion; 2],
    /// With correspondences: the candidate of ±G with the most points in front of both cameras.
    pub selected: Option<Selected>,
}

/// Point correspondences that passed [`validate_correspondences`]: equal, non-zero lengths and
/// finite coordinates. Only that function builds one, so a batch validates them once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Correspondences<'a> {
    points: &'a [ImagePoint],
    points_prime: &'a [ImagePoint],
}

impl<'a> Correspondences<'a> {
    /// Normalised image coordinates (x, y) in the first view.
    pub fn points(&self) -> &'a [ImagePoint] {
        self.points
    }

    /// Normalised image coordinates (x′, y′) in the second view.
    pub fn points_prime(&self) -> &'a [ImagePoint] {
        self.points_prime
    }

    /// Number of correspondences (at least 1).
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Always `false`: validation rejects empty correspondences.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// Why a matrix, its options or its correspondences cannot be decomposed.
/// [`EssentialError::location`] names the input ([`EssentialField`]) and the entry or point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EssentialError {
    /// Every entry of the matrix is zero: it has no axis and cannot be normalised.
    ZeroMatrix,
    /// An entry of the matrix is NaN or infinite.
    NonFiniteEntry {
        /// Row of the entry (0-based).
        row: usize,
        /// Column of the entry (0-based).
        col: usize,
    },
    /// The two point lists have different lengths; `index` is the first correspondence that the
    /// second list lacks or has in excess.
    LengthMismatch {
        /// `min(points, points_prime)`.
        index: usize,
        /// Length of the first view's list.
        points: usize,
        /// Length of the second view's list.
        points_prime: usize,
    },
    /// No correspondences at all (at least one is needed).
    NoPoints,
    /// A point coordinate is NaN or infinite.
    NonFinitePoint {
        /// [`EssentialField::Points`] or [`EssentialField::PointsPrime`].
        field: EssentialField,
        /// Index of the point.
        index: usize,
        /// 0 for x, 1 for y.
        coordinate: usize,
    },
    /// The tolerance is negative, NaN or infinite.
    InvalidTolerance {
        /// The rejected value.
        value: f64,
    },
}

impl EssentialError {
    /// The input the error is about and the indices of the offending element: (row, column)
    /// of G; (point, coordinate) of a point list; the point of the second list where the
    /// lengths part; none for a whole input.
    #[must_use]
    pub fn location(&self) -> Location<EssentialField> {
        match *self {
            Self::ZeroMatrix => Location::new(EssentialField::Matrix),
            Self::NonFiniteEntry { row, col } => {
                Location::new(EssentialField::Matrix).at(row).at(col)
            }
            Self::LengthMismatch { index, .. } => {
                Location::new(EssentialField::PointsPrime).at(index)
            }
            Self::NoPoints => Location::new(EssentialField::Points),
            Self::NonFinitePoint {
                field,
                index,
                coordinate,
            } => Location::new(field).at(index).at(coordinate),
            Self::InvalidTolerance { .. } => Location::new(EssentialField::Tolerance),
        }
    }
}

impl fmt::Display for EssentialError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::ZeroMatrix => {
                write!(f, "matrix is the zero matrix, which has no decomposition")
            }
            Self::NonFiniteEntry { row, col } => {
                write!(f, "matrix entry ({row}, {col}) is not a finite number")
            }
            Self::LengthMismatch {
                points,
                points_prime,
                ..
            } => write!(
                f,
                "points has {points} entries but points_prime has {points_prime}: \
                 correspondences must pair up"
            ),
            Self::NoPoints => write!(f, "at least one correspondence is needed"),
            Self::NonFinitePoint {
                field,
                index,
                coordinate,
            } => write!(
                f,
                "{field}[{index}] coordinate {coordinate} is not a finite number"
            ),
            Self::InvalidTolerance { value } => {
                write!(f, "tolerance must be finite and non-negative, got {value}")
            }
        }
    }
}

impl std::error::Error for EssentialError {}

/// The essential matrix of a motion: G = h × R = `[h]×` R, column by column h × rᵢ.
///
/// ```text
/// G = (h × r₁, h × r₂, h × r₃)        [Kanatani94 eq 40]
/// ```
///
/// `h` is used as given (its length scales G); the decomposition returns it at unit length.
pub fn essential_from_motion(h: &Vector3<f64>, r: &Matrix3<f64>) -> Matrix3<f64> {
    h.cross_matrix() * r // [Kanatani94 eq 40]
}

/// Checks correspondences once, for use with [`decompose_essential_validated`] over a batch.
///
/// `points` holds normalised image coordinates (x, y) in the first view, `points_prime` the
/// matching (x′, y′) in the second view; x̃ = (x, y, 1).
///
/// # Errors
///
/// [`EssentialError::LengthMismatch`] for lists of different lengths,
/// [`EssentialError::NoPoints`] for empty lists, [`EssentialError::NonFinitePoint`] for the first
/// NaN or infinite coordinate (`points` before `points_prime`).
pub fn validate_correspondences<'a>(
    points: &'a [ImagePoint],
    points_prime: &'a [ImagePoint],
) -> Result<Correspondences<'a>, EssentialError> {
    if points.len() != points_prime.len() {
        return Err(EssentialError::LengthMismatch {
            index: points.len().min(points_prime.len()),
            points: points.len(),
            points_prime: points_prime.len(),
        });
    }
    if points.is_empty() {
        return Err(EssentialError::NoPoints);
    }
    for (field, list) in [
        (EssentialField::Points, points),
        (EssentialField::PointsPrime, points_prime),
    ] {
        for (index, point) in list.iter().enumerate() {
            if let Some(coordinate) = point.iter().position(|v| !v.is_finite()) {
                return Err(EssentialError::NonFinitePoint {
                    field,
                    index,
                    coordinate,
                });
            }
        }
    }
    Ok(Correspondences {
        points,
        points_prime,
    })
}

/// Decomposes an essential matrix G into the twisted pair of motions (h, R), (−h, I_h R) with
/// G = h × R (Kanatani §IV), by the optimal resolution of Problem 4 when G is noisy, and, given
/// correspondences, selects the candidate of ±G that puts the most points in front of both
/// cameras.
///
/// This validates `correspondences` on every call; for a batch sharing one set, call
/// [`validate_correspondences`] once and then [`decompose_essential_validated`].
///
/// # Errors
///
/// [`EssentialError::InvalidTolerance`], [`EssentialError::NonFiniteEntry`] (the first in row-major
/// order), [`EssentialError::ZeroMatrix`], and the errors of [`validate_correspondences`].
///
/// # Example
///
/// ```
/// use nalgebra::{Rotation3, Vector3};
/// use rotation_service::geometry::essential::{
///     decompose_essential, essential_from_motion, EssentialOptions,
/// };
///
/// let h = Vector3::new(0.6, -0.8, 0.0);
/// let r = Rotation3::from_euler_angles(0.1, -0.2, 0.3).into_inner();
/// let g = essential_from_motion(&(h * 3.0), &r); // any positive scale
/// let d = decompose_essential(&g, &EssentialOptions::default(), None).unwrap();
/// assert!(d.decomposable);
/// // one solution of the twisted pair is the motion; here it is the second one,
/// // since the canonical first solution has its largest-magnitude component positive
/// let m = d.solutions.iter().find(|m| (m.translation - h).norm() < 1e-12).unwrap();
/// approx::assert_relative_eq!(m.rotation, r, epsilon = 1e-12);
/// assert_eq!(d.solutions[1], *m);
/// ```
pub fn decompose_essential(
    g: &Matrix3<f64>,
    options: &EssentialOptions,
    correspondences: Option<(&[ImagePoint], &[ImagePoint])>,
) -> Result<Decomposition, EssentialError> {
    let validated = match correspondences {
        Some((points, points_prime)) => Some(validate_correspondences(points, points_prime)?),
        None => None,
    };
    decompose_essential_validated(g, options, validated.as_ref())
}

/// [`decompose_essential`] with correspondences already checked by [`validate_correspondences`].
///
/// # Errors
///
/// [`EssentialError::InvalidTolerance`], [`EssentialError::NonFiniteEntry`] (the first in row-major
/// order) and [`EssentialError::ZeroMatrix`].
pub fn decompose_essential_validated(
    g: &Matrix3<f64>,
    options: &EssentialOptions,
    correspondences: Option<&Correspondences<'_>>,
) -> Result<Decomposition, EssentialError> {
    if !(options.tolerance.is_finite() && options.tolerance >= 0.0) {
        return Err(EssentialError::InvalidTolerance {
            value: options.tolerance,
        });
    }
    let max_abs = largest_entry(g)?;
    // Scale by the largest entry first so that no square below over- or underflows.
    let unit = g.map(|x| x / max_abs);
    // `work` is the matrix actually decomposed; `scale` maps its values back to the reported G.
    let (work, scale) = if options.normalize {
        (unit * (SQRT_2 / unit.norm()), 1.0) // ‖G‖_F = √2, as for a unit h
    } else {
        (unit, max_abs)
    };

    let ggt = work * work.transpose();
    let resolution = fast_resolution(&work, &ggt).unwrap_or_else(|| general_resolution(&work));
    let h = canonical_sign(&resolution.h);
    let j = quarter_rotation(&h);
    let r1 = j.transpose() * resolution.r_tilde; // R = J_hᵀ R̃  [Kanatani94 eq 45]
    let r2 = j * resolution.r_tilde; // −h: J_{−h}ᵀ R̃ = J_h R̃ = I_h R  [Kanatani94 Prop. 4, eq 47]

    let fitted = essential_from_motion(&h, &r1);
    let residual = if options.normalize {
        (work - fitted).norm()
    } else {
        robust_frobenius(&(g - fitted))
    };
    let singular_values = resolution.singular_values.map(|s| s * scale);
    // [Kanatani94 Cor. 3, eq 46]: det G = 0, ‖G‖ = √2, ‖GGᵀ‖ = √2 (products, never 0·∞)
    let det = work.determinant() * scale * scale * scale;
    let norm = work.norm() * scale;
    let norm_ggt = ggt.norm() * scale * scale;
    let tol = options.tolerance;
    let decomposable =
        det.abs() <= tol && (norm - SQRT_2).abs() <= tol && (norm_ggt - SQRT_2).abs() <= tol;

    let first = Motion {
        translation: h,
        rotation: r1,
    };
    let second = Motion {
        translation: -h,
        rotation: r2,
    };
    let selected = correspondences.map(|c| select_candidate(&first, &second, c));
    Ok(Decomposition {
        decomposable,
        singular_values,
        residual,
        solutions: [first, second],
        selected,
    })
}

/// Largest |entry| of `g`, checking that every entry is finite and some entry non-zero.
fn largest_entry(g: &Matrix3<f64>) -> Result<f64, EssentialError> {
    let mut max_abs = 0.0_f64;
    for row in 0..3 {
        for col in 0..3 {
            let v = g[(row, col)];
            if !v.is_finite() {
                return Err(EssentialError::NonFiniteEntry { row, col });
            }
            max_abs = max_abs.max(v.abs());
        }
    }
    if max_abs > 0.0 {
        Ok(max_abs)
    } else {
        Err(EssentialError::ZeroMatrix)
    }
}

/// The optimal resolution of a (scaled) G: axis, R̃ with G ≈ P_h R̃, singular values of G.
struct Resolution {
    h: Vector3<f64>,
    r_tilde: Matrix3<f64>,
    singular_values: [f64; 3],
}

/// Closed-form optimal resolution, `None` when it cannot certify its result (then the SVD path
/// takes over). `w` has entries of order 1, `s` = w wᵀ.
fn fast_resolution(w: &Matrix3<f64>, s: &Matrix3<f64>) -> Option<Resolution> {
    let (c0, c1, c2) = (
        w.column(0).into_owned(),
        w.column(1).into_owned(),
        w.column(2).into_owned(),
    );
    // Start: the longest cross product of two columns, ∥ h when rank G = 2 (hᵀG = 0).
    let mut h = [c0.cross(&c1), c1.cross(&c2), c2.cross(&c0)]
        .into_iter()
        .max_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared()))?;
    h = unit_or_none(&h)?;
    // [Kanatani94 Problem 4, eq 35]: h minimises (h, GGᵀh), i.e. the eigenvector of the smallest
    // eigenvalue, by Rayleigh-quotient iteration: h ← adj(S − μI) h ∝ (S − μI)⁻¹ h.
    // A start from an exact G is already converged: stop once the residual is at rounding.
    let converged = RQI_CONVERGED * s.trace();
    let mut sh = s * h;
    let mut mu = h.dot(&sh);
    let mut eigen_residual = (sh - h * mu).norm();
    for _ in 0..RQI_STEPS {
        if eigen_residual <= converged {
            break;
        }
        let shifted = s - Matrix3::from_diagonal_element(mu);
        h = unit_or_none(&(symmetric_adjugate(&shifted) * h))?;
        sh = s * h;
        mu = h.dot(&sh);
        eigen_residual = (sh - h * mu).norm();
    }

    // The plane ⟂ h: right-handed {a, b, h}, N = (aᵀG; bᵀG), M = N Nᵀ = eig {σ₁², σ₂²}.
    let a = any_perpendicular(&h);
    let b = h.cross(&a);
    let p = w.tr_mul(&a);
    let q = w.tr_mul(&b);
    let (m00, m01, m11) = (p.dot(&p), p.dot(&q), q.dot(&q));
    // entries are of order 1 here, so the plain square root needs no hypot
    let disc = ((m00 - m11) * (m00 - m11) + 4.0 * m01 * m01).sqrt();
    let lambda1 = 0.5 * (m00 + m11 + disc);
    // det M / λ₁ avoids the cancellation of (t − disc)/2; rounding may not push it above λ₁.
    let lambda2 = ((m00 * m11 - m01 * m01) / lambda1).min(lambda1);
    let certified = lambda1 > 0.0
        && lambda2 >= FAST_MIN_PLANE_RATIO * lambda1
        && mu <= FAST_MAX_AXIS_RATIO * lambda2
        && eigen_residual <= FAST_MAX_EIGEN_RESIDUAL * lambda1;
    if !certified {
        return None;
    }
    let sigma1 = lambda1.sqrt();
    let sigma2 = lambda2.sqrt();
    // σ₁σ₂σ₃ = |det G|, accurate to rounding where √λ₃ would not be.
    let sigma3 = (w.determinant().abs() / (sigma1 * sigma2)).min(sigma2);

    // [Kanatani94 eq 37 by Thm 1, eq 13]: P_h G = (a b) N = (a b) L Σ U₂ᵀ, so V U₂ᵀ restricted to
    // the plane is (a b) M^{−1/2} N, and the third row w₁ × w₂ makes det R̃ = +1.
    let root_det = sigma1 * sigma2; // √det M
    let k = 1.0 / (root_det * (sigma1 + sigma2));
    let w1 = (p * (m11 + root_det) - q * m01) * k;
    let w2 = (q * (m00 + root_det) - p * m01) * k;
    let w3 = w1.cross(&w2);
    let r_tilde = a * w1.transpose() + b * w2.transpose() + h * w3.transpose();
    Some(Resolution {
        h,
        r_tilde,
        singular_values: [sigma1, sigma2, sigma3],
    })
}

/// Optimal resolution by a full SVD of `w` and `nearest_rotation(P_h w)`: any finite `w`.
fn general_resolution(w: &Matrix3<f64>) -> Resolution {
    // [Kanatani94 Problem 4, eq 35]: the left singular vectors of G are the eigenvectors of GGᵀ;
    // h is the one of the smallest singular value (svd3 sorts them, descending).
    let svd = svd3(w);
    let [_, _, h] = svd.v;
    let p_h = Matrix3::identity() - h * h.transpose(); // [Kanatani94 eq 22]
    let r_tilde = nearest_rotation(&(p_h * w)); // [Kanatani94 eq 37, Thm 1]
    Resolution {
        h,
        r_tilde,
        singular_values: svd.sigma,
    }
}

/// Chooses among the four candidates of ±G the one with the most correspondences in front of
/// both cameras. Candidates, in the order that breaks ties (the earliest wins):
/// (h, R₁) and (−h, R₂) from G (sign +1), then (h, R₂) and (−h, R₁) from −G (sign −1), where
/// (h, R₁), (−h, R₂) are the canonical solutions of G.
///
/// ```text
/// Z x̃ − Z′ R x̃′ = h in least squares, a = x̃, b = R x̃′:
///   Z = (h × b, a × b) / ‖a × b‖²,   Z′ = (h × a, a × b) / ‖a × b‖²
/// ```
///
/// Flipping h flips both depths, so two products per rotation decide all four candidates.
fn select_candidate(first: &Motion, second: &Motion, c: &Correspondences<'_>) -> Selected {
    let h = first.translation;
    // counts of (h, R₁), (−h, R₂), (h, R₂), (−h, R₁)
    let mut counts = [0usize; 4];
    for (p, q) in c.points.iter().zip(c.points_prime) {
        let a = Vector3::new(p[0], p[1], 1.0);
        let a_prime = Vector3::new(q[0], q[1], 1.0);
        let h_cross_a = h.cross(&a);
        let b1 = first.rotation * a_prime;
        let b2 = 2.0 * h.dot(&b1) * h - b1; // R₂ x̃′ = I_h R₁ x̃′  [Kanatani94 eq 47]
        let with_r1 = depth_signs(&h, &h_cross_a, &a, &b1);
        let with_r2 = depth_signs(&h, &h_cross_a, &a, &b2);
        counts[0] += usize::from(with_r1 == DepthSigns::BothPositive);
        counts[1] += usize::from(with_r2 == DepthSigns::BothNegative);
        counts[2] += usize::from(with_r2 == DepthSigns::BothPositive);
        counts[3] += usize::from(with_r1 == DepthSigns::BothNegative);
    }
    let candidates = [
        (h, first.rotation, 1_i8),
        (-h, second.rotation, 1),
        (h, second.rotation, -1),
        (-h, first.rotation, -1),
    ];
    let mut best = (candidates[0], counts[0]);
    for (candidate, &count) in candidates.iter().zip(&counts).skip(1) {
        if count > best.1 {
            best = (*candidate, count);
        }
    }
    let ((translation, rotation, sign), points_in_front) = best;
    Selected {
        motion: Motion {
            translation,
            rotation,
        },
        points_in_front,
        sign,
    }
}

/// Signs of the two least-squares depths of one correspondence for translation +h.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum DepthSigns {
    BothPositive,
    BothNegative,
    Other,
}

/// Depth signs for rays a = x̃ and b = R x̃′ and translation +h (−h flips both).
fn depth_signs(
    h: &Vector3<f64>,
    h_cross_a: &Vector3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
) -> DepthSigns {
    let c = a.cross(b);
    let parallax = c.norm_squared();
    // NaN (coordinates beyond ~1e150) fails this test too and counts as undetermined.
    let determined =
        parallax > MIN_PARALLAX_SINE * MIN_PARALLAX_SINE * a.norm_squared() * b.norm_squared();
    if !determined {
        return DepthSigns::Other;
    }
    let z = h.cross(b).dot(&c); // Z ‖a × b‖²
    let z_prime = h_cross_a.dot(&c); // Z′ ‖a × b‖²
    if z > 0.0 && z_prime > 0.0 {
        DepthSigns::BothPositive
    } else if z < 0.0 && z_prime < 0.0 {
        DepthSigns::BothNegative
    } else {
        DepthSigns::Other
    }
}

/// J_h = h hᵀ + [h]×, the quarter-rotation about the unit vector h (J_h a = h × a for a ⟂ h).
fn quarter_rotation(h: &Vector3<f64>) -> Matrix3<f64> {
    h * h.transpose() + h.cross_matrix() // [Kanatani94 eq 43]
}

/// The adjugate of a symmetric 3 × 3 matrix (adj A · A = det A · I).
fn symmetric_adjugate(m: &Matrix3<f64>) -> Matrix3<f64> {
    let (a00, a01, a02) = (m[(0, 0)], m[(0, 1)], m[(0, 2)]);
    let (a11, a12, a22) = (m[(1, 1)], m[(1, 2)], m[(2, 2)]);
    let c00 = a11 * a22 - a12 * a12;
    let c11 = a00 * a22 - a02 * a02;
    let c22 = a00 * a11 - a01 * a01;
    let c01 = a02 * a12 - a01 * a22;
    let c02 = a01 * a12 - a02 * a11;
    let c12 = a01 * a02 - a00 * a12;
    Matrix3::new(c00, c01, c02, c01, c11, c12, c02, c12, c22)
}

/// v / ‖v‖, or `None` for a zero or non-finite v.
fn unit_or_none(v: &Vector3<f64>) -> Option<Vector3<f64>> {
    let n = v.norm();
    (n > 0.0 && n.is_finite()).then(|| v / n)
}

/// ‖m‖_F without overflow or underflow of the squares.
fn robust_frobenius(m: &Matrix3<f64>) -> f64 {
    let max_abs = m.amax();
    if max_abs > 0.0 && max_abs.is_finite() {
        max_abs * m.map(|x| x / max_abs).norm()
    } else {
        max_abs
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::testing::{
        at, matrix, random_rotation, random_unit, reference, rng, rotation_angle, vector,
    };
    use nalgebra::UnitQuaternion;
    use rand::Rng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal, StandardNormal};

    fn max_abs(m: &Matrix3<f64>) -> f64 {
        m.amax()
    }

    /// Angle of AᵀB by atan2 (no clamped acos).
    fn angle_between(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
        rotation_angle(&(a.transpose() * b))
    }

    fn vector_angle(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
        a.cross(b).norm().atan2(a.dot(b))
    }

    fn half_rotation(h: &Vector3<f64>) -> Matrix3<f64> {
        2.0 * h * h.transpose() - Matrix3::identity()
    }

    fn assert_proper_rotation(r: &Matrix3<f64>, tol: f64) {
        assert!(
            max_abs(&(r.transpose() * r - Matrix3::identity())) < tol,
            "{r}"
        );
        assert!((r.determinant() - 1.0).abs() < tol, "{r}");
    }

    /// Checks every structural property of a decomposition of `g` (the matrix as decomposed).
    fn assert_twisted_pair(d: &Decomposition, tol: f64) {
        let [s1, s2] = d.solutions;
        for s in [s1, s2] {
            assert_proper_rotation(&s.rotation, tol);
            assert!((s.translation.norm() - 1.0).abs() < tol);
        }
        assert_eq!(s2.translation, -s1.translation);
        let twin = half_rotation(&s1.translation) * s1.rotation;
        assert!(max_abs(&(s2.rotation - twin)) < tol);
        // both reproduce the same h × R
        let g1 = essential_from_motion(&s1.translation, &s1.rotation);
        let g2 = essential_from_motion(&s2.translation, &s2.rotation);
        assert!(max_abs(&(g1 - g2)) < tol);
        // canonical order
        let h = s1.translation;
        let magnitude = h.amax();
        let first_largest = [h.x, h.y, h.z]
            .into_iter()
            .find(|c| c.abs() == magnitude)
            .unwrap_or(0.0);
        assert!(first_largest > 0.0, "{h}");
        assert!(d.singular_values[0] >= d.singular_values[1]);
        assert!(d.singular_values[1] >= d.singular_values[2]);
        assert!(d.singular_values[2] >= 0.0 && d.residual.is_finite());
    }

    /// Distance of a motion to (h, R): max of the entry differences.
    fn motion_error(m: &Motion, h: &Vector3<f64>, r: &Matrix3<f64>) -> f64 {
        (m.translation - h).amax().max(max_abs(&(m.rotation - r)))
    }

    /// [`motion_error`] of the solution nearest to (h, R).
    fn nearest_solution_error(d: &Decomposition, h: &Vector3<f64>, r: &Matrix3<f64>) -> f64 {
        d.solutions
            .iter()
            .map(|m| motion_error(m, h, r))
            .fold(f64::INFINITY, f64::min)
    }

    fn solution_matching(d: &Decomposition, h: &Vector3<f64>) -> Motion {
        if d.solutions[0].translation.dot(h) > 0.0 {
            d.solutions[0]
        } else {
            d.solutions[1]
        }
    }

    #[test]
    fn exact_essential_matrices_give_the_twisted_pair_with_the_truth() {
        let mut rng = rng(1);
        let mut worst: f64 = 0.0;
        for _ in 0..5000 {
            let h = random_unit(&mut rng);
            let r = random_rotation(&mut rng);
            let g = essential_from_motion(&h, &r);
            for normalize in [true, false] {
                let options = EssentialOptions {
                    normalize,
                    ..EssentialOptions::default()
                };
                let d = decompose_essential(&g, &options, None).unwrap();
                assert!(d.decomposable);
                assert_twisted_pair(&d, 1e-12);
                for s in &d.solutions {
                    let back = essential_from_motion(&s.translation, &s.rotation);
                    worst = worst.max(max_abs(&(back - g)));
                }
                let truth = nearest_solution_error(&d, &h, &r);
                assert!(truth < 1e-12, "truth off by {truth}");
                assert!(d.residual < 1e-14);
                let [a, b, c] = d.singular_values;
                assert!((a - 1.0).abs() < 1e-14 && (b - 1.0).abs() < 1e-14 && c < 1e-15);
                assert!(d.selected.is_none());
            }
        }
        assert!(worst < 1e-14, "worst reproduction {worst}");
    }

    #[test]
    fn special_motions_decompose_exactly() {
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let axes = [
            Vector3::x(),
            -Vector3::y(),
            Vector3::z(),
            Vector3::new(s, -s, 0.0),
            Vector3::new(-s, s, 0.0),
            Vector3::new(1.0, 1.0, 1.0) / 3f64.sqrt(),
        ];
        let mut rng = rng(2);
        for h in axes {
            let turn_about_h = half_rotation(&h);
            let rotations = [
                Matrix3::identity(),
                turn_about_h,
                quarter_rotation(&h),
                half_rotation(&Vector3::x()),
                random_rotation(&mut rng),
            ];
            for r in rotations {
                let g = essential_from_motion(&h, &r);
                let d = decompose_essential(&g, &EssentialOptions::default(), None).unwrap();
                assert!(d.decomposable);
                assert_twisted_pair(&d, 1e-12);
                let truth = nearest_solution_error(&d, &h, &r);
                assert!(truth < 1e-13, "h = {h}, R = {r}: {truth}");
            }
        }
    }

    #[test]
    fn reference_cases_match_truth_and_twin_as_a_set() {
        let data = reference(include_str!("../../tests/data/essential.json"));
        let cases = data["cases"].as_array().unwrap();
        assert_eq!(cases.len(), 5);
        for case in cases {
            let g = matrix(&case["G"]);
            let d = decompose_essential(&g, &EssentialOptions::default(), None).unwrap();
            assert!(d.decomposable);
            let expected: Vec<Motion> = ["truth", "twin"]
                .iter()
                .map(|k| Motion {
                    translation: vector(&case[k]["h"]),
                    rotation: matrix(&case[k]["R"]),
                })
                .collect();
            for e in &expected {
                let nearest = nearest_solution_error(&d, &e.translation, &e.rotation);
                assert!(nearest < 1e-10, "{nearest}");
            }
            // and as a set: the two solutions match different references
            let first_is_truth = motion_error(
                &d.solutions[0],
                &expected[0].translation,
                &expected[0].rotation,
            ) < 1e-10;
            let k = usize::from(first_is_truth);
            let other = &expected[k];
            assert!(motion_error(&d.solutions[1], &other.translation, &other.rotation) < 1e-10);
        }
    }

    #[test]
    fn positive_scaling_with_normalisation_changes_nothing() {
        let mut rng = rng(3);
        let options = EssentialOptions::default();
        for _ in 0..1000 {
            let g = essential_from_motion(&random_unit(&mut rng), &random_rotation(&mut rng));
            let base = decompose_essential(&g, &options, None).unwrap();
            for factor in [5.0, 1e-3, 1e-200, 1e200, 7.25e-310] {
                let d = decompose_essential(&(g * factor), &options, None).unwrap();
                assert!(d.decomposable, "factor {factor}");
                for (a, b) in d.solutions.iter().zip(&base.solutions) {
                    assert!(motion_error(a, &b.translation, &b.rotation) < 1e-13);
                }
                for (a, b) in d.singular_values.iter().zip(&base.singular_values) {
                    assert!((a - b).abs() < 1e-14);
                }
                assert!(d.residual < 1e-14);
            }
        }
    }

    #[test]
    fn without_normalisation_a_scaled_matrix_is_not_decomposable() {
        let mut rng = rng(4);
        let options = EssentialOptions {
            normalize: false,
            ..EssentialOptions::default()
        };
        for _ in 0..1000 {
            let h = random_unit(&mut rng);
            let r = random_rotation(&mut rng);
            let g = essential_from_motion(&h, &r);
            let base = decompose_essential(&g, &options, None).unwrap();
            assert!(base.decomposable);
            for factor in [5.0, 1e-3, 1.0 + 1e-5] {
                let d = decompose_essential(&(g * factor), &options, None).unwrap();
                assert!(!d.decomposable, "factor {factor}");
                // the resolution itself does not depend on the scale
                for (a, b) in d.solutions.iter().zip(&base.solutions) {
                    assert!(motion_error(a, &b.translation, &b.rotation) < 1e-13);
                }
                let expected = [factor, factor, 0.0];
                for (a, b) in d.singular_values.iter().zip(&expected) {
                    assert!((a - b).abs() < 1e-14 * factor.max(1.0));
                }
                let residual = (factor - 1.0).abs() * SQRT_2;
                assert!((d.residual - residual).abs() < 1e-13 * factor.max(1.0));
            }
        }
    }

    #[test]
    fn negating_g_keeps_the_translations_and_swaps_the_rotations() {
        // −G = [h]×(I_h R) = [−h]× R: a sign, not a scale.
        let mut rng = rng(5);
        let decompose =
            |g: &Matrix3<f64>| decompose_essential(g, &EssentialOptions::default(), None).unwrap();
        for _ in 0..1000 {
            let g = essential_from_motion(&random_unit(&mut rng), &random_rotation(&mut rng));
            let (plus, minus) = (decompose(&g), decompose(&(-g)));
            assert!(minus.decomposable);
            assert_twisted_pair(&minus, 1e-12);
            let [p1, p2] = plus.solutions;
            let [m1, m2] = minus.solutions;
            assert!(motion_error(&m1, &p1.translation, &p2.rotation) < 1e-13);
            assert!(motion_error(&m2, &p2.translation, &p1.rotation) < 1e-13);
            // the solutions of −G decompose −G
            let back = essential_from_motion(&m1.translation, &m1.rotation);
            assert!(max_abs(&(back + g)) < 1e-13);
        }
    }

    #[test]
    fn noisy_essential_matrices_stay_near_the_truth_and_are_not_decomposable() {
        let mut rng = rng(6);
        let noise = Normal::new(0.0, 1e-3).unwrap();
        let (mut worst_h, mut worst_r): (f64, f64) = (0.0, 0.0);
        let mut lucky = 0;
        for _ in 0..3000 {
            let h = random_unit(&mut rng);
            let r = random_rotation(&mut rng);
            let g = essential_from_motion(&h, &r) + Matrix3::from_fn(|_, _| noise.sample(&mut rng));
            let d = decompose_essential(&g, &EssentialOptions::default(), None).unwrap();
            if d.decomposable {
                // Corollary 3 is first order in σ₃ but second order in σ₁ − σ₂: a rare draw with
                // σ₃ < 1e-6 passes the default tolerance. Check that it really does.
                let work = g * (SQRT_2 / g.norm());
                assert!(work.determinant().abs() <= DEFAULT_TOLERANCE);
                assert!(((work * work.transpose()).norm() - SQRT_2).abs() <= DEFAULT_TOLERANCE);
                lucky += 1;
            }
            assert_twisted_pair(&d, 1e-12);
            let m = solution_matching(&d, &h);
            worst_h = worst_h.max(vector_angle(&m.translation, &h));
            worst_r = worst_r.max(angle_between(&m.rotation, &r));
            // the residual is the distance to the resolution, which is near the noise level
            let work = g * (SQRT_2 / g.norm());
            let back = essential_from_motion(&m.translation, &m.rotation);
            assert!((d.residual - (work - back).norm()).abs() < 1e-15);
            assert!(d.residual > 1e-5 && d.residual < 1e-2, "{}", d.residual);
            // the resolution fits the noisy G better than the truth does
            let truth = (work - essential_from_motion(&h, &r)).norm();
            assert!(d.residual <= truth, "{} > {truth}", d.residual);
        }
        assert!(worst_h < 1e-2 && worst_r < 1e-2, "{worst_h} {worst_r}");
        assert!(
            lucky <= 6,
            "{lucky} of 3000 noisy matrices pass as decomposable"
        );
    }

    #[test]
    fn each_step_of_the_resolution_is_optimal() {
        // [Kanatani94 Problem 4]: h minimises (h, GGᵀh); R̃ maximises tr(R̃ᵀ P_h G).
        let mut rng = rng(7);
        let noise = Normal::new(0.0, 3e-2).unwrap();
        for _ in 0..300 {
            let g = essential_from_motion(&random_unit(&mut rng), &random_rotation(&mut rng))
                + Matrix3::from_fn(|_, _| noise.sample(&mut rng));
            let d = decompose_essential(&g, &EssentialOptions::default(), None).unwrap();
            let work = g * (SQRT_2 / g.norm());
            let s = work * work.transpose();
            let m = d.solutions[0];
            let h = m.translation;
            let r_tilde = quarter_rotation(&h) * m.rotation;
            let p_h = Matrix3::identity() - h * h.transpose();
            let objective = |q: &Matrix3<f64>| (q.transpose() * p_h * work).trace();
            let best = objective(&r_tilde);
            let axis_value = h.dot(&(s * h));
            for _ in 0..50 {
                let u = random_unit(&mut rng);
                assert!(u.dot(&(s * u)) >= axis_value - 1e-15);
                let q = random_rotation(&mut rng);
                assert!(objective(&q) <= best + 1e-15);
                let small = UnitQuaternion::from_scaled_axis(random_unit(&mut rng) * 1e-4);
                let nearby = small.to_rotation_matrix().into_inner() * r_tilde;
                assert!(objective(&nearby) <= best + 1e-15);
            }
        }
    }

    #[test]
    fn random_matrices_are_not_decomposable_but_still_resolve() {
        let mut rng = rng(8);
        let mut matrices: Vec<Matrix3<f64>> = (0..2000)
            .map(|_| Matrix3::from_fn(|_, _| -> f64 { StandardNormal.sample(&mut rng) }))
            .collect();
        // rank 1, equal singular values, a rotation
        let u = random_unit(&mut rng);
        let v = random_unit(&mut rng);
        matrices.push(u * v.transpose());
        matrices.push(random_rotation(&mut rng));
        matrices.push(Matrix3::identity());
        matrices.push(Matrix3::from_diagonal(&Vector3::new(1.0, 0.0, 0.0)));
        for g in matrices {
            let d = decompose_essential(&g, &EssentialOptions::default(), None).unwrap();
            assert!(!d.decomposable, "{g}");
            assert_twisted_pair(&d, 1e-12);
            // singular values against nalgebra's SVD of the normalised matrix
            let work = g * (SQRT_2 / g.norm());
            let mut reference: Vec<f64> = work.singular_values().iter().copied().collect();
            reference.sort_by(|a, b| b.total_cmp(a));
            for (a, b) in d.singular_values.iter().zip(&reference) {
                assert!(
                    (a - b).abs() < 1e-12,
                    "{:?} vs {reference:?}",
                    d.singular_values
                );
            }
            let back = essential_from_motion(&d.solutions[0].translation, &d.solutions[0].rotation);
            assert!((d.residual - (work - back).norm()).abs() < 1e-14);
        }
    }

    #[test]
    fn a_rank_two_matrix_with_a_tiny_second_singular_value_resolves_it_to_rounding() {
        // G = u vᵀ + δ v uᵀ, c = u·v: in the plane of u and v it maps u ↦ c u + δ v and
        // v ↦ u + δc v, so σ₁σ₂ = |det| = δ(1 − c²) and σ₁² + σ₂² = ‖G‖_F² = 1 + 2δc² + δ²;
        // σ₂ = δ(1 − c²)/σ₁ is then free of cancellation (an independent reference: nalgebra's
        // SVD gets σ₂ wrong by 5 % here, mpmath agrees with this form).
        let mut rng = rng(28);
        for delta in [1e-9, 1e-6, 1e-3] {
            for _ in 0..200 {
                let (u, v) = (random_unit(&mut rng), random_unit(&mut rng));
                let g = u * v.transpose() + delta * v * u.transpose();
                let d = decompose_essential(&g, &EssentialOptions::default(), None).unwrap();
                assert_twisted_pair(&d, 1e-12);
                let c = u.dot(&v);
                let (sum, product) = (
                    1.0 + 2.0 * delta * c * c + delta * delta,
                    delta * (1.0 - c * c),
                );
                let sigma1 = (0.5 * (sum + (sum * sum - 4.0 * product * product).sqrt())).sqrt();
                let normalise = SQRT_2 / sum.sqrt();
                let expected = [sigma1 * normalise, product / sigma1 * normalise];
                let [s1, s2, s3] = d.singular_values;
                assert!(
                    (s1 - expected[0]).abs() < 1e-15,
                    "δ {delta}: {s1} vs {}",
                    expected[0]
                );
                assert!(
                    (s2 - expected[1]).abs() < 4e-16,
                    "δ {delta}: {s2:e} vs {:e}",
                    expected[1]
                );
                assert!(s3 < 4e-16, "δ {delta}: {s3:e}");
            }
        }
    }

    #[test]
    fn fast_and_general_paths_agree() {
        let mut rng = rng(9);
        let mut fast_count = 0;
        let total = 6000;
        for i in 0..total {
            let sigma: f64 = [0.0, 1e-6, 1e-3, 3e-2, 0.1, 0.3][i % 6];
            let noise = Normal::new(0.0, sigma.max(1e-300)).unwrap();
            let g = essential_from_motion(&random_unit(&mut rng), &random_rotation(&mut rng))
                + Matrix3::from_fn(|_, _| {
                    if sigma > 0.0 {
                        noise.sample(&mut rng)
                    } else {
                        0.0
                    }
                });
            let work = g * (SQRT_2 / g.norm());
            let general = general_resolution(&work);
            let Some(fast) = fast_resolution(&work, &(work * work.transpose())) else {
                assert!(sigma >= 0.1, "fast path refused σ = {sigma}");
                continue;
            };
            fast_count += 1;
            assert!(fast.h.cross(&general.h).norm() < 1e-12);
            assert!(max_abs(&(fast.r_tilde - general.r_tilde)) < 1e-12);
            // eq 34 (tr(R̃ᵀG) → max) gives the same rotation as eq 37
            assert!(max_abs(&(fast.r_tilde - nearest_rotation(&work))) < 1e-12);
            assert_proper_rotation(&fast.r_tilde, 1e-14);
            for (a, b) in fast.singular_values.iter().zip(&general.singular_values) {
                assert!((a - b).abs() < 1e-12, "{a} vs {b}");
            }
        }
        assert!(fast_count > total * 5 / 6, "{fast_count}");
    }

    /// A random motion and a scene of `n` points in front of both cameras and `behind` points in
    /// front of one camera only (alternately behind the second and the first); returns
    /// (h, R, (points, points_prime)).
    /// Motions whose cameras see (almost) nothing in common are drawn again.
    fn scene(rng: &mut ChaCha8Rng, n: usize, behind: usize) -> (Vector3<f64>, Matrix3<f64>, Scene) {
        loop {
            let h = random_unit(rng);
            let r = random_rotation(rng);
            if let Some(points) = scene_for(rng, &h, &r, n, behind) {
                return (h, r, points);
            }
        }
    }

    type Scene = (Vec<[f64; 2]>, Vec<[f64; 2]>);

    fn scene_for(
        rng: &mut ChaCha8Rng,
        h: &Vector3<f64>,
        r: &Matrix3<f64>,
        n: usize,
        behind: usize,
    ) -> Option<Scene> {
        let mut points = Vec::new();
        let mut points_prime = Vec::new();
        for _ in 0..200 * (n + behind) {
            if points.len() == n + behind {
                return Some((points, points_prime));
            }
            // in front of both, then alternately behind the second and behind the first camera
            let (front, front_prime) = match points.len() {
                k if k < n => (true, true),
                k => ((k - n).is_multiple_of(2), !(k - n).is_multiple_of(2)),
            };
            // any direction from between the cameras: works however the cameras face
            let x = 0.5 * h + random_unit(rng) * rng.random_range(1.0..10.0);
            let x_prime = r.transpose() * (x - h); // X = h + R X′  [Kanatani94 §IV]
            let depth_ok = |z: f64, in_front: bool| if in_front { z > 0.2 } else { z < -0.2 };
            if depth_ok(x.z, front) && depth_ok(x_prime.z, front_prime) {
                points.push([x.x / x.z, x.y / x.z]);
                points_prime.push([x_prime.x / x_prime.z, x_prime.y / x_prime.z]);
            }
        }
        None
    }

    #[test]
    fn synthetic_scenes_select_the_true_motion() {
        let mut rng = rng(10);
        for i in 0..2000 {
            let factor: f64 = if i % 2 == 0 { 3.0 } else { -0.2 };
            let n = 1 + i % 30;
            let (h, r, (p, q)) = scene(&mut rng, n, 0);
            let g = essential_from_motion(&h, &r) * factor;
            let d = decompose_essential(&g, &EssentialOptions::default(), Some((&p, &q))).unwrap();
            let selected = d.selected.unwrap();
            assert!(motion_error(&selected.motion, &h, &r) < 1e-12);
            assert_eq!(selected.points_in_front, n);
            assert_eq!(selected.sign, if factor > 0.0 { 1 } else { -1 });
            // the selected motion decomposes sign × G
            let back =
                essential_from_motion(&selected.motion.translation, &selected.motion.rotation);
            let work = g * (SQRT_2 / g.norm());
            assert!(max_abs(&(back - work * f64::from(selected.sign))) < 1e-12);
        }
    }

    #[test]
    fn points_behind_one_camera_do_not_change_the_selection() {
        let mut rng = rng(11);
        let noise = Normal::new(0.0, 1e-3).unwrap();
        let mut all_in_front = 0;
        for i in 0..1000 {
            // 30 points in front of both cameras, 4 behind the second and 4 behind the first
            let (h, r, (p, q)) = scene(&mut rng, 30, 8);
            let exact = essential_from_motion(&h, &r);
            let noisy = i % 2 == 1;
            let g = if noisy {
                exact + Matrix3::from_fn(|_, _| noise.sample(&mut rng))
            } else {
                exact
            };
            let c = validate_correspondences(&p, &q).unwrap();
            let d =
                decompose_essential_validated(&g, &EssentialOptions::default(), Some(&c)).unwrap();
            let selected = d.selected.unwrap();
            assert_eq!(selected.sign, 1);
            if noisy {
                assert!(vector_angle(&selected.motion.translation, &h) < 1e-2);
                assert!(angle_between(&selected.motion.rotation, &r) < 1e-2);
                assert!((27..=30).contains(&selected.points_in_front));
                all_in_front += usize::from(selected.points_in_front == 30);
            } else {
                assert!(motion_error(&selected.motion, &h, &r) < 1e-12);
                assert_eq!(selected.points_in_front, 30);
            }
        }
        assert!(all_in_front >= 475, "{all_in_front} of 500 noisy scenes");
    }

    #[test]
    fn points_without_parallax_count_for_no_candidate() {
        let h = Vector3::new(0.0, 0.0, 1.0);
        let r = Matrix3::identity();
        let g = essential_from_motion(&h, &r);
        // a point on the baseline is seen along h in both views: no depth can be told
        let p = [[0.0, 0.0], [0.0, 0.0]];
        let d = decompose_essential(&g, &EssentialOptions::default(), Some((&p, &p))).unwrap();
        let selected = d.selected.unwrap();
        assert_eq!(selected.points_in_front, 0);
        // ties go to the canonical first solution of G
        assert_eq!(selected.motion, d.solutions[0]);
        assert_eq!(selected.sign, 1);
    }

    #[test]
    fn tolerance_decides_decomposability() {
        let mut rng = rng(12);
        let g = essential_from_motion(&random_unit(&mut rng), &random_rotation(&mut rng))
            + Matrix3::from_fn(|_, _| 1e-9 * rng.random_range(-1.0..1.0));
        let loose = decompose_essential(&g, &EssentialOptions::default(), None).unwrap();
        assert!(loose.decomposable);
        let strict = EssentialOptions {
            tolerance: 1e-12,
            ..EssentialOptions::default()
        };
        assert!(!decompose_essential(&g, &strict, None).unwrap().decomposable);
    }

    #[test]
    fn essential_from_motion_satisfies_the_epipolar_constraint() {
        let mut rng = rng(13);
        for _ in 0..200 {
            let (h, r, (p, q)) = scene(&mut rng, 10, 0);
            let g = essential_from_motion(&(h * rng.random_range(0.1..5.0)), &r);
            for (a, b) in p.iter().zip(&q) {
                let x = Vector3::new(a[0], a[1], 1.0);
                let x_prime = Vector3::new(b[0], b[1], 1.0);
                assert!(x.dot(&(g * x_prime)).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn every_error_names_its_input_and_element() {
        use EssentialField::{Matrix, Points, PointsPrime, Tolerance};
        let options = EssentialOptions::default();
        let g = essential_from_motion(&Vector3::x(), &Matrix3::identity());
        let mut bad = g;
        bad[(1, 2)] = f64::NAN;
        bad[(2, 0)] = f64::INFINITY;
        let (two, one) = ([[0.0, 0.0], [1.0, 1.0]], [[0.0, 0.0]]);
        let nan = [[0.0, 0.0], [2.0, f64::NEG_INFINITY]];
        let empty: [[f64; 2]; 0] = [];
        let negative = EssentialOptions {
            tolerance: -1e-6,
            ..options
        };
        let cases = [
            (
                decompose_essential(&Matrix3::zeros(), &options, None),
                EssentialError::ZeroMatrix,
                at(Matrix, &[]),
                "matrix is the zero matrix, which has no decomposition",
            ),
            (
                decompose_essential(&bad, &options, None),
                EssentialError::NonFiniteEntry { row: 1, col: 2 },
                at(Matrix, &[1, 2]),
                "matrix entry (1, 2) is not a finite number",
            ),
            (
                decompose_essential(&g, &options, Some((&two, &one))),
                EssentialError::LengthMismatch {
                    index: 1,
                    points: 2,
                    points_prime: 1,
                },
                at(PointsPrime, &[1]),
                "points has 2 entries but points_prime has 1: correspondences must pair up",
            ),
            (
                decompose_essential(&g, &options, Some((&empty, &empty))),
                EssentialError::NoPoints,
                at(Points, &[]),
                "at least one correspondence is needed",
            ),
            (
                decompose_essential(&g, &negative, None),
                EssentialError::InvalidTolerance { value: -1e-6 },
                at(Tolerance, &[]),
                "tolerance must be finite and non-negative, got -0.000001",
            ),
        ];
        for (got, want, location, message) in cases {
            let got = got.unwrap_err();
            assert_eq!(got, want);
            assert_eq!(got.location(), location, "{got:?}");
            assert_eq!(got.to_string(), message);
        }
        // A non-finite coordinate in either list, the first list checked first.
        for (field, points, points_prime) in [(PointsPrime, &two, &nan), (Points, &nan, &nan)] {
            let got = decompose_essential(&g, &options, Some((points, points_prime))).unwrap_err();
            let want = EssentialError::NonFinitePoint {
                field,
                index: 1,
                coordinate: 1,
            };
            assert_eq!(got, want);
            assert_eq!(got.location(), at(field, &[1, 1]));
            assert_eq!(
                got.to_string(),
                format!("{field}[1] coordinate 1 is not a finite number")
            );
        }
        for tolerance in [f64::NAN, f64::INFINITY] {
            let options = EssentialOptions {
                tolerance,
                ..options
            };
            let err = decompose_essential(&g, &options, None).unwrap_err();
            assert!(matches!(err, EssentialError::InvalidTolerance { .. }));
        }
    }
}

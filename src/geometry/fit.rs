//! Weighted rotation fitting over proper rotations (Kanatani 1994 §II), with translation,
//! Umeyama's scale and the first-order covariance of the fitted rotation (Kanatani 1994 §V).
//!
//! Kanatani's Problem 1 (eq 1) asks for the rotation that best maps the vectors m′α onto mα;
//! expanding the sum (eq 2) reduces it to Problem 2 (eq 4) on the correlation matrix K (eq 3):
//!
//! ```text
//! Σα Wα ‖mα − R m′α‖² → min      ⟺      tr(Rᵀ K) → max,     K = Σα Wα mα m′αᵀ
//! ```
//!
//! Here mα is the *target* and m′α the *source*: R maps source onto target. Problem 2 is
//! solved over proper rotations (det R = +1) by three independent methods, selected by
//! [`FitMethod`]:
//!
//! | method | paper | computation |
//! |---|---|---|
//! | [`FitMethod::Svd`] | Theorem 1, eq 13 | K = V Λ Uᵀ, R = V diag(1, 1, det(VUᵀ)) Uᵀ |
//! | [`FitMethod::Polar`] | Theorem 2, eqs 15–16 | K = V S, S = (KᵀK)^½, R = V (I − 2 u_m u_mᵀ) if det V = −1 |
//! | [`FitMethod::Quaternion`] | Theorem 3, eqs 18–19 (Horn) | unit eigenvector of K̂ for its largest eigenvalue |
//!
//! Symbols follow the paper: in K = V Λ Uᵀ the columns vᵢ of V live in the target frame and
//! the columns uᵢ of U in the source frame; σ₁ ≥ σ₂ ≥ σ₃ ≥ 0 are the singular values.
//!
//! [`fit_points`] adds what the paper leaves to the reader: weighted centroids for the
//! translation (§II, first paragraph), Umeyama's (1991) weighted similarity scale, the rms
//! residual, and a covariance V\[R\] of the small rotation Δl (R′ = R + Δl × R, eq 49) that
//! extends Lemma 3 / Theorem 5 (eqs 55–64) from three frame vectors to N weighted points
//! (see [`fit_points`] for the derivation).
//!
//! Numerics. The decompositions are written here for fixed 3×3 / 4×4 sizes: a one-sided
//! (Hestenes) Jacobi SVD of K, and cyclic Jacobi eigen-decompositions of KᵀK (polar) and K̂
//! (quaternion). Jacobi iterations always return an orthogonal basis, terminate after a
//! bounded number of sweeps, and are accurate to round-off for these sizes. The polar result
//! gets a guarded Newton polish on SO(3) (squaring K into KᵀK squares its conditioning), so
//! the three methods agree to the conditioning of the problem itself. Inputs are
//! rescaled (by powers of two for point data, so exactly) before any product is formed, so
//! finite inputs of any magnitude never overflow into NaN; point data of ordinary magnitude,
//! for which that rescaling would change nothing, skip it.
//!
//! [`fit_points`] reads the points twice: pass 1 sums K and the norms about the first point
//! and moves them exactly onto the weighted centroids (Chan, Golub & LeVeque's shifted-data
//! algorithm, 1983: as accurate as centring on the centroids, which it falls back to when
//! the first point lies far outside the cloud); pass 2 evaluates the residuals.
// Indexing here is over fixed-size 3×3 / 4×4 arrays and constant tables with loop counters and
// internal indices, never with request data (which reaches this module as typed fixed-size
// values): the crate-wide `indexing_slicing` lint is relaxed for this module only.
#![allow(clippy::indexing_slicing)]

use nalgebra::{Matrix3, Matrix4, Rotation3, SMatrix, SVector, Vector3};
use std::fmt;

/// Relative rank tolerance: σᵢ counts towards the rank when σᵢ > `RANK_RTOL`·σ₁.
///
/// Singular values of exactly degenerate data (collinear or coplanar points) come out of
/// floating point as 1e-16…1e-13·σ₁ (input rounding of non-representable coordinates,
/// centring, summation over up to 10⁶ points grows like √N·ε). 1e-10 sits three orders of
/// magnitude above that and far below any geometry a caller means: a spread of 1e-10 of the
/// main spread fixes the rotation about the line no better than round-off does. The same
/// tolerance decides whether σ₂ > σ₃ is a simple root in Theorem 1's uniqueness condition.
pub const RANK_RTOL: f64 = 1e-10;

/// Round-off floor factor for point data, in units of the data's own magnitude.
///
/// Centring a coordinate of magnitude |m| errs by a few ε·|m|; the error this puts into K is
/// bounded (Cauchy–Schwarz) by ε·(‖m‖_W ‖m̄′‖_W + ‖m̄‖_W ‖m′‖_W), with ‖x‖_W² = Σ W‖x‖², raw
/// (uncentred) and centred (bar) norms. A singular value below 64 times that bound cannot be
/// told apart from round-off, whatever σ₁ is (this is what makes coincident points rank 0).
/// The same factor decides when a spread is zero for the scale fit.
const ROUNDOFF_FLOOR: f64 = 64.0 * f64::EPSILON;

/// A matrix with max |MᵀM − I| at most this and det M > 0 is returned unchanged by
/// [`nearest_rotation`]: rotations built from unit quaternions or parsed from 17-digit JSON
/// are orthonormal to ≤ 6ε, and the projection would move them by less than its own
/// round-off (≈ 1e-15).
const ROTATION_EXACT_TOL: f64 = 16.0 * f64::EPSILON;

/// Bound on Jacobi sweeps. A 3×3 or 4×4 Jacobi converges quadratically, in 4–7 sweeps to
/// machine precision; the bound only guarantees termination (the basis stays orthogonal).
const JACOBI_MAX_SWEEPS: usize = 32;

/// One-sided Jacobi: columns p, q count as orthogonal when |b_p·b_q| ≤ this·‖b_p‖‖b_q‖
/// (LAPACK's dgesvj uses √m·ε; 4ε avoids chasing the last bit of rounding).
const JACOBI_ORTH_TOL: f64 = 4.0 * f64::EPSILON;

/// Above this |ζ| the Jacobi tangent is 1/(2ζ) to full precision, and ζ² would overflow.
const JACOBI_LARGE_ZETA: f64 = 1e150;

/// [`column_rotation`]: from |ζ| = 2^13 on (|u| ≤ 2^−14) the small-rotation series is exact.
const SMALL_ROTATION_ZETA: f64 = 8192.0;

/// [`column_rotation`]: d² + g² is formed only inside [2^−970, 2^970], far from subnormals
/// and overflow (in [`solve`]'s scaled units it is at most ≈ 2^11).
const COLUMN_ROTATION_RANGE: (f64, f64) = (1.0e-292, 1.0e292);

/// [`newton_polish`]: iterations (quadratic convergence: from the ε·σ₁²/σ₂² error of the
/// eigen route, 1–3 steps reach round-off while σ₂/σ₁ ≳ 1e-7).
const NEWTON_MAX_ITERATIONS: usize = 6;

/// [`newton_polish`]: step halvings before a step is given up.
const NEWTON_MAX_HALVINGS: usize = 8;

/// [`newton_polish`]: a step this small (radians) is round-off; the iteration has converged.
const NEWTON_CONVERGED_STEP: f64 = 8.0 * f64::EPSILON;

/// [`newton_polish`]: tr(RᵀK) is evaluated with a rounding error of a few ε·‖K‖_F, so a step
/// that lowers it by less than this does not lower it.
const NEWTON_OBJECTIVE_SLACK: f64 = 8.0 * f64::EPSILON;

/// Minimal-rotation construction: the bisector of two unit vectors a, b is used directly
/// while ‖a + b‖ ≥ 1 (angle ≤ 120°, bisector well conditioned); beyond, the construction goes
/// through −a first.
const BISECTOR_MIN_NORM: f64 = 1.0;

/// Covariance symmetry: |Vᵢⱼ − Vⱼᵢ| ≤ this·max|V| is accepted as round-off of a symmetric
/// matrix (the symmetric part is used); the API's rotation-matrix tolerance has the same value.
const COVARIANCE_SYMMETRY_RTOL: f64 = 1e-6;

/// Covariance positive semi-definiteness: λ_min ≥ −this·‖V‖_F is accepted. Kanatani's own
/// V\[m₂\] (eq 66, printed to three decimals) has λ_min = −7e-5·λ_max and must pass; rounding
/// each entry by δ·max|V| moves the eigenvalues by at most 3δ·max|V|, so this accepts entries
/// rounded to about three significant digits of the largest, while a genuinely indefinite
/// covariance (λ_min of a few per cent of λ_max or worse) is rejected.
const COVARIANCE_PSD_RTOL: f64 = 1e-3;

/// The normal matrix L of the covariance is treated as singular when its smallest eigenvalue
/// is below this fraction of its largest (it is then not the first-order inverse of anything).
const NORMAL_MATRIX_RTOL: f64 = 1e-12;

/// Which of Kanatani's three procedures solves tr(RᵀK) → max.
///
/// All three return the same proper rotation when the solution is unique (agreement to
/// ≈ 1e-14 on well-conditioned problems).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum FitMethod {
    /// Singular value decomposition with the determinant correction [Kanatani94 Thm 1, eq 13].
    #[default]
    Svd,
    /// Polar decomposition K = V S with the correction of [Kanatani94 Thm 2, eq 16].
    Polar,
    /// Horn's unit quaternion: top eigenvector of the 4×4 matrix K̂ [Kanatani94 Thm 3, eq 19].
    Quaternion,
}

impl FitMethod {
    /// The three methods, in the order of the paper.
    pub const ALL: [FitMethod; 3] = [FitMethod::Svd, FitMethod::Polar, FitMethod::Quaternion];

    /// The request spelling of the method (`"svd"`, `"polar"`, `"quaternion"`).
    pub fn name(self) -> &'static str {
        match self {
            FitMethod::Svd => "svd",
            FitMethod::Polar => "polar",
            FitMethod::Quaternion => "quaternion",
        }
    }
}

/// Why the maximiser of tr(RᵀK) is not unique (Theorem 1's condition fails).
///
/// In every case the fit still carries one optimal rotation R; the variant says which others
/// are equally optimal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NonUnique {
    /// rank K = 0 (K = O, e.g. coincident points): every rotation attains the maximum 0.
    /// The fit returns the identity.
    AnyRotation,
    /// rank K = 1 (collinear points): every rotation Rot(n, θ)·R attains the maximum σ₁, where
    /// n is the line direction in the target frame (v₁, unit, sign chosen so that its
    /// largest-magnitude component is positive). The fit returns the smallest rotation taking
    /// the source line direction u₁ onto n.
    AnyRotationAbout(Vector3<f64>),
    /// rank K = 3, det(VUᵀ) = −1 and σ₂ = σ₃ (within [`RANK_RTOL`]): the reflection of
    /// Lemma 2 may be taken about any axis in the (v₂, v₃) plane, so every Rot(n, θ)·R with
    /// n = v₁ (target frame, sign as above) is optimal.
    ReflectionAbout(Vector3<f64>),
}

/// The solution of Problem 2 (tr(RᵀK) → max over proper rotations) and its diagnostics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotationFit {
    /// The optimal proper rotation (det = +1), mapping source onto target.
    pub rotation: Matrix3<f64>,
    /// Singular values σ₁ ≥ σ₂ ≥ σ₃ ≥ 0 of K (eq 12).
    pub singular_values: [f64; 3],
    /// Numerical rank of K: the number of σᵢ above max([`RANK_RTOL`]·σ₁, round-off floor).
    pub rank: usize,
    /// Theorem 1's uniqueness condition: rank K > 1 and det(VUᵀ) = 1, or rank K > 1 and σ₂ > σ₃.
    pub unique: bool,
    /// Why the solution is not unique; `None` exactly when `unique`.
    pub non_unique: Option<NonUnique>,
    /// True when the unconstrained (orthogonal) optimum VUᵀ was improper, det(VUᵀ) = −1 with
    /// rank K = 3, and Theorem 1's correction was applied (e.g. a mirrored target).
    pub reflection_corrected: bool,
}

/// Noise model of the target points, for the covariance of the fitted rotation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PointNoise<'a> {
    /// `noise_sigma`: every target point has covariance σ²I (σ in target units).
    Isotropic(f64),
    /// `covariances`: one symmetric PSD 3×3 covariance V\[mα\] per target point.
    Covariances(&'a [Matrix3<f64>]),
}

/// A weighted point (or vector) fitting problem: Σ Wα ‖targetα − (s R sourceα + t)‖² → min.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointProblem<'a> {
    /// Points m′α to be mapped (Kanatani's m′α).
    pub source: &'a [Vector3<f64>],
    /// Points mα they are mapped onto (Kanatani's mα).
    pub target: &'a [Vector3<f64>],
    /// Weights Wα ≥ 0, one per point, not all zero; `None` means all 1.
    pub weights: Option<&'a [f64]>,
    /// Fit a translation t (from weighted centroids); `false` fits vectors, t = 0.
    pub translation: bool,
    /// Fit a scale s (Umeyama 1991); `false` keeps s = 1.
    pub scale: bool,
    /// Which procedure solves the rotation.
    pub method: FitMethod,
    /// Target-point noise; when given, the result carries the rotation's covariance.
    pub noise: Option<PointNoise<'a>>,
}

impl<'a> PointProblem<'a> {
    /// An unweighted rigid fit (translation on, scale off, SVD, no noise) of `source` onto
    /// `target`; set the public fields to change any of that.
    pub fn new(source: &'a [Vector3<f64>], target: &'a [Vector3<f64>]) -> Self {
        PointProblem {
            source,
            target,
            weights: None,
            translation: true,
            scale: false,
            method: FitMethod::Svd,
            noise: None,
        }
    }
}

/// The result of [`fit_points`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointFit {
    /// The rotation and the diagnostics of K = Σ Wα m̄α m̄′αᵀ (eq 3, weights as given, points
    /// centred when `translation` is on).
    pub fit: RotationFit,
    /// t = m̄ − s R m̄′ (weighted centroids); zero without `translation`.
    pub translation: Vector3<f64>,
    /// s = tr(RᵀK) / Σ Wα ‖m̄′α‖² (Umeyama); 1 without `scale`. It is 0 when K = O (target
    /// uncorrelated with source: the least-squares similarity collapses onto the centroid).
    pub scale: f64,
    /// √(Σ Wα ‖mα − s R m′α − t‖² / Σ Wα), from the residuals themselves.
    pub rmsd: f64,
    /// V\[R\] = E[Δl Δlᵀ] in rad² (R′ = R + Δl × R, eq 49), when noise was given and the fit is
    /// unique; `None` otherwise (for rank K ≤ 1 the rotation about the line is not
    /// determined at all, so the normal matrix is singular and no finite covariance exists).
    pub covariance: Option<Matrix3<f64>>,
    /// √tr V\[R\], the rms angle of the error rotation in radians, with `covariance`.
    pub rms_angle: Option<f64>,
}

/// What is wrong with a covariance matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CovarianceDefect {
    /// An entry is NaN or infinite.
    NonFinite,
    /// |Vᵢⱼ − Vⱼᵢ| exceeds the relative symmetry tolerance.
    NotSymmetric,
    /// An eigenvalue is negative beyond the relative tolerance.
    NotPositiveSemidefinite,
}

/// Invalid input to [`fit_points`] or [`try_fit_correlation`].
///
/// Every variant names the request field it is about ([`FitError::field`]) and, where it is
/// about one element, its index ([`FitError::index`]); [`FitError::pointer`] joins them into
/// a JSON-pointer suffix such as `/weights/7`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FitError {
    /// Fewer points than the fit needs: at least 1 without translation, at least 2 with
    /// translation (one centred point carries no direction). Scale needs no extra point.
    TooFewPoints {
        /// Always `"source"`.
        field: &'static str,
        /// Points given.
        found: usize,
        /// Points needed.
        needed: usize,
    },
    /// A list does not have one entry per source point.
    LengthMismatch {
        /// `"target"`, `"weights"` or `"covariances"`.
        field: &'static str,
        /// Its length.
        found: usize,
        /// The number of source points.
        expected: usize,
    },
    /// A point coordinate is NaN or infinite.
    NonFinitePoint {
        /// `"source"` or `"target"`.
        field: &'static str,
        /// Point index.
        index: usize,
        /// Coordinate (0 = x, 1 = y, 2 = z).
        component: usize,
    },
    /// A weight is negative.
    NegativeWeight {
        /// Weight index.
        index: usize,
        /// The weight.
        value: f64,
    },
    /// A weight is NaN or infinite.
    NonFiniteWeight {
        /// Weight index.
        index: usize,
    },
    /// Every weight is zero.
    AllWeightsZero,
    /// `scale` was asked but the source points have no spread (nothing to scale), or the
    /// target points have none (the scale would be 0).
    ZeroSpread {
        /// `"source"` or `"target"`.
        field: &'static str,
    },
    /// A covariance is non-finite, not symmetric or not PSD (relative tolerances).
    InvalidCovariance {
        /// Covariance index (= target point index).
        index: usize,
        /// What is wrong with it.
        defect: CovarianceDefect,
    },
    /// `noise_sigma` is negative or not finite.
    InvalidNoiseSigma {
        /// The value given.
        value: f64,
    },
    /// An entry of a correlation matrix is NaN or infinite.
    NonFiniteCorrelation {
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        column: usize,
    },
}

impl FitError {
    /// The request field the error is about (names as in the HTTP contract).
    pub fn field(&self) -> &'static str {
        match *self {
            FitError::TooFewPoints { field, .. }
            | FitError::LengthMismatch { field, .. }
            | FitError::NonFinitePoint { field, .. }
            | FitError::ZeroSpread { field } => field,
            FitError::NegativeWeight { .. }
            | FitError::NonFiniteWeight { .. }
            | FitError::AllWeightsZero => "weights",
            FitError::InvalidCovariance { .. } => "covariances",
            FitError::InvalidNoiseSigma { .. } => "noise_sigma",
            FitError::NonFiniteCorrelation { .. } => "correlation",
        }
    }

    /// The index of the offending element within [`FitError::field`], if the error is about
    /// one element (for a correlation entry: its row).
    pub fn index(&self) -> Option<usize> {
        match *self {
            FitError::NonFinitePoint { index, .. }
            | FitError::NegativeWeight { index, .. }
            | FitError::NonFiniteWeight { index }
            | FitError::InvalidCovariance { index, .. } => Some(index),
            FitError::NonFiniteCorrelation { row, .. } => Some(row),
            FitError::TooFewPoints { .. }
            | FitError::LengthMismatch { .. }
            | FitError::AllWeightsZero
            | FitError::ZeroSpread { .. }
            | FitError::InvalidNoiseSigma { .. } => None,
        }
    }

    /// JSON-pointer suffix of the offending value within one problem, e.g. `/source/3/1`,
    /// `/weights/7`, `/correlation/0/2`, `/noise_sigma`.
    pub fn pointer(&self) -> String {
        match *self {
            FitError::NonFinitePoint {
                field,
                index,
                component,
            } => format!("/{field}/{index}/{component}"),
            FitError::NonFiniteCorrelation { row, column } => {
                format!("/correlation/{row}/{column}")
            }
            _ => match self.index() {
                Some(index) => format!("/{}/{index}", self.field()),
                None => format!("/{}", self.field()),
            },
        }
    }
}

impl fmt::Display for FitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            FitError::TooFewPoints { found, needed, .. } => write!(
                f,
                "{found} point(s) given, the fit needs at least {needed} \
                 (1 without translation, 2 with translation)"
            ),
            FitError::LengthMismatch {
                field,
                found,
                expected,
            } => write!(
                f,
                "`{field}` has {found} entries, expected one per source point ({expected})"
            ),
            FitError::NonFinitePoint {
                field,
                index,
                component,
            } => write!(
                f,
                "{field} point {index} has a non-finite coordinate {component}"
            ),
            FitError::NegativeWeight { index, value } => {
                write!(f, "weight {index} is negative ({value})")
            }
            FitError::NonFiniteWeight { index } => write!(f, "weight {index} is not finite"),
            FitError::AllWeightsZero => write!(f, "all weights are zero"),
            FitError::ZeroSpread { field } => write!(
                f,
                "scale asked but the {field} points have no spread about their centroid"
            ),
            FitError::InvalidCovariance { index, defect } => {
                let what = match defect {
                    CovarianceDefect::NonFinite => "has a non-finite entry",
                    CovarianceDefect::NotSymmetric => "is not symmetric",
                    CovarianceDefect::NotPositiveSemidefinite => "is not positive semi-definite",
                };
                write!(f, "covariance {index} {what}")
            }
            FitError::InvalidNoiseSigma { value } => {
                write!(f, "noise_sigma must be finite and ≥ 0, got {value}")
            }
            FitError::NonFiniteCorrelation { row, column } => {
                write!(f, "correlation entry ({row}, {column}) is not finite")
            }
        }
    }
}

impl std::error::Error for FitError {}

/// The proper rotation nearest to `m` in the Frobenius norm, i.e. the maximiser of tr(Rᵀm):
/// Theorem 1 with K = m [Kanatani94 Thm 1, eq 13].
///
/// ```text
/// m = V Λ Uᵀ,   R = V diag(1, 1, det(VUᵀ)) Uᵀ
/// ```
///
/// - A matrix that already is a rotation (max |mᵀm − I| ≤ 16ε, det > 0) is returned unchanged.
/// - Rank-2 inputs (e.g. an essential matrix \[h\]×R) give the unique maximiser; rank-1 inputs
///   the smallest rotation taking u₁ onto v₁; the zero matrix gives the identity. The result
///   always has det = +1 and is finite for every finite `m`, whatever its magnitude.
/// - A matrix with a NaN or infinite entry gives an all-NaN matrix (use
///   [`try_fit_correlation`] to get an error instead).
pub fn nearest_rotation(m: &Matrix3<f64>) -> Matrix3<f64> {
    if m.iter().all(|x| x.is_finite())
        && (m.transpose() * m - Matrix3::identity()).amax() <= ROTATION_EXACT_TOL
        && m.determinant() > 0.0
    {
        return *m;
    }
    fit_correlation(m, FitMethod::Svd).rotation
}

/// Solves Problem 2: the proper rotation R maximising tr(RᵀK) [Kanatani94 eq 4], by `method`.
///
/// The singular values, rank, uniqueness and reflection flag come from the SVD of K for every
/// method (they are properties of K, not of the procedure). When rank K ≤ 1 all methods
/// return the same canonical optimum (see [`NonUnique`]). Rank is decided relative to σ₁
/// ([`RANK_RTOL`]); K = O is rank 0.
///
/// K must be finite: with a NaN or infinite entry the rotation and singular values are NaN,
/// rank 0 and `unique` false. [`try_fit_correlation`] reports that as an error instead.
pub fn fit_correlation(k: &Matrix3<f64>, method: FitMethod) -> RotationFit {
    solve(k, method, 0.0)
}

/// [`fit_correlation`] for a K read from a request: a non-finite entry is an error.
///
/// # Errors
///
/// [`FitError::NonFiniteCorrelation`] naming the first (row-major) NaN or infinite entry.
pub fn try_fit_correlation(k: &Matrix3<f64>, method: FitMethod) -> Result<RotationFit, FitError> {
    for row in 0..3 {
        for column in 0..3 {
            if !k[(row, column)].is_finite() {
                return Err(FitError::NonFiniteCorrelation { row, column });
            }
        }
    }
    Ok(fit_correlation(k, method))
}

/// Fits R (and t, s when asked) minimising Σ Wα ‖targetα − (s R sourceα + t)‖².
///
/// ```text
/// centroids   m̄_c = Σ Wα mα / Σ Wα,  m̄′_c likewise          (0 without translation)
/// centred     m̄α = mα − m̄_c,  m̄′α = m′α − m̄′_c
/// K           = Σ Wα m̄α m̄′αᵀ                                 [Kanatani94 eq 3]
/// R           = argmax tr(RᵀK) over proper rotations          [Kanatani94 Thms 1–3]
/// s           = tr(RᵀK) / Σ Wα ‖m̄′α‖²                        [Umeyama91 eq 42]
/// t           = m̄_c − s R m̄′_c                                [Umeyama91 eq 41]
/// rmsd        = √(Σ Wα ‖m̄α − s R m̄′α‖² / Σ Wα)
/// ```
///
/// Kanatani's mα is the target and m′α the source. The residuals are evaluated point by point
/// (not as λ₀ − 2tr(RᵀK) + …, which cancels catastrophically for good fits).
///
/// # Covariance of the rotation
///
/// With noise on the target points, mα = s R m′α + t + εα, E[εα εαᵀ] = V\[mα\] (σ²I for
/// [`PointNoise::Isotropic`]), independent, source exact, the fitted rotation is perturbed as
/// R′ = (I + \[Δl\]×) R [Kanatani94 eq 49]. Extending Lemma 3 to N points, Gauss–Newton
/// linearisation of the objective in Δl around the fit gives
///
/// ```text
/// rα    = s R m̄′α                      (fitted, centred source)
/// J(Δl) = Σ Wα ‖ε̄α − Δl × rα‖²,        ε̄α = εα − Σβ Wβ εβ / Σ W
/// ∂J/∂Δl = 0:   L Δl = Σ Wα rα × ε̄α,   L = Σ Wα (‖rα‖² I − rα rαᵀ)   [Kanatani94 eqs 59–60]
/// centring:     Σ Wα rα × ε̄α = Σ Wα rα × εα − (Σ Wα rα) × ε̄ = Σ Wα rα × εα, as Σ Wα rα = 0
/// V[R] = E[Δl Δlᵀ] = L⁻¹ (Σ Wα² [rα]× V[mα] [rα]×ᵀ) L⁻¹              [Kanatani94 eq 64]
/// ```
///
/// The scale and translation perturbations decouple from Δl to first order (rα·(Δl × rα) = 0
/// and Σ Wα rα = 0), so V\[R\] is the same with or without them. For three unit frame vectors
/// (m′ᵢ = eᵢ, s = 1, Σ W = 1) L = Σ (1 − Wᵢ) rᵢrᵢᵀ (eq 61) and this is eq 64 exactly. The
/// formula is first order: valid while the residuals are at the noise level (not, e.g., for a
/// reflection-corrected fit of a mirrored target). It is `None` unless the fit is unique.
///
/// # Errors
///
/// [`FitError::TooFewPoints`] (none, or one with translation), [`FitError::LengthMismatch`]
/// (target, weights, covariances), [`FitError::NonFinitePoint`], [`FitError::NegativeWeight`],
/// [`FitError::NonFiniteWeight`], [`FitError::AllWeightsZero`], [`FitError::ZeroSpread`]
/// (with `scale` only), [`FitError::InvalidCovariance`], [`FitError::InvalidNoiseSigma`].
/// Elements are checked in index order; the first bad one is reported.
///
/// # Example
///
/// ```
/// use nalgebra::{Rotation3, Vector3};
/// use rotation_service::geometry::fit::{fit_points, FitMethod, PointProblem};
///
/// let r = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.3).into_inner();
/// let t = Vector3::new(1.0, -2.0, 0.5);
/// let source = [
///     Vector3::new(0.0, 0.0, 0.0),
///     Vector3::new(1.0, 0.0, 0.0),
///     Vector3::new(0.0, 2.0, 0.0),
///     Vector3::new(0.0, 0.0, 3.0),
/// ];
/// let target = source.map(|p| r * p + t);
///
/// let mut problem = PointProblem::new(&source, &target);
/// problem.method = FitMethod::Quaternion;
/// let fit = fit_points(&problem)?;
///
/// assert!((fit.fit.rotation - r).amax() < 1e-12);
/// assert!((fit.translation - t).amax() < 1e-12);
/// assert!(fit.fit.unique && fit.fit.rank == 3);
/// assert!(fit.rmsd < 1e-12);
/// # Ok::<(), rotation_service::geometry::fit::FitError>(())
/// ```
pub fn fit_points(problem: &PointProblem<'_>) -> Result<PointFit, FitError> {
    let covariances = check_shape(problem)?;
    match problem.weights {
        Some(weights) => fit_weighted(problem, weights, covariances),
        None => fit_weighted(problem, Unweighted, covariances),
    }
}

/// [`fit_points`] after the shape checks, compiled once per kind of [`Weights`].
///
/// Pass 1 runs in the caller's units and screens the data as it goes. When the screen passes
/// (every input finite, weights ≥ 0 and not all 0, magnitudes inside [`UNSCALED_BAND`], valid
/// covariances), the exact power-of-two rescaling would change no product and no sum beyond
/// round-off, so the fit proceeds with all exponents 0. Otherwise [`validate`] reports the
/// first bad element in index order or, for valid data of extreme magnitude, pass 1 is
/// repeated rescaled (x ↦ x·2^−e, max |x| ∈ [1, 2)).
#[inline]
fn fit_weighted<W: Weights>(
    problem: &PointProblem<'_>,
    weights: W,
    covariances: &[Matrix3<f64>],
) -> Result<PointFit, FitError> {
    let (moments, screen) = shifted_moments(problem, weights, Unscaled);
    if screen.passes(&moments) && covariances.iter().all(|c| check_covariance(c).is_ok()) {
        return fit_in_units(problem, weights, Unscaled, moments, Exponents::default());
    }
    let magnitudes = validate(problem)?;
    let exponents = Exponents {
        source: binary_exponent(magnitudes.source),
        target: binary_exponent(magnitudes.target),
        weight: binary_exponent(magnitudes.weight),
    };
    let scales = Scales {
        source: power_of_two(-exponents.source),
        target: power_of_two(-exponents.target),
        weight: power_of_two(-exponents.weight),
    };
    let (moments, _) = shifted_moments(problem, weights, scales);
    fit_in_units(problem, weights, scales, moments, exponents)
}

/// Pass 1 about the shift: the first point pair with translation, the origin without.
fn shifted_moments<W: Weights, S: Scaling>(
    problem: &PointProblem<'_>,
    weights: W,
    scaling: S,
) -> (Moments, Screen) {
    let (source, target) = (problem.source, problem.target);
    let shift = match (problem.translation, source.first(), target.first()) {
        (true, Some(s), Some(t)) => (scaling.source(s), scaling.target(t)),
        _ => (Vector3::zeros(), Vector3::zeros()),
    };
    moment_pass(source, target, weights, scaling, shift)
}

/// Everything after pass 1, in the working units of `scaling`: the moments moved onto the
/// weighted centroids (re-centred by a second pass when the shift was too far off), the
/// rotation and scale, pass 2 (residuals and covariance sums), and the results scaled back to
/// the caller's units. The inputs are valid here.
#[inline]
fn fit_in_units<W: Weights, S: Scaling>(
    problem: &PointProblem<'_>,
    weights: W,
    scaling: S,
    shifted: Moments,
    exponents: Exponents,
) -> Result<PointFit, FitError> {
    let PointProblem {
        source,
        target,
        translation,
        scale,
        method,
        noise,
        ..
    } = *problem;
    // 2^−e_target and its (exact) inverse.
    let (target_scale, target_unscale) = (
        power_of_two(-exponents.target),
        power_of_two(exponents.target),
    );
    let weight = shifted.weight;
    let (mut centroids, mut moments) = if translation {
        shifted.centred()
    } else {
        ((Vector3::zeros(), Vector3::zeros()), shifted)
    };
    // Raw (uncentred) norms Σ W ‖x‖² = Σ W ‖x̄‖² + Σ W ‖x̄_c‖²: sums of non-negative terms.
    let raw_norms = |moments: &Moments, (source_centroid, target_centroid): Centroids| {
        (
            moments.source + weight * source_centroid.norm_squared(),
            moments.target + weight * target_centroid.norm_squared(),
        )
    };
    // The round-off scale of K centred on the centroids, ‖m‖_W ‖m̄′‖_W + ‖m̄‖_W ‖m′‖_W (see
    // [`ROUNDOFF_FLOOR`]).
    let error_scale = |moments: &Moments, (source_raw, target_raw): (f64, f64)| {
        (target_raw * moments.source).sqrt() + (moments.target * source_raw).sqrt()
    };
    if translation
        && !(shifted.source <= SHIFT_MAX_RATIO * moments.source
            && shifted.target <= SHIFT_MAX_RATIO * moments.target)
    {
        // The shift is far from the centroid (an outlying first point): centre properly.
        (centroids, moments) = moment_pass(source, target, weights, scaling, centroids)
            .0
            .centred();
    }
    let raw = raw_norms(&moments, centroids);
    let (source_centroid, target_centroid) = centroids;
    let k = moments.k;
    if scale {
        let (source_raw, target_raw) = raw;
        if moments.source <= ROUNDOFF_FLOOR * ROUNDOFF_FLOOR * source_raw {
            return Err(FitError::ZeroSpread { field: "source" });
        }
        if moments.target <= ROUNDOFF_FLOOR * ROUNDOFF_FLOOR * target_raw {
            return Err(FitError::ZeroSpread { field: "target" });
        }
    }
    let floor = ROUNDOFF_FLOOR * error_scale(&moments, raw);

    let mut fit = solve(&k, method, floor);
    let rotation = fit.rotation;
    // In scaled units the scale is s_s = s · 2^(e_source − e_target).
    let scaled_scale = if scale {
        // [Umeyama91 eq 42]: s = tr(D Σ_xy) / σ_x², with tr(D Σ_xy) = tr(RᵀK) for the chosen R.
        (rotation.transpose() * k).trace() / moments.source
    } else {
        times_power_of_two(1.0, exponents.source - exponents.target)
    };
    let sr = scaled_scale * rotation;

    // Pass 2: residuals, and the covariance sums when noise is given.
    let (residual_sum, covariance) = if noise.is_some() && fit.unique {
        let (residual_sum, normal, middle) =
            covariance_pass(problem, weights, scaling, &sr, centroids, target_scale);
        (residual_sum, sandwich_inverse(&normal, &middle))
    } else {
        let residual_sum = residual_pass(source, target, weights, scaling, &sr, centroids);
        (residual_sum, None)
    };

    let k_exponent = exponents.weight + exponents.source + exponents.target;
    let (up, [s1, s2, s3]) = (PowerOfTwo::new(k_exponent), fit.singular_values);
    fit.singular_values = [up.times(s1), up.times(s2), up.times(s3)];
    let translation_vector = if translation {
        (target_centroid - sr * source_centroid) * target_unscale // [Umeyama91 eq 41]
    } else {
        Vector3::zeros()
    };
    Ok(PointFit {
        fit,
        translation: translation_vector,
        scale: if scale {
            times_power_of_two(scaled_scale, exponents.target - exponents.source)
        } else {
            1.0
        },
        rmsd: (residual_sum / weight).sqrt() * target_unscale,
        covariance,
        rms_angle: covariance.map(|c| c.trace().max(0.0).sqrt()),
    })
}

/// How many times the sums about the shift may exceed the centred ones, Σ W ‖m − c‖² against
/// Σ W ‖m − m̄_c‖² for source and target, before the moments are recomputed about the
/// centroids (see [`Moments::centred`]): moving them onto the centroids then cancels at most
/// this factor, so K and the norms keep the relative accuracy of centred sums to within a few
/// ulps. A first point inside the cloud is well within (2 on average; ≤ 4 for a uniform box).
const SHIFT_MAX_RATIO: f64 = 8.0;

/// The magnitudes for which the fit runs unscaled: max |x| of the source and of the target
/// coordinates, and the largest weight, in [2^−64, 2^64] ([`Screen::passes`] checks sufficient
/// conditions; everything else, including a point set that is all 0, is rescaled).
///
/// The terms of every sum the fit forms have at most three data factors (W·m·m′, W·‖m‖²;
/// six in the covariance's middle matrix), and at most two such sums are multiplied (the
/// floor). Over at most 2^58 points (slices of 24-byte points), every quantity then stays
/// below 2^(2·(3·65 + 60)) = 2^510 within the band, so nothing overflows; and as rescaling by
/// powers of two is exact unless something overflows or underflows, it could only change
/// terms that are subnormal here, i.e. more than 2^(1022 − 3·64) = 2^830 below the product of
/// the largest magnitudes. Outside the band the data are rescaled.
const UNSCALED_BAND: (f64, f64) = (
    1.0 / 18_446_744_073_709_551_616.0,
    18_446_744_073_709_551_616.0,
);

/// Binary exponents of the rescaling (all 0 for the unscaled fit).
#[derive(Debug, Default, Clone, Copy)]
struct Exponents {
    source: i32,
    target: i32,
    weight: i32,
}

/// The weights of a problem as a type, so that the unweighted loops carry no weight at all.
trait Weights: Copy {
    /// Every weight is 1.
    const UNIT: bool;
    /// The weights one by one (validated: one per point).
    fn each(self) -> impl Iterator<Item = f64>;
}

/// Every weight 1 (`weights: None`).
#[derive(Debug, Clone, Copy)]
struct Unweighted;

impl Weights for Unweighted {
    const UNIT: bool = true;
    #[inline]
    fn each(self) -> impl Iterator<Item = f64> {
        std::iter::repeat(1.0)
    }
}

impl Weights for &[f64] {
    const UNIT: bool = false;
    #[inline]
    fn each(self) -> impl Iterator<Item = f64> {
        self.iter().copied()
    }
}

/// The units the passes compute in: the caller's, or rescaled by powers of two.
trait Scaling: Copy {
    fn weight(self, w: f64) -> f64;
    fn source(self, s: &Vector3<f64>) -> Vector3<f64>;
    fn target(self, t: &Vector3<f64>) -> Vector3<f64>;
}

/// The caller's units (the screened fast path).
#[derive(Debug, Clone, Copy)]
struct Unscaled;

impl Scaling for Unscaled {
    #[inline(always)]
    fn weight(self, w: f64) -> f64 {
        w
    }
    #[inline(always)]
    fn source(self, s: &Vector3<f64>) -> Vector3<f64> {
        *s
    }
    #[inline(always)]
    fn target(self, t: &Vector3<f64>) -> Vector3<f64> {
        *t
    }
}

/// Multiplication by 2^−e per input (exact).
#[derive(Debug, Clone, Copy)]
struct Scales {
    source: f64,
    target: f64,
    weight: f64,
}

impl Scaling for Scales {
    #[inline(always)]
    fn weight(self, w: f64) -> f64 {
        w * self.weight
    }
    #[inline(always)]
    fn source(self, s: &Vector3<f64>) -> Vector3<f64> {
        s * self.source
    }
    #[inline(always)]
    fn target(self, t: &Vector3<f64>) -> Vector3<f64> {
        t * self.target
    }
}

/// One pass over the points: accumulates one point pair (working units).
trait PointPass {
    fn step(&mut self, s: Vector3<f64>, t: Vector3<f64>, w: f64);
}

/// Runs `pass` over every point pair (source, target, weight) in working units.
#[inline(always)]
fn run_pass<P: PointPass, W: Weights, S: Scaling>(
    pass: &mut P,
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
    weights: W,
    scaling: S,
) {
    for ((s, t), w) in source.iter().zip(target).zip(weights.each()) {
        pass.step(scaling.source(s), scaling.target(t), scaling.weight(w));
    }
}

/// The source and target centroids (or shifts).
type Centroids = (Vector3<f64>, Vector3<f64>);

/// Weighted moments about centres c′ (source) and c (target), in working units:
/// Σ W, the offsets Σ W (m′ − c′), Σ W (m − c), K = Σ W (m − c)(m′ − c′)ᵀ [Kanatani94 eq 3],
/// Σ W ‖m′ − c′‖², Σ W ‖m − c‖².
#[derive(Debug, Clone, Copy)]
struct Moments {
    centres: Centroids,
    weight: f64,
    source_offset: Vector3<f64>,
    target_offset: Vector3<f64>,
    k: Matrix3<f64>,
    source: f64,
    target: f64,
}

impl Moments {
    fn is_finite(&self) -> bool {
        self.weight.is_finite()
            && self.source.is_finite()
            && self.target.is_finite()
            && self.source_offset.iter().all(|x| x.is_finite())
            && self.target_offset.iter().all(|x| x.is_finite())
            && self.k.iter().all(|x| x.is_finite())
    }

    /// The weighted centroids c + δ, δ = Σ W (m − c) / Σ W, and the moments moved onto them,
    /// exactly: Σ W (m − c − δ)(m′ − c′ − δ′)ᵀ = K − Σ W δ δ′ᵀ, likewise the norms.
    ///
    /// This is the shifted-data algorithm of Chan, Golub & LeVeque (1983), and with the
    /// centres from a previous pass their corrected two-pass algorithm \[Chan83\]. Rounding is
    /// that of the sums about the centres, ε·√(Σ W ‖m − c‖² · Σ W ‖m′ − c′‖²) for K (the
    /// cancellation in K − Σ W δ δ′ᵀ is bounded by the same), so it is as accurate as centred
    /// sums while the centres lie within the cloud; [`fit_in_units`] checks that
    /// ([`SHIFT_MAX_RATIO`]).
    #[inline(always)]
    fn centred(&self) -> (Centroids, Moments) {
        let w = self.weight;
        let inverse = 1.0 / w;
        let ds = self.source_offset * inverse;
        let dt = self.target_offset * inverse;
        let centroids = (self.centres.0 + ds, self.centres.1 + dt);
        let moments = Moments {
            centres: centroids,
            weight: w,
            source_offset: Vector3::zeros(),
            target_offset: Vector3::zeros(),
            k: self.k - (w * dt) * ds.transpose(),
            source: (self.source - w * ds.norm_squared()).max(0.0),
            target: (self.target - w * dt.norm_squared()).max(0.0),
        };
        (centroids, moments)
    }
}

/// What pass 1 saw of the inputs, for the choice of the unscaled fit.
#[derive(Debug, Clone, Copy)]
struct Screen {
    min_weight: f64,
    max_weight: f64,
    /// An upper bound of every |coordinate|, source and target.
    largest: f64,
}

impl Screen {
    /// True when [`validate`] would pass and the magnitudes are in [`UNSCALED_BAND`]. A NaN
    /// coordinate or weight makes the sums NaN (W·NaN is NaN for every W, also 0); an infinite
    /// one makes the bound infinite or a sum non-finite.
    ///
    /// The band's lower end is checked per point set on max |x| ≥ max(|x₀|, √(Σ W ‖x‖² / 3 Σ W))
    /// (x₀ the shift, the first point with translation; weights ≥ 0), so a point set that is
    /// all 0 takes the rescaled route too.
    #[inline(always)]
    fn passes(&self, moments: &Moments) -> bool {
        let (low, high) = UNSCALED_BAND;
        let w = moments.weight;
        // max |x| ≥ low, from Σ W ‖x‖² = Σ W ‖x − x₀‖² + 2 x₀·Σ W (x − x₀) + Σ W ‖x₀‖² (a bound
        // only: the band leaves ample slack for its rounding).
        let large_enough = |shift: &Vector3<f64>, offset: &Vector3<f64>, shifted: f64| {
            let raw = shifted + 2.0 * shift.dot(offset) + w * shift.norm_squared();
            shift.amax() >= low || raw >= 3.0 * w * (low * low)
        };
        let (source_shift, target_shift) = &moments.centres;
        moments.is_finite()
            && self.min_weight >= 0.0
            && (low..=high).contains(&self.max_weight)
            && self.largest <= high
            && large_enough(source_shift, &moments.source_offset, moments.source)
            && large_enough(target_shift, &moments.target_offset, moments.target)
    }
}

/// Pass 1 accumulators: the [`Moments`] about fixed centres, and, with weights, their range
/// and the largest |coordinate| (the screen).
#[derive(Debug, Clone, Copy)]
struct MomentPass {
    moments: Moments,
    /// Track the weights and coordinates (not needed when every weight is 1).
    track: bool,
    min_weight: f64,
    max_weight: f64,
    /// Per axis, max |x| over source and target points.
    max_abs: Vector3<f64>,
}

impl PointPass for MomentPass {
    #[inline(always)]
    fn step(&mut self, s: Vector3<f64>, t: Vector3<f64>, w: f64) {
        let m = &mut self.moments;
        let (ds, dt) = (s - m.centres.0, t - m.centres.1);
        let (wds, wdt) = (w * ds, w * dt);
        m.weight += w;
        m.source_offset += wds;
        m.target_offset += wdt;
        m.k += wdt * ds.transpose(); // [Kanatani94 eq 3]
        m.source += wds.dot(&ds);
        m.target += wdt.dot(&dt);
        if self.track {
            // Comparisons that ignore NaN (the sums catch it).
            self.min_weight = if w < self.min_weight {
                w
            } else {
                self.min_weight
            };
            self.max_weight = if w > self.max_weight {
                w
            } else {
                self.max_weight
            };
            let larger = |m: f64, x: f64| if x.abs() > m { x.abs() } else { m };
            let point_max = s.zip_map(&t, |a, b| larger(a.abs(), b));
            self.max_abs = self.max_abs.zip_map(&point_max, larger);
        }
    }
}

/// Pass 1: the [`Moments`] about `centres` (working units) and the [`Screen`] of the inputs.
fn moment_pass<W: Weights, S: Scaling>(
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
    weights: W,
    scaling: S,
    centres: Centroids,
) -> (Moments, Screen) {
    let mut pass = MomentPass {
        moments: Moments {
            centres,
            weight: 0.0,
            source_offset: Vector3::zeros(),
            target_offset: Vector3::zeros(),
            k: Matrix3::zeros(),
            source: 0.0,
            target: 0.0,
        },
        track: !W::UNIT,
        min_weight: 0.0,
        max_weight: 0.0,
        max_abs: Vector3::zeros(),
    };
    run_pass(&mut pass, source, target, weights, scaling);
    let m = &pass.moments;
    let screen = if W::UNIT {
        // Every weight 1: each ‖x − x₀‖² is at most Σ ‖x − x₀‖², so |x| ≤ ‖x₀‖ + √Σ ‖x − x₀‖².
        let bound = |shift: &Vector3<f64>, shifted: f64| shift.norm() + shifted.sqrt();
        Screen {
            min_weight: 1.0,
            max_weight: 1.0,
            largest: bound(&m.centres.0, m.source).max(bound(&m.centres.1, m.target)),
        }
    } else {
        Screen {
            min_weight: pass.min_weight,
            max_weight: pass.max_weight,
            largest: pass.max_abs.max(),
        }
    };
    (pass.moments, screen)
}

/// Pass 2 accumulator, the centroids and sR.
#[derive(Debug, Clone, Copy)]
struct ResidualPass {
    source_centroid: Vector3<f64>,
    target_centroid: Vector3<f64>,
    sr: Matrix3<f64>,
    sum: f64,
}

impl PointPass for ResidualPass {
    #[inline(always)]
    fn step(&mut self, s: Vector3<f64>, t: Vector3<f64>, w: f64) {
        let r = self.sr * (s - self.source_centroid);
        self.sum += w * (t - self.target_centroid - r).norm_squared();
    }
}

/// Pass 2 without noise: Σ W ‖m̄ − sR m̄′‖², point by point.
fn residual_pass<W: Weights, S: Scaling>(
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
    weights: W,
    scaling: S,
    sr: &Matrix3<f64>,
    centroids: (Vector3<f64>, Vector3<f64>),
) -> f64 {
    let mut pass = ResidualPass {
        source_centroid: centroids.0,
        target_centroid: centroids.1,
        sr: *sr,
        sum: 0.0,
    };
    run_pass(&mut pass, source, target, weights, scaling);
    pass.sum
}

/// Pass 2 with noise, point by point: the residual sum, the normal matrix L and the middle
/// matrix of V\[R\] = L⁻¹ M L⁻¹ (see [`fit_points`]), in working units.
fn covariance_pass<W: Weights, S: Scaling>(
    problem: &PointProblem<'_>,
    weights: W,
    scaling: S,
    sr: &Matrix3<f64>,
    (source_centroid, target_centroid): (Vector3<f64>, Vector3<f64>),
    target_scale: f64,
) -> (f64, Matrix3<f64>, Matrix3<f64>) {
    let isotropic_variance = match problem.noise {
        Some(PointNoise::Isotropic(sigma)) => Some((sigma * target_scale).powi(2)),
        _ => None,
    };
    let covariances = match problem.noise {
        Some(PointNoise::Covariances(c)) => c,
        _ => &[],
    };
    let mut residual_sum = 0.0;
    let mut normal = Matrix3::zeros();
    let mut middle = Matrix3::zeros();
    let pairs = problem
        .source
        .iter()
        .zip(problem.target)
        .zip(weights.each());
    for (index, ((s, t), w)) in pairs.enumerate() {
        let (w, s, t) = (scaling.weight(w), scaling.source(s), scaling.target(t));
        let r = sr * (s - source_centroid);
        residual_sum += w * (t - target_centroid - r).norm_squared();
        let projector = Matrix3::identity() * r.norm_squared() - r * r.transpose();
        normal += w * projector; // [Kanatani94 eq 60]
        match isotropic_variance {
            Some(variance) => middle += (w * w * variance) * projector,
            None => {
                let v = covariances.get(index).map_or(Matrix3::zeros(), |c| {
                    (c + c.transpose()) * (0.5 * target_scale) * target_scale
                });
                let cross = r.cross_matrix();
                middle += (w * w) * (cross * v * cross.transpose()); // [Kanatani94 eq 64]
            }
        }
    }
    (residual_sum, normal, middle)
}

/// Largest magnitudes of the validated inputs.
#[derive(Debug, Clone, Copy)]
struct Magnitudes {
    source: f64,
    target: f64,
    weight: f64,
}

/// The checks that need no pass over the points: counts, lengths, `noise_sigma`. Returns the
/// covariances (empty without them).
fn check_shape<'a>(problem: &PointProblem<'a>) -> Result<&'a [Matrix3<f64>], FitError> {
    let n = problem.source.len();
    let needed = if problem.translation { 2 } else { 1 };
    if n < needed {
        return Err(FitError::TooFewPoints {
            field: "source",
            found: n,
            needed,
        });
    }
    let check_length = |field: &'static str, found: usize| {
        if found == n {
            Ok(())
        } else {
            Err(FitError::LengthMismatch {
                field,
                found,
                expected: n,
            })
        }
    };
    check_length("target", problem.target.len())?;
    if let Some(weights) = problem.weights {
        check_length("weights", weights.len())?;
    }
    match problem.noise {
        Some(PointNoise::Covariances(c)) => {
            check_length("covariances", c.len())?;
            Ok(c)
        }
        Some(PointNoise::Isotropic(sigma)) => {
            if !(sigma.is_finite() && sigma >= 0.0) {
                return Err(FitError::InvalidNoiseSigma { value: sigma });
            }
            Ok(&[])
        }
        None => Ok(&[]),
    }
}

/// Checks every input of `problem`, in index order, and returns the largest magnitudes.
fn validate(problem: &PointProblem<'_>) -> Result<Magnitudes, FitError> {
    let covariances = check_shape(problem)?;
    let mut magnitudes = Magnitudes {
        source: 0.0,
        target: 0.0,
        weight: if problem.weights.is_some() { 0.0 } else { 1.0 },
    };
    for (index, (s, t)) in problem.source.iter().zip(problem.target).enumerate() {
        for (field, point, max) in [
            ("source", s, &mut magnitudes.source),
            ("target", t, &mut magnitudes.target),
        ] {
            if let Some(component) = point.iter().position(|x| !x.is_finite()) {
                return Err(FitError::NonFinitePoint {
                    field,
                    index,
                    component,
                });
            }
            *max = point.amax().max(*max);
        }
        if let Some(&w) = problem.weights.and_then(|w| w.get(index)) {
            if !w.is_finite() {
                return Err(FitError::NonFiniteWeight { index });
            }
            if w < 0.0 {
                return Err(FitError::NegativeWeight { index, value: w });
            }
            magnitudes.weight = magnitudes.weight.max(w);
        }
        if let Some(c) = covariances.get(index) {
            check_covariance(c).map_err(|defect| FitError::InvalidCovariance { index, defect })?;
        }
    }
    if magnitudes.weight == 0.0 {
        return Err(FitError::AllWeightsZero);
    }
    Ok(magnitudes)
}

/// Symmetric within [`COVARIANCE_SYMMETRY_RTOL`], λ_min ≥ −[`COVARIANCE_PSD_RTOL`]·‖V‖_F.
fn check_covariance(v: &Matrix3<f64>) -> Result<(), CovarianceDefect> {
    if !v.iter().all(|x| x.is_finite()) {
        return Err(CovarianceDefect::NonFinite);
    }
    let magnitude = v.amax();
    if magnitude == 0.0 {
        return Ok(());
    }
    let a = v / magnitude;
    if (a - a.transpose()).amax() > COVARIANCE_SYMMETRY_RTOL {
        return Err(CovarianceDefect::NotSymmetric);
    }
    // λ_min(S) ≥ −τ ⟺ S + τI is PSD ⟺ all its principal minors are ≥ 0 (closed form, no
    // eigen-decomposition per point).
    let tau = COVARIANCE_PSD_RTOL * a.norm();
    let b = (a + a.transpose()) * 0.5 + Matrix3::identity() * tau;
    let (b00, b11, b22) = (b[(0, 0)], b[(1, 1)], b[(2, 2)]);
    let (b01, b02, b12) = (b[(0, 1)], b[(0, 2)], b[(1, 2)]);
    let minors = [
        b00,
        b11,
        b22,
        b00 * b11 - b01 * b01,
        b00 * b22 - b02 * b02,
        b11 * b22 - b12 * b12,
        b.determinant(),
    ];
    if minors.iter().all(|&m| m >= 0.0) {
        Ok(())
    } else {
        Err(CovarianceDefect::NotPositiveSemidefinite)
    }
}

/// L⁻¹ M L⁻¹ for symmetric positive definite L, through L's eigenvectors (as eq 64 is written
/// in the eigenvectors rᵢ of L); `None` when L is numerically singular.
fn sandwich_inverse(l: &Matrix3<f64>, m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let (lambda, e) = symmetric_eigen(*l);
    // Eigenvalues come sorted descending; L is finite (built from validated, scaled data).
    let (largest, smallest) = (lambda[0], lambda[2]);
    if largest <= 0.0 || smallest <= NORMAL_MATRIX_RTOL * largest {
        return None;
    }
    let inverse = e * Matrix3::from_diagonal(&lambda.map(|x| 1.0 / x)) * e.transpose();
    let v = inverse * m * inverse;
    Some((v + v.transpose()) * 0.5)
}

/// The exponent e with |x|·2^−e ∈ [1, 2) for normal x, clamped to the normal range so that
/// 2^−e is representable; 0 for 0.
fn binary_exponent(x: f64) -> i32 {
    if x == 0.0 || !x.is_finite() {
        return 0;
    }
    // Biased exponent field; 0 for subnormals, which are treated as 2^-1022.
    let biased = ((x.to_bits() >> 52) & 0x7ff) as i32;
    (biased - 1023).clamp(-1022, 1022)
}

/// 2^e for e in the normal range [−1022, 1023] (exact).
fn power_of_two(e: i32) -> f64 {
    f64::from_bits(((e.clamp(-1022, 1023) + 1023) as u64) << 52)
}

/// x·2^e for any |e| ≤ 2046, in two exact steps, so that the result is right whenever it is
/// representable although 2^e itself may not be.
fn times_power_of_two(x: f64, e: i32) -> f64 {
    PowerOfTwo::new(e).times(x)
}

/// 2^e as two normal factors 2^⌊e/2⌋·2^(e − ⌊e/2⌋), for [`times_power_of_two`] on many values.
#[derive(Debug, Clone, Copy)]
struct PowerOfTwo(f64, f64);

impl PowerOfTwo {
    #[inline]
    fn new(e: i32) -> Self {
        let half = e / 2;
        PowerOfTwo(power_of_two(half), power_of_two(e - half))
    }

    #[inline]
    fn times(self, x: f64) -> f64 {
        x * self.0 * self.1
    }
}

/// Problem 2 with an absolute round-off floor for the rank (0 when K is all there is).
fn solve(k: &Matrix3<f64>, method: FitMethod, floor: f64) -> RotationFit {
    if !k.iter().all(|x| x.is_finite()) {
        return RotationFit {
            rotation: Matrix3::from_element(f64::NAN),
            singular_values: [f64::NAN; 3],
            rank: 0,
            unique: false,
            non_unique: None,
            reflection_corrected: false,
        };
    }
    let magnitude = k.amax();
    if magnitude == 0.0 {
        return solve_scaled(k, method, floor);
    }
    // Rotations do not see the scale of K; scaling by 2^−e, max |Kᵢⱼ| ∈ [1, 2), keeps every
    // product of the decompositions far from overflow and underflow, and is exact. The
    // singular values are scaled back.
    let e = floor_log2(magnitude);
    let (down, up) = (PowerOfTwo::new(-e), PowerOfTwo::new(e));
    let scaled = k.map(|x| down.times(x));
    let mut fit = solve_scaled(&scaled, method, down.times(floor));
    let [s1, s2, s3] = fit.singular_values;
    fit.singular_values = [up.times(s1), up.times(s2), up.times(s3)];
    fit
}

/// ⌊log₂ x⌋ for finite x > 0, subnormal x included.
fn floor_log2(x: f64) -> i32 {
    let biased_exponent = |x: f64| ((x.to_bits() >> 52) & 0x7ff) as i32;
    match biased_exponent(x) {
        0 => biased_exponent(x * power_of_two(64)) - 1023 - 64,
        biased => biased - 1023,
    }
}

/// Problem 2 for a finite K with max |Kᵢⱼ| ∈ [1, 2) (or K = O), `floor` in the same units.
fn solve_scaled(k: &Matrix3<f64>, method: FitMethod, floor: f64) -> RotationFit {
    let svd = svd3(k);
    let sigma = svd.sigma;
    let threshold = (RANK_RTOL * sigma[0]).max(floor);
    let rank = if sigma[0] <= floor {
        0
    } else {
        sigma.iter().filter(|&&s| s > threshold).count()
    };
    // det(VUᵀ) = −1: the orthogonal optimum VUᵀ is improper [Kanatani94 Thm 1].
    let reflection_corrected = rank == 3 && svd.det_vu < 0.0;
    let smallest_is_simple = sigma[1] - sigma[2] > RANK_RTOL * sigma[0];
    let axis = || canonical_sign(svd.v[0]);
    let non_unique = match rank {
        0 => Some(NonUnique::AnyRotation),
        1 => Some(NonUnique::AnyRotationAbout(axis())),
        _ if reflection_corrected && !smallest_is_simple => {
            Some(NonUnique::ReflectionAbout(axis()))
        }
        _ => None,
    };
    let rotation = match (rank, method) {
        (0, _) => Matrix3::identity(),
        // Any R with R u₁ = v₁ is optimal [Kanatani94 Lemma 1, rank 1]; take the smallest.
        (1, _) => rotation_taking(&svd.u[0], &svd.v[0]),
        (_, FitMethod::Svd) => svd_rotation(&svd),
        (_, FitMethod::Polar) => polar_rotation(k, rank),
        (_, FitMethod::Quaternion) => quaternion_rotation(k),
    };
    RotationFit {
        rotation,
        singular_values: sigma,
        rank,
        unique: non_unique.is_none(),
        non_unique,
        reflection_corrected,
    }
}

/// K = V Λ Uᵀ in Kanatani's letters [Kanatani94 eq 12].
#[derive(Debug, Clone, Copy)]
struct Svd3 {
    /// σ₁ ≥ σ₂ ≥ σ₃ ≥ 0.
    sigma: [f64; 3],
    /// Columns of V (target frame). v₃ = det(VUᵀ)·(v₁ × v₂).
    v: [Vector3<f64>; 3],
    /// Columns of U (source frame), det U = +1.
    u: [Vector3<f64>; 3],
    /// det(VUᵀ) = ±1.
    det_vu: f64,
}

/// One-sided (Hestenes) Jacobi SVD: plane rotations U orthogonalise the columns of B = K U,
/// then σᵢ = ‖bᵢ‖ and vᵢ = bᵢ/σᵢ [Kanatani94 eq 12].
///
/// v₂ is re-orthogonalised against v₁, and v₃ is ±v₁ × v₂ with the sign of b₃ rather than
/// b₃/σ₃: equal in exact arithmetic, but accurate when σ₃ ≪ σ₁ and defined when σ₃ = 0
/// (V is then completed to an orthogonal matrix, as eq 12 requires).
fn svd3(k: &Matrix3<f64>) -> Svd3 {
    let (mut b0, mut b1, mut b2) = (k.column(0).into(), k.column(1).into(), k.column(2).into());
    let (mut u0, mut u1, mut u2) = (Vector3::x(), Vector3::y(), Vector3::z());
    for _ in 0..JACOBI_MAX_SWEEPS {
        // The pairs (0, 1), (0, 2), (1, 2) written out, so that the columns stay in registers.
        let rotated_01 = orthogonalise_pair((&mut b0, &mut b1), (&mut u0, &mut u1));
        let rotated_02 = orthogonalise_pair((&mut b0, &mut b2), (&mut u0, &mut u2));
        let rotated_12 = orthogonalise_pair((&mut b1, &mut b2), (&mut u1, &mut u2));
        if !(rotated_01 || rotated_02 || rotated_12) {
            break;
        }
    }
    let (mut b, mut u) = ([b0, b1, b2], [u0, u1, u2]);
    let mut norms = [
        b[0].norm_squared(),
        b[1].norm_squared(),
        b[2].norm_squared(),
    ];
    // Sort descending; each swap negates one column of B and U so that K U = B and det U = +1.
    for (p, q) in [(0, 1), (0, 2), (1, 2)] {
        if norms[p] < norms[q] {
            norms.swap(p, q);
            b.swap(p, q);
            u.swap(p, q);
            b[q] = -b[q];
            u[q] = -u[q];
        }
    }
    let sigma = [norms[0].sqrt(), norms[1].sqrt(), norms[2].sqrt()];
    let v1 = if sigma[0] > 0.0 {
        b[0] / sigma[0]
    } else {
        Vector3::x()
    };
    // The part of b₂ orthogonal to v₁, formed as b₂ − b₁ (b₁·b₂)/‖b₁‖² so as not to wait for v₁.
    let v2 = if norms[0] > 0.0 {
        unit_or_perpendicular(&(b[1] - b[0] * (b[0].dot(&b[1]) / norms[0])), &v1)
    } else {
        any_perpendicular(&v1)
    };
    let w = v1.cross(&v2);
    // sign(b₃ · (v₁ × v₂)) = sign det K = det V · det U = det(VUᵀ).
    let det_vu = if b[2].dot(&w) < 0.0 { -1.0 } else { 1.0 };
    Svd3 {
        sigma,
        v: [v1, v2, w * det_vu],
        u,
        det_vu,
    }
}

/// Jacobi rotation (c, s) annihilating the (p, q) coupling, from ζ = (a_qq − a_pp) / (2 a_pq).
fn jacobi_rotation(zeta: f64) -> (f64, f64) {
    // The smaller root of t² + 2ζt − 1 = 0, |t| ≤ 1 (Rutishauser).
    let t = if zeta.abs() > JACOBI_LARGE_ZETA {
        0.5 / zeta
    } else {
        zeta.signum() / (zeta.abs() + (zeta * zeta + 1.0).sqrt())
    };
    let c = 1.0 / (t * t + 1.0).sqrt();
    (c, c * t)
}

/// The Jacobi rotation (c, s) of [`jacobi_rotation`] for ζ = (β − α)/(2γ), from the Gram
/// entries α = ‖b_p‖², β = ‖b_q‖², γ = b_p·b_q of two columns, without forming ζ.
///
/// With d = β − α, g = 2γ and h = √(d² + g²), the tangent is t = sgn(d)·g/(|d| + h), and
/// c = 1/√(1 + t²) = (h + |d|)/r, s = t·c = sgn(d)·g/r with r = √(2h(h + |d|)): two square
/// roots and one division in sequence (the ζ form takes three divisions and two roots). For
/// |ζ| ≥ [`SMALL_ROTATION_ZETA`] the series t = u − u³, u = γ/d = 1/(2ζ), and c = 1 − t²/2 are
/// exact to within ε/2 (the next terms are 2u⁵ and 3t⁴/8), and need one division.
fn column_rotation(alpha: f64, beta: f64, gamma: f64) -> (f64, f64) {
    let d = beta - alpha;
    let g = 2.0 * gamma;
    if d.abs() >= SMALL_ROTATION_ZETA * g.abs() {
        let u = gamma / d;
        let t = u * (1.0 - u * u);
        let c = 1.0 - 0.5 * t * t;
        return (c, c * t);
    }
    let h2 = d * d + g * g;
    if !(COLUMN_ROTATION_RANGE.0..=COLUMN_ROTATION_RANGE.1).contains(&h2) {
        return jacobi_rotation(d / g); // d² + g² would under- or overflow: the ratio form
    }
    let h = h2.sqrt();
    let e = h + d.abs();
    let r = (2.0 * h * e).sqrt();
    (e / r, 1.0_f64.copysign(d) * g / r)
}

/// One Jacobi step on the columns (b_p, b_q) of B = K U: unless they are orthogonal within
/// [`JACOBI_ORTH_TOL`], rotates them, and the same columns of U, by [`column_rotation`],
/// (p, q) ← (c·p − s·q, s·p + c·q). Returns whether it rotated.
#[inline(always)]
fn orthogonalise_pair(
    (bp, bq): (&mut Vector3<f64>, &mut Vector3<f64>),
    (up, uq): (&mut Vector3<f64>, &mut Vector3<f64>),
) -> bool {
    let (alpha, beta, gamma) = (bp.norm_squared(), bq.norm_squared(), bp.dot(bq));
    if gamma * gamma <= JACOBI_ORTH_TOL * JACOBI_ORTH_TOL * (alpha * beta) {
        return false;
    }
    let (c, s) = column_rotation(alpha, beta, gamma);
    (*bp, *bq) = (c * *bp - s * *bq, s * *bp + c * *bq);
    (*up, *uq) = (c * *up - s * *uq, s * *up + c * *uq);
    true
}

/// The unit vector along the part of `x` orthogonal to unit `a`; any unit vector orthogonal
/// to `a` when that part vanishes.
fn unit_orthogonal_part(x: &Vector3<f64>, a: &Vector3<f64>) -> Vector3<f64> {
    unit_or_perpendicular(&(x - a * a.dot(x)), a)
}

/// `w` normalised, or any unit vector orthogonal to unit `a` when `w` vanishes.
fn unit_or_perpendicular(w: &Vector3<f64>, a: &Vector3<f64>) -> Vector3<f64> {
    let norm = w.norm();
    if norm > 0.0 && norm.is_finite() {
        w / norm
    } else {
        any_perpendicular(a)
    }
}

/// A unit vector orthogonal to unit `a`, chosen deterministically (and the same for −a up to
/// sign): a × e_k for the coordinate axis e_k least aligned with a.
fn any_perpendicular(a: &Vector3<f64>) -> Vector3<f64> {
    let k = a.iamin();
    let axis = Vector3::from_fn(|i, _| if i == k { 1.0 } else { 0.0 });
    let w = a.cross(&axis);
    let norm = w.norm();
    if norm > 0.0 { w / norm } else { Vector3::x() }
}

/// `n` with its largest-magnitude component made positive (the axis sign of [`NonUnique`]).
fn canonical_sign(n: Vector3<f64>) -> Vector3<f64> {
    if n[n.iamax()] < 0.0 { -n } else { n }
}

/// Theorem 1: R = V diag(1, 1, det(VUᵀ)) Uᵀ [Kanatani94 Thm 1, eq 13].
fn svd_rotation(svd: &Svd3) -> Matrix3<f64> {
    let [v1, v2, v3] = svd.v;
    let [u1, u2, u3] = svd.u;
    v1 * u1.transpose() + v2 * u2.transpose() + (svd.det_vu * v3) * u3.transpose()
}

/// Theorem 2: K = V S, S = (KᵀK)^½, R = V (I + (det V − 1) u_m u_mᵀ)
/// [Kanatani94 Thm 2, eqs 15–16].
///
/// S is taken from the symmetric eigen-decomposition KᵀK = Σ λᵢ uᵢuᵢᵀ (u₃ = u_m for the
/// smallest λ), S = Σ √λᵢ uᵢuᵢᵀ and V = K S⁻¹ = Σ (K uᵢ / √λᵢ) uᵢᵀ. Departures, for
/// accuracy only (equal in exact arithmetic): √λᵢ is evaluated as ‖K uᵢ‖ (√λ of a tiny
/// eigenvalue of KᵀK has lost half its digits), the second column is orthogonalised to the
/// first, and the third is ±(first × second) with the sign of K u₃ — K u₃ / √λ₃ would carry
/// an error ε·σ₁/σ₃. For rank 2, S is singular and V is completed with det V = +1 (any
/// completion is a polar factor, and this one needs no correction). The corrected R is then
/// polished by [`newton_polish`], since eigenvectors of the formed KᵀK are only accurate to
/// ε·σ₁²/σ₂² (nearly collinear points).
fn polar_rotation(k: &Matrix3<f64>, rank: usize) -> Matrix3<f64> {
    let (_, e) = symmetric_eigen(k.transpose() * k); // S² = KᵀK, eigenvalues descending
    let u: [Vector3<f64>; 3] = [e.column(0).into(), e.column(1).into(), e.column(2).into()];
    let ku = u.map(|ui| k * ui);
    let v1 = ku[0] / ku[0].norm(); // rank ≥ 2 here, so ‖K u₁‖ = σ₁ > 0
    let v2 = unit_orthogonal_part(&ku[1], &v1);
    let w = v1.cross(&v2);
    let v3 = if rank == 3 {
        if w.dot(&ku[2]) < 0.0 { -w } else { w }
    } else {
        w * e.determinant().signum()
    };
    let v = v1 * u[0].transpose() + v2 * u[1].transpose() + v3 * u[2].transpose(); // V = K S⁻¹
    let r = if v.determinant() < 0.0 {
        // [Kanatani94 Thm 2, eq 16]: det V = −1 ⇒ R = V (I − 2 u_m u_mᵀ).
        v * (Matrix3::identity() - 2.0 * u[2] * u[2].transpose())
    } else {
        v
    };
    newton_polish(r, k)
}

/// Newton iteration on the stationarity condition of tr(RᵀK) over rotations: the maximiser
/// makes M = RᵀK symmetric [Kanatani94 Lemma 2, eq 10]. With R ← R exp(\[e\]×),
///
/// ```text
/// tr(RᵀK) ≈ tr M + 2 aᵀe − ½ eᵀ H e,   a = vee(asym M),  H = tr S · I − S,  S = sym M
/// e = 2 H⁻¹ a
/// ```
///
/// H is the Hessian on SO(3) (eigenvalues σ₂ ± σ₃, σ₁ ± σ₃, σ₁ + σ₂ at the optimum).
/// Departure, for accuracy only: eigenvectors of the formed KᵀK carry errors ε·σ₁²/σ₂², which
/// these steps reduce to the ε·σ₁/(σ₂ ± σ₃) of a direct SVD, so that all three methods agree
/// to round-off. Guarded: a step is taken only while H is positive definite (near a maximum),
/// halved until tr(RᵀK) does not decrease, and the iteration stops once the step is round-off.
fn newton_polish(mut r: Matrix3<f64>, k: &Matrix3<f64>) -> Matrix3<f64> {
    let objective = |r: &Matrix3<f64>| (r.transpose() * k).trace();
    let slack = NEWTON_OBJECTIVE_SLACK * k.norm();
    let mut value = objective(&r);
    for _ in 0..NEWTON_MAX_ITERATIONS {
        let m = r.transpose() * k;
        let asym = (m - m.transpose()) * 0.5;
        let gradient = Vector3::new(asym[(2, 1)], asym[(0, 2)], asym[(1, 0)]) * 2.0;
        let s = (m + m.transpose()) * 0.5;
        let Some(cholesky) = (Matrix3::identity() * s.trace() - s).cholesky() else {
            break;
        };
        let mut step = cholesky.solve(&gradient);
        if !step.iter().all(|x| x.is_finite()) {
            break;
        }
        let mut accepted = None;
        for _ in 0..NEWTON_MAX_HALVINGS {
            let candidate = r * Rotation3::new(step).into_inner();
            let candidate_value = objective(&candidate);
            if candidate_value >= value - slack {
                accepted = Some((candidate, candidate_value));
                break;
            }
            step *= 0.5;
        }
        let Some((candidate, candidate_value)) = accepted else {
            break;
        };
        r = candidate;
        value = value.max(candidate_value);
        if step.norm() <= NEWTON_CONVERGED_STEP {
            break;
        }
    }
    r
}

/// Theorem 3 (Horn): R from the unit eigenvector of K̂ for its largest eigenvalue
/// [Kanatani94 Thm 3, eqs 18–19].
fn quaternion_rotation(k: &Matrix3<f64>) -> Matrix3<f64> {
    let m = |i: usize, j: usize| k[(i - 1, j - 1)]; // 1-based, as printed in eq 19
    #[rustfmt::skip]
    let k_hat = Matrix4::new( // [Kanatani94 eq 19]
        m(1, 1) + m(2, 2) + m(3, 3), m(3, 2) - m(2, 3),            m(1, 3) - m(3, 1),            m(2, 1) - m(1, 2),
        m(3, 2) - m(2, 3),           m(1, 1) - m(2, 2) - m(3, 3),  m(1, 2) + m(2, 1),            m(3, 1) + m(1, 3),
        m(1, 3) - m(3, 1),           m(1, 2) + m(2, 1),            -m(1, 1) + m(2, 2) - m(3, 3), m(2, 3) + m(3, 2),
        m(2, 1) - m(1, 2),           m(3, 1) + m(1, 3),            m(2, 3) + m(3, 2),            -m(1, 1) - m(2, 2) + m(3, 3),
    );
    let (_, e) = symmetric_eigen(k_hat); // descending: column 0 is the largest eigenvalue
    let q = e.column(0);
    let norm = q.norm();
    let (q0, q1, q2, q3) = (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm);
    #[rustfmt::skip]
    let r = Matrix3::new( // [Kanatani94 eq 18]
        q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2.0 * (q1 * q2 - q0 * q3),             2.0 * (q1 * q3 + q0 * q2),
        2.0 * (q2 * q1 + q0 * q3),             q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2.0 * (q2 * q3 - q0 * q1),
        2.0 * (q3 * q1 - q0 * q2),             2.0 * (q3 * q2 + q0 * q1),             q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3,
    );
    r
}

/// The smallest rotation taking unit `from` onto unit `to`, as a product of half-turns
/// H(x) = 2xxᵀ − I: H(h) H(from) with h the bisector rotates by twice the angle between
/// `from` and h. Beyond 120° `from` is first sent to −`from` by a half-turn about a
/// perpendicular axis, keeping the bisector well conditioned. The result is the same for
/// (−from, −to), so it does not depend on the sign convention of the singular vectors.
fn rotation_taking(from: &Vector3<f64>, to: &Vector3<f64>) -> Matrix3<f64> {
    let half_turn = |x: &Vector3<f64>| 2.0 * x * x.transpose() - Matrix3::identity();
    let sum = from + to;
    let sum_norm = sum.norm();
    if sum_norm >= BISECTOR_MIN_NORM {
        half_turn(&(sum / sum_norm)) * half_turn(from)
    } else {
        let difference = to - from;
        let h = difference / difference.norm();
        half_turn(&h) * half_turn(from) * half_turn(&any_perpendicular(from))
    }
}

/// Cyclic Jacobi eigen-decomposition of a symmetric N×N matrix: eigenvalues in descending
/// order and the orthogonal matrix of the corresponding eigenvectors (columns).
fn symmetric_eigen<const N: usize>(
    mut a: SMatrix<f64, N, N>,
) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
    let mut e = SMatrix::<f64, N, N>::identity();
    // ‖A‖_F is invariant under the rotations; stop once the off-diagonal part is round-off.
    let tolerance = (f64::EPSILON * a.norm()).powi(2);
    for _ in 0..JACOBI_MAX_SWEEPS {
        let off: f64 = (0..N)
            .flat_map(|p| (p + 1..N).map(move |q| (p, q)))
            .map(|(p, q)| a[(p, q)] * a[(p, q)])
            .sum();
        if off <= tolerance {
            break;
        }
        for p in 0..N {
            for q in p + 1..N {
                let apq = a[(p, q)];
                if apq == 0.0 {
                    continue;
                }
                let (c, s) = jacobi_rotation((a[(q, q)] - a[(p, p)]) / (2.0 * apq));
                // A ← Jᵀ A J, E ← E J with J the (p, q) plane rotation.
                for i in 0..N {
                    let (aip, aiq) = (a[(i, p)], a[(i, q)]);
                    a[(i, p)] = c * aip - s * aiq;
                    a[(i, q)] = s * aip + c * aiq;
                }
                for i in 0..N {
                    let (api, aqi) = (a[(p, i)], a[(q, i)]);
                    a[(p, i)] = c * api - s * aqi;
                    a[(q, i)] = s * api + c * aqi;
                }
                a[(p, q)] = 0.0;
                a[(q, p)] = 0.0;
                for i in 0..N {
                    let (eip, eiq) = (e[(i, p)], e[(i, q)]);
                    e[(i, p)] = c * eip - s * eiq;
                    e[(i, q)] = s * eip + c * eiq;
                }
            }
        }
    }
    let mut order: [usize; N] = std::array::from_fn(|i| i);
    order.sort_by(|&i, &j| a[(j, j)].total_cmp(&a[(i, i)]));
    let values = SVector::<f64, N>::from_fn(|i, _| order.get(i).map_or(0.0, |&o| a[(o, o)]));
    let vectors = SMatrix::<f64, N, N>::from_fn(|i, j| order.get(j).map_or(0.0, |&o| e[(i, o)]));
    (values, vectors)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Quaternion, Rotation3, UnitQuaternion};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;
    use serde_json::Value;

    const FIT_JSON: &str = include_str!("../../tests/data/fit.json");
    const COVARIANCE_JSON: &str = include_str!("../../tests/data/covariance.json");

    fn rng(seed: u64) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(seed)
    }

    fn random_rotation(rng: &mut ChaCha8Rng) -> Matrix3<f64> {
        let q = Quaternion::new(
            rng.sample(StandardNormal),
            rng.sample(StandardNormal),
            rng.sample(StandardNormal),
            rng.sample(StandardNormal),
        );
        UnitQuaternion::from_quaternion(q)
            .to_rotation_matrix()
            .into_inner()
    }

    fn random_vector(rng: &mut ChaCha8Rng, half_width: f64) -> Vector3<f64> {
        Vector3::from_fn(|_, _| rng.random_range(-half_width..half_width))
    }

    fn random_points(rng: &mut ChaCha8Rng, n: usize) -> Vec<Vector3<f64>> {
        (0..n).map(|_| random_vector(rng, 1.0)).collect()
    }

    fn is_rotation(r: &Matrix3<f64>, tolerance: f64) -> bool {
        (r.transpose() * r - Matrix3::identity()).amax() <= tolerance && r.determinant() > 0.0
    }

    fn vector(value: &Value) -> Vector3<f64> {
        let a = value.as_array().expect("vector is an array");
        Vector3::from_fn(|i, _| a[i].as_f64().expect("number"))
    }

    fn vectors(value: &Value) -> Vec<Vector3<f64>> {
        value
            .as_array()
            .expect("array")
            .iter()
            .map(vector)
            .collect()
    }

    fn matrix(value: &Value) -> Matrix3<f64> {
        let rows = value.as_array().expect("matrix is an array of rows");
        Matrix3::from_fn(|i, j| rows[i][j].as_f64().expect("number"))
    }

    fn numbers(value: &Value) -> Vec<f64> {
        value
            .as_array()
            .expect("array")
            .iter()
            .map(|x| x.as_f64().expect("number"))
            .collect()
    }

    /// Small rotation Δl with R_est = (I + [Δl]×) R_true, to first order: vee of the
    /// antisymmetric part of R_est R_trueᵀ (sin θ · axis).
    fn small_rotation(estimate: &Matrix3<f64>, truth: &Matrix3<f64>) -> Vector3<f64> {
        let d = estimate * truth.transpose();
        let a = (d - d.transpose()) * 0.5;
        Vector3::new(a[(2, 1)], a[(0, 2)], a[(1, 0)])
    }

    fn max_trace(sigma: [f64; 3], reflection: bool) -> f64 {
        sigma[0] + sigma[1] + if reflection { -sigma[2] } else { sigma[2] }
    }

    #[test]
    fn noise_free_problems_recover_rotation_translation_and_scale() {
        let mut rng = rng(1);
        for case in 0..3000 {
            let n = rng.random_range(4..=20);
            let source = random_points(&mut rng, n);
            let r = random_rotation(&mut rng);
            let translation = case % 2 == 0;
            let scale = case % 3 == 0;
            let t = if translation {
                random_vector(&mut rng, 5.0)
            } else {
                Vector3::zeros()
            };
            let s = if scale {
                rng.random_range(0.2..5.0)
            } else {
                1.0
            };
            let target: Vec<_> = source.iter().map(|p| s * r * p + t).collect();
            let weights: Vec<f64> = (0..n).map(|_| rng.random_range(0.1..2.0)).collect();
            for method in FitMethod::ALL {
                let problem = PointProblem {
                    weights: (case % 4 < 2).then_some(weights.as_slice()),
                    translation,
                    scale,
                    method,
                    ..PointProblem::new(&source, &target)
                };
                let fit = fit_points(&problem).expect("valid problem");
                assert!(
                    (fit.fit.rotation - r).amax() < 1e-12,
                    "case {case} {method:?}"
                );
                assert!(
                    (fit.translation - t).amax() < 1e-12 * (1.0 + t.amax()),
                    "case {case}"
                );
                assert!((fit.scale - s).abs() < 1e-12 * s, "case {case}");
                assert!(fit.rmsd < 1e-12, "case {case}: rmsd {}", fit.rmsd);
                assert!(fit.fit.unique && fit.fit.rank == 3 && !fit.fit.reflection_corrected);
            }
        }
    }

    #[test]
    fn the_three_methods_agree_on_thousands_of_noisy_weighted_problems() {
        let mut rng = rng(2);
        let mut worst: f64 = 0.0;
        for case in 0..3000 {
            let n = rng.random_range(3..=15);
            let source = random_points(&mut rng, n);
            let r = random_rotation(&mut rng);
            let mirror = if case % 5 == 0 { -1.0 } else { 1.0 };
            let target: Vec<_> = source
                .iter()
                .map(|p| {
                    let q = r * p + random_vector(&mut rng, 0.05);
                    Vector3::new(q.x, q.y, mirror * q.z)
                })
                .collect();
            let weights: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..3.0)).collect();
            let fits = FitMethod::ALL.map(|method| {
                let problem = PointProblem {
                    weights: (case % 2 == 0).then_some(weights.as_slice()),
                    translation: case % 3 != 0,
                    method,
                    ..PointProblem::new(&source, &target)
                };
                fit_points(&problem).expect("valid problem")
            });
            let [svd, polar, quaternion] = fits;
            if !svd.fit.unique {
                continue;
            }
            for other in [&polar, &quaternion] {
                let difference = (other.fit.rotation - svd.fit.rotation).amax();
                worst = worst.max(difference);
                assert!(
                    difference < 1e-12,
                    "case {case}: {difference:e} {:?} {:?} n {n} rank {}",
                    svd.fit.singular_values,
                    other.fit.rotation - svd.fit.rotation,
                    svd.fit.rank
                );
                assert_eq!(other.fit.singular_values, svd.fit.singular_values);
                assert!((other.rmsd - svd.rmsd).abs() < 1e-12);
            }
            for fit in &fits {
                assert!(is_rotation(&fit.fit.rotation, 1e-14));
            }
        }
        assert!(worst < 1e-12);
    }

    #[test]
    fn nearly_collinear_points_give_the_same_rotation_with_every_method() {
        let mut rng = rng(21);
        for case in 0..2000 {
            // σ₂/σ₁ ≈ thinness² ∈ 1e-2 … 1e-7.
            let thinness = [1e-2_f64, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7][case % 6].sqrt();
            let r = random_rotation(&mut rng);
            let frame = random_rotation(&mut rng);
            let source: Vec<_> = (0..10)
                .map(|_| {
                    frame
                        * Vector3::new(
                            rng.random_range(-1.0..1.0),
                            thinness * rng.random_range(-1.0..1.0),
                            thinness * rng.random_range(-1.0..1.0),
                        )
                })
                .collect();
            let target: Vec<_> = source.iter().map(|p| r * p).collect();
            let fits = FitMethod::ALL.map(|method| {
                fit_points(&PointProblem {
                    method,
                    ..PointProblem::new(&source, &target)
                })
                .expect("valid")
                .fit
            });
            let sigma = fits[0].singular_values;
            assert!(fits[0].rank >= 2 && fits[0].unique, "case {case}");
            // The rotation about the line is determined to ≈ ε·σ₁/σ₂ by any method.
            let tolerance = 1e-14 * sigma[0] / sigma[1];
            for fit in &fits {
                let error = (fit.rotation - r).amax();
                assert!(error < tolerance, "case {case}: {error:e} vs {tolerance:e}");
            }
        }
    }

    #[test]
    fn random_correlation_matrices_reach_theorem_one_maximum_with_every_method() {
        let mut rng = rng(3);
        for case in 0..3000 {
            let k = Matrix3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
            let svd = fit_correlation(&k, FitMethod::Svd);
            let best = max_trace(svd.singular_values, k.determinant() < 0.0);
            assert_eq!(svd.reflection_corrected, k.determinant() < 0.0);
            for method in FitMethod::ALL {
                let fit = fit_correlation(&k, method);
                assert!(is_rotation(&fit.rotation, 1e-14), "case {case} {method:?}");
                let score = (fit.rotation.transpose() * k).trace();
                assert!((score - best).abs() < 1e-12, "case {case} {method:?}");
                assert!(
                    (fit.rotation - svd.rotation).amax() < 1e-10,
                    "case {case} {method:?}"
                );
            }
            // No rotation scores higher (independent check of optimality).
            for _ in 0..20 {
                let q = random_rotation(&mut rng);
                assert!((q.transpose() * k).trace() <= best + 1e-12);
            }
        }
    }

    #[test]
    fn reference_problems_from_fit_json_are_reproduced_by_every_method() {
        let data: Value = serde_json::from_str(FIT_JSON).expect("fit.json parses");
        let problems = data["problems"].as_array().expect("problems");
        assert_eq!(problems.len(), 6);
        for p in problems {
            let label = p["label"].as_str().expect("label");
            let source = vectors(&p["source"]);
            let target = vectors(&p["target"]);
            let weights = p["weights"].as_array().map(|_| numbers(&p["weights"]));
            let expected = &p["expected"];
            for method in FitMethod::ALL {
                let problem = PointProblem {
                    weights: weights.as_deref(),
                    translation: p["translation"].as_bool().expect("bool"),
                    scale: p["scale"].as_bool().expect("bool"),
                    method,
                    ..PointProblem::new(&source, &target)
                };
                let fit = fit_points(&problem).expect("reference problem is valid");
                let what = format!("{label} {method:?}");
                assert!(
                    (fit.fit.rotation - matrix(&expected["rotation"])).amax() < 1e-10,
                    "{what}"
                );
                assert!(
                    (fit.translation - vector(&expected["translation"])).amax() < 1e-10,
                    "{what}"
                );
                assert!(
                    (fit.scale - expected["scale"].as_f64().expect("s")).abs() < 1e-10,
                    "{what}"
                );
                assert!(
                    (fit.rmsd - expected["rmsd"].as_f64().expect("rmsd")).abs() < 1e-10,
                    "{what}"
                );
                let sigma = numbers(&expected["singular_values"]);
                for (ours, theirs) in fit.fit.singular_values.iter().zip(&sigma) {
                    assert!((ours - theirs).abs() < 1e-10 * sigma[0], "{what}");
                }
                assert_eq!(
                    fit.fit.reflection_corrected,
                    expected["reflection_corrected"].as_bool().expect("flag"),
                    "{what}"
                );
                assert!(fit.fit.unique, "{what}");
                let rank = if label == "coplanar" { 2 } else { 3 };
                assert_eq!(fit.fit.rank, rank, "{what}");
            }
        }
    }

    #[test]
    fn a_mirrored_target_gives_a_proper_rotation_with_reflection_corrected() {
        let mut rng = rng(4);
        let source = random_points(&mut rng, 10);
        let r = random_rotation(&mut rng);
        let target: Vec<_> = source.iter().map(|p| -(r * p)).collect();
        for method in FitMethod::ALL {
            let fit = fit_points(&PointProblem {
                method,
                ..PointProblem::new(&source, &target)
            })
            .expect("valid");
            assert!(is_rotation(&fit.fit.rotation, 1e-14), "{method:?}");
            assert!(fit.fit.reflection_corrected && fit.fit.unique, "{method:?}");
            assert_eq!(fit.fit.rank, 3);
        }
    }

    #[test]
    fn coplanar_points_give_a_unique_rank_two_fit() {
        let mut rng = rng(5);
        let r = random_rotation(&mut rng);
        let plane = random_rotation(&mut rng);
        let source: Vec<_> = (0..7)
            .map(|_| {
                plane
                    * Vector3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        0.0,
                    )
            })
            .collect();
        let target: Vec<_> = source
            .iter()
            .map(|p| r * p + Vector3::new(0.1, 0.2, 0.3))
            .collect();
        for method in FitMethod::ALL {
            let fit = fit_points(&PointProblem {
                method,
                ..PointProblem::new(&source, &target)
            })
            .expect("valid");
            assert_eq!(fit.fit.rank, 2, "{method:?}");
            assert!(fit.fit.unique && fit.fit.non_unique.is_none());
            assert!(!fit.fit.reflection_corrected);
            assert!((fit.fit.rotation - r).amax() < 1e-12, "{method:?}");
        }
    }

    fn assert_rank_one_along(fit: &RotationFit, direction: &Vector3<f64>, tolerance: f64) {
        assert_eq!(fit.rank, 1);
        assert!(!fit.unique);
        match fit.non_unique {
            Some(NonUnique::AnyRotationAbout(axis)) => {
                assert!((axis.norm() - 1.0).abs() < 1e-14);
                let error = axis.cross(&direction.normalize()).norm();
                assert!(error < tolerance, "axis {axis:?} off by {error:e}");
            }
            other => panic!("expected AnyRotationAbout, got {other:?}"),
        }
    }

    #[test]
    fn collinear_points_give_rank_one_and_the_target_line_as_axis() {
        let mut rng = rng(6);
        let r = random_rotation(&mut rng);
        let d = Vector3::new(0.3, -0.7, 1.1);
        let a = Vector3::new(0.1, 0.7, -1.3);
        let source: Vec<_> = (0..9).map(|i| a + (0.1 * i as f64) * d).collect();
        let target: Vec<_> = source
            .iter()
            .map(|p| r * p + Vector3::new(2.0, 0.0, -1.0))
            .collect();
        let rd = r * d;
        let mut rotations = Vec::new();
        for method in FitMethod::ALL {
            let fit = fit_points(&PointProblem {
                method,
                ..PointProblem::new(&source, &target)
            })
            .expect("valid");
            assert_rank_one_along(&fit.fit, &rd, 1e-14);
            // The returned rotation is optimal: it maps the source line onto the target line.
            assert!((fit.fit.rotation * d.normalize() - rd.normalize()).norm() < 1e-12);
            assert!(fit.rmsd < 1e-12);
            assert!(is_rotation(&fit.fit.rotation, 1e-14));
            rotations.push(fit.fit.rotation);
        }
        // The canonical choice is the same for every method.
        assert!((rotations[0] - rotations[1]).amax() < 1e-12);
        assert!((rotations[0] - rotations[2]).amax() < 1e-12);
    }

    #[test]
    fn collinear_points_with_round_off_far_from_the_origin_are_still_rank_one() {
        let mut rng = rng(7);
        for case in 0..200 {
            let offset = [1.0, 1e3, 1e6][case % 3];
            let r = random_rotation(&mut rng);
            let a = random_vector(&mut rng, offset);
            let d = random_vector(&mut rng, 1.0);
            let source: Vec<_> = (0..12).map(|i| a + (0.1 * i as f64 + 0.3) * d).collect();
            let target: Vec<_> = source
                .iter()
                .map(|p| r * p + Vector3::repeat(0.7))
                .collect();
            let fit = fit_points(&PointProblem::new(&source, &target)).expect("valid");
            // The line direction itself is known to ≈ ε·offset / spread.
            assert_rank_one_along(&fit.fit, &(r * d), 1e-13 * offset / d.norm());
        }
    }

    #[test]
    fn coincident_points_are_rank_zero_and_not_unique() {
        let p = Vector3::new(0.1, -0.3, 0.7);
        let q = Vector3::new(1.0 / 3.0, 2.0, -0.9);
        let source = vec![p; 5];
        let target = vec![q; 5];
        for method in FitMethod::ALL {
            let fit = fit_points(&PointProblem {
                method,
                ..PointProblem::new(&source, &target)
            })
            .expect("valid");
            assert_eq!(fit.fit.rank, 0);
            assert_eq!(fit.fit.non_unique, Some(NonUnique::AnyRotation));
            assert!(!fit.fit.unique);
            assert_eq!(fit.fit.rotation, Matrix3::identity());
            assert!((fit.translation - (q - p)).amax() < 1e-15);
        }
        assert_eq!(
            fit_correlation(&Matrix3::zeros(), FitMethod::Polar).non_unique,
            Some(NonUnique::AnyRotation)
        );
    }

    #[test]
    fn an_improper_optimum_with_equal_minor_singular_values_is_not_unique() {
        let mut rng = rng(8);
        for _ in 0..100 {
            let v = random_rotation(&mut rng);
            let u =
                random_rotation(&mut rng) * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
            let k = v * Matrix3::from_diagonal(&Vector3::new(3.0, 1.0, 1.0)) * u.transpose();
            let axis = canonical_sign(v.column(0).into());
            for method in FitMethod::ALL {
                let fit = fit_correlation(&k, method);
                assert_eq!(fit.rank, 3);
                assert!(fit.reflection_corrected && !fit.unique);
                match fit.non_unique {
                    Some(NonUnique::ReflectionAbout(n)) => assert!((n - axis).norm() < 1e-12),
                    other => panic!("expected ReflectionAbout, got {other:?}"),
                }
                assert!(is_rotation(&fit.rotation, 1e-13));
                assert!(
                    ((fit.rotation.transpose() * k).trace() - 3.0).abs() < 1e-12,
                    "{method:?}"
                );
            }
        }
    }

    #[test]
    fn nearest_rotation_returns_rotations_unchanged() {
        let mut rng = rng(9);
        for _ in 0..10_000 {
            let r = random_rotation(&mut rng);
            assert_eq!(nearest_rotation(&r), r);
        }
        assert_eq!(nearest_rotation(&Matrix3::identity()), Matrix3::identity());
    }

    #[test]
    fn nearest_rotation_is_always_a_proper_rotation() {
        let mut rng = rng(10);
        for case in 0..10_000 {
            let r = random_rotation(&mut rng);
            let h = random_vector(&mut rng, 2.0);
            let (a, b) = (random_vector(&mut rng, 1.0), random_vector(&mut rng, 1.0));
            let magnitude = [1.0, 1e-300, 1e300, 1e-160, 1e160][case % 5];
            let m = match case % 6 {
                0 => Matrix3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal)),
                1 => -r,                   // det −1
                2 => h.cross_matrix() * r, // rank 2
                3 => a * b.transpose(),    // rank 1
                4 => r + Matrix3::from_fn(|_, _| rng.random_range(-1e-9..1e-9)),
                _ => Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1e-12)),
            } * magnitude;
            let n = nearest_rotation(&m);
            assert!(is_rotation(&n, 1e-14), "case {case}: {m} → {n}");
        }
        assert_eq!(nearest_rotation(&Matrix3::zeros()), Matrix3::identity());
        assert!(
            nearest_rotation(&Matrix3::from_element(f64::NAN))
                .iter()
                .all(|x| x.is_nan())
        );
    }

    #[test]
    fn nearest_rotation_of_a_rank_two_matrix_is_its_trace_maximiser() {
        let mut rng = rng(11);
        for case in 0..2000 {
            let r = random_rotation(&mut rng);
            let h = random_vector(&mut rng, 3.0);
            let m = h.cross_matrix() * r; // an essential matrix [h]×R
            let n = nearest_rotation(&m);
            // [h]× = ‖h‖ P_h J_h, so the maximiser is J_h R (Kanatani Prop. 2, Cor. 1).
            let j = Rotation3::from_axis_angle(
                &nalgebra::Unit::new_normalize(h),
                std::f64::consts::FRAC_PI_2,
            );
            assert!((n - j.matrix() * r).amax() < 1e-12, "case {case}");
            let best = (n.transpose() * m).trace();
            for _ in 0..20 {
                let q = random_rotation(&mut rng);
                assert!((q.transpose() * m).trace() <= best + 1e-12);
                let nudge = Rotation3::new(random_vector(&mut rng, 1e-4)).into_inner();
                assert!(((nudge * n).transpose() * m).trace() <= best + 1e-12);
            }
        }
    }

    #[test]
    fn kanatani_worked_example_gives_the_rotation_of_eq_67_and_the_covariance_of_eq_64() {
        let data: Value = serde_json::from_str(COVARIANCE_JSON).expect("covariance.json parses");
        let frame = data["frames"]
            .as_array()
            .expect("frames")
            .iter()
            .find(|f| f["label"] == "kanatani-1994-example")
            .expect("the worked example");
        let target = vectors(&frame["vectors"]);
        let covariances: Vec<_> = frame["covariances"]
            .as_array()
            .expect("array")
            .iter()
            .map(matrix)
            .collect();
        // Weights ∝ 1 / tr V[mᵢ], normalised to sum 1 [Kanatani94 eq 54].
        let inverse: Vec<f64> = covariances.iter().map(|v| 1.0 / v.trace()).collect();
        let total: f64 = inverse.iter().sum();
        let weights: Vec<f64> = inverse.iter().map(|w| w / total).collect();
        let expected = &frame["expected"];
        for (ours, theirs) in weights.iter().zip(numbers(&expected["weights"])) {
            assert!((ours - theirs).abs() < 1e-14);
        }
        let source = [Vector3::x(), Vector3::y(), Vector3::z()];
        #[rustfmt::skip]
        let eq_67 = Matrix3::new(
            0.239, 0.320, -0.917,
            -0.780, 0.626, 0.015,
            0.578, 0.712, 0.399,
        );
        for method in FitMethod::ALL {
            let fit = fit_points(&PointProblem {
                weights: Some(&weights),
                translation: false,
                method,
                noise: Some(PointNoise::Covariances(&covariances)),
                ..PointProblem::new(&source, &target)
            })
            .expect("valid");
            let r = fit.fit.rotation;
            assert!((r - eq_67).amax() <= 0.002, "{method:?}: {r}");
            assert!(
                (r - matrix(&expected["rotation"])).amax() < 1e-12,
                "{method:?}"
            );
            let covariance = fit.covariance.expect("unique fit with noise");
            let reference = matrix(&expected["covariance"]);
            assert!(
                (covariance - reference).amax() < 1e-9 * reference.amax(),
                "{method:?}"
            );
            let rms = fit.rms_angle.expect("rms angle");
            assert!((rms - expected["rms_angle"].as_f64().expect("rms")).abs() < 1e-12);
            assert_eq!((rms.to_degrees() * 100.0).round() / 100.0, 0.49);
        }
    }

    #[test]
    fn the_covariance_does_not_depend_on_where_the_points_sit() {
        let mut rng = rng(12);
        let source = random_points(&mut rng, 10);
        let r = random_rotation(&mut rng);
        let target: Vec<_> = source.iter().map(|p| r * p).collect();
        let covariances: Vec<_> = (0..10)
            .map(|_| {
                let a = Matrix3::from_fn(|_, _| rng.random_range(-0.01..0.01));
                a * a.transpose()
            })
            .collect();
        let weights: Vec<f64> = (0..10).map(|_| rng.random_range(0.5..2.0)).collect();
        let shift = (
            Vector3::new(40.0, -7.0, 3.0),
            Vector3::new(-100.0, 2.0, 9.0),
        );
        let shifted_source: Vec<_> = source.iter().map(|p| p + shift.0).collect();
        let shifted_target: Vec<_> = target.iter().map(|p| p + shift.1).collect();
        let centred = |points: &[Vector3<f64>]| -> Vec<Vector3<f64>> {
            let total: f64 = weights.iter().sum();
            let c = points
                .iter()
                .zip(&weights)
                .map(|(p, w)| p * *w)
                .sum::<Vector3<f64>>()
                / total;
            points.iter().map(|p| p - c).collect()
        };
        let (centred_source, centred_target) = (centred(&source), centred(&target));
        let with_translation = fit_points(&PointProblem {
            weights: Some(&weights),
            noise: Some(PointNoise::Covariances(&covariances)),
            ..PointProblem::new(&shifted_source, &shifted_target)
        })
        .expect("valid");
        let pre_centred = fit_points(&PointProblem {
            weights: Some(&weights),
            translation: false,
            noise: Some(PointNoise::Covariances(&covariances)),
            ..PointProblem::new(&centred_source, &centred_target)
        })
        .expect("valid");
        let (a, b) = (
            with_translation.covariance.expect("covariance"),
            pre_centred.covariance.expect("covariance"),
        );
        assert!((a - b).amax() < 1e-9 * b.amax());
        assert!((with_translation.translation - (shift.1 - r * shift.0)).amax() < 1e-10);
    }

    #[test]
    fn rmsd_comes_from_the_residuals_and_resolves_tiny_misfits() {
        let mut rng = rng(20);
        for case in 0..200 {
            let source: Vec<_> = random_points(&mut rng, 12)
                .iter()
                .map(|p| p * 100.0)
                .collect();
            let r = random_rotation(&mut rng);
            let t = Vector3::new(50.0, -20.0, 10.0);
            let level = [1e-9, 1e-11, 1e-13][case % 3];
            let target: Vec<_> = source
                .iter()
                .map(|p| r * p + t + random_vector(&mut rng, level))
                .collect();
            let fit = fit_points(&PointProblem::new(&source, &target)).expect("valid");
            // Independent evaluation of the residuals of the returned (R, t).
            let sum: f64 = source
                .iter()
                .zip(&target)
                .map(|(p, q)| (q - (fit.fit.rotation * p + fit.translation)).norm_squared())
                .sum();
            let direct = (sum / 12.0).sqrt();
            // Round-off of the direct evaluation itself is ≈ ε·|target| ≈ 3e-14.
            assert!(
                (fit.rmsd - direct).abs() < 1e-13,
                "case {case}: {} vs {direct}",
                fit.rmsd
            );
            if level >= 1e-11 {
                assert!(
                    fit.rmsd > 0.3 * level && fit.rmsd < 1.5 * level,
                    "case {case}: {}",
                    fit.rmsd
                );
            }
        }
    }

    #[test]
    fn the_covariance_is_none_when_the_rotation_is_not_determined() {
        let source: Vec<_> = (0..4).map(|i| Vector3::new(i as f64, 0.0, 0.0)).collect();
        let target = source.clone();
        let fit = fit_points(&PointProblem {
            noise: Some(PointNoise::Isotropic(0.01)),
            ..PointProblem::new(&source, &target)
        })
        .expect("valid");
        assert_eq!(fit.fit.rank, 1);
        assert_eq!(fit.covariance, None);
        assert_eq!(fit.rms_angle, None);
        let plain = fit_points(&PointProblem::new(&source, &target)).expect("valid");
        assert_eq!(plain.covariance, None);
    }

    /// Empirical E[Δl Δlᵀ] over `replicas` noisy copies of the exact problem, against V[R].
    fn monte_carlo_trace_ratio(
        seed: u64,
        replicas: usize,
        noise_of: &dyn Fn(&mut ChaCha8Rng, usize) -> Vector3<f64>,
        problem_noise: PointNoise<'_>,
        weights: &[f64],
        scale: bool,
        source: &[Vector3<f64>],
    ) -> (f64, Matrix3<f64>, Matrix3<f64>) {
        let mut rng = rng(seed);
        let r = random_rotation(&mut rng);
        let (s, t) = (if scale { 1.7 } else { 1.0 }, Vector3::new(0.4, -1.1, 2.0));
        let exact: Vec<_> = source.iter().map(|p| s * r * p + t).collect();
        let predicted = fit_points(&PointProblem {
            weights: Some(weights),
            scale,
            noise: Some(problem_noise),
            ..PointProblem::new(source, &exact)
        })
        .expect("valid")
        .covariance
        .expect("covariance");
        let mut empirical = Matrix3::zeros();
        let mut noisy = exact.clone();
        for _ in 0..replicas {
            for (index, (m, e)) in noisy.iter_mut().zip(&exact).enumerate() {
                *m = e + noise_of(&mut rng, index);
            }
            let fit = fit_points(&PointProblem {
                weights: Some(weights),
                scale,
                ..PointProblem::new(source, &noisy)
            })
            .expect("valid");
            let dl = small_rotation(&fit.fit.rotation, &r);
            empirical += dl * dl.transpose();
        }
        empirical /= replicas as f64;
        (empirical.trace() / predicted.trace(), empirical, predicted)
    }

    #[test]
    fn monte_carlo_covariance_matches_the_prediction_for_anisotropic_point_covariances() {
        let mut rng = rng(13);
        let n = 12;
        let source = random_points(&mut rng, n);
        let covariances: Vec<Matrix3<f64>> = (0..n)
            .map(|_| {
                let q = random_rotation(&mut rng);
                let spread = Vector3::new(1.0, 0.3, 0.05) * rng.random_range(0.005..0.02);
                q * Matrix3::from_diagonal(&spread.component_mul(&spread)) * q.transpose()
            })
            .collect();
        let factors: Vec<Matrix3<f64>> = covariances
            .iter()
            .map(|v| {
                nalgebra::Cholesky::new(v + Matrix3::identity() * 1e-18)
                    .expect("SPD")
                    .l()
            })
            .collect();
        let weights: Vec<f64> = covariances.iter().map(|v| 1.0 / v.trace()).collect();
        let noise = |rng: &mut ChaCha8Rng, index: usize| {
            factors[index] * Vector3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal))
        };
        let (ratio, empirical, predicted) = monte_carlo_trace_ratio(
            14,
            20_000,
            &noise,
            PointNoise::Covariances(&covariances),
            &weights,
            false,
            &source,
        );
        assert!(
            (ratio - 1.0).abs() < 0.1,
            "ratio {ratio}: {empirical} vs {predicted}"
        );
        assert!((empirical - predicted).norm() < 0.1 * predicted.norm());
    }

    #[test]
    fn monte_carlo_covariance_matches_the_prediction_for_noise_sigma() {
        let mut rng = rng(15);
        let n = 10;
        let source = random_points(&mut rng, n);
        let weights: Vec<f64> = (0..n).map(|_| rng.random_range(0.5..2.0)).collect();
        let sigma = 0.01;
        let noise = |rng: &mut ChaCha8Rng, _: usize| {
            sigma * Vector3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal))
        };
        let (ratio, empirical, predicted) = monte_carlo_trace_ratio(
            16,
            20_000,
            &noise,
            PointNoise::Isotropic(sigma),
            &weights,
            true,
            &source,
        );
        assert!(
            (ratio - 1.0).abs() < 0.1,
            "ratio {ratio}: {empirical} vs {predicted}"
        );
        assert!((empirical - predicted).norm() < 0.1 * predicted.norm());
    }

    #[test]
    fn extreme_magnitudes_give_the_same_fit_without_overflow() {
        let mut rng = rng(17);
        let source = random_points(&mut rng, 8);
        let r = random_rotation(&mut rng);
        let target: Vec<_> = source
            .iter()
            .map(|p| r * p + Vector3::new(0.5, 0.25, -1.0))
            .collect();
        let weights: Vec<f64> = (0..8).map(|_| rng.random_range(0.5..2.0)).collect();
        let reference = fit_points(&PointProblem {
            weights: Some(&weights),
            scale: true,
            ..PointProblem::new(&source, &target)
        })
        .expect("valid");
        // Magnitudes whose products (K, Σ W‖x‖²) overflow or underflow unless rescaled, while
        // the singular values themselves stay representable.
        for (ms, mt, mw) in [
            (1e150, 1e100, 1e-200),
            (1e-200, 1e-100, 1e250),
            (1e-150, 1e150, 1e-300),
        ] {
            let s: Vec<_> = source.iter().map(|p| p * ms).collect();
            let t: Vec<_> = target.iter().map(|p| p * mt).collect();
            let w: Vec<_> = weights.iter().map(|x| x * mw).collect();
            let fit = fit_points(&PointProblem {
                weights: Some(&w),
                scale: true,
                noise: Some(PointNoise::Isotropic(0.01 * mt)),
                ..PointProblem::new(&s, &t)
            })
            .expect("valid");
            assert!((fit.fit.rotation - reference.fit.rotation).amax() < 1e-12);
            assert!((fit.scale / (mt / ms) - 1.0).abs() < 1e-12);
            assert!((fit.translation / mt - reference.translation).amax() < 1e-12);
            assert!(fit.rmsd.is_finite() && fit.rmsd <= 1e-12 * mt);
            assert!(fit.rms_angle.expect("covariance").is_finite());
            let expected = reference.fit.singular_values[0] * ms * mt * mw;
            assert!(
                (fit.fit.singular_values[0] / expected - 1.0).abs() < 1e-12,
                "{ms} {mt} {mw}: {:?} vs {expected}",
                fit.fit.singular_values
            );
        }
    }

    #[test]
    fn every_fit_error_is_reported_with_its_field_and_index() {
        let p = [
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::new(0.0, 0.0, 1.0),
        ];
        let ok = PointProblem::new(&p, &p);
        let check = |problem: PointProblem<'_>, expected: FitError, pointer: &str| {
            let error = fit_points(&problem).expect_err("invalid problem");
            assert_eq!(error, expected);
            assert_eq!(error.pointer(), pointer);
            assert!(!error.to_string().is_empty());
        };
        check(
            PointProblem {
                source: &[],
                target: &[],
                translation: false,
                ..ok
            },
            FitError::TooFewPoints {
                field: "source",
                found: 0,
                needed: 1,
            },
            "/source",
        );
        check(
            PointProblem {
                source: &[],
                target: &[],
                ..ok
            },
            FitError::TooFewPoints {
                field: "source",
                found: 0,
                needed: 2,
            },
            "/source",
        );
        check(
            PointProblem {
                source: &p[..1],
                target: &p[..1],
                ..ok
            },
            FitError::TooFewPoints {
                field: "source",
                found: 1,
                needed: 2,
            },
            "/source",
        );
        assert!(
            fit_points(&PointProblem {
                source: &p[..1],
                target: &p[..1],
                translation: false,
                ..ok
            })
            .is_ok()
        );
        check(
            PointProblem {
                target: &p[..2],
                ..ok
            },
            FitError::LengthMismatch {
                field: "target",
                found: 2,
                expected: 3,
            },
            "/target",
        );
        check(
            PointProblem {
                weights: Some(&[1.0, 1.0]),
                ..ok
            },
            FitError::LengthMismatch {
                field: "weights",
                found: 2,
                expected: 3,
            },
            "/weights",
        );
        let covariances = [Matrix3::identity(); 2];
        check(
            PointProblem {
                noise: Some(PointNoise::Covariances(&covariances)),
                ..ok
            },
            FitError::LengthMismatch {
                field: "covariances",
                found: 2,
                expected: 3,
            },
            "/covariances",
        );
        let mut bad = p;
        bad[2].y = f64::NAN;
        check(
            PointProblem { target: &bad, ..ok },
            FitError::NonFinitePoint {
                field: "target",
                index: 2,
                component: 1,
            },
            "/target/2/1",
        );
        bad[1].z = f64::INFINITY;
        check(
            PointProblem { source: &bad, ..ok },
            FitError::NonFinitePoint {
                field: "source",
                index: 1,
                component: 2,
            },
            "/source/1/2",
        );
        check(
            PointProblem {
                weights: Some(&[1.0, -0.5, 1.0]),
                ..ok
            },
            FitError::NegativeWeight {
                index: 1,
                value: -0.5,
            },
            "/weights/1",
        );
        check(
            PointProblem {
                weights: Some(&[1.0, 1.0, f64::NAN]),
                ..ok
            },
            FitError::NonFiniteWeight { index: 2 },
            "/weights/2",
        );
        check(
            PointProblem {
                weights: Some(&[0.0, 0.0, 0.0]),
                ..ok
            },
            FitError::AllWeightsZero,
            "/weights",
        );
        let same = [p[0]; 3];
        check(
            PointProblem {
                source: &same,
                scale: true,
                ..ok
            },
            FitError::ZeroSpread { field: "source" },
            "/source",
        );
        check(
            PointProblem {
                target: &same,
                scale: true,
                ..ok
            },
            FitError::ZeroSpread { field: "target" },
            "/target",
        );
        assert!(
            fit_points(&PointProblem {
                target: &same,
                ..ok
            })
            .is_ok()
        );
        let mut covariances = [Matrix3::identity() * 1e-4; 3];
        covariances[1][(0, 2)] = f64::NAN;
        check(
            PointProblem {
                noise: Some(PointNoise::Covariances(&covariances)),
                ..ok
            },
            FitError::InvalidCovariance {
                index: 1,
                defect: CovarianceDefect::NonFinite,
            },
            "/covariances/1",
        );
        covariances[1] = Matrix3::identity();
        covariances[2][(0, 1)] = 1e-5;
        check(
            PointProblem {
                noise: Some(PointNoise::Covariances(&covariances)),
                ..ok
            },
            FitError::InvalidCovariance {
                index: 2,
                defect: CovarianceDefect::NotSymmetric,
            },
            "/covariances/2",
        );
        covariances[2] = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -0.01));
        check(
            PointProblem {
                noise: Some(PointNoise::Covariances(&covariances)),
                ..ok
            },
            FitError::InvalidCovariance {
                index: 2,
                defect: CovarianceDefect::NotPositiveSemidefinite,
            },
            "/covariances/2",
        );
        for sigma in [-1.0, f64::NAN, f64::INFINITY] {
            let error = fit_points(&PointProblem {
                noise: Some(PointNoise::Isotropic(sigma)),
                ..ok
            })
            .expect_err("invalid sigma");
            assert!(matches!(error, FitError::InvalidNoiseSigma { .. }));
            assert_eq!(error.pointer(), "/noise_sigma");
        }
        let mut k = Matrix3::identity();
        k[(1, 2)] = f64::NEG_INFINITY;
        let error = try_fit_correlation(&k, FitMethod::Svd).expect_err("non-finite K");
        assert_eq!(error, FitError::NonFiniteCorrelation { row: 1, column: 2 });
        assert_eq!(error.pointer(), "/correlation/1/2");
        assert_eq!(error.index(), Some(1));
        assert!(
            fit_correlation(&k, FitMethod::Svd)
                .rotation
                .iter()
                .all(|x| x.is_nan())
        );
    }

    #[test]
    fn printed_covariances_with_small_negative_eigenvalues_are_accepted() {
        let data: Value = serde_json::from_str(COVARIANCE_JSON).expect("covariance.json parses");
        for frame in data["frames"].as_array().expect("frames") {
            for v in frame["covariances"].as_array().expect("covariances") {
                assert_eq!(check_covariance(&matrix(v)), Ok(()));
            }
        }
        assert_eq!(check_covariance(&Matrix3::zeros()), Ok(()));
        assert_eq!(
            check_covariance(&Matrix3::from_diagonal(&Vector3::new(1.0, 0.0, 0.0))),
            Ok(())
        );
    }

    #[test]
    fn the_symmetric_jacobi_eigen_decomposition_is_accurate() {
        let mut rng = rng(18);
        for _ in 0..2000 {
            let a = Matrix4::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
            let s = a + a.transpose();
            let (values, vectors) = symmetric_eigen(s);
            let reconstructed = vectors * Matrix4::from_diagonal(&values) * vectors.transpose();
            assert!((reconstructed - s).amax() < 1e-13 * s.amax());
            assert!((vectors.transpose() * vectors - Matrix4::identity()).amax() < 1e-14);
            assert!(values[0] >= values[1] && values[1] >= values[2] && values[2] >= values[3]);
        }
    }

    #[test]
    fn the_one_sided_jacobi_svd_reconstructs_its_input() {
        let mut rng = rng(19);
        for case in 0..5000 {
            let k = match case % 3 {
                0 => Matrix3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal)),
                1 => random_vector(&mut rng, 1.0).cross_matrix() * random_rotation(&mut rng),
                _ => random_vector(&mut rng, 1.0) * random_vector(&mut rng, 1.0).transpose(),
            };
            let svd = svd3(&k);
            let v = Matrix3::from_columns(&svd.v);
            let u = Matrix3::from_columns(&svd.u);
            let reconstructed =
                v * Matrix3::from_diagonal(&Vector3::from(svd.sigma)) * u.transpose();
            assert!(
                (reconstructed - k).amax() < 1e-14 * (1.0 + k.amax()),
                "case {case}"
            );
            assert!((u.transpose() * u - Matrix3::identity()).amax() < 1e-14);
            assert!((v.transpose() * v - Matrix3::identity()).amax() < 1e-14);
            assert!((u.determinant() - 1.0).abs() < 1e-14);
            assert!((v.determinant() - svd.det_vu).abs() < 1e-14);
            assert!(svd.sigma[0] >= svd.sigma[1] && svd.sigma[1] >= svd.sigma[2]);
        }
    }

    /// The fit of `problem` evaluated directly: global weighted centroids, one centred pass for
    /// K and the source spread, Theorem 1 on K, then the residuals (no shift, no screening).
    fn direct_fit(problem: &PointProblem<'_>) -> (RotationFit, Vector3<f64>, f64, f64) {
        let n = problem.source.len();
        let weight = |i: usize| problem.weights.map_or(1.0, |w| w[i]);
        let total: f64 = (0..n).map(weight).sum();
        let centroid = |points: &[Vector3<f64>]| {
            if problem.translation {
                (0..n).map(|i| points[i] * weight(i)).sum::<Vector3<f64>>() / total
            } else {
                Vector3::zeros()
            }
        };
        let (cs, ct) = (centroid(problem.source), centroid(problem.target));
        let mut k = Matrix3::zeros();
        let mut spread = 0.0;
        for i in 0..n {
            let (s, t) = (problem.source[i] - cs, problem.target[i] - ct);
            k += weight(i) * t * s.transpose();
            spread += weight(i) * s.norm_squared();
        }
        let fit = fit_correlation(&k, problem.method);
        let scale = if problem.scale {
            (fit.rotation.transpose() * k).trace() / spread
        } else {
            1.0
        };
        let residuals: f64 = (0..n)
            .map(|i| {
                let (s, t) = (problem.source[i] - cs, problem.target[i] - ct);
                weight(i) * (t - scale * fit.rotation * s).norm_squared()
            })
            .sum();
        let translation = ct - scale * fit.rotation * cs;
        (fit, translation, scale, (residuals / total).sqrt())
    }

    #[test]
    fn problems_of_all_sizes_match_the_direct_evaluation() {
        let mut rng = rng(22);
        for case in 0..40 {
            // From 2 points (odd and even counts) to a few thousand.
            let n = [2, 255, 256, 257, 511, 513, 1000, 3077][case % 8];
            let offset = [1.0, 10.0, 1e4][case % 3];
            let translation = case % 5 != 0;
            // (Without translation an offset only makes K ill-conditioned.)
            let centre = if translation {
                random_vector(&mut rng, offset)
            } else {
                Vector3::zeros()
            };
            let source: Vec<_> = (0..n)
                .map(|_| centre + random_vector(&mut rng, 1.0))
                .collect();
            let r = random_rotation(&mut rng);
            let s = rng.random_range(0.5..2.0);
            let t = random_vector(&mut rng, 5.0);
            let target: Vec<_> = source
                .iter()
                .map(|p| s * r * p + t + random_vector(&mut rng, 0.01))
                .collect();
            // Some weights zero, also a long run of them.
            let weights: Vec<f64> = (0..n)
                .map(|i| {
                    if (300..600).contains(&i) || rng.random_range(0.0..1.0) < 0.1 {
                        0.0
                    } else {
                        rng.random_range(0.1..3.0)
                    }
                })
                .collect();
            let problem = PointProblem {
                weights: (case % 2 == 0).then_some(weights.as_slice()),
                translation,
                scale: case % 3 == 0,
                method: FitMethod::ALL[case % 3],
                ..PointProblem::new(&source, &target)
            };
            if n == 2 && problem.weights.is_some() && weights[..2].contains(&0.0) {
                continue; // one point left: K = O up to the direct evaluation's round-off
            }
            let fit = fit_points(&problem).expect("valid");
            let (direct, translation, scale, rmsd) = direct_fit(&problem);
            let what = format!("case {case}: n {n}, offset {offset}");
            assert!(
                (fit.fit.rotation - direct.rotation).amax() < 1e-12,
                "{what}"
            );
            for (ours, theirs) in fit.fit.singular_values.iter().zip(&direct.singular_values) {
                assert!(
                    (ours - theirs).abs() <= 1e-12 * direct.singular_values[0],
                    "{what}"
                );
            }
            assert_eq!(fit.fit.rank, direct.rank, "{what}");
            assert!(
                (fit.translation - translation).amax() < 1e-9 * (1.0 + offset),
                "{what}"
            );
            assert!((fit.scale - scale).abs() < 1e-12 * scale, "{what}");
            assert!((fit.rmsd - rmsd).abs() < 1e-12 * (1.0 + rmsd), "{what}");
        }
    }

    #[test]
    fn a_million_collinear_points_far_from_the_origin_are_rank_one() {
        let mut rng = rng(23);
        let r = random_rotation(&mut rng);
        let a = Vector3::new(1e6, -3e5, 7e5) + random_vector(&mut rng, 1e3);
        let d = random_vector(&mut rng, 1.0);
        let n = 1_000_000;
        // Steps of 1/3: the points are not representable, so centring leaves round-off.
        let source: Vec<_> = (0..n).map(|i| a + (i as f64 / 3e5) * d).collect();
        let target: Vec<_> = source
            .iter()
            .map(|p| r * p + Vector3::new(-2e5, 1.5e5, 3e4))
            .collect();
        let weights: Vec<f64> = (0..n).map(|_| rng.random_range(0.5..2.0)).collect();
        for weights in [None, Some(weights.as_slice())] {
            let fit = fit_points(&PointProblem {
                weights,
                ..PointProblem::new(&source, &target)
            })
            .expect("valid");
            // Known to ≈ ε·‖a‖/spread ≈ 1e-10 (the direct evaluation gets ≈ 2e-14).
            assert_rank_one_along(&fit.fit, &(r * d), 1e-10);
            // Input rounding ε·‖a‖ ≈ 2e-10; centroids from 1e6 raw sums alone would err by
            // ≈ 1e-8 (pass 1 sums about the first point instead).
            assert!(fit.rmsd < 1e-9, "rmsd {}", fit.rmsd);
        }
        // And many coincident points are rank 0.
        let (p, q) = (
            Vector3::new(0.1, 1e6 / 3.0, -0.7),
            Vector3::new(2.0 / 3.0, 5.0, 9.1),
        );
        let fit = fit_points(&PointProblem::new(&vec![p; 5000], &vec![q; 5000])).expect("valid");
        assert_eq!(fit.fit.rank, 0);
        assert_eq!(fit.fit.non_unique, Some(NonUnique::AnyRotation));
    }

    #[test]
    fn an_outlying_first_point_does_not_cost_accuracy() {
        // Pass 1 sums about the first point. Here it lies far outside the cloud (with little
        // or no weight): the shifted sums exceed the centred ones by 1e6 to 1e12, and K would
        // lose as many digits to cancellation unless the moments are recomputed about the
        // centroid. The cloud sits at the origin or at 1e6, where centring is exact.
        let mut rng = rng(26);
        let cases = [
            (0.0, 0.0, 1e6),
            (1e-12, 0.0, 1e6),
            (1e-30, 0.0, 1e6),
            (1e-6, 1e6, 1e3),
            (0.0, 1e6, 1e3),
        ];
        for (case, (first_weight, offset, distance)) in cases.into_iter().enumerate() {
            let n = 600;
            let centre = Vector3::new(1.0, -2.0, 0.5) * offset;
            let mut source: Vec<_> = random_points(&mut rng, n)
                .iter()
                .map(|p| p + centre)
                .collect();
            source[0] = centre + Vector3::new(1.0, -2.0, 0.5) * distance;
            let r = random_rotation(&mut rng);
            let target: Vec<_> = source
                .iter()
                .map(|p| r * p + Vector3::new(1.0, 2.0, 3.0) + random_vector(&mut rng, 1e-3))
                .collect();
            let mut weights: Vec<f64> = (0..n).map(|_| rng.random_range(0.5..2.0)).collect();
            weights[0] = first_weight;
            let problem = PointProblem {
                weights: Some(&weights),
                scale: true,
                ..PointProblem::new(&source, &target)
            };
            let fit = fit_points(&problem).expect("valid");
            let (direct, translation, scale, rmsd) = direct_fit(&problem);
            assert_eq!(fit.fit.rank, 3, "case {case}");
            assert!(
                (fit.fit.rotation - direct.rotation).amax() < 1e-12,
                "case {case}"
            );
            assert!((fit.fit.rotation - r).amax() < 1e-3, "case {case}");
            assert!(
                (fit.translation - translation).amax() < 1e-9 * (1.0 + offset),
                "case {case}"
            );
            assert!((fit.scale - scale).abs() < 1e-12, "case {case}");
            assert!((fit.rmsd - rmsd).abs() < 1e-6 * rmsd, "case {case}");
            let sigma = direct.singular_values;
            for (ours, theirs) in fit.fit.singular_values.iter().zip(&sigma) {
                assert!((ours - theirs).abs() < 1e-12 * sigma[0], "case {case}");
            }
        }
    }

    #[test]
    fn the_unscaled_and_the_rescaled_pass_give_the_same_fit() {
        // Data at 2^40 run unscaled, at 2^90 (outside the band) rescaled; the arithmetic
        // differs by powers of two only, so the fits agree to the last bit, with and without
        // weights (whose screens differ).
        let mut rng = rng(24);
        for case in 0..20 {
            let n = [10, 700][case % 2];
            let source = random_points(&mut rng, n);
            let r = random_rotation(&mut rng);
            let target: Vec<_> = source
                .iter()
                .map(|p| r * p + Vector3::new(0.5, 0.25, -1.0) + random_vector(&mut rng, 0.01))
                .collect();
            let weights: Vec<f64> = (0..n).map(|_| rng.random_range(0.5..2.0)).collect();
            let fit_at = |e: i32| {
                let f = power_of_two(e);
                let s: Vec<_> = source.iter().map(|p| p * f).collect();
                let t: Vec<_> = target.iter().map(|p| p * f).collect();
                let w: Vec<_> = weights.iter().map(|x| x * f).collect();
                fit_points(&PointProblem {
                    weights: (case % 4 < 2).then_some(w.as_slice()),
                    scale: case % 3 == 0,
                    ..PointProblem::new(&s, &t)
                })
                .expect("valid")
            };
            let (inside, outside) = (fit_at(40), fit_at(90));
            assert_eq!(inside.fit.rotation, outside.fit.rotation, "case {case}");
            assert_eq!(inside.scale, outside.scale, "case {case}");
            assert_eq!(inside.translation * power_of_two(50), outside.translation);
            assert_eq!(inside.rmsd * power_of_two(50), outside.rmsd);
            // K scales with the weights too (2^50 each, when given).
            let k_scale = power_of_two(if case % 4 < 2 { 150 } else { 100 });
            let sigma = inside.fit.singular_values.map(|s| s * k_scale);
            assert_eq!(sigma, outside.fit.singular_values, "case {case}");
        }
    }

    #[test]
    fn errors_among_many_points_name_the_first_bad_element() {
        let mut rng = rng(25);
        let n = 2000;
        let source = random_points(&mut rng, n);
        let target = random_points(&mut rng, n);
        let weights = vec![1.0; n];
        let ok = PointProblem {
            weights: Some(&weights),
            ..PointProblem::new(&source, &target)
        };
        let mut bad_source = source.clone();
        bad_source[1500].x = f64::NAN;
        bad_source[1700].z = f64::INFINITY;
        let mut bad_target = target.clone();
        bad_target[900].y = f64::NEG_INFINITY;
        let mut bad_weights = weights.clone();
        bad_weights[1200] = -1.0;
        bad_weights[1900] = f64::NAN;
        let pointer = |problem: PointProblem<'_>| {
            fit_points(&problem).expect_err("invalid problem").pointer()
        };
        assert_eq!(
            pointer(PointProblem {
                source: &bad_source,
                ..ok
            }),
            "/source/1500/0"
        );
        assert_eq!(
            pointer(PointProblem {
                target: &bad_target,
                ..ok
            }),
            "/target/900/1"
        );
        assert_eq!(
            pointer(PointProblem {
                source: &bad_source,
                target: &bad_target,
                ..ok
            }),
            "/target/900/1"
        );
        assert_eq!(
            pointer(PointProblem {
                source: &bad_source,
                weights: Some(&bad_weights),
                ..ok
            }),
            "/weights/1200"
        );
        bad_weights[1200] = 1.0;
        assert_eq!(
            pointer(PointProblem {
                weights: Some(&bad_weights),
                ..ok
            }),
            "/weights/1900"
        );
        let mut covariances = vec![Matrix3::identity() * 1e-4; n];
        covariances[1400][(0, 1)] = 1.0;
        assert_eq!(
            pointer(PointProblem {
                source: &bad_source,
                noise: Some(PointNoise::Covariances(&covariances)),
                ..ok
            }),
            "/covariances/1400"
        );
        let zeros = vec![0.0; n];
        assert_eq!(
            pointer(PointProblem {
                weights: Some(&zeros),
                ..ok
            }),
            "/weights"
        );
        // A huge but finite coordinate is no error (it takes the rescaled pass).
        let mut huge = source.clone();
        huge[1999].y = 1e300;
        assert!(
            fit_points(&PointProblem {
                source: &huge,
                ..ok
            })
            .is_ok()
        );
    }

    #[test]
    fn method_names_match_the_request_spelling() {
        let names = FitMethod::ALL.map(FitMethod::name);
        assert_eq!(names, ["svd", "polar", "quaternion"]);
        assert_eq!(FitMethod::default(), FitMethod::Svd);
    }
}

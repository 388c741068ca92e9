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
//! Numerics. The decompositions are those of [`crate::geometry::linalg`]: a one-sided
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
//!
//! | module | what |
//! |---|---|
//! | this one | the types and entry points |
//! | `points` | validation, the choice of units, everything after pass 1 |
//! | `moments` | the passes over the points: moments, screen, residuals |
//! | `diagnostics` | rank and uniqueness of Theorem 1, dispatch to a solver |
//! | `solvers` | Theorems 1–3 and the rank-1 optimum |
//! | `covariance` | the N-point covariance V\[R\] |

mod covariance;
mod diagnostics;
mod error;
mod moments;
mod points;
mod solvers;
#[cfg(test)]
mod tests;

pub use crate::geometry::linalg::CovarianceDefect;
pub use error::{FitError, FitField};

use nalgebra::{Matrix3, Vector3};

/// Relative rank tolerance: σᵢ counts towards the rank when σᵢ > `RANK_RTOL`·σ₁.
///
/// Singular values of exactly degenerate data (collinear or coplanar points) come out of
/// floating point as 1e-16…1e-13·σ₁ (input rounding of non-representable coordinates,
/// centring, summation over up to 10⁶ points grows like √N·ε). 1e-10 sits three orders of
/// magnitude above that and far below any geometry a caller means: a spread of 1e-10 of the
/// main spread fixes the rotation about the line no better than round-off does. The same
/// tolerance decides whether σ₂ > σ₃ is a simple root in Theorem 1's uniqueness condition.
pub const RANK_RTOL: f64 = 1e-10;

/// A matrix with max |MᵀM − I| at most this and det M > 0 is returned unchanged by
/// [`nearest_rotation`]: rotations built from unit quaternions or parsed from 17-digit decimal
/// text are orthonormal to ≤ 6ε, and the projection would move them by less than its own
/// round-off (≈ 1e-15).
const ROTATION_EXACT_TOL: f64 = 16.0 * f64::EPSILON;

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

    /// The method's short name (`"svd"`, `"polar"`, `"quaternion"`).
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
    /// Every target point has covariance σ²I (σ in target units).
    Isotropic(f64),
    /// One symmetric PSD 3×3 covariance V\[mα\] per target point
    /// ([`crate::geometry::linalg::check_covariance`]).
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
    diagnostics::solve(k, method, 0.0)
}

/// [`fit_correlation`] for a K that may not be finite: a non-finite entry is an error.
///
/// # Errors
///
/// [`FitError::NonFiniteCorrelation`] naming the first (row-major) NaN or infinite entry.
pub fn try_fit_correlation(k: &Matrix3<f64>, method: FitMethod) -> Result<RotationFit, FitError> {
    // Kᵀ iterated column-major is K row-major: entry p is (row p / 3, column p % 3).
    match k.transpose().iter().position(|x| !x.is_finite()) {
        Some(p) => Err(FitError::NonFiniteCorrelation {
            row: p / 3,
            column: p % 3,
        }),
        None => Ok(fit_correlation(k, method)),
    }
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
    let covariances = points::check_shape(problem)?;
    match problem.weights {
        Some(weights) => points::fit_weighted(problem, weights, covariances),
        None => points::fit_weighted(problem, moments::Unweighted, covariances),
    }
}

//! Rotation means and medians of a weighted set — the chordal L2 mean (scipy's `Rotation.mean`,
//! [Markley07]), the geodesic L2 (Karcher) mean, the geodesic L1 median and the chordal L1
//! median [Hartley13] — with a test of whether the minimiser is unique, and the spread of the set
//! about a rotation under the Huynh 2009 metrics.
//!
//! Sources: R. Hartley, J. Trumpf, Y. Dai, H. Li, *Rotation Averaging*, IJCV 103 (2013)
//! (`[Hartley13]`); F. L. Markley, Y. Cheng, J. L. Crassidis, Y. Oshman, *Averaging Quaternions*,
//! J. Guidance, Control, and Dynamics 30(4) (2007) (`[Markley07]`); Y. Vardi, C.-H. Zhang, *The
//! multivariate L1-median and associated data depth*, PNAS 97 (2000) (`[VardiZhang00]`), for the
//! Weiszfeld step at a data point; K. Kanatani 1994 Theorem 1 / Theorem 3 for the projection onto
//! SO(3) (`[Kanatani94]`); Huynh 2009 for the metrics (`[Huynh09]`).
//!
//! [`rotation_mean`] answers one set; [`rotation_means`] many, with the same results bit for bit:
//! four sets of 4 to 256 rotations at a time take their passes, M′ and their 4×4 squarings in
//! the lanes of one register (`passes::set_moments`,
//! `passes::set_sin2_sums`, `linalg::dominant_rows_upper`), eight at a time in 512-bit
//! registers where the CPU has AVX-512 (`passes::set_moments_eight`, …,
//! `linalg::dominant_rows_upper_wide`), which is what a list request calls.
//!
//! # The four problems
//!
//! Every objective is a weighted sum over the set of a function of one number, the half-angle
//! hᵢ ∈ [0, π/2] of the relative rotation q*qᵢ (Φ3 of [Huynh09 eq 19]); θᵢ = 2hᵢ is Φ6:
//!
//! ```text
//! method            minimises over R ∈ SO(3)        as a function of hᵢ        [Huynh09]
//! chordal           Σ wᵢ ‖R − Rᵢ‖²_F = Σ wᵢ Φ5²     8 Σ wᵢ sin² hᵢ              eq 21, eq 33
//! geodesic          Σ wᵢ ‖log(RᵀRᵢ)‖² = Σ wᵢ Φ6²    4 Σ wᵢ hᵢ²                 eq 23, eq 34
//! geodesic_median   Σ wᵢ Φ6                         2 Σ wᵢ hᵢ
//! chordal_median    Σ wᵢ Φ5                         2√2 Σ wᵢ sin hᵢ
//! ```
//!
//! - **chordal** [Markley07 eqs 12–13] [Hartley13 §5.3, Thm 5.3]: sin² h = 1 − (q·qᵢ)², so the
//!   minimiser maximises qᵀ M q with M = Σ wᵢ qᵢqᵢᵀ: the unit eigenvector of M for its largest
//!   eigenvalue. Closed form, one pass and one 4×4 symmetric eigensolve (repeated squaring when
//!   λ₁ is certified simple, Jacobi otherwise: [`super::linalg::dominant_eigen_psd4`]); it is
//!   what scipy's `Rotation.mean` computes.
//! - **geodesic** (the Karcher mean) [Hartley13 §6.1, Alg. 1]: Newton steps on so(3) (below).
//! - **geodesic_median** [Hartley13 §6.3, Alg. 2]: Weiszfeld on SO(3), with Newton steps where
//!   the objective is smooth and the guard of [VardiZhang00] at a data point.
//! - **chordal_median**: majorise–minimise (Weiszfeld in ℝ⁹ with the projection of
//!   [Kanatani94 Thm 1] onto SO(3), in its quaternion form [Kanatani94 Thm 3]), with Newton steps
//!   where they lower the objective.
//!
//! # The iterations (geodesic, geodesic_median, chordal_median)
//!
//! They work on the objective F(q) = Σ wᵢ ρ(θᵢ), ρ(θ) = θ², θ or 2√2 sin(θ/2), in the
//! coordinates q ⊗ exp(ξ) about the current rotation q (ξ ∈ so(3) ≅ ℝ³, the right-trivialised
//! tangent space, in which q ⊗ exp(tξ) is a geodesic). With vᵢ = log(q* qᵢ) = θᵢuᵢ, and because
//! SO(3) with this metric is locally the 3-sphere of radius 2 (sectional curvature ¼), the
//! gradient and the Hessian are exact and cheap:
//!
//! ```text
//! −∇F = Σ wᵢ ρ′(θᵢ) uᵢ                                          (the "pull")
//! ∇²F = Σ wᵢ [ ρ″(θᵢ) uᵢuᵢᵀ + ρ′(θᵢ) · ½cot(θᵢ/2) · (I − uᵢuᵢᵀ) ]  (Hess θ = ½cot(θ/2)(I − uuᵀ))
//! Newton:      ξ = (∇²F)⁻¹ (−∇F)            when ∇²F is positive definite and F goes down
//! fallback:    geodesic         ξ = Σ wᵢvᵢ / Σ wᵢ                         [Hartley13 Alg. 1]
//!              geodesic_median  ξ = Σ (wᵢ/θᵢ) vᵢ / Σ (wᵢ/θᵢ)              [Hartley13 Alg. 2]
//!              chordal_median   q ← top eigenvector of Σ (wᵢ/sin hᵢ) qᵢqᵢᵀ  (majorise–minimise)
//! ```
//!
//! Every accepted step lowers F (up to its rounding): a Newton step that would not is replaced
//! by the fallback, and the fallback is halved until it does. Where ∇²F has a clearly negative
//! eigenvalue (the chordal median, whose radial curvature −(√2/2) sin hᵢ is negative, between
//! two data points), a step along that eigenvector, of the length of the spread and halved until
//! F clearly goes down, comes before the fallback, which would only crawl there. The fallbacks are descent
//! methods in exact arithmetic (majorise–minimise: for the chordal median
//! ‖R − Rᵢ‖ ≤ ‖R − Rᵢ‖²/(2‖R_k − Rᵢ‖) + ‖R_k − Rᵢ‖/2, whose weighted sum is minimised exactly by
//! the weighted chordal mean), and Newton makes the convergence quadratic where the minimiser
//! is a smooth point. **Start**: the chordal mean, because it is the *global* minimiser of a
//! closely related objective (sin²h against h²: they agree to fourth order in the spread), found
//! in closed form and in one pass, so it lies in the basin of the global minimum for any set
//! concentrated enough for the mean to be meaningful, and is within O(spread³) of the Karcher
//! mean; a data point or the identity would not be.
//!
//! **Data points** (medians only; F is not differentiable there). At a rotation that coincides
//! with data of total weight w_K, the subgradient condition [VardiZhang00 Thm 1] decides:
//!
//! ```text
//! ‖Σ_{i∉K} wᵢ ρ′(θᵢ) uᵢ‖ ≤ ρ′(0) w_K      ⟺      the data point is a minimiser
//! ```
//!
//! (ρ′(0) = 1 for Φ6, √2 for Φ5). If it fails, the step is the fallback over the other data,
//! shortened by the factor 1 − ρ′(0)w_K/‖pull‖ [VardiZhang00 eq 2.5]. When an iterate comes
//! within [`NEAR_DATA_RTOL`] of the spread of a data point, the condition is also tested at that
//! data point, and the iteration stops there if it holds (an exact data point is returned):
//! Weiszfeld converges slowly onto a data-point median, Ostresh's observation.
//!
//! **Convergence**: a step ‖ξ‖ ≤ max([`STEP_RTOL`]·s, [`STEP_ATOL`]), s = Σ wᵢθᵢ / Σ wᵢ the mean
//! distance of the data from the iterate, is applied and ends the iteration; so does the
//! data-point condition, or a state from which no step lowers F beyond its rounding.
//! `converged` is false only when [`MAX_ITERATIONS`] steps were taken without that.
//!
//! # Uniqueness
//!
//! - chordal: the minimiser is unique (as a rotation, q ~ −q) iff λ₁ > λ₂ for M; a relative
//!   gap (λ₁ − λ₂)/λ₁ ≤ [`GAP_RTOL`] is a tie, and every unit vector of the eigenspace is a
//!   minimiser (two rotations π apart: a whole circle of rotations; a symmetric set such as a
//!   finite rotation group, whose M is a multiple of I or of a plane projection: all of them).
//! - the iterative methods: (1) when the chordal mean ties, the iteration is started from every
//!   tied eigenvector eₖ and from (e₁ ± eₖ)/√2 as well; two runs ending at distinct rotations
//!   (more than [`DISTINCT_RTOL`]·s apart) whose objectives agree to [`TIE_RTOL`] show distinct
//!   minimisers. (2) A run that steps off a saddle along negative curvature (no slope along
//!   the axis to [`DISTINCT_RTOL`]; e.g. the chordal median from the midpoint of two rotations)
//!   is repeated from the mirror point on the other side, and (1) applies to the two runs. (3) At the minimiser, a Hessian eigenvalue
//!   ≤ [`FLAT_RTOL`]·λ_max (or, at a data point whose subgradient condition is tight to
//!   [`FLAT_RTOL`], a vanishing curvature of the other terms along the pull) is a flat
//!   direction: a continuum of minimisers (the geodesic median of two rotations is the whole
//!   geodesic segment between them).
//!
//!   This detects the non-uniqueness of symmetric and degenerate configurations, which is what
//!   these tests are for. It is not a certificate of global uniqueness for widely spread sets
//!   (which can have separate local minima with different objective values: the one found
//!   from the chordal mean is returned).
//!
//! # Numerics
//!
//! Relative rotations are never formed as products of O(1) numbers that cancel: with
//! σ = sign(q·qᵢ) and d = σqᵢ − q (exact or nearly so for nearby rotations), the vector part of
//! q* ⊗ σqᵢ is q_w d_v − d_w q_v − q_v × d_v (the q* ⊗ q term vanishes identically), so it keeps
//! its relative accuracy however small it is, and hᵢ = atan2(|v|, |q·qᵢ|). The chordal pass
//! likewise accumulates the moments of dᵢ = σᵢqᵢ − r about a data rotation r and forms M in
//! r's frame, where its small entries are relatively accurate and both eigensolvers (squaring
//! and Jacobi) keep them so; a cluster of spread 1e-9 rad gets its mean to round-off
//! (≈ 1e-16 rad), not to ε/spread. The chordal objective is 8 Σ wᵢ sin² hᵢ with
//! sin² h = |d|² − (q·d)² (no arctangent; `passes`). Weights are divided by the largest one (results do not depend on their scale), so
//! no sum overflows.
// Indexing here is over fixed-size arrays (4-vectors, 4×4 and 3×3 matrices, the ten entries of
// a symmetric 4×4) with constant or loop indices, never with request data: the crate-wide
// `indexing_slicing` lint is relaxed for this module only, as in `fit`.
#![allow(clippy::indexing_slicing)]

mod passes;
mod solver;
mod spread;
#[cfg(test)]
mod tests;

pub use spread::{Spread, spread};

use super::linalg::{
    DOMINANT_LANES, dominant_row_psd4, dominant_rows_psd4, dominant_rows_upper,
    dominant_rows_upper_wide, symmetric_eigen, wide_squarings,
};
use super::rotation::{UnitQuat, quat_mul};
use super::simd::Simd;
use nalgebra::{Matrix4, Vector3, Vector4};
use std::fmt;

/// Relative eigen-gap below which the chordal mean is not unique: (λ₁ − λ₂)/λ₁ ≤ this is a tie.
///
/// The entries of M carry a rounding error of ≈ ε·log₂(n)·λ₁ (blocked summation) and the
/// Jacobi eigenvalues ≈ 4ε·λ₁ more, so an exact tie (a symmetric set) comes out with a gap of
/// 1e-16…1e-14; 1e-10 is four orders above that, and a gap this small determines the
/// eigenvector only to ε/1e-10 ≈ 1e-6 anyway. The same value as the fit module's `RANK_RTOL`.
pub const GAP_RTOL: f64 = 1e-10;

/// Two minimisers found from different starts tie when their objectives agree to this
/// (relative): objectives are sums of non-negative terms, accurate to a few ε each, so exactly
/// symmetric sets tie to ≈ 1e-15, while 1e-10 is well below any asymmetry a caller means.
pub const TIE_RTOL: f64 = 1e-10;

/// Two minimisers are distinct when more than this times the spread s apart: converged runs
/// agree to ≈ [`STEP_RTOL`]·s, six orders below.
pub const DISTINCT_RTOL: f64 = 1e-6;

/// A Hessian eigenvalue ≤ this times the largest is a flat direction (a continuum of
/// minimisers); a subgradient condition tight to this relative margin is tested for flatness.
/// Exactly degenerate sets give ≈ 1e-16; the value matches [`GAP_RTOL`].
pub const FLAT_RTOL: f64 = 1e-10;

/// Relative step tolerance: the iteration ends after a step ‖ξ‖ ≤ `STEP_RTOL`·s (s the mean
/// distance of the data from the iterate). The step is computed from relatively accurate
/// relative rotations, so its rounding is ≈ a few ε·s; 1e-12 stays far above that. After a
/// Newton step this small the error left is of order (1e-12)²·s (quadratic convergence); after
/// a fallback step, of order 1e-12·s·r/(1 − r) for a contraction rate r.
pub const STEP_RTOL: f64 = 1e-12;

/// Absolute step tolerance (radians): a unit quaternion's components are spaced ≈ ε/2 apart,
/// so a rotation can be moved by no less than ≈ ε; a step below 2ε cannot improve the iterate.
pub const STEP_ATOL: f64 = 2.0 * f64::EPSILON;

/// Iteration limit (accepted steps) of one run. Newton runs take 3–10 steps and the guarded
/// fallbacks rarely more than a few dozen (see the tests); the limit only bounds the work on
/// a pathological input, whose result is then reported with `converged: false`.
pub const MAX_ITERATIONS: usize = 500;

/// Halvings of a fallback step before the iteration concludes that no step lowers the
/// objective (2⁻⁴⁰ ≈ 1e-12 of the step: below that the change is rounding).
const MAX_HALVINGS: usize = 40;

/// A step is accepted when F does not rise by more than this relative amount: F is a sum of
/// non-negative terms, each accurate to a few ε, so a smaller rise is rounding.
const OBJECTIVE_SLACK: f64 = 8.0 * f64::EPSILON;

/// Medians: a data point within this fraction of the spread s of the iterate has its
/// subgradient condition tested (one extra pass); Weiszfeld approaches a data-point median
/// slowly, and within 1% of the spread it is cheaper to test the point than to go on.
pub const NEAR_DATA_RTOL: f64 = 1e-2;

/// A data rotation this close (radians) to the iterate is at it: 1/θ² stays below 2¹⁰⁰⁰, so
/// the Weiszfeld weights and the Hessian stay finite (distinct unit quaternions are otherwise
/// at least ≈ 1e-300 apart, and no meaningful rotation is resolved better than ≈ 1e-16).
const COINCIDENT_ANGLE: f64 = 3.054936363499605e-151; // 2⁻⁵⁰⁰

/// How a mean is defined (the objective it minimises).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum MeanMethod {
    /// Minimises Σ wᵢ Φ5²: the dominant eigenvector of Σ wᵢ qᵢqᵢᵀ, scipy's `Rotation.mean`
    /// [Markley07 eq 13].
    #[default]
    Chordal,
    /// The Karcher mean, minimising Σ wᵢ Φ6² [Hartley13 §6.1].
    Geodesic,
    /// The geodesic L1 median, minimising Σ wᵢ Φ6 [Hartley13 §6.3].
    GeodesicMedian,
    /// The chordal L1 median, minimising Σ wᵢ Φ5.
    ChordalMedian,
}

impl MeanMethod {
    /// All four, the default first.
    pub const ALL: [MeanMethod; 4] = [
        MeanMethod::Chordal,
        MeanMethod::Geodesic,
        MeanMethod::GeodesicMedian,
        MeanMethod::ChordalMedian,
    ];

    /// The name in requests and responses.
    pub fn name(self) -> &'static str {
        match self {
            MeanMethod::Chordal => "chordal",
            MeanMethod::Geodesic => "geodesic",
            MeanMethod::GeodesicMedian => "geodesic_median",
            MeanMethod::ChordalMedian => "chordal_median",
        }
    }

    /// Parses a name (case-sensitive).
    ///
    /// # Errors
    /// [`UnknownMeanMethod`] for anything else.
    pub fn parse(s: &str) -> Result<Self, UnknownMeanMethod> {
        MeanMethod::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| UnknownMeanMethod(s.to_owned()))
    }

    /// The Huynh metric whose weighted sum (or sum of squares) the method minimises.
    pub fn metric(self) -> super::distance::Metric {
        match self {
            MeanMethod::Chordal | MeanMethod::ChordalMedian => super::distance::Metric::Frobenius,
            MeanMethod::Geodesic | MeanMethod::GeodesicMedian => super::distance::Metric::Geodesic,
        }
    }

    /// The power of the metric in the objective: 2 for the means, 1 for the medians.
    pub fn power(self) -> u32 {
        match self {
            MeanMethod::Chordal | MeanMethod::Geodesic => 2,
            MeanMethod::GeodesicMedian | MeanMethod::ChordalMedian => 1,
        }
    }
}

unknown_name_error!(
    /// A method name that is none of the four.
    pub struct UnknownMeanMethod(pub String),
    "unknown mean method",
    "expected one of chordal, geodesic, geodesic_median, chordal_median"
);

/// Why a set of rotations and weights has no mean.
#[derive(Debug, Clone, PartialEq)]
pub enum MeanError {
    /// The set has no rotations.
    Empty,
    /// The weights do not have one entry per rotation.
    WeightCountMismatch {
        /// The number of rotations.
        rotations: usize,
        /// The number of weights.
        weights: usize,
    },
    /// Weight `index` is NaN or infinite.
    NonFiniteWeight {
        /// Which weight.
        index: usize,
    },
    /// Weight `index` is negative.
    NegativeWeight {
        /// Which weight.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// Every weight is zero, so no rotation counts.
    AllWeightsZero,
    /// The spread under Φ1 was asked for without an Euler sequence.
    EulerSequenceRequired,
}

impl fmt::Display for MeanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Empty => write!(f, "the mean of an empty set of rotations is undefined"),
            Self::WeightCountMismatch { rotations, weights } => write!(
                f,
                "{weights} weights for {rotations} rotations: give one weight per rotation"
            ),
            Self::NonFiniteWeight { index } => write!(f, "weight {index} is not finite"),
            Self::NegativeWeight { index, value } => {
                write!(
                    f,
                    "weight {index} is negative ({value}): weights must be ≥ 0"
                )
            }
            Self::AllWeightsZero => write!(
                f,
                "every weight is zero: at least one rotation must have a positive weight"
            ),
            Self::EulerSequenceRequired => write!(
                f,
                "the spread under the euler metric (phi1) needs an Euler sequence"
            ),
        }
    }
}

impl std::error::Error for MeanError {}

/// Why the minimiser is not unique (the returned mean is still a minimiser).
#[derive(Debug, Clone, PartialEq)]
pub enum NonUniqueMean {
    /// The largest eigenvalue of Σ wᵢqᵢqᵢᵀ is `multiplicity`-fold (relative gap ≤
    /// [`GAP_RTOL`]): every unit quaternion of its eigenspace is a chordal mean.
    EigenvalueTie {
        /// The dimension of the eigenspace (2, 3 or 4).
        multiplicity: usize,
        /// (λ₁ − λ₂)/λ₁ as computed.
        relative_gap: f64,
    },
    /// Another rotation, found from another start, attains the same objective (within
    /// [`TIE_RTOL`]).
    DistinctMinimisers {
        /// That other minimiser.
        other: UnitQuat,
        /// Its geodesic distance Φ6 from the mean (radians).
        distance: f64,
    },
    /// The objective is flat to second order along `axis` at the mean (a Hessian eigenvalue
    /// ≤ [`FLAT_RTOL`]·λ_max): the rotations R·exp(t[axis]×) for small t are minimisers too.
    FlatDirection {
        /// Unit rotation axis in the mean's own frame (R·exp(t[axis]×)).
        axis: Vector3<f64>,
    },
}

impl fmt::Display for NonUniqueMean {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::EigenvalueTie {
                multiplicity,
                relative_gap,
            } => write!(
                f,
                "the largest eigenvalue of Σ wᵢqᵢqᵢᵀ is {multiplicity}-fold (relative gap \
                 {relative_gap:e} ≤ {GAP_RTOL:e}): every unit quaternion of its eigenspace is a \
                 minimiser, e.g. two rotations π apart or a symmetric set"
            ),
            Self::DistinctMinimisers { other, distance } => {
                let [w, x, y, z] = other.canonical();
                write!(
                    f,
                    "another rotation [{w}, {x}, {y}, {z}], {distance} rad from the mean, attains \
                     the same objective (relative difference ≤ {TIE_RTOL:e}): the set is \
                     symmetric or degenerate"
                )
            }
            Self::FlatDirection { axis } => write!(
                f,
                "the objective is flat about the axis [{}, {}, {}] (in the mean's frame): a \
                 continuum of rotations minimises it, e.g. every rotation on the geodesic \
                 between two rotations for the geodesic median",
                axis.x, axis.y, axis.z
            ),
        }
    }
}

/// A mean or median and how it was found.
#[derive(Debug, Clone, PartialEq)]
pub struct MeanResult {
    /// The mean rotation (a minimiser of the method's objective; see `unique`).
    pub mean: UnitQuat,
    /// The method.
    pub method: MeanMethod,
    /// Steps taken: 0 for the chordal mean (closed form); for the iterative methods the
    /// accepted steps, summed over every start tried (more than one only when the set may have
    /// several minimisers, see the module documentation). 0 or 1 for a single rotation.
    pub iterations: usize,
    /// False only when an iteration stopped at [`MAX_ITERATIONS`] without meeting its
    /// convergence test.
    pub converged: bool,
    /// Whether the minimiser is unique (as a rotation: q and −q are one).
    pub unique: bool,
    /// Why it is not unique (`None` when `unique`).
    pub reason: Option<NonUniqueMean>,
    /// The objective at the mean with the weights as given: Σ wᵢ Φ5² (chordal), Σ wᵢ Φ6²
    /// (geodesic), Σ wᵢ Φ6 (geodesic_median) or Σ wᵢ Φ5 (chordal_median).
    pub objective: f64,
}

/// Validated weights, divided by the largest so that every sum stays finite.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Weights<'a> {
    /// Every rotation counts once.
    Unit,
    /// Weights as given and their largest value (> 0).
    Given { values: &'a [f64], max: f64 },
}

impl<'a> Weights<'a> {
    /// Checks the weights against `n` rotations.
    pub(crate) fn new(n: usize, weights: Option<&'a [f64]>) -> Result<Self, MeanError> {
        if n == 0 {
            return Err(MeanError::Empty);
        }
        let Some(values) = weights else {
            return Ok(Weights::Unit);
        };
        if values.len() != n {
            return Err(MeanError::WeightCountMismatch {
                rotations: n,
                weights: values.len(),
            });
        }
        let mut max = 0.0_f64;
        for (index, &value) in values.iter().enumerate() {
            if !value.is_finite() {
                return Err(MeanError::NonFiniteWeight { index });
            }
            if value < 0.0 {
                return Err(MeanError::NegativeWeight { index, value });
            }
            max = max.max(value);
        }
        if max == 0.0 {
            return Err(MeanError::AllWeightsZero);
        }
        Ok(Weights::Given { values, max })
    }

    /// The factor that turns scaled sums back into sums with the weights as given.
    pub(crate) fn scale(&self) -> f64 {
        match *self {
            Weights::Unit => 1.0,
            Weights::Given { max, .. } => max,
        }
    }

    /// Calls `f(index, rotation, scaled weight)` for every rotation, with the weight a constant
    /// 1 in the unweighted case (one loop per case).
    #[inline(always)]
    pub(crate) fn for_each(
        &self,
        rotations: &[UnitQuat],
        mut f: impl FnMut(usize, &UnitQuat, f64),
    ) {
        match *self {
            Weights::Unit => {
                for (i, q) in rotations.iter().enumerate() {
                    f(i, q, 1.0);
                }
            }
            Weights::Given { values, max } => {
                for (i, (q, w)) in rotations.iter().zip(values).enumerate() {
                    f(i, q, w / max);
                }
            }
        }
    }

    /// The scaled weight of rotation `i` (1 without weights), as [`Weights::for_each`] gives it.
    #[inline(always)]
    pub(crate) fn at(&self, i: usize) -> f64 {
        match *self {
            Weights::Unit => 1.0,
            Weights::Given { values, max } => values.get(i).map_or(0.0, |w| w / max),
        }
    }

    /// The index of the first rotation with a positive weight.
    fn first_positive(&self) -> usize {
        match *self {
            Weights::Unit => 0,
            Weights::Given { values, .. } => values.iter().position(|&w| w > 0.0).unwrap_or(0),
        }
    }
}

/// The mean (or median) of `rotations` under `method`, with optional non-negative `weights`
/// (one per rotation; they count as multiplicities, a zero weight removes a rotation).
///
/// ```text
/// chordal          argmax qᵀ(Σ wᵢqᵢqᵢᵀ)q        [Markley07 eq 13]
/// geodesic         argmin Σ wᵢ Φ6(R, Rᵢ)²       [Hartley13 §6.1]
/// geodesic_median  argmin Σ wᵢ Φ6(R, Rᵢ)        [Hartley13 §6.3]
/// chordal_median   argmin Σ wᵢ Φ5(R, Rᵢ)
/// ```
///
/// The work is two passes over the set for the chordal mean (its moments, then its objective;
/// on every core from 65,536 rotations), plus a few passes per iteration for the others (no
/// allocation); a single rotation is returned as it is.
/// For the spread of the set about the result, call [`spread`] with `result.mean`.
///
/// # Errors
/// [`MeanError::Empty`], [`MeanError::WeightCountMismatch`], [`MeanError::NonFiniteWeight`],
/// [`MeanError::NegativeWeight`] (first offending index), [`MeanError::AllWeightsZero`].
///
/// # Example
/// ```
/// use nalgebra::Vector3;
/// use rotation_service::geometry::mean::{MeanMethod, rotation_mean};
/// use rotation_service::geometry::rotation::UnitQuat;
/// let z = |t: f64| UnitQuat::from_axis_angle(&Vector3::z(), t).unwrap();
/// let set = [z(0.1), z(0.2), z(0.6)];
/// let mean = rotation_mean(&set, None, MeanMethod::Geodesic).unwrap();
/// assert!((mean.mean.angle() - 0.3).abs() < 1e-15); // rotations about one axis: the mean angle
/// let median = rotation_mean(&set, None, MeanMethod::GeodesicMedian).unwrap();
/// assert_eq!(median.mean, z(0.2)); // the middle one, exactly
/// ```
pub fn rotation_mean(
    rotations: &[UnitQuat],
    weights: Option<&[f64]>,
    method: MeanMethod,
) -> Result<MeanResult, MeanError> {
    let w = Weights::new(rotations.len(), weights)?;
    let setup = ChordalSetup::new(rotations, &w);
    let chordal = setup.finish(dominant_row_psd4(&setup.mp));
    Ok(from_chordal(rotations, &w, method, &chordal))
}

/// One set of [`rotation_means`]: its rotations, optional weights and method, as the
/// arguments of [`rotation_mean`].
#[derive(Debug, Clone, Copy)]
pub struct MeanInput<'a> {
    /// The rotations.
    pub rotations: &'a [UnitQuat],
    /// One non-negative weight per rotation, or `None` for all 1.
    pub weights: Option<&'a [f64]>,
    /// The method.
    pub method: MeanMethod,
}

/// [`rotation_mean`] of every set, in order, with the same results bit for bit; faster for
/// many small sets, whose chordal means (every method starts from the chordal mean) are found
/// four or eight at a time in the lanes of one register instead of one after another (see the
/// module documentation).
///
/// # Errors
/// Each set's entry is [`rotation_mean`]'s error for it.
pub fn rotation_means(sets: &[MeanInput<'_>]) -> Vec<Result<MeanResult, MeanError>> {
    let simd = Simd::detect();
    // Where the CPU has AVX-512, two groups of four that the lanes take are solved as eight
    // sets in the lanes of 512-bit registers, from the passes to the results. A next group
    // that the lanes do not take is asked again as the next `group`: `Prepared::new` declines
    // before any pass (length, weight checks), so that repeats only those checks (holding a
    // prepared group over to the next turn instead costs more, in its copies).
    let wide = wide_squarings(simd);
    let mut out = Vec::with_capacity(sets.len());
    let mut rest = sets;
    while !rest.is_empty() {
        let (group, tail) = rest.split_at(rest.len().min(DOMINANT_LANES));
        rest = tail;
        let Some(a) = Prepared::new(simd, group) else {
            set_by_set(group, &mut out);
            continue;
        };
        if wide
            && let Some(next) = tail.get(..DOMINANT_LANES)
            && let Some(b) = Prepared::new(simd, next)
        {
            LaneGroup::eight(simd, a.join(b)).solve_eight(simd, &mut out);
            rest = &tail[DOMINANT_LANES..];
            continue;
        }
        LaneGroup::four(simd, a).solve_four(simd, &mut out);
    }
    out
}

/// The sets of a group that the lanes do not take, one by one (their squarings still four at
/// a time): each set's result or error, appended to `out`.
fn set_by_set<'a>(group: &[MeanInput<'a>], out: &mut Vec<Result<MeanResult, MeanError>>) {
    // Each set's pass and M′ (the valid ones' in the lanes, in order), or its error.
    let mut setups: [Result<(Weights<'a>, ChordalSetup), MeanError>; DOMINANT_LANES] =
        std::array::from_fn(|_| Err(MeanError::Empty));
    let mut matrices = [[[0.0_f64; 4]; 4]; DOMINANT_LANES];
    let mut count = 0;
    for (slot, set) in setups.iter_mut().zip(group) {
        *slot = Weights::new(set.rotations.len(), set.weights).map(|w| {
            let setup = ChordalSetup::new(set.rotations, &w);
            matrices[count] = setup.mp;
            count += 1;
            (w, setup)
        });
    }
    let mut rows = dominant_rows_psd4(&matrices[..count]).into_iter();
    for (set, slot) in group.iter().zip(setups) {
        out.push(slot.map(|(w, setup)| {
            let chordal = setup.finish(rows.next().flatten());
            from_chordal(set.rotations, &w, set.method, &chordal)
        }));
    }
}

/// `N` valid sets of one summation block each (`passes::sets_in_lanes`; four for the AVX2
/// kernels, eight for AVX-512's): their rotations, weights and references, before their
/// passes.
struct Prepared<'g, 'a, const N: usize> {
    group: [&'g MeanInput<'a>; N],
    rotations: [&'a [UnitQuat]; N],
    weights: [Weights<'a>; N],
    references: [UnitQuat; N],
}

impl<'g, 'a> Prepared<'g, 'a, DOMINANT_LANES> {
    /// `None` for a group that the lanes do not take (answered set by set).
    fn new(simd: Simd, group: &'g [MeanInput<'a>]) -> Option<Self> {
        let group: &'g [MeanInput<'a>; DOMINANT_LANES] = group.try_into().ok()?;
        let rotations = group.each_ref().map(|set| set.rotations);
        if !passes::sets_in_lanes(simd, &rotations) {
            return None;
        }
        let mut weights = [Weights::Unit; DOMINANT_LANES];
        for (w, set) in weights.iter_mut().zip(group) {
            *w = Weights::new(set.rotations.len(), set.weights).ok()?;
        }
        let references =
            std::array::from_fn(|s| ChordalSetup::reference(rotations[s], &weights[s]));
        Some(Prepared {
            group: group.each_ref(),
            rotations,
            weights,
            references,
        })
    }

    /// This group's sets, then `next`'s.
    fn join(self, next: Self) -> Prepared<'g, 'a, { passes::EIGHT }> {
        let (a, b) = (&self, &next);
        let pick = |l: usize| {
            if l < DOMINANT_LANES {
                (a, l)
            } else {
                (b, l - DOMINANT_LANES)
            }
        };
        Prepared {
            group: std::array::from_fn(|l| pick(l).0.group[pick(l).1]),
            rotations: std::array::from_fn(|l| pick(l).0.rotations[pick(l).1]),
            weights: std::array::from_fn(|l| pick(l).0.weights[pick(l).1]),
            references: std::array::from_fn(|l| pick(l).0.references[pick(l).1]),
        }
    }
}

/// `N` sets in lanes up to their squarings: their passes in lanes (`passes::set_moments`, or
/// `passes::set_moments_eight`) and their M′ by upper triangles in lanes. [`LaneGroup::finish`]
/// takes the squarings' rows and gives the results (with the Σ sin² h pass in lanes for the
/// chordal objective when every method is chordal): the same operations as
/// [`rotation_mean`]'s on each set.
struct LaneGroup<'g, 'a, const N: usize> {
    sets: Prepared<'g, 'a, N>,
    /// Each set's moments, entry k of every set in lanes.
    moments: [[f64; N]; 15],
    /// Each set's M′ by its upper triangle, entry e of every set in lanes.
    upper: [[f64; N]; 10],
}

impl<'g, 'a> LaneGroup<'g, 'a, DOMINANT_LANES> {
    /// Four sets' passes.
    fn four(simd: Simd, sets: Prepared<'g, 'a, DOMINANT_LANES>) -> Self {
        let refs = sets.references.map(|r| r.wxyz());
        let moments = passes::set_moments(simd, &sets.rotations, &sets.weights, &refs);
        Self::with(sets, moments)
    }

    /// The results, by the four-lane squarings, appended to `out`.
    fn solve_four(&self, simd: Simd, out: &mut Vec<Result<MeanResult, MeanError>>) {
        let rows = dominant_rows_upper(&self.upper, [true; DOMINANT_LANES]);
        self.finish(rows, out, |p, means| {
            passes::set_sin2_sums(simd, &p.rotations, &p.weights, means)
        });
    }
}

impl<'g, 'a> LaneGroup<'g, 'a, { passes::EIGHT }> {
    /// Eight sets' passes.
    fn eight(simd: Simd, sets: Prepared<'g, 'a, { passes::EIGHT }>) -> Self {
        let refs = sets.references.map(|r| r.wxyz());
        let moments = passes::set_moments_eight(simd, &sets.rotations, &sets.weights, &refs);
        Self::with(sets, moments)
    }

    /// The results, by the eight-lane squarings, appended to `out`.
    fn solve_eight(&self, simd: Simd, out: &mut Vec<Result<MeanResult, MeanError>>) {
        let rows = dominant_rows_upper_wide(&self.upper);
        self.finish(rows, out, |p, means| {
            passes::set_sin2_sums_eight(simd, &p.rotations, &p.weights, means)
        });
    }
}

impl<'g, 'a, const N: usize> LaneGroup<'g, 'a, N> {
    /// The sets with their moments and M′.
    fn with(sets: Prepared<'g, 'a, N>, moments: [[f64; N]; 15]) -> Self {
        let upper = m_prime_lanes(&moments);
        LaneGroup {
            sets,
            moments,
            upper,
        }
    }

    /// The results from the dominant rows of the sets' M′ (the squarings'), appended to `out`
    /// (pushed one by one: no array of results to copy); `sin2` sums Σ sin² h of every set
    /// about its mean in lanes, for the chordal objective when every method is chordal.
    fn finish(
        &self,
        rows: [Option<[f64; 4]>; N],
        out: &mut Vec<Result<MeanResult, MeanError>>,
        sin2: impl FnOnce(&Prepared<'g, 'a, N>, &[[f64; 4]; N]) -> [f64; N],
    ) {
        let Prepared {
            group,
            rotations,
            weights,
            references,
        } = &self.sets;
        let chordal: [ChordalMean; N] = std::array::from_fn(|s| {
            ChordalMean::new(references[s], rows[s], || {
                let m = passes::Moments::of_lane(&self.moments, s);
                ChordalSetup::from_moments(references[s], &m).mp
            })
        });
        if group.iter().all(|set| set.method == MeanMethod::Chordal) {
            let sums = sin2(&self.sets, &chordal.each_ref().map(|c| c.mean.wxyz()));
            // [Huynh09 eq 33]: Φ5² = 8 sin² h, as objective_scaled forms it.
            for s in 0..N {
                out.push(Ok(chordal[s].result(8.0 * sums[s] * weights[s].scale())));
            }
            return;
        }
        for s in 0..N {
            let method = group[s].method;
            out.push(Ok(from_chordal(
                rotations[s],
                &weights[s],
                method,
                &chordal[s],
            )));
        }
    }
}

/// A group of four sets through the four lanes with their own squarings (`None` as
/// [`Prepared::new`]): what [`rotation_means`] gives them without AVX-512.
#[cfg(test)]
fn in_lanes(group: &[MeanInput<'_>]) -> Option<[MeanResult; DOMINANT_LANES]> {
    let simd = Simd::detect();
    let mut out = Vec::with_capacity(DOMINANT_LANES);
    LaneGroup::four(simd, Prepared::new(simd, group)?).solve_four(simd, &mut out);
    let results: Vec<MeanResult> = out
        .into_iter()
        .map(|r| r.expect("a set in lanes"))
        .collect();
    results.try_into().ok()
}

/// The result of `method` from the set's chordal mean (the answer itself for the chordal
/// method, the start of the iterations for the others).
fn from_chordal(
    rotations: &[UnitQuat],
    w: &Weights<'_>,
    method: MeanMethod,
    chordal: &ChordalMean,
) -> MeanResult {
    match method {
        MeanMethod::Chordal => {
            let objective = objective_scaled(rotations, w, method, &chordal.mean) * w.scale();
            chordal.result(objective)
        }
        MeanMethod::Geodesic => solver::solve::<solver::SquaredGeodesic>(rotations, w, chordal),
        MeanMethod::GeodesicMedian => solver::solve::<solver::Geodesic>(rotations, w, chordal),
        MeanMethod::ChordalMedian => solver::solve::<solver::Chordal>(rotations, w, chordal),
    }
}

/// The objective of `method` at `at`, with the weights as given: Σ wᵢ Φ5², Σ wᵢ Φ6², Σ wᵢ Φ6
/// or Σ wᵢ Φ5 (see [`MeanResult::objective`]).
///
/// # Errors
/// As [`rotation_mean`].
pub fn mean_objective(
    rotations: &[UnitQuat],
    weights: Option<&[f64]>,
    method: MeanMethod,
    at: &UnitQuat,
) -> Result<f64, MeanError> {
    let w = Weights::new(rotations.len(), weights)?;
    Ok(objective_scaled(rotations, &w, method, at) * w.scale())
}

/// The objective with the scaled weights.
fn objective_scaled(
    rotations: &[UnitQuat],
    w: &Weights<'_>,
    method: MeanMethod,
    at: &UnitQuat,
) -> f64 {
    let q = at.wxyz();
    let term: fn(&Relative) -> f64 = match method {
        // [Huynh09 eq 33]: Φ5² = 8 sin² h, without the half-angle itself.
        MeanMethod::Chordal => return 8.0 * passes::sin2_sum(rotations, w, &q),
        // [Huynh09 eq 33]: Φ5 = 2√2 sin h
        MeanMethod::ChordalMedian => |r| 2.0 * std::f64::consts::SQRT_2 * r.sin_h,
        // [Huynh09 eq 34]: Φ6 = 2h
        MeanMethod::Geodesic => |r| 4.0 * r.h * r.h,
        MeanMethod::GeodesicMedian => |r| 2.0 * r.h,
    };
    let mut sum = 0.0;
    w.for_each(rotations, |_, qi, wi| {
        sum += wi * term(&Relative::new(&q, &qi.wxyz()));
    });
    sum
}

/// The relative rotation q* ⊗ σqᵢ (σ = sign(q·qᵢ)) by its accurate parts: the vector part
/// from the difference d = σqᵢ − q, the half-angle h ∈ [0, π/2] and sin h, cos h.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Relative {
    /// Vector part of q* ⊗ σqᵢ (length sin h, up to the inputs' unit-length rounding).
    pub(crate) v: [f64; 3],
    /// Its length.
    pub(crate) norm_v: f64,
    /// The scalar part |q·qᵢ| = cos h.
    pub(crate) c: f64,
    /// The half-angle h = atan2(|v|, c) [Huynh09 eq 19].
    pub(crate) h: f64,
    /// sin h (from the normalised parts).
    pub(crate) sin_h: f64,
    /// cos h (from the normalised parts).
    pub(crate) cos_h: f64,
}

impl Relative {
    #[inline(always)]
    pub(crate) fn new(q: &[f64; 4], qi: &[f64; 4]) -> Self {
        let [qw, qx, qy, qz] = *q;
        let (dot, d) = passes::difference(q, qi);
        // vec(q* ⊗ (q + d)) = vec(q* ⊗ d) = q_w d_v − d_w q_v − q_v × d_v
        let v = [
            qw * d[1] - d[0] * qx - (qy * d[3] - qz * d[2]),
            qw * d[2] - d[0] * qy - (qz * d[1] - qx * d[3]),
            qw * d[3] - d[0] * qz - (qx * d[2] - qy * d[1]),
        ];
        let norm_v = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let c = dot.abs();
        let n = (norm_v * norm_v + c * c).sqrt();
        let (sin_h, cos_h) = if n > 0.0 {
            (norm_v / n, c / n)
        } else {
            (0.0, 1.0)
        };
        Relative {
            v,
            norm_v,
            c,
            h: norm_v.atan2(c),
            sin_h,
            cos_h,
        }
    }
}

/// `q ⊗ e` for a non-zero `e`, normalised; `q` itself (bit for bit) when `e` is the identity.
pub(crate) fn compose_unit(q: &UnitQuat, e: &[f64; 4]) -> UnitQuat {
    if *e == [1.0, 0.0, 0.0, 0.0] {
        return *q;
    }
    UnitQuat::from_unit_components(quat_mul(&q.wxyz(), e))
}

/// The chordal mean and what the iterative methods need of it.
#[derive(Debug, Clone)]
pub(crate) struct ChordalMean {
    /// The mean rotation r ⊗ e₁.
    pub(crate) mean: UnitQuat,
    /// The data rotation r in whose frame M was formed.
    reference: UnitQuat,
    /// The eigenvalues of M (scaled weights, descending) and its eigenvectors in r's frame
    /// (columns), when the fast path could not certify λ₁ simple; `None` when it did
    /// ([`super::linalg::dominant_eigen_psd4`]: relative gap ≳ 5.5e-7, far above [`GAP_RTOL`]).
    /// (Boxed: it is rare, and the mean is passed around without it.)
    spectrum: Option<Box<(Vector4<f64>, Matrix4<f64>)>>,
}

impl ChordalMean {
    /// The chordal method's answer, with its objective Σ wᵢ Φ5² (the weights as given).
    fn result(&self, objective: f64) -> MeanResult {
        let reason = self.tie();
        MeanResult {
            mean: self.mean,
            method: MeanMethod::Chordal,
            iterations: 0,
            converged: true,
            unique: reason.is_none(),
            reason,
            objective,
        }
    }

    /// The multiplicity of λ₁ within [`GAP_RTOL`].
    pub(crate) fn multiplicity(&self) -> usize {
        let Some((values, _)) = self.spectrum.as_deref() else {
            return 1;
        };
        let l1 = values[0];
        (0..4).filter(|&k| l1 - values[k] <= GAP_RTOL * l1).count()
    }

    /// The reason the chordal mean is not unique, if it is not.
    fn tie(&self) -> Option<NonUniqueMean> {
        let multiplicity = self.multiplicity();
        let (values, _) = self.spectrum.as_deref().filter(|_| multiplicity > 1)?;
        Some(NonUniqueMean::EigenvalueTie {
            multiplicity,
            relative_gap: (values[0] - values[1]) / values[0],
        })
    }

    /// The rotation of the non-zero 4-vector `e` given in r's frame (r ⊗ e, normalised once, by
    /// [`compose_unit`]; r itself, bit for bit, when e is exactly the identity).
    fn in_world(&self, e: &Vector4<f64>) -> UnitQuat {
        compose_unit(&self.reference, &[e[0], e[1], e[2], e[3]])
    }

    /// Starting rotations for the iterative methods: the mean, and when λ₁ is k-fold also every
    /// other tied eigenvector eⱼ and (e₁ ± eⱼ)/√2 (see the module documentation).
    pub(crate) fn starts(&self) -> impl Iterator<Item = UnitQuat> + '_ {
        let k = self.multiplicity();
        let tied = self
            .spectrum
            .as_deref()
            .into_iter()
            .flat_map(move |(_, vectors)| {
                let e1: Vector4<f64> = vectors.column(0).into_owned();
                (1..k).flat_map(move |j| {
                    let ej: Vector4<f64> = vectors.column(j).into_owned();
                    [ej, e1 + ej, e1 - ej].map(|e| self.in_world(&e))
                })
            });
        std::iter::once(self.mean).chain(tied)
    }
}

/// The chordal mean [Markley07 eq 13] [Hartley13 Thm 5.3]: one pass accumulating the moments
/// of the data relative to the first positive-weight rotation r, then the 4×4 eigensolve of
/// M = Σ wᵢ qᵢqᵢᵀ in r's frame, M′ = L M Lᵀ with L = [r* ⊗ ·] (orthogonal, L r = e₀):
///
/// ```text
/// dᵢ = σᵢqᵢ − r,  gᵢ = L dᵢ = r* ⊗ σᵢqᵢ − e₀                          (passes::moments)
/// M′ = Σ wᵢ (e₀ + gᵢ)(e₀ + gᵢ)ᵀ = W e₀e₀ᵀ + e₀uᵀ + ue₀ᵀ + G,  u = Σ wᵢgᵢ, G = Σ wᵢgᵢgᵢᵀ
///    = W e₀e₀ᵀ + e₀(Ls)ᵀ + (Ls)e₀ᵀ + L D Lᵀ,              s = Σ wᵢdᵢ, D = Σ wᵢdᵢdᵢᵀ
/// mean = r ⊗ (dominant unit eigenvector of M′)
/// ```
///
/// A set of up to one summation block takes the first form (gᵢ per rotation), a larger one the
/// second (L D Lᵀ once): see [`passes::Frame`]. For a cluster of spread s about r, M′ is graded
/// (1, s, s²) either way and its entries keep that relative accuracy: no O(1) products cancel
/// in them. [`ChordalSetup::new`] is the pass and M′, [`ChordalSetup::finish`] what follows the
/// eigensolve, so that [`rotation_means`] can solve several sets' M′ at once.
#[derive(Debug, Clone, Copy)]
struct ChordalSetup {
    /// The data rotation r in whose frame M′ is formed.
    reference: UnitQuat,
    /// M′ by rows, exactly symmetric.
    mp: [[f64; 4]; 4],
}

impl ChordalSetup {
    /// The data rotation r: the first with a positive weight.
    fn reference(rotations: &[UnitQuat], w: &Weights<'_>) -> UnitQuat {
        rotations
            .get(w.first_positive())
            .copied()
            .unwrap_or(UnitQuat::IDENTITY)
    }

    /// The pass over the set and M′.
    fn new(rotations: &[UnitQuat], w: &Weights<'_>) -> Self {
        let reference = Self::reference(rotations, w);
        let r = reference.wxyz();
        let m = if rotations.len() <= passes::CHUNK {
            passes::moments(rotations, w, &r, passes::Frame::In)
        } else {
            turned(&r, &passes::moments(rotations, w, &r, passes::Frame::About))
        };
        Self::from_moments(reference, &m)
    }

    /// M′ from the moments in r's frame.
    fn from_moments(reference: UnitQuat, m: &passes::Moments) -> Self {
        // Exactly symmetric: each entry is formed once.
        let [p00, p01, p02, p03, p11, p12, p13, p22, p23, p33] = m_prime_upper(m);
        let mp = [
            [p00, p01, p02, p03],
            [p01, p11, p12, p13],
            [p02, p12, p22, p23],
            [p03, p13, p23, p33],
        ];
        ChordalSetup { reference, mp }
    }

    /// The chordal mean from M′'s dominant row, `dominant_row_psd4(&self.mp)` (computed alone
    /// or in lanes with other sets'); `None` sends M′ to Jacobi.
    fn finish(&self, dominant: Option<[f64; 4]>) -> ChordalMean {
        ChordalMean::new(self.reference, dominant, || self.mp)
    }
}

impl ChordalMean {
    /// The chordal mean in r's frame from M′'s dominant row; `None` sends M′ (from `mp`, asked
    /// for only then) to Jacobi.
    fn new(
        reference: UnitQuat,
        dominant: Option<[f64; 4]>,
        mp: impl FnOnce() -> [[f64; 4]; 4],
    ) -> ChordalMean {
        let mut cm = ChordalMean {
            mean: UnitQuat::IDENTITY,
            reference,
            spectrum: None,
        };
        // [Markley07 eq 13]: the eigenvector of λ₁; by repeated squaring when λ₁ is clearly
        // simple (four times cheaper), else by Jacobi, which also resolves a tie.
        cm.mean = match dominant {
            Some(e1) => cm.in_world(&Vector4::from(e1)),
            None => {
                let mp = mp();
                let (values, vectors) = symmetric_eigen(&Matrix4::from_fn(|i, j| mp[i][j]));
                let mean = cm.in_world(&vectors.column(0).into_owned());
                cm.spectrum = Some(Box::new((values, vectors)));
                mean
            }
        };
        cm
    }
}

/// M′ = W e₀e₀ᵀ + e₀uᵀ + ue₀ᵀ + G from the moments in r's frame, by its upper triangle in G's
/// order (00 01 02 03 11 12 13 22 23 33).
fn m_prime_upper(m: &passes::Moments) -> [f64; 10] {
    let lanes: [[f64; 1]; 15] = std::array::from_fn(|k| match k {
        0 => [m.weight],
        1..5 => [m.first[k - 1]],
        _ => [m.second[k - 5]],
    });
    m_prime_lanes(&lanes).map(|[x]| x)
}

/// [`m_prime_upper`] of `N` sets' moments in lanes (entry k of every set's W, u₀…u₃, G₀₀ G₀₁
/// … G₃₃ across the lanes): the one place M′ is formed, alone or in lanes.
fn m_prime_lanes<const N: usize>(m: &[[f64; N]; 15]) -> [[f64; N]; 10] {
    let (w, u, g) = (&m[0], &m[1..5], &m[5..]);
    std::array::from_fn(|e| {
        std::array::from_fn(|l| match e {
            0 => w[l] + 2.0 * u[0][l] + g[0][l],
            1..4 => u[e][l] + g[e][l],
            _ => g[e][l],
        })
    })
}

/// The moments about r (s, D) turned into r's frame (L s, L D Lᵀ), the form that
/// `passes::Frame::In` accumulates directly: `passes::in_frame` (L·v) on the columns of D, then
/// on the rows of L D. D's entries are O(s²) for a cluster of spread s about r, so the small
/// entries of L D Lᵀ keep their relative accuracy.
fn turned(r: &[f64; 4], m: &passes::Moments) -> passes::Moments {
    let d = m.second;
    let dm = [
        [d[0], d[1], d[2], d[3]],
        [d[1], d[4], d[5], d[6]],
        [d[2], d[5], d[7], d[8]],
        [d[3], d[6], d[8], d[9]],
    ];
    // Column j of L D (D symmetric: its columns are its rows), then column i of L (L D)ᵀ.
    let ld = dm.map(|dj| passes::in_frame(r, &dj));
    let ldl: [[f64; 4]; 4] =
        std::array::from_fn(|i| passes::in_frame(r, &std::array::from_fn(|j| ld[j][i])));
    // The upper triangle in the moments' order 00 01 … 33, read once (column j's entry i).
    let mut second = [0.0_f64; 10];
    let mut e = 0;
    for i in 0..4 {
        for column in &ldl[i..] {
            second[e] = column[i];
            e += 1;
        }
    }
    passes::Moments {
        weight: m.weight,
        first: passes::in_frame(r, &m.first),
        second,
    }
}

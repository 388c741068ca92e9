//! Covariance of a fitted orthonormal frame: the best-fitting rotation R to three noisy unit
//! vectors m₁, m₂, m₃ and the covariance `V[R]` of its small error rotation, after Kanatani 1994
//! §V (eqs 48–64, Lemma 3, Theorem 5).
//!
//! Symbols as in the paper:
//!
//! ```text
//! R′ = R + Δl × R + O(Δl)²                      error rotation Δl = ΔΩ l         (eq 49)
//! V[R] = E[Δl Δlᵀ]                              (rad²)                           (eq 50)
//! Σᵢ Wᵢ ‖rᵢ − mᵢ‖² → min  ⇔  tr(Rᵀ M) → max,   M = Σᵢ Wᵢ mᵢ eᵢᵀ            (eqs 51–52)
//! Wᵢ = c / tr V[mᵢ],   W₁ + W₂ + W₃ = 1                                         (eq 54)
//! Δl = Σᵢ ( Σⱼ Wⱼ |rᵢ, rⱼ, Δmⱼ| / (1 − Wᵢ) ) rᵢ                                 (eq 55)
//! V[R] = Σᵢⱼ Σₖ Wₖ² (rᵢ × rₖ, V[mₖ] (rⱼ × rₖ)) / ((1 − Wᵢ)(1 − Wⱼ)) rᵢ rⱼᵀ       (eq 64)
//! ```
//!
//! rᵢ is column i of R. `rms_angle` = √tr `V[R]` is the root-mean-square error angle ΔΩ; the
//! eigenvector of the largest eigenvalue λmax of `V[R]` is the most likely axis of the error
//! rotation and √λmax its rms angle (the paragraph after eq 50).
//!
//! Choices and departures from the paper, each marked where it is implemented:
//!
//! - The vectors are used as given in M (eqs 51–52 literally), not normalised: the paper's mᵢ
//!   are unit vectors measured with noise (printed to 3 decimals), and a noisy mᵢ + Δmᵢ is not
//!   unit either; Lemma 3 shows that a change of length moves R only at second order. This is
//!   also what the reference values (numpy, eqs 52, 54, 64) compute: normalising first would
//!   move R by up to 5e-4 on their noisy frames. A caller whose lengths differ a lot (they act
//!   as extra relative weights in eq 51) should normalise them. Only the discrepancy angles use
//!   mᵢ/‖mᵢ‖ (an angle does not depend on length). The covariances are those of the vectors
//!   (eq 53), used as given; M is rescaled by an exact power of two before the SVD so that no
//!   length over- or underflows (R does not depend on the scale of M).
//! - 1 − Wᵢ is computed as Wⱼ + Wₖ ({i, j, k} = {1, 2, 3}), equal to it when ΣW = 1 (eq 61)
//!   but free of cancellation when Wᵢ is close to 1; with it, every factor Wₖ / (1 − Wᵢ) of
//!   eq 64 with k ≠ i lies in [0, 1], so `V[R]` cannot overflow.
//! - Eq 63 as printed pairs Wⱼ with Δmᵢ; eq 55 (and eq 59 solved with eq 62) pair Wⱼ with Δmⱼ,
//!   which is what is implemented.
//! - Covariances must be symmetric and positive semi-definite only within the relative
//!   tolerance of [`check_covariance`], the policy every covariance of the geometry follows
//!   (the paper's own `V[m₂]` has a smallest eigenvalue of −7e-5 of its largest); they are used
//!   symmetrised, otherwise as given, so `rms_angle` and `principal_rms` take the square root
//!   of max(0, ·).
//! - With default weights a zero covariance (tr `V[mᵢ]` = 0, an infinite weight) is an error: in
//!   the limit Wᵢ → 1 the other two weights vanish and L of eq 60 is singular (eq 62).
//! - The fit's uniqueness is checked: weighted vectors spanning one direction only (rank M ≤ 1,
//!   Theorem 1) are an error rather than an arbitrary rotation about that direction.
//!
//! Linear algebra from [`crate::geometry::linalg`]: the covariance check needs no
//! eigen-decomposition on its accepting path; the principal axis of `V[R]` comes from cyclic
//! Jacobi rotations (orthonormal eigenvectors even for repeated eigenvalues). Nothing allocates
//! per frame.
// Indexing here is over fixed-size 3×3 / 4×4 arrays and constant tables with loop counters and
// internal indices, never with input data (which reaches this module as typed fixed-size
// values): the crate-wide `indexing_slicing` lint is relaxed for this module only.
#![allow(clippy::indexing_slicing)]

use crate::geometry::fit::nearest_rotation;
use crate::geometry::linalg::scaling::scaled_to_unit_range;
use crate::geometry::linalg::{
    COVARIANCE_RTOL, CovarianceDefect, canonical_sign, check_covariance, symmetric_eigen,
};
use crate::geometry::location::Location;
use nalgebra::{Matrix3, Vector3};
use std::fmt;

/// The input of a frame an error is about: a field of [`FrameProblem`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FrameField {
    /// The three vectors mᵢ.
    Vectors,
    /// The three covariances `V[mᵢ]`.
    Covariances,
    /// The optional weights Wᵢ.
    Weights,
}

impl fmt::Display for FrameField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FrameField::Vectors => "vectors",
            FrameField::Covariances => "covariances",
            FrameField::Weights => "weights",
        })
    }
}

/// Bound on σ₂/σ₁ of M = Σ Wᵢ mᵢ eᵢᵀ below which the frame is degenerate (all weighted vectors
/// parallel, rank M ≤ 1): the fitted rotation about their common direction is then fixed by
/// rounding alone (Theorem 1's uniqueness fails). At this bound a backward-stable SVD still
/// determines that rotation to about ε/1e-10 ≈ 2e-6 rad.
pub const FRAME_RANK_TOLERANCE: f64 = 1e-10;

/// One frame: the three measured vectors, their covariances and optional weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameProblem<'a> {
    /// m₁, m₂, m₃: nominally unit vectors; any non-zero finite length is accepted and used as
    /// given in M = Σ Wᵢ mᵢ eᵢᵀ (eq 52).
    pub vectors: &'a [Vector3<f64>; 3],
    /// `V[m₁]`, `V[m₂]`, `V[m₃]`: covariances of the vectors (eq 53), symmetric positive
    /// semi-definite within [`COVARIANCE_RTOL`] ([`check_covariance`]).
    pub covariances: &'a [Matrix3<f64>; 3],
    /// W₁, W₂, W₃: finite, non-negative, at most one zero; normalised to sum 1. `None` uses the
    /// default Wᵢ ∝ 1 / tr `V[mᵢ]` (eq 54).
    pub weights: Option<[f64; 3]>,
}

impl<'a> FrameProblem<'a> {
    /// Builds a problem from slices, checking that each list has exactly three entries.
    ///
    /// # Errors
    ///
    /// [`CovarianceError::WrongCount`] naming [`FrameField::Vectors`], [`FrameField::Covariances`]
    /// or [`FrameField::Weights`] when that list does not have three entries. The values themselves are checked by
    /// [`rotation_covariance`].
    pub fn from_slices(
        vectors: &'a [Vector3<f64>],
        covariances: &'a [Matrix3<f64>],
        weights: Option<&[f64]>,
    ) -> Result<Self, CovarianceError> {
        fn three<T>(list: &[T], field: FrameField) -> Result<&[T; 3], CovarianceError> {
            list.try_into().map_err(|_| CovarianceError::WrongCount {
                field,
                found: list.len(),
            })
        }
        let vectors = three(vectors, FrameField::Vectors)?;
        let covariances = three(covariances, FrameField::Covariances)?;
        let weights = match weights {
            None => None,
            Some(w) => Some(*three(w, FrameField::Weights)?),
        };
        Ok(Self {
            vectors,
            covariances,
            weights,
        })
    }
}

/// The best-fitting rotation of a frame and the covariance of its error rotation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameCovariance {
    /// R = (r₁, r₂, r₃), the proper rotation maximising tr(Rᵀ M), M = Σ Wᵢ mᵢ eᵢᵀ (eq 52).
    pub rotation: Matrix3<f64>,
    /// `V[R]` of eq 64 (rad²), the covariance of Δl in R′ = R + Δl × R (eq 49); exactly symmetric.
    pub covariance: Matrix3<f64>,
    /// √tr `V[R]` (rad): the rms angle of the error rotation.
    pub rms_angle: f64,
    /// Unit eigenvector of the largest eigenvalue of `V[R]`, signed so that its largest-magnitude
    /// component is positive. When that eigenvalue is repeated (e.g. `V[R]` = 0) it is one unit
    /// vector of the eigenspace, chosen deterministically.
    pub principal_axis: Vector3<f64>,
    /// √λmax of `V[R]` (rad): the rms angle of the error rotation about `principal_axis`.
    pub principal_rms: f64,
    /// W₁, W₂, W₃ as used: given or default (eq 54), normalised to sum 1.
    pub weights: [f64; 3],
    /// Angle (rad) between each mᵢ and rᵢ, atan2(‖m̂ᵢ × rᵢ‖, m̂ᵢ · rᵢ) with m̂ᵢ = mᵢ/‖mᵢ‖.
    pub discrepancies: [f64; 3],
}

impl FrameCovariance {
    /// First-order perturbation Δl of the fitted rotation caused by perturbations Δmᵢ of the
    /// vectors, R′ = R + Δl × R (Lemma 3):
    ///
    /// ```text
    /// Δl = Σᵢ ( Σⱼ Wⱼ |rᵢ, rⱼ, Δmⱼ| / (1 − Wᵢ) ) rᵢ,   |a, b, c| = (a × b, c)
    /// ```
    #[must_use]
    pub fn perturbation(&self, delta: &[Vector3<f64>; 3]) -> Vector3<f64> {
        let r = columns(&self.rotation);
        let w = self.weights;
        let one_minus_w = one_minus_weights(&w);
        // Σⱼ Wⱼ rⱼ × Δmⱼ, the right-hand side of [Kanatani94 eq 59].
        let rhs: Vector3<f64> = r
            .iter()
            .zip(delta)
            .zip(w)
            .map(|((rj, dmj), wj)| wj * rj.cross(dmj))
            .sum();
        // [Kanatani94 Lemma 3, eq 55]: (rᵢ, Σⱼ Wⱼ rⱼ × Δmⱼ) = Σⱼ Wⱼ |rᵢ, rⱼ, Δmⱼ|, divided by
        // 1 − Wᵢ (L⁻¹ of eq 62). A zero 1 − Wᵢ cannot come out of `rotation_covariance`.
        r.iter()
            .zip(one_minus_w)
            .map(|(ri, d)| ri * (ri.dot(&rhs) / d))
            .sum()
    }
}

/// Why a frame was rejected. [`CovarianceError::location`] names the field of the frame
/// ([`FrameField`]) and, where the error is about one entry, its indices (vector and
/// component, or covariance, row and column, or weight).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CovarianceError {
    /// `field` does not have exactly three entries.
    WrongCount {
        /// The list.
        field: FrameField,
        /// The number of entries given.
        found: usize,
    },
    /// Component `component` of vector `index` is NaN or infinite.
    NonFiniteVector {
        /// Which vector.
        index: usize,
        /// Which component (0 = x).
        component: usize,
    },
    /// Vector `index` is zero (or so small that its length underflows), so it has no direction.
    ZeroVector {
        /// Which vector.
        index: usize,
    },
    /// Entry (`row`, `col`) of covariance `index` is NaN or infinite.
    NonFiniteCovariance {
        /// Which covariance.
        index: usize,
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
    },
    /// Covariance `index` is not symmetric: |`V[row][col]` − `V[col][row]`| exceeds
    /// [`COVARIANCE_RTOL`] times its largest entry (row < col).
    AsymmetricCovariance {
        /// Which covariance.
        index: usize,
        /// Row of the entry (the upper triangle's).
        row: usize,
        /// Column of the entry.
        col: usize,
        /// |`V[row][col]` − `V[col][row]`| / max |Vₐᵦ|.
        relative_asymmetry: f64,
    },
    /// Covariance `index` has an eigenvalue below −[`COVARIANCE_RTOL`]·‖V‖_F.
    NotPositiveSemidefinite {
        /// Which covariance.
        index: usize,
        /// Its smallest eigenvalue.
        min_eigenvalue: f64,
        /// Its largest eigenvalue.
        max_eigenvalue: f64,
    },
    /// All three covariances are zero, so the default weights 1 / tr `V[mᵢ]` are undefined.
    AllTracesZero,
    /// With default weights, covariance `index` is zero (tr `V[mᵢ]` = 0, an infinite weight), or
    /// its trace is so small against the others that their weights underflow to zero: the other
    /// two weights vanish and L of eq 60 is singular.
    ZeroTrace {
        /// Which covariance.
        index: usize,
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
    },
    /// All three weights are zero.
    AllWeightsZero,
    /// Weights `first` and `second` are both zero (or negligible against the third): then
    /// 1 − W = 0 for the third and L of eq 60 is singular (eqs 61–62).
    TwoZeroWeights {
        /// The lower index of the two.
        first: usize,
        /// The higher index of the two.
        second: usize,
    },
    /// The weighted vectors are all parallel (rank Σ Wᵢ mᵢ eᵢᵀ ≤ 1 within
    /// [`FRAME_RANK_TOLERANCE`]): the rotation about their common direction is not determined.
    DegenerateFrame,
}

impl CovarianceError {
    /// The field of the frame the error is about and the indices of the offending entry:
    /// (vector, component), (covariance, row, column), covariance, weight (for two zero
    /// weights, the second of them); none for a whole list.
    #[must_use]
    pub fn location(&self) -> Location<FrameField> {
        let (vectors, covariances, weights) = (
            Location::new(FrameField::Vectors),
            Location::new(FrameField::Covariances),
            Location::new(FrameField::Weights),
        );
        match *self {
            Self::WrongCount { field, .. } => Location::new(field),
            Self::NonFiniteVector { index, component } => vectors.at(index).at(component),
            Self::ZeroVector { index } => vectors.at(index),
            Self::DegenerateFrame => vectors,
            Self::NonFiniteCovariance { index, row, col }
            | Self::AsymmetricCovariance {
                index, row, col, ..
            } => covariances.at(index).at(row).at(col),
            Self::NotPositiveSemidefinite { index, .. } | Self::ZeroTrace { index } => {
                covariances.at(index)
            }
            Self::AllTracesZero => covariances,
            Self::NonFiniteWeight { index } | Self::NegativeWeight { index } => weights.at(index),
            Self::TwoZeroWeights { second, .. } => weights.at(second),
            Self::AllWeightsZero => weights,
        }
    }
}

impl fmt::Display for CovarianceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::WrongCount { field, found } => {
                write!(f, "{field} must have exactly 3 entries, found {found}")
            }
            Self::NonFiniteVector { index, component } => {
                write!(f, "vector {index} has a non-finite component {component}")
            }
            Self::ZeroVector { index } => write!(f, "vector {index} is zero: it has no direction"),
            Self::NonFiniteCovariance { index, row, col } => write!(
                f,
                "covariance {index} has a non-finite entry at row {row}, column {col}"
            ),
            Self::AsymmetricCovariance {
                index,
                row,
                col,
                relative_asymmetry,
            } => write!(
                f,
                "covariance {index} is not symmetric: entries ({row}, {col}) and ({col}, {row}) \
                 differ by {relative_asymmetry:e} of its largest entry \
                 (tolerance {COVARIANCE_RTOL:e})"
            ),
            Self::NotPositiveSemidefinite {
                index,
                min_eigenvalue,
                max_eigenvalue,
            } => write!(
                f,
                "covariance {index} is not positive semi-definite: eigenvalue {min_eigenvalue:e} \
                 is below -{COVARIANCE_RTOL:e} times its Frobenius norm (largest eigenvalue \
                 {max_eigenvalue:e})"
            ),
            Self::AllTracesZero => write!(
                f,
                "all covariances are zero, so the default weights 1/tr V are undefined"
            ),
            Self::ZeroTrace { index } => write!(
                f,
                "covariance {index} is zero (or negligible against the others): its default \
                 weight 1/tr V is unbounded and the other two weights vanish"
            ),
            Self::NonFiniteWeight { index } => write!(f, "weight {index} is not finite"),
            Self::NegativeWeight { index } => write!(f, "weight {index} is negative"),
            Self::AllWeightsZero => write!(f, "all weights are zero"),
            Self::TwoZeroWeights { first, second } => write!(
                f,
                "weights {first} and {second} are both zero (or negligible): the fit's \
                 linearisation is singular (1 - W = 0 for the third)"
            ),
            Self::DegenerateFrame => write!(
                f,
                "the weighted vectors W·m span only one direction (within rounding): the \
                 rotation about it is not determined"
            ),
        }
    }
}

impl std::error::Error for CovarianceError {}

/// Fits the best rotation to a frame of three noisy unit vectors and returns it with the
/// covariance of its error rotation ([Kanatani94 §V], eqs 51–64).
///
/// ```text
/// Wᵢ = given, or ∝ 1 / tr V[mᵢ] (eq 54);   W ← W / ΣW
/// M  = Σᵢ Wᵢ mᵢ eᵢᵀ,   R = argmax tr(Rᵀ M) over proper rotations            (eq 52, Thm 1)
/// V[R] = Σᵢⱼ Σₖ Wₖ² (rᵢ × rₖ, V[mₖ] (rⱼ × rₖ)) / ((1 − Wᵢ)(1 − Wⱼ)) rᵢ rⱼᵀ   (eq 64)
/// ```
///
/// The vectors enter M as given (see the module doc); the covariances are symmetrised.
///
/// # Errors
///
/// - vectors: [`CovarianceError::NonFiniteVector`], [`CovarianceError::ZeroVector`],
///   [`CovarianceError::DegenerateFrame`];
/// - covariances: [`CovarianceError::NonFiniteCovariance`],
///   [`CovarianceError::AsymmetricCovariance`], [`CovarianceError::NotPositiveSemidefinite`],
///   and with default weights [`CovarianceError::AllTracesZero`], [`CovarianceError::ZeroTrace`];
/// - weights: [`CovarianceError::NonFiniteWeight`], [`CovarianceError::NegativeWeight`],
///   [`CovarianceError::AllWeightsZero`], [`CovarianceError::TwoZeroWeights`].
///
/// The first error found is returned, checking vectors, then covariances, then weights.
pub fn rotation_covariance(problem: &FrameProblem<'_>) -> Result<FrameCovariance, CovarianceError> {
    let unit = unit_vectors(problem.vectors)?;
    let v = checked_covariances(problem.covariances)?;
    let w = match problem.weights {
        Some(given) => normalised_weights(&given)?,
        None => default_weights(&v)?,
    };

    // [Kanatani94 eq 52]: M = (W₁m₁, W₂m₂, W₃m₃) = Σ Wᵢ mᵢ eᵢᵀ, the vectors as given.
    let [m0, m1, m2] = *problem.vectors;
    let [w0, w1, w2] = w;
    let big_m = scaled_to_unit_range(&Matrix3::from_columns(&[m0 * w0, m1 * w1, m2 * w2]));
    check_rank(&big_m)?;
    // [Kanatani94 Thm 1, eq 13]: the proper rotation maximising tr(RᵀM).
    let rotation = nearest_rotation(&big_m);
    let r = columns(&rotation);

    let covariance = frame_covariance(&r, &v, &w);

    // [Kanatani94 eq 50 ff.]: rms angle √tr V[R]; principal axis and rms from the largest
    // eigenvalue. max(0, ·) guards the square roots against the slightly negative values that
    // covariances accepted within COVARIANCE_RTOL can produce.
    let rms_angle = covariance.trace().max(0.0).sqrt();
    let (principal_axis, lambda_max) = principal_eigenpair(&covariance);
    let principal_rms = lambda_max.max(0.0).sqrt();

    let [r0, r1, r2] = r;
    let [u0, u1, u2] = unit;
    let discrepancies = [
        angle_between(&u0, &r0),
        angle_between(&u1, &r1),
        angle_between(&u2, &r2),
    ];

    Ok(FrameCovariance {
        rotation,
        covariance,
        rms_angle,
        principal_axis,
        principal_rms,
        weights: w,
        discrepancies,
    })
}

/// `V[R]` of eq 64 for the columns rᵢ of the fitted rotation, covariances `V[mₖ]` and weights
/// summing to 1, returned exactly symmetric.
///
/// ```text
/// xᵢₖ = Wₖ / (1 − Wᵢ) · (rᵢ × rₖ),   Cᵢⱼ = Σₖ (xᵢₖ, V[mₖ] xⱼₖ),   V[R] = Σᵢⱼ Cᵢⱼ rᵢ rⱼᵀ = R C Rᵀ
/// ```
fn frame_covariance(r: &[Vector3<f64>; 3], v: &[Matrix3<f64>; 3], w: &[f64; 3]) -> Matrix3<f64> {
    // V[R] is linear in the V[mₖ]: work on them divided by their largest entry, so that the
    // sums below cannot overflow, and scale back at the end.
    let scale = v.iter().fold(0.0_f64, |a, vk| a.max(vk.amax()));
    if scale == 0.0 {
        return Matrix3::zeros();
    }
    let one_minus_w = one_minus_weights(w);
    // [Kanatani94 Thm 5, eq 64]: Wₖ²/((1 − Wᵢ)(1 − Wⱼ)) is split as (Wₖ/(1 − Wᵢ))(Wₖ/(1 − Wⱼ)),
    // each factor in [0, 1] when k ≠ i (the k = i terms vanish since rᵢ × rᵢ = 0), so nothing
    // under- or overflows. Column i of Xₖ is xᵢₖ, and C = Σₖ Xₖᵀ V[mₖ] Xₖ.
    let [r0, r1, r2] = *r;
    let [d0, d1, d2] = one_minus_w;
    let columns_and_denominators = [(r0, d0), (r1, d1), (r2, d2)];
    let c: Matrix3<f64> = r
        .iter()
        .zip(v)
        .zip(w)
        .map(|((rk, vk), &wk)| {
            let x = columns_and_denominators.map(|(ri, d)| ri.cross(rk) * ratio(wk, d));
            let xk = Matrix3::from_columns(&x);
            xk.transpose() * (vk / scale) * xk
        })
        .sum();
    let rot = Matrix3::from_columns(r);
    let vr = rot * c * rot.transpose();
    (vr + vr.transpose()) * (0.5 * scale)
}

/// a / b for 0 ≤ a ≤ b, with 0 / 0 = 0 (a weight over 1 − W when both vanish; such terms are
/// multiplied by rᵢ × rᵢ = 0 or excluded by the weight checks).
fn ratio(a: f64, b: f64) -> f64 {
    if b > 0.0 { a / b } else { 0.0 }
}

/// 1 − Wᵢ computed as Wⱼ + Wₖ: equal when ΣW = 1 ([Kanatani94 eq 61]) and free of cancellation
/// when Wᵢ is close to 1.
fn one_minus_weights(w: &[f64; 3]) -> [f64; 3] {
    let [w0, w1, w2] = *w;
    [w1 + w2, w0 + w2, w0 + w1]
}

/// The columns of a 3×3 matrix.
fn columns(m: &Matrix3<f64>) -> [Vector3<f64>; 3] {
    [
        m.column(0).into_owned(),
        m.column(1).into_owned(),
        m.column(2).into_owned(),
    ]
}

/// Angle between two non-zero vectors, atan2(‖a × b‖, a · b): accurate at every angle.
fn angle_between(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

/// Checks the vectors (finite, non-zero) and returns them normalised to unit length.
fn unit_vectors(vectors: &[Vector3<f64>; 3]) -> Result<[Vector3<f64>; 3], CovarianceError> {
    let mut out = [Vector3::zeros(); 3];
    for (index, (u, m)) in out.iter_mut().zip(vectors).enumerate() {
        if let Some(component) = m.iter().position(|x| !x.is_finite()) {
            return Err(CovarianceError::NonFiniteVector { index, component });
        }
        // Scale by the largest component first so that the norm neither over- nor underflows.
        let scale = m.amax();
        let scaled = if scale > 0.0 { m / scale } else { *m };
        let norm = scaled.norm();
        if norm == 0.0 {
            return Err(CovarianceError::ZeroVector { index });
        }
        *u = scaled / norm;
    }
    Ok(out)
}

/// Checks the covariances ([`check_covariance`]: finite, symmetric and positive semi-definite
/// within [`COVARIANCE_RTOL`]) and returns them symmetrised.
fn checked_covariances(
    covariances: &[Matrix3<f64>; 3],
) -> Result<[Matrix3<f64>; 3], CovarianceError> {
    let mut out = [Matrix3::zeros(); 3];
    for (index, (s, v)) in out.iter_mut().zip(covariances).enumerate() {
        check_covariance(v).map_err(|defect| match defect {
            CovarianceDefect::NonFinite { row, col } => {
                CovarianceError::NonFiniteCovariance { index, row, col }
            }
            CovarianceDefect::NotSymmetric {
                row,
                col,
                relative_asymmetry,
            } => CovarianceError::AsymmetricCovariance {
                index,
                row,
                col,
                relative_asymmetry,
            },
            CovarianceDefect::NotPositiveSemidefinite {
                min_eigenvalue,
                max_eigenvalue,
            } => CovarianceError::NotPositiveSemidefinite {
                index,
                min_eigenvalue,
                max_eigenvalue,
            },
        })?;
        // Halves first: the sum of two entries near f64::MAX would overflow.
        *s = v * 0.5 + v.transpose() * 0.5;
    }
    Ok(out)
}

/// Given weights: checked and normalised to sum 1.
fn normalised_weights(weights: &[f64; 3]) -> Result<[f64; 3], CovarianceError> {
    for (index, &x) in weights.iter().enumerate() {
        if !x.is_finite() {
            return Err(CovarianceError::NonFiniteWeight { index });
        }
        if x < 0.0 {
            return Err(CovarianceError::NegativeWeight { index });
        }
    }
    let max = weights.iter().fold(0.0_f64, |a, &b| a.max(b));
    if max == 0.0 {
        return Err(CovarianceError::AllWeightsZero);
    }
    // Divide by the largest first so that the sum cannot overflow.
    let w = normalise(&weights.map(|x| x / max));
    match zero_pair(&w) {
        Some((first, second)) => Err(CovarianceError::TwoZeroWeights { first, second }),
        None => Ok(w),
    }
}

/// Default weights Wᵢ ∝ 1 / tr `V[mᵢ]`, normalised to sum 1 ([Kanatani94 eq 54]).
fn default_weights(v: &[Matrix3<f64>; 3]) -> Result<[f64; 3], CovarianceError> {
    let traces = v.each_ref().map(Matrix3::trace);
    // Validated covariances have tr V ≥ λmax − 2·COVARIANCE_RTOL·‖V‖_F > 0 unless V = 0.
    if traces.iter().all(|&t| t <= 0.0) {
        return Err(CovarianceError::AllTracesZero);
    }
    if let Some(index) = traces.iter().position(|&t| t <= 0.0) {
        return Err(CovarianceError::ZeroTrace { index });
    }
    // tr_min / trᵢ ∈ (0, 1]: no overflow, and their sum lies in [1, 3].
    let t_min = traces.iter().fold(f64::INFINITY, |a, &b| a.min(b));
    let w = normalise(&traces.map(|t| t_min / t));
    if zero_pair(&w).is_some() {
        // Only if two traces exceed the third by more than ~1e308: that third dominates.
        let index = w.iter().position(|&x| x > 0.0).unwrap_or(0);
        return Err(CovarianceError::ZeroTrace { index });
    }
    Ok(w)
}

/// w / Σw for non-negative w with a positive sum.
fn normalise(w: &[f64; 3]) -> [f64; 3] {
    let sum: f64 = w.iter().sum();
    w.map(|x| x / sum)
}

/// The first pair of zero weights, if any.
fn zero_pair(w: &[f64; 3]) -> Option<(usize, usize)> {
    [(0, 1), (0, 2), (1, 2)]
        .into_iter()
        .find(|&(a, b)| w.get(a) == Some(&0.0) && w.get(b) == Some(&0.0))
}

/// Rejects M = Σ Wᵢ mᵢ eᵢᵀ of rank ≤ 1. With columns cᵢ of M, Σ‖cⱼ × cₖ‖² (sum over pairs,
/// the squared norm of the cofactor matrix) equals σ₁²σ₂² + σ₁²σ₃² + σ₂²σ₃² ≥ σ₁²σ₂², and
/// ‖M‖_F² = Σσ² ≥ σ₁²; the test Σ‖cⱼ × cₖ‖² ≤ τ² ‖M‖_F⁴ thus flags σ₂/σ₁ ≲ τ.
fn check_rank(m: &Matrix3<f64>) -> Result<(), CovarianceError> {
    let [c0, c1, c2] = columns(m);
    let minors =
        c0.cross(&c1).norm_squared() + c0.cross(&c2).norm_squared() + c1.cross(&c2).norm_squared();
    let frobenius2 = m.norm_squared();
    if minors <= FRAME_RANK_TOLERANCE * FRAME_RANK_TOLERANCE * frobenius2 * frobenius2 {
        Err(CovarianceError::DegenerateFrame)
    } else {
        Ok(())
    }
}

/// The largest eigenvalue of a symmetric matrix and its unit eigenvector, signed so that the
/// largest-magnitude component is positive (the first such component on a tie).
fn principal_eigenpair(a: &Matrix3<f64>) -> (Vector3<f64>, f64) {
    let (values, vectors) = symmetric_eigen(a); // descending: column 0 is the largest
    (canonical_sign(&vectors.column(0).into_owned()), values.x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::testing::{
        at, gaussian_vector, matrix, random_rotation, reference, rng, rotation_vector, vector,
    };
    use rand::Rng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    /// Degrees per radian, for the paper's printed angles.
    const DEG: f64 = 180.0 / std::f64::consts::PI;

    /// Kanatani's worked example, eqs 65–66, as printed.
    fn paper_example() -> ([Vector3<f64>; 3], [Matrix3<f64>; 3]) {
        let vectors = [
            Vector3::new(0.244, -0.792, 0.559),
            Vector3::new(0.300, 0.636, 0.711),
            Vector3::new(-0.914, 0.030, 0.405),
        ];
        #[rustfmt::skip]
        let covariances = [
            Matrix3::new(0.402, -1.114, -1.755,
                         -1.114, 3.790, 5.857,
                         -1.755, 5.857, 9.070) * 1e-5,
            Matrix3::new(0.887, 1.681, -1.878,
                         1.681, 3.505, -3.845,
                         -1.878, -3.845, 4.231) * 1e-5,
            Matrix3::new(1.241, 0.019, 2.794,
                         0.019, 0.023, 0.041,
                         2.794, 0.041, 6.292) * 1e-5,
        ];
        (vectors, covariances)
    }

    fn solve(
        vectors: &[Vector3<f64>; 3],
        covariances: &[Matrix3<f64>; 3],
        weights: Option<[f64; 3]>,
    ) -> Result<FrameCovariance, CovarianceError> {
        rotation_covariance(&FrameProblem {
            vectors,
            covariances,
            weights,
        })
    }

    fn relative_difference(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
        (a - b).amax() / b.amax()
    }

    /// A random full-rank, anisotropic covariance with tr V = sigma².
    fn random_covariance(rng: &mut ChaCha8Rng, sigma: f64) -> Matrix3<f64> {
        let a: Matrix3<f64> = Matrix3::from_fn(|_, _| StandardNormal.sample(rng));
        let v = a * a.transpose() + Matrix3::identity() * 0.05;
        v * (sigma * sigma / v.trace())
    }

    /// A random frame: the columns of a random rotation plus noise of size `noise`.
    fn noisy_frame(rng: &mut ChaCha8Rng, noise: f64) -> [Vector3<f64>; 3] {
        let r = random_rotation(rng);
        let cols = columns(&r);
        cols.map(|c| c + gaussian_vector(rng) * noise)
    }

    /// First-order covariance of the rotation of the fit of source = e₁, e₂, e₃ to target =
    /// m₁, m₂, m₃ (pure rotation, no translation) by the implicit-function theorem on the
    /// stationarity condition of Σ Wᵢ ‖mᵢ − exp([θ]×) R eᵢ‖², at the fitted R:
    ///
    /// ```text
    /// Δl = H⁻¹ Σ Wᵢ rᵢ × Δmᵢ,   H = Σ Wᵢ ((mᵢ·rᵢ) I − sym(mᵢ rᵢᵀ)),   rᵢ = R eᵢ
    /// V  = H⁻¹ (Σ Wᵢ² [rᵢ]× V[mᵢ] [rᵢ]×ᵀ) H⁻¹
    /// ```
    ///
    /// With the exact Hessian H/2 this is exact to first order at a noisy optimum; with mᵢ
    /// replaced by rᵢ it is Gauss–Newton, H = Σ Wᵢ (‖rᵢ‖² I − rᵢ rᵢᵀ) (see
    /// [`gauss_newton_covariance`]). Weights of any positive scale (V does not depend on it).
    /// Written without eqs 61–64.
    fn exact_hessian_covariance(
        r: &Matrix3<f64>,
        m: &[Vector3<f64>; 3],
        w: &[f64; 3],
        v: &[Matrix3<f64>; 3],
    ) -> Matrix3<f64> {
        let mut h = Matrix3::zeros();
        let mut b = Matrix3::zeros();
        for i in 0..3 {
            let ri = r * Vector3::ith(i, 1.0);
            let mr = m[i] * ri.transpose();
            h += (Matrix3::identity() * m[i].dot(&ri) - (mr + mr.transpose()) * 0.5) * w[i];
            b += ri.cross_matrix() * v[i] * ri.cross_matrix().transpose() * (w[i] * w[i]);
        }
        let h_inv = h.try_inverse().expect("H is invertible");
        h_inv * b * h_inv
    }

    /// The Gauss–Newton covariance of the same fit: [`exact_hessian_covariance`] with mᵢ = rᵢ,
    /// i.e. linearised about a noise-free frame, as Lemma 3 is.
    fn gauss_newton_covariance(
        r: &Matrix3<f64>,
        w: &[f64; 3],
        v: &[Matrix3<f64>; 3],
    ) -> Matrix3<f64> {
        exact_hessian_covariance(r, &columns(r), w, v)
    }

    /// Eq 64 written out literally as the paper prints it, triple sum and 1 − Wᵢ.
    fn literal_eq_64(r: &Matrix3<f64>, v: &[Matrix3<f64>; 3], w: &[f64; 3]) -> Matrix3<f64> {
        let rc = columns(r);
        let mut out = Matrix3::zeros();
        for i in 0..3 {
            for j in 0..3 {
                let mut num = 0.0;
                for k in 0..3 {
                    num += w[k] * w[k] * rc[i].cross(&rc[k]).dot(&(v[k] * rc[j].cross(&rc[k])));
                }
                out += rc[i] * rc[j].transpose() * (num / ((1.0 - w[i]) * (1.0 - w[j])));
            }
        }
        out
    }

    #[test]
    fn kanatani_example_reproduces_eq_67_and_the_printed_angles() {
        let (vectors, covariances) = paper_example();
        let out = solve(&vectors, &covariances, None).expect("the paper's frame is valid");
        // [Kanatani94 eq 67], printed to 3 decimals.
        #[rustfmt::skip]
        let eq_67 = Matrix3::new(0.239, 0.320, -0.917,
                                 -0.780, 0.626, 0.015,
                                 0.578, 0.712, 0.399);
        assert!((out.rotation - eq_67).amax() <= 0.002, "{}", out.rotation);
        // The README's checked values 1.36°, 1.25°, 0.97° (the paper prints 1.35° for the first;
        // its own data give 1.3565°).
        for (got, want) in out.discrepancies.iter().zip([1.36, 1.25, 0.97]) {
            assert!((got * DEG - want).abs() <= 0.01, "{} vs {want}", got * DEG);
        }
        assert!(
            (out.rms_angle * DEG - 0.488).abs() <= 0.005,
            "{}",
            out.rms_angle * DEG
        );
        assert!((out.rms_angle * DEG - 0.49).abs() < 0.005);
        let sum: f64 = out.weights.iter().sum();
        assert!((sum - 1.0).abs() < 1e-15);
    }

    #[test]
    fn every_reference_frame_is_reproduced_to_rounding() {
        let data = reference(include_str!("../../tests/data/covariance.json"));
        let frames = data["frames"].as_array().expect("frames");
        assert_eq!(frames.len(), 4);
        for frame in frames {
            let label = frame["label"].as_str().expect("label");
            let vectors = [0, 1, 2].map(|i| vector(&frame["vectors"][i]));
            let covariances = [0, 1, 2].map(|i| matrix(&frame["covariances"][i]));
            let weights = frame["weights"]
                .as_array()
                .map(|w| [0, 1, 2].map(|i| w[i].as_f64().expect("weight")));
            let out = solve(&vectors, &covariances, weights).expect(label);
            let e = &frame["expected"];
            assert!(
                (out.rotation - matrix(&e["rotation"])).amax() < 1e-12,
                "{label}"
            );
            for (got, want) in out.weights.iter().zip(e["weights"].as_array().expect("w")) {
                let want = want.as_f64().expect("w");
                assert!(
                    (got - want).abs() <= 1e-14 * want,
                    "{label}: {got} vs {want}"
                );
            }
            let v = matrix(&e["covariance"]);
            assert!(relative_difference(&out.covariance, &v) < 1e-10, "{label}");
            let rel = |got: f64, key: &str| {
                let want = e[key].as_f64().expect("number");
                assert!(
                    (got - want).abs() <= 1e-10 * want,
                    "{label} {key}: {got} vs {want}"
                );
            };
            rel(out.rms_angle, "rms_angle");
            rel(out.principal_rms, "principal_rms");
            for (got, want) in out
                .discrepancies
                .iter()
                .zip(e["discrepancies"].as_array().expect("d"))
            {
                assert!((got - want.as_f64().expect("d")).abs() < 1e-12, "{label}");
            }
        }
    }

    #[test]
    fn the_papers_slightly_indefinite_covariance_of_m2_is_accepted() {
        let (vectors, covariances) = paper_example();
        let eig = covariances[1].symmetric_eigenvalues();
        let ratio = eig.min() / eig.max();
        assert!((-8e-5..-6e-5).contains(&ratio), "{ratio:e}");
        assert!(checked_covariances(&covariances).is_ok());
        // A matrix 1.8 times as far below zero as the tolerance allows (λmin = −2τ with
        // ‖V‖_F ≈ 1.12) is rejected.
        let bad = Matrix3::from_diagonal(&Vector3::new(1.0, 0.5, -2.0 * COVARIANCE_RTOL));
        let err = solve(&vectors, &[covariances[0], covariances[1], bad], None).unwrap_err();
        assert!(matches!(
            err,
            CovarianceError::NotPositiveSemidefinite { index: 2, min_eigenvalue, max_eigenvalue }
                if (min_eigenvalue + 2e-3).abs() < 1e-15 && (max_eigenvalue - 1.0).abs() < 1e-15
        ));
        assert_eq!(err.location(), Location::new(FrameField::Covariances).at(2));
        let message = err.to_string();
        assert!(
            message.starts_with("covariance 2 is not positive semi-definite: eigenvalue -")
                && message.contains("is below -1e-3 times its Frobenius norm (largest eigenvalue"),
            "{message}"
        );
        // Just inside the tolerance: accepted, and the square roots stay finite.
        let edge = Matrix3::from_diagonal(&Vector3::new(1e-4, 1e-4, -0.9e-7));
        let out = solve(&vectors, &[edge, edge, edge], None).expect("within tolerance");
        assert!(out.rms_angle.is_finite() && out.principal_rms.is_finite());
    }

    #[test]
    fn monte_carlo_replicas_agree_with_theorem_5() {
        const REPLICAS: usize = 20_000;
        let mut rng = rng(0x5eed_0005);
        let mut axes_checked = 0;
        for frame in 0..6 {
            let r_true = random_rotation(&mut rng);
            let m_true = columns(&r_true);
            let covariances = if frame == 0 {
                // Noise of m₂ along r₃ and of m₃ along r₂ both turn the frame about r₁: a
                // dominant principal axis r₁ by construction.
                let [r1, r2, r3] = m_true;
                let small = Matrix3::identity() * 1e-6;
                [
                    small + r1 * r1.transpose() * 1e-4,
                    small + r3 * r3.transpose() * 2e-4,
                    small + r2 * r2.transpose() * 1.5e-4,
                ]
            } else {
                [0, 1, 2].map(|_| {
                    let sigma = rng.random_range(0.005..0.02);
                    random_covariance(&mut rng, sigma)
                })
            };
            let weights = (frame % 2 == 1).then(|| [0, 1, 2].map(|_| rng.random_range(0.2..1.0)));
            let predicted = solve(&m_true, &covariances, weights).expect("valid frame");
            let chol = covariances.map(|c| c.cholesky().expect("positive definite").l());
            let mut second_moment = Matrix3::zeros();
            for _ in 0..REPLICAS {
                let noisy = [0, 1, 2].map(|i| m_true[i] + chol[i] * gaussian_vector(&mut rng));
                let fit = solve(&noisy, &covariances, weights).expect("valid replica");
                let dl = rotation_vector(&(fit.rotation * r_true.transpose()));
                second_moment += dl * dl.transpose();
            }
            // [Kanatani94 eq 50]: V[R] = E[Δl Δlᵀ].
            let empirical = second_moment / REPLICAS as f64;
            let ratio = empirical.trace() / predicted.covariance.trace();
            println!("frame {frame}: empirical / eq 64 trace ratio {ratio:.4}");
            assert!(
                (0.9..1.1).contains(&ratio),
                "frame {frame}: trace ratio {ratio}"
            );
            let eig = predicted.covariance.symmetric_eigenvalues();
            let mut sorted = [eig[0], eig[1], eig[2]];
            sorted.sort_by(f64::total_cmp);
            if sorted[2] >= 3.0 * sorted[1] {
                let (axis, _) = principal_eigenpair(&empirical);
                let p = predicted.principal_axis;
                let angle = axis.cross(&p).norm().atan2(axis.dot(&p).abs());
                println!("frame {frame}: principal axes {:.3}° apart", angle * DEG);
                assert!(
                    angle * DEG < 10.0,
                    "frame {frame}: axes {:.2}° apart",
                    angle * DEG
                );
                if frame == 0 {
                    let to_r1 = p.cross(&m_true[0]).norm().atan2(p.dot(&m_true[0]).abs());
                    assert!(to_r1 * DEG < 5.0);
                }
                axes_checked += 1;
            }
        }
        assert!(
            axes_checked >= 2,
            "only {axes_checked} frames had separated eigenvalues"
        );
    }

    #[test]
    fn eq_64_equals_the_gauss_newton_covariance_of_the_identity_frame_fit() {
        let mut rng = rng(64);
        let mut worst: f64 = 0.0;
        for case in 0..5_000 {
            let vectors = noisy_frame(&mut rng, 0.05);
            let covariances = [0, 1, 2].map(|_| {
                let sigma = rng.random_range(0.001..0.05);
                random_covariance(&mut rng, sigma)
            });
            // Given weights at an arbitrary scale in every other case, default ones otherwise.
            let scale = 10f64.powf(rng.random_range(-3.0..3.0));
            let given =
                (case % 2 == 1).then(|| [0, 1, 2].map(|_| rng.random_range(0.1..1.0) * scale));
            let out = solve(&vectors, &covariances, given).expect("valid frame");
            let gn_normalised = gauss_newton_covariance(&out.rotation, &out.weights, &covariances);
            let d = relative_difference(&out.covariance, &gn_normalised);
            worst = worst.max(d);
            assert!(d < 1e-12, "case {case}: {d:e}");
            // Gauss–Newton does not depend on the scale of the weights...
            if let Some(w) = given {
                let gn_raw = gauss_newton_covariance(&out.rotation, &w, &covariances);
                assert!(relative_difference(&gn_raw, &gn_normalised) < 1e-12);
                // ...but eq 64's 1 − Wᵢ form needs ΣW = 1.
                let literal_raw = literal_eq_64(&out.rotation, &covariances, &w);
                assert!(relative_difference(&literal_raw, &gn_normalised) > 1e-3);
            }
            // The printed triple sum with 1 − Wᵢ is the same as the implemented form.
            let literal = literal_eq_64(&out.rotation, &covariances, &out.weights);
            assert!(relative_difference(&literal, &out.covariance) < 1e-12);
        }
        println!("eq 64 vs Gauss–Newton: worst relative difference {worst:e}");
        assert!(worst < 1e-12, "{worst:e}");
    }

    #[test]
    fn the_exact_hessian_covariance_agrees_with_eq_64_only_to_first_order_in_the_noise() {
        let mut rng = rng(65);
        for _ in 0..200 {
            let r = random_rotation(&mut rng);
            let directions = [0, 1, 2].map(|_| gaussian_vector(&mut rng));
            let covariances = [0, 1, 2].map(|_| random_covariance(&mut rng, 0.01));
            let difference = |noise: f64| {
                let m = [0, 1, 2].map(|i| r.column(i) + directions[i] * noise);
                let out = solve(&m, &covariances, None).expect("valid frame");
                let exact = exact_hessian_covariance(&out.rotation, &m, &out.weights, &covariances);
                relative_difference(&exact, &out.covariance)
            };
            let (coarse, fine) = (difference(1e-2), difference(1e-3));
            assert!(coarse > 1e-5 && fine < 0.1, "{coarse:e} {fine:e}");
            let order = coarse / fine;
            assert!(
                (4.0..25.0).contains(&order),
                "difference shrinks by {order}, not ~10"
            );
        }
    }

    #[test]
    fn lemma_3_predicts_the_refit_of_an_orthonormal_frame_to_first_order() {
        const STEP: f64 = 1e-6;
        let mut rng = rng(55);
        for case in 0..1_000 {
            let m = columns(&random_rotation(&mut rng));
            let covariances = [0, 1, 2].map(|_| random_covariance(&mut rng, 0.01));
            let weights = (case % 2 == 0).then(|| [0, 1, 2].map(|_| rng.random_range(0.1..1.0)));
            let base = solve(&m, &covariances, weights).expect("valid");
            let dm = [0, 1, 2].map(|_| gaussian_vector(&mut rng) * STEP);
            let moved = [0, 1, 2].map(|i| m[i] + dm[i]);
            let refit = solve(&moved, &covariances, weights).expect("valid");
            let actual = rotation_vector(&(refit.rotation * base.rotation.transpose()));
            let predicted = base.perturbation(&dm);
            let err = (actual - predicted).norm() / predicted.norm();
            assert!(err < 1e-4, "case {case}: relative error {err:e}");
        }
    }

    #[test]
    fn at_a_noisy_frame_the_refit_follows_the_exact_hessian_not_lemma_3() {
        // Lemma 3 linearises about mᵢ = rᵢ; 0.05 rad away from that its prediction is off by a few
        // per cent, while the implicit-function derivative with the exact Hessian stays exact.
        const STEP: f64 = 1e-6;
        let mut rng = rng(56);
        let m = noisy_frame(&mut rng, 0.05);
        let covariances = [0, 1, 2].map(|_| random_covariance(&mut rng, 0.01));
        let base = solve(&m, &covariances, None).expect("valid");
        let w = base.weights;
        let rc = columns(&base.rotation);
        let mut h = Matrix3::zeros();
        for i in 0..3 {
            let mr = m[i] * rc[i].transpose();
            h += (Matrix3::identity() * m[i].dot(&rc[i]) - (mr + mr.transpose()) * 0.5) * w[i];
        }
        let h_inv = h.try_inverse().expect("invertible");
        let dm = [0, 1, 2].map(|_| gaussian_vector(&mut rng) * STEP);
        let moved = [0, 1, 2].map(|i| m[i] + dm[i]);
        let refit = solve(&moved, &covariances, None).expect("valid");
        let actual = rotation_vector(&(refit.rotation * base.rotation.transpose()));
        let rhs: Vector3<f64> = (0..3).map(|i| rc[i].cross(&dm[i]) * w[i]).sum();
        let exact_err = (actual - h_inv * rhs).norm() / actual.norm();
        let lemma_err = (actual - base.perturbation(&dm)).norm() / actual.norm();
        assert!(exact_err < 1e-4, "{exact_err:e}");
        assert!(lemma_err > 1e-3, "{lemma_err:e}");
    }

    #[test]
    fn the_principal_axis_is_a_unit_eigenvector_of_the_largest_eigenvalue() {
        let mut rng = rng(7);
        for _ in 0..2_000 {
            let vectors = noisy_frame(&mut rng, 0.02);
            let covariances = [0, 1, 2].map(|_| random_covariance(&mut rng, 0.01));
            let out = solve(&vectors, &covariances, None).expect("valid");
            let v = out.covariance;
            assert_eq!(v, v.transpose());
            let a = out.principal_axis;
            let lambda = out.principal_rms * out.principal_rms;
            assert!((a.norm() - 1.0).abs() < 1e-14);
            assert!((v * a - a * lambda).amax() <= 1e-13 * v.amax());
            let reference_max = v.symmetric_eigenvalues().max();
            assert!((lambda - reference_max).abs() <= 1e-13 * v.amax());
            let big = a.iamax();
            assert!(a[big] > 0.0);
            assert!((out.rms_angle.powi(2) - v.trace()).abs() <= 1e-15 * v.trace());
        }
    }

    #[test]
    fn an_orthonormal_frame_is_its_own_fit_with_zero_discrepancies() {
        let mut rng = rng(3);
        for _ in 0..1_000 {
            let r = random_rotation(&mut rng);
            let covariances = [0, 1, 2].map(|_| random_covariance(&mut rng, 0.01));
            let out = solve(&columns(&r), &covariances, None).expect("valid");
            assert!((out.rotation - r).amax() < 1e-14);
            assert!(out.discrepancies.iter().all(|d| *d < 1e-14));
        }
    }

    #[test]
    fn the_result_does_not_depend_on_the_scale_of_the_weights_or_of_the_frame() {
        let (vectors, covariances) = paper_example();
        let base = solve(&vectors, &covariances, Some([0.2, 0.3, 0.5])).expect("valid");
        for (got, want) in base.weights.iter().zip([0.2, 0.3, 0.5]) {
            assert!((got - want).abs() < 1e-16);
        }
        for scale in [1e-300, 7.0, 1e300] {
            let w = solve(
                &vectors,
                &covariances,
                Some([2.0, 3.0, 5.0].map(|x| x * scale)),
            )
            .expect("valid");
            assert!((w.rotation - base.rotation).amax() < 1e-15);
            assert!(relative_difference(&w.covariance, &base.covariance) < 1e-14);
            let big = vectors.map(|m| m * scale);
            let f = solve(&big, &covariances, Some([0.2, 0.3, 0.5])).expect("valid");
            assert!((f.rotation - base.rotation).amax() < 1e-15, "scale {scale}");
            assert!(relative_difference(&f.covariance, &base.covariance) < 1e-14);
            for (a, b) in f.discrepancies.iter().zip(base.discrepancies) {
                assert!((a - b).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn default_weights_are_inversely_proportional_to_the_traces() {
        let (vectors, covariances) = paper_example();
        let out = solve(&vectors, &covariances, None).expect("valid");
        let products = [0, 1, 2].map(|i| out.weights[i] * covariances[i].trace());
        for p in products {
            assert!((p - products[0]).abs() < 1e-15 * products[0]);
        }
        // Traces 1e8 apart: the small one takes almost all the weight; nothing overflows.
        let tiny = Matrix3::identity() * 1e-4;
        let huge = Matrix3::identity() * 1e4;
        let out = solve(&vectors, &[tiny, huge, huge], None).expect("valid");
        assert!((out.weights[0] - 1.0).abs() < 1e-7 && out.weights[1] > 0.0);
        assert!(out.covariance.iter().all(|x| x.is_finite()));
        // Covariances near the top of the range: weights computed without overflow.
        let out =
            solve(&vectors, &[huge * 1e303, huge * 2e303, huge * 4e303], None).expect("valid");
        assert!((out.weights[0] - 4.0 / 7.0).abs() < 1e-15);
        assert!(out.covariance.iter().all(|x| x.is_finite()) && out.rms_angle.is_finite());
        // Traces 1e300 apart: the rotation about m₁ would rest on weights of 1e-300, far below
        // rounding, so the weighted frame is degenerate.
        let e = solve(&vectors, &[tiny * 1e-146, huge * 1e146, huge * 1e146], None).unwrap_err();
        assert_eq!(e, CovarianceError::DegenerateFrame);
    }

    #[test]
    fn one_zero_weight_is_allowed_and_extreme_weights_stay_finite() {
        let (vectors, covariances) = paper_example();
        let out = solve(&vectors, &covariances, Some([1.0, 1.0, 0.0])).expect("one zero is fine");
        assert_eq!(out.weights, [0.5, 0.5, 0.0]);
        assert!(out.covariance.iter().all(|x| x.is_finite()) && out.rms_angle > 0.0);
        for weights in [
            [1.0, 1e-9, 1e-9],
            [1.0, 1e-9, 0.0],
            [1e-300, 1e-300, 1e-309],
        ] {
            let out = solve(&vectors, &covariances, Some(weights)).expect("valid");
            assert!(out.covariance.iter().all(|x| x.is_finite()), "{weights:?}");
            assert!(out.rms_angle.is_finite());
        }
        // Weights so small against the first that they are below rounding: the weighted frame
        // has rank 1 numerically.
        for weights in [
            [1.0, 1e-200, 1e-200],
            [1.0, 1e-300, 0.0],
            [1.0, 5e-324, 5e-324],
        ] {
            let e = solve(&vectors, &covariances, Some(weights)).unwrap_err();
            assert_eq!(e, CovarianceError::DegenerateFrame, "{weights:?}");
        }
        // Zero covariances with given weights: a zero V[R].
        let zero = [Matrix3::zeros(); 3];
        let out = solve(&vectors, &zero, Some([1.0, 1.0, 1.0])).expect("valid");
        assert_eq!(out.covariance, Matrix3::zeros());
        assert_eq!((out.rms_angle, out.principal_rms), (0.0, 0.0));
        assert!((out.principal_axis.norm() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn each_invalid_input_is_reported_with_its_field_and_index() {
        let (vectors, covariances) = paper_example();
        let with_vector = |i: usize, v: Vector3<f64>| {
            let mut vs = vectors;
            vs[i] = v;
            solve(&vs, &covariances, None).unwrap_err()
        };
        let with_covariance = |i: usize, c: Matrix3<f64>| {
            let mut cs = covariances;
            cs[i] = c;
            solve(&vectors, &cs, None).unwrap_err()
        };
        let with_weights = |w: [f64; 3]| solve(&vectors, &covariances, Some(w)).unwrap_err();

        let mut nan_entry = covariances[1];
        nan_entry[(0, 2)] = f64::INFINITY;
        let mut asymmetric = covariances[0];
        asymmetric[(1, 2)] *= 1.01;
        let cases: Vec<(CovarianceError, CovarianceError, Location<FrameField>)> = vec![
            (
                with_vector(2, Vector3::new(0.0, f64::NAN, 1.0)),
                CovarianceError::NonFiniteVector {
                    index: 2,
                    component: 1,
                },
                at(FrameField::Vectors, &[2, 1]),
            ),
            (
                with_vector(1, Vector3::zeros()),
                CovarianceError::ZeroVector { index: 1 },
                at(FrameField::Vectors, &[1]),
            ),
            (
                solve(
                    &[vectors[0], vectors[0] * 3.0, -vectors[0]],
                    &covariances,
                    None,
                )
                .unwrap_err(),
                CovarianceError::DegenerateFrame,
                at(FrameField::Vectors, &[]),
            ),
            (
                with_covariance(1, nan_entry),
                CovarianceError::NonFiniteCovariance {
                    index: 1,
                    row: 0,
                    col: 2,
                },
                at(FrameField::Covariances, &[1, 0, 2]),
            ),
            (
                with_covariance(0, Matrix3::zeros()),
                CovarianceError::ZeroTrace { index: 0 },
                at(FrameField::Covariances, &[0]),
            ),
            (
                solve(&vectors, &[Matrix3::zeros(); 3], None).unwrap_err(),
                CovarianceError::AllTracesZero,
                at(FrameField::Covariances, &[]),
            ),
            (
                with_weights([1.0, f64::NAN, 1.0]),
                CovarianceError::NonFiniteWeight { index: 1 },
                at(FrameField::Weights, &[1]),
            ),
            (
                with_weights([1.0, 1.0, -0.5]),
                CovarianceError::NegativeWeight { index: 2 },
                at(FrameField::Weights, &[2]),
            ),
            (
                with_weights([0.0, 0.0, 0.0]),
                CovarianceError::AllWeightsZero,
                at(FrameField::Weights, &[]),
            ),
            (
                with_weights([0.0, 3.0, 0.0]),
                CovarianceError::TwoZeroWeights {
                    first: 0,
                    second: 2,
                },
                at(FrameField::Weights, &[2]),
            ),
            (
                with_weights([1e300, 1e-300, 0.0]),
                CovarianceError::TwoZeroWeights {
                    first: 1,
                    second: 2,
                },
                at(FrameField::Weights, &[2]),
            ),
        ];
        for (got, want, location) in cases {
            assert_eq!(got, want);
            assert_eq!(got.location(), location, "{got:?}");
        }
        // Two parallel vectors and a zero weight on the third are degenerate as well,
        let parallel = [vectors[0], vectors[0], vectors[2]];
        assert_eq!(
            solve(&parallel, &covariances, Some([1.0, 1.0, 0.0])).unwrap_err(),
            CovarianceError::DegenerateFrame
        );
        // but two parallel vectors with a weighted third are a valid (if poor) frame.
        assert!(solve(&parallel, &covariances, None).is_ok());

        let asym = with_covariance(0, asymmetric);
        assert!(matches!(
            asym,
            CovarianceError::AsymmetricCovariance { index: 0, row: 1, col: 2, relative_asymmetry }
                if (relative_asymmetry - 0.01 * 5.857 / 9.070).abs() < 1e-12
        ));
        assert_eq!(asym.location(), at(FrameField::Covariances, &[0, 1, 2]));
        // An asymmetry at the printing level of the paper (one unit in the 3rd decimal) passes.
        let mut printed = covariances[2];
        printed[(0, 1)] += 0.001e-5;
        assert!(solve(&vectors, &[covariances[0], covariances[1], printed], None).is_ok());

        let indefinite = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -0.01));
        let e = with_covariance(1, indefinite);
        assert!(matches!(
            e,
            CovarianceError::NotPositiveSemidefinite { index: 1, .. }
        ));
        let as_error: &dyn std::error::Error = &e;
        assert!(as_error.to_string().contains("covariance 1"));
    }

    #[test]
    fn every_error_says_what_is_wrong_and_with_which_entry() {
        use CovarianceError as E;
        let messages = [
            (
                E::NonFiniteVector {
                    index: 2,
                    component: 1,
                },
                "vector 2 has a non-finite component 1",
            ),
            (
                E::ZeroVector { index: 1 },
                "vector 1 is zero: it has no direction",
            ),
            (
                E::NonFiniteCovariance {
                    index: 1,
                    row: 0,
                    col: 2,
                },
                "covariance 1 has a non-finite entry at row 0, column 2",
            ),
            (
                E::AsymmetricCovariance {
                    index: 0,
                    row: 1,
                    col: 2,
                    relative_asymmetry: 0.5,
                },
                "covariance 0 is not symmetric: entries (1, 2) and (2, 1) differ by 5e-1 of its \
                 largest entry (tolerance 1e-3)",
            ),
            (
                E::AllTracesZero,
                "all covariances are zero, so the default weights 1/tr V are undefined",
            ),
            (
                E::ZeroTrace { index: 0 },
                "covariance 0 is zero (or negligible against the others): its default weight \
                 1/tr V is unbounded and the other two weights vanish",
            ),
            (E::NonFiniteWeight { index: 1 }, "weight 1 is not finite"),
            (E::NegativeWeight { index: 2 }, "weight 2 is negative"),
            (E::AllWeightsZero, "all weights are zero"),
            (
                E::TwoZeroWeights {
                    first: 0,
                    second: 2,
                },
                "weights 0 and 2 are both zero (or negligible): the fit's linearisation is \
                 singular (1 - W = 0 for the third)",
            ),
            (
                E::DegenerateFrame,
                "the weighted vectors W·m span only one direction (within rounding): the \
                 rotation about it is not determined",
            ),
        ];
        for (error, message) in messages {
            assert_eq!(error.to_string(), message);
        }
    }

    #[test]
    fn lists_of_the_wrong_length_are_rejected_by_from_slices() {
        let (vectors, covariances) = paper_example();
        let e = FrameProblem::from_slices(&vectors[..2], &covariances, None).unwrap_err();
        assert_eq!(
            e,
            CovarianceError::WrongCount {
                field: FrameField::Vectors,
                found: 2
            }
        );
        assert_eq!(e.location(), at(FrameField::Vectors, &[]));
        assert_eq!(
            e.to_string(),
            "vectors must have exactly 3 entries, found 2"
        );
        let four = [covariances[0]; 4];
        let e = FrameProblem::from_slices(&vectors, &four, None).unwrap_err();
        assert_eq!(e.location(), at(FrameField::Covariances, &[]));
        let e = FrameProblem::from_slices(&vectors, &covariances, Some(&[1.0])).unwrap_err();
        assert_eq!(
            e,
            CovarianceError::WrongCount {
                field: FrameField::Weights,
                found: 1
            }
        );
        let ok = FrameProblem::from_slices(&vectors, &covariances, Some(&[1.0, 2.0, 3.0]))
            .expect("three of each");
        assert_eq!(ok.weights, Some([1.0, 2.0, 3.0]));
        assert!(rotation_covariance(&ok).is_ok());
    }
}

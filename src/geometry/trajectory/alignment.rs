//! Alignment of an estimated trajectory onto the reference: evo's Umeyama se3/sim3/scale and
//! origin alignments (evo `core/trajectory.py` `align`, `align_origin`; `core/geometry.py`
//! `umeyama_alignment`), and an exact alignment that also uses the orientations.
//!
//! # evo's alignments
//!
//! ```text
//! se3     (R, t)    = argmin Σ ‖pᵢ − (R p′ᵢ + t)‖²                      [Umeyama91 eqs 40–41]
//! sim3    (s, R, t) = argmin Σ ‖pᵢ − (s R p′ᵢ + t)‖²                    [Umeyama91 eqs 40–42]
//! scale   s of sim3 alone: P′ᵢ ← [R′ᵢ | s t′ᵢ]
//! origin  T = P₀ P′₀⁻¹, P′ᵢ ← T P′ᵢ  (the estimate's first pose onto the reference's)
//! applied P′ᵢ ← [R | t] · [R′ᵢ | s t′ᵢ]   (evo: `scale(s)`, then `transform(se3(R, t))`)
//! ```
//!
//! # Position and yaw (rpg_trajectory_evaluation's `align_posyaw`)
//!
//! Visual-inertial odometry observes gravity, so only the yaw about the reference's z axis and
//! the translation are free (4 DoF):
//!
//! ```text
//! posyaw       R = R_z(θ),  θ = atan2(K₁₀ − K₀₁, K₀₀ + K₁₁),  t = p̄ − R p̄′,  s = 1
//!              K = K_p + w K_R  (K_p, K_R below; w = 0 is rpg's fit)
//! posyaw_sim3  the same R, s = tr(Rᵀ K_p) / σ′² (Umeyama's scale with R fixed), t = p̄ − s R p̄′
//! ```
//!
//! tr(R_z(θ)ᵀ K) = cos θ (K₀₀ + K₁₁) + sin θ (K₁₀ − K₀₁) + K₂₂, so θ maximises it: the yaw is
//! the exact minimiser of the objective F below over rotations about z (rpg finds the same θ as
//! π/2 − atan2(B, A) of Kᵀ; the atan2 of the sine-like and cosine-like sums is exact at every
//! angle). With the scale, s is the least-squares scale for that R; for w = 0 the pair (θ, s) is
//! the joint minimiser (s ∝ tr(R_zᵀ K_p), which θ maximises); for w > 0 the yaw is that of the
//! scale-free objective, as the contract defines it, not re-optimised with s.
//!
//! p, R are the reference's positions and orientations, p′, R′ the estimate's; only the first
//! `align_poses` associated poses enter the fit (evo's `n_to_align`), all are moved. The
//! Umeyama fits are [`fit_points`] of the fit module (Kanatani's Theorem 1 on the centred
//! correlation, Umeyama's scale), which is evo's computation with the same unique optimum.
//!
//! # With the orientations (orientation weight w > 0)
//!
//! ```text
//! F(s, R, t) = Σ ‖pᵢ − (s R p′ᵢ + t)‖² + w Σ ‖Rᵢ − R R′ᵢ‖²_F  → min    (s ≥ 0 for sim3, s = 1 for se3)
//! ```
//!
//! Centring removes t (t = p̄ − s R p̄′), and ‖Rᵢ − R R′ᵢ‖²_F = 6 − 2 tr(Rᵀ Rᵢ R′ᵢᵀ), so
//!
//! ```text
//! F = C − φ(s, R),   φ(s, R) = 2 tr(Rᵀ M(s)) − s² σ′²,   M(s) = s K_p + w K_R
//! K_p = Σ (pᵢ − p̄)(p′ᵢ − p̄′)ᵀ,   K_R = Σ Rᵢ R′ᵢᵀ,   σ′² = Σ ‖p′ᵢ − p̄′‖²,   C = Σ ‖pᵢ − p̄‖² + 6wn
//! ```
//!
//! For fixed s this is Kanatani's Problem 2 on M(s) [Kanatani94 eq 4], solved by one SVD
//! [Kanatani94 Thm 1, eq 13]: that is the whole se3 solution. For sim3 the scale couples in:
//! with h(s) = max_R tr(Rᵀ M(s)), the problem is the one-dimensional
//!
//! ```text
//! max φ(s) = 2 h(s) − s² σ′²  over s ∈ [0, s₀],   s₀ = h_p / σ′² (Umeyama's scale, w = 0)
//! ```
//!
//! - h is convex (a maximum of functions affine in s), with slope a(s) = tr(R(s)ᵀ K_p) ≤ h_p
//!   = max_R tr(Rᵀ K_p); so for s > s₀, φ(s) − φ(s₀) ≤ (s − s₀)(2h_p − (s + s₀)σ′²) < 0: the
//!   optimum lies in [0, s₀], i.e. the orientations can only shrink evo's scale.
//! - Local solution: alternating R and s, s ← a(s)/σ′², raises φ at every step (block
//!   coordinate ascent on φ(s, R)); it stops when a step moves s by at most
//!   [`SCALE_STEP_RTOL`]·s₀.
//! - Global certificate: on an interval [l, u], convexity puts h below its chord, so
//!   2·chord(s) − s²σ′² (a concave quadratic, maximised in closed form) bounds φ from above.
//!   Branch and bound over [0, s₀] discards every interval whose bound is within
//!   [`SCALE_CERTIFICATE_RTOL`] of the best φ found; an interval that holds a higher value
//!   restarts the alternation there. When it ends no s ∈ [0, s₀] has φ more than that
//!   tolerance above the returned one: the returned (s, R, t) is the global minimiser of F
//!   to that tolerance (and a stationary point to round-off).
//!
//! With w = 0 the weighted fit is the Umeyama fit (M = s K_p); the evaluation uses
//! [`fit_points`] for it, so w = 0 is evo's result.

use super::{EvaluationOption, Role, TrajectoryError};
use crate::geometry::fit::{
    FitError, FitField, FitMethod, PointProblem, RANK_RTOL, fit_correlation, fit_points,
};
use crate::geometry::rotation::UnitQuat;
use nalgebra::{Matrix3, Similarity3, Translation3, Vector3};

/// Alternation stops when a step moves the scale by at most this fraction of s₀: 64ε, a few
/// ulps of s after the SVD round-off (≈ 10ε relative) that every evaluation of a(s) carries.
pub const SCALE_STEP_RTOL: f64 = 64.0 * f64::EPSILON;

/// Branch and bound discards an interval whose upper bound on φ is within this fraction of
/// φ's magnitude (s₀·h_p + 2h(0)) of the best value found. An evaluation of φ errs by a few
/// ε times that magnitude (the SVD and the sum tr(RᵀM)), so 1e-12 stays three orders above
/// round-off, and it bounds the sub-optimality of F by 1e-12 of the explained variance.
pub const SCALE_CERTIFICATE_RTOL: f64 = 1e-12;

/// Iteration bound of one alternation. It converges linearly with the rate a′(s)/σ′², which
/// is ≪ 1 unless the orientations pull the rotation hard against the positions; the bound
/// only guarantees termination (every step raises φ, so the result is never worse than s₀).
const SCALE_MAX_ITERATIONS: usize = 500;

/// Bound on branch-and-bound evaluations of φ (each one 3×3 SVD). A certificate takes tens to
/// a few hundred; the bound only guarantees termination.
const SCALE_MAX_EVALUATIONS: usize = 20_000;

/// Which alignment the estimate gets before the errors are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AlignmentMethod {
    /// No alignment (evo's default).
    #[default]
    None,
    /// Rotation and translation, Umeyama on the positions (evo's `--align`).
    Se3,
    /// Scale, rotation and translation (evo's `--align --correct_scale`).
    Sim3,
    /// The Sim(3) Umeyama scale alone (evo's `--correct_scale`).
    Scale,
    /// The estimate's first pose onto the reference's first pose (evo's `--align_origin`).
    Origin,
    /// Yaw about the reference's z axis and translation (rpg_trajectory_evaluation's
    /// `align_posyaw`, the 4-DoF alignment of visual-inertial odometry).
    PosYaw,
    /// `PosYaw` and a scale: Umeyama's scale with the yaw rotation fixed.
    PosYawSim3,
}

impl AlignmentMethod {
    /// Every method, in the documentation's order.
    pub const ALL: [Self; 7] = [
        AlignmentMethod::None,
        AlignmentMethod::Se3,
        AlignmentMethod::Sim3,
        AlignmentMethod::Scale,
        AlignmentMethod::Origin,
        AlignmentMethod::PosYaw,
        AlignmentMethod::PosYawSim3,
    ];

    /// The request spelling: `"none"`, `"se3"`, `"sim3"`, `"scale"`, `"origin"`, `"posyaw"`,
    /// `"posyaw_sim3"`.
    pub const fn name(self) -> &'static str {
        match self {
            AlignmentMethod::None => "none",
            AlignmentMethod::Se3 => "se3",
            AlignmentMethod::Sim3 => "sim3",
            AlignmentMethod::Scale => "scale",
            AlignmentMethod::Origin => "origin",
            AlignmentMethod::PosYaw => "posyaw",
            AlignmentMethod::PosYawSim3 => "posyaw_sim3",
        }
    }
}

/// Options of the alignment.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AlignmentOptions {
    /// The method.
    pub method: AlignmentMethod,
    /// Fit on the first n associated poses only (evo's `n_to_align`; `None` = all; more than
    /// there are = all, as numpy's slicing). Not used by `Origin`.
    pub align_poses: Option<usize>,
    /// w ≥ 0 of the orientation term (module documentation); 0 is evo (and rpg for the posyaw
    /// methods). Used by `Se3`, `Sim3`, `PosYaw` and `PosYawSim3` only.
    pub orientation_weight: f64,
}

/// A similarity P′ ↦ [R | t] · [R′ | s t′], i.e. positions p′ ↦ R (s p′) + t and orientations
/// R′ ↦ R R′.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alignment {
    /// R.
    pub rotation: UnitQuat,
    /// t.
    pub translation: Vector3<f64>,
    /// s (1 for se3 and origin).
    pub scale: f64,
}

impl Alignment {
    /// The identity.
    pub const IDENTITY: Alignment = Alignment {
        rotation: UnitQuat::IDENTITY,
        translation: Vector3::new(0.0, 0.0, 0.0),
        scale: 1.0,
    };

    /// The alignment as an nalgebra similarity x ↦ s R x + t.
    pub fn similarity(&self) -> Similarity3<f64> {
        Similarity3::from_parts(
            Translation3::from(self.translation),
            super::to_nalgebra(&self.rotation),
            self.scale,
        )
    }

    /// A position moved by the alignment: R (s p′) + t (scale first, as evo).
    pub fn apply_position(&self, rotation: &Matrix3<f64>, p: &Vector3<f64>) -> Vector3<f64> {
        rotation * (p * self.scale) + self.translation
    }

    /// Moves positions and orientations in place.
    pub fn apply(&self, positions: &mut [Vector3<f64>], orientations: &mut [UnitQuat]) {
        let r = self.rotation.to_matrix();
        for p in positions.iter_mut() {
            *p = self.apply_position(&r, p);
        }
        for q in orientations.iter_mut() {
            *q = self.rotation.compose(q);
        }
    }
}

/// How the sim3 scale with orientations was found (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaleSearch {
    /// Alternation steps in all.
    pub iterations: usize,
    /// Evaluations of φ by the branch and bound.
    pub evaluations: usize,
    /// The branch and bound ended with every interval discarded (global optimum certified).
    pub certified: bool,
}

/// The positions and orientations of a trajectory's poses, as the alignment reads them.
#[derive(Debug, Clone, Copy)]
pub struct PoseSlices<'a> {
    /// Positions p (or p′).
    pub positions: &'a [Vector3<f64>],
    /// Orientations R (or R′), one per position.
    pub orientations: &'a [UnitQuat],
}

impl<'a> PoseSlices<'a> {
    /// The poses of `positions` and `orientations`.
    pub fn new(positions: &'a [Vector3<f64>], orientations: &'a [UnitQuat]) -> Self {
        Self {
            positions,
            orientations,
        }
    }
}

/// Fits the alignment of the estimate (p′, R′) onto the reference (p, R), pose k with pose k.
///
/// Returns `None` for [`AlignmentMethod::None`].
///
/// # Errors
///
/// [`TrajectoryError::PoseCountMismatch`] (slices of different lengths or empty),
/// [`TrajectoryError::InvalidOption`] (`align_poses` = 0, `orientation_weight` negative or not
/// finite), [`TrajectoryError::DegenerateAlignment`], [`TrajectoryError::ZeroSpread`].
pub fn fit_alignment(
    reference: PoseSlices<'_>,
    estimate: PoseSlices<'_>,
    options: &AlignmentOptions,
) -> Result<Option<Alignment>, TrajectoryError> {
    fit_alignment_with_search(reference, estimate, options)
        .map(|found| found.map(|(alignment, _)| alignment))
}

/// Checks the alignment options.
pub(crate) fn check_options(options: &AlignmentOptions) -> Result<(), TrajectoryError> {
    let w = options.orientation_weight;
    if !(w.is_finite() && w >= 0.0) {
        return Err(TrajectoryError::InvalidOption {
            option: EvaluationOption::OrientationWeight,
            value: w,
        });
    }
    if options.align_poses == Some(0) {
        return Err(TrajectoryError::InvalidOption {
            option: EvaluationOption::AlignPoses,
            value: 0.0,
        });
    }
    Ok(())
}

/// [`fit_alignment`] with the diagnostics of the scale search (`None` unless sim3 with w > 0).
pub fn fit_alignment_with_search(
    reference: PoseSlices<'_>,
    estimate: PoseSlices<'_>,
    options: &AlignmentOptions,
) -> Result<Option<(Alignment, Option<ScaleSearch>)>, TrajectoryError> {
    check_options(options)?;
    let (reference_positions, reference_orientations) =
        (reference.positions, reference.orientations);
    let (estimate_positions, estimate_orientations) = (estimate.positions, estimate.orientations);
    let n = reference_positions.len();
    if n == 0
        || reference_orientations.len() != n
        || estimate_positions.len() != n
        || estimate_orientations.len() != n
    {
        return Err(TrajectoryError::PoseCountMismatch {
            reference: n.min(reference_orientations.len()),
            estimate: estimate_positions.len().min(estimate_orientations.len()),
        });
    }
    let w = options.orientation_weight;
    let used = options.align_poses.map_or(n, |k| k.min(n));
    let (rp, rq, ep, eq) = (
        reference_positions
            .get(..used)
            .unwrap_or(reference_positions),
        reference_orientations
            .get(..used)
            .unwrap_or(reference_orientations),
        estimate_positions.get(..used).unwrap_or(estimate_positions),
        estimate_orientations
            .get(..used)
            .unwrap_or(estimate_orientations),
    );
    Ok(Some(match options.method {
        AlignmentMethod::None => return Ok(None),
        AlignmentMethod::Origin => (
            origin_alignment(
                reference_positions,
                reference_orientations,
                estimate_positions,
                estimate_orientations,
            )?,
            None,
        ),
        AlignmentMethod::Scale => {
            // [evo trajectory.py align]: correct_only_scale applies the Sim(3) scale alone.
            let fit = umeyama(rp, ep, true)?;
            (
                Alignment {
                    rotation: UnitQuat::IDENTITY,
                    translation: Vector3::zeros(),
                    scale: fit.scale,
                },
                None,
            )
        }
        AlignmentMethod::Se3 | AlignmentMethod::Sim3 if w == 0.0 => (
            umeyama(rp, ep, options.method == AlignmentMethod::Sim3)?,
            None,
        ),
        AlignmentMethod::Se3 => (weighted_se3(&moments(rp, rq, ep, eq), w)?, None),
        AlignmentMethod::Sim3 => {
            let (alignment, search) = weighted_sim3(&moments(rp, rq, ep, eq), w)?;
            (alignment, Some(search))
        }
        AlignmentMethod::PosYaw | AlignmentMethod::PosYawSim3 => (
            posyaw(
                &moments(rp, rq, ep, eq),
                w,
                options.method == AlignmentMethod::PosYawSim3,
            )?,
            None,
        ),
    }))
}

/// [evo trajectory.py align_origin]: T = P₀ P′₀⁻¹ = [R₀R′₀ᵀ | t₀ − R₀R′₀ᵀ t′₀].
fn origin_alignment(
    rp: &[Vector3<f64>],
    rq: &[UnitQuat],
    ep: &[Vector3<f64>],
    eq: &[UnitQuat],
) -> Result<Alignment, TrajectoryError> {
    let (Some(t0), Some(q0), Some(t0e), Some(q0e)) =
        (rp.first(), rq.first(), ep.first(), eq.first())
    else {
        return Err(TrajectoryError::PoseCountMismatch {
            reference: rp.len(),
            estimate: ep.len(),
        });
    };
    let rotation = q0.compose(&q0e.inverse());
    let translation = t0 - rotation.to_matrix() * t0e;
    Ok(Alignment {
        rotation,
        translation,
        scale: 1.0,
    })
}

/// Umeyama's fit of the estimate's positions onto the reference's [Umeyama91 eqs 40–42], by
/// the fit module (K centred, Kanatani's Theorem 1, Umeyama's scale when `with_scale`).
fn umeyama(
    rp: &[Vector3<f64>],
    ep: &[Vector3<f64>],
    with_scale: bool,
) -> Result<Alignment, TrajectoryError> {
    let mut problem = PointProblem::new(ep, rp);
    problem.scale = with_scale;
    problem.method = FitMethod::Svd;
    let fit = fit_points(&problem).map_err(|e| match e {
        FitError::ZeroSpread { field } => TrajectoryError::ZeroSpread {
            trajectory: if field == FitField::Target {
                Role::Reference
            } else {
                Role::Estimate
            },
        },
        // Too few points (one), or anything the finite, equal-length inputs cannot cause.
        _ => TrajectoryError::DegenerateAlignment {
            poses: rp.len(),
            rank: 0,
        },
    })?;
    // [evo geometry.py umeyama_alignment]: "Degenerate covariance rank" below rank m − 1.
    if fit.fit.rank < 2 {
        return Err(TrajectoryError::DegenerateAlignment {
            poses: rp.len(),
            rank: fit.fit.rank,
        });
    }
    Ok(Alignment {
        rotation: UnitQuat::from_rotation_matrix(&fit.fit.rotation),
        translation: fit.translation,
        scale: fit.scale,
    })
}

/// The centred moments of the weighted problem (module documentation).
#[derive(Debug, Clone, Copy)]
struct Moments {
    /// The number of pose pairs.
    poses: usize,
    /// p̄, the reference centroid.
    ref_centroid: Vector3<f64>,
    /// p̄′, the estimate centroid.
    est_centroid: Vector3<f64>,
    /// K_p = Σ (pᵢ − p̄)(p′ᵢ − p̄′)ᵀ.
    k_points: Matrix3<f64>,
    /// K_R = Σ Rᵢ R′ᵢᵀ.
    k_rotations: Matrix3<f64>,
    /// σ′² = Σ ‖p′ᵢ − p̄′‖².
    est_spread: f64,
    /// Σ ‖pᵢ − p̄‖².
    ref_spread: f64,
    /// Σ ‖p′ᵢ‖², the scale of the round-off of σ′² (for the zero-spread test).
    est_magnitude: f64,
    /// Σ ‖pᵢ‖², likewise for the reference.
    ref_magnitude: f64,
}

/// Spreads below this fraction of the squared magnitude of the points are round-off of zero:
/// centring a coordinate of magnitude |p| errs by a few ε|p|, so the centred squares of
/// coincident points come out at ≲ (8ε)²·Σ‖p‖²; 64² ε² leaves a margin above that.
const ZERO_SPREAD_RTOL: f64 = (64.0 * f64::EPSILON) * (64.0 * f64::EPSILON);

fn moments(rp: &[Vector3<f64>], rq: &[UnitQuat], ep: &[Vector3<f64>], eq: &[UnitQuat]) -> Moments {
    let n = rp.len().max(1) as f64;
    let ref_centroid = rp.iter().sum::<Vector3<f64>>() / n;
    let est_centroid = ep.iter().sum::<Vector3<f64>>() / n;
    let mut k_points = Matrix3::zeros();
    let mut k_rotations = Matrix3::zeros();
    let (mut est_spread, mut ref_spread, mut est_magnitude, mut ref_magnitude) =
        (0.0, 0.0, 0.0, 0.0);
    for (((p, q), pe), qe) in rp.iter().zip(rq).zip(ep).zip(eq) {
        let a = p - ref_centroid;
        let b = pe - est_centroid;
        k_points += a * b.transpose(); // [Kanatani94 eq 3]
        k_rotations += q.compose(&qe.inverse()).to_matrix(); // Rᵢ R′ᵢᵀ
        est_spread += b.norm_squared();
        ref_spread += a.norm_squared();
        est_magnitude += pe.norm_squared();
        ref_magnitude += p.norm_squared();
    }
    Moments {
        poses: rp.len(),
        ref_centroid,
        est_centroid,
        k_points,
        k_rotations,
        est_spread,
        ref_spread,
        est_magnitude,
        ref_magnitude,
    }
}

/// tr(Rᵀ M).
fn trace_product(r: &Matrix3<f64>, m: &Matrix3<f64>) -> f64 {
    r.component_mul(m).sum()
}

/// se3 with orientations: R = argmax tr(Rᵀ(K_p + w K_R)) [Kanatani94 Thm 1, eq 13], t = p̄ − R p̄′.
fn weighted_se3(m: &Moments, w: f64) -> Result<Alignment, TrajectoryError> {
    let k = m.k_points + m.k_rotations * w;
    let fit = fit_correlation(&k, FitMethod::Svd);
    if fit.rank < 2 {
        return Err(TrajectoryError::DegenerateAlignment {
            poses: m.poses,
            rank: fit.rank,
        });
    }
    Ok(Alignment {
        rotation: UnitQuat::from_rotation_matrix(&fit.rotation),
        translation: m.ref_centroid - fit.rotation * m.est_centroid,
        scale: 1.0,
    })
}

/// Position and yaw, with Umeyama's scale for that rotation when `with_scale` (module
/// documentation) [rpg align_trajectory.py align_umeyama(yaw_only), get_best_yaw].
///
/// The yaw is undetermined when the rotation-like part (K₀₀ + K₁₁, K₁₀ − K₀₁) of the horizontal
/// correlation vanishes (one pose, positions on a vertical line, and w = 0): that is
/// [`TrajectoryError::DegenerateAlignment`] with rank 0, the rank of that part.
fn posyaw(m: &Moments, w: f64, with_scale: bool) -> Result<Alignment, TrajectoryError> {
    let k = m.k_points + m.k_rotations * w;
    // tr(R_z(θ)ᵀ K) = cos θ · cos_like + sin θ · sin_like + K₂₂ (nalgebra stores by columns).
    let [[k00, k10, _], [k01, k11, _], _] = k.data.0;
    let sin_like = k10 - k01;
    let cos_like = k00 + k11;
    if sin_like.hypot(cos_like) <= RANK_RTOL * k.norm() || k.norm() == 0.0 {
        return Err(TrajectoryError::DegenerateAlignment {
            poses: m.poses,
            rank: 0,
        });
    }
    let theta = sin_like.atan2(cos_like); // [rpg align_trajectory.py get_best_yaw]
    let half = 0.5 * theta;
    // R_z(θ): the x and y components are exactly zero.
    let rotation = UnitQuat::from_unit_components([half.cos(), 0.0, 0.0, half.sin()]);
    let r = rotation.to_matrix();
    let scale = if with_scale {
        if m.est_spread <= ZERO_SPREAD_RTOL * m.est_magnitude || m.est_spread == 0.0 {
            return Err(TrajectoryError::ZeroSpread {
                trajectory: Role::Estimate,
            });
        }
        // [Umeyama91 eq 42] with R fixed: s = tr(Rᵀ K_p) / σ′².
        let s = trace_product(&r, &m.k_points) / m.est_spread;
        if s <= 0.0 || !s.is_finite() {
            // The reference has no spread, or its correlation with the estimate under this
            // yaw is not positive: the least-squares scale ≥ 0 is 0.
            return Err(TrajectoryError::ZeroSpread {
                trajectory: Role::Reference,
            });
        }
        s
    } else {
        1.0
    };
    Ok(Alignment {
        rotation,
        translation: m.ref_centroid - r * (m.est_centroid * scale),
        scale,
    })
}

/// φ and its parts at one scale.
#[derive(Debug, Clone, Copy)]
struct ScalePoint {
    s: f64,
    /// h(s) = max_R tr(Rᵀ M(s)).
    h: f64,
    /// φ(s) = 2h(s) − s²σ′².
    phi: f64,
    /// a(s) = tr(R(s)ᵀ K_p), the slope of h.
    slope: f64,
    /// R(s).
    rotation: Matrix3<f64>,
    /// Numerical rank of M(s).
    rank: usize,
}

/// The one-dimensional scale problem of the module documentation.
struct ScaleProblem {
    k_points: Matrix3<f64>,
    k_rotations_w: Matrix3<f64>,
    spread: f64,
}

impl ScaleProblem {
    fn eval(&self, s: f64) -> ScalePoint {
        let m = self.k_points * s + self.k_rotations_w;
        let fit = fit_correlation(&m, FitMethod::Svd); // [Kanatani94 Thm 1, eq 13]
        let h = trace_product(&fit.rotation, &m);
        ScalePoint {
            s,
            h,
            phi: 2.0 * h - s * s * self.spread,
            slope: trace_product(&fit.rotation, &self.k_points),
            rotation: fit.rotation,
            rank: fit.rank,
        }
    }

    /// Alternation R ← R(s), s ← a(s)/σ′² from `start`, within [0, s_max].
    fn alternate(&self, start: ScalePoint, s_max: f64, iterations: &mut usize) -> ScalePoint {
        let mut point = start;
        for _ in 0..SCALE_MAX_ITERATIONS {
            let next_s = (point.slope / self.spread).clamp(0.0, s_max);
            if (next_s - point.s).abs() <= SCALE_STEP_RTOL * s_max {
                break;
            }
            *iterations += 1;
            let next = self.eval(next_s);
            // Each step raises φ in exact arithmetic; one that lowers it is round-off.
            if next.phi < point.phi {
                break;
            }
            point = next;
        }
        point
    }
}

/// Upper bound of φ on [l, u] from the chord of the convex h: max of 2·chord(s) − s²σ′².
fn interval_bound(l: &ScalePoint, u: &ScalePoint, spread: f64) -> f64 {
    let width = u.s - l.s;
    if width <= 0.0 {
        return l.phi.max(u.phi);
    }
    let slope = (u.h - l.h) / width;
    let s = (slope / spread).clamp(l.s, u.s);
    let chord = l.h + slope * (s - l.s);
    2.0 * chord - s * s * spread
}

/// sim3 with orientations: the exact scale search of the module documentation.
fn weighted_sim3(m: &Moments, w: f64) -> Result<(Alignment, ScaleSearch), TrajectoryError> {
    if m.est_spread <= ZERO_SPREAD_RTOL * m.est_magnitude || m.est_spread == 0.0 {
        return Err(TrajectoryError::ZeroSpread {
            trajectory: Role::Estimate,
        });
    }
    if m.ref_spread <= ZERO_SPREAD_RTOL * m.ref_magnitude || m.ref_spread == 0.0 {
        return Err(TrajectoryError::ZeroSpread {
            trajectory: Role::Reference,
        });
    }
    let problem = ScaleProblem {
        k_points: m.k_points,
        k_rotations_w: m.k_rotations * w,
        spread: m.est_spread,
    };
    // s₀ = h_p / σ′²: Umeyama's scale, the upper end of the search [Umeyama91 eq 42].
    let points_only = fit_correlation(&m.k_points, FitMethod::Svd);
    let h_points = trace_product(&points_only.rotation, &m.k_points);
    if h_points <= 0.0 {
        // K_p = O: the positions are uncorrelated, φ is largest at s = 0.
        return Err(TrajectoryError::ZeroSpread {
            trajectory: Role::Reference,
        });
    }
    let s_max = h_points / problem.spread;
    let mut iterations = 0;
    let low = problem.eval(0.0);
    let high = problem.eval(s_max);
    let mut best = problem.alternate(high, s_max, &mut iterations);
    let magnitude = s_max * h_points + 2.0 * low.h.abs();
    let tolerance = SCALE_CERTIFICATE_RTOL * magnitude;

    // Branch and bound over [0, s₀] (module documentation).
    let mut stack = vec![(low, high)];
    let mut evaluations = 0usize;
    let mut certified = true;
    while let Some((l, u)) = stack.pop() {
        if interval_bound(&l, &u, problem.spread) <= best.phi + tolerance {
            continue;
        }
        if evaluations >= SCALE_MAX_EVALUATIONS {
            certified = false;
            break;
        }
        evaluations += 1;
        let mid = problem.eval(0.5 * (l.s + u.s));
        if mid.phi > best.phi + tolerance {
            best = problem.alternate(mid, s_max, &mut iterations);
        }
        stack.push((l, mid));
        stack.push((mid, u));
    }
    if best.rank < 2 {
        return Err(TrajectoryError::DegenerateAlignment {
            poses: m.poses,
            rank: best.rank,
        });
    }
    let rotation = best.rotation;
    Ok((
        Alignment {
            rotation: UnitQuat::from_rotation_matrix(&rotation),
            translation: m.ref_centroid - rotation * (m.est_centroid * best.s),
            scale: best.s,
        },
        ScaleSearch {
            iterations,
            evaluations,
            certified,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::testing::random_quat;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn small_rotation(rng: &mut ChaCha8Rng, size: f64) -> UnitQuat {
        let v = Vector3::new(
            rng.random_range(-size..size),
            rng.random_range(-size..size),
            rng.random_range(-size..size),
        );
        UnitQuat::from_rotation_vector(&v).unwrap()
    }

    /// A reference and an estimate that is the reference under a similarity plus noise on both
    /// positions (`pos_noise`) and orientations (`rot_noise`, radians).
    #[allow(clippy::type_complexity)]
    fn noisy_pair(
        rng: &mut ChaCha8Rng,
        n: usize,
        pos_noise: f64,
        rot_noise: f64,
    ) -> (
        Vec<Vector3<f64>>,
        Vec<UnitQuat>,
        Vec<Vector3<f64>>,
        Vec<UnitQuat>,
    ) {
        let g = random_quat(rng);
        let gs = rng.random_range(0.5..2.0);
        let gt = Vector3::new(
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
        );
        let (mut rp, mut rq, mut ep, mut eq) = (vec![], vec![], vec![], vec![]);
        for _ in 0..n {
            let p = Vector3::new(
                rng.random_range(-2.0..2.0),
                rng.random_range(-2.0..2.0),
                rng.random_range(-1.0..1.0),
            );
            let q = random_quat(rng);
            rp.push(p);
            rq.push(q);
            // Estimate frame: p′ = gᵀ(p − t)/s, R′ = gᵀ R, then noise.
            let pe = g.inverse().to_matrix() * (p - gt) / gs
                + Vector3::new(
                    rng.random_range(-pos_noise..pos_noise),
                    rng.random_range(-pos_noise..pos_noise),
                    rng.random_range(-pos_noise..pos_noise),
                );
            ep.push(pe);
            eq.push(small_rotation(rng, rot_noise).compose(&g.inverse().compose(&q)));
        }
        (rp, rq, ep, eq)
    }

    /// F(s, R, t) of the module documentation, summed directly.
    fn objective(
        a: &Alignment,
        rp: &[Vector3<f64>],
        rq: &[UnitQuat],
        ep: &[Vector3<f64>],
        eq: &[UnitQuat],
        w: f64,
    ) -> f64 {
        let r = a.rotation.to_matrix();
        let mut f = 0.0;
        for (((p, q), pe), qe) in rp.iter().zip(rq).zip(ep).zip(eq) {
            f += (p - (r * pe * a.scale + a.translation)).norm_squared();
            f += w * (q.to_matrix() - r * qe.to_matrix()).norm_squared();
        }
        f
    }

    #[test]
    fn the_weighted_fit_with_zero_weight_is_the_umeyama_fit() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..50 {
            let (rp, rq, ep, eq) = noisy_pair(&mut rng, 40, 0.05, 0.05);
            let se3 = umeyama(&rp, &ep, false).unwrap();
            let wse3 = weighted_se3(&moments(&rp, &rq, &ep, &eq), 0.0).unwrap();
            let sim3 = umeyama(&rp, &ep, true).unwrap();
            let (wsim3, search) = weighted_sim3(&moments(&rp, &rq, &ep, &eq), 0.0).unwrap();
            assert!(search.certified);
            for (a, b) in [(se3, wse3), (sim3, wsim3)] {
                assert!((a.rotation.to_matrix() - b.rotation.to_matrix()).amax() < 1e-12);
                assert!((a.translation - b.translation).amax() < 1e-12);
                assert!((a.scale - b.scale).abs() < 1e-12 * a.scale);
            }
        }
    }

    #[test]
    fn the_weighted_optimum_is_not_lowered_by_small_perturbations_of_s_r_or_t() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for case in 0..40 {
            let (rp, rq, ep, eq) = noisy_pair(&mut rng, 60, 0.1, 0.2);
            let w = [0.01, 0.1, 1.0, 10.0][case % 4];
            for with_scale in [false, true] {
                let a = if with_scale {
                    let (a, search) = weighted_sim3(&moments(&rp, &rq, &ep, &eq), w).unwrap();
                    assert!(search.certified);
                    a
                } else {
                    weighted_se3(&moments(&rp, &rq, &ep, &eq), w).unwrap()
                };
                let f0 = objective(&a, &rp, &rq, &ep, &eq, w);
                for _ in 0..30 {
                    let size = 10f64.powi(-rng.random_range(2..6));
                    let mut b = a;
                    b.rotation = small_rotation(&mut rng, size).compose(&a.rotation);
                    b.translation += Vector3::new(
                        rng.random_range(-size..size),
                        rng.random_range(-size..size),
                        rng.random_range(-size..size),
                    );
                    if with_scale {
                        b.scale *= 1.0 + rng.random_range(-size..size);
                    }
                    let f1 = objective(&b, &rp, &rq, &ep, &eq, w);
                    assert!(
                        f1 >= f0 * (1.0 - 1e-13),
                        "case {case}, w {w}, scale {with_scale}: {f1} < {f0}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_scale_search_finds_the_global_optimum_of_a_one_dimensional_scan() {
        // Orientations that disagree with the positions (a random rotation between them) make
        // φ(s) far from quadratic; a dense scan must not beat the certified optimum.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..20 {
            let (rp, rq, ep, mut eq) = noisy_pair(&mut rng, 30, 0.3, 0.1);
            let twist = random_quat(&mut rng);
            for q in eq.iter_mut() {
                *q = twist.compose(q);
            }
            let w = rng.random_range(0.05..5.0);
            let (a, search) = weighted_sim3(&moments(&rp, &rq, &ep, &eq), w).unwrap();
            assert!(search.certified);
            let f0 = objective(&a, &rp, &rq, &ep, &eq, w);
            let m = moments(&rp, &rq, &ep, &eq);
            let problem = ScaleProblem {
                k_points: m.k_points,
                k_rotations_w: m.k_rotations * w,
                spread: m.est_spread,
            };
            let umeyama_scale = umeyama(&rp, &ep, true).unwrap().scale;
            assert!(a.scale <= umeyama_scale * (1.0 + 1e-12));
            for k in 0..=400 {
                let s = umeyama_scale * 1.2 * k as f64 / 400.0;
                let p = problem.eval(s);
                let b = Alignment {
                    rotation: UnitQuat::from_rotation_matrix(&p.rotation),
                    translation: m.ref_centroid - p.rotation * (m.est_centroid * s),
                    scale: s,
                };
                let f1 = objective(&b, &rp, &rq, &ep, &eq, w);
                assert!(f1 >= f0 * (1.0 - 1e-12), "s = {s}: {f1} < {f0}");
            }
        }
    }

    #[test]
    fn degenerate_and_spread_free_inputs_are_errors() {
        let line: Vec<Vector3<f64>> = (0..5).map(|i| Vector3::new(i as f64, 0.0, 0.0)).collect();
        let q = vec![UnitQuat::IDENTITY; 5];
        let options = |method| AlignmentOptions {
            method,
            align_poses: None,
            orientation_weight: 0.0,
        };
        // Reference and estimate positions, every orientation the identity.
        let fit =
            |reference: &[Vector3<f64>], estimate: &[Vector3<f64>], options: &AlignmentOptions| {
                fit_alignment(
                    PoseSlices::new(reference, &q),
                    PoseSlices::new(estimate, &q),
                    options,
                )
            };
        assert!(matches!(
            fit(&line, &line, &options(AlignmentMethod::Se3)),
            Err(TrajectoryError::DegenerateAlignment { poses: 5, rank: 1 })
        ));
        // With the orientations the collinear positions are enough.
        let mut weighted = options(AlignmentMethod::Se3);
        weighted.orientation_weight = 1.0;
        let a = fit(&line, &line, &weighted).unwrap().unwrap();
        assert!((a.rotation.angle()).abs() < 1e-15);
        let point = vec![Vector3::new(1.0, 2.0, 3.0); 5];
        weighted.method = AlignmentMethod::Sim3;
        assert_eq!(
            fit(&line, &point, &weighted),
            Err(TrajectoryError::ZeroSpread {
                trajectory: Role::Estimate
            })
        );
        assert_eq!(
            fit(&point, &line, &weighted),
            Err(TrajectoryError::ZeroSpread {
                trajectory: Role::Reference
            })
        );
        let mut zero = options(AlignmentMethod::Se3);
        zero.align_poses = Some(0);
        assert_eq!(
            fit(&line, &line, &zero),
            Err(TrajectoryError::InvalidOption {
                option: EvaluationOption::AlignPoses,
                value: 0.0,
            })
        );
        weighted.orientation_weight = -1.0;
        assert_eq!(
            fit(&line, &line, &weighted),
            Err(TrajectoryError::InvalidOption {
                option: EvaluationOption::OrientationWeight,
                value: -1.0,
            })
        );
    }

    #[test]
    fn origin_alignment_puts_the_first_estimate_pose_on_the_first_reference_pose() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (rp, rq, mut ep, mut eq) = noisy_pair(&mut rng, 10, 0.1, 0.1);
        let a = fit_alignment(
            PoseSlices::new(&rp, &rq),
            PoseSlices::new(&ep, &eq),
            &AlignmentOptions {
                method: AlignmentMethod::Origin,
                ..Default::default()
            },
        )
        .unwrap()
        .unwrap();
        a.apply(&mut ep, &mut eq);
        assert!((ep[0] - rp[0]).amax() < 1e-14);
        assert!(crate::geometry::distance::geodesic_distance(&eq[0], &rq[0]) < 1e-15);
    }

    /// The reference (random walk with orientations) and an exact copy seen from a frame
    /// turned by `yaw` about z, tilted by `tilt` about x, shifted, and scaled by 1/`scale`.
    #[allow(clippy::type_complexity)]
    fn turned_copy(
        rng: &mut ChaCha8Rng,
        n: usize,
        yaw: f64,
        tilt: f64,
        scale: f64,
    ) -> (
        Vec<Vector3<f64>>,
        Vec<UnitQuat>,
        Vec<Vector3<f64>>,
        Vec<UnitQuat>,
    ) {
        let g = UnitQuat::from_axis_angle(&Vector3::z(), yaw)
            .unwrap()
            .compose(&UnitQuat::from_axis_angle(&Vector3::x(), tilt).unwrap());
        let shift = Vector3::new(3.0, -2.0, 0.5);
        let (mut rp, mut rq, mut ep, mut eq) = (vec![], vec![], vec![], vec![]);
        let mut p = Vector3::zeros();
        for _ in 0..n {
            p += Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-0.3..0.3),
            );
            let q = random_quat(rng);
            rp.push(p);
            rq.push(q);
            // p = s g p′ + shift, R = g R′.
            ep.push(g.inverse().rotate(&(p - shift)) / scale);
            eq.push(g.inverse().compose(&q));
        }
        (rp, rq, ep, eq)
    }

    fn posyaw_options(method: AlignmentMethod, w: f64) -> AlignmentOptions {
        AlignmentOptions {
            method,
            align_poses: None,
            orientation_weight: w,
        }
    }

    #[test]
    fn a_copy_turned_about_z_and_shifted_has_zero_error_after_posyaw_with_a_pure_z_rotation() {
        let mut rng = ChaCha8Rng::seed_from_u64(746);
        for case in 0..60 {
            // Yaws over the whole circle, ±π included.
            let yaw = -std::f64::consts::PI + std::f64::consts::TAU * case as f64 / 59.0;
            let scale = if case % 2 == 0 { 1.0 } else { 0.37 };
            let method = if case % 2 == 0 {
                AlignmentMethod::PosYaw
            } else {
                AlignmentMethod::PosYawSim3
            };
            let (rp, rq, mut ep, mut eq) = turned_copy(&mut rng, 30, yaw, 0.0, scale);
            let w = [0.0, 0.5][case % 4 / 2];
            let a = fit_alignment(
                PoseSlices::new(&rp, &rq),
                PoseSlices::new(&ep, &eq),
                &posyaw_options(method, w),
            )
            .unwrap()
            .unwrap();
            let [_, x, y, _] = a.rotation.wxyz();
            assert_eq!((x, y), (0.0, 0.0), "a rotation about z only");
            let want = UnitQuat::from_axis_angle(&Vector3::z(), yaw).unwrap();
            let angle = crate::geometry::distance::geodesic_distance(&a.rotation, &want);
            assert!(angle < 1e-14, "case {case}: yaw off by {angle}");
            assert!(
                (a.scale - scale).abs() < 1e-13 * scale,
                "{} vs {scale}",
                a.scale
            );
            a.apply(&mut ep, &mut eq);
            for (p, pe) in rp.iter().zip(&ep) {
                assert!((p - pe).amax() < 1e-12, "case {case}: {p} vs {pe}");
            }
        }
    }

    #[test]
    fn a_copy_also_tilted_about_x_keeps_an_error_after_posyaw_but_not_after_se3() {
        let mut rng = ChaCha8Rng::seed_from_u64(295);
        let (rp, rq, ep, eq) = turned_copy(&mut rng, 40, 1.1, 0.05, 1.0);
        let rms_after = |method| {
            let a = fit_alignment(
                PoseSlices::new(&rp, &rq),
                PoseSlices::new(&ep, &eq),
                &posyaw_options(method, 0.0),
            )
            .unwrap()
            .unwrap();
            let (mut p, mut q) = (ep.clone(), eq.clone());
            a.apply(&mut p, &mut q);
            let sse: f64 = rp.iter().zip(&p).map(|(a, b)| (a - b).norm_squared()).sum();
            (sse / rp.len() as f64).sqrt()
        };
        let (posyaw, se3) = (
            rms_after(AlignmentMethod::PosYaw),
            rms_after(AlignmentMethod::Se3),
        );
        assert!(se3 < 1e-12, "{se3}");
        // The tilt of 0.05 rad over a walk of a few metres leaves centimetres.
        assert!(posyaw > 1e-2, "{posyaw}");
    }

    #[test]
    fn the_posyaw_yaw_minimises_the_objective_over_z_rotations_and_its_scale_is_least_squares() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for case in 0..40 {
            // A turned, tilted, scaled copy with noise on both sides of the fit.
            let yaw = rng.random_range(-3.0..3.0);
            let (rp, rq, mut ep, mut eq) = turned_copy(&mut rng, 50, yaw, 0.2, 0.7);
            for (p, q) in ep.iter_mut().zip(eq.iter_mut()) {
                *p += Vector3::new(
                    rng.random_range(-0.2..0.2),
                    rng.random_range(-0.2..0.2),
                    rng.random_range(-0.2..0.2),
                );
                *q = small_rotation(&mut rng, 0.2).compose(q);
            }
            let w = [0.0, 0.1, 1.0, 10.0][case % 4];
            for method in [AlignmentMethod::PosYaw, AlignmentMethod::PosYawSim3] {
                let a = fit_alignment(
                    PoseSlices::new(&rp, &rq),
                    PoseSlices::new(&ep, &eq),
                    &posyaw_options(method, w),
                )
                .unwrap()
                .unwrap();
                let f0 = objective(&a, &rp, &rq, &ep, &eq, w);
                for k in 0..40 {
                    let size = 10f64.powi(-(k % 6) - 1);
                    let mut b = a;
                    let turn =
                        UnitQuat::from_axis_angle(&Vector3::z(), rng.random_range(-size..size));
                    b.rotation = turn.unwrap().compose(&a.rotation);
                    // The best translation for the turned rotation keeps the comparison fair.
                    let n = rp.len() as f64;
                    let (cr, ce) = (
                        rp.iter().sum::<Vector3<f64>>() / n,
                        ep.iter().sum::<Vector3<f64>>() / n,
                    );
                    b.translation = cr - b.rotation.to_matrix() * ce * b.scale;
                    let f_yaw = objective(&b, &rp, &rq, &ep, &eq, w);
                    // posyaw_sim3 takes the yaw of the scale-free objective (the contract's
                    // two steps), the joint optimum only for w = 0.
                    if method == AlignmentMethod::PosYaw || w == 0.0 {
                        assert!(
                            f_yaw >= f0 * (1.0 - 1e-13),
                            "{method:?} w {w}: {f_yaw} < {f0}"
                        );
                    }
                    if method == AlignmentMethod::PosYawSim3 {
                        // Only the positions depend on s: for the fixed yaw, s is least squares.
                        let mut c = a;
                        c.scale *= 1.0 + rng.random_range(-size..size);
                        c.translation = cr - a.rotation.to_matrix() * ce * c.scale;
                        let f_s = objective(&c, &rp, &rq, &ep, &eq, w);
                        assert!(f_s >= f0 * (1.0 - 1e-13), "w {w}: {f_s} < {f0}");
                    }
                }
            }
        }
    }

    #[test]
    fn a_vertical_line_gives_no_yaw_unless_the_orientations_weigh_in() {
        let line: Vec<Vector3<f64>> = (0..6).map(|i| Vector3::new(1.0, 2.0, i as f64)).collect();
        let q: Vec<UnitQuat> = (0..6)
            .map(|i| {
                UnitQuat::from_axis_angle(&Vector3::new(1.0, 1.0, 0.0), 0.2 * i as f64).unwrap()
            })
            .collect();
        let fit = |method, w| {
            fit_alignment(
                PoseSlices::new(&line, &q),
                PoseSlices::new(&line, &q),
                &posyaw_options(method, w),
            )
        };
        for method in [AlignmentMethod::PosYaw, AlignmentMethod::PosYawSim3] {
            assert_eq!(
                fit(method, 0.0),
                Err(TrajectoryError::DegenerateAlignment { poses: 6, rank: 0 })
            );
            let a = fit(method, 1.0).unwrap().unwrap();
            assert!(a.rotation.angle() < 1e-15);
            assert!((a.scale - 1.0).abs() < 1e-15);
        }
        // One pose: nothing to fit.
        assert!(matches!(
            fit_alignment(
                PoseSlices::new(&line[..1], &q[..1]),
                PoseSlices::new(&line[..1], &q[..1]),
                &posyaw_options(AlignmentMethod::PosYaw, 0.0),
            ),
            Err(TrajectoryError::DegenerateAlignment { rank: 0, .. })
        ));
        assert_eq!(AlignmentMethod::PosYawSim3.name(), "posyaw_sim3");
        assert_eq!(AlignmentMethod::ALL.len(), 7);
    }
}

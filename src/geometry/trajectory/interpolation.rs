//! Interpolated association: the estimate's pose at each reference stamp, the position linear
//! and the orientation by slerp along the shorter arc between the two estimate poses around the
//! stamp (numpy's linear interpolation and scipy's `Slerp` compute the same), for estimates
//! sampled at other instants than the ground truth (evo pairs by the nearest stamp only).
//!
//! ```text
//! sₖ = t′ₖ + offset                      the estimate's stamps, strictly increasing
//! for each reference stamp t, in the reference's order (stamps may repeat):
//!   t = sₖ for some k                    → P′ₖ exactly
//!   sₖ < t < sₖ₊₁, sₖ₊₁ − sₖ ≤ max_gap   → u = (t − sₖ) / (sₖ₊₁ − sₖ)
//!                                          p′(t) = p′ₖ + u (p′ₖ₊₁ − p′ₖ)
//!                                          q′(t) = q′ₖ ⊗ exp(u log(σ q′ₖ* ⊗ q′ₖ₊₁))   σ = ±1: w ≥ 0
//!   otherwise (before s₀, after the last, or in a larger gap) → the reference pose is dropped
//! ```
//!
//! The logarithm is taken by atan2 of the vector and scalar parts of σ q′ₖ* ⊗ q′ₖ₊₁ (the half
//! angle φ ∈ [0, π/2]) and the power as (cos uφ, n̂ sin uφ), so tiny steps keep their relative
//! accuracy and u = 0 gives q′ₖ exactly. The reference's stamps are query points: the walk
//! carries the estimate index forward while they increase and searches again when one goes
//! back.

use super::evaluate::{AssociationSummary, Matched, gather};
use super::{ProtocolError, ProtocolOption, Role, Trajectory};
use crate::geometry::rotation::UnitQuat;
use nalgebra::Vector3;

/// Options of the interpolated association.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InterpolationOptions {
    /// Largest interval (seconds) between the two estimate stamps around a reference stamp
    /// for it to be interpolated; default 0.1 (the contract's example).
    pub max_gap: f64,
    /// Added to the estimate's stamps before matching (seconds); default 0.
    pub offset: f64,
}

impl Default for InterpolationOptions {
    fn default() -> Self {
        Self {
            max_gap: 0.1,
            offset: 0.0,
        }
    }
}

/// The estimate at the reference stamps that could be interpolated.
#[derive(Debug, Clone, PartialEq)]
pub struct Interpolated {
    /// The indices of the reference poses kept, in the reference's order.
    pub reference: Vec<usize>,
    /// The estimate's position at each kept reference stamp.
    pub positions: Vec<Vector3<f64>>,
    /// The estimate's orientation at each kept reference stamp.
    pub orientations: Vec<UnitQuat>,
}

/// Checks `max_gap` (finite, ≥ 0) and `offset` (finite).
pub(crate) fn check_options(options: &InterpolationOptions) -> Result<(), ProtocolError> {
    if !(options.max_gap.is_finite() && options.max_gap >= 0.0) {
        return Err(ProtocolError::InvalidOption {
            option: ProtocolOption::MaxGap,
            value: options.max_gap,
        });
    }
    if !options.offset.is_finite() {
        return Err(ProtocolError::InvalidOption {
            option: ProtocolOption::Offset,
            value: options.offset,
        });
    }
    Ok(())
}

/// The estimate interpolated at the reference's stamps (module documentation).
///
/// # Errors
///
/// [`ProtocolError::InvalidOption`] (`max_gap`, `offset`), [`ProtocolError::MissingTimestamps`],
/// [`ProtocolError::EstimateStampNotIncreasing`] (the first estimate stamp, after the offset,
/// that is not larger than the one before it), [`ProtocolError::NoInterpolatedPoses`].
pub fn interpolate(
    reference: &Trajectory,
    estimate: &Trajectory,
    options: &InterpolationOptions,
) -> Result<Interpolated, ProtocolError> {
    check_options(options)?;
    let Some(queries) = reference.timestamps() else {
        return Err(ProtocolError::MissingTimestamps {
            trajectory: Role::Reference,
        });
    };
    let Some(raw) = estimate.timestamps() else {
        return Err(ProtocolError::MissingTimestamps {
            trajectory: Role::Estimate,
        });
    };
    let stamps: Vec<f64> = raw.iter().map(|t| t + options.offset).collect();
    if let Some(index) = stamps
        .windows(2)
        .position(|w| matches!(w, [previous, next] if next <= previous))
    {
        let (previous, value) = (raw.get(index), raw.get(index + 1));
        return Err(ProtocolError::EstimateStampNotIncreasing {
            index: index + 1,
            value: value.copied().unwrap_or(f64::NAN),
            previous: previous.copied().unwrap_or(f64::NAN),
        });
    }
    let out = interpolate_at(
        queries,
        &stamps,
        estimate.positions(),
        estimate.orientations(),
        options.max_gap,
    );
    if out.reference.is_empty() {
        return Err(ProtocolError::NoInterpolatedPoses {
            reference_poses: reference.len(),
            estimate_poses: estimate.len(),
            max_gap: options.max_gap,
            offset: options.offset,
        });
    }
    Ok(out)
}

/// The walk of the module documentation over query stamps in any order, for strictly
/// increasing (shifted) estimate `stamps` with their `positions` and `orientations`.
pub(crate) fn interpolate_at(
    queries: &[f64],
    stamps: &[f64],
    positions: &[Vector3<f64>],
    orientations: &[UnitQuat],
    max_gap: f64,
) -> Interpolated {
    let mut out = Interpolated {
        reference: Vec::with_capacity(queries.len()),
        positions: Vec::with_capacity(queries.len()),
        orientations: Vec::with_capacity(queries.len()),
    };
    // `next`: the number of estimate stamps ≤ t (numpy's searchsorted, side="right"), carried
    // forward while the queries increase, searched again when one goes back.
    let mut next = 0usize;
    for (index, &t) in queries.iter().enumerate() {
        if next > 0 && stamps.get(next - 1).is_some_and(|&s| s > t) {
            next = stamps.partition_point(|&s| s <= t);
        }
        while stamps.get(next).is_some_and(|&s| s <= t) {
            next += 1;
        }
        let Some(k) = next.checked_sub(1) else {
            continue; // before the estimate's first stamp
        };
        let (Some(&s0), Some(p0), Some(q0)) =
            (stamps.get(k), positions.get(k), orientations.get(k))
        else {
            continue;
        };
        if t == s0 {
            out.push(index, *p0, *q0);
            continue;
        }
        let (Some(&s1), Some(p1), Some(q1)) = (
            stamps.get(next),
            positions.get(next),
            orientations.get(next),
        ) else {
            continue; // after the estimate's last stamp
        };
        if s1 - s0 > max_gap {
            continue;
        }
        let u = (t - s0) / (s1 - s0);
        out.push(index, p0 + (p1 - p0) * u, slerp(q0, q1, u));
    }
    out
}

impl Interpolated {
    fn push(&mut self, reference: usize, position: Vector3<f64>, orientation: UnitQuat) {
        self.reference.push(reference);
        self.positions.push(position);
        self.orientations.push(orientation);
    }

    /// The matched poses of an evaluation: the kept reference poses (with their stamps) and the
    /// interpolated estimate.
    pub(crate) fn into_matched(self, reference: &Trajectory, estimate: &Trajectory) -> Matched {
        Matched {
            ref_positions: gather(reference.positions(), &self.reference),
            ref_orientations: gather(reference.orientations(), &self.reference),
            timestamps: reference.timestamps().map(|t| gather(t, &self.reference)),
            summary: AssociationSummary {
                matched: self.reference.len(),
                reference_poses: reference.len(),
                estimate_poses: estimate.len(),
            },
            est_positions: self.positions,
            est_orientations: self.orientations,
        }
    }
}

/// q₀ ⊗ exp(u log(σ q₀* ⊗ q₁)): the rotation a fraction u ∈ [0, 1] of the way from q₀ to q₁
/// along the shorter arc [scipy Slerp: R₀ · exp(u · rotvec(R₀⁻¹ R₁))].
pub fn slerp(q0: &UnitQuat, q1: &UnitQuat, u: f64) -> UnitQuat {
    let [w, x, y, z] = q0.inverse().compose(q1).wxyz();
    // The shorter arc: the representative with w ≥ 0.
    let sigma = if w < 0.0 { -1.0 } else { 1.0 };
    let (w, x, y, z) = (sigma * w, sigma * x, sigma * y, sigma * z);
    let sin_half = (x * x + y * y + z * z).sqrt();
    if sin_half == 0.0 {
        return *q0;
    }
    let half = sin_half.atan2(w); // [Huynh09 App. A]: φ = θ/2 by atan2
    let part = u * half;
    let k = part.sin() / sin_half;
    q0.compose(&UnitQuat::from_unit_components([
        part.cos(),
        x * k,
        y * k,
        z * k,
    ]))
}

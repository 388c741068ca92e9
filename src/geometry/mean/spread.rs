//! The spread of a weighted set of rotations about a rotation (its mean, typically) under the
//! Huynh 2009 metrics Φ1–Φ6 [Huynh09 eqs 17–23]: weighted mean, weighted rms and maximum.

use super::{MeanError, Weights};
use crate::geometry::distance::{Metric, Side, metric_into};
use crate::geometry::euler::{EulerSequence, euler_distance};
use crate::geometry::rotation::UnitQuat;

/// Rotations whose distances [`spread`] computes at once.
const BLOCK: usize = 256;

/// The spread of a set about a rotation under one metric.
///
/// ```text
/// mean = Σ wᵢ dᵢ / Σ wᵢ,   rmse = √(Σ wᵢ dᵢ² / Σ wᵢ),   max = max { dᵢ : wᵢ > 0 }
/// ```
///
/// with dᵢ = Φ(center, Rᵢ). Angle-valued metrics (Φ1, Φ3, Φ6) are in radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    /// The metric.
    pub metric: Metric,
    /// The weighted mean distance.
    pub mean: f64,
    /// The weighted root mean square distance.
    pub rmse: f64,
    /// The largest distance over the rotations with a positive weight.
    pub max: f64,
}

/// The spread of `rotations` (with optional `weights`, as in [`super::rotation_mean`]) about
/// `center` under each of `metrics`, in the order given. Φ2–Φ6 come from the two chords of
/// each pair (accurate for tiny and near-π angles, [`crate::geometry::distance`]); Φ1 needs
/// `euler_sequence` (the canonical domain of its angles, [Huynh09 eq 17, §3.2]).
///
/// # Errors
/// The weight errors of [`super::rotation_mean`], and [`MeanError::EulerSequenceRequired`]
/// when `metrics` holds [`Metric::Euler`] and `euler_sequence` is `None`.
pub fn spread(
    rotations: &[UnitQuat],
    weights: Option<&[f64]>,
    center: &UnitQuat,
    metrics: &[Metric],
    euler_sequence: Option<&EulerSequence>,
) -> Result<Vec<Spread>, MeanError> {
    let w = Weights::new(rotations.len(), weights)?;
    let euler = if metrics.contains(&Metric::Euler) {
        let sequence = euler_sequence.ok_or(MeanError::EulerSequenceRequired)?;
        Some((sequence, sequence.angles(center)))
    } else {
        None
    };
    // Per metric: Σ w d, Σ w d², max, in the rotations' order; the weights and distances of a
    // block at a time, Φ2–Φ6 by the batch kernels of `distance` (the same operations as one
    // pair's).
    let mut total = 0.0;
    let mut sums = vec![(0.0_f64, 0.0_f64, 0.0_f64); metrics.len()];
    let (mut distances, mut scaled) = ([0.0_f64; BLOCK], [0.0_f64; BLOCK]);
    for (b, block) in rotations.chunks(BLOCK).enumerate() {
        let (d, ws) = (&mut distances[..block.len()], &mut scaled[..block.len()]);
        for (k, wi) in ws.iter_mut().enumerate() {
            *wi = w.at(b * BLOCK + k);
            total += *wi;
        }
        for (metric, (sum, sum2, max)) in metrics.iter().zip(sums.iter_mut()) {
            match (metric, &euler) {
                (Metric::Euler, Some((sequence, angles))) => {
                    for (d, q) in d.iter_mut().zip(block) {
                        *d = euler_distance(angles, &sequence.angles(q));
                    }
                }
                _ => {
                    // Unit quaternions: nothing for the flags to find.
                    let _ = metric_into(
                        *metric,
                        Side::One(center.wxyz_ref()),
                        Side::Each(UnitQuat::components(block)),
                        1.0,
                        d,
                    );
                }
            }
            for (&d, &wi) in d.iter().zip(ws.iter()) {
                *sum += wi * d;
                *sum2 += wi * d * d;
                if wi > 0.0 {
                    *max = max.max(d);
                }
            }
        }
    }
    Ok(metrics
        .iter()
        .zip(sums)
        .map(|(&metric, (sum, sum2, max))| Spread {
            metric,
            mean: sum / total,
            rmse: (sum2 / total).sqrt(),
            max,
        })
        .collect())
}

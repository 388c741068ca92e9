//! The KITTI odometry metric: relative errors over path segments of fixed lengths, as the KITTI
//! odometry devkit (`evaluate_odometry.cpp`) and its Python port `kitti-odom-eval`
//! (`kitti_odometry.py`: `trajectory_distances`, `last_frame_from_segment_length`,
//! `calc_sequence_errors`, `rotation_error`, `translation_error`) compute them, with any of
//! Huynh's metrics for the rotation part.
//!
//! ```text
//! on the associated poses (the estimate aligned, if asked):
//! d₀ = 0, dₖ = dₖ₋₁ + ‖pₖ − pₖ₋₁‖         path length along the reference
//! for s = 0, step, 2·step, … < n, and each L of lengths (in that order):
//!   e = the first k ≥ s with dₖ > dₛ + L  (none: no segment)
//!   E = (P′ₛ⁻¹ P′ₑ)⁻¹ (Pₛ⁻¹ Pₑ)            P reference, P′ estimate
//!   translation ‖t(E)‖ / L,  rotation Φ(R(E), I) / L for each metric Φ
//! t_rel = mean translation × 100 (%),  r_rel = mean geodesic × 100 (rad → deg: × 180/π) (deg/100 m)
//! ```
//!
//! ‖t(E)‖ = ‖t_B − t_A‖ for A = P′ₛ⁻¹P′ₑ, B = Pₛ⁻¹Pₑ (R_Aᵀ is an isometry), and every
//! bi-invariant Φ of R(E) = R_Aᵀ R_B is Φ(R_A, R_B), computed from the quaternion chords. The
//! devkit takes the angle as arccos((tr R(E) − 1)/2), which loses the digits of angles below
//! about 1e-8 rad (and about half of them at 1e-4); here it comes from atan2 of the chords, exact
//! at every angle. The path lengths are non-decreasing, so the last frame is found by a binary
//! search instead of the devkit's scan (the same index).

use super::alignment::{self, Alignment, AlignmentOptions};
use super::evaluate::{AssociationSummary, relative_pose, rotation_errors};
use super::protocol::{AssociationMethod, check_association, matched_by};
use super::statistics::compensated_sum;
use super::{ProtocolError, ProtocolOption, Trajectory, TrajectoryError};
use crate::geometry::distance::Metric;
use crate::geometry::euler::EulerSequence;
use nalgebra::Vector3;

/// The devkit's segment lengths, metres [kitti-odom-eval kitti_odometry.py `self.lengths`].
pub const DEFAULT_SEGMENT_LENGTHS: [f64; 8] =
    [100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0];

/// The devkit's step between first frames [kitti-odom-eval calc_sequence_errors `step_size`].
pub const DEFAULT_SEGMENT_STEP: usize = 10;

/// Options of [`evaluate_segments`].
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentOptions {
    /// How the poses pair (default: evo's nearest stamp; KITTI files, without stamps, pair by
    /// index).
    pub association: AssociationMethod,
    /// The alignment of the estimate (default none, as the devkit; monocular runs need sim3).
    pub alignment: AlignmentOptions,
    /// The rotation metrics, in this order (default geodesic); the translation error is always
    /// computed.
    pub rotation_metrics: Vec<Metric>,
    /// The sequence for [`Metric::Euler`].
    pub euler_sequence: Option<EulerSequence>,
    /// The segment lengths L (finite, > 0), in the path's unit (default 100, 200, …, 800).
    pub lengths: Vec<f64>,
    /// Frames between first frames (≥ 1, default 10).
    pub step: usize,
}

impl Default for SegmentOptions {
    fn default() -> Self {
        Self {
            association: AssociationMethod::default(),
            alignment: AlignmentOptions::default(),
            rotation_metrics: vec![Metric::Geodesic],
            euler_sequence: None,
            lengths: DEFAULT_SEGMENT_LENGTHS.to_vec(),
            step: DEFAULT_SEGMENT_STEP,
        }
    }
}

/// The errors of one rotation metric over the segments.
#[derive(Debug, Clone, PartialEq)]
pub struct RotationSeries {
    /// The metric.
    pub metric: Metric,
    /// Φ(R(E), I) / L per segment (radians per unit length for the angle metrics).
    pub values: Vec<f64>,
}

/// Every segment, in the devkit's order (by first frame, then by length as asked).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Segments {
    /// s, an index into the associated poses.
    pub first: Vec<usize>,
    /// e.
    pub last: Vec<usize>,
    /// L.
    pub length: Vec<f64>,
    /// ‖t(E)‖ / L.
    pub translation: Vec<f64>,
    /// One series per asked metric, in [`SegmentOptions::rotation_metrics`] order.
    pub rotation: Vec<RotationSeries>,
}

/// The segments of one length [kitti-odom-eval compute_segment_error].
#[derive(Debug, Clone, PartialEq)]
pub struct LengthSummary {
    /// L.
    pub length: f64,
    /// Its segments.
    pub count: usize,
    /// Their mean ‖t(E)‖ / L (`None` without segments).
    pub translation: Option<f64>,
    /// Their mean Φ / L per asked metric, in order (`None` without segments).
    pub rotation: Vec<Option<f64>>,
}

/// The result of [`evaluate_segments`].
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentResult {
    /// Every segment.
    pub segments: Segments,
    /// One entry per asked length, in order.
    pub by_length: Vec<LengthSummary>,
    /// t_rel: the mean ‖t(E)‖ / L over all segments × 100 (%).
    pub translation_percent: f64,
    /// r_rel: the mean geodesic angle / L over all segments, in degrees × 100 (deg/100 m when
    /// the unit is metres), whatever metrics were asked.
    pub rotation_deg_per_100m: f64,
    /// The reference's path length over the associated poses.
    pub path_length: f64,
    /// The alignment applied to the estimate (`None` for none).
    pub alignment: Option<Alignment>,
    /// Matched, reference and estimate pose counts.
    pub association: AssociationSummary,
}

/// The path lengths d₀ = 0, dₖ = dₖ₋₁ + ‖pₖ − pₖ₋₁‖ [kitti-odom-eval trajectory_distances].
pub fn path_lengths(positions: &[Vector3<f64>]) -> Vec<f64> {
    let mut out = Vec::with_capacity(positions.len());
    let mut d = 0.0;
    let mut previous = positions.first();
    for p in positions {
        if let Some(q) = previous {
            d += (p - q).norm();
        }
        out.push(d);
        previous = Some(p);
    }
    out
}

/// The first k ≥ `first` with dₖ > d_first + `length`, for non-decreasing path lengths `d`
/// [kitti-odom-eval last_frame_from_segment_length]; `None` when the path ends before.
pub fn last_frame(d: &[f64], first: usize, length: f64) -> Option<usize> {
    let target = d.get(first)? + length;
    let k = first + d.get(first..)?.partition_point(|&x| x <= target);
    (k < d.len()).then_some(k)
}

/// Checks the lengths, the step, the metrics, the association and the alignment.
fn check_options(options: &SegmentOptions) -> Result<(), ProtocolError> {
    if options.lengths.is_empty() {
        return Err(ProtocolError::NoSegmentLengths);
    }
    if let Some((index, &value)) = options
        .lengths
        .iter()
        .enumerate()
        .find(|(_, l)| !(l.is_finite() && **l > 0.0))
    {
        return Err(ProtocolError::InvalidOption {
            option: ProtocolOption::Length { index },
            value,
        });
    }
    if options.step == 0 {
        return Err(ProtocolError::InvalidOption {
            option: ProtocolOption::Step,
            value: 0.0,
        });
    }
    if options.euler_sequence.is_none()
        && let Some(index) = options
            .rotation_metrics
            .iter()
            .position(|m| *m == Metric::Euler)
    {
        return Err(TrajectoryError::MissingEulerSequence { index }.into());
    }
    check_association(&options.association)?;
    Ok(alignment::check_options(&options.alignment)?)
}

/// The KITTI odometry segments of `estimate` against `reference` (module documentation).
///
/// # Errors
///
/// Options out of range ([`ProtocolError::NoSegmentLengths`], [`ProtocolError::InvalidOption`]
/// for a length or the step, [`TrajectoryError::MissingEulerSequence`] with the metric's index,
/// those of the association and alignment options), the association's and the alignment's
/// failures (as for [`super::evaluate_ape`] and [`super::interpolate`]), and
/// [`ProtocolError::NoSegments`] when the reference path is not longer than the shortest length.
pub fn evaluate_segments(
    reference: &Trajectory,
    estimate: &Trajectory,
    options: &SegmentOptions,
) -> Result<SegmentResult, ProtocolError> {
    check_options(options)?;
    let mut m = matched_by(reference, estimate, &options.association)?;
    let alignment = m.align(&options.alignment)?;
    let d = path_lengths(&m.ref_positions);
    let path_length = d.last().copied().unwrap_or(0.0);
    let mut segments = Segments::default();
    let (mut ref_rel, mut est_rel) = (vec![], vec![]);
    // [kitti-odom-eval calc_sequence_errors]: first frames by `step`, then the lengths in order.
    for first in (0..d.len()).step_by(options.step) {
        for &length in &options.lengths {
            let Some(last) = last_frame(&d, first, length) else {
                continue;
            };
            let (Some((qb, tb)), Some((qa, ta))) = (
                relative_pose(&m.ref_positions, &m.ref_orientations, first, last),
                relative_pose(&m.est_positions, &m.est_orientations, first, last),
            ) else {
                continue;
            };
            segments.first.push(first);
            segments.last.push(last);
            segments.length.push(length);
            // ‖t(E)‖ = ‖R_Aᵀ (t_B − t_A)‖ = ‖t_B − t_A‖ [kitti-odom-eval translation_error].
            segments.translation.push((tb - ta).norm() / length);
            est_rel.push(qa);
            ref_rel.push(qb);
        }
    }
    if segments.first.is_empty() {
        let shortest = options
            .lengths
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        return Err(ProtocolError::NoSegments {
            shortest,
            path_length,
            poses: d.len(),
        });
    }
    let per_length = |values: Vec<f64>| -> Vec<f64> {
        values
            .iter()
            .zip(&segments.length)
            .map(|(v, l)| v / l)
            .collect()
    };
    let euler = options.euler_sequence.as_ref();
    // Φ(R(E), I) with R(E) = R_Aᵀ R_B: the metric of (R_A, R_B) [Huynh09 eqs 17–23].
    let errors_of = |metric| per_length(rotation_errors(metric, &est_rel, &ref_rel, euler));
    segments.rotation = options
        .rotation_metrics
        .iter()
        .map(|&metric| RotationSeries {
            metric,
            values: errors_of(metric),
        })
        .collect();
    let geodesic = match segments
        .rotation
        .iter()
        .find(|r| r.metric == Metric::Geodesic)
    {
        Some(series) => series.values.clone(),
        None => errors_of(Metric::Geodesic),
    };
    let mean = |values: &[f64]| compensated_sum(values.iter().copied()) / values.len() as f64;
    let by_length = options
        .lengths
        .iter()
        .map(|&length| summary_of_length(&segments, length))
        .collect();
    Ok(SegmentResult {
        // [kitti-odom-eval eval]: ave_t_err × 100, ave_r_err / π × 180 × 100.
        translation_percent: mean(&segments.translation) * 100.0,
        rotation_deg_per_100m: mean(&geodesic).to_degrees() * 100.0,
        segments,
        by_length,
        path_length,
        alignment,
        association: m.summary,
    })
}

/// Count and means of the segments of one length.
fn summary_of_length(segments: &Segments, length: f64) -> LengthSummary {
    let of_length: Vec<usize> = (0..segments.length.len())
        .filter(|&k| segments.length.get(k) == Some(&length))
        .collect();
    let mean = |values: &[f64]| {
        (!of_length.is_empty()).then(|| {
            compensated_sum(of_length.iter().filter_map(|&k| values.get(k).copied()))
                / of_length.len() as f64
        })
    };
    LengthSummary {
        length,
        count: of_length.len(),
        translation: mean(&segments.translation),
        rotation: segments.rotation.iter().map(|r| mean(&r.values)).collect(),
    }
}

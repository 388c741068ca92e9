//! Trajectory evaluation as evo computes it (`evo.core.sync`, `trajectory`, `metrics`, `filters`,
//! `geometry`, version 1.38.1): poses, timestamp association, Umeyama alignment (and an
//! alignment that also uses the orientations, after Kanatani 1994's correlation K), the absolute
//! and relative pose errors with Huynh 2009's metrics on their rotation part, and the TUM, KITTI
//! and EuRoC text formats.
//!
//! # Conventions (evo's, checked in its code)
//!
//! ```text
//! pose            P = [R | t] maps the body frame into the world frame: x_w = R x_b + t
//! association     each pose of the shorter trajectory takes the nearest stamp of the longer one
//!                 (the earlier one on a tie), kept when |Δt| ≤ max_difference; a pose of the
//!                 longer one may be taken twice; offset is added to the estimate's stamps
//! alignment       P′ ← [R_a | t_a] · [R′ | s t′]   (scale first, then the rigid transform)
//! APE             Eᵢ = Pᵢ⁻¹ P′ᵢ                     (P reference, P′ estimate, after alignment)
//! RPE             Eᵢⱼ = (Pᵢ⁻¹ Pⱼ)⁻¹ (P′ᵢ⁻¹ P′ⱼ)    (pairs chosen on the aligned estimate)
//! translation     ‖t′ᵢ − tᵢ‖ (APE), ‖translation of Eᵢⱼ‖ (RPE)
//! full            ‖E − I₄‖_F = √(‖R_E − I‖²_F + ‖t_E‖²)
//! rotation        a Huynh metric Φ(R_E, I): geodesic = evo's angle, frobenius = evo's rotation part
//! statistics      rmse, mean, median, std (population), min, max, sse  (numpy's definitions)
//! ```
//!
//! | module | what | source |
//! |---|---|---|
//! | [`parse`] | TUM, KITTI and EuRoC text, format detection, line/column errors | evo `tools/file_interface.py` |
//! | [`association`] | nearest-stamp matching by a merge walk | evo `core/sync.py` |
//! | [`alignment`] | Umeyama se3/sim3/scale, origin, orientation-weighted fits, position and yaw | Umeyama 1991, Kanatani 1994 §II, evo `core/geometry.py`, rpg_trajectory_evaluation |
//! | [`pairs`] | RPE pairs by frames, path length or angle | evo `core/filters.py` |
//! | [`statistics`] | rmse, mean, median, std, min, max, sse | evo `core/metrics.py` (numpy) |
//! | [`evaluate`] | [`evaluate_ape`], [`evaluate_rpe`]: options, error sequences, results | evo `core/metrics.py`, `main_ape.py`, `main_rpe.py` |
//! | [`interpolation`] | the estimate interpolated at the reference stamps (linear, slerp) | numpy `interp`, scipy `Slerp` |
//! | [`protocol`] | [`AssociationMethod`] (nearest or interpolated), APE/RPE by either | the contract v1.2 |
//! | [`segments`] | KITTI odometry segments: t_rel (%), r_rel (deg/100 m), per length | KITTI devkit, `kitti-odom-eval` |
//!
//! Angles are in radians throughout; the API converts to degrees. Poses are stored as
//! structure-of-arrays (positions as nalgebra vectors, orientations as the crate's checked
//! [`UnitQuat`]), because the fit module takes position slices and the distance kernels take
//! quaternion slices; [`Trajectory::pose`] and [`alignment::Alignment::similarity`] give the
//! nalgebra `Isometry3` / `Similarity3` views.

pub mod alignment;
pub mod association;
pub mod evaluate;
pub mod interpolation;
pub mod pairs;
pub mod parse;
pub mod protocol;
pub mod segments;
pub mod statistics;

pub use alignment::{Alignment, AlignmentMethod, AlignmentOptions, PoseSlices, fit_alignment};
pub use association::{Association, AssociationOptions, associate};
pub use evaluate::{
    ApeOptions, ApeResult, AssociationSummary, ErrorRelation, ErrorSeries, Evaluation, RpeOptions,
    RpeResult, evaluate_ape, evaluate_rpe,
};
pub use interpolation::{Interpolated, InterpolationOptions, interpolate};
pub use pairs::{DeltaUnit, PairOptions, select_pairs};
pub use parse::{
    ParseError, ParseErrorKind, ParseOptions, TrajectoryFormat, detect_format, parse_trajectory,
    parse_trajectory_with, pose_line,
};
pub use protocol::{AssociationMethod, evaluate_ape_by, evaluate_rpe_by};
pub use segments::{
    LengthSummary, RotationSeries, SegmentOptions, SegmentResult, Segments, evaluate_segments,
};
pub use statistics::Statistics;

use crate::geometry::rotation::UnitQuat;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use std::fmt;

/// A sequence of poses P = [R | t] (body into world), with optional timestamps in seconds.
///
/// Built only through [`Trajectory::new`] or [`parse_trajectory`], so every value is non-empty,
/// finite, with one orientation (and one timestamp, when there are timestamps) per position and
/// non-decreasing timestamps.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    timestamps: Option<Vec<f64>>,
    positions: Vec<Vector3<f64>>,
    orientations: Vec<UnitQuat>,
}

/// Which list of a trajectory an error is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseField {
    /// The timestamps.
    Timestamps,
    /// The positions t.
    Positions,
    /// The orientations R.
    Orientations,
}

impl PoseField {
    /// The field's name in geometry terms (`"timestamps"`, `"positions"`, `"orientations"`).
    pub fn name(self) -> &'static str {
        match self {
            PoseField::Timestamps => "timestamps",
            PoseField::Positions => "positions",
            PoseField::Orientations => "orientations",
        }
    }
}

/// Why lists of stamps, positions and orientations do not make a [`Trajectory`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PoseDataError {
    /// There are no poses.
    Empty,
    /// A list does not have one entry per position.
    LengthMismatch {
        /// The list (timestamps or orientations).
        field: PoseField,
        /// Its length.
        found: usize,
        /// The number of positions.
        expected: usize,
    },
    /// A timestamp is NaN or infinite.
    NonFiniteTimestamp {
        /// Pose index.
        index: usize,
    },
    /// A position coordinate is NaN or infinite.
    NonFinitePosition {
        /// Pose index.
        index: usize,
        /// Coordinate (0 = x, 1 = y, 2 = z).
        component: usize,
    },
    /// A timestamp is smaller than the one before it. evo's own `check()` calls such a
    /// trajectory invalid, and its association then falls back to an O(n·m) linear search
    /// whose result is not the nearest-in-time pairing a sorted walk gives; equal stamps are
    /// accepted (evo's sorted path handles them: ties go to the first).
    DecreasingTimestamp {
        /// Index of the stamp that is smaller than its predecessor.
        index: usize,
        /// The stamp.
        value: f64,
        /// The stamp before it.
        previous: f64,
    },
}

impl PoseDataError {
    /// The list the error is about, if it is about one.
    pub fn field(&self) -> Option<PoseField> {
        match *self {
            PoseDataError::Empty => None,
            PoseDataError::LengthMismatch { field, .. } => Some(field),
            PoseDataError::NonFiniteTimestamp { .. }
            | PoseDataError::DecreasingTimestamp { .. } => Some(PoseField::Timestamps),
            PoseDataError::NonFinitePosition { .. } => Some(PoseField::Positions),
        }
    }

    /// The pose index the error is about, if it is about one pose.
    pub fn index(&self) -> Option<usize> {
        match *self {
            PoseDataError::NonFiniteTimestamp { index }
            | PoseDataError::NonFinitePosition { index, .. }
            | PoseDataError::DecreasingTimestamp { index, .. } => Some(index),
            PoseDataError::Empty | PoseDataError::LengthMismatch { .. } => None,
        }
    }
}

impl fmt::Display for PoseDataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            PoseDataError::Empty => write!(f, "the trajectory has no poses"),
            PoseDataError::LengthMismatch {
                field,
                found,
                expected,
            } => write!(
                f,
                "{} has {found} entries, expected one per position ({expected})",
                field.name()
            ),
            PoseDataError::NonFiniteTimestamp { index } => {
                write!(f, "timestamp {index} is not finite")
            }
            PoseDataError::NonFinitePosition { index, component } => {
                write!(
                    f,
                    "position {index} has a non-finite coordinate {component}"
                )
            }
            PoseDataError::DecreasingTimestamp {
                index,
                value,
                previous,
            } => write!(
                f,
                "timestamp {index} ({value}) is smaller than the one before it ({previous}): \
                 timestamps must not decrease"
            ),
        }
    }
}

impl std::error::Error for PoseDataError {}

/// Checks that stamps are finite and never decrease; the first bad one is reported.
fn check_timestamps(stamps: &[f64]) -> Result<(), PoseDataError> {
    let mut previous = f64::NEG_INFINITY;
    for (index, &value) in stamps.iter().enumerate() {
        if !value.is_finite() {
            return Err(PoseDataError::NonFiniteTimestamp { index });
        }
        if value < previous {
            return Err(PoseDataError::DecreasingTimestamp {
                index,
                value,
                previous,
            });
        }
        previous = value;
    }
    Ok(())
}

impl Trajectory {
    /// A trajectory from its stamps (seconds, optional), positions t and orientations R.
    ///
    /// # Errors
    ///
    /// [`PoseDataError::Empty`], [`PoseDataError::LengthMismatch`] (orientations, then
    /// timestamps), [`PoseDataError::NonFinitePosition`], [`PoseDataError::NonFiniteTimestamp`],
    /// [`PoseDataError::DecreasingTimestamp`]; the first bad element in index order.
    pub fn new(
        timestamps: Option<Vec<f64>>,
        positions: Vec<Vector3<f64>>,
        orientations: Vec<UnitQuat>,
    ) -> Result<Self, PoseDataError> {
        if positions.is_empty() {
            return Err(PoseDataError::Empty);
        }
        if orientations.len() != positions.len() {
            return Err(PoseDataError::LengthMismatch {
                field: PoseField::Orientations,
                found: orientations.len(),
                expected: positions.len(),
            });
        }
        if let Some(stamps) = &timestamps
            && stamps.len() != positions.len()
        {
            return Err(PoseDataError::LengthMismatch {
                field: PoseField::Timestamps,
                found: stamps.len(),
                expected: positions.len(),
            });
        }
        for (index, p) in positions.iter().enumerate() {
            if let Some(component) = p.iter().position(|c| !c.is_finite()) {
                return Err(PoseDataError::NonFinitePosition { index, component });
            }
        }
        if let Some(stamps) = &timestamps {
            check_timestamps(stamps)?;
        }
        Ok(Self {
            timestamps,
            positions,
            orientations,
        })
    }

    /// The number of poses (at least 1).
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Always false: a trajectory has at least one pose.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// The timestamps in seconds, if the trajectory has them.
    pub fn timestamps(&self) -> Option<&[f64]> {
        self.timestamps.as_deref()
    }

    /// The positions t (the body origin in the world frame).
    pub fn positions(&self) -> &[Vector3<f64>] {
        &self.positions
    }

    /// The orientations R (body axes in the world frame).
    pub fn orientations(&self) -> &[UnitQuat] {
        &self.orientations
    }

    /// Pose `index` as an nalgebra isometry x ↦ R x + t, if the index is in range.
    pub fn pose(&self, index: usize) -> Option<Isometry3<f64>> {
        let t = self.positions.get(index)?;
        let q = self.orientations.get(index)?;
        Some(Isometry3::from_parts(
            Translation3::from(*t),
            to_nalgebra(q),
        ))
    }

    /// The parts of the trajectory: (timestamps, positions, orientations).
    pub fn into_parts(self) -> (Option<Vec<f64>>, Vec<Vector3<f64>>, Vec<UnitQuat>) {
        (self.timestamps, self.positions, self.orientations)
    }
}

/// The crate's quaternion as an nalgebra unit quaternion (same rotation).
pub(crate) fn to_nalgebra(q: &UnitQuat) -> UnitQuaternion<f64> {
    let [w, x, y, z] = q.wxyz();
    UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z))
}

/// Which of the two trajectories of an evaluation something is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The reference (ground truth), P.
    Reference,
    /// The estimate, P′.
    Estimate,
}

impl Role {
    /// `"reference"` or `"estimate"`.
    pub fn name(self) -> &'static str {
        match self {
            Role::Reference => "reference",
            Role::Estimate => "estimate",
        }
    }
}

/// An option of an evaluation that has an invalid value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EvaluationOption {
    /// The association's `max_difference` (seconds, finite, ≥ 0).
    MaxDifference,
    /// The association's `offset` (seconds, finite).
    Offset,
    /// The alignment's `orientation_weight` (finite, ≥ 0).
    OrientationWeight,
    /// The alignment's `align_poses` (≥ 1 when given).
    AlignPoses,
    /// RPE's `delta` (frames: an integer ≥ 1; meters: finite ≥ 0; radians: in [0, π];
    /// degrees: in [0, 180]).
    Delta,
    /// RPE's `tolerance` (finite, ≥ 0).
    Tolerance,
}

impl EvaluationOption {
    /// The option's name.
    pub fn name(self) -> &'static str {
        match self {
            EvaluationOption::MaxDifference => "max_difference",
            EvaluationOption::Offset => "offset",
            EvaluationOption::OrientationWeight => "orientation_weight",
            EvaluationOption::AlignPoses => "align_poses",
            EvaluationOption::Delta => "delta",
            EvaluationOption::Tolerance => "tolerance",
        }
    }
}

/// Why an evaluation of two trajectories cannot be done.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TrajectoryError {
    /// An option is out of its range (see [`EvaluationOption`]).
    InvalidOption {
        /// The option.
        option: EvaluationOption,
        /// The value given.
        value: f64,
    },
    /// The list of error relations is empty.
    NoErrorRelations,
    /// An `euler` relation was asked without an Euler sequence.
    MissingEulerSequence {
        /// Index of the relation in the list.
        index: usize,
    },
    /// Without timestamps on both sides the poses pair by index, so the lengths must agree.
    PoseCountMismatch {
        /// Poses of the reference.
        reference: usize,
        /// Poses of the estimate.
        estimate: usize,
    },
    /// No pose of the shorter trajectory has a stamp of the other within `max_difference`
    /// (after the offset) [evo sync.py associate_trajectories].
    NoMatches {
        /// Poses of the reference.
        reference_poses: usize,
        /// Poses of the estimate.
        estimate_poses: usize,
        /// The `max_difference` used.
        max_difference: f64,
        /// The `offset` used.
        offset: f64,
    },
    /// The poses used for the alignment do not determine its rotation: the correlation of the
    /// positions (plus the orientations, weighted) has rank < 2, e.g. fewer than three poses
    /// or collinear positions (evo: "Degenerate covariance rank"). For `posyaw` the rank is 0:
    /// the rotation-like part of the horizontal correlation vanishes (one pose, or positions
    /// on a vertical line without an orientation weight), so no yaw is determined.
    DegenerateAlignment {
        /// Poses used for the alignment.
        poses: usize,
        /// The numerical rank of the correlation matrix.
        rank: usize,
    },
    /// A scale was asked but the positions of one side have no spread about their centroid
    /// (the estimate: nothing to scale; the reference: the scale would be 0).
    ZeroSpread {
        /// The side without spread.
        trajectory: Role,
    },
    /// The RPE pair selection found no pair [evo metrics.py id_pairs_from_delta].
    NoPairs {
        /// The associated poses the pairs were chosen from.
        poses: usize,
    },
}

impl fmt::Display for TrajectoryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            TrajectoryError::InvalidOption { option, value } => {
                let range = match option {
                    EvaluationOption::MaxDifference => "a finite number ≥ 0 (seconds)",
                    EvaluationOption::Offset => "a finite number (seconds)",
                    EvaluationOption::OrientationWeight => "a finite number ≥ 0",
                    EvaluationOption::AlignPoses => "at least 1",
                    EvaluationOption::Delta => {
                        "an integer ≥ 1 for frames, ≥ 0 for meters, in [0, π] for radians, \
                         in [0, 180] for degrees"
                    }
                    EvaluationOption::Tolerance => "a finite number ≥ 0",
                };
                write!(f, "{} must be {range}, got {value}", option.name())
            }
            TrajectoryError::NoErrorRelations => write!(f, "no error relation asked"),
            TrajectoryError::MissingEulerSequence { index } => write!(
                f,
                "error relation {index} is the Euler-angle metric, which needs an Euler sequence"
            ),
            TrajectoryError::PoseCountMismatch {
                reference,
                estimate,
            } => write!(
                f,
                "without timestamps on both trajectories the poses pair by index, but the \
                 reference has {reference} poses and the estimate {estimate}"
            ),
            TrajectoryError::NoMatches {
                reference_poses,
                estimate_poses,
                max_difference,
                offset,
            } => write!(
                f,
                "no matching timestamps between the reference ({reference_poses} poses) and the \
                 estimate ({estimate_poses} poses) with max_difference {max_difference} s and \
                 offset {offset} s"
            ),
            TrajectoryError::DegenerateAlignment { poses, rank } => write!(
                f,
                "the {poses} pose(s) used for the alignment do not determine its rotation \
                 (correlation rank {rank} < 2: fewer than three poses, or collinear positions; \
                 for posyaw, no horizontal motion)"
            ),
            TrajectoryError::ZeroSpread { trajectory } => write!(
                f,
                "a scale was asked but the {} positions used for the alignment have no spread",
                trajectory.name()
            ),
            TrajectoryError::NoPairs { poses } => write!(
                f,
                "the delta produced no pose pair among the {poses} associated poses: try a \
                 smaller delta or a larger tolerance"
            ),
        }
    }
}

impl std::error::Error for TrajectoryError {}

/// An option of the v1.2 protocols (interpolation, segments) that has an invalid value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProtocolOption {
    /// The interpolation's `max_gap` (seconds, finite, ≥ 0).
    MaxGap,
    /// The interpolation's `offset` (seconds, finite).
    Offset,
    /// The segments' `step` (frames, ≥ 1).
    Step,
    /// A segment length (finite, > 0).
    Length {
        /// Its index in the list.
        index: usize,
    },
}

impl ProtocolOption {
    /// The option's name (`"max_gap"`, `"offset"`, `"step"`, `"lengths"`).
    pub fn name(self) -> &'static str {
        match self {
            ProtocolOption::MaxGap => "max_gap",
            ProtocolOption::Offset => "offset",
            ProtocolOption::Step => "step",
            ProtocolOption::Length { .. } => "lengths",
        }
    }
}

/// Why an evaluation by the v1.2 protocols (interpolated association, KITTI segments) cannot be
/// done.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ProtocolError {
    /// A failure shared with APE and RPE (options, nearest-stamp association, alignment).
    Evaluation(TrajectoryError),
    /// An option is out of its range (see [`ProtocolOption`]).
    InvalidOption {
        /// The option.
        option: ProtocolOption,
        /// The value given.
        value: f64,
    },
    /// The interpolated association needs timestamps on both trajectories.
    MissingTimestamps {
        /// The trajectory without them.
        trajectory: Role,
    },
    /// The interpolated association needs strictly increasing estimate stamps (after the
    /// offset); this one is not larger than the one before it.
    EstimateStampNotIncreasing {
        /// The index of the estimate pose (the text line: `parse::pose_line`).
        index: usize,
        /// Its stamp (seconds, before the offset).
        value: f64,
        /// The stamp before it.
        previous: f64,
    },
    /// No reference stamp lies on the estimate's stamps or between two of them at most
    /// `max_gap` apart.
    NoInterpolatedPoses {
        /// Poses of the reference.
        reference_poses: usize,
        /// Poses of the estimate.
        estimate_poses: usize,
        /// The `max_gap` used.
        max_gap: f64,
        /// The `offset` used.
        offset: f64,
    },
    /// The list of segment lengths is empty.
    NoSegmentLengths,
    /// The reference path is not longer than the shortest segment length: there is no segment.
    NoSegments {
        /// The shortest length asked.
        shortest: f64,
        /// The reference's path length over the associated poses.
        path_length: f64,
        /// The associated poses.
        poses: usize,
    },
}

impl From<TrajectoryError> for ProtocolError {
    fn from(e: TrajectoryError) -> Self {
        ProtocolError::Evaluation(e)
    }
}

impl fmt::Display for ProtocolError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ProtocolError::Evaluation(e) => e.fmt(f),
            ProtocolError::InvalidOption { option, value } => {
                let range = match option {
                    ProtocolOption::MaxGap => "a finite number ≥ 0 (seconds)",
                    ProtocolOption::Offset => "a finite number (seconds)",
                    ProtocolOption::Step => "an integer ≥ 1 (frames)",
                    ProtocolOption::Length { .. } => "finite and > 0",
                };
                match option {
                    ProtocolOption::Length { index } => {
                        write!(f, "segment length {index} must be {range}, got {value}")
                    }
                    _ => write!(f, "{} must be {range}, got {value}", option.name()),
                }
            }
            ProtocolError::MissingTimestamps { trajectory } => write!(
                f,
                "the interpolated association needs timestamps, and the {} has none",
                trajectory.name()
            ),
            ProtocolError::EstimateStampNotIncreasing {
                index,
                value,
                previous,
            } => write!(
                f,
                "estimate timestamp {index} ({value}) is not larger than the one before it \
                 ({previous}): interpolation needs strictly increasing estimate stamps"
            ),
            ProtocolError::NoInterpolatedPoses {
                reference_poses,
                estimate_poses,
                max_gap,
                offset,
            } => write!(
                f,
                "no reference stamp ({reference_poses} poses) lies between two estimate stamps \
                 ({estimate_poses} poses) at most max_gap {max_gap} s apart, with offset \
                 {offset} s"
            ),
            ProtocolError::NoSegmentLengths => write!(f, "no segment length asked"),
            ProtocolError::NoSegments {
                shortest,
                path_length,
                poses,
            } => write!(
                f,
                "no segment: the reference path over the {poses} associated poses is \
                 {path_length} long, not longer than the shortest segment length {shortest}"
            ),
        }
    }
}

impl std::error::Error for ProtocolError {}

#[cfg(test)]
mod tests;

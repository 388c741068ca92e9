//! Geometry errors as 422 problems: the one place where the typed [`Location`] of a geometry
//! error (a field of the geometry's input and indices into it) becomes a JSON pointer.
//!
//! Each pointer is relative to the item the geometry function was called on — a fit problem,
//! a covariance frame, an essential matrix (or its correspondences, or the request's options),
//! an iso-error request — so a call site prefixes the item's own pointer with
//! [`super::pipeline::rebase`] (e.g. `/problems/3`, `/frames/1`, `/matrices/2`).

use super::error::ApiError;
use crate::geometry::contour::{AxisField, ContourError, ContourField, GridAxis};
use crate::geometry::covariance::{CovarianceError, FrameField};
use crate::geometry::essential::{EssentialError, EssentialField};
use crate::geometry::fit::{FitError, FitField};
use crate::geometry::location::Location;
use crate::geometry::mean::MeanError;
use crate::geometry::trajectory::{EvaluationOption, ParseError, PoseDataError, TrajectoryError};
use std::fmt::Write;

/// `path` (the field's pointer, `""` for the item itself) followed by the location's indices.
fn pointer<F: Copy>(location: &Location<F>, path: impl Fn(F) -> &'static str) -> String {
    let mut pointer = path(location.field).to_owned();
    for index in location.indices() {
        let _ = write!(pointer, "/{index}");
    }
    pointer
}

/// The request member of each fit input, within one problem.
fn fit_member(field: FitField) -> &'static str {
    match field {
        FitField::Source => "/source",
        FitField::Target => "/target",
        FitField::Weights => "/weights",
        FitField::Covariances => "/covariances",
        FitField::NoiseSigma => "/noise_sigma",
        FitField::Correlation => "/correlation",
    }
}

/// The request member of each frame input, within one frame.
fn frame_member(field: FrameField) -> &'static str {
    match field {
        FrameField::Vectors => "/vectors",
        FrameField::Covariances => "/covariances",
        FrameField::Weights => "/weights",
    }
}

/// The pointer of each essential input relative to what it belongs to: the matrix itself, the
/// `correspondences` object, the request (`tolerance`).
fn essential_member(field: EssentialField) -> &'static str {
    match field {
        EssentialField::Matrix => "",
        EssentialField::Points => "/points",
        EssentialField::PointsPrime => "/points_prime",
        EssentialField::Tolerance => "/tolerance",
    }
}

/// The request member of each iso-error input.
fn contour_member(field: ContourField) -> &'static str {
    use AxisField::{Max, Min, Steps};
    use GridAxis::{Deviation, Difference};
    match field {
        ContourField::Theta0 => "/theta0",
        ContourField::Axis(Deviation, Min) => "/deviation/min",
        ContourField::Axis(Deviation, Max) => "/deviation/max",
        ContourField::Axis(Deviation, Steps) => "/deviation/steps",
        ContourField::Axis(Difference, Min) => "/difference/min",
        ContourField::Axis(Difference, Max) => "/difference/max",
        ContourField::Axis(Difference, Steps) => "/difference/steps",
        ContourField::Levels => "/levels",
    }
}

/// `impl From<$error> for ApiError`: the error's location through `$member`, and `$message`.
macro_rules! geometry_error_into_api_error {
    ($($(#[$doc:meta])* $error:ty => $member:ident, $message:ident;)*) => {$(
        $(#[$doc])*
        impl From<$error> for ApiError {
            fn from(e: $error) -> Self {
                ApiError::invalid(pointer(&e.location(), $member), e.$message())
            }
        }
    )*};
}

geometry_error_into_api_error! {
    /// A fit error at its pointer within the problem, e.g. `/weights/7`, `/source/3/1`,
    /// `/correlation/0/2`.
    FitError => fit_member, to_string;
    /// A frame error at its pointer within the frame, e.g. `/covariances/1/0/2`, `/weights`.
    CovarianceError => frame_member, to_string;
    /// An essential-matrix error: an entry of the matrix at `/row/col` relative to the matrix
    /// (the matrix itself at `""`), a point at `/points/7/1` relative to the correspondences,
    /// the tolerance at `/tolerance` (a member of the request).
    EssentialError => essential_member, to_string;
    /// An iso-error error at its pointer within the request, e.g. `/deviation/steps`,
    /// `/levels/3`; the message is the reason alone, as the pointer says where.
    ContourError => contour_member, reason;
}

/// A trajectory evaluation error at its pointer within the request: options at their member
/// (`/association/max_difference`, `/orientation_weight`, `/delta`, …), an error relation at
/// `/errors/{index}`, the association's failures at `/association` (no match) or `/estimate`
/// (pose counts that cannot pair by index), the alignment's at `/alignment` (degenerate) or
/// the trajectory without spread (`/reference`, `/estimate`), no RPE pair at `/delta`.
impl From<TrajectoryError> for ApiError {
    fn from(e: TrajectoryError) -> Self {
        let pointer = match e {
            TrajectoryError::InvalidOption { option, .. } => match option {
                EvaluationOption::MaxDifference => "/association/max_difference".to_owned(),
                EvaluationOption::Offset => "/association/offset".to_owned(),
                EvaluationOption::OrientationWeight => "/orientation_weight".to_owned(),
                EvaluationOption::AlignPoses => "/align_poses".to_owned(),
                EvaluationOption::Delta => "/delta".to_owned(),
                EvaluationOption::Tolerance => "/tolerance".to_owned(),
            },
            TrajectoryError::NoErrorRelations => "/errors".to_owned(),
            TrajectoryError::MissingEulerSequence { index } => format!("/errors/{index}"),
            TrajectoryError::PoseCountMismatch { .. } => "/estimate".to_owned(),
            TrajectoryError::NoMatches { .. } => "/association".to_owned(),
            TrajectoryError::DegenerateAlignment { .. } => "/alignment".to_owned(),
            TrajectoryError::ZeroSpread { trajectory } => format!("/{}", trajectory.name()),
            TrajectoryError::NoPairs { .. } => "/delta".to_owned(),
        };
        let message = match e {
            TrajectoryError::MissingEulerSequence { .. } => {
                format!("{e}: give euler_sequence (e.g. \"ZYX\")")
            }
            _ => e.to_string(),
        };
        ApiError::invalid(pointer, message)
    }
}

/// Trajectory data that is not a trajectory, at its pointer within the trajectory object:
/// `/timestamps/7`, `/positions/3/2`, `/orientations` (a length mismatch), `/positions` (none).
impl From<PoseDataError> for ApiError {
    fn from(e: PoseDataError) -> Self {
        let mut pointer = match e.field() {
            Some(field) => format!("/{}", field.name()),
            None => "/positions".to_owned(),
        };
        if let Some(index) = e.index() {
            let _ = write!(pointer, "/{index}");
        }
        if let PoseDataError::NonFinitePosition { component, .. } = e {
            let _ = write!(pointer, "/{component}");
        }
        ApiError::invalid(pointer, e.to_string())
    }
}

/// A mean error at its pointer within the set: `/weights/3` (a negative or non-finite
/// weight), `/weights` (a count mismatch, all zero), `/rotations` (an empty set),
/// `/euler_sequence` (the `euler` spread without a sequence).
impl From<MeanError> for ApiError {
    fn from(e: MeanError) -> Self {
        let pointer = match e {
            MeanError::Empty => "/rotations".to_owned(),
            MeanError::WeightCountMismatch { .. } | MeanError::AllWeightsZero => {
                "/weights".to_owned()
            }
            MeanError::NonFiniteWeight { index } | MeanError::NegativeWeight { index, .. } => {
                format!("/weights/{index}")
            }
            MeanError::EulerSequenceRequired => "/euler_sequence".to_owned(),
        };
        ApiError::invalid(pointer, e.to_string())
    }
}

/// A trajectory text that cannot be read, at `/text` of its trajectory object; the message
/// names the line and column (`line 17: expected 8 numbers, found 7`).
impl From<ParseError> for ApiError {
    fn from(e: ParseError) -> Self {
        ApiError::invalid("/text", e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::fit::CovarianceDefect;

    fn pointer_of(e: impl Into<ApiError>) -> String {
        let e: ApiError = e.into();
        e.problem.errors[0].pointer.clone()
    }

    #[test]
    fn geometry_locations_become_pointers_relative_to_their_item() {
        assert_eq!(
            pointer_of(FitError::NonFinitePoint {
                field: FitField::Source,
                index: 3,
                component: 1
            }),
            "/source/3/1"
        );
        assert_eq!(
            pointer_of(FitError::InvalidCovariance {
                index: 4,
                defect: CovarianceDefect::NonFinite { row: 0, col: 1 }
            }),
            "/covariances/4"
        );
        assert_eq!(
            pointer_of(FitError::InvalidNoiseSigma { value: -1.0 }),
            "/noise_sigma"
        );
        assert_eq!(
            pointer_of(FitError::NonFiniteCorrelation { row: 0, column: 2 }),
            "/correlation/0/2"
        );
        assert_eq!(
            pointer_of(CovarianceError::NonFiniteCovariance {
                index: 1,
                row: 0,
                col: 2
            }),
            "/covariances/1/0/2"
        );
        assert_eq!(
            pointer_of(CovarianceError::TwoZeroWeights {
                first: 0,
                second: 2
            }),
            "/weights/2"
        );
        assert_eq!(pointer_of(EssentialError::ZeroMatrix), "");
        assert_eq!(
            pointer_of(EssentialError::NonFiniteEntry { row: 1, col: 2 }),
            "/1/2"
        );
        assert_eq!(
            pointer_of(EssentialError::LengthMismatch {
                index: 1,
                points: 2,
                points_prime: 1
            }),
            "/points_prime/1"
        );
        assert_eq!(
            pointer_of(ContourError::StepsOutOfRange {
                axis: GridAxis::Difference,
                steps: 1
            }),
            "/difference/steps"
        );
        let e: ApiError = ContourError::NotFinite {
            field: ContourField::Levels,
            index: Some(3),
        }
        .into();
        assert_eq!(e.problem.errors[0].pointer, "/levels/3");
        assert_eq!(e.problem.errors[0].message, "must be a finite number");
        assert_eq!(
            pointer_of(MeanError::NegativeWeight {
                index: 3,
                value: -1.0
            }),
            "/weights/3"
        );
        assert_eq!(
            pointer_of(MeanError::NonFiniteWeight { index: 2 }),
            "/weights/2"
        );
        assert_eq!(pointer_of(MeanError::AllWeightsZero), "/weights");
        assert_eq!(
            pointer_of(MeanError::WeightCountMismatch {
                rotations: 3,
                weights: 2
            }),
            "/weights"
        );
        assert_eq!(pointer_of(MeanError::Empty), "/rotations");
        assert_eq!(
            pointer_of(MeanError::EulerSequenceRequired),
            "/euler_sequence"
        );
    }

    #[test]
    fn trajectory_errors_point_at_the_option_or_the_trajectory_they_are_about() {
        use crate::geometry::trajectory::{ParseErrorKind, Role};
        assert_eq!(
            pointer_of(TrajectoryError::InvalidOption {
                option: EvaluationOption::MaxDifference,
                value: -1.0
            }),
            "/association/max_difference"
        );
        assert_eq!(
            pointer_of(TrajectoryError::MissingEulerSequence { index: 2 }),
            "/errors/2"
        );
        assert_eq!(
            pointer_of(TrajectoryError::ZeroSpread {
                trajectory: Role::Estimate
            }),
            "/estimate"
        );
        assert_eq!(
            pointer_of(PoseDataError::NonFinitePosition {
                index: 4,
                component: 2
            }),
            "/positions/4/2"
        );
        assert_eq!(
            pointer_of(PoseDataError::DecreasingTimestamp {
                index: 3,
                value: 1.0,
                previous: 2.0
            }),
            "/timestamps/3"
        );
        let e: ApiError = ParseError {
            line: Some(17),
            column: None,
            kind: ParseErrorKind::ColumnCount {
                expected: 8,
                at_least: false,
                found: 7,
            },
        }
        .into();
        assert_eq!(e.problem.errors[0].pointer, "/text");
        assert_eq!(
            e.problem.errors[0].message,
            "line 17: expected 8 numbers, found 7"
        );
    }
}

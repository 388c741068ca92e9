//! The invalid inputs of a relative-pose evaluation ([`super::evaluate_relative_poses`],
//! [`super::estimates_from_essential`]), each with its [`Location`] in the inputs.

use crate::geometry::distance::Metric;
use crate::geometry::essential::{EssentialError, EssentialField};
use crate::geometry::location::Location;
use std::fmt;

/// The input of an evaluation an error is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RelativePoseField {
    /// The estimated rotations R (index: pair).
    EstimateRotations,
    /// The estimated translations t (indices: pair, component).
    EstimateTranslations,
    /// The reference rotations R_gt (index: pair).
    ReferenceRotations,
    /// The reference translations t_gt (indices: pair, component).
    ReferenceTranslations,
    /// The estimated essential matrices (index: pair).
    EssentialMatrices,
    /// The correspondences of the essential matrices, one set per pair (index: pair).
    Correspondences,
    /// The first view's points of a pair's correspondences (indices: pair, point, coordinate).
    Points,
    /// The second view's points of a pair's correspondences (indices: pair, point, coordinate).
    PointsPrime,
    /// The indices of the pairs listed as failed (index: position in the list).
    Failed,
    /// The thresholds of the summary (index: position in the list).
    Thresholds,
    /// `ignore_reference_translation_below`.
    IgnoreReferenceTranslationBelow,
    /// The factor from radians to the unit of the errors.
    AngleScale,
    /// The rotation metric.
    RotationMetric,
    /// The Euler sequence of Φ1.
    EulerSequence,
    /// The decomposability tolerance of the essential matrices.
    Tolerance,
}

impl fmt::Display for RelativePoseField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::EstimateRotations => "estimate rotations",
            Self::EstimateTranslations => "estimate translations",
            Self::ReferenceRotations => "reference rotations",
            Self::ReferenceTranslations => "reference translations",
            Self::EssentialMatrices => "essential matrices",
            Self::Correspondences => "correspondences",
            Self::Points => "points",
            Self::PointsPrime => "points_prime",
            Self::Failed => "failed",
            Self::Thresholds => "thresholds",
            Self::IgnoreReferenceTranslationBelow => "ignore_reference_translation_below",
            Self::AngleScale => "angle scale",
            Self::RotationMetric => "rotation metric",
            Self::EulerSequence => "euler sequence",
            Self::Tolerance => "tolerance",
        })
    }
}

/// Why the inputs of a relative-pose evaluation cannot be evaluated.
/// [`RelativePoseError::location`] names the input and the element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RelativePoseError {
    /// There are no pairs.
    Empty,
    /// A list does not have one entry per pair.
    LengthMismatch {
        /// The list that does not match.
        field: RelativePoseField,
        /// Its length.
        found: usize,
        /// The number of pairs (the estimate's rotations, or its essential matrices).
        expected: usize,
    },
    /// A translation component is NaN or infinite.
    NonFiniteTranslation {
        /// [`RelativePoseField::EstimateTranslations`] or
        /// [`RelativePoseField::ReferenceTranslations`].
        field: RelativePoseField,
        /// Pair index.
        index: usize,
        /// Component (0 = x, 1 = y, 2 = z).
        component: usize,
    },
    /// A reference translation is zero, so the angle to it is undefined, and
    /// `ignore_reference_translation_below` is 0 (no reference translation is ignored).
    ZeroReferenceTranslation {
        /// Pair index.
        index: usize,
    },
    /// An index of the `failed` list is not a pair.
    FailedOutOfRange {
        /// Position in the `failed` list.
        position: usize,
        /// The index given.
        index: usize,
        /// The number of pairs.
        count: usize,
    },
    /// The list of thresholds is empty.
    NoThresholds,
    /// A threshold is zero, negative, NaN or infinite.
    InvalidThreshold {
        /// Position in the list of thresholds.
        index: usize,
        /// The threshold.
        value: f64,
    },
    /// `ignore_reference_translation_below` is negative, NaN or infinite.
    InvalidIgnoreThreshold {
        /// The value given.
        value: f64,
    },
    /// The angle scale is zero, negative, NaN or infinite.
    InvalidAngleScale {
        /// The value given.
        value: f64,
    },
    /// The rotation metric is not angle-valued (Φ2, Φ4 and Φ5 are not angles).
    NotAnAngle {
        /// The metric given.
        metric: Metric,
    },
    /// Φ1 was asked for without an Euler sequence.
    MissingEulerSequence,
    /// A pair's correspondences are malformed: lists of different lengths, or a coordinate that
    /// is NaN or infinite ([`EssentialError::LengthMismatch`], [`EssentialError::NonFinitePoint`]).
    Correspondences {
        /// Pair index.
        pair: usize,
        /// What is wrong with them.
        error: EssentialError,
    },
    /// The decomposability tolerance is negative, NaN or infinite.
    InvalidTolerance {
        /// The value given.
        value: f64,
    },
}

impl RelativePoseError {
    /// The input the error is about and the indices of the offending element: (pair, component)
    /// of a translation, the pair of a zero reference translation, the first pair a list lacks
    /// or has in excess, the position in `failed` or the thresholds, (pair, point, coordinate)
    /// of a correspondence; none for a whole input.
    #[must_use]
    pub fn location(&self) -> Location<RelativePoseField> {
        use RelativePoseField as F;
        match *self {
            Self::Empty => Location::new(F::EstimateRotations),
            Self::LengthMismatch {
                field,
                found,
                expected,
            } => Location::new(field).at(found.min(expected)),
            Self::NonFiniteTranslation {
                field,
                index,
                component,
            } => Location::new(field).at(index).at(component),
            Self::ZeroReferenceTranslation { index } => {
                Location::new(F::ReferenceTranslations).at(index)
            }
            Self::FailedOutOfRange { position, .. } => Location::new(F::Failed).at(position),
            Self::NoThresholds => Location::new(F::Thresholds),
            Self::InvalidThreshold { index, .. } => Location::new(F::Thresholds).at(index),
            Self::InvalidIgnoreThreshold { .. } => {
                Location::new(F::IgnoreReferenceTranslationBelow)
            }
            Self::InvalidAngleScale { .. } => Location::new(F::AngleScale),
            Self::NotAnAngle { .. } => Location::new(F::RotationMetric),
            Self::MissingEulerSequence => Location::new(F::EulerSequence),
            Self::Correspondences { pair, error } => {
                let inner = error.location();
                let field = match inner.field {
                    EssentialField::PointsPrime => F::PointsPrime,
                    EssentialField::Points => F::Points,
                    EssentialField::Matrix | EssentialField::Tolerance => F::Correspondences,
                };
                inner
                    .indices()
                    .iter()
                    .fold(Location::new(field).at(pair), |l, &i| l.at(i))
            }
            Self::InvalidTolerance { .. } => Location::new(F::Tolerance),
        }
    }
}

impl fmt::Display for RelativePoseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Empty => write!(f, "there are no pairs to evaluate"),
            Self::LengthMismatch {
                field,
                found,
                expected,
            } => write!(
                f,
                "{field} has {found} entries, expected one per pair ({expected})"
            ),
            Self::NonFiniteTranslation {
                field,
                index,
                component,
            } => write!(
                f,
                "{field}[{index}] component {component} is not a finite number"
            ),
            Self::ZeroReferenceTranslation { index } => write!(
                f,
                "reference translation {index} is zero, so the angle to it is undefined \
                 (set ignore_reference_translation_below > 0 to ignore such pairs' translations)"
            ),
            Self::FailedOutOfRange {
                position,
                index,
                count,
            } => write!(
                f,
                "failed[{position}] = {index} is not a pair (there are {count})"
            ),
            Self::NoThresholds => write!(f, "at least one threshold is needed"),
            Self::InvalidThreshold { index, value } => write!(
                f,
                "threshold {index} must be finite and greater than 0, got {value}"
            ),
            Self::InvalidIgnoreThreshold { value } => write!(
                f,
                "ignore_reference_translation_below must be finite and non-negative, got {value}"
            ),
            Self::InvalidAngleScale { value } => write!(
                f,
                "the angle scale must be finite and greater than 0, got {value}"
            ),
            Self::NotAnAngle { metric } => write!(
                f,
                "the rotation error must be an angle; {} is not (use geodesic, quaternion_angle \
                 or euler)",
                metric.name()
            ),
            Self::MissingEulerSequence => {
                write!(f, "the euler rotation metric needs an Euler sequence")
            }
            Self::Correspondences { pair, error } => {
                write!(f, "correspondences of pair {pair}: {error}")
            }
            Self::InvalidTolerance { value } => {
                write!(f, "tolerance must be finite and non-negative, got {value}")
            }
        }
    }
}

impl std::error::Error for RelativePoseError {}

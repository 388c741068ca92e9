//! The invalid inputs of a hand-eye calibration ([`super::calibrate_hand_eye`],
//! [`super::calibrate_robot_world`]), each with its [`Location`] in the problem, and the
//! degenerate data that the method asked for cannot solve (where OpenCV fails too).

use crate::geometry::location::Location;
use std::fmt;

/// The part of a list of poses (R, t) an error is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PosePart {
    /// The rotations R.
    Rotations,
    /// The translations t.
    Translations,
}

impl PosePart {
    /// `"rotations"` or `"translations"`.
    pub fn name(self) -> &'static str {
        match self {
            PosePart::Rotations => "rotations",
            PosePart::Translations => "translations",
        }
    }
}

/// The input of a calibration an error is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HandEyeField {
    /// AX = XB: the robot poses, gripper_to_base (base_to_gripper for
    /// [`super::Eye::ToHand`], which OpenCV takes in the same argument).
    GripperToBase(PosePart),
    /// AX = XB: the calibration target's poses in the camera, target_to_camera.
    TargetToCamera(PosePart),
    /// AX = XB: the weights, one per motion in OpenCV's pair order.
    Weights,
    /// AX = ZB: world_to_camera.
    WorldToCamera(PosePart),
    /// AX = ZB: base_to_gripper.
    BaseToGripper(PosePart),
}

impl fmt::Display for HandEyeField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (list, part) = match *self {
            HandEyeField::GripperToBase(part) => ("gripper_to_base", Some(part)),
            HandEyeField::TargetToCamera(part) => ("target_to_camera", Some(part)),
            HandEyeField::WorldToCamera(part) => ("world_to_camera", Some(part)),
            HandEyeField::BaseToGripper(part) => ("base_to_gripper", Some(part)),
            HandEyeField::Weights => ("weights", None),
        };
        match part {
            Some(part) => write!(f, "{list}.{}", part.name()),
            None => f.write_str(list),
        }
    }
}

/// Why the data, valid as input, cannot be solved by the method asked for. In each case
/// OpenCV fails too (it returns the identity, NaN, or throws); Kanatani's method has none of
/// these failures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Unsolvable {
    /// Tsai: fewer than two motions rotate by an angle OpenCV calls informative (‖2 q_xyz‖ in
    /// [0.3, 1.7], 17.2°–116.4°, for both A and B). OpenCV logs "Not enough informative
    /// motions" and returns the identity and a zero translation.
    TooFewInformativeMotions {
        /// Informative motions found.
        found: usize,
        /// Motions needed.
        needed: usize,
    },
    /// Park: the correlation M = Σ b aᵀ has rank below 3, so (MᵀM)^(−1/2) does not exist
    /// (OpenCV divides by a zero or round-off eigenvalue: NaN or a meaningless matrix).
    SingularCorrelation {
        /// The numerical rank of M.
        rank: usize,
    },
    /// Andreff, Shah, Li: the linear estimate of the rotation has |det| < `f32::EPSILON`;
    /// OpenCV throws "Rotation normalization issue: determinant(R) is null".
    SingularLinearRotation {
        /// The determinant of the linear estimate.
        determinant: f64,
    },
    /// Daniilidis: the two-dimensional null space holds no unit dual quaternion (the
    /// quadratic of eqs 34–35 has no real root; OpenCV returns NaN).
    NoDualQuaternion,
    /// The computation overflowed (translations so large that products exceed f64).
    NonFiniteResult,
}

impl fmt::Display for Unsolvable {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Unsolvable::TooFewInformativeMotions { found, needed } => write!(
                f,
                "{found} motion(s) rotate by 17.2°–116.4° (‖2 q_xyz‖ in [0.3, 1.7]) in both \
                 lists, Tsai's method as OpenCV implements it needs {needed}: include larger \
                 rotations"
            ),
            Unsolvable::SingularCorrelation { rank } => write!(
                f,
                "the motions' rotation-vector correlation has rank {rank} < 3, so Park's \
                 (MᵀM)^(−1/2) Mᵀ does not exist"
            ),
            Unsolvable::SingularLinearRotation { determinant } => write!(
                f,
                "the linear estimate of the rotation is singular (det = {determinant:e})"
            ),
            Unsolvable::NoDualQuaternion => {
                write!(f, "no unit dual quaternion lies in the null space")
            }
            Unsolvable::NonFiniteResult => write!(f, "the computation overflowed"),
        }
    }
}

/// Invalid input to a calibration, or data its method cannot solve.
///
/// [`HandEyeError::location`] names the input and the element the error is about.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HandEyeError {
    /// A list does not have one entry per pose of the first list's rotations (or, for the
    /// weights, one per motion: n(n − 1)/2).
    LengthMismatch {
        /// The list.
        field: HandEyeField,
        /// Its length.
        found: usize,
        /// The length expected.
        expected: usize,
    },
    /// Fewer poses than the calibration needs (3, as OpenCV).
    TooFewPoses {
        /// The first list's rotations.
        field: HandEyeField,
        /// Poses given.
        found: usize,
        /// Poses needed.
        needed: usize,
    },
    /// A translation coordinate is NaN or infinite.
    NonFiniteTranslation {
        /// The list.
        field: HandEyeField,
        /// Pose index.
        index: usize,
        /// Coordinate (0 = x, 1 = y, 2 = z).
        component: usize,
    },
    /// A weight is negative.
    NegativeWeight {
        /// Motion index.
        index: usize,
        /// The weight.
        value: f64,
    },
    /// A weight is NaN or infinite.
    NonFiniteWeight {
        /// Motion index.
        index: usize,
    },
    /// Every weight is zero.
    AllWeightsZero,
    /// Weights were given to a method that has none (every OpenCV method).
    WeightsNotSupported {
        /// The method's name.
        method: &'static str,
    },
    /// The method cannot solve this data.
    Unsolvable {
        /// The method's name.
        method: &'static str,
        /// Why.
        reason: Unsolvable,
    },
}

impl HandEyeError {
    /// The input the error is about and the indices of the offending element (pose and
    /// coordinate, or weight); `None` for data the method cannot solve, which is about the
    /// problem as a whole.
    #[must_use]
    pub fn location(&self) -> Option<Location<HandEyeField>> {
        match *self {
            HandEyeError::LengthMismatch { field, .. }
            | HandEyeError::TooFewPoses { field, .. } => Some(Location::new(field)),
            HandEyeError::NonFiniteTranslation {
                field,
                index,
                component,
            } => Some(Location::new(field).at(index).at(component)),
            HandEyeError::NegativeWeight { index, .. }
            | HandEyeError::NonFiniteWeight { index } => {
                Some(Location::new(HandEyeField::Weights).at(index))
            }
            HandEyeError::AllWeightsZero | HandEyeError::WeightsNotSupported { .. } => {
                Some(Location::new(HandEyeField::Weights))
            }
            HandEyeError::Unsolvable { .. } => None,
        }
    }
}

impl fmt::Display for HandEyeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            HandEyeError::LengthMismatch {
                field,
                found,
                expected,
            } => write!(f, "`{field}` has {found} entries, expected {expected}"),
            HandEyeError::TooFewPoses {
                field,
                found,
                needed,
            } => write!(
                f,
                "`{field}` has {found} pose(s), the calibration needs at least {needed}"
            ),
            HandEyeError::NonFiniteTranslation {
                field,
                index,
                component,
            } => write!(
                f,
                "`{field}` {index} has a non-finite coordinate {component}"
            ),
            HandEyeError::NegativeWeight { index, value } => {
                write!(f, "weight {index} is negative ({value})")
            }
            HandEyeError::NonFiniteWeight { index } => write!(f, "weight {index} is not finite"),
            HandEyeError::AllWeightsZero => write!(f, "all weights are zero"),
            HandEyeError::WeightsNotSupported { method } => write!(
                f,
                "method \"{method}\" takes no weights (only \"kanatani\" does)"
            ),
            HandEyeError::Unsolvable { method, reason } => {
                write!(f, "method \"{method}\" cannot solve this data: {reason}")
            }
        }
    }
}

impl std::error::Error for HandEyeError {}

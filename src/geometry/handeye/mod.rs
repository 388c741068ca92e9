//! Hand-eye calibration: AX = XB as OpenCV's `calibrateHandEye` takes it, solved by
//! Kanatani's fit of the motions' rotation axes over proper rotations (Kanatani 1994 §II) or
//! by any of OpenCV's five methods, and robot-world/hand-eye calibration AX = ZB as
//! `calibrateRobotWorldHandEye` takes it (Shah, Li).
//!
//! Inputs are OpenCV's, paired by index: n ≥ 3 poses `gripper_to_base` G_i and
//! `target_to_camera` C_i (eye in hand, the camera on the gripper; the answer X is
//! camera_to_gripper). With the camera fixed and the target on the gripper (eye to hand), the
//! first list holds base_to_gripper and X is camera_to_base, as OpenCV documents. The motions
//! are taken over all pairs i < j in OpenCV's order (see `motions`):
//!
//! ```text
//! A_k = G_j⁻¹ G_i,  B_k = C_j C_i⁻¹,  k = 0 … n(n−1)/2 − 1:   A_k X = X B_k
//! ```
//!
//! | method | rotation | translation | source |
//! |---|---|---|---|
//! | [`HandEyeMethod::Kanatani`] | SVD fit of the rotation vectors, det-corrected, optional weights | weighted linear least squares | Kanatani 1994 Thm 1 |
//! | [`HandEyeMethod::Tsai`] | modified Rodrigues vectors, motions of 17°–116° | linear least squares | Tsai & Lenz 1989 |
//! | [`HandEyeMethod::Park`] | (MᵀM)^(−1/2)Mᵀ: can be a reflection | linear least squares | Park & Martin 1994 |
//! | [`HandEyeMethod::Horaud`] | quaternion eigenvector | linear least squares | Horaud & Dornaika 1995 |
//! | [`HandEyeMethod::Andreff`] | linear in vec R, then the nearest rotation | same system | Andreff et al. 1999 |
//! | [`HandEyeMethod::Daniilidis`] | dual quaternion null space | same | Daniilidis 1999 |
//!
//! The five OpenCV methods reproduce OpenCV 4.14 (and 5.1, which computes the same) to
//! ≈ 1e-14 on the test rigs (`tests/data/handeye.json`). Kanatani's rotation is Park's formula
//! with the determinant correction of Theorem 1: equal to Park's whenever det K > 0, and a
//! rotation, where Park's is a reflection, when det K < 0.
//!
//! Every result carries the residuals of both sides of its equations, their rmse, mean and
//! max, and the degeneracy analysis of the motions' rotation vectors: the rank of
//! K = Σ wₖ aₖ bₖᵀ and, from Theorem 1, whether the rotation is determined. When every
//! rotating motion turns about one axis (or fewer than two motions rotate) the rotation about
//! that axis, and the translation along it, are not determined: `unique` is false and
//! [`Undetermined`] says why (the returned X is still a least-squares solution).
//!
//! | module | what |
//! |---|---|
//! | this one | the types and entry points |
//! | `error` | [`HandEyeError`], its fields, [`Unsolvable`] |
//! | `motions` | validation, the relative motions in OpenCV's order |
//! | `separable` | Kanatani, Tsai, Park, Horaud: rotation, then translation |
//! | `simultaneous` | Andreff, Daniilidis |
//! | `robot_world` | Shah, Li |
//! | `lstsq` | tall least squares by Givens rotations, OpenCV's DECOMP_SVD cut |
//! | `residuals` | residuals, statistics, the axes' correlation and its analysis |

mod error;
mod lstsq;
mod motions;
mod residuals;
mod robot_world;
mod separable;
mod simultaneous;
#[cfg(test)]
mod tests;

pub use error::{HandEyeError, HandEyeField, PosePart, Unsolvable};
pub use residuals::ROUND_OFF_ANGLE;
pub use separable::{TSAI_MAX_ROTATION, TSAI_MIN_MOTIONS, TSAI_MIN_ROTATION};
pub use simultaneous::SINGULAR_ROTATION_DETERMINANT;

use crate::geometry::rotation::UnitQuat;
use crate::geometry::trajectory::PoseSlices;
use nalgebra::{Matrix3, Vector3};
use std::fmt;

/// Where the camera is (OpenCV's two set-ups of `calibrateHandEye`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Eye {
    /// On the gripper: the first list is gripper_to_base, X is camera_to_gripper.
    #[default]
    InHand,
    /// Fixed, looking at a target on the gripper: the first list is base_to_gripper, X is
    /// camera_to_base.
    ToHand,
}

impl Eye {
    /// Both set-ups.
    pub const ALL: [Eye; 2] = [Eye::InHand, Eye::ToHand];

    /// `"in_hand"` or `"to_hand"`.
    pub fn name(self) -> &'static str {
        match self {
            Eye::InHand => "in_hand",
            Eye::ToHand => "to_hand",
        }
    }

    /// What X is: `"camera_to_gripper"` or `"camera_to_base"`.
    pub fn solution_name(self) -> &'static str {
        match self {
            Eye::InHand => "camera_to_gripper",
            Eye::ToHand => "camera_to_base",
        }
    }
}

/// The method of an AX = XB calibration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum HandEyeMethod {
    /// The weighted SVD fit of the B rotation vectors onto the A ones over proper rotations
    /// [Kanatani94 Thm 1], then the translation by weighted linear least squares.
    #[default]
    Kanatani,
    /// OpenCV's `CALIB_HAND_EYE_TSAI` (Tsai & Lenz 1989).
    Tsai,
    /// OpenCV's `CALIB_HAND_EYE_PARK` (Park & Martin 1994).
    Park,
    /// OpenCV's `CALIB_HAND_EYE_HORAUD` (Horaud & Dornaika 1995).
    Horaud,
    /// OpenCV's `CALIB_HAND_EYE_ANDREFF` (Andreff, Horaud & Espiau 1999).
    Andreff,
    /// OpenCV's `CALIB_HAND_EYE_DANIILIDIS` (Daniilidis 1999).
    Daniilidis,
}

impl HandEyeMethod {
    /// The six methods, Kanatani first, then OpenCV's in its enum order.
    pub const ALL: [HandEyeMethod; 6] = [
        HandEyeMethod::Kanatani,
        HandEyeMethod::Tsai,
        HandEyeMethod::Park,
        HandEyeMethod::Horaud,
        HandEyeMethod::Andreff,
        HandEyeMethod::Daniilidis,
    ];

    /// The method's name (`"kanatani"`, `"tsai"`, …).
    pub fn name(self) -> &'static str {
        match self {
            HandEyeMethod::Kanatani => "kanatani",
            HandEyeMethod::Tsai => "tsai",
            HandEyeMethod::Park => "park",
            HandEyeMethod::Horaud => "horaud",
            HandEyeMethod::Andreff => "andreff",
            HandEyeMethod::Daniilidis => "daniilidis",
        }
    }
}

/// The method of an AX = ZB calibration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum RobotWorldMethod {
    /// OpenCV's `CALIB_ROBOT_WORLD_HAND_EYE_SHAH` (Shah 2013).
    #[default]
    Shah,
    /// OpenCV's `CALIB_ROBOT_WORLD_HAND_EYE_LI` (Li, Wang & Wu 2010).
    Li,
}

impl RobotWorldMethod {
    /// Both methods.
    pub const ALL: [RobotWorldMethod; 2] = [RobotWorldMethod::Shah, RobotWorldMethod::Li];

    /// `"shah"` or `"li"`.
    pub fn name(self) -> &'static str {
        match self {
            RobotWorldMethod::Shah => "shah",
            RobotWorldMethod::Li => "li",
        }
    }
}

/// A transform x ↦ R x + t. R is a rotation, except for Park's method, whose R is a
/// reflection (det −1) where OpenCV's is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidTransform {
    /// R.
    pub rotation: Matrix3<f64>,
    /// t.
    pub translation: Vector3<f64>,
}

impl RigidTransform {
    /// det R > 0.
    pub fn is_proper(&self) -> bool {
        self.rotation.determinant() > 0.0
    }

    /// The unit quaternion of R; `None` for a reflection, which has none.
    pub fn quaternion(&self) -> Option<UnitQuat> {
        self.is_proper()
            .then(|| UnitQuat::from_rotation_matrix(&self.rotation))
    }
}

/// Residuals of the calibration's equations, one per motion (AX = XB) or per pose (AX = ZB).
#[derive(Debug, Clone, PartialEq)]
pub struct Residuals {
    /// Φ6 (radians) between the rotations of the two sides.
    pub rotation: Vec<f64>,
    /// The distance between the translations of the two sides (input units).
    pub translation: Vec<f64>,
}

/// rmse, mean and max of one kind of residual.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// √(Σ e² / n).
    pub rmse: f64,
    /// Σ e / n.
    pub mean: f64,
    /// The largest.
    pub max: f64,
}

/// The summaries of the rotation and the translation residuals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResidualStatistics {
    /// Of the rotation residuals (radians).
    pub rotation: Summary,
    /// Of the translation residuals.
    pub translation: Summary,
}

/// Why the motions do not determine the rotation of X ([Kanatani94 Thm 1] on
/// K = Σ wₖ aₖ bₖᵀ fails).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Undetermined {
    /// No motion (of positive weight) rotates: K = O. Neither the rotation nor the translation
    /// is determined.
    NoRotation,
    /// Every rotating motion turns about one axis (rank K = 1), `axis` in the frame of A (the
    /// gripper's for eye in hand, the base's for eye to hand; unit, largest component
    /// positive): any rotation about it composed with X fits the rotations as well, and the
    /// translation along it is not determined.
    SingleAxis {
        /// The common rotation axis of the motions A.
        axis: Vector3<f64>,
    },
    /// rank K = 3, det K < 0 and σ₂ = σ₃: the corrected optimum may turn about `axis`
    /// (Kanatani's degenerate reflection).
    ReflectionAbout {
        /// The axis in the frame of A.
        axis: Vector3<f64>,
    },
}

impl fmt::Display for Undetermined {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Undetermined::NoRotation => write!(
                f,
                "no motion rotates: neither the rotation nor the translation is determined"
            ),
            Undetermined::SingleAxis { axis } => write!(
                f,
                "every motion rotates about one axis, [{:.6}, {:.6}, {:.6}] in the frame of the \
                 first list's motions A: the rotation about it and the translation along it are \
                 not determined",
                axis.x, axis.y, axis.z
            ),
            Undetermined::ReflectionAbout { axis } => write!(
                f,
                "the unconstrained fit is a reflection with σ₂ = σ₃: any rotation about \
                 [{:.6}, {:.6}, {:.6}] fits equally well",
                axis.x, axis.y, axis.z
            ),
        }
    }
}

/// An AX = XB problem, as OpenCV's `calibrateHandEye` takes it.
#[derive(Debug, Clone, Copy)]
pub struct HandEyeProblem<'a> {
    /// gripper_to_base G_i (base_to_gripper with [`Eye::ToHand`]): `positions` are the
    /// translations t, `orientations` the rotations R of (R, t).
    pub gripper_to_base: PoseSlices<'a>,
    /// target_to_camera C_i, paired with the first list by index.
    pub target_to_camera: PoseSlices<'a>,
    /// The set-up (it names X; the computation is the same).
    pub eye: Eye,
    /// The method.
    pub method: HandEyeMethod,
    /// One weight ≥ 0 per motion in OpenCV's pair order (n(n − 1)/2, not all zero), for
    /// [`HandEyeMethod::Kanatani`] only; `None` weighs every motion 1. A weight multiplies the
    /// motion's term in K and its translation equations' squared residual.
    pub weights: Option<&'a [f64]>,
}

impl<'a> HandEyeProblem<'a> {
    /// Eye in hand, Kanatani's method, no weights.
    pub fn new(gripper_to_base: PoseSlices<'a>, target_to_camera: PoseSlices<'a>) -> Self {
        Self {
            gripper_to_base,
            target_to_camera,
            eye: Eye::InHand,
            method: HandEyeMethod::Kanatani,
            weights: None,
        }
    }
}

/// The result of [`calibrate_hand_eye`].
#[derive(Debug, Clone, PartialEq)]
pub struct HandEyeCalibration {
    /// The method used.
    pub method: HandEyeMethod,
    /// The set-up, which names X ([`Eye::solution_name`]).
    pub eye: Eye,
    /// X: camera_to_gripper (eye in hand) or camera_to_base (eye to hand).
    pub x: RigidTransform,
    /// Per motion, in OpenCV's pair order: Φ6(R_A R_X, R_X R_B) and ‖t(AX) − t(XB)‖.
    pub residuals: Residuals,
    /// Their rmse, mean and max (over every motion, whatever its weight).
    pub statistics: ResidualStatistics,
    /// The singular values σ₁ ≥ σ₂ ≥ σ₃ of K = Σ wₖ aₖ bₖᵀ (rotation vectors; the given
    /// weights for Kanatani's method divided by the largest, 1 otherwise).
    pub singular_values: [f64; 3],
    /// The numerical rank of K ([`crate::geometry::fit::RANK_RTOL`]).
    pub rank: usize,
    /// The motions determine the rotation of X (Theorem 1 on K).
    pub unique: bool,
    /// Why not, when not unique.
    pub undetermined: Option<Undetermined>,
    /// Kanatani's method: the unconstrained fit was a reflection (det K < 0) and Theorem 1's
    /// correction was applied — exactly where Park's formula returns a reflection.
    pub reflection_corrected: bool,
    /// The motions the method used: all of them, less those of weight 0 (Kanatani) or those
    /// Tsai discards as uninformative.
    pub motions_used: usize,
}

/// Solves AX = XB by the problem's method.
///
/// ```text
/// K = Σ wₖ aₖ bₖᵀ (aₖ, bₖ the rotation vectors of A_k, B_k)      [Kanatani94 eq 3]
/// rank, unique:   Theorem 1 on K                                  [Kanatani94 Thm 1]
/// residuals:      Φ6(R_A R_X, R_X R_B),  ‖(R_A t_X + t_A) − (R_X t_B + t_X)‖
/// ```
///
/// # Errors
///
/// In this order: [`HandEyeError::LengthMismatch`] (a list not as long as the first list's
/// rotations), [`HandEyeError::TooFewPoses`] (fewer than 3), [`HandEyeError::NonFiniteTranslation`],
/// then for weights [`HandEyeError::WeightsNotSupported`] (any method but Kanatani's),
/// [`HandEyeError::LengthMismatch`] (not n(n − 1)/2), [`HandEyeError::NonFiniteWeight`],
/// [`HandEyeError::NegativeWeight`], [`HandEyeError::AllWeightsZero`]; and
/// [`HandEyeError::Unsolvable`] where the method (as OpenCV) cannot solve the data: Tsai with
/// fewer than two informative motions, Park with rank K < 3, Andreff with a singular linear
/// rotation, Daniilidis without a real root, or any overflow.
///
/// # Example
///
/// ```
/// use nalgebra::Vector3;
/// use rotation_service::geometry::handeye::{calibrate_hand_eye, HandEyeProblem};
/// use rotation_service::geometry::rotation::UnitQuat;
/// use rotation_service::geometry::trajectory::PoseSlices;
///
/// // The truth: camera_to_gripper X and target_to_base W; G_i X C_i = W for every pose.
/// let rotation = |x: f64, y: f64, z: f64| UnitQuat::from_rotation_vector(&Vector3::new(x, y, z)).unwrap();
/// let (qx, tx) = (rotation(0.1, -0.2, 0.3), Vector3::new(0.05, 0.0, 0.1));
/// let (qw, tw) = (rotation(0.0, 0.0, 1.0), Vector3::new(1.0, 0.5, 0.0));
/// let grippers = [rotation(0.0, 0.0, 0.0), rotation(0.6, 0.0, 0.0), rotation(0.0, 0.7, 0.2), rotation(0.3, 0.3, -0.5)];
/// let positions = [Vector3::new(0.3, 0.0, 0.4), Vector3::new(0.2, 0.1, 0.5), Vector3::new(0.4, -0.1, 0.3), Vector3::new(0.3, 0.2, 0.4)];
/// // C_i = X⁻¹ G_i⁻¹ W
/// let (targets, target_positions): (Vec<_>, Vec<_>) = grippers.iter().zip(&positions).map(|(qg, tg)| {
///     let q = qx.inverse().compose(&qg.inverse()).compose(&qw);
///     let t = qx.inverse().rotate(&(qg.inverse().rotate(&(tw - tg)) - tx));
///     (q, t)
/// }).unzip();
///
/// let problem = HandEyeProblem::new(
///     PoseSlices::new(&positions, &grippers),
///     PoseSlices::new(&target_positions, &targets),
/// );
/// let calibration = calibrate_hand_eye(&problem)?;
/// assert!((calibration.x.rotation - qx.to_matrix()).amax() < 1e-12);
/// assert!((calibration.x.translation - tx).amax() < 1e-12);
/// assert!(calibration.unique && calibration.statistics.rotation.max < 1e-12);
/// # Ok::<(), rotation_service::geometry::handeye::HandEyeError>(())
/// ```
pub fn calibrate_hand_eye(
    problem: &HandEyeProblem<'_>,
) -> Result<HandEyeCalibration, HandEyeError> {
    let n = motions::check_pose_lists(
        (HandEyeField::GripperToBase, &problem.gripper_to_base),
        (HandEyeField::TargetToCamera, &problem.target_to_camera),
    )?;
    let count = n * (n - 1) / 2;
    let method = problem.method;
    let weights = match (problem.weights, method) {
        (None, _) => None,
        (Some(w), HandEyeMethod::Kanatani) => Some(motions::check_weights(w, count)?),
        (Some(_), _) => {
            return Err(HandEyeError::WeightsNotSupported {
                method: method.name(),
            });
        }
    };
    let grippers = motions::rigids(&problem.gripper_to_base);
    let targets = motions::rigids(&problem.target_to_camera);
    let motions = motions::motions(&grippers, &targets);
    let k = residuals::axis_correlation(&motions, weights.as_deref());
    let fit = residuals::fit_axes(&k);
    let estimate = match method {
        HandEyeMethod::Kanatani => separable::kanatani(&motions, weights.as_deref(), &fit),
        HandEyeMethod::Tsai => separable::tsai(&motions),
        HandEyeMethod::Park => separable::park(&motions, &k, fit.rank),
        HandEyeMethod::Horaud => separable::horaud(&motions),
        HandEyeMethod::Andreff => simultaneous::andreff(&motions),
        HandEyeMethod::Daniilidis => simultaneous::daniilidis(&motions),
    }
    .and_then(|e| finite(e, |e| [&e.x]))
    .map_err(|reason| HandEyeError::Unsolvable {
        method: method.name(),
        reason,
    })?;
    let residuals = residuals::motion_residuals(&motions, &estimate.x);
    Ok(HandEyeCalibration {
        method,
        eye: problem.eye,
        x: estimate.x,
        statistics: ResidualStatistics::of(&residuals),
        residuals,
        singular_values: fit.singular_values,
        rank: fit.rank,
        unique: fit.unique,
        undetermined: residuals::undetermined(&fit),
        reflection_corrected: estimate.reflection_corrected,
        motions_used: estimate.motions_used,
    })
}

/// `value` when every transform `parts` picks from it is finite, else
/// [`Unsolvable::NonFiniteResult`].
fn finite<T, const N: usize>(
    value: T,
    parts: impl Fn(&T) -> [&RigidTransform; N],
) -> Result<T, Unsolvable> {
    let all_finite = parts(&value).iter().all(|x| {
        x.rotation.iter().all(|c| c.is_finite()) && x.translation.iter().all(|c| c.is_finite())
    });
    if all_finite {
        Ok(value)
    } else {
        Err(Unsolvable::NonFiniteResult)
    }
}

/// An AX = ZB problem, as OpenCV's `calibrateRobotWorldHandEye` takes it.
#[derive(Debug, Clone, Copy)]
pub struct RobotWorldProblem<'a> {
    /// world_to_camera A_i (`positions` the translations, `orientations` the rotations).
    pub world_to_camera: PoseSlices<'a>,
    /// base_to_gripper B_i, paired with the first list by index.
    pub base_to_gripper: PoseSlices<'a>,
    /// The method.
    pub method: RobotWorldMethod,
}

impl<'a> RobotWorldProblem<'a> {
    /// Shah's method.
    pub fn new(world_to_camera: PoseSlices<'a>, base_to_gripper: PoseSlices<'a>) -> Self {
        Self {
            world_to_camera,
            base_to_gripper,
            method: RobotWorldMethod::Shah,
        }
    }
}

/// The result of [`calibrate_robot_world`].
#[derive(Debug, Clone, PartialEq)]
pub struct RobotWorldCalibration {
    /// The method used.
    pub method: RobotWorldMethod,
    /// X = base_to_world.
    pub base_to_world: RigidTransform,
    /// Z = gripper_to_camera.
    pub gripper_to_camera: RigidTransform,
    /// Per pose: Φ6(R_A R_X, R_Z R_B) and ‖(R_A t_X + t_A) − (R_Z t_B + t_Z)‖.
    pub residuals: Residuals,
    /// Their rmse, mean and max.
    pub statistics: ResidualStatistics,
}

/// Solves AX = ZB by the problem's method.
///
/// # Errors
///
/// [`HandEyeError::LengthMismatch`], [`HandEyeError::TooFewPoses`],
/// [`HandEyeError::NonFiniteTranslation`] (fields [`HandEyeField::WorldToCamera`] and
/// [`HandEyeField::BaseToGripper`]), and [`HandEyeError::Unsolvable`] when a linear rotation
/// estimate is singular (OpenCV throws) or the computation overflows.
pub fn calibrate_robot_world(
    problem: &RobotWorldProblem<'_>,
) -> Result<RobotWorldCalibration, HandEyeError> {
    motions::check_pose_lists(
        (HandEyeField::WorldToCamera, &problem.world_to_camera),
        (HandEyeField::BaseToGripper, &problem.base_to_gripper),
    )?;
    let a = motions::rigids(&problem.world_to_camera);
    let b = motions::rigids(&problem.base_to_gripper);
    let method = problem.method;
    let estimate = match method {
        RobotWorldMethod::Shah => robot_world::shah(&a, &b),
        RobotWorldMethod::Li => robot_world::li(&a, &b),
    }
    .and_then(|e| finite(e, |e| [&e.x, &e.z]))
    .map_err(|reason| HandEyeError::Unsolvable {
        method: method.name(),
        reason,
    })?;
    let residuals = residuals::pose_residuals(&a, &b, &estimate.x, &estimate.z);
    Ok(RobotWorldCalibration {
        method,
        base_to_world: estimate.x,
        gripper_to_camera: estimate.z,
        statistics: ResidualStatistics::of(&residuals),
        residuals,
    })
}

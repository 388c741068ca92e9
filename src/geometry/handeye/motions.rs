//! Validation of the pose lists and weights, and the relative motions (A, B) of AX = XB over
//! all pairs i < j, formed as OpenCV's `calibrateHandEye` forms them.
//!
//! ```text
//! A_ij = G_j⁻¹ G_i      (gripper i → gripper j; G = gripper_to_base)    [Tsai89 eq 6]
//! B_ij = C_j C_i⁻¹      (camera i → camera j;   C = target_to_camera)   [Tsai89 eq 7]
//! G_i X C_i = G_j X C_j (the target is fixed in the base)   ⇒   A_ij X = X B_ij
//! k = 0, 1, … for (i, j) = (0, 1), (0, 2), …, (0, n−1), (1, 2), …   (OpenCV's loop order)
//! ```
//!
//! Rotations stay unit quaternions: A's is q_j* ⊗ q_i, B's q_cj ⊗ q_ci*.

use super::error::{HandEyeError, HandEyeField, PosePart};
use crate::geometry::rotation::UnitQuat;
use crate::geometry::trajectory::PoseSlices;
use nalgebra::{Matrix3, Vector3};

/// Poses OpenCV requires ("At least 3 measurements are needed").
pub(super) const MIN_POSES: usize = 3;

/// A rigid transform x ↦ R x + t with R a unit quaternion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Rigid {
    /// The rotation.
    pub(super) q: UnitQuat,
    /// Its matrix.
    pub(super) r: Matrix3<f64>,
    /// The translation.
    pub(super) t: Vector3<f64>,
}

impl Rigid {
    pub(super) fn new(q: UnitQuat, t: Vector3<f64>) -> Self {
        Self {
            q,
            r: q.to_matrix(),
            t,
        }
    }

    /// The inverse x ↦ Rᵀ x − Rᵀ t.
    pub(super) fn inverse(&self) -> Self {
        let r = self.r.transpose();
        Self {
            q: self.q.inverse(),
            r,
            t: -(r * self.t),
        }
    }

    /// `self ∘ other`: x ↦ R₁(R₂ x + t₂) + t₁.
    pub(super) fn compose(&self, other: &Self) -> Self {
        Self::new(self.q.compose(&other.q), self.r * other.t + self.t)
    }
}

/// One relative motion: A of the robot, B of the camera, with A X = X B.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Motion {
    pub(super) a: Rigid,
    pub(super) b: Rigid,
}

/// The poses of one list as rigid transforms, in order.
pub(super) fn rigids(poses: &PoseSlices<'_>) -> Vec<Rigid> {
    poses
        .orientations
        .iter()
        .zip(poses.positions)
        .map(|(q, t)| Rigid::new(*q, *t))
        .collect()
}

/// Checks two pose lists: every list as long as the first one's rotations, at least
/// [`MIN_POSES`] poses, finite translations (the first list first, rotations are unit
/// quaternions and so finite). Returns the number of poses.
pub(super) fn check_pose_lists(
    first: (fn(PosePart) -> HandEyeField, &PoseSlices<'_>),
    second: (fn(PosePart) -> HandEyeField, &PoseSlices<'_>),
) -> Result<usize, HandEyeError> {
    let n = first.1.orientations.len();
    let lengths = [
        (first.0(PosePart::Translations), first.1.positions.len()),
        (second.0(PosePart::Rotations), second.1.orientations.len()),
        (second.0(PosePart::Translations), second.1.positions.len()),
    ];
    if let Some(&(field, found)) = lengths.iter().find(|(_, len)| *len != n) {
        return Err(HandEyeError::LengthMismatch {
            field,
            found,
            expected: n,
        });
    }
    if n < MIN_POSES {
        return Err(HandEyeError::TooFewPoses {
            field: first.0(PosePart::Rotations),
            found: n,
            needed: MIN_POSES,
        });
    }
    for (field, poses) in [first, second] {
        for (index, t) in poses.positions.iter().enumerate() {
            if let Some(component) = t.iter().position(|c| !c.is_finite()) {
                return Err(HandEyeError::NonFiniteTranslation {
                    field: field(PosePart::Translations),
                    index,
                    component,
                });
            }
        }
    }
    Ok(n)
}

/// Checks the weights of `motions` motions: one each, finite, ≥ 0, not all zero. Returns
/// them divided by the largest (the fits do not see a common factor, and the sums then
/// cannot overflow).
pub(super) fn check_weights(weights: &[f64], motions: usize) -> Result<Vec<f64>, HandEyeError> {
    if weights.len() != motions {
        return Err(HandEyeError::LengthMismatch {
            field: HandEyeField::Weights,
            found: weights.len(),
            expected: motions,
        });
    }
    for (index, &w) in weights.iter().enumerate() {
        if !w.is_finite() {
            return Err(HandEyeError::NonFiniteWeight { index });
        }
        if w < 0.0 {
            return Err(HandEyeError::NegativeWeight { index, value: w });
        }
    }
    let largest = weights.iter().fold(0.0_f64, |m, &w| m.max(w));
    if largest == 0.0 {
        return Err(HandEyeError::AllWeightsZero);
    }
    Ok(weights.iter().map(|w| w / largest).collect())
}

/// The n(n − 1)/2 motions of `grippers` (G) and `targets` (C) in OpenCV's pair order.
pub(super) fn motions(grippers: &[Rigid], targets: &[Rigid]) -> Vec<Motion> {
    let n = grippers.len().min(targets.len());
    let inverse_grippers: Vec<Rigid> = grippers.iter().map(Rigid::inverse).collect();
    let inverse_targets: Vec<Rigid> = targets.iter().map(Rigid::inverse).collect();
    let mut out = Vec::with_capacity(n * n.saturating_sub(1) / 2);
    for (i, (g_i, c_i_inv)) in grippers.iter().zip(&inverse_targets).enumerate() {
        for (g_j_inv, c_j) in inverse_grippers.iter().zip(targets).take(n).skip(i + 1) {
            out.push(Motion {
                a: g_j_inv.compose(g_i), // [Tsai89 eq 6]
                b: c_j.compose(c_i_inv), // [Tsai89 eq 7]
            });
        }
    }
    out
}

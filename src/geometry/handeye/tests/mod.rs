//! Tests of the hand-eye calibration: synthetic rigs with a known truth (noise-free and
//! noisy), OpenCV's results on the rigs of `tests/data/handeye.json` (written by
//! `scripts/gen_handeye_reference.py` with OpenCV 4.14.0, opencv-python-headless 4.14.0.94),
//! degenerate motions and invalid inputs.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]

mod accuracy;
mod degenerate;
mod errors;
mod noise_free;
mod opencv;

use super::*;
use crate::geometry::distance::geodesic_distance;
use crate::geometry::testing::{gaussian_vector, random_quat, rng};
use crate::geometry::trajectory::PoseSlices;
use nalgebra::Vector3;
use rand_chacha::ChaCha8Rng;

/// A pose (q, t): x ↦ R(q) x + t.
pub(super) type Pose = (UnitQuat, Vector3<f64>);

/// The inverse pose.
pub(super) fn inverse((q, t): &Pose) -> Pose {
    let qi = q.inverse();
    (qi, -qi.rotate(t))
}

/// `a ∘ b`.
pub(super) fn compose(a: &Pose, b: &Pose) -> Pose {
    (a.0.compose(&b.0), a.0.rotate(&b.1) + a.1)
}

/// Poses as the separate lists a problem takes.
#[derive(Debug, Clone, Default)]
pub(super) struct PoseList {
    pub(super) rotations: Vec<UnitQuat>,
    pub(super) translations: Vec<Vector3<f64>>,
}

impl PoseList {
    pub(super) fn of(poses: &[Pose]) -> Self {
        Self {
            rotations: poses.iter().map(|p| p.0).collect(),
            translations: poses.iter().map(|p| p.1).collect(),
        }
    }

    pub(super) fn slices(&self) -> PoseSlices<'_> {
        PoseSlices::new(&self.translations, &self.rotations)
    }

    pub(super) fn poses(&self) -> Vec<Pose> {
        self.rotations
            .iter()
            .copied()
            .zip(self.translations.iter().copied())
            .collect()
    }
}

/// A rig with its truth: camera_to_gripper X, target_to_base W, and the poses G_i
/// (gripper_to_base) and C_i = X⁻¹ G_i⁻¹ W (target_to_camera).
#[derive(Debug, Clone)]
pub(super) struct Rig {
    pub(super) x: Pose,
    pub(super) w: Pose,
    pub(super) grippers: PoseList,
    pub(super) targets: PoseList,
}

impl Rig {
    /// The rig of the given gripper poses.
    pub(super) fn of(x: Pose, w: Pose, grippers: &[Pose]) -> Self {
        let targets: Vec<Pose> = grippers
            .iter()
            .map(|g| compose(&compose(&inverse(&x), &inverse(g)), &w))
            .collect();
        Self {
            x,
            w,
            grippers: PoseList::of(grippers),
            targets: PoseList::of(&targets),
        }
    }

    /// A seeded rig of `n` poses, orientations spread by N(0, `spread`) rad per axis about a
    /// random one (as the reference script draws them).
    pub(super) fn random(seed: u64, n: usize, spread: f64) -> Self {
        let mut rng = rng(seed);
        let x = (random_quat(&mut rng), gaussian_vector(&mut rng) * 0.1);
        let w = (
            random_quat(&mut rng),
            Vector3::new(0.6, 0.0, 0.3) + gaussian_vector(&mut rng) * 0.1,
        );
        let r0 = random_quat(&mut rng);
        let grippers: Vec<Pose> = (0..n)
            .map(|_| {
                let turn = UnitQuat::from_rotation_vector(&(gaussian_vector(&mut rng) * spread));
                (
                    r0.compose(&turn.unwrap()),
                    Vector3::new(0.4, 0.0, 0.3) + gaussian_vector(&mut rng) * 0.2,
                )
            })
            .collect();
        Self::of(x, w, &grippers)
    }

    /// Perturbs every pose of both lists: exp(ω) R with ω ~ N(0, σ_r), t + N(0, σ_t).
    pub(super) fn with_noise(mut self, rng: &mut ChaCha8Rng, sigma_r: f64, sigma_t: f64) -> Self {
        for list in [&mut self.grippers, &mut self.targets] {
            for (q, t) in list.rotations.iter_mut().zip(&mut list.translations) {
                let noise = UnitQuat::from_rotation_vector(&(gaussian_vector(rng) * sigma_r));
                *q = noise.unwrap().compose(q);
                *t += gaussian_vector(rng) * sigma_t;
            }
        }
        self
    }

    /// The AX = XB problem of the rig by `method`.
    pub(super) fn problem(&self, method: HandEyeMethod) -> HandEyeProblem<'_> {
        let mut problem = HandEyeProblem::new(self.grippers.slices(), self.targets.slices());
        problem.method = method;
        problem
    }

    /// The AX = ZB lists of the rig: world_to_camera = C_i, base_to_gripper = G_i⁻¹.
    pub(super) fn robot_world_lists(&self) -> (PoseList, PoseList) {
        let inverse_grippers: Vec<Pose> = self.grippers.poses().iter().map(inverse).collect();
        (self.targets.clone(), PoseList::of(&inverse_grippers))
    }
}

/// The rotation error Φ6 between a transform's rotation and a true one (radians).
pub(super) fn rotation_error(x: &RigidTransform, truth: &UnitQuat) -> f64 {
    let q = x
        .quaternion()
        .unwrap_or_else(|| UnitQuat::from_rotation_matrix(&(-x.rotation)));
    geodesic_distance(&q, truth)
}

/// max |entries| of the difference of two transforms.
pub(super) fn difference(x: &RigidTransform, rotation: &Matrix3<f64>, t: &Vector3<f64>) -> f64 {
    (x.rotation - rotation)
        .amax()
        .max((x.translation - t).amax())
}

/// The median of `values` (mean of the middle two for an even count).
pub(super) fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

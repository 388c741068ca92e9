//! Noise-free rigs: every method recovers the truth.

use super::*;

/// Noise-free recovery: round-off of composing the poses and of the solvers (≈ 1e-15) is far
/// below it; a wrong convention (pair order, frame, sign) misses by O(1).
const EXACT: f64 = 1e-9;

#[test]
fn every_hand_eye_method_recovers_the_true_camera_to_gripper() {
    for seed in 0..20 {
        let rig = Rig::random(seed, 4 + (seed as usize) % 6, 0.5);
        let (qx, tx) = rig.x;
        for method in HandEyeMethod::ALL {
            let c = calibrate_hand_eye(&rig.problem(method)).unwrap();
            let error = difference(&c.x, &qx.to_matrix(), &tx);
            assert!(error < EXACT, "seed {seed} {method:?}: {error:e}");
            assert!(c.x.is_proper() && c.unique && c.rank == 3, "{method:?}");
            assert!(c.statistics.rotation.max < EXACT && c.statistics.translation.max < EXACT);
        }
    }
}

#[test]
fn eye_to_hand_recovers_the_true_camera_to_base() {
    // A fixed camera X = camera_to_base looks at a target Y = target_to_gripper on the
    // gripper G_i = gripper_to_base: target_to_camera T_i = X⁻¹ G_i Y. As OpenCV documents,
    // the first list is then base_to_gripper G_i⁻¹ and the answer camera_to_base.
    for seed in 0..10 {
        let shape = Rig::random(100 + seed, 6, 0.6);
        let (x, y) = (shape.x, shape.w);
        let grippers = shape.grippers.poses();
        let base_to_gripper = PoseList::of(&grippers.iter().map(inverse).collect::<Vec<_>>());
        let targets: Vec<Pose> = grippers
            .iter()
            .map(|g| compose(&compose(&inverse(&x), g), &y))
            .collect();
        let targets = PoseList::of(&targets);
        for method in HandEyeMethod::ALL {
            let mut problem = HandEyeProblem::new(base_to_gripper.slices(), targets.slices());
            problem.eye = Eye::ToHand;
            problem.method = method;
            let c = calibrate_hand_eye(&problem).unwrap();
            assert_eq!(c.eye.solution_name(), "camera_to_base");
            let error = difference(&c.x, &x.0.to_matrix(), &x.1);
            assert!(error < EXACT, "seed {seed} {method:?}: {error:e}");
        }
    }
}

#[test]
fn residuals_of_the_truth_are_round_off_not_the_square_root_of_it() {
    // An acos of (tr R − 1)/2 would give ≈ 1e-8 for a round-off residual; the chords give ε.
    let rig = Rig::random(7, 8, 0.5);
    let c = calibrate_hand_eye(&rig.problem(HandEyeMethod::Kanatani)).unwrap();
    assert_eq!(c.residuals.rotation.len(), 28);
    assert_eq!(c.residuals.translation.len(), 28);
    assert!(
        c.statistics.rotation.max < 1e-14,
        "{:e}",
        c.statistics.rotation.max
    );
    assert!(c.statistics.translation.max < 1e-14);
}

#[test]
fn both_robot_world_methods_recover_base_to_world_and_gripper_to_camera() {
    for seed in 0..20 {
        let rig = Rig::random(200 + seed, 3 + (seed as usize) % 7, 0.5);
        let (world_to_camera, base_to_gripper) = rig.robot_world_lists();
        // X = base_to_world = W⁻¹, Z = gripper_to_camera = X_he⁻¹
        let (x, z) = (inverse(&rig.w), inverse(&rig.x));
        for method in RobotWorldMethod::ALL {
            let mut problem =
                RobotWorldProblem::new(world_to_camera.slices(), base_to_gripper.slices());
            problem.method = method;
            let c = calibrate_robot_world(&problem).unwrap();
            let ex = difference(&c.base_to_world, &x.0.to_matrix(), &x.1);
            let ez = difference(&c.gripper_to_camera, &z.0.to_matrix(), &z.1);
            assert!(
                ex < EXACT && ez < EXACT,
                "seed {seed} {method:?}: {ex:e} {ez:e}"
            );
            assert_eq!(
                c.residuals.rotation.len(),
                problem.world_to_camera.orientations.len()
            );
            assert!(c.statistics.rotation.max < EXACT && c.statistics.translation.max < EXACT);
        }
    }
}

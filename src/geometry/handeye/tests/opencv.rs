//! OpenCV's answers on the rigs of `tests/data/handeye.json`, written by
//! `scripts/gen_handeye_reference.py` with OpenCV 4.14.0 (opencv-python-headless 4.14.0.94,
//! numpy 2.4.6, scipy 1.17.1; opencv-python-headless 5.1.0.95 writes the same numbers).

use super::*;
use crate::geometry::testing::{matrix, numbers, reference, vector};
use serde_json::Value;

/// Agreement with OpenCV: both compute the same formulas in a different order of rounding
/// (OpenCV's dense SVDs, the Givens QR here), ≈ 1e-14 on these well-conditioned rigs.
pub(super) const OPENCV: f64 = 1e-9;

/// The fixture.
pub(super) fn fixture() -> Value {
    reference(include_str!("../../../../tests/data/handeye.json"))
}

/// A pose list of the fixture: `{"quaternions": [[w, x, y, z], …], "translations": […]}`.
pub(super) fn pose_list(v: &Value) -> PoseList {
    PoseList {
        rotations: v["quaternions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|q| {
                let q = numbers(q);
                UnitQuat::from_wxyz([q[0], q[1], q[2], q[3]]).unwrap()
            })
            .collect(),
        translations: v["translations"]
            .as_array()
            .unwrap()
            .iter()
            .map(vector)
            .collect(),
    }
}

/// The two lists of a fixture rig.
pub(super) fn rig_lists(case: &Value) -> (PoseList, PoseList) {
    (
        pose_list(&case["gripper_to_base"]),
        pose_list(&case["target_to_camera"]),
    )
}

/// `{"rotation": [[…]], "translation": […]}` of the fixture.
pub(super) fn solution(v: &Value) -> (Matrix3<f64>, Vector3<f64>) {
    (matrix(&v["rotation"]), vector(&v["translation"]))
}

/// The fixture's true camera_to_gripper, as a quaternion and translation.
pub(super) fn truth(case: &Value) -> (UnitQuat, Vector3<f64>) {
    let (r, t) = solution(&case["truth"]["camera_to_gripper"]);
    (UnitQuat::from_rotation_matrix(&r), t)
}

fn calibrate(grippers: &PoseList, targets: &PoseList, method: HandEyeMethod) -> HandEyeCalibration {
    let mut problem = HandEyeProblem::new(grippers.slices(), targets.slices());
    problem.method = method;
    calibrate_hand_eye(&problem).unwrap()
}

#[test]
fn each_opencv_method_gives_opencvs_answer_on_noisy_rigs() {
    let data = fixture();
    let cases = data["noisy"].as_array().unwrap();
    assert_eq!(cases.len(), 30);
    let mut worst = 0.0_f64;
    for (i, case) in cases.iter().enumerate() {
        let (grippers, targets) = rig_lists(case);
        for method in &HandEyeMethod::ALL[1..] {
            let (r, t) = solution(&case["opencv"][method.name()]);
            let c = calibrate(&grippers, &targets, *method);
            let error = difference(&c.x, &r, &t);
            assert!(error < OPENCV, "rig {i} {method:?}: {error:e}");
            worst = worst.max(error);
        }
    }
    eprintln!("hand-eye vs OpenCV 4.14: largest difference {worst:e}");
}

#[test]
fn both_robot_world_methods_give_opencvs_answer_on_noisy_rigs() {
    let data = fixture();
    let mut worst = 0.0_f64;
    for (i, case) in data["noisy"].as_array().unwrap().iter().enumerate() {
        let (grippers, targets) = rig_lists(case);
        let inverse_grippers: Vec<Pose> = grippers.poses().iter().map(inverse).collect();
        let base_to_gripper = PoseList::of(&inverse_grippers);
        for method in RobotWorldMethod::ALL {
            let mut problem = RobotWorldProblem::new(targets.slices(), base_to_gripper.slices());
            problem.method = method;
            let c = calibrate_robot_world(&problem).unwrap();
            let expected = &case["robot_world"][method.name()];
            let (rx, tx) = solution(&expected["base_to_world"]);
            let (rz, tz) = solution(&expected["gripper_to_camera"]);
            let error = difference(&c.base_to_world, &rx, &tx).max(difference(
                &c.gripper_to_camera,
                &rz,
                &tz,
            ));
            assert!(error < OPENCV, "rig {i} {method:?}: {error:e}");
            worst = worst.max(error);
        }
    }
    eprintln!("robot-world vs OpenCV 4.14: largest difference {worst:e}");
}

#[test]
fn park_returns_opencvs_reflection_and_kanatani_a_rotation() {
    let data = fixture();
    let case = &data["park_reflection"];
    let (grippers, targets) = rig_lists(case);
    let (r, t) = solution(&case["opencv"]["park"]);
    assert!(
        r.determinant() < 0.0,
        "the fixture's Park answer is a reflection"
    );

    let park = calibrate(&grippers, &targets, HandEyeMethod::Park);
    assert!(difference(&park.x, &r, &t) < OPENCV);
    assert!(!park.x.is_proper() && park.x.quaternion().is_none());
    assert!((park.x.rotation.determinant() + 1.0).abs() < 1e-12);

    let kanatani = calibrate(&grippers, &targets, HandEyeMethod::Kanatani);
    assert!(kanatani.x.is_proper() && kanatani.reflection_corrected);
    assert!((kanatani.x.rotation.determinant() - 1.0).abs() < 1e-12);
    // Park's reflection is −(a rotation) far from the truth; Kanatani's correction changes
    // only the direction of least correlation, and lands nearer.
    let (q, _) = truth(case);
    assert!(rotation_error(&kanatani.x, &q) < rotation_error(&park.x, &q));
}

#[test]
fn tsai_fails_as_opencv_does_on_small_motions_and_kanatani_does_not() {
    let data = fixture();
    let case = &data["small_motions"];
    assert!(case["largest_motion_deg"].as_f64().unwrap() < 17.2);
    // OpenCV logged "Not enough informative motions" and returned the identity.
    let (r, t) = solution(&case["opencv"]["tsai"]);
    assert_eq!((r, t), (Matrix3::identity(), Vector3::zeros()));

    let (grippers, targets) = rig_lists(case);
    let mut problem = HandEyeProblem::new(grippers.slices(), targets.slices());
    problem.method = HandEyeMethod::Tsai;
    assert_eq!(
        calibrate_hand_eye(&problem),
        Err(HandEyeError::Unsolvable {
            method: "tsai",
            reason: Unsolvable::TooFewInformativeMotions {
                found: 0,
                needed: 2
            }
        })
    );
    let kanatani = calibrate(&grippers, &targets, HandEyeMethod::Kanatani);
    assert!(kanatani.unique && kanatani.x.is_proper());
    // Motions of 12° at most leave the rotation to ≈ 3° (numpy's Kanatani fit of the script
    // errs by 3.25° on this rig too): poor, but an answer with its residuals.
    let (q, _) = truth(case);
    let error = rotation_error(&kanatani.x, &q).to_degrees();
    eprintln!("small motions: Kanatani's rotation error {error:.3}°");
    assert!(error < 5.0, "{error}");
}

//! Invalid inputs: each error names its field and element.

use super::*;
use crate::geometry::location::Location;

fn rig() -> Rig {
    Rig::random(9, 4, 0.5)
}

#[test]
fn fewer_than_three_poses_are_refused() {
    let rig = Rig::random(9, 2, 0.5);
    let error = calibrate_hand_eye(&rig.problem(HandEyeMethod::Kanatani)).unwrap_err();
    assert_eq!(
        error,
        HandEyeError::TooFewPoses {
            field: HandEyeField::GripperToBase(PosePart::Rotations),
            found: 2,
            needed: 3
        }
    );
    assert_eq!(
        error.to_string(),
        "`gripper_to_base.rotations` has 2 pose(s), the calibration needs at least 3"
    );
    let (a, b) = rig.robot_world_lists();
    let error = calibrate_robot_world(&RobotWorldProblem::new(a.slices(), b.slices()));
    assert!(matches!(
        error,
        Err(HandEyeError::TooFewPoses {
            field: HandEyeField::WorldToCamera(PosePart::Rotations),
            found: 2,
            ..
        })
    ));
}

#[test]
fn every_list_must_have_one_entry_per_pose() {
    let rig = rig();
    let short = &rig.targets.translations[..3];
    let problem = HandEyeProblem::new(
        rig.grippers.slices(),
        PoseSlices::new(short, &rig.targets.rotations),
    );
    let error = calibrate_hand_eye(&problem).unwrap_err();
    assert_eq!(
        error,
        HandEyeError::LengthMismatch {
            field: HandEyeField::TargetToCamera(PosePart::Translations),
            found: 3,
            expected: 4
        }
    );
    assert_eq!(
        error.location(),
        Some(Location::new(HandEyeField::TargetToCamera(
            PosePart::Translations
        )))
    );
    let problem = HandEyeProblem::new(
        PoseSlices::new(&rig.grippers.translations[..2], &rig.grippers.rotations),
        rig.targets.slices(),
    );
    assert!(matches!(
        calibrate_hand_eye(&problem),
        Err(HandEyeError::LengthMismatch {
            field: HandEyeField::GripperToBase(PosePart::Translations),
            found: 2,
            expected: 4
        })
    ));
    let (a, b) = rig.robot_world_lists();
    let problem = RobotWorldProblem::new(
        a.slices(),
        PoseSlices::new(&b.translations, &b.rotations[..3]),
    );
    assert!(matches!(
        calibrate_robot_world(&problem),
        Err(HandEyeError::LengthMismatch {
            field: HandEyeField::BaseToGripper(PosePart::Rotations),
            found: 3,
            expected: 4
        })
    ));
}

#[test]
fn a_non_finite_translation_is_named_by_list_pose_and_coordinate() {
    let mut rig = rig();
    rig.targets.translations[2].y = f64::NAN;
    let error = calibrate_hand_eye(&rig.problem(HandEyeMethod::Tsai)).unwrap_err();
    assert_eq!(
        error,
        HandEyeError::NonFiniteTranslation {
            field: HandEyeField::TargetToCamera(PosePart::Translations),
            index: 2,
            component: 1
        }
    );
    let location = error.location().unwrap();
    assert_eq!(location.indices(), &[2, 1]);
    assert_eq!(location.to_string(), "target_to_camera.translations[2][1]");

    rig.grippers.translations[3].z = f64::INFINITY;
    let error = calibrate_hand_eye(&rig.problem(HandEyeMethod::Tsai)).unwrap_err();
    assert!(matches!(
        error,
        HandEyeError::NonFiniteTranslation {
            field: HandEyeField::GripperToBase(PosePart::Translations),
            index: 3,
            component: 2
        }
    ));
    let (a, b) = rig.robot_world_lists();
    let error = calibrate_robot_world(&RobotWorldProblem::new(a.slices(), b.slices()));
    assert!(matches!(
        error,
        Err(HandEyeError::NonFiniteTranslation {
            field: HandEyeField::WorldToCamera(PosePart::Translations),
            index: 2,
            component: 1
        })
    ));
}

#[test]
fn weights_are_checked_one_per_motion() {
    let rig = rig(); // 4 poses: 6 motions
    let mut problem = rig.problem(HandEyeMethod::Kanatani);
    let cases: [(&[f64], HandEyeError); 5] = [
        (
            &[1.0; 4],
            HandEyeError::LengthMismatch {
                field: HandEyeField::Weights,
                found: 4,
                expected: 6,
            },
        ),
        (
            &[1.0, 1.0, f64::NAN, 1.0, 1.0, 1.0],
            HandEyeError::NonFiniteWeight { index: 2 },
        ),
        (
            &[1.0, 1.0, 1.0, 1.0, -0.5, 1.0],
            HandEyeError::NegativeWeight {
                index: 4,
                value: -0.5,
            },
        ),
        (&[0.0; 6], HandEyeError::AllWeightsZero),
        (
            &[f64::INFINITY, 1.0, 1.0, 1.0, 1.0, 1.0],
            HandEyeError::NonFiniteWeight { index: 0 },
        ),
    ];
    for (weights, expected) in cases {
        problem.weights = Some(weights);
        assert_eq!(calibrate_hand_eye(&problem), Err(expected));
    }
    problem.weights = Some(&[1.0; 6]);
    assert!(calibrate_hand_eye(&problem).is_ok());
    let error = HandEyeError::NegativeWeight {
        index: 4,
        value: -0.5,
    };
    assert_eq!(
        error.location(),
        Some(Location::new(HandEyeField::Weights).at(4))
    );
}

#[test]
fn weights_with_an_opencv_method_are_refused() {
    let rig = rig();
    for method in &HandEyeMethod::ALL[1..] {
        let mut problem = rig.problem(*method);
        problem.weights = Some(&[1.0; 6]);
        assert_eq!(
            calibrate_hand_eye(&problem),
            Err(HandEyeError::WeightsNotSupported {
                method: method.name()
            })
        );
    }
}

#[test]
fn uniform_weights_change_nothing() {
    let rig = rig();
    let mut problem = rig.problem(HandEyeMethod::Kanatani);
    let plain = calibrate_hand_eye(&problem).unwrap();
    problem.weights = Some(&[3.0; 6]);
    let weighted = calibrate_hand_eye(&problem).unwrap();
    assert!((plain.x.rotation - weighted.x.rotation).amax() < 1e-15);
    assert!((plain.x.translation - weighted.x.translation).amax() < 1e-15);
}

#[test]
fn an_unsolvable_problem_has_no_location_and_says_why() {
    let error = HandEyeError::Unsolvable {
        method: "tsai",
        reason: Unsolvable::TooFewInformativeMotions {
            found: 1,
            needed: 2,
        },
    };
    assert_eq!(error.location(), None);
    assert!(
        error.to_string().contains("include larger rotations"),
        "{error}"
    );
}

#[test]
fn huge_translations_overflow_into_an_error_not_a_nan_answer() {
    let mut rig = rig();
    for t in rig.grippers.translations.iter_mut() {
        *t *= 1e308;
    }
    for method in HandEyeMethod::ALL {
        match calibrate_hand_eye(&rig.problem(method)) {
            Ok(c) => assert!(
                c.x.translation.iter().all(|v| v.is_finite()),
                "{method:?}: {c:?}"
            ),
            Err(e) => assert!(matches!(e, HandEyeError::Unsolvable { .. }), "{e}"),
        }
    }
}

//! Degenerate motions: one rotation axis, one rotating motion, no rotation.

use super::*;

/// A rig whose gripper orientations all turn about `axis` (base frame) by `angles`.
fn single_axis_rig(axis: Vector3<f64>, angles: &[f64]) -> Rig {
    let x = (
        UnitQuat::from_rotation_vector(&Vector3::new(0.4, 0.1, -0.7)).unwrap(),
        Vector3::new(0.05, -0.03, 0.12),
    );
    let w = (
        UnitQuat::from_rotation_vector(&Vector3::new(0.0, 2.0, 0.5)).unwrap(),
        Vector3::new(0.7, 0.1, 0.2),
    );
    let base = UnitQuat::from_rotation_vector(&Vector3::new(1.0, -0.5, 0.2)).unwrap();
    let grippers: Vec<Pose> = angles
        .iter()
        .enumerate()
        .map(|(i, &angle)| {
            let turn = UnitQuat::from_axis_angle(&axis, angle).unwrap();
            let t = Vector3::new(0.3 + 0.05 * i as f64, 0.1 * (i % 2) as f64, 0.4);
            (turn.compose(&base), t)
        })
        .collect();
    Rig::of(x, w, &grippers)
}

#[test]
fn motions_about_one_axis_leave_the_rotation_about_it_undetermined() {
    let axis = Vector3::new(0.2, -0.3, 0.9).normalize();
    let rig = single_axis_rig(axis, &[0.0, 0.5, 1.1, -0.4, 0.8]);
    // The motions A = G_j⁻¹ G_i turn about base⁻¹ · axis in the gripper frame.
    let base = rig.grippers.rotations[0];
    let gripper_axis = base.inverse().rotate(&axis);
    for method in [
        HandEyeMethod::Kanatani,
        HandEyeMethod::Horaud,
        HandEyeMethod::Andreff,
    ] {
        let c = calibrate_hand_eye(&rig.problem(method)).unwrap();
        assert!(!c.unique && c.rank == 1, "{method:?}: {c:?}");
        let Some(Undetermined::SingleAxis { axis: n }) = c.undetermined else {
            panic!("{method:?}: {:?}", c.undetermined);
        };
        assert!(
            n.cross(&gripper_axis).norm() < 1e-12,
            "{n} vs {gripper_axis}"
        );
        assert!(c.undetermined.unwrap().to_string().contains("one axis"));
    }
    // Kanatani's answer still closes every motion's rotation: it is one of the optima.
    let c = calibrate_hand_eye(&rig.problem(HandEyeMethod::Kanatani)).unwrap();
    assert!(
        c.statistics.rotation.max < 1e-12,
        "{:e}",
        c.statistics.rotation.max
    );
}

#[test]
fn park_cannot_invert_the_correlation_of_one_axis() {
    let rig = single_axis_rig(Vector3::z(), &[0.0, 0.6, 1.2, 0.3]);
    assert_eq!(
        calibrate_hand_eye(&rig.problem(HandEyeMethod::Park)),
        Err(HandEyeError::Unsolvable {
            method: "park",
            reason: Unsolvable::SingularCorrelation { rank: 1 }
        })
    );
}

#[test]
fn one_rotating_pose_gives_one_axis() {
    // Poses 0 and 1 differ by a translation only; pose 2 is rotated: motions (0, 2) and (1, 2)
    // rotate by the same rotation, (0, 1) not at all.
    let rig = single_axis_rig(Vector3::new(1.0, 1.0, 0.0).normalize(), &[0.0, 0.0, 0.9]);
    let c = calibrate_hand_eye(&rig.problem(HandEyeMethod::Kanatani)).unwrap();
    assert_eq!((c.unique, c.rank), (false, 1));
    assert!(matches!(
        c.undetermined,
        Some(Undetermined::SingleAxis { .. })
    ));
    assert!(
        c.residuals.rotation[0] < 1e-15,
        "the pure translation closes exactly"
    );
}

#[test]
fn pure_translations_determine_no_rotation() {
    let rig = single_axis_rig(Vector3::x(), &[0.0, 0.0, 0.0, 0.0]);
    let c = calibrate_hand_eye(&rig.problem(HandEyeMethod::Kanatani)).unwrap();
    assert_eq!((c.unique, c.rank), (false, 0));
    assert_eq!(c.undetermined, Some(Undetermined::NoRotation));
    assert_eq!(c.singular_values, [0.0; 3]);
    assert!(c.x.is_proper());
    assert_eq!(
        calibrate_hand_eye(&rig.problem(HandEyeMethod::Tsai)),
        Err(HandEyeError::Unsolvable {
            method: "tsai",
            reason: Unsolvable::TooFewInformativeMotions {
                found: 0,
                needed: 2
            }
        })
    );
}

#[test]
fn zero_weights_remove_the_motions_of_a_bad_pose() {
    let mut rig = Rig::random(42, 6, 0.5);
    // Pose 3's camera pose is off by 5° and 2 cm: every motion with pose 3 in it is wrong.
    let bump = UnitQuat::from_rotation_vector(&Vector3::new(0.0, 5f64.to_radians(), 0.0));
    rig.targets.rotations[3] = bump.unwrap().compose(&rig.targets.rotations[3]);
    rig.targets.translations[3] += Vector3::new(0.02, 0.0, 0.0);
    let pairs: Vec<(usize, usize)> = (0..6)
        .flat_map(|i| (i + 1..6).map(move |j| (i, j)))
        .collect();
    let weights: Vec<f64> = pairs
        .iter()
        .map(|&(i, j)| if i == 3 || j == 3 { 0.0 } else { 2.5 })
        .collect();
    let mut problem = rig.problem(HandEyeMethod::Kanatani);
    let unweighted = calibrate_hand_eye(&problem).unwrap();
    problem.weights = Some(&weights);
    let weighted = calibrate_hand_eye(&problem).unwrap();
    let (qx, tx) = rig.x;
    assert!(rotation_error(&unweighted.x, &qx) > 1e-3);
    assert!(difference(&weighted.x, &qx.to_matrix(), &tx) < 1e-12);
    assert_eq!(weighted.motions_used, 10);
    // The residuals are reported for every motion, the bad ones too.
    let bad = pairs.iter().position(|&(i, j)| i == 3 || j == 3).unwrap();
    assert!(weighted.residuals.rotation[bad] > 1e-3);
}

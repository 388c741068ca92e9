//! Poses of essential matrices against cv2.recoverPose (opencv-python-headless 5.1.0.95), and
//! the unresolved pairs.

use super::*;
use crate::geometry::essential::{EssentialError, EssentialOptions, essential_from_motion};
use crate::geometry::testing::{matrix, random_rotation, random_unit, rng};
use nalgebra::{Matrix3, Vector3};

/// The scenes of the fixture: (label, E, points0, points1, R, t, n of recoverPose).
type Scene = (
    String,
    Matrix3<f64>,
    Vec<[f64; 2]>,
    Vec<[f64; 2]>,
    Matrix3<f64>,
    Vector3<f64>,
    u64,
);

fn scenes(f: &Value) -> Vec<Scene> {
    f["essential"]["scenes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            let points = |k: &str| -> Vec<[f64; 2]> {
                s[k].as_array()
                    .unwrap()
                    .iter()
                    .map(|p| numbers(p).try_into().unwrap())
                    .collect()
            };
            let rp = &s["recover_pose"];
            let t = numbers(&rp["translation"]);
            (
                s["label"].as_str().unwrap().to_owned(),
                matrix(&s["essential_opencv"]),
                points("points0"),
                points("points1"),
                matrix(&rp["rotation"]),
                Vector3::new(t[0], t[1], t[2]),
                rp["points_in_front"].as_u64().unwrap(),
            )
        })
        .collect()
}

#[test]
fn both_conventions_select_the_pose_recover_pose_selects() {
    let f = fixture();
    let scenes = scenes(&f);
    assert_eq!(scenes.len(), 30);
    let options = EssentialOptions::default();
    let mut worst = 0.0_f64;
    for (label, e, p0, p1, r_cv, t_cv, n_cv) in &scenes {
        // OpenCV's E as it is, and Kanatani's G = Eᵀ of the same views
        for (convention, m) in [
            (EssentialConvention::OpenCv, *e),
            (EssentialConvention::Kanatani, e.transpose()),
        ] {
            let got = resolve_essential(7, &m, p0, p1, convention, &options).unwrap();
            let Resolution::Pose {
                rotation,
                translation,
                points_in_front,
            } = got
            else {
                panic!("{label} {convention:?}: {got:?}");
            };
            let t = Vector3::from(translation);
            let dr = (rotation.to_matrix() - r_cv).amax();
            let dt = (t - t_cv).amax();
            assert!(
                dr < 1e-12 && dt < 1e-12,
                "{label} {convention:?}: {dr:e} {dt:e}"
            );
            assert!((t.norm() - 1.0).abs() < 1e-15);
            worst = worst.max(dr).max(dt);
            // recoverPose counts by triangulated depths, the service by least-squares depths:
            // the same points where the correspondences fit the matrix (exact matrices); with a
            // noisy matrix the two depths of a point differ and so may the counts
            if label.contains("noisy matrix") {
                assert!(points_in_front > 0 && *n_cv > 0);
            } else {
                assert_eq!(points_in_front as u64, *n_cv, "{label} {convention:?}");
            }
        }
    }
    assert!(worst > 0.0, "a real comparison, not the same numbers");
}

#[test]
fn essential_estimates_evaluate_as_glue_factory_evaluates_recover_pose() {
    let f = fixture();
    let scenes = scenes(&f);
    let matrices: Vec<Matrix3<f64>> = scenes.iter().map(|s| s.1).collect();
    let correspondences: Vec<PointLists<'_>> =
        scenes.iter().map(|s| (&s.2[..], &s.3[..])).collect();
    let estimates = estimates_from_essential(
        &matrices,
        &correspondences,
        EssentialConvention::OpenCv,
        &EssentialOptions::default(),
    )
    .unwrap();
    assert!(estimates.unresolved().is_empty());
    let refs = f["essential"]["scenes"].as_array().unwrap();
    let q_gt: Vec<UnitQuat> = refs
        .iter()
        .map(|s| {
            UnitQuat::from_wxyz(numbers(&s["reference"]["quaternion"]).try_into().unwrap()).unwrap()
        })
        .collect();
    let t_gt: Vec<[f64; 3]> = refs
        .iter()
        .map(|s| numbers(&s["reference"]["translation"]).try_into().unwrap())
        .collect();
    let got = evaluate_relative_poses(
        Estimate::Essential(&estimates),
        poses(PoseSide::Reference, &q_gt, &t_gt),
        &[],
        &RelativePoseOptions::degrees(),
    )
    .unwrap();
    // Our errors are the exact errors of recoverPose's poses (ours agree with them to 1e-12);
    // glue-factory's arccos turns the exact scenes' ~1e-14° into 0 or ~1e-6°, so it is met
    // within its own distance from the exact values.
    let mut arccos = [0.0_f64; 2];
    let mut arccos_sum = 0.0;
    for (k, s) in refs.iter().enumerate() {
        for (j, (name, got)) in [
            ("rotation_error", &got.rotation_error),
            ("translation_error", &got.translation_error),
        ]
        .into_iter()
        .enumerate()
        {
            let exact = s["exact"][name].as_f64().unwrap();
            let gf = s["glue_factory"][name].as_f64().unwrap();
            assert!(
                (got[k] - exact).abs() < 1e-10,
                "{k} {name}: {} vs exact {exact}",
                got[k]
            );
            assert!(
                (got[k] - gf).abs() < 1e-10 + (gf - exact).abs(),
                "{k} {name}: {} vs {gf}",
                got[k]
            );
            arccos[j] = arccos[j].max((gf - exact).abs());
            arccos_sum += (gf - exact).abs();
        }
    }
    assert!(
        arccos[0] > 1e-7,
        "glue-factory's arccos floor shows in the exact scenes"
    );
    // each error moves the AUC at τ by at most its change / (N τ)
    let auc_slack = 1e-10 + arccos_sum / (refs.len() as f64 * 5.0);
    let median_slack = 1e-10 + arccos[0].max(arccos[1]);
    assert_summary(
        "essential",
        &got.summary,
        &f["essential"]["summary"],
        auc_slack,
        median_slack,
    );
    assert_eq!(got.summary.accuracy, [1.0; 3]);
}

#[test]
fn unresolved_matrices_fail_with_their_reason_and_all_three_errors_infinite() {
    let mut rng = rng(41);
    let (h, r) = (random_unit(&mut rng), random_rotation(&mut rng));
    let g = essential_from_motion(&h, &r);
    // a point on the baseline, seen along h from both cameras: no parallax, no depth
    let on_baseline = [[h.x / h.z, h.y / h.z]];
    let along = r.transpose() * h;
    let on_baseline_prime = [[along.x / along.z, along.y / along.z]];
    let good = [[0.1, 0.2], [0.3, -0.1]];
    let mut nan_matrix = g;
    nan_matrix[(2, 1)] = f64::NAN;
    let matrices = [Matrix3::zeros(), g, g, nan_matrix];
    let empty: &[[f64; 2]] = &[];
    let correspondences: Vec<PointLists<'_>> = vec![
        (&good, &good),
        (empty, empty),
        (&on_baseline, &on_baseline_prime),
        (&good, &good),
    ];
    let estimates = estimates_from_essential(
        &matrices,
        &correspondences,
        EssentialConvention::Kanatani,
        &EssentialOptions::default(),
    )
    .unwrap();
    let want = [
        (0, UnresolvedReason::Matrix(EssentialError::ZeroMatrix)),
        (1, UnresolvedReason::NoCorrespondences),
        (2, UnresolvedReason::NoPointInFront),
        (
            3,
            UnresolvedReason::Matrix(EssentialError::NonFiniteEntry { row: 2, col: 1 }),
        ),
    ];
    assert_eq!(estimates.unresolved(), want);
    assert_eq!(
        want[2].1.to_string(),
        "no correspondence lies in front of both cameras for any candidate"
    );
    assert_eq!(
        want[0].1.to_string(),
        "the essential matrix cannot be resolved: matrix is the zero matrix, which has no decomposition"
    );
    let q = [UnitQuat::IDENTITY; 4];
    let t = [[1.0, 0.0, 0.0]; 4];
    let got = evaluate_relative_poses(
        Estimate::Essential(&estimates),
        poses(PoseSide::Reference, &q, &t),
        &[1],
        &RelativePoseOptions::degrees(),
    )
    .unwrap();
    assert_eq!(got.failed, 4);
    for (k, (_, reason)) in want.iter().enumerate() {
        assert_eq!(got.rotation_error[k], f64::INFINITY);
        assert_eq!(got.translation_error[k], f64::INFINITY);
        assert_eq!(got.error[k], f64::INFINITY);
        // listed too (pair 1), but the unresolved matrix is the reason given
        assert_eq!(got.reasons[k], (k, FailureReason::Unresolved(*reason)));
    }
    assert_eq!(got.summary.auc, [0.0; 3]);
    assert_eq!(got.summary.median.error, f64::INFINITY);
}

#[test]
fn a_matrix_of_either_sign_and_any_scale_gives_the_same_pose() {
    let mut rng = rng(42);
    let points = [[0.1, 0.2], [-0.3, 0.05], [0.2, -0.25], [0.0, 0.1]];
    for _ in 0..50 {
        let (r, t) = (random_rotation(&mut rng), random_unit(&mut rng));
        // points in front of both cameras: X₀ at depth 4, X₁ = R X₀ + t
        let x0: Vec<Vector3<f64>> = points
            .iter()
            .map(|p| Vector3::new(p[0], p[1], 1.0) * 4.0)
            .collect();
        let x1: Vec<Vector3<f64>> = x0.iter().map(|x| r * x + t).collect();
        if x1.iter().any(|x| x.z < 0.5) {
            continue;
        }
        let p0: Vec<[f64; 2]> = x0.iter().map(|x| [x.x / x.z, x.y / x.z]).collect();
        let p1: Vec<[f64; 2]> = x1.iter().map(|x| [x.x / x.z, x.y / x.z]).collect();
        let e = t.cross_matrix() * r; // OpenCV's E = [t]× R
        for factor in [1.0, -3.0, 1e-3] {
            let got = resolve_essential(
                0,
                &(e * factor),
                &p0,
                &p1,
                EssentialConvention::OpenCv,
                &EssentialOptions::default(),
            )
            .unwrap();
            let Resolution::Pose {
                rotation,
                translation,
                points_in_front,
            } = got
            else {
                panic!("{got:?}");
            };
            assert!((rotation.to_matrix() - r).amax() < 1e-12);
            assert!((Vector3::from(translation) - t).amax() < 1e-12);
            assert_eq!(points_in_front, 4);
        }
    }
}

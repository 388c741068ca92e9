//! Interpolated association: scipy's Slerp and numpy's linear interpolation on a smooth motion
//! sampled at shifted stamps, fr2/desk (whose ground truth repeats a stamp), and the rules.

use super::{Worst, f, fixture, indices, quat_xyzw, read, vector};
use crate::geometry::distance::{Metric, geodesic_distance};
use crate::geometry::rotation::UnitQuat;
use crate::geometry::trajectory::interpolation::{interpolate_at, slerp};
use crate::geometry::trajectory::{
    AlignmentMethod, ApeOptions, AssociationMethod, ErrorRelation, InterpolationOptions,
    ParseOptions, ProtocolError, ProtocolOption, Role, Trajectory, TrajectoryFormat,
    evaluate_ape_by, evaluate_rpe_by, interpolate,
};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Agreement with scipy's interpolated poses: both interpolate the same doubles by the same
/// formulas in double precision (scipy composes R₀ with exp(u·rotvec), as here), so they
/// differ by a few ulps of the unit components: 1e-14 absolute.
const POSE_ATOL: f64 = 1e-14;

/// Agreement of the APE statistics with numpy's over the interpolated pairs (the issue's
/// bound; the sums agree to ~1e-15 relative).
const STATS_RTOL: f64 = 1e-9;

fn tum(path: &str) -> Trajectory {
    read(path, TrajectoryFormat::Tum, &ParseOptions::default())
}

fn ape_options(alignment: AlignmentMethod) -> ApeOptions {
    let mut options = ApeOptions {
        errors: vec![
            ErrorRelation::Translation,
            ErrorRelation::Rotation(Metric::Geodesic),
        ],
        ..Default::default()
    };
    options.alignment.method = alignment;
    options
}

fn check_statistics(
    at: &str,
    ours: &crate::geometry::trajectory::Statistics,
    theirs: &serde_json::Value,
    worst: &mut Worst,
) {
    for (key, value) in [
        ("rmse", ours.rmse),
        ("mean", ours.mean),
        ("median", ours.median),
        ("std", ours.std),
        ("min", ours.min),
        ("max", ours.max),
        ("sse", ours.sse),
    ] {
        worst.check(|| format!("{at} {key}"), value, f(&theirs[key]), STATS_RTOL);
    }
}

#[test]
fn a_smooth_motion_sampled_at_shifted_stamps_interpolates_as_scipys_slerp() {
    let data = &fixture()["interpolation"];
    let reference = tum(&format!(
        "trajectories/{}",
        data["reference"].as_str().unwrap()
    ));
    let estimate = tum(&format!(
        "trajectories/{}",
        data["estimate"].as_str().unwrap()
    ));
    let mut worst = Worst::default();
    for case in data["cases"].as_array().unwrap() {
        let options = InterpolationOptions {
            max_gap: f(&case["max_gap"]),
            offset: f(&case["offset"]),
        };
        let at = format!("max_gap {} offset {}", options.max_gap, options.offset);
        let ours = interpolate(&reference, &estimate, &options).unwrap();
        assert_eq!(ours.reference, indices(&case["kept"]), "{at}");
        if let Some(positions) = case["positions"].as_array() {
            let quats = case["quaternions_xyzw"].as_array().unwrap();
            for (k, (p, q)) in positions.iter().zip(quats).enumerate() {
                let dp = (ours.positions[k] - vector(p)).amax();
                let dq = geodesic_distance(&ours.orientations[k], &quat_xyzw(q));
                assert!(
                    dp <= POSE_ATOL && dq <= POSE_ATOL,
                    "{at} pose {k}: {dp:e} {dq:e}"
                );
            }
        }
        // APE of the interpolated estimate against the reference: the interpolation error of
        // the smooth motion, as numpy computes it from scipy's poses.
        let ape = evaluate_ape_by(
            &reference,
            &estimate,
            &AssociationMethod::Interpolate(options),
            &ape_options(AlignmentMethod::None),
        )
        .unwrap();
        check_statistics(
            &format!("{at} translation"),
            &ape.errors[0].statistics,
            &case["translation"],
            &mut worst,
        );
        check_statistics(
            &format!("{at} geodesic"),
            &ape.errors[1].statistics,
            &case["geodesic"],
            &mut worst,
        );
        assert_eq!(ape.association.matched, ours.reference.len());
        assert_eq!(ape.association.reference_poses, reference.len());
        // With the clocks in step and no interpolation over the 0.4 s gap, at the level of the
        // interpolation error: h²/8 · |p″| ≈ (0.04 s)² / 8 · 1.3 m/s² ≈ 3e-4 m.
        if options.max_gap <= 0.1 && options.offset == 0.05 {
            let max = ape.errors[0].statistics.max;
            assert!(max < 1e-3, "{at}: {max}");
        }
        let stamps = reference.timestamps().unwrap();
        assert_eq!(
            ape.timestamps.unwrap(),
            ours.reference
                .iter()
                .map(|&i| stamps[i])
                .collect::<Vec<_>>()
        );
    }
    eprintln!(
        "interpolated APE statistics vs numpy/scipy: worst relative deviation {:.1e} at {}",
        worst.deviation, worst.at
    );
}

#[test]
fn the_gap_the_offset_and_an_equal_stamp_decide_which_reference_poses_are_kept() {
    let data = &fixture()["interpolation"];
    let reference = tum(&format!(
        "trajectories/{}",
        data["reference"].as_str().unwrap()
    ));
    let estimate = tum(&format!(
        "trajectories/{}",
        data["estimate"].as_str().unwrap()
    ));
    let kept = |max_gap, offset| {
        interpolate(
            &reference,
            &estimate,
            &InterpolationOptions { max_gap, offset },
        )
        .unwrap()
        .reference
    };
    // The 0.4 s gap of the estimate drops the reference poses in it unless max_gap covers it.
    let (narrow, wide) = (kept(0.1, 0.05), kept(0.5, 0.05));
    assert!(
        wide.len() >= narrow.len() + 14,
        "{} vs {}",
        wide.len(),
        narrow.len()
    );
    assert!(narrow.iter().all(|i| wide.contains(i)));
    // Without the offset the estimate's clock is 0.05 s early: its poses are those of other
    // instants, an error of the motion over 0.05 s (~0.05 m) instead of the interpolation's.
    let mean_error = |offset| {
        let association = AssociationMethod::Interpolate(InterpolationOptions {
            max_gap: 0.1,
            offset,
        });
        let options = ape_options(AlignmentMethod::None);
        let ape = evaluate_ape_by(&reference, &estimate, &association, &options).unwrap();
        ape.errors[0].statistics.mean
    };
    let (off, on) = (mean_error(0.0), mean_error(0.05));
    assert!(off > 50.0 * on, "{off} vs {on}");
    assert_ne!(kept(0.1, 0.0), narrow);
    // The estimate stamp placed on a reference stamp (after the offset) gives that pose exactly.
    let shifted: Vec<f64> = estimate
        .timestamps()
        .unwrap()
        .iter()
        .map(|t| t + 0.05)
        .collect();
    let i = narrow
        .iter()
        .position(|&i| shifted.contains(&reference.timestamps().unwrap()[i]))
        .expect("a reference stamp on an estimate stamp");
    let j = shifted
        .iter()
        .position(|s| *s == reference.timestamps().unwrap()[narrow[i]])
        .unwrap();
    let out = interpolate(
        &reference,
        &estimate,
        &InterpolationOptions {
            max_gap: 0.1,
            offset: 0.05,
        },
    )
    .unwrap();
    assert_eq!(out.positions[i], estimate.positions()[j]);
    assert_eq!(out.orientations[i], estimate.orientations()[j]);
}

#[test]
fn fr2_desk_with_its_repeated_ground_truth_stamp_evaluates_interpolated_as_numpy_and_scipy() {
    let data = &fixture()["fr2_desk_interpolated"];
    let reference = tum("tum/fr2_desk_groundtruth.txt");
    let estimate = tum("tum/fr2_desk_ORB.txt");
    let stamps = reference.timestamps().unwrap();
    assert!(
        stamps.windows(2).any(|w| w[0] == w[1]),
        "fr2/desk repeats a stamp"
    );
    let association = AssociationMethod::Interpolate(InterpolationOptions {
        max_gap: f(&data["max_gap"]),
        offset: f(&data["offset"]),
    });
    let ape = evaluate_ape_by(
        &reference,
        &estimate,
        &association,
        &ape_options(AlignmentMethod::Se3),
    )
    .unwrap();
    assert_eq!(
        ape.association.matched,
        data["matched"].as_u64().unwrap() as usize
    );
    assert_eq!(ape.association.reference_poses, 20957);
    assert_eq!(ape.association.estimate_poses, 2893);
    let mut worst = Worst::default();
    check_statistics(
        "fr2/desk translation",
        &ape.errors[0].statistics,
        &data["translation"],
        &mut worst,
    );
    check_statistics(
        "fr2/desk geodesic",
        &ape.errors[1].statistics,
        &data["geodesic"],
        &mut worst,
    );
    let kept = interpolate(&reference, &estimate, &InterpolationOptions::default())
        .unwrap()
        .reference;
    assert_eq!(kept[..5], indices(&data["first_kept"])[..]);
    assert_eq!(kept[kept.len() - 5..], indices(&data["last_kept"])[..]);
    // RPE runs on the same pairs.
    let rpe_options = crate::geometry::trajectory::RpeOptions {
        ape: ape_options(AlignmentMethod::Se3),
        ..Default::default()
    };
    let rpe = evaluate_rpe_by(&reference, &estimate, &association, &rpe_options).unwrap();
    assert_eq!(rpe.pairs.len(), ape.association.matched - 1);
    eprintln!(
        "fr2/desk interpolated APE vs numpy/scipy: worst relative deviation {:.1e} at {}",
        worst.deviation, worst.at
    );
}

fn timed(stamps: &[f64]) -> Trajectory {
    let n = stamps.len();
    Trajectory::new(
        Some(stamps.to_vec()),
        (0..n).map(|i| Vector3::new(i as f64, 0.0, 0.0)).collect(),
        vec![UnitQuat::IDENTITY; n],
    )
    .unwrap()
}

#[test]
fn estimate_stamps_that_do_not_increase_are_an_error_naming_the_index() {
    let reference = timed(&[0.0, 0.5, 1.0]);
    let estimate = timed(&[0.0, 0.2, 0.4, 0.4, 0.6]);
    let options = InterpolationOptions::default();
    assert_eq!(
        interpolate(&reference, &estimate, &options),
        Err(ProtocolError::EstimateStampNotIncreasing {
            index: 3,
            value: 0.4,
            previous: 0.4
        })
    );
    // The reference may repeat its stamps: they are query points.
    let repeated = timed(&[0.1, 0.3, 0.3, 0.5]);
    let wide = InterpolationOptions {
        max_gap: 0.5,
        offset: 0.0,
    };
    let out = interpolate(&repeated, &timed(&[0.0, 0.2, 0.4, 0.6]), &wide).unwrap();
    assert_eq!(out.reference, vec![0, 1, 2, 3]);
    assert_eq!(out.positions[1], out.positions[2]);
    // Bad options and missing stamps.
    let untimed = Trajectory::new(None, vec![Vector3::zeros()], vec![UnitQuat::IDENTITY]).unwrap();
    assert_eq!(
        interpolate(&untimed, &estimate, &options),
        Err(ProtocolError::MissingTimestamps {
            trajectory: Role::Reference
        })
    );
    assert_eq!(
        interpolate(&reference, &untimed, &options),
        Err(ProtocolError::MissingTimestamps {
            trajectory: Role::Estimate
        })
    );
    for (max_gap, offset, option) in [
        (-1.0, 0.0, ProtocolOption::MaxGap),
        (f64::NAN, 0.0, ProtocolOption::MaxGap),
        (0.1, f64::INFINITY, ProtocolOption::Offset),
    ] {
        assert!(matches!(
            interpolate(&reference, &estimate, &InterpolationOptions { max_gap, offset }),
            Err(ProtocolError::InvalidOption { option: o, .. }) if o == option
        ));
    }
    // Nothing to interpolate: every reference stamp beyond the estimate's.
    assert!(matches!(
        interpolate(&timed(&[5.0, 6.0]), &timed(&[0.0, 1.0]), &options),
        Err(ProtocolError::NoInterpolatedPoses {
            reference_poses: 2,
            estimate_poses: 2,
            ..
        })
    ));
}

#[test]
fn query_stamps_in_any_order_get_the_pose_of_a_search_from_scratch() {
    let mut rng = ChaCha8Rng::seed_from_u64(439);
    let stamps: Vec<f64> = (0..50)
        .scan(0.0, |t, _| {
            *t += rng.random_range(0.01..0.2);
            Some(*t)
        })
        .collect();
    let positions: Vec<Vector3<f64>> = (0..50)
        .map(|i| Vector3::new(i as f64, (i * i) as f64, 0.0))
        .collect();
    let orientations: Vec<UnitQuat> = (0..50)
        .map(|i| UnitQuat::from_axis_angle(&Vector3::x(), 0.1 * i as f64).unwrap())
        .collect();
    let queries: Vec<f64> = (0..400)
        .map(|_| {
            if rng.random_range(0..5) == 0 {
                stamps[rng.random_range(0..50)]
            } else {
                rng.random_range(-0.5..11.0)
            }
        })
        .collect();
    let all = interpolate_at(&queries, &stamps, &positions, &orientations, 0.15);
    // Each query alone: a fresh walk.
    let mut expected = vec![];
    for (i, q) in queries.iter().enumerate() {
        let one = interpolate_at(&[*q], &stamps, &positions, &orientations, 0.15);
        if let (Some(p), Some(o)) = (one.positions.first(), one.orientations.first()) {
            expected.push((i, *p, *o));
        }
    }
    assert_eq!(
        all.reference,
        expected.iter().map(|e| e.0).collect::<Vec<_>>()
    );
    for (k, (_, p, o)) in expected.iter().enumerate() {
        assert_eq!((all.positions[k], all.orientations[k]), (*p, *o));
    }
    assert!(all.reference.len() > 100 && all.reference.len() < 400);
}

#[test]
fn slerp_is_exact_at_its_ends_takes_the_shorter_arc_and_keeps_tiny_angles() {
    let mut rng = ChaCha8Rng::seed_from_u64(512);
    for _ in 0..200 {
        let q0 = crate::geometry::testing::random_quat(&mut rng);
        let axis = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let angle = 10f64.powf(rng.random_range(-12.0..0.4));
        let step = UnitQuat::from_axis_angle(&axis, angle).unwrap();
        // q1 with a random sign: the same rotation, the shorter arc either way.
        let q1 = q0.compose(&step);
        let q1 = if rng.random_range(0..2) == 0 {
            q1
        } else {
            UnitQuat::from_wxyz(q1.wxyz().map(|c| -c)).unwrap()
        };
        assert_eq!(slerp(&q0, &q1, 0.0), q0);
        assert!(geodesic_distance(&slerp(&q0, &q1, 1.0), &q1) <= 2e-15);
        let u = rng.random_range(0.0..1.0);
        let mid = slerp(&q0, &q1, u);
        // The angle from q0 is u·angle and to q1 (1 − u)·angle, to 1e-9 relative above the
        // round-off of the unit components themselves (a few ulps, 2e-15 rad).
        let (a, b) = (geodesic_distance(&q0, &mid), geodesic_distance(&mid, &q1));
        assert!(
            (a - u * angle).abs() <= 1e-9 * angle + 2e-15,
            "{angle} {u}: {a}"
        );
        assert!(
            (b - (1.0 - u) * angle).abs() <= 1e-9 * angle + 2e-15,
            "{angle} {u}: {b}"
        );
    }
}

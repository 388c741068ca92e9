//! KITTI odometry segments: kitti-odom-eval's values (angles from mpmath) on the synthetic
//! 3 km run, and invariants.

use super::{Worst, f, fixture, floats, indices, read};
use crate::geometry::distance::Metric;
use crate::geometry::rotation::UnitQuat;
use crate::geometry::trajectory::segments::{last_frame, path_lengths};
use crate::geometry::trajectory::{
    AlignmentMethod, AlignmentOptions, ParseOptions, ProtocolError, ProtocolOption, SegmentOptions,
    Trajectory, TrajectoryError, TrajectoryFormat, evaluate_segments,
};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Agreement with the accurate reference, per segment: the inputs are the same doubles and
/// both sides compute in double precision from them (the reference in mpmath), so the
/// differences are round-off of the relative motions over ≤ 1000 frames, ~1e-13 relative;
/// 1e-9 is the bound.
const SEGMENT_RTOL: f64 = 1e-9;

fn kitti(name: &str) -> Trajectory {
    read(
        &format!("trajectories/{name}"),
        TrajectoryFormat::Kitti,
        &ParseOptions {
            orthonormalize: true,
        },
    )
}

fn alignment_of(name: &str) -> AlignmentOptions {
    AlignmentOptions {
        method: match name {
            "none" => AlignmentMethod::None,
            "sim3" => AlignmentMethod::Sim3,
            other => panic!("{other}"),
        },
        ..Default::default()
    }
}

#[test]
fn the_synthetic_kitti_run_gives_kitti_odom_evals_segments_with_exact_angles() {
    let data = &fixture()["segments"];
    let reference = kitti(data["reference"].as_str().unwrap());
    for case in data["cases"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let estimate = kitti(case["estimate"].as_str().unwrap());
        let seg = &case["segments"];
        let with_frobenius = seg.get("frobenius").is_some();
        let options = SegmentOptions {
            alignment: alignment_of(case["alignment"].as_str().unwrap()),
            rotation_metrics: if with_frobenius {
                vec![Metric::Geodesic, Metric::Frobenius]
            } else {
                vec![Metric::Geodesic]
            },
            lengths: floats(&case["lengths"]),
            step: case["step"].as_u64().unwrap() as usize,
            ..Default::default()
        };
        let r = evaluate_segments(&reference, &estimate, &options).unwrap();
        let s = &r.segments;
        assert_eq!(s.first, indices(&seg["first"]), "{name}");
        assert_eq!(s.last, indices(&seg["last"]), "{name}");
        assert_eq!(s.length, floats(&seg["length"]), "{name}");
        assert_eq!(s.first.len(), case["count"].as_u64().unwrap() as usize);
        let mut worst = Worst::default();
        let series = [
            ("translation", &s.translation),
            ("geodesic", &s.rotation[0].values),
        ];
        let frobenius = s.rotation.get(1).map(|r| ("frobenius", &r.values));
        for (key, ours) in series.into_iter().chain(frobenius) {
            for (k, (a, b)) in ours.iter().zip(floats(&seg[key])).enumerate() {
                worst.check(|| format!("{name}: {key}[{k}]"), *a, b, SEGMENT_RTOL);
            }
        }
        // How far the devkit's arccos is from the accurate angles (the fixture's own figure
        // where it has no per-segment devkit angles).
        let devkit = match seg.get("geodesic_devkit") {
            Some(arccos) => s.rotation[0]
                .values
                .iter()
                .zip(floats(arccos))
                .map(|(a, b)| (a - b).abs() / b)
                .fold(0.0, f64::max),
            None => f(&case["devkit_geodesic_worst_relative_deviation"]),
        };
        for (k, (ours, theirs)) in r
            .by_length
            .iter()
            .zip(case["by_length"].as_array().unwrap())
            .enumerate()
        {
            assert_eq!(ours.length, f(&theirs["length"]));
            assert_eq!(
                ours.count,
                theirs["count"].as_u64().unwrap() as usize,
                "{name} {k}"
            );
            match (ours.translation, theirs["translation"].as_f64()) {
                (Some(a), Some(b)) => {
                    worst.check(|| format!("{name}: by_length[{k}]"), a, b, SEGMENT_RTOL)
                }
                (None, None) => {}
                other => panic!("{name}: by_length[{k}]: {other:?}"),
            }
            if let (Some(a), Some(b)) = (ours.rotation[0], theirs["geodesic"].as_f64()) {
                worst.check(
                    || format!("{name}: by_length[{k}] geodesic"),
                    a,
                    b,
                    SEGMENT_RTOL,
                );
            }
        }
        worst.check(
            || format!("{name}: t_rel"),
            r.translation_percent,
            f(&case["translation_percent"]),
            SEGMENT_RTOL,
        );
        worst.check(
            || format!("{name}: t_rel (devkit)"),
            r.translation_percent,
            f(&case["translation_percent_devkit"]),
            SEGMENT_RTOL,
        );
        worst.check(
            || format!("{name}: r_rel"),
            r.rotation_deg_per_100m,
            f(&case["rotation_deg_per_100m"]),
            SEGMENT_RTOL,
        );
        worst.check(
            || format!("{name}: path"),
            r.path_length,
            f(&case["path_length"]),
            1e-12,
        );
        if let Some(fit) = case["alignment_fit"].as_object() {
            let a = r.alignment.unwrap();
            worst.check(
                || format!("{name}: scale"),
                a.scale,
                f(&fit["scale"]),
                1e-12,
            );
        }
        eprintln!(
            "{name}: {} segments, t_rel {:.6} %, r_rel {:.6} deg/100 m; worst relative deviation \
             {:.1e} at {}; the devkit's arccos angles deviate by up to {devkit:.1e}",
            s.first.len(),
            r.translation_percent,
            r.rotation_deg_per_100m,
            worst.deviation,
            worst.at
        );
    }
}

/// A straight 1 m-a-frame path of `n` poses (reference) and a copy (estimate).
fn straight(n: usize) -> Trajectory {
    Trajectory::new(
        None,
        (0..n).map(|i| Vector3::new(i as f64, 0.0, 0.0)).collect(),
        vec![UnitQuat::IDENTITY; n],
    )
    .unwrap()
}

#[test]
fn a_trajectory_shorter_than_the_shortest_length_is_an_error_naming_it() {
    // 90 poses 1 m apart: 89 m of path, every default length longer.
    let short = straight(90);
    let e = evaluate_segments(&short, &short, &SegmentOptions::default()).unwrap_err();
    assert_eq!(
        e,
        ProtocolError::NoSegments {
            shortest: 100.0,
            path_length: 89.0,
            poses: 90
        }
    );
    let t = straight(150);
    assert!(e.to_string().contains("shortest segment length 100"), "{e}");
    // Exactly the length is not enough either (d_e > d_s + L is strict), a bit more is.
    let options = |lengths: Vec<f64>| SegmentOptions {
        lengths,
        ..Default::default()
    };
    assert!(matches!(
        evaluate_segments(&t, &t, &options(vec![400.0, 149.0])),
        Err(ProtocolError::NoSegments {
            shortest: 149.0,
            ..
        })
    ));
    let r = evaluate_segments(&t, &t, &options(vec![148.5])).unwrap();
    assert_eq!(
        (r.segments.first.clone(), r.segments.last.clone()),
        (vec![0], vec![149])
    );
}

#[test]
fn bad_segment_options_name_the_option() {
    let t = straight(300);
    let with = |f: &dyn Fn(&mut SegmentOptions)| {
        let mut o = SegmentOptions::default();
        f(&mut o);
        evaluate_segments(&t, &t, &o).unwrap_err()
    };
    assert_eq!(
        with(&|o| o.lengths.clear()),
        ProtocolError::NoSegmentLengths
    );
    assert_eq!(
        with(&|o| o.lengths = vec![100.0, -5.0]),
        ProtocolError::InvalidOption {
            option: ProtocolOption::Length { index: 1 },
            value: -5.0
        }
    );
    assert_eq!(
        with(&|o| o.step = 0),
        ProtocolError::InvalidOption {
            option: ProtocolOption::Step,
            value: 0.0
        }
    );
    assert_eq!(
        with(&|o| o.rotation_metrics = vec![Metric::Geodesic, Metric::Euler]),
        ProtocolError::Evaluation(TrajectoryError::MissingEulerSequence { index: 1 })
    );
}

#[test]
fn the_last_frame_is_the_devkits_linear_scan_on_paths_with_repeated_lengths() {
    let mut rng = ChaCha8Rng::seed_from_u64(531);
    for _ in 0..300 {
        let n = rng.random_range(1..60);
        let positions: Vec<Vector3<f64>> = (0..n)
            .scan(0.0, |x, _| {
                // Steps of 0, 0.5 or 1 m: standing still and exact ties are common.
                *x += rng.random_range(0..3) as f64 * 0.5;
                Some(Vector3::new(*x, 0.0, 0.0))
            })
            .collect();
        let d = path_lengths(&positions);
        for first in 0..n {
            let length = rng.random_range(0..8) as f64 * 0.5;
            // [kitti-odom-eval last_frame_from_segment_length], literally.
            let scan = (first..n).find(|&i| d[i] > d[first] + length);
            assert_eq!(
                last_frame(&d, first, length),
                scan,
                "{d:?} {first} {length}"
            );
        }
    }
}

/// A winding 2 km run (reference) with a random walk of orientations.
fn winding(rng: &mut ChaCha8Rng, n: usize) -> Trajectory {
    let (mut p, mut heading) = (Vector3::zeros(), 0.0f64);
    let (mut positions, mut orientations) = (vec![], vec![]);
    for _ in 0..n {
        heading += rng.random_range(-0.05..0.05);
        p += Vector3::new(heading.cos(), heading.sin(), rng.random_range(-0.02..0.02)) * 2.0;
        positions.push(p);
        orientations
            .push(UnitQuat::from_axis_angle(&Vector3::new(0.1, 0.2, 1.0), heading).unwrap());
    }
    Trajectory::new(None, positions, orientations).unwrap()
}

#[test]
fn segments_are_unchanged_by_a_rigid_motion_of_the_estimate_and_scaled_back_by_sim3() {
    let mut rng = ChaCha8Rng::seed_from_u64(516);
    let reference = winding(&mut rng, 1000);
    // The estimate: the reference with noise, seen from another frame, 0.9 of the size.
    let g = UnitQuat::from_axis_angle(&Vector3::new(1.0, -2.0, 0.5), 0.7).unwrap();
    let shift = Vector3::new(10.0, 5.0, -3.0);
    let noisy: Vec<(Vector3<f64>, UnitQuat)> = reference
        .positions()
        .iter()
        .zip(reference.orientations())
        .map(|(p, q)| {
            let dq = UnitQuat::from_rotation_vector(&Vector3::new(
                rng.random_range(-1e-3..1e-3),
                rng.random_range(-1e-3..1e-3),
                rng.random_range(-1e-3..1e-3),
            ))
            .unwrap();
            (
                p + Vector3::new(rng.random_range(-0.1..0.1), 0.0, 0.0),
                dq.compose(q),
            )
        })
        .collect();
    let estimate = |frame: &UnitQuat, shift: Vector3<f64>, scale: f64| {
        Trajectory::new(
            None,
            noisy
                .iter()
                .map(|(p, _)| frame.rotate(p) * scale + shift)
                .collect(),
            noisy.iter().map(|(_, q)| frame.compose(q)).collect(),
        )
        .unwrap()
    };
    let options = |method| SegmentOptions {
        alignment: AlignmentOptions {
            method,
            ..Default::default()
        },
        rotation_metrics: vec![Metric::Geodesic, Metric::QuaternionAngle, Metric::Frobenius],
        ..Default::default()
    };
    let unmoved = estimate(&UnitQuat::IDENTITY, Vector3::zeros(), 1.0);
    let plain = evaluate_segments(&reference, &unmoved, &options(AlignmentMethod::None)).unwrap();
    let cases = [
        (estimate(&g, shift, 1.0), AlignmentMethod::None),
        (estimate(&g, shift, 1.0), AlignmentMethod::Se3),
        (estimate(&g, shift, 1.0), AlignmentMethod::PosYaw),
        (estimate(&g, shift, 0.9), AlignmentMethod::Sim3),
    ];
    for (moved, method) in cases {
        let r = evaluate_segments(&reference, &moved, &options(method)).unwrap();
        // Sim3 fits a scale to the noisy copy: the same fit on the unmoved copy is the reference.
        let plain = match method {
            AlignmentMethod::Sim3 => {
                evaluate_segments(&reference, &unmoved, &options(method)).unwrap()
            }
            _ => plain.clone(),
        };
        assert_eq!(r.segments.first, plain.segments.first);
        assert_eq!(r.segments.last, plain.segments.last);
        for (a, b) in r
            .segments
            .translation
            .iter()
            .zip(&plain.segments.translation)
        {
            assert!((a - b).abs() <= 1e-9 * b + 1e-12, "{method:?}: {a} vs {b}");
        }
        for (ra, rb) in r.segments.rotation.iter().zip(&plain.segments.rotation) {
            for (a, b) in ra.values.iter().zip(&rb.values) {
                assert!(
                    (a - b).abs() <= 1e-9 * b + 1e-15,
                    "{method:?} {:?}: {a} vs {b}",
                    ra.metric
                );
            }
        }
    }
    // Φ3 is half the geodesic angle for every segment [Huynh09 eq 34].
    for (g, h) in plain.segments.rotation[0]
        .values
        .iter()
        .zip(&plain.segments.rotation[1].values)
    {
        assert!((g - 2.0 * h).abs() <= 1e-15 * g);
    }
    assert!(plain.translation_percent > 0.0 && plain.rotation_deg_per_100m > 0.0);
}

#[test]
fn tiny_rotation_drifts_keep_their_digits_where_the_devkits_arccos_loses_them() {
    // The estimate's orientations drift by ω = 1e-9 rad a frame about the world z axis
    // (R′ₖ = G(kω) Rₖ, positions equal): R(E) = R_eᵀ G(−(e − s)ω) R_e, whose angle is
    // exactly (e − s)ω, 1e-7 to 1e-6 rad over these segments.
    let omega = 1e-9;
    let mut rng = ChaCha8Rng::seed_from_u64(144);
    let reference = winding(&mut rng, 600);
    let drifted: Vec<UnitQuat> = reference
        .orientations()
        .iter()
        .enumerate()
        .map(|(k, q)| {
            UnitQuat::from_axis_angle(&Vector3::z(), k as f64 * omega)
                .unwrap()
                .compose(q)
        })
        .collect();
    let estimate = Trajectory::new(None, reference.positions().to_vec(), drifted.clone()).unwrap();
    let r = evaluate_segments(&reference, &estimate, &SegmentOptions::default()).unwrap();
    let s = &r.segments;
    let (mut ours, mut arccos) = (0.0f64, 0.0f64);
    for k in 0..s.first.len() {
        let exact = (s.last[k] - s.first[k]) as f64 * omega / s.length[k];
        ours = ours.max((s.rotation[0].values[k] - exact).abs() / exact);
        // The devkit's formula on the same poses: arccos((tr R(E) − 1)/2) of the matrices.
        let (i, j) = (s.first[k], s.last[k]);
        let ra = drifted[i].to_matrix().transpose() * drifted[j].to_matrix();
        let rb = reference.orientations()[i].to_matrix().transpose()
            * reference.orientations()[j].to_matrix();
        let e = ra.transpose() * rb;
        let devkit = ((e.trace() - 1.0) * 0.5).clamp(-1.0, 1.0).acos() / s.length[k];
        arccos = arccos.max((devkit - exact).abs() / exact);
    }
    eprintln!(
        "1e-9 rad/frame drift: worst relative error {ours:.1e} (atan2 of chords), {arccos:.1e} (the devkit's arccos)"
    );
    assert!(ours < 1e-6, "{ours}");
    assert!(
        arccos > 1e-3,
        "the arccos was expected to lose digits here: {arccos}"
    );
}

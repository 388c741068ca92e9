//! Invariants over seeded random inputs, closed forms at tiny angles, failures, and the split
//! kernel.

use super::*;
use crate::geometry::distance::{Metric, euler_angle_distance, geodesic_distance};
use crate::geometry::euler::EulerSequence;
use crate::geometry::testing::{random_quat, random_unit, rng};
use nalgebra::Vector3;
use rand::Rng;
use std::f64::consts::{FRAC_PI_2, PI};

/// Estimated rotations and translations, reference rotations and translations.
type Pairs = (Vec<UnitQuat>, Vec<[f64; 3]>, Vec<UnitQuat>, Vec<[f64; 3]>);

/// `n` random pairs: rotations uniform, translations in uniform directions of random length.
fn random_pairs(seed: u64, n: usize) -> Pairs {
    let mut rng = rng(seed);
    let mut side = || {
        let q: Vec<UnitQuat> = (0..n).map(|_| random_quat(&mut rng)).collect();
        let t: Vec<[f64; 3]> = (0..n)
            .map(|_| (random_unit(&mut rng) * rng.random_range(0.01..10.0)).into())
            .collect();
        (q, t)
    };
    let (q, t) = side();
    let (q_gt, t_gt) = side();
    (q, t, q_gt, t_gt)
}

#[test]
fn a_split_kernel_fills_the_same_bits_as_one_call() {
    let (q, t, q_gt, t_gt) = random_pairs(1, 1000);
    let options = RelativePoseOptions::degrees();
    let whole = evaluate_relative_poses(
        Estimate::Poses(poses(PoseSide::Estimate, &q, &t)),
        poses(PoseSide::Reference, &q_gt, &t_gt),
        &[],
        &options,
    )
    .unwrap();
    for cut in [1, 333, 999] {
        let split = evaluate_relative_poses_with(
            Estimate::Poses(poses(PoseSide::Estimate, &q, &t)),
            poses(PoseSide::Reference, &q_gt, &t_gt),
            &[],
            &options,
            |kernel, out| {
                let (a, b) = out.split_at(cut).unwrap();
                kernel.fill(cut, b);
                kernel.fill(0, a);
            },
        )
        .unwrap();
        assert_eq!(split, whole, "cut at {cut}");
    }
    // a part past the end is left NaN rather than filled from elsewhere
    let kernel = PairKernel::new(
        poses(PoseSide::Estimate, &q, &t),
        poses(PoseSide::Reference, &q_gt, &t_gt),
        &options.pair,
    )
    .unwrap();
    let (mut r, mut tr, mut e) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    kernel.fill(999, PairErrorsMut::new(&mut r, &mut tr, &mut e).unwrap());
    assert!(r.iter().chain(&tr).chain(&e).all(|x| x.is_nan()));
    assert!(PairErrorsMut::new(&mut r, &mut tr, &mut [0.0; 3]).is_none());
}

/// glue-factory's `cal_error_auc` literally: sort, prepend 0, trapezoids up to τ.
fn sorted_trapezoid_auc(errors: &[f64], tau: f64) -> f64 {
    let mut e = errors.to_vec();
    e.sort_by(f64::total_cmp);
    let n = e.len() as f64;
    let mut points: Vec<(f64, f64)> = vec![(0.0, 0.0)];
    points.extend(
        e.iter()
            .enumerate()
            .filter(|(_, x)| **x < tau)
            .map(|(k, x)| (*x, (k + 1) as f64 / n)),
    );
    let last = points.last().unwrap().1;
    points.push((tau, last));
    points
        .windows(2)
        .map(|w| (w[1].0 - w[0].0) * (w[0].1 + w[1].1) / 2.0)
        .sum::<f64>()
        / tau
}

#[test]
fn the_auc_without_sorting_is_the_sorted_trapezoid_sum() {
    let mut rng = rng(2);
    for n in [1, 7, 1023, 1024, 1025, 100_000] {
        let errors: Vec<f64> = (0..n)
            .map(|k| match k % 50 {
                0 => f64::INFINITY,
                1 => 10.0, // exactly at a threshold
                2 => 0.0,
                _ => rng.random_range(0.0..30.0_f64).floor() * 0.25, // ties
            })
            .collect();
        let thresholds = [5.0, 10.0, 20.0, 0.3];
        let got = summarize(&errors, &errors, &errors, &thresholds).unwrap();
        for (k, tau) in thresholds.iter().enumerate() {
            let want = sorted_trapezoid_auc(&errors, *tau);
            assert!(
                (got.auc[k] - want).abs() < 1e-12,
                "n {n} τ {tau}: {} vs {want}",
                got.auc[k]
            );
            let below = errors.iter().filter(|e| *e < tau).count() as f64 / n as f64;
            assert_eq!(got.accuracy[k], below);
        }
        // the order of the errors does not matter
        let mut reversed = errors.clone();
        reversed.reverse();
        let again = summarize(&reversed, &reversed, &reversed, &thresholds).unwrap();
        for (a, b) in again.auc.iter().zip(&got.auc) {
            assert!((a - b).abs() < 1e-15);
        }
        assert_eq!(again.median, got.median);
    }
}

#[test]
fn tiny_errors_have_closed_forms() {
    let options = RelativePoseOptions::radians();
    for k in [6, 9, 12] {
        let theta = 10f64.powi(-k);
        // the rotation by θ against the identity: Φ6 = θ
        let q = [UnitQuat::from_axis_angle(&Vector3::new(1.0, 2.0, -0.5), theta).unwrap()];
        let q_gt = [UnitQuat::IDENTITY];
        // t = (3, 4, 12), t_gt = t + δ(4, −3, 0) (exact, ⟂ t): tan e = 5δ/13
        let delta = 2f64.powi(-(10 * k / 3 + 2));
        let t = [[3.0, 4.0, 12.0]];
        let t_gt = [[3.0 + 4.0 * delta, 4.0 - 3.0 * delta, 12.0]];
        let minus_t = [[-3.0, -4.0, -12.0]];
        let want_t = (5.0 * delta / 13.0).atan();
        for (sign, t, want) in [
            (TranslationSign::Folded, t, want_t),
            (TranslationSign::Signed, t, want_t),
            (TranslationSign::Folded, minus_t, want_t),
            (TranslationSign::Signed, minus_t, PI - want_t),
        ] {
            let mut options = options.clone();
            options.pair.translation_sign = sign;
            let got = evaluate_relative_poses(
                Estimate::Poses(poses(PoseSide::Estimate, &q, &t)),
                poses(PoseSide::Reference, &q_gt, &t_gt),
                &[],
                &options,
            )
            .unwrap();
            let rel = |g: f64, w: f64| ((g - w) / w).abs();
            assert!(rel(got.rotation_error[0], theta) < 1e-15, "θ {theta}");
            assert!(
                rel(got.translation_error[0], want) < 1e-15,
                "{sign:?} δ {delta}: {} vs {want}",
                got.translation_error[0]
            );
        }
    }
}

#[test]
fn the_folded_angle_is_the_signed_one_folded_and_the_error_their_maximum() {
    let (q, t, q_gt, t_gt) = random_pairs(3, 5000);
    let run = |sign| {
        let mut options = RelativePoseOptions::radians();
        options.pair.translation_sign = sign;
        evaluate_relative_poses(
            Estimate::Poses(poses(PoseSide::Estimate, &q, &t)),
            poses(PoseSide::Reference, &q_gt, &t_gt),
            &[],
            &options,
        )
        .unwrap()
    };
    let (folded, signed) = (run(TranslationSign::Folded), run(TranslationSign::Signed));
    for k in 0..q.len() {
        let (f, s) = (folded.translation_error[k], signed.translation_error[k]);
        assert!((0.0..=FRAC_PI_2).contains(&f) && (0.0..=PI).contains(&s));
        assert!((f - s.min(PI - s)).abs() < 4e-16, "{f} {s}");
        let v = |a: &[f64; 3]| Vector3::from(*a);
        let angle = v(&t[k]).angle(&v(&t_gt[k]));
        assert!(
            (s - angle).abs() < 1e-7,
            "nalgebra's acos-based angle, to its accuracy"
        );
        assert_eq!(folded.rotation_error[k], geodesic_distance(&q[k], &q_gt[k]));
        assert_eq!(folded.error[k], folded.rotation_error[k].max(f));
    }
}

#[test]
fn scaling_a_translation_by_a_power_of_two_changes_no_bit() {
    let (q, t, q_gt, t_gt) = random_pairs(4, 500);
    let run = |t: &[[f64; 3]], t_gt: &[[f64; 3]]| {
        evaluate_relative_poses(
            Estimate::Poses(poses(PoseSide::Estimate, &q, t)),
            poses(PoseSide::Reference, &q_gt, t_gt),
            &[],
            &RelativePoseOptions::radians(),
        )
        .unwrap()
        .translation_error
    };
    let base = run(&t, &t_gt);
    for e in [1000, -1000, 1020] {
        let s = 2f64.powi(e);
        let scaled: Vec<[f64; 3]> = t.iter().map(|v| v.map(|c| c * s)).collect();
        assert_eq!(run(&scaled, &t_gt), base, "2^{e}");
        assert_eq!(run(&t, &scaled), run(&t, &t), "2^{e}");
    }
}

#[test]
fn other_angle_metrics_are_huynhs() {
    let (q, t, q_gt, t_gt) = random_pairs(5, 300);
    let sequence: EulerSequence = "ZYX".parse().unwrap();
    let run = |metric| {
        let mut options = RelativePoseOptions::radians();
        options.pair.rotation_metric = metric;
        options.pair.combine = Combine::Rotation;
        evaluate_relative_poses(
            Estimate::Poses(poses(PoseSide::Estimate, &q, &t)),
            poses(PoseSide::Reference, &q_gt, &t_gt),
            &[],
            &options,
        )
        .unwrap()
    };
    let phi6 = run(RotationMetric::GEODESIC);
    let phi3 = run(RotationMetric::new(Metric::QuaternionAngle, None).unwrap());
    let phi1 = run(RotationMetric::new(Metric::Euler, Some(sequence)).unwrap());
    for k in 0..q.len() {
        assert_eq!(
            phi6.rotation_error[k],
            2.0 * phi3.rotation_error[k],
            "[Huynh09 eq 34]"
        );
        let want = euler_angle_distance(&q[k], &q_gt[k], &sequence);
        assert!((phi1.rotation_error[k] - want).abs() <= 4.0 * f64::EPSILON * want.max(1.0));
        assert_eq!(phi1.error[k], phi1.rotation_error[k], "combine: rotation");
    }
    assert_eq!(RotationMetric::default().metric(), Metric::Geodesic);
}

#[test]
fn listed_failures_keep_their_errors_and_a_zero_translation_fails() {
    let (q, mut t, q_gt, t_gt) = random_pairs(6, 10);
    t[4] = [0.0, -0.0, 0.0];
    let options = RelativePoseOptions::degrees();
    let run = |t: &[[f64; 3]], failed: &[usize]| {
        evaluate_relative_poses(
            Estimate::Poses(poses(PoseSide::Estimate, &q, t)),
            poses(PoseSide::Reference, &q_gt, &t_gt),
            failed,
            &options,
        )
        .unwrap()
    };
    let plain = run(&t, &[]);
    let listed = run(&t, &[7, 2, 7, 4]);
    assert_eq!(plain.failed, 1);
    assert_eq!(
        plain.reasons,
        [(4, FailureReason::ZeroEstimatedTranslation)]
    );
    assert_eq!(plain.translation_error[4], f64::INFINITY);
    assert!(plain.rotation_error[4].is_finite());
    assert_eq!(listed.failed, 3);
    assert_eq!(
        listed.reasons,
        [
            (2, FailureReason::Listed),
            (4, FailureReason::Listed),
            (7, FailureReason::Listed)
        ]
    );
    for k in 0..10 {
        assert_eq!(listed.rotation_error[k], plain.rotation_error[k]);
        assert_eq!(listed.translation_error[k], plain.translation_error[k]);
        let want = if [2, 4, 7].contains(&k) {
            f64::INFINITY
        } else {
            plain.error[k]
        };
        assert_eq!(listed.error[k], want);
    }
    // a failure is counted, never dropped: N stays 10
    let finite: Vec<f64> = listed
        .error
        .iter()
        .copied()
        .filter(|e| e.is_finite())
        .collect();
    let below = finite.iter().filter(|e| **e < 20.0).count() as f64;
    assert_eq!(listed.summary.accuracy[2], below / 10.0);
    assert_eq!(FailureReason::Listed.to_string(), "listed as failed");
    // with combine = rotation, the zero translation still fails the pair
    let mut rotation_only = options.clone();
    rotation_only.pair.combine = Combine::Rotation;
    let r = evaluate_relative_poses(
        Estimate::Poses(poses(PoseSide::Estimate, &q, &t)),
        poses(PoseSide::Reference, &q_gt, &t_gt),
        &[],
        &rotation_only,
    )
    .unwrap();
    assert_eq!(r.error[4], f64::INFINITY);
    assert_eq!(r.error[3], r.rotation_error[3]);
}

#[test]
fn short_reference_translations_are_ignored_when_asked() {
    let (q, t, q_gt, mut t_gt) = random_pairs(7, 6);
    t_gt[1] = [1e-3, 0.0, 0.0];
    t_gt[2] = [0.0; 3];
    let mut options = RelativePoseOptions::radians();
    options.pair.ignore_reference_translation_below = 1e-2;
    let got = evaluate_relative_poses(
        Estimate::Poses(poses(PoseSide::Estimate, &q, &t)),
        poses(PoseSide::Reference, &q_gt, &t_gt),
        &[],
        &options,
    )
    .unwrap();
    assert_eq!(&got.translation_error[1..3], [0.0, 0.0]);
    assert!(
        got.translation_error
            .iter()
            .enumerate()
            .all(|(k, e)| k == 1 || k == 2 || *e > 0.0)
    );
}

//! The spread, zero and heavy weights, one-axis sets, and widely spread sets.

use super::*;

#[test]
fn the_spread_is_the_weighted_mean_rms_and_max_of_the_per_pair_distances() {
    let mut rng = rng(17);
    let seq: EulerSequence = "ZYX".parse().unwrap();
    for _ in 0..30 {
        let center = random_quat(&mut rng);
        let set = cluster(&mut rng, &center, 9, 0.5);
        let mut weights = random_weights(&mut rng, 9);
        weights[4] = 0.0; // ignored by the max
        let got = spread(&set, Some(&weights), &center, &Metric::ALL, Some(&seq)).unwrap();
        let total: f64 = weights.iter().sum();
        for (s, metric) in got.iter().zip(Metric::ALL) {
            assert_eq!(s.metric, metric);
            let d: Vec<f64> = set
                .iter()
                .map(|q| match metric {
                    Metric::Euler => {
                        crate::geometry::distance::euler_angle_distance(&center, q, &seq)
                    }
                    Metric::QuaternionDifference => {
                        crate::geometry::distance::quaternion_difference(&center, q)
                    }
                    Metric::QuaternionAngle => {
                        crate::geometry::distance::quaternion_angle(&center, q)
                    }
                    Metric::QuaternionInner => {
                        crate::geometry::distance::quaternion_inner(&center, q)
                    }
                    Metric::Frobenius => (matrix(&center) - matrix(q)).norm(),
                    Metric::Geodesic => log_between(&center, q).norm(),
                })
                .collect();
            let mean = d.iter().zip(&weights).map(|(d, w)| d * w).sum::<f64>() / total;
            let rms = (d.iter().zip(&weights).map(|(d, w)| d * d * w).sum::<f64>() / total).sqrt();
            let max = d
                .iter()
                .zip(&weights)
                .filter(|(_, w)| **w > 0.0)
                .fold(0.0_f64, |m, (d, _)| m.max(*d));
            assert!((s.mean - mean).abs() <= 1e-14 * mean.max(1.0), "{metric:?}");
            assert!((s.rmse - rms).abs() <= 1e-14 * rms.max(1.0), "{metric:?}");
            assert!((s.max - max).abs() <= 1e-14 * max.max(1.0), "{metric:?}");
        }
        // The weighted rms about the Karcher mean is the square root of its objective per weight.
        let k = rotation_mean(&set, Some(&weights), MeanMethod::Geodesic).unwrap();
        let s = spread(&set, Some(&weights), &k.mean, &[Metric::Geodesic], None).unwrap();
        assert!((s[0].rmse - (k.objective / total).sqrt()).abs() < 1e-14);
    }
}

#[test]
fn the_spread_has_the_bits_of_the_pair_by_pair_sums() {
    // The distances come a block at a time from the batch kernels of `distance`, which do one
    // pair's operations: the spread is, bit for bit, the sums of the one-pair functions taken
    // rotation by rotation (sets of one block, of exactly one, and of several).
    use crate::geometry::distance::sine_cosine;
    use crate::geometry::euler::euler_distance;
    let mut rng = rng(18);
    let seq: EulerSequence = "ZYX".parse().unwrap();
    for n in [1, 9, 255, 256, 257, 700] {
        for weighted in [false, true] {
            let center = random_quat(&mut rng);
            let set = cluster(&mut rng, &center, n, 0.5);
            let weights = weighted.then(|| {
                let mut w = random_weights(&mut rng, n);
                if n > 1 {
                    w[n / 2] = 0.0;
                }
                w
            });
            let got = spread(&set, weights.as_deref(), &center, &Metric::ALL, Some(&seq)).unwrap();
            let max_w = weights
                .as_ref()
                .map_or(1.0, |w| w.iter().fold(0.0_f64, |m, &x| m.max(x)));
            for (s, metric) in got.iter().zip(Metric::ALL) {
                let (mut total, mut sum, mut sum2, mut max) = (0.0, 0.0, 0.0, 0.0_f64);
                for (i, q) in set.iter().enumerate() {
                    let wi = weights.as_ref().map_or(1.0, |w| w[i] / max_w);
                    let d = match metric {
                        Metric::Euler => euler_distance(&seq.angles(&center), &seq.angles(q)),
                        _ => {
                            let (sin, cos) = sine_cosine(center.wxyz_ref(), q.wxyz_ref());
                            metric.from_sine_cosine(sin, cos)
                        }
                    };
                    total += wi;
                    sum += wi * d;
                    sum2 += wi * d * d;
                    if wi > 0.0 {
                        max = max.max(d);
                    }
                }
                assert_eq!(s.mean.to_bits(), (sum / total).to_bits(), "{n} {metric:?}");
                assert_eq!(
                    s.rmse.to_bits(),
                    (sum2 / total).sqrt().to_bits(),
                    "{n} {metric:?}"
                );
                assert_eq!(s.max.to_bits(), max.to_bits(), "{n} {metric:?}");
            }
        }
    }
}

#[test]
fn a_zero_weight_rotation_changes_no_mean_and_no_spread() {
    let mut rng = rng(18);
    for trial in 0..20 {
        let set = random_cluster(&mut rng, 5, 0.3);
        let mut with_stray = set.clone();
        with_stray.insert(2, random_quat(&mut rng));
        let w: Vec<f64> = (0..6).map(|i| if i == 2 { 0.0 } else { 1.0 }).collect();
        for method in MeanMethod::ALL {
            let a = rotation_mean(&set, None, method).unwrap();
            let b = rotation_mean(&with_stray, Some(&w), method).unwrap();
            assert!(
                same_rotation_within(&a.mean, &b.mean, 1e-14),
                "{trial} {method:?}"
            );
            let sa = spread(&set, None, &a.mean, &[Metric::Geodesic], None).unwrap();
            let sb = spread(&with_stray, Some(&w), &a.mean, &[Metric::Geodesic], None).unwrap();
            assert!(
                (sa[0].max - sb[0].max).abs() < 1e-15 && (sa[0].rmse - sb[0].rmse).abs() < 1e-15
            );
        }
    }
}

#[test]
fn the_median_of_a_heavy_rotation_is_that_rotation_exactly() {
    let mut rng = rng(19);
    for _ in 0..30 {
        let set = random_cluster(&mut rng, 6, 0.3);
        let mut weights = vec![1.0; 6];
        weights[3] = 5.5; // more than the other five together: the subgradient condition holds
        for method in [MeanMethod::GeodesicMedian, MeanMethod::ChordalMedian] {
            let r = rotation_mean(&set, Some(&weights), method).unwrap();
            assert_eq!(r.mean, set[3], "{method:?}");
            assert!(r.unique && r.converged);
            let (g, _) = optimality(&set, Some(&weights), method, &r.mean);
            assert!(g < 0.0, "{method:?}: the condition holds strictly: {g}");
        }
    }
}

#[test]
fn means_of_rotations_about_one_axis_are_the_means_of_their_angles() {
    let mut rng = rng(20);
    for _ in 0..50 {
        let axis = random_axis(&mut rng);
        let angles: Vec<f64> = (0..7).map(|_| rng.random_range(-1.0..1.0)).collect();
        let set: Vec<UnitQuat> = angles
            .iter()
            .map(|&t| UnitQuat::from_axis_angle(&axis, t).unwrap())
            .collect();
        let mean = angles.iter().sum::<f64>() / 7.0;
        let mut sorted = angles.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[3];
        let r = rotation_mean(&set, None, MeanMethod::Geodesic).unwrap();
        let want = UnitQuat::from_axis_angle(&axis, mean).unwrap();
        assert!(same_rotation_within(&r.mean, &want, 1e-15));
        let r = rotation_mean(&set, None, MeanMethod::GeodesicMedian).unwrap();
        assert_eq!(r.mean, UnitQuat::from_axis_angle(&axis, median).unwrap());
        assert!(r.unique);
    }
}

#[test]
fn widely_spread_sets_converge_to_a_local_minimiser_within_the_iteration_limit() {
    // Uniform on SO(3): far from any concentration assumption, with data near each other's cut
    // locus. The result need not be the global minimiser, but it converges and is a local one.
    let mut rng = rng(21);
    let mut worst = [0usize; 3];
    for trial in 0..200 {
        let n = 3 + trial % 18;
        let set: Vec<UnitQuat> = (0..n).map(|_| random_quat(&mut rng)).collect();
        let weights = (trial % 2 == 0).then(|| random_weights(&mut rng, n));
        for (k, method) in ITERATIVE.into_iter().enumerate() {
            let r = rotation_mean(&set, weights.as_deref(), method).unwrap();
            assert!(r.converged, "{trial} {method:?}: {r:?}");
            worst[k] = worst[k].max(r.iterations);
            let f0 = mean_objective(&set, weights.as_deref(), method, &r.mean).unwrap();
            for _ in 0..16 {
                let p = r.mean.compose(&rotvec(random_axis(&mut rng) * 1e-3));
                let f = mean_objective(&set, weights.as_deref(), method, &p).unwrap();
                assert!(f >= f0 * (1.0 - 1e-13), "{trial} {method:?}: {f} < {f0}");
            }
        }
    }
    eprintln!("most iterations on uniform sets: {worst:?}");
}

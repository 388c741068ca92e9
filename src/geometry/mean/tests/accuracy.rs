//! Accuracy for tiny clusters and for clusters at a half turn from the identity.

use super::*;

/// A set symmetric about `center`: center ⊗ exp(±vⱼ), so that every method's minimiser is
/// `center` exactly (the isometry R ↦ c Rᵀ c fixes c and swaps each pair).
fn symmetric_cluster(
    rng: &mut ChaCha8Rng,
    center: &UnitQuat,
    pairs: usize,
    size: f64,
) -> Vec<UnitQuat> {
    (0..pairs)
        .flat_map(|_| {
            let v = Vector3::from_fn(|_, _| size * rng.sample::<f64, _>(StandardNormal));
            [center.compose(&rotvec(v)), center.compose(&rotvec(-v))]
        })
        .collect()
}

#[test]
fn a_cluster_of_spread_1e_9_gets_its_exact_mean_within_1e_15() {
    let mut rng = rng(14);
    let mut worst = [0.0_f64; 4];
    for trial in 0..200 {
        let center = match trial % 4 {
            // near π and at π, where w ≈ 0
            0 => UnitQuat::from_axis_angle(&random_axis(&mut rng), PI - 1e-7).unwrap(),
            1 => half_turn(random_axis(&mut rng)),
            _ => random_quat(&mut rng),
        };
        let set = symmetric_cluster(&mut rng, &center, 2 + trial % 5, 1e-9);
        let weights: Vec<f64> = (0..set.len() / 2)
            .flat_map(|_| {
                let w = rng.random_range(0.5..2.0);
                [w, w]
            })
            .collect();
        for (k, method) in MeanMethod::ALL.into_iter().enumerate() {
            for w in [None, Some(&weights[..])] {
                let r = rotation_mean(&set, w, method).unwrap();
                let d = geodesic_distance(&r.mean, &center);
                worst[k] = worst[k].max(d);
                assert!(d <= 1e-15, "{trial} {method:?}: {d:e} from the exact mean");
            }
        }
    }
    eprintln!("worst distance from the exact mean (rad): {worst:?}");
}

#[test]
fn clusters_at_a_half_turn_from_the_identity_keep_full_accuracy() {
    let mut rng = rng(15);
    for trial in 0..100 {
        let axis = random_axis(&mut rng);
        // About a half-turn: the rotations π − δ and −(π − δ) about one axis are 2δ apart.
        let delta = 10f64.powf(-rng.random_range(2.0..9.0));
        let set = [
            UnitQuat::from_axis_angle(&axis, PI - delta).unwrap(),
            UnitQuat::from_axis_angle(&axis, PI).unwrap(),
            UnitQuat::from_axis_angle(&axis, -(PI - delta)).unwrap(),
        ];
        let want = half_turn(axis);
        for method in MeanMethod::ALL {
            let r = rotation_mean(&set, None, method).unwrap();
            let d = geodesic_distance(&r.mean, &want);
            assert!(
                d <= 4.0 * f64::EPSILON,
                "{trial} {method:?} δ={delta:e}: {d:e}"
            );
            assert!(r.unique, "{trial} {method:?}: {r:?}");
        }
    }
}

#[test]
fn tiny_random_clusters_satisfy_the_optimality_conditions_relative_to_their_spread() {
    let mut rng = rng(16);
    for trial in 0..60 {
        let sigma = 10f64.powf(-rng.random_range(6.0..10.0));
        let set = random_cluster(&mut rng, 8, sigma);
        for method in ITERATIVE {
            let r = rotation_mean(&set, None, method).unwrap();
            // The module's own relative rotations are relatively accurate; nalgebra's product
            // (used by `optimality`) is not, so test with the module's objective: no rotation
            // nearby (1% of the spread) is better.
            let f0 = mean_objective(&set, None, method, &r.mean).unwrap();
            for _ in 0..32 {
                let p = r
                    .mean
                    .compose(&rotvec(random_axis(&mut rng) * (1e-2 * sigma)));
                let f = mean_objective(&set, None, method, &p).unwrap();
                assert!(f >= f0 * (1.0 - 1e-12), "{trial} {method:?}: {f} < {f0}");
            }
            assert!(r.converged && r.unique, "{trial} {method:?}");
        }
    }
}

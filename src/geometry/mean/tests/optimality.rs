//! The optimality of the result: first-order conditions, no lowering perturbation, the
//! reported objective, Newton's iteration counts, and the medians' robustness to an outlier.

use super::*;

#[test]
fn every_method_satisfies_its_first_order_condition_on_random_sets() {
    let mut rng = rng(1);
    for trial in 0..300 {
        let n = [2, 3, 5, 10, 40][trial % 5];
        let sigma = [1e-3, 0.05, 0.3, 0.6][trial % 4];
        let (set, weights) = random_problem(&mut rng, n, sigma, trial % 3 == 0);
        let (w, label) = (weights.as_deref(), format!("trial {trial}"));
        for method in ITERATIVE {
            let (r, claim) = Claim::solve(&set, w, method, &label);
            assert!(r.converged, "{label} {method:?}");
            claim.assert_optimal();
        }
    }
}

#[test]
fn no_small_rotation_of_the_result_lowers_its_objective() {
    let mut rng = rng(2);
    for trial in 0..60 {
        let n = [3, 4, 7, 12][trial % 4];
        let sigma = [0.05, 0.4][trial % 2];
        let (set, weights) = random_problem(&mut rng, n, sigma, trial % 2 == 0);
        let (w, label) = (weights.as_deref(), format!("trial {trial}"));
        for method in MeanMethod::ALL {
            let (_, claim) = Claim::solve(&set, w, method, &label);
            claim.assert_no_perturbation_lowers(&mut rng);
        }
    }
}

#[test]
fn the_objective_reported_is_the_objective_at_the_mean() {
    let mut rng = rng(3);
    for trial in 0..40 {
        let (set, weights) = random_problem(&mut rng, 6, 0.3, true);
        let w = weights.as_deref();
        for method in MeanMethod::ALL {
            let r = rotation_mean(&set, w, method).unwrap();
            let f = objective_reference(&set, w, method, &r.mean);
            assert!((r.objective - f).abs() <= 1e-12 * f, "{trial} {method:?}");
            let g = mean_objective(&set, w, method, &r.mean).unwrap();
            assert!(
                (g - r.objective).abs() <= 4.0 * f64::EPSILON * g,
                "{trial} {method:?}"
            );
        }
    }
}

#[test]
fn newton_iterations_stay_few_on_typical_sets() {
    let mut rng = rng(4);
    let mut worst = [0usize; 3];
    for trial in 0..200 {
        let n = [5, 10, 50][trial % 3];
        let set = random_cluster(&mut rng, n, [0.02, 0.2, 0.5][trial % 3]);
        for (k, method) in ITERATIVE.into_iter().enumerate() {
            let r = rotation_mean(&set, None, method).unwrap();
            worst[k] = worst[k].max(r.iterations);
        }
    }
    // Quadratic convergence from the chordal mean: the Karcher mean in ≤ 4 steps, the medians
    // (Newton with Weiszfeld / majorise–minimise guards) in a few more.
    eprintln!("most iterations (geodesic, geodesic_median, chordal_median): {worst:?}");
    assert!(worst[0] <= 4, "{worst:?}");
    assert!(worst[1] <= 15 && worst[2] <= 15, "{worst:?}");
}

// --- robustness: an outlier -------------------------------------------------------------------

#[test]
fn the_medians_stay_with_the_cluster_when_an_outlier_pulls_the_means_away() {
    let mut rng = rng(5);
    let center = random_quat(&mut rng);
    let mut set = cluster(&mut rng, &center, 9, 0.02);
    let outlier = center.compose(&rotvec(random_axis(&mut rng) * 2.5));
    set.push(outlier);
    let mut moved = [0.0; 4];
    for (k, method) in MeanMethod::ALL.into_iter().enumerate() {
        let r = rotation_mean(&set, None, method).unwrap();
        moved[k] = geodesic_distance(&r.mean, &center);
        eprintln!(
            "{}: {:.4} rad from the cluster centre",
            method.name(),
            moved[k]
        );
    }
    let without = rotation_mean(&set[..9], None, MeanMethod::Geodesic).unwrap();
    let cluster_mean = geodesic_distance(&without.mean, &center);
    eprintln!("geodesic mean of the cluster alone: {cluster_mean:.4} rad from the centre");
    // The Karcher mean moves by about a tenth of the outlier's 2.5 rad, the chordal mean
    // (whose sin² saturates) by less; the medians stay inside the cluster (≈ 0.035 rad rms).
    assert!(moved[0] > 0.05 && moved[1] > 0.2, "{moved:?}");
    assert!(moved[2] < 0.01 && moved[3] < 0.01, "{moved:?}");
    assert!(moved[1] > 20.0 * moved[2].max(moved[3]), "{moved:?}");
}

//! Tests of the rotation means: scipy's chordal mean (tests/data/means.json), the optimality
//! conditions of the other three computed independently on nalgebra quaternions and matrices,
//! perturbations, uniqueness, bad input, accuracy for tiny and near-π sets.

use super::*;
use crate::geometry::distance::{Metric, geodesic_distance};
use crate::geometry::euler::EulerSequence;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde_json::Value;
use std::f64::consts::PI;

const MEANS_JSON: &str = include_str!("../../../tests/data/means.json");

const ITERATIVE: [MeanMethod; 3] = [
    MeanMethod::Geodesic,
    MeanMethod::GeodesicMedian,
    MeanMethod::ChordalMedian,
];

/// First-order optimality. The residuals are computed here from nalgebra's quaternion
/// products and matrices, whose rounding is ≈ ε per term (≈ 1e-14 after the sums). The
/// Karcher gradient Σ wᵢ log(RᵀRᵢ)/Σ wᵢ is a distance and scales with the spread s; the
/// medians' residuals are sums of unit vectors (a rotation δ off the minimiser moves them by
/// ≈ δ/s), so they are compared with a fixed bound. Converged runs stop at a step of 1e-12·s.
const GRADIENT_RTOL: f64 = 1e-10;
const GRADIENT_ATOL: f64 = 1e-13;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn quat(q: [f64; 4]) -> UnitQuat {
    UnitQuat::from_wxyz(q).unwrap()
}

fn random_quat(rng: &mut ChaCha8Rng) -> UnitQuat {
    quat(std::array::from_fn(|_| rng.sample(StandardNormal)))
}

fn random_axis(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    Vector3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal)).normalize()
}

fn rotvec(v: Vector3<f64>) -> UnitQuat {
    UnitQuat::from_rotation_vector(&v).unwrap()
}

/// `center ⊗ exp(ξ)` with ξ normal of standard deviation `sigma` per axis.
fn cluster(rng: &mut ChaCha8Rng, center: &UnitQuat, n: usize, sigma: f64) -> Vec<UnitQuat> {
    (0..n)
        .map(|_| {
            let xi = Vector3::from_fn(|_, _| sigma * rng.sample::<f64, _>(StandardNormal));
            center.compose(&rotvec(xi))
        })
        .collect()
}

/// A cluster about a random centre.
fn random_cluster(rng: &mut ChaCha8Rng, n: usize, sigma: f64) -> Vec<UnitQuat> {
    let center = random_quat(rng);
    cluster(rng, &center, n, sigma)
}

/// 20 random pairs (a, b), b a random 0.1 to 3 rad from a, with their unweighted `method` mean.
fn pair_means(seed: u64, method: MeanMethod) -> Vec<(UnitQuat, UnitQuat, MeanResult)> {
    let mut rng = rng(seed);
    (0..20)
        .map(|_| {
            let a = random_quat(&mut rng);
            let b = a.compose(&rotvec(random_axis(&mut rng) * rng.random_range(0.1..3.0)));
            let r = rotation_mean(&[a, b], None, method).unwrap();
            (a, b, r)
        })
        .collect()
}

/// [`random_cluster`] and, if `weighted`, [`random_weights`] for it.
fn random_problem(
    rng: &mut ChaCha8Rng,
    n: usize,
    sigma: f64,
    weighted: bool,
) -> (Vec<UnitQuat>, Option<Vec<f64>>) {
    let set = random_cluster(rng, n, sigma);
    let weights = weighted.then(|| random_weights(rng, n));
    (set, weights)
}

/// The median of two rotations with unequal weights is the heavier one, exactly, and unique.
fn assert_heavier_wins(
    method: MeanMethod,
    pair: [UnitQuat; 2],
    weights: [f64; 2],
    heavier: UnitQuat,
) {
    let r = rotation_mean(&pair, Some(&weights), method).unwrap();
    assert_eq!(r.mean, heavier, "{method:?}");
    assert!(r.unique, "{r:?}");
}

fn random_weights(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    (0..n).map(|_| rng.random_range(0.1..3.0)).collect()
}

fn na(q: &UnitQuat) -> UnitQuaternion<f64> {
    let [w, x, y, z] = q.wxyz();
    UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
}

fn matrix(q: &UnitQuat) -> Matrix3<f64> {
    na(q).to_rotation_matrix().into_inner()
}

/// log(RᵀRᵢ) from nalgebra's product, angle by atan2 (an implementation independent of the
/// module's difference formula).
fn log_between(r: &UnitQuat, ri: &UnitQuat) -> Vector3<f64> {
    let p = na(r).inverse() * na(ri);
    let (w, v) = (p.scalar(), p.vector().into_owned());
    let (w, v) = if w < 0.0 { (-w, -v) } else { (w, v) };
    let n = v.norm();
    if n == 0.0 {
        Vector3::zeros()
    } else {
        v * (2.0 * n.atan2(w) / n)
    }
}

fn weight_of(weights: Option<&[f64]>, i: usize) -> f64 {
    weights.map_or(1.0, |w| w[i])
}

/// The objective from matrices and nalgebra logs: Σ wᵢ ‖R − Rᵢ‖², Σ wᵢ θᵢ², Σ wᵢ θᵢ, Σ wᵢ ‖R − Rᵢ‖.
fn objective_reference(
    set: &[UnitQuat],
    weights: Option<&[f64]>,
    method: MeanMethod,
    r: &UnitQuat,
) -> f64 {
    let m = matrix(r);
    set.iter()
        .enumerate()
        .map(|(i, q)| {
            let wi = weight_of(weights, i);
            let chord = (m - matrix(q)).norm();
            let theta = log_between(r, q).norm();
            wi * match method {
                MeanMethod::Chordal => chord * chord,
                MeanMethod::Geodesic => theta * theta,
                MeanMethod::GeodesicMedian => theta,
                MeanMethod::ChordalMedian => chord,
            }
        })
        .sum()
}

/// The first-order condition at `r`, from nalgebra alone: the norm of the Riemannian
/// gradient divided by Σ w (for the medians at a data point: how far the pull of the other
/// data exceeds the weight there; ≤ 0 is optimal). Also returns the mean distance s.
fn optimality(
    set: &[UnitQuat],
    weights: Option<&[f64]>,
    method: MeanMethod,
    r: &UnitQuat,
) -> (f64, f64) {
    let total: f64 = (0..set.len()).map(|i| weight_of(weights, i)).sum();
    let mut s = 0.0;
    let mut pull = Vector3::zeros();
    let mut at_point = 0.0;
    let mut skew_sum = Matrix3::zeros();
    let m = matrix(r);
    for (i, q) in set.iter().enumerate() {
        let wi = weight_of(weights, i);
        let v = log_between(r, q);
        let theta = v.norm();
        s += wi * theta;
        // nalgebra's q*q has a vector part of ≈ ε, not 0: a datum this close is at R.
        if theta < 1e-13 {
            at_point += wi;
            continue;
        }
        match method {
            // [Hartley13 §6.1]: Σ wᵢ log(RᵀRᵢ) = 0
            MeanMethod::Geodesic | MeanMethod::Chordal => pull += v * wi,
            // [Hartley13 §6.3]: Σ wᵢ log(RᵀRᵢ)/θᵢ = 0
            MeanMethod::GeodesicMedian => pull += v * (wi / theta),
            // skew(Σ wᵢ RᵀRᵢ / ‖R − Rᵢ‖_F) = 0, from the matrices
            MeanMethod::ChordalMedian => {
                let mi = matrix(q);
                skew_sum += m.transpose() * mi * (wi / (m - mi).norm());
            }
        }
    }
    let s = s / total;
    if method == MeanMethod::ChordalMedian {
        let k = (skew_sum - skew_sum.transpose()) * 0.5;
        // d/dω Σ wᵢ‖R exp([ω]×) − Rᵢ‖_F = −√2 ‖skew(A)‖_F, A = Σ wᵢ RᵀRᵢ/‖R − Rᵢ‖_F, against
        // the subgradient ball √2 w_k of a data point at R: compare ‖skew(A)‖_F with w_k.
        let g = k.norm();
        return if at_point > 0.0 {
            ((g - at_point) / total, s)
        } else {
            (g / total, s)
        };
    }
    if at_point > 0.0 && method == MeanMethod::GeodesicMedian {
        return ((pull.norm() - at_point) / total, s);
    }
    (pull.norm() / total, s)
}

/// The claim that `r` is `method`'s mean of `set` with `weights` (`label` names the case).
#[derive(Clone, Copy)]
struct Claim<'a> {
    set: &'a [UnitQuat],
    weights: Option<&'a [f64]>,
    method: MeanMethod,
    r: UnitQuat,
    label: &'a str,
}

impl<'a> Claim<'a> {
    fn new(
        set: &'a [UnitQuat],
        weights: Option<&'a [f64]>,
        method: MeanMethod,
        r: UnitQuat,
        label: &'a str,
    ) -> Self {
        Self {
            set,
            weights,
            method,
            r,
            label,
        }
    }

    /// `method`'s mean of `set` with `weights`, and the claim that it is the mean.
    fn solve(
        set: &'a [UnitQuat],
        weights: Option<&'a [f64]>,
        method: MeanMethod,
        label: &'a str,
    ) -> (MeanResult, Self) {
        let r = rotation_mean(set, weights, method).unwrap();
        let claim = Self::new(set, weights, method, r.mean, label);
        (r, claim)
    }

    /// The first-order residual and the spread at `r` ([`optimality`]).
    fn residual(self) -> (f64, f64) {
        optimality(self.set, self.weights, self.method, &self.r)
    }

    /// The objective at `p` ([`objective_reference`]).
    fn objective(self, p: &UnitQuat) -> f64 {
        objective_reference(self.set, self.weights, self.method, p)
    }

    /// The first-order condition holds (see [`GRADIENT_RTOL`]).
    fn assert_optimal(self) {
        let (g, s) = self.residual();
        let bound = match self.method {
            MeanMethod::Geodesic | MeanMethod::Chordal => GRADIENT_RTOL * s + GRADIENT_ATOL,
            MeanMethod::GeodesicMedian | MeanMethod::ChordalMedian => GRADIENT_RTOL,
        };
        let (label, method) = (self.label, self.method);
        assert!(
            g <= bound,
            "{label} {method:?}: first-order residual {g:e} at spread {s:e}"
        );
    }

    /// No rotation R·exp(τξ) for many random ξ and several τ has a lower objective.
    fn assert_no_perturbation_lowers(self, rng: &mut ChaCha8Rng) {
        let (_, s) = self.residual();
        let f0 = self.objective(&self.r);
        let (label, method) = (self.label, self.method);
        for _ in 0..64 {
            let axis = random_axis(rng);
            for tau in [1e-1, 1e-2, 1e-3] {
                let f = self.objective(&self.r.compose(&rotvec(axis * (tau * s.max(1e-6)))));
                assert!(
                    f >= f0 - 1e-13 * f0,
                    "{label} {method:?}: F rises from {f0} to {f} at τ = {tau}"
                );
            }
        }
    }
}

fn same_rotation_within(a: &UnitQuat, b: &UnitQuat, tol: f64) -> bool {
    geodesic_distance(a, b) <= tol
}

// --- scipy ------------------------------------------------------------------------------------

fn json_set(set: &Value) -> (String, Vec<UnitQuat>, Option<Vec<f64>>) {
    let label = set["label"].as_str().unwrap().to_owned();
    let rotations = set["quaternions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|q| quat(std::array::from_fn(|i| q[i].as_f64().unwrap())))
        .collect();
    let weights = set["weights"]
        .as_array()
        .map(|w| w.iter().map(|x| x.as_f64().unwrap()).collect());
    (label, rotations, weights)
}

fn json_quat(v: &Value) -> UnitQuat {
    quat(std::array::from_fn(|i| v[i].as_f64().unwrap()))
}

#[test]
fn chordal_mean_matches_scipy_within_1e_12_weighted_and_unweighted() {
    let data: Value = serde_json::from_str(MEANS_JSON).unwrap();
    let sets = data["sets"].as_array().unwrap();
    assert_eq!(sets.len(), 20);
    for set in sets {
        let (label, rotations, weights) = json_set(set);
        let r = rotation_mean(&rotations, weights.as_deref(), MeanMethod::Chordal).unwrap();
        let want = json_quat(&set["chordal"]);
        let got = r.mean.canonical();
        let diff = got
            .iter()
            .zip(want.wxyz())
            .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(
            diff <= 1e-12,
            "{label}: {got:?} vs scipy {:?} ({diff:e})",
            want.wxyz()
        );
        assert!(r.unique && r.converged && r.iterations == 0, "{label}");
        let f = objective_reference(&rotations, weights.as_deref(), MeanMethod::Chordal, &r.mean);
        assert!(
            (r.objective - f).abs() <= 1e-12 * f.max(1.0),
            "{label}: {} vs {f}",
            r.objective
        );
    }
}

#[test]
fn iterative_means_match_the_scipy_plain_iterations_on_clustered_sets() {
    let data: Value = serde_json::from_str(MEANS_JSON).unwrap();
    let mut compared = 0;
    for set in data["sets"].as_array().unwrap() {
        let (label, rotations, weights) = json_set(set);
        for method in ITERATIVE {
            let Some(want) = set.get(method.name()) else {
                continue;
            };
            let r = rotation_mean(&rotations, weights.as_deref(), method).unwrap();
            let d = geodesic_distance(&r.mean, &json_quat(want));
            // The plain iterations stop at a step of 1e-15 rad; Weiszfeld and MM converge
            // linearly, so their own error is up to ~1e-13 rad (slowest on the 3-point sets).
            assert!(
                d <= 1e-11,
                "{label} {method:?}: {d:e} from scipy's iteration"
            );
            assert!(r.converged && r.unique, "{label} {method:?}: {r:?}");
            compared += 1;
        }
    }
    assert_eq!(compared, 18);
}

// --- optimality -------------------------------------------------------------------------------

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

// --- uniqueness -------------------------------------------------------------------------------

fn half_turn(axis: Vector3<f64>) -> UnitQuat {
    UnitQuat::from_axis_angle(&axis, PI).unwrap()
}

#[test]
fn two_rotations_a_half_turn_apart_have_no_unique_mean_under_any_method() {
    let mut rng = rng(6);
    for trial in 0..20 {
        let a = random_quat(&mut rng);
        let b = a.compose(&half_turn(random_axis(&mut rng)));
        let set = [a, b];
        for method in MeanMethod::ALL {
            let r = rotation_mean(&set, None, method).unwrap();
            assert!(!r.unique, "{trial} {method:?}: {r:?}");
            assert!(r.reason.is_some() && r.converged);
            // The result is still a minimiser: π²/2 for Σ Φ6², π for Σ Φ6, 4 for Σ Φ5², and
            // 2√2 (one data point, the other at 2√2) for Σ Φ5.
            let want = match method {
                MeanMethod::Chordal => 8.0,
                MeanMethod::Geodesic => PI * PI / 2.0,
                MeanMethod::GeodesicMedian => PI,
                MeanMethod::ChordalMedian => 2.0 * std::f64::consts::SQRT_2,
            };
            let f = objective_reference(&set, None, method, &r.mean);
            assert!(
                (f - want).abs() < 1e-12,
                "{trial} {method:?}: {f} vs {want}"
            );
        }
        // The chordal tie is an eigenvalue tie of multiplicity two.
        let r = rotation_mean(&set, None, MeanMethod::Chordal).unwrap();
        assert!(matches!(
            r.reason,
            Some(NonUniqueMean::EigenvalueTie {
                multiplicity: 2,
                ..
            })
        ));
    }
}

#[test]
fn symmetric_sets_have_no_unique_mean_under_any_method() {
    let mut rng = rng(7);
    for trial in 0..10 {
        let g = random_quat(&mut rng);
        // The Klein four-group {I, X, Y, Z half-turns}, and the cyclic group of order 3 about a
        // random axis, both moved by a random rotation g.
        let klein: Vec<UnitQuat> = [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ]
        .map(|q| g.compose(&quat(q)))
        .to_vec();
        let axis = random_axis(&mut rng);
        let cyclic: Vec<UnitQuat> = (0..3)
            .map(|k| {
                g.compose(&UnitQuat::from_axis_angle(&axis, 2.0 * PI * k as f64 / 3.0).unwrap())
            })
            .collect();
        for (name, set, multiplicity) in [("klein", &klein, 4), ("cyclic", &cyclic, 2)] {
            for method in MeanMethod::ALL {
                let r = rotation_mean(set, None, method).unwrap();
                assert!(!r.unique, "{trial} {name} {method:?}: {r:?}");
                assert!(r.converged, "{trial} {name} {method:?}");
                if method == MeanMethod::Chordal {
                    assert!(
                        matches!(
                            r.reason,
                            Some(NonUniqueMean::EigenvalueTie { multiplicity: m, .. }) if m == multiplicity
                        ),
                        "{name}: {:?}",
                        r.reason
                    );
                } else {
                    Claim::new(set, None, method, r.mean, name).assert_optimal();
                }
            }
        }
    }
}

#[test]
fn the_geodesic_median_of_two_rotations_is_the_whole_segment_between_them() {
    for (a, b, r) in pair_means(8, MeanMethod::GeodesicMedian) {
        assert!(
            matches!(r.reason, Some(NonUniqueMean::FlatDirection { .. })),
            "{r:?}"
        );
        let d = geodesic_distance(&a, &b);
        let on_segment = geodesic_distance(&r.mean, &a) + geodesic_distance(&r.mean, &b);
        assert!((on_segment - d).abs() < 1e-12);
        // Unequal weights: the heavier rotation, exactly, and unique.
        assert_heavier_wins(MeanMethod::GeodesicMedian, [a, b], [1.0, 1.5], b);
    }
}

#[test]
fn the_chordal_median_of_two_rotations_is_either_of_them() {
    // Σ Φ5 is concave along the geodesic between them: its minima are the two ends.
    for (a, b, r) in pair_means(9, MeanMethod::ChordalMedian) {
        assert!(r.mean == a || r.mean == b, "{r:?}");
        assert!(
            matches!(r.reason, Some(NonUniqueMean::DistinctMinimisers { .. })),
            "{r:?}"
        );
        assert_heavier_wins(MeanMethod::ChordalMedian, [a, b], [2.0, 1.0], a);
    }
}

#[test]
fn the_karcher_mean_of_two_rotations_is_their_midpoint_and_unique_below_a_half_turn() {
    let mut rng = rng(10);
    for _ in 0..50 {
        let a = random_quat(&mut rng);
        let axis = random_axis(&mut rng);
        let t = rng.random_range(0.01..3.1);
        let b = a.compose(&rotvec(axis * t));
        let r = rotation_mean(&[a, b], None, MeanMethod::Geodesic).unwrap();
        let mid = a.compose(&rotvec(axis * (0.5 * t)));
        assert!(same_rotation_within(&r.mean, &mid, 1e-14), "{t}");
        assert!(r.unique, "{t}: {r:?}");
    }
}

// --- input ------------------------------------------------------------------------------------

#[test]
fn bad_sets_and_weights_are_typed_errors() {
    let set = [UnitQuat::IDENTITY, half_turn(Vector3::x())];
    for method in MeanMethod::ALL {
        assert_eq!(rotation_mean(&[], None, method), Err(MeanError::Empty));
        assert_eq!(
            rotation_mean(&set, Some(&[1.0]), method),
            Err(MeanError::WeightCountMismatch {
                rotations: 2,
                weights: 1
            })
        );
        assert_eq!(
            rotation_mean(&set, Some(&[1.0, -0.5]), method),
            Err(MeanError::NegativeWeight {
                index: 1,
                value: -0.5
            })
        );
        assert_eq!(
            rotation_mean(&set, Some(&[f64::NAN, 1.0]), method),
            Err(MeanError::NonFiniteWeight { index: 0 })
        );
        assert_eq!(
            rotation_mean(&set, Some(&[1.0, f64::INFINITY]), method),
            Err(MeanError::NonFiniteWeight { index: 1 })
        );
        assert_eq!(
            rotation_mean(&set, Some(&[0.0, 0.0]), method),
            Err(MeanError::AllWeightsZero)
        );
        // −0 is a zero weight, not a negative one.
        assert_eq!(
            rotation_mean(&set, Some(&[-0.0, 0.0]), method),
            Err(MeanError::AllWeightsZero)
        );
    }
    assert_eq!(
        spread(&set, None, &UnitQuat::IDENTITY, &[Metric::Euler], None),
        Err(MeanError::EulerSequenceRequired)
    );
    assert_eq!(
        MeanMethod::parse("karcher"),
        Err(UnknownMeanMethod("karcher".into()))
    );
    for m in MeanMethod::ALL {
        assert_eq!(MeanMethod::parse(m.name()), Ok(m));
    }
}

#[test]
fn a_single_rotation_is_its_own_mean_exactly_with_at_most_one_iteration() {
    let mut rng = rng(11);
    for _ in 0..50 {
        let q = random_quat(&mut rng);
        for method in MeanMethod::ALL {
            for weights in [None, Some(&[2.5][..])] {
                let r = rotation_mean(&[q], weights, method).unwrap();
                assert_eq!(r.mean, q, "{method:?}");
                assert!(r.iterations <= 1 && r.converged && r.unique && r.objective == 0.0);
            }
            // With zero-weight companions the rotation with the weight is the mean.
            let others = [random_quat(&mut rng), q, random_quat(&mut rng)];
            let r = rotation_mean(&others, Some(&[0.0, 1.0, 0.0]), method).unwrap();
            assert_eq!(r.mean, q, "{method:?}");
            assert!(r.iterations <= 1);
        }
    }
}

#[test]
fn weights_count_as_multiplicities() {
    let mut rng = rng(12);
    for trial in 0..30 {
        let set = random_cluster(&mut rng, 4, 0.4);
        let counts = [1usize, 3, 2, 5];
        let weights: Vec<f64> = counts.iter().map(|&c| c as f64).collect();
        let repeated: Vec<UnitQuat> = set
            .iter()
            .zip(counts)
            .flat_map(|(q, c)| std::iter::repeat_n(*q, c))
            .collect();
        for method in MeanMethod::ALL {
            let a = rotation_mean(&set, Some(&weights), method).unwrap();
            let b = rotation_mean(&repeated, None, method).unwrap();
            assert!(
                same_rotation_within(&a.mean, &b.mean, 1e-13),
                "{trial} {method:?}"
            );
            assert!((a.objective - b.objective).abs() <= 1e-12 * a.objective.max(1e-300));
            // Scaling every weight changes nothing.
            let scaled: Vec<f64> = weights.iter().map(|w| w * 1e-300).collect();
            let c = rotation_mean(&set, Some(&scaled), method).unwrap();
            assert!(
                same_rotation_within(&a.mean, &c.mean, 1e-14),
                "{trial} {method:?}"
            );
        }
    }
}

#[test]
fn every_method_is_bi_invariant() {
    let mut rng = rng(13);
    for trial in 0..40 {
        let set = random_cluster(&mut rng, 7, 0.3);
        let weights = random_weights(&mut rng, 7);
        let (g, h) = (random_quat(&mut rng), random_quat(&mut rng));
        let moved: Vec<UnitQuat> = set.iter().map(|q| g.compose(q).compose(&h)).collect();
        for method in MeanMethod::ALL {
            let a = rotation_mean(&set, Some(&weights), method).unwrap();
            let b = rotation_mean(&moved, Some(&weights), method).unwrap();
            let want = g.compose(&a.mean).compose(&h);
            assert!(
                same_rotation_within(&b.mean, &want, 1e-13),
                "{trial} {method:?}"
            );
        }
    }
}

// --- accuracy ---------------------------------------------------------------------------------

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

// --- spread -----------------------------------------------------------------------------------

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

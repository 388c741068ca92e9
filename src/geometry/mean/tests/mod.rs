//! Tests of the rotation means: scipy's chordal mean (tests/data/means.json), the optimality
//! conditions of the other three computed independently on nalgebra quaternions and matrices,
//! perturbations, uniqueness, bad input, accuracy for tiny and near-π sets.

mod accuracy;
mod batch;
mod input;
mod optimality;
mod scipy;
mod spread;
mod uniqueness;

use super::*;
use crate::geometry::distance::{Metric, geodesic_distance};
use crate::geometry::euler::EulerSequence;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde_json::Value;
use std::f64::consts::PI;

const MEANS_JSON: &str = include_str!("../../../../tests/data/means.json");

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

fn half_turn(axis: Vector3<f64>) -> UnitQuat {
    UnitQuat::from_axis_angle(&axis, PI).unwrap()
}

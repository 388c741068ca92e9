//! Tests of the rotation fit against the paper's theorems, the reference problems of
//! `tests/data/fit.json` and `covariance.json`, direct evaluations and Monte Carlo replicas.

mod accuracy;
mod covariance;
mod degenerate;
mod errors;

use super::RotationFit;
use super::{NonUnique, PointProblem, fit_correlation};
use crate::geometry::testing::random_rotation;
use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

pub(super) const FIT_JSON: &str = include_str!("../../../../tests/data/fit.json");
pub(super) const COVARIANCE_JSON: &str = include_str!("../../../../tests/data/covariance.json");

/// `n` points F·(a₁, a₂, a₃) in a random frame F, each aᵢ uniform in ±`extent[i]`: a cloud
/// that is thin, flat or linear along the frame's axes.
pub(super) fn points_in_random_frame(
    rng: &mut ChaCha8Rng,
    n: usize,
    extent: [f64; 3],
) -> Vec<Vector3<f64>> {
    let frame = random_rotation(rng);
    (0..n)
        .map(|_| frame * Vector3::from_fn(|i, _| extent[i] * rng.random_range(-1.0..1.0)))
        .collect()
}

pub(super) fn max_trace(sigma: [f64; 3], reflection: bool) -> f64 {
    sigma[0] + sigma[1] + if reflection { -sigma[2] } else { sigma[2] }
}

pub(super) fn assert_rank_one_along(fit: &RotationFit, direction: &Vector3<f64>, tolerance: f64) {
    assert_eq!(fit.rank, 1);
    assert!(!fit.unique);
    match fit.non_unique {
        Some(NonUnique::AnyRotationAbout(axis)) => {
            assert!((axis.norm() - 1.0).abs() < 1e-14);
            let error = axis.cross(&direction.normalize()).norm();
            assert!(error < tolerance, "axis {axis:?} off by {error:e}");
        }
        other => panic!("expected AnyRotationAbout, got {other:?}"),
    }
}

/// The fit of `problem` evaluated directly: global weighted centroids, one centred pass for
/// K and the source spread, Theorem 1 on K, then the residuals (no shift, no screening).
pub(super) fn direct_fit(problem: &PointProblem<'_>) -> (RotationFit, Vector3<f64>, f64, f64) {
    let n = problem.source.len();
    let weight = |i: usize| problem.weights.map_or(1.0, |w| w[i]);
    let total: f64 = (0..n).map(weight).sum();
    let centroid = |points: &[Vector3<f64>]| {
        if problem.translation {
            (0..n).map(|i| points[i] * weight(i)).sum::<Vector3<f64>>() / total
        } else {
            Vector3::zeros()
        }
    };
    let (cs, ct) = (centroid(problem.source), centroid(problem.target));
    let mut k = Matrix3::zeros();
    let mut spread = 0.0;
    for i in 0..n {
        let (s, t) = (problem.source[i] - cs, problem.target[i] - ct);
        k += weight(i) * t * s.transpose();
        spread += weight(i) * s.norm_squared();
    }
    let fit = fit_correlation(&k, problem.method);
    let scale = if problem.scale {
        (fit.rotation.transpose() * k).trace() / spread
    } else {
        1.0
    };
    let residuals: f64 = (0..n)
        .map(|i| {
            let (s, t) = (problem.source[i] - cs, problem.target[i] - ct);
            weight(i) * (t - scale * fit.rotation * s).norm_squared()
        })
        .sum();
    let translation = ct - scale * fit.rotation * cs;
    (fit, translation, scale, (residuals / total).sqrt())
}

//! The first-order covariance V[R] of a rotation fitted to N weighted points with noisy
//! targets: Kanatani 1994 Lemma 3 / Theorem 5 (eqs 59–64) extended from three frame vectors to
//! N points (the derivation is on [`super::fit_points`]).

use super::PointNoise;
use super::PointProblem;
use super::moments::{Scaling, Weights};
use crate::geometry::linalg::symmetric_eigen;
use nalgebra::{Matrix3, Vector3};

/// The normal matrix L of the covariance is treated as singular when its smallest eigenvalue
/// is below this fraction of its largest (it is then not the first-order inverse of anything).
const NORMAL_MATRIX_RTOL: f64 = 1e-12;

/// Pass 2 with noise, point by point: the residual sum, the normal matrix L and the middle
/// matrix of V\[R\] = L⁻¹ M L⁻¹ (see [`super::fit_points`]), in working units.
pub(super) fn covariance_pass<W: Weights, S: Scaling>(
    problem: &PointProblem<'_>,
    weights: W,
    scaling: S,
    sr: &Matrix3<f64>,
    (source_centroid, target_centroid): (Vector3<f64>, Vector3<f64>),
    target_scale: f64,
) -> (f64, Matrix3<f64>, Matrix3<f64>) {
    let isotropic_variance = match problem.noise {
        Some(PointNoise::Isotropic(sigma)) => Some((sigma * target_scale).powi(2)),
        _ => None,
    };
    let covariances = match problem.noise {
        Some(PointNoise::Covariances(c)) => c,
        _ => &[],
    };
    let mut residual_sum = 0.0;
    let mut normal = Matrix3::zeros();
    let mut middle = Matrix3::zeros();
    let pairs = problem
        .source
        .iter()
        .zip(problem.target)
        .zip(weights.each());
    for (index, ((s, t), w)) in pairs.enumerate() {
        let (w, s, t) = (scaling.weight(w), scaling.source(s), scaling.target(t));
        let r = sr * (s - source_centroid);
        residual_sum += w * (t - target_centroid - r).norm_squared();
        let projector = Matrix3::identity() * r.norm_squared() - r * r.transpose();
        normal += w * projector; // [Kanatani94 eq 60]
        match isotropic_variance {
            Some(variance) => middle += (w * w * variance) * projector,
            None => {
                let v = covariances.get(index).map_or(Matrix3::zeros(), |c| {
                    (c + c.transpose()) * (0.5 * target_scale) * target_scale
                });
                let cross = r.cross_matrix();
                middle += (w * w) * (cross * v * cross.transpose()); // [Kanatani94 eq 64]
            }
        }
    }
    (residual_sum, normal, middle)
}

/// L⁻¹ M L⁻¹ for symmetric positive definite L, through L's eigenvectors (as eq 64 is written
/// in the eigenvectors rᵢ of L); `None` when L is numerically singular.
pub(super) fn sandwich_inverse(l: &Matrix3<f64>, m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let (lambda, e) = symmetric_eigen(l);
    // Eigenvalues come sorted descending; L is finite (built from validated, scaled data).
    let (largest, smallest) = (lambda.x, lambda.z);
    if largest <= 0.0 || smallest <= NORMAL_MATRIX_RTOL * largest {
        return None;
    }
    let inverse = e * Matrix3::from_diagonal(&lambda.map(|x| 1.0 / x)) * e.transpose();
    let v = inverse * m * inverse;
    Some((v + v.transpose()) * 0.5)
}

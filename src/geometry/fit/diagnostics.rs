//! Rank and uniqueness of the maximiser of tr(RᵀK) (Kanatani 1994 Theorem 1 and Lemma 1), and
//! the dispatch of Problem 2 to the solver of the method asked for.

use super::solvers::{polar_rotation, quaternion_rotation, rotation_taking, svd_rotation};
use super::{FitMethod, NonUnique, RANK_RTOL, RotationFit};
use crate::geometry::linalg::scaling::{PowerOfTwo, floor_log2};
use crate::geometry::linalg::{canonical_sign, svd3};
use nalgebra::Matrix3;

/// Problem 2 with an absolute round-off floor for the rank (0 when K is all there is).
pub(super) fn solve(k: &Matrix3<f64>, method: FitMethod, floor: f64) -> RotationFit {
    if !k.iter().all(|x| x.is_finite()) {
        return RotationFit {
            rotation: Matrix3::from_element(f64::NAN),
            singular_values: [f64::NAN; 3],
            rank: 0,
            unique: false,
            non_unique: None,
            reflection_corrected: false,
        };
    }
    let magnitude = k.amax();
    if magnitude == 0.0 {
        return solve_scaled(k, method, floor);
    }
    // Rotations do not see the scale of K; scaling by 2^−e, max |Kᵢⱼ| ∈ [1, 2), keeps every
    // product of the decompositions far from overflow and underflow, and is exact. The
    // singular values are scaled back.
    let e = floor_log2(magnitude);
    let (down, up) = (PowerOfTwo::new(-e), PowerOfTwo::new(e));
    let scaled = k.map(|x| down.times(x));
    let mut fit = solve_scaled(&scaled, method, down.times(floor));
    let [s1, s2, s3] = fit.singular_values;
    fit.singular_values = [up.times(s1), up.times(s2), up.times(s3)];
    fit
}

/// Problem 2 for a finite K with max |Kᵢⱼ| ∈ [1, 2) (or K = O), `floor` in the same units.
fn solve_scaled(k: &Matrix3<f64>, method: FitMethod, floor: f64) -> RotationFit {
    let svd = svd3(k);
    let sigma = svd.sigma;
    let threshold = (RANK_RTOL * sigma[0]).max(floor);
    let rank = if sigma[0] <= floor {
        0
    } else {
        sigma.iter().filter(|&&s| s > threshold).count()
    };
    // det(VUᵀ) = −1: the orthogonal optimum VUᵀ is improper [Kanatani94 Thm 1].
    let reflection_corrected = rank == 3 && svd.det_vu < 0.0;
    let smallest_is_simple = sigma[1] - sigma[2] > RANK_RTOL * sigma[0];
    let axis = || canonical_sign(&svd.v[0]);
    let non_unique = match rank {
        0 => Some(NonUnique::AnyRotation),
        1 => Some(NonUnique::AnyRotationAbout(axis())),
        _ if reflection_corrected && !smallest_is_simple => {
            Some(NonUnique::ReflectionAbout(axis()))
        }
        _ => None,
    };
    let rotation = match (rank, method) {
        (0, _) => Matrix3::identity(),
        // Any R with R u₁ = v₁ is optimal [Kanatani94 Lemma 1, rank 1]; take the smallest.
        (1, _) => rotation_taking(&svd.u[0], &svd.v[0]),
        (_, FitMethod::Svd) => svd_rotation(&svd),
        (_, FitMethod::Polar) => polar_rotation(k, rank),
        (_, FitMethod::Quaternion) => quaternion_rotation(k),
    };
    RotationFit {
        rotation,
        singular_values: sigma,
        rank,
        unique: non_unique.is_none(),
        non_unique,
        reflection_corrected,
    }
}

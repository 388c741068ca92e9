//! Test support of the geometry tests: the crate's random rotations and JSON readers
//! ([`crate::test_support`]) under the names these tests use, and geometry's own helpers:
//! locations, grids, and independent rotation angles by atan2 (never an `acos` of a trace).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]

use crate::geometry::contour::{Axis, IsoErrorGrid, iso_error_grid};
use crate::geometry::location::Location;
use crate::geometry::rotation::UnitQuat;
use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// `field` at `indices` (outermost first).
pub fn at<F>(field: F, indices: &[usize]) -> Location<F> {
    indices
        .iter()
        .fold(Location::new(field), |location, &i| location.at(i))
}

pub use crate::test_support::{
    gaussian_vector, random_rotation, random_unit, random_vector, reference, rng,
};

/// A random unit quaternion: a point uniform in [−1, 1)⁴, redrawn until it lies inside the
/// unit ball (and not near 0), normalised, so uniform on S³.
pub fn random_quat(rng: &mut ChaCha8Rng) -> UnitQuat {
    loop {
        let q: [f64; 4] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let n2: f64 = q.iter().map(|c| c * c).sum();
        if n2 > 1e-4
            && n2 <= 1.0
            && let Ok(u) = UnitQuat::from_wxyz(q)
        {
            return u;
        }
    }
}

/// `n` points uniform in [−1, 1)³.
pub fn random_points(rng: &mut ChaCha8Rng, n: usize) -> Vec<Vector3<f64>> {
    crate::test_support::random_points(rng, n, 1.0)
}

/// `n ≥ 2` equally spaced values from `min` to `max`.
pub fn linspace(min: f64, max: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| min + (max - min) * k as f64 / (n - 1) as f64)
        .collect()
}

/// `r` is a proper rotation to within `tolerance` (orthonormal entries, det > 0).
pub fn is_rotation(r: &Matrix3<f64>, tolerance: f64) -> bool {
    (r.transpose() * r - Matrix3::identity()).amax() <= tolerance && r.determinant() > 0.0
}

/// vee(½(D − Dᵀ)) = sin θ · axis of the rotation D: the small rotation Δl with D ≈ I + [Δl]×.
pub fn small_rotation(d: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        d[(2, 1)] - d[(1, 2)],
        d[(0, 2)] - d[(2, 0)],
        d[(1, 0)] - d[(0, 1)],
    ) * 0.5
}

/// The angle of the rotation D, atan2(sin θ, cos θ) with sin θ from its skew part and
/// cos θ = (tr D − 1)/2.
pub fn rotation_angle(d: &Matrix3<f64>) -> f64 {
    small_rotation(d).norm().atan2(0.5 * (d.trace() - 1.0))
}

/// The rotation vector θ·axis of the rotation D (angle < π), by atan2.
pub fn rotation_vector(d: &Matrix3<f64>) -> Vector3<f64> {
    let v = small_rotation(d);
    let s = v.norm();
    if s == 0.0 {
        return Vector3::zeros();
    }
    v * (rotation_angle(d) / s)
}

pub use crate::test_support::{
    f64s as numbers, matrix_of as matrix, vector_of as vector, vectors_of as vectors,
};

/// The grid of Huynh's Fig. 2(a): θ0 = 40°, deviation 0–180° and difference −40°…140° in 181
/// steps each (1° apart), with its θ0.
pub fn huynh_fig_2a() -> (IsoErrorGrid, f64) {
    let theta0 = 40f64.to_radians();
    let deviation = Axis {
        min: 0.0,
        max: std::f64::consts::PI,
        steps: 181,
    };
    let difference = Axis {
        min: (-40f64).to_radians(),
        max: 140f64.to_radians(),
        steps: 181,
    };
    let grid = iso_error_grid(theta0, &deviation, &difference).expect("Fig. 2(a) is valid");
    (grid, theta0)
}

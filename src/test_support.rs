//! Test support shared by the unit tests (as `crate::test_support`), the integration tests and
//! the benchmarks (each includes this file with `#[path]`): seeded random rotations, unit
//! vectors and point clouds, and nalgebra values read out of (and written into) JSON.
//!
//! Random rotations are uniform on SO(3) (Haar measure): the unit quaternion of four standard
//! normal samples is uniform on S³ (the normal distribution is rotation invariant), and
//! S³ → SO(3) is two-to-one and measure-preserving.
#![allow(dead_code)]

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde_json::{Value, json};

/// The seeded generator of every test.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Three standard normal samples.
pub fn gaussian_vector(rng: &mut impl Rng) -> Vector3<f64> {
    Vector3::from_fn(|_, _| rng.sample(StandardNormal))
}

/// A unit vector uniform on the sphere (a normal sample, normalised).
pub fn random_unit(rng: &mut impl Rng) -> Vector3<f64> {
    loop {
        let v = gaussian_vector(rng);
        if v.norm() > 1e-3 {
            return v.normalize();
        }
    }
}

/// A rotation uniform on SO(3), as a unit quaternion.
pub fn random_quaternion(rng: &mut impl Rng) -> UnitQuaternion<f64> {
    let q = Quaternion::new(
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
    );
    UnitQuaternion::from_quaternion(q)
}

/// A rotation uniform on SO(3), as a matrix.
pub fn random_rotation(rng: &mut impl Rng) -> Matrix3<f64> {
    random_quaternion(rng).to_rotation_matrix().into_inner()
}

/// A rotation about a uniform axis by an angle uniform in `[0, max_angle)`.
pub fn random_rotation_within(rng: &mut impl Rng, max_angle: f64) -> Matrix3<f64> {
    let axis = random_unit(rng);
    UnitQuaternion::from_scaled_axis(axis * rng.random_range(0.0..max_angle))
        .to_rotation_matrix()
        .into_inner()
}

/// A vector uniform in the cube `[−half_width, half_width)³`.
pub fn random_vector(rng: &mut impl Rng, half_width: f64) -> Vector3<f64> {
    Vector3::from_fn(|_, _| rng.random_range(-half_width..half_width))
}

/// `n` points uniform in the cube `[−spread, spread)³`.
pub fn random_points(rng: &mut impl Rng, n: usize, spread: f64) -> Vec<Vector3<f64>> {
    (0..n).map(|_| random_vector(rng, spread)).collect()
}

/// The numbers of a JSON array (panics on anything else: a test failure).
pub fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap_or_else(|| panic!("not a number: {x}")))
        .collect()
}

/// The rows of a JSON matrix.
pub fn rows_of(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(f64s)
        .collect()
}

/// A row-major JSON 3×3 matrix as a nalgebra matrix.
pub fn matrix_of(v: &Value) -> Matrix3<f64> {
    let rows = rows_of(v);
    Matrix3::from_fn(|r, c| rows[r][c])
}

/// A JSON `[x, y, z]` as a nalgebra vector.
pub fn vector_of(v: &Value) -> Vector3<f64> {
    let x = f64s(v);
    assert_eq!(x.len(), 3, "not a 3-vector: {v}");
    Vector3::new(x[0], x[1], x[2])
}

/// A JSON list of `[x, y, z]` as nalgebra vectors.
pub fn vectors_of(v: &Value) -> Vec<Vector3<f64>> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(vector_of)
        .collect()
}

/// Parses a reference file of `tests/data/` (given with `include_str!`).
pub fn reference(json: &str) -> Value {
    serde_json::from_str(json).unwrap_or_else(|e| panic!("reference JSON: {e}"))
}

/// A matrix as JSON rows.
pub fn json_rows(m: &Matrix3<f64>) -> Value {
    json!(
        (0..3)
            .map(|r| [m[(r, 0)], m[(r, 1)], m[(r, 2)]])
            .collect::<Vec<_>>()
    )
}

/// Points as a JSON list of `[x, y, z]`.
pub fn json_points(p: &[Vector3<f64>]) -> Value {
    json!(p.iter().map(|v| [v.x, v.y, v.z]).collect::<Vec<_>>())
}

/// A unit quaternion as JSON `[w, x, y, z]`.
pub fn json_wxyz(q: &UnitQuaternion<f64>) -> Value {
    json!([q.w, q.i, q.j, q.k])
}

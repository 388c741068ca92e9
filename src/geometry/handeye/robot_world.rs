//! Robot-world/hand-eye calibration AX = ZB as OpenCV's `calibrateRobotWorldHandEye`
//! computes it: A = world_to_camera, B = base_to_gripper (one pair per pose, no motions), the
//! unknowns X = base_to_world and Z = gripper_to_camera, by Shah's Kronecker-product SVD or
//! by Li, Wang & Wu's linear system.
//!
//! ```text
//! A_i X = Z B_i:   R_A R_X = R_Z R_B,   R_A t_X + t_A = R_Z t_B + t_Z
//! shah   T = Σ R_B ⊗ R_A (9 × 9) = U Σ Vᵀ,   R_X ∝ mat(v₁), R_Z ∝ mat(u₁)  (column-major)
//!        then [−R_A  I₃] (t_X, t_Z) = t_A − R_Z t_B, least squares             [Shah13]
//! li     ⎡ R_A ⊗ I₃   −I₃ ⊗ R_Bᵀ    0     0 ⎤ ⎡vec R_X⎤   ⎡ 0 ⎤
//!        ⎣    0        I₃ ⊗ t_Bᵀ  −R_A   I₃ ⎦ ⎢vec R_Z⎥ = ⎣t_A⎦  (vec row-major)  [Li10 eq 19]
//!                                            ⎣t_X, t_Z⎦
//! ```
//!
//! Both linear rotation estimates are then made rotations as OpenCV's `normalizeRotation`
//! does (the nearest rotation to sign(det)·M); Li's translations are those of the linear
//! solution, as in OpenCV.

// Indexing here is over fixed-size matrices and vectors with constant indices and loop
// counters bounded by their sizes, never with data: the crate-wide `indexing_slicing` lint is
// relaxed for this module.
#![allow(clippy::indexing_slicing)]

use super::RigidTransform;
use super::error::Unsolvable;
use super::lstsq::{LeastSquares, svd};
use super::motions::Rigid;
use super::simultaneous::{matrix_from_row_major, normalize_rotation};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// X and Z of one robot-world calibration.
pub(super) struct RobotWorldEstimate {
    /// base_to_world.
    pub(super) x: RigidTransform,
    /// gripper_to_camera.
    pub(super) z: RigidTransform,
}

/// The Kronecker product R_B ⊗ R_A: (R_B ⊗ R_A)[(3i + k, 3j + l)] = R_B[(i, j)] R_A[(k, l)].
fn kronecker(b: &Matrix3<f64>, a: &Matrix3<f64>) -> SMatrix<f64, 9, 9> {
    SMatrix::from_fn(|r, c| b[(r / 3, c / 3)] * a[(r % 3, c % 3)])
}

/// Shah's method.
pub(super) fn shah(a: &[Rigid], b: &[Rigid]) -> Result<RobotWorldEstimate, Unsolvable> {
    let t = a
        .iter()
        .zip(b)
        .fold(SMatrix::<f64, 9, 9>::zeros(), |t, (a, b)| {
            t + kronecker(&b.r, &a.r)
        });
    let svd = svd(&t).ok_or(Unsolvable::NonFiniteResult)?;
    // R_X(j, i) = v₁[3i + j], R_Z(j, i) = u₁[3i + j]: the vecs are column-major [Shah13]
    let rx = Matrix3::from_fn(|r, c| svd.v[(3 * c + r, 0)]);
    let rz = Matrix3::from_fn(|r, c| svd.u[(3 * c + r, 0)]);
    let (rx, rz) = (normalize_rotation(&rx)?, normalize_rotation(&rz)?);
    let mut ls = LeastSquares::<6>::new();
    for (a, b) in a.iter().zip(b) {
        let mut rows = SMatrix::<f64, 3, 6>::zeros();
        rows.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-a.r));
        rows.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&Matrix3::identity());
        ls.add_rows(&rows, &(a.t - rz * b.t));
    }
    let x = ls.solve().ok_or(Unsolvable::NonFiniteResult)?;
    Ok(RobotWorldEstimate {
        x: RigidTransform {
            rotation: rx,
            translation: Vector3::new(x[0], x[1], x[2]),
        },
        z: RigidTransform {
            rotation: rz,
            translation: Vector3::new(x[3], x[4], x[5]),
        },
    })
}

/// The 12 × 24 rows of one pose of Li's system [Li10 eq 19].
fn li_rows(a: &Rigid, b: &Rigid) -> SMatrix<f64, 12, 24> {
    let mut rows = SMatrix::<f64, 12, 24>::zeros();
    for i in 0..3 {
        for k in 0..3 {
            for j in 0..3 {
                // R_A ⊗ I₃
                rows[(3 * i + k, 3 * j + k)] = a.r[(i, j)];
            }
            for l in 0..3 {
                // −I₃ ⊗ R_Bᵀ
                rows[(3 * i + k, 9 + 3 * i + l)] = -b.r[(l, k)];
            }
        }
        for l in 0..3 {
            // I₃ ⊗ t_Bᵀ
            rows[(9 + i, 9 + 3 * i + l)] = b.t[l];
        }
        rows[(9 + i, 21 + i)] = 1.0;
    }
    rows.fixed_view_mut::<3, 3>(9, 18).copy_from(&(-a.r));
    rows
}

/// Li, Wang and Wu's method.
pub(super) fn li(a: &[Rigid], b: &[Rigid]) -> Result<RobotWorldEstimate, Unsolvable> {
    let mut ls = LeastSquares::<24>::new();
    for (a, b) in a.iter().zip(b) {
        let mut rhs = SVector::<f64, 12>::zeros();
        rhs.fixed_rows_mut::<3>(9).copy_from(&a.t);
        ls.add_rows(&li_rows(a, b), &rhs);
    }
    let x = ls.solve().ok_or(Unsolvable::NonFiniteResult)?;
    Ok(RobotWorldEstimate {
        x: RigidTransform {
            rotation: normalize_rotation(&matrix_from_row_major(&x, 0))?,
            translation: Vector3::new(x[18], x[19], x[20]),
        },
        z: RigidTransform {
            rotation: normalize_rotation(&matrix_from_row_major(&x, 9))?,
            translation: Vector3::new(x[21], x[22], x[23]),
        },
    })
}

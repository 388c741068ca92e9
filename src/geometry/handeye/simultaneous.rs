//! The methods that solve the rotation and the translation of X together, as OpenCV's
//! `calibrateHandEye` computes them: Andreff–Horaud–Espiau's linear system in vec(R_X) and
//! t_X, and Daniilidis's dual quaternions.
//!
//! ```text
//! andreff     ⎡ I₉ − R_A ⊗ R_B    0      ⎤ ⎡vec R_X⎤   ⎡ 0 ⎤      (vec row-major)   [Andreff99 eq 10]
//!             ⎣ I₃ ⊗ t_Bᵀ      I₃ − R_A ⎦ ⎣  t_X  ⎦ = ⎣t_A⎦,    R_X ← the nearest rotation [Andreff99 eq 15]
//! daniilidis  ⎡ a − b    [a + b]×     0        0     ⎤ ⎡q ⎤
//!             ⎣ a′ − b′  [a′ + b′]×   a − b  [a + b]× ⎦ ⎣q′⎦ = 0  (6 rows a motion)  [Daniilidis99 eq 31]
//!             (q, q′) = λ₁ v₇ + λ₂ v₈ (the two smallest right singular vectors) with
//!             ‖q‖ = 1 and q·q′ = 0: a quadratic in s = λ₁/λ₂              [Daniilidis99 eqs 34–35]
//! ```
//!
//! (a, a′) is the dual quaternion (q_A, ½ (0, t_A) ⊗ q_A) of A without its scalar parts, q_A
//! with w ≥ 0; likewise (b, b′) for B. The roots are taken in a cancellation-free form, and
//! of the two the one OpenCV takes wherever OpenCV's choice is not fooled by round-off (see
//! [`daniilidis`]).

// Indexing here is over fixed-size matrices and vectors with constant indices and loop
// counters bounded by their sizes, never with data: the crate-wide `indexing_slicing` lint is
// relaxed for this module.
#![allow(clippy::indexing_slicing)]

use super::RigidTransform;
use super::error::Unsolvable;
use super::lstsq::LeastSquares;
use super::motions::{Motion, Rigid};
use super::separable::{Estimate, positive_w, skew};
use crate::geometry::fit::nearest_rotation;
use crate::geometry::rotation::{UnitQuat, quat_mul};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3, Vector4};

/// OpenCV's `normalizeRotation` refuses a linear rotation estimate with |det| below this
/// (`FLT_EPSILON`): it is too close to singular to be scaled to det = 1.
pub const SINGULAR_ROTATION_DETERMINANT: f64 = f32::EPSILON as f64;

/// OpenCV's `normalizeRotation`: the nearest rotation to sign(det M)·M (the scale OpenCV
/// applies first, |det|^(−1/3), changes no singular vector) [Kanatani94 Thm 1, eq 13].
pub(super) fn normalize_rotation(m: &Matrix3<f64>) -> Result<Matrix3<f64>, Unsolvable> {
    let determinant = m.determinant();
    if determinant.is_nan() || determinant.abs() < SINGULAR_ROTATION_DETERMINANT {
        return Err(Unsolvable::SingularLinearRotation { determinant });
    }
    Ok(nearest_rotation(&(m * determinant.signum())))
}

/// The 3 × 3 matrix whose rows are `values[offset..offset + 9]` (a row-major vec).
pub(super) fn matrix_from_row_major<const P: usize>(
    values: &SVector<f64, P>,
    offset: usize,
) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| values[offset + 3 * r + c])
}

/// Andreff–Horaud–Espiau's linear system for (vec R_X, t_X), then the nearest rotation.
pub(super) fn andreff(motions: &[Motion]) -> Result<Estimate, Unsolvable> {
    let mut ls = LeastSquares::<12>::new();
    for m in motions {
        let (rows, rhs) = andreff_rows(m);
        ls.add_rows(&rows, &rhs); // [Andreff99 eq 10]
    }
    let x = ls.solve().ok_or(Unsolvable::NonFiniteResult)?;
    let rotation = normalize_rotation(&matrix_from_row_major(&x, 0))?; // [Andreff99 eq 15]
    let translation = Vector3::new(x[9], x[10], x[11]);
    Ok(Estimate {
        x: RigidTransform {
            rotation,
            translation,
        },
        reflection_corrected: false,
        motions_used: motions.len(),
    })
}

/// The 12 rows of one motion in Andreff's system and their right-hand sides
/// [Andreff99 eq 10].
pub(super) fn andreff_rows(m: &Motion) -> (SMatrix<f64, 12, 12>, SVector<f64, 12>) {
    let (ra, rb) = (&m.a.r, &m.b.r);
    let mut rows = SMatrix::<f64, 12, 12>::zeros();
    // I₉ − R_A ⊗ R_B: (R_A ⊗ R_B)[(3i + k, 3j + l)] = R_A[(i, j)] R_B[(k, l)]
    for (i, j, k, l) in kronecker_indices() {
        rows[(3 * i + k, 3 * j + l)] = -ra[(i, j)] * rb[(k, l)];
    }
    for d in 0..9 {
        rows[(d, d)] += 1.0;
    }
    // I₃ ⊗ t_Bᵀ and I₃ − R_A
    for i in 0..3 {
        for l in 0..3 {
            rows[(9 + i, 3 * i + l)] = m.b.t[l];
        }
    }
    rows.fixed_view_mut::<3, 3>(9, 9)
        .copy_from(&(Matrix3::identity() - ra));
    let mut rhs = SVector::<f64, 12>::zeros();
    rhs.fixed_rows_mut::<3>(9).copy_from(&m.a.t);
    (rows, rhs)
}

/// Every (i, j, k, l) in 0..3⁴, i slowest.
fn kronecker_indices() -> impl Iterator<Item = (usize, usize, usize, usize)> {
    (0..81).map(|n| (n / 27, (n / 9) % 3, (n / 3) % 3, n % 3))
}

/// The dual quaternion (q, ½ (0, t) ⊗ q) of a rigid transform, q with w ≥ 0.
fn dual_quaternion(x: &Rigid) -> (Vector4<f64>, Vector4<f64>) {
    let q = positive_w(&x.q);
    let t = [0.0, x.t.x, x.t.y, x.t.z];
    let qt = quat_mul(&t, &[q[0], q[1], q[2], q[3]]);
    (q, Vector4::from(qt) * 0.5)
}

/// The 6 × 8 rows of one motion [Daniilidis99 eq 31].
fn daniilidis_rows(m: &Motion) -> SMatrix<f64, 6, 8> {
    let ((qa, qa_), (qb, qb_)) = (dual_quaternion(&m.a), dual_quaternion(&m.b));
    let (a, b) = (qa.fixed_rows::<3>(1), qb.fixed_rows::<3>(1));
    let (a_, b_) = (qa_.fixed_rows::<3>(1), qb_.fixed_rows::<3>(1));
    let mut s = SMatrix::<f64, 6, 8>::zeros();
    s.fixed_view_mut::<3, 1>(0, 0).copy_from(&(a - b));
    s.fixed_view_mut::<3, 3>(0, 1).copy_from(&skew(&(a + b)));
    s.fixed_view_mut::<3, 1>(3, 0).copy_from(&(a_ - b_));
    s.fixed_view_mut::<3, 3>(3, 1).copy_from(&skew(&(a_ + b_)));
    s.fixed_view_mut::<3, 1>(3, 4).copy_from(&(a - b));
    s.fixed_view_mut::<3, 3>(3, 5).copy_from(&skew(&(a + b)));
    s
}

/// The two directions (λ₁, λ₂) with a λ₁² + b λ₁λ₂ + c λ₂² = 0, unnormalised: (q, a) and
/// (c, q) for q = −(b + sgn(b)√(b² − 4ac))/2, i.e. the roots s = λ₁/λ₂ = q/a and c/q of the
/// quadratic without its cancellation and without dividing by a (a = 0 is the direction
/// (1, 0), where OpenCV divides by zero). `None` without a real root.
fn null_directions(a: f64, b: f64, c: f64) -> Option<[(f64, f64); 2]> {
    let discriminant = b * b - 4.0 * a * c;
    if discriminant.is_nan() || discriminant < 0.0 {
        return None;
    }
    let q = -0.5 * (b + b.signum() * discriminant.sqrt());
    Some([(q, a), (c, q)])
}

/// Daniilidis's dual-quaternion solution, as OpenCV computes it.
///
/// Of the two directions x = λ₁ v₇ + λ₂ v₈ with q·q′ = 0, OpenCV keeps the one with the larger
/// ‖λ₁ u₁ + λ₂ u₂‖² at λ₂ = 1; this keeps the one with the larger ‖u‖²/‖x‖² (v₇ ⊥ v₈, so
/// ‖x‖² = λ₁² + λ₂²). One of the two is (0, q) up to noise, with u at round-off; where the
/// choices differ, OpenCV's λ₂ = 1 scaling has inflated that spurious one past the true one
/// (a null space exactly two-dimensional, noise-free, with v₇ near (0, q): OpenCV then
/// returns a meaningless X). Elsewhere both keep the same direction, and X is the same.
pub(super) fn daniilidis(motions: &[Motion]) -> Result<Estimate, Unsolvable> {
    let mut ls = LeastSquares::<8>::new();
    let zero = SVector::<f64, 6>::zeros();
    for m in motions {
        ls.add_rows(&daniilidis_rows(m), &zero);
    }
    let svd = ls.svd().ok_or(Unsolvable::NonFiniteResult)?;
    let (v7, v8): (SVector<f64, 8>, SVector<f64, 8>) =
        (svd.v.column(6).into(), svd.v.column(7).into());
    let (u1, v1) = (v7.fixed_rows::<4>(0), v7.fixed_rows::<4>(4));
    let (u2, v2) = (v8.fixed_rows::<4>(0), v8.fixed_rows::<4>(4));
    // q·q′ = 0 for (q, q′) = λ₁ v₇ + λ₂ v₈ [Daniilidis99 eq 34]
    let directions = null_directions(u1.dot(&v1), u1.dot(&v2) + u2.dot(&v1), u2.dot(&v2))
        .ok_or(Unsolvable::NoDualQuaternion)?;
    // ‖q‖² = ‖λ₁ u₁ + λ₂ u₂‖², relative to ‖x‖² = λ₁² + λ₂² [Daniilidis99 eq 35]
    let rotation_part = |(l1, l2): (f64, f64)| (u1 * l1 + u2 * l2).norm_squared();
    let share = |d: (f64, f64)| {
        let length = d.0 * d.0 + d.1 * d.1;
        if length > 0.0 {
            rotation_part(d) / length
        } else {
            -1.0 // (0, 0): no direction
        }
    };
    let [first, second] = directions;
    let (l1, l2) = if share(first) > share(second) {
        first
    } else {
        second
    };
    let norm = rotation_part((l1, l2)).sqrt();
    if norm.is_nan() || norm == 0.0 {
        return Err(Unsolvable::NoDualQuaternion);
    }
    let dq = (v7 * l1 + v8 * l2) / norm;
    let q = [dq[0], dq[1], dq[2], dq[3]];
    let q_ = [dq[4], dq[5], dq[6], dq[7]];
    let rotation = UnitQuat::from_wxyz(q)
        .map_err(|_| Unsolvable::NonFiniteResult)?
        .to_matrix();
    // t = 2 q′ ⊗ q*
    let t = quat_mul(&q_, &[q[0], -q[1], -q[2], -q[3]]);
    Ok(Estimate {
        x: RigidTransform {
            rotation,
            translation: Vector3::new(2.0 * t[1], 2.0 * t[2], 2.0 * t[3]),
        },
        reflection_corrected: false,
        motions_used: motions.len(),
    })
}

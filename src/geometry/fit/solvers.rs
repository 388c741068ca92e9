//! The three solutions of Problem 2, tr(RᵀK) → max over proper rotations (Kanatani 1994
//! Theorems 1–3: SVD, polar decomposition with a Newton polish, Horn's quaternion), and the
//! canonical optimum of rank K = 1 (Lemma 1).
// Indexing here is over fixed-size 3×3 / 4×4 matrices with constant indices, never with data:
// the crate-wide `indexing_slicing` lint is relaxed for this module.
#![allow(clippy::indexing_slicing)]

use crate::geometry::linalg::vectors::unit_orthogonal_part;
use crate::geometry::linalg::{Svd3, any_perpendicular, symmetric_eigen};
use nalgebra::{Matrix3, Matrix4, Rotation3, Vector3};

/// [`newton_polish`]: iterations (quadratic convergence: from the ε·σ₁²/σ₂² error of the
/// eigen route, 1–3 steps reach round-off while σ₂/σ₁ ≳ 1e-7).
const NEWTON_MAX_ITERATIONS: usize = 6;

/// [`newton_polish`]: step halvings before a step is given up.
const NEWTON_MAX_HALVINGS: usize = 8;

/// [`newton_polish`]: a step this small (radians) is round-off; the iteration has converged.
const NEWTON_CONVERGED_STEP: f64 = 8.0 * f64::EPSILON;

/// [`newton_polish`]: tr(RᵀK) is evaluated with a rounding error of a few ε·‖K‖_F, so a step
/// that lowers it by less than this does not lower it.
const NEWTON_OBJECTIVE_SLACK: f64 = 8.0 * f64::EPSILON;

/// Minimal-rotation construction: the bisector of two unit vectors a, b is used directly
/// while ‖a + b‖ ≥ 1 (angle ≤ 120°, bisector well conditioned); beyond, the construction goes
/// through −a first.
const BISECTOR_MIN_NORM: f64 = 1.0;

/// Theorem 1: R = V diag(1, 1, det(VUᵀ)) Uᵀ [Kanatani94 Thm 1, eq 13].
pub(super) fn svd_rotation(svd: &Svd3) -> Matrix3<f64> {
    let [v1, v2, v3] = svd.v;
    let [u1, u2, u3] = svd.u;
    v1 * u1.transpose() + v2 * u2.transpose() + (svd.det_vu * v3) * u3.transpose()
}

/// Theorem 2: K = V S, S = (KᵀK)^½, R = V (I + (det V − 1) u_m u_mᵀ)
/// [Kanatani94 Thm 2, eqs 15–16].
///
/// S is taken from the symmetric eigen-decomposition KᵀK = Σ λᵢ uᵢuᵢᵀ (u₃ = u_m for the
/// smallest λ), S = Σ √λᵢ uᵢuᵢᵀ and V = K S⁻¹ = Σ (K uᵢ / √λᵢ) uᵢᵀ. Departures, for
/// accuracy only (equal in exact arithmetic): √λᵢ is evaluated as ‖K uᵢ‖ (√λ of a tiny
/// eigenvalue of KᵀK has lost half its digits), the second column is orthogonalised to the
/// first, and the third is ±(first × second) with the sign of K u₃ — K u₃ / √λ₃ would carry
/// an error ε·σ₁/σ₃. For rank 2, S is singular and V is completed with det V = +1 (any
/// completion is a polar factor, and this one needs no correction). The corrected R is then
/// polished by [`newton_polish`], since eigenvectors of the formed KᵀK are only accurate to
/// ε·σ₁²/σ₂² (nearly collinear points).
pub(super) fn polar_rotation(k: &Matrix3<f64>, rank: usize) -> Matrix3<f64> {
    let (_, e) = symmetric_eigen(&(k.transpose() * k)); // S² = KᵀK, eigenvalues descending
    let u: [Vector3<f64>; 3] = [e.column(0).into(), e.column(1).into(), e.column(2).into()];
    let ku = u.map(|ui| k * ui);
    let v1 = ku[0] / ku[0].norm(); // rank ≥ 2 here, so ‖K u₁‖ = σ₁ > 0
    let v2 = unit_orthogonal_part(&ku[1], &v1);
    let w = v1.cross(&v2);
    let v3 = if rank == 3 {
        if w.dot(&ku[2]) < 0.0 { -w } else { w }
    } else {
        w * e.determinant().signum()
    };
    let v = v1 * u[0].transpose() + v2 * u[1].transpose() + v3 * u[2].transpose(); // V = K S⁻¹
    let r = if v.determinant() < 0.0 {
        // [Kanatani94 Thm 2, eq 16]: det V = −1 ⇒ R = V (I − 2 u_m u_mᵀ).
        v * (Matrix3::identity() - 2.0 * u[2] * u[2].transpose())
    } else {
        v
    };
    newton_polish(r, k)
}

/// Newton iteration on the stationarity condition of tr(RᵀK) over rotations: the maximiser
/// makes M = RᵀK symmetric [Kanatani94 Lemma 2, eq 10]. With R ← R exp(\[e\]×),
///
/// ```text
/// tr(RᵀK) ≈ tr M + 2 aᵀe − ½ eᵀ H e,   a = vee(asym M),  H = tr S · I − S,  S = sym M
/// e = 2 H⁻¹ a
/// ```
///
/// H is the Hessian on SO(3) (eigenvalues σ₂ ± σ₃, σ₁ ± σ₃, σ₁ + σ₂ at the optimum).
/// Departure, for accuracy only: eigenvectors of the formed KᵀK carry errors ε·σ₁²/σ₂², which
/// these steps reduce to the ε·σ₁/(σ₂ ± σ₃) of a direct SVD, so that all three methods agree
/// to round-off. Guarded: a step is taken only while H is positive definite (near a maximum),
/// halved until tr(RᵀK) does not decrease, and the iteration stops once the step is round-off.
fn newton_polish(mut r: Matrix3<f64>, k: &Matrix3<f64>) -> Matrix3<f64> {
    let objective = |r: &Matrix3<f64>| (r.transpose() * k).trace();
    let slack = NEWTON_OBJECTIVE_SLACK * k.norm();
    let mut value = objective(&r);
    for _ in 0..NEWTON_MAX_ITERATIONS {
        let m = r.transpose() * k;
        let asym = (m - m.transpose()) * 0.5;
        let gradient = Vector3::new(asym[(2, 1)], asym[(0, 2)], asym[(1, 0)]) * 2.0;
        let s = (m + m.transpose()) * 0.5;
        let Some(cholesky) = (Matrix3::identity() * s.trace() - s).cholesky() else {
            break;
        };
        let mut step = cholesky.solve(&gradient);
        if !step.iter().all(|x| x.is_finite()) {
            break;
        }
        let mut accepted = None;
        for _ in 0..NEWTON_MAX_HALVINGS {
            let candidate = r * Rotation3::new(step).into_inner();
            let candidate_value = objective(&candidate);
            if candidate_value >= value - slack {
                accepted = Some((candidate, candidate_value));
                break;
            }
            step *= 0.5;
        }
        let Some((candidate, candidate_value)) = accepted else {
            break;
        };
        r = candidate;
        value = value.max(candidate_value);
        if step.norm() <= NEWTON_CONVERGED_STEP {
            break;
        }
    }
    r
}

/// Theorem 3 (Horn): R from the unit eigenvector of K̂ for its largest eigenvalue
/// [Kanatani94 Thm 3, eqs 18–19].
pub(super) fn quaternion_rotation(k: &Matrix3<f64>) -> Matrix3<f64> {
    let m = |i: usize, j: usize| k[(i - 1, j - 1)]; // 1-based, as printed in eq 19
    #[rustfmt::skip]
    let k_hat = Matrix4::new( // [Kanatani94 eq 19]
        m(1, 1) + m(2, 2) + m(3, 3), m(3, 2) - m(2, 3),            m(1, 3) - m(3, 1),            m(2, 1) - m(1, 2),
        m(3, 2) - m(2, 3),           m(1, 1) - m(2, 2) - m(3, 3),  m(1, 2) + m(2, 1),            m(3, 1) + m(1, 3),
        m(1, 3) - m(3, 1),           m(1, 2) + m(2, 1),            -m(1, 1) + m(2, 2) - m(3, 3), m(2, 3) + m(3, 2),
        m(2, 1) - m(1, 2),           m(3, 1) + m(1, 3),            m(2, 3) + m(3, 2),            -m(1, 1) - m(2, 2) + m(3, 3),
    );
    let (_, e) = symmetric_eigen(&k_hat); // descending: column 0 is the largest eigenvalue
    let q = e.column(0);
    let norm = q.norm();
    let (q0, q1, q2, q3) = (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm);
    #[rustfmt::skip]
    let r = Matrix3::new( // [Kanatani94 eq 18]
        q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2.0 * (q1 * q2 - q0 * q3),             2.0 * (q1 * q3 + q0 * q2),
        2.0 * (q2 * q1 + q0 * q3),             q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2.0 * (q2 * q3 - q0 * q1),
        2.0 * (q3 * q1 - q0 * q2),             2.0 * (q3 * q2 + q0 * q1),             q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3,
    );
    r
}

/// The smallest rotation taking unit `from` onto unit `to`, as a product of half-turns
/// H(x) = 2xxᵀ − I: H(h) H(from) with h the bisector rotates by twice the angle between
/// `from` and h. Beyond 120° `from` is first sent to −`from` by a half-turn about a
/// perpendicular axis, keeping the bisector well conditioned. The result is the same for
/// (−from, −to), so it does not depend on the sign convention of the singular vectors.
pub(super) fn rotation_taking(from: &Vector3<f64>, to: &Vector3<f64>) -> Matrix3<f64> {
    let half_turn = |x: &Vector3<f64>| 2.0 * x * x.transpose() - Matrix3::identity();
    let sum = from + to;
    let sum_norm = sum.norm();
    if sum_norm >= BISECTOR_MIN_NORM {
        half_turn(&(sum / sum_norm)) * half_turn(from)
    } else {
        let difference = to - from;
        let h = difference / difference.norm();
        half_turn(&h) * half_turn(from) * half_turn(&any_perpendicular(from))
    }
}

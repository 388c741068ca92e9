//! The methods that find the rotation of X first and its translation after, from the same
//! linear least squares: Kanatani's SVD fit of the motions' rotation vectors, and OpenCV's
//! Tsai–Lenz, Park–Martin and Horaud–Dornaika, as `calibrateHandEye` computes them.
//!
//! ```text
//! rotation vectors  A X = X B  ⇒  R_A = R_X R_B R_Xᵀ  ⇒  a = R_X b     (a, b: θ·axis)
//! kanatani   K = Σ wₖ aₖ bₖᵀ = V Λ Uᵀ,   R_X = V diag(1, 1, det(VUᵀ)) Uᵀ      [Kanatani94 Thm 1]
//! park       M = Σ b aᵀ = Kᵀ,   R_X = (MᵀM)^(−1/2) Mᵀ = V Uᵀ                  [Park94]
//! tsai       [P_A + P_B]× P′ = P_B − P_A,  P = 2 q_xyz,  q_X ∝ (1, P′)         [Tsai89 eqs 12, 14]
//! horaud     Σ (Q(q_A) − W(q_B))ᵀ(Q(q_A) − W(q_B)) q_X = λ_min q_X             [Horaud95 App. A]
//! translation  (R_A − I) t_X = R_X t_B − t_A, least squares over the motions  [Tsai89 eq 15]
//! ```
//!
//! Park's formula is the orthogonal polar factor of K without Kanatani's determinant
//! correction: when det K < 0 (few, small or noisy motions) it is a reflection, det = −1.
//! OpenCV returns that reflection; so does `park` here, so as to reproduce OpenCV, and
//! `kanatani` returns the best proper rotation instead. The two are equal whenever det K > 0.
//!
//! Tsai as OpenCV 4.14 runs it discards a motion unless both ‖P_A‖ and ‖P_B‖ lie in
//! [0.3, 1.7] (2 sin(θ/2): rotations of 17.2°–116.4°), and fails with fewer than two left.
//! Quaternions are taken with w ≥ 0 (OpenCV's `rot2quat` with the sign of w made positive,
//! as OpenCV 4.14 does before Horaud's and Daniilidis's matrices are formed). Both facts were
//! established against opencv-python 4.14's answers (the older `calibration_handeye.cpp` has
//! neither, and gives other results); an exact tie at 0.3 or 1.7 has probability zero.

// Indexing here is over fixed-size matrices and vectors with constant indices and loop
// counters bounded by their sizes, never with data: the crate-wide `indexing_slicing` lint is
// relaxed for this module.
#![allow(clippy::indexing_slicing)]

use super::RigidTransform;
use super::error::Unsolvable;
use super::lstsq::LeastSquares;
use super::motions::Motion;
use crate::geometry::fit::RotationFit;
use crate::geometry::linalg::scaling::scaled_to_unit_range;
use crate::geometry::linalg::{svd3, symmetric_eigen};
use crate::geometry::rotation::UnitQuat;
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

/// OpenCV's Tsai keeps a motion when ‖2 q_xyz‖ = 2 sin(θ/2) is at least this for both A and
/// B (θ ≥ 17.2°): smaller rotations have axes too noisy to use (OpenCV 4.14
/// `calibrateHandEyeTsai`).
pub const TSAI_MIN_ROTATION: f64 = 0.3;

/// … and at most this (θ ≤ 116.4°), where the axis form of eq 12 loses conditioning.
pub const TSAI_MAX_ROTATION: f64 = 1.7;

/// OpenCV's Tsai needs at least this many informative motions.
pub const TSAI_MIN_MOTIONS: usize = 2;

/// The estimate of a method, before its residuals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Estimate {
    /// X.
    pub(super) x: RigidTransform,
    /// Kanatani's determinant correction was applied (the unconstrained fit was improper).
    pub(super) reflection_corrected: bool,
    /// The motions the estimate used (Tsai drops uninformative ones).
    pub(super) motions_used: usize,
}

/// The skew matrix [v]× with [v]× w = v × w.
pub(super) fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The components [w, x, y, z] of q with w ≥ 0.
pub(super) fn positive_w(q: &UnitQuat) -> Vector4<f64> {
    Vector4::from(q.canonical())
}

/// The least-squares translation of X: (R_A − I) t = R t_B − t_A over the weighted motions,
/// each equation scaled by √w [Tsai89 eq 15].
fn translation<'a>(
    motions: impl Iterator<Item = (&'a Motion, f64)>,
    r: &Matrix3<f64>,
) -> Result<Vector3<f64>, Unsolvable> {
    let mut ls = LeastSquares::<3>::new();
    for (m, w) in motions {
        let s = w.sqrt();
        ls.add_rows(
            &((m.a.r - Matrix3::identity()) * s),
            &((r * m.b.t - m.a.t) * s),
        );
    }
    ls.solve().ok_or(Unsolvable::NonFiniteResult)
}

fn estimate(
    rotation: Matrix3<f64>,
    translation: Vector3<f64>,
    reflection_corrected: bool,
    motions_used: usize,
) -> Estimate {
    Estimate {
        x: RigidTransform {
            rotation,
            translation,
        },
        reflection_corrected,
        motions_used,
    }
}

/// Kanatani: the rotation of Theorem 1 on K (already fitted: `fit`), then the weighted
/// translation.
pub(super) fn kanatani(
    motions: &[Motion],
    weights: Option<&[f64]>,
    fit: &RotationFit,
) -> Result<Estimate, Unsolvable> {
    let weight = |k: usize| weights.and_then(|w| w.get(k)).copied().unwrap_or(1.0);
    let weighted = motions.iter().enumerate().map(|(k, m)| (m, weight(k)));
    let t = translation(weighted, &fit.rotation)?;
    let used = (0..motions.len()).filter(|&k| weight(k) > 0.0).count();
    Ok(estimate(fit.rotation, t, fit.reflection_corrected, used))
}

/// Tsai–Lenz as OpenCV 4.14 computes it.
pub(super) fn tsai(motions: &[Motion]) -> Result<Estimate, Unsolvable> {
    let informative =
        |p: &Vector3<f64>| (TSAI_MIN_ROTATION..=TSAI_MAX_ROTATION).contains(&p.norm());
    let kept: Vec<(&Motion, Vector3<f64>, Vector3<f64>)> = motions
        .iter()
        .map(|m| {
            // P = 2 q_xyz = 2 sin(θ/2)·axis, the modified Rodrigues vector of [Tsai89]
            let (pa, pb) = (positive_w(&m.a.q), positive_w(&m.b.q));
            (m, 2.0 * pa.fixed_rows::<3>(1), 2.0 * pb.fixed_rows::<3>(1))
        })
        .filter(|(_, pa, pb)| informative(pa) && informative(pb))
        .collect();
    if kept.len() < TSAI_MIN_MOTIONS {
        return Err(Unsolvable::TooFewInformativeMotions {
            found: kept.len(),
            needed: TSAI_MIN_MOTIONS,
        });
    }
    let mut ls = LeastSquares::<3>::new();
    for (_, pa, pb) in &kept {
        ls.add_rows(&skew(&(pa + pb)), &(pb - pa)); // [Tsai89 eq 12]
    }
    let p = ls.solve().ok_or(Unsolvable::NonFiniteResult)?;
    // P_X = 2P′/√(1 + |P′|²) and q_X = (√(1 − |P_X|²/4), P_X/2) = (1, P′)/√(1 + |P′|²)
    // [Tsai89 eq 14]: the normalised quaternion (1, P′), without forming 1 − |P_X|²/4.
    let q = UnitQuat::from_wxyz([1.0, p.x, p.y, p.z]).map_err(|_| Unsolvable::NonFiniteResult)?;
    let r = q.to_matrix();
    let t = translation(kept.iter().map(|(m, _, _)| (*m, 1.0)), &r)?;
    Ok(estimate(r, t, false, kept.len()))
}

/// Park–Martin: the polar factor (MᵀM)^(−1/2) Mᵀ = V Uᵀ of K = Mᵀ = V Λ Uᵀ, a reflection when
/// det K < 0 [Park94]. `k` is the unweighted axis correlation and `rank` its rank.
pub(super) fn park(
    motions: &[Motion],
    k: &Matrix3<f64>,
    rank: usize,
) -> Result<Estimate, Unsolvable> {
    if rank < 3 {
        return Err(Unsolvable::SingularCorrelation { rank });
    }
    let svd = svd3(&scaled_to_unit_range(k));
    let r = svd
        .v
        .iter()
        .zip(&svd.u)
        .fold(Matrix3::zeros(), |r, (v, u)| r + v * u.transpose());
    let t = translation(motions.iter().map(|m| (m, 1.0)), &r)?;
    Ok(estimate(r, t, false, motions.len()))
}

/// Q(r): r ⊗ x = Q(r) x, r = [w, x, y, z] [Horaud95 App. A].
fn left_product(r: &Vector4<f64>) -> Matrix4<f64> {
    let (r0, rx, ry, rz) = (r[0], r[1], r[2], r[3]);
    Matrix4::new(
        r0, -rx, -ry, -rz, rx, r0, -rz, ry, ry, rz, r0, -rx, rz, -ry, rx, r0,
    )
}

/// W(r): x ⊗ r = W(r) x, r = [w, x, y, z] [Horaud95 App. A].
fn right_product(r: &Vector4<f64>) -> Matrix4<f64> {
    let (r0, rx, ry, rz) = (r[0], r[1], r[2], r[3]);
    Matrix4::new(
        r0, -rx, -ry, -rz, rx, r0, rz, -ry, ry, -rz, r0, rx, rz, ry, -rx, r0,
    )
}

/// Horaud–Dornaika: q_X is the eigenvector of the smallest eigenvalue of
/// Σ (Q(q_A) − W(q_B))ᵀ(Q(q_A) − W(q_B)), from q_A ⊗ q_X = q_X ⊗ q_B [Horaud95 App. A].
pub(super) fn horaud(motions: &[Motion]) -> Result<Estimate, Unsolvable> {
    let a = motions.iter().fold(Matrix4::zeros(), |s, m| {
        let d = left_product(&positive_w(&m.a.q)) - right_product(&positive_w(&m.b.q));
        s + d.transpose() * d
    });
    let (_, vectors) = symmetric_eigen(&a); // eigenvalues descending
    let e = vectors.column(3);
    let q =
        UnitQuat::from_wxyz([e[0], e[1], e[2], e[3]]).map_err(|_| Unsolvable::NonFiniteResult)?;
    let r = q.to_matrix();
    let t = translation(motions.iter().map(|m| (m, 1.0)), &r)?;
    Ok(estimate(r, t, false, motions.len()))
}

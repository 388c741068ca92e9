//! The singular value decomposition K = V Λ Uᵀ of a 3×3 matrix by one-sided (Hestenes 1958)
//! Jacobi rotations, in Kanatani's letters (Kanatani 1994 eq 12): the columns of V are the left
//! singular vectors, those of U the right ones.
// Indexing here is over fixed-size arrays of three columns with constant indices and loop
// counters, never with data: the crate-wide `indexing_slicing` lint is relaxed for this module.
#![allow(clippy::indexing_slicing)]

use super::JACOBI_MAX_SWEEPS;
use super::eigen::jacobi_rotation;
use super::vectors::{any_perpendicular, unit_or_perpendicular};
use nalgebra::{Matrix3, Vector3};

/// One-sided Jacobi: columns p, q count as orthogonal when |b_p·b_q| ≤ this·‖b_p‖‖b_q‖
/// (LAPACK's dgesvj uses √m·ε; 4ε avoids chasing the last bit of rounding).
const JACOBI_ORTH_TOL: f64 = 4.0 * f64::EPSILON;

/// [`column_rotation`]: from |ζ| = 2^13 on (|u| ≤ 2^−14) the small-rotation series is exact.
const SMALL_ROTATION_ZETA: f64 = 8192.0;

/// [`column_rotation`]: d² + g² is formed only inside [2^−970, 2^970], far from subnormals
/// and overflow (for a K scaled to max |Kᵢⱼ| ∈ [1, 2), as the fit scales it, it is at most
/// ≈ 2^11).
const COLUMN_ROTATION_RANGE: (f64, f64) = (1.0e-292, 1.0e292);

/// K = V Λ Uᵀ in Kanatani's letters [Kanatani94 eq 12].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Svd3 {
    /// σ₁ ≥ σ₂ ≥ σ₃ ≥ 0.
    pub sigma: [f64; 3],
    /// Columns v₁, v₂, v₃ of V (the left singular vectors; for the fit's K, the target frame).
    /// v₃ = det(VUᵀ)·(v₁ × v₂).
    pub v: [Vector3<f64>; 3],
    /// Columns u₁, u₂, u₃ of U (the right singular vectors; the source frame), det U = +1.
    pub u: [Vector3<f64>; 3],
    /// det(VUᵀ) = ±1, the sign of det K (+1 when det K = 0).
    pub det_vu: f64,
}

/// One-sided (Hestenes) Jacobi SVD: plane rotations U orthogonalise the columns of B = K U,
/// then σᵢ = ‖bᵢ‖ and vᵢ = bᵢ/σᵢ [Kanatani94 eq 12].
///
/// ```text
/// K U = B,  bᵢ·bⱼ = 0 (i ≠ j)   ⇒   K = V Λ Uᵀ,  σᵢ = ‖bᵢ‖,  vᵢ = bᵢ / σᵢ
/// ```
///
/// v₂ is re-orthogonalised against v₁, and v₃ is ±v₁ × v₂ with the sign of b₃ rather than
/// b₃/σ₃: equal in exact arithmetic, but accurate when σ₃ ≪ σ₁ and defined when σ₃ = 0
/// (V is then completed to an orthogonal matrix, as eq 12 requires).
///
/// Accuracy: for K with max |Kᵢⱼ| ∈ [1, 2) (callers scale by a power of two first, which is
/// exact), V Λ Uᵀ reproduces K to a few ε·‖K‖ and U, V are orthogonal to a few ε. K must be
/// finite.
pub fn svd3(k: &Matrix3<f64>) -> Svd3 {
    let (mut b0, mut b1, mut b2) = (k.column(0).into(), k.column(1).into(), k.column(2).into());
    let (mut u0, mut u1, mut u2) = (Vector3::x(), Vector3::y(), Vector3::z());
    for _ in 0..JACOBI_MAX_SWEEPS {
        // The pairs (0, 1), (0, 2), (1, 2) written out, so that the columns stay in registers.
        let rotated_01 = orthogonalise_pair((&mut b0, &mut b1), (&mut u0, &mut u1));
        let rotated_02 = orthogonalise_pair((&mut b0, &mut b2), (&mut u0, &mut u2));
        let rotated_12 = orthogonalise_pair((&mut b1, &mut b2), (&mut u1, &mut u2));
        if !(rotated_01 || rotated_02 || rotated_12) {
            break;
        }
    }
    let (mut b, mut u) = ([b0, b1, b2], [u0, u1, u2]);
    let mut norms = [
        b[0].norm_squared(),
        b[1].norm_squared(),
        b[2].norm_squared(),
    ];
    // Sort descending; each swap negates one column of B and U so that K U = B and det U = +1.
    for (p, q) in [(0, 1), (0, 2), (1, 2)] {
        if norms[p] < norms[q] {
            norms.swap(p, q);
            b.swap(p, q);
            u.swap(p, q);
            b[q] = -b[q];
            u[q] = -u[q];
        }
    }
    let sigma = [norms[0].sqrt(), norms[1].sqrt(), norms[2].sqrt()];
    let v1 = if sigma[0] > 0.0 {
        b[0] / sigma[0]
    } else {
        Vector3::x()
    };
    // The part of b₂ orthogonal to v₁, formed as b₂ − b₁ (b₁·b₂)/‖b₁‖² so as not to wait for v₁.
    let v2 = if norms[0] > 0.0 {
        unit_or_perpendicular(&(b[1] - b[0] * (b[0].dot(&b[1]) / norms[0])), &v1)
    } else {
        any_perpendicular(&v1)
    };
    let w = v1.cross(&v2);
    // sign(b₃ · (v₁ × v₂)) = sign det K = det V · det U = det(VUᵀ).
    let det_vu = if b[2].dot(&w) < 0.0 { -1.0 } else { 1.0 };
    Svd3 {
        sigma,
        v: [v1, v2, w * det_vu],
        u,
        det_vu,
    }
}

/// The Jacobi rotation (c, s) of [`jacobi_rotation`] for ζ = (β − α)/(2γ), from the Gram
/// entries α = ‖b_p‖², β = ‖b_q‖², γ = b_p·b_q of two columns, without forming ζ.
///
/// With d = β − α, g = 2γ and h = √(d² + g²), the tangent is t = sgn(d)·g/(|d| + h), and
/// c = 1/√(1 + t²) = (h + |d|)/r, s = t·c = sgn(d)·g/r with r = √(2h(h + |d|)): two square
/// roots and one division in sequence (the ζ form takes three divisions and two roots). For
/// |ζ| ≥ [`SMALL_ROTATION_ZETA`] the series t = u − u³, u = γ/d = 1/(2ζ), and c = 1 − t²/2 are
/// exact to within ε/2 (the next terms are 2u⁵ and 3t⁴/8), and need one division.
fn column_rotation(alpha: f64, beta: f64, gamma: f64) -> (f64, f64) {
    let d = beta - alpha;
    let g = 2.0 * gamma;
    if d.abs() >= SMALL_ROTATION_ZETA * g.abs() {
        let u = gamma / d;
        let t = u * (1.0 - u * u);
        let c = 1.0 - 0.5 * t * t;
        return (c, c * t);
    }
    let h2 = d * d + g * g;
    if !(COLUMN_ROTATION_RANGE.0..=COLUMN_ROTATION_RANGE.1).contains(&h2) {
        return jacobi_rotation(d / g); // d² + g² would under- or overflow: the ratio form
    }
    let h = h2.sqrt();
    let e = h + d.abs();
    let r = (2.0 * h * e).sqrt();
    (e / r, 1.0_f64.copysign(d) * g / r)
}

/// One Jacobi step on the columns (b_p, b_q) of B = K U: unless they are orthogonal within
/// [`JACOBI_ORTH_TOL`], rotates them, and the same columns of U, by [`column_rotation`],
/// (p, q) ← (c·p − s·q, s·p + c·q). Returns whether it rotated.
#[inline(always)]
fn orthogonalise_pair(
    (bp, bq): (&mut Vector3<f64>, &mut Vector3<f64>),
    (up, uq): (&mut Vector3<f64>, &mut Vector3<f64>),
) -> bool {
    let (alpha, beta, gamma) = (bp.norm_squared(), bq.norm_squared(), bp.dot(bq));
    if gamma * gamma <= JACOBI_ORTH_TOL * JACOBI_ORTH_TOL * (alpha * beta) {
        return false;
    }
    let (c, s) = column_rotation(alpha, beta, gamma);
    (*bp, *bq) = (c * *bp - s * *bq, s * *bp + c * *bq);
    (*up, *uq) = (c * *up - s * *uq, s * *up + c * *uq);
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::testing::{random_rotation, random_vector, rng};
    use rand::Rng;
    use rand_distr::StandardNormal;

    #[test]
    fn the_one_sided_jacobi_svd_reconstructs_its_input() {
        let mut rng = rng(19);
        for case in 0..5000 {
            let k = match case % 4 {
                0 => Matrix3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal)),
                1 => random_vector(&mut rng, 1.0).cross_matrix() * random_rotation(&mut rng),
                2 => random_vector(&mut rng, 1.0) * random_vector(&mut rng, 1.0).transpose(),
                // Repeated singular values: an orthogonal matrix, with or without reflection.
                _ => random_rotation(&mut rng) * if case % 8 == 3 { 1.0 } else { -1.0 },
            };
            let svd = svd3(&k);
            let v = Matrix3::from_columns(&svd.v);
            let u = Matrix3::from_columns(&svd.u);
            let reconstructed =
                v * Matrix3::from_diagonal(&Vector3::from(svd.sigma)) * u.transpose();
            assert!(
                (reconstructed - k).amax() < 1e-14 * (1.0 + k.amax()),
                "case {case}"
            );
            assert!((u.transpose() * u - Matrix3::identity()).amax() < 1e-14);
            assert!((v.transpose() * v - Matrix3::identity()).amax() < 1e-14);
            assert!((u.determinant() - 1.0).abs() < 1e-14);
            assert!((v.determinant() - svd.det_vu).abs() < 1e-14);
            assert!(svd.sigma[0] >= svd.sigma[1] && svd.sigma[1] >= svd.sigma[2]);
            // Against nalgebra's singular values (an independent algorithm).
            let mut theirs: Vec<f64> = k.singular_values().iter().copied().collect();
            theirs.sort_by(|a, b| b.total_cmp(a));
            for (ours, theirs) in svd.sigma.iter().zip(&theirs) {
                assert!(
                    (ours - theirs).abs() < 1e-14 * (1.0 + k.amax()),
                    "case {case}"
                );
            }
            // det(VUᵀ) is the sign of det K where K is far from singular.
            let det = k.determinant();
            if det.abs() > 1e-6 {
                assert_eq!(svd.det_vu, det.signum(), "case {case}");
            }
        }
    }

    #[test]
    fn the_zero_matrix_has_zero_singular_values_and_orthonormal_factors() {
        let svd = svd3(&Matrix3::zeros());
        assert_eq!(svd.sigma, [0.0; 3]);
        let v = Matrix3::from_columns(&svd.v);
        let u = Matrix3::from_columns(&svd.u);
        assert!((v.transpose() * v - Matrix3::identity()).amax() < 1e-15);
        assert_eq!(u, Matrix3::identity());
    }
}

//! Linear least squares ‖A x − b‖ → min over tall systems, folded in row by row: Givens
//! rotations keep an upper-triangular R and c = Qᵀb of A = QR (Golub & Van Loan §5.1.8), so
//! the memory is P² whatever the number of rows (OpenCV forms the whole 12·n(n−1)/2 × 12
//! matrix of Andreff's system). The minimum-norm solution then comes from the SVD of R, whose
//! singular values and right singular vectors are those of A:
//!
//! ```text
//! A = Q R,  ‖A x − b‖² = ‖R x − c‖² + const,   R = U Σ Vᵀ,   x = V Σ⁺ Uᵀ c
//! σᵢ ≤ 2ε Σⱼ σⱼ  counts as zero                  (cv::solve with DECOMP_SVD, SVBkSb)
//! ```
//!
//! so that [`LeastSquares::solve`] is OpenCV's `solve(A, b, x, DECOMP_SVD)`, also for
//! rank-deficient A, to the conditioning of A.
//!
//! The SVD is one-sided Jacobi (Hestenes 1958), as `linalg::svd3` for 3 × 3: plane rotations
//! V orthogonalise the columns of B = R V, then σᵢ = ‖bᵢ‖ and uᵢ = bᵢ/σᵢ. It is accurate to
//! round-off in every singular vector; nalgebra's bidiagonal SVD is not always (on the 12 × 12
//! R of one of the Andreff test rigs it reconstructs R only to 2e-4, and moves X by 1e-7).
// Indexing here is over fixed-size P × P matrices with loop counters bounded by P, never with
// data: the crate-wide `indexing_slicing` lint is relaxed for this module.
#![allow(clippy::indexing_slicing)]

use crate::geometry::linalg::jacobi_rotation;
use crate::geometry::linalg::scaling::{PowerOfTwo, floor_log2};
use nalgebra::{SMatrix, SVector};

/// OpenCV's cut for a zero singular value in `solve(…, DECOMP_SVD)`: σᵢ ≤ this · Σ σⱼ
/// (`SVBkSb` is called with eps = 2·DBL_EPSILON and sums the singular values).
const ZERO_SINGULAR_VALUE: f64 = 2.0 * f64::EPSILON;

/// One-sided Jacobi: columns p, q count as orthogonal when |b_p·b_q| ≤ this·‖b_p‖‖b_q‖ (as
/// `linalg::svd3`: LAPACK's dgesvj uses √m·ε; 4ε avoids chasing the last bit).
const JACOBI_ORTH_TOL: f64 = 4.0 * f64::EPSILON;

/// Bound on Jacobi sweeps: one-sided Jacobi converges quadratically, in 6–10 sweeps for
/// P ≤ 24; the bound only guarantees termination (V stays orthogonal whenever it stops).
const JACOBI_MAX_SWEEPS: usize = 64;

/// M = U Σ Vᵀ of a P × P matrix, singular values descending.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Svd<const P: usize> {
    /// σ₁ ≥ σ₂ ≥ … ≥ σ_P ≥ 0.
    pub(super) sigma: SVector<f64, P>,
    /// Left singular vectors, the columns (a zero column where σᵢ = 0).
    pub(super) u: SMatrix<f64, P, P>,
    /// Right singular vectors, the columns (orthogonal).
    pub(super) v: SMatrix<f64, P, P>,
}

/// The SVD of `m` by one-sided Jacobi rotations; `None` when `m` is not finite.
///
/// ```text
/// M V = B,  bᵢ·bⱼ = 0 (i ≠ j)   ⇒   M = U Σ Vᵀ,  σᵢ = ‖bᵢ‖,  uᵢ = bᵢ / σᵢ
/// ```
///
/// M is scaled by a power of two to max |mᵢⱼ| ∈ [1, 2) first (exact), so no product over- or
/// underflows for moderate P.
pub(super) fn svd<const P: usize>(m: &SMatrix<f64, P, P>) -> Option<Svd<P>> {
    if !m.iter().all(|x| x.is_finite()) {
        return None;
    }
    let magnitude = m.amax();
    if magnitude == 0.0 {
        return Some(Svd {
            sigma: SVector::zeros(),
            u: SMatrix::zeros(),
            v: SMatrix::identity(),
        });
    }
    let e = floor_log2(magnitude);
    let mut b = m.map(|x| PowerOfTwo::new(-e).times(x));
    let mut v = SMatrix::<f64, P, P>::identity();
    for _ in 0..JACOBI_MAX_SWEEPS {
        let mut rotated = false;
        for p in 0..P {
            for q in p + 1..P {
                let alpha = b.column(p).norm_squared();
                let beta = b.column(q).norm_squared();
                let gamma = b.column(p).dot(&b.column(q));
                if gamma.abs() <= JACOBI_ORTH_TOL * alpha.sqrt() * beta.sqrt() {
                    continue;
                }
                // The rotation that diagonalises the Gram matrix [[α, γ], [γ, β]] [Hestenes58]
                let (c, s) = jacobi_rotation((beta - alpha) / (2.0 * gamma));
                for w in [&mut b, &mut v] {
                    for i in 0..P {
                        let (wp, wq) = (w[(i, p)], w[(i, q)]);
                        w[(i, p)] = c * wp - s * wq;
                        w[(i, q)] = s * wp + c * wq;
                    }
                }
                rotated = true;
            }
        }
        if !rotated {
            break;
        }
    }
    let norms: [f64; P] = std::array::from_fn(|i| b.column(i).norm());
    let mut order: [usize; P] = std::array::from_fn(|i| i);
    order.sort_by(|&i, &j| norms[j].total_cmp(&norms[i]));
    let up = PowerOfTwo::new(e);
    let sigma = SVector::<f64, P>::from_fn(|i, _| up.times(norms[order[i]]));
    let u = SMatrix::<f64, P, P>::from_fn(|r, c| {
        let o = order[c];
        if norms[o] > 0.0 {
            b[(r, o)] / norms[o]
        } else {
            0.0
        }
    });
    let v = SMatrix::<f64, P, P>::from_fn(|r, c| v[(r, order[c])]);
    Some(Svd { sigma, u, v })
}

/// A least-squares system in P unknowns, accumulated row by row.
#[derive(Debug, Clone)]
pub(super) struct LeastSquares<const P: usize> {
    /// The upper-triangular factor R of the rows so far.
    r: SMatrix<f64, P, P>,
    /// Qᵀb for the rows so far.
    c: SVector<f64, P>,
}

impl<const P: usize> LeastSquares<P> {
    /// No rows yet.
    pub(super) fn new() -> Self {
        Self {
            r: SMatrix::zeros(),
            c: SVector::zeros(),
        }
    }

    /// Folds the row (aᵀ, β) of A x ≈ b into R and c by P Givens rotations.
    pub(super) fn add_row(&mut self, mut row: SVector<f64, P>, mut rhs: f64) {
        for k in 0..P {
            let x = row[k];
            if x == 0.0 {
                continue;
            }
            let d = self.r[(k, k)];
            let h = d.hypot(x);
            let (c, s) = (d / h, x / h);
            self.r[(k, k)] = h;
            row[k] = 0.0;
            for j in k + 1..P {
                let (rj, xj) = (self.r[(k, j)], row[j]);
                self.r[(k, j)] = c * rj + s * xj;
                row[j] = c * xj - s * rj;
            }
            let ck = self.c[k];
            self.c[k] = c * ck + s * rhs;
            rhs = c * rhs - s * ck;
        }
    }

    /// Folds in M rows at once (a block of A and its right-hand sides).
    pub(super) fn add_rows<const M: usize>(
        &mut self,
        rows: &SMatrix<f64, M, P>,
        rhs: &SVector<f64, M>,
    ) {
        for (row, b) in rows.row_iter().zip(rhs.iter()) {
            self.add_row(row.transpose(), *b);
        }
    }

    /// The SVD of R: the singular values and right singular vectors of A; `None` when the
    /// rows were not finite.
    pub(super) fn svd(&self) -> Option<Svd<P>> {
        svd(&self.r)
    }

    /// The minimum-norm least-squares solution with OpenCV's singular-value cut; `None` when
    /// the system is not finite.
    pub(super) fn solve(&self) -> Option<SVector<f64, P>> {
        if !self.c.iter().all(|x| x.is_finite()) {
            return None;
        }
        let svd = self.svd()?;
        let cut = ZERO_SINGULAR_VALUE * svd.sigma.sum();
        let mut x = SVector::<f64, P>::zeros();
        for i in 0..P {
            let sigma = svd.sigma[i];
            if sigma > cut {
                x += svd.v.column(i) * (svd.u.column(i).dot(&self.c) / sigma);
            }
        }
        x.iter().all(|v| v.is_finite()).then_some(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::testing::rng;
    use nalgebra::{Matrix3, SMatrix, Vector3};
    use rand::Rng;

    #[test]
    fn the_jacobi_svd_reconstructs_its_matrix_to_round_off() {
        let mut rng = rng(11);
        for _ in 0..50 {
            let mut m = SMatrix::<f64, 12, 12>::from_fn(|_, _| rng.random_range(-1.0..1.0));
            // Upper triangular with a wide spread, as the R of the least squares.
            for r in 0..12 {
                for c in 0..r {
                    m[(r, c)] = 0.0;
                }
                m[(r, r)] *= 10f64.powi(r as i32 - 6);
            }
            let svd = svd(&m).unwrap();
            let rebuilt = svd.u * SMatrix::from_diagonal(&svd.sigma) * svd.v.transpose();
            assert!(
                (rebuilt - m).amax() < 1e-14 * m.amax(),
                "{:e}",
                (rebuilt - m).amax()
            );
            assert!(
                (svd.v.transpose() * svd.v - SMatrix::<f64, 12, 12>::identity()).amax() < 1e-14
            );
            assert!(
                svd.sigma
                    .iter()
                    .zip(svd.sigma.iter().skip(1))
                    .all(|(a, b)| a >= b)
            );
        }
    }

    #[test]
    fn a_full_rank_system_is_solved_as_by_the_normal_equations() {
        let mut rng = rng(5);
        let mut ls = LeastSquares::<3>::new();
        let (mut ata, mut atb) = (Matrix3::zeros(), Vector3::zeros());
        for _ in 0..40 {
            let a = Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let b = rng.random_range(-1.0..1.0);
            ls.add_row(a, b);
            ata += a * a.transpose();
            atb += a * b;
        }
        let x = ls.solve().expect("finite");
        let normal = ata.try_inverse().expect("full rank") * atb;
        assert!((x - normal).amax() < 1e-13, "{x} vs {normal}");
    }

    #[test]
    fn a_rank_deficient_system_gets_the_minimum_norm_solution() {
        // x + y = 2 twice, z absent: the minimum-norm solution is (1, 1, 0).
        let mut ls = LeastSquares::<3>::new();
        ls.add_row(Vector3::new(1.0, 1.0, 0.0), 2.0);
        ls.add_row(Vector3::new(2.0, 2.0, 0.0), 4.0);
        let x = ls.solve().expect("finite");
        assert!((x - Vector3::new(1.0, 1.0, 0.0)).amax() < 1e-15, "{x}");
    }

    #[test]
    fn an_overflowing_system_has_no_solution() {
        let mut ls = LeastSquares::<3>::new();
        ls.add_row(Vector3::new(f64::MAX, f64::MAX, 0.0), f64::MAX);
        ls.add_row(Vector3::new(f64::MAX, -f64::MAX, 1.0), f64::MAX);
        ls.add_row(Vector3::new(f64::INFINITY, 0.0, 1.0), 1.0);
        assert!(ls.solve().is_none());
    }
}

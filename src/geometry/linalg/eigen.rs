//! Eigen-decompositions of symmetric matrices: cyclic Jacobi rotations for any fixed size N
//! (Rutishauser 1966; Golub & Van Loan, *Matrix Computations*, §8.5), and the closed-form
//! extreme eigenvalues of a symmetric 3×3 matrix (Smith 1961).
// Indexing here is over fixed-size N×N matrices with loop counters bounded by N, never with
// data: the crate-wide `indexing_slicing` lint is relaxed for this module.
#![allow(clippy::indexing_slicing)]

use super::JACOBI_MAX_SWEEPS;
use super::scaling::{PowerOfTwo, floor_log2};
use nalgebra::{Matrix3, SMatrix, SVector};

/// Above this |ζ| the Jacobi tangent is 1/(2ζ) to full precision, and ζ² would overflow.
const JACOBI_LARGE_ZETA: f64 = 1e150;

/// Jacobi rotation (c, s) annihilating the (p, q) coupling, from ζ = (a_qq − a_pp) / (2 a_pq).
///
/// ```text
/// t = tan φ = the smaller root of t² + 2ζt − 1 = 0 (|t| ≤ 1),   c = 1/√(1 + t²),   s = c·t
/// ```
pub(crate) fn jacobi_rotation(zeta: f64) -> (f64, f64) {
    // The smaller root of t² + 2ζt − 1 = 0, |t| ≤ 1 (Rutishauser).
    let t = if zeta.abs() > JACOBI_LARGE_ZETA {
        0.5 / zeta
    } else {
        zeta.signum() / (zeta.abs() + (zeta * zeta + 1.0).sqrt())
    };
    let c = 1.0 / (t * t + 1.0).sqrt();
    (c, c * t)
}

/// Eigenvalues and eigenvectors of a symmetric N×N matrix by cyclic Jacobi rotations.
///
/// Returns the eigenvalues in **descending** order (ties in the order the iteration leaves
/// them) and the orthogonal matrix whose column j is a unit eigenvector of eigenvalue j:
///
/// ```text
/// A = E diag(λ) Eᵀ,   λ₁ ≥ λ₂ ≥ … ≥ λ_N,   EᵀE = I
/// ```
///
/// Method: A is first scaled by a power of two to max |aᵢⱼ| ∈ [1, 2) (exact, so the result is
/// the same as unscaled wherever nothing over- or underflows, and finite for every finite A);
/// then cyclic sweeps of (p, q) rotations A ← Jᵀ A J, E ← E J (Rutishauser's tangent, the
/// smaller root of t² + 2ζt − 1 = 0) run until the off-diagonal part is round-off,
/// Σ_{p<q} a_pq² ≤ (ε‖A‖_F)², or for at most 32 sweeps (4–7 suffice).
///
/// Accuracy (N ≤ 4, the sizes used): each eigenvalue to a few ε·‖A‖_F absolute, E orthogonal
/// to a few ε, and E diag(λ) Eᵀ reproduces A to ≈ 1e-14·max |aᵢⱼ|; eigenvectors of repeated
/// eigenvalues are an orthonormal basis of their eigenspace (chosen deterministically), and of
/// eigenvalues separated by a gap g they are accurate to ≈ ε‖A‖/g.
///
/// `a` must be symmetric: both triangles are read and rotated, so a non-symmetric matrix gives
/// no meaningful result. The zero matrix gives zeros and the identity; a matrix with a NaN or
/// infinite entry gives NaN eigenvalues and the identity.
pub fn symmetric_eigen<const N: usize>(
    a: &SMatrix<f64, N, N>,
) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
    if !a.iter().all(|x| x.is_finite()) {
        return (SVector::from_element(f64::NAN), SMatrix::identity());
    }
    let magnitude = a.amax();
    if magnitude == 0.0 {
        return (SVector::zeros(), SMatrix::identity());
    }
    let e = floor_log2(magnitude);
    let (down, up) = (PowerOfTwo::new(-e), PowerOfTwo::new(e));
    let (values, vectors) = jacobi_eigen(a.map(|x| down.times(x)));
    (values.map(|x| up.times(x)), vectors)
}

/// [`symmetric_eigen`] on a finite symmetric matrix of moderate magnitude.
fn jacobi_eigen<const N: usize>(
    mut a: SMatrix<f64, N, N>,
) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
    let mut e = SMatrix::<f64, N, N>::identity();
    // ‖A‖_F is invariant under the rotations; stop once the off-diagonal part is round-off.
    let tolerance = (f64::EPSILON * a.norm()).powi(2);
    for _ in 0..JACOBI_MAX_SWEEPS {
        let off: f64 = (0..N)
            .flat_map(|p| (p + 1..N).map(move |q| (p, q)))
            .map(|(p, q)| a[(p, q)] * a[(p, q)])
            .sum();
        if off <= tolerance {
            break;
        }
        for p in 0..N {
            for q in p + 1..N {
                let apq = a[(p, q)];
                if apq == 0.0 {
                    continue;
                }
                let (c, s) = jacobi_rotation((a[(q, q)] - a[(p, p)]) / (2.0 * apq));
                // A ← Jᵀ A J, E ← E J with J the (p, q) plane rotation.
                for i in 0..N {
                    let (aip, aiq) = (a[(i, p)], a[(i, q)]);
                    a[(i, p)] = c * aip - s * aiq;
                    a[(i, q)] = s * aip + c * aiq;
                }
                for i in 0..N {
                    let (api, aqi) = (a[(p, i)], a[(q, i)]);
                    a[(p, i)] = c * api - s * aqi;
                    a[(q, i)] = s * api + c * aqi;
                }
                a[(p, q)] = 0.0;
                a[(q, p)] = 0.0;
                for i in 0..N {
                    let (eip, eiq) = (e[(i, p)], e[(i, q)]);
                    e[(i, p)] = c * eip - s * eiq;
                    e[(i, q)] = s * eip + c * eiq;
                }
            }
        }
    }
    let mut order: [usize; N] = std::array::from_fn(|i| i);
    order.sort_by(|&i, &j| a[(j, j)].total_cmp(&a[(i, i)]));
    let values = SVector::<f64, N>::from_fn(|i, _| order.get(i).map_or(0.0, |&o| a[(o, o)]));
    let vectors = SMatrix::<f64, N, N>::from_fn(|i, j| order.get(j).map_or(0.0, |&o| e[(i, o)]));
    (values, vectors)
}

/// The smallest and largest eigenvalues of a symmetric 3×3 matrix with max|aᵢⱼ| ≤ 1, in closed
/// form (Smith 1961, the trigonometric solution of the characteristic cubic):
///
/// ```text
/// q = tr A / 3,   p = √(‖A − qI‖_F² / 6),   r = det((A − qI)/p) / 2 ∈ [−1, 1]
/// φ = atan2(√(1 − r²), r) / 3,   λmax = q + 2p cos φ,   λmin = q + 2p cos(φ + 2π/3)
/// ```
///
/// Accurate to a few ε for separated eigenvalues and to about √ε when two coincide (r → ±1);
/// about ten times cheaper than [`symmetric_eigen`]. Kept for reporting the spectrum of a
/// rejected covariance, where √ε is far more than enough.
pub(crate) fn extreme_eigenvalues(a: &Matrix3<f64>) -> (f64, f64) {
    let q = a.trace() / 3.0;
    let b = a - Matrix3::identity() * q;
    let p2 = b.norm_squared() / 6.0;
    if p2 == 0.0 {
        return (q, q);
    }
    let p = p2.sqrt();
    let r = ((b / p).determinant() / 2.0).clamp(-1.0, 1.0);
    let phi = ((1.0 - r) * (1.0 + r)).sqrt().atan2(r) / 3.0;
    let lambda_max = q + 2.0 * p * phi.cos();
    let lambda_min = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    (lambda_min, lambda_max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::linalg::scaling::power_of_two;
    use crate::geometry::testing::{random_rotation, rng};
    use nalgebra::{Matrix4, Vector3};
    use rand::Rng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;

    /// A + Aᵀ for A of independent standard normal entries.
    fn random_symmetric<const N: usize>(rng: &mut ChaCha8Rng) -> SMatrix<f64, N, N> {
        let a = SMatrix::<f64, N, N>::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
        a + a.transpose()
    }

    /// Checks A = E diag(λ) Eᵀ, EᵀE = I, λ descending, against the scale of A.
    fn assert_decomposes<const N: usize>(a: &SMatrix<f64, N, N>, tolerance: f64) {
        let (values, vectors) = symmetric_eigen(a);
        let scale = a.amax().max(f64::MIN_POSITIVE);
        let identity = SMatrix::<f64, N, N>::identity();
        assert!(
            (vectors.transpose() * vectors - identity).amax() < 1e-14,
            "{a}"
        );
        let rebuilt = vectors * SMatrix::<f64, N, N>::from_diagonal(&values) * vectors.transpose();
        assert!((rebuilt - a).amax() <= tolerance * scale, "{a}");
        assert!(
            values.as_slice().windows(2).all(|w| w[0] >= w[1]),
            "{values}"
        );
    }

    #[test]
    fn the_4x4_decomposition_reconstructs_its_input_in_descending_order() {
        let mut rng = rng(18);
        for _ in 0..2000 {
            let s: Matrix4<f64> = random_symmetric(&mut rng);
            assert_decomposes(&s, 1e-13);
            // Against nalgebra's eigenvalues (an independent algorithm).
            let (values, _) = symmetric_eigen(&s);
            let mut theirs: Vec<f64> = s.symmetric_eigenvalues().iter().copied().collect();
            theirs.sort_by(|a, b| b.total_cmp(a));
            for (ours, theirs) in values.iter().zip(&theirs) {
                assert!((ours - theirs).abs() <= 1e-13 * s.amax());
            }
        }
    }

    #[test]
    fn the_3x3_decomposition_agrees_with_nalgebra_on_random_and_repeated_spectra() {
        let mut rng = rng(11);
        let mut cases: Vec<Matrix3<f64>> = (0..5_000).map(|_| random_symmetric(&mut rng)).collect();
        let q = random_rotation(&mut rng);
        for spectrum in [
            [2.0, 2.0, -1.0],
            [1.0, 0.5, 0.0],
            [1.0, 1.0, 1e-12],
            [1.0, 1.0 + 1e-9, -3.0],
            [1.0, -7e-5, 0.3],
        ] {
            let d = Matrix3::from_diagonal(&Vector3::from(spectrum));
            cases.push(q * d * q.transpose());
        }
        cases.push(Matrix3::identity() * 3e-300);
        cases.push(Matrix3::identity() * 1e300);
        cases
            .push(q * Matrix3::from_diagonal(&Vector3::new(1.0, 2.0, 3.0)) * q.transpose() * 1e300);
        cases.push(Matrix3::zeros());
        for a in cases {
            assert_decomposes(&a, 1e-14);
            let (values, _) = symmetric_eigen(&a);
            let scale = a.amax().max(f64::MIN_POSITIVE);
            let mut theirs: Vec<f64> = (a / scale)
                .symmetric_eigenvalues()
                .iter()
                .copied()
                .collect();
            theirs.sort_by(|a, b| b.total_cmp(a));
            for (x, y) in values.iter().zip(&theirs) {
                assert!((x / scale - y).abs() <= 1e-14, "{a}");
            }
            // The closed form, on the matrix scaled to max 1.
            let (lo, hi) = extreme_eigenvalues(&(a / scale));
            assert!((lo - theirs[2]).abs() < 1e-7, "{a}");
            assert!((hi - theirs[0]).abs() < 1e-7, "{a}");
        }
    }

    #[test]
    fn scaling_by_a_power_of_two_scales_the_eigenvalues_exactly_and_keeps_the_eigenvectors() {
        let mut rng = rng(12);
        for case in 0..500 {
            let s: Matrix4<f64> = random_symmetric(&mut rng);
            let e = [-900, -300, -1, 1, 7, 300, 900][case % 7];
            let f = power_of_two(e);
            let (values, vectors) = symmetric_eigen(&s);
            let (scaled_values, scaled_vectors) = symmetric_eigen(&(s * f));
            assert_eq!(scaled_values, values * f, "2^{e}");
            assert_eq!(scaled_vectors, vectors, "2^{e}");
        }
    }

    #[test]
    fn non_finite_matrices_give_nan_eigenvalues_and_the_identity() {
        let mut a = Matrix3::identity();
        a[(0, 1)] = f64::NAN;
        a[(1, 0)] = f64::NAN;
        let (values, vectors) = symmetric_eigen(&a);
        assert!(values.iter().all(|x| x.is_nan()));
        assert_eq!(vectors, Matrix3::identity());
        let (values, vectors) = symmetric_eigen(&(Matrix3::identity() * f64::INFINITY));
        assert!(values.iter().all(|x| x.is_nan()));
        assert_eq!(vectors, Matrix3::identity());
    }

    #[test]
    fn the_jacobi_rotation_annihilates_the_coupling_for_every_zeta() {
        for zeta in [0.0, 1e-300, -0.3, 1.0, 7.5, -1e10, 1e149, 1e151, -1e300] {
            let (c, s) = jacobi_rotation(zeta);
            assert!(
                (c * c + s * s - 1.0).abs() < 4.0 * f64::EPSILON,
                "ζ = {zeta}"
            );
            // t = s/c solves t² + 2ζt − 1 = 0 with |t| ≤ 1: (a_qq − a_pp) t / (2 a_pq) = ζ t.
            let t = s / c;
            assert!(t.abs() <= 1.0);
            let residual = t * t + 2.0 * zeta * t - 1.0;
            assert!(
                residual.abs() < 1e-12 * (1.0 + (zeta * t).abs()),
                "ζ = {zeta}"
            );
        }
    }
}

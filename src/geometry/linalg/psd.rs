//! The one check of a covariance matrix that every geometry input goes through (the N-point
//! fit's V[mα] and the frame covariance's V[mᵢ]): finite, symmetric and positive semi-definite
//! up to rounding, with one relative tolerance, [`COVARIANCE_RTOL`].
// Indexing here is over the fixed-size 3×3 matrix with constant indices, never with data: the
// crate-wide `indexing_slicing` lint is relaxed for this module.
#![allow(clippy::indexing_slicing)]

use super::eigen::extreme_eigenvalues;
use nalgebra::Matrix3;

/// The relative tolerance τ of [`check_covariance`], one policy for every covariance:
///
/// ```text
/// symmetric:                 |Vᵢⱼ − Vⱼᵢ| ≤ τ·max|V|
/// positive semi-definite:    λmin(½(V + Vᵀ)) ≥ −τ·‖V‖_F
/// ```
///
/// Why 1e-3: covariances are commonly printed to about three significant digits of their
/// largest entry, as Kanatani's eq 66 is. Two mirror entries printed separately then differ by
/// up to one unit in that digit, ≈ 1e-3·max|V|; and rounding every entry by δ·max|V| moves each
/// eigenvalue by at most ‖E‖₂ ≤ 3δ·max|V| ≤ 3δ·‖V‖_F, so a rank-deficient covariance (that of
/// a unit vector) printed so has λmin of −1e-4 to −1e-3 times its norm: Kanatani's own V\[m₂\]
/// (λmin = −7e-5·λmax) passes, a covariance indefinite by a few per cent of its norm, or a
/// transposed or garbled one, fails. The eigenvalue bound is relative to ‖V‖_F (≥ λmax), the
/// looser of the two bounds the fit and the frame covariance applied before, so every matrix
/// either accepted is still accepted; the fit's former symmetry bound, 1e-6, rejected matrices
/// printed to three digits and is gone.
pub const COVARIANCE_RTOL: f64 = 1e-3;

/// What is wrong with a covariance matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CovarianceDefect {
    /// Entry (`row`, `col`) is NaN or infinite (the first in column-major order).
    NonFinite {
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
    },
    /// |V\[row\]\[col\] − V\[col\]\[row\]| exceeds [`COVARIANCE_RTOL`]·max|V| (the first such
    /// pair of (0, 1), (0, 2), (1, 2)).
    NotSymmetric {
        /// Row of the entry (the upper triangle's).
        row: usize,
        /// Column of the entry.
        col: usize,
        /// |V\[row\]\[col\] − V\[col\]\[row\]| / max|V|.
        relative_asymmetry: f64,
    },
    /// An eigenvalue of ½(V + Vᵀ) is below −[`COVARIANCE_RTOL`]·‖V‖_F.
    NotPositiveSemidefinite {
        /// The smallest eigenvalue of ½(V + Vᵀ).
        min_eigenvalue: f64,
        /// The largest eigenvalue of ½(V + Vᵀ).
        max_eigenvalue: f64,
    },
}

/// Checks that `v` is a covariance up to rounding: finite, symmetric within
/// [`COVARIANCE_RTOL`]·max|V| and with λmin(½(V + Vᵀ)) ≥ −[`COVARIANCE_RTOL`]·‖V‖_F. The zero
/// matrix passes.
///
/// The work is done on A = V / max|V| (relative tolerances, nothing overflows). The eigenvalue
/// bound needs no eigen-decomposition on the accepting path:
///
/// ```text
/// λmin(S) ≥ −τ‖A‖_F  ⟺  B = S + τ‖A‖_F I is PSD  ⟺  every principal minor of B is ≥ 0
/// ```
///
/// (S = ½(A + Aᵀ)); a rejected matrix is reported with its extreme eigenvalues in closed form.
///
/// # Errors
///
/// The first [`CovarianceDefect`] found, in the order non-finite, not symmetric, not positive
/// semi-definite.
pub fn check_covariance(v: &Matrix3<f64>) -> Result<(), CovarianceDefect> {
    // nalgebra iterates column-major: entry k is (row k % 3, column k / 3).
    if let Some(k) = v.iter().position(|x| !x.is_finite()) {
        return Err(CovarianceDefect::NonFinite {
            row: k % 3,
            col: k / 3,
        });
    }
    let magnitude = v.amax();
    if magnitude == 0.0 {
        return Ok(());
    }
    let a = v / magnitude;
    for (row, col) in [(0, 1), (0, 2), (1, 2)] {
        let relative_asymmetry = (a[(row, col)] - a[(col, row)]).abs();
        if relative_asymmetry > COVARIANCE_RTOL {
            return Err(CovarianceDefect::NotSymmetric {
                row,
                col,
                relative_asymmetry,
            });
        }
    }
    let s = (a + a.transpose()) * 0.5;
    let b = s + Matrix3::identity() * (COVARIANCE_RTOL * a.norm());
    let (b00, b11, b22) = (b[(0, 0)], b[(1, 1)], b[(2, 2)]);
    let (b01, b02, b12) = (b[(0, 1)], b[(0, 2)], b[(1, 2)]);
    let minors = [
        b00,
        b11,
        b22,
        b00 * b11 - b01 * b01,
        b00 * b22 - b02 * b02,
        b11 * b22 - b12 * b12,
        b.determinant(),
    ];
    if minors.iter().all(|&m| m >= 0.0) {
        return Ok(());
    }
    let (lambda_min, lambda_max) = extreme_eigenvalues(&s);
    Err(CovarianceDefect::NotPositiveSemidefinite {
        min_eigenvalue: lambda_min * magnitude,
        max_eigenvalue: lambda_max * magnitude,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::testing::{matrix, random_rotation, reference, rng};
    use nalgebra::Vector3;
    use rand::Rng;

    /// Kanatani's V[m₂] of eq 66, as printed (units of 1e-5).
    #[rustfmt::skip]
    fn kanatani_v_m2() -> Matrix3<f64> {
        Matrix3::new(0.887, 1.681, -1.878,
                     1.681, 3.505, -3.845,
                     -1.878, -3.845, 4.231) * 1e-5
    }

    #[test]
    fn kanatani_v_m2_and_every_printed_reference_covariance_are_accepted() {
        let v = kanatani_v_m2();
        let eig = v.symmetric_eigenvalues();
        let ratio = eig.min() / eig.max();
        assert!((-8e-5..-6e-5).contains(&ratio), "{ratio:e}");
        assert_eq!(check_covariance(&v), Ok(()));
        let data = reference(include_str!("../../../tests/data/covariance.json"));
        for frame in data["frames"].as_array().expect("frames") {
            for v in frame["covariances"].as_array().expect("covariances") {
                assert_eq!(check_covariance(&matrix(v)), Ok(()));
            }
        }
        assert_eq!(check_covariance(&Matrix3::zeros()), Ok(()));
        let rank_one = Matrix3::from_diagonal(&Vector3::new(1.0, 0.0, 0.0));
        assert_eq!(check_covariance(&rank_one), Ok(()));
    }

    #[test]
    fn the_tolerance_is_relative_and_sharp_on_both_conditions() {
        for scale in [1e-300, 1e-5, 1.0, 1e300] {
            // Asymmetry just inside and just outside τ·max|V|.
            let mut v = Matrix3::identity();
            v[(0, 2)] = 0.999 * COVARIANCE_RTOL;
            assert_eq!(check_covariance(&(v * scale)), Ok(()), "{scale:e}");
            v[(0, 2)] = 1.001 * COVARIANCE_RTOL;
            assert!(matches!(
                check_covariance(&(v * scale)),
                Err(CovarianceDefect::NotSymmetric { row: 0, col: 2, relative_asymmetry })
                    if (relative_asymmetry - 1.001e-3).abs() < 1e-12
            ));
            // λmin just above and just below −τ‖V‖_F (‖diag(1, 1, −x)‖_F ≈ √2).
            let at = |x: f64| Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -x)) * scale;
            let bound = COVARIANCE_RTOL * 2f64.sqrt();
            assert_eq!(check_covariance(&at(0.999 * bound)), Ok(()), "{scale:e}");
            match check_covariance(&at(1.001 * bound)) {
                Err(CovarianceDefect::NotPositiveSemidefinite {
                    min_eigenvalue,
                    max_eigenvalue,
                }) => {
                    // The closed form is accurate to ≈ √ε for the repeated eigenvalue 1.
                    assert!((min_eigenvalue / scale + 1.001 * bound).abs() < 1e-7);
                    assert!((max_eigenvalue / scale - 1.0).abs() < 1e-7);
                }
                other => panic!("expected NotPositiveSemidefinite, got {other:?}"),
            }
        }
        let mut v = Matrix3::identity();
        v[(2, 1)] = f64::INFINITY;
        v[(1, 2)] = f64::NAN;
        assert_eq!(
            check_covariance(&v),
            Err(CovarianceDefect::NonFinite { row: 2, col: 1 })
        );
    }

    /// The fit's former check: |Vᵢⱼ − Vⱼᵢ| ≤ 1e-6·max|V| and λmin ≥ −1e-3·‖V‖_F.
    fn accepted_by_the_former_fit_check(v: &Matrix3<f64>) -> bool {
        let a = v / v.amax();
        let lambda = ((a + a.transpose()) * 0.5).symmetric_eigenvalues();
        (a - a.transpose()).amax() <= 1e-6 && lambda.min() >= -1e-3 * a.norm()
    }

    /// The frame covariance's former check: |Vᵢⱼ − Vⱼᵢ| ≤ 1e-3·max|V| and λmin ≥ −1e-3·λmax.
    fn accepted_by_the_former_frame_check(v: &Matrix3<f64>) -> bool {
        let a = v / v.amax();
        let lambda = ((a + a.transpose()) * 0.5).symmetric_eigenvalues();
        (a - a.transpose()).amax() <= 1e-3 && lambda.min() >= -1e-3 * lambda.max().max(0.0)
    }

    #[test]
    fn every_matrix_either_former_check_accepted_is_accepted() {
        let mut rng = rng(31);
        let (mut either, mut neither) = (0, 0);
        for case in 0..20_000 {
            // Spectra straddling both former bounds, and asymmetries straddling 1e-6 and 1e-3.
            let q = random_rotation(&mut rng);
            let low = -rng.random_range(0.0..3e-3);
            let spectrum = Vector3::new(1.0, rng.random_range(0.0..1.0), low);
            let mut v = q * Matrix3::from_diagonal(&spectrum) * q.transpose();
            let asymmetry = [0.0, 5e-7, 2e-6, 5e-4, 2e-3][case % 5];
            v[(0, 1)] += asymmetry * v.amax();
            let former =
                accepted_by_the_former_fit_check(&v) || accepted_by_the_former_frame_check(&v);
            if former {
                either += 1;
                assert_eq!(check_covariance(&v), Ok(()), "case {case}: {v}");
            } else {
                neither += 1;
            }
        }
        // Both outcomes occur, so the property was exercised on both sides.
        assert!(either > 1000 && neither > 1000, "{either} {neither}");
    }
}

//! Small fixed-size linear algebra shared by the geometry modules: the one-sided (Hestenes)
//! Jacobi SVD of a 3×3 matrix, one cyclic Jacobi eigensolver for symmetric N×N matrices, exact
//! power-of-two rescaling, perpendicular and canonical-sign helpers, and the one symmetry and
//! positive-semi-definiteness check of a covariance matrix.
//!
//! | item | what | source |
//! |---|---|---|
//! | [`svd3()`], [`Svd3`] | K = V Λ Uᵀ by one-sided Jacobi, in Kanatani's letters | Hestenes 1958; Kanatani 1994 eq 12 |
//! | [`symmetric_eigen`] | symmetric eigen-decomposition, any N, eigenvalues descending | Rutishauser 1966; Golub & Van Loan §8.5 |
//! | [`dominant_eigen_psd4`] | the top eigenpair of a PSD 4×4 by repeated squaring, certified simple (`dominant_row_psd4`: its eigenvector unnormalised, on rows; `dominant_rows_psd4` / `dominant_rows_upper`: four matrices at once in the lanes of one register, bit for bit the same) | — (power method by squaring) |
//! | [`check_covariance`], [`COVARIANCE_RTOL`] | the covariance check, one tolerance policy | Smith 1961 (closed-form 3×3 extremes, for reporting) |
//! | [`any_perpendicular`], [`canonical_sign`] | perpendicular unit vectors, canonical signs | — |
//! | `scaling` (crate-internal) | exact scaling by powers of two | IEEE 754 binary64 layout |
//!
//! Why Jacobi and not nalgebra's decompositions: for these sizes Jacobi iterations always return
//! an orthogonal basis (also for repeated singular values or eigenvalues), terminate after a
//! bounded number of sweeps, are accurate to round-off, and their results are sorted, so callers
//! need no re-sorting or sign repair. (nalgebra's 3×3 SVD returns its singular values only
//! approximately sorted, and for G = u vᵀ + 1e-9 v uᵀ gets σ₂ wrong by 5 %; see the essential
//! tests.)

mod dominant;
mod eigen;
mod psd;
pub(crate) mod scaling;
mod svd3;
pub(crate) mod vectors;

pub use dominant::dominant_eigen_psd4;
pub(crate) use dominant::{
    LANES as DOMINANT_LANES, WIDE_LANES, dominant_row_psd4, dominant_rows_psd4,
    dominant_rows_upper, dominant_rows_upper_wide, wide_squarings,
};
pub(crate) use eigen::jacobi_rotation;
pub use eigen::symmetric_eigen;
pub use psd::{COVARIANCE_RTOL, CovarianceDefect, check_covariance};
pub use svd3::{Svd3, svd3};
pub use vectors::{any_perpendicular, canonical_sign};

/// Bound on Jacobi sweeps, for [`svd3()`] and [`symmetric_eigen`] alike. A 3×3 or 4×4 Jacobi
/// iteration converges quadratically, in 4–7 sweeps to machine precision; the bound only
/// guarantees termination (the basis stays orthogonal whenever it stops).
const JACOBI_MAX_SWEEPS: usize = 32;

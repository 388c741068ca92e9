//! Weighted rotation fitting (Kanatani 1994 §II). Interim: the nearest rotation only.

use nalgebra::Matrix3;

/// The proper rotation maximising tr(RᵀM), the nearest rotation to M [Kanatani94 Thm 1, eq 13].
pub fn nearest_rotation(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    match (svd.u, svd.v_t) {
        (Some(v), Some(ut)) => {
            let d = (v * ut).determinant().signum();
            v * Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, d)) * ut
        }
        _ => Matrix3::identity(),
    }
}

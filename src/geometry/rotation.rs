//! Rotations as unit quaternions: checked constructors from every representation, conversions
//! between them, and the accurate log/exp maps (Huynh 2009 §2 and Appendix A).
//!
//! A [`UnitQuat`] can only be built through a checked constructor, so every value of the type is a
//! finite unit quaternion `[w, x, y, z]`. Quaternions are the working representation of the
//! service because they are both cheaper and more accurate than matrices for every metric of
//! Huynh 2009 (§4.2, Table 1).
//!
//! ```text
//! q = (cos θ/2, u sin θ/2)          rotation by θ about the unit axis u
//! R(q) = (w² − |v|²) I + 2 v vᵀ + 2 w [v]×
//! log: θ = 2·atan2(|v|, w) for w ≥ 0, rotation vector = θ u        [Huynh09 App. A]
//! ```
//!
//! The angle is always taken by `atan2` of the vector and scalar parts, never by `acos` of the
//! scalar part or of (tr R − 1)/2, which loses every digit below about 1e-8 rad.

use nalgebra::{Matrix3, Vector3};
use std::fmt;

/// Default tolerance on `max |RᵀR − I|` for matrices given as rotations: a rotation written with
/// seven significant digits, or computed in single precision, is orthonormal to ≈ 1e-7, so 1e-6
/// accepts those, while a matrix farther off was not meant as a rotation.
pub const DEFAULT_MATRIX_TOLERANCE: f64 = 1e-6;

/// Why an input does not describe a rotation.
#[derive(Debug, Clone, PartialEq)]
pub enum RotationError {
    /// A coordinate is NaN or infinite.
    NonFinite,
    /// The quaternion has zero length.
    ZeroQuaternion,
    /// The axis of an axis–angle pair has zero length.
    ZeroAxis,
    /// `max |RᵀR − I|` exceeds the tolerance.
    NotOrthonormal {
        /// The measured deviation.
        deviation: f64,
        /// The tolerance it was checked against.
        tolerance: f64,
    },
    /// The matrix is orthonormal but a reflection (det < 0).
    Improper {
        /// The determinant.
        determinant: f64,
    },
    /// The tolerance itself is negative or not finite.
    InvalidTolerance,
}

impl fmt::Display for RotationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFinite => write!(f, "non-finite value"),
            Self::ZeroQuaternion => write!(f, "zero-length quaternion"),
            Self::ZeroAxis => write!(f, "zero-length rotation axis"),
            Self::NotOrthonormal {
                deviation,
                tolerance,
            } => write!(
                f,
                "not a rotation matrix: max |RᵀR − I| = {deviation:e} exceeds the tolerance {tolerance:e} (set \"orthonormalize\": true to project it)"
            ),
            Self::Improper { determinant } => write!(
                f,
                "not a proper rotation: det = {determinant} (a reflection; set \"orthonormalize\": true to take the nearest rotation)"
            ),
            Self::InvalidTolerance => write!(f, "tolerance must be finite and non-negative"),
        }
    }
}

impl std::error::Error for RotationError {}

/// A unit quaternion `[w, x, y, z]`: the rotation by θ about u is `(cos θ/2, u sin θ/2)`.
///
/// q and −q are the same rotation; [`UnitQuat::canonical`] picks one of them.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(transparent)]
pub struct UnitQuat([f64; 4]);

// SAFETY: `UnitQuat` is `repr(transparent)` over `[f64; 4]`, which has no padding and no
// uninitialised bytes; only the direction UnitQuat → [f64; 4] is allowed (`NoUninit`, not
// `AnyBitPattern`), so no unit quaternion is made from arbitrary bits.
unsafe impl bytemuck::NoUninit for UnitQuat {}

/// Euclidean norm of a slice, scaled against overflow and underflow (may still be +inf when the
/// norm itself exceeds f64::MAX).
fn scaled_norm(v: &[f64]) -> f64 {
    let m = v.iter().fold(0.0_f64, |m, c| m.max(c.abs()));
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    let s: f64 = v.iter().map(|c| (c / m) * (c / m)).sum();
    m * s.sqrt()
}

/// `v / |v|` for finite `v`, scaling by the largest entry first so that neither entries near
/// f64::MAX (whose norm overflows) nor subnormal entries (whose norm has few bits) lose the unit
/// length; `None` for the zero vector.
fn unit_direction<const N: usize>(v: [f64; N]) -> Option<[f64; N]> {
    let m = v.iter().fold(0.0_f64, |m, c| m.max(c.abs()));
    if m == 0.0 || !m.is_finite() {
        return None;
    }
    let scaled = v.map(|c| c / m);
    let n = scaled.iter().map(|c| c * c).sum::<f64>().sqrt();
    Some(scaled.map(|c| c / n))
}

impl UnitQuat {
    /// The identity rotation.
    pub const IDENTITY: Self = Self([1.0, 0.0, 0.0, 0.0]);

    /// Normalises any non-zero finite quaternion `[w, x, y, z]`.
    ///
    /// # Errors
    /// [`RotationError::NonFinite`] or [`RotationError::ZeroQuaternion`].
    pub fn from_wxyz(q: [f64; 4]) -> Result<Self, RotationError> {
        if q.iter().any(|c| !c.is_finite()) {
            return Err(RotationError::NonFinite);
        }
        unit_direction(q)
            .map(Self)
            .ok_or(RotationError::ZeroQuaternion)
    }

    /// Normalises a quaternion given scalar last, `[x, y, z, w]`.
    ///
    /// # Errors
    /// As [`UnitQuat::from_wxyz`].
    pub fn from_xyzw(q: [f64; 4]) -> Result<Self, RotationError> {
        Self::from_wxyz([q[3], q[0], q[1], q[2]])
    }

    /// Builds from components already known to be a unit quaternion (internal use: products of
    /// unit quaternions, closed forms). Renormalises to absorb round-off.
    pub(crate) fn from_unit_components(q: [f64; 4]) -> Self {
        let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
        if n > 0.0 && n.is_finite() {
            Self(q.map(|c| c / n))
        } else {
            Self::IDENTITY
        }
    }

    /// The components `[w, x, y, z]` (sign as stored).
    pub fn wxyz(&self) -> [f64; 4] {
        self.0
    }

    /// The components `[w, x, y, z]` of every quaternion of `qs`, in place (for the kernels
    /// that take quaternions of any length).
    pub fn components(qs: &[UnitQuat]) -> &[[f64; 4]] {
        bytemuck::cast_slice(qs)
    }

    /// The components `[w, x, y, z]` in place (for loads from where they are stored).
    pub(crate) fn wxyz_ref(&self) -> &[f64; 4] {
        &self.0
    }

    /// The canonical components: w ≥ 0, and when w = 0 the first non-zero of x, y, z positive.
    pub fn canonical(&self) -> [f64; 4] {
        let q = self.0;
        let flip = if q[0] != 0.0 {
            q[0] < 0.0
        } else if q[1] != 0.0 {
            q[1] < 0.0
        } else if q[2] != 0.0 {
            q[2] < 0.0
        } else {
            q[3] < 0.0
        };
        if flip {
            q.map(|c| -c)
        } else {
            q.map(|c| c + 0.0)
        }
    }

    /// The conjugate (inverse) rotation.
    pub fn inverse(&self) -> Self {
        let [w, x, y, z] = self.0;
        Self([w, -x, -y, -z])
    }

    /// Hamilton product `self ⊗ other`: the rotation `R(self) R(other)`.
    pub fn compose(&self, other: &Self) -> Self {
        Self(quat_mul(&self.0, &other.0))
    }

    /// Rotates a vector: `R(q) v`.
    pub fn rotate(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.to_matrix() * v
    }

    /// The rotation angle in [0, π], by `2·atan2(|v|, |w|)` [Huynh09 App. A].
    pub fn angle(&self) -> f64 {
        let [w, x, y, z] = self.0;
        2.0 * (x * x + y * y + z * z).sqrt().atan2(w.abs())
    }

    /// The rotation matrix `R(q) = (w² − |v|²) I + 2 v vᵀ + 2 w [v]×`.
    pub fn to_matrix(&self) -> Matrix3<f64> {
        let [w, x, y, z] = self.0;
        let (xx, yy, zz) = (x * x, y * y, z * z);
        let (xy, xz, yz) = (x * y, x * z, y * z);
        let (wx, wy, wz) = (w * x, w * y, w * z);
        Matrix3::new(
            1.0 - 2.0 * (yy + zz),
            2.0 * (xy - wz),
            2.0 * (xz + wy),
            2.0 * (xy + wz),
            1.0 - 2.0 * (xx + zz),
            2.0 * (yz - wx),
            2.0 * (xz - wy),
            2.0 * (yz + wx),
            1.0 - 2.0 * (xx + yy),
        )
    }

    /// Quaternion of a matrix that is already a proper rotation (within round-off), by
    /// Shepperd's method: the largest of the four squared components is taken from the diagonal,
    /// the others from off-diagonal sums, so no component is found by cancellation.
    pub fn from_rotation_matrix(m: &Matrix3<f64>) -> Self {
        let t = m.trace();
        let (m00, m11, m22) = (m[(0, 0)], m[(1, 1)], m[(2, 2)]);
        let q = if t >= m00 && t >= m11 && t >= m22 {
            let s = (1.0 + t).max(0.0).sqrt() * 2.0; // s = 4w
            [
                0.25 * s,
                (m[(2, 1)] - m[(1, 2)]) / s,
                (m[(0, 2)] - m[(2, 0)]) / s,
                (m[(1, 0)] - m[(0, 1)]) / s,
            ]
        } else if m00 >= m11 && m00 >= m22 {
            let s = (1.0 + m00 - m11 - m22).max(0.0).sqrt() * 2.0; // s = 4x
            [
                (m[(2, 1)] - m[(1, 2)]) / s,
                0.25 * s,
                (m[(0, 1)] + m[(1, 0)]) / s,
                (m[(0, 2)] + m[(2, 0)]) / s,
            ]
        } else if m11 >= m22 {
            let s = (1.0 + m11 - m00 - m22).max(0.0).sqrt() * 2.0; // s = 4y
            [
                (m[(0, 2)] - m[(2, 0)]) / s,
                (m[(0, 1)] + m[(1, 0)]) / s,
                0.25 * s,
                (m[(1, 2)] + m[(2, 1)]) / s,
            ]
        } else {
            let s = (1.0 + m22 - m00 - m11).max(0.0).sqrt() * 2.0; // s = 4z
            [
                (m[(1, 0)] - m[(0, 1)]) / s,
                (m[(0, 2)] + m[(2, 0)]) / s,
                (m[(1, 2)] + m[(2, 1)]) / s,
                0.25 * s,
            ]
        };
        Self::from_unit_components(q)
    }

    /// Checks that `m` is a rotation within `tolerance` (max-abs of `RᵀR − I`) with det > 0 and
    /// returns its quaternion.
    ///
    /// # Errors
    /// [`RotationError::NonFinite`], [`RotationError::NotOrthonormal`],
    /// [`RotationError::Improper`], [`RotationError::InvalidTolerance`].
    pub fn from_matrix_checked(m: &Matrix3<f64>, tolerance: f64) -> Result<Self, RotationError> {
        if !(tolerance.is_finite() && tolerance >= 0.0) {
            return Err(RotationError::InvalidTolerance);
        }
        if m.iter().any(|c| !c.is_finite()) {
            return Err(RotationError::NonFinite);
        }
        let deviation = orthonormality_deviation(m);
        if deviation > tolerance {
            return Err(RotationError::NotOrthonormal {
                deviation,
                tolerance,
            });
        }
        let determinant = m.determinant();
        if determinant <= 0.0 {
            return Err(RotationError::Improper { determinant });
        }
        Ok(Self::from_rotation_matrix(m))
    }

    /// Projects any finite matrix onto the nearest proper rotation [Kanatani94 Thm 1, eq 13]
    /// (the SVD fit of the `fit` module with K = m) and returns its quaternion.
    ///
    /// # Errors
    /// [`RotationError::NonFinite`].
    pub fn from_matrix_orthonormalized(m: &Matrix3<f64>) -> Result<Self, RotationError> {
        if m.iter().any(|c| !c.is_finite()) {
            return Err(RotationError::NonFinite);
        }
        let r = crate::geometry::fit::nearest_rotation(m);
        Ok(Self::from_rotation_matrix(&r))
    }

    /// The exponential map of a rotation vector θu (radians).
    ///
    /// ```text
    /// q = (cos θ/2, (sin(θ/2)/θ) · θu)
    /// ```
    ///
    /// # Errors
    /// [`RotationError::NonFinite`].
    pub fn from_rotation_vector(v: &Vector3<f64>) -> Result<Self, RotationError> {
        if v.iter().any(|c| !c.is_finite()) {
            return Err(RotationError::NonFinite);
        }
        let theta = scaled_norm(v.as_slice());
        if !theta.is_finite() {
            return Err(RotationError::NonFinite);
        }
        let half = 0.5 * theta;
        // sin(θ/2)/θ → 1/2 as θ → 0; the direct quotient is accurate for every θ > 0.
        let k = if theta == 0.0 {
            0.5
        } else {
            half.sin() / theta
        };
        Ok(Self::from_unit_components([
            half.cos(),
            k * v[0],
            k * v[1],
            k * v[2],
        ]))
    }

    /// Rotation by `angle` (radians) about `axis` (any non-zero length).
    ///
    /// # Errors
    /// [`RotationError::NonFinite`], [`RotationError::ZeroAxis`].
    pub fn from_axis_angle(axis: &Vector3<f64>, angle: f64) -> Result<Self, RotationError> {
        if axis.iter().any(|c| !c.is_finite()) || !angle.is_finite() {
            return Err(RotationError::NonFinite);
        }
        let [ux, uy, uz] =
            unit_direction([axis.x, axis.y, axis.z]).ok_or(RotationError::ZeroAxis)?;
        let (s, c) = (0.5 * angle).sin_cos();
        Ok(Self::from_unit_components([c, s * ux, s * uy, s * uz]))
    }

    /// The rotation vector θu with θ ∈ [0, π] (the log map, [Huynh09 App. A]).
    pub fn to_rotation_vector(&self) -> Vector3<f64> {
        let [w, x, y, z] = self.canonical();
        let s = (x * x + y * y + z * z).sqrt();
        if s == 0.0 {
            return Vector3::zeros();
        }
        let theta = 2.0 * s.atan2(w);
        let k = theta / s;
        Vector3::new(k * x, k * y, k * z)
    }

    /// Unit axis and angle θ ∈ [0, π]; the identity gives the axis (1, 0, 0) and θ = 0.
    pub fn to_axis_angle(&self) -> (Vector3<f64>, f64) {
        let [w, x, y, z] = self.canonical();
        let s = (x * x + y * y + z * z).sqrt();
        if s == 0.0 {
            return (Vector3::x(), 0.0);
        }
        (Vector3::new(x / s, y / s, z / s), 2.0 * s.atan2(w))
    }
}

/// Hamilton product of `[w, x, y, z]` quaternions.
#[inline]
pub(crate) fn quat_mul(a: &[f64; 4], b: &[f64; 4]) -> [f64; 4] {
    let [aw, ax, ay, az] = *a;
    let [bw, bx, by, bz] = *b;
    [
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ]
}

/// `max |RᵀR − I|` over the nine entries.
pub fn orthonormality_deviation(m: &Matrix3<f64>) -> f64 {
    let g = m.transpose() * m - Matrix3::identity();
    g.iter().fold(0.0_f64, |a, c| a.max(c.abs()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::testing::random_quat;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn same_rotation(a: &UnitQuat, b: &UnitQuat, tol: f64) -> bool {
        let (ca, cb) = (a.canonical(), b.canonical());
        ca.iter().zip(cb.iter()).all(|(x, y)| (x - y).abs() <= tol)
    }

    #[test]
    fn matrix_round_trip_is_exact_to_round_off_for_thousands_of_rotations() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..5000 {
            let q = random_quat(&mut rng);
            let m = q.to_matrix();
            assert!(
                orthonormality_deviation(&m) < 4e-15,
                "{}",
                orthonormality_deviation(&m)
            );
            assert!((m.determinant() - 1.0).abs() < 1e-14);
            let back = UnitQuat::from_matrix_checked(&m, DEFAULT_MATRIX_TOLERANCE).unwrap();
            assert!(same_rotation(&q, &back, 1e-15 * 4.0));
        }
    }

    #[test]
    fn rotation_vector_round_trip_holds_from_tiny_to_pi() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for k in 0..3000 {
            let q = random_quat(&mut rng);
            let (axis, _) = q.to_axis_angle();
            let angle = match k % 3 {
                0 => 10f64.powf(-rng.random_range(0.0..14.0)),
                1 => std::f64::consts::PI - 10f64.powf(-rng.random_range(3.0..12.0)),
                _ => rng.random_range(0.0..std::f64::consts::PI),
            };
            let r = UnitQuat::from_axis_angle(&axis, angle).unwrap();
            let v = r.to_rotation_vector();
            assert!((v.norm() - angle).abs() <= 2e-15 * angle, "{angle}");
            let back = UnitQuat::from_rotation_vector(&v).unwrap();
            assert!(same_rotation(&r, &back, 1e-15));
        }
    }

    #[test]
    fn tiny_rotation_vector_keeps_its_angle_to_the_last_bit() {
        let v = Vector3::new(1e-12, -2e-12, 3e-13);
        let q = UnitQuat::from_rotation_vector(&v).unwrap();
        let back = q.to_rotation_vector();
        assert!((back - v).norm() <= 1e-28);
        assert!((q.angle() - v.norm()).abs() <= 1e-27);
    }

    #[test]
    fn a_reflection_is_rejected_and_not_turned_into_a_rotation() {
        let m = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        assert!(matches!(
            UnitQuat::from_matrix_checked(&m, DEFAULT_MATRIX_TOLERANCE),
            Err(RotationError::Improper { .. })
        ));
    }

    #[test]
    fn a_scaled_matrix_is_rejected_beyond_the_tolerance() {
        let m = Matrix3::identity() * (1.0 + 1e-5);
        assert!(matches!(
            UnitQuat::from_matrix_checked(&m, 1e-6),
            Err(RotationError::NotOrthonormal { .. })
        ));
        assert!(UnitQuat::from_matrix_checked(&m, 1e-4).is_ok());
    }

    #[test]
    fn zero_and_non_finite_quaternions_are_errors() {
        assert_eq!(
            UnitQuat::from_wxyz([0.0; 4]),
            Err(RotationError::ZeroQuaternion)
        );
        assert_eq!(
            UnitQuat::from_wxyz([f64::NAN, 0.0, 0.0, 1.0]),
            Err(RotationError::NonFinite)
        );
        assert_eq!(
            UnitQuat::from_axis_angle(&Vector3::zeros(), 1.0),
            Err(RotationError::ZeroAxis)
        );
    }

    #[test]
    fn huge_and_tiny_quaternions_normalise_without_overflow() {
        let a = UnitQuat::from_wxyz([1e300, 1e300, 0.0, 0.0]).unwrap();
        let b = UnitQuat::from_wxyz([1e-300, 1e-300, 0.0, 0.0]).unwrap();
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((a.wxyz()[0] - h).abs() < 2.3e-16 && (b.wxyz()[1] - h).abs() < 2.3e-16);
    }

    #[test]
    fn entries_near_f64_max_or_subnormal_still_normalise_to_unit_length() {
        // Found by the cargo-fuzz geometry target: the norm of this quaternion overflows.
        let q = UnitQuat::from_wxyz([
            -5.487463454538024e303,
            -1.7976931348539364e308,
            4.556951262222748e-305,
            -5.486129280331905e303,
        ])
        .unwrap();
        let n: f64 = q.wxyz().iter().map(|c| c * c).sum();
        assert!((n - 1.0).abs() < 1e-15, "{:?}", q.wxyz());
        let q = UnitQuat::from_wxyz([0.0, 1.136e-321, 0.0, 3.03554e-319]).unwrap();
        let n: f64 = q.wxyz().iter().map(|c| c * c).sum();
        assert!((n - 1.0).abs() < 1e-15, "{:?}", q.wxyz());
        let r = UnitQuat::from_axis_angle(&Vector3::new(1.7e308, 1.7e308, 0.0), 1.0).unwrap();
        assert!((r.angle() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn canonical_sign_makes_w_non_negative_and_breaks_ties_on_x() {
        let q = UnitQuat::from_wxyz([-0.5, 0.5, -0.5, 0.5]).unwrap();
        assert_eq!(q.canonical(), [0.5, -0.5, 0.5, -0.5]);
        let p = UnitQuat::from_wxyz([0.0, 0.0, -1.0, 0.0]).unwrap();
        assert_eq!(p.canonical(), [0.0, 0.0, 1.0, 0.0]);
    }

    #[test]
    fn half_turn_matrices_convert_exactly() {
        for axis in [Vector3::x(), Vector3::y(), Vector3::z()] {
            let q = UnitQuat::from_axis_angle(&axis, std::f64::consts::PI).unwrap();
            let m = q.to_matrix();
            let back = UnitQuat::from_matrix_checked(&m, 1e-12).unwrap();
            assert!(same_rotation(&q, &back, 1e-15));
            assert!((back.angle() - std::f64::consts::PI).abs() < 1e-15);
        }
    }
}

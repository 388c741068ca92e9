//! How well a calibration closes its equations: per motion (AX = XB) or per pose (AX = ZB),
//! the geodesic angle Φ6 between the two sides' rotations and the distance between their
//! translations, with rmse, mean and max; and the degeneracy analysis of the motions' rotation
//! axes (Kanatani 1994 Theorem 1 on their correlation).
//!
//! ```text
//! AX = XB:  rotation  Φ6(R_A R_X, R_X R_B)                    [Huynh09 eq 23]
//!           translation ‖(R_A t_X + t_A) − (R_X t_B + t_X)‖
//! AX = ZB:  rotation  Φ6(R_A R_X, R_Z R_B),   translation ‖(R_A t_X + t_A) − (R_Z t_B + t_Z)‖
//! ```
//!
//! Φ6 is taken from the chords of the two quaternions (4 atan2(d, s)), exact at tiny angles.
//! A reflection X (Park's formula can return one) has no quaternion, but (A X)ᵀ(X B) =
//! (A P)ᵀ(P B) for the rotation P = −X, so its rotation residuals are those of P.

use super::motions::{Motion, Rigid};
use super::{ResidualStatistics, Residuals, RigidTransform, Summary, Undetermined};
use crate::geometry::distance::geodesic_distance;
use crate::geometry::fit::{FitMethod, NonUnique, RotationFit, fit_correlation};
use crate::geometry::rotation::UnitQuat;
use crate::geometry::trajectory::statistics::compensated_sum;
use nalgebra::Matrix3;

/// The proper rotation of ±`m`: `m` itself, or −`m` for a reflection.
pub(super) fn proper_part(m: &Matrix3<f64>) -> UnitQuat {
    if m.determinant() < 0.0 {
        UnitQuat::from_rotation_matrix(&(-m))
    } else {
        UnitQuat::from_rotation_matrix(m)
    }
}

/// The residuals of X on every motion.
pub(super) fn motion_residuals(motions: &[Motion], x: &RigidTransform) -> Residuals {
    let q = proper_part(&x.rotation);
    let (rotation, translation) = motions
        .iter()
        .map(|m| {
            let rotation = geodesic_distance(&m.a.q.compose(&q), &q.compose(&m.b.q));
            let left = m.a.r * x.translation + m.a.t;
            let right = x.rotation * m.b.t + x.translation;
            (rotation, (left - right).norm())
        })
        .unzip();
    Residuals {
        rotation,
        translation,
    }
}

/// The residuals of A X = Z B on every pose (A_i, B_i).
pub(super) fn pose_residuals(
    a: &[Rigid],
    b: &[Rigid],
    x: &RigidTransform,
    z: &RigidTransform,
) -> Residuals {
    let (qx, qz) = (proper_part(&x.rotation), proper_part(&z.rotation));
    let (rotation, translation) = a
        .iter()
        .zip(b)
        .map(|(a, b)| {
            let rotation = geodesic_distance(&a.q.compose(&qx), &qz.compose(&b.q));
            let left = a.r * x.translation + a.t;
            let right = z.rotation * b.t + z.translation;
            (rotation, (left - right).norm())
        })
        .unzip();
    Residuals {
        rotation,
        translation,
    }
}

impl Summary {
    /// rmse, mean and max of `values` (compensated sums); zeros for none.
    pub(super) fn of(values: &[f64]) -> Self {
        if values.is_empty() {
            return Self {
                rmse: 0.0,
                mean: 0.0,
                max: 0.0,
            };
        }
        let n = values.len() as f64;
        Self {
            rmse: (compensated_sum(values.iter().map(|e| e * e)) / n).sqrt(),
            mean: compensated_sum(values.iter().copied()) / n,
            max: values.iter().fold(f64::NEG_INFINITY, |m, &e| m.max(e)),
        }
    }
}

impl ResidualStatistics {
    /// The summaries of both kinds of residual.
    pub(super) fn of(residuals: &Residuals) -> Self {
        Self {
            rotation: Summary::of(&residuals.rotation),
            translation: Summary::of(&residuals.translation),
        }
    }
}

/// A motion that rotates by at most this (radians, in A or B) counts as not rotating in K:
/// G_j⁻¹ G_i of two equal orientations keeps a vector part of a few ε from rounding, which
/// would otherwise make K = O of pure translations rank 1 (relative rank cannot tell round-off
/// from rotation when round-off is all there is). 32ε ≈ 7e-15 rad lies above that and three
/// orders of magnitude below the 1e-12 rad the geometry resolves.
pub const ROUND_OFF_ANGLE: f64 = 32.0 * f64::EPSILON;

/// The correlation K = Σ wₖ aₖ bₖᵀ of the motions' rotation vectors, A's as Kanatani's target
/// mα and B's as the source m′α [Kanatani94 eq 3], weights already scaled to max 1; motions
/// rotating by at most [`ROUND_OFF_ANGLE`] left out.
pub(super) fn axis_correlation(motions: &[Motion], weights: Option<&[f64]>) -> Matrix3<f64> {
    let weight = |k: usize| weights.and_then(|w| w.get(k)).copied().unwrap_or(1.0);
    motions
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let (a, b) = (m.a.q.to_rotation_vector(), m.b.q.to_rotation_vector());
            if a.norm() <= ROUND_OFF_ANGLE || b.norm() <= ROUND_OFF_ANGLE {
                return Matrix3::zeros();
            }
            weight(k) * a * b.transpose()
        })
        .fold(Matrix3::zeros(), |s, k| s + k)
}

/// Theorem 1 on K: the proper rotation maximising tr(RᵀK), with the rank and uniqueness of
/// the maximiser [Kanatani94 Thm 1, eq 13].
pub(super) fn fit_axes(k: &Matrix3<f64>) -> RotationFit {
    fit_correlation(k, FitMethod::Svd)
}

/// Why the motions leave the rotation undetermined, in hand-eye terms.
pub(super) fn undetermined(fit: &RotationFit) -> Option<Undetermined> {
    fit.non_unique.map(|why| match why {
        NonUnique::AnyRotation => Undetermined::NoRotation,
        NonUnique::AnyRotationAbout(axis) => Undetermined::SingleAxis { axis },
        NonUnique::ReflectionAbout(axis) => Undetermined::ReflectionAbout { axis },
    })
}

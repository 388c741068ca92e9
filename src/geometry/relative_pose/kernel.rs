//! The per-pair errors: the rotation error by the distance kernels, the angle between the
//! translation directions by atan2 of an accurate cross product, and their combination, written
//! into caller-owned columns so that a caller can split the pairs among threads.
//!
//! ```text
//! rotation_error     = Φ(R, R_gt)                       Φ6 = 4 atan2(d, s) of the chords [Huynh09 eq 23, eq 34]
//! translation angle  e = atan2(‖t × t_gt‖, t · t_gt) ∈ [0, π]
//! folded             min(e, π − e) = atan2(‖t × t_gt‖, |t · t_gt|) ∈ [0, π/2]
//! error              max(rotation_error, translation_error)   (or one of them)
//! ```
//!
//! glue-factory (`relative_pose_error`) takes both angles by `arccos`: of (tr(RᵀR_gt) − 1)/2 and of
//! t·t_gt/(‖t‖‖t_gt‖), clipped to [−1, 1]. A cosine within half an ulp of 1 is 1, so below
//! ~1e-8 rad its angles are 0 or 1.5e-8 (arccos of 1 − ε), and every angle carries an absolute
//! error of about ε/sin e. Here the rotation angle comes from the quaternion chords (exact
//! differences for nearby rotations) and the translation angle from a cross product whose
//! components are differences of products, each computed by Kahan's algorithm with a fused
//! multiply-add to a relative error of at most 2u = 2⁻⁵² (C.-P. Jeannerod, N. Louvet,
//! J.-M. Muller, *Further analysis of Kahan's algorithm for the accurate computation of 2 × 2
//! determinants*, Math. Comp. 82, 2013; tag Jeannerod13), so a 1e-9 rad error keeps its relative
//! accuracy (a plain cross product would carry an absolute error of ~1e-16, 1e-7 relative).
//! The folded angle is atan2 of |t·t_gt|, never π − e, which would lose the digits of a tiny
//! folded angle to the rounding of π.
//!
//! Each vector is first scaled by the power of two that puts its largest component in [1, 2):
//! exact, it leaves the angle unchanged, and no product of components can over- or underflow.

use super::error::{RelativePoseError, RelativePoseField};
use super::options::{Combine, MetricKind, PairErrorOptions, TranslationSign};
use super::poses::RelativePoses;
use crate::geometry::distance::{Side, metric_into};
use crate::geometry::euler::euler_distances_into;
use crate::geometry::fastmath::{self, multiversion};
use crate::geometry::linalg::scaling::{PowerOfTwo, binary_exponent, power_of_two};
use crate::geometry::rotation::UnitQuat;

/// Pairs converted to Euler angles at a time for Φ1: the angles of both sides stay on the stack
/// (2 × 64 × 24 bytes) and the conversion and the distance run as batch kernels.
const EULER_BLOCK: usize = 64;

/// The output columns of [`PairKernel::fill`], one entry per pair, of equal lengths.
#[derive(Debug)]
pub struct PairErrorsMut<'a> {
    rotation_error: &'a mut [f64],
    translation_error: &'a mut [f64],
    error: &'a mut [f64],
}

impl<'a> PairErrorsMut<'a> {
    /// The three columns; `None` unless they have the same length.
    pub fn new(
        rotation_error: &'a mut [f64],
        translation_error: &'a mut [f64],
        error: &'a mut [f64],
    ) -> Option<Self> {
        let n = rotation_error.len();
        (translation_error.len() == n && error.len() == n).then_some(Self {
            rotation_error,
            translation_error,
            error,
        })
    }

    /// The number of pairs.
    pub fn len(&self) -> usize {
        self.error.len()
    }

    /// Whether there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.error.is_empty()
    }

    /// The columns of the pairs before `mid` and from `mid` on; `None` when `mid > len`.
    pub fn split_at(self, mid: usize) -> Option<(Self, Self)> {
        let (r0, r1) = self.rotation_error.split_at_mut_checked(mid)?;
        let (t0, t1) = self.translation_error.split_at_mut_checked(mid)?;
        let (e0, e1) = self.error.split_at_mut_checked(mid)?;
        Some((
            Self {
                rotation_error: r0,
                translation_error: t0,
                error: e0,
            },
            Self {
                rotation_error: r1,
                translation_error: t1,
                error: e1,
            },
        ))
    }
}

/// Checked inputs of the per-pair errors: as many estimates as references and valid options.
/// Copy and `Sync`, so that the parts of a split can share it.
#[derive(Debug, Clone, Copy)]
pub struct PairKernel<'a> {
    estimate: RelativePoses<'a>,
    reference: RelativePoses<'a>,
    options: PairErrorOptions,
}

impl<'a> PairKernel<'a> {
    /// The kernel of `estimate` against `reference`.
    ///
    /// # Errors
    ///
    /// [`RelativePoseError::LengthMismatch`] (field: the reference rotations) when the two
    /// have different lengths, and the errors of [`PairErrorOptions::validate`].
    pub fn new(
        estimate: RelativePoses<'a>,
        reference: RelativePoses<'a>,
        options: &PairErrorOptions,
    ) -> Result<Self, RelativePoseError> {
        options.validate()?;
        if reference.len() != estimate.len() {
            return Err(RelativePoseError::LengthMismatch {
                field: RelativePoseField::ReferenceRotations,
                found: reference.len(),
                expected: estimate.len(),
            });
        }
        Ok(Self {
            estimate,
            reference,
            options: *options,
        })
    }

    /// The number of pairs.
    pub fn len(&self) -> usize {
        self.estimate.len()
    }

    /// Whether there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.estimate.is_empty()
    }

    /// The estimated poses.
    pub fn estimate(&self) -> RelativePoses<'a> {
        self.estimate
    }

    /// The options.
    pub fn options(&self) -> &PairErrorOptions {
        &self.options
    }

    /// The errors of the pairs `first .. first + out.len()` (a part of a split, or all of them
    /// with `first` = 0), in the unit of `angle_scale`. A zero estimated translation gives a
    /// translation error and an error of +∞; a zero reference translation that is not ignored
    /// gives NaN (the evaluation refuses it before). Pairs past the end are left as NaN.
    pub fn fill(&self, first: usize, out: PairErrorsMut<'_>) {
        let range = first..first.saturating_add(out.len());
        let (Some(estimate), Some(reference)) = (
            self.estimate.slice(range.clone()),
            self.reference.slice(range),
        ) else {
            out.rotation_error.fill(f64::NAN);
            out.translation_error.fill(f64::NAN);
            out.error.fill(f64::NAN);
            return;
        };
        let o = &self.options;
        rotation_errors_into(
            o.rotation_metric.0,
            estimate.rotations(),
            reference.rotations(),
            o.angle_scale,
            out.rotation_error,
        );
        translation_errors_into(
            o.translation_sign,
            o.ignore_reference_translation_below,
            estimate.translations(),
            reference.translations(),
            o.angle_scale,
            out.translation_error,
        );
        combine_into(
            o.combine,
            out.rotation_error,
            out.translation_error,
            out.error,
        );
    }
}

/// `out[k] = scale · Φ(a_k, b_k)` for an angle-valued metric.
fn rotation_errors_into(
    metric: MetricKind,
    a: &[UnitQuat],
    b: &[UnitQuat],
    scale: f64,
    out: &mut [f64],
) {
    match metric {
        // [Huynh09 eq 23, eq 34]: Φ6 = 4 atan2(d, s); Φ3 = 2 atan2(d, s) [eq 19]
        MetricKind::Chords(metric) => {
            // Unit quaternions: the fast kernel takes every pair.
            let _ = metric_into(
                metric,
                Side::Each(UnitQuat::components(a)),
                Side::Each(UnitQuat::components(b)),
                scale,
                out,
            );
        }
        MetricKind::Euler(sequence) => {
            // [Huynh09 eq 17] on the canonical angles of the sequence
            let mut angles_a = [[0.0; 3]; EULER_BLOCK];
            let mut angles_b = [[0.0; 3]; EULER_BLOCK];
            for ((a, b), out) in a
                .chunks(EULER_BLOCK)
                .zip(b.chunks(EULER_BLOCK))
                .zip(out.chunks_mut(EULER_BLOCK))
            {
                let n = out.len();
                if let (Some(ea), Some(eb)) = (angles_a.get_mut(..n), angles_b.get_mut(..n)) {
                    sequence.angles_into(a, ea);
                    sequence.angles_into(b, eb);
                    euler_distances_into(Side::Each(ea), Side::Each(eb), scale, out);
                }
            }
        }
    }
}

/// a·b − c·d with a relative error of at most 2u: Kahan's algorithm, the rounding error of c·d
/// recovered exactly by a fused multiply-add [Jeannerod13, Kahan's algorithm].
#[inline(always)]
fn difference_of_products(a: f64, b: f64, c: f64, d: f64) -> f64 {
    let w = c * d;
    let e = (-c).mul_add(d, w); // w − c·d, exact
    let f = a.mul_add(b, -w); // a·b − w, rounded once
    f + e
}

/// `v` times the power of two that puts its largest |component| in [1, 2) (exact), and the
/// exponent e of that scaling (v = scaled · 2^e); `None` for the zero vector.
#[inline(always)]
fn to_unit_range(v: &[f64; 3]) -> Option<([f64; 3], i32)> {
    let [x, y, z] = *v;
    let m = x.abs().max(y.abs()).max(z.abs());
    if m == 0.0 {
        return None;
    }
    let e = binary_exponent(m);
    let down = power_of_two(-e);
    Some((v.map(|c| c * down), e))
}

/// The angle between `t` and `g` (radians), folded or signed; +∞ for a zero `t`, 0 when
/// ‖g‖ < `ignore_below`, NaN for a zero `g` otherwise.
#[inline(always)]
fn translation_angle<const FOLDED: bool>(t: &[f64; 3], g: &[f64; 3], ignore_below: f64) -> f64 {
    let Some((t, _)) = to_unit_range(t) else {
        return f64::INFINITY;
    };
    let Some((g, g_exponent)) = to_unit_range(g) else {
        return if 0.0 < ignore_below { 0.0 } else { f64::NAN };
    };
    let [t0, t1, t2] = t;
    let [g0, g1, g2] = g;
    if 0.0 < ignore_below {
        // glue-factory's `ignore_gt_t_thr`: ‖t_gt‖ < threshold, pure rotation
        let norm = PowerOfTwo::new(g_exponent).times((g0 * g0 + g1 * g1 + g2 * g2).sqrt());
        if norm < ignore_below {
            return 0.0;
        }
    }
    let c0 = difference_of_products(t1, g2, t2, g1);
    let c1 = difference_of_products(t2, g0, t0, g2);
    let c2 = difference_of_products(t0, g1, t1, g0);
    let sine = (c0 * c0 + c1 * c1 + c2 * c2).sqrt(); // ‖t × g‖
    let cosine = t0 * g0 + t1 * g1 + t2 * g2; // t · g
    if FOLDED {
        // min(e, π − e) = atan2(‖t × g‖, |t · g|)
        fastmath::atan2_nonneg(sine, cosine.abs())
    } else {
        fastmath::atan2(sine, cosine)
    }
}

#[inline(always)]
fn translation_errors_into_generic(
    sign: TranslationSign,
    ignore_below: f64,
    t: &[[f64; 3]],
    g: &[[f64; 3]],
    scale: f64,
    out: &mut [f64],
) {
    match sign {
        TranslationSign::Folded => {
            for ((o, t), g) in out.iter_mut().zip(t).zip(g) {
                *o = translation_angle::<true>(t, g, ignore_below) * scale;
            }
        }
        TranslationSign::Signed => {
            for ((o, t), g) in out.iter_mut().zip(t).zip(g) {
                *o = translation_angle::<false>(t, g, ignore_below) * scale;
            }
        }
    }
}

multiversion! {
    /// `out[k] = scale ·` the angle between `t[k]` and `g[k]`, folded or signed.
    fn translation_errors_into(
        sign: TranslationSign,
        ignore_below: f64,
        t: &[[f64; 3]],
        g: &[[f64; 3]],
        scale: f64,
        out: &mut [f64],
    ) => translation_errors_into_generic
}

/// `error[k]` from `rotation[k]` and `translation[k]`: the maximum or one of them; +∞ whenever
/// the translation error is +∞ (a zero estimated translation); NaN propagates.
fn combine_into(combine: Combine, rotation: &[f64], translation: &[f64], error: &mut [f64]) {
    let pairs = error.iter_mut().zip(rotation.iter().zip(translation));
    match combine {
        Combine::Max => {
            for (e, (&r, &t)) in pairs {
                *e = if r >= t { r } else { t }; // NaN in t propagates (f64::max would drop it)
            }
        }
        Combine::Rotation => {
            for (e, (&r, &t)) in pairs {
                *e = if t == f64::INFINITY { t } else { r };
            }
        }
        Combine::Translation => {
            for (e, (_, &t)) in pairs {
                *e = t;
            }
        }
    }
}

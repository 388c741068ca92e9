//! Rotation batches (api.md "Rotation batches"): the wire form, and its conversion into checked
//! unit quaternions with a JSON Pointer for every bad element.

use super::binary::{ArrayField, Slot, Slots};
use super::block::Block;
use super::error::{ApiError, FieldError, MAX_REPORTED_ERRORS};
use super::pipeline::parallel::PARALLEL_THRESHOLD;
use super::wire::{AngleUnit, Mat3, Quat4, Vec3, matrix, present_fields};
use crate::geometry::euler::EulerSequence;
use crate::geometry::rotation::{DEFAULT_MATRIX_TOLERANCE, RotationError, UnitQuat};
use nalgebra::Vector3;
use rayon::prelude::*;
use serde::Deserialize;
use std::borrow::Cow;
use utoipa::ToSchema;

/// A batch of rotations: exactly one of `quaternions`, `matrices`, `rotation_vectors`,
/// `axis_angles`, `euler`. A single rotation is a batch of one.
#[derive(Debug, Clone, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RotationBatch {
    /// Quaternions `[w, x, y, z]` (scalar first, as in both papers), or `[x, y, z, w]` with
    /// `scalar_last`. Any non-zero finite length is normalised; q and −q are one rotation.
    #[schema(value_type = Option<Vec<super::schema::Quaternion>>, min_items = 1)]
    pub quaternions: Option<Block<Quat4>>,
    /// Read `quaternions` as `[x, y, z, w]`.
    #[serde(default)]
    pub scalar_last: bool,
    /// Row-major rotation matrices; each must satisfy max |RᵀR − I| ≤ `tolerance` and det > 0
    /// unless `orthonormalize` is set.
    #[schema(value_type = Option<Vec<super::schema::Matrix3>>, min_items = 1)]
    pub matrices: Option<Block<Mat3>>,
    /// Tolerance on max |RᵀR − I| for `matrices` (default 1e-6).
    #[schema(minimum = 0.0)]
    pub tolerance: Option<f64>,
    /// Project each matrix onto the nearest proper rotation (Kanatani Theorem 1) instead of
    /// checking it.
    #[serde(default)]
    pub orthonormalize: bool,
    /// Rotation vectors: axis times angle (radians, or degrees with `"degrees": true`).
    #[schema(value_type = Option<Vec<super::schema::Vector3>>, min_items = 1)]
    pub rotation_vectors: Option<Block<Vec3>>,
    /// Axis–angle pairs `[ax, ay, az, angle]`; the axis may have any non-zero length.
    #[schema(value_type = Option<Vec<super::schema::AxisAngle>>, min_items = 1)]
    pub axis_angles: Option<Block<Quat4>>,
    /// Euler angles `[a, b, c]` of the axis sequence `sequence`.
    #[schema(value_type = Option<Vec<super::schema::Vector3>>, min_items = 1)]
    pub euler: Option<Block<Vec3>>,
    /// The Euler axis sequence, as in scipy: upper case intrinsic (`"ZYX"`), lower case
    /// extrinsic (`"xyz"`), Tait–Bryan or proper (`"ZXZ"`). Required with `euler`.
    #[schema(example = "ZYX")]
    pub sequence: Option<String>,
}

impl RotationBatch {
    /// The number of rotations, whichever key carries them.
    pub fn len(&self) -> usize {
        self.quaternions
            .as_ref()
            .map(|b| b.len())
            .or_else(|| self.matrices.as_ref().map(|b| b.len()))
            .or_else(|| self.rotation_vectors.as_ref().map(|b| b.len()))
            .or_else(|| self.axis_angles.as_ref().map(|b| b.len()))
            .or_else(|| self.euler.as_ref().map(|b| b.len()))
            .unwrap_or(0)
    }

    /// Whether the batch carries no rotation.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The Euler sequence of an `euler` batch, if it is one and the sequence is valid.
    pub fn euler_sequence(&self) -> Option<EulerSequence> {
        self.euler.as_ref()?;
        self.sequence.as_deref()?.parse().ok()
    }
}

impl Slots for RotationBatch {
    fn slot(&mut self, place: &[&str]) -> Option<Slot<'_>> {
        let field: &mut dyn ArrayField = match place {
            ["quaternions"] => &mut self.quaternions,
            ["matrices"] => &mut self.matrices,
            ["rotation_vectors"] => &mut self.rotation_vectors,
            ["axis_angles"] => &mut self.axis_angles,
            ["euler"] => &mut self.euler,
            ["tolerance"] => &mut self.tolerance,
            _ => return None,
        };
        Some(Slot::Array(field))
    }
}

/// Converts every element with `f`, in parallel for long batches, collecting the first errors
/// with their pointers.
fn convert_all<T: Sync>(
    items: &[T],
    pointer: &str,
    f: impl Fn(&T) -> Result<UnitQuat, RotationError> + Sync,
) -> Result<Vec<UnitQuat>, ApiError> {
    // The valid batch (every request that gets an answer) is collected straight into its
    // vector; only when some element fails are the elements converted again for the errors.
    let converted: Result<Vec<UnitQuat>, RotationError> = if items.len() >= PARALLEL_THRESHOLD {
        // Written in place (an indexed walk): collecting a parallel iterator of `Result`s would
        // gather pieces in a list and copy them together.
        let mut out = vec![UnitQuat::IDENTITY; items.len()];
        out.par_iter_mut()
            .zip(items)
            .try_for_each(|(o, item)| f(item).map(|q| *o = q))
            .map(|()| out)
    } else {
        items.iter().map(&f).collect()
    };
    if let Ok(out) = converted {
        return Ok(out);
    }
    let errors: Vec<FieldError> = items
        .iter()
        .enumerate()
        .filter_map(|(i, item)| {
            f(item).err().map(|e| FieldError {
                pointer: format!("{pointer}/{i}"),
                message: e.to_string(),
            })
        })
        .take(MAX_REPORTED_ERRORS)
        .collect();
    Err(ApiError::invalid_many(errors))
}

/// The quaternions of a batch as the distance kernels take them ([`crate::geometry::distance::sine_cosine`]):
/// scalar first, of any non-zero finite length. A `quaternions` batch is checked and used as it
/// is, without normalising it (the kernels fold the normalisation into their differences,
/// exactly); a scalar-last one is reordered into a copy; other representations are converted
/// into unit quaternions. Errors as [`to_rotations`].
///
/// # Errors
/// As [`to_rotations`].
pub fn to_components<'b>(
    batch: &'b RotationBatch,
    at: &str,
    unit: AngleUnit,
    max_items: usize,
) -> Result<Cow<'b, [Quat4]>, ApiError> {
    let Some(q) = &batch.quaternions else {
        let rotations = to_rotations(batch, at, unit, max_items)?;
        return Ok(Cow::Owned(UnitQuat::components(&rotations).to_vec()));
    };
    check_batch(batch, at, max_items)?;
    let check = |q: &Quat4| -> Result<(), RotationError> {
        if !q.iter().all(|c| c.is_finite()) {
            Err(RotationError::NonFinite)
        } else if q.iter().all(|&c| c == 0.0) {
            Err(RotationError::ZeroQuaternion)
        } else {
            Ok(())
        }
    };
    let fine = if q.len() >= PARALLEL_THRESHOLD {
        q.par_iter().try_for_each(check).is_ok()
    } else {
        q.iter().try_for_each(check).is_ok()
    };
    if !fine {
        let pointer = format!("{at}/quaternions");
        let errors: Vec<FieldError> = q
            .iter()
            .enumerate()
            .filter_map(|(i, q)| {
                check(q).err().map(|e| FieldError {
                    pointer: format!("{pointer}/{i}"),
                    message: e.to_string(),
                })
            })
            .take(MAX_REPORTED_ERRORS)
            .collect();
        return Err(ApiError::invalid_many(errors));
    }
    Ok(if batch.scalar_last {
        Cow::Owned(q.iter().map(|q| [q[3], q[0], q[1], q[2]]).collect())
    } else {
        Cow::Borrowed(q)
    })
}

/// The quaternions of a batch as they are, not checked (but for the checks of the batch as a
/// whole), when it is a `quaternions` batch scalar first: for the kernels that say whether they
/// could take every pair as it is ([`crate::geometry::distance::metric_into`]) and a caller that falls back to
/// [`to_components`] and the robust kernels when not. Any other batch is [`to_components`]'s.
///
/// # Errors
/// As [`to_components`], but for the elements of a quaternion batch.
pub fn unchecked_components<'b>(
    batch: &'b RotationBatch,
    at: &str,
    unit: AngleUnit,
    max_items: usize,
) -> Result<Cow<'b, [Quat4]>, ApiError> {
    match &batch.quaternions {
        Some(q) if !batch.scalar_last => {
            check_batch(batch, at, max_items)?;
            Ok(Cow::Borrowed(q))
        }
        _ => to_components(batch, at, unit, max_items),
    }
}

/// The checks of a batch as a whole: exactly one representation, not empty, not too long, a
/// tolerance only with matrices; the pointer of its array.
fn check_batch(batch: &RotationBatch, at: &str, max_items: usize) -> Result<String, ApiError> {
    let present =
        present_fields!(batch; quaternions, matrices, rotation_vectors, axis_angles, euler);
    let key = match present.as_slice() {
        [one] => *one,
        [] => {
            return Err(ApiError::invalid(
                at,
                "a rotation batch needs exactly one of quaternions, matrices, rotation_vectors, axis_angles, euler",
            ));
        }
        several => {
            return Err(ApiError::invalid(
                at,
                format!(
                    "a rotation batch takes exactly one representation, got {}",
                    several.join(", ")
                ),
            ));
        }
    };
    let pointer = format!("{at}/{key}");
    let n = batch.len();
    if n == 0 {
        return Err(ApiError::invalid(
            pointer,
            "empty batch: at least one rotation is needed",
        ));
    }
    if n > max_items {
        return Err(ApiError::invalid(
            pointer,
            format!("{n} rotations exceed the limit of {max_items} per batch"),
        ));
    }
    if batch.tolerance.is_some() && batch.matrices.is_none() {
        return Err(ApiError::invalid(
            format!("{at}/tolerance"),
            "tolerance applies to matrices only",
        ));
    }
    Ok(pointer)
}

/// Converts a batch into unit quaternions. `at` is the pointer of the batch object (e.g. `/a`),
/// `unit` the unit of its angles, `max_items` the per-request limit.
///
/// # Errors
/// 422 naming the batch when it has no key or several, is empty or too long; naming each bad
/// element otherwise (zero quaternion, non-rotation matrix, zero axis, bad sequence).
pub fn to_rotations(
    batch: &RotationBatch,
    at: &str,
    unit: AngleUnit,
    max_items: usize,
) -> Result<Vec<UnitQuat>, ApiError> {
    let pointer = check_batch(batch, at, max_items)?;
    if let Some(q) = &batch.quaternions {
        return if batch.scalar_last {
            convert_all(q, &pointer, |q| UnitQuat::from_xyzw(*q))
        } else {
            convert_all(q, &pointer, |q| UnitQuat::from_wxyz(*q))
        };
    }
    if let Some(m) = &batch.matrices {
        if batch.orthonormalize {
            return convert_all(m, &pointer, |m| {
                UnitQuat::from_matrix_orthonormalized(&matrix(m))
            });
        }
        let tol = batch.tolerance.unwrap_or(DEFAULT_MATRIX_TOLERANCE);
        if !(tol.is_finite() && tol >= 0.0) {
            return Err(ApiError::invalid(
                format!("{at}/tolerance"),
                RotationError::InvalidTolerance.to_string(),
            ));
        }
        return convert_all(m, &pointer, |m| {
            UnitQuat::from_matrix_checked(&matrix(m), tol)
        });
    }
    if let Some(v) = &batch.rotation_vectors {
        return convert_all(v, &pointer, |v| {
            UnitQuat::from_rotation_vector(&Vector3::from(v.map(|x| unit.to_radians(x))))
        });
    }
    if let Some(a) = &batch.axis_angles {
        return convert_all(a, &pointer, |a| {
            UnitQuat::from_axis_angle(&Vector3::new(a[0], a[1], a[2]), unit.to_radians(a[3]))
        });
    }
    if let Some(e) = &batch.euler {
        let seq = parse_sequence(batch.sequence.as_deref(), &format!("{at}/sequence"))?;
        return convert_all(e, &pointer, |e| {
            if e.iter().any(|x| !x.is_finite()) {
                return Err(RotationError::NonFinite);
            }
            Ok(seq.to_quat(e.map(|x| unit.to_radians(x))))
        });
    }
    Err(ApiError::invalid(at, "no rotations"))
}

/// Parses a required Euler sequence, naming `pointer` when it is missing or invalid.
pub fn parse_sequence(s: Option<&str>, pointer: &str) -> Result<EulerSequence, ApiError> {
    match s {
        None => Err(ApiError::invalid(
            pointer,
            "an Euler sequence is required here, e.g. \"ZYX\" (intrinsic) or \"xyz\" (extrinsic)",
        )),
        Some(s) => s
            .parse()
            .map_err(|e: crate::geometry::euler::SequenceError| {
                ApiError::invalid(pointer, e.to_string())
            }),
    }
}

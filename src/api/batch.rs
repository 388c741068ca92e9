//! Rotation batches (api.md "Rotation batches"): the wire form, and its conversion into checked
//! unit quaternions with a JSON Pointer for every bad element.

use super::error::{ApiError, FieldError, MAX_REPORTED_ERRORS};
use crate::geometry::euler::EulerSequence;
use crate::geometry::rotation::{DEFAULT_MATRIX_TOLERANCE, RotationError, UnitQuat};
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;
use serde::Deserialize;
use utoipa::ToSchema;

/// Batches at least this long are converted on all cores.
pub const PARALLEL_THRESHOLD: usize = 16 * 1024;

/// A quaternion `[w, x, y, z]` (or `[x, y, z, w]` with `scalar_last`).
pub type Quat4 = [f64; 4];
/// A row-major 3×3 matrix `[[r11, r12, r13], [r21, r22, r23], [r31, r32, r33]]`.
pub type Mat3 = [[f64; 3]; 3];
/// A vector `[x, y, z]`.
pub type Vec3 = [f64; 3];

/// A batch of rotations: exactly one of `quaternions`, `matrices`, `rotation_vectors`,
/// `axis_angles`, `euler`. A single rotation is a batch of one.
#[derive(Debug, Clone, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RotationBatch {
    /// Quaternions `[w, x, y, z]` (scalar first, as in both papers), or `[x, y, z, w]` with
    /// `scalar_last`. Any non-zero finite length is normalised; q and −q are one rotation.
    #[schema(value_type = Option<Vec<super::schema::Quaternion>>, min_items = 1)]
    pub quaternions: Option<Vec<Quat4>>,
    /// Read `quaternions` as `[x, y, z, w]`.
    #[serde(default)]
    pub scalar_last: bool,
    /// Row-major rotation matrices; each must satisfy max |RᵀR − I| ≤ `tolerance` and det > 0
    /// unless `orthonormalize` is set.
    #[schema(value_type = Option<Vec<super::schema::Matrix3>>, min_items = 1)]
    pub matrices: Option<Vec<Mat3>>,
    /// Tolerance on max |RᵀR − I| for `matrices` (default 1e-6).
    #[schema(minimum = 0.0)]
    pub tolerance: Option<f64>,
    /// Project each matrix onto the nearest proper rotation (Kanatani Theorem 1) instead of
    /// checking it.
    #[serde(default)]
    pub orthonormalize: bool,
    /// Rotation vectors: axis times angle (radians, or degrees with `"degrees": true`).
    #[schema(value_type = Option<Vec<super::schema::Vector3>>, min_items = 1)]
    pub rotation_vectors: Option<Vec<Vec3>>,
    /// Axis–angle pairs `[ax, ay, az, angle]`; the axis may have any non-zero length.
    #[schema(value_type = Option<Vec<super::schema::AxisAngle>>, min_items = 1)]
    pub axis_angles: Option<Vec<Quat4>>,
    /// Euler angles `[a, b, c]` of the axis sequence `sequence`.
    #[schema(value_type = Option<Vec<super::schema::Vector3>>, min_items = 1)]
    pub euler: Option<Vec<Vec3>>,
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
            .map(Vec::len)
            .or_else(|| self.matrices.as_ref().map(Vec::len))
            .or_else(|| self.rotation_vectors.as_ref().map(Vec::len))
            .or_else(|| self.axis_angles.as_ref().map(Vec::len))
            .or_else(|| self.euler.as_ref().map(Vec::len))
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

/// A row-major wire matrix as a nalgebra matrix.
pub fn mat3(m: &Mat3) -> Matrix3<f64> {
    Matrix3::new(
        m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
    )
}

/// Converts a batch into unit quaternions. `at` is the pointer of the batch object (e.g. `/a`),
/// `degrees` whether its angles are in degrees, `max_items` the per-request limit.
///
/// # Errors
/// 422 naming the batch when it has no key or several, is empty or too long; naming each bad
/// element otherwise (zero quaternion, non-rotation matrix, zero axis, bad sequence).
pub fn to_rotations(
    batch: &RotationBatch,
    at: &str,
    degrees: bool,
    max_items: usize,
) -> Result<Vec<UnitQuat>, ApiError> {
    let keys = [
        ("quaternions", batch.quaternions.is_some()),
        ("matrices", batch.matrices.is_some()),
        ("rotation_vectors", batch.rotation_vectors.is_some()),
        ("axis_angles", batch.axis_angles.is_some()),
        ("euler", batch.euler.is_some()),
    ];
    let present: Vec<&str> = keys.iter().filter(|k| k.1).map(|k| k.0).collect();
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
    let unit = if degrees {
        std::f64::consts::PI / 180.0
    } else {
        1.0
    };
    if batch.tolerance.is_some() && batch.matrices.is_none() {
        return Err(ApiError::invalid(
            format!("{at}/tolerance"),
            "tolerance applies to matrices only",
        ));
    }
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
                UnitQuat::from_matrix_orthonormalized(&mat3(m))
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
            UnitQuat::from_matrix_checked(&mat3(m), tol)
        });
    }
    if let Some(v) = &batch.rotation_vectors {
        return convert_all(v, &pointer, |v| {
            UnitQuat::from_rotation_vector(&(Vector3::new(v[0], v[1], v[2]) * unit))
        });
    }
    if let Some(a) = &batch.axis_angles {
        return convert_all(a, &pointer, |a| {
            UnitQuat::from_axis_angle(&Vector3::new(a[0], a[1], a[2]), a[3] * unit)
        });
    }
    if let Some(e) = &batch.euler {
        let seq = parse_sequence(batch.sequence.as_deref(), &format!("{at}/sequence"))?;
        return convert_all(e, &pointer, |e| {
            if e.iter().any(|x| !x.is_finite()) {
                return Err(RotationError::NonFinite);
            }
            Ok(seq.to_quat([e[0] * unit, e[1] * unit, e[2] * unit]))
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


/// Outputs per task of [`fill_chunked`]: large enough to amortise a task, small enough to stay in
/// cache and to balance two cores.
pub const KERNEL_CHUNK: usize = 8 * 1024;

/// A vector of `n` values written by `fill(offset, chunk)` for consecutive chunks, on all cores
/// above the parallel threshold (one call over everything below it).
pub fn fill_chunked<T: Copy + Default + Send>(
    n: usize,
    fill: impl Fn(usize, &mut [T]) + Sync + Send,
) -> Vec<T> {
    let mut out = vec![T::default(); n];
    if n >= PARALLEL_THRESHOLD {
        out.par_chunks_mut(KERNEL_CHUNK)
            .enumerate()
            .for_each(|(c, chunk)| fill(c * KERNEL_CHUNK, chunk));
    } else {
        fill(0, &mut out);
    }
    out
}

/// `f(chunk of items, chunk of outputs)` over equal-length chunks of `items` and of a new vector
/// of `items.len()` values, as [`fill_chunked`] does it.
pub fn map_chunked<S: Sync, T: Copy + Default + Send>(
    items: &[S],
    f: impl Fn(&[S], &mut [T]) + Sync + Send,
) -> Vec<T> {
    fill_chunked(items.len(), |k0, out: &mut [T]| {
        if let Some(chunk) = items.get(k0..k0 + out.len()) {
            f(chunk, out);
        }
    })
}

/// Maps `f` over a slice, on all cores above the parallel threshold, in order.
pub fn map_slice<T: Sync, U: Send>(items: &[T], f: impl Fn(&T) -> U + Sync + Send) -> Vec<U> {
    if items.len() >= PARALLEL_THRESHOLD {
        items.par_iter().map(f).collect()
    } else {
        items.iter().map(f).collect()
    }
}

/// Maps `f(index, item)` over a slice, on all cores above the parallel threshold, in order.
pub fn map_enumerated<T: Sync, U: Send>(
    items: &[T],
    f: impl Fn(usize, &T) -> U + Sync + Send,
) -> Vec<U> {
    if items.len() >= PARALLEL_THRESHOLD {
        items.par_iter().enumerate().map(|(i, x)| f(i, x)).collect()
    } else {
        items.iter().enumerate().map(|(i, x)| f(i, x)).collect()
    }
}

//! `POST /v1/rotations/convert`: a rotation batch into every representation.

use super::batch::{RotationBatch, parse_sequence, to_rotations};
use super::binary::{Slot, Slots, as_optional_column};
use super::error::ApiError;
use super::operation::post_operations;
use super::pipeline::json::Decode;
use super::pipeline::parallel::map_slice;
use super::pipeline::{Call, Counted, DATA, Footprint, decode};
use super::wire::{AngleUnit, Mat3, Quat4, Vec3, rows};
use axum::response::Response;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// A target representation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Representation {
    /// Canonical unit quaternions.
    Quaternion,
    /// Row-major rotation matrices.
    Matrix,
    /// Rotation vectors θu, θ ∈ [0, π].
    RotationVector,
    /// `[ux, uy, uz, θ]` with a unit axis and θ ∈ [0, π]; the identity gives axis (1, 0, 0).
    AxisAngle,
    /// Euler angles of `euler_sequence` in its canonical domain (scipy's `as_euler`).
    Euler,
}

/// One representation or a list of them.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(untagged)]
pub enum RepresentationSelection {
    /// One representation.
    One(Representation),
    /// Several.
    Many(Vec<Representation>),
}

/// A conversion request.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ConvertRequest {
    /// The rotations to convert.
    pub rotations: RotationBatch,
    /// The representations wanted. Default: quaternion, matrix, rotation_vector, axis_angle,
    /// and euler when `euler_sequence` is given.
    pub to: Option<RepresentationSelection>,
    /// The sequence of the `euler` output (default: the input's, when the input is Euler angles).
    #[schema(example = "xyz")]
    pub euler_sequence: Option<String>,
    /// Output quaternions as `[x, y, z, w]`.
    #[serde(default)]
    pub scalar_last: bool,
    /// Angles in and out in degrees.
    #[serde(default)]
    pub degrees: bool,
}

impl Decode for ConvertRequest {
    type Lenient = Self;
}

impl Slots for ConvertRequest {
    fn slot(&mut self, place: &[&str]) -> Option<Slot<'_>> {
        match place {
            ["rotations", rest @ ..] => self.rotations.slot(rest),
            _ => None,
        }
    }
}

/// A conversion response: only the requested keys.
#[derive(Debug, Clone, Default, Serialize, ToSchema)]
pub struct ConvertResponse {
    /// Number of rotations.
    pub count: usize,
    /// Canonical quaternions (w ≥ 0; when w = 0 the first non-zero of x, y, z positive).
    #[serde(
        skip_serializing_if = "Option::is_none",
        serialize_with = "as_optional_column"
    )]
    #[schema(value_type = Option<Vec<super::schema::Quaternion>>)]
    pub quaternions: Option<Vec<Quat4>>,
    /// Row-major matrices.
    #[serde(
        skip_serializing_if = "Option::is_none",
        serialize_with = "as_optional_column"
    )]
    #[schema(value_type = Option<Vec<super::schema::Matrix3>>)]
    pub matrices: Option<Vec<Mat3>>,
    /// Rotation vectors.
    #[serde(
        skip_serializing_if = "Option::is_none",
        serialize_with = "as_optional_column"
    )]
    #[schema(value_type = Option<Vec<super::schema::Vector3>>)]
    pub rotation_vectors: Option<Vec<Vec3>>,
    /// Axis–angle `[ux, uy, uz, θ]`.
    #[serde(
        skip_serializing_if = "Option::is_none",
        serialize_with = "as_optional_column"
    )]
    #[schema(value_type = Option<Vec<super::schema::AxisAngle>>)]
    pub axis_angles: Option<Vec<Quat4>>,
    /// Euler angles of `euler_sequence`.
    #[serde(
        skip_serializing_if = "Option::is_none",
        serialize_with = "as_optional_column"
    )]
    #[schema(value_type = Option<Vec<super::schema::Vector3>>)]
    pub euler: Option<Vec<Vec3>>,
    /// The sequence of `euler`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub euler_sequence: Option<String>,
}

/// Working memory per rotation beyond the body's share: the answer in every representation
/// and its JSON (measured: ≈ 1,160 bytes per rotation for the five default representations,
/// `bench/memory_factors.py`).
const BYTES_PER_ROTATION: usize = 1400;

impl Footprint for ConvertRequest {
    fn extra_bytes(&self) -> usize {
        self.rotations.len().saturating_mul(BYTES_PER_ROTATION)
    }
}

impl Counted for ConvertResponse {
    fn item_count(&self) -> usize {
        self.count
    }
}

/// Computes a conversion.
pub fn compute_convert(req: ConvertRequest, max_items: usize) -> Result<ConvertResponse, ApiError> {
    let unit = AngleUnit::degrees(req.degrees);
    let q = to_rotations(&req.rotations, "/rotations", unit, max_items)?;
    let wanted: Vec<Representation> = match &req.to {
        Some(RepresentationSelection::One(r)) => vec![*r],
        Some(RepresentationSelection::Many(v)) if v.is_empty() => {
            return Err(ApiError::invalid(
                "/to",
                "at least one representation is needed",
            ));
        }
        Some(RepresentationSelection::Many(v)) => v.clone(),
        None => {
            let mut v = vec![
                Representation::Quaternion,
                Representation::Matrix,
                Representation::RotationVector,
                Representation::AxisAngle,
            ];
            if req.euler_sequence.is_some() {
                v.push(Representation::Euler);
            }
            v
        }
    };
    let n = q.len();
    let q = &q;
    let mut out = ConvertResponse {
        count: n,
        ..Default::default()
    };
    for r in wanted {
        match r {
            Representation::Quaternion => {
                let last = req.scalar_last;
                out.quaternions = Some(map_slice(q, |q| {
                    let [w, x, y, z] = q.canonical();
                    if last { [x, y, z, w] } else { [w, x, y, z] }
                }));
            }
            Representation::Matrix => {
                out.matrices = Some(map_slice(q, |q| rows(&q.to_matrix())));
            }
            Representation::RotationVector => {
                out.rotation_vectors = Some(map_slice(q, |q| {
                    let v = q.to_rotation_vector();
                    [v.x, v.y, v.z].map(|x| unit.from_radians(x))
                }));
            }
            Representation::AxisAngle => {
                out.axis_angles = Some(map_slice(q, |q| {
                    let (a, t) = q.to_axis_angle();
                    [a.x, a.y, a.z, unit.from_radians(t)]
                }));
            }
            Representation::Euler => {
                let seq = match (&req.euler_sequence, req.rotations.euler_sequence()) {
                    (Some(s), _) => parse_sequence(Some(s), "/euler_sequence")?,
                    (None, Some(s)) => s,
                    (None, None) => {
                        return Err(ApiError::invalid(
                            "/euler_sequence",
                            "euler output needs euler_sequence (e.g. \"ZYX\" or \"xyz\")",
                        ));
                    }
                };
                out.euler = Some(map_slice(q, |q| {
                    seq.angles(q).map(|x| unit.from_radians(x))
                }));
                out.euler_sequence = Some(seq.to_string());
            }
        }
    }
    Ok(out)
}

post_operations! {
    tag = "rotations";

    path = "/v1/rotations/convert",
    request_body(content = ConvertRequest, description = "A rotation batch and the representations wanted",
        example = json!({"rotations": {"euler": [[0.1, 0.2, 0.3]], "sequence": "ZYX"}, "to": ["quaternion", "matrix", "rotation_vector", "axis_angle", "euler"], "euler_sequence": "xyz"})),
    responses(
        (status = 200, description = "The rotations in each requested representation", body = ConvertResponse)
    );
    /// Converts a rotation batch to the requested representations.
    pub async fn convert(call: Call) -> Response {
        call.run_limited(DATA, decode, compute_convert).await
    }
}

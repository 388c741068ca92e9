//! `POST /v1/covariance`: the best-fitting rotation to a frame of three noisy unit vectors and
//! the covariance of its error rotation, one frame or a batch of frames (Kanatani 1994 §V,
//! eqs 52–64, over [`crate::geometry::covariance`]).

use super::binary::{ArrayField, ListField, Slot, Slots};
use super::block::Block;
use super::error::ApiError;
use super::operation::post_operations;
use super::pipeline::json::Decode;
use super::pipeline::{
    Call, DATA, Footprint, ItemMode, Items, Lenient, OneOrMany, OneOrManyAnswer, Strict, decode,
};
use super::wire::{AngleUnit, Mat3, Rotation, Vec3, components, matrix, present_fields, rows};
use crate::geometry::covariance::{
    CovarianceError, FrameCovariance, FrameField, FrameProblem, rotation_covariance,
};
use axum::response::Response;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// One frame of a batch: three measured vectors, their covariances and optional weights.
///
/// A frame that is invalid (a value of the wrong JSON type, a missing list, a list of the wrong
/// length, an asymmetric or indefinite covariance, bad weights) gets an `{"error": …}` entry in
/// `results`; the other frames are answered.
#[derive(Debug, Clone, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Frame {
    /// m₁, m₂, m₃ (exactly three): the measured, nominally unit vectors, used as given in
    /// M = Σ Wᵢ mᵢ eᵢᵀ (eq 52). Any non-zero finite length is accepted.
    #[schema(value_type = Vec<super::schema::Vector3>, min_items = 3, max_items = 3, required = true,
        example = json!([[0.244, -0.792, 0.559], [0.300, 0.636, 0.711], [-0.914, 0.030, 0.405]]))]
    pub vectors: Option<Block<Vec3>>,
    /// V[m₁], V[m₂], V[m₃] (exactly three): row-major 3×3 covariances of the vectors (eq 53).
    /// Each must be symmetric within 1e-3 of its largest entry and positive semi-definite within
    /// λmin ≥ −1e-3·‖V‖_F.
    #[schema(value_type = Vec<super::schema::Matrix3>, min_items = 3, max_items = 3, required = true)]
    pub covariances: Option<Block<Mat3>>,
    /// W₁, W₂, W₃: non-negative, at most one zero; normalised to sum 1. Default
    /// Wᵢ ∝ 1 / tr V[mᵢ] (eq 54).
    #[schema(value_type = Option<Vec<f64>>, min_items = 3, max_items = 3)]
    pub weights: Option<Block<f64>>,
}

/// A covariance request: one frame (`vectors`, `covariances`, optional `weights`) or a batch
/// (`frames`), not both.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, bound = "M: ItemMode")]
#[schema(bound = "")]
pub struct CovarianceRequest<M: ItemMode = Strict> {
    /// One frame: m₁, m₂, m₃ (see `Frame`). Required unless `frames` is given.
    #[schema(value_type = Option<Vec<super::schema::Vector3>>, min_items = 3, max_items = 3)]
    pub vectors: Option<Block<Vec3>>,
    /// One frame: V[m₁], V[m₂], V[m₃] (see `Frame`). Required unless `frames` is given.
    #[schema(value_type = Option<Vec<super::schema::Matrix3>>, min_items = 3, max_items = 3)]
    pub covariances: Option<Block<Mat3>>,
    /// One frame: W₁, W₂, W₃ (see `Frame`).
    #[schema(value_type = Option<Vec<f64>>, min_items = 3, max_items = 3)]
    pub weights: Option<Block<f64>>,
    /// A batch of independent frames, answered by `results` in the same order.
    #[schema(value_type = Option<Vec<Frame>>, min_items = 1)]
    pub frames: Option<Items<Frame, M>>,
    /// Angle-valued results (`rms_angle`, `principal_rms`, `discrepancies`) in degrees. The
    /// `covariance` stays in rad² either way.
    #[serde(default)]
    pub degrees: bool,
}

impl Slots for Frame {
    fn slot(&mut self, place: &[&str]) -> Option<Slot<'_>> {
        let field: &mut dyn ArrayField = match place {
            ["vectors"] => &mut self.vectors,
            ["covariances"] => &mut self.covariances,
            ["weights"] => &mut self.weights,
            _ => return None,
        };
        Some(Slot::Array(field))
    }
}

impl Decode for CovarianceRequest {
    type Lenient = CovarianceRequest<Lenient>;
}

impl From<CovarianceRequest<Lenient>> for CovarianceRequest {
    fn from(r: CovarianceRequest<Lenient>) -> Self {
        Self {
            vectors: r.vectors,
            covariances: r.covariances,
            weights: r.weights,
            frames: r.frames.map(Items::into_mode),
            degrees: r.degrees,
        }
    }
}

impl Slots for CovarianceRequest {
    fn slot(&mut self, place: &[&str]) -> Option<Slot<'_>> {
        let field: &mut dyn ArrayField = match place {
            ["vectors"] => &mut self.vectors,
            ["covariances"] => &mut self.covariances,
            ["weights"] => &mut self.weights,
            ["frames"] => {
                return self
                    .frames
                    .as_mut()
                    .map(|f| Slot::List(f as &mut dyn ListField));
            }
            _ => return None,
        };
        Some(Slot::Array(field))
    }
}

/// Working memory per frame beyond the body's share: the result and its JSON (≈ 700 bytes of
/// JSON per frame; the same allowance per answer byte as for essential matrices).
const BYTES_PER_FRAME: usize = 1500;

impl Footprint for CovarianceRequest {
    fn extra_bytes(&self) -> usize {
        let frames = self.frames.as_ref().map_or(1, Items::len);
        frames.saturating_mul(BYTES_PER_FRAME)
    }
}

/// The result of one frame.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct FrameResult {
    /// The best-fitting rotation: the proper R maximising tr(Rᵀ M), M = Σ Wᵢ mᵢ eᵢᵀ (eq 52).
    pub rotation: Rotation,
    /// V[R] of eq 64: the covariance of the small rotation Δl with R′ = R + Δl × R (eq 49),
    /// row-major, in rad² whatever `degrees` says.
    #[schema(value_type = super::schema::Matrix3)]
    #[serde(serialize_with = "crate::api::binary::as_fixed")]
    pub covariance: Mat3,
    /// √tr V[R]: the root-mean-square angle of the error rotation (radians, or degrees with
    /// `"degrees": true`).
    pub rms_angle: f64,
    /// Unit eigenvector of the largest eigenvalue of V[R], the most likely axis of the error
    /// rotation; its largest-magnitude component is positive.
    #[schema(value_type = super::schema::Vector3)]
    #[serde(serialize_with = "crate::api::binary::as_fixed")]
    pub principal_axis: Vec3,
    /// √λmax of V[R]: the rms error angle about `principal_axis` (radians, or degrees).
    pub principal_rms: f64,
    /// W₁, W₂, W₃ as used (given or eq 54), normalised to sum 1.
    #[schema(value_type = Vec<f64>, min_items = 3, max_items = 3)]
    #[serde(serialize_with = "crate::api::binary::as_fixed")]
    pub weights: Vec3,
    /// The angle between each mᵢ and rᵢ (radians, or degrees).
    #[schema(value_type = Vec<f64>, min_items = 3, max_items = 3)]
    #[serde(serialize_with = "crate::api::binary::as_fixed")]
    pub discrepancies: Vec3,
}

/// A required list that is absent.
fn missing(field: &str, what: &str) -> ApiError {
    ApiError::invalid(
        format!("/{field}"),
        format!("missing field {field}: {what}"),
    )
}

/// Exactly three entries, or the geometry's own wrong-count error.
fn three<T>(list: &[T], field: FrameField) -> Result<&[T; 3], ApiError> {
    list.try_into().map_err(|_| {
        ApiError::from(CovarianceError::WrongCount {
            field,
            found: list.len(),
        })
    })
}

/// Solves one frame; pointers are relative to the frame.
fn solve_frame(frame: &Frame, unit: AngleUnit) -> Result<FrameResult, ApiError> {
    let vectors = frame
        .vectors
        .as_deref()
        .ok_or_else(|| missing("vectors", "a frame needs the three vectors m₁, m₂, m₃"))?;
    let covariances = frame.covariances.as_deref().ok_or_else(|| {
        missing(
            "covariances",
            "a frame needs the three covariances V[m₁], V[m₂], V[m₃]",
        )
    })?;
    let vectors = three(vectors, FrameField::Vectors)?.map(Vector3::from);
    let covariances = three(covariances, FrameField::Covariances)?.map(|m| matrix(&m));
    let weights = match frame.weights.as_deref() {
        Some(w) => Some(*three(w, FrameField::Weights)?),
        None => None,
    };
    let problem = FrameProblem {
        vectors: &vectors,
        covariances: &covariances,
        weights,
    };
    // [Kanatani94 §V, eqs 52–64]
    let fit = rotation_covariance(&problem).map_err(ApiError::from)?;
    Ok(frame_result(&fit, unit))
}

/// The wire form of a frame's result, angles in the request's unit.
fn frame_result(fit: &FrameCovariance, unit: AngleUnit) -> FrameResult {
    let angle = |a: f64| unit.from_radians(a);
    FrameResult {
        rotation: Rotation::of(&fit.rotation),
        covariance: rows(&fit.covariance),
        rms_angle: angle(fit.rms_angle),
        principal_axis: components(&fit.principal_axis),
        principal_rms: angle(fit.principal_rms),
        weights: fit.weights,
        discrepancies: fit.discrepancies.map(angle),
    }
}

/// Answers a covariance request: one frame, or every frame of `frames`.
///
/// # Errors
/// 422 when the request has neither one frame nor `frames`, or both; when `frames` is empty
/// or longer than `max_items`; and, for a single frame, when the frame is invalid (with the
/// geometry's pointer, e.g. `/covariances/1/0/2`). A bad frame of a batch is not an error of
/// the request: it gets its `{"error": …}` entry.
pub fn solve(
    request: CovarianceRequest,
    max_items: usize,
) -> Result<OneOrManyAnswer<FrameResult>, ApiError> {
    let unit = AngleUnit::degrees(request.degrees);
    let single_keys = present_fields!(request; vectors, covariances, weights);
    let request = match request.frames {
        None => {
            if single_keys.is_empty() {
                return Err(ApiError::invalid(
                    "",
                    "expected one frame (vectors, covariances and optional weights) or a batch \
                     (frames)",
                ));
            }
            OneOrMany::One {
                item: Frame {
                    vectors: request.vectors,
                    covariances: request.covariances,
                    weights: request.weights,
                },
                at: "",
            }
        }
        Some(items) => {
            if let Some(key) = single_keys.first() {
                return Err(ApiError::invalid(
                    format!("/{key}"),
                    "a request carries either one frame (vectors, covariances, weights) or \
                     frames, not both: put each frame's lists inside its entry of frames",
                ));
            }
            OneOrMany::Many {
                items,
                key: "frames",
            }
        }
    };
    request.solve(max_items, |_| 1, |frame| solve_frame(frame, unit))
}

post_operations! {
    tag = "covariance";

    path = "/v1/covariance",
    request_body(content = CovarianceRequest, description = "One frame, or a batch of frames",
        example = json!({
            "vectors": [[0.244, -0.792, 0.559], [0.300, 0.636, 0.711], [-0.914, 0.030, 0.405]],
            "covariances": [
                [[0.402e-5, -1.114e-5, -1.755e-5], [-1.114e-5, 3.790e-5, 5.857e-5], [-1.755e-5, 5.857e-5, 9.070e-5]],
                [[0.887e-5, 1.681e-5, -1.878e-5], [1.681e-5, 3.505e-5, -3.845e-5], [-1.878e-5, -3.845e-5, 4.231e-5]],
                [[1.241e-5, 0.019e-5, 2.794e-5], [0.019e-5, 0.023e-5, 0.041e-5], [2.794e-5, 0.041e-5, 6.292e-5]]
            ],
            "degrees": true
        })),
    responses(
        (status = 200, description = "One result, or `{\"results\": [...]}` with one result or `{\"error\": problem}` per frame, in order", body = OneOrManyAnswer<FrameResult>)
    );
    /// The best-fitting rotation to three noisy unit vectors and the covariance V[R] of its error
    /// rotation (Kanatani 1994 §V, eqs 52–64), for one frame or a batch of frames.
    pub async fn covariance(call: Call) -> Response {
        call.run_limited(DATA, decode, solve).await
    }
}

//! `POST /v1/covariance`: the best-fitting rotation to a frame of three noisy unit vectors and
//! the covariance of its error rotation, one frame or a batch of frames (Kanatani 1994 §V,
//! eqs 52–64, over [`crate::geometry::covariance`]).

use super::batch::{Mat3, Quat4, Vec3, map_enumerated};
use super::error::{ApiError, ErrorResponses, Problem};
use super::extract::RequestBody;
use super::extract::run_json;
use super::state::AppState;
use crate::geometry::covariance::{
    CovarianceError, FrameCovariance, FrameProblem, rotation_covariance,
};
use crate::geometry::rotation::UnitQuat;
use axum::extract::State;
use axum::http::HeaderMap;
use axum::response::Response;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// One frame of a batch: three measured vectors, their covariances and optional weights.
///
/// A frame whose values are invalid (a missing list, a list of the wrong length, an asymmetric
/// or indefinite covariance, bad weights) gets an `{"error": …}` entry in `results`; a value of
/// the wrong JSON type (a string where a number belongs, a vector of two numbers) makes the
/// whole request a 422, as the body cannot be read.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FrameRequest {
    /// m₁, m₂, m₃ (exactly three): the measured, nominally unit vectors, used as given in
    /// M = Σ Wᵢ mᵢ eᵢᵀ (eq 52). Any non-zero finite length is accepted.
    #[schema(value_type = Vec<Vec<f64>>, min_items = 3, max_items = 3, required = true,
        example = json!([[0.244, -0.792, 0.559], [0.300, 0.636, 0.711], [-0.914, 0.030, 0.405]]))]
    pub vectors: Option<Vec<Vec3>>,
    /// V[m₁], V[m₂], V[m₃] (exactly three): row-major 3×3 covariances of the vectors (eq 53).
    /// Each must be symmetric within 1e-3 of its largest entry and positive semi-definite within
    /// λmin ≥ −1e-3·λmax.
    #[schema(value_type = Vec<Vec<Vec<f64>>>, min_items = 3, max_items = 3, required = true)]
    pub covariances: Option<Vec<Mat3>>,
    /// W₁, W₂, W₃: non-negative, at most one zero; normalised to sum 1. Default
    /// Wᵢ ∝ 1 / tr V[mᵢ] (eq 54).
    #[schema(value_type = Option<Vec<f64>>, min_items = 3, max_items = 3)]
    pub weights: Option<Vec<f64>>,
}

/// A covariance request: one frame (`vectors`, `covariances`, optional `weights`) or a batch
/// (`frames`), not both.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CovarianceRequest {
    /// One frame: m₁, m₂, m₃ (see `FrameRequest`). Required unless `frames` is given.
    #[schema(value_type = Option<Vec<Vec<f64>>>, min_items = 3, max_items = 3)]
    pub vectors: Option<Vec<Vec3>>,
    /// One frame: V[m₁], V[m₂], V[m₃] (see `FrameRequest`). Required unless `frames` is given.
    #[schema(value_type = Option<Vec<Vec<Vec<f64>>>>, min_items = 3, max_items = 3)]
    pub covariances: Option<Vec<Mat3>>,
    /// One frame: W₁, W₂, W₃ (see `FrameRequest`).
    #[schema(value_type = Option<Vec<f64>>, min_items = 3, max_items = 3)]
    pub weights: Option<Vec<f64>>,
    /// A batch of independent frames, answered by `results` in the same order.
    #[schema(min_items = 1)]
    pub frames: Option<Vec<FrameRequest>>,
    /// Angle-valued results (`rms_angle`, `principal_rms`, `discrepancies`) in degrees. The
    /// `covariance` stays in rad² either way.
    #[serde(default)]
    pub degrees: bool,
}

/// A fitted rotation in two representations.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct RotationOut {
    /// Row-major rotation matrix R = (r₁, r₂, r₃), rᵢ its columns.
    #[schema(value_type = Vec<Vec<f64>>)]
    pub matrix: Mat3,
    /// Canonical unit quaternion `[w, x, y, z]` (w ≥ 0).
    #[schema(value_type = Vec<f64>)]
    pub quaternion: Quat4,
}

/// The result of one frame.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct FrameResult {
    /// The best-fitting rotation: the proper R maximising tr(Rᵀ M), M = Σ Wᵢ mᵢ eᵢᵀ (eq 52).
    pub rotation: RotationOut,
    /// V[R] of eq 64: the covariance of the small rotation Δl with R′ = R + Δl × R (eq 49),
    /// row-major, in rad² whatever `degrees` says.
    #[schema(value_type = Vec<Vec<f64>>)]
    pub covariance: Mat3,
    /// √tr V[R]: the root-mean-square angle of the error rotation (radians, or degrees with
    /// `"degrees": true`).
    pub rms_angle: f64,
    /// Unit eigenvector of the largest eigenvalue of V[R], the most likely axis of the error
    /// rotation; its largest-magnitude component is positive.
    #[schema(value_type = Vec<f64>)]
    pub principal_axis: Vec3,
    /// √λmax of V[R]: the rms error angle about `principal_axis` (radians, or degrees).
    pub principal_rms: f64,
    /// W₁, W₂, W₃ as used (given or eq 54), normalised to sum 1.
    #[schema(value_type = Vec<f64>)]
    pub weights: Vec3,
    /// The angle between each mᵢ and rᵢ (radians, or degrees).
    #[schema(value_type = Vec<f64>)]
    pub discrepancies: Vec3,
}

/// The entry of a frame that could not be computed.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct FrameFailure {
    /// Why; the pointers are into the whole request (e.g. `/frames/2/covariances/1`).
    pub error: Problem,
}

/// One entry of `results`: the frame's result, or its error.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
#[serde(untagged)]
pub enum FrameOutcome {
    /// The frame's result.
    Ok(FrameResult),
    /// The frame's problem.
    Err(FrameFailure),
}

/// The answer to a batch: one entry per frame, in order.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct CovarianceBatchResponse {
    /// One result or `{"error": …}` per frame.
    pub results: Vec<FrameOutcome>,
}

/// The answer: one result for one frame, `{"results": […]}` for `frames`.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
#[serde(untagged)]
pub enum CovarianceResponse {
    /// The result of a single frame.
    One(Box<FrameResult>),
    /// The results of a batch.
    Batch(CovarianceBatchResponse),
}

impl super::ops::Counted for CovarianceResponse {
    fn item_count(&self) -> usize {
        match self {
            CovarianceResponse::One(_) => 1,
            CovarianceResponse::Batch(b) => b.results.len(),
        }
    }
}

/// The pointer prefix of frame `index` of a batch, or of the request itself for one frame.
fn frame_pointer(index: Option<usize>) -> String {
    index.map_or_else(String::new, |i| format!("/frames/{i}"))
}

/// A geometry error as a 422 whose pointer is into the whole request.
fn frame_error(index: Option<usize>, e: &CovarianceError) -> ApiError {
    ApiError::invalid(
        format!("{}{}", frame_pointer(index), e.pointer()),
        e.to_string(),
    )
}

/// A required list that is absent.
fn missing(index: Option<usize>, field: &str, what: &str) -> ApiError {
    ApiError::invalid(
        format!("{}/{field}", frame_pointer(index)),
        format!("missing field {field}: {what}"),
    )
}

/// Exactly three entries, or the geometry's own wrong-count error.
fn three<'a, T>(
    list: &'a [T],
    field: &'static str,
    index: Option<usize>,
) -> Result<&'a [T; 3], ApiError> {
    list.try_into().map_err(|_| {
        frame_error(
            index,
            &CovarianceError::WrongCount {
                field,
                found: list.len(),
            },
        )
    })
}

fn row_major(m: &Mat3) -> Matrix3<f64> {
    Matrix3::new(
        m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
    )
}

fn rows(m: &Matrix3<f64>) -> Mat3 {
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

/// Solves one frame; `index` is its position in `frames`, `None` for a single-frame request.
fn solve_frame(
    vectors: Option<&[Vec3]>,
    covariances: Option<&[Mat3]>,
    weights: Option<&[f64]>,
    index: Option<usize>,
    degrees: bool,
) -> Result<FrameResult, ApiError> {
    let vectors = vectors.ok_or_else(|| {
        missing(
            index,
            "vectors",
            "a frame needs the three vectors m₁, m₂, m₃",
        )
    })?;
    let covariances = covariances.ok_or_else(|| {
        missing(
            index,
            "covariances",
            "a frame needs the three covariances V[m₁], V[m₂], V[m₃]",
        )
    })?;
    let vectors = three(vectors, "vectors", index)?.map(Vector3::from);
    let covariances = three(covariances, "covariances", index)?.map(|m| row_major(&m));
    let weights = match weights {
        Some(w) => Some(*three(w, "weights", index)?),
        None => None,
    };
    let problem = FrameProblem {
        vectors: &vectors,
        covariances: &covariances,
        weights,
    };
    // [Kanatani94 §V, eqs 52–64]
    let fit = rotation_covariance(&problem).map_err(|e| frame_error(index, &e))?;
    Ok(frame_result(&fit, degrees))
}

/// The wire form of a frame's result, angles in the request's unit.
fn frame_result(fit: &FrameCovariance, degrees: bool) -> FrameResult {
    let angle = |a: f64| if degrees { a.to_degrees() } else { a };
    let a = fit.principal_axis;
    FrameResult {
        rotation: RotationOut {
            matrix: rows(&fit.rotation),
            quaternion: UnitQuat::from_rotation_matrix(&fit.rotation).canonical(),
        },
        covariance: rows(&fit.covariance),
        rms_angle: angle(fit.rms_angle),
        principal_axis: [a.x, a.y, a.z],
        principal_rms: angle(fit.principal_rms),
        weights: fit.weights,
        discrepancies: fit.discrepancies.map(angle),
    }
}

/// Computes the response of a covariance request.
///
/// # Errors
///
/// 422 when the request has neither one frame nor `frames`, or both; when `frames` is empty
/// or longer than `max_items`; and, for a single frame, when the frame is invalid (with the
/// geometry's pointer, e.g. `/covariances/1/0/2`). A bad frame of a batch is not an error of
/// the request: it gets its `{"error": …}` entry.
pub fn compute_covariance(
    req: CovarianceRequest,
    max_items: usize,
) -> Result<CovarianceResponse, ApiError> {
    let single_keys = [
        ("vectors", req.vectors.is_some()),
        ("covariances", req.covariances.is_some()),
        ("weights", req.weights.is_some()),
    ];
    let Some(frames) = &req.frames else {
        if single_keys.iter().all(|(_, present)| !present) {
            return Err(ApiError::invalid(
                "",
                "expected one frame (vectors, covariances and optional weights) or a batch \
                 (frames)",
            ));
        }
        return solve_frame(
            req.vectors.as_deref(),
            req.covariances.as_deref(),
            req.weights.as_deref(),
            None,
            req.degrees,
        )
        .map(|r| CovarianceResponse::One(Box::new(r)));
    };
    if let Some((key, _)) = single_keys.iter().find(|(_, present)| *present) {
        return Err(ApiError::invalid(
            format!("/{key}"),
            "a request carries either one frame (vectors, covariances, weights) or frames, not \
             both: put each frame's lists inside its entry of frames",
        ));
    }
    let n = frames.len();
    if n == 0 {
        return Err(ApiError::invalid(
            "/frames",
            "empty batch: at least one frame is needed",
        ));
    }
    if n > max_items {
        return Err(ApiError::invalid(
            "/frames",
            format!("{n} frames exceed the limit of {max_items} per request"),
        ));
    }
    let degrees = req.degrees;
    let results = map_enumerated(frames, |i, f| {
        match solve_frame(
            f.vectors.as_deref(),
            f.covariances.as_deref(),
            f.weights.as_deref(),
            Some(i),
            degrees,
        ) {
            Ok(r) => FrameOutcome::Ok(r),
            Err(e) => FrameOutcome::Err(FrameFailure {
                error: e.into_problem(),
            }),
        }
    });
    Ok(CovarianceResponse::Batch(CovarianceBatchResponse {
        results,
    }))
}

/// The best-fitting rotation to three noisy unit vectors and the covariance V[R] of its error
/// rotation (Kanatani 1994 §V, eqs 52–64), for one frame or a batch of frames.
#[utoipa::path(
    post,
    path = "/v1/covariance",
    tag = "covariance",
    request_body(content = CovarianceRequest, description = "One frame, or a batch of frames", content_type = "application/json",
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
        (status = 200, description = "One result, or `{\"results\": [...]}` with one result or `{\"error\": problem}` per frame, in order", body = CovarianceResponse),
        ErrorResponses
    )
)]
pub async fn covariance(
    State(state): State<AppState>,
    headers: HeaderMap,
    body: RequestBody,
) -> Response {
    let max_items = state.config.max_items;
    run_json(&state, &headers, body, move |req: CovarianceRequest| {
        compute_covariance(req, max_items)
    })
    .await
}

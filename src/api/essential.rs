//! `POST /v1/essential/decompose`: essential-matrix decomposition G = h × R (Kanatani 1994
//! §III–IV: Corollary 3's test, Problem 4's optimal resolution, Prop. 4's twisted pair, the
//! positive-depth choice among the four candidates of ±G), one matrix or a list.
//!
//! Convention (Kanatani's): the second camera is at h, rotated by R, in the first camera's frame;
//! Z x̃ = h + Z′ R x̃′ and (x̃, G x̃′) = 0. In OpenCV's terms (x₂ᵀ E x₁ = 0, X₂ = R_cv X₁ + t_cv)
//! with x̃ = x₁, x̃′ = x₂: G = E_cvᵀ, R_cv = Rᵀ, t_cv = −Rᵀ h; or, with the views swapped
//! (x̃ = x₂, x̃′ = x₁): G = E_cv, R_cv = R, t_cv = h.

use super::batch::{Mat3, Vec3};
use super::error::{ApiError, ErrorResponses};
use super::extract::RequestBody;
use super::fit::{RotationValue, components};
use super::problems::{
    ErrorEntry, Parsed, Recovered, map_work, parse_with_recovery, rebase, run_bytes,
};
use super::state::AppState;
use crate::geometry::essential::{
    Correspondences, DEFAULT_TOLERANCE, Decomposition, EssentialError, EssentialOptions,
    ImagePoint, Motion, decompose_essential_validated, validate_correspondences,
};
use axum::body::Bytes;
use axum::extract::State;
use axum::http::HeaderMap;
use axum::response::Response;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Point correspondences in normalised image coordinates (x̃ = (x, y, 1)), used to choose among
/// the four candidates of ±G the one that puts the points in front of both cameras.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CorrespondencesDto {
    /// (x, y) of each point in the first view (Kanatani's x̃).
    #[schema(value_type = Vec<super::schema::Vector2>, min_items = 1)]
    pub points: Vec<ImagePoint>,
    /// (x′, y′) of the same points in the second view (Kanatani's x̃′), in the same order.
    #[schema(value_type = Vec<super::schema::Vector2>, min_items = 1)]
    pub points_prime: Vec<ImagePoint>,
}

/// An essential-matrix request: exactly one of `matrix` and `matrices`, and options that apply to
/// every matrix.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct EssentialRequest {
    /// One essential matrix G (row-major), answered with one result.
    #[schema(value_type = Option<super::schema::Matrix3>)]
    pub matrix: Option<Mat3>,
    /// Several, answered with `{"results": [...]}` in order.
    #[schema(value_type = Option<Vec<super::schema::Matrix3>>, min_items = 1)]
    pub matrices: Option<Vec<Mat3>>,
    /// Scale G to ‖G‖_F = √2, as for a unit translation, before everything else (default true).
    #[schema(default = true)]
    pub normalize: Option<bool>,
    /// Tolerance of the decomposability test (Corollary 3): |det G|, |‖G‖_F − √2| and
    /// |‖G Gᵀ‖_F − √2| at most this (default 1e-6).
    #[schema(minimum = 0.0, default = 1e-6)]
    pub tolerance: Option<f64>,
    /// Correspondences for the positive-depth choice, applied to every matrix.
    pub correspondences: Option<CorrespondencesDto>,
}

/// [`EssentialRequest`] with every matrix in a [`Parsed`] slot (the error path of parsing).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct EssentialRequestLenient {
    matrix: Option<Mat3>,
    matrices: Option<Vec<Parsed<Mat3>>>,
    normalize: Option<bool>,
    tolerance: Option<f64>,
    correspondences: Option<CorrespondencesDto>,
}

/// A motion: the second camera's position h (unit) and orientation R in the first camera's frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, ToSchema)]
pub struct MotionDto {
    /// h, the second camera's position in the first camera's frame (unit length).
    #[schema(value_type = super::schema::Vector3)]
    pub translation: Vec3,
    /// R, the second camera's orientation in the first camera's frame.
    pub rotation: RotationValue,
}

impl From<&Motion> for MotionDto {
    fn from(m: &Motion) -> Self {
        Self {
            translation: components(&m.translation),
            rotation: RotationValue::of(&m.rotation),
        }
    }
}

/// The candidate chosen by positive depths.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, ToSchema)]
pub struct SelectedDto {
    /// h of the chosen candidate (unit length).
    #[schema(value_type = super::schema::Vector3)]
    pub translation: Vec3,
    /// R of the chosen candidate.
    pub rotation: RotationValue,
    /// How many correspondences it puts in front of both cameras (Z > 0 and Z′ > 0).
    pub points_in_front: usize,
    /// +1 when it decomposes G as given, −1 when it decomposes −G.
    pub sign: i8,
}

/// The decomposition of one matrix.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct EssentialResult {
    /// Corollary 3 within `tolerance`: σ(G) = (1, 1, 0) after normalisation.
    pub decomposable: bool,
    /// Singular values of G (after normalisation), descending.
    #[schema(value_type = Vec<f64>, min_items = 3, max_items = 3)]
    pub singular_values: [f64; 3],
    /// ‖G − h × R‖_F (after normalisation), the same for both solutions.
    pub residual: f64,
    /// The twisted pair (h, R), (−h, I_h R) of Prop. 4, I_h = 2hhᵀ − I; the first solution's h has
    /// its largest-magnitude component positive, so the order depends neither on the scale of G
    /// nor on SVD signs.
    #[schema(min_items = 2, max_items = 2)]
    pub solutions: Vec<MotionDto>,
    /// With `correspondences`: the candidate of ±G with the most points in front of both
    /// cameras; null otherwise.
    #[schema(required = true)]
    pub selected: Option<SelectedDto>,
}

impl From<&Decomposition> for EssentialResult {
    fn from(d: &Decomposition) -> Self {
        Self {
            decomposable: d.decomposable,
            singular_values: d.singular_values,
            residual: d.residual,
            solutions: d.solutions.iter().map(MotionDto::from).collect(),
            selected: d.selected.map(|s| SelectedDto {
                translation: components(&s.motion.translation),
                rotation: RotationValue::of(&s.motion.rotation),
                points_in_front: s.points_in_front,
                sign: s.sign,
            }),
        }
    }
}

/// One entry of `results`: a decomposition, or the error of that matrix alone.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[serde(untagged)]
pub enum EssentialEntry {
    /// The matrix's decomposition.
    Result(Box<EssentialResult>),
    /// Why the matrix has no decomposition.
    Error(ErrorEntry),
}

/// The decompositions of a list of matrices.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct EssentialResults {
    /// One entry per matrix, in order.
    pub results: Vec<EssentialEntry>,
}

/// An essential-matrix response: one result for `matrix`, `{"results": [...]}` for `matrices`.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[serde(untagged)]
pub enum EssentialResponse {
    /// The decomposition of `matrix`.
    One(Box<EssentialResult>),
    /// The decompositions of `matrices`.
    Batch(EssentialResults),
}

/// The request after parsing, matrices in slots.
struct Input {
    matrix: Option<Mat3>,
    matrices: Option<Vec<Parsed<Mat3>>>,
    normalize: Option<bool>,
    tolerance: Option<f64>,
    correspondences: Option<CorrespondencesDto>,
}

fn parse_request(body: &[u8]) -> Result<Input, ApiError> {
    Ok(
        match parse_with_recovery::<EssentialRequest, EssentialRequestLenient>(body)? {
            Recovered::Strict(r) => Input {
                matrix: r.matrix,
                matrices: r
                    .matrices
                    .map(|m| m.into_iter().map(Parsed::Valid).collect()),
                normalize: r.normalize,
                tolerance: r.tolerance,
                correspondences: r.correspondences,
            },
            Recovered::Lenient(r) => Input {
                matrix: r.matrix,
                matrices: r.matrices,
                normalize: r.normalize,
                tolerance: r.tolerance,
                correspondences: r.correspondences,
            },
        },
    )
}

/// The pointer of a correspondence error within the request.
fn correspondence_error(e: &EssentialError) -> ApiError {
    let pointer = match *e {
        EssentialError::LengthMismatch { field, index, .. } => {
            format!("/correspondences/{field}/{index}")
        }
        EssentialError::NoPoints { field, .. } => format!("/correspondences/{field}"),
        EssentialError::NonFinitePoint {
            field,
            index,
            coordinate,
        } => format!("/correspondences/{field}/{index}/{coordinate}"),
        _ => "/correspondences".to_owned(),
    };
    ApiError::invalid(pointer, e.to_string())
}

/// Decomposes one matrix; `at` is its pointer (`/matrix` or `/matrices/3`).
fn decompose_one(
    m: &Mat3,
    at: &str,
    options: &EssentialOptions,
    correspondences: Option<&Correspondences<'_>>,
) -> Result<EssentialResult, ApiError> {
    let g = super::batch::mat3(m);
    decompose_essential_validated(&g, options, correspondences)
        .map(|d| EssentialResult::from(&d))
        .map_err(|e| {
            let pointer = match e {
                EssentialError::NonFiniteEntry { row, col, .. } => format!("{at}/{row}/{col}"),
                EssentialError::InvalidTolerance { field, .. } => format!("/{field}"),
                _ => at.to_owned(),
            };
            ApiError::invalid(pointer, e.to_string())
        })
}

/// Answers an essential-matrix request given as bytes.
///
/// # Errors
/// 400 for malformed JSON; 422 for a bad single matrix, neither or both of `matrix` and
/// `matrices`, an empty or too long list, a bad tolerance, and bad correspondences (they apply to
/// every matrix, so they fail the whole request).
pub fn compute_essential(
    body: impl AsRef<[u8]>,
    max_items: usize,
) -> Result<EssentialResponse, ApiError> {
    let input = parse_request(body.as_ref())?;
    drop(body);
    let options = EssentialOptions {
        normalize: input.normalize.unwrap_or(true),
        tolerance: input.tolerance.unwrap_or(DEFAULT_TOLERANCE),
    };
    if !(options.tolerance.is_finite() && options.tolerance >= 0.0) {
        return Err(ApiError::invalid(
            "/tolerance",
            "tolerance must be finite and non-negative",
        ));
    }
    let correspondences = match &input.correspondences {
        Some(c) => {
            if c.points.len() > max_items {
                return Err(ApiError::invalid(
                    "/correspondences/points",
                    format!(
                        "{} correspondences exceed the limit of {max_items} per request",
                        c.points.len()
                    ),
                ));
            }
            Some(
                validate_correspondences(&c.points, &c.points_prime)
                    .map_err(|e| correspondence_error(&e))?,
            )
        }
        None => None,
    };
    let correspondences = correspondences.as_ref();
    let slots = match (&input.matrix, &input.matrices) {
        (Some(m), None) => {
            return decompose_one(m, "/matrix", &options, correspondences)
                .map(|r| EssentialResponse::One(Box::new(r)));
        }
        (None, Some(slots)) => slots,
        (Some(_), Some(_)) => {
            return Err(ApiError::invalid(
                "/matrices",
                "give matrix or matrices, not both",
            ));
        }
        (None, None) => {
            return Err(ApiError::invalid(
                "",
                "an essential-matrix request needs matrix or matrices",
            ));
        }
    };
    let n = slots.len();
    if n == 0 {
        return Err(ApiError::invalid(
            "/matrices",
            "empty list: at least one matrix is needed",
        ));
    }
    if n > max_items {
        return Err(ApiError::invalid(
            "/matrices",
            format!("{n} matrices exceed the limit of {max_items} per request"),
        ));
    }
    let points = correspondences.map_or(0, |c| c.len());
    let work = n.saturating_mul(1 + points);
    let results = map_work(n, work, |k| {
        let at = format!("/matrices/{k}");
        match slots.get(k) {
            None => EssentialEntry::Error(ApiError::invalid(at, "missing matrix").into()),
            Some(Parsed::Valid(m)) => match decompose_one(m, &at, &options, correspondences) {
                Ok(r) => EssentialEntry::Result(Box::new(r)),
                Err(e) => EssentialEntry::Error(e.into()),
            },
            Some(Parsed::Invalid(e)) => EssentialEntry::Error(rebase(e.clone(), &at).into()),
        }
    });
    Ok(EssentialResponse::Batch(EssentialResults { results }))
}

/// Decomposes essential matrices G = h × R into the twisted pair of motions (Kanatani 1994
/// §III–IV), optimally for a noisy G, and with correspondences chooses the candidate of ±G that
/// puts the points in front of both cameras.
#[utoipa::path(
    post,
    path = "/v1/essential/decompose",
    tag = "essential",
    request_body(content = EssentialRequest, description = "An essential matrix (or a list) and the options", content_type = "application/json",
        example = json!({"matrix": [[0, -1, 0], [1, 0, 0], [0, 0, 0]], "normalize": true, "tolerance": 1e-6})),
    responses(
        (status = 200, description = "The decomposition, or one entry per matrix (a result or {\"error\": problem}) for a list", body = EssentialResponse),
        ErrorResponses
    )
)]
pub async fn decompose(
    State(state): State<AppState>,
    headers: HeaderMap,
    body: RequestBody,
) -> Response {
    let max_items = state.config.max_items;
    run_bytes(&state, &headers, body, move |bytes: Bytes| {
        compute_essential(bytes, max_items)
    })
    .await
}

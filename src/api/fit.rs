//! `POST /v1/fit`: weighted rotation fitting (Kanatani 1994 §II, Theorems 1–3; Umeyama's scale;
//! the covariance of §V extended to N points), one problem or a list of them.
//!
//! Direction: R maps source onto target, minimising Σ Wα ‖targetα − (s R sourceα + t)‖²; in
//! Kanatani's letters mα = target, m′α = source.

use super::batch::{Mat3, Quat4, Vec3};
use super::error::{ApiError, ErrorResponses};
use super::extract::RequestBody;
use super::problems::{
    ErrorEntry, Parsed, Recovered, map_work, parse_with_recovery, rebase, run_bytes,
};
use super::state::AppState;
use crate::geometry::fit::{
    FitMethod, NonUnique, PointFit, PointNoise, PointProblem, RotationFit, fit_points,
    try_fit_correlation,
};
use crate::geometry::rotation::UnitQuat;
use axum::body::Bytes;
use axum::extract::State;
use axum::http::HeaderMap;
use axum::response::Response;
use nalgebra::{Matrix3, Vector3};
use serde::de::IgnoredAny;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// The procedure that solves tr(RᵀK) → max; all three return the same proper rotation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum MethodDto {
    /// Singular value decomposition with the determinant correction (Theorem 1, eq 13).
    #[default]
    Svd,
    /// Polar decomposition K = V S with the correction of Theorem 2 (eqs 15–16).
    Polar,
    /// Horn's unit quaternion, the top eigenvector of the 4×4 matrix K̂ (Theorem 3, eq 19).
    Quaternion,
}

impl From<MethodDto> for FitMethod {
    fn from(m: MethodDto) -> Self {
        match m {
            MethodDto::Svd => FitMethod::Svd,
            MethodDto::Polar => FitMethod::Polar,
            MethodDto::Quaternion => FitMethod::Quaternion,
        }
    }
}

/// One fitting problem: `source` and `target` points (with optional `weights`, `translation`,
/// `scale` and target noise), or a `correlation` matrix K instead of points.
#[derive(Debug, Clone, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FitProblem {
    /// Points m′α that the rotation maps (Kanatani's m′α).
    #[schema(value_type = Option<Vec<super::schema::Vector3>>, min_items = 1)]
    pub source: Option<Vec<Vec3>>,
    /// Points mα they are mapped onto (Kanatani's mα), one per source point.
    #[schema(value_type = Option<Vec<super::schema::Vector3>>, min_items = 1)]
    pub target: Option<Vec<Vec3>>,
    /// Weights Wα ≥ 0, one per point, not all zero (default: all 1). They enter K = Σ Wα mα m′αᵀ
    /// as given (eq 3); only their ratios change the rotation.
    pub weights: Option<Vec<f64>>,
    /// `svd` (default), `polar` or `quaternion`.
    #[serde(default)]
    pub method: MethodDto,
    /// Fit a translation from the weighted centroids (default true); `false` fits vectors, with
    /// t = 0 and no centring. Point problems only.
    #[schema(default = true)]
    pub translation: Option<bool>,
    /// Fit a similarity scale s (Umeyama 1991; default false). Point problems only.
    #[schema(default = false)]
    pub scale: Option<bool>,
    /// Instead of points: the correlation matrix K of eq 3 (row-major); the result is the
    /// rotation maximising tr(RᵀK).
    #[schema(value_type = Option<super::schema::Matrix3>)]
    pub correlation: Option<Mat3>,
    /// Covariance V[mα] of each target point (symmetric, positive semi-definite, row-major, in
    /// target units squared), one per point; adds `covariance` and `rms_angle` to the result.
    #[schema(value_type = Option<Vec<super::schema::Matrix3>>)]
    pub covariances: Option<Vec<Mat3>>,
    /// Isotropic noise σ of every target point (covariance σ²I, target units); instead of
    /// `covariances`.
    #[schema(minimum = 0.0)]
    pub noise_sigma: Option<f64>,
    /// Give `rms_angle` in degrees (`covariance` stays in rad²).
    #[serde(default)]
    pub degrees: bool,
}

/// A list of independent fitting problems.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FitBatch {
    /// The problems, each answered in its place in `results`.
    #[schema(min_items = 1)]
    pub problems: Vec<FitProblem>,
}

/// [`FitBatch`] with every problem in a [`Parsed`] slot (the error path of parsing).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FitBatchLenient {
    problems: Vec<Parsed<FitProblem>>,
}

/// A fit request: one problem, or `{"problems": [...]}`.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(untagged)]
#[allow(dead_code)] // only its derived OpenAPI description is used; parsing is in `parse_request`
pub enum FitRequest {
    /// One problem, answered with one result.
    One(FitProblem),
    /// Several, answered with `{"results": [...]}` in order.
    Batch(FitBatch),
}

/// A rotation as a row-major matrix and a canonical quaternion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, ToSchema)]
pub struct RotationValue {
    /// Row-major rotation matrix (det = +1).
    #[schema(value_type = super::schema::Matrix3)]
    pub matrix: Mat3,
    /// The same rotation as a canonical quaternion [w, x, y, z] (w ≥ 0; when w = 0 the first
    /// non-zero of x, y, z positive).
    #[schema(value_type = super::schema::Quaternion)]
    pub quaternion: Quat4,
}

impl RotationValue {
    /// The matrix and canonical quaternion of a proper rotation.
    pub fn of(m: &Matrix3<f64>) -> Self {
        Self {
            matrix: rows(m),
            quaternion: UnitQuat::from_rotation_matrix(m).canonical(),
        }
    }
}

/// The rows of a 3×3 matrix (−0 written as 0, as in canonical quaternions).
pub fn rows(m: &Matrix3<f64>) -> Mat3 {
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)] + 0.0))
}

/// The components of a vector (−0 written as 0: h = (0, −0, 1) would read as a sign).
pub fn components(v: &Vector3<f64>) -> Vec3 {
    [v.x + 0.0, v.y + 0.0, v.z + 0.0]
}

/// Which rotations are equally optimal when the fit is not unique.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum NonUniqueKind {
    /// Every rotation is optimal (rank K = 0); the identity is returned.
    AnyRotation,
    /// Every Rot(n, θ)·R, for any angle θ about `axis` n (target frame), is optimal.
    AnyRotationAbout,
}

/// Why Theorem 1's uniqueness condition fails.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum NonUniqueCause {
    /// K = O: coincident points (or no correlation at all).
    #[serde(rename = "rank_0")]
    Rank0,
    /// rank K = 1: collinear points.
    #[serde(rename = "rank_1")]
    Rank1,
    /// rank K = 3, det(VUᵀ) = −1 and σ₂ = σ₃: the reflection correction may be taken about any
    /// axis of the (v₂, v₃) plane.
    DegenerateReflection,
}

/// The set of optimal rotations when the fit is not unique (an extension of the contract's
/// `reason`, for programs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, ToSchema)]
pub struct NonUniqueDto {
    /// `any_rotation` or `any_rotation_about`.
    pub kind: NonUniqueKind,
    /// For `any_rotation_about`: the unit axis n in the target frame (its largest-magnitude
    /// component positive).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<super::schema::Vector3>)]
    pub axis: Option<Vec3>,
    /// `rank_0`, `rank_1` or `degenerate_reflection`.
    pub cause: NonUniqueCause,
}

/// The result of one fitting problem.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct FitResult {
    /// The optimal proper rotation R, mapping source onto target.
    pub rotation: RotationValue,
    /// t = m̄ − s R m̄′ from the weighted centroids ([0, 0, 0] with `translation: false`).
    /// Point problems only.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<super::schema::Vector3>)]
    pub translation: Option<Vec3>,
    /// s (1 unless `scale` was asked). Point problems only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scale: Option<f64>,
    /// √(Σ Wα ‖targetα − (s R sourceα + t)‖² / Σ Wα), in target units. Point problems only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rmsd: Option<f64>,
    /// Singular values σ₁ ≥ σ₂ ≥ σ₃ ≥ 0 of K built with the weights as given (eqs 3, 12).
    #[schema(value_type = Vec<f64>, min_items = 3, max_items = 3)]
    pub singular_values: [f64; 3],
    /// Numerical rank of K (σᵢ > 1e-10·σ₁ and above round-off).
    pub rank: usize,
    /// Theorem 1's condition: rank K > 1 and (det(VUᵀ) = 1 or σ₂ > σ₃).
    pub unique: bool,
    /// Why the optimum is not unique, as a sentence (only when `unique` is false).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// The set of equally optimal rotations (only when `unique` is false).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub non_unique: Option<NonUniqueDto>,
    /// True when the unconstrained optimum VUᵀ was improper (det = −1 with rank K = 3) and
    /// Theorem 1's correction was applied, e.g. for a mirrored target.
    pub reflection_corrected: bool,
    /// The method that computed `rotation`.
    pub method: MethodDto,
    /// With `covariances` or `noise_sigma`: V[R] = E[Δl Δlᵀ] in rad² of the small rotation Δl with
    /// R′ = R + Δl × R (eq 49; eq 64 extended to N points), whatever `degrees` says; null when
    /// the fit is not unique (the rotation about the degenerate axis is not determined).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<super::schema::Matrix3>)]
    pub covariance: Option<Option<Mat3>>,
    /// With `covariances` or `noise_sigma`: √tr V[R], the rms angle of the error rotation
    /// (radians, or degrees with `"degrees": true`); null when `covariance` is.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<f64>)]
    pub rms_angle: Option<Option<f64>>,
}

/// One entry of `results`: a result, or the error of that problem alone.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[serde(untagged)]
pub enum FitEntry {
    /// The problem's result.
    Result(Box<FitResult>),
    /// Why the problem has no result.
    Error(ErrorEntry),
}

/// The results of a list of problems.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct FitResults {
    /// One entry per problem, in order.
    pub results: Vec<FitEntry>,
}

/// A fit response: one result, or `{"results": [...]}` for `{"problems": [...]}`.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[serde(untagged)]
pub enum FitResponse {
    /// The answer to one problem.
    One(Box<FitResult>),
    /// The answers to a list.
    Batch(FitResults),
}

/// The parsed request: one problem, or the slots of a list.
enum Input {
    One(FitProblem),
    Batch(Vec<Parsed<FitProblem>>),
}

/// Only whether the body is a list (`problems` at the top level).
#[derive(Deserialize)]
struct Probe {
    problems: Option<IgnoredAny>,
}

/// Reads one problem or a list. A single problem is tried first (the usual request, at full
/// speed); a list fails that reading at once when `problems` is its first key.
fn parse_request(body: &[u8]) -> Result<Input, ApiError> {
    if let Ok(problem) = serde_json::from_slice::<FitProblem>(body) {
        return Ok(Input::One(problem));
    }
    // A list starts with its only key, `problems` (found without reading the rest); anything
    // else is told apart by a full (but value-ignoring) reading.
    let is_batch = super::problems::first_key(body) == Some("problems")
        || serde_json::from_slice::<Probe>(body).is_ok_and(|p| p.problems.is_some());
    if !is_batch {
        return super::extract::parse_json::<FitProblem>(body).map(Input::One);
    }
    Ok(Input::Batch(
        match parse_with_recovery::<FitBatch, FitBatchLenient>(body)? {
            Recovered::Strict(batch) => batch.problems.into_iter().map(Parsed::Valid).collect(),
            Recovered::Lenient(batch) => batch.problems,
        },
    ))
}

fn vectors(points: &[Vec3]) -> Vec<Vector3<f64>> {
    points.iter().map(|p| Vector3::from(*p)).collect()
}

fn matrix(m: &Mat3) -> Matrix3<f64> {
    super::batch::mat3(m)
}

fn format_axis(n: &Vector3<f64>) -> String {
    format!("[{:.6}, {:.6}, {:.6}]", n.x, n.y, n.z)
}

/// The contract's `reason` and the structured `non_unique` of a non-unique fit.
fn non_unique(why: &NonUnique, points: bool) -> (String, NonUniqueDto) {
    match why {
        NonUnique::AnyRotation => (
            if points {
                "rank 0 (coincident points): every rotation is optimal; the identity is returned"
            } else {
                "rank 0 (K = O): every rotation is optimal; the identity is returned"
            }
            .to_owned(),
            NonUniqueDto {
                kind: NonUniqueKind::AnyRotation,
                axis: None,
                cause: NonUniqueCause::Rank0,
            },
        ),
        NonUnique::AnyRotationAbout(n) => (
            format!(
                "rank 1{}: any rotation about axis n = {} is optimal (every Rot(n, θ)·R fits \
                 equally well; the smallest rotation taking the source line onto n is returned)",
                if points { " (collinear points)" } else { "" },
                format_axis(n)
            ),
            NonUniqueDto {
                kind: NonUniqueKind::AnyRotationAbout,
                axis: Some(components(n)),
                cause: NonUniqueCause::Rank1,
            },
        ),
        NonUnique::ReflectionAbout(n) => (
            format!(
                "the unconstrained optimum is a reflection and σ₂ = σ₃: any rotation about axis \
                 n = {} is optimal (every Rot(n, θ)·R fits equally well)",
                format_axis(n)
            ),
            NonUniqueDto {
                kind: NonUniqueKind::AnyRotationAbout,
                axis: Some(components(n)),
                cause: NonUniqueCause::DegenerateReflection,
            },
        ),
    }
}

fn rotation_result(fit: &RotationFit, method: MethodDto, points: bool) -> FitResult {
    let (reason, non_unique) = match fit.non_unique.as_ref().map(|w| non_unique(w, points)) {
        Some((r, n)) => (Some(r), Some(n)),
        None => (None, None),
    };
    FitResult {
        rotation: RotationValue::of(&fit.rotation),
        translation: None,
        scale: None,
        rmsd: None,
        singular_values: fit.singular_values,
        rank: fit.rank,
        unique: fit.unique,
        reason,
        non_unique,
        reflection_corrected: fit.reflection_corrected,
        method,
        covariance: None,
        rms_angle: None,
    }
}

fn point_result(fit: &PointFit, problem: &FitProblem, noise: bool) -> FitResult {
    let unit = if problem.degrees {
        180.0 / std::f64::consts::PI
    } else {
        1.0
    };
    FitResult {
        translation: Some(components(&fit.translation)),
        scale: Some(fit.scale),
        rmsd: Some(fit.rmsd),
        covariance: noise.then(|| fit.covariance.as_ref().map(rows)),
        rms_angle: noise.then(|| fit.rms_angle.map(|a| a * unit)),
        ..rotation_result(&fit.fit, problem.method, true)
    }
}

/// The number of points a problem carries (0 for a correlation problem).
fn point_count(problem: &FitProblem) -> usize {
    problem.source.as_ref().map_or(0, Vec::len)
}

/// Solves one problem; `base` is its pointer in the request (`""` or `/problems/3`).
///
/// # Errors
/// 422 naming the offending element: both points and `correlation` or neither, a missing
/// `source` or `target`, point-only options with `correlation`, both `covariances` and
/// `noise_sigma`, too many points, and every [`crate::geometry::fit::FitError`].
pub fn solve_problem(
    problem: &FitProblem,
    base: &str,
    max_items: usize,
) -> Result<FitResult, ApiError> {
    let at = |field: &str| format!("{base}/{field}");
    let has_points = problem.source.is_some() || problem.target.is_some();
    if let Some(k) = &problem.correlation {
        if has_points {
            return Err(ApiError::invalid(
                at("correlation"),
                "give either source and target points or a correlation matrix, not both",
            ));
        }
        let point_only = [
            ("weights", problem.weights.is_some()),
            ("translation", problem.translation.is_some()),
            ("scale", problem.scale.is_some()),
            ("covariances", problem.covariances.is_some()),
            ("noise_sigma", problem.noise_sigma.is_some()),
        ];
        if let Some((field, _)) = point_only.iter().find(|f| f.1) {
            return Err(ApiError::invalid(
                at(field),
                format!("{field} applies to point problems, not to a correlation matrix"),
            ));
        }
        let fit = try_fit_correlation(&matrix(k), problem.method.into())
            .map_err(|e| ApiError::invalid(format!("{base}{}", e.pointer()), e.to_string()))?;
        return Ok(rotation_result(&fit, problem.method, false));
    }
    let (source, target) = match (&problem.source, &problem.target) {
        (Some(s), Some(t)) => (s, t),
        (Some(_), None) => {
            return Err(ApiError::invalid(
                at("target"),
                "target points are required with source points",
            ));
        }
        (None, Some(_)) => {
            return Err(ApiError::invalid(
                at("source"),
                "source points are required with target points",
            ));
        }
        (None, None) => {
            return Err(ApiError::invalid(
                base,
                "a fit problem needs source and target points, or a correlation matrix",
            ));
        }
    };
    if source.len() > max_items {
        return Err(ApiError::invalid(
            at("source"),
            format!(
                "{} points exceed the limit of {max_items} per request",
                source.len()
            ),
        ));
    }
    if problem.covariances.is_some() && problem.noise_sigma.is_some() {
        return Err(ApiError::invalid(
            at("noise_sigma"),
            "give covariances or noise_sigma, not both",
        ));
    }
    let (source_points, target_points) = (vectors(source), vectors(target));
    let covariances: Option<Vec<Matrix3<f64>>> = problem
        .covariances
        .as_ref()
        .map(|c| c.iter().map(matrix).collect());
    let noise = match (&covariances, problem.noise_sigma) {
        (Some(c), _) => Some(PointNoise::Covariances(c)),
        (None, Some(sigma)) => Some(PointNoise::Isotropic(sigma)),
        (None, None) => None,
    };
    let fit = fit_points(&PointProblem {
        source: &source_points,
        target: &target_points,
        weights: problem.weights.as_deref(),
        translation: problem.translation.unwrap_or(true),
        scale: problem.scale.unwrap_or(false),
        method: problem.method.into(),
        noise,
    })
    .map_err(|e| ApiError::invalid(format!("{base}{}", e.pointer()), e.to_string()))?;
    Ok(point_result(&fit, problem, noise.is_some()))
}

/// Answers a fit request given as bytes (one problem or a list).
///
/// # Errors
/// 400 for malformed JSON; 422 for a single bad problem, an empty or too long list, more points
/// in the list than the limit, or a list with keys besides `problems`.
pub fn compute_fit(body: impl AsRef<[u8]>, max_items: usize) -> Result<FitResponse, ApiError> {
    let input = parse_request(body.as_ref())?;
    drop(body); // peak memory: the typed problems and the results, not the body as well
    let slots = match input {
        Input::One(problem) => {
            return solve_problem(&problem, "", max_items).map(|r| FitResponse::One(Box::new(r)));
        }
        Input::Batch(slots) => slots,
    };
    let n = slots.len();
    if n == 0 {
        return Err(ApiError::invalid(
            "/problems",
            "empty list: at least one problem is needed",
        ));
    }
    if n > max_items {
        return Err(ApiError::invalid(
            "/problems",
            format!("{n} problems exceed the limit of {max_items} per request"),
        ));
    }
    let mut points = 0usize;
    for (i, slot) in slots.iter().enumerate() {
        if let Parsed::Valid(problem) = slot {
            points = points.saturating_add(point_count(problem));
            if points > max_items {
                return Err(ApiError::invalid(
                    format!("/problems/{i}/source"),
                    format!(
                        "the problems up to this one carry {points} points, more than the limit \
                         of {max_items} per request"
                    ),
                ));
            }
        }
    }
    let slots = &slots;
    let results = map_work(n, n + points, |i| match slots.get(i) {
        None => {
            FitEntry::Error(ApiError::invalid(format!("/problems/{i}"), "missing problem").into())
        }
        Some(Parsed::Valid(problem)) => {
            match solve_problem(problem, &format!("/problems/{i}"), max_items) {
                Ok(r) => FitEntry::Result(Box::new(r)),
                Err(e) => FitEntry::Error(e.into()),
            }
        }
        Some(Parsed::Invalid(e)) => {
            FitEntry::Error(rebase(e.clone(), &format!("/problems/{i}")).into())
        }
    });
    Ok(FitResponse::Batch(FitResults { results }))
}

/// Fits the rotation (and translation and scale when asked) that best maps source points onto
/// target points, or maximises tr(RᵀK) for a given correlation matrix K (Kanatani 1994 §II).
#[utoipa::path(
    post,
    path = "/v1/fit",
    tag = "fitting",
    request_body(content = FitRequest, description = "One fitting problem, or {\"problems\": [...]}", content_type = "application/json",
        example = json!({"source": [[0, 0, 0], [1, 0, 0], [0, 2, 0], [0, 0, 3]], "target": [[1, 2, 3], [1, 3, 3], [-1, 2, 3], [1, 2, 6]], "method": "svd", "translation": true, "scale": false})),
    responses(
        (status = 200, description = "The fitted rotation and its diagnostics, or one entry per problem (a result or {\"error\": problem}) for a list", body = FitResponse),
        ErrorResponses
    )
)]
pub async fn fit(State(state): State<AppState>, headers: HeaderMap, body: RequestBody) -> Response {
    let max_items = state.config.max_items;
    run_bytes(&state, &headers, body, move |bytes: Bytes| {
        compute_fit(bytes, max_items)
    })
    .await
}

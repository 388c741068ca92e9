//! `POST /v1/fit`: weighted rotation fitting (Kanatani 1994 §II, Theorems 1–3; Umeyama's scale;
//! the covariance of §V extended to N points), one problem or a list of them.
//!
//! Direction: R maps source onto target, minimising Σ Wα ‖targetα − (s R sourceα + t)‖²; in
//! Kanatani's letters mα = target, m′α = source.

use super::binary::{ArrayField, Slot, Slots};
use super::block::Block;
use super::error::ApiError;
use super::operation::post_operations;
use super::pipeline::json::Decode;
use super::pipeline::{
    Call, DATA, Input, ItemFootprint, ItemMode, Items, Lenient, OneOrMany, OneOrManyAnswer, Strict,
};
use super::wire::{AngleUnit, Mat3, Rotation, Vec3, components, matrix, present_fields, rows};
use crate::geometry::fit::{
    self as geometry, NonUnique, PointFit, PointNoise, PointProblem, RotationFit, fit_points,
    try_fit_correlation,
};
use axum::response::Response;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// The procedure that solves tr(RᵀK) → max; all three return the same proper rotation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Singular value decomposition with the determinant correction (Theorem 1, eq 13).
    #[default]
    Svd,
    /// Polar decomposition K = V S with the correction of Theorem 2 (eqs 15–16).
    Polar,
    /// Horn's unit quaternion, the top eigenvector of the 4×4 matrix K̂ (Theorem 3, eq 19).
    Quaternion,
}

impl From<Method> for geometry::FitMethod {
    fn from(m: Method) -> Self {
        match m {
            Method::Svd => geometry::FitMethod::Svd,
            Method::Polar => geometry::FitMethod::Polar,
            Method::Quaternion => geometry::FitMethod::Quaternion,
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
    pub source: Option<Block<Vec3>>,
    /// Points mα they are mapped onto (Kanatani's mα), one per source point.
    #[schema(value_type = Option<Vec<super::schema::Vector3>>, min_items = 1)]
    pub target: Option<Block<Vec3>>,
    /// Weights Wα ≥ 0, one per point, not all zero (default: all 1). They enter K = Σ Wα mα m′αᵀ
    /// as given (eq 3); only their ratios change the rotation.
    #[schema(value_type = Option<Vec<f64>>)]
    pub weights: Option<Block<f64>>,
    /// `svd` (default), `polar` or `quaternion`.
    #[serde(default)]
    pub method: Method,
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
    pub covariances: Option<Block<Mat3>>,
    /// Isotropic noise σ of every target point (covariance σ²I, target units); instead of
    /// `covariances`.
    #[schema(minimum = 0.0)]
    pub noise_sigma: Option<f64>,
    /// Give `rms_angle` in degrees (`covariance` stays in rad²).
    #[serde(default)]
    pub degrees: bool,
}

/// Working memory per problem beyond the body's share: the result and its encoding (measured:
/// covered by the body's share for JSON, ≈ 380 bytes per problem for NPY parts,
/// `bench/memory_factors.py`).
impl ItemFootprint for FitProblem {
    const BYTES_PER_ITEM: usize = 800;
}

impl Decode for FitProblem {
    type Lenient = Self;
}

impl Slots for FitProblem {
    fn slot(&mut self, place: &[&str]) -> Option<Slot<'_>> {
        let field: &mut dyn ArrayField = match place {
            ["source"] => &mut self.source,
            ["target"] => &mut self.target,
            ["weights"] => &mut self.weights,
            ["correlation"] => &mut self.correlation,
            ["covariances"] => &mut self.covariances,
            ["noise_sigma"] => &mut self.noise_sigma,
            _ => return None,
        };
        Some(Slot::Array(field))
    }
}

/// A list of independent fitting problems.
// Its items are read in mode `M` (see `pipeline::ItemMode`).
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, bound = "M: ItemMode")]
#[schema(bound = "")]
pub struct FitList<M: ItemMode = Strict> {
    /// The problems, each answered in its place in `results`.
    #[schema(value_type = Vec<FitProblem>, min_items = 1)]
    pub problems: Items<FitProblem, M>,
}

impl Decode for FitList {
    type Lenient = FitList<Lenient>;
}

impl From<FitList<Lenient>> for FitList {
    fn from(list: FitList<Lenient>) -> Self {
        Self {
            problems: list.problems.into_mode(),
        }
    }
}

impl Slots for FitList {
    fn slot(&mut self, place: &[&str]) -> Option<Slot<'_>> {
        match place {
            ["problems"] => Some(Slot::List(&mut self.problems)),
            _ => None,
        }
    }
}

/// A fit request: one problem, or `{"problems": [...]}`.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(untagged)]
#[allow(dead_code)] // only its derived OpenAPI description is used; see [`decode`]
pub enum FitRequest {
    /// One problem, answered with one result.
    One(Box<FitProblem>),
    /// Several, answered with `{"results": [...]}` in order.
    List(FitList),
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
pub struct NonUniqueSet {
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
    pub rotation: Rotation,
    /// t = m̄ − s R m̄′ from the weighted centroids ([0, 0, 0] with `translation: false`).
    /// Point problems only.
    #[serde(
        skip_serializing_if = "Option::is_none",
        serialize_with = "crate::api::binary::as_optional_fixed"
    )]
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
    #[serde(serialize_with = "crate::api::binary::as_fixed")]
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
    pub non_unique: Option<NonUniqueSet>,
    /// True when the unconstrained optimum VUᵀ was improper (det = −1 with rank K = 3) and
    /// Theorem 1's correction was applied, e.g. for a mirrored target.
    pub reflection_corrected: bool,
    /// The method that computed `rotation`.
    pub method: Method,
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

/// The points as nalgebra vectors, in place (`[f64; 3]` and `Vector3<f64>` have one layout).
fn vectors(points: &[Vec3]) -> &[Vector3<f64>] {
    bytemuck::cast_slice(points)
}

fn format_axis(n: &Vector3<f64>) -> String {
    format!("[{:.6}, {:.6}, {:.6}]", n.x, n.y, n.z)
}

/// The contract's `reason` and the structured `non_unique` of a non-unique fit.
fn non_unique(why: &NonUnique, points: bool) -> (String, NonUniqueSet) {
    match why {
        NonUnique::AnyRotation => (
            if points {
                "rank 0 (coincident points): every rotation is optimal; the identity is returned"
            } else {
                "rank 0 (K = O): every rotation is optimal; the identity is returned"
            }
            .to_owned(),
            NonUniqueSet {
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
            NonUniqueSet {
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
            NonUniqueSet {
                kind: NonUniqueKind::AnyRotationAbout,
                axis: Some(components(n)),
                cause: NonUniqueCause::DegenerateReflection,
            },
        ),
    }
}

fn rotation_result(fit: &RotationFit, method: Method, points: bool) -> FitResult {
    let (reason, non_unique) = match fit.non_unique.as_ref().map(|w| non_unique(w, points)) {
        Some((r, n)) => (Some(r), Some(n)),
        None => (None, None),
    };
    FitResult {
        rotation: Rotation::of(&fit.rotation),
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
    let unit = AngleUnit::degrees(problem.degrees);
    FitResult {
        translation: Some(components(&fit.translation)),
        scale: Some(fit.scale),
        rmsd: Some(fit.rmsd),
        covariance: noise.then(|| fit.covariance.as_ref().map(rows)),
        rms_angle: noise.then(|| fit.rms_angle.map(|a| unit.from_radians(a))),
        ..rotation_result(&fit.fit, problem.method, true)
    }
}

/// The number of points a problem carries (0 for a correlation problem).
fn point_count(problem: &FitProblem) -> usize {
    problem.source.as_ref().map_or(0, |s| s.len())
}

/// Solves one problem; pointers are relative to the problem.
///
/// # Errors
/// 422 naming the offending element: both points and `correlation` or neither, a missing
/// `source` or `target`, point-only options with `correlation`, both `covariances` and
/// `noise_sigma`, too many points, and every [`FitError`].
pub fn solve_problem(problem: &FitProblem, max_items: usize) -> Result<FitResult, ApiError> {
    let at = |field: &str| format!("/{field}");
    let has_points = problem.source.is_some() || problem.target.is_some();
    if let Some(k) = &problem.correlation {
        if has_points {
            return Err(ApiError::invalid(
                at("correlation"),
                "give either source and target points or a correlation matrix, not both",
            ));
        }
        let point_only =
            present_fields!(problem; weights, translation, scale, covariances, noise_sigma);
        if let Some(field) = point_only.first() {
            return Err(ApiError::invalid(
                at(field),
                format!("{field} applies to point problems, not to a correlation matrix"),
            ));
        }
        let fit = try_fit_correlation(&matrix(k), problem.method.into()).map_err(ApiError::from)?;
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
                "",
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
        source: source_points,
        target: target_points,
        weights: problem.weights.as_deref(),
        translation: problem.translation.unwrap_or(true),
        scale: problem.scale.unwrap_or(false),
        method: problem.method.into(),
        noise,
    })
    .map_err(ApiError::from)?;
    Ok(point_result(&fit, problem, noise.is_some()))
}

/// The typed request: one problem, or `{"problems": [...]}`.
///
/// # Errors
/// 400 for a malformed body; 422 for a single problem of the wrong shape, or a list with keys
/// besides `problems`.
pub fn decode(input: Input<'_>) -> Result<OneOrMany<FitProblem>, ApiError> {
    input.decode_one_or_many("problems", |list: FitList| list.problems)
}

/// Answers a fit request: one problem, or every problem of a list in parallel.
///
/// # Errors
/// 422 for a single bad problem, an empty or too long list, or more points in the list than the
/// limit.
pub fn solve(
    request: OneOrMany<FitProblem>,
    max_items: usize,
) -> Result<OneOrManyAnswer<FitResult>, ApiError> {
    request.check_carried(max_items, point_count, ("source", "problems", "points"))?;
    request.solve(max_items, point_count, |p| solve_problem(p, max_items))
}

/// Decodes and answers a fit request (the benchmarks call this).
///
/// # Errors
/// As [`decode`] and [`solve`].
pub fn compute_fit(
    input: Input<'_>,
    max_items: usize,
) -> Result<OneOrManyAnswer<FitResult>, ApiError> {
    solve(decode(input)?, max_items)
}

post_operations! {
    tag = "fitting";

    path = "/v1/fit",
    request_body(content = FitRequest, description = "One fitting problem, or {\"problems\": [...]}",
        example = json!({"source": [[0, 0, 0], [1, 0, 0], [0, 2, 0], [0, 0, 3]], "target": [[1, 2, 3], [1, 3, 3], [-1, 2, 3], [1, 2, 6]], "method": "svd", "translation": true, "scale": false})),
    responses(
        (status = 200, description = "The fitted rotation and its diagnostics, or one entry per problem (a result or {\"error\": problem}) for a list", body = OneOrManyAnswer<FitResult>)
    );
    /// Fits the rotation (and translation and scale when asked) that best maps source points onto
    /// target points, or maximises tr(RᵀK) for a given correlation matrix K (Kanatani 1994 §II).
    pub async fn fit(call: Call) -> Response {
        call.run_limited(DATA, decode, solve).await
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn each_method_has_one_spelling_that_serde_reads_and_writes_and_reaches_its_solver() {
        let spelled = [
            ("svd", Method::Svd, geometry::FitMethod::Svd),
            ("polar", Method::Polar, geometry::FitMethod::Polar),
            (
                "quaternion",
                Method::Quaternion,
                geometry::FitMethod::Quaternion,
            ),
        ];
        for (name, method, solver) in spelled {
            assert_eq!(serde_json::to_value(method).unwrap(), json!(name));
            assert_eq!(
                serde_json::from_value::<Method>(json!(name)).unwrap(),
                method
            );
            assert_eq!(geometry::FitMethod::from(method), solver);
        }
        for solver in geometry::FitMethod::ALL {
            assert!(spelled.iter().any(|(_, _, s)| *s == solver), "{solver:?}");
        }
        assert_eq!(Method::default(), Method::Svd);
        for wrong in ["SVD", "Polar", "horn", ""] {
            assert!(
                serde_json::from_value::<Method>(json!(wrong)).is_err(),
                "{wrong}"
            );
        }
    }
}

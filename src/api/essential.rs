//! `POST /v1/essential/decompose`: essential-matrix decomposition G = h × R (Kanatani 1994
//! §III–IV: Corollary 3's test, Problem 4's optimal resolution, Prop. 4's twisted pair, the
//! positive-depth choice among the four candidates of ±G), one matrix or a list.
//!
//! Convention (Kanatani's): the second camera is at h, rotated by R, in the first camera's frame;
//! Z x̃ = h + Z′ R x̃′ and (x̃, G x̃′) = 0. In OpenCV's terms (x₂ᵀ E x₁ = 0, X₂ = R_cv X₁ + t_cv)
//! with x̃ = x₁, x̃′ = x₂: G = E_cvᵀ, R_cv = Rᵀ, t_cv = −Rᵀ h; or, with the views swapped
//! (x̃ = x₂, x̃′ = x₁): G = E_cv, R_cv = R, t_cv = h.

use super::binary::{ArrayField, Slot, Slots};
use super::block::Block;
use super::error::ApiError;
use super::operation::post_operations;
use super::pipeline::json::Decode;
use super::pipeline::{
    Call, DATA, Footprint, Input, ItemMode, Items, Lenient, OneOrMany, OneOrManyAnswer, Strict,
    decode, rebase,
};
use super::wire::{Mat3, Rotation, Vec3, components, matrix};
use crate::geometry::essential::{
    Correspondences, DEFAULT_TOLERANCE, Decomposition, EssentialOptions, ImagePoint,
    decompose_essential_validated, validate_correspondences,
};
use axum::response::Response;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Point correspondences in normalised image coordinates (x̃ = (x, y, 1)), used to choose among
/// the four candidates of ±G the one that puts the points in front of both cameras.
#[derive(Debug, Clone, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CorrespondencesDto {
    /// (x, y) of each point in the first view (Kanatani's x̃).
    #[schema(value_type = Vec<super::schema::Vector2>, min_items = 1, required = true)]
    pub points: Option<Block<ImagePoint>>,
    /// (x′, y′) of the same points in the second view (Kanatani's x̃′), in the same order.
    #[schema(value_type = Vec<super::schema::Vector2>, min_items = 1, required = true)]
    pub points_prime: Option<Block<ImagePoint>>,
}

/// An essential-matrix request: exactly one of `matrix` and `matrices`, and options that apply to
/// every matrix.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, bound = "M: ItemMode")]
#[schema(bound = "")]
pub struct EssentialRequest<M: ItemMode = Strict> {
    /// One essential matrix G (row-major), answered with one result.
    #[schema(value_type = Option<super::schema::Matrix3>)]
    pub matrix: Option<Mat3>,
    /// Several, answered with `{"results": [...]}` in order.
    #[schema(value_type = Option<Vec<super::schema::Matrix3>>, min_items = 1)]
    pub matrices: Option<Items<Mat3, M>>,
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

impl Decode for EssentialRequest {
    type Lenient = EssentialRequest<Lenient>;
}

impl From<EssentialRequest<Lenient>> for EssentialRequest {
    fn from(r: EssentialRequest<Lenient>) -> Self {
        Self {
            matrix: r.matrix,
            matrices: r.matrices.map(Items::into_mode),
            normalize: r.normalize,
            tolerance: r.tolerance,
            correspondences: r.correspondences,
        }
    }
}

impl Slots for EssentialRequest {
    fn slot(&mut self, place: &[&str]) -> Option<Slot<'_>> {
        let field: &mut dyn ArrayField = match place {
            ["matrix"] => &mut self.matrix,
            ["matrices"] => &mut self.matrices,
            ["tolerance"] => &mut self.tolerance,
            ["correspondences", field] => {
                let c = self.correspondences.get_or_insert_with(Default::default);
                match *field {
                    "points" => &mut c.points,
                    "points_prime" => &mut c.points_prime,
                    _ => return None,
                }
            }
            _ => return None,
        };
        Some(Slot::Array(field))
    }
}

/// Working memory per matrix beyond the body's share: the twisted pair, the selection and their
/// encoding (measured: ≈ 2,500 bytes per matrix for a JSON body, 2,700 for NPY parts,
/// `bench/memory_factors.py`).
const BYTES_PER_MATRIX: usize = 3000;

impl Footprint for EssentialRequest {
    fn extra_bytes(&self) -> usize {
        let matrices = self.matrices.as_ref().map_or(1, Items::len);
        matrices.saturating_mul(BYTES_PER_MATRIX)
    }
}

/// A motion: the second camera's position h (unit) and orientation R in the first camera's frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, ToSchema)]
pub struct Motion {
    /// h, the second camera's position in the first camera's frame (unit length).
    #[schema(value_type = super::schema::Vector3)]
    #[serde(serialize_with = "crate::api::binary::as_fixed")]
    pub translation: Vec3,
    /// R, the second camera's orientation in the first camera's frame.
    pub rotation: Rotation,
}

impl From<&crate::geometry::essential::Motion> for Motion {
    fn from(m: &crate::geometry::essential::Motion) -> Self {
        Self {
            translation: components(&m.translation),
            rotation: Rotation::of(&m.rotation),
        }
    }
}

/// The candidate chosen by positive depths.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, ToSchema)]
pub struct Selected {
    /// h of the chosen candidate (unit length).
    #[schema(value_type = super::schema::Vector3)]
    #[serde(serialize_with = "crate::api::binary::as_fixed")]
    pub translation: Vec3,
    /// R of the chosen candidate.
    pub rotation: Rotation,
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
    #[serde(serialize_with = "crate::api::binary::as_fixed")]
    pub singular_values: [f64; 3],
    /// ‖G − h × R‖_F (after normalisation), the same for both solutions.
    pub residual: f64,
    /// The twisted pair (h, R), (−h, I_h R) of Prop. 4, I_h = 2hhᵀ − I; the first solution's h has
    /// its largest-magnitude component positive, so the order depends neither on the scale of G
    /// nor on SVD signs.
    #[schema(min_items = 2, max_items = 2)]
    pub solutions: Vec<Motion>,
    /// With `correspondences`: the candidate of ±G with the most points in front of both
    /// cameras; null otherwise.
    #[schema(required = true)]
    pub selected: Option<Selected>,
}

impl From<&Decomposition> for EssentialResult {
    fn from(d: &Decomposition) -> Self {
        Self {
            decomposable: d.decomposable,
            singular_values: d.singular_values,
            residual: d.residual,
            solutions: d.solutions.iter().map(Motion::from).collect(),
            selected: d.selected.map(|s| Selected {
                translation: components(&s.motion.translation),
                rotation: Rotation::of(&s.motion.rotation),
                points_in_front: s.points_in_front,
                sign: s.sign,
            }),
        }
    }
}

/// Decomposes one matrix; pointers are relative to the matrix (`/row/col`), except for the
/// request-wide tolerance.
fn decompose_one(
    m: &Mat3,
    options: &EssentialOptions,
    correspondences: Option<&Correspondences<'_>>,
) -> Result<EssentialResult, ApiError> {
    // The options and the correspondences were checked for the whole request: what is left
    // is about the matrix, with pointers relative to it (`/row/col`).
    decompose_essential_validated(&matrix(m), options, correspondences)
        .map(|d| EssentialResult::from(&d))
        .map_err(ApiError::from)
}

/// Answers an essential-matrix request.
///
/// # Errors
/// 422 for a bad single matrix, neither or both of `matrix` and `matrices`, an empty or too
/// long list, a bad tolerance, and bad correspondences (they apply to every matrix, so they fail
/// the whole request).
pub fn solve(
    request: EssentialRequest,
    max_items: usize,
) -> Result<OneOrManyAnswer<EssentialResult>, ApiError> {
    let options = EssentialOptions {
        normalize: request.normalize.unwrap_or(true),
        tolerance: request.tolerance.unwrap_or(DEFAULT_TOLERANCE),
    };
    if !(options.tolerance.is_finite() && options.tolerance >= 0.0) {
        return Err(ApiError::invalid(
            "/tolerance",
            "tolerance must be finite and non-negative",
        ));
    }
    let correspondences = match &request.correspondences {
        Some(c) => {
            let (Some(points), Some(points_prime)) = (&c.points, &c.points_prime) else {
                let missing = if c.points.is_none() {
                    "points"
                } else {
                    "points_prime"
                };
                return Err(ApiError::invalid(
                    "/correspondences",
                    format!("missing field `{missing}`"),
                ));
            };
            if points.len() > max_items {
                return Err(ApiError::invalid(
                    "/correspondences/points",
                    format!(
                        "{} correspondences exceed the limit of {max_items} per request",
                        points.len()
                    ),
                ));
            }
            Some(
                validate_correspondences(points, points_prime)
                    .map_err(|e| rebase(ApiError::from(e), "/correspondences"))?,
            )
        }
        None => None,
    };
    let correspondences = correspondences.as_ref();
    let request = match (request.matrix, request.matrices) {
        (Some(item), None) => OneOrMany::One {
            item,
            at: "/matrix",
        },
        (None, Some(items)) => OneOrMany::Many {
            items,
            key: "matrices",
        },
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
    let points = correspondences.map_or(0, |c| c.len());
    request.solve(
        max_items,
        |_| points,
        |m| decompose_one(m, &options, correspondences),
    )
}

/// Decodes and answers an essential-matrix request (the benchmarks call this).
///
/// # Errors
/// As [`solve`], and 400/422 for a body that cannot be read.
pub fn compute_essential(
    input: Input<'_>,
    max_items: usize,
) -> Result<OneOrManyAnswer<EssentialResult>, ApiError> {
    solve(input.decode()?, max_items)
}

post_operations! {
    tag = "essential";

    path = "/v1/essential/decompose",
    request_body(content = EssentialRequest, description = "An essential matrix (or a list) and the options",
        example = json!({"matrix": [[0, -1, 0], [1, 0, 0], [0, 0, 0]], "normalize": true, "tolerance": 1e-6})),
    responses(
        (status = 200, description = "The decomposition, or one entry per matrix (a result or {\"error\": problem}) for a list", body = OneOrManyAnswer<EssentialResult>)
    );
    /// Decomposes essential matrices G = h × R into the twisted pair of motions (Kanatani 1994
    /// §III–IV), optimally for a noisy G, and with correspondences chooses the candidate of ±G that
    /// puts the points in front of both cameras.
    pub async fn decompose(call: Call) -> Response {
        call.run_limited(DATA, decode, solve).await
    }
}

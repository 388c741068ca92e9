//! `POST /v1/rotations/mean`: the chordal L2 mean (scipy's `Rotation.mean`, [Markley07]), the
//! geodesic L2 (Karcher) mean and the geodesic and chordal L1 medians [Hartley13] of a weighted
//! set of rotations, with the uniqueness verdict and the spread of the set about the result
//! under Huynh's metrics, one set or a list of sets (over [`crate::geometry::mean`]).

use super::batch::{RotationBatch, parse_sequence, to_rotations};
use super::binary::{Slot, Slots};
use super::block::Block;
use super::distances::ByMetric;
use super::error::ApiError;
use super::operation::post_operations;
use super::pipeline::json::Decode;
use super::pipeline::{
    Call, DATA, Input, ItemFootprint, ItemMode, Items, Lenient, OneOrMany, OneOrManyAnswer, Strict,
};
use super::wire::{AngleUnit, Rotation, Vec3, components, string_enum_schema};
use crate::geometry::distance::Metric;
use crate::geometry::euler::EulerSequence;
use crate::geometry::mean::{
    MeanInput, MeanMethod, MeanResult, NonUniqueMean, rotation_means, spread,
};
use crate::geometry::rotation::UnitQuat;
use axum::response::Response;
use serde::{Deserialize, Serialize};
use utoipa::openapi::RefOr;
use utoipa::openapi::schema::Schema;
use utoipa::{PartialSchema, ToSchema};

/// The name of a mean method in the OpenAPI document: the names [`MeanMethod`] parses, listed
/// from [`MeanMethod::ALL`] so that the spec cannot drift from the parser.
pub struct MethodName;

impl PartialSchema for MethodName {
    fn schema() -> RefOr<Schema> {
        string_enum_schema(
            MeanMethod::ALL.map(MeanMethod::name),
            "chordal: argmin Σ wᵢ Φ5² (scipy's Rotation.mean, the dominant eigenvector of Σ \
             wᵢ qᵢqᵢᵀ); geodesic: argmin Σ wᵢ Φ6² (the Karcher mean); geodesic_median: argmin Σ \
             wᵢ Φ6 (Weiszfeld on SO(3)); chordal_median: argmin Σ wᵢ Φ5.",
        )
    }
}

impl ToSchema for MethodName {}

/// The name of a spread metric in the OpenAPI document: the names and aliases
/// [`Metric::parse`] reads, and `all`.
pub struct SpreadMetricName;

impl PartialSchema for SpreadMetricName {
    fn schema() -> RefOr<Schema> {
        let names = Metric::ALL
            .into_iter()
            .flat_map(|m| [m.name(), m.alias()])
            .chain(["all"]);
        string_enum_schema(
            names,
            "A metric of Huynh 2009 by name or alias (as in /v1/distances), or all (the six).",
        )
    }
}

impl ToSchema for SpreadMetricName {}

/// One set of rotations to average.
///
/// A set of a list that is invalid (a value of the wrong JSON type, a bad rotation, a bad
/// weight, an unknown method) gets an `{"error": …}` entry in `results`; the other sets are
/// answered.
#[derive(Debug, Clone, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct MeanProblem {
    /// The rotations to average: a rotation batch (exactly one of `quaternions`, `matrices`,
    /// `rotation_vectors`, `axis_angles`, `euler`), at least one rotation.
    #[schema(value_type = RotationBatch, required = true,
        example = json!({"quaternions": [[1, 0, 0, 0], [0.9950041652780258, 0.09983341664682815, 0, 0]]}))]
    pub rotations: Option<RotationBatch>,
    /// Weights wᵢ ≥ 0, one per rotation, not all zero (default: all 1). They count as
    /// multiplicities: a weight of 2 is the rotation given twice, a zero weight removes it.
    /// Only their ratios change the mean.
    #[schema(value_type = Option<Vec<f64>>)]
    pub weights: Option<Block<f64>>,
    /// `chordal` (default), `geodesic`, `geodesic_median` or `chordal_median`.
    #[schema(value_type = Option<MethodName>, default = "chordal")]
    pub method: Option<String>,
    /// The metrics of the spread of the set about the mean, by name or alias as in
    /// `/v1/distances` (`euler`, `quaternion_difference`, `quaternion_angle`,
    /// `quaternion_inner`, `frobenius`, `geodesic`, `phi1` … `phi6`), or `"all"` in the list
    /// for the six. Default `["geodesic"]`.
    #[schema(value_type = Option<Vec<SpreadMetricName>>, min_items = 1)]
    pub spread: Option<Vec<String>>,
    /// The Euler sequence whose canonical domain the `euler` spread (Φ1) uses; required for it
    /// unless `rotations` is an `euler` batch, whose sequence is then used.
    #[schema(example = "ZYX")]
    pub euler_sequence: Option<String>,
    /// Input angles and angle-valued results (the spreads under Φ1, Φ3, Φ6, the geodesic
    /// objectives, the distance of another minimiser) in degrees.
    #[serde(default)]
    pub degrees: bool,
}

/// Working memory per set beyond the body's share: its result and the result's JSON (≈ 500
/// bytes with one spread metric; the rotations themselves are the body's share).
impl ItemFootprint for MeanProblem {
    const BYTES_PER_ITEM: usize = 1000;
}

impl Decode for MeanProblem {
    type Lenient = Self;
}

impl Slots for MeanProblem {
    fn slot(&mut self, place: &[&str]) -> Option<Slot<'_>> {
        match place {
            ["rotations", rest @ ..] => self
                .rotations
                .get_or_insert_with(Default::default)
                .slot(rest),
            ["weights"] => Some(Slot::Array(&mut self.weights)),
            _ => None,
        }
    }
}

/// A list of independent sets.
// Its items are read in mode `M` (see `pipeline::ItemMode`).
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, bound = "M: ItemMode")]
#[schema(bound = "")]
pub struct MeanList<M: ItemMode = Strict> {
    /// The sets, each answered in its place in `results`.
    #[schema(value_type = Vec<MeanProblem>, min_items = 1)]
    pub problems: Items<MeanProblem, M>,
}

impl Decode for MeanList {
    type Lenient = MeanList<Lenient>;
}

impl From<MeanList<Lenient>> for MeanList {
    fn from(list: MeanList<Lenient>) -> Self {
        Self {
            problems: list.problems.into_mode(),
        }
    }
}

impl Slots for MeanList {
    fn slot(&mut self, place: &[&str]) -> Option<Slot<'_>> {
        match place {
            ["problems"] => Some(Slot::List(&mut self.problems)),
            _ => None,
        }
    }
}

/// A mean request: one set, or `{"problems": [...]}`.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(untagged)]
#[allow(dead_code)] // only its derived OpenAPI description is used; see [`decode`]
pub enum MeanRequest {
    /// One set, answered with one result.
    One(Box<MeanProblem>),
    /// Several, answered with `{"results": [...]}` in order.
    List(MeanList),
}

/// The spread of the set about the mean under one metric (weights count as multiplicities).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, ToSchema)]
pub struct SpreadStats {
    /// Σ wᵢ dᵢ / Σ wᵢ, dᵢ = Φ(mean, Rᵢ) (radians, or degrees, for the angle-valued Φ1, Φ3, Φ6).
    pub mean: f64,
    /// √(Σ wᵢ dᵢ² / Σ wᵢ).
    pub rmse: f64,
    /// The largest dᵢ over the rotations with a positive weight.
    pub max: f64,
}

/// Why the minimiser is not unique, for programs (the sentence is `reason`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, ToSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum MeanNonUnique {
    /// The largest eigenvalue of Σ wᵢqᵢqᵢᵀ is `multiplicity`-fold: every unit quaternion of its
    /// eigenspace is a chordal mean (e.g. two rotations π apart: a circle of them).
    EigenvalueTie {
        /// The dimension of the eigenspace (2, 3 or 4).
        multiplicity: usize,
        /// (λ₁ − λ₂)/λ₁ as computed (≤ 1e-10).
        relative_gap: f64,
    },
    /// Another rotation, found from another start, attains the same objective.
    DistinctMinimisers {
        /// That other minimiser.
        other: Rotation,
        /// Its geodesic distance Φ6 from `mean` (radians, or degrees).
        distance: f64,
    },
    /// The objective is flat to second order about `axis` at the mean: R·exp(t[axis]×) for
    /// small t are minimisers too (e.g. the geodesic median of two rotations: the whole
    /// segment between them).
    FlatDirection {
        /// Unit rotation axis in the mean's own frame.
        #[schema(value_type = super::schema::Vector3)]
        axis: Vec3,
    },
}

/// The mean of one set.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct MeanAnswer {
    /// The mean rotation: a minimiser of the method's objective (the minimiser when `unique`).
    pub mean: Rotation,
    /// The method that computed it.
    #[schema(value_type = MethodName)]
    pub method: &'static str,
    /// Steps taken: 0 for the chordal mean (closed form); for the iterative methods the
    /// accepted steps summed over every start tried; 0 or 1 for a single rotation.
    pub iterations: usize,
    /// True unless an iteration stopped at its limit (500 steps) without converging.
    pub converged: bool,
    /// Whether the minimiser is unique (as a rotation: q and −q are one).
    pub unique: bool,
    /// Why the minimiser is not unique, as a sentence (only when `unique` is false).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// The set of other minimisers, for programs (only when `unique` is false).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub non_unique: Option<MeanNonUnique>,
    /// The objective at the mean with the weights as given: Σ wᵢ Φ5² (chordal), Σ wᵢ Φ6²
    /// (geodesic; rad², or deg² with `"degrees": true`), Σ wᵢ Φ6 (geodesic_median; radians or
    /// degrees) or Σ wᵢ Φ5 (chordal_median).
    pub objective: f64,
    /// Per metric name (in the order asked): the spread of the set about the mean.
    #[schema(value_type = std::collections::BTreeMap<String, SpreadStats>,
        example = json!({"geodesic": {"mean": 0.05, "rmse": 0.05, "max": 0.05}}))]
    pub spread: ByMetric<SpreadStats>,
}

/// The spread metrics asked for (deduplicated, in request order; `"all"` in Huynh's order).
fn spread_metrics(names: Option<&[String]>) -> Result<Vec<Metric>, ApiError> {
    let Some(names) = names else {
        return Ok(vec![Metric::Geodesic]);
    };
    if names.is_empty() {
        return Err(ApiError::invalid(
            "/spread",
            "at least one metric is needed (the default is [\"geodesic\"])",
        ));
    }
    let mut out = Vec::new();
    for (i, name) in names.iter().enumerate() {
        let metrics = if name == "all" {
            Metric::ALL.to_vec()
        } else {
            vec![
                Metric::parse(name)
                    .map_err(|e| ApiError::invalid(format!("/spread/{i}"), e.to_string()))?,
            ]
        };
        for m in metrics {
            if !out.contains(&m) {
                out.push(m);
            }
        }
    }
    Ok(out)
}

/// The sequence of the `euler` spread: `euler_sequence`, else that of an `euler` batch.
fn euler_sequence(
    problem: &MeanProblem,
    batch: &RotationBatch,
) -> Result<Option<EulerSequence>, ApiError> {
    if problem.euler_sequence.is_some() {
        return parse_sequence(problem.euler_sequence.as_deref(), "/euler_sequence").map(Some);
    }
    Ok(batch.euler_sequence())
}

/// The wire form of why the mean is not unique, angles in the request's unit.
fn non_unique(why: &NonUniqueMean, unit: AngleUnit) -> MeanNonUnique {
    match why {
        NonUniqueMean::EigenvalueTie {
            multiplicity,
            relative_gap,
        } => MeanNonUnique::EigenvalueTie {
            multiplicity: *multiplicity,
            relative_gap: *relative_gap,
        },
        NonUniqueMean::DistinctMinimisers { other, distance } => {
            MeanNonUnique::DistinctMinimisers {
                other: Rotation::of_quat(other),
                distance: unit.from_radians(*distance),
            }
        }
        NonUniqueMean::FlatDirection { axis } => MeanNonUnique::FlatDirection {
            axis: components(axis),
        },
    }
}

/// The objective in the request's unit: Φ6 is an angle, so Σ wᵢ Φ6 scales with the unit and
/// Σ wᵢ Φ6² with its square; Φ5 is dimensionless.
fn objective_in(result: &MeanResult, unit: AngleUnit) -> f64 {
    let per = unit.per_radian();
    match result.method {
        MeanMethod::Chordal | MeanMethod::ChordalMedian => result.objective,
        MeanMethod::Geodesic => result.objective * per * per,
        MeanMethod::GeodesicMedian => result.objective * per,
    }
}

/// A set read and checked, before its mean.
struct Prepared {
    rotations: Vec<UnitQuat>,
    method: MeanMethod,
    metrics: Vec<Metric>,
    sequence: Option<EulerSequence>,
    unit: AngleUnit,
}

/// Reads and checks one set; pointers are relative to the set.
///
/// # Errors
/// 422 naming the offending element: a missing `rotations`, an unknown `method` (`/method`), a
/// bad rotation (`/rotations/quaternions/3`), an unknown spread metric (`/spread/1`), a missing
/// or bad Euler sequence for the `euler` spread (`/euler_sequence`).
fn prepare(problem: &MeanProblem, max_items: usize) -> Result<Prepared, ApiError> {
    let batch = problem.rotations.as_ref().ok_or_else(|| {
        ApiError::invalid(
            "/rotations",
            "missing field rotations: a set needs its rotation batch",
        )
    })?;
    let method = match problem.method.as_deref() {
        None => MeanMethod::default(),
        Some(name) => {
            MeanMethod::parse(name).map_err(|e| ApiError::invalid("/method", e.to_string()))?
        }
    };
    let metrics = spread_metrics(problem.spread.as_deref())?;
    let sequence = if metrics.contains(&Metric::Euler) {
        euler_sequence(problem, batch)?
    } else {
        None
    };
    let unit = AngleUnit::degrees(problem.degrees);
    let rotations = to_rotations(batch, "/rotations", unit, max_items)?;
    Ok(Prepared {
        rotations,
        method,
        metrics,
        sequence,
        unit,
    })
}

/// Solves sets: each is read and checked, the means of the valid ones are found together
/// ([`rotation_means`]: several small sets share registers), and each answer gets its spread.
/// One result per set, in order; pointers are relative to the set.
///
/// # Errors
/// Per set: [`prepare`]'s, and the weight errors of the geometry (`/weights`, `/weights/3`).
pub fn solve_problems(
    problems: &[&MeanProblem],
    max_items: usize,
) -> Vec<Result<MeanAnswer, ApiError>> {
    let prepared: Vec<Result<Prepared, ApiError>> =
        problems.iter().map(|p| prepare(p, max_items)).collect();
    let inputs: Vec<MeanInput<'_>> = problems
        .iter()
        .zip(&prepared)
        .filter_map(|(problem, set)| {
            let set = set.as_ref().ok()?;
            Some(MeanInput {
                rotations: &set.rotations,
                weights: problem.weights.as_deref(),
                method: set.method,
            })
        })
        .collect();
    // [Markley07 eq 13] / [Hartley13 §6.1, §6.3]: see geometry::mean
    let mut means = rotation_means(&inputs).into_iter();
    problems
        .iter()
        .zip(prepared)
        .map(|(problem, set)| {
            let set = set?;
            // One mean per valid set; a missing one would be the service's fault.
            let result = means
                .next()
                .ok_or_else(ApiError::internal)?
                .map_err(ApiError::from)?;
            answer(problem, &set, &result)
        })
        .collect()
}

/// The answer for a set and its mean: the spread of the set about it under each metric.
fn answer(
    problem: &MeanProblem,
    set: &Prepared,
    result: &MeanResult,
) -> Result<MeanAnswer, ApiError> {
    let unit = set.unit;
    // [Huynh09 eqs 17–23] about the mean
    let spreads = spread(
        &set.rotations,
        problem.weights.as_deref(),
        &result.mean,
        &set.metrics,
        set.sequence.as_ref(),
    )
    .map_err(ApiError::from)?;
    let spread = ByMetric(
        spreads
            .into_iter()
            .map(|s| {
                let scale = if s.metric.is_angle() {
                    unit.per_radian()
                } else {
                    1.0
                };
                (
                    s.metric,
                    SpreadStats {
                        mean: s.mean * scale,
                        rmse: s.rmse * scale,
                        max: s.max * scale,
                    },
                )
            })
            .collect(),
    );
    Ok(MeanAnswer {
        mean: Rotation::of_quat(&result.mean),
        method: result.method.name(),
        iterations: result.iterations,
        converged: result.converged,
        unique: result.unique,
        reason: result.reason.as_ref().map(ToString::to_string),
        non_unique: result.reason.as_ref().map(|r| non_unique(r, unit)),
        objective: objective_in(result, unit),
        spread,
    })
}

/// Sets of a list solved together: a multiple of the four that share registers in
/// [`rotation_means`], and few enough that a list of them still spreads over the cores.
const SETS_TOGETHER: usize = 64;

/// The number of rotations a set carries.
fn rotation_count(problem: &MeanProblem) -> usize {
    problem.rotations.as_ref().map_or(0, RotationBatch::len)
}

/// The typed request: one set, or `{"problems": [...]}`.
///
/// # Errors
/// 400 for a malformed body; 422 for a single set of the wrong shape, or a list with keys
/// besides `problems`.
pub fn decode(input: Input<'_>) -> Result<OneOrMany<MeanProblem>, ApiError> {
    input.decode_one_or_many("problems", |list: MeanList| list.problems)
}

/// Answers a mean request: one set, or every set of a list in parallel.
///
/// # Errors
/// 422 for a single bad set, an empty or too long list, or more rotations in the list than
/// the limit (at the `rotations` of the set that passes it).
pub fn solve(
    request: OneOrMany<MeanProblem>,
    max_items: usize,
) -> Result<OneOrManyAnswer<MeanAnswer>, ApiError> {
    request.check_carried(
        max_items,
        rotation_count,
        ("rotations", "sets", "rotations"),
    )?;
    request.solve_grouped(max_items, rotation_count, SETS_TOGETHER, |problems| {
        solve_problems(problems, max_items)
    })
}

post_operations! {
    tag = "means";

    path = "/v1/rotations/mean",
    request_body(content = MeanRequest, description = "One set of rotations, or {\"problems\": [...]}",
        example = json!({
            "rotations": {"rotation_vectors": [[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1], [2.5, 0, 0]]},
            "method": "geodesic_median",
            "spread": ["geodesic", "frobenius"]
        })),
    responses(
        (status = 200, description = "The mean, its uniqueness and the spread about it, or one entry per set (a result or {\"error\": problem}) for a list", body = OneOrManyAnswer<MeanAnswer>)
    );
    /// The mean (or median) of a weighted set of rotations — chordal (scipy's `Rotation.mean`),
    /// geodesic (Karcher), geodesic median, chordal median — with its uniqueness and the spread of
    /// the set about it, for one set or a list of sets.
    pub async fn mean(call: Call) -> Response {
        call.run_limited(DATA, decode, solve).await
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_metrics_default_to_geodesic_take_aliases_and_all_and_name_a_bad_one() {
        assert_eq!(spread_metrics(None).unwrap(), vec![Metric::Geodesic]);
        let names = ["phi6", "frobenius", "geodesic"].map(String::from);
        assert_eq!(
            spread_metrics(Some(&names[..])).unwrap(),
            vec![Metric::Geodesic, Metric::Frobenius]
        );
        let names = ["frobenius", "all"].map(String::from);
        let all = spread_metrics(Some(&names[..])).unwrap();
        assert_eq!(all.len(), 6);
        assert_eq!(all[0], Metric::Frobenius);
        let names = ["geodesic", "manhattan"].map(String::from);
        let e = spread_metrics(Some(&names[..])).unwrap_err();
        assert_eq!(e.problem.errors[0].pointer, "/spread/1");
        let e = spread_metrics(Some(&[][..])).unwrap_err();
        assert_eq!(e.problem.errors[0].pointer, "/spread");
    }

    #[test]
    fn the_schema_lists_exactly_the_method_names_the_parser_reads() {
        let RefOr::T(Schema::Object(o)) = MethodName::schema() else {
            panic!("a string schema");
        };
        let names: Vec<String> = o
            .enum_values
            .unwrap()
            .into_iter()
            .map(|v| v.as_str().unwrap().to_owned())
            .collect();
        assert_eq!(names.len(), 4);
        for name in &names {
            assert_eq!(MeanMethod::parse(name).unwrap().name(), name);
        }
    }
}

//! `POST /v1/distances` and `GET /v1/distances/metrics`: Huynh's six metrics over rotation
//! batches, elementwise (with broadcasting) or cross, with summaries.

use super::batch::{RotationBatch, parse_sequence, to_components, unchecked_components};
use super::binary::{Column, Slot, Slots};
use super::error::ApiError;
use super::operation::post_operations;
use super::pipeline::json::Decode;
use super::pipeline::parallel::{fill_chunked, map_chunked};
use super::pipeline::{Call, Counted, DATA, Footprint, decode};
use super::wire::{AngleUnit, Quat4};
use crate::geometry::distance::{
    Metric, Side, chords_into, chords_into_robust, metric_from_chords_into, metric_into,
    metric_into_robust,
};
use crate::geometry::euler::{EulerSequence, euler_distances_into};
use crate::geometry::rotation::UnitQuat;
use axum::Json;
use axum::response::Response;
use serde::{Deserialize, Serialize, Serializer};
use std::sync::atomic::{AtomicBool, Ordering};
use utoipa::ToSchema;

/// Metrics by name: one name, or a list; `"all"` alone or in the list means all six.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(untagged)]
pub enum MetricSelection {
    /// One metric name or alias, or `"all"`.
    One(String),
    /// Several names or aliases (or `"all"`).
    Many(Vec<String>),
}

/// How the rotations of `a` and `b` are paired.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum Pairing {
    /// a[i] with b[i]; a side of length 1 is broadcast against the other.
    #[default]
    Elementwise,
    /// Every a against every b: each metric is `len(a)` rows of `len(b)` values.
    Cross,
}

/// A distances request.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct DistancesRequest {
    /// The first rotations (R₁ of Huynh's Φ(R₁, R₂)).
    pub a: RotationBatch,
    /// The second rotations (R₂).
    pub b: RotationBatch,
    /// Metric names (`euler`, `quaternion_difference`, `quaternion_angle`, `quaternion_inner`,
    /// `frobenius`, `geodesic`), aliases `phi1` … `phi6`, or `"all"`. Default `["geodesic"]`.
    pub metrics: Option<MetricSelection>,
    /// `elementwise` (default) or `cross`.
    #[serde(default)]
    pub pairing: Pairing,
    /// The Euler sequence whose canonical domain Φ1 uses (required for `euler` unless both
    /// sides are `euler` batches of one sequence).
    #[schema(example = "ZYX")]
    pub euler_sequence: Option<String>,
    /// Input angles and angle-valued results (Φ1, Φ3, Φ6 and their summaries) in degrees.
    #[serde(default)]
    pub degrees: bool,
    /// Also return count, mean, rmse, median, std (population), min and max per metric.
    #[serde(default)]
    pub summary: bool,
}

impl Decode for DistancesRequest {
    type Lenient = Self;
}

impl Slots for DistancesRequest {
    fn slot(&mut self, place: &[&str]) -> Option<Slot<'_>> {
        match place {
            ["a", rest @ ..] => self.a.slot(rest),
            ["b", rest @ ..] => self.b.slot(rest),
            _ => None,
        }
    }
}

/// Bytes an answer value takes at its peak: the f64, its JSON text (or NPZ slot) and the
/// encoder's buffer growth (measured: 42 bytes per value of a 1e6-pair "all" answer,
/// `bench/memory_factors.py`).
const BYTES_PER_VALUE: usize = 48;

impl Footprint for DistancesRequest {
    /// The answer: one value per pair and metric, len(a) × len(b) pairs for a cross product
    /// (which grows with neither side's body).
    fn extra_bytes(&self) -> usize {
        let all = Metric::ALL.len();
        let metrics = match &self.metrics {
            None => 1,
            Some(MetricSelection::One(name)) if name == "all" => all,
            Some(MetricSelection::One(_)) => 1,
            Some(MetricSelection::Many(names)) if names.iter().any(|n| n == "all") => all,
            Some(MetricSelection::Many(names)) => names.len().min(all),
        };
        let pairs = if self.pairing == Pairing::Cross {
            self.a.len().saturating_mul(self.b.len())
        } else {
            self.a.len().max(self.b.len())
        };
        pairs
            .saturating_mul(metrics)
            .saturating_mul(BYTES_PER_VALUE)
    }
}

/// Summary statistics of one metric over all pairs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, ToSchema)]
pub struct Summary {
    /// Number of values.
    pub count: usize,
    /// Arithmetic mean.
    pub mean: f64,
    /// Root mean square.
    pub rmse: f64,
    /// Median (mean of the two middle values for an even count).
    pub median: f64,
    /// Population standard deviation.
    pub std: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

/// The values of one metric: flat, or rows of `cols` for cross pairing.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricValues {
    values: Vec<f64>,
    cols: Option<usize>,
}

impl Serialize for MetricValues {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.cols {
            None => Column::of(&self.values).serialize(s),
            Some(cols) => Column::rows(&self.values, self.values.len() / cols.max(1)).serialize(s),
        }
    }
}

/// Metric name → value, in the order requested.
#[derive(Debug, Clone, PartialEq)]
pub struct ByMetric<T>(pub Vec<(Metric, T)>);

impl<T: Serialize> Serialize for ByMetric<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(self.0.iter().map(|(m, v)| (m.name(), v)))
    }
}

/// A distances response.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct DistancesResponse {
    /// Number of distances per metric (pairs compared).
    pub count: usize,
    /// `[len(a), len(b)]` for cross pairing.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Vec<usize>>, min_items = 2, max_items = 2)]
    pub shape: Option<[usize; 2]>,
    /// Per metric name: the values (flat for elementwise, rows for cross).
    #[schema(value_type = std::collections::BTreeMap<String, Vec<serde_json::Value>>)]
    pub distances: ByMetric<MetricValues>,
    /// Per metric name: summary statistics (with `"summary": true`).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<std::collections::BTreeMap<String, Summary>>)]
    pub summary: Option<ByMetric<Summary>>,
}

impl Counted for DistancesResponse {
    fn item_count(&self) -> usize {
        self.count
    }
}

/// Resolves the requested metrics (deduplicated, in request order; `"all"` in Huynh's order).
fn resolve_metrics(sel: Option<&MetricSelection>) -> Result<Vec<Metric>, ApiError> {
    let names: Vec<(String, String)> = match sel {
        None => return Ok(vec![Metric::Geodesic]),
        Some(MetricSelection::One(s)) => vec![(s.clone(), "/metrics".to_owned())],
        Some(MetricSelection::Many(v)) => v
            .iter()
            .enumerate()
            .map(|(i, s)| (s.clone(), format!("/metrics/{i}")))
            .collect(),
    };
    if names.is_empty() {
        return Err(ApiError::invalid(
            "/metrics",
            "at least one metric is needed",
        ));
    }
    let mut out = Vec::new();
    for (name, pointer) in names {
        let ms: Vec<Metric> = if name == "all" {
            Metric::ALL.to_vec()
        } else {
            vec![Metric::parse(&name).map_err(|e| ApiError::invalid(pointer, e.to_string()))?]
        };
        for m in ms {
            if !out.contains(&m) {
                out.push(m);
            }
        }
    }
    Ok(out)
}

/// Summary statistics of finite values (Neumaier-compensated sums, exact median by selection).
pub fn summarize(values: &[f64]) -> Summary {
    let n = values.len();
    if n == 0 {
        return Summary {
            count: 0,
            mean: 0.0,
            rmse: 0.0,
            median: 0.0,
            std: 0.0,
            min: 0.0,
            max: 0.0,
        };
    }
    let sum = |it: &mut dyn Iterator<Item = f64>| {
        let (mut s, mut c) = (0.0_f64, 0.0_f64);
        for x in it {
            let t = s + x;
            c += if s.abs() >= x.abs() {
                (s - t) + x
            } else {
                (x - t) + s
            };
            s = t;
        }
        s + c
    };
    let nf = n as f64;
    let mean = sum(&mut values.iter().copied()) / nf;
    let rmse = (sum(&mut values.iter().map(|x| x * x)) / nf).sqrt();
    let std = (sum(&mut values.iter().map(|x| (x - mean) * (x - mean))) / nf).sqrt();
    let (min, max) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        });
    let mut v = values.to_vec();
    let mid = n / 2;
    let (_, upper, _) = v.select_nth_unstable_by(mid, f64::total_cmp);
    let upper = *upper;
    let median = if n % 2 == 1 {
        upper
    } else {
        let lower = v
            .iter()
            .take(mid)
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        0.5 * (lower + upper)
    };
    Summary {
        count: n,
        mean,
        rmse,
        median,
        std,
        min,
        max,
    }
}

/// The Euler sequence Φ1 uses: `euler_sequence`, or the common sequence of two `euler` batches.
fn euler_sequence_for(req: &DistancesRequest) -> Result<EulerSequence, ApiError> {
    if req.euler_sequence.is_some() {
        return parse_sequence(req.euler_sequence.as_deref(), "/euler_sequence");
    }
    match (req.a.euler_sequence(), req.b.euler_sequence()) {
        (Some(x), Some(y)) if x == y => Ok(x),
        _ => Err(ApiError::invalid(
            "/euler_sequence",
            "the euler metric (Φ1) needs euler_sequence, unless both a and b are euler batches of one sequence",
        )),
    }
}

/// Computes the response of a distances request.
pub fn compute_distances(
    req: DistancesRequest,
    max_items: usize,
) -> Result<DistancesResponse, ApiError> {
    let metrics = resolve_metrics(req.metrics.as_ref())?;
    let sequence = if metrics.contains(&Metric::Euler) {
        Some(euler_sequence_for(&req)?)
    } else {
        None
    };
    let unit = AngleUnit::degrees(req.degrees);
    // Without Φ1, a quaternion batch goes to the kernels unchecked: they check it as they read
    // it, and only a batch found bad or out of range is checked (its errors named) and read
    // again.
    let components = if sequence.is_none() {
        unchecked_components
    } else {
        to_components
    };
    let qa = components(&req.a, "/a", unit, max_items)?;
    let qb = components(&req.b, "/b", unit, max_items)?;
    let (la, lb) = (qa.len(), qb.len());
    let (count, pair) = match req.pairing {
        Pairing::Elementwise => {
            if la == lb {
                (la, PairIndex::Same)
            } else if la == 1 {
                (lb, PairIndex::FirstOfA)
            } else if lb == 1 {
                (la, PairIndex::FirstOfB)
            } else {
                return Err(ApiError::invalid(
                    "/b",
                    format!(
                        "elementwise pairing needs equal lengths or one side of length 1: a has {la}, b has {lb} (use \"pairing\": \"cross\" for every a against every b)"
                    ),
                ));
            }
        }
        Pairing::Cross => {
            let n = la.saturating_mul(lb);
            if n > max_items {
                return Err(ApiError::invalid(
                    "/pairing",
                    format!(
                        "cross pairing of {la} × {lb} rotations gives {n} distances, more than the limit of {max_items}"
                    ),
                ));
            }
            (n, PairIndex::Cross(lb))
        }
    };
    let cols = match pair {
        PairIndex::Cross(lb) => Some(lb),
        _ => None,
    };
    let quat_metrics: Vec<Metric> = metrics
        .iter()
        .copied()
        .filter(|m| *m != Metric::Euler)
        .collect();
    let kernels = Kernels {
        metrics: &quat_metrics,
        pair,
        count,
        unit,
    };
    let (mut values, fine) = kernels.values(&qa, &qb, false);
    let (qa, qb) = if fine {
        (qa, qb)
    } else {
        // Some pair was not one the fast kernel takes: the batches are checked (their errors
        // named) and every pair computed by the robust kernels.
        let (qa, qb) = (
            to_components(&req.a, "/a", unit, max_items)?,
            to_components(&req.b, "/b", unit, max_items)?,
        );
        values = kernels.values(&qa, &qb, true).0;
        (qa, qb)
    };
    let (qa, qb): (&[Quat4], &[Quat4]) = (&qa, &qb);
    if let Some(seq) = sequence {
        let angles = |q: &[Quat4]| {
            map_chunked(q, |q, out| {
                let unit: Vec<UnitQuat> = q
                    .iter()
                    .map(|c| UnitQuat::from_wxyz(*c).unwrap_or(UnitQuat::IDENTITY))
                    .collect();
                seq.angles_into(&unit, out);
            })
        };
        let (ea, eb) = (angles(qa), angles(qb));
        let s = unit.per_radian();
        let v = fill_chunked(count, |k0, out: &mut [f64]| {
            pair.segments(&ea, &eb, k0, out, |a, b, out| {
                euler_distances_into(a, b, s, out)
            });
        });
        values.push((Metric::Euler, v));
    }
    // Answer in the order the metrics were asked for.
    values.sort_by_key(|(m, _)| metrics.iter().position(|x| x == m));
    let summary = req
        .summary
        .then(|| ByMetric(values.iter().map(|(m, v)| (*m, summarize(v))).collect()));
    Ok(DistancesResponse {
        count,
        shape: cols.map(|_| [la, lb]),
        distances: ByMetric(
            values
                .into_iter()
                .map(|(m, v)| (m, MetricValues { values: v, cols }))
                .collect(),
        ),
        summary,
    })
}

/// The quaternion metrics of a request, over all its pairs.
struct Kernels<'m> {
    metrics: &'m [Metric],
    pair: PairIndex,
    count: usize,
    unit: AngleUnit,
}

impl Kernels<'_> {
    /// Each metric's values (one kernel pass for one metric; one pass for the sine–cosine pairs
    /// and one per metric from them for several), by the fast kernels (and whether they took
    /// every pair) or by the robust ones.
    fn values(&self, qa: &[Quat4], qb: &[Quat4], robust: bool) -> (Vec<(Metric, Vec<f64>)>, bool) {
        let (pair, unit) = (self.pair, self.unit);
        let scale = |m: Metric| if m.is_angle() { unit.per_radian() } else { 1.0 };
        let not_fine = AtomicBool::new(false);
        let note = |fine: bool| {
            if !fine {
                not_fine.store(true, Ordering::Relaxed);
            }
        };
        let mut values = Vec::with_capacity(self.metrics.len());
        match self.metrics {
            [] => {}
            [m] => {
                let (m, s) = (*m, scale(*m));
                let v = fill_chunked(self.count, |k0, out: &mut [f64]| {
                    pair.segments(qa, qb, k0, out, |a, b, out| {
                        if robust {
                            metric_into_robust(m, a, b, s, out);
                        } else {
                            note(metric_into(m, a, b, s, out));
                        }
                    });
                });
                values.push((m, v));
            }
            many => {
                let c = fill_chunked(self.count, |k0, out: &mut [[f64; 2]]| {
                    pair.segments(qa, qb, k0, out, |a, b, out| {
                        if robust {
                            chords_into_robust(a, b, out);
                        } else {
                            note(chords_into(a, b, out));
                        }
                    });
                });
                for &m in many {
                    let s = scale(m);
                    let v = map_chunked(&c, |c, out: &mut [f64]| {
                        metric_from_chords_into(m, c, s, out)
                    });
                    values.push((m, v));
                }
            }
        }
        (values, !not_fine.into_inner())
    }
}

/// How output index k maps to an (a, b) pair.
#[derive(Debug, Clone, Copy)]
enum PairIndex {
    /// (k, k)
    Same,
    /// (0, k): a is broadcast
    FirstOfA,
    /// (k, 0): b is broadcast
    FirstOfB,
    /// (k / len b, k % len b)
    Cross(usize),
}

impl PairIndex {
    /// Calls `f(a, b, out)` on the runs of outputs k0 … k0 + len − 1 that share a pairing shape
    /// (one run, or one per row of a cross product).
    fn segments<'a, T, R>(
        self,
        qa: &'a [T],
        qb: &'a [T],
        k0: usize,
        out: &mut [R],
        mut f: impl FnMut(Side<'a, T>, Side<'a, T>, &mut [R]),
    ) {
        let n = out.len();
        let run = k0..k0 + n;
        match self {
            PairIndex::Same => {
                if let (Some(a), Some(b)) = (qa.get(run.clone()), qb.get(run)) {
                    f(Side::Each(a), Side::Each(b), out);
                }
            }
            PairIndex::FirstOfA => {
                if let (Some(a), Some(b)) = (qa.first(), qb.get(run)) {
                    f(Side::One(a), Side::Each(b), out);
                }
            }
            PairIndex::FirstOfB => {
                if let (Some(a), Some(b)) = (qa.get(run), qb.first()) {
                    f(Side::Each(a), Side::One(b), out);
                }
            }
            PairIndex::Cross(lb) => {
                let (mut k, mut rest) = (k0, out);
                while !rest.is_empty() && lb > 0 {
                    let (i, j) = (k / lb, k % lb);
                    let len = (lb - j).min(rest.len());
                    let (row, tail) = rest.split_at_mut(len);
                    if let (Some(a), Some(b)) = (qa.get(i), qb.get(j..j + len)) {
                        f(Side::One(a), Side::Each(b), row);
                    }
                    (k, rest) = (k + len, tail);
                }
            }
        }
    }
}

post_operations! {
    tag = "distances";

    path = "/v1/distances",
    request_body(content = DistancesRequest, description = "Two rotation batches and the metrics to compute",
        example = json!({"a": {"quaternions": [[1, 0, 0, 0]]}, "b": {"matrices": [[[1, 0, 0], [0, 0, -1], [0, 1, 0]]]}, "metrics": ["geodesic", "frobenius"], "summary": true})),
    responses(
        (status = 200, description = "The distances of every pair, per metric, and their summaries when asked", body = DistancesResponse)
    );
    /// Distances between two rotation batches (Huynh 2009, eqs 17–23).
    pub async fn distances(call: Call) -> Response {
        call.run_limited(DATA, decode, compute_distances).await
    }
}

/// The range of a metric.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct RangeDto {
    /// Smallest value.
    pub min: f64,
    /// Largest value (radians for angle-valued metrics).
    pub max: f64,
    /// As Huynh writes it.
    pub text: &'static str,
}

/// The catalog entry of a metric (Huynh 2009 §3–4, Table 1).
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct MetricInfoDto {
    /// Name in requests and responses.
    pub name: &'static str,
    /// Alias.
    pub alias: &'static str,
    /// Huynh's symbol.
    pub symbol: &'static str,
    /// Defining equation in Huynh 2009.
    pub equation: &'static str,
    /// Definition.
    pub formula: &'static str,
    /// Range.
    pub range: RangeDto,
    /// `radian` (degrees with `"degrees": true`) or `dimensionless`.
    pub unit: &'static str,
    /// Whether it satisfies the metric axioms on SO(3).
    pub metric_on_so3: bool,
    /// Whether it is left and right invariant.
    pub bi_invariant: bool,
    /// Names of the metrics it is boundedly equivalent to (itself included).
    pub boundedly_equivalent_to: Vec<&'static str>,
    /// Functional relation to Φ3 (eqs 31–34).
    pub relation_to_phi3: &'static str,
    /// Operation counts (Huynh Table 1).
    pub cost: Vec<&'static str>,
    /// Remarks.
    pub note: &'static str,
}

/// The metric catalog.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct MetricCatalog {
    /// The six metrics in Huynh's order.
    pub metrics: Vec<MetricInfoDto>,
}

/// The catalog as data.
pub fn catalog() -> MetricCatalog {
    MetricCatalog {
        metrics: Metric::ALL
            .into_iter()
            .map(|m| {
                let i = m.info();
                MetricInfoDto {
                    name: m.name(),
                    alias: m.alias(),
                    symbol: i.symbol,
                    equation: i.equation,
                    formula: i.formula,
                    range: RangeDto {
                        min: i.range_min,
                        max: i.range_max,
                        text: i.range_text,
                    },
                    unit: i.unit,
                    metric_on_so3: i.metric_on_so3,
                    bi_invariant: i.bi_invariant,
                    boundedly_equivalent_to: i
                        .boundedly_equivalent_to
                        .iter()
                        .map(|m| m.name())
                        .collect(),
                    relation_to_phi3: i.relation_to_phi3,
                    cost: i.cost.to_vec(),
                    note: i.note,
                }
            })
            .collect(),
    }
}

/// The catalog of Huynh's six metrics: equation, range, unit, bi-invariance, bounded
/// equivalence and cost (Table 1).
#[utoipa::path(
    get,
    path = "/v1/distances/metrics",
    tag = "distances",
    responses(
        (status = 200, description = "The six metrics and their properties", body = MetricCatalog),
        (status = 401, description = "A valid API key is required (only when keys are configured)", body = super::error::Problem, content_type = "application/problem+json"),
        (status = 503, description = "Shedding load; retry after the Retry-After seconds", body = super::error::Problem, content_type = "application/problem+json")
    )
)]
pub async fn metrics_catalog() -> Json<MetricCatalog> {
    Json(catalog())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_of_known_values() {
        let s = summarize(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(s.count, 4);
        assert_eq!(s.mean, 2.5);
        assert_eq!(s.median, 2.5);
        assert_eq!(s.min, 1.0);
        assert_eq!(s.max, 4.0);
        assert!((s.std - 1.25f64.sqrt()).abs() < 1e-15);
        assert!((s.rmse - 7.5f64.sqrt()).abs() < 1e-15);
        assert_eq!(summarize(&[3.0, 1.0, 2.0]).median, 2.0);
    }
}

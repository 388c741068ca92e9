//! `POST /v1/iso-error`: the geodesic error Φ6(R0, R1) over a grid of axis deviation × angle
//! difference (Huynh 2009 §5.1, Theorem 3, Fig. 2) as JSON with its contour lines, or as an SVG
//! contour plot, over [`crate::geometry::contour`] and [`crate::render::svg`].

use super::binary::{ArrayField, Slot, Slots};
use super::block::Block;
use super::error::{ApiError, Problem};
use super::operation::post_operations;
use super::pipeline::json::Decode;
use super::pipeline::{Call, Counted, Footprint, Format, Profile, Rendered, decode};
use super::wire::AngleUnit;
use crate::geometry::contour::{
    Axis, ContourLine, DEFAULT_STEPS, IsoErrorGrid, default_levels, iso_error_grid, validate_levels,
};
use crate::render::svg::iso_error_svg;
use axum::response::Response;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use utoipa::ToSchema;

/// JSON or the SVG plot; always off the async runtime, since the grid can hold 10⁶ values
/// whatever the body's length.
const PROFILE: Profile = Profile {
    offers: &[Format::Json, Format::Svg, Format::Npz],
    always_blocking: true,
    memory_per_body_byte: 2.0,
};

/// The SVG plot only (`POST /v1/iso-error/svg`), for clients that cannot negotiate.
const SVG_PROFILE: Profile = Profile {
    offers: &[Format::Svg],
    ..PROFILE
};

/// One sampled axis: `steps` equally spaced values from `min` to `max`, both included. Each
/// field left out takes the axis's default.
#[derive(Debug, Clone, Copy, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AxisRequest {
    /// First sample (radians, or degrees with `"degrees": true`).
    pub min: Option<f64>,
    /// Last sample, greater than `min`.
    pub max: Option<f64>,
    /// Number of samples, 2 to 1000 (default 181).
    #[schema(minimum = 2, maximum = 1000, example = 181)]
    pub steps: Option<usize>,
}

/// An iso-error request.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct IsoErrorRequest {
    /// θ0, the angle of the true rotation R0 = exp(θ0 [u]×) (radians, or degrees).
    #[schema(value_type = f64, required = true, example = 40)]
    pub theta0: Option<f64>,
    /// Every angle in the request and the response in degrees.
    #[serde(default)]
    pub degrees: bool,
    /// The axis deviation arccos(u·v) across (the columns of `values`), within 0–π (0–180°).
    /// Default 0 to π (0–180°), 181 steps.
    pub deviation: Option<AxisRequest>,
    /// The angle difference θ1 − θ0 up (the rows of `values`). Default −θ0 to π − θ0
    /// (θ1 from 0 to 180°), 181 steps.
    pub difference: Option<AxisRequest>,
    /// Contour levels (angles), at most 100. Default: 3 to 10 round levels (1, 2 or 5 × 10ᵏ
    /// degrees) strictly inside the range of the grid.
    #[schema(example = json!([10, 20, 30, 40, 60, 80]))]
    #[schema(value_type = Option<Vec<f64>>)]
    pub levels: Option<Block<f64>>,
}

impl Decode for IsoErrorRequest {
    type Lenient = Self;
}

impl Slots for IsoErrorRequest {
    fn slot(&mut self, place: &[&str]) -> Option<Slot<'_>> {
        let field: &mut dyn ArrayField = match place {
            ["theta0"] => &mut self.theta0,
            ["levels"] => &mut self.levels,
            _ => return None,
        };
        Some(Slot::Array(field))
    }
}

/// Bytes a grid value takes at most while in flight: the f64, its JSON text and its share of
/// the contour lines or the SVG paths.
const BYTES_PER_GRID_VALUE: usize = 64;

impl Footprint for IsoErrorRequest {
    /// The grid is steps × steps values whatever the body's length.
    fn extra_bytes(&self) -> usize {
        let steps = |a: &Option<AxisRequest>| a.and_then(|a| a.steps).unwrap_or(DEFAULT_STEPS);
        steps(&self.deviation)
            .saturating_mul(steps(&self.difference))
            .saturating_mul(BYTES_PER_GRID_VALUE)
    }
}

/// One contour polyline.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct ContourOut {
    /// The level (as given, or a default level), in the request's angle unit.
    pub level: f64,
    /// Points `[deviation, difference]` in the request's angle unit; a closed line does not
    /// repeat its first point.
    #[schema(value_type = Vec<Vec<f64>>)]
    pub points: Vec<[f64; 2]>,
    /// Whether the line is a loop (the last point joins the first).
    pub closed: bool,
}

/// An iso-error grid with its contour lines, every angle in the request's unit.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct IsoErrorResponse {
    /// The axis deviations, increasing (one per column of `values`).
    pub deviation: Vec<f64>,
    /// The angle differences θ1 − θ0, increasing (one per row of `values`).
    pub difference: Vec<f64>,
    /// Φ6(R0, R1) ∈ [0, π] (0–180°): `values[i][j]` at `difference[i]`, `deviation[j]`.
    pub values: Vec<Vec<f64>>,
    /// The contour levels used: as given, or the defaults.
    pub levels: Vec<f64>,
    /// The contour lines of `values` at `levels` (marching squares), level by level.
    pub contours: Vec<ContourOut>,
}

impl Counted for IsoErrorResponse {
    fn item_count(&self) -> usize {
        self.values.iter().map(Vec::len).sum()
    }
}

/// A request converted to radians and computed: the grid, its levels and contour lines.
struct Computed {
    theta0: f64,
    grid: IsoErrorGrid,
    /// The samples of the two axes in the request's unit.
    deviation: Vec<f64>,
    difference: Vec<f64>,
    /// The levels in the request's unit, as given or the defaults converted.
    levels: Vec<f64>,
    /// The same levels in radians.
    levels_rad: Vec<f64>,
    lines: Vec<ContourLine>,
}

/// Converts the request to radians, checks it and computes the grid and its contours.
fn compute(req: &IsoErrorRequest) -> Result<Computed, ApiError> {
    let unit = AngleUnit::degrees(req.degrees);
    let half_turn = if unit.is_degrees() { 180.0 } else { PI };
    let theta0_given = req.theta0.ok_or_else(|| {
        ApiError::invalid("/theta0", "theta0, the true rotation's angle, is required")
    })?;
    let theta0 = unit.to_radians(theta0_given);
    let dev = req.deviation.unwrap_or_default();
    let diff = req.difference.unwrap_or_default();
    let default_dev = Axis::default_deviation();
    let default_diff = Axis::default_difference(theta0);
    // Each axis in the request's unit (defaults converted) and in radians.
    let in_units = |given: AxisRequest, (min, max): (f64, f64)| Axis {
        min: given.min.unwrap_or(min),
        max: given.max.unwrap_or(max),
        steps: given.steps.unwrap_or(DEFAULT_STEPS),
    };
    let radians = |given: AxisRequest, default: Axis| Axis {
        min: given.min.map_or(default.min, |x| unit.to_radians(x)),
        max: given.max.map_or(default.max, |x| unit.to_radians(x)),
        steps: given.steps.unwrap_or(DEFAULT_STEPS),
    };
    // [Huynh09 Thm 3, §5.1]: Φ6 depends on the axes only through arccos(u·v).
    let grid = iso_error_grid(
        theta0,
        &radians(dev, default_dev),
        &radians(diff, default_diff),
    )
    .map_err(ApiError::from)?;
    // In radians the axes are the geometry's samples. In degrees they are computed from the
    // request's own bounds, so 0–180° in 181 steps reads 0, 1, …, 180 rather than carrying the
    // last-bit noise of a degree → radian → degree round trip (they differ from the samples
    // used by at most a few ulps).
    let (deviation, difference) = if req.degrees {
        (
            samples(&in_units(dev, (0.0, half_turn)), 0.0, half_turn),
            samples(
                &in_units(diff, (-theta0_given, half_turn - theta0_given)),
                f64::NEG_INFINITY,
                f64::INFINITY,
            ),
        )
    } else {
        (grid.deviation.clone(), grid.difference.clone())
    };
    let (levels, levels_rad) = match &req.levels {
        Some(given) => {
            let rad: Vec<f64> = given.iter().map(|l| unit.to_radians(*l)).collect();
            validate_levels(&rad).map_err(ApiError::from)?;
            (given.to_vec(), rad)
        }
        None => {
            let rad = default_levels(&grid);
            let shown = if unit.is_degrees() {
                rad.iter()
                    .map(|l| round_trip_tidy(unit.from_radians(*l)))
                    .collect()
            } else {
                rad.clone()
            };
            (shown, rad)
        }
    };
    let lines = grid.contour_lines(&levels_rad);
    Ok(Computed {
        theta0,
        grid,
        deviation,
        difference,
        levels,
        levels_rad,
        lines,
    })
}

/// The samples of an axis already checked by the geometry, `min + (max − min)·k / (steps − 1)`
/// with the last exactly `max`, clamped to `[lo, hi]`. The product is taken before the
/// division, so round bounds give round samples.
fn samples(axis: &Axis, lo: f64, hi: f64) -> Vec<f64> {
    let last = axis.steps.saturating_sub(1).max(1);
    let span = axis.max - axis.min;
    (0..axis.steps)
        .map(|k| {
            let x = if k == last {
                axis.max
            } else {
                axis.min + span * k as f64 / last as f64
            };
            x.clamp(lo, hi)
        })
        .collect()
}

/// Significant digits kept of a default level shown in degrees.
///
/// Default levels are multiples of a 1, 2 or 5 × 10ᵏ degree step, found in radians; turning one
/// back into degrees can leave noise in the last bit (60 → 60.00000000000001). Thirteen
/// significant digits drop that noise and keep any such step exact.
const LEVEL_DIGITS: usize = 13;

/// `x` rounded to [`LEVEL_DIGITS`] significant digits.
fn round_trip_tidy(x: f64) -> f64 {
    format!("{x:.prec$e}", prec = LEVEL_DIGITS - 1)
        .parse()
        .unwrap_or(x)
}

/// The JSON answer, every angle back in the request's unit.
fn json_response(c: Computed, unit: AngleUnit) -> IsoErrorResponse {
    let out = |x: f64| unit.from_radians(x);
    let contours = c
        .lines
        .into_iter()
        .map(|line| ContourOut {
            // Report the level as the request gave it, not its round trip through radians.
            level: c
                .levels_rad
                .iter()
                .position(|l| *l == line.level)
                .and_then(|i| c.levels.get(i).copied())
                .unwrap_or_else(|| out(line.level)),
            points: line.points.iter().map(|p| [out(p[0]), out(p[1])]).collect(),
            closed: line.closed,
        })
        .collect();
    IsoErrorResponse {
        deviation: c.deviation,
        difference: c.difference,
        values: c
            .grid
            .values
            .into_iter()
            .map(|row| row.into_iter().map(out).collect())
            .collect(),
        levels: c.levels,
        contours,
    }
}

/// Computes an iso-error request in the representation `format` (JSON or SVG).
///
/// # Errors
/// 422 when `theta0` is missing, or for the geometry's checks (steps outside 2–1000, an empty
/// or too narrow range, a deviation outside 0–π, too many levels), each with its pointer.
pub fn compute_iso_error(
    req: IsoErrorRequest,
    format: Format,
) -> Result<Rendered<IsoErrorResponse>, ApiError> {
    let computed = compute(&req)?;
    if format == Format::Svg {
        let svg = iso_error_svg(
            &computed.grid,
            &computed.lines,
            computed.theta0,
            req.degrees,
        );
        let items = computed.grid.values.iter().map(Vec::len).sum();
        return Ok(Rendered::Svg { svg, items });
    }
    Ok(Rendered::Data(json_response(
        computed,
        AngleUnit::degrees(req.degrees),
    )))
}

post_operations! {
    tag = "iso-error";

    path = "/v1/iso-error",
    request_body(content = IsoErrorRequest, description = "θ0, the two axes and the contour levels",
        example = json!({"theta0": 40, "degrees": true,
            "deviation": {"min": 0, "max": 180, "steps": 181},
            "difference": {"min": -40, "max": 140, "steps": 181},
            "levels": [10, 20, 30, 40, 60, 80]})),
    json_or_svg("The grid and its contours (JSON), or their contour plot (SVG), as `Accept` asks", IsoErrorResponse);
    /// The geodesic error Φ6(R0, R1) between R0 = exp(θ0 [u]×) and R1 = exp(θ1 [v]×) over a grid of
    /// axis deviation arccos(u·v) × angle difference θ1 − θ0 (Huynh 2009 §5.1, Theorem 3).
    ///
    /// The representation follows the `Accept` header: `application/json` (also for `*/*` or no
    /// `Accept`) gives the grid, the levels and the contour lines; `image/svg+xml` gives a contour
    /// plot in the manner of Huynh's Fig. 2 (axes labelled, the θ1 = 0 line marked), with default
    /// levels when none are given. Errors are `application/problem+json` whatever `Accept` says.
    pub async fn iso_error(call: Call) -> Response {
        call.run(PROFILE, decode, |req, ctx| compute_iso_error(req, ctx.format)).await
    }

    path = "/v1/iso-error/svg",
    request_body(content = IsoErrorRequest, description = "θ0, the two axes and the contour levels",
        example = json!({"theta0": 40, "degrees": true, "levels": [10, 20, 30, 40, 60, 80]})),
    responses(
        (status = 200, description = "The contour plot of the grid (SVG), axes labelled as in Huynh's Fig. 2", content(
            (String = "image/svg+xml")
        )),
        (status = 406, description = "`Accept` does not allow image/svg+xml", body = Problem, content_type = "application/problem+json")
    );
    /// The contour plot of [`iso_error`] as `image/svg+xml` whatever `Accept` prefers (an `Accept`
    /// that excludes SVG is a 406): the same request and the same picture as `POST /v1/iso-error`
    /// with `Accept: image/svg+xml`, for generated clients, which read one media type per answer.
    pub async fn iso_error_plot(call: Call) -> Response {
        call.run(SVG_PROFILE, decode, |req, _| compute_iso_error(req, Format::Svg)).await
    }
}

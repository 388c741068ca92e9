//! `POST /v1/trajectories/ape` and `POST /v1/trajectories/rpe`: the absolute and relative pose
//! errors of an estimated trajectory against a reference as evo computes them (evo 1.38.1
//! `core.sync`, `core.trajectory`, `core.metrics`), over [`crate::geometry::trajectory`], as
//! JSON or as an `evo_ape --plot` style SVG figure ([`crate::render::series`]).
//!
//! ```text
//! APE   Eᵢ  = Pᵢ⁻¹ P′ᵢ                    over the associated poses, P′ aligned
//! RPE   Eᵢⱼ = (Pᵢ⁻¹ Pⱼ)⁻¹ (P′ᵢ⁻¹ P′ⱼ)      over the pairs chosen on the aligned estimate
//! ```

pub mod request;
pub mod response;

pub use request::{
    AlignmentMethod, ApeRequest, AssociationRequest, DeltaUnit, RpeRequest, TrajectoryFormat,
    TrajectoryInput,
};
pub use response::{
    AlignmentOut, AnswerParts, ApeResponse, AssociationOut, RpeResponse, StatisticsOut,
};

use super::error::ApiError;
use super::operation::post_operations;
use super::pipeline::{Call, Context, Format, Profile, Rendered, decode};
use super::wire::AngleUnit;
use crate::geometry::trajectory::{
    self as geometry, ApeOptions, Evaluation, RpeOptions, evaluate_ape, evaluate_rpe,
};
use axum::response::Response;
use request::{Common, options, relations, to_trajectory};
use response::{maps, named, plot};

/// JSON or the plot. Bytes held per body byte: the body, the decoded text or arrays (~1 each),
/// and the parsed and associated poses (64 bytes a pose each, against ~70 bytes of TUM text or
/// ~120 of JSON arrays a pose: ~2); the series of the answer are the request's `Footprint`.
const PROFILE: Profile = Profile {
    offers: &[Format::Json, Format::Svg, Format::Npz],
    always_blocking: false,
    memory_per_body_byte: 4.0,
};

/// The two trajectories, the relations by name and the shared options of a request.
struct Prepared {
    reference: geometry::Trajectory,
    estimate: geometry::Trajectory,
    names: Vec<(String, geometry::ErrorRelation)>,
    unit: AngleUnit,
    alignment: &'static str,
    association: geometry::AssociationOptions,
    alignment_options: geometry::AlignmentOptions,
    euler: Option<crate::geometry::euler::EulerSequence>,
}

fn prepare(c: Common, max_items: usize) -> Result<Prepared, ApiError> {
    let unit = AngleUnit::degrees(c.degrees);
    let (association, alignment_options, euler) = options(&c)?;
    let names = relations(c.errors)?;
    let reference = to_trajectory(c.reference, "/reference", unit, max_items)?;
    let estimate = to_trajectory(c.estimate, "/estimate", unit, max_items)?;
    Ok(Prepared {
        reference,
        estimate,
        names,
        unit,
        alignment: alignment_options.method.name(),
        association,
        alignment_options,
        euler,
    })
}

impl Prepared {
    /// The options of [`evaluate_ape`]; RPE's are these and the pair selection.
    fn ape_options(&self) -> ApeOptions {
        ApeOptions {
            association: self.association,
            alignment: self.alignment_options,
            errors: self.names.iter().map(|(_, r)| *r).collect(),
            euler_sequence: self.euler,
        }
    }

    /// The answer of either endpoint from its evaluation: the figure of the first series
    /// (`kind` is `"APE"` or `"RPE"`) for SVG, else `json` of the answer's shared parts.
    fn answer<T>(
        &self,
        kind: &str,
        format: Format,
        evaluation: Evaluation,
        json: impl FnOnce(AnswerParts) -> T,
    ) -> Result<Rendered<T>, ApiError> {
        let series = named(&self.names, evaluation.errors, self.unit.per_radian());
        if format == Format::Svg {
            let first = series.first().ok_or_else(|| {
                ApiError::invalid("/errors", "at least one error relation is needed")
            })?;
            let svg = plot(
                kind,
                self.alignment,
                first,
                evaluation.timestamps.as_deref(),
                self.unit.is_degrees(),
            );
            return Ok(Rendered::Svg {
                svg,
                items: first.values.len(),
            });
        }
        let (errors, statistics) = maps(series);
        Ok(Rendered::Data(json(AnswerParts {
            timestamps: evaluation.timestamps,
            errors,
            statistics,
            alignment: evaluation.alignment.as_ref().map(Into::into),
            association: evaluation.association.into(),
        })))
    }
}

/// Computes an APE request in the negotiated format.
///
/// # Errors
/// 422 with the pointer of the bad element: a missing trajectory, arrays and text together, a
/// bad line of a file (`/estimate/text`, line and column in the message), an unknown relation
/// (`/errors/1`), `euler` without `euler_sequence`, options out of range, no timestamps in
/// common (`/association`), a degenerate alignment (`/alignment`).
pub fn solve_ape(req: ApeRequest, ctx: &Context) -> Result<Rendered<ApeResponse>, ApiError> {
    let p = prepare(req.into(), ctx.max_items())?;
    let r = evaluate_ape(&p.reference, &p.estimate, &p.ape_options())?;
    let count = r.association.matched;
    p.answer("APE", ctx.format, r, |parts| ApeResponse::new(count, parts))
}

/// Computes an RPE request in the negotiated format.
///
/// # Errors
/// As [`solve_ape`], and `/delta` or `/tolerance` out of range for the unit, no pair (`/delta`).
pub fn solve_rpe(req: RpeRequest, ctx: &Context) -> Result<Rendered<RpeResponse>, ApiError> {
    let (common, pairs) = req.split();
    let p = prepare(common, ctx.max_items())?;
    let options = RpeOptions {
        ape: p.ape_options(),
        pairs,
    };
    let r = evaluate_rpe(&p.reference, &p.estimate, &options)?;
    let (evaluation, pairs) = (r.evaluation, r.pairs);
    // The pairs go into the JSON answer only: an SVG answer never converts them.
    p.answer("RPE", ctx.format, evaluation, move |parts| {
        let pairs: Vec<[usize; 2]> = pairs.into_iter().map(|(i, j)| [i, j]).collect();
        RpeResponse::new(pairs.len(), parts, pairs)
    })
}

post_operations! {
    tag = "trajectories";

    path = "/v1/trajectories/ape",
    request_body(content = ApeRequest, description = "The two trajectories, the association, the alignment and the error relations",
        example = json!({
            "reference": {"format": "tum", "text": "0.0 0 0 0 0 0 0 1\n1.0 1 0 0 0 0 0 1\n2.0 1 1 0 0 0 0 1\n"},
            "estimate": {"timestamps": [0.0, 1.0, 2.0], "positions": [[0, 0, 0], [1.1, 0, 0], [1, 0.9, 0]],
                "orientations": {"quaternions": [[1, 0, 0, 0], [1, 0, 0, 0.01], [1, 0, 0, 0.02]]}},
            "alignment": "se3", "errors": ["translation", "geodesic"], "degrees": true})),
    json_or_svg("The errors and their statistics (JSON), or the plot of the first error (SVG), as `Accept` asks", ApeResponse);
    /// The absolute pose error of an estimated trajectory against a reference, as evo's
    /// `evo_ape` computes it: association by timestamps, an optional alignment (Umeyama se3/sim3,
    /// scale, origin; optionally weighted by the orientations), then Eᵢ = Pᵢ⁻¹ P′ᵢ with the
    /// translation, full and any Huynh metric of the rotation part, and their statistics.
    ///
    /// Trajectories come as arrays or as a TUM, KITTI or EuRoC file's text. `Accept:
    /// image/svg+xml` answers the figure of `evo_ape --plot`: the first error over time with its
    /// rmse, median, mean and the band mean ± std. Errors are `application/problem+json`.
    pub async fn ape(call: Call) -> Response {
        call.run(PROFILE, decode, solve_ape).await
    }

    path = "/v1/trajectories/rpe",
    request_body(content = RpeRequest, description = "The two trajectories, the options of APE and the pair selection",
        example = json!({
            "reference": {"format": "tum", "text": "0.0 0 0 0 0 0 0 1\n1.0 1 0 0 0 0 0 1\n2.0 1 1 0 0 0 0 1\n"},
            "estimate": {"format": "tum", "text": "0.0 0 0 0 0 0 0 1\n1.0 1.1 0 0 0 0 0.01 1\n2.0 1 0.9 0 0 0 0.02 1\n"},
            "errors": ["translation", "geodesic"], "delta": 1, "delta_unit": "frames"})),
    json_or_svg("The errors over the pairs and their statistics (JSON), or the plot of the first error (SVG), as `Accept` asks", RpeResponse);
    /// The relative pose error of an estimated trajectory against a reference, as evo's
    /// `evo_rpe` computes it: pairs (i, j) chosen on the aligned estimate by frames, path length
    /// or rotation angle (consecutive, or all pairs), then Eᵢⱼ = (Pᵢ⁻¹ Pⱼ)⁻¹ (P′ᵢ⁻¹ P′ⱼ).
    ///
    /// As APE otherwise; the answer adds the pairs, and its timestamps are those of each pair's
    /// first pose. `Accept: image/svg+xml` answers the `evo_rpe --plot` figure.
    pub async fn rpe(call: Call) -> Response {
        call.run(PROFILE, decode, solve_rpe).await
    }
}

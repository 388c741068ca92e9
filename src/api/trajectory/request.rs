//! The wire form of the trajectory requests (api.md "Trajectories — evo's APE and RPE") and
//! their conversion into the geometry's [`Trajectory`] and options, with a JSON pointer for
//! every bad element.
//!
//! The types are plain serde structs and enums (no untagged or flattened parts), so the
//! multipart decoder can fill the same structs: a file part `reference` arrives at
//! `/reference` as `{"text", "filename"}`. "Exactly one of arrays or text" is checked here.

use crate::api::batch::{RotationBatch, parse_sequence, to_rotations};
use crate::api::binary::{FileField, Slot, Slots};
use crate::api::block::Block;
use crate::api::error::ApiError;
use crate::api::pipeline::json::Decode;
use crate::api::pipeline::{Footprint, rebase};
use crate::api::wire::{AngleUnit, Vec3, present_fields, wire_enum};
use crate::geometry::euler::EulerSequence;
pub use crate::geometry::trajectory::{AlignmentMethod, DeltaUnit, TrajectoryFormat};
use crate::geometry::trajectory::{
    AlignmentOptions, AssociationOptions, ErrorRelation, PairOptions, Trajectory, detect_format,
    parse_trajectory,
};
use nalgebra::Vector3;
use serde::Deserialize;
use utoipa::ToSchema;

wire_enum!(TrajectoryFormat, "A trajectory text format.");
wire_enum!(
    AlignmentMethod,
    "How the estimate is aligned to the reference before the errors are computed."
);
wire_enum!(DeltaUnit, "The unit of RPE's `delta`.");

/// A trajectory: arrays (`positions`, `orientations`, optional `timestamps`) or a file's
/// `text` (with optional `format` and `filename`), not both.
#[derive(Debug, Clone, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TrajectoryInput {
    /// Timestamps in seconds, one per pose, never decreasing. Without timestamps on both
    /// trajectories the poses pair by index.
    #[schema(value_type = Option<Vec<f64>>)]
    pub timestamps: Option<Block<f64>>,
    /// Positions t `[x, y, z]` (the body origin in the world frame), one per pose.
    #[schema(value_type = Option<Vec<crate::api::schema::Vector3>>)]
    pub positions: Option<Block<Vec3>>,
    /// Orientations R (body axes in the world frame), one per position, as a rotation batch.
    pub orientations: Option<RotationBatch>,
    /// The format of `text`. Default: `.csv` in `filename` → euroc, else by the fields of the
    /// first data line (8 → tum, 12 → kitti).
    pub format: Option<TrajectoryFormat>,
    /// A trajectory file's contents (TUM, KITTI or EuRoC).
    pub text: Option<String>,
    /// The file's name (multipart file parts fill it in), used for the format's default.
    #[schema(example = "groundtruth.txt")]
    pub filename: Option<String>,
}

impl Slots for TrajectoryInput {
    fn slot(&mut self, place: &[&str]) -> Option<Slot<'_>> {
        match place {
            [] => Some(Slot::File(self)),
            ["timestamps"] => Some(Slot::Array(&mut self.timestamps)),
            ["positions"] => Some(Slot::Array(&mut self.positions)),
            ["orientations", rest @ ..] => self
                .orientations
                .get_or_insert_with(Default::default)
                .slot(rest),
            _ => None,
        }
    }
}

impl FileField for TrajectoryInput {
    fn given(&self) -> Option<&'static str> {
        if self.text.is_some() {
            Some("text")
        } else if self.filename.is_some() {
            Some("filename")
        } else {
            None
        }
    }

    fn fill(&mut self, text: String, filename: Option<String>) {
        self.text = Some(text);
        self.filename = filename;
    }
}

/// The timestamp association (evo's `associate_trajectories`).
#[derive(Debug, Clone, Copy, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AssociationRequest {
    /// Largest |Δt| of a matched pair, seconds (default 0.01).
    #[schema(example = 0.01)]
    pub max_difference: Option<f64>,
    /// Added to the estimate's stamps before matching, seconds (default 0).
    pub offset: Option<f64>,
}

/// Declares the two requests from one list of the fields they share (in their order on the
/// wire, before RPE's own), each with its attributes, and where the endpoints describe a field
/// differently, APE's description and RPE's; and [`Common`], the shared fields taken out of
/// either request.
macro_rules! trajectory_requests {
    (
        $(#[$ape_meta:meta])* $ape:ident,
        $(#[$rpe_meta:meta])* $rpe:ident { $($rpe_own:tt)* }
        shared {
            $(
                $(#[$meta:meta])*
                $field:ident: $ty:ty
                $(=> ape { $(#[$ape_doc:meta])* } rpe { $(#[$rpe_doc:meta])* })?,
            )*
        }
    ) => {
        trajectory_requests!(@request [$($field)*] $(#[$ape_meta])* $ape {
            $($(#[$meta])* $($(#[$ape_doc])*)? pub $field: $ty,)*
        });
        trajectory_requests!(@request [$($field)*] $(#[$rpe_meta])* $rpe {
            $($(#[$meta])* $($(#[$rpe_doc])*)? pub $field: $ty,)*
            $($rpe_own)*
        });

        /// The options both endpoints share, taken out of either request.
        #[derive(Debug, Default)]
        pub struct Common {
            $(pub $field: $ty,)*
        }
    };
    (@request [$($field:ident)*] $(#[$meta:meta])* $name:ident { $($body:tt)* }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Default, Deserialize, ToSchema)]
        #[serde(deny_unknown_fields)]
        pub struct $name { $($body)* }

        impl Decode for $name {
            type Lenient = Self;
        }

        impl Slots for $name {
            fn slot(&mut self, place: &[&str]) -> Option<Slot<'_>> {
                match place {
                    ["reference", rest @ ..] => {
                        self.reference.get_or_insert_with(Default::default).slot(rest)
                    }
                    ["estimate", rest @ ..] => {
                        self.estimate.get_or_insert_with(Default::default).slot(rest)
                    }
                    _ => None,
                }
            }
        }

        impl From<$name> for Common {
            fn from(r: $name) -> Self {
                Self { $($field: r.$field,)* }
            }
        }

        // RPE's as APE's: `all_pairs` can give more pairs than poses, but the pairs at one δ of
        // a trajectory are at most a few per pose.
        impl Footprint for $name {
            fn extra_bytes(&self) -> usize {
                series_bytes(
                    self.reference.as_ref(),
                    self.estimate.as_ref(),
                    self.errors.as_ref(),
                )
            }
        }
    };
}

trajectory_requests! {
    /// An APE request: the absolute pose error of `estimate` against `reference`.
    ApeRequest,
    /// An RPE request: the relative pose error of `estimate` against `reference` over pose pairs.
    RpeRequest {
        /// δ between the poses of a pair, in `delta_unit` (default 1).
        #[schema(example = 1)]
        pub delta: Option<f64>,
        /// `frames` (default), `meters`, `radians` or `degrees`.
        #[serde(default)]
        pub delta_unit: DeltaUnit,
        /// All pairs at distance δ (within `tolerance`) instead of consecutive ones.
        #[serde(default)]
        pub all_pairs: bool,
        /// Tolerance on δ for all pairs by meters or angle, in `delta_unit` (default 0).
        pub tolerance: Option<f64>,
    }
    shared {
        /// The reference (ground truth), P.
        #[schema(required = true)]
        reference: Option<TrajectoryInput>,
        /// The estimate, P′.
        #[schema(required = true)]
        estimate: Option<TrajectoryInput>,
        /// Timestamp association.
        association: Option<AssociationRequest>,
        /// The alignment of the estimate (default `none`).
        #[serde(default)]
        alignment: AlignmentMethod,
        align_poses: Option<usize> => ape {
            /// Fit the alignment on the first n associated poses only (evo's `--n_to_align`; default
            /// all). At least 1.
        } rpe {
            /// Fit the alignment on the first n associated poses only (default all). At least 1.
        },
        orientation_weight: Option<f64> => ape {
            /// w ≥ 0: with w > 0, `se3`/`sim3` minimise Σ‖pᵢ − (s R p′ᵢ + t)‖² + w Σ‖Rᵢ − R R′ᵢ‖²_F
            /// (Kanatani's Problem 2 with the orientations added to K). Default 0, evo's result.
        } rpe {
            /// w ≥ 0 of the orientation term of the alignment (see APE). Default 0.
        },
        #[schema(example = json!(["translation", "geodesic"]))]
        errors: Option<Vec<String>> => ape {
            /// Pose relations: `translation`, `full` (‖E − I₄‖_F), or a Huynh metric name or alias
            /// (`geodesic` = evo's angle, `frobenius` = evo's rotation part, `euler` needs
            /// `euler_sequence`). Default `["translation"]`; values come back under these names.
        } rpe {
            /// Pose relations of Eᵢⱼ, as for APE. Default `["translation"]`.
        },
        #[serde(default)]
        degrees: bool => ape {
            /// Angle-valued errors (and any angle of an orientation batch) in degrees.
        } rpe {
            /// Angle-valued errors (and any angle of an orientation batch) in degrees; `delta` and
            /// `tolerance` follow `delta_unit` instead.
        },
        euler_sequence: Option<String> => ape {
            /// The Euler sequence of the `euler` relation (e.g. `"ZYX"`).
        } rpe {
            /// The Euler sequence of the `euler` relation.
        },
    }
}

impl RpeRequest {
    /// The shared options and the pair selection.
    pub fn split(self) -> (Common, PairOptions) {
        let defaults = PairOptions::default();
        let pairs = PairOptions {
            delta: self.delta.unwrap_or(defaults.delta),
            unit: self.delta_unit,
            all_pairs: self.all_pairs,
            tolerance: self.tolerance.unwrap_or(defaults.tolerance),
        };
        (self.into(), pairs)
    }
}

/// Bytes an error value takes at most while in flight: the f64 and its JSON text.
const BYTES_PER_VALUE: usize = 8 + 26;

/// An upper bound on the poses of a trajectory input, without parsing it: the positions, or the
/// lines of the text (the reservation precedes the parse, so the lines are counted, with
/// memchr: a byte-by-byte count was a tenth of a fr2/desk APE request).
fn pose_bound(t: Option<&TrajectoryInput>) -> usize {
    t.map_or(0, |t| {
        t.positions.as_ref().map_or(0, |p| p.len()).max(
            t.text
                .as_ref()
                .map_or(0, |s| memchr::memchr_iter(b'\n', s.as_bytes()).count() + 1),
        )
    })
}

/// The series of the answer grow with poses × relations, beyond what the body's length
/// accounts for (one per relation, plus the timestamps and the pairs).
fn series_bytes(
    reference: Option<&TrajectoryInput>,
    estimate: Option<&TrajectoryInput>,
    errors: Option<&Vec<String>>,
) -> usize {
    let poses = pose_bound(reference).max(pose_bound(estimate));
    let series = errors.map_or(1, Vec::len) + 2;
    poses.saturating_mul(series).saturating_mul(BYTES_PER_VALUE)
}

/// A trajectory from its wire form at `at` (`/reference`, `/estimate`).
///
/// # Errors
/// 422 naming the trajectory when it is missing or has both arrays and text, naming the text
/// (`/reference/text`, with the line and column in the message) when the file cannot be read,
/// naming the element for bad arrays (`/estimate/positions`, `/estimate/orientations/quaternions/3`,
/// `/estimate/timestamps/7`).
pub fn to_trajectory(
    input: Option<TrajectoryInput>,
    at: &str,
    unit: AngleUnit,
    max_items: usize,
) -> Result<Trajectory, ApiError> {
    let Some(t) = input else {
        return Err(ApiError::invalid(
            at,
            "a trajectory is required: {\"positions\", \"orientations\"[, \"timestamps\"]} or \
             {\"text\"[, \"format\", \"filename\"]}",
        ));
    };
    let arrays = present_fields!(t; timestamps, positions, orientations);
    if let Some(text) = &t.text {
        if let Some(first) = arrays.first() {
            return Err(ApiError::invalid(
                format!("{at}/{first}"),
                "a trajectory is either arrays or a file's text, not both",
            ));
        }
        let parsed = detect_format(t.format, t.filename.as_deref(), text)
            .and_then(|format| parse_trajectory(text, format));
        return parsed.map_err(|e| rebase(e.into(), at));
    }
    if let Some(extra) = present_fields!(t; format, filename).first() {
        return Err(ApiError::invalid(
            format!("{at}/{extra}"),
            format!("{extra} applies to a trajectory given as text only"),
        ));
    }
    let Some(positions) = t.positions else {
        return Err(ApiError::invalid(
            format!("{at}/positions"),
            "positions are required (or the trajectory as text)",
        ));
    };
    if positions.len() > max_items {
        return Err(ApiError::invalid(
            format!("{at}/positions"),
            format!(
                "{} poses exceed the limit of {max_items} per trajectory",
                positions.len()
            ),
        ));
    }
    let Some(batch) = t.orientations else {
        return Err(ApiError::invalid(
            format!("{at}/orientations"),
            "orientations are required with positions, one per position",
        ));
    };
    let orientations = to_rotations(&batch, &format!("{at}/orientations"), unit, max_items)?;
    let positions = positions.iter().copied().map(Vector3::from).collect();
    Trajectory::new(t.timestamps.map(Block::into_vec), positions, orientations)
        .map_err(|e| rebase(e.into(), at))
}

/// The relations of `errors` with the names the request used (default `translation`).
///
/// # Errors
/// 422 at `/errors/i` for a name that is neither `translation`, `full` nor a metric.
pub fn relations(errors: Option<Vec<String>>) -> Result<Vec<(String, ErrorRelation)>, ApiError> {
    let Some(names) = errors else {
        return Ok(vec![(
            ErrorRelation::Translation.name().to_owned(),
            ErrorRelation::Translation,
        )]);
    };
    names
        .into_iter()
        .enumerate()
        .map(|(i, name)| match ErrorRelation::parse(&name) {
            Ok(r) => Ok((name, r)),
            Err(_) => Err(ApiError::invalid(
                format!("/errors/{i}"),
                format!(
                    "unknown error relation {name:?}: expected translation, full, or a metric \
                     (euler, quaternion_difference, quaternion_angle, quaternion_inner, \
                     frobenius, geodesic, or their aliases phi1…phi6)"
                ),
            )),
        })
        .collect()
}

/// The geometry's options from the request's, unchecked (the geometry checks the ranges).
pub fn options(
    c: &Common,
) -> Result<(AssociationOptions, AlignmentOptions, Option<EulerSequence>), ApiError> {
    let defaults = AssociationOptions::default();
    let a = c.association.unwrap_or_default();
    let association = AssociationOptions {
        max_difference: a.max_difference.unwrap_or(defaults.max_difference),
        offset: a.offset.unwrap_or(defaults.offset),
    };
    let alignment = AlignmentOptions {
        method: c.alignment,
        align_poses: c.align_poses,
        orientation_weight: c.orientation_weight.unwrap_or(0.0),
    };
    let euler = c
        .euler_sequence
        .as_deref()
        .map(|s| parse_sequence(Some(s), "/euler_sequence"))
        .transpose()?;
    Ok((association, alignment, euler))
}

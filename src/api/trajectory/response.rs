//! The answers of the trajectory endpoints: the error series under the names the request
//! used, their statistics, the alignment, the association summary (and RPE's pairs), and the
//! `evo_ape --plot` style figure of the first series.

use crate::api::pipeline::Counted;
use crate::api::wire::{Rotation, Vec3, components};
use crate::geometry::trajectory::{
    Alignment, AssociationSummary, ErrorRelation, ErrorSeries, Statistics,
};
use crate::render::series::{SeriesPlot, SeriesStatistics, error_series_svg};
use serde::ser::SerializeStruct;
use serde::{Serialize, Serializer};
use utoipa::openapi::RefOr;
use utoipa::openapi::schema::{KnownFormat, ObjectBuilder, Schema, SchemaFormat, Type};
use utoipa::{PartialSchema, ToSchema};

/// rmse, mean, median, std (population), min, max and sse of one error series (numpy's
/// definitions, as evo's `get_all_statistics`): the geometry's [`Statistics`], written and
/// described field by field from [`STATISTICS_FIELDS`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StatisticsOut(pub Statistics);

/// The fields of [`StatisticsOut`] in their order on the wire: name, description, value.
type StatisticsField = (&'static str, &'static str, fn(&Statistics) -> f64);
const STATISTICS_FIELDS: [StatisticsField; 7] = [
    ("rmse", "√(sse / n).", |s| s.rmse),
    ("mean", "Mean.", |s| s.mean),
    (
        "median",
        "Median (mean of the two middle values for an even count).",
        |s| s.median,
    ),
    ("std", "Population standard deviation.", |s| s.std),
    ("min", "Smallest value.", |s| s.min),
    ("max", "Largest value.", |s| s.max),
    ("sse", "Sum of squares.", |s| s.sse),
];

impl From<Statistics> for StatisticsOut {
    fn from(s: Statistics) -> Self {
        Self(s)
    }
}

impl Serialize for StatisticsOut {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut out = s.serialize_struct("StatisticsOut", STATISTICS_FIELDS.len())?;
        for (name, _, value) in STATISTICS_FIELDS {
            out.serialize_field(name, &value(&self.0))?;
        }
        out.end()
    }
}

impl PartialSchema for StatisticsOut {
    fn schema() -> RefOr<Schema> {
        let mut object = ObjectBuilder::new()
            .schema_type(Type::Object)
            .description(Some(
                "rmse, mean, median, std (population), min, max and sse of one error series \
             (numpy's\ndefinitions, as evo's `get_all_statistics`).",
            ));
        for (name, description, _) in STATISTICS_FIELDS {
            let number = ObjectBuilder::new()
                .schema_type(Type::Number)
                .format(Some(SchemaFormat::KnownFormat(KnownFormat::Double)))
                .description(Some(description));
            object = object.property(name, number).required(name);
        }
        RefOr::T(Schema::Object(object.build()))
    }
}

impl ToSchema for StatisticsOut {}

/// The similarity applied to the estimate: positions p′ ↦ R (s p′) + t, orientations
/// R′ ↦ R R′.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, ToSchema)]
pub struct AlignmentOut {
    /// R.
    pub rotation: Rotation,
    /// t.
    #[schema(value_type = crate::api::schema::Vector3)]
    #[serde(serialize_with = "crate::api::binary::as_fixed")]
    pub translation: Vec3,
    /// s (1 for `se3` and `origin`).
    pub scale: f64,
}

impl From<&Alignment> for AlignmentOut {
    fn from(a: &Alignment) -> Self {
        Self {
            rotation: Rotation::of_quat(&a.rotation),
            translation: components(&a.translation),
            scale: a.scale,
        }
    }
}

/// How many poses were matched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, ToSchema)]
pub struct AssociationOut {
    /// Matched pose pairs.
    pub matched: usize,
    /// Poses of the reference.
    pub reference_poses: usize,
    /// Poses of the estimate.
    pub estimate_poses: usize,
}

impl From<AssociationSummary> for AssociationOut {
    fn from(a: AssociationSummary) -> Self {
        Self {
            matched: a.matched,
            reference_poses: a.reference_poses,
            estimate_poses: a.estimate_poses,
        }
    }
}

/// Relation name (as the request spelled it) → value, in the request's order.
#[derive(Debug, Clone, PartialEq)]
pub struct ByName<T>(pub Vec<(String, T)>);

impl<T: Serialize> Serialize for ByName<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(self.0.iter().map(|(name, v)| (name.as_str(), v)))
    }
}

/// Series by name, each one [`crate::api::binary::Column`] (one NPZ member in one copy).
fn columns_by_name<S: Serializer>(series: &ByName<Vec<f64>>, s: S) -> Result<S::Ok, S::Error> {
    s.collect_map(
        series
            .0
            .iter()
            .map(|(name, v)| (name.as_str(), crate::api::binary::Column::of(v))),
    )
}

/// The parts of an answer both endpoints share, from the evaluation.
pub struct AnswerParts {
    /// The stamps of the values, if any.
    pub timestamps: Option<Vec<f64>>,
    /// The values of each series.
    pub errors: ByName<Vec<f64>>,
    /// Their statistics.
    pub statistics: ByName<StatisticsOut>,
    /// The alignment applied to the estimate.
    pub alignment: Option<AlignmentOut>,
    /// The pose counts.
    pub association: AssociationOut,
}

/// Declares an answer of the trajectory endpoints: the count and the [`AnswerParts`] (the
/// descriptions of the count, the timestamps and the errors given by each endpoint), then the
/// endpoint's own fields, in this order on the wire; `new` puts them together.
macro_rules! trajectory_answer {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $(#[$count:meta])* count,
            $(#[$timestamps:meta])* timestamps,
            $(#[$errors:meta])* errors,
            $($(#[$own_meta:meta])* $own:ident: $own_ty:ty,)*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
        pub struct $name {
            $(#[$count])*
            pub count: usize,
            $(#[$timestamps])*
            #[serde(serialize_with = "crate::api::binary::as_optional_column")]
            pub timestamps: Option<Vec<f64>>,
            $(#[$errors])*
            #[schema(value_type = std::collections::BTreeMap<String, Vec<f64>>)]
            #[serde(serialize_with = "columns_by_name")]
            pub errors: ByName<Vec<f64>>,
            /// Per relation name: the statistics of its errors.
            #[schema(value_type = std::collections::BTreeMap<String, StatisticsOut>)]
            pub statistics: ByName<StatisticsOut>,
            /// The alignment applied to the estimate; null for `none`.
            pub alignment: Option<AlignmentOut>,
            /// Matched, reference and estimate pose counts.
            pub association: AssociationOut,
            $($(#[$own_meta])* pub $own: $own_ty,)*
        }

        impl $name {
            /// The answer of `count` values per series, from the shared parts and its own fields.
            pub fn new(count: usize, parts: AnswerParts, $($own: $own_ty),*) -> Self {
                let AnswerParts { timestamps, errors, statistics, alignment, association } = parts;
                Self { count, timestamps, errors, statistics, alignment, association, $($own),* }
            }
        }

        impl Counted for $name {
            fn item_count(&self) -> usize {
                self.count
            }
        }
    };
}

trajectory_answer! {
    /// The APE answer.
    pub struct ApeResponse {
        /// Associated poses (values per series).
        count,
        /// The reference's stamps of the associated poses (the estimate's when only it has
        /// stamps); null when neither trajectory has stamps.
        timestamps,
        /// Per relation name: one error per associated pose (angles in radians, or degrees).
        errors,
    }
}

trajectory_answer! {
    /// The RPE answer.
    pub struct RpeResponse {
        /// Pose pairs (values per series).
        count,
        /// The stamp of each pair's first pose (the reference's, else the estimate's); null when
        /// neither trajectory has stamps.
        timestamps,
        /// Per relation name: one error per pair.
        errors,
        /// The pairs `[i, j]`, indices into the associated poses.
        #[schema(value_type = Vec<Vec<usize>>)]
        pairs: Vec<[usize; 2]>,
    }
}

/// A series in the answer's units: its name, relation, values and statistics.
pub struct Named {
    /// The name the request used.
    pub name: String,
    /// The relation.
    pub relation: ErrorRelation,
    /// Values, angles converted.
    pub values: Vec<f64>,
    /// Their statistics, angles converted.
    pub statistics: Statistics,
}

/// The series with the request's names, angle-valued ones scaled by `per_radian`; a name given
/// twice is answered once.
pub fn named(
    names: &[(String, ErrorRelation)],
    series: Vec<ErrorSeries>,
    per_radian: f64,
) -> Vec<Named> {
    let mut out: Vec<Named> = Vec::with_capacity(series.len());
    for ((name, _), s) in names.iter().zip(series) {
        if out.iter().any(|n| n.name == *name) {
            continue;
        }
        let factor = if s.relation.is_angle() {
            per_radian
        } else {
            1.0
        };
        let mut values = s.values;
        if factor != 1.0 {
            values.iter_mut().for_each(|v| *v *= factor);
        }
        out.push(Named {
            name: name.clone(),
            relation: s.relation,
            values,
            statistics: s.statistics.scaled(factor),
        });
    }
    out
}

/// The `errors` and `statistics` maps of an answer.
pub fn maps(series: Vec<Named>) -> (ByName<Vec<f64>>, ByName<StatisticsOut>) {
    let statistics = series
        .iter()
        .map(|s| (s.name.clone(), s.statistics.into()))
        .collect();
    let errors = series.into_iter().map(|s| (s.name, s.values)).collect();
    (ByName(errors), ByName(statistics))
}

/// The unit of a relation's values: metres for translations (the trajectories' unit; TUM,
/// KITTI and EuRoC are in metres), the angle unit for angles, none for the rest.
fn unit_of(relation: ErrorRelation, degrees: bool) -> &'static str {
    match relation {
        ErrorRelation::Translation => "m",
        _ if relation.is_angle() => {
            if degrees {
                "deg"
            } else {
                "rad"
            }
        }
        _ => "",
    }
}

/// The figure of the first series of an answer, `evo_ape --plot` / `evo_rpe --plot` style:
/// the error against the seconds since the first stamp (the index without stamps).
pub fn plot(
    kind: &str,
    alignment: &str,
    first: &Named,
    timestamps: Option<&[f64]>,
    degrees: bool,
) -> String {
    let (x, x_label): (Vec<f64>, &str) = match timestamps {
        Some(t) => {
            let t0 = t.first().copied().unwrap_or(0.0);
            (t.iter().map(|s| s - t0).collect(), "t (s)")
        }
        None => (
            (0..first.values.len()).map(|i| i as f64).collect(),
            if kind == "RPE" {
                "pair index"
            } else {
                "pose index"
            },
        ),
    };
    let unit = unit_of(first.relation, degrees);
    let with_unit = |text: String| {
        if unit.is_empty() {
            text
        } else {
            format!("{text} ({unit})")
        }
    };
    let title = with_unit(format!("{kind} w.r.t. {}", first.name));
    let title = format!("{title}, alignment: {alignment}");
    let y_label = with_unit(format!("{kind} {}", first.name));
    let s = first.statistics;
    error_series_svg(&SeriesPlot {
        title: &title,
        x: &x,
        x_label,
        values: &first.values,
        y_label: &y_label,
        unit,
        statistics: SeriesStatistics {
            rmse: s.rmse,
            mean: s.mean,
            median: s.median,
            std: s.std,
        },
    })
}

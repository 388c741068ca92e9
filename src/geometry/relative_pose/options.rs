//! The options of a relative-pose evaluation: the rotation metric, the sign convention of the
//! translation angle, the reference translations to ignore, how the two errors combine, the
//! angle unit of the errors and the thresholds of the summary.

use super::error::RelativePoseError;
use crate::geometry::distance::Metric;
use crate::geometry::euler::EulerSequence;

/// The default thresholds of the summary in degrees: the AUC at 5°, 10° and 20° that SuperGlue,
/// LoFTR, LightGlue and glue-factory report.
pub const DEFAULT_THRESHOLDS_DEGREES: [f64; 3] = [5.0, 10.0, 20.0];

/// An angle-valued Huynh metric for the rotation error: Φ6 (the default, the benchmarks'
/// rotation angle), Φ3 (half of it) or Φ1 (Euler angles of a sequence). Built by
/// [`RotationMetric::new`], which refuses the metrics that are not angles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RotationMetric(pub(super) MetricKind);

/// How a [`RotationMetric`] is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum MetricKind {
    /// Φ3 or Φ6, from the quaternion chords.
    Chords(Metric),
    /// Φ1 of the Euler angles of this sequence.
    Euler(EulerSequence),
}

impl RotationMetric {
    /// Φ6, ‖log(R R_gtᵀ)‖ [Huynh09 eq 23]: the rotation angle between R and R_gt.
    pub const GEODESIC: Self = Self(MetricKind::Chords(Metric::Geodesic));

    /// The metric `metric`; `euler_sequence` is needed for Φ1 and ignored otherwise.
    ///
    /// # Errors
    ///
    /// [`RelativePoseError::NotAnAngle`] for Φ2, Φ4 and Φ5,
    /// [`RelativePoseError::MissingEulerSequence`] for Φ1 without a sequence.
    pub fn new(
        metric: Metric,
        euler_sequence: Option<EulerSequence>,
    ) -> Result<Self, RelativePoseError> {
        match metric {
            Metric::Euler => euler_sequence
                .map(|sequence| Self(MetricKind::Euler(sequence)))
                .ok_or(RelativePoseError::MissingEulerSequence),
            Metric::QuaternionAngle | Metric::Geodesic => Ok(Self(MetricKind::Chords(metric))),
            Metric::QuaternionDifference | Metric::QuaternionInner | Metric::Frobenius => {
                Err(RelativePoseError::NotAnAngle { metric })
            }
        }
    }

    /// The Huynh metric.
    pub fn metric(&self) -> Metric {
        match self.0 {
            MetricKind::Chords(metric) => metric,
            MetricKind::Euler(_) => Metric::Euler,
        }
    }
}

impl Default for RotationMetric {
    fn default() -> Self {
        Self::GEODESIC
    }
}

/// Whether the sign of the translation counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TranslationSign {
    /// The angle e between t and t_gt folded to min(e, π − e) ∈ [0, π/2]: an essential matrix
    /// fixes t only up to sign (glue-factory's "handle E ambiguity").
    #[default]
    Folded,
    /// The angle e ∈ [0, π] itself.
    Signed,
}

/// Which error of a pair its `error` is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Combine {
    /// max(rotation error, translation error), as every image-matching benchmark reports.
    #[default]
    Max,
    /// The rotation error alone.
    Rotation,
    /// The translation error alone.
    Translation,
}

/// The options of the per-pair errors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairErrorOptions {
    /// The rotation error's metric. Default Φ6.
    pub rotation_metric: RotationMetric,
    /// Folded (default) or signed translation angle.
    pub translation_sign: TranslationSign,
    /// The translation error is 0 when ‖t_gt‖ is below this (glue-factory's `ignore_gt_t_thr`,
    /// for pure rotations). Default 0: never.
    pub ignore_reference_translation_below: f64,
    /// Which error is the pair's `error`. Default the maximum.
    pub combine: Combine,
    /// Every angle is multiplied by this: 1 (the default) for radians, `1f64.to_degrees()`
    /// (180/π) for degrees, the factor numpy's `rad2deg` and `f64::to_degrees` multiply by.
    pub angle_scale: f64,
}

impl Default for PairErrorOptions {
    fn default() -> Self {
        Self {
            rotation_metric: RotationMetric::GEODESIC,
            translation_sign: TranslationSign::Folded,
            ignore_reference_translation_below: 0.0,
            combine: Combine::Max,
            angle_scale: 1.0,
        }
    }
}

impl PairErrorOptions {
    /// Checks the numbers.
    ///
    /// # Errors
    ///
    /// [`RelativePoseError::InvalidIgnoreThreshold`] unless the ignore threshold is finite and
    /// ≥ 0, [`RelativePoseError::InvalidAngleScale`] unless the scale is finite and > 0.
    pub fn validate(&self) -> Result<(), RelativePoseError> {
        let ignore = self.ignore_reference_translation_below;
        if !(ignore.is_finite() && ignore >= 0.0) {
            return Err(RelativePoseError::InvalidIgnoreThreshold { value: ignore });
        }
        if !(self.angle_scale.is_finite() && self.angle_scale > 0.0) {
            return Err(RelativePoseError::InvalidAngleScale {
                value: self.angle_scale,
            });
        }
        Ok(())
    }
}

/// The options of an evaluation: the per-pair errors and the thresholds of the summary, in
/// the unit of the errors (`pair.angle_scale`).
#[derive(Debug, Clone, PartialEq)]
pub struct RelativePoseOptions {
    /// The per-pair errors.
    pub pair: PairErrorOptions,
    /// The thresholds τ of the AUC and the accuracy, each > 0.
    pub thresholds: Vec<f64>,
}

impl RelativePoseOptions {
    /// Errors and thresholds in radians; thresholds 5°, 10°, 20°.
    pub fn radians() -> Self {
        Self {
            pair: PairErrorOptions::default(),
            thresholds: DEFAULT_THRESHOLDS_DEGREES
                .iter()
                .map(|t| t.to_radians())
                .collect(),
        }
    }

    /// Errors and thresholds in degrees; thresholds 5, 10, 20.
    pub fn degrees() -> Self {
        Self {
            pair: PairErrorOptions {
                angle_scale: 1f64.to_degrees(),
                ..PairErrorOptions::default()
            },
            thresholds: DEFAULT_THRESHOLDS_DEGREES.to_vec(),
        }
    }
}

impl Default for RelativePoseOptions {
    /// [`RelativePoseOptions::radians`].
    fn default() -> Self {
        Self::radians()
    }
}

/// Checks a list of thresholds: non-empty, each finite and > 0.
pub(super) fn check_thresholds(thresholds: &[f64]) -> Result<(), RelativePoseError> {
    if thresholds.is_empty() {
        return Err(RelativePoseError::NoThresholds);
    }
    match thresholds
        .iter()
        .enumerate()
        .find(|(_, t)| !(t.is_finite() && **t > 0.0))
    {
        Some((index, &value)) => Err(RelativePoseError::InvalidThreshold { index, value }),
        None => Ok(()),
    }
}

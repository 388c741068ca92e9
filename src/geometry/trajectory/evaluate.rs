//! The absolute and relative pose errors of an estimated trajectory against a reference, as
//! evo's `metrics.APE` and `metrics.RPE` (with `main_ape.ape`, `main_rpe.rpe`) compute them,
//! with any of Huynh's metrics on the rotation part.
//!
//! ```text
//! 1. associate          the matched pose pairs (association module)
//! 2. align              the estimate moved by the alignment fitted on the first n pairs
//! 3. APE                Eᵢ = Pᵢ⁻¹ P′ᵢ                          [evo metrics.py APE]
//!    RPE                pairs (i, j) chosen on the aligned estimate (pairs module),
//!                       Eᵢⱼ = (Pᵢ⁻¹ Pⱼ)⁻¹ (P′ᵢ⁻¹ P′ⱼ)           [evo metrics.py RPE.rpe_base]
//! 4. relations          translation   ‖t_E‖ (APE: ‖t′ᵢ − tᵢ‖, as evo computes it)
//!                       full          ‖E − I₄‖_F = √(Φ5(R_E, I)² + ‖t_E‖²)
//!                       a metric Φ    Φ(R_E, I): Φ6 = evo's rotation angle,
//!                                     Φ5 = ‖R_E − I‖_F = evo's rotation part
//! 5. statistics         rmse, mean, median, std, min, max, sse (statistics module)
//! ```
//!
//! Φ2–Φ6 are bi-invariant, so Φ(R_E, I) = Φ(Rᵢ, R′ᵢ) for APE and Φ(Rᵢᵀ Rⱼ, R′ᵢᵀ R′ⱼ) for RPE;
//! they are computed by the batch kernels from the chords of those two quaternions (the
//! components of q − σq′ are exact differences for nearby rotations), never by `acos`, so
//! tiny errors keep their relative accuracy where evo's matrix products and scipy's angle
//! carry ~1e-16 absolute round-off. Φ1 depends on the representation: it is Φ1 of R_E's Euler
//! angles against those of the identity.
//!
//! evo's APE computes E as P′ᵢ⁻¹ Pᵢ (`ape_base(x_t = estimate, x_t_star = reference)`); the
//! contract's Eᵢ = Pᵢ⁻¹ P′ᵢ is its inverse, with the same translation norm, the same angle and
//! the same value of every bi-invariant metric; only Φ1 differs between the two.

use super::alignment::{self, Alignment, AlignmentOptions, PoseSlices, fit_alignment};
use super::association::{self, Association, AssociationOptions, associate};
use super::pairs::{self, PairOptions, select_pairs};
use super::statistics::Statistics;
use super::{Trajectory, TrajectoryError};
use crate::geometry::distance::{Metric, Side, UnknownMetric, metric_into};
use crate::geometry::euler::{EulerSequence, euler_distances_into};
use crate::geometry::rotation::UnitQuat;
use nalgebra::Vector3;

/// One error relation of a pose error E.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorRelation {
    /// ‖t_E‖ (evo's translation part), in the trajectories' length unit.
    Translation,
    /// ‖E − I₄‖_F (evo's full transformation), mixed units.
    Full,
    /// A Huynh metric Φ(R_E, I) of the rotation part; `Geodesic` is evo's rotation angle
    /// (radians), `Frobenius` evo's rotation part. `Euler` needs an Euler sequence.
    Rotation(Metric),
}

impl ErrorRelation {
    /// Parses `"translation"`, `"full"`, or a metric name or alias (`"geodesic"`, `"phi6"`, …).
    ///
    /// # Errors
    ///
    /// [`UnknownMetric`] for anything else.
    pub fn parse(name: &str) -> Result<Self, UnknownMetric> {
        match name {
            "translation" => Ok(ErrorRelation::Translation),
            "full" => Ok(ErrorRelation::Full),
            other => Metric::parse(other).map(ErrorRelation::Rotation),
        }
    }

    /// The canonical name (`"translation"`, `"full"`, or the metric's name).
    pub fn name(self) -> &'static str {
        match self {
            ErrorRelation::Translation => "translation",
            ErrorRelation::Full => "full",
            ErrorRelation::Rotation(m) => m.name(),
        }
    }

    /// Whether the values are angles (radians; the API may convert them to degrees).
    pub fn is_angle(self) -> bool {
        matches!(self, ErrorRelation::Rotation(m) if m.is_angle())
    }
}

/// Options of [`evaluate_ape`].
#[derive(Debug, Clone, PartialEq)]
pub struct ApeOptions {
    /// Timestamp association.
    pub association: AssociationOptions,
    /// Alignment of the estimate.
    pub alignment: AlignmentOptions,
    /// The relations to compute, in this order (default: translation).
    pub errors: Vec<ErrorRelation>,
    /// The sequence for [`Metric::Euler`].
    pub euler_sequence: Option<EulerSequence>,
}

impl Default for ApeOptions {
    fn default() -> Self {
        Self {
            association: AssociationOptions::default(),
            alignment: AlignmentOptions::default(),
            errors: vec![ErrorRelation::Translation],
            euler_sequence: None,
        }
    }
}

/// Options of [`evaluate_rpe`]: those of APE and the pair selection.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RpeOptions {
    /// Association, alignment, relations and Euler sequence, as for APE.
    pub ape: ApeOptions,
    /// δ, its unit, all pairs, tolerance.
    pub pairs: PairOptions,
}

/// The errors of one relation.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorSeries {
    /// The relation.
    pub relation: ErrorRelation,
    /// One value per associated pose (APE) or per pair (RPE); angles in radians.
    pub values: Vec<f64>,
    /// Their statistics.
    pub statistics: Statistics,
}

/// How many poses were matched.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AssociationSummary {
    /// Matched pairs.
    pub matched: usize,
    /// Poses of the reference.
    pub reference_poses: usize,
    /// Poses of the estimate.
    pub estimate_poses: usize,
}

/// The errors of an evaluation and what they were computed over: the result of
/// [`evaluate_ape`] (over the associated poses), and of [`evaluate_rpe`] over its pairs.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// One series per requested relation, in the order of [`ApeOptions::errors`]: one value per
    /// associated pose (APE) or per pair (RPE).
    pub errors: Vec<ErrorSeries>,
    /// APE: the stamps of the associated poses; RPE: the stamp of each pair's first pose. The
    /// reference's, else the estimate's; `None` when neither trajectory has stamps.
    pub timestamps: Option<Vec<f64>>,
    /// The alignment applied to the estimate; `None` for [`alignment::AlignmentMethod::None`].
    pub alignment: Option<Alignment>,
    /// Matched, reference and estimate pose counts.
    pub association: AssociationSummary,
}

/// The result of [`evaluate_ape`].
pub type ApeResult = Evaluation;

/// The result of [`evaluate_rpe`].
#[derive(Debug, Clone, PartialEq)]
pub struct RpeResult {
    /// The errors, one value per pair.
    pub evaluation: Evaluation,
    /// The pairs (i, j), indices into the associated poses.
    pub pairs: Vec<(usize, usize)>,
}

/// The associated poses (the estimate aligned once [`Matched::align`] ran), by the nearest
/// stamp ([`Matched::nearest`]) or by interpolation (`interpolation::Interpolated`).
pub(crate) struct Matched {
    pub(crate) ref_positions: Vec<Vector3<f64>>,
    pub(crate) ref_orientations: Vec<UnitQuat>,
    pub(crate) est_positions: Vec<Vector3<f64>>,
    pub(crate) est_orientations: Vec<UnitQuat>,
    /// The reference's stamps of the pairs, else the estimate's.
    pub(crate) timestamps: Option<Vec<f64>>,
    pub(crate) summary: AssociationSummary,
}

/// Checks the relations, the association and the alignment options (RPE checks its pairs'
/// after these).
fn check_options(options: &ApeOptions) -> Result<(), TrajectoryError> {
    check_relations_and_alignment(options)?;
    association::check_options(&options.association)
}

/// Checks the relations and the alignment options.
pub(crate) fn check_relations_and_alignment(options: &ApeOptions) -> Result<(), TrajectoryError> {
    if options.errors.is_empty() {
        return Err(TrajectoryError::NoErrorRelations);
    }
    if options.euler_sequence.is_none()
        && let Some(index) = options
            .errors
            .iter()
            .position(|r| *r == ErrorRelation::Rotation(Metric::Euler))
    {
        return Err(TrajectoryError::MissingEulerSequence { index });
    }
    alignment::check_options(&options.alignment)
}

pub(crate) fn gather<T: Copy>(values: &[T], indices: &[usize]) -> Vec<T> {
    // The indices come from `associate` over these very trajectories: all in range.
    indices
        .iter()
        .filter_map(|&i| values.get(i).copied())
        .collect()
}

impl Matched {
    /// Step 1 by evo's nearest stamp (or by index without stamps).
    pub(crate) fn nearest(
        reference: &Trajectory,
        estimate: &Trajectory,
        options: &AssociationOptions,
    ) -> Result<Self, TrajectoryError> {
        let Association {
            reference: ri,
            estimate: ei,
        } = associate(reference, estimate, options)?;
        let timestamps = match (reference.timestamps(), estimate.timestamps()) {
            (Some(t), _) => Some(gather(t, &ri)),
            (None, Some(t)) => Some(gather(t, &ei)),
            (None, None) => None,
        };
        Ok(Self {
            ref_positions: gather(reference.positions(), &ri),
            ref_orientations: gather(reference.orientations(), &ri),
            est_positions: gather(estimate.positions(), &ei),
            est_orientations: gather(estimate.orientations(), &ei),
            timestamps,
            summary: AssociationSummary {
                matched: ri.len(),
                reference_poses: reference.len(),
                estimate_poses: estimate.len(),
            },
        })
    }

    /// Step 2: the alignment fitted on the pairs and applied to the estimate.
    pub(crate) fn align(
        &mut self,
        options: &AlignmentOptions,
    ) -> Result<Option<Alignment>, TrajectoryError> {
        let alignment = fit_alignment(
            PoseSlices::new(&self.ref_positions, &self.ref_orientations),
            PoseSlices::new(&self.est_positions, &self.est_orientations),
            options,
        )?;
        if let Some(a) = &alignment {
            a.apply(&mut self.est_positions, &mut self.est_orientations);
        }
        Ok(alignment)
    }
}

/// Pᵢ⁻¹ Pⱼ = [Rᵢᵀ Rⱼ | Rᵢᵀ (tⱼ − tᵢ)] of poses i and j (`None` out of range).
pub(crate) fn relative_pose(
    positions: &[Vector3<f64>],
    orientations: &[UnitQuat],
    i: usize,
    j: usize,
) -> Option<(UnitQuat, Vector3<f64>)> {
    let (pi, pj) = (positions.get(i)?, positions.get(j)?);
    let (qi, qj) = (orientations.get(i)?, orientations.get(j)?);
    let qi_inv = qi.inverse();
    Some((qi_inv.compose(qj), qi_inv.rotate(&(pj - pi))))
}

/// Rotation-metric values of the pairs (a_k, b_k): Φ(a_k* b_k, I) for every metric.
pub(crate) fn rotation_errors(
    metric: Metric,
    a: &[UnitQuat],
    b: &[UnitQuat],
    euler: Option<&EulerSequence>,
) -> Vec<f64> {
    let mut out = vec![0.0; a.len().min(b.len())];
    match (metric, euler) {
        (Metric::Euler, Some(sequence)) => {
            let e: Vec<UnitQuat> = a
                .iter()
                .zip(b)
                .map(|(x, y)| x.inverse().compose(y))
                .collect();
            let mut angles = vec![[0.0; 3]; e.len()];
            sequence.angles_into(&e, &mut angles);
            let identity = sequence.angles(&UnitQuat::IDENTITY);
            // [Huynh09 eq 17] of R_E against I.
            euler_distances_into(Side::Each(&angles), Side::One(&identity), 1.0, &mut out);
        }
        // Checked by `check_options`: Euler always comes with a sequence.
        (Metric::Euler, None) => out.fill(f64::NAN),
        // [Huynh09 eqs 18–23] from the chords of (a, b).
        (m, _) => {
            // Unit quaternions: nothing for the flags to find.
            let _ = metric_into(
                m,
                Side::Each(UnitQuat::components(a)),
                Side::Each(UnitQuat::components(b)),
                1.0,
                &mut out,
            );
        }
    }
    out
}

/// ‖E − I₄‖_F = √(Φ5² + ‖t_E‖²) [evo metrics.py full_transformation].
fn full_errors(a: &[UnitQuat], b: &[UnitQuat], translation: &[f64]) -> Vec<f64> {
    let mut out = rotation_errors(Metric::Frobenius, a, b, None);
    for (o, t) in out.iter_mut().zip(translation) {
        *o = (*o * *o + t * t).sqrt();
    }
    out
}

/// One series per relation, in order, of the pose pairs with orientations (a_k, b_k) and
/// translation errors `translation` (APE: the associated poses; RPE: the relative motions).
fn error_series(
    options: &ApeOptions,
    a: &[UnitQuat],
    b: &[UnitQuat],
    translation: &[f64],
) -> Result<Vec<ErrorSeries>, TrajectoryError> {
    let euler = options.euler_sequence.as_ref();
    options
        .errors
        .iter()
        .map(|&relation| {
            let values = match relation {
                ErrorRelation::Translation => translation.to_vec(),
                ErrorRelation::Full => full_errors(a, b, translation),
                ErrorRelation::Rotation(metric) => rotation_errors(metric, a, b, euler),
            };
            let statistics =
                Statistics::of(&values).ok_or(TrajectoryError::NoPairs { poses: 0 })?;
            Ok(ErrorSeries {
                relation,
                values,
                statistics,
            })
        })
        .collect()
}

/// The absolute pose error of `estimate` against `reference` [evo metrics.py APE, main_ape.py].
///
/// ```text
/// Eᵢ = Pᵢ⁻¹ P′ᵢ over the associated pairs, P′ aligned
/// ```
///
/// # Errors
///
/// Options out of range ([`TrajectoryError::InvalidOption`], [`TrajectoryError::NoErrorRelations`],
/// [`TrajectoryError::MissingEulerSequence`]), association failures
/// ([`TrajectoryError::NoMatches`], [`TrajectoryError::PoseCountMismatch`]), alignment failures
/// ([`TrajectoryError::DegenerateAlignment`], [`TrajectoryError::ZeroSpread`]).
///
/// # Example
///
/// ```
/// use nalgebra::Vector3;
/// use rotation_service::geometry::rotation::UnitQuat;
/// use rotation_service::geometry::trajectory::{
///     AlignmentMethod, ApeOptions, ErrorRelation, Trajectory, evaluate_ape,
/// };
///
/// let positions: Vec<Vector3<f64>> =
///     (0..10).map(|i| Vector3::new(i as f64, (i * i) as f64 * 0.1, 0.5)).collect();
/// let reference = Trajectory::new(
///     Some((0..10).map(|i| i as f64).collect()),
///     positions.clone(),
///     vec![UnitQuat::IDENTITY; 10],
/// )?;
/// // The estimate: the same path in a frame turned by 0.3 rad about z and shifted.
/// let turn = UnitQuat::from_axis_angle(&Vector3::z(), 0.3)?;
/// let estimate = Trajectory::new(
///     Some((0..10).map(|i| i as f64 + 0.001).collect()),
///     positions.iter().map(|p| turn.rotate(p) + Vector3::new(1.0, 2.0, 3.0)).collect(),
///     vec![turn; 10],
/// )?;
/// let mut options = ApeOptions::default();
/// options.alignment.method = AlignmentMethod::Se3;
/// options.errors = vec![ErrorRelation::Translation, ErrorRelation::parse("geodesic")?];
/// let ape = evaluate_ape(&reference, &estimate, &options)?;
/// assert_eq!(ape.association.matched, 10);
/// assert!(ape.errors[0].statistics.max < 1e-12); // the alignment undoes the frame change
/// assert!(ape.errors[1].statistics.max < 1e-12);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn evaluate_ape(
    reference: &Trajectory,
    estimate: &Trajectory,
    options: &ApeOptions,
) -> Result<ApeResult, TrajectoryError> {
    check_options(options)?;
    let mut m = Matched::nearest(reference, estimate, &options.association)?;
    let alignment = m.align(&options.alignment)?;
    ape_of(m, alignment, options)
}

/// Steps 3–5 of APE on the matched, aligned poses.
pub(crate) fn ape_of(
    m: Matched,
    alignment: Option<Alignment>,
    options: &ApeOptions,
) -> Result<ApeResult, TrajectoryError> {
    // [evo metrics.py APE]: translation = ‖t′ − t‖ on the positions.
    let translation: Vec<f64> = m
        .ref_positions
        .iter()
        .zip(&m.est_positions)
        .map(|(p, pe)| (pe - p).norm())
        .collect();
    let errors = error_series(
        options,
        &m.ref_orientations,
        &m.est_orientations,
        &translation,
    )?;
    Ok(Evaluation {
        errors,
        timestamps: m.timestamps,
        alignment,
        association: m.summary,
    })
}

/// The relative pose error of `estimate` against `reference` [evo metrics.py RPE, main_rpe.py].
///
/// ```text
/// Eᵢⱼ = (Pᵢ⁻¹ Pⱼ)⁻¹ (P′ᵢ⁻¹ P′ⱼ) over the pairs chosen on the aligned estimate
/// ```
///
/// # Errors
///
/// As [`evaluate_ape`], and [`TrajectoryError::InvalidOption`] for δ or the tolerance,
/// [`TrajectoryError::NoPairs`].
pub fn evaluate_rpe(
    reference: &Trajectory,
    estimate: &Trajectory,
    options: &RpeOptions,
) -> Result<RpeResult, TrajectoryError> {
    check_options(&options.ape)?;
    pairs::check_options(&options.pairs)?;
    let mut m = Matched::nearest(reference, estimate, &options.ape.association)?;
    let alignment = m.align(&options.ape.alignment)?;
    rpe_of(m, alignment, options)
}

/// The pairs and steps 3–5 of RPE on the matched, aligned poses.
pub(crate) fn rpe_of(
    m: Matched,
    alignment: Option<Alignment>,
    options: &RpeOptions,
) -> Result<RpeResult, TrajectoryError> {
    // [evo metrics.py RPE.process_data]: pairs from the (aligned) estimate.
    let pairs = select_pairs(&m.est_positions, &m.est_orientations, &options.pairs)?;
    let n = pairs.len();
    let (mut ref_rel, mut est_rel, mut translation) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    for &(i, j) in &pairs {
        // The pairs index the associated poses they were chosen from: always in range.
        let (Some((qa, ta)), Some((qb, tb))) = (
            relative_pose(&m.ref_positions, &m.ref_orientations, i, j),
            relative_pose(&m.est_positions, &m.est_orientations, i, j),
        ) else {
            continue;
        };
        ref_rel.push(qa);
        est_rel.push(qb);
        // ‖t_E‖ = ‖R_Aᵀ (t_B − t_A)‖ = ‖t_B − t_A‖.
        translation.push((tb - ta).norm());
    }
    let errors = error_series(&options.ape, &ref_rel, &est_rel, &translation)?;
    let timestamps = m.timestamps.as_ref().map(|t| {
        pairs
            .iter()
            .filter_map(|&(i, _)| t.get(i).copied())
            .collect()
    });
    Ok(RpeResult {
        evaluation: Evaluation {
            errors,
            timestamps,
            alignment,
            association: m.summary,
        },
        pairs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::trajectory::{AlignmentMethod, EvaluationOption};

    fn line_trajectory(n: usize, stamps: bool) -> Trajectory {
        let positions = (0..n)
            .map(|i| Vector3::new(i as f64, ((i * i) % 7) as f64, (i % 3) as f64))
            .collect();
        let orientations = (0..n)
            .map(|i| UnitQuat::from_axis_angle(&Vector3::new(1.0, 2.0, 3.0), 0.1 * i as f64))
            .collect::<Result<_, _>>()
            .unwrap();
        Trajectory::new(
            stamps.then(|| (0..n).map(|i| i as f64).collect()),
            positions,
            orientations,
        )
        .unwrap()
    }

    #[test]
    fn a_trajectory_against_itself_has_zero_errors_of_every_relation() {
        let t = line_trajectory(20, true);
        let errors = vec![
            ErrorRelation::Translation,
            ErrorRelation::Full,
            ErrorRelation::Rotation(Metric::Euler),
            ErrorRelation::Rotation(Metric::QuaternionDifference),
            ErrorRelation::Rotation(Metric::QuaternionAngle),
            ErrorRelation::Rotation(Metric::QuaternionInner),
            ErrorRelation::Rotation(Metric::Frobenius),
            ErrorRelation::Rotation(Metric::Geodesic),
        ];
        let euler_sequence = Some("ZYX".parse().unwrap());
        let ape = evaluate_ape(
            &t,
            &t,
            &ApeOptions {
                errors: errors.clone(),
                euler_sequence,
                ..Default::default()
            },
        )
        .unwrap();
        let rpe = evaluate_rpe(
            &t,
            &t,
            &RpeOptions {
                ape: ApeOptions {
                    errors,
                    euler_sequence,
                    ..Default::default()
                },
                ..Default::default()
            },
        )
        .unwrap();
        for s in ape.errors.iter().chain(&rpe.evaluation.errors) {
            assert!(
                s.statistics.max < 1e-14,
                "{:?}: {}",
                s.relation,
                s.statistics.max
            );
        }
        assert_eq!(ape.timestamps.unwrap().len(), 20);
        assert_eq!(rpe.pairs.len(), 19);
        assert_eq!(rpe.evaluation.timestamps.unwrap()[3], 3.0);
    }

    #[test]
    fn the_euler_relation_needs_a_sequence_and_the_list_must_not_be_empty() {
        let t = line_trajectory(5, false);
        let options = ApeOptions {
            errors: vec![
                ErrorRelation::Translation,
                ErrorRelation::Rotation(Metric::Euler),
            ],
            ..Default::default()
        };
        assert_eq!(
            evaluate_ape(&t, &t, &options),
            Err(TrajectoryError::MissingEulerSequence { index: 1 })
        );
        let options = RpeOptions {
            ape: ApeOptions {
                errors: vec![],
                ..Default::default()
            },
            ..Default::default()
        };
        assert_eq!(
            evaluate_rpe(&t, &t, &options),
            Err(TrajectoryError::NoErrorRelations)
        );
    }

    #[test]
    fn options_are_checked_before_any_work() {
        let a = line_trajectory(5, true);
        let b = line_trajectory(6, false);
        let mut options = RpeOptions::default();
        options.ape.alignment.method = AlignmentMethod::Se3;
        options.pairs.delta = 0.5;
        // The lengths differ (no association possible), but the bad δ is reported first.
        assert!(matches!(
            evaluate_rpe(&a, &b, &options),
            Err(TrajectoryError::InvalidOption {
                option: EvaluationOption::Delta,
                ..
            })
        ));
    }

    #[test]
    fn relations_parse_by_name_and_alias() {
        assert_eq!(
            ErrorRelation::parse("phi6"),
            Ok(ErrorRelation::Rotation(Metric::Geodesic))
        );
        assert_eq!(ErrorRelation::parse("full"), Ok(ErrorRelation::Full));
        assert!(ErrorRelation::parse("angle").is_err());
        assert!(ErrorRelation::Rotation(Metric::QuaternionAngle).is_angle());
        assert!(!ErrorRelation::Translation.is_angle());
    }
}

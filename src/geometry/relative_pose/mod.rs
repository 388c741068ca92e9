//! Two-view relative-pose evaluation as the image-matching benchmarks report it (SuperGlue,
//! LoFTR, LightGlue; the reference is glue-factory's `relative_pose_error`,
//! `eval_relative_pose_robust` and `cal_error_auc`): per pair the rotation error, the angle
//! between the translation directions and their maximum; over the pairs the AUC of the recall
//! curve and the accuracy at each threshold, their means and the medians.
//!
//! # Conventions
//!
//! ```text
//! pose              T_0to1 = (R, t):  X₁ = R X₀ + t      (glue-factory's T_0to1, cv2.recoverPose)
//! rotation_error    Φ(R, R_gt), Φ6 by default: the rotation angle of R R_gtᵀ  [Huynh09 eq 23]
//! translation_error e = ∠(t, t_gt) = atan2(‖t × t_gt‖, t · t_gt); folded min(e, π − e) by
//!                   default (an essential matrix fixes t only up to sign); 0 when
//!                   ‖t_gt‖ < ignore_reference_translation_below
//! error             max(rotation_error, translation_error)  (or one of them)
//! failed pair       listed in `failed`, a zero estimated translation, or an unresolved essential
//!                   matrix: error +∞, never dropped. A listed pair keeps its rotation and
//!                   translation errors; a zero translation has translation error +∞; an
//!                   unresolved matrix has all three +∞.
//! summary           per threshold τ: AUC (glue-factory's cal_error_auc, unrounded) and accuracy
//!                   (fraction with error < τ) of `error`; mAA and mean_accuracy, their means;
//!                   the median of each error (numpy's, +∞ counted)
//! ```
//!
//! Angles are radians times [`PairErrorOptions::angle_scale`] (1, or 180/π for degrees), and
//! the thresholds are in that unit: the summary then compares the very numbers it reports, so an
//! error equal to a threshold is excluded whatever the unit.
//!
//! Where the benchmark code loses accuracy, this module departs from it: glue-factory takes both
//! angles by `arccos`, which gives 0 (or 1.5e-8) for errors of 1e-9 rad and an absolute error of
//! about ε/sin e elsewhere (3e-12° in the fixture's pairs); here they come from the quaternion
//! chords and from an accurate cross product ([`kernel`]'s documentation), exact to rounding at
//! any size. Everything else is glue-factory's to rounding (tests/data/relative_poses.json).
//!
//! # Using it
//!
//! [`evaluate_relative_poses`] does everything in one call; [`evaluate_relative_poses_with`]
//! hands the per-pair work to the caller, who may run [`PairKernel::fill`] on parts of the pairs
//! in parallel ([`PairErrorsMut::split_at`], [`RelativePoses::slice`]). Essential matrices
//! become estimates through [`estimates_from_essential`] (or [`resolve_essential`] per pair).
//!
//! | module | what | source |
//! |---|---|---|
//! | [`poses`] | checked pose slices | — |
//! | [`options`] | metric, sign, ignore threshold, combine, unit, thresholds | glue-factory `relative_pose_error` |
//! | [`kernel`] | the per-pair errors into caller-owned columns | Huynh 2009 eq 23; Jeannerod et al. 2013 |
//! | [`summary`] | AUC, accuracy, means, medians without sorting | glue-factory `cal_error_auc`, numpy `median` |
//! | [`from_essential`] | poses of essential matrices by the service's decomposition | Kanatani 1994 §IV |
//! | [`error`] | the typed errors and their locations | — |

pub mod error;
pub mod from_essential;
pub mod kernel;
pub mod options;
pub mod poses;
pub mod summary;
#[cfg(test)]
mod tests;

pub use error::{RelativePoseError, RelativePoseField};
pub use from_essential::{
    EssentialConvention, EssentialEstimates, PointLists, Resolution, UnresolvedReason,
    estimates_from_essential, resolve_essential,
};
pub use kernel::{PairErrorsMut, PairKernel};
pub use options::{
    Combine, DEFAULT_THRESHOLDS_DEGREES, PairErrorOptions, RelativePoseOptions, RotationMetric,
    TranslationSign,
};
pub use poses::{PoseSide, RelativePoses};
pub use summary::{Medians, Summary, summarize};

use std::fmt;

/// The estimated poses of an evaluation.
#[derive(Debug, Clone, Copy)]
pub enum Estimate<'a> {
    /// Poses given as (R, t).
    Poses(RelativePoses<'a>),
    /// Poses of essential matrices, some perhaps unresolved.
    Essential(&'a EssentialEstimates),
}

/// Why a pair failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FailureReason {
    /// Its essential matrix gives no pose.
    Unresolved(UnresolvedReason),
    /// It is listed in `failed`.
    Listed,
    /// Its estimated translation is zero: no direction to compare.
    ZeroEstimatedTranslation,
}

impl fmt::Display for FailureReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Unresolved(reason) => reason.fmt(f),
            Self::Listed => write!(f, "listed as failed"),
            Self::ZeroEstimatedTranslation => {
                write!(
                    f,
                    "the estimated translation is zero, so it has no direction"
                )
            }
        }
    }
}

/// The result of an evaluation: the per-pair errors (+∞ for what could not be computed), the
/// failures and the summary, angles in the unit of `angle_scale`.
#[derive(Debug, Clone, PartialEq)]
pub struct RelativePoseEvaluation {
    /// Φ(R, R_gt) per pair.
    pub rotation_error: Vec<f64>,
    /// The (folded) angle between t and t_gt per pair.
    pub translation_error: Vec<f64>,
    /// The combined error per pair; +∞ for a failed pair.
    pub error: Vec<f64>,
    /// The number of failed pairs.
    pub failed: usize,
    /// Every failed pair and why, in ascending pair order (an unresolved matrix before a listing
    /// before a zero translation, when a pair has several).
    pub reasons: Vec<(usize, FailureReason)>,
    /// AUC, accuracy, their means and the medians.
    pub summary: Summary,
}

/// Evaluates `estimate` against `reference` (one pose per pair, T_0to1), with the pairs of
/// `failed` counted as failures.
///
/// # Errors
///
/// See [`evaluate_relative_poses_with`].
///
/// # Example
///
/// ```
/// use rotation_service::geometry::relative_pose::{
///     Estimate, PoseSide, RelativePoseOptions, RelativePoses, evaluate_relative_poses,
/// };
/// use rotation_service::geometry::rotation::UnitQuat;
///
/// let identity = [UnitQuat::IDENTITY; 2];
/// let turned = [UnitQuat::IDENTITY, UnitQuat::from_wxyz([1.0, 0.0, 0.0, 0.1]).unwrap()];
/// let reference = RelativePoses::new(PoseSide::Reference, &identity, &[[1.0, 0.0, 0.0]; 2]).unwrap();
/// let estimate = RelativePoses::new(PoseSide::Estimate, &turned, &[[-2.0, 0.0, 0.0]; 2]).unwrap();
/// let result = evaluate_relative_poses(
///     Estimate::Poses(estimate),
///     reference,
///     &[],
///     &RelativePoseOptions::degrees(),
/// )
/// .unwrap();
/// // the flipped translation is no error (folded); the second rotation is off by 2 atan(0.1)
/// assert_eq!(result.translation_error, [0.0, 0.0]);
/// approx::assert_relative_eq!(result.error[1], (2.0 * 0.1f64.atan()).to_degrees(), epsilon = 1e-12);
/// assert_eq!(result.summary.accuracy, [0.5, 0.5, 1.0]);
/// ```
pub fn evaluate_relative_poses(
    estimate: Estimate<'_>,
    reference: RelativePoses<'_>,
    failed: &[usize],
    options: &RelativePoseOptions,
) -> Result<RelativePoseEvaluation, RelativePoseError> {
    evaluate_relative_poses_with(estimate, reference, failed, options, |kernel, out| {
        kernel.fill(0, out);
    })
}

/// [`evaluate_relative_poses`] with the per-pair errors computed by `fill`, which gets the
/// checked kernel and the columns of all pairs and must fill them by [`PairKernel::fill`]
/// (serially: `kernel.fill(0, out)`; in parallel: on the parts of [`PairErrorsMut::split_at`],
/// each with its first pair). The failures and the summary follow.
///
/// # Errors
///
/// [`RelativePoseError::NoThresholds`], [`RelativePoseError::InvalidThreshold`], the errors of
/// [`PairErrorOptions::validate`], [`RelativePoseError::Empty`],
/// [`RelativePoseError::LengthMismatch`] (reference against estimate),
/// [`RelativePoseError::FailedOutOfRange`], and [`RelativePoseError::ZeroReferenceTranslation`]
/// when a reference translation is zero and not ignored.
pub fn evaluate_relative_poses_with<F>(
    estimate: Estimate<'_>,
    reference: RelativePoses<'_>,
    failed: &[usize],
    options: &RelativePoseOptions,
    fill: F,
) -> Result<RelativePoseEvaluation, RelativePoseError>
where
    F: FnOnce(&PairKernel<'_>, PairErrorsMut<'_>),
{
    options::check_thresholds(&options.thresholds)?;
    let (poses, unresolved) = match estimate {
        Estimate::Poses(poses) => (poses, &[][..]),
        Estimate::Essential(estimates) => (estimates.poses(), estimates.unresolved()),
    };
    if poses.is_empty() {
        return Err(RelativePoseError::Empty);
    }
    let kernel = PairKernel::new(poses, reference, &options.pair)?;
    let count = poses.len();
    if let Some((position, &index)) = failed.iter().enumerate().find(|(_, i)| **i >= count) {
        return Err(RelativePoseError::FailedOutOfRange {
            position,
            index,
            count,
        });
    }
    // (the threshold is finite and ≥ 0 here: PairKernel::new checked it)
    if options.pair.ignore_reference_translation_below == 0.0
        && let Some(index) = reference.translations().iter().position(is_zero)
    {
        return Err(RelativePoseError::ZeroReferenceTranslation { index });
    }

    let mut rotation_error = vec![f64::NAN; count];
    let mut translation_error = vec![f64::NAN; count];
    let mut error = vec![f64::NAN; count];
    if let Some(out) = PairErrorsMut::new(&mut rotation_error, &mut translation_error, &mut error) {
        fill(&kernel, out);
    }
    let reasons = failure_reasons(poses, unresolved, failed);
    for (pair, reason) in &reasons {
        if let Some(e) = error.get_mut(*pair) {
            *e = f64::INFINITY;
        }
        if let FailureReason::Unresolved(_) = reason {
            for column in [&mut rotation_error, &mut translation_error] {
                if let Some(e) = column.get_mut(*pair) {
                    *e = f64::INFINITY;
                }
            }
        }
    }
    let summary = summarize(
        &rotation_error,
        &translation_error,
        &error,
        &options.thresholds,
    )?;
    Ok(RelativePoseEvaluation {
        rotation_error,
        translation_error,
        error,
        failed: reasons.len(),
        reasons,
        summary,
    })
}

fn is_zero(t: &[f64; 3]) -> bool {
    t.iter().all(|c| *c == 0.0)
}

/// The failed pairs in ascending order, each once with its first reason in the order
/// unresolved, listed, zero translation.
fn failure_reasons(
    poses: RelativePoses<'_>,
    unresolved: &[(usize, UnresolvedReason)],
    failed: &[usize],
) -> Vec<(usize, FailureReason)> {
    let mut reasons: Vec<(usize, u8, FailureReason)> = unresolved
        .iter()
        .map(|&(pair, reason)| (pair, 0, FailureReason::Unresolved(reason)))
        .chain(failed.iter().map(|&pair| (pair, 1, FailureReason::Listed)))
        .chain(
            poses
                .translations()
                .iter()
                .enumerate()
                .filter(|(_, t)| is_zero(t))
                .map(|(pair, _)| (pair, 2, FailureReason::ZeroEstimatedTranslation)),
        )
        .collect();
    reasons.sort_unstable_by_key(|&(pair, rank, _)| (pair, rank));
    reasons.dedup_by_key(|(pair, _, _)| *pair);
    reasons
        .into_iter()
        .map(|(pair, _, reason)| (pair, reason))
        .collect()
}

//! The summary of the pair errors: glue-factory's AUC of the recall curve and the accuracy at
//! each threshold, their means, and the medians (numpy's), all without sorting.
//!
//! glue-factory's `cal_error_auc` (`gluefactory/utils/tools.py`) sorts the N errors, prepends
//! e₀ = 0, gives the k-th the recall rₖ = k/N and integrates the recall by trapezoids from 0 to
//! τ, ending with the flat piece from the last error below τ (errors equal to τ are excluded:
//! `searchsorted`'s left side) to τ; the area is divided by τ. With e₁ ≤ … ≤ e_m the m errors
//! below τ, the trapezoids telescope:
//!
//! ```text
//! τ N · AUC = Σₖ₌₀^{m−1} (eₖ₊₁ − eₖ)(2k + 1)/2 + (τ − e_m) m
//!           = Σ_{e<τ} (τ − e) + max_{e<τ} e / 2                          (0 when m = 0)
//! accuracy  = m / N                            (glue-factory's RecallMetric: mean(e < τ))
//! mAA       = mean of the AUCs,  mean_accuracy = mean of the accuracies
//! ```
//!
//! so one pass over the errors per threshold, with a count, a sum of non-negative terms (no
//! cancellation) and a maximum, gives each AUC: no sort, and errors may come in any order. An
//! error of +∞ (a failed pair) is never below τ and counts in N. The sums are taken over blocks
//! of `BLOCK` errors in `LANES` independent lanes and the block sums added with Neumaier's
//! compensation, so the error of a sum stays below (BLOCK/LANES + 2) roundings whatever N.
//! numpy's `trapezoid` of the sorted errors rounds each trapezoid instead: the two agree to a
//! few ulp of the AUC.
//!
//! The medians are numpy's `np.median` (the mean of the two middle values for even N), with
//! +∞ counted as a value, by selection on a copy ([`crate::geometry::trajectory::statistics`]).

use super::error::RelativePoseError;
use super::options::check_thresholds;
use crate::geometry::fastmath::multiversion;
use crate::geometry::trajectory::statistics::{compensated_sum, median};

/// Errors per block of the threshold sums: 8 KiB, so a block stays in L1 while every threshold
/// walks it.
const BLOCK: usize = 1024;

/// Independent accumulators per block: enough for the compiler to keep a vector register of
/// sums, and each lane sums only BLOCK/LANES terms.
const LANES: usize = 8;

/// The medians of the three error columns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Medians {
    /// Median of the rotation errors.
    pub rotation_error: f64,
    /// Median of the translation errors.
    pub translation_error: f64,
    /// Median of the errors.
    pub error: f64,
}

/// The summary of an evaluation, in the unit of the errors.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// The thresholds τ, as given.
    pub thresholds: Vec<f64>,
    /// The area under the recall curve up to τ, divided by τ, per threshold (glue-factory's
    /// `cal_error_auc`, unrounded).
    pub auc: Vec<f64>,
    /// The fraction of pairs with error < τ, per threshold.
    pub accuracy: Vec<f64>,
    /// The mean of the AUCs (the mAA of the image-matching papers).
    pub m_aa: f64,
    /// The mean of the accuracies (image-matching-benchmark's mAA for thresholds 1…10°).
    pub mean_accuracy: f64,
    /// The medians, +∞ counted.
    pub median: Medians,
}

/// For each threshold τ, the number of errors below τ, Σ (τ − e) over them and their maximum.
#[derive(Debug, Clone, Copy)]
struct Below {
    count: u64,
    gap: f64,
    top: f64,
}

/// [`Below`] of one block for one threshold.
#[inline(always)]
fn below_in_block(errors: &[f64], tau: f64) -> Below {
    let mut count = [0u64; LANES];
    let mut gap = [0.0f64; LANES];
    let mut top = [0.0f64; LANES];
    let mut chunks = errors.chunks_exact(LANES);
    for chunk in &mut chunks {
        for (((e, c), g), t) in chunk.iter().zip(&mut count).zip(&mut gap).zip(&mut top) {
            let below = *e < tau;
            *c += u64::from(below);
            *g += if below { tau - *e } else { 0.0 };
            *t = if below && *e > *t { *e } else { *t };
        }
    }
    for (((e, c), g), t) in chunks
        .remainder()
        .iter()
        .zip(&mut count)
        .zip(&mut gap)
        .zip(&mut top)
    {
        let below = *e < tau;
        *c += u64::from(below);
        *g += if below { tau - *e } else { 0.0 };
        *t = if below && *e > *t { *e } else { *t };
    }
    Below {
        count: count.iter().sum(),
        gap: gap.iter().sum(),
        top: top.iter().copied().fold(0.0, f64::max),
    }
}

#[inline(always)]
fn block_sums_generic(errors: &[f64], thresholds: &[f64], out: &mut Vec<Below>) {
    for block in errors.chunks(BLOCK) {
        out.extend(thresholds.iter().map(|&tau| below_in_block(block, tau)));
    }
}

multiversion! {
    /// [`Below`] of every block of `errors` for every threshold, block-major (each block is read
    /// from memory once), into `out`.
    fn block_sums(errors: &[f64], thresholds: &[f64], out: &mut Vec<Below>) => block_sums_generic
}

/// The AUC and the accuracy of `errors` at each threshold (checked by the caller), by the
/// telescoped trapezoids of the module documentation [glue-factory cal_error_auc].
fn auc_and_accuracy(errors: &[f64], thresholds: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut blocks = Vec::with_capacity(errors.len().div_ceil(BLOCK) * thresholds.len());
    block_sums(errors, thresholds, &mut blocks);
    let n = errors.len() as f64;
    thresholds
        .iter()
        .enumerate()
        .map(|(k, &tau)| {
            let parts = blocks.iter().skip(k).step_by(thresholds.len());
            let count: u64 = parts.clone().map(|b| b.count).sum();
            let gap = compensated_sum(parts.clone().map(|b| b.gap));
            let top = parts.map(|b| b.top).fold(0.0, f64::max);
            let auc = (gap + 0.5 * top) / (n * tau); // [glue-factory cal_error_auc, telescoped]
            (auc, count as f64 / n)
        })
        .unzip()
}

/// np.mean of a short list.
fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

/// The summary of three error columns of one evaluation (the same pairs), at `thresholds` (in
/// the unit of the errors): AUC and accuracy of `error` per threshold, their means, and the
/// medians of all three.
///
/// # Errors
///
/// [`RelativePoseError::Empty`] when there are no errors, [`RelativePoseError::NoThresholds`],
/// [`RelativePoseError::InvalidThreshold`] for the first threshold that is not finite and > 0.
pub fn summarize(
    rotation_error: &[f64],
    translation_error: &[f64],
    error: &[f64],
    thresholds: &[f64],
) -> Result<Summary, RelativePoseError> {
    check_thresholds(thresholds)?;
    if error.is_empty() || rotation_error.is_empty() || translation_error.is_empty() {
        return Err(RelativePoseError::Empty);
    }
    let (auc, accuracy) = auc_and_accuracy(error, thresholds);
    Ok(Summary {
        thresholds: thresholds.to_vec(),
        m_aa: mean(&auc),
        mean_accuracy: mean(&accuracy),
        auc,
        accuracy,
        median: Medians {
            rotation_error: median(rotation_error),
            translation_error: median(translation_error),
            error: median(error),
        },
    })
}

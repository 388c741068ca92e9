//! Timestamp association of two trajectories, exactly as evo's `sync.associate_trajectories`
//! and `sync.matching_time_indices` (evo 1.38.1, nearest-time method), by a merge walk.
//!
//! evo's rule, read from its code:
//!
//! ```text
//! short, long   = the trajectory with fewer poses, the other (equal lengths: short = estimate)
//! stamps₂       = long's stamps + offset   (+offset when long is the estimate, −offset if not)
//! for each stamp s of short, in order:
//!     skip if s < stamps₂[0] − max_difference or s > stamps₂[last] + max_difference
//!     i    = searchsorted(stamps₂, s, side="right"), clamped to last
//!     ub   = stamps₂[i] − s,   lb = s − stamps₂[i − 1]  (∞ for i = 0)
//!     take i      if ub ≤ max_difference and ub < lb
//!     take i − 1  if lb ≤ max_difference and lb ≤ ub      (so a tie goes to the earlier stamp)
//! ```
//!
//! A pose of the longer trajectory may be taken by two poses of the shorter one (nothing in the
//! rule prevents it). Both stamp lists are non-decreasing (a [`Trajectory`] guarantees it), so
//! the search index only moves forward and the whole association is one O(n + m) walk. The
//! floating-point operations (the offset added to each stamp, the two differences, the
//! comparisons) are evo's, so the same pairs come out, ties included.

use super::{Role, Trajectory, TrajectoryError};
use crate::geometry::trajectory::EvaluationOption;

/// Options of the association [evo sync.py associate_trajectories].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AssociationOptions {
    /// Largest |Δt| (seconds) of a matched pair; evo's `max_diff`, default 0.01.
    pub max_difference: f64,
    /// Added to the estimate's stamps before matching (seconds); evo's `offset_2`, default 0.
    pub offset: f64,
}

impl Default for AssociationOptions {
    fn default() -> Self {
        Self {
            max_difference: 0.01,
            offset: 0.0,
        }
    }
}

/// Matched poses: `reference[k]` and `estimate[k]` are the indices of the k-th pair, in the
/// order of the shorter trajectory (evo's order).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Association {
    /// Indices into the reference.
    pub reference: Vec<usize>,
    /// Indices into the estimate.
    pub estimate: Vec<usize>,
}

impl Association {
    /// The number of matched pairs.
    pub fn len(&self) -> usize {
        self.reference.len()
    }

    /// Whether nothing matched.
    pub fn is_empty(&self) -> bool {
        self.reference.is_empty()
    }
}

/// Checks the association options.
pub(crate) fn check_options(options: &AssociationOptions) -> Result<(), TrajectoryError> {
    if !(options.max_difference.is_finite() && options.max_difference >= 0.0) {
        return Err(TrajectoryError::InvalidOption {
            option: EvaluationOption::MaxDifference,
            value: options.max_difference,
        });
    }
    if !options.offset.is_finite() {
        return Err(TrajectoryError::InvalidOption {
            option: EvaluationOption::Offset,
            value: options.offset,
        });
    }
    Ok(())
}

/// Pairs the poses of two trajectories.
///
/// With timestamps on both, by evo's nearest-time rule (module documentation); otherwise by
/// index, which needs equal lengths (evo compares untimed paths pose by pose).
///
/// # Errors
///
/// [`TrajectoryError::InvalidOption`] (`max_difference` negative or not finite, `offset` not
/// finite), [`TrajectoryError::NoMatches`], [`TrajectoryError::PoseCountMismatch`].
pub fn associate(
    reference: &Trajectory,
    estimate: &Trajectory,
    options: &AssociationOptions,
) -> Result<Association, TrajectoryError> {
    check_options(options)?;
    let (Some(ref_stamps), Some(est_stamps)) = (reference.timestamps(), estimate.timestamps())
    else {
        if reference.len() != estimate.len() {
            return Err(TrajectoryError::PoseCountMismatch {
                reference: reference.len(),
                estimate: estimate.len(),
            });
        }
        let all: Vec<usize> = (0..reference.len()).collect();
        return Ok(Association {
            reference: all.clone(),
            estimate: all,
        });
    };
    // [evo sync.py associate_trajectories]: start from the trajectory with fewer poses.
    let second_longer = estimate.len() > reference.len();
    let (short, long, offset, short_role) = if second_longer {
        (ref_stamps, est_stamps, options.offset, Role::Reference)
    } else {
        (est_stamps, ref_stamps, -options.offset, Role::Estimate)
    };
    let (short_idx, long_idx) = matching_time_indices(short, long, options.max_difference, offset);
    if short_idx.is_empty() {
        return Err(TrajectoryError::NoMatches {
            reference_poses: reference.len(),
            estimate_poses: estimate.len(),
            max_difference: options.max_difference,
            offset: options.offset,
        });
    }
    Ok(match short_role {
        Role::Reference => Association {
            reference: short_idx,
            estimate: long_idx,
        },
        Role::Estimate => Association {
            reference: long_idx,
            estimate: short_idx,
        },
    })
}

/// [evo sync.py matching_time_indices], sorted branch, for non-decreasing `stamps_1` and
/// `stamps_2` (so that the `searchsorted` index can be carried from one stamp to the next).
fn matching_time_indices(
    stamps_1: &[f64],
    stamps_2: &[f64],
    max_diff: f64,
    offset_2: f64,
) -> (Vec<usize>, Vec<usize>) {
    let mut out_1 = Vec::with_capacity(stamps_1.len());
    let mut out_2 = Vec::with_capacity(stamps_1.len());
    let shifted = |i: usize| stamps_2.get(i).map(|s| s + offset_2);
    let (Some(first), Some(last)) = (shifted(0), stamps_2.len().checked_sub(1).and_then(shifted))
    else {
        return (out_1, out_2);
    };
    let last_index = stamps_2.len() - 1;
    // `next`: searchsorted(stamps₂, s, side="right"), the first index with stamps₂[i] > s.
    let mut next = 0usize;
    for (index_1, &stamp_1) in stamps_1.iter().enumerate() {
        // Skip stamps outside the range of stamps₂ ± max_diff.
        if stamp_1 < first - max_diff || stamp_1 > last + max_diff {
            continue;
        }
        while let Some(s2) = shifted(next) {
            if s2 > stamp_1 {
                break;
            }
            next += 1;
        }
        let index_2 = next.min(last_index);
        let Some(upper) = shifted(index_2) else {
            continue;
        };
        let diff_ub = upper - stamp_1;
        let diff_lb = match index_2.checked_sub(1).and_then(shifted) {
            Some(lower) => stamp_1 - lower,
            None => f64::INFINITY,
        };
        let best = if diff_ub <= max_diff && diff_ub < diff_lb {
            index_2
        } else if diff_lb <= max_diff && diff_lb <= diff_ub {
            index_2 - 1
        } else {
            continue;
        };
        out_1.push(index_1);
        out_2.push(best);
    }
    (out_1, out_2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::rotation::UnitQuat;
    use nalgebra::Vector3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn timed(stamps: &[f64]) -> Trajectory {
        Trajectory::new(
            Some(stamps.to_vec()),
            vec![Vector3::zeros(); stamps.len()],
            vec![UnitQuat::IDENTITY; stamps.len()],
        )
        .unwrap()
    }

    /// [`associate`] of two timed trajectories with these stamps.
    fn associate_stamps(
        reference: &[f64],
        estimate: &[f64],
        max_difference: f64,
        offset: f64,
    ) -> Result<Association, TrajectoryError> {
        let options = AssociationOptions {
            max_difference,
            offset,
        };
        associate(&timed(reference), &timed(estimate), &options)
    }

    /// evo's loop literally: a binary search per stamp, as numpy's searchsorted(side="right").
    fn evo_reference(
        stamps_1: &[f64],
        stamps_2: &[f64],
        max_diff: f64,
        offset: f64,
    ) -> (Vec<usize>, Vec<usize>) {
        let s2: Vec<f64> = stamps_2.iter().map(|s| s + offset).collect();
        let (mut a, mut b) = (vec![], vec![]);
        for (i1, &s1) in stamps_1.iter().enumerate() {
            if s1 < s2[0] - max_diff || s1 > s2[s2.len() - 1] + max_diff {
                continue;
            }
            let mut i2 = s2.partition_point(|&x| x <= s1);
            if i2 >= s2.len() {
                i2 = s2.len() - 1;
            }
            let ub = s2[i2] - s1;
            let lb = if i2 > 0 {
                s1 - s2[i2 - 1]
            } else {
                f64::INFINITY
            };
            if ub <= max_diff && ub < lb {
                a.push(i1);
                b.push(i2);
            } else if lb <= max_diff && lb <= ub {
                a.push(i1);
                b.push(i2 - 1);
            }
        }
        (a, b)
    }

    #[test]
    fn the_merge_walk_equals_evos_binary_search_on_random_stamps_with_duplicates_and_offsets() {
        let mut rng = ChaCha8Rng::seed_from_u64(16);
        for _ in 0..300 {
            let make = |rng: &mut ChaCha8Rng, n: usize, step: f64| {
                let mut t = rng.random_range(0.0..1.0);
                let mut v = Vec::with_capacity(n);
                for _ in 0..n {
                    // Quantised steps make exact ties and duplicate stamps common.
                    t += (rng.random_range(0..4) as f64) * step;
                    v.push(t);
                }
                v
            };
            let n1 = rng.random_range(1..40);
            let n2 = rng.random_range(1..40);
            let s1 = make(&mut rng, n1, 0.005);
            let s2 = make(&mut rng, n2, 0.0075);
            let max_diff = [0.0, 0.0025, 0.005, 0.01, 1.0][rng.random_range(0..5)];
            let offset = [0.0, 0.005, -0.0125, 0.3][rng.random_range(0..4)];
            assert_eq!(
                matching_time_indices(&s1, &s2, max_diff, offset),
                evo_reference(&s1, &s2, max_diff, offset)
            );
        }
    }

    #[test]
    fn a_tie_goes_to_the_earlier_stamp_and_a_long_pose_may_be_taken_twice() {
        // Reference (longer) 0.0, 1.0, 2.0; estimate 0.5 (tie between 0 and 1), 1.9, 2.1.
        let a = associate_stamps(&[0.0, 1.0, 2.0, 3.0], &[0.5, 1.9, 2.1], 0.5, 0.0).unwrap();
        assert_eq!(a.estimate, vec![0, 1, 2]);
        assert_eq!(a.reference, vec![0, 2, 2]);
    }

    #[test]
    fn equal_lengths_start_from_the_estimate_and_the_offset_moves_the_estimate() {
        // Equal lengths: the estimate is the "short" side, so each estimate pose looks for the
        // nearest reference stamp; the offset is added to the estimate's stamps.
        let (reference, estimate) = ([10.0, 11.0, 12.0], [0.0, 1.0, 2.0]);
        let a = associate_stamps(&reference, &estimate, 0.01, 10.0).unwrap();
        assert_eq!(a.reference, vec![0, 1, 2]);
        assert_eq!(a.estimate, vec![0, 1, 2]);
        let none = associate(
            &timed(&reference),
            &timed(&estimate),
            &AssociationOptions::default(),
        );
        assert_eq!(
            none,
            Err(TrajectoryError::NoMatches {
                reference_poses: 3,
                estimate_poses: 3,
                max_difference: 0.01,
                offset: 0.0
            })
        );
    }

    #[test]
    fn untimed_trajectories_pair_by_index_and_need_equal_lengths() {
        let untimed = |n: usize| {
            Trajectory::new(None, vec![Vector3::zeros(); n], vec![UnitQuat::IDENTITY; n]).unwrap()
        };
        let a = associate(&untimed(3), &timed(&[0.0, 5.0, 9.0]), &Default::default()).unwrap();
        assert_eq!(a.reference, vec![0, 1, 2]);
        assert_eq!(a.estimate, vec![0, 1, 2]);
        assert_eq!(
            associate(&untimed(3), &untimed(4), &Default::default()),
            Err(TrajectoryError::PoseCountMismatch {
                reference: 3,
                estimate: 4
            })
        );
    }

    #[test]
    fn invalid_association_options_name_the_option() {
        let t = timed(&[0.0]);
        for (options, option) in [
            (
                AssociationOptions {
                    max_difference: -1.0,
                    offset: 0.0,
                },
                EvaluationOption::MaxDifference,
            ),
            (
                AssociationOptions {
                    max_difference: f64::NAN,
                    offset: 0.0,
                },
                EvaluationOption::MaxDifference,
            ),
            (
                AssociationOptions {
                    max_difference: 0.1,
                    offset: f64::INFINITY,
                },
                EvaluationOption::Offset,
            ),
        ] {
            match associate(&t, &t, &options) {
                Err(TrajectoryError::InvalidOption { option: o, .. }) => assert_eq!(o, option),
                other => panic!("expected an invalid option, got {other:?}"),
            }
        }
    }
}

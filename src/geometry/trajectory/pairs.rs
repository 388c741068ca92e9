//! The pose pairs of the relative pose error, chosen as evo's `metrics.id_pairs_from_delta`
//! and `filters.filter_pairs_by_index`, `filter_pairs_by_path` and `filter_pairs_by_angle`
//! choose them (evo 1.38.1), on the estimate's poses after alignment.
//!
//! ```text
//! frames, consecutive   ids 0, δ, 2δ, … < n;  pairs (ids[k], ids[k+1])
//! frames, all pairs     (i, i + δ) for every i with i + δ < n
//! meters, consecutive   walk the path from the last id; when the length walked since it
//!                       reaches δ (≥), the pose becomes the next id; pairs of consecutive ids
//! meters, all pairs     for each i: the j > i whose path length Dⱼ − Dᵢ is nearest δ (the first
//!                       on a tie), kept when |Dⱼ − Dᵢ − δ| ≤ tolerance
//! angle, consecutive    accumulate the angles of consecutive relative rotations; when the sum
//!                       reaches δ (≥), pair (start, i + 1) and restart from i + 1
//! angle, all pairs      every (i, j > i) with δ − tolerance ≤ angle(Rᵢᵀ Rⱼ) ≤ δ + tolerance
//! ```
//!
//! `tolerance` is the absolute tolerance of evo's filter functions (their `tol`), in the unit
//! of δ; evo's command line passes `tol = δ · delta_tol` (`--delta_tol`, default 0.1), so
//! evo's `--delta_tol r` is `tolerance = r·δ` here. Degrees are converted to radians as
//! numpy's `deg2rad` (x·π/180) for δ and the tolerance. Angles are the geodesic angle of the
//! relative rotation by `atan2` of the quaternion chords (scipy's `as_rotvec` norm, which evo
//! uses, is also an atan2 form). D is evo's accumulated distance (a running sum of ‖pₖ − pₖ₋₁‖).
//!
//! The all-pairs path search is a binary search per start pose (D is non-decreasing), not
//! evo's scan; the all-pairs angle search is O(n²) as in evo, spread over the cores.

use super::{EvaluationOption, TrajectoryError};
use crate::geometry::distance::geodesic_distance;
use crate::geometry::rotation::UnitQuat;
use nalgebra::Vector3;
use rayon::prelude::*;
use std::f64::consts::PI;

/// The unit of RPE's δ.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DeltaUnit {
    /// Poses (δ an integer ≥ 1).
    #[default]
    Frames,
    /// Path length along the estimate.
    Meters,
    /// Rotation angle, radians (δ ∈ [0, π]).
    Radians,
    /// Rotation angle, degrees (δ ∈ [0, 180]).
    Degrees,
}

impl DeltaUnit {
    /// Every unit, in the documentation's order.
    pub const ALL: [Self; 4] = [
        DeltaUnit::Frames,
        DeltaUnit::Meters,
        DeltaUnit::Radians,
        DeltaUnit::Degrees,
    ];

    /// The request spelling: `"frames"`, `"meters"`, `"radians"`, `"degrees"`.
    pub const fn name(self) -> &'static str {
        match self {
            DeltaUnit::Frames => "frames",
            DeltaUnit::Meters => "meters",
            DeltaUnit::Radians => "radians",
            DeltaUnit::Degrees => "degrees",
        }
    }
}

/// How RPE chooses its pairs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairOptions {
    /// δ, in `unit` (default 1).
    pub delta: f64,
    /// The unit of δ (default frames).
    pub unit: DeltaUnit,
    /// All pairs at distance δ instead of consecutive ones (default false).
    pub all_pairs: bool,
    /// Absolute tolerance on δ for all pairs by meters or angle, in `unit` (default 0).
    pub tolerance: f64,
}

impl Default for PairOptions {
    fn default() -> Self {
        Self {
            delta: 1.0,
            unit: DeltaUnit::Frames,
            all_pairs: false,
            tolerance: 0.0,
        }
    }
}

/// Checks δ and the tolerance for their unit.
pub(crate) fn check_options(options: &PairOptions) -> Result<(), TrajectoryError> {
    let d = options.delta;
    let delta_ok = match options.unit {
        DeltaUnit::Frames => d.is_finite() && d >= 1.0 && d.fract() == 0.0,
        DeltaUnit::Meters => d.is_finite() && d >= 0.0,
        // [evo filters.py filter_pairs_by_angle]: "delta angle must be within [0, π]".
        DeltaUnit::Radians => (0.0..=PI).contains(&d),
        DeltaUnit::Degrees => (0.0..=180.0).contains(&d),
    };
    if !delta_ok {
        return Err(TrajectoryError::InvalidOption {
            option: EvaluationOption::Delta,
            value: d,
        });
    }
    if !(options.tolerance.is_finite() && options.tolerance >= 0.0) {
        return Err(TrajectoryError::InvalidOption {
            option: EvaluationOption::Tolerance,
            value: options.tolerance,
        });
    }
    Ok(())
}

/// The pairs (i, j), i < j, of poses of one trajectory (the aligned estimate), in evo's order.
///
/// # Errors
///
/// [`TrajectoryError::InvalidOption`] for δ or the tolerance out of range,
/// [`TrajectoryError::NoPairs`] when nothing is chosen.
pub fn select_pairs(
    positions: &[Vector3<f64>],
    orientations: &[UnitQuat],
    options: &PairOptions,
) -> Result<Vec<(usize, usize)>, TrajectoryError> {
    check_options(options)?;
    let n = positions.len().min(orientations.len());
    let pairs = match (options.unit, options.all_pairs) {
        (DeltaUnit::Frames, all) => by_index(n, options.delta as usize, all),
        (DeltaUnit::Meters, false) => by_path(positions, options.delta),
        (DeltaUnit::Meters, true) => by_path_all(positions, options.delta, options.tolerance),
        (unit, all) => {
            // [evo filters.py filter_pairs_by_angle]: np.deg2rad for δ and tol.
            let to_rad = if unit == DeltaUnit::Degrees {
                PI / 180.0
            } else {
                1.0
            };
            let delta = options.delta * to_rad;
            if all {
                by_angle_all(orientations, delta, options.tolerance * to_rad)
            } else {
                by_angle(orientations, delta)
            }
        }
    };
    if pairs.is_empty() {
        return Err(TrajectoryError::NoPairs { poses: n });
    }
    Ok(pairs)
}

/// Pairs of consecutive ids.
fn consecutive(ids: &[usize]) -> Vec<(usize, usize)> {
    ids.windows(2)
        .filter_map(|w| match w {
            [i, j] => Some((*i, *j)),
            _ => None,
        })
        .collect()
}

/// [evo filters.py filter_pairs_by_index].
fn by_index(n: usize, delta: usize, all_pairs: bool) -> Vec<(usize, usize)> {
    if all_pairs {
        (0..n.saturating_sub(delta))
            .map(|i| (i, i + delta))
            .collect()
    } else {
        let ids: Vec<usize> = (0..n).step_by(delta.max(1)).collect();
        consecutive(&ids)
    }
}

/// [evo filters.py filter_pairs_by_path], consecutive pairs.
fn by_path(positions: &[Vector3<f64>], delta: f64) -> Vec<(usize, usize)> {
    let mut ids = vec![0usize];
    let mut current_path = 0.0;
    for (i, w) in positions.windows(2).enumerate() {
        if let [previous, current] = w {
            current_path += (current - previous).norm();
            if current_path >= delta {
                ids.push(i + 1);
                current_path = 0.0;
            }
        }
    }
    consecutive(&ids)
}

/// [evo geometry.py accumulated_distances]: D₀ = 0, Dₖ = Dₖ₋₁ + ‖pₖ₋₁ − pₖ‖ (numpy's cumsum).
fn accumulated_distances(positions: &[Vector3<f64>]) -> Vec<f64> {
    let mut out = Vec::with_capacity(positions.len());
    let mut d = 0.0;
    out.push(d);
    for w in positions.windows(2) {
        if let [a, b] = w {
            d += (a - b).norm();
            out.push(d);
        }
    }
    out.truncate(positions.len());
    out
}

/// [evo filters.py filter_pairs_by_path], all pairs: for each i, argmin over j > i of
/// |(Dⱼ − Dᵢ) − δ| (the first index of the minimum, as numpy's argmin), kept within `tol`.
///
/// x(j) = (Dⱼ − Dᵢ) − δ is non-decreasing in j (rounding is monotone), so the minimum of |x|
/// is at the first j with x ≥ 0 or at the first j of the run of equal values just before it.
fn by_path_all(positions: &[Vector3<f64>], delta: f64, tol: f64) -> Vec<(usize, usize)> {
    let distances = accumulated_distances(positions);
    let mut pairs = Vec::new();
    for (i, &di) in distances.iter().enumerate() {
        let Some(tail) = distances.get(i + 1..) else {
            continue;
        };
        if tail.is_empty() {
            continue;
        }
        let x = |d: f64| (d - di) - delta;
        let k = tail.partition_point(|&d| x(d) < 0.0);
        let above = tail.get(k).map(|&d| (k, x(d)));
        let below = k.checked_sub(1).and_then(|b| tail.get(b)).map(|&d| {
            let xb = x(d);
            (tail.partition_point(|&e| x(e) < xb), xb)
        });
        let (candidate, value) = match (below, above) {
            (Some((b, xb)), Some((a, xa))) => {
                if -xb <= xa {
                    (b, xb)
                } else {
                    (a, xa)
                }
            }
            (Some(b), None) => b,
            (None, Some(a)) => a,
            (None, None) => continue,
        };
        if value.abs() > tol {
            continue;
        }
        pairs.push((i, candidate + i + 1));
    }
    pairs
}

/// [evo filters.py filter_pairs_by_angle], consecutive pairs.
fn by_angle(orientations: &[UnitQuat], delta: f64) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    let mut accumulated = 0.0;
    let mut start = 0usize;
    for (i, w) in orientations.windows(2).enumerate() {
        if let [a, b] = w {
            accumulated += geodesic_distance(a, b);
            if accumulated >= delta {
                pairs.push((start, i + 1));
                accumulated = 0.0;
                start = i + 1;
            }
        }
    }
    pairs
}

/// [evo filters.py filter_pairs_by_angle], all pairs: O(n²) over the cores.
fn by_angle_all(orientations: &[UnitQuat], delta: f64, tol: f64) -> Vec<(usize, usize)> {
    let (lower, upper) = (delta - tol, delta + tol);
    orientations
        .par_iter()
        .enumerate()
        .flat_map_iter(|(i, qi)| {
            let tail = orientations.get(i + 1..).unwrap_or(&[]);
            tail.iter().enumerate().filter_map(move |(k, qj)| {
                let angle = geodesic_distance(qi, qj);
                (lower <= angle && angle <= upper).then_some((i, i + 1 + k))
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// evo's all-pairs path search literally: a scan with numpy's argmin semantics.
    fn by_path_all_scan(positions: &[Vector3<f64>], delta: f64, tol: f64) -> Vec<(usize, usize)> {
        let d = accumulated_distances(positions);
        let mut pairs = vec![];
        for i in 0..d.len().saturating_sub(1) {
            let mut best = (usize::MAX, f64::INFINITY);
            for (k, &dj) in d[i + 1..].iter().enumerate() {
                let v = ((dj - d[i]) - delta).abs();
                if v < best.1 {
                    best = (k, v);
                }
            }
            if best.1 > tol {
                continue;
            }
            pairs.push((i, best.0 + i + 1));
        }
        pairs
    }

    #[test]
    fn the_binary_path_search_equals_evos_scan_including_ties_and_standstills() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        for _ in 0..200 {
            let n = rng.random_range(2..60);
            let mut p = Vector3::zeros();
            let positions: Vec<Vector3<f64>> = (0..n)
                .map(|_| {
                    // Steps of 0, 0.25 or 0.5 along x: exact sums, standstills and ties.
                    p.x += 0.25 * rng.random_range(0..3) as f64;
                    p
                })
                .collect();
            let delta = 0.25 * rng.random_range(0..8) as f64;
            let tol = [0.0, 0.1, 0.125, 1.0][rng.random_range(0..4)];
            assert_eq!(
                by_path_all(&positions, delta, tol),
                by_path_all_scan(&positions, delta, tol)
            );
        }
    }

    #[test]
    fn frame_pairs_are_evos() {
        assert_eq!(by_index(7, 3, false), vec![(0, 3), (3, 6)]);
        assert_eq!(by_index(7, 3, true), vec![(0, 3), (1, 4), (2, 5), (3, 6)]);
        assert_eq!(by_index(3, 5, true), vec![]);
        assert_eq!(by_index(1, 1, false), vec![]);
    }

    #[test]
    fn consecutive_path_pairs_restart_the_walk_at_each_id() {
        let positions: Vec<Vector3<f64>> = [0.0, 0.4, 0.8, 1.2, 1.3, 2.5]
            .iter()
            .map(|&x| Vector3::new(x, 0.0, 0.0))
            .collect();
        // 0 → 0.8 reaches 0.8 ≥ 0.75 at index 2; then 0.8 → 1.3 is 0.5, → 2.5 is 1.7 (index 5).
        assert_eq!(by_path(&positions, 0.75), vec![(0, 2), (2, 5)]);
    }

    #[test]
    fn angle_pairs_accumulate_consecutive_angles_or_match_all_pairs_within_the_tolerance() {
        let z = Vector3::z();
        let q: Vec<UnitQuat> = [0.0, 0.1, 0.2, 0.35, 0.5, 0.5]
            .iter()
            .map(|&a| UnitQuat::from_axis_angle(&z, a).unwrap())
            .collect();
        assert_eq!(by_angle(&q, 0.14), vec![(0, 2), (2, 3), (3, 4)]);
        let all = by_angle_all(&q, 0.15, 0.0101);
        assert_eq!(all, vec![(2, 3), (3, 4), (3, 5)]);
    }

    #[test]
    fn delta_and_tolerance_out_of_range_are_errors() {
        let p = vec![Vector3::zeros(); 3];
        let q = vec![UnitQuat::IDENTITY; 3];
        let bad_delta = [
            (0.0, DeltaUnit::Frames),
            (1.5, DeltaUnit::Frames),
            (-0.1, DeltaUnit::Meters),
            (3.2, DeltaUnit::Radians),
            (181.0, DeltaUnit::Degrees),
            (f64::NAN, DeltaUnit::Degrees),
        ]
        .map(|(delta, unit)| {
            let o = PairOptions {
                delta,
                unit,
                ..Default::default()
            };
            (o, EvaluationOption::Delta)
        });
        let bad_tolerance = PairOptions {
            tolerance: -1.0,
            ..Default::default()
        };
        for (o, option) in bad_delta
            .into_iter()
            .chain([(bad_tolerance, EvaluationOption::Tolerance)])
        {
            let got = select_pairs(&p, &q, &o);
            assert!(
                matches!(got, Err(TrajectoryError::InvalidOption { option: named, .. }) if named == option),
                "{o:?}: {got:?}"
            );
        }
        let o = PairOptions {
            delta: 5.0,
            ..Default::default()
        };
        assert_eq!(
            select_pairs(&p, &q, &o),
            Err(TrajectoryError::NoPairs { poses: 3 })
        );
    }
}

//! Summary statistics of an error sequence, as evo's `PE.get_statistic` computes them with
//! numpy (evo `core/metrics.py`), with compensated sums.
//!
//! ```text
//! rmse   = √(Σ eᵢ² / n)          sse = Σ eᵢ²          mean = Σ eᵢ / n
//! std    = √(Σ (eᵢ − mean)² / n)  (numpy's np.std: the population deviation, ddof = 0)
//! median = the middle value, or the mean of the two middle values for even n (np.median)
//! min, max
//! ```
//!
//! The sums are Neumaier's compensated sums, accurate to about one rounding whatever n, where
//! numpy's pairwise summation errs by O(ε log n): the two agree to ~1e-15 relative.

/// rmse, mean, median, std, min, max and sse of one error sequence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Statistics {
    /// √(Σ e² / n).
    pub rmse: f64,
    /// Σ e / n.
    pub mean: f64,
    /// The median (mean of the two middle values for even n).
    pub median: f64,
    /// The population standard deviation √(Σ (e − mean)² / n).
    pub std: f64,
    /// The smallest value.
    pub min: f64,
    /// The largest value.
    pub max: f64,
    /// Σ e².
    pub sse: f64,
}

/// Neumaier's compensated sum (Kahan–Babuška).
pub(crate) fn compensated_sum(values: impl Iterator<Item = f64>) -> f64 {
    let (mut sum, mut compensation) = (0.0_f64, 0.0_f64);
    for x in values {
        let t = sum + x;
        if sum.abs() >= x.abs() {
            compensation += (sum - t) + x;
        } else {
            compensation += (x - t) + sum;
        }
        sum = t;
    }
    sum + compensation
}

impl Statistics {
    /// The statistics of `values`; `None` when it is empty.
    ///
    /// NaN values would make every statistic NaN; the evaluation never produces them (its
    /// inputs are finite).
    pub fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        let n = values.len() as f64;
        let mean = compensated_sum(values.iter().copied()) / n;
        let sse = compensated_sum(values.iter().map(|e| e * e));
        let variance = compensated_sum(values.iter().map(|e| (e - mean) * (e - mean))) / n;
        let (min, max) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &e| {
                (lo.min(e), hi.max(e))
            });
        Some(Self {
            rmse: (sse / n).sqrt(),
            mean,
            median: median(values),
            std: variance.sqrt(),
            min,
            max,
            sse,
        })
    }

    /// The statistics of the values multiplied by `factor` > 0 (e.g. radians to degrees):
    /// every statistic scales by `factor`, `sse` by `factor²`.
    pub fn scaled(&self, factor: f64) -> Self {
        Self {
            rmse: self.rmse * factor,
            mean: self.mean * factor,
            median: self.median * factor,
            std: self.std * factor,
            min: self.min * factor,
            max: self.max * factor,
            sse: self.sse * factor * factor,
        }
    }
}

/// np.median: the middle order statistic, or the mean of the two middle ones, by selection
/// (O(n)) on a copy. Callers pass a non-empty `values` (the selection panics on an empty one).
pub(crate) fn median(values: &[f64]) -> f64 {
    let mut scratch = values.to_vec();
    let mid = scratch.len() / 2;
    let (below, upper, _) = scratch.select_nth_unstable_by(mid, f64::total_cmp);
    let upper = *upper;
    if values.len() % 2 == 1 {
        return upper;
    }
    let lower = below.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (lower + upper) / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_are_numpys_on_a_small_example() {
        // numpy: e = [3, 1, 4, 1, 5, 9]; rmse = sqrt(mean(e**2)), std = np.std(e).
        let e = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0];
        let s = Statistics::of(&e).unwrap();
        assert_eq!(s.sse, 133.0);
        assert!((s.rmse - (133.0_f64 / 6.0).sqrt()).abs() < 1e-15);
        assert!((s.mean - 23.0 / 6.0).abs() < 1e-15);
        assert_eq!(s.median, 3.5);
        let var = e.iter().map(|x| (x - 23.0 / 6.0).powi(2)).sum::<f64>() / 6.0;
        assert!((s.std - var.sqrt()).abs() < 1e-15);
        assert_eq!((s.min, s.max), (1.0, 9.0));
        assert_eq!(Statistics::of(&[2.0, 7.0, 1.0]).unwrap().median, 2.0);
        assert_eq!(Statistics::of(&[]), None);
    }

    #[test]
    fn the_compensated_sum_is_exact_where_a_naive_sum_loses_the_small_terms() {
        let mut v = vec![1.0e16];
        v.extend(std::iter::repeat_n(1.0, 1000));
        v.push(-1.0e16);
        assert_eq!(compensated_sum(v.iter().copied()), 1000.0);
        assert_ne!(v.iter().sum::<f64>(), 1000.0);
    }

    #[test]
    fn scaling_multiplies_every_statistic_and_sse_by_the_square() {
        let s = Statistics::of(&[0.5, 1.5]).unwrap().scaled(2.0);
        let t = Statistics::of(&[1.0, 3.0]).unwrap();
        assert_eq!(s, t);
    }
}

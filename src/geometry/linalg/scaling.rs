//! Exact rescaling by powers of two, read from and written into the IEEE 754 binary64 exponent
//! field: multiplying by 2^e changes only the exponent, so it is exact unless the result
//! over- or underflows, and results scaled back agree bit for bit with an unscaled computation
//! wherever that one neither over- nor underflows.

use nalgebra::Matrix3;

/// The biased exponent field of a binary64 value (0 for zero and subnormals, 2047 for
/// infinities and NaN).
fn biased_exponent(x: f64) -> i32 {
    ((x.to_bits() >> 52) & 0x7ff) as i32
}

/// The exponent e with |x|·2^−e ∈ [1, 2) for normal x, clamped to the normal range so that
/// 2^−e is representable; 0 for 0 and for non-finite x. Subnormals count as 2^−1022.
pub(crate) fn binary_exponent(x: f64) -> i32 {
    if x == 0.0 || !x.is_finite() {
        return 0;
    }
    (biased_exponent(x) - 1023).clamp(-1022, 1022)
}

/// ⌊log₂ x⌋ for finite x > 0, subnormal x included.
pub(crate) fn floor_log2(x: f64) -> i32 {
    match biased_exponent(x) {
        0 => biased_exponent(x * power_of_two(64)) - 1023 - 64,
        biased => biased - 1023,
    }
}

/// 2^e for e in the normal range [−1022, 1023] (exact; e outside is clamped into it).
pub(crate) fn power_of_two(e: i32) -> f64 {
    f64::from_bits(((e.clamp(-1022, 1023) + 1023) as u64) << 52)
}

/// x·2^e for any |e| ≤ 2046, in two exact steps, so that the result is right whenever it is
/// representable although 2^e itself may not be.
pub(crate) fn times_power_of_two(x: f64, e: i32) -> f64 {
    PowerOfTwo::new(e).times(x)
}

/// 2^e as two normal factors 2^⌊e/2⌋·2^(e − ⌊e/2⌋), for [`times_power_of_two`] on many values.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PowerOfTwo(f64, f64);

impl PowerOfTwo {
    #[inline]
    pub(crate) fn new(e: i32) -> Self {
        let half = e / 2;
        PowerOfTwo(power_of_two(half), power_of_two(e - half))
    }

    #[inline]
    pub(crate) fn times(self, x: f64) -> f64 {
        x * self.0 * self.1
    }
}

/// m·2^−e with e = ⌊log₂ max |mᵢⱼ|⌋, so that max |mᵢⱼ| ∈ [1, 2) afterwards: exact, and products
/// of two or three entries can then neither overflow nor underflow. A zero or non-finite m is
/// returned unchanged.
pub(crate) fn scaled_to_unit_range(m: &Matrix3<f64>) -> Matrix3<f64> {
    let magnitude = m.amax();
    if magnitude == 0.0 || !magnitude.is_finite() {
        return *m;
    }
    let down = PowerOfTwo::new(-floor_log2(magnitude));
    m.map(|x| down.times(x))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 2^e exactly, subnormal e included (`powi` underflows to 0 below 2^−1022 on the way).
    fn exact_power(e: i32) -> f64 {
        if e >= -1022 {
            power_of_two(e)
        } else {
            f64::from_bits(1_u64 << (e + 1074))
        }
    }

    #[test]
    fn floor_log2_is_exact_for_normal_and_subnormal_numbers() {
        for e in -1074..=1023 {
            let x = exact_power(e);
            assert_eq!(x.log2(), f64::from(e), "2^{e} is what it should be");
            assert_eq!(floor_log2(x), e, "2^{e}");
            // Just below the next power of two, where a rounded log2 would be off by one.
            if e < 1023 {
                let below = f64::from_bits(exact_power(e + 1).to_bits() - 1);
                assert_eq!(floor_log2(below), e, "below 2^{}", e + 1);
            }
        }
        assert_eq!(floor_log2(f64::MAX), 1023);
        assert_eq!(floor_log2(3.0), 1);
        assert_eq!(floor_log2(0.7), -1);
    }

    #[test]
    fn powers_of_two_scale_exactly_across_the_whole_exponent_range() {
        for e in -1022..=1023 {
            assert_eq!(power_of_two(e).log2(), f64::from(e), "2^{e}");
            assert_eq!(binary_exponent(power_of_two(e) * 1.5), e.min(1022));
        }
        // x·2^e correct whenever representable, although 2^e itself is not.
        assert_eq!(
            times_power_of_two(exact_power(-1000), 2000),
            exact_power(1000)
        );
        assert_eq!(
            times_power_of_two(exact_power(1000), -2000),
            exact_power(-1000)
        );
        assert_eq!(times_power_of_two(3.0, -1074), f64::from_bits(3));
        assert_eq!(binary_exponent(0.0), 0);
        assert_eq!(binary_exponent(f64::NAN), 0);
        assert_eq!(binary_exponent(5e-324), -1022);
    }

    #[test]
    fn scaled_matrices_have_their_largest_entry_in_one_to_two() {
        for magnitude in [5e-324, 1e-300, 0.3, 1.0, 1.999, 7.0, 1e300, f64::MAX] {
            let m = Matrix3::new(0.5, -1.0, 0.25, 0.0, 0.125, -0.75, 1.0, 0.5, 0.0) * magnitude;
            let scaled = scaled_to_unit_range(&m);
            assert!(
                (1.0..2.0).contains(&scaled.amax()),
                "{magnitude:e}: {scaled}"
            );
            // Exact: the ratios of the entries are kept bit for bit (where m has no subnormals).
            if magnitude >= 1e-300 {
                let f = scaled.amax() / m.amax();
                assert_eq!(scaled, m * f, "{magnitude:e}");
            }
        }
        assert_eq!(scaled_to_unit_range(&Matrix3::zeros()), Matrix3::zeros());
        let infinite = Matrix3::from_element(f64::INFINITY);
        assert_eq!(scaled_to_unit_range(&infinite), infinite);
    }
}

//! Branch-free `atan2` for the batch kernels, and the dispatch that compiles a kernel for AVX2
//! when the CPU has it.
//!
//! glibc's `atan2` is accurate but scalar and opaque to LLVM: a loop that calls it cannot be
//! vectorised, and it was two thirds of the instructions of the geodesic kernel. The functions
//! here are Cephes' `atan` (S. L. Moshier, the rational approximation also used by Go's
//! `math.Atan`: peak relative error 1.8e-16 on IEEE doubles) with its range reduction written as
//! selects instead of branches, so that a loop over them vectorises. Only `+ − × ÷ √`-class IEEE
//! operations are used, each correctly rounded, so the result is bit-identical whichever
//! instruction set a kernel is compiled for (Rust never contracts `a·b + c` into an FMA by
//! itself).
//!
//! The accuracy against glibc (≤ 2 ulp over millions of arguments, exact at the special values)
//! is tested below.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// Cephes' split of [0, 1]: atan(t) directly below, π/4 + atan((t − 1)/(t + 1)) above.
const SPLIT: f64 = 0.66;
/// π/2 − `FRAC_PI_2`: the part of π/2 below the last bit of the double (Cephes `MOREBITS`).
const PIO2_LO: f64 = 6.123_233_995_736_766e-17;

/// Cephes' rational approximation of atan on |t| ≤ 0.66: t + t·z·P(z)/Q(z), z = t².
#[inline(always)]
fn atan_kernel(t: f64) -> f64 {
    const P0: f64 = -8.750_608_600_031_904e-1;
    const P1: f64 = -1.615_753_718_733_365e1;
    const P2: f64 = -7.500_855_792_314_705e1;
    const P3: f64 = -1.228_866_684_490_136_2e2;
    const P4: f64 = -6.485_021_904_942_025e1;
    const Q0: f64 = 2.485_846_490_142_306_3e1;
    const Q1: f64 = 1.650_270_098_316_988_6e2;
    const Q2: f64 = 4.328_810_604_912_903e2;
    const Q3: f64 = 4.853_903_996_359_137e2;
    const Q4: f64 = 1.945_506_571_482_614e2;
    let z = t * t;
    let p = (((P0 * z + P1) * z + P2) * z + P3) * z + P4;
    let q = ((((z + Q0) * z + Q1) * z + Q2) * z + Q3) * z + Q4;
    t * (z * p / q) + t
}

/// atan(y / x) ∈ [0, π/2] for y, x ≥ 0 (finite, or NaN, which propagates); 0 when both are 0.
#[inline(always)]
pub fn atan2_nonneg(y: f64, x: f64) -> f64 {
    // Swap to a ratio in [0, 1]; then Cephes' reduction atan(t) = π/4 + atan((t − 1)/(t + 1))
    // above 0.66, with the ratio never formed: (mn − mx)/(mn + mx).
    let swap = y > x;
    let (mn, mx) = if swap { (x, y) } else { (y, x) };
    let upper = mn > SPLIT * mx;
    let num = if upper { mn - mx } else { mn };
    let den = if upper { mn + mx } else { mx };
    // den = 0 only when mx = 0, and then mn is 0 (or NaN, which must propagate).
    let t = if den == 0.0 { num } else { num / den };
    let a = atan_kernel(t);
    let r = if upper {
        FRAC_PI_4 + (a + 0.5 * PIO2_LO)
    } else {
        a
    };
    if swap { (FRAC_PI_2 - r) + PIO2_LO } else { r }
}

/// `y.atan2(x)` for finite arguments (NaN propagates), within 2 ulp of glibc's, with the same
/// signed zeros and ±π at `(±0, −0)`.
#[inline(always)]
pub fn atan2(y: f64, x: f64) -> f64 {
    let r = atan2_nonneg(y.abs(), x.abs());
    let r = if x.is_sign_negative() {
        (PI - r) + 2.0 * PIO2_LO
    } else {
        r
    };
    r.copysign(y)
}

/// Defines `$name` as `$generic` compiled twice, for the baseline target and for AVX2 + FMA,
/// and chooses at run time (std caches the CPUID test). `$generic` must be `#[inline(always)]`
/// so that it is compiled inside each variant.
macro_rules! multiversion {
    (
        $(#[$attr:meta])*
        $vis:vis fn $name:ident($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)? => $generic:path
    ) => {
        $(#[$attr])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2,fma")]
                fn avx2($($arg: $ty),*) $(-> $ret)? {
                    $generic($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
                {
                    // SAFETY: the CPU has just been found to support AVX2 and FMA, the only
                    // requirement of a `target_feature` function.
                    return unsafe { avx2($($arg),*) };
                }
            }
            $generic($($arg),*)
        }
    };
}
pub(crate) use multiversion;

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Distance in units in the last place (of the larger magnitude).
    fn ulps(a: f64, b: f64) -> f64 {
        if a == b {
            return 0.0;
        }
        let scale = a.abs().max(b.abs());
        let ulp = f64::EPSILON * 2f64.powi(scale.log2().floor() as i32);
        (a - b).abs() / ulp.max(f64::MIN_POSITIVE)
    }

    #[test]
    fn atan2_matches_glibc_within_two_ulp_over_random_arguments_of_every_scale() {
        let mut rng = ChaCha8Rng::seed_from_u64(20261213);
        let mut worst: f64 = 0.0;
        for _ in 0..2_000_000 {
            let e1: i32 = rng.random_range(-40..40);
            let e2: i32 = rng.random_range(-40..40);
            let y = rng.random_range(-1.0..1.0) * 2f64.powi(e1);
            let x = rng.random_range(-1.0..1.0) * 2f64.powi(e2);
            let (got, want) = (atan2(y, x), y.atan2(x));
            let u = ulps(got, want);
            assert!(
                u <= 2.0,
                "atan2({y:e}, {x:e}) = {got:e}, glibc {want:e} ({u} ulp)"
            );
            worst = worst.max(u);
        }
        // It is a real approximation, not a call to glibc: some results differ.
        assert!(worst > 0.0);
    }

    #[test]
    fn atan2_is_accurate_at_the_reduction_boundaries_and_for_nearly_equal_arguments() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..200_000 {
            let x: f64 = rng.random_range(0.5..2.0);
            for ratio in [SPLIT, 1.0, 1.0 / SPLIT] {
                let y = x * ratio * (1.0 + rng.random_range(-1e-6..1e-6));
                for (sy, sx) in [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)] {
                    let (got, want) = (atan2(sy * y, sx * x), (sy * y).atan2(sx * x));
                    assert!(ulps(got, want) <= 2.0, "atan2({y}, {x})");
                }
            }
        }
    }

    #[test]
    fn atan2_has_the_ieee_special_values_for_zeros_and_tiny_ratios() {
        for (y, x) in [
            (0.0, 0.0),
            (-0.0, 0.0),
            (0.0, -0.0),
            (-0.0, -0.0),
            (0.0, 1.0),
            (-0.0, 1.0),
            (0.0, -1.0),
            (-0.0, -1.0),
            (1.0, 0.0),
            (1.0, -0.0),
            (-1.0, 0.0),
            (-1.0, -0.0),
            (1.0, 1.0),
            (-1.0, -1.0),
            (1e-300, 1.0),
            (5e-324, 1.0),
            (1.0, 1e-300),
            (1e-12, 1.0),
            (1e-12, -1.0),
        ] {
            let (got, want) = (atan2(y, x), f64::atan2(y, x));
            assert!(
                got.to_bits() == want.to_bits() || ulps(got, want) <= 1.0,
                "atan2({y:e}, {x:e}) = {got:e}, glibc {want:e}"
            );
            assert_eq!(got.is_sign_negative(), want.is_sign_negative(), "{y} {x}");
        }
        assert!(atan2(f64::NAN, 1.0).is_nan());
        assert!(atan2(1.0, f64::NAN).is_nan());
        assert!(atan2_nonneg(f64::NAN, 0.0).is_nan());
    }

    #[test]
    fn atan2_nonneg_is_atan_of_the_ratio_on_the_whole_quadrant() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for _ in 0..500_000 {
            let y: f64 = rng.random_range(0.0..2.0);
            let x: f64 = rng.random_range(0.0..2.0);
            assert!(ulps(atan2_nonneg(y, x), y.atan2(x)) <= 2.0, "{y} {x}");
        }
    }
}

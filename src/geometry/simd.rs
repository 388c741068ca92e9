//! Which instructions the hand-written lane kernels (the chordal mean's passes, the 4×4 lane
//! squarings) run with, chosen at run time, and [`lane_kernel!`], which compiles one kernel
//! for each.
//!
//! A kernel is written once with 256-bit AVX2 and FMA intrinsics and compiled twice: for AVX2
//! and FMA, and for the same with AVX-512F/VL enabled. The second runs the same 256-bit
//! operations in the same order (LLVM never reorders or contracts floating-point operations by
//! itself) but has the 32 vector registers of the EVEX encoding instead of 16, so a kernel that
//! keeps fifteen accumulators and four broadcast constants in registers (the moments pass) no
//! longer spills them to the stack on every group of four rotations. Every variant gives the
//! same bits as the portable code (tested per variant).

/// The instruction sets a lane kernel can run with, in increasing order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Simd {
    /// No intrinsics: the portable code.
    Portable,
    /// AVX2 + FMA (16 vector registers).
    Avx2,
    /// The AVX2 kernels with AVX-512F/VL enabled: the same 256-bit operations, 32 registers.
    Avx512Vl,
}

impl Simd {
    /// The widest level this CPU runs (std caches the CPUID test: a load and a compare).
    pub(crate) fn detect() -> Simd {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx2") && has!("fma") {
                return if has!("avx512f") && has!("avx512vl") {
                    Simd::Avx512Vl
                } else {
                    Simd::Avx2
                };
            }
        }
        Simd::Portable
    }

    /// Every level this CPU runs, portable first: the variants a test compares.
    #[cfg(test)]
    pub(crate) fn available() -> Vec<Simd> {
        let top = Simd::detect();
        [Simd::Portable, Simd::Avx2, Simd::Avx512Vl]
            .into_iter()
            .filter(|&s| s <= top)
            .collect()
    }
}

/// Defines the kernel `fn $narrow…` twice: `$narrow` for AVX2 + FMA ([`Simd::Avx2`]) and
/// `$wide` with AVX-512F/VL as well ([`Simd::Avx512Vl`]), from one body. A caller may call
/// `$wide` only where [`Simd::detect`] is `Avx512Vl`, `$narrow` where it is at least `Avx2`.
///
/// ```text
/// lane_kernel! {
///     /// docs
///     pub(super) fn block_sin2 / block_sin2_wide(block: &[UnitQuat], …) -> f64 { … }
/// }
/// ```
macro_rules! lane_kernel {
    ($(#[$attr:meta])* $vis:vis fn $narrow:ident / $wide:ident $($rest:tt)*) => {
        $(#[$attr])*
        #[target_feature(enable = "avx2,fma")]
        $vis fn $narrow $($rest)*

        $(#[$attr])*
        #[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
        $vis fn $wide $($rest)*
    };
}
pub(crate) use lane_kernel;

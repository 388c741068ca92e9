//! Which instructions the hand-written lane kernels (the chordal mean's passes, the 4×4 lane
//! squarings) run with, chosen at run time, [`lane_kernel!`], which compiles one kernel for
//! each, and [`call_kernel!`], which calls the variant of a level.
//!
//! A kernel is written once with 256-bit AVX2 and FMA intrinsics and compiled twice: for AVX2
//! and FMA, and for the same with AVX-512F/VL enabled. The second runs the same 256-bit
//! operations in the same order (LLVM never reorders or contracts floating-point operations by
//! itself) but has the 32 vector registers of the EVEX encoding instead of 16, so a kernel that
//! keeps fifteen accumulators and four broadcast constants in registers (the moments pass) no
//! longer spills them to the stack on every group of four rotations. Every variant gives the
//! same bits as the portable code (tested per variant). (Outside the loops LLVM may copy a
//! result with 512-bit moves and permutes; no arithmetic is done on 512-bit registers.) The
//! kernels that do compute on 512-bit registers are written for them, for [`Level::Avx512Vl`]
//! only: the eight-lane squarings (`linalg::dominant`) and the two-block and eight-set passes
//! (`mean::passes`).
//!
//! rustfmt does not format the inside of a macro call: the kernels inside [`lane_kernel!`] are
//! formatted by hand, as rustfmt formats functions.

/// A level of [`Simd`], in increasing order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(crate) enum Level {
    /// No intrinsics: the portable code.
    Portable,
    /// AVX2 + FMA (16 vector registers).
    Avx2,
    /// The AVX2 kernels with AVX-512F/VL enabled: the same 256-bit operations, 32 registers.
    Avx512Vl,
}

/// A level that this CPU runs: made only by [`Simd::detect`] (and, in tests, by
/// [`Simd::available`]), so the `target_feature` functions of any `Simd`'s level may be called
/// (the only requirement of their `unsafe`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) struct Simd(Level);

impl Simd {
    /// The widest level this CPU runs (std caches the CPUID test: a load and a compare).
    pub(crate) fn detect() -> Simd {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx2") && has!("fma") {
                return Simd(if has!("avx512f") && has!("avx512vl") {
                    Level::Avx512Vl
                } else {
                    Level::Avx2
                });
            }
        }
        Simd(Level::Portable)
    }

    /// This level.
    pub(crate) fn level(self) -> Level {
        self.0
    }

    /// Every level this CPU runs, portable first: the variants a test compares.
    #[cfg(test)]
    pub(crate) fn available() -> Vec<Simd> {
        let top = Simd::detect().0;
        [Level::Portable, Level::Avx2, Level::Avx512Vl]
            .into_iter()
            .filter(|&l| l <= top)
            .map(Simd)
            .collect()
    }
}

/// Defines the kernel `fn $narrow…` twice: `$narrow` for AVX2 + FMA ([`Level::Avx2`]) and
/// `$wide` with AVX-512F/VL as well ([`Level::Avx512Vl`]), from one body; call them with
/// [`call_kernel!`].
///
/// ```text
/// lane_kernel! {
///     /// docs
///     pub(super) fn block_sin2 / block_sin2_wide(block: &[UnitQuat], …) -> f64 { … }
/// }
/// ```
#[cfg(target_arch = "x86_64")]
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
#[cfg(target_arch = "x86_64")]
pub(crate) use lane_kernel;

/// `Some` of the variant of a [`lane_kernel!`] for the level of `$simd` (a [`Simd`]) called on
/// the arguments (local variables), `None` at [`Level::Portable`].
#[cfg(target_arch = "x86_64")]
macro_rules! call_kernel {
    ($simd:expr, $narrow:path, $wide:path, ($($arg:ident),* $(,)?)) => {{
        use $crate::geometry::simd::{Level, Simd};
        let simd: Simd = $simd;
        match simd.level() {
            // SAFETY: a `Simd` is made only by `Simd::detect` (or from the levels below it):
            // the CPU has the features of the variant called, the only requirement of a
            // `target_feature` function.
            Level::Avx512Vl => Some(unsafe { $wide($($arg),*) }),
            Level::Avx2 => Some(unsafe { $narrow($($arg),*) }),
            Level::Portable => None,
        }
    }};
}
#[cfg(target_arch = "x86_64")]
pub(crate) use call_kernel;

//! The dominant eigenpair of a symmetric positive semi-definite 4×4 matrix by repeated
//! squaring, with a certificate that the largest eigenvalue is simple — the fast path of the
//! chordal rotation mean, where a full Jacobi decomposition ([`super::symmetric_eigen`]) costs
//! four times as much and is needed only when the top of the spectrum is (nearly) tied.
//!
//! ```text
//! P₀ = A / tr A,   P_{k+1} = P_k² / tr(P_k²)          (eigenvalues μᵢ = λᵢ^(2^k) / Σ λⱼ^(2^k))
//! tr(P_k²) = Σ μᵢ² = 1 − Σ_{i≠j} μᵢμⱼ,  so 1 − tr(P_k²) ≈ 2 μ₂/μ₁ once μ₁ ≈ 1
//! ```
//!
//! The iteration stops [`EXTRA_SQUARINGS`] squarings after 1 − tr(P_k²) ≤ [`RANK_ONE_TOL`]
//! (μ₂/μ₁ ≲ 5e-5, then ≲ 2.5e-9, 6e-18, 4e-35): P is then e₁e₁ᵀ to round-off, and its column
//! with the largest diagonal entry (e₁ⱼ² ≥ ¼) is e₁ to a few ε. λ₁ is the Rayleigh quotient
//! e₁ᵀAe₁.
//!
//! **Certificate.** Stopping after at most [`MAX_SQUARINGS`] = 24 squarings means
//! (λ₂/λ₁)^(2^24) ≲ 1e-4, i.e. (λ₁ − λ₂)/λ₁ ≳ 5.5e-7. A tie cannot pass for a gap through
//! rounding: each squaring rounds P to ≈ 4ε relative, and an ε-level difference between tied
//! eigenvalues grows to (1 + ε)^(2^24) ≈ 1 + 4e-9 in 24 squarings, far from 1e4. So `Some`
//! certifies a simple λ₁ with a relative gap far above the tie tolerance of the chordal mean
//! (1e-10); `None` (no convergence, or a matrix that is not finite with a positive trace)
//! sends the caller to the Jacobi decomposition.
//!
//! **Accuracy.** The rounding of squaring k perturbs e₁ by ≈ 4ε over the relative gap of
//! P_k², which doubles (at least) with every squaring: in all ≈ 8ε/gap_rel, the same order as
//! the ε‖A‖/gap of Jacobi or LAPACK's `syevd`. For graded matrices such as the chordal mean's
//! A = W e₀e₀ᵀ + O(s·W) + O(s²·W) (a cluster of spread s in the frame of one of its rotations)
//! the small components of e₁ (≈ s) come out relatively accurate, as every product keeps the
//! grading.
//!
//! **Several matrices at once.** One matrix's squarings are a chain of dependent products whose
//! latency sets the cost (≈ 7 squarings for a 10-rotation set); [`dominant_rows_psd4`] runs four
//! chains in the lanes of one AVX2 register, each with its own scaling and stopping rule, so that
//! every lane's result is bit for bit the one-matrix result (tested, for every variant this CPU
//! has). The lanes run where the CPU has AVX2 and FMA (`geometry::simd`; the kernel uses no
//! fused multiply-add, the level is the passes' one), in a second variant with AVX-512VL's 32
//! registers, which keeps the ten entries of four matrices and their squares in registers;
//! elsewhere the matrices are squared one after the other, with the same bits. Where the CPU
//! has AVX-512, [`dominant_rows_upper_wide`] squares eight matrices in the lanes of 512-bit
//! registers (the same operations lane by lane, so again the same bits). The chordal means of many
//! small sets ([`crate::geometry::mean::rotation_means`]) are solved this way.

// Indexing here is over fixed-size 4-vectors and 4×4 matrices with loop counters bounded by
// their size, never with request data: the crate-wide `indexing_slicing` lint is relaxed for
// this module, as in `eigen` and `mean`.
#![allow(clippy::indexing_slicing)]

use super::scaling::{floor_log2, power_of_two};
#[cfg(target_arch = "x86_64")]
use crate::geometry::simd::call_kernel;
use crate::geometry::simd::{Level, Simd};
use nalgebra::{Matrix4, Vector4};

/// Stop [`EXTRA_SQUARINGS`] squarings after 1 − tr(P²) ≤ this (μ₂/μ₁ ≲ 5e-5): measurable
/// far above round-off (≈ 1e-16), and small enough that two more squarings leave μ₂/μ₁ ≲ 6e-18.
const RANK_ONE_TOL: f64 = 1e-4;

/// Squarings after the rank-one test passes (μ₂/μ₁: 5e-5 → 2.5e-9 → 6e-18 → 4e-35; the
/// first of the three is the squaring that measured it).
const EXTRA_SQUARINGS: usize = 2;

/// Squarings at most: (λ₂/λ₁)^(2^24) ≤ 1e-4 needs a relative gap ≥ 5.5e-7 (see the module
/// documentation); a smaller gap is left to Jacobi.
const MAX_SQUARINGS: usize = 24;

/// P²·scale for a symmetric P given by its rows: row i of P² is Σₖ pᵢₖ·(row k), summed as a
/// tree, then multiplied by the power of two `scale` (exact). The squarings form a chain, so
/// its latency is what counts: no division on it.
#[inline(always)]
fn square(p: &Rows, scale: f64) -> Rows {
    // Plain loops, not `array::from_fn`: its closure is not always inlined.
    let mut q = [[0.0_f64; 4]; 4];
    for (qi, pi) in q.iter_mut().zip(p) {
        for (j, x) in qi.iter_mut().enumerate() {
            *x =
                ((pi[0] * p[0][j] + pi[1] * p[1][j]) + (pi[2] * p[2][j] + pi[3] * p[3][j])) * scale;
        }
    }
    q
}

/// The trace of a 4×4 matrix.
#[inline(always)]
fn trace(p: &Rows) -> f64 {
    (p[0][0] + p[1][1]) + (p[2][2] + p[3][3])
}

/// A symmetric 4×4 matrix by rows.
type Rows = [[f64; 4]; 4];

/// The squarings from `p` (of trace in [1, 2)) with the stopping rule of the module
/// documentation: the last P (up to a power of two) when it converged, `None` after
/// [`MAX_SQUARINGS`]. `square(p, s)` is P²·s and `trace` the trace, on any representation of
/// the rows.
///
/// Scaling: P_{k+1} = P_k²·2^(−c_k), with c_k taken from the trace of P_{k−1}, not of P_k, so
/// that it is known before the squaring of P_k starts and stays off the chain of squarings.
/// With τ = log₂ tr P and eₖ = ⌊τₖ⌋: tr(P²) ∈ [tr(P)²/4, tr(P)²] for a PSD P gives
/// τₖ ∈ [Aₖ − 2, Aₖ + 2) for Aₖ = 2eₖ₋₁ − cₖ₋₁, and cₖ = 2Aₖ then keeps every τₖ₊₁ in
/// [−6, 4): no entry can overflow, and none that matters can underflow. Being powers of two,
/// the scalings change no digit of any entry or of the ratio tested.
#[inline(always)]
fn squarings<R: Copy>(
    mut p: R,
    square: impl Fn(&R, f64) -> R,
    trace: impl Fn(&R) -> f64,
) -> Option<R> {
    let mut tp = trace(&p);
    let mut e = floor_log2(tp);
    let mut c = 2 * e;
    let mut extra = None;
    for _ in 0..MAX_SQUARINGS {
        let q = square(&p, power_of_two(-c));
        let tq = trace(&q);
        // tr(P²)/tr(P)² = Σ μᵢ² for the trace-normalised eigenvalues μ of P, from the scaled
        // traces: tr(P²) = tq·2^c, tr(P) = m·2^e (off the chain of squarings).
        let m2 = {
            let m = tp * power_of_two(-e);
            m * m
        };
        let t2 = tq * power_of_two(c - 2 * e);
        c = 2 * (2 * e - c);
        p = q;
        tp = tq;
        e = floor_log2(tq);
        match extra {
            Some(0) => return Some(p),
            Some(n) => extra = Some(n - 1),
            // 1 − tr(P²)/tr(P)² ≤ tol, without the division's latency.
            None if m2 - t2 <= RANK_ONE_TOL * m2 => extra = Some(EXTRA_SQUARINGS - 1),
            None => {}
        }
    }
    None
}

/// The squarings on AVX2 registers, one row per register: [`square`]'s and [`trace`]'s
/// operations in their order (bit-identical).
/// The per-lane helpers of the lane squarings for one register type (`__m256d` in `avx2`,
/// `__m512d` in `avx512`) and its operations: the same operations at either width, so each lane
/// is bit for bit the one-matrix squaring.
#[cfg(target_arch = "x86_64")]
macro_rules! lane_helpers {
    (
        $features:literal, $reg:ty, $ireg:ty,
        mul: $mul:ident, add: $add:ident, add_epi64: $add_epi64:ident,
        sub_epi64: $sub_epi64:ident, srli_epi64: $srli:ident, slli_epi64: $slli:ident,
        set1_epi64: $set1_epi64:ident, castpd_si: $castpd_si:ident, castsi_pd: $castsi_pd:ident
    ) => {
        /// Entry (I, J) of P²·s in every lane, as [`super::square`] forms it:
        /// ((pᵢ₀·p₀ⱼ + pᵢ₁·p₁ⱼ) + (pᵢ₂·p₂ⱼ + pᵢ₃·p₃ⱼ))·s.
        #[target_feature(enable = $features)]
        fn entry<const I: usize, const J: usize>(p: &[$reg; 10], s: $reg) -> $reg {
            let t = |k: usize, l: usize| $mul(p[sym(I, k)], p[sym(l, J)]);
            let sum = $add($add(t(0, 0), t(1, 1)), $add(t(2, 2), t(3, 3)));
            $mul(sum, s)
        }

        /// The exponent ⌊log₂ x⌋ of each lane's positive normal x, as an integer.
        #[target_feature(enable = $features)]
        fn exponent(x: $reg) -> $ireg {
            $sub_epi64($srli::<52>($castpd_si(x)), $set1_epi64(1023))
        }

        /// 2^e in each lane, for e in the normal range (which every lane's scale stays in: see
        /// [`super::squarings`]).
        #[target_feature(enable = $features)]
        fn power_of_two(e: $ireg) -> $reg {
            $castsi_pd($slli::<52>($add_epi64(e, $set1_epi64(1023))))
        }

        /// (p₀₀ + p₁₁) + (p₂₂ + p₃₃) in every lane.
        #[target_feature(enable = $features)]
        fn trace_lanes(p: &[$reg; 10]) -> $reg {
            $add($add(p[0], p[4]), $add(p[7], p[9]))
        }

        /// P²·2⁻ᶜ by its upper triangle, and its trace.
        #[target_feature(enable = $features)]
        fn squared(p: &[$reg; 10], c: $ireg, zero: $ireg) -> ([$reg; 10], $reg) {
            let s = power_of_two($sub_epi64(zero, c));
            let q = [
                entry::<0, 0>(p, s),
                entry::<0, 1>(p, s),
                entry::<0, 2>(p, s),
                entry::<0, 3>(p, s),
                entry::<1, 1>(p, s),
                entry::<1, 2>(p, s),
                entry::<1, 3>(p, s),
                entry::<2, 2>(p, s),
                entry::<2, 3>(p, s),
                entry::<3, 3>(p, s),
            ];
            let tq = trace_lanes(&q);
            (q, tq)
        }

        /// tr(P)² and tr(P²) from the scaled traces, as in `squarings` (m² and t₂ of its rank-one
        /// test), and the next squaring's exponents c and e.
        #[target_feature(enable = $features)]
        fn scaled_traces(
            tp: $reg,
            tq: $reg,
            e: $ireg,
            c: $ireg,
            zero: $ireg,
        ) -> ($reg, $reg, $ireg, $ireg) {
            let m = $mul(tp, power_of_two($sub_epi64(zero, e)));
            let m2 = $mul(m, m);
            let t2 = $mul(tq, power_of_two($sub_epi64(c, $add_epi64(e, e))));
            let a = $sub_epi64($add_epi64(e, e), c);
            (m2, t2, $add_epi64(a, a), exponent(tq))
        }
    };
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{EXTRA_SQUARINGS, LANES, MAX_SQUARINGS, RANK_ONE_TOL, Rows, Sym, squarings, sym};
    use crate::geometry::simd::lane_kernel;
    use std::arch::x86_64::{
        __m256d, __m256i, _CMP_LE_OQ, _mm_add_sd, _mm_cvtsd_f64, _mm_hadd_pd, _mm_unpackhi_pd,
        _mm256_add_epi64, _mm256_add_pd, _mm256_and_si256, _mm256_blend_pd, _mm256_blendv_epi8,
        _mm256_blendv_pd, _mm256_castpd_si256, _mm256_castpd256_pd128, _mm256_castsi256_pd,
        _mm256_cmp_pd, _mm256_cmpeq_epi64, _mm256_extractf128_pd, _mm256_loadu_pd,
        _mm256_movemask_pd, _mm256_mul_pd, _mm256_permute4x64_pd, _mm256_set1_epi64x,
        _mm256_set1_pd, _mm256_setzero_pd, _mm256_setzero_si256, _mm256_slli_epi64,
        _mm256_srli_epi64, _mm256_storeu_pd, _mm256_sub_epi64, _mm256_sub_pd,
    };

    type Regs = [__m256d; 4];

    /// Row i of P²·s = ((pᵢ₀·p₀ + pᵢ₁·p₁) + (pᵢ₂·p₂ + pᵢ₃·p₃))·s.
    #[target_feature(enable = "avx2")]
    fn row(pi: __m256d, p: &Regs, s: __m256d) -> __m256d {
        let b0 = _mm256_permute4x64_pd::<0x00>(pi);
        let b1 = _mm256_permute4x64_pd::<0x55>(pi);
        let b2 = _mm256_permute4x64_pd::<0xAA>(pi);
        let b3 = _mm256_permute4x64_pd::<0xFF>(pi);
        let sum = _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(b0, p[0]), _mm256_mul_pd(b1, p[1])),
            _mm256_add_pd(_mm256_mul_pd(b2, p[2]), _mm256_mul_pd(b3, p[3])),
        );
        _mm256_mul_pd(sum, s)
    }

    #[target_feature(enable = "avx2")]
    fn square(p: &Regs, scale: f64) -> Regs {
        let s = _mm256_set1_pd(scale);
        [
            row(p[0], p, s),
            row(p[1], p, s),
            row(p[2], p, s),
            row(p[3], p, s),
        ]
    }

    /// (p₀₀ + p₁₁) + (p₂₂ + p₃₃), the diagonal gathered by blends.
    #[target_feature(enable = "avx2")]
    fn trace(p: &Regs) -> f64 {
        let diagonal = _mm256_blend_pd::<0b1000>(
            _mm256_blend_pd::<0b0100>(_mm256_blend_pd::<0b0010>(p[0], p[1]), p[2]),
            p[3],
        );
        let lo = _mm256_castpd256_pd128(diagonal);
        let hi = _mm256_extractf128_pd::<1>(diagonal);
        let pairs = _mm_hadd_pd(lo, hi);
        _mm_cvtsd_f64(_mm_add_sd(pairs, _mm_unpackhi_pd(pairs, pairs)))
    }

    lane_helpers! {
        "avx2", __m256d, __m256i,
        mul: _mm256_mul_pd, add: _mm256_add_pd, add_epi64: _mm256_add_epi64,
        sub_epi64: _mm256_sub_epi64, srli_epi64: _mm256_srli_epi64,
        slli_epi64: _mm256_slli_epi64, set1_epi64: _mm256_set1_epi64x,
        castpd_si: _mm256_castpd_si256, castsi_pd: _mm256_castsi256_pd
    }

    lane_kernel! {
    /// [`super::squarings`] on four matrices, one per lane: the same products, traces,
    /// scalings and rank-one test, so each lane's P is bit for bit the one [`super::squarings`]
    /// returns for that matrix, taken from the squaring at which it would return it. A lane
    /// that has stopped goes on squaring (its P is saved when it stops), so nothing in the
    /// loop depends on one lane; `None` for the lanes not `active` or not converged.
    pub(super) fn lanes_avx2 / lanes_avx2_wide(
        p: &Sym,
        active: [bool; LANES],
    ) -> [Option<Rows>; LANES] {
        // SAFETY: each entry is four contiguous f64; loadu has no alignment requirement.
        let mut p: [__m256d; 10] = p.map(|e| unsafe { _mm256_loadu_pd(e.as_ptr()) });
        let zero = _mm256_setzero_si256();
        let tol = _mm256_set1_pd(RANK_ONE_TOL);
        // "Never passed" is far below any squaring count, so passed + EXTRA never equals k.
        let never = _mm256_set1_epi64x(-1024);
        let extra = _mm256_set1_epi64x(EXTRA_SQUARINGS as i64);
        let mut tp = trace_lanes(&p);
        let mut e = exponent(tp);
        let mut c = _mm256_add_epi64(e, e);
        let mut passed = never;
        let mut out: [Option<Rows>; LANES] = [None; LANES];
        let mut finished = 0;
        let mut kept = [_mm256_setzero_pd(); 10];
        let all = (1 << LANES) - 1;
        let inactive = (0..LANES).fold(0, |m, l| if active[l] { m } else { m | 1 << l });
        for k in 0..MAX_SQUARINGS {
            let (q, tq) = squared(&p, c, zero);
            // tr(P²)/tr(P)² from the scaled traces, as in `squarings`.
            let (m2, t2, next_c, next_e) = scaled_traces(tp, tq, e, c, zero);
            (c, e) = (next_c, next_e);
            let test = _mm256_castpd_si256(_mm256_cmp_pd::<_CMP_LE_OQ>(
                _mm256_sub_pd(m2, t2),
                _mm256_mul_pd(tol, m2),
            ));
            let first = _mm256_and_si256(_mm256_cmpeq_epi64(passed, never), test);
            let kv = _mm256_set1_epi64x(k as i64);
            passed = _mm256_blendv_epi8(passed, kv, first);
            let stops =
                _mm256_castsi256_pd(_mm256_cmpeq_epi64(_mm256_add_epi64(passed, extra), kv));
            // A lane stops at most once: its P is kept from then on (no branch on it).
            for (kept, qe) in kept.iter_mut().zip(&q) {
                *kept = _mm256_blendv_pd(*kept, *qe, stops);
            }
            finished |= _mm256_movemask_pd(stops);
            p = q;
            tp = tq;
            if (finished | inactive) == all {
                break;
            }
        }
        let mut saved = [[0.0_f64; LANES]; 10];
        for (h, kept) in saved.iter_mut().zip(&kept) {
            // SAFETY: four contiguous f64; storeu has no alignment requirement.
            unsafe { _mm256_storeu_pd(h.as_mut_ptr(), *kept) };
        }
        for (l, o) in out.iter_mut().enumerate() {
            if finished & (1 << l) != 0 && active[l] {
                *o = Some(std::array::from_fn(|i| {
                    std::array::from_fn(|j| saved[sym(i, j)][l])
                }));
            }
        }
        out
    }
    }

    /// [`super::squarings`] on rows in registers.
    #[target_feature(enable = "avx2")]
    pub(super) fn squarings_avx2(p: Rows) -> Option<Rows> {
        // SAFETY: each row is four contiguous f64; loadu/storeu have no alignment requirement.
        let load = |r: &[f64; 4]| unsafe { _mm256_loadu_pd(r.as_ptr()) };
        let regs = [load(&p[0]), load(&p[1]), load(&p[2]), load(&p[3])];
        // The closures inherit this function's target features.
        let last = squarings(regs, |m, s| square(m, s), |m| trace(m))?;
        let mut out = [[0.0_f64; 4]; 4];
        for (o, r) in out.iter_mut().zip(last) {
            // SAFETY: as above.
            unsafe { _mm256_storeu_pd(o.as_mut_ptr(), r) };
        }
        Some(out)
    }
}

/// The lane squarings on 512-bit registers: eight matrices, one per lane, with the operations
/// of `avx2::lanes_avx2` lane by lane (mask registers where it has compare vectors).
#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{EXTRA_SQUARINGS, MAX_SQUARINGS, RANK_ONE_TOL, Rows, SymWide, WIDE_LANES, sym};
    use std::arch::x86_64::{
        __m512d, __m512i, _CMP_LE_OQ, _mm512_add_epi64, _mm512_add_pd, _mm512_castpd_si512,
        _mm512_castsi512_pd, _mm512_cmp_pd_mask, _mm512_cmpeq_epi64_mask, _mm512_loadu_pd,
        _mm512_mask_blend_epi64, _mm512_mask_blend_pd, _mm512_mul_pd, _mm512_set1_epi64,
        _mm512_set1_pd, _mm512_setzero_pd, _mm512_setzero_si512, _mm512_slli_epi64,
        _mm512_srli_epi64, _mm512_storeu_pd, _mm512_sub_epi64, _mm512_sub_pd,
    };

    lane_helpers! {
        "avx512f", __m512d, __m512i,
        mul: _mm512_mul_pd, add: _mm512_add_pd, add_epi64: _mm512_add_epi64,
        sub_epi64: _mm512_sub_epi64, srli_epi64: _mm512_srli_epi64,
        slli_epi64: _mm512_slli_epi64, set1_epi64: _mm512_set1_epi64,
        castpd_si: _mm512_castpd_si512, castsi_pd: _mm512_castsi512_pd
    }

    /// `avx2::lanes_avx2` on eight matrices: each lane's P bit for bit the one
    /// [`super::squarings`] returns for that matrix; `None` for the lanes not `active` or not
    /// converged.
    #[target_feature(enable = "avx512f")]
    pub(super) fn lanes(p: &SymWide, active: [bool; WIDE_LANES]) -> [Option<Rows>; WIDE_LANES] {
        // SAFETY: each entry is eight contiguous f64; loadu has no alignment requirement.
        let mut p: [__m512d; 10] = p.map(|e| unsafe { _mm512_loadu_pd(e.as_ptr()) });
        let zero = _mm512_setzero_si512();
        let tol = _mm512_set1_pd(RANK_ONE_TOL);
        let never = _mm512_set1_epi64(-1024);
        let extra = _mm512_set1_epi64(EXTRA_SQUARINGS as i64);
        let mut tp = trace_lanes(&p);
        let mut e = exponent(tp);
        let mut c = _mm512_add_epi64(e, e);
        let mut passed = never;
        let mut out: [Option<Rows>; WIDE_LANES] = [None; WIDE_LANES];
        let mut finished: u32 = 0;
        let mut kept = [_mm512_setzero_pd(); 10];
        let all: u32 = (1 << WIDE_LANES) - 1;
        let inactive = (0..WIDE_LANES).fold(0, |m, l| if active[l] { m } else { m | 1 << l });
        for k in 0..MAX_SQUARINGS {
            let (q, tq) = squared(&p, c, zero);
            let (m2, t2, next_c, next_e) = scaled_traces(tp, tq, e, c, zero);
            (c, e) = (next_c, next_e);
            let test =
                _mm512_cmp_pd_mask::<_CMP_LE_OQ>(_mm512_sub_pd(m2, t2), _mm512_mul_pd(tol, m2));
            let first = _mm512_cmpeq_epi64_mask(passed, never) & test;
            let kv = _mm512_set1_epi64(k as i64);
            passed = _mm512_mask_blend_epi64(first, passed, kv);
            let stops = _mm512_cmpeq_epi64_mask(_mm512_add_epi64(passed, extra), kv);
            // A lane stops at most once: its P is kept from then on (no branch on it).
            for (kept, qe) in kept.iter_mut().zip(&q) {
                *kept = _mm512_mask_blend_pd(stops, *kept, *qe);
            }
            finished |= u32::from(stops);
            p = q;
            tp = tq;
            if (finished | inactive) == all {
                break;
            }
        }
        let mut saved = [[0.0_f64; WIDE_LANES]; 10];
        for (h, kept) in saved.iter_mut().zip(&kept) {
            // SAFETY: eight contiguous f64; storeu has no alignment requirement.
            unsafe { _mm512_storeu_pd(h.as_mut_ptr(), *kept) };
        }
        for (l, o) in out.iter_mut().enumerate() {
            if finished & (1 << l) != 0 && active[l] {
                *o = Some(std::array::from_fn(|i| {
                    std::array::from_fn(|j| saved[sym(i, j)][l])
                }));
            }
        }
        out
    }
}

/// The largest eigenvalue λ₁ of the symmetric positive semi-definite `a` and a unit
/// eigenvector, when λ₁ is certified simple (relative gap ≳ 5.5e-7, see the module
/// documentation); `None` otherwise (and for a matrix with a non-finite entry or a trace that
/// is not positive), which leaves the decomposition to [`super::symmetric_eigen`]. `a` is read
/// as the mean of its two triangles (a slightly asymmetric `a` as its symmetric part). The
/// eigenvector's sign is that of a row of P; callers canonicalise.
pub fn dominant_eigen_psd4(a: &Matrix4<f64>) -> Option<(f64, Vector4<f64>)> {
    let rows: Rows =
        std::array::from_fn(|i| std::array::from_fn(|j| 0.5 * (a[(i, j)] + a[(j, i)])));
    let row = dominant_row_psd4(&rows)?;
    let norm = ((row[0] * row[0] + row[1] * row[1]) + (row[2] * row[2] + row[3] * row[3])).sqrt();
    let v = Vector4::from(row.map(|x| x / norm));
    Some(((a * v).dot(&v), v))
}

/// The dominant eigenvector of the exactly symmetric positive semi-definite matrix with these
/// rows, unnormalised, when its eigenvalue is certified simple; `None` as in
/// [`dominant_eigen_psd4`]. It is a finite row of P of length in [2⁻⁸, 16), for a caller that
/// normalises a product of it anyway (the chordal mean: no square root and division on its
/// path twice). The sign is that of the row.
pub(crate) fn dominant_row_psd4(a: &[[f64; 4]; 4]) -> Option<[f64; 4]> {
    dominant_row_at(Simd::detect(), a)
}

/// [`dominant_row_psd4`] with the squarings of `simd`.
fn dominant_row_at(simd: Simd, a: &[[f64; 4]; 4]) -> Option<[f64; 4]> {
    dominant_of(&squarings_at(simd, scaled_to_unit_trace(a)?)?)
}

/// Matrices that [`dominant_rows_psd4`] squares at once, one per f64 lane of a 256-bit
/// register.
pub(crate) const LANES: usize = 4;

/// The dominant rows of up to [`LANES`] matrices at once, each exactly what
/// [`dominant_row_psd4`] gives for it (bit for bit: the same operations in the same order, in
/// the lanes of one register); `None` for the lanes past `matrices.len()`.
///
/// One matrix's squarings are a chain of dependent products, so its cost is their latency;
/// the lanes fill the register and the execution ports that one chain leaves idle. Each lane
/// keeps its own scaling and stopping rule: a lane that has stopped keeps squaring (its last P
/// is saved when it stops), so the loop has no per-lane branch, and the loop ends when every
/// lane has stopped or after [`MAX_SQUARINGS`].
pub(crate) fn dominant_rows_psd4(matrices: &[[[f64; 4]; 4]]) -> [Option<[f64; 4]>; LANES] {
    let mut upper: Sym = [[0.0; LANES]; 10];
    for (l, a) in matrices.iter().take(LANES).enumerate() {
        for (e, &(i, j)) in UPPER.iter().enumerate() {
            upper[e][l] = a[i][j];
        }
    }
    let present = std::array::from_fn(|l| l < matrices.len());
    dominant_rows_upper(&upper, present)
}

/// [`dominant_rows_psd4`] of the matrices given by their upper triangles in lanes
/// (00 01 02 03 11 12 13 22 23 33, each entry across the lanes), those of the lanes not
/// `present` ignored (`None`): the form in which several sets' moments come.
pub(crate) fn dominant_rows_upper(
    upper: &Sym,
    present: [bool; LANES],
) -> [Option<[f64; 4]>; LANES] {
    dominant_rows_upper_at(Simd::detect(), upper, present)
}

/// [`dominant_rows_upper`] with the lane kernel of `simd` (or, at the portable level, the
/// portable squarings matrix by matrix).
fn dominant_rows_upper_at(
    simd: Simd,
    upper: &Sym,
    present: [bool; LANES],
) -> [Option<[f64; 4]>; LANES] {
    #[cfg(target_arch = "x86_64")]
    if simd.level() >= Level::Avx2 {
        let (p, active) = unit_trace_lanes(upper, present);
        let p = &p;
        if let Some(last) = call_kernel!(simd, avx2::lanes_avx2, avx2::lanes_avx2_wide, (p, active))
        {
            return std::array::from_fn(|l| last[l].as_ref().and_then(dominant_of));
        }
    }
    std::array::from_fn(|l| {
        present[l].then_some(())?;
        dominant_row_at(
            simd,
            &std::array::from_fn(|i| std::array::from_fn(|j| upper[sym(i, j)][l])),
        )
    })
}

/// [`scaled_to_unit_trace`] lane by lane, for the lane kernels: each `present` matrix that the
/// squarings take scaled to a trace in [1, 2), and whether it is; a lane that is not squared
/// holds e₀e₀ᵀ, whose squares are exact (no subnormals).
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
fn unit_trace_lanes<const N: usize>(
    upper: &[[f64; N]; 10],
    present: [bool; N],
) -> ([[f64; N]; 10], [bool; N]) {
    let trace: [f64; N] =
        std::array::from_fn(|l| (upper[0][l] + upper[4][l]) + (upper[7][l] + upper[9][l]));
    let scale: [Option<f64>; N] = std::array::from_fn(|l| {
        let finite = upper.iter().all(|e| e[l].is_finite());
        if present[l] {
            unit_trace_scale(trace[l], finite)
        } else {
            None
        }
    });
    let active = scale.map(|s| s.is_some());
    let mut p = upper.map(|e| std::array::from_fn(|l| e[l] * scale[l].unwrap_or(0.0)));
    for (l, &a) in active.iter().enumerate() {
        if !a {
            for (e, entry) in p.iter_mut().enumerate() {
                entry[l] = if e == 0 { 1.0 } else { 0.0 };
            }
        }
    }
    (p, active)
}

/// Matrices that [`dominant_rows_upper_wide`] squares at once, one per f64 lane of a 512-bit
/// register.
pub(crate) const WIDE_LANES: usize = 2 * LANES;

/// Eight symmetric 4×4 matrices by their upper triangles, as [`Sym`], each entry across
/// [`WIDE_LANES`] lanes.
pub(crate) type SymWide = [[f64; WIDE_LANES]; 10];

/// [`dominant_rows_upper`] of eight matrices (every lane present), each exactly what
/// [`dominant_row_psd4`] gives for it: on AVX-512 (where [`Simd::detect`] has it) the eight
/// matrices' squarings run in the lanes of 512-bit registers, whose arithmetic rate is that of
/// 256-bit ones on the CPUs that have them (the same operations per lane as the AVX2 lanes:
/// each lane's result is the same bits); elsewhere four by four.
pub(crate) fn dominant_rows_upper_wide(upper: &SymWide) -> [Option<[f64; 4]>; WIDE_LANES] {
    dominant_rows_upper_wide_at(Simd::detect(), upper)
}

/// Whether [`dominant_rows_upper_wide`] runs its eight matrices at once with the kernels of
/// `simd` (else it squares them four by four, at no gain over two calls of
/// [`dominant_rows_upper`]).
pub(crate) fn wide_squarings(simd: Simd) -> bool {
    // (`Level::Avx512Vl` is only detected on x86-64.)
    simd.level() >= Level::Avx512Vl
}

/// [`dominant_rows_upper_wide`] with the kernels of `simd`.
fn dominant_rows_upper_wide_at(simd: Simd, upper: &SymWide) -> [Option<[f64; 4]>; WIDE_LANES] {
    #[cfg(target_arch = "x86_64")]
    if wide_squarings(simd) {
        let (p, active) = unit_trace_lanes(upper, [true; WIDE_LANES]);
        // SAFETY: a `Simd` is made only by `Simd::detect`, and AVX-512F is part of its level
        // `Avx512Vl`: the CPU has it, the only requirement.
        let last = unsafe { avx512::lanes(&p, active) };
        return std::array::from_fn(|l| last[l].as_ref().and_then(dominant_of));
    }
    let [a, b] = [0, 1].map(|g| {
        let four: Sym = upper.map(|e| std::array::from_fn(|l| e[g * LANES + l]));
        dominant_rows_upper_at(simd, &four, [true; LANES])
    });
    std::array::from_fn(|l| if l < LANES { a[l] } else { b[l - LANES] })
}

/// A symmetric 4×4 matrix by its upper triangle, 00 01 02 03 11 12 13 22 23 33, each entry
/// across the lanes.
pub(crate) type Sym = [[f64; LANES]; 10];

/// The (row, column) of each entry of [`Sym`].
const UPPER: [(usize, usize); 10] = [
    (0, 0),
    (0, 1),
    (0, 2),
    (0, 3),
    (1, 1),
    (1, 2),
    (1, 3),
    (2, 2),
    (2, 3),
    (3, 3),
];

/// The index in [`Sym`] of entry (i, j) = (j, i).
const fn sym(i: usize, j: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    [0, 4, 7, 9][i] + j - i
}

/// `a` scaled by a power of two to a trace in [1, 2) (exact), when it is finite with a
/// positive trace.
#[inline(always)]
fn scaled_to_unit_trace(a: &Rows) -> Option<Rows> {
    let scale = unit_trace_scale(trace(a), a.iter().flatten().all(|x| x.is_finite()))?;
    Some(a.map(|row| row.map(|x| x * scale)))
}

/// The power of two that scales a matrix of trace `t` to a trace in [1, 2) (exact), when the
/// matrix is `finite` and `t` positive; `None` leaves the matrix to Jacobi.
#[inline(always)]
fn unit_trace_scale(t: f64, finite: bool) -> Option<f64> {
    (finite && t.is_finite() && t > 0.0).then(|| power_of_two(-floor_log2(t)))
}

/// The row (= column) of the converged P with the largest diagonal entry: e₁ⱼ² ≥ ¼ there, so
/// its length is at least ¼·tr P ≥ 2⁻⁸ (tr P ∈ [2⁻⁶, 2⁴), see `squarings`) and at most tr P.
#[inline(always)]
fn dominant_of(p: &Rows) -> Option<[f64; 4]> {
    let j = (1..4).fold(0, |best, i| if p[i][i] > p[best][best] { i } else { best });
    Some(p[j]).filter(|row| row.iter().all(|x| x.is_finite()) && row[j] > 0.0)
}

/// [`squarings`] on AVX2 at the levels that have it (the same result bit for bit).
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
fn squarings_at(simd: Simd, p: Rows) -> Option<Rows> {
    #[cfg(target_arch = "x86_64")]
    if simd.level() >= Level::Avx2 {
        // SAFETY: a `Simd` is made only by `Simd::detect`, and AVX2 is part of every level
        // from `Level::Avx2`: the CPU has AVX2, the only requirement.
        return unsafe { avx2::squarings_avx2(p) };
    }
    squarings(p, square, trace)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::linalg::symmetric_eigen;
    use crate::geometry::testing::rng;
    use rand::Rng;

    /// A random orthogonal 4×4 matrix (the Q of a random matrix's QR decomposition).
    fn random_orthogonal(rng: &mut impl Rng) -> Matrix4<f64> {
        Matrix4::<f64>::from_fn(|_, _| rng.random_range(-1.0..1.0))
            .qr()
            .q()
    }

    #[test]
    fn agrees_with_jacobi_on_random_spectra_and_certifies_only_real_gaps() {
        let mut rng = rng(20070404);
        let mut certified = 0;
        for trial in 0..2000 {
            let q = random_orthogonal(&mut rng);
            let mut l: [f64; 4] = std::array::from_fn(|_| rng.random_range(0.0..1.0));
            // Every fourth spectrum has a top gap of 1e-3 … 1e-9 (relative).
            if trial % 4 == 0 {
                l.sort_by(|a, b| b.total_cmp(a));
                l[1] = l[0] * (1.0 - 10f64.powi(-rng.random_range(3..10)));
            }
            let a = q * Matrix4::from_diagonal(&Vector4::from(l)) * q.transpose();
            let (values, vectors) = symmetric_eigen(&a);
            let gap = (values[0] - values[1]) / values[0];
            match dominant_eigen_psd4(&a) {
                Some((lambda, v)) => {
                    certified += 1;
                    assert!(gap > 1e-7, "{trial}: certified a gap of {gap:e}");
                    assert!((lambda - values[0]).abs() <= 4e-15 * values[0] / gap.min(1.0));
                    let e = vectors.column(0);
                    let d = v.dot(&e).signum();
                    let err = (v * d - e).amax();
                    assert!(err <= 1e-14 / gap, "{trial}: {err:e} for a gap of {gap:e}");
                }
                None => assert!(gap < 1e-5, "{trial}: no certificate for a gap of {gap:e}"),
            }
        }
        assert!(certified > 1400, "{certified}");
    }

    #[test]
    fn ties_are_never_certified() {
        let mut rng = rng(20070405);
        for multiplicity in 2..=4 {
            for _ in 0..200 {
                let q = random_orthogonal(&mut rng);
                let top = rng.random_range(0.5..2.0);
                let l: [f64; 4] = std::array::from_fn(|i| {
                    if i < multiplicity {
                        top
                    } else {
                        rng.random_range(0.0..0.4)
                    }
                });
                let a = q * Matrix4::from_diagonal(&Vector4::from(l)) * q.transpose();
                assert_eq!(dominant_eigen_psd4(&a), None, "{l:?}");
            }
        }
    }

    #[test]
    fn graded_matrices_keep_their_small_components() {
        // A = (1, x)(1, x)ᵀ + diag(0, s², 2s², 3s²)/10 with x = (0.3, −0.7, 0.2)·s, formed in
        // f64 as below; e₁'s tail against mpmath 1.3.0 (60 digits, `mp.eigsy` of the same f64
        // matrix), to a few ε relative to s. Ungraded arithmetic would leave an absolute error
        // of ≈ ε = 2e-16, 10⁴ times the tail at s = 1e-12; the Jacobi solver is 70ε·s off at
        // s = 1e-3.
        let reference = [
            (
                1e-3,
                [
                    0.0002999999369999826,
                    -0.0006999999229999154,
                    0.00019999999799996725,
                ],
            ),
            (
                1e-6,
                [
                    2.99999999999937e-07,
                    -6.99999999999923e-07,
                    1.9999999999999798e-07,
                ],
            ),
            (1e-9, [3e-10, -7e-10, 2.0000000000000003e-10]),
            (1e-12, [3e-13, -6.999999999999999e-13, 2e-13]),
        ];
        for (s, tail) in reference {
            let u = Vector4::new(1.0, 0.3 * s, -0.7 * s, 0.2 * s);
            let d = Vector4::new(0.0, s * s, 2.0 * s * s, 3.0 * s * s);
            let a = Matrix4::from_fn(|i, j| u[i] * u[j] + if i == j { d[i] * 0.1 } else { 0.0 });
            let (_, v) = dominant_eigen_psd4(&a).expect("a clear gap");
            let v = v * v[0].signum();
            for (i, want) in tail.into_iter().enumerate() {
                let got = v[i + 1];
                assert!(
                    (got - want).abs() <= 4.0 * f64::EPSILON * s,
                    "s = {s:e}: {got} vs mpmath {want}"
                );
            }
        }
    }

    #[test]
    fn non_finite_and_zero_matrices_are_left_to_jacobi() {
        let mut a = Matrix4::zeros();
        assert_eq!(dominant_eigen_psd4(&a), None);
        a[(0, 0)] = f64::NAN;
        assert_eq!(dominant_eigen_psd4(&a), None);
        a[(0, 0)] = 1.0;
        a[(1, 2)] = f64::INFINITY;
        assert_eq!(dominant_eigen_psd4(&a), None);
    }
    #[test]
    fn the_lanes_give_each_matrix_its_own_row_bit_for_bit() {
        // Random spectra with gaps from 1 down to ties, graded matrices, and matrices that are
        // left to Jacobi (zero, non-finite), in groups of one to four.
        let mut rng = rng(20070410);
        let mut both = [0usize; 2];
        let levels = Simd::available();
        for trial in 0..3000 {
            let count = 1 + trial % LANES;
            let matrices: Vec<Rows> = (0..count)
                .map(|_| {
                    let kind = rng.random_range(0..10);
                    let q = random_orthogonal(&mut rng);
                    let mut l: [f64; 4] = std::array::from_fn(|_| rng.random_range(0.0..1.0));
                    l.sort_by(|a, b| b.total_cmp(a));
                    match kind {
                        0 => l[1] = l[0],
                        1 => l[1] = l[0] * (1.0 - 10f64.powi(-rng.random_range(3..10))),
                        2 => l = [1.0, 1e-8, 1e-9, 0.0],
                        _ => {}
                    }
                    let a = q * Matrix4::from_diagonal(&Vector4::from(l)) * q.transpose();
                    let mut rows: Rows = std::array::from_fn(|i| {
                        std::array::from_fn(|j| 0.5 * (a[(i, j)] + a[(j, i)]))
                    });
                    match kind {
                        3 => rows = [[0.0; 4]; 4],
                        4 => (rows[1][2], rows[2][1]) = (f64::NAN, f64::NAN),
                        _ => {}
                    }
                    rows
                })
                .collect();
            let lanes = dominant_rows_psd4(&matrices);
            let mut upper: Sym = [[0.0; LANES]; 10];
            for (l, a) in matrices.iter().enumerate() {
                for (e, &(i, j)) in UPPER.iter().enumerate() {
                    upper[e][l] = a[i][j];
                }
            }
            let present = std::array::from_fn(|l| l < count);
            // Every lane kernel variant this CPU has (and the matrix-by-matrix fallback).
            let variants: Vec<_> = levels
                .iter()
                .map(|&simd| (simd, dominant_rows_upper_at(simd, &upper, present)))
                .collect();
            let bits = |r: &Option<[f64; 4]>| r.map(|r| r.map(f64::to_bits));
            for (l, got) in lanes.iter().enumerate() {
                match matrices.get(l) {
                    Some(a) => {
                        let want = dominant_row_psd4(a);
                        assert_eq!(bits(got), bits(&want));
                        for (simd, rows) in &variants {
                            assert_eq!(bits(&rows[l]), bits(&want), "{simd:?}");
                        }
                        both[usize::from(want.is_some())] += 1;
                    }
                    None => {
                        assert_eq!(*got, None);
                        assert!(variants.iter().all(|(_, rows)| rows[l].is_none()));
                    }
                }
            }
        }
        // Both outcomes occur often.
        assert!(both[0] > 500 && both[1] > 3000, "{both:?}");
    }

    #[test]
    fn the_wide_lanes_give_each_matrix_its_own_row_bit_for_bit() {
        // Two groups of four: random spectra, near-ties, graded, zero and non-finite matrices.
        let mut rng = rng(20070411);
        let levels = Simd::available();
        let mut both = [0usize; 2];
        for _ in 0..1500 {
            let matrices: [Rows; WIDE_LANES] = std::array::from_fn(|_| {
                let q = random_orthogonal(&mut rng);
                let mut l: [f64; 4] = std::array::from_fn(|_| rng.random_range(0.0..1.0));
                l.sort_by(|a, b| b.total_cmp(a));
                match rng.random_range(0..10) {
                    0 => l[1] = l[0],
                    1 => l[1] = l[0] * (1.0 - 10f64.powi(-rng.random_range(3..10))),
                    2 => l = [1.0, 1e-8, 1e-9, 0.0],
                    3 => return [[0.0; 4]; 4],
                    4 => l[0] = f64::NAN,
                    _ => {}
                }
                let a = q * Matrix4::from_diagonal(&Vector4::from(l)) * q.transpose();
                std::array::from_fn(|i| std::array::from_fn(|j| 0.5 * (a[(i, j)] + a[(j, i)])))
            });
            let upper: SymWide = std::array::from_fn(|e| {
                let (i, j) = UPPER[e];
                std::array::from_fn(|l| matrices[l][i][j])
            });
            let bits = |r: &Option<[f64; 4]>| r.map(|r| r.map(f64::to_bits));
            for &simd in &levels {
                let rows = dominant_rows_upper_wide_at(simd, &upper);
                for (l, a) in matrices.iter().enumerate() {
                    let want = dominant_row_psd4(a);
                    assert_eq!(bits(&rows[l]), bits(&want), "{simd:?} lane {l}");
                    both[usize::from(want.is_some())] += 1;
                }
            }
        }
        // Both outcomes occur often, and the eight-lane kernel ran where the CPU has it.
        assert!(both[0] > 1000 && both[1] > 5000, "{both:?}");
        assert_eq!(
            levels.iter().any(|&s| wide_squarings(s)),
            Simd::detect().level() >= Level::Avx512Vl
        );
    }

    #[test]
    fn the_avx2_squarings_equal_the_portable_ones_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            let mut rng = rng(20070409);
            for _ in 0..500 {
                let q = random_orthogonal(&mut rng);
                let l: [f64; 4] = std::array::from_fn(|_| rng.random_range(0.0..1.0));
                let a = q * Matrix4::from_diagonal(&Vector4::from(l)) * q.transpose();
                let t = a.trace();
                let scaled = a / power_of_two(floor_log2(t));
                let p: [[f64; 4]; 4] =
                    std::array::from_fn(|i| std::array::from_fn(|j| scaled[(i, j)]));
                // SAFETY: AVX2 was detected above.
                let fast = unsafe { avx2::squarings_avx2(p) };
                assert_eq!(fast, squarings(p, square, trace));
            }
        }
    }
}

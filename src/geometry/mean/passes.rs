//! The two passes over a set that the chordal mean makes: the moments of the set about one of
//! its rotations, or in its frame ([`moments`]), and Σ wᵢ sin² hᵢ about the mean ([`sin2_sum`], the chordal
//! objective / 8). They are the whole cost of a large set, so each has an AVX2 + FMA form (four
//! rotations per register, chosen at run time, and compiled again with AVX-512VL's 32
//! registers: [`Simd`]) and, where the CPU has AVX-512, 512-bit forms (two blocks or eight sets
//! at once, below) beside the portable one; all compute the same operations in the same order
//! (fused multiply-adds where the portable code calls `mul_add`), so their results are
//! identical bit for bit (tested for each).
//!
//! Summation: blocks of [`CHUNK`] rotations sum into fresh accumulators (the rounding grows with
//! the block size plus the number of blocks, not with n); within a block rotation 4j + l goes
//! into lane l of four, and the lanes are added as (l₀ + l₁) + (l₂ + l₃); the block sums are
//! added in block order (a block shorter than [`GROUP`] has its moments summed one rotation
//! after the other, on both paths). Where the CPU has AVX-512, two whole blocks share a 512-bit
//! register (one in lanes 0–3, the other in lanes 4–7, each with the four-lane operations).
//! Sets of [`PARALLEL_MIN`] rotations or more have their blocks computed on every core (rayon),
//! with the same sums in the same order: the result does not depend on the number of threads.
//!
//! Many small sets (4 to [`CHUNK`] rotations each) take the passes one set per lane: four sets
//! to a 256-bit register ([`set_moments`], [`set_sin2_sums`]) or eight to a 512-bit one
//! ([`set_moments_eight`], [`set_sin2_sums_eight`]); rotation i of a set goes to the partial sum
//! that its one-set pass adds it to (lane i mod 4), so each set's sums are its bits alone.

// Indexing here is over fixed-size 4-vectors and 4×4 matrices with loop counters bounded by
// their size, never with request data: the crate-wide `indexing_slicing` lint is relaxed for
// this module, as in `eigen` and `mean`.
#![allow(clippy::indexing_slicing)]

use super::Weights;
use crate::geometry::rotation::UnitQuat;
#[cfg(target_arch = "x86_64")]
use crate::geometry::simd::call_kernel;
use crate::geometry::simd::{Level, Simd};
use rayon::prelude::*;

/// Summation block of the chordal passes.
pub(super) const CHUNK: usize = 256;

/// A block shorter than this is summed one rotation after the other (no lanes).
const GROUP: usize = 4;

/// From this many rotations the blocks of a pass run in parallel (256 blocks: enough work per
/// thread to pay for the hand-off, ≈ 50 µs per pass on one core).
const PARALLEL_MIN: usize = 65_536;

/// Sums over one block of the chordal pass: W, u = Σ w g and the ten entries of G = Σ w g gᵀ,
/// in the order 00 01 02 03 11 12 13 22 23 33, for g = d = σq − r ([`Frame::About`]) or
/// g = r* ⊗ d = r* ⊗ σq − 1 ([`Frame::In`], [`in_frame`]).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Moments {
    pub(super) weight: f64,
    pub(super) first: [f64; 4],
    pub(super) second: [f64; 10],
}

impl Moments {
    fn add(&mut self, other: &Moments) {
        self.weight += other.weight;
        for (a, b) in self.first.iter_mut().zip(other.first) {
            *a += b;
        }
        for (a, b) in self.second.iter_mut().zip(other.second) {
            *a += b;
        }
    }
}

/// Which vectors the moments are of: d = σq − r about r, or r* ⊗ d, the same in r's frame.
/// The frame change costs 28 operations per four rotations; forming L D Lᵀ from the moments
/// about r afterwards costs a fixed ≈ 200, so small sets take the frame ([`super::ChordalSetup`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Frame {
    /// dᵢ = σᵢqᵢ − r.
    About,
    /// gᵢ = r* ⊗ dᵢ.
    In,
}

/// The vector whose moments are taken, from d = σq − r.
#[inline(always)]
fn framed(frame: Frame, r: &[f64; 4], d: [f64; 4]) -> [f64; 4] {
    match frame {
        Frame::About => d,
        Frame::In => in_frame(r, &d),
    }
}

/// (l₀ + l₁) + (l₂ + l₃).
#[inline(always)]
fn lane_total(lanes: &[f64; 4]) -> f64 {
    (lanes[0] + lanes[1]) + (lanes[2] + lanes[3])
}

/// r·q and d = σq − r, σ = sign(r·q) (the dot product left to right, as every path computes
/// it; also [`super::Relative::new`]'s).
#[inline(always)]
pub(super) fn difference(r: &[f64; 4], q: &[f64; 4]) -> (f64, [f64; 4]) {
    let dot = r[0] * q[0] + r[1] * q[1] + r[2] * q[2] + r[3] * q[3];
    let sigma = if dot < 0.0 { -1.0 } else { 1.0 };
    let d = [
        sigma * q[0] - r[0],
        sigma * q[1] - r[1],
        sigma * q[2] - r[2],
        sigma * q[3] - r[3],
    ];
    (dot, d)
}

/// g = r* ⊗ d for d = σq − r (σ = sign(r·q)): the rotation σq in r's frame, less the
/// identity, with every component relatively accurate however close q is to r (no product of
/// O(1) numbers that cancels; the vector part is [`super::Relative::new`]'s):
///
/// ```text
/// g₀ = r·d,   g_v = r_w d_v − d_w r_v − r_v × d_v
/// ```
///
/// Every path computes these operations in this order (no fused multiply-add).
#[inline(always)]
pub(super) fn in_frame(r: &[f64; 4], d: &[f64; 4]) -> [f64; 4] {
    let [rw, rx, ry, rz] = *r;
    [
        rw * d[0] + rx * d[1] + ry * d[2] + rz * d[3],
        rw * d[1] - d[0] * rx - (ry * d[3] - rz * d[2]),
        rw * d[2] - d[0] * ry - (rz * d[1] - rx * d[3]),
        rw * d[3] - d[0] * rz - (rx * d[2] - ry * d[1]),
    ]
}

/// The moments of one block, portable: rotation `LANES`·j + l into lane l, its products fused
/// (`mul_add`) when `FUSED`. Four fused lanes are the AVX2 path's operations; one unfused
/// lane is a short block's sum, one rotation after the other, on both paths (no fused
/// multiply-add, which portable code would get from a slow software `fma`).
fn block_moments_portable<const LANES: usize, const FUSED: bool>(
    block: &[UnitQuat],
    first: usize,
    weights: Weights<'_>,
    r: &[f64; 4],
    frame: Frame,
) -> Moments {
    let mut acc = [[0.0_f64; LANES]; 15];
    for (j, group) in block.chunks(LANES).enumerate() {
        for (l, q) in group.iter().enumerate() {
            let w = weights.at(first + LANES * j + l);
            let d = framed(frame, r, difference(r, &q.wxyz()).1);
            acc[0][l] += w;
            let wd = d.map(|x| w * x);
            let mut e = 5;
            for k in 0..4 {
                acc[1 + k][l] += wd[k];
                for dk in &d[k..] {
                    acc[e][l] = if FUSED {
                        wd[k].mul_add(*dk, acc[e][l])
                    } else {
                        acc[e][l] + wd[k] * dk
                    };
                    e += 1;
                }
            }
        }
    }
    // Four lanes as `lane_total` adds them; one lane as it is (−0 + x = x for every x).
    let total = |lanes: &[f64; LANES]| match lanes.as_slice() {
        [l0, l1, l2, l3] => (l0 + l1) + (l2 + l3),
        _ => lanes.iter().fold(-0.0, |t, x| t + x),
    };
    Moments {
        weight: total(&acc[0]),
        first: std::array::from_fn(|k| total(&acc[1 + k])),
        second: std::array::from_fn(|e| total(&acc[5 + e])),
    }
}

/// sin² h of the relative rotation q* ⊗ σqᵢ (σ = sign(q·qᵢ)), from d = σqᵢ − q:
///
/// ```text
/// sin² h = |vec(q* ⊗ d)|² = |q|²|d|² − (q·d)²   (|q* ⊗ d| = |q||d|, scal(q* ⊗ d) = q·d)
/// ```
///
/// with |q|² = 1. It is 1 − (q·qᵢ)² without that form's cancellation: |d|² is relatively
/// accurate however small d is, and (q·d)² ≈ |d|⁴/4 carries an error of ≈ ε|d|³, so for small
/// angles the result is relatively accurate; for large ones the two terms are at most 2 : 1.
/// Unit-length rounding of the inputs changes it by ≈ 2ε relative. No division, square root
/// or arctangent; the fused multiply-adds are those of the AVX2 path.
#[inline(always)]
fn sin2_half_angle(q: &[f64; 4], qi: &[f64; 4]) -> f64 {
    let (_, d) = difference(q, qi);
    let dd = d[3].mul_add(d[3], d[2].mul_add(d[2], d[1].mul_add(d[1], d[0] * d[0])));
    let qd = q[3].mul_add(d[3], q[2].mul_add(d[2], q[1].mul_add(d[1], q[0] * d[0])));
    (-qd).mul_add(qd, dd).max(0.0)
}

/// Σ wᵢ sin² hᵢ over one block, portable.
fn block_sin2_portable(
    block: &[UnitQuat],
    first: usize,
    weights: Weights<'_>,
    q: &[f64; 4],
) -> f64 {
    let mut lanes = [0.0_f64; 4];
    for (j, group) in block.chunks(4).enumerate() {
        for (l, qi) in group.iter().enumerate() {
            lanes[l] += weights.at(first + 4 * j + l) * sin2_half_angle(q, &qi.wxyz());
        }
    }
    lane_total(&lanes)
}

/// The moments of one block, with the kernels of `simd`.
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
fn block_moments(
    block: &[UnitQuat],
    first: usize,
    weights: Weights<'_>,
    r: &[f64; 4],
    frame: Frame,
    simd: Simd,
) -> Moments {
    if block.len() < GROUP {
        return block_moments_portable::<1, false>(block, first, weights, r, frame);
    }
    #[cfg(target_arch = "x86_64")]
    if let Some(moments) = kernel_moments(simd, block, first, weights, r, frame) {
        return moments;
    }
    block_moments_portable::<4, true>(block, first, weights, r, frame)
}

/// The moments of one block (of any length, shorter than a group too) with the lane kernel of
/// `simd`; `None` at the portable level.
#[cfg(target_arch = "x86_64")]
fn kernel_moments(
    simd: Simd,
    block: &[UnitQuat],
    first: usize,
    weights: Weights<'_>,
    r: &[f64; 4],
    frame: Frame,
) -> Option<Moments> {
    use avx2::{block_moments as narrow, block_moments_wide as wide};
    match frame {
        Frame::About => call_kernel!(
            simd,
            narrow::<false>,
            wide::<false>,
            (block, first, weights, r)
        ),
        Frame::In => call_kernel!(
            simd,
            narrow::<true>,
            wide::<true>,
            (block, first, weights, r)
        ),
    }
}

/// Σ wᵢ sin² hᵢ over one block, with the kernels of `simd` (as in [`block_moments`]).
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
fn block_sin2(
    block: &[UnitQuat],
    first: usize,
    weights: Weights<'_>,
    q: &[f64; 4],
    simd: Simd,
) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if let Some(sum) = call_kernel!(
        simd,
        avx2::block_sin2,
        avx2::block_sin2_wide,
        (block, first, weights, q)
    ) {
        return sum;
    }
    block_sin2_portable(block, first, weights, q)
}

/// Rotations that [`over_blocks`] gives its function at once: two summation blocks.
const SPAN: usize = 2 * CHUNK;

/// `f` over the spans of up to two blocks of `rotations` (with the index of each span's first
/// rotation): the value of its first block and of its second (`None` for a span of one
/// block), summed by `add` in block order; the spans run in parallel for a large set.
fn over_blocks<T: Send + Default>(
    rotations: &[UnitQuat],
    f: impl Fn(&[UnitQuat], usize) -> [Option<T>; 2] + Sync,
    add: impl Fn(&mut T, &T),
) -> T {
    let mut total = T::default();
    let mut add_span = |values: &[Option<T>; 2]| {
        for value in values.iter().flatten() {
            add(&mut total, value);
        }
    };
    if rotations.len() >= PARALLEL_MIN {
        let spans: Vec<[Option<T>; 2]> = rotations
            .par_chunks(SPAN)
            .enumerate()
            .map(|(s, span)| f(span, s * SPAN))
            .collect();
        for values in &spans {
            add_span(values);
        }
    } else {
        for (s, span) in rotations.chunks(SPAN).enumerate() {
            add_span(&f(span, s * SPAN));
        }
    }
    total
}

/// The two blocks of a span (the second empty for a span of one block).
fn blocks(span: &[UnitQuat]) -> [&[UnitQuat]; 2] {
    let (a, b) = span.split_at(span.len().min(CHUNK));
    [a, b]
}

/// `one` of each block of a span (starting at rotation `first`), as [`over_blocks`] takes it.
fn each_block<T>(
    span: &[UnitQuat],
    first: usize,
    one: impl Fn(&[UnitQuat], usize) -> T,
) -> [Option<T>; 2] {
    let [a, b] = blocks(span);
    [
        Some(one(a, first)),
        (!b.is_empty()).then(|| one(b, first + CHUNK)),
    ]
}

/// Whether the two blocks of a span take the two-block kernels of AVX-512: `simd` has it and
/// both are whole blocks.
#[cfg(target_arch = "x86_64")]
fn two_blocks_in_lanes(simd: Simd, blocks: &[&[UnitQuat]; 2]) -> bool {
    simd.level() >= Level::Avx512Vl && blocks.iter().all(|b| b.len() == CHUNK)
}

/// The moments of gᵢ = dᵢ = σᵢqᵢ − r (σᵢ = sign(r·qᵢ)) or gᵢ = r* ⊗ dᵢ ([`Frame`]) over the
/// set, with the weights divided by the largest: W = Σ wᵢ, u = Σ wᵢgᵢ and G = Σ wᵢgᵢgᵢᵀ.
pub(super) fn moments(
    rotations: &[UnitQuat],
    w: &Weights<'_>,
    r: &[f64; 4],
    frame: Frame,
) -> Moments {
    moments_at(Simd::detect(), rotations, w, r, frame)
}

/// [`moments`] with the kernels of `simd`.
fn moments_at(
    simd: Simd,
    rotations: &[UnitQuat],
    w: &Weights<'_>,
    r: &[f64; 4],
    frame: Frame,
) -> Moments {
    let weights = *w;
    over_blocks(
        rotations,
        |span, first| {
            #[cfg(target_arch = "x86_64")]
            if let two = blocks(span)
                && frame == Frame::About
                && two_blocks_in_lanes(simd, &two)
            {
                // SAFETY: a `Simd` is made only by `Simd::detect`, and AVX-512F/VL and AVX2 +
                // FMA are its level `Avx512Vl`: the CPU has them, the only requirement.
                let [a, b] = unsafe { avx512::two_block_moments(two, first, weights, r) };
                return [Some(a), Some(b)];
            }
            each_block(span, first, |block, first| {
                block_moments(block, first, weights, r, frame, simd)
            })
        },
        Moments::add,
    )
}

/// Σ wᵢ sin² hᵢ about q, the weights divided by the largest.
pub(super) fn sin2_sum(rotations: &[UnitQuat], w: &Weights<'_>, q: &[f64; 4]) -> f64 {
    sin2_sum_at(Simd::detect(), rotations, w, q)
}

/// [`sin2_sum`] with the kernels of `simd`.
fn sin2_sum_at(simd: Simd, rotations: &[UnitQuat], w: &Weights<'_>, q: &[f64; 4]) -> f64 {
    let weights = *w;
    over_blocks(
        rotations,
        |span, first| {
            #[cfg(target_arch = "x86_64")]
            if let two = blocks(span)
                && two_blocks_in_lanes(simd, &two)
            {
                // SAFETY: as in `moments_at`.
                let [a, b] = unsafe { avx512::two_block_sin2(two, first, weights, q) };
                return [Some(a), Some(b)];
            }
            each_block(span, first, |block, first| {
                block_sin2(block, first, weights, q, simd)
            })
        },
        |total: &mut f64, x| *total += x,
    )
}

/// Sets that [`set_moments`] and [`set_sin2_sums`] take at once, one per lane.
pub(super) const SETS: usize = 4;

/// Whether [`set_moments`] and [`set_sin2_sums`] take these sets in lanes: `simd` has AVX2 and
/// FMA, and each set fills one summation block of at least a group ([`moments`] sums shorter
/// ones one rotation after the other, longer ones about r in several blocks).
pub(super) fn sets_in_lanes(simd: Simd, sets: &[&[UnitQuat]; SETS]) -> bool {
    simd.level() >= Level::Avx2 && sets.iter().all(|s| one_lane_block(s))
}

/// Whether a set fills one summation block of at least a group: the sets the passes in lanes
/// take.
fn one_lane_block(set: &[UnitQuat]) -> bool {
    (GROUP..=CHUNK).contains(&set.len())
}

/// The moments of four sets in lanes: entry k of every set's W, u, G (in [`Moments`]' order:
/// W, u₀…u₃, G₀₀ G₀₁ … G₃₃) across the lanes, `[k][set]`.
pub(super) type LaneMoments = [[f64; SETS]; 15];

impl Moments {
    /// Set `s`'s moments from their lanes (of four sets, as [`LaneMoments`], or of any number).
    pub(super) fn of_lane<const N: usize>(lanes: &[[f64; N]; 15], s: usize) -> Moments {
        Moments {
            weight: lanes[0][s],
            first: std::array::from_fn(|k| lanes[1 + k][s]),
            second: std::array::from_fn(|e| lanes[5 + e][s]),
        }
    }
}

/// `moments(set, w, r, Frame::In)` of four sets at once, with the kernels of `simd`: one set
/// per lane when [`sets_in_lanes`] accepts them, else one after the other (the set-by-set
/// passes of `simd`); the same values bit for bit.
/// Rotation i of a set is added to the partial sums that [`moments`] adds it to (lane i mod 4
/// of its block), which are kept apart here and added in its order, with the same operations;
/// a set shorter than the longest is padded with its reference rotation, whose g is exactly
/// zero and adds nothing.
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
pub(super) fn set_moments(
    simd: Simd,
    sets: &[&[UnitQuat]; SETS],
    weights: &[Weights<'_>; SETS],
    refs: &[[f64; 4]; SETS],
) -> LaneMoments {
    #[cfg(target_arch = "x86_64")]
    if sets_in_lanes(simd, sets)
        && let Some(lanes) = call_kernel!(
            simd,
            avx2::set_moments,
            avx2::set_moments_wide,
            (sets, weights, refs)
        )
    {
        return lanes;
    }
    // Sets the lanes do not take: one by one, the same values.
    let each: [Moments; SETS] =
        std::array::from_fn(|s| moments_at(simd, sets[s], &weights[s], &refs[s], Frame::In));
    std::array::from_fn(|k| {
        std::array::from_fn(|s| match k {
            0 => each[s].weight,
            1..5 => each[s].first[k - 1],
            _ => each[s].second[k - 5],
        })
    })
}

/// `sin2_sum(set, w, q)` of four sets at once, with the kernels of `simd`, bit for bit (as
/// [`set_moments`]).
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
pub(super) fn set_sin2_sums(
    simd: Simd,
    sets: &[&[UnitQuat]; SETS],
    weights: &[Weights<'_>; SETS],
    qs: &[[f64; 4]; SETS],
) -> [f64; SETS] {
    #[cfg(target_arch = "x86_64")]
    if sets_in_lanes(simd, sets)
        && let Some(sums) = call_kernel!(
            simd,
            avx2::set_sin2_sums,
            avx2::set_sin2_sums_wide,
            (sets, weights, qs)
        )
    {
        return sums;
    }
    std::array::from_fn(|s| sin2_sum_at(simd, sets[s], &weights[s], &qs[s]))
}

/// Sets that [`set_moments_eight`] and [`set_sin2_sums_eight`] take at once.
pub(super) const EIGHT: usize = 2 * SETS;

// The sets of the passes in lanes are those of the squarings in lanes, four and eight.
const _: () = assert!(
    SETS == crate::geometry::linalg::DOMINANT_LANES && EIGHT == crate::geometry::linalg::WIDE_LANES
);

/// The moments of eight sets in lanes, as [`LaneMoments`]: `[k][set]`.
pub(super) type EightMoments = [[f64; EIGHT]; 15];

/// [`set_moments`] of eight sets at once: on AVX-512 (where `simd` has it) one set per lane of
/// 512-bit registers, whose arithmetic rate is that of 256-bit ones on the CPUs that have
/// them, each lane with the operations of the four-lane kernels; else four by four. The same
/// values bit for bit.
pub(super) fn set_moments_eight(
    simd: Simd,
    sets: &[&[UnitQuat]; EIGHT],
    weights: &[Weights<'_>; EIGHT],
    refs: &[[f64; 4]; EIGHT],
) -> EightMoments {
    #[cfg(target_arch = "x86_64")]
    if eight_in_lanes(simd, sets) {
        // SAFETY: a `Simd` is made only by `Simd::detect`, and AVX-512F/VL and AVX2 + FMA are
        // its level `Avx512Vl`: the CPU has them, the only requirement.
        return unsafe { avx512::set_moments(sets, weights, refs) };
    }
    let [a, b] = by_fours(sets, weights, refs, |s, w, r| set_moments(simd, s, w, r));
    std::array::from_fn(|k| std::array::from_fn(|l| [a, b][l / SETS][k][l % SETS]))
}

/// [`set_sin2_sums`] of eight sets at once, as [`set_moments_eight`].
pub(super) fn set_sin2_sums_eight(
    simd: Simd,
    sets: &[&[UnitQuat]; EIGHT],
    weights: &[Weights<'_>; EIGHT],
    qs: &[[f64; 4]; EIGHT],
) -> [f64; EIGHT] {
    #[cfg(target_arch = "x86_64")]
    if eight_in_lanes(simd, sets) {
        // SAFETY: as in `set_moments_eight`.
        return unsafe { avx512::set_sin2_sums(sets, weights, qs) };
    }
    let [a, b] = by_fours(sets, weights, qs, |s, w, q| set_sin2_sums(simd, s, w, q));
    std::array::from_fn(|l| [a, b][l / SETS][l % SETS])
}

/// `f` of the first four sets and of the last four (with their weights and quaternions).
fn by_fours<'s, 'w, T>(
    sets: &[&'s [UnitQuat]; EIGHT],
    weights: &[Weights<'w>; EIGHT],
    qs: &[[f64; 4]; EIGHT],
    f: impl Fn(&[&'s [UnitQuat]; SETS], &[Weights<'w>; SETS], &[[f64; 4]; SETS]) -> T,
) -> [T; 2] {
    [0, SETS].map(|h| {
        f(
            &std::array::from_fn(|l| sets[h + l]),
            &std::array::from_fn(|l| weights[h + l]),
            &std::array::from_fn(|l| qs[h + l]),
        )
    })
}

/// Whether the eight-set passes run in the lanes of 512-bit registers: `simd` has AVX-512
/// and each set fills one summation block of at least a group (as [`sets_in_lanes`]).
#[cfg(target_arch = "x86_64")]
pub(super) fn eight_in_lanes(simd: Simd, sets: &[&[UnitQuat]; EIGHT]) -> bool {
    simd.level() >= Level::Avx512Vl && sets.iter().all(|s| one_lane_block(s))
}

/// The per-lane helpers of the lane kernels, for one register type (`__m256d` in [`avx2`],
/// `__m512d` in [`avx512`]) and its operations: the same operations in the same order at either
/// width, so each lane gives the bits of the portable code.
#[cfg(target_arch = "x86_64")]
macro_rules! lane_helpers {
    (
        $features:literal, $reg:ty,
        mul: $mul:ident, add: $add:ident, sub: $sub:ident,
        fmadd: $fmadd:ident, fnmadd: $fnmadd:ident, max: $max:ident,
        zero: $zero:ident, sign: $sign:ident
    ) => {
        /// σc − p per component, σ = sign(p·c) (the dot product left to right), as
        /// `difference`.
        #[target_feature(enable = $features)]
        fn differences(p: &[$reg; 4], c: &[$reg; 4]) -> [$reg; 4] {
            let m = $mul;
            let dot = $add(
                $add($add(m(p[0], c[0]), m(p[1], c[1])), m(p[2], c[2])),
                m(p[3], c[3]),
            );
            let sigma = $sign(dot);
            [
                $sub(m(sigma, c[0]), p[0]),
                $sub(m(sigma, c[1]), p[1]),
                $sub(m(sigma, c[2]), p[2]),
                $sub(m(sigma, c[3]), p[3]),
            ]
        }

        /// `super::in_frame` in lanes.
        #[target_feature(enable = $features)]
        fn in_frame(r: &[$reg; 4], d: &[$reg; 4]) -> [$reg; 4] {
            let (m, add, sub) = ($mul, $add, $sub);
            let [rw, rx, ry, rz] = *r;
            [
                add(add(add(m(rw, d[0]), m(rx, d[1])), m(ry, d[2])), m(rz, d[3])),
                sub(sub(m(rw, d[1]), m(d[0], rx)), sub(m(ry, d[3]), m(rz, d[2]))),
                sub(sub(m(rw, d[2]), m(d[0], ry)), sub(m(rz, d[1]), m(rx, d[3]))),
                sub(sub(m(rw, d[3]), m(d[0], rz)), sub(m(rx, d[2]), m(ry, d[1]))),
            ]
        }

        /// w·x, or x for unit weights (`None`), which is the same bits.
        #[target_feature(enable = $features)]
        fn weighted(w: Option<$reg>, x: $reg) -> $reg {
            match w {
                None => x,
                Some(w) => $mul(w, x),
            }
        }

        /// One group's contribution to the moment lanes W, u₀…u₃, G₀₀ G₀₁ … G₃₃ (fifteen of
        /// sixteen registers; `w` `None`: unit weights, whose W the caller sets to the count).
        #[target_feature(enable = $features)]
        fn add_moments(acc: &mut [$reg; 16], w: Option<$reg>, g: &[$reg; 4]) {
            if let Some(w) = w {
                acc[0] = $add(acc[0], w);
            }
            let mut e = 5;
            for k in 0..4 {
                let wgk = weighted(w, g[k]);
                acc[1 + k] = $add(acc[1 + k], wgk);
                for gj in &g[k..] {
                    acc[e] = $fmadd(wgk, *gj, acc[e]);
                    e += 1;
                }
            }
        }

        /// sin² h in lanes from the differences d = σqᵢ − q (as `super::sin2_half_angle`).
        #[target_feature(enable = $features)]
        fn sin2_lanes(qv: &[$reg; 4], d: &[$reg; 4]) -> $reg {
            let f = $fmadd;
            let dd = f(d[3], d[3], f(d[2], d[2], f(d[1], d[1], $mul(d[0], d[0]))));
            let qd = f(
                qv[3],
                d[3],
                f(qv[2], d[2], f(qv[1], d[1], $mul(qv[0], d[0]))),
            );
            $max($fnmadd(qd, qd, dd), $zero())
        }
    };
}

/// Rotation i of each set in its lane (the set's `pad` past its end; each loaded from where it
/// is stored) as the columns `$transpose` makes of them, and the weights in lanes (`weights_in`
/// of the kernel's module) when any set is weighted (0 past the end; 1 for an unweighted set):
/// the loop body of the four- and eight-set passes. A macro, not a function: a
/// `target_feature` function is not inlined into the loop.
#[cfg(target_arch = "x86_64")]
macro_rules! rotation_i {
    ($sets:expr, $weights:expr, $pad:expr, $i:expr, $any_weights:expr, $transpose:ident) => {{
        let (sets, weights, pad, i) = ($sets, $weights, $pad, $i);
        let q = |s: usize| sets[s].get(i).map_or(&pad[s], UnitQuat::wxyz_ref);
        let w = $any_weights.then(|| {
            weights_in(std::array::from_fn(|s| {
                if i < sets[s].len() {
                    weights[s].at(i)
                } else {
                    0.0
                }
            }))
        });
        ($transpose(std::array::from_fn(q)), w)
    }};
}

/// The passes on AVX2 registers: the operations of the portable code, in its order, on four
/// rotations at a time (lane l of a register holds rotation 4j + l of a block; a missing lane
/// holds the reference rotation itself at weight 0, which adds exact zeros).
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{Moments, SETS, UnitQuat, Weights, lane_total};
    use crate::geometry::simd::lane_kernel;
    use std::arch::x86_64::{
        __m256d, _CMP_LT_OQ, _mm_cvtsd_f64, _mm_unpackhi_pd, _mm256_add_pd, _mm256_blendv_pd,
        _mm256_castpd256_pd128, _mm256_cmp_pd, _mm256_div_pd, _mm256_extractf128_pd,
        _mm256_fmadd_pd, _mm256_fnmadd_pd, _mm256_hadd_pd, _mm256_loadu_pd, _mm256_max_pd,
        _mm256_mul_pd, _mm256_permute2f128_pd, _mm256_set1_pd, _mm256_setr_pd, _mm256_setzero_pd,
        _mm256_storeu_pd, _mm256_sub_pd, _mm256_unpackhi_pd, _mm256_unpacklo_pd,
    };

    /// Component k of up to four rotations in the lanes of register k; a missing lane is `pad`.
    #[target_feature(enable = "avx2,fma")]
    fn columns(group: &[UnitQuat], pad: &[f64; 4]) -> [__m256d; 4] {
        let q = |l: usize| group.get(l).map_or(*pad, UnitQuat::wxyz);
        let (a, b, c, d) = (q(0), q(1), q(2), q(3));
        [
            _mm256_setr_pd(a[0], b[0], c[0], d[0]),
            _mm256_setr_pd(a[1], b[1], c[1], d[1]),
            _mm256_setr_pd(a[2], b[2], c[2], d[2]),
            _mm256_setr_pd(a[3], b[3], c[3], d[3]),
        ]
    }

    /// The weights of rotations `first`… of a group of `n` (0 in a missing lane).
    #[target_feature(enable = "avx2,fma")]
    fn weight_lanes(weights: Weights<'_>, first: usize, n: usize) -> __m256d {
        let w = |l: usize| {
            if l < n { weights.at(first + l) } else { 0.0 }
        };
        _mm256_setr_pd(w(0), w(1), w(2), w(3))
    }

    /// The four lanes of a register.
    #[target_feature(enable = "avx2,fma")]
    fn lanes(x: __m256d) -> [f64; 4] {
        let lo = _mm256_castpd256_pd128(x);
        let hi = _mm256_extractf128_pd::<1>(x);
        [
            _mm_cvtsd_f64(lo),
            _mm_cvtsd_f64(_mm_unpackhi_pd(lo, lo)),
            _mm_cvtsd_f64(hi),
            _mm_cvtsd_f64(_mm_unpackhi_pd(hi, hi)),
        ]
    }

    /// A quaternion broadcast to every lane.
    #[target_feature(enable = "avx2,fma")]
    fn broadcast(q: &[f64; 4]) -> [__m256d; 4] {
        [
            _mm256_set1_pd(q[0]),
            _mm256_set1_pd(q[1]),
            _mm256_set1_pd(q[2]),
            _mm256_set1_pd(q[3]),
        ]
    }

    lane_helpers! {
        "avx2,fma", __m256d,
        mul: _mm256_mul_pd, add: _mm256_add_pd, sub: _mm256_sub_pd,
        fmadd: _mm256_fmadd_pd, fnmadd: _mm256_fnmadd_pd, max: _mm256_max_pd,
        zero: _mm256_setzero_pd, sign: sign
    }

    /// ±1 in each lane: −1 where `dot` < 0 (not for NaN).
    #[target_feature(enable = "avx2,fma")]
    fn sign(dot: __m256d) -> __m256d {
        let negative = _mm256_cmp_pd::<_CMP_LT_OQ>(dot, _mm256_setzero_pd());
        _mm256_blendv_pd(_mm256_set1_pd(1.0), _mm256_set1_pd(-1.0), negative)
    }

    /// Four quaternions as columns: register k holds component k of `group[0..4]` (four loads
    /// and a 4×4 transpose in registers).
    #[target_feature(enable = "avx2,fma")]
    fn transpose(group: &[UnitQuat]) -> [__m256d; 4] {
        transpose_refs([
            group[0].wxyz_ref(),
            group[1].wxyz_ref(),
            group[2].wxyz_ref(),
            group[3].wxyz_ref(),
        ])
    }

    /// The scaled weights of rotations `first`…`first + 3` (all present), as `Weights::at`
    /// computes them (w / max).
    #[target_feature(enable = "avx2,fma")]
    fn weight_group(values: &[f64], first: usize, max: __m256d) -> __m256d {
        let w = &values[first..first + 4];
        // SAFETY: `w` is four contiguous f64; loadu has no alignment requirement.
        _mm256_div_pd(unsafe { _mm256_loadu_pd(w.as_ptr()) }, max)
    }

    /// The block's weights: `None` for unit weights (the products w·x = x are then skipped,
    /// which changes no bit), else the given values and their largest one in every lane.
    #[target_feature(enable = "avx2,fma")]
    fn given(weights: Weights<'_>) -> Option<(&[f64], __m256d)> {
        match weights {
            Weights::Unit => None,
            Weights::Given { values, max } => Some((values, _mm256_set1_pd(max))),
        }
    }

    lane_kernel! {
    /// `super::block_moments_portable` on AVX2 (both variants).
    pub(super) fn block_moments / block_moments_wide<const FRAME: bool>(
        block: &[UnitQuat],
        first: usize,
        weights: Weights<'_>,
        r: &[f64; 4],
    ) -> Moments {
        let rv = broadcast(r);
        let given = given(weights);
        let w_of = |j: usize| given.map(|(values, max)| weight_group(values, first + 4 * j, max));
        let framed = |d: [__m256d; 4]| if FRAME { in_frame(&rv, &d) } else { d };
        let g_of = |group: &[UnitQuat]| framed(differences(&rv, &transpose(group)));
        let mut acc = [_mm256_setzero_pd(); 16];
        let groups = block.chunks_exact(4);
        let tail = groups.remainder();
        for (j, group) in groups.enumerate() {
            add_moments(&mut acc, w_of(j), &g_of(group));
        }
        if !tail.is_empty() {
            let at = first + block.len() - tail.len();
            let w = Some(weight_lanes(weights, at, tail.len()));
            add_moments(&mut acc, w, &framed(differences(&rv, &columns(tail, r))));
        }
        // The fifteen lane totals, four at a time, into W, u₀…u₃, G₀₀…G₃₃ (and one zero).
        let mut t = [0.0_f64; 16];
        for (four, out) in acc.chunks_exact(4).zip(t.chunks_exact_mut(4)) {
            let sums = totals(four[0], four[1], four[2], four[3]);
            // SAFETY: `out` is four contiguous f64; storeu has no alignment requirement.
            unsafe { _mm256_storeu_pd(out.as_mut_ptr(), sums) };
        }
        if given.is_none() {
            // The lanes of W would hold the counts of their rotations: their total, exactly.
            t[0] = block.len() as f64;
        }
        Moments {
            weight: t[0],
            first: [t[1], t[2], t[3], t[4]],
            second: std::array::from_fn(|e| t[5 + e]),
        }
    }
    }

    /// Four quaternions as the columns of four registers (register k: their components k).
    #[target_feature(enable = "avx2,fma")]
    fn transpose_quats(q: &[[f64; 4]; 4]) -> [__m256d; 4] {
        transpose_refs([&q[0], &q[1], &q[2], &q[3]])
    }

    /// [`transpose_quats`] of quaternions where they are stored.
    #[target_feature(enable = "avx2,fma")]
    fn transpose_refs(q: [&[f64; 4]; 4]) -> [__m256d; 4] {
        // SAFETY: four contiguous f64 each; loadu has no alignment requirement.
        let load = |v: &[f64; 4]| unsafe { _mm256_loadu_pd(v.as_ptr()) };
        let (a, b, c, d) = (load(q[0]), load(q[1]), load(q[2]), load(q[3]));
        let (ab02, ab13) = (_mm256_unpacklo_pd(a, b), _mm256_unpackhi_pd(a, b));
        let (cd02, cd13) = (_mm256_unpacklo_pd(c, d), _mm256_unpackhi_pd(c, d));
        [
            _mm256_permute2f128_pd::<0x20>(ab02, cd02),
            _mm256_permute2f128_pd::<0x20>(ab13, cd13),
            _mm256_permute2f128_pd::<0x31>(ab02, cd02),
            _mm256_permute2f128_pd::<0x31>(ab13, cd13),
        ]
    }

    /// Four weights in the lanes of a register.
    #[target_feature(enable = "avx2,fma")]
    fn weights_in(w: [f64; SETS]) -> __m256d {
        _mm256_setr_pd(w[0], w[1], w[2], w[3])
    }

    lane_kernel! {
    /// [`super::set_moments`]: block_moments::<true>'s operations on each lane, its four
    /// partial sums per lane kept in `acc[i % 4]`.
    pub(super) fn set_moments / set_moments_wide(
        sets: &[&[UnitQuat]; SETS],
        weights: &[Weights<'_>; SETS],
        refs: &[[f64; 4]; SETS],
    ) -> super::LaneMoments {
        let rv = transpose_quats(refs);
        let any_weights = weights.iter().any(|w| matches!(w, Weights::Given { .. }));
        let n = sets.iter().map(|s| s.len()).max().unwrap_or(0);
        // Partial sum p takes rotations p, p + 4, … in order, as lane p of block_moments'
        // registers does: one partial sum at a time, so its fifteen lanes stay in registers.
        let mut acc = [[_mm256_setzero_pd(); 16]; 4];
        for (p, sums) in acc.iter_mut().enumerate() {
            let mut lanes = [_mm256_setzero_pd(); 16];
            for i in (p..n).step_by(4) {
                let (c, w) = rotation_i!(sets, weights, refs, i, any_weights, transpose_refs);
                add_moments(&mut lanes, w, &in_frame(&rv, &differences(&rv, &c)));
            }
            *sums = lanes;
        }
        let mut t = [[0.0_f64; 4]; 15];
        for (m, out) in t.iter_mut().enumerate() {
            // Added to +0, as `over_blocks` adds a block's total to its zero: a total of −0
            // (an underflowed negative product) comes out +0 on both paths.
            let sum = _mm256_add_pd(
                _mm256_setzero_pd(),
                _mm256_add_pd(
                    _mm256_add_pd(acc[0][m], acc[1][m]),
                    _mm256_add_pd(acc[2][m], acc[3][m]),
                ),
            );
            // SAFETY: four contiguous f64; storeu has no alignment requirement.
            unsafe { _mm256_storeu_pd(out.as_mut_ptr(), sum) };
        }
        // Unit weights: W is the count, as block_moments has it.
        for (s, set) in sets.iter().enumerate() {
            if let Weights::Unit = weights[s] {
                t[0][s] = set.len() as f64;
            }
        }
        t
    }
    }

    lane_kernel! {
    /// [`super::set_sin2_sums`]: block_sin2's operations on each lane, its four partial sums
    /// per lane kept in `acc[i % 4]`.
    pub(super) fn set_sin2_sums / set_sin2_sums_wide(
        sets: &[&[UnitQuat]; SETS],
        weights: &[Weights<'_>; SETS],
        qs: &[[f64; 4]; SETS],
    ) -> [f64; SETS] {
        let qv = transpose_quats(qs);
        let any_weights = weights.iter().any(|w| matches!(w, Weights::Given { .. }));
        let n = sets.iter().map(|s| s.len()).max().unwrap_or(0);
        // Partial sum p takes rotations p, p + 4, … in order (as set_moments).
        let mut acc = [_mm256_setzero_pd(); 4];
        for (p, sum) in acc.iter_mut().enumerate() {
            for i in (p..n).step_by(4) {
                let (c, w) = rotation_i!(sets, weights, qs, i, any_weights, transpose_refs);
                let s2 = sin2_lanes(&qv, &differences(&qv, &c));
                *sum = _mm256_add_pd(*sum, weighted(w, s2));
            }
        }
        // Added to +0 as `over_blocks` adds it (a sum of non-negative terms is never −0; the
        // same operations all the same).
        lanes(_mm256_add_pd(
            _mm256_setzero_pd(),
            _mm256_add_pd(_mm256_add_pd(acc[0], acc[1]), _mm256_add_pd(acc[2], acc[3])),
        ))
    }
    }

    /// The lane totals (l₀ + l₁) + (l₂ + l₃) of four registers, as `lane_total` adds them, in
    /// one register: two horizontal adds, two lane swaps and one add.
    #[target_feature(enable = "avx2,fma")]
    fn totals(a: __m256d, b: __m256d, c: __m256d, d: __m256d) -> __m256d {
        // [a₀+a₁, b₀+b₁, a₂+a₃, b₂+b₃] and the same for c, d.
        let (ab, cd) = (_mm256_hadd_pd(a, b), _mm256_hadd_pd(c, d));
        let low = _mm256_permute2f128_pd::<0x20>(ab, cd);
        let high = _mm256_permute2f128_pd::<0x31>(ab, cd);
        _mm256_add_pd(low, high)
    }

    lane_kernel! {
    /// `super::block_sin2_portable` on AVX2 (both variants).
    pub(super) fn block_sin2 / block_sin2_wide(
        block: &[UnitQuat],
        first: usize,
        weights: Weights<'_>,
        q: &[f64; 4],
    ) -> f64 {
        let qv = broadcast(q);
        let given = given(weights);
        let w_of = |j: usize| given.map(|(values, max)| weight_group(values, first + 4 * j, max));
        let mut sum = _mm256_setzero_pd();
        let groups = block.chunks_exact(4);
        let tail = groups.remainder();
        for (j, group) in groups.enumerate() {
            let s2 = sin2_lanes(&qv, &differences(&qv, &transpose(group)));
            sum = _mm256_add_pd(sum, weighted(w_of(j), s2));
        }
        if !tail.is_empty() {
            let w = weight_lanes(weights, first + block.len() - tail.len(), tail.len());
            let s2 = sin2_lanes(&qv, &differences(&qv, &columns(tail, q)));
            sum = _mm256_add_pd(sum, _mm256_mul_pd(w, s2));
        }
        lane_total(&lanes(sum))
    }
    }
}

/// The passes on 512-bit registers, with the operations of the [`avx2`] kernels lane by lane
/// in their order (so each block's or set's sums are the same bits): two whole blocks of one
/// set, block a in lanes 0–3 and block b in lanes 4–7 (`two_block_moments`, `two_block_sin2`),
/// or eight sets, set l in lane l (`set_moments`, `set_sin2_sums`).
#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{CHUNK, EIGHT, EightMoments, Moments, UnitQuat, Weights, lane_total};
    use std::arch::x86_64::{
        __m512d, __m512i, _CMP_LT_OQ, _mm256_loadu_pd, _mm512_add_pd, _mm512_castpd256_pd512,
        _mm512_cmp_pd_mask, _mm512_div_pd, _mm512_fmadd_pd, _mm512_fnmadd_pd, _mm512_insertf64x4,
        _mm512_mask_blend_pd, _mm512_max_pd, _mm512_mul_pd, _mm512_permutex2var_pd, _mm512_set1_pd,
        _mm512_setr_epi64, _mm512_setr_pd, _mm512_setzero_pd, _mm512_storeu_pd, _mm512_sub_pd,
        _mm512_unpackhi_pd, _mm512_unpacklo_pd,
    };

    /// Eight quaternions as the columns of four registers (register k: their components k).
    #[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
    fn transpose(q: [&[f64; 4]; EIGHT]) -> [__m512d; 4] {
        // SAFETY: four contiguous f64 each; loadu has no alignment requirement.
        let load = |v: &[f64; 4]| unsafe { _mm256_loadu_pd(v.as_ptr()) };
        // [qₗ | qₗ₊₄]: components w x y z of set l, then of set l + 4.
        let pair =
            |l: usize| _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(load(q[l])), load(q[l + 4]));
        let (a, b, c, d) = (pair(0), pair(1), pair(2), pair(3));
        // Per 128-bit block: [a w, b w], [a y, b y], … and [a x, b x], [a z, b z], ….
        let (ab_wy, ab_xz) = (_mm512_unpacklo_pd(a, b), _mm512_unpackhi_pd(a, b));
        let (cd_wy, cd_xz) = (_mm512_unpacklo_pd(c, d), _mm512_unpackhi_pd(c, d));
        // Blocks 0 and 2 (w, or x) or 1 and 3 (y, or z) of ab and cd, interleaved.
        let first: __m512i = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13);
        let second: __m512i = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
        [
            _mm512_permutex2var_pd(ab_wy, first, cd_wy),
            _mm512_permutex2var_pd(ab_xz, first, cd_xz),
            _mm512_permutex2var_pd(ab_wy, second, cd_wy),
            _mm512_permutex2var_pd(ab_xz, second, cd_xz),
        ]
    }

    lane_helpers! {
        "avx2,fma,avx512f,avx512vl", __m512d,
        mul: _mm512_mul_pd, add: _mm512_add_pd, sub: _mm512_sub_pd,
        fmadd: _mm512_fmadd_pd, fnmadd: _mm512_fnmadd_pd, max: _mm512_max_pd,
        zero: _mm512_setzero_pd, sign: sign
    }

    /// ±1 in each lane: −1 where `dot` < 0 (not for NaN), as `avx2::sign`.
    #[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
    fn sign(dot: __m512d) -> __m512d {
        let negative = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(dot, _mm512_setzero_pd());
        _mm512_mask_blend_pd(negative, _mm512_set1_pd(1.0), _mm512_set1_pd(-1.0))
    }

    /// The per-lane total 0 + ((p₀ + p₁) + (p₂ + p₃)) of four partial sums, as the AVX2 set
    /// kernels add them.
    #[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
    fn total(p: [__m512d; 4]) -> __m512d {
        _mm512_add_pd(
            _mm512_setzero_pd(),
            _mm512_add_pd(_mm512_add_pd(p[0], p[1]), _mm512_add_pd(p[2], p[3])),
        )
    }

    /// The eight lanes of a register.
    #[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
    fn lanes(x: __m512d) -> [f64; EIGHT] {
        let mut out = [0.0; EIGHT];
        // SAFETY: eight contiguous f64; storeu has no alignment requirement.
        unsafe { _mm512_storeu_pd(out.as_mut_ptr(), x) };
        out
    }

    /// Eight weights in the lanes of a register.
    #[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
    fn weights_in(w: [f64; EIGHT]) -> __m512d {
        _mm512_setr_pd(w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7])
    }

    /// Register k: component k of rotations 4j… of block a in lanes 0–3 and of block b in
    /// lanes 4–7.
    #[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
    fn group_pair(blocks: &[&[UnitQuat]; 2], j: usize) -> [__m512d; 4] {
        transpose(std::array::from_fn(|l| {
            blocks[l / 4][4 * j + l % 4].wxyz_ref()
        }))
    }

    /// The scaled weights of rotations 4j… of both blocks, as `avx2::weight_group` computes
    /// them (w / max), or `None` for unit weights.
    #[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
    fn weight_pair(weights: Weights<'_>, first: usize, j: usize) -> Option<__m512d> {
        let Weights::Given { values, max } = weights else {
            return None;
        };
        let a = &values[first + 4 * j..first + 4 * j + 4];
        let b = &values[first + CHUNK + 4 * j..first + CHUNK + 4 * j + 4];
        // SAFETY: four contiguous f64 each; loadu has no alignment requirement.
        let load = |w: &[f64]| unsafe { _mm256_loadu_pd(w.as_ptr()) };
        let both = _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(load(a)), load(b));
        Some(_mm512_div_pd(both, _mm512_set1_pd(max)))
    }

    /// The lane totals (l₀ + l₁) + (l₂ + l₃) of each half of a register, as `lane_total` adds
    /// them: block a's and block b's.
    #[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
    fn half_totals(x: __m512d) -> [f64; 2] {
        let l = lanes(x);
        [0, 4].map(|h| lane_total(&[l[h], l[h + 1], l[h + 2], l[h + 3]]))
    }

    /// `avx2::block_moments::<false>` of two whole blocks at once (the second starting at
    /// rotation `first + CHUNK`): block a in lanes 0–3, block b in lanes 4–7, each half with
    /// that kernel's operations, so each block's moments are its bits.
    #[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
    pub(super) fn two_block_moments(
        blocks: [&[UnitQuat]; 2],
        first: usize,
        weights: Weights<'_>,
        r: &[f64; 4],
    ) -> [Moments; 2] {
        let rv = r.map(|x| _mm512_set1_pd(x));
        let mut acc = [_mm512_setzero_pd(); 16];
        for j in 0..CHUNK / 4 {
            let w = weight_pair(weights, first, j);
            add_moments(&mut acc, w, &differences(&rv, &group_pair(&blocks, j)));
        }
        let t: [[f64; 2]; 16] = acc.map(|x| half_totals(x));
        [0, 1].map(|h| Moments {
            // Unit weights: the lanes of W would hold the counts, their total exactly.
            weight: match weights {
                Weights::Unit => CHUNK as f64,
                Weights::Given { .. } => t[0][h],
            },
            first: std::array::from_fn(|k| t[1 + k][h]),
            second: std::array::from_fn(|e| t[5 + e][h]),
        })
    }

    /// `avx2::block_sin2` of two whole blocks at once, as [`two_block_moments`].
    #[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
    pub(super) fn two_block_sin2(
        blocks: [&[UnitQuat]; 2],
        first: usize,
        weights: Weights<'_>,
        q: &[f64; 4],
    ) -> [f64; 2] {
        let qv = q.map(|x| _mm512_set1_pd(x));
        let mut sum = _mm512_setzero_pd();
        for j in 0..CHUNK / 4 {
            let s2 = sin2_lanes(&qv, &differences(&qv, &group_pair(&blocks, j)));
            sum = _mm512_add_pd(sum, weighted(weight_pair(weights, first, j), s2));
        }
        half_totals(sum)
    }

    /// `super::set_moments_eight` on AVX-512: each lane the operations of
    /// `avx2::set_moments`.
    #[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
    pub(super) fn set_moments(
        sets: &[&[UnitQuat]; EIGHT],
        weights: &[Weights<'_>; EIGHT],
        refs: &[[f64; 4]; EIGHT],
    ) -> EightMoments {
        let rv = transpose(refs.each_ref());
        let any_weights = weights.iter().any(|w| matches!(w, Weights::Given { .. }));
        let n = sets.iter().map(|s| s.len()).max().unwrap_or(0);
        // Partial sum p takes rotations p, p + 4, … in order (as avx2::set_moments).
        let mut acc = [[_mm512_setzero_pd(); 16]; 4];
        for (p, sums) in acc.iter_mut().enumerate() {
            let mut lanes = [_mm512_setzero_pd(); 16];
            for i in (p..n).step_by(4) {
                let (c, w) = rotation_i!(sets, weights, refs, i, any_weights, transpose);
                add_moments(&mut lanes, w, &in_frame(&rv, &differences(&rv, &c)));
            }
            *sums = lanes;
        }
        let mut out: EightMoments =
            std::array::from_fn(|m| lanes(total([acc[0][m], acc[1][m], acc[2][m], acc[3][m]])));
        // Unit weights: W is the count, as block_moments has it.
        for (l, set) in sets.iter().enumerate() {
            if let Weights::Unit = weights[l] {
                out[0][l] = set.len() as f64;
            }
        }
        out
    }

    /// `super::set_sin2_sums_eight` on AVX-512: each lane the operations of
    /// `avx2::set_sin2_sums`.
    #[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
    pub(super) fn set_sin2_sums(
        sets: &[&[UnitQuat]; EIGHT],
        weights: &[Weights<'_>; EIGHT],
        qs: &[[f64; 4]; EIGHT],
    ) -> [f64; EIGHT] {
        let qv = transpose(qs.each_ref());
        let any_weights = weights.iter().any(|w| matches!(w, Weights::Given { .. }));
        let n = sets.iter().map(|s| s.len()).max().unwrap_or(0);
        let mut acc = [_mm512_setzero_pd(); 4];
        for (p, sum) in acc.iter_mut().enumerate() {
            for i in (p..n).step_by(4) {
                let (c, w) = rotation_i!(sets, weights, qs, i, any_weights, transpose);
                let s2 = sin2_lanes(&qv, &differences(&qv, &c));
                *sum = _mm512_add_pd(*sum, weighted(w, s2));
            }
        }
        lanes(total(acc))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::mean::Relative;
    use crate::geometry::testing::{random_quat, random_unit, rng};
    use rand::Rng;

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn every_kernel_variant_of_the_passes_equals_the_portable_code_bit_for_bit() {
        let levels = Simd::available();
        eprintln!("kernels compared with the portable passes: {levels:?}");
        let mut rng = rng(20070406);
        let mut compared = 0;
        for n in (1..40).chain([100, 255, 256]) {
            let set: Vec<UnitQuat> = (0..n).map(|_| random_quat(&mut rng)).collect();
            let values: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..3.0)).collect();
            let max = values.iter().fold(0.0_f64, |m, &w| m.max(w));
            let r = set[rng.random_range(0..n)].wxyz();
            let given = Weights::Given {
                values: &values,
                max,
            };
            for (weights, frame) in [Weights::Unit, given]
                .into_iter()
                .flat_map(|w| [(w, Frame::About), (w, Frame::In)])
            {
                let portable = block_moments_portable::<4, true>(&set, 0, weights, &r, frame);
                let s2 = block_sin2_portable(&set, 0, weights, &r);
                assert!(s2 > 0.0 || n == 1, "{n}");
                for &simd in &levels {
                    // The kernels called directly, also on blocks shorter than a group
                    // (`block_sin2` dispatches at any length).
                    let Some(fast) = kernel_moments(simd, &set, 0, weights, &r, frame) else {
                        continue;
                    };
                    let fast_s2 = block_sin2(&set, 0, weights, &r, simd);
                    assert_eq!(
                        fast.weight.to_bits(),
                        portable.weight.to_bits(),
                        "{n} {simd:?}"
                    );
                    for (a, b) in fast.first.iter().zip(&portable.first) {
                        assert_eq!(a.to_bits(), b.to_bits(), "{n} {simd:?}");
                    }
                    for (a, b) in fast.second.iter().zip(&portable.second) {
                        assert_eq!(a.to_bits(), b.to_bits(), "{n} {simd:?}");
                    }
                    assert_eq!(fast_s2.to_bits(), s2.to_bits(), "{n} {simd:?}");
                    compared += 1;
                }
            }
        }
        // Every variant this CPU has was compared on every block.
        assert_eq!(compared, (levels.len() - 1) * 42 * 4);
    }

    #[test]
    fn the_moments_in_r_frame_are_those_about_r_turned_by_r_star() {
        // u_In = L u_About and G_In = L G_About Lᵀ for L = [r* ⊗ ·], W alike, on clusters of
        // spreads from 1e-9 to 1 rad (relative to their own size: both are graded).
        let mut rng = rng(20070410);
        for trial in 0..300 {
            let n = rng.random_range(1..600);
            let spread = 10f64.powf(rng.random_range(-9.0..0.0));
            let centre = random_quat(&mut rng);
            let set: Vec<UnitQuat> = (0..n)
                .map(|_| {
                    let axis = random_unit(&mut rng);
                    let t = spread * rng.random_range(0.0..1.0);
                    centre.compose(&UnitQuat::from_axis_angle(&axis, t).unwrap())
                })
                .collect();
            let r = set[0].wxyz();
            let about = moments(&set, &Weights::Unit, &r, Frame::About);
            let inside = moments(&set, &Weights::Unit, &r, Frame::In);
            assert_eq!(about.weight, inside.weight);
            let turn = |v: &[f64; 4]| in_frame(&r, v);
            let entry = |m: &Moments, i: usize, j: usize| {
                let (i, j) = (i.min(j), i.max(j));
                m.second[[0, 4, 7, 9][i] + j - i]
            };
            let u = turn(&about.first);
            let scale = about.weight * spread;
            for (k, (a, b)) in u.iter().zip(inside.first).enumerate() {
                assert!((a - b).abs() <= 1e-13 * scale, "{trial} u{k}");
            }
            // (L G Lᵀ)ᵢⱼ = Σₖ Lᵢₖ (L G)ⱼₖ: turn the columns of G, then the rows.
            let cols: Vec<[f64; 4]> = (0..4)
                .map(|j| turn(&std::array::from_fn(|i| entry(&about, i, j))))
                .collect();
            let turned: [[f64; 4]; 4] =
                std::array::from_fn(|i| turn(&std::array::from_fn(|j| cols[j][i])));
            for (i, row) in turned.iter().enumerate() {
                for (j, want) in row.iter().enumerate() {
                    let got = entry(&inside, i, j);
                    assert!(
                        (want - got).abs() <= 1e-13 * scale * spread,
                        "{trial} G{i}{j}: {want} vs {got}"
                    );
                }
            }
        }
    }

    #[test]
    fn sets_of_several_blocks_have_the_portable_bits_at_every_level() {
        // Spans of two whole blocks take the two-block kernels where the CPU has AVX-512; a
        // last span of one block, or of a whole block and a part, takes the one-block kernels.
        let levels = Simd::available();
        let mut rng = rng(20070408);
        for n in [
            2 * CHUNK,
            2 * CHUNK + 1,
            3 * CHUNK - 5,
            4 * CHUNK,
            7 * CHUNK + 100,
        ] {
            let set: Vec<UnitQuat> = (0..n).map(|_| random_quat(&mut rng)).collect();
            let values: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..3.0)).collect();
            let given = Weights::new(n, Some(&values)).unwrap();
            let r = set[rng.random_range(0..n)].wxyz();
            let q = random_quat(&mut rng).wxyz();
            // The two-block kernels run where the CPU has AVX-512.
            #[cfg(target_arch = "x86_64")]
            assert_eq!(
                levels
                    .iter()
                    .any(|&simd| two_blocks_in_lanes(simd, &blocks(&set[..SPAN]))),
                Simd::detect().level() >= Level::Avx512Vl
            );
            for weights in [Weights::Unit, given] {
                let portable = moments_at(levels[0], &set, &weights, &r, Frame::About);
                let s2 = sin2_sum_at(levels[0], &set, &weights, &q);
                for &simd in &levels[1..] {
                    let fast = moments_at(simd, &set, &weights, &r, Frame::About);
                    let bits = |m: &Moments| {
                        (
                            m.weight.to_bits(),
                            m.first.map(f64::to_bits),
                            m.second.map(f64::to_bits),
                        )
                    };
                    assert_eq!(bits(&fast), bits(&portable), "{n} {simd:?}");
                    let fast_s2 = sin2_sum_at(simd, &set, &weights, &q);
                    assert_eq!(fast_s2.to_bits(), s2.to_bits(), "{n} {simd:?}");
                }
            }
        }
    }

    #[test]
    fn a_large_set_sums_its_blocks_in_order_whatever_the_threads() {
        let mut rng = rng(20070407);
        let set: Vec<UnitQuat> = (0..PARALLEL_MIN + 1000)
            .map(|_| random_quat(&mut rng))
            .collect();
        let r = set[17].wxyz();
        let simd = Simd::detect();
        let parallel = moments(&set, &Weights::Unit, &r, Frame::About);
        let mut sequential = Moments::default();
        for (b, block) in set.chunks(CHUNK).enumerate() {
            let m = block_moments(block, b * CHUNK, Weights::Unit, &r, Frame::About, simd);
            sequential.add(&m);
        }
        assert_eq!(parallel.weight, sequential.weight);
        assert_eq!(parallel.first, sequential.first);
        assert_eq!(parallel.second, sequential.second);
        let s2 = sin2_sum(&set, &Weights::Unit, &r);
        let want: f64 = set
            .chunks(CHUNK)
            .enumerate()
            .map(|(b, block)| block_sin2(block, b * CHUNK, Weights::Unit, &r, simd))
            .fold(0.0, |t, x| t + x);
        assert_eq!(s2.to_bits(), want.to_bits());
    }

    #[test]
    fn sin2_is_relatively_accurate_from_1e_12_rad_to_a_half_turn() {
        let mut rng = rng(20070408);
        for _ in 0..2000 {
            let q = random_quat(&mut rng);
            let axis = random_unit(&mut rng);
            let angle = 10f64.powf(rng.random_range(-12.0..0.5));
            let qi = q.compose(&UnitQuat::from_axis_angle(&axis, angle).unwrap());
            // The reference is the module's relative rotation of the same f64 inputs (its
            // vector part, accurate however small; sin h from atan2's parts): the inputs' own
            // rounding (≈ ε/angle relative) is the same for both.
            let got = sin2_half_angle(&q.wxyz(), &qi.wxyz());
            let r = Relative::new(&q.wxyz(), &qi.wxyz());
            let want = r.sin_h * r.sin_h;
            assert!(
                (got - want).abs() <= 8.0 * f64::EPSILON * want,
                "{angle:e}: {got:e} vs {want:e}"
            );
        }
    }
}

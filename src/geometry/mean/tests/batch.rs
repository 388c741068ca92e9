//! `rotation_means` (several sets, their chordal eigensolves and passes in lanes) gives every
//! set exactly what `rotation_mean` gives it alone.

use super::*;
use crate::geometry::simd::{Level, Simd};

/// Sets of 1 to 300 rotations (clusters from 1e-9 rad to uniform, pairs π apart, a symmetric
/// set that ties), weighted or not, each method, and bad sets among them.
fn mixed_sets(rng: &mut ChaCha8Rng) -> Vec<Problem> {
    let mut sets = Vec::new();
    for k in 0..400 {
        let method = if k % 5 == 4 {
            MeanMethod::ALL[1 + k % 3]
        } else {
            MeanMethod::Chordal
        };
        let n = match k % 7 {
            0 => rng.random_range(1..4),
            1 => rng.random_range(200..300),
            _ => rng.random_range(4..24),
        };
        let sigma = 10f64.powf(rng.random_range(-9.0..1.0));
        let (set, weights) = random_problem(rng, n, sigma, k % 3 == 0);
        let (set, weights) = match k % 23 {
            // Two rotations π apart: λ₁ is 2-fold (Jacobi, a tie).
            5 => (vec![UnitQuat::IDENTITY, half_turn(Vector3::x())], None),
            // Bad sets: the batch answers the others.
            11 => (set, Some(vec![-1.0; n])),
            17 => (Vec::new(), None),
            19 => (set, Some(vec![0.0; n])),
            _ => (set, weights),
        };
        sets.push((set, weights, method));
    }
    sets
}

/// A set, its weights and its method.
type Problem = (Vec<UnitQuat>, Option<Vec<f64>>, MeanMethod);

/// The sets as inputs of `rotation_means`.
fn inputs_of(sets: &[Problem]) -> Vec<MeanInput<'_>> {
    sets.iter()
        .map(|(set, weights, method)| MeanInput {
            rotations: set,
            weights: weights.as_deref(),
            method: *method,
        })
        .collect()
}

#[test]
fn every_set_of_a_batch_gets_its_own_result_bit_for_bit() {
    let mut rng = rng(20130619);
    let sets = mixed_sets(&mut rng);
    let inputs = inputs_of(&sets);
    let mut seen = [0usize; 3];
    // Every offset, so that each set sits in every lane of a group.
    for skip in 0..4 {
        let batch = rotation_means(&inputs[skip..]);
        assert_eq!(batch.len(), inputs.len() - skip);
        for (input, got) in inputs[skip..].iter().zip(&batch) {
            let want = rotation_mean(input.rotations, input.weights, input.method);
            match (got, &want) {
                (Ok(a), Ok(b)) => {
                    assert_eq!(
                        a.mean.wxyz().map(f64::to_bits),
                        b.mean.wxyz().map(f64::to_bits)
                    );
                    assert_eq!(a.objective.to_bits(), b.objective.to_bits());
                    assert_eq!(a, b);
                    seen[usize::from(a.unique)] += 1;
                }
                _ => {
                    assert_eq!(got, &want);
                    seen[2] += 1;
                }
            }
        }
    }
    // Ties, unique means and errors all occur.
    assert!(seen.iter().all(|&k| k >= 20), "{seen:?}");
}

#[test]
fn sets_in_lanes_get_their_own_result_bit_for_bit() {
    // Every group of four is valid and of 4 to 256 rotations, so it takes the passes in lanes:
    // lengths differ within a group (the shorter sets are padded), weighted sets sit beside
    // unweighted ones, ties (a 4-rotation set of two rotations π apart, twice each) beside
    // clear gaps, and the methods are all chordal for the first half, mixed for the second.
    let mut rng = rng(20130620);
    let mut sets = Vec::new();
    for k in 0..400 {
        let n = if k % 9 == 0 {
            256
        } else {
            rng.random_range(4..40)
        };
        let sigma = 10f64.powf(rng.random_range(-9.0..1.0));
        let (set, weights) = match k % 13 {
            6 => {
                let x = half_turn(Vector3::x());
                (vec![UnitQuat::IDENTITY, x, UnitQuat::IDENTITY, x], None)
            }
            // Copies of one rotation, a power of two of them: M′ = W e₀e₀ᵀ exactly, and the
            // dominant row is exactly e₀ (the mean is the reference itself, bit for bit).
            9 => (vec![random_quat(&mut rng); 4 << (k % 3)], None),
            // Zero weights first: the reference is not the set's first rotation.
            3 => {
                let (set, _) = random_problem(&mut rng, n, sigma, false);
                let mut w = random_weights(&mut rng, n);
                w[..2].fill(0.0);
                (set, Some(w))
            }
            _ => random_problem(&mut rng, n, sigma, k % 3 == 1),
        };
        let method = if k < 200 {
            MeanMethod::Chordal
        } else {
            MeanMethod::ALL[k % 4]
        };
        sets.push((set, weights, method));
    }
    let inputs = inputs_of(&sets);
    // Every group takes the four lanes where the CPU has them (so this test is not vacuous),
    // and `rotation_means` takes pairs of groups in eight lanes where it has AVX-512: both
    // paths are compared with each set alone.
    let four: Vec<MeanResult> = if Simd::detect().level() >= Level::Avx2 {
        inputs
            .chunks(DOMINANT_LANES)
            .flat_map(|g| in_lanes(g).expect("a group in lanes"))
            .collect()
    } else {
        Vec::new()
    };
    let batch = rotation_means(&inputs);
    let mut ties = 0;
    for (k, (input, got)) in inputs.iter().zip(batch).enumerate() {
        let want = rotation_mean(input.rotations, input.weights, input.method).unwrap();
        let got = got.unwrap();
        for got in std::iter::once(&got).chain(four.get(k)) {
            assert_eq!(
                got.mean.wxyz().map(f64::to_bits),
                want.mean.wxyz().map(f64::to_bits),
                "{k}"
            );
            assert_eq!(got.objective.to_bits(), want.objective.to_bits(), "{k}");
            assert_eq!(got, &want, "{k}");
        }
        ties += usize::from(!got.unique);
    }
    assert!(ties >= 30, "{ties}");
}

#[test]
fn the_passes_in_lanes_equal_the_set_by_set_passes_bit_for_bit() {
    let mut rng = rng(20130621);
    for trial in 0..301 {
        let sets: Vec<(Vec<UnitQuat>, Option<Vec<f64>>)> = (0..passes::EIGHT)
            .map(|s| {
                if trial == 300 {
                    // An underflowing product makes a partial sum of G −0: both paths give +0.
                    let q = quat([1.0, 1e-170, 0.0, -1e-170]);
                    let mut set = vec![q; 8];
                    set[0] = UnitQuat::IDENTITY;
                    return (set, None);
                }
                let n = rng.random_range(4..=passes::CHUNK);
                let sigma = 10f64.powf(rng.random_range(-9.0..1.0));
                random_problem(&mut rng, n, sigma, (trial + s) % 2 == 0)
            })
            .collect();
        let rotations: [&[UnitQuat]; passes::EIGHT] = std::array::from_fn(|s| &sets[s].0[..]);
        let weights: [Weights<'_>; passes::EIGHT] =
            std::array::from_fn(|s| Weights::new(sets[s].0.len(), sets[s].1.as_deref()).unwrap());
        let refs: [[f64; 4]; passes::EIGHT] = std::array::from_fn(|s| sets[s].0[0].wxyz());
        let at: [[f64; 4]; passes::EIGHT] = std::array::from_fn(|_| random_quat(&mut rng).wxyz());
        let four = |h: usize| -> [&[UnitQuat]; passes::SETS] {
            std::array::from_fn(|l| rotations[h * passes::SETS + l])
        };
        // The lanes run where the CPU has AVX2 and FMA, eight at once where it has AVX-512
        // (else the fallbacks are compared).
        assert_eq!(
            passes::sets_in_lanes(Simd::detect(), &four(0)),
            Simd::detect().level() >= Level::Avx2
        );
        #[cfg(target_arch = "x86_64")]
        assert_eq!(
            passes::eight_in_lanes(Simd::detect(), &rotations),
            Simd::detect().level() >= Level::Avx512Vl
        );
        let bits = |m: &passes::Moments| {
            (
                m.weight.to_bits(),
                m.first.map(f64::to_bits),
                m.second.map(f64::to_bits),
            )
        };
        // Each kernel variant of the lanes (four sets, and eight), and the portable set-by-set
        // passes, against the set-by-set passes of this CPU.
        for simd in Simd::available() {
            let eight = passes::set_moments_eight(simd, &rotations, &weights, &refs);
            let eight_sums = passes::set_sin2_sums_eight(simd, &rotations, &weights, &at);
            for h in 0..2 {
                let part = |l: usize| h * passes::SETS + l;
                let (w4, r4, at4) = (
                    std::array::from_fn(|l| weights[part(l)]),
                    std::array::from_fn(|l| refs[part(l)]),
                    std::array::from_fn(|l| at[part(l)]),
                );
                let lanes = passes::set_moments(simd, &four(h), &w4, &r4);
                let sums = passes::set_sin2_sums(simd, &four(h), &w4, &at4);
                for (l, &lane_sum) in sums.iter().enumerate() {
                    let s = part(l);
                    let one =
                        passes::moments(rotations[s], &weights[s], &refs[s], passes::Frame::In);
                    let lane = passes::Moments::of_lane(&lanes, l);
                    assert_eq!(bits(&lane), bits(&one), "{trial} {s} {simd:?}");
                    let wide = passes::Moments::of_lane(&eight, s);
                    assert_eq!(bits(&wide), bits(&one), "{trial} {s} {simd:?} eight");
                    let sum = passes::sin2_sum(rotations[s], &weights[s], &at[s]);
                    assert_eq!(lane_sum.to_bits(), sum.to_bits(), "{trial} {s} {simd:?}");
                    assert_eq!(
                        eight_sums[s].to_bits(),
                        sum.to_bits(),
                        "{trial} {s} {simd:?}"
                    );
                }
            }
        }
    }
}

//! `rotation_means` (several sets, their chordal eigensolves and passes in lanes) gives every
//! set exactly what `rotation_mean` gives it alone.

use super::*;

/// Sets of 1 to 300 rotations (clusters from 1e-9 rad to uniform, pairs π apart, a symmetric
/// set that ties), weighted or not, each method, and bad sets among them.
fn mixed_sets(rng: &mut ChaCha8Rng) -> Vec<(Vec<UnitQuat>, Option<Vec<f64>>, MeanMethod)> {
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

#[test]
fn every_set_of_a_batch_gets_its_own_result_bit_for_bit() {
    let mut rng = rng(20130619);
    let sets = mixed_sets(&mut rng);
    let inputs: Vec<MeanInput<'_>> = sets
        .iter()
        .map(|(set, weights, method)| MeanInput {
            rotations: set,
            weights: weights.as_deref(),
            method: *method,
        })
        .collect();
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

//! The Rust half of `bench/means_side_by_side.py`: the chordal mean of one large set
//! (`rotation_mean`, every core from 65,536 rotations) and of many small sets in one
//! `rotation_means` call (one thread), on rotations that the script wrote and that scipy
//! averages in the same round, so that both sides are timed within seconds of each other.
//!
//! ```text
//! cargo run --release --example mean_side_by_side -- LARGE.f64 SETS.f64 SET_SIZE REPS_LARGE REPS_SETS
//! ```
//!
//! Each file holds unit quaternions, scalar first (w, x, y, z), as little-endian f64. Prints one
//! JSON line: the best wall time of each workload over its repetitions (`large_best_s`,
//! `sets_best_s`), the best thread CPU time of the one-thread workload (`sets_best_cpu_s`; the
//! large set runs on every core, so one thread's CPU time would not be its cost), and the large
//! set's mean (`large_mean`, canonical w ≥ 0) and the first set's (`first_set_mean`) for the
//! script to check against scipy's.

use rotation_service::geometry::mean::{MeanInput, MeanMethod, rotation_mean, rotation_means};
use rotation_service::geometry::rotation::UnitQuat;
use std::hint::black_box;
use std::time::Instant;

/// The calling thread's CPU time in seconds (NaN where the platform has no such clock).
fn thread_cpu_s() -> f64 {
    cpu_time::ThreadTime::try_now().map_or(f64::NAN, |t| t.as_duration().as_secs_f64())
}

/// The quaternions of a file of little-endian f64 (w, x, y, z), each normalised by `UnitQuat`.
fn read_quats(path: &str) -> Vec<UnitQuat> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    assert!(
        bytes.len().is_multiple_of(32),
        "{path}: not a whole number of quaternions"
    );
    bytes
        .chunks_exact(32)
        .map(|q| {
            let c: [f64; 4] = std::array::from_fn(|k| {
                let mut b = [0u8; 8];
                b.copy_from_slice(&q[8 * k..8 * k + 8]);
                f64::from_le_bytes(b)
            });
            UnitQuat::from_wxyz(c).unwrap_or_else(|e| panic!("{path}: {c:?}: {e}"))
        })
        .collect()
}

/// Best wall and thread CPU seconds of `f` over `reps` calls (after one untimed call).
fn best_of<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, f64) {
    black_box(f());
    let (mut wall, mut cpu) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..reps {
        let (c0, t0) = (thread_cpu_s(), Instant::now());
        black_box(f());
        wall = wall.min(t0.elapsed().as_secs_f64());
        cpu = cpu.min(thread_cpu_s() - c0);
    }
    (wall, cpu)
}

/// w ≥ 0 of the two signs of a quaternion.
fn canonical(q: &UnitQuat) -> [f64; 4] {
    let q = q.wxyz();
    if q[0] < 0.0 { q.map(|x| -x) } else { q }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let [_, large, sets, size, reps_large, reps_sets] = &args[..] else {
        eprintln!("usage: mean_side_by_side LARGE.f64 SETS.f64 SET_SIZE REPS_LARGE REPS_SETS");
        std::process::exit(2);
    };
    let number = |s: &str| -> usize { s.parse().unwrap_or_else(|e| panic!("{s}: {e}")) };
    let (size, reps_large, reps_sets) = (number(size), number(reps_large), number(reps_sets));
    let large = read_quats(large);
    let sets = read_quats(sets);
    assert!(
        size > 0 && sets.len().is_multiple_of(size),
        "the sets file is not whole sets of {size}"
    );
    let inputs: Vec<MeanInput<'_>> = sets
        .chunks_exact(size)
        .map(|rotations| MeanInput {
            rotations,
            weights: None,
            method: MeanMethod::Chordal,
        })
        .collect();

    let mean = |set: &[UnitQuat]| rotation_mean(set, None, MeanMethod::Chordal).expect("mean");
    let (large_wall, _) = best_of(reps_large, || mean(&large));
    let (sets_wall, sets_cpu) = best_of(reps_sets, || rotation_means(&inputs));
    let first = rotation_means(&inputs[..1]).remove(0).expect("mean");
    let json = |x: f64| {
        if x.is_finite() {
            format!("{x:e}")
        } else {
            "null".into()
        }
    };
    let quat = |q: [f64; 4]| format!("[{:e}, {:e}, {:e}, {:e}]", q[0], q[1], q[2], q[3]);
    println!(
        "{{\"large_n\": {}, \"sets\": {}, \"size\": {size}, \"large_best_s\": {}, \
         \"sets_best_s\": {}, \"sets_best_cpu_s\": {}, \"large_mean\": {}, \
         \"first_set_mean\": {}}}",
        large.len(),
        inputs.len(),
        json(large_wall),
        json(sets_wall),
        json(sets_cpu),
        quat(canonical(&mean(&large).mean)),
        quat(canonical(&first.mean)),
    );
}

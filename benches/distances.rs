//! Kernel benchmarks for `bench/run`: every Huynh metric on 1e6 pairs on one core, the parallel
//! batch path of `/v1/distances`, and the fitting and essential-matrix kernels.
//!
//! The ids are flat (no groups) so that `bench/run` finds each estimate at
//! `target/criterion/<id>/new/estimates.json`. The numpy/scipy counterparts are in
//! `bench/kernels.py`; the data are drawn from the same distributions (not the same values).
//!
//! Every single-threaded kernel is measured twice: in wall time (`<id>`) and in the CPU time of
//! the benchmarking thread (`cpu_<id>`, `CLOCK_THREAD_CPUTIME_ID`). On a shared machine
//! the second is nearly immune to the other tenants, so `bench/run` judges the one-core ratios
//! on it (against `time.thread_time` in `bench/kernels.py`). The parallel paths are wall time only.
//!
//! Run alone: `cargo bench --bench distances -- --warm-up-time 1 --measurement-time 3`.
//! `BENCH_SCALE=100` divides every size by 100 (for profiling under valgrind, with
//! `--profile-time`).

#[cfg(not(all(target_os = "linux", target_pointer_width = "64")))]
compile_error!("benches/distances.rs reads the thread CPU clock of 64-bit Linux");

use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use rotation_service::api::distances::{DistancesRequest, compute_distances};
use rotation_service::geometry::distance::{
    Metric, Side, chords_into, metric_from_chords_into, metric_into,
};
use rotation_service::geometry::essential::{
    EssentialOptions, decompose_essential, essential_from_motion,
};
use rotation_service::geometry::euler::{EulerSequence, euler_distances_into};
use rotation_service::geometry::fit::{PointProblem, fit_points};
use rotation_service::geometry::mean::{
    MeanInput, MeanMethod, rotation_mean, rotation_means, spread,
};
use rotation_service::geometry::rotation::UnitQuat;
use std::hint::black_box;

const PAIRS: usize = 1_000_000;
const FIT_POINTS: usize = 1_000_000;
const FIT_PROBLEMS: usize = 100_000;
const FIT_PROBLEM_POINTS: usize = 10;
const ESSENTIALS: usize = 100_000;
const MEAN_ROTATIONS: usize = 100_000;
const MEAN_SETS: usize = 10_000;
const MEAN_SET_SIZE: usize = 10;
/// The default `ROTSVC_MAX_ITEMS`.
const MAX_ITEMS: usize = 4_000_000;

/// `n` divided by `BENCH_SCALE` (default 1), at least 1.
fn scaled(n: usize) -> usize {
    let scale: usize = std::env::var("BENCH_SCALE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    (n / scale.max(1)).max(1)
}

/// CPU time of the calling thread in nanoseconds (`CLOCK_THREAD_CPUTIME_ID`, the clock of
/// Python's `time.thread_time`).
fn thread_cpu_ns() -> u64 {
    let t = cpu_time::ThreadTime::now().as_duration();
    u64::try_from(t.as_nanos()).unwrap_or(u64::MAX)
}

/// A criterion measurement of the benchmarking thread's CPU time, for single-threaded
/// routines: time the thread spent waiting for a CPU (another tenant's build) is not counted.
struct ThreadCpu;

static WALL: WallTime = WallTime;

impl Measurement for ThreadCpu {
    type Intermediate = u64;
    type Value = u64;

    fn start(&self) -> u64 {
        thread_cpu_ns()
    }
    fn end(&self, start: u64) -> u64 {
        thread_cpu_ns().saturating_sub(start)
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, value: &u64) -> f64 {
        *value as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        // Nanoseconds, like wall time.
        WALL.formatter()
    }
}

#[path = "../src/test_support.rs"]
mod support;
use support::random_rotation;

fn random_quats(rng: &mut ChaCha8Rng, n: usize) -> Vec<UnitQuat> {
    (0..n)
        .map(|_| {
            let q = support::random_quaternion(rng);
            UnitQuat::from_wxyz([q.w, q.i, q.j, q.k]).expect("unit quaternion")
        })
        .collect()
}

fn random_point(rng: &mut ChaCha8Rng, spread: f64) -> Vector3<f64> {
    support::random_points(rng, 1, spread)[0]
}

/// A set of 3-D points.
type Points = Vec<Vector3<f64>>;

/// `n` source points and their images under a random rigid motion plus noise of 0.01.
fn rigid_pair(rng: &mut ChaCha8Rng, n: usize) -> (Points, Points) {
    let r = random_rotation(rng);
    let t = random_point(rng, 5.0);
    let source: Points = (0..n).map(|_| random_point(rng, 1.0)).collect();
    let target = source
        .iter()
        .map(|p| r * p + t + random_point(rng, 0.01))
        .collect();
    (source, target)
}

/// The geodesic kernel as it was before the normalisation was folded into the chords (the
/// previous `distance::chords` and the same `from_chords`), compiled for AVX2 + FMA as the
/// service's kernels are, for the side-by-side row.
mod previous {
    use rotation_service::geometry::fastmath::atan2_nonneg;

    #[inline(always)]
    fn chords(q1: &[f64; 4], q2: &[f64; 4]) -> (f64, f64) {
        let [w1, x1, y1, z1] = *q1;
        let [w2, x2, y2, z2] = *q2;
        let sigma = (w1 * w2 + x1 * x2 + y1 * y2 + z1 * z2).signum();
        let [w2, x2, y2, z2] = [w2, x2, y2, z2].map(|c| sigma * c);
        let (dw, dx, dy, dz) = (w1 - w2, x1 - x2, y1 - y2, z1 - z2);
        let (sw, sx, sy, sz) = (w1 + w2, x1 + x2, y1 + y2, z1 + z2);
        (
            dw * dw + dx * dx + dy * dy + dz * dz,
            sw * sw + sx * sx + sy * sy + sz * sz,
        )
    }

    #[inline(always)]
    fn generic(a: &[[f64; 4]], b: &[[f64; 4]], out: &mut [f64]) {
        for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
            let (d2, s2) = chords(x, y);
            // [Huynh09 eq 34] as the kernel had it: Φ6 = 4 atan2(d, s).
            *o = 4.0 * atan2_nonneg(d2.sqrt(), s2.sqrt());
        }
    }

    pub fn geodesic_into(a: &[[f64; 4]], b: &[[f64; 4]], out: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        {
            #[target_feature(enable = "avx2,fma")]
            fn avx2(a: &[[f64; 4]], b: &[[f64; 4]], out: &mut [f64]) {
                generic(a, b, out)
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the CPU has AVX2 and FMA, the only requirement of `avx2`.
                return unsafe { avx2(a, b, out) };
            }
        }
        generic(a, b, out)
    }
}

fn quat_metric<M: Measurement + 'static>(
    c: &mut Criterion<M>,
    id: &str,
    metric: Metric,
    a: &[UnitQuat],
    b: &[UnitQuat],
) {
    let mut out = vec![0.0_f64; a.len()];
    c.bench_function(id, |bench| {
        bench.iter(|| {
            metric_into(
                metric,
                Side::Each(UnitQuat::components(a)),
                Side::Each(UnitQuat::components(b)),
                1.0,
                &mut out,
            );
            black_box(&mut out);
        })
    });
}

fn kernels<M: Measurement + 'static>(c: &mut Criterion<M>, prefix: &str) {
    let mut rng = ChaCha8Rng::seed_from_u64(20090101);
    let a = random_quats(&mut rng, scaled(PAIRS));
    let b = random_quats(&mut rng, scaled(PAIRS));

    // One metric at a time, one core: the loop the service runs per chunk.
    quat_metric(
        c,
        &format!("{prefix}kernel_geodesic_1e6"),
        Metric::Geodesic,
        &a,
        &b,
    );
    // The chords as they were before the normalisation was folded into them (inputs taken as
    // unit quaternions, 1e-4 relative off at 1e-12 rad against a random reference): the cost of
    // the folding, side by side.
    let mut out = vec![0.0_f64; a.len()];
    c.bench_function(
        &format!("{prefix}kernel_geodesic_unit_chords_1e6"),
        |bench| {
            bench.iter(|| {
                previous::geodesic_into(
                    UnitQuat::components(&a),
                    UnitQuat::components(&b),
                    &mut out,
                );
                black_box(&mut out);
            })
        },
    );
    quat_metric(
        c,
        &format!("{prefix}kernel_quaternion_difference_1e6"),
        Metric::QuaternionDifference,
        &a,
        &b,
    );
    quat_metric(
        c,
        &format!("{prefix}kernel_quaternion_angle_1e6"),
        Metric::QuaternionAngle,
        &a,
        &b,
    );
    quat_metric(
        c,
        &format!("{prefix}kernel_quaternion_inner_1e6"),
        Metric::QuaternionInner,
        &a,
        &b,
    );
    quat_metric(
        c,
        &format!("{prefix}kernel_frobenius_1e6"),
        Metric::Frobenius,
        &a,
        &b,
    );

    let seq: EulerSequence = "ZYX".parse().expect("sequence");
    let mut out = vec![0.0_f64; a.len()];
    let mut ea = vec![[0.0_f64; 3]; a.len()];
    let mut eb = vec![[0.0_f64; 3]; b.len()];
    // Two conversions per pair and Φ1 of the angles, as the service does it.
    c.bench_function(&format!("{prefix}kernel_euler_1e6"), |bench| {
        bench.iter(|| {
            seq.angles_into(&a, &mut ea);
            seq.angles_into(&b, &mut eb);
            euler_distances_into(Side::Each(&ea), Side::Each(&eb), 1.0, &mut out);
            black_box(&mut out);
        })
    });

    // All six on one core, as compute_distances does it: one chord pass, then each metric.
    let quat_metrics = [
        Metric::QuaternionDifference,
        Metric::QuaternionAngle,
        Metric::QuaternionInner,
        Metric::Frobenius,
        Metric::Geodesic,
    ];
    let mut chords = vec![[0.0_f64; 2]; a.len()];
    let mut outs = vec![vec![0.0_f64; a.len()]; 6];
    c.bench_function(&format!("{prefix}kernel_all_1e6"), |bench| {
        bench.iter(|| {
            chords_into(
                Side::Each(UnitQuat::components(&a)),
                Side::Each(UnitQuat::components(&b)),
                &mut chords,
            );
            for (m, o) in quat_metrics.iter().zip(outs.iter_mut()) {
                metric_from_chords_into(*m, &chords, 1.0, o);
            }
            seq.angles_into(&a, &mut ea);
            seq.angles_into(&b, &mut eb);
            euler_distances_into(Side::Each(&ea), Side::Each(&eb), 1.0, &mut outs[5]);
            black_box(&mut outs);
        })
    });
}

fn quaternion_request(
    a: &[UnitQuat],
    b: &[UnitQuat],
    extra: serde_json::Value,
) -> DistancesRequest {
    let qa: Vec<[f64; 4]> = a.iter().map(UnitQuat::wxyz).collect();
    let qb: Vec<[f64; 4]> = b.iter().map(UnitQuat::wxyz).collect();
    let mut v = serde_json::json!({"a": {"quaternions": qa}, "b": {"quaternions": qb}});
    if let (Some(obj), serde_json::Value::Object(more)) = (v.as_object_mut(), extra) {
        obj.extend(more);
    }
    serde_json::from_value(v).expect("a valid DistancesRequest")
}

/// The parallel batch path of `/v1/distances` after parsing: normalisation of both batches,
/// the metrics and (here) no serialisation. Uses every core rayon sees.
fn batch_path(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(20090102);
    let a = random_quats(&mut rng, scaled(PAIRS));
    let b = random_quats(&mut rng, scaled(PAIRS));
    let geodesic = quaternion_request(&a, &b, serde_json::json!({"metrics": ["geodesic"]}));
    c.bench_function("batch_geodesic_1e6", |bench| {
        bench.iter_batched(
            || geodesic.clone(),
            |req| black_box(compute_distances(req, MAX_ITEMS).expect("distances")),
            BatchSize::PerIteration,
        )
    });
    drop(geodesic);
    let all = quaternion_request(
        &a,
        &b,
        serde_json::json!({"metrics": "all", "euler_sequence": "ZYX"}),
    );
    c.bench_function("batch_all_1e6", |bench| {
        bench.iter_batched(
            || all.clone(),
            |req| black_box(compute_distances(req, MAX_ITEMS).expect("distances")),
            BatchSize::PerIteration,
        )
    });
}

/// The single-threaded fitting kernels.
fn fitting<M: Measurement + 'static>(c: &mut Criterion<M>, prefix: &str) {
    let mut rng = ChaCha8Rng::seed_from_u64(19940501);
    let (source, target) = rigid_pair(&mut rng, scaled(FIT_POINTS));
    let weights: Vec<f64> = (0..source.len())
        .map(|_| rng.random_range(0.5..2.0))
        .collect();
    c.bench_function(&format!("{prefix}fit_points_1e6"), |bench| {
        bench.iter(|| {
            let problem = PointProblem {
                weights: Some(&weights),
                ..PointProblem::new(&source, &target)
            };
            black_box(fit_points(&problem).expect("fit"))
        })
    });

    let problems = fit_problems(&mut rng);
    c.bench_function(&format!("{prefix}fit_batch_1e5x10"), |bench| {
        bench.iter(|| {
            let fits: Vec<_> = problems
                .iter()
                .map(|(s, t)| fit_points(&PointProblem::new(s, t)).expect("fit"))
                .collect();
            black_box(fits)
        })
    });
}

fn fit_problems(rng: &mut ChaCha8Rng) -> Vec<(Points, Points)> {
    (0..scaled(FIT_PROBLEMS))
        .map(|_| rigid_pair(rng, FIT_PROBLEM_POINTS))
        .collect()
}

/// The fit batch on every core (what a batch endpoint can do with rayon).
fn fitting_parallel(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(19940501);
    let problems = fit_problems(&mut rng);
    c.bench_function("fit_batch_1e5x10_par", |bench| {
        bench.iter(|| {
            let fits: Vec<_> = problems
                .par_iter()
                .map(|(s, t)| fit_points(&PointProblem::new(s, t)).expect("fit"))
                .collect();
            black_box(fits)
        })
    });
}

fn essential<M: Measurement + 'static>(c: &mut Criterion<M>, prefix: &str) {
    let mut rng = ChaCha8Rng::seed_from_u64(19940502);
    let matrices: Vec<Matrix3<f64>> = (0..scaled(ESSENTIALS))
        .map(|_| {
            let r = random_rotation(&mut rng);
            let h = random_point(&mut rng, 1.0);
            essential_from_motion(&h, &r)
        })
        .collect();
    let options = EssentialOptions::default();
    c.bench_function(&format!("{prefix}essential_1e5"), |bench| {
        bench.iter(|| {
            let out: Vec<_> = matrices
                .iter()
                .map(|g| decompose_essential(g, &options, None).expect("decomposition"))
                .collect();
            black_box(out)
        })
    });
    // Sanity check that the timed kernel does real work: a known motion is recovered.
    let r = Rotation3::from_euler_angles(0.1, 0.2, 0.3).into_inner();
    let g = essential_from_motion(&Vector3::new(0.0, 0.0, 1.0), &r);
    let d = decompose_essential(&g, &options, None).expect("decomposition");
    assert!(d.solutions.iter().any(|m| (m.rotation - r).amax() < 1e-9));
}

/// The chordal mean (scipy's `Rotation.mean`, bench/means_scipy.py) of 1e5 uniform rotations
/// (`rotation_mean`), and 1e4 sets of 10 in one call of `rotation_means` (what the service
/// calls for a list), one core: the mean, its objective and the uniqueness test (scipy's gives
/// the mean alone).
fn means<M: Measurement + 'static>(c: &mut Criterion<M>, prefix: &str) {
    let mut rng = ChaCha8Rng::seed_from_u64(20130617);
    let large = random_quats(&mut rng, scaled(MEAN_ROTATIONS));
    c.bench_function(&format!("{prefix}mean_chordal_1e5"), |bench| {
        bench.iter(|| black_box(rotation_mean(&large, None, MeanMethod::Chordal).expect("mean")))
    });
    let sets = mean_sets(&mut rng);
    c.bench_function(&format!("{prefix}mean_sets_1e4x10"), |bench| {
        bench.iter(|| {
            let inputs: Vec<_> = sets.iter().map(|set| chordal_input(set)).collect();
            black_box(rotation_means(&inputs))
        })
    });
}

/// The unweighted chordal mean of `set`, as an input of `rotation_means`.
fn chordal_input(set: &[UnitQuat]) -> MeanInput<'_> {
    MeanInput {
        rotations: set,
        weights: None,
        method: MeanMethod::Chordal,
    }
}

fn mean_sets(rng: &mut ChaCha8Rng) -> Vec<Vec<UnitQuat>> {
    (0..scaled(MEAN_SETS))
        .map(|_| random_quats(rng, MEAN_SET_SIZE))
        .collect()
}

/// 1e4 sets of 10 on every core with what `/v1/rotations/mean` answers per set: the chordal
/// mean and the default spread (geodesic) about it.
fn means_parallel(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(20130618);
    let sets = mean_sets(&mut rng);
    c.bench_function("mean_sets_1e4x10_par", |bench| {
        bench.iter(|| {
            // As the service solves a list: runs of 64 sets on the cores, their means
            // together, then each set's spread.
            let answers: Vec<Vec<_>> = sets
                .par_chunks(64)
                .map(|run| {
                    let inputs: Vec<_> = run.iter().map(|set| chordal_input(set)).collect();
                    let means = rotation_means(&inputs);
                    run.iter()
                        .zip(means)
                        .map(|(set, mean)| {
                            let mean = mean.expect("mean");
                            let spread = spread(set, None, &mean.mean, &[Metric::Geodesic], None);
                            (mean, spread.expect("spread"))
                        })
                        .collect()
                })
                .collect();
            black_box(answers)
        })
    });
}

fn one_core_wall(c: &mut Criterion) {
    kernels(c, "");
    fitting(c, "");
    essential(c, "");
    means(c, "");
}

fn one_core_cpu(c: &mut Criterion<ThreadCpu>) {
    kernels(c, "cpu_");
    fitting(c, "cpu_");
    essential(c, "cpu_");
    means(c, "cpu_");
}

criterion_group!(
    wall,
    one_core_wall,
    batch_path,
    fitting_parallel,
    means_parallel
);
criterion_group! {
    name = cpu;
    config = Criterion::default().with_measurement(ThreadCpu);
    targets = one_core_cpu
}
criterion_main!(wall, cpu);

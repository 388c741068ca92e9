//! Criterion benchmarks of the Kanatani kernels behind `/v1/fit` and `/v1/essential/decompose`:
//! one fit of 10⁶ points, 10⁵ fits of 10 points (one thread and rayon), 10⁵ essential
//! decompositions (one thread and rayon), and the HTTP layer's parse → compute → serialise of a
//! list of 10⁴ fitting problems.
//!
//! Run: `cargo bench --bench fit_essential -- --warm-up-time 1 --measurement-time 3`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use rotation_service::geometry::essential::{
    EssentialOptions, decompose_essential_validated, essential_from_motion,
};
use rotation_service::geometry::fit::{FitMethod, PointProblem, fit_points};
use std::hint::black_box;

#[path = "../src/test_support.rs"]
mod support;
use support::random_unit;

fn random_rotation(rng: &mut ChaCha8Rng) -> Matrix3<f64> {
    support::random_rotation_within(rng, 3.1)
}

/// `n` random points and their image under a random rigid motion plus a little noise.
fn point_pair(rng: &mut ChaCha8Rng, n: usize) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let r = random_rotation(rng);
    let t = random_unit(rng);
    let source: Vec<Vector3<f64>> = (0..n)
        .map(|_| random_unit(rng) * rng.random_range(0.5..2.0))
        .collect();
    let target = source
        .iter()
        .map(|p| r * p + t + random_unit(rng) * 1e-3)
        .collect();
    (source, target)
}

fn bench_fit(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut group = c.benchmark_group("fit");
    group.sample_size(10);

    let (source, target) = point_pair(&mut rng, 1_000_000);
    group.throughput(Throughput::Elements(1_000_000));
    for method in FitMethod::ALL {
        let problem = PointProblem {
            method,
            ..PointProblem::new(&source, &target)
        };
        group.bench_function(format!("one_fit_of_1e6_points/{}", method.name()), |b| {
            b.iter(|| fit_points(black_box(&problem)).map(|f| f.rmsd))
        });
    }

    let pairs: Vec<_> = (0..100_000).map(|_| point_pair(&mut rng, 10)).collect();
    let fit_one = |(s, t): &(Vec<Vector3<f64>>, Vec<Vector3<f64>>)| {
        fit_points(&PointProblem::new(s, t)).map_or(f64::NAN, |f| f.rmsd)
    };
    group.throughput(Throughput::Elements(pairs.len() as u64));
    group.bench_function("1e5_fits_of_10_points/one_thread", |b| {
        b.iter(|| black_box(&pairs).iter().map(fit_one).sum::<f64>())
    });
    group.bench_function("1e5_fits_of_10_points/rayon", |b| {
        b.iter(|| black_box(&pairs).par_iter().map(fit_one).sum::<f64>())
    });
    group.finish();
}

fn bench_essential(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let matrices: Vec<Matrix3<f64>> = (0..100_000)
        .map(|i| {
            let g = essential_from_motion(&random_unit(&mut rng), &random_rotation(&mut rng));
            // every other one noisy, so both the exact and the noisy resolution are timed
            if i % 2 == 0 {
                g
            } else {
                g + Matrix3::from_fn(|_, _| rng.random_range(-1e-3..1e-3))
            }
        })
        .collect();
    let options = EssentialOptions::default();
    let decompose = |g: &Matrix3<f64>| {
        decompose_essential_validated(g, &options, None).map_or(f64::NAN, |d| d.residual)
    };
    let mut group = c.benchmark_group("essential");
    group.sample_size(10);
    group.throughput(Throughput::Elements(matrices.len() as u64));
    group.bench_function("1e5_decompositions/one_thread", |b| {
        b.iter(|| black_box(&matrices).iter().map(decompose).sum::<f64>())
    });
    group.bench_function("1e5_decompositions/rayon", |b| {
        b.iter(|| black_box(&matrices).par_iter().map(decompose).sum::<f64>())
    });
    group.finish();
}

fn bench_http_layer(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let problems: Vec<serde_json::Value> = (0..10_000)
        .map(|_| {
            let (s, t) = point_pair(&mut rng, 10);
            let rows = |p: &[Vector3<f64>]| p.iter().map(|v| [v.x, v.y, v.z]).collect::<Vec<_>>();
            serde_json::json!({"source": rows(&s), "target": rows(&t)})
        })
        .collect();
    let body = serde_json::to_vec(&serde_json::json!({ "problems": problems })).unwrap_or_default();
    let mut group = c.benchmark_group("http_layer");
    group.sample_size(10);
    group.throughput(Throughput::Bytes(body.len() as u64));
    group.bench_function("fit_list_of_1e4_problems_parse_compute_serialise", |b| {
        b.iter(|| {
            rotation_service::api::fit::compute_fit(
                rotation_service::api::pipeline::Input::Json(black_box(&body[..])),
                usize::MAX,
            )
            .ok()
            .and_then(|r| serde_json::to_vec(&r).ok())
            .map_or(0, |v| v.len())
        })
    });
    group.finish();
}

criterion_group!(benches, bench_fit, bench_essential, bench_http_layer);
criterion_main!(benches);

//! The parse-only floor of `bench/run`'s end-to-end rows: how long the service's own typed
//! deserialisation takes to turn a request body into arrays, with nothing else around it.
//!
//! ```text
//! cargo run --release --example parse_floor -- distances bench/out/body_geodesic.json [reps]
//! cargo run --release --example parse_floor -- fit bench/out/body_fit.json [reps]
//! cargo run --release --example parse_floor -- essential bench/out/body_essential.json [reps]
//! ```
//!
//! Prints one JSON line: `{"kind", "path", "bytes", "reps", "best_s", "median_s", "best_cpu_s",
//! "serde_json_best_s", "serde_json_best_cpu_s", "type"}` (`best_cpu_s`: the parsing thread's CPU
//! time, which other tenants of a shared machine barely move).
//!
//! Each kind parses into the type the handler reads on its fast path (the strict reading of
//! `api::pipeline::json::decode`, which every valid request takes), with the server's allocator
//! and its options, by the two exact parsers: sonic-rs (`best_s`, the service's, the fastest
//! exact typed parse here) and serde_json with `float_roundtrip` (`serde_json_best_s`), the
//! reps of the two alternated.

use rotation_service::api::distances::DistancesRequest;
use rotation_service::api::essential::EssentialRequest;
use rotation_service::api::fit::FitList;
use serde::Deserialize;
use std::hint::black_box;
use std::time::Instant;

// The server's allocator and its options, so that the floor parses as the server does.
rotation_service::use_service_allocator!();

/// CPU time of the calling thread in seconds (`CLOCK_THREAD_CPUTIME_ID`), or NaN where that
/// clock is not available.
fn thread_cpu_s() -> f64 {
    cpu_time::ThreadTime::try_now().map_or(f64::NAN, |t| t.as_duration().as_secs_f64())
}

/// (wall seconds, thread CPU seconds) of one parse by `parse`.
fn time_one<T>(body: &[u8], parse: impl Fn(&[u8]) -> Result<T, String>) -> (f64, f64) {
    let cpu = thread_cpu_s();
    let start = Instant::now();
    let parsed = parse(body).unwrap_or_else(|e| {
        eprintln!("parse_floor: the body does not parse: {e}");
        std::process::exit(2)
    });
    let seconds = start.elapsed().as_secs_f64();
    let cpu = thread_cpu_s() - cpu;
    // Freeing the arrays is not part of parsing.
    drop(black_box(parsed));
    (seconds, cpu)
}

/// (wall seconds, thread CPU seconds) of each parse.
type Times = Vec<(f64, f64)>;

/// The times of `reps` parses by sonic-rs and by serde_json, alternated.
fn time_parse<T: for<'de> Deserialize<'de>>(body: &[u8], reps: usize) -> (Times, Times) {
    (0..reps)
        .map(|_| {
            (
                time_one(body, |b| {
                    sonic_rs::from_slice::<T>(b).map_err(|e| e.to_string())
                }),
                time_one(body, |b| {
                    serde_json::from_slice::<T>(b).map_err(|e| e.to_string())
                }),
            )
        })
        .unzip()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (kind, path) = match args.as_slice() {
        [kind, path, ..] => (kind.as_str(), path.as_str()),
        _ => {
            eprintln!("usage: parse_floor distances|fit|essential BODY.json [REPS]");
            std::process::exit(2)
        }
    };
    let reps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5).max(1);
    let body = std::fs::read(path).unwrap_or_else(|e| {
        eprintln!("parse_floor: cannot read {path}: {e}");
        std::process::exit(2)
    });
    let (times, type_name) = match kind {
        "distances" => (
            time_parse::<DistancesRequest>(&body, reps),
            "rotation_service::api::distances::DistancesRequest",
        ),
        "fit" => (
            time_parse::<FitList>(&body, reps),
            "rotation_service::api::fit::FitList",
        ),
        "essential" => (
            time_parse::<EssentialRequest>(&body, reps),
            "rotation_service::api::essential::EssentialRequest",
        ),
        other => {
            eprintln!("parse_floor: unknown kind {other:?} (distances, fit or essential)");
            std::process::exit(2)
        }
    };
    let (mut times, serde_times) = times;
    let best_cpu = times.iter().map(|t| t.1).fold(f64::INFINITY, f64::min);
    let serde_best = serde_times
        .iter()
        .map(|t| t.0)
        .fold(f64::INFINITY, f64::min);
    let serde_best_cpu = serde_times
        .iter()
        .map(|t| t.1)
        .fold(f64::INFINITY, f64::min);
    times.sort_by(|a, b| a.0.total_cmp(&b.0));
    let line = serde_json::json!({
        "kind": kind,
        "path": path,
        "bytes": body.len(),
        "reps": reps,
        "best_s": times[0].0,
        "median_s": times[times.len() / 2].0,
        "best_cpu_s": if best_cpu.is_finite() { Some(best_cpu) } else { None },
        "serde_json_best_s": serde_best,
        "serde_json_best_cpu_s": if serde_best_cpu.is_finite() { Some(serde_best_cpu) } else { None },
        "type": type_name,
    });
    println!("{line}");
}

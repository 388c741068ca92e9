//! The binary arrays codec (api.md "Binary arrays — NPY in multipart/form-data"): the NPY
//! reader against files numpy wrote (tests/data/npy, from scripts/gen_npy_fixtures.py), the
//! multipart parser and the decoder into the service's request types, the NPZ
//! writer read back with the zip crate, and properties over arbitrary and random inputs
//! (no panic, no allocation beyond a small multiple of the input, exact round trips).

use bytes::Bytes;
use proptest::prelude::*;
use rotation_service::api::binary::npy::{
    Dtype, NpyArray, NpyError, Version, npy_header, write_npy,
};
use rotation_service::api::binary::{Parts, decode, encode_npz, has_key, parse_multipart};
use rotation_service::api::error::ApiError;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::io::Read;

// ---------------------------------------------------------------------------------------------
// An allocator that tracks, per thread, the peak of live bytes: "never allocates more than a
// small multiple of the input" is measured, not assumed.

struct Counting;

thread_local! {
    static LIVE: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
}

fn track(delta: isize) {
    let _ = LIVE.try_with(|live| {
        let v = live.get() + delta;
        live.set(v);
        let _ = PEAK.try_with(|p| {
            if v > p.get() {
                p.set(v);
            }
        });
    });
}

// SAFETY: forwards every call to the system allocator unchanged; only counts sizes.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: the caller's layout contract is passed on as is.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            track(layout.size() as isize);
        }
        p
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as above.
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            track(layout.size() as isize);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) };
        track(-(layout.size() as isize));
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: as above.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            track(new_size as isize - layout.size() as isize);
        }
        p
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// `f`'s result and the most bytes it held live at once beyond what was live before.
fn peak_during<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let base = LIVE.with(Cell::get);
    PEAK.with(|p| p.set(base));
    let r = f();
    let peak = PEAK.with(Cell::get);
    (r, usize::try_from(peak - base).unwrap_or(0))
}

// ---------------------------------------------------------------------------------------------
// Helpers.

const BOUNDARY: &str = "----np-boundary-7d1f";

fn content_type() -> String {
    format!("multipart/form-data; boundary={BOUNDARY}")
}

/// A multipart body of (name, filename, bytes) parts.
fn multipart(parts: &[(&str, Option<&str>, &[u8])]) -> Bytes {
    let mut out = Vec::new();
    for (name, filename, data) in parts {
        out.extend_from_slice(format!("--{BOUNDARY}\r\n").as_bytes());
        match filename {
            Some(f) => out.extend_from_slice(
                format!("Content-Disposition: form-data; name=\"{name}\"; filename=\"{f}\"\r\nContent-Type: application/octet-stream\r\n").as_bytes(),
            ),
            None => out.extend_from_slice(
                format!("Content-Disposition: form-data; name=\"{name}\"\r\n").as_bytes(),
            ),
        }
        out.extend_from_slice(b"\r\n");
        out.extend_from_slice(data);
        out.extend_from_slice(b"\r\n");
    }
    out.extend_from_slice(format!("--{BOUNDARY}--\r\n").as_bytes());
    Bytes::from(out)
}

fn npy(shape: &[usize], values: &[f64]) -> Vec<u8> {
    write_npy(Version::V1, Dtype::F8Le, false, shape, values).unwrap()
}

fn parts_of(parts: &[(&str, Option<&str>, &[u8])]) -> Parts {
    parse_multipart(multipart(parts), &content_type()).unwrap()
}

fn the_error(e: &ApiError) -> (&str, &str) {
    assert_eq!(e.status.as_u16(), 422, "{e:?}");
    let first = e.problem.errors.first().expect("an element error");
    (first.pointer.as_str(), first.message.as_str())
}

fn data(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/npy")
        .join(name)
}

fn seeded(seed: u64) -> rand_chacha::ChaCha8Rng {
    use rand::SeedableRng;
    rand_chacha::ChaCha8Rng::seed_from_u64(seed)
}

fn random_values(rng: &mut rand_chacha::ChaCha8Rng, n: usize) -> Vec<f64> {
    use rand::Rng;
    (0..n).map(|_| rng.random_range(-10.0..10.0)).collect()
}

// ---------------------------------------------------------------------------------------------
// The reader against numpy's own files.

#[derive(Deserialize)]
struct Expected {
    files: Vec<ExpectedFile>,
    headers: Vec<ExpectedHeader>,
}

#[derive(Deserialize)]
struct ExpectedFile {
    file: String,
    version: String,
    descr: Option<String>,
    fortran_order: Option<bool>,
    shape: Option<Vec<usize>>,
    bits: Option<Vec<String>>,
    refused: Option<String>,
}

#[derive(Deserialize)]
struct ExpectedHeader {
    descr: String,
    shape: Vec<usize>,
    header_hex: String,
}

fn expected() -> Expected {
    serde_json::from_str(include_str!("data/npy/expected.json")).unwrap()
}

#[test]
fn every_numpy_fixture_reads_as_numpy_wrote_it() {
    let exp = expected();
    let mut read = 0;
    for f in &exp.files {
        let bytes = Bytes::from(std::fs::read(data(&f.file)).unwrap());
        let parsed = NpyArray::parse(bytes);
        if let Some(kind) = &f.refused {
            let Err(NpyError::Dtype(message)) = &parsed else {
                panic!("{}: expected a dtype refusal, got {parsed:?}", f.file);
            };
            assert!(message.contains(kind.as_str()), "{}: {message}", f.file);
            continue;
        }
        let a = parsed.unwrap_or_else(|e| panic!("{}: {e}", f.file));
        let version = match f.version.as_str() {
            "1.0" => Version::V1,
            "2.0" => Version::V2,
            _ => Version::V3,
        };
        assert_eq!(a.version(), version, "{}", f.file);
        assert_eq!(Some(a.dtype().descr()), f.descr.as_deref(), "{}", f.file);
        assert_eq!(Some(a.fortran_order()), f.fortran_order, "{}", f.file);
        assert_eq!(Some(a.shape()), f.shape.as_deref(), "{}", f.file);
        let bits: Vec<String> = a
            .to_vec()
            .iter()
            .map(|v| format!("{:016x}", v.to_bits()))
            .collect();
        assert_eq!(Some(&bits), f.bits.as_ref(), "{}", f.file);
        read += 1;
    }
    // 3 versions × 4 dtypes × 3 ranks × 2 orders, a 0-d, an empty and two special-value files.
    assert_eq!(read, 3 * 4 * 3 * 2 + 4);
}

#[test]
fn numpy_fortran_fixtures_are_really_fortran_ordered() {
    let exp = expected();
    let fortran = exp
        .files
        .iter()
        .filter(|f| f.fortran_order == Some(true))
        .count();
    // 2-D and 3-D arrays in F order (a 1-D array is C-contiguous too, so numpy writes False).
    assert_eq!(fortran, 3 * 4 * 2);
}

#[test]
fn npy_headers_match_numpy_byte_for_byte() {
    for h in expected().headers {
        let ours = npy_header(Version::V1, &h.descr, false, &h.shape);
        let hex: String = ours.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(hex, h.header_hex, "{} {:?}", h.descr, h.shape);
    }
}

#[test]
fn npy_files_we_write_match_numpy_files_byte_for_byte() {
    // The C-order f8 1.0 fixtures: our header and payload are numpy's.
    for name in [
        "v10_le_f8_2d_C.npy",
        "v10_be_f8_3d_C.npy",
        "v20_le_f4_2d_C.npy",
        "v30_be_f4_3d_F.npy",
    ] {
        let theirs = std::fs::read(data(name)).unwrap();
        let a = NpyArray::parse(Bytes::from(theirs.clone())).unwrap();
        let values: Vec<f64> = a.to_vec();
        let ours = write_npy(
            a.version(),
            a.dtype(),
            a.fortran_order(),
            a.shape(),
            &values,
        )
        .unwrap();
        assert_eq!(ours, theirs, "{name}");
    }
}

// ---------------------------------------------------------------------------------------------
// The multipart decoder, into the service's own request types.

use rotation_service::api::distances::DistancesRequest;
use rotation_service::api::fit::FitList;
use rotation_service::api::pipeline::Parsed;
use rotation_service::api::trajectory::ApeRequest;

fn rows<const N: usize>(values: &[f64]) -> Vec<[f64; N]> {
    values
        .chunks(N)
        .map(|c| std::array::from_fn(|i| c[i]))
        .collect()
}

fn distances(parts: &Parts) -> Result<DistancesRequest, ApiError> {
    decode(parts, &[])
}

fn fit_list(parts: &Parts) -> Result<FitList, ApiError> {
    decode(parts, &["problems"])
}

/// The valid problems of a list, in order.
fn valid(list: &FitList) -> Vec<&rotation_service::api::fit::FitProblem> {
    list.problems
        .as_slice()
        .iter()
        .map(|p| match p {
            Parsed::Valid(p) => p,
            Parsed::Invalid(e) => panic!("an invalid problem: {e:?}"),
        })
        .collect()
}

#[test]
fn a_rotation_batch_reads_from_npy_parts_with_siblings_from_the_request_part() {
    let mut rng = seeded(1);
    let qa = random_values(&mut rng, 5 * 4);
    let qb = random_values(&mut rng, 5 * 4);
    // b comes as big-endian f4 in Fortran order: read in C order, widened exactly.
    let qb32: Vec<f64> = qb.iter().map(|&v| f64::from(v as f32)).collect();
    let fa = npy(&[5, 4], &qa);
    let fb = write_npy(Version::V3, Dtype::F4Be, true, &[5, 4], &qb32).unwrap();
    let parts = parts_of(&[
        (
            "request",
            None,
            br#"{"a": {"scalar_last": true}, "metrics": ["geodesic", "phi3"]}"#,
        ),
        ("a.quaternions", Some("qa.npy"), &fa),
        ("b.quaternions", Some("qb.npy"), &fb),
    ]);
    let req = distances(&parts).unwrap();
    assert_eq!(req.a.quaternions.as_deref(), Some(&rows::<4>(&qa)[..]));
    assert!(req.a.scalar_last);
    assert_eq!(req.b.quaternions.as_deref(), Some(&rows::<4>(&qb32)[..]));
    assert!(!req.b.scalar_last);
    assert!(matches!(
        req.metrics,
        Some(rotation_service::api::distances::MetricSelection::Many(ref m)) if m == &["geodesic", "phi3"]
    ));
}

#[test]
fn a_request_decodes_the_same_from_json_and_from_npy_parts() {
    // Full-precision values: the JSON decoder reads every decimal correctly rounded, so both
    // decoders give the same bits.
    let mut rng = seeded(2);
    for n in [0usize, 1, 7, 100] {
        let q = random_values(&mut rng, n * 4);
        let m = random_values(&mut rng, n * 9);
        let json_req = json!({
            "a": {"quaternions": rows::<4>(&q), "scalar_last": true},
            "b": {"matrices": m.chunks(9).map(|c| [[c[0], c[1], c[2]], [c[3], c[4], c[5]], [c[6], c[7], c[8]]]).collect::<Vec<_>>(), "tolerance": 1e-3},
            "degrees": true
        });
        let from_json: DistancesRequest =
            rotation_service::api::pipeline::json::decode(json_req.to_string().as_bytes()).unwrap();
        let fq = npy(&[n, 4], &q);
        let fm = write_npy(Version::V2, Dtype::F8Be, true, &[n, 3, 3], &m).unwrap();
        let parts = parts_of(&[
            (
                "request",
                None,
                br#"{"a": {"scalar_last": true}, "b": {"tolerance": 1e-3}, "degrees": true}"#,
            ),
            ("a.quaternions", None, &fq),
            ("b.matrices", None, &fm),
        ]);
        let from_npy = distances(&parts).unwrap();
        assert_eq!(from_npy.a.quaternions, from_json.a.quaternions, "n = {n}");
        assert_eq!(from_npy.b.matrices, from_json.b.matrices, "n = {n}");
        assert_eq!(from_npy.b.tolerance, from_json.b.tolerance);
        assert_eq!(from_npy.a.scalar_last, from_json.a.scalar_last);
        assert_eq!(from_npy.degrees, from_json.degrees);
    }
}

#[test]
fn the_real_distances_request_reads_from_parts() {
    let q = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0];
    let f = npy(&[2, 4], &q);
    let parts = parts_of(&[
        ("request", None, br#"{"metrics": "all", "summary": true}"#),
        ("a.quaternions", None, &f),
        ("b.quaternions", None, &f),
    ]);
    let req = distances(&parts).unwrap();
    assert_eq!(req.a.quaternions.as_deref(), Some(&rows::<4>(&q)[..]));
    assert_eq!(req.b.len(), 2);
    assert!(req.summary);
}

#[test]
fn a_fit_problem_list_reads_problems_from_a_leading_axis() {
    let mut rng = seeded(3);
    let (p, n) = (4usize, 6usize);
    let src = random_values(&mut rng, p * n * 3);
    let dst = random_values(&mut rng, p * n * 3);
    let w = random_values(&mut rng, p * n);
    let fs = npy(&[p, n, 3], &src);
    let fd = write_npy(Version::V1, Dtype::F8Le, true, &[p, n, 3], &dst).unwrap();
    let fw = npy(&[p, n], &w);
    let parts = parts_of(&[
        ("request", None, br#"{"problems": {"scale": true}}"#),
        ("problems.source", None, &fs),
        ("problems.target", None, &fd),
        ("problems.weights", None, &fw),
    ]);
    assert!(has_key(&parts, "problems"));
    assert!(!has_key(&parts, "source"));
    let batch = fit_list(&parts).unwrap();
    let problems = valid(&batch);
    assert_eq!(problems.len(), p);
    for (i, prob) in problems.iter().enumerate() {
        let span = i * n * 3..(i + 1) * n * 3;
        assert_eq!(
            prob.source.as_deref(),
            Some(&rows::<3>(&src[span.clone()])[..]),
            "problem {i}"
        );
        assert!(
            prob.source.as_ref().unwrap().is_view(),
            "a C-order <f8 slice is a view"
        );
        assert_eq!(
            prob.target.as_deref(),
            Some(&rows::<3>(&dst[span])[..]),
            "problem {i}"
        );
        assert_eq!(
            prob.weights.as_deref(),
            Some(&w[i * n..(i + 1) * n]),
            "problem {i}"
        );
        assert_eq!(
            prob.scale,
            Some(true),
            "the request's problems object applies to every problem"
        );
    }
}

#[test]
fn a_list_of_request_objects_pairs_with_the_slices_in_order() {
    let src = npy(&[2, 1, 3], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    let parts = parts_of(&[
        (
            "request",
            None,
            br#"{"problems": [{"method": "svd", "target": [[0, 0, 1]]}, {"method": "polar", "target": [[0, 1, 0]]}]}"#,
        ),
        ("problems.source", None, &src),
    ]);
    let batch = fit_list(&parts).unwrap();
    let problems = valid(&batch);
    use rotation_service::api::fit::Method;
    assert_eq!(problems[0].method, Method::Svd);
    assert_eq!(problems[1].method, Method::Polar);
    assert_eq!(problems[1].source.as_deref(), Some(&[[4.0, 5.0, 6.0]][..]));
    assert_eq!(problems[1].target.as_deref(), Some(&[[0.0, 1.0, 0.0]][..]));
}

#[test]
fn a_bad_problem_object_spoils_its_own_problem_and_a_bad_template_every_one() {
    let src = npy(&[2, 1, 3], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    let parts = parts_of(&[
        (
            "request",
            None,
            br#"{"problems": [{"method": "horn"}, {"method": "polar"}]}"#,
        ),
        ("problems.source", None, &src),
    ]);
    let batch = fit_list(&parts).unwrap();
    let items = batch.problems.as_slice();
    assert!(matches!(&items[0], Parsed::Invalid(e) if e.problem.errors[0].pointer == "/method"));
    assert!(
        matches!(&items[1], Parsed::Valid(p) if p.source.as_deref() == Some(&[[4.0, 5.0, 6.0]][..]))
    );
    let parts = parts_of(&[
        ("request", None, br#"{"problems": {"method": "horn"}}"#),
        ("problems.source", None, &src),
    ]);
    let batch = fit_list(&parts).unwrap();
    assert_eq!(batch.problems.len(), 2);
    assert!(
        batch
            .problems
            .as_slice()
            .iter()
            .all(|p| matches!(p, Parsed::Invalid(_)))
    );
}

#[test]
fn the_real_fit_batch_reads_from_a_leading_axis() {
    let pts = npy(&[3, 4, 3], &random_values(&mut seeded(4), 36));
    let parts = parts_of(&[
        (
            "request",
            None,
            br#"{"problems": {"method": "quaternion"}}"#,
        ),
        ("problems.source", None, &pts),
        ("problems.target", None, &pts),
    ]);
    let batch = fit_list(&parts).unwrap();
    assert_eq!(batch.problems.len(), 3);
    assert!(
        valid(&batch)
            .iter()
            .all(|p| p.source.as_ref().map(|s| s.len()) == Some(4))
    );
}

#[test]
fn list_parts_that_disagree_on_the_number_of_problems_name_the_second_part() {
    let a = npy(&[3, 2, 3], &[0.0; 18]);
    let b = npy(&[2, 2, 3], &[0.0; 12]);
    let parts = parts_of(&[("problems.source", None, &a), ("problems.target", None, &b)]);
    let e = fit_list(&parts).unwrap_err();
    let (pointer, message) = the_error(&e);
    assert_eq!(pointer, "/problems/target");
    assert!(
        message.contains("holds 2 problems") && message.contains("`problems.source` holds 3"),
        "{message}"
    );
    let parts = parts_of(&[
        ("request", None, br#"{"problems": [{}, {}]}"#),
        ("problems.source", None, &a),
    ]);
    let e = fit_list(&parts).unwrap_err();
    assert_eq!(the_error(&e).0, "/problems");
    // A problem's array of the wrong shape.
    let c = npy(&[3, 2, 4], &[0.0; 24]);
    let parts = parts_of(&[("problems.source", None, &c), ("problems.target", None, &a)]);
    let e = fit_list(&parts).unwrap_err();
    assert_eq!(
        the_error(&e),
        (
            "/problems/source",
            "part `problems.source`: has shape (2, 4) for each problem; expected (2, 3)"
        )
    );
}

#[test]
fn a_part_the_request_does_not_know_is_422_at_its_whole_place_naming_the_part() {
    let f = npy(&[1, 4], &[1.0, 0.0, 0.0, 0.0]);
    let parts = parts_of(&[
        ("a.quaternions", None, &f),
        ("b.quaternions", None, &f),
        ("a.quaternionz", None, &f),
    ]);
    let e = distances(&parts).unwrap_err();
    let (pointer, message) = the_error(&e);
    assert_eq!(pointer, "/a/quaternionz");
    assert!(
        message.contains("unknown field `quaternionz`") && message.contains("part `a.quaternionz`"),
        "{message}"
    );
    // An unknown place above the array: the pointer is the part's whole place.
    let parts = parts_of(&[
        ("a.quaternions", None, &f),
        ("b.quaternions", None, &f),
        ("c.quaternions", None, &f),
    ]);
    let e = distances(&parts).unwrap_err();
    let (pointer, message) = the_error(&e);
    assert_eq!(pointer, "/c/quaternions");
    assert!(
        message.contains("unknown field `c`") && message.contains("part `c.quaternions`"),
        "{message}"
    );
}

#[test]
fn a_part_where_a_field_takes_no_array_is_422_naming_the_part() {
    let f = npy(&[1, 4], &[1.0, 0.0, 0.0, 0.0]);
    for (name, pointer) in [
        ("metrics", "/metrics"),
        ("pairing", "/pairing"),
        ("a.sequence", "/a/sequence"),
    ] {
        let parts = parts_of(&[
            ("a.quaternions", None, &f),
            ("b.quaternions", None, &f),
            (name, None, &f),
        ]);
        let e = distances(&parts).unwrap_err();
        assert_eq!(
            the_error(&e),
            (
                pointer,
                format!("part `{name}`: `{name}` takes no array").as_str()
            )
        );
    }
    let src = npy(&[2, 1, 3], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    let m = npy(&[2], &[1.0, 2.0]);
    for request in [&br#"{"problems": {}}"#[..], br#"{"problems": [{}, {}]}"#] {
        let parts = parts_of(&[
            ("request", None, request),
            ("problems.source", None, &src),
            ("problems.method", None, &m),
        ]);
        let e = fit_list(&parts).unwrap_err();
        let (pointer, message) = the_error(&e);
        assert!(pointer.starts_with("/problems"), "{pointer}");
        assert!(pointer.ends_with("/method"), "{pointer}");
        assert_eq!(
            message,
            "part `problems.method`: `problems.method` takes no array"
        );
    }
}

#[test]
fn an_unknown_field_in_the_request_part_points_where_the_json_decoder_points() {
    let f = npy(&[1, 4], &[1.0, 0.0, 0.0, 0.0]);
    for body in [
        json!({"a": {"quaternions": [[1, 0, 0, 0]], "bogus": 1}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
        json!({"a": {"quaternions": [[1, 0, 0, "x"]]}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
        json!({"a": {"quaternions": [[1, 0, 0]]}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
        json!({"a": {"quaternions": [[1, 0, 0, 0]]}, "b": {"quaternions": [[1, 0, 0, 0]]}, "degrees": 3}),
        json!({"a": {"quaternions": [[1, 0, 0, 0]]}}),
    ] {
        let json_err = rotation_service::api::pipeline::json::decode::<DistancesRequest>(
            body.to_string().as_bytes(),
        )
        .unwrap_err();
        let Value::Object(map) = body.clone() else {
            unreachable!()
        };
        let ours = distances(&Parts::new(map)).unwrap_err();
        assert_eq!(ours.problem.errors, json_err.problem.errors, "{body}");
    }
    // The same bad request value next to parts.
    let parts = parts_of(&[
        ("request", None, br#"{"a": {"tolerance": "tight"}}"#),
        ("a.quaternions", None, &f),
        ("b.quaternions", None, &f),
    ]);
    let e = distances(&parts).unwrap_err();
    assert_eq!(the_error(&e).0, "/a/tolerance");
}

#[test]
fn an_array_given_both_ways_is_422_naming_the_part() {
    let f = npy(&[1, 4], &[1.0, 0.0, 0.0, 0.0]);
    let parts = parts_of(&[
        (
            "request",
            None,
            br#"{"a": {"quaternions": [[1, 0, 0, 0]]}}"#,
        ),
        ("a.quaternions", None, &f),
        ("b.quaternions", None, &f),
    ]);
    let e = distances(&parts).unwrap_err();
    let (pointer, message) = the_error(&e);
    assert_eq!(pointer, "/a/quaternions");
    assert!(message.contains("both"), "{message}");
    // A part below a place the request part gives as a non-object.
    let parts = parts_of(&[
        ("request", None, br#"{"a": 5}"#),
        ("a.quaternions", None, &f),
    ]);
    let e = distances(&parts).unwrap_err();
    assert_eq!(the_error(&e).0, "/a");
    // A part inside another part's array.
    let parts = parts_of(&[("a", None, &f), ("a.quaternions", None, &f)]);
    let e = distances(&parts).unwrap_err();
    assert_eq!(the_error(&e).0, "/a/quaternions");
    assert!(
        the_error(&e).1.contains("inside the NPY part `a`"),
        "{:?}",
        the_error(&e)
    );
}

#[test]
fn a_wrong_shape_names_the_part_and_both_shapes() {
    let cases: [(&str, Vec<usize>, &str); 5] = [
        (
            "a.quaternions",
            vec![5, 3],
            "has shape (5, 3); expected (5, 4)",
        ),
        (
            "a.quaternions",
            vec![5, 4, 1],
            "has shape (5, 4, 1); expected (5, 4)",
        ),
        (
            "a.matrices",
            vec![5, 3],
            "has shape (5, 3); expected (5, 3, 3)",
        ),
        ("a.quaternions", vec![4], "has shape (4,); expected (4, 4)"),
        ("a.quaternions", vec![], "has shape (); expected (N, 4)"),
    ];
    let ok = npy(&[1, 4], &[1.0, 0.0, 0.0, 0.0]);
    for (name, shape, want) in cases {
        let n: usize = shape.iter().product();
        let f = npy(&shape, &vec![0.5; n]);
        let parts = parts_of(&[(name, None, &f), ("b.quaternions", None, &ok)]);
        let e = distances(&parts).unwrap_err();
        let (pointer, message) = the_error(&e);
        assert_eq!(
            pointer,
            format!("/{}", name.replace('.', "/")),
            "{name} {shape:?}"
        );
        assert!(message.contains(want), "{name} {shape:?}: {message}");
    }
    // A number expected, an array given.
    let f = npy(&[1], &[1e-3]);
    let parts = parts_of(&[
        ("a.tolerance", None, &f),
        ("a.quaternions", None, &ok),
        ("b.quaternions", None, &ok),
    ]);
    let e = distances(&parts).unwrap_err();
    assert_eq!(
        the_error(&e),
        (
            "/a/tolerance",
            "part `a.tolerance`: has shape (1,); expected ()"
        )
    );
}

#[test]
fn a_zero_d_array_is_a_number_and_nan_passes_through() {
    let ok = npy(&[1, 4], &[f64::NAN, 0.0, f64::INFINITY, 0.0]);
    let tol = npy(&[], &[2.5e-4]);
    let parts = parts_of(&[
        ("a.quaternions", None, &ok),
        ("a.tolerance", None, &tol),
        ("b.quaternions", None, &ok),
    ]);
    let req = distances(&parts).unwrap();
    assert_eq!(req.a.tolerance, Some(2.5e-4));
    let q = req.a.quaternions.unwrap()[0];
    assert!(q[0].is_nan() && q[2] == f64::INFINITY);
}

#[test]
fn file_parts_fill_the_trajectory_with_the_request_parts_siblings() {
    let parts = parts_of(&[
        (
            "request",
            None,
            br#"{"reference": {"format": "tum"}, "degrees": true}"#,
        ),
        ("reference", Some("gt.txt"), b"0 1 2 3 0 0 0 1\n"),
        ("estimate", None, b"# est\n"),
    ]);
    let ape: ApeRequest = decode(&parts, &[]).unwrap();
    let reference = ape.reference.unwrap();
    assert_eq!(reference.text.as_deref(), Some("0 1 2 3 0 0 0 1\n"));
    assert_eq!(reference.filename.as_deref(), Some("gt.txt"));
    assert!(reference.format.is_some());
    let estimate = ape.estimate.unwrap();
    assert_eq!(estimate.text.as_deref(), Some("# est\n"));
    assert_eq!(estimate.filename, None);
    assert!(ape.degrees);
    // A text given both ways.
    let parts = parts_of(&[
        ("request", None, br#"{"reference": {"text": "x"}}"#),
        ("reference", Some("gt.txt"), b"0 1 2 3 0 0 0 1\n"),
    ]);
    let e = decode::<ApeRequest>(&parts, &[]).unwrap_err();
    assert_eq!(the_error(&e).0, "/reference");
    assert!(
        the_error(&e).1.contains("`text` is given both"),
        "{:?}",
        the_error(&e)
    );
}

#[test]
fn a_file_part_that_is_not_text_or_stands_for_an_array_is_422() {
    let parts = parts_of(&[
        ("reference", None, b"\xff\xfe\x00"),
        ("estimate", None, b"x"),
    ]);
    let e = decode::<ApeRequest>(&parts, &[]).unwrap_err();
    assert_eq!(
        the_error(&e),
        (
            "/reference",
            "part `reference`: is neither an NPY file nor UTF-8 text"
        )
    );
    let ok = npy(&[1, 4], &[1.0, 0.0, 0.0, 0.0]);
    let parts = parts_of(&[
        ("a.quaternions", None, b"1 0 0 0"),
        ("b.quaternions", None, &ok),
    ]);
    let e = distances(&parts).unwrap_err();
    let (pointer, message) = the_error(&e);
    assert_eq!(pointer, "/a/quaternions");
    assert!(
        message.starts_with("part `a.quaternions`: is not an NPY file"),
        "{message}"
    );
}

#[test]
fn a_million_quaternion_pairs_decode_as_views_of_the_body() {
    // Two (1e6, 4) <f8 parts: 64 MB of payload. The decoded request's arrays are views of the
    // body, which the multipart parser reads in place: peak live memory is the body.
    let n = 1_000_000usize;
    let q: Vec<f64> = (0..n * 4).map(|i| (i % 97) as f64 * 0.25).collect();
    let f = npy(&[n, 4], &q);
    let body = multipart(&[
        ("request", None, br#"{"a": {}, "b": {}}"#),
        ("a.quaternions", None, &f),
        ("b.quaternions", None, &f),
    ]);
    drop(f);
    let body_len = body.len();
    let (req, peak) = peak_during(move || {
        let parts = parse_multipart(body, &content_type()).unwrap();
        distances(&parts).unwrap()
    });
    let a = req.a.quaternions.unwrap();
    assert!(a.is_view());
    assert_eq!(a.len(), n);
    assert_eq!(
        a[n - 1],
        [q[4 * n - 4], q[4 * n - 3], q[4 * n - 2], q[4 * n - 1]]
    );
    assert!(
        peak < body_len / 50,
        "peak {peak} beyond the body of {body_len}"
    );
}

// ---------------------------------------------------------------------------------------------
// The NPZ writer.

/// A member read back from an NPZ archive.
#[derive(Debug)]
struct Member {
    descr: String,
    shape: Vec<usize>,
    payload: Vec<u8>,
}

/// Every member of an archive (stored, as numpy reads them), by name without `.npy`, and the
/// parsed `response.json`.
fn read_npz(bytes: &[u8]) -> (Vec<(String, Member)>, Value) {
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes)).unwrap();
    let mut members = Vec::new();
    let mut response = None;
    for i in 0..zip.len() {
        let mut f = zip.by_index(i).unwrap();
        assert_eq!(f.compression(), zip::CompressionMethod::Stored);
        let name = f.name().unwrap().into_owned();
        let mut data = Vec::new();
        f.read_to_end(&mut data).unwrap();
        if name == "response.json" {
            response = Some(serde_json::from_slice(&data).unwrap());
            continue;
        }
        let name = name
            .strip_suffix(".npy")
            .expect("members end in .npy")
            .to_owned();
        // Our reader takes only floats; read the header of <i8 and |b1 members by hand.
        let hlen = u16::from_le_bytes([data[8], data[9]]) as usize;
        let header = std::str::from_utf8(&data[10..10 + hlen]).unwrap();
        assert_eq!((10 + hlen) % 64, 0, "aligned payload");
        let descr = header.split('\'').nth(3).unwrap().to_owned();
        let shape_text = header
            .split("'shape': (")
            .nth(1)
            .unwrap()
            .split(')')
            .next()
            .unwrap();
        let shape: Vec<usize> = shape_text
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| s.parse().unwrap())
            .collect();
        assert_eq!(
            data[..10 + hlen],
            npy_header(Version::V1, &descr, false, &shape)[..]
        );
        if descr == "<f8" {
            let a = NpyArray::parse(Bytes::from(data.clone())).unwrap();
            assert_eq!(a.shape(), &shape[..]);
        }
        members.push((
            name,
            Member {
                descr,
                shape,
                payload: data[10 + hlen..].to_vec(),
            },
        ));
    }
    (members, response.expect("a response.json member"))
}

fn floats(m: &Member) -> Vec<f64> {
    assert_eq!(m.descr, "<f8");
    m.payload
        .chunks(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

fn ints(m: &Member) -> Vec<i64> {
    assert_eq!(m.descr, "<i8");
    m.payload
        .chunks(8)
        .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

fn bools(m: &Member) -> Vec<bool> {
    assert_eq!(m.descr, "|b1");
    m.payload.iter().map(|&b| b != 0).collect()
}

fn member<'a>(members: &'a [(String, Member)], name: &str) -> &'a Member {
    &members
        .iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no member {name}"))
        .1
}

fn names(members: &[(String, Member)]) -> Vec<&str> {
    members.iter().map(|(n, _)| n.as_str()).collect()
}

/// Equal as f64 bit patterns up to NaN payloads.
fn same(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| x == y || (x.is_nan() && y.is_nan()))
}

#[derive(Serialize)]
struct Summary {
    count: usize,
    mean: f64,
}

#[derive(Serialize)]
struct DistancesResponse {
    count: usize,
    distances: std::collections::BTreeMap<&'static str, Vec<f64>>,
    summary: std::collections::BTreeMap<&'static str, Summary>,
}

#[test]
fn a_distances_answer_makes_one_member_per_metric_and_keeps_the_summaries_in_json() {
    let geodesic = vec![0.1, 0.2, f64::NAN];
    let phi3 = vec![1.0, 2.0, 3.0];
    let resp = DistancesResponse {
        count: 3,
        distances: [("geodesic", geodesic.clone()), ("phi3", phi3.clone())].into(),
        summary: [(
            "geodesic",
            Summary {
                count: 3,
                mean: 0.15,
            },
        )]
        .into(),
    };
    let (members, response) = read_npz(&encode_npz(&resp).unwrap());
    assert_eq!(names(&members), ["distances.geodesic", "distances.phi3"]);
    assert_eq!(member(&members, "distances.geodesic").shape, [3]);
    assert!(same(
        &floats(member(&members, "distances.geodesic")),
        &geodesic
    ));
    assert_eq!(floats(member(&members, "distances.phi3")), phi3);
    assert_eq!(
        response,
        json!({"count": 3, "summary": {"geodesic": {"count": 3, "mean": 0.15}}})
    );
}

#[derive(Serialize, Clone)]
struct Rotation {
    matrix: [[f64; 3]; 3],
    quaternion: [f64; 4],
}

#[derive(Serialize, Clone)]
struct FitResult {
    rotation: Rotation,
    rmsd: Option<f64>,
    rank: usize,
    unique: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    reason: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    covariance: Option<Option<[[f64; 3]; 3]>>,
}

#[derive(Serialize, Clone)]
#[serde(untagged)]
enum Entry {
    Result(Box<FitResult>),
    Error { error: Value },
}

#[derive(Serialize)]
struct FitResults {
    results: Vec<Entry>,
}

fn fit_result(seed: f64, unique: bool) -> FitResult {
    FitResult {
        rotation: Rotation {
            matrix: [[seed, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]],
            quaternion: [seed, 0.5, 0.25, 0.125],
        },
        rmsd: Some(seed / 10.0),
        rank: 3,
        unique,
        reason: (!unique).then(|| "collinear points".to_owned()),
        covariance: Some(unique.then_some([[seed; 3]; 3])),
    }
}

#[test]
fn list_results_are_stacked_with_nan_zero_and_false_for_a_failed_item() {
    let error = json!({"type": "urn:x", "status": 422, "errors": [{"pointer": "/problems/1/source", "message": "bad"}]});
    let resp = FitResults {
        results: vec![
            Entry::Result(Box::new(fit_result(1.0, true))),
            Entry::Error {
                error: error.clone(),
            },
            Entry::Result(Box::new(fit_result(3.0, false))),
        ],
    };
    let (members, response) = read_npz(&encode_npz(&resp).unwrap());
    assert_eq!(
        names(&members),
        [
            "results.rotation.matrix",
            "results.rotation.quaternion",
            "results.rmsd",
            "results.rank",
            "results.unique",
            "results.covariance"
        ]
    );
    let m = member(&members, "results.rotation.matrix");
    assert_eq!(m.shape, [3, 3, 3]);
    let v = floats(m);
    assert_eq!(v[0], 1.0);
    assert!(
        v[9..18].iter().all(|x| x.is_nan()),
        "the failed item's block is NaN"
    );
    assert_eq!(v[18], 3.0);
    assert_eq!(
        member(&members, "results.rotation.quaternion").shape,
        [3, 4]
    );
    assert!(same(
        &floats(member(&members, "results.rmsd")),
        &[0.1, f64::NAN, 0.3]
    ));
    assert_eq!(ints(member(&members, "results.rank")), [3, 0, 3]);
    assert_eq!(
        bools(member(&members, "results.unique")),
        [true, false, false]
    );
    let cov = floats(member(&members, "results.covariance"));
    assert_eq!(member(&members, "results.covariance").shape, [3, 3, 3]);
    assert!(cov[..9].iter().all(|&x| x == 1.0) && cov[9..].iter().all(|x| x.is_nan()));
    // Indices line up: one entry per problem, the error and the strings and nulls in place.
    assert_eq!(
        response,
        json!({"results": [{}, {"error": error}, {"reason": "collinear points", "covariance": null}]})
    );
}

#[derive(Serialize)]
struct Solution {
    rotation: Rotation,
    depth_ok: bool,
}

#[derive(Serialize)]
struct Decomposed {
    solutions: Vec<Solution>,
    label: &'static str,
}

#[derive(Serialize)]
struct DecompositionResults {
    count: usize,
    results: Vec<Decomposed>,
}

fn solution(x: f64) -> Solution {
    Solution {
        rotation: Rotation {
            matrix: [[x; 3]; 3],
            quaternion: [x; 4],
        },
        depth_ok: x > 0.0,
    }
}

#[test]
fn nested_lists_add_one_axis_each_and_ragged_ones_stay_in_json() {
    let resp = DecompositionResults {
        count: 2,
        results: vec![
            Decomposed {
                solutions: vec![solution(1.0), solution(-2.0)],
                label: "a",
            },
            Decomposed {
                solutions: vec![solution(3.0), solution(4.0)],
                label: "b",
            },
        ],
    };
    let (members, response) = read_npz(&encode_npz(&resp).unwrap());
    let m = member(&members, "results.solutions.rotation.matrix");
    assert_eq!(m.shape, [2, 2, 3, 3]);
    let v = floats(m);
    assert_eq!((v[0], v[9], v[18], v[27]), (1.0, -2.0, 3.0, 4.0));
    assert_eq!(
        bools(member(&members, "results.solutions.depth_ok")),
        [true, false, true, true]
    );
    assert_eq!(
        response,
        json!({"count": 2, "results": [{"solutions": [{}, {}], "label": "a"}, {"solutions": [{}, {}], "label": "b"}]})
    );

    // Two solutions in one item, one in the other: nothing under `solutions` is stacked.
    let ragged = DecompositionResults {
        count: 2,
        results: vec![
            Decomposed {
                solutions: vec![solution(1.0), solution(2.0)],
                label: "a",
            },
            Decomposed {
                solutions: vec![solution(3.0)],
                label: "b",
            },
        ],
    };
    let (members, response) = read_npz(&encode_npz(&ragged).unwrap());
    assert!(members.is_empty(), "{:?}", names(&members));
    assert_eq!(response, serde_json::to_value(&ragged).unwrap());
}

#[test]
fn mixed_kinds_and_top_level_numbers_stay_in_json_and_integers_mix_into_floats() {
    let v = json!({
        "count": 2,
        "scale": 1.5,
        "mixed": [1.0, "two"],
        "ints": [1, 2, 3],
        "numbers": [1, 2.5],
        "empty": [],
        "items": [{"x": 1.0}, {"x": "n/a"}],
        "grid": [[1, 2], [3, 4]]
    });
    let (members, response) = read_npz(&encode_npz(&v).unwrap());
    // In the order they first appear: serde_json's Value sorts its keys.
    assert_eq!(names(&members), ["grid", "ints", "numbers"]);
    assert_eq!(ints(member(&members, "ints")), [1, 2, 3]);
    assert_eq!(floats(member(&members, "numbers")), [1.0, 2.5]);
    assert_eq!(member(&members, "grid").shape, [2, 2]);
    assert_eq!(
        response,
        json!({"count": 2, "scale": 1.5, "mixed": [1.0, "two"], "empty": [], "items": [{"x": 1.0}, {"x": "n/a"}]})
    );
}

#[test]
fn a_single_result_keeps_its_scalars_in_json_and_its_arrays_as_members() {
    let (members, response) = read_npz(&encode_npz(&fit_result(2.0, true)).unwrap());
    assert_eq!(
        names(&members),
        ["rotation.matrix", "rotation.quaternion", "covariance"]
    );
    assert_eq!(member(&members, "rotation.matrix").shape, [3, 3]);
    assert_eq!(response, json!({"rmsd": 0.2, "rank": 3, "unique": true}));
}

#[test]
fn a_sparse_path_that_would_blow_up_when_stacked_stays_in_json() {
    // 2000 results, one of which carries 2000 values: stacking would need 4e6 slots.
    let mut results = vec![json!({"x": (0..2000).map(f64::from).collect::<Vec<_>>()})];
    results.extend((1..2000).map(|_| json!({"error": "bad"})));
    let v = json!({ "results": results });
    let (bytes, peak) = peak_during(|| encode_npz(&v).unwrap());
    let (members, response) = read_npz(&bytes);
    assert!(members.is_empty());
    assert_eq!(response, v);
    assert!(peak < 16 << 20, "peak {peak}");
}

#[test]
fn a_million_value_member_is_written_at_about_the_size_of_its_floats() {
    let n = 1_000_000;
    let values: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
    let resp = DistancesResponse {
        count: n,
        distances: [("geodesic", values.clone())].into(),
        summary: Default::default(),
    };
    let (bytes, peak) = peak_during(|| encode_npz(&resp).unwrap());
    assert!(bytes.len() < 8 * n + 1024, "{}", bytes.len());
    // The member buffer and the archive: two copies of 8 MB, nothing per value.
    assert!(peak < 2 * 8 * n + (1 << 20), "peak {peak}");
    let (members, _) = read_npz(&bytes);
    assert_eq!(floats(member(&members, "distances.geodesic")), values);
}

/// The expected content of the numpy check's archive, in the format
/// scripts/check_npz_with_numpy.py reads ("nan" for NaN).
fn numpy_check_expectation() -> Value {
    json!({
        "members": {
            "results.rotation.matrix": {"descr": "<f8", "shape": [3, 3, 3], "values": [
                1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0,
                "nan", "nan", "nan", "nan", "nan", "nan", "nan", "nan", "nan",
                3.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]},
            "results.rotation.quaternion": {"descr": "<f8", "shape": [3, 4], "values": [
                1.0, 0.5, 0.25, 0.125, "nan", "nan", "nan", "nan", 3.0, 0.5, 0.25, 0.125]},
            "results.rmsd": {"descr": "<f8", "shape": [3], "values": [0.1, "nan", 0.3]},
            "results.rank": {"descr": "<i8", "shape": [3], "values": [3, 0, 3]},
            "results.unique": {"descr": "|b1", "shape": [3], "values": [true, false, false]},
            "results.covariance": {"descr": "<f8", "shape": [3, 3, 3], "values": [
                1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0,
                "nan", "nan", "nan", "nan", "nan", "nan", "nan", "nan", "nan",
                "nan", "nan", "nan", "nan", "nan", "nan", "nan", "nan", "nan"]}
        },
        "response": {"results": [{}, {"error": {"status": 422}}, {"reason": "collinear points", "covariance": null}]}
    })
}

#[test]
fn an_archive_for_the_numpy_check_matches_its_expectation() {
    let resp = FitResults {
        results: vec![
            Entry::Result(Box::new(fit_result(1.0, true))),
            Entry::Error {
                error: json!({"status": 422}),
            },
            Entry::Result(Box::new(fit_result(3.0, false))),
        ],
    };
    let bytes = encode_npz(&resp).unwrap();
    let expectation = numpy_check_expectation();
    // The same expectation, checked here with the zip crate and our reader.
    let (members, response) = read_npz(&bytes);
    assert_eq!(response, expectation["response"]);
    let exp_members = expectation["members"].as_object().unwrap();
    let mut got_names = names(&members);
    got_names.sort_unstable();
    assert_eq!(
        got_names,
        exp_members.keys().map(String::as_str).collect::<Vec<_>>()
    );
    for (name, m) in &members {
        let e = &exp_members[name];
        assert_eq!(m.descr, e["descr"], "{name}");
        assert_eq!(
            serde_json::to_value(&m.shape).unwrap(),
            e["shape"],
            "{name}"
        );
        let got: Vec<Value> = match m.descr.as_str() {
            "<f8" => floats(m)
                .into_iter()
                .map(|x| if x.is_nan() { json!("nan") } else { json!(x) })
                .collect(),
            "<i8" => ints(m).into_iter().map(|x| json!(x)).collect(),
            _ => bools(m).into_iter().map(|x| json!(x)).collect(),
        };
        assert_eq!(Value::Array(got), e["values"], "{name}");
    }
    // For scripts/check_npz_with_numpy.py (run by CI with numpy installed).
    let dir = std::env::var_os("NPZ_CHECK_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("npz-check"));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("fit_results.npz"), &bytes).unwrap();
    std::fs::write(
        dir.join("fit_results.json"),
        serde_json::to_vec_pretty(&expectation).unwrap(),
    )
    .unwrap();
}

// ---------------------------------------------------------------------------------------------
// Properties.

/// A header claiming 2^40 doubles (8 TiB) in a file of a few bytes.
fn huge_claim() -> Vec<u8> {
    let mut f = npy_header(Version::V1, "<f8", false, &[1 << 40]);
    f.extend_from_slice(&[0u8; 24]);
    f
}

#[test]
fn a_header_claiming_two_to_the_forty_values_allocates_nothing_of_that_size() {
    let f = huge_claim();
    let len = f.len();
    let (r, peak) = peak_during(|| NpyArray::parse(Bytes::from(f)));
    assert_eq!(
        r.unwrap_err(),
        NpyError::PayloadLength {
            expected: 8 << 40,
            actual: 24
        }
    );
    assert!(peak < 4096, "peak {peak} for a file of {len}");
    let body = multipart(&[("a.quaternions", None, &huge_claim())]);
    let body_len = body.len();
    let (r, peak) = peak_during(|| parse_multipart(body, &content_type()));
    assert_eq!(the_error(&r.unwrap_err()).0, "/a/quaternions");
    assert!(
        peak < 2 * body_len + 65536,
        "peak {peak} for a body of {body_len}"
    );
}

fn any_dtype() -> impl Strategy<Value = Dtype> {
    prop::sample::select(Dtype::ALL.to_vec())
}

fn any_version() -> impl Strategy<Value = Version> {
    prop::sample::select(Version::ALL.to_vec())
}

/// Bytes that start like an NPY file more often than chance would.
fn npy_like_bytes() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        prop::collection::vec(any::<u8>(), 0..300),
        (any_version(), prop::collection::vec(any::<u8>(), 0..300)).prop_map(|(v, tail)| {
            let mut f = npy_header(v, "<f8", false, &[3]);
            let cut = tail.first().map_or(0, |&b| usize::from(b) % f.len());
            f.truncate(cut.max(8));
            f.extend_from_slice(&tail);
            f
        }),
        (
            any_version(),
            "[ -~]{0,80}",
            prop::collection::vec(any::<u8>(), 0..64)
        )
            .prop_map(|(v, header, tail)| {
                let mut f = b"\x93NUMPY".to_vec();
                let (major, minor) = v.number();
                f.extend_from_slice(&[major, minor]);
                match v {
                    Version::V1 => f.extend_from_slice(&(header.len() as u16).to_le_bytes()),
                    _ => f.extend_from_slice(&(header.len() as u32).to_le_bytes()),
                }
                f.extend_from_slice(header.as_bytes());
                f.extend_from_slice(&tail);
                f
            }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn arbitrary_bytes_never_panic_the_reader_nor_allocate_past_the_input(bytes in npy_like_bytes()) {
        let len = bytes.len();
        let (r, peak) = peak_during(|| NpyArray::parse(Bytes::from(bytes)));
        prop_assert!(peak <= 4 * len + 4096, "peak {} for {} bytes", peak, len);
        if let Ok(a) = r {
            prop_assert_eq!(a.to_vec().len(), a.len());
        }
    }

    #[test]
    fn arbitrary_bodies_never_panic_the_multipart_parser_and_only_give_4xx(
        parts in prop::collection::vec(
            (prop::sample::select(vec!["request", "a.quaternions", "a..b", "problems.source", "x"]),
             prop::option::of("[a-z.]{1,8}"),
             npy_like_bytes()),
            0..4),
        noise in prop::collection::vec(any::<u8>(), 0..64),
        cut in any::<prop::sample::Index>(),
    ) {
        let refs: Vec<(&str, Option<&str>, &[u8])> =
            parts.iter().map(|(n, f, b)| (*n, f.as_deref(), b.as_slice())).collect();
        let mut body = multipart(&refs).to_vec();
        // Truncate or corrupt the framing some of the time.
        if noise.len() % 3 == 0 && !body.is_empty() {
            body.truncate(cut.index(body.len()));
        }
        if noise.len() % 3 == 1 {
            body.extend_from_slice(&noise);
        }
        let len = body.len();
        let (r, peak) = peak_during(|| {
            let parsed = parse_multipart(Bytes::from(body), &content_type());
            parsed.and_then(|p| fit_list(&p).map(|_| ()))
        });
        if let Err(e) = r {
            prop_assert!(e.status.is_client_error(), "{:?}", e);
        }
        prop_assert!(peak <= 4 * len + 65536, "peak {} for {} bytes", peak, len);
    }

    #[test]
    fn written_npy_files_read_back_exactly(
        shape in prop::collection::vec(0usize..5, 0..5),
        dtype in any_dtype(),
        version in any_version(),
        fortran in any::<bool>(),
        seed in any::<u64>(),
    ) {
        let n: usize = shape.iter().product();
        let mut rng = seeded(seed);
        let values: Vec<f64> = random_values(&mut rng, n)
            .into_iter()
            .map(|v| if dtype.itemsize() == 4 { f64::from(v as f32) } else { v })
            .collect();
        let f = write_npy(version, dtype, fortran, &shape, &values).unwrap();
        let a = NpyArray::parse(Bytes::from(f)).unwrap();
        prop_assert_eq!(a.shape(), &shape[..]);
        prop_assert_eq!(a.dtype(), dtype);
        prop_assert_eq!(a.version(), version);
        prop_assert_eq!(a.to_vec(), values.clone());
        // A slice along the first axis agrees with the flat C order.
        if let [p, rest @ ..] = &shape[..] && *p > 0 {
            let per: usize = rest.iter().product();
            prop_assert_eq!(a.exact(Some(p - 1), rest).unwrap(), values[(p - 1) * per..].to_vec());
        }
    }
}

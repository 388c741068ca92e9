//! Binary arrays through HTTP (api.md "Binary arrays — NPY in multipart/form-data (v1.1)"):
//! NPY parts decode into the same typed requests as JSON (so the answers are identical), NPZ
//! answers hold every numeric array of the JSON answer bit for bit, and every bad-input case
//! of the contract is a 4xx naming the part.

use super::helpers::{Part, TestApp, assert_problem, problem_of, spawn_app};
use super::support::{random_points, random_rotation, rng};
use rand::Rng;
use rotation_service::api::binary::NpyArray;
use rotation_service::api::binary::npy::{Dtype, Version, write_npy};
use serde_json::{Value, json};
use std::collections::HashMap;
use std::io::Read;

const NPZ: &str = "application/x-npz";

fn npy(shape: &[usize], values: &[f64]) -> Vec<u8> {
    write_npy(Version::V1, Dtype::F8Le, false, shape, values).unwrap()
}

/// A multiple of 1/1024 in (−4, 4): exact in `<f4` and `<f8`, and written in JSON with few
/// enough digits that serde_json's float parser (not correctly rounded for every 17-digit
/// number) reads it exactly, so that the JSON twin of a part is the same request.
fn dyadic(r: &mut impl Rng) -> f64 {
    f64::from(r.random_range(-4095..4096)) / 1024.0
}

fn dyadics(r: &mut impl Rng, n: usize) -> Vec<f64> {
    (0..n).map(|_| dyadic(r)).collect()
}

/// Whether two answers' numbers agree: bit for bit, but for a few units in the last place where
/// the test read the JSON answer (serde_json's default float parser, used here, is not
/// correctly rounded for every 17-digit number; the service writes the shortest round-trip
/// digits).
fn same_number(got: f64, want: f64) -> bool {
    got.to_bits() == want.to_bits()
        || (got.is_nan() && want.is_nan())
        || (got.is_finite() && (got.to_bits() as i64 - want.to_bits() as i64).abs() <= 4)
}

/// The members of an NPZ answer: f8 members parsed, every member's `descr` kept.
struct Npz {
    arrays: HashMap<String, NpyArray>,
    descrs: HashMap<String, String>,
    response: Value,
}

fn read_npz(body: &[u8]) -> Npz {
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(body.to_vec())).expect("a zip");
    let mut arrays = HashMap::new();
    let mut descrs = HashMap::new();
    let mut response = Value::Null;
    for i in 0..zip.len() {
        let mut f = zip.by_index(i).unwrap();
        assert_eq!(
            f.compression(),
            zip::CompressionMethod::Stored,
            "numpy.savez stores"
        );
        let name = f.name().expect("a UTF-8 member name").into_owned();
        let mut bytes = Vec::new();
        f.read_to_end(&mut bytes).unwrap();
        if name == "response.json" {
            response = serde_json::from_slice(&bytes).unwrap();
            continue;
        }
        let member = name
            .strip_suffix(".npy")
            .expect("members are .npy")
            .to_owned();
        let header = String::from_utf8_lossy(&bytes[..bytes.len().min(128)]).into_owned();
        let descr = header
            .split("'descr': '")
            .nth(1)
            .and_then(|r| r.split('\'').next())
            .unwrap()
            .to_owned();
        if descr == "<f8" {
            arrays.insert(member.clone(), NpyArray::parse(bytes.into()).unwrap());
        }
        descrs.insert(member, descr);
    }
    Npz {
        arrays,
        descrs,
        response,
    }
}

/// What the member at dotted `path` must hold, in C order, from the JSON answer: array levels
/// add axes, a missing key (a failed item) is a NaN block of the member's inner shape.
fn expected(value: &Value, segs: &[&str], shape: &[usize], out: &mut Vec<f64>) {
    let block: usize = shape.iter().product();
    match value {
        Value::Array(items) => {
            assert_eq!(Some(&items.len()), shape.first(), "axis length at {segs:?}");
            for item in items {
                expected(item, segs, &shape[1..], out);
            }
        }
        Value::Object(map) => match segs.first().and_then(|s| map.get(*s)) {
            Some(v) => expected(v, &segs[1..], shape, out),
            None => out.extend(std::iter::repeat_n(f64::NAN, block)),
        },
        Value::Number(n) => {
            assert!(segs.is_empty() && shape.is_empty(), "{segs:?} {shape:?}");
            out.push(n.as_f64().unwrap());
        }
        Value::Bool(b) => out.push(f64::from(u8::from(*b))),
        Value::Null => out.extend(std::iter::repeat_n(f64::NAN, block)),
        Value::String(_) => panic!("a string at {segs:?} made a member"),
    }
}

/// Every `<f8` member equals the JSON answer at its place (NaN where an item failed; see
/// [`same_number`]); returns the archive.
fn assert_npz_matches(body: &[u8], answer: &Value) -> Npz {
    let npz = read_npz(body);
    assert!(!npz.arrays.is_empty(), "no <f8 member");
    for (name, array) in &npz.arrays {
        let segs: Vec<&str> = name.split('.').collect();
        let mut want = Vec::new();
        expected(answer, &segs, array.shape(), &mut want);
        let got: Vec<f64> = array.to_vec();
        assert_eq!(got.len(), want.len(), "{name}");
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!(same_number(*g, *w), "{name}[{k}]: {g} != {w}");
        }
    }
    npz
}

async fn json_and_multipart(
    app: &TestApp,
    path: &str,
    json_body: &Value,
    parts: &[Part],
) -> (Value, Value) {
    let a = app.post_json(path, json_body).await;
    assert_eq!(a.status, 200, "{}", a.short());
    let b = app.post_multipart(path, parts, None).await;
    assert_eq!(b.status, 200, "{}", b.short());
    assert_eq!(b.header("content-type"), Some("application/json"));
    (a.json(), b.json())
}

#[tokio::test]
async fn distances_from_npy_parts_of_every_dtype_order_and_version_equal_the_json_answer() {
    let app = spawn_app().await;
    let mut r = rng(1501);
    let n = 64;
    let qa = dyadics(&mut r, n * 4);
    let vb = dyadics(&mut r, n * 3);
    let json_body = json!({
        "a": {"quaternions": qa.chunks(4).collect::<Vec<_>>(), "scalar_last": true},
        "b": {"rotation_vectors": vb.chunks(3).collect::<Vec<_>>()},
        "metrics": "all", "euler_sequence": "ZYX", "summary": true
    });
    let request = json!({"a": {"scalar_last": true}, "metrics": "all", "euler_sequence": "ZYX", "summary": true});
    for (version, dtype, fortran) in [
        (Version::V1, Dtype::F8Le, false),
        (Version::V2, Dtype::F8Be, true),
        (Version::V3, Dtype::F4Le, false),
        (Version::V1, Dtype::F4Be, true),
    ] {
        let parts = [
            Part::request(&request),
            Part::npy(
                "a.quaternions",
                write_npy(version, dtype, fortran, &[n, 4], &qa).unwrap(),
            ),
            Part::npy(
                "b.rotation_vectors",
                write_npy(version, dtype, fortran, &[n, 3], &vb).unwrap(),
            ),
        ];
        let (from_json, from_npy) =
            json_and_multipart(&app, "/v1/distances", &json_body, &parts).await;
        assert_eq!(
            from_json, from_npy,
            "{version:?} {dtype:?} fortran={fortran}"
        );
    }
}

#[tokio::test]
async fn a_distances_npz_answer_holds_the_json_answer_bit_for_bit() {
    let app = spawn_app().await;
    let mut r = rng(1502);
    let n = 300;
    let (qa, qb) = (dyadics(&mut r, n * 4), dyadics(&mut r, n * 4));
    let request =
        json!({"metrics": ["geodesic", "phi3", "frobenius"], "summary": true, "degrees": true});
    let parts = [
        Part::request(&request),
        Part::npy("a.quaternions", npy(&[n, 4], &qa)),
        Part::npy("b.quaternions", npy(&[n, 4], &qb)),
    ];
    let json_answer = app
        .post_multipart("/v1/distances", &parts, None)
        .await
        .json();
    let resp = app.post_multipart("/v1/distances", &parts, Some(NPZ)).await;
    assert_eq!(resp.status, 200, "{}", resp.short());
    assert_eq!(resp.header("content-type"), Some(NPZ));
    let npz = assert_npz_matches(&resp.body, &json_answer);
    let names: Vec<&String> = json_answer["distances"]
        .as_object()
        .unwrap()
        .keys()
        .collect();
    assert_eq!(names.len(), 3);
    for m in names {
        assert_eq!(npz.arrays[&format!("distances.{m}")].shape(), [n], "{m}");
    }
    assert_eq!(npz.response["count"], n);
    assert_eq!(npz.response["summary"], json_answer["summary"]);
    // A JSON request may ask for NPZ too.
    let json_body = json!({
        "a": {"quaternions": qa.chunks(4).collect::<Vec<_>>()},
        "b": {"quaternions": qb.chunks(4).collect::<Vec<_>>()},
        "metrics": ["geodesic", "phi3", "frobenius"], "summary": true, "degrees": true
    });
    let body = serde_json::to_vec(&json_body).unwrap();
    let resp = app
        .request(
            "POST",
            "/v1/distances",
            &[("Content-Type", "application/json"), ("Accept", NPZ)],
            &body,
        )
        .await;
    assert_eq!(resp.status, 200, "{}", resp.short());
    assert_npz_matches(&resp.body, &json_answer);
}

/// `p` problems of `n` points: random points and their images under a random rigid motion,
/// rounded to [`dyadic`] grids (so that the JSON twin is the same request).
fn fit_problems(seed: u64, p: usize, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut r = rng(seed);
    let round = |v: f64| (v * 1024.0).round() / 1024.0;
    let (mut src, mut dst) = (Vec::new(), Vec::new());
    for _ in 0..p {
        let rot = random_rotation(&mut r);
        for x in random_points(&mut r, n, 2.0) {
            let y = rot * x;
            src.extend([round(x.x), round(x.y), round(x.z)]);
            dst.extend([round(y.x + 0.5), round(y.y - 0.25), round(y.z + 1.0)]);
        }
    }
    (src, dst)
}

fn as_problems(src: &[f64], dst: &[f64], n: usize, fields: &Value) -> Value {
    let rows = |v: &[f64]| v.chunks(3).map(<[f64]>::to_vec).collect::<Vec<_>>();
    Value::Array(
        src.chunks(3 * n)
            .zip(dst.chunks(3 * n))
            .map(|(s, d)| {
                let mut o = fields.clone();
                o["source"] = json!(rows(s));
                o["target"] = json!(rows(d));
                o
            })
            .collect(),
    )
}

#[tokio::test]
async fn a_fit_batch_on_a_leading_axis_equals_its_json_list_and_its_npz_stacks_results() {
    let app = spawn_app().await;
    let (p, n) = (40, 10);
    let (src, dst) = fit_problems(1503, p, n);
    let fields = json!({"method": "quaternion", "noise_sigma": 0.01});
    let json_body = json!({"problems": as_problems(&src, &dst, n, &fields)});
    let parts = [
        Part::request(&json!({"problems": fields})),
        Part::npy("problems.source", npy(&[p, n, 3], &src)),
        Part::npy("problems.target", npy(&[p, n, 3], &dst)),
    ];
    let (from_json, from_npy) = json_and_multipart(&app, "/v1/fit", &json_body, &parts).await;
    assert_eq!(from_json, from_npy);
    let resp = app.post_multipart("/v1/fit", &parts, Some(NPZ)).await;
    assert_eq!(resp.status, 200, "{}", resp.short());
    let npz = assert_npz_matches(&resp.body, &from_json);
    assert_eq!(npz.arrays["results.rotation.matrix"].shape(), [p, 3, 3]);
    assert_eq!(npz.arrays["results.translation"].shape(), [p, 3]);
    assert_eq!(npz.descrs["results.rank"], "<i8");
    assert_eq!(npz.descrs["results.unique"], "|b1");
}

#[tokio::test]
async fn a_bad_problem_in_a_leading_axis_is_its_own_error_and_nan_in_the_npz() {
    let app = spawn_app().await;
    let (p, n) = (5, 6);
    let (mut src, dst) = fit_problems(1504, p, n);
    src[2 * n * 3 + 4 * 3 + 1] = f64::NAN; // problem 2, point 4, y
    let parts = [
        Part::npy("problems.source", npy(&[p, n, 3], &src)),
        Part::npy("problems.target", npy(&[p, n, 3], &dst)),
    ];
    let resp = app.post_multipart("/v1/fit", &parts, None).await;
    assert_eq!(resp.status, 200, "{}", resp.short());
    let answer = resp.json();
    let results = answer["results"].as_array().unwrap();
    assert_eq!(results.len(), p);
    let error = &results[2]["error"];
    assert_eq!(error["status"], 422, "{error}");
    assert!(
        error["errors"][0]["pointer"]
            .as_str()
            .unwrap()
            .starts_with("/problems/2/source/4"),
        "{error}"
    );
    for i in [0, 1, 3, 4] {
        assert!(results[i]["rotation"].is_object(), "{}", results[i]);
    }
    let resp = app.post_multipart("/v1/fit", &parts, Some(NPZ)).await;
    let npz = assert_npz_matches(&resp.body, &answer);
    let m: Vec<f64> = npz.arrays["results.rotation.matrix"].to_vec();
    assert!(m[18..27].iter().all(|v| v.is_nan()));
    assert!(m[..18].iter().chain(&m[27..]).all(|v| v.is_finite()));
    assert_eq!(
        npz.response["results"][2]["error"]["errors"],
        error["errors"]
    );
}

#[tokio::test]
async fn essential_matrices_covariance_frames_and_euler_conversions_read_from_npy_parts() {
    let app = spawn_app().await;
    let mut r = rng(1505);
    // Essential matrices G = [h]× R, P of them (P, 3, 3).
    let p = 12;
    let mut gs = Vec::new();
    for _ in 0..p {
        let rot = random_rotation(&mut r);
        let h = super::support::random_unit(&mut r);
        let hx = nalgebra::Matrix3::new(0.0, -h.z, h.y, h.z, 0.0, -h.x, -h.y, h.x, 0.0);
        let g = hx * rot;
        gs.extend((0..9).map(|k| (g[(k / 3, k % 3)] * 1024.0).round() / 1024.0));
    }
    let rows3 = |m: &[f64]| json!([[m[0], m[1], m[2]], [m[3], m[4], m[5]], [m[6], m[7], m[8]]]);
    let json_body = json!({"matrices": gs.chunks(9).map(rows3).collect::<Vec<_>>()});
    let parts = [Part::npy("matrices", npy(&[p, 3, 3], &gs))];
    let (a, b) = json_and_multipart(&app, "/v1/essential/decompose", &json_body, &parts).await;
    assert_eq!(a, b);
    let resp = app
        .post_multipart("/v1/essential/decompose", &parts, Some(NPZ))
        .await;
    assert_eq!(resp.status, 200, "{}", resp.short());
    assert_npz_matches(&resp.body, &a);

    // Covariance frames: vectors (P, 3, 3), covariances (P, 3, 3, 3).
    let mut vectors = Vec::new();
    let mut covs = Vec::new();
    for _ in 0..p {
        let rot = random_rotation(&mut r);
        for i in 0..3 {
            let e = rot.column(i) * 1024.0;
            vectors.extend([
                e.x.round() / 1024.0,
                e.y.round() / 1024.0,
                e.z.round() / 1024.0,
            ]);
            let s = f64::from(i as u8 + 1) / 1024.0;
            covs.extend([s, 0.0, 0.0, 0.0, s, 0.0, 0.0, 0.0, s]);
        }
    }
    let frames: Vec<Value> = vectors
        .chunks(9)
        .zip(covs.chunks(27))
        .map(|(v, c)| {
            json!({
                "vectors": v.chunks(3).collect::<Vec<_>>(),
                "covariances": c.chunks(9).map(rows3).collect::<Vec<_>>()
            })
        })
        .collect();
    let json_body = json!({"frames": frames, "degrees": true});
    let parts = [
        Part::request(&json!({"degrees": true})),
        Part::npy("frames.vectors", npy(&[p, 3, 3], &vectors)),
        Part::npy("frames.covariances", npy(&[p, 3, 3, 3], &covs)),
    ];
    let (a, b) = json_and_multipart(&app, "/v1/covariance", &json_body, &parts).await;
    assert_eq!(a, b);

    // Euler angles with their sequence in the request part.
    let angles = dyadics(&mut r, 3 * p);
    let json_body =
        json!({"rotations": {"euler": angles.chunks(3).collect::<Vec<_>>(), "sequence": "ZXZ"}});
    let parts = [
        Part::request(&json!({"rotations": {"sequence": "ZXZ"}})),
        Part::npy("rotations.euler", npy(&[p, 3], &angles)),
    ];
    let (a, b) = json_and_multipart(&app, "/v1/rotations/convert", &json_body, &parts).await;
    assert_eq!(a, b);
}

#[tokio::test]
async fn the_iso_error_grid_answers_npz_on_request() {
    let app = spawn_app().await;
    let body = json!({"theta0": 40, "degrees": true, "deviation": {"steps": 7}, "difference": {"steps": 5}});
    let json_answer = app.post_json("/v1/iso-error", &body).await;
    assert_eq!(json_answer.status, 200, "{}", json_answer.short());
    let resp = app
        .post_multipart("/v1/iso-error", &[Part::request(&body)], Some(NPZ))
        .await;
    assert_eq!(resp.status, 200, "{}", resp.short());
    assert_eq!(resp.header("content-type"), Some(NPZ));
    assert_npz_matches(&resp.body, &json_answer.json());
}

fn identity_pair_request() -> Part {
    Part::request(&json!({"b": {"quaternions": [[1, 0, 0, 0]]}}))
}

#[tokio::test]
async fn each_bad_part_is_a_422_naming_the_part_or_its_element() {
    let app = spawn_app().await;
    let good = npy(
        &[3, 4],
        &[1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.5, 0.5, 0.5, 0.5],
    );
    let post = |parts: Vec<Part>| {
        let app = &app;
        async move { app.post_multipart("/v1/distances", &parts, None).await }
    };
    // An unknown part name.
    let resp = post(vec![
        identity_pair_request(),
        Part::npy("a.quaternion", good.clone()),
    ])
    .await;
    assert_problem(&resp, 422, "/a/quaternion");
    // A wrong dtype: numpy's own int64 file.
    let int64 = std::fs::read("tests/data/npy/refused_int64.npy").unwrap();
    let resp = post(vec![
        identity_pair_request(),
        Part::npy("a.quaternions", int64),
    ])
    .await;
    let v = assert_problem(&resp, 422, "/a/quaternions");
    assert!(
        v["errors"][0]["message"].as_str().unwrap().contains("<i8"),
        "{v}"
    );
    // A wrong shape.
    let resp = post(vec![
        identity_pair_request(),
        Part::npy("a.quaternions", npy(&[4, 3], &[1.0; 12])),
    ])
    .await;
    assert_problem(&resp, 422, "/a/quaternions");
    // A truncated file.
    let resp = post(vec![
        identity_pair_request(),
        Part::npy("a.quaternions", good[..good.len() - 5].to_vec()),
    ])
    .await;
    assert_problem(&resp, 422, "/a/quaternions");
    // A header that declares far more than the body holds: refused, never allocated.
    let mut huge = good.clone();
    let header = String::from_utf8_lossy(&huge[..128]).into_owned();
    let patched = header.replacen("(3, 4)", "(999999999999, 4)", 1);
    assert_ne!(header, patched);
    let start = patched.find('{').unwrap();
    let end = patched.find('}').unwrap() + 1;
    let dict = format!("{:<width$}", &patched[start..end], width = 128 - start - 1);
    huge.splice(start..127, dict.bytes());
    let resp = post(vec![
        identity_pair_request(),
        Part::npy("a.quaternions", huge),
    ])
    .await;
    assert_problem(&resp, 422, "/a/quaternions");
    // The same array given both ways.
    let resp = post(vec![
        Part::request(
            &json!({"a": {"quaternions": [[1, 0, 0, 0]]}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
        ),
        Part::npy("a.quaternions", good.clone()),
    ])
    .await;
    assert_problem(&resp, 422, "/a/quaternions");
    // NaN and infinity in a part: the element, as for JSON.
    for bad in [f64::NAN, f64::INFINITY] {
        let mut q = [1.0, 0.0, 0.0, 0.0].repeat(20);
        q[17 * 4 + 2] = bad;
        let resp = post(vec![
            identity_pair_request(),
            Part::npy("a.quaternions", npy(&[20, 4], &q)),
        ])
        .await;
        let v = problem_of(&resp, 422);
        let pointer = v["errors"][0]["pointer"].as_str().unwrap();
        assert!(pointer.starts_with("/a/quaternions/17"), "{v}");
    }
    // A zero quaternion in a part, as for JSON.
    let mut q = [1.0, 0.0, 0.0, 0.0].repeat(4);
    q[8..12].fill(0.0);
    let resp = post(vec![
        identity_pair_request(),
        Part::npy("a.quaternions", npy(&[4, 4], &q)),
    ])
    .await;
    assert_problem(&resp, 422, "/a/quaternions/2");
}

#[tokio::test]
async fn broken_multipart_framing_is_a_400_and_errors_stay_problem_json_under_npz() {
    let app = spawn_app().await;
    let (content_type, body) = super::helpers::multipart_body(&[identity_pair_request()]);
    let cut = &body[..body.len() - 10];
    let resp = app
        .request(
            "POST",
            "/v1/distances",
            &[("Content-Type", &content_type)],
            cut,
        )
        .await;
    let v = problem_of(&resp, 400);
    assert!(
        v["type"].as_str().unwrap().ends_with("malformed-multipart"),
        "{v}"
    );
    let resp = app
        .request(
            "POST",
            "/v1/distances",
            &[("Content-Type", "multipart/form-data")],
            &body,
        )
        .await;
    problem_of(&resp, 400);
    // A request part that is not JSON.
    let bad = Part {
        name: "request".into(),
        filename: None,
        content_type: "application/json",
        bytes: b"{\"a\": ".to_vec(),
    };
    let resp = app.post_multipart("/v1/distances", &[bad], None).await;
    problem_of(&resp, 400);
    // Errors are problem+json whatever Accept says, pointing where the JSON decoder points.
    let resp = app
        .post_multipart("/v1/distances", &[identity_pair_request()], Some(NPZ))
        .await;
    let v = assert_problem(&resp, 422, "");
    assert!(
        v["detail"].as_str().unwrap().contains("missing field `a`"),
        "{v}"
    );
}

#[tokio::test]
async fn mean_sets_on_a_leading_axis_equal_their_json_list() {
    let app = spawn_app().await;
    let mut r = rng(1506);
    let (p, n) = (30, 7);
    let q = dyadics(&mut r, p * n * 4);
    let w: Vec<f64> = (0..p * n)
        .map(|k| f64::from(u8::try_from(k % 5).unwrap() + 1))
        .collect();
    let sets: Vec<Value> = q
        .chunks(n * 4)
        .zip(w.chunks(n))
        .map(|(q, w)| json!({"rotations": {"quaternions": q.chunks(4).collect::<Vec<_>>()}, "weights": w, "method": "geodesic"}))
        .collect();
    let json_body = json!({"problems": sets});
    let parts = [
        Part::request(&json!({"problems": {"method": "geodesic"}})),
        Part::npy("problems.rotations.quaternions", npy(&[p, n, 4], &q)),
        Part::npy("problems.weights", npy(&[p, n], &w)),
    ];
    let (a, b) = json_and_multipart(&app, "/v1/rotations/mean", &json_body, &parts).await;
    assert_eq!(a, b);
    assert_eq!(a["results"].as_array().unwrap().len(), p);
    let resp = app
        .post_multipart("/v1/rotations/mean", &parts, Some(NPZ))
        .await;
    assert_eq!(resp.status, 200, "{}", resp.short());
    let npz = assert_npz_matches(&resp.body, &a);
    assert_eq!(npz.arrays["results.mean.matrix"].shape(), [p, 3, 3]);
}

//! `POST /v1/trajectories/ape` and `/rpe` through HTTP: evo 1.38.1's values for every option of
//! tests/data/trajectory_evo.json (made by scripts/gen_trajectory_reference.py), invariants over
//! seeded random trajectories, the orientation weight on fr1/xyz, the errors of bad files and
//! options with their pointers, and the SVG figure.
//!
//! The TUM cases read the TUM RGB-D files copied into tests/data/tum (CC BY 4.0, see
//! tests/data/README.md): every case runs.

use crate::helpers::{TestApp, TestResponse, assert_problem, f64s, spawn_app};
use crate::support::{random_quaternion, random_vector, rng};
use nalgebra::{UnitQuaternion, Vector3};
use rand::Rng;
use serde_json::{Value, json};
use std::path::PathBuf;
use std::sync::OnceLock;

/// Relative agreement with evo: the issue's bound (the geometry agrees to ~1e-13; JSON carries
/// the shortest round-trip decimal of every double, so HTTP adds nothing).
const EVO_RTOL: f64 = 1e-9;
/// Absolute floor, for values that are round-off of zero on evo's side (the first pose after
/// origin alignment, ~1e-16); as tests/trajectory_geometry.rs.
const EVO_ATOL: f64 = 1e-13;

/// The relations of the JSON and the names this test asks for them: (evo key, request name,
/// whether the request runs in degrees). Angles are asked in radians for even cases and in
/// degrees for odd ones, so both units are compared against evo.
const RELATIONS: [(&str, &str); 4] = [
    ("translation", "translation"),
    ("full", "full"),
    ("rotation_part", "frobenius"),
    ("angle", "geodesic"),
];

fn manifest() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn evo() -> &'static Value {
    static EVO: OnceLock<Value> = OnceLock::new();
    EVO.get_or_init(|| {
        let text = std::fs::read_to_string(manifest().join("tests/data/trajectory_evo.json"))
            .expect("tests/data/trajectory_evo.json");
        serde_json::from_str(&text).expect("the evo reference is JSON")
    })
}

/// The TUM RGB-D files of the repository (tests/data/tum, the JSON's `"shared": true` datasets).
fn tum_dir() -> PathBuf {
    manifest().join("tests/data/tum")
}

/// `{"format", "text"}` of a file of a dataset of the JSON.
fn file_of(dataset: &str, role: &str) -> Value {
    let d = &evo()["datasets"][dataset];
    let dir = if d["shared"].as_bool().unwrap() {
        tum_dir()
    } else {
        manifest().join("tests/data/trajectories")
    };
    let name = d[role].as_str().unwrap();
    let text = std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    json!({"format": d[&format!("{role}_format")], "text": text})
}

/// fr1/xyz as `{"format": "tum", "text"}` (reference, estimate).
fn fr1_xyz() -> (Value, Value) {
    (
        file_of("fr1_xyz", "reference"),
        file_of("fr1_xyz", "estimate"),
    )
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

async fn post(app: &TestApp, kind: &str, body: &Value) -> TestResponse {
    app.post_json(&format!("/v1/trajectories/{kind}"), body)
        .await
}

async fn post_ok(app: &TestApp, kind: &str, body: &Value) -> Value {
    let resp = post(app, kind, body).await;
    assert_eq!(resp.status, 200, "{}", resp.short());
    resp.json()
}

#[derive(Default)]
struct Agreement {
    failures: Vec<String>,
    compared: usize,
}

impl Agreement {
    fn check(&mut self, at: &str, ours: f64, theirs: f64) {
        self.compared += 1;
        if (ours - theirs).abs() > EVO_RTOL * theirs.abs() + EVO_ATOL {
            self.failures
                .push(format!("{at}: ours {ours:e}, evo {theirs:e}"));
        }
    }
}

/// The request of one evo case.
fn request_of(case: &Value, reference: &Value, estimate: &Value, degrees: bool) -> Value {
    let mut body = json!({
        "reference": reference,
        "estimate": estimate,
        "association": case["association"],
        "alignment": case["alignment"],
        "errors": RELATIONS.iter().map(|r| r.1).collect::<Vec<_>>(),
        "degrees": degrees,
    });
    if let Some(n) = case["align_poses"].as_u64() {
        body["align_poses"] = json!(n);
    }
    if case["kind"] == "rpe" {
        body["delta"] = case["delta"].clone();
        body["delta_unit"] = case["delta_unit"].clone();
        body["all_pairs"] = case["all_pairs"].clone();
        body["tolerance"] = case["tolerance"].clone();
    }
    body
}

/// Compares one HTTP answer with everything evo recorded for the case.
fn check_case(case: &Value, r: &Value, degrees: bool, agree: &mut Agreement) {
    let name = format!(
        "{} / {}{}",
        case["dataset"].as_str().unwrap(),
        case["name"].as_str().unwrap(),
        if degrees { " (degrees)" } else { "" }
    );
    for k in ["matched", "reference_poses", "estimate_poses"] {
        assert_eq!(r["association"][k], case[k], "{name}: {k}");
    }
    if case["kind"] == "ape" {
        assert_eq!(r["count"], case["matched"], "{name}: count");
        if let Some(stamps) = case["reference_stamps"].as_array() {
            let ours = f64s(&r["timestamps"]);
            assert_eq!(ours.len(), stamps.len(), "{name}: stamps");
            for (i, (a, b)) in ours.iter().zip(stamps).enumerate() {
                // serde_json without float_roundtrip reads decimals up to 1 ulp off.
                let b = f(b);
                assert!(
                    (a - b).abs() <= 2.0 * f64::EPSILON * b.abs(),
                    "{name}: stamp {i}: {a} vs {b}"
                );
            }
        }
    } else {
        let p = &case["pairs"];
        let pairs = r["pairs"].as_array().unwrap();
        assert_eq!(pairs.len() as u64, p["count"].as_u64().unwrap(), "{name}");
        assert_eq!(r["count"], p["count"], "{name}: count");
        if let Some(stamps) = r["timestamps"].as_array() {
            assert_eq!(stamps.len(), pairs.len(), "{name}: one stamp a pair");
        }
        let ij: Vec<(u64, u64)> = pairs
            .iter()
            .map(|v| (v[0].as_u64().unwrap(), v[1].as_u64().unwrap()))
            .collect();
        let head = p["head"].as_array().unwrap();
        for (k, h) in head.iter().enumerate() {
            assert_eq!(json!([ij[k].0, ij[k].1]), *h, "{name}: pair {k}");
        }
        let sum = |g: &dyn Fn(&(u64, u64)) -> u64| ij.iter().map(g).sum::<u64>();
        assert_eq!(sum(&|x| x.0), p["sum_i"].as_u64().unwrap(), "{name}: Σi");
        assert_eq!(sum(&|x| x.1), p["sum_j"].as_u64().unwrap(), "{name}: Σj");
        assert_eq!(
            sum(&|x| x.0 * x.1),
            p["sum_ij"].as_u64().unwrap(),
            "{name}: Σij"
        );
        if let Some(all) = p.get("all") {
            assert_eq!(r["pairs"], *all, "{name}: pairs");
        }
    }
    match (
        r["alignment"].as_object(),
        case["evo_alignment"].as_object(),
    ) {
        (None, None) => assert!(r["alignment"].is_null(), "{name}"),
        (Some(a), Some(e)) => {
            for i in 0..3 {
                for j in 0..3 {
                    agree.check(
                        &format!("{name}: R[{i}][{j}]"),
                        f(&a["rotation"]["matrix"][i][j]),
                        f(&e["rotation"][i][j]),
                    );
                }
                agree.check(
                    &format!("{name}: t[{i}]"),
                    f(&a["translation"][i]),
                    f(&e["translation"][i]),
                );
            }
            agree.check(&format!("{name}: scale"), f(&a["scale"]), f(&e["scale"]));
        }
        (a, e) => panic!("{name}: alignment {a:?} against evo's {e:?}"),
    }
    for (key, request_name) in RELATIONS {
        let key = match key {
            "angle" if degrees => "angle_deg",
            "angle" => "angle_rad",
            other => other,
        };
        let theirs = &case["relations"][key];
        for stat in ["rmse", "mean", "median", "std", "min", "max", "sse"] {
            agree.check(
                &format!("{name}: {request_name} {stat}"),
                f(&r["statistics"][request_name][stat]),
                f(&theirs["statistics"][stat]),
            );
        }
        let ours = f64s(&r["errors"][request_name]);
        assert_eq!(ours.len() as u64, r["count"].as_u64().unwrap(), "{name}");
        if let Some(values) = theirs["errors"].as_array() {
            assert_eq!(values.len(), ours.len(), "{name}: {request_name} length");
            for (i, (a, b)) in ours.iter().zip(values).enumerate() {
                agree.check(&format!("{name}: {request_name}[{i}]"), *a, f(b));
            }
        }
    }
}

async fn run_datasets(names: &[&str]) {
    let app = spawn_app().await;
    let mut agree = Agreement::default();
    let mut cases = 0;
    for dataset in names {
        let (reference, estimate) = (file_of(dataset, "reference"), file_of(dataset, "estimate"));
        for (k, case) in evo()["cases"].as_array().unwrap().iter().enumerate() {
            if case["dataset"] != *dataset {
                continue;
            }
            assert!(case.get("evo_error").is_none(), "evo failed on {case}");
            let degrees = k % 2 == 1;
            let body = request_of(case, &reference, &estimate, degrees);
            let r = post_ok(&app, case["kind"].as_str().unwrap(), &body).await;
            check_case(case, &r, degrees, &mut agree);
            cases += 1;
        }
    }
    eprintln!(
        "{cases} evo cases through HTTP, {} values compared",
        agree.compared
    );
    assert!(
        agree.failures.is_empty(),
        "{} values disagree with evo:\n{}",
        agree.failures.len(),
        agree
            .failures
            .iter()
            .take(30)
            .cloned()
            .collect::<Vec<_>>()
            .join("\n")
    );
}

#[tokio::test]
async fn the_synthetic_tum_kitti_and_euroc_files_give_evos_values_for_every_option() {
    run_datasets(&["synth_tum", "synth_kitti", "synth_euroc"]).await;
}

#[tokio::test]
async fn the_tum_files_give_evos_values_for_every_option() {
    run_datasets(&["fr1_xyz", "fr2_desk"]).await;
}

// ---------------------------------------------------------------------------------------------
// Invariants over seeded random trajectories, sent as arrays

/// A random walk of `n` poses with stamps 0.1 s apart.
fn random_walk(
    rng: &mut impl Rng,
    n: usize,
) -> (Vec<f64>, Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>) {
    let mut p = Vector3::zeros();
    let mut q = random_quaternion(rng);
    let (mut ps, mut qs) = (vec![], vec![]);
    for _ in 0..n {
        p += random_vector(rng, 0.2);
        q = UnitQuaternion::from_scaled_axis(random_vector(rng, 0.05)) * q;
        ps.push(p);
        qs.push(q);
    }
    ((0..n).map(|i| 0.1 * i as f64).collect(), ps, qs)
}

fn arrays(t: &[f64], p: &[Vector3<f64>], q: &[UnitQuaternion<f64>]) -> Value {
    json!({
        "timestamps": t,
        "positions": p.iter().map(|v| [v.x, v.y, v.z]).collect::<Vec<_>>(),
        "orientations": {"quaternions": q.iter().map(|q| [q.w, q.i, q.j, q.k]).collect::<Vec<_>>()},
    })
}

#[tokio::test]
async fn a_trajectory_moved_by_a_random_similarity_has_zero_ape_after_sim3_alignment() {
    let app = spawn_app().await;
    let mut rng = rng(16);
    for trial in 0..5 {
        let (t, p, q) = random_walk(&mut rng, 50 + 30 * trial);
        let g = random_quaternion(&mut rng);
        let shift = random_vector(&mut rng, 10.0);
        let s = rng.random_range(0.2..5.0);
        let moved: Vec<Vector3<f64>> = p.iter().map(|v| g * (s * v) + shift).collect();
        let turned: Vec<UnitQuaternion<f64>> = q.iter().map(|q| g * q).collect();
        let r = post_ok(
            &app,
            "ape",
            &json!({"reference": arrays(&t, &p, &q), "estimate": arrays(&t, &moved, &turned),
                "alignment": "sim3", "errors": ["translation", "geodesic", "full"]}),
        )
        .await;
        assert_eq!(r["count"], p.len());
        for name in ["translation", "geodesic", "full"] {
            let max = f(&r["statistics"][name]["max"]);
            assert!(max < 1e-9, "trial {trial}: {name} max {max}");
        }
        let scale = f(&r["alignment"]["scale"]);
        assert!(
            (scale * s - 1.0).abs() < 1e-9,
            "scale {scale} against 1/{s}"
        );
    }
}

#[tokio::test]
async fn rpe_does_not_change_under_a_global_rigid_motion_of_the_estimate() {
    let app = spawn_app().await;
    let mut rng = rng(61);
    for trial in 0..4 {
        let (t, p, q) = random_walk(&mut rng, 80);
        let (_, pe, qe) = random_walk(&mut rng, 80);
        // The estimate: the reference plus noise along its own path.
        let pe: Vec<Vector3<f64>> = p.iter().zip(&pe).map(|(a, b)| a + 0.05 * b).collect();
        let qe: Vec<UnitQuaternion<f64>> =
            q.iter().zip(&qe).map(|(a, b)| a * b.powf(0.1)).collect();
        let g = random_quaternion(&mut rng);
        let shift = random_vector(&mut rng, 5.0);
        let moved: Vec<Vector3<f64>> = pe.iter().map(|v| g * v + shift).collect();
        let turned: Vec<UnitQuaternion<f64>> = qe.iter().map(|q| g * q).collect();
        let unit = ["frames", "frames", "meters", "degrees"][trial];
        let delta = [1.0, 5.0, 1.0, 10.0][trial];
        let body = |est: Value| {
            json!({"reference": arrays(&t, &p, &q), "estimate": est,
                "errors": ["translation", "geodesic", "full"], "delta": delta,
                "delta_unit": unit, "all_pairs": trial >= 2, "tolerance": 0.2})
        };
        let a = post_ok(&app, "rpe", &body(arrays(&t, &pe, &qe))).await;
        let b = post_ok(&app, "rpe", &body(arrays(&t, &moved, &turned))).await;
        assert!(a["count"].as_u64().unwrap() > 0);
        assert_eq!(a["pairs"], b["pairs"], "trial {trial}");
        for name in ["translation", "geodesic", "full"] {
            let (x, y) = (f64s(&a["errors"][name]), f64s(&b["errors"][name]));
            for (u, v) in x.iter().zip(&y) {
                assert!(
                    (u - v).abs() <= 1e-9 * u.abs().max(1e-3),
                    "{name}: {u} vs {v}"
                );
            }
        }
    }
}

#[tokio::test]
async fn the_orientation_weight_lowers_the_aligned_rotation_error_on_fr1_xyz() {
    let (reference, estimate) = fr1_xyz();
    let app = spawn_app().await;
    let mut rmse = vec![];
    for (alignment, w) in [("none", 0.0), ("se3", 0.0), ("se3", 0.1), ("se3", 1.0)] {
        let r = post_ok(
            &app,
            "ape",
            &json!({"reference": reference, "estimate": estimate, "alignment": alignment,
                "orientation_weight": w, "errors": ["translation", "geodesic"], "degrees": true}),
        )
        .await;
        let angle = f(&r["statistics"]["geodesic"]["rmse"]);
        let translation = f(&r["statistics"]["translation"]["rmse"]);
        eprintln!(
            "fr1/xyz {alignment} w={w}: rotation rmse {angle:.4}°, translation rmse {translation:.4} m"
        );
        rmse.push(angle);
    }
    // se3 with w = 0 is evo's alignment: positions only, which leaves the rotation error
    // larger than no alignment at all; the orientation term brings it down, more with more w.
    assert!(rmse[1] > rmse[0], "{rmse:?}");
    assert!(rmse[2] < rmse[1] && rmse[3] < rmse[2], "{rmse:?}");
}

// ---------------------------------------------------------------------------------------------
// Errors

fn short_tum() -> Value {
    let text = "# t x y z qx qy qz qw\n0 0 0 0 0 0 0 1\n1 1 0 0 0 0 0 1\n2 1 1 0 0 0 0 1\n3 0 1 1 0 0 0 1\n";
    json!({"format": "tum", "text": text})
}

#[tokio::test]
async fn a_short_line_is_a_422_naming_its_line_and_the_text() {
    let app = spawn_app().await;
    let bad = "0 0 0 0 0 0 0 1\n1 1 0 0 0 0 0 1\n# comment\n2 1 1 0 0 0 1\n";
    for kind in ["ape", "rpe"] {
        let resp = post(
            &app,
            kind,
            &json!({"reference": short_tum(), "estimate": {"format": "tum", "text": bad}}),
        )
        .await;
        let p = assert_problem(&resp, 422, "/estimate/text");
        assert_eq!(
            p["errors"][0]["message"], "line 4: expected 8 numbers, found 7",
            "{p}"
        );
    }
    // Without a format, the first line's 7 columns are neither TUM nor KITTI.
    let resp = post(
        &app,
        "ape",
        &json!({"reference": {"text": "0 0 0 0 0 0 1\n"}, "estimate": short_tum()}),
    )
    .await;
    let p = assert_problem(&resp, 422, "/reference/text");
    assert!(
        p["errors"][0]["message"]
            .as_str()
            .unwrap()
            .starts_with("line 1: cannot tell the format"),
        "{p}"
    );
    // A field that is not a number, named by line and column.
    let resp = post(
        &app,
        "ape",
        &json!({"reference": short_tum(), "estimate": {"format": "tum", "text": "0 0 0 x 0 0 0 1\n"}}),
    )
    .await;
    let p = assert_problem(&resp, 422, "/estimate/text");
    assert_eq!(
        p["errors"][0]["message"],
        "line 1, column 4: not a number: \"x\""
    );
}

#[tokio::test]
async fn a_file_name_ending_in_csv_is_read_as_euroc() {
    let app = spawn_app().await;
    let csv = "#timestamp [ns],p_x,p_y,p_z,q_w,q_x,q_y,q_z\n0,0,0,0,1,0,0,0\n1000000000,1,0,0,1,0,0,0\n2000000000,1,1,0,1,0,0,0\n3000000000,0,1,1,1,0,0,0\n";
    let r = post_ok(
        &app,
        "ape",
        &json!({"reference": {"text": csv, "filename": "data.csv"}, "estimate": short_tum()}),
    )
    .await;
    assert_eq!(r["count"], 4);
    assert_eq!(f64s(&r["timestamps"]), vec![0.0, 1.0, 2.0, 3.0]);
    assert_eq!(f(&r["statistics"]["translation"]["max"]), 0.0);
}

#[tokio::test]
async fn no_association_match_is_a_422_at_the_association() {
    let app = spawn_app().await;
    let resp = post(
        &app,
        "ape",
        &json!({"reference": short_tum(), "estimate": short_tum(),
            "association": {"offset": 100.0}}),
    )
    .await;
    let p = assert_problem(&resp, 422, "/association");
    assert!(
        p["detail"]
            .as_str()
            .unwrap()
            .contains("no matching timestamps"),
        "{p}"
    );
    let resp = post(
        &app,
        "ape",
        &json!({"reference": short_tum(), "estimate": short_tum(),
            "association": {"max_difference": -1}}),
    )
    .await;
    assert_problem(&resp, 422, "/association/max_difference");
}

#[tokio::test]
async fn an_unknown_error_name_and_euler_without_a_sequence_are_422s_at_the_name() {
    let app = spawn_app().await;
    let both = |errors: Value| json!({"reference": short_tum(), "estimate": short_tum(), "errors": errors});
    let resp = post(&app, "ape", &both(json!(["translation", "angle_deg"]))).await;
    let p = assert_problem(&resp, 422, "/errors/1");
    assert!(p["detail"].as_str().unwrap().contains("angle_deg"), "{p}");
    let resp = post(&app, "rpe", &both(json!(["geodesic", "euler"]))).await;
    let p = assert_problem(&resp, 422, "/errors/1");
    assert!(
        p["detail"].as_str().unwrap().contains("euler_sequence"),
        "{p}"
    );
    let resp = post(&app, "ape", &both(json!([]))).await;
    assert_problem(&resp, 422, "/errors");
    // With the sequence the Euler metric is computed; a bad sequence is named.
    let mut body = both(json!(["euler", "phi6"]));
    body["euler_sequence"] = json!("ZYX");
    let r = post_ok(&app, "ape", &body).await;
    assert_eq!(f(&r["statistics"]["euler"]["max"]), 0.0);
    assert_eq!(f(&r["statistics"]["phi6"]["max"]), 0.0);
    body["euler_sequence"] = json!("ZZX");
    assert_problem(&post(&app, "ape", &body).await, 422, "/euler_sequence");
}

#[tokio::test]
async fn bad_trajectory_objects_are_422s_naming_the_element() {
    let app = spawn_app().await;
    let ok = short_tum();
    let cases = [
        (json!({"estimate": ok}), "/reference"),
        (
            json!({"reference": {"text": "0 0 0 0 0 0 0 1\n", "positions": [[0, 0, 0]]}, "estimate": ok}),
            "/reference/positions",
        ),
        (
            json!({"reference": {"positions": [[0, 0, 0]], "format": "tum"}, "estimate": ok}),
            "/reference/format",
        ),
        (
            json!({"reference": ok, "estimate": {"positions": [[0, 0, 0], [1, 0, 0]]}}),
            "/estimate/orientations",
        ),
        (
            json!({"reference": ok, "estimate": {"positions": [[0, 0, 0], [1, 0, 0]],
                "orientations": {"quaternions": [[1, 0, 0, 0], [0, 0, 0, 0]]}}}),
            "/estimate/orientations/quaternions/1",
        ),
        (
            json!({"reference": ok, "estimate": {"positions": [[0, 0, 0], [1, 0, 0]],
                "orientations": {"quaternions": [[1, 0, 0, 0]]}}}),
            "/estimate/orientations",
        ),
        (
            json!({"reference": ok, "estimate": {"timestamps": [0, 2, 1],
                "positions": [[0, 0, 0], [1, 0, 0], [1, 1, 0]],
                "orientations": {"rotation_vectors": [[0, 0, 0], [0, 0, 0.1], [0, 0, 0.2]]}}}),
            "/estimate/timestamps/2",
        ),
        (
            json!({"reference": ok, "estimate": {"format": "las", "text": ""}}),
            "/estimate/format",
        ),
        (
            json!({"reference": ok, "estimate": {"format": "tum", "text": "# nothing\n"}}),
            "/estimate/text",
        ),
        (
            json!({"reference": ok, "estimate": ok, "alignment": "sim4"}),
            "/alignment",
        ),
        (
            json!({"reference": ok, "estimate": ok, "align_poses": 0, "alignment": "se3"}),
            "/align_poses",
        ),
        (
            json!({"reference": ok, "estimate": ok, "orientation_weight": -1}),
            "/orientation_weight",
        ),
        (json!({"reference": ok, "estimate": ok, "unknown": 1}), ""),
    ];
    for (body, pointer) in cases {
        let resp = post(&app, "ape", &body).await;
        if pointer.is_empty() {
            assert_eq!(resp.status, 422, "{}", resp.short());
        } else {
            assert_problem(&resp, 422, pointer);
        }
    }
    // RPE's own options.
    for (extra, pointer) in [
        (json!({"delta": 0}), "/delta"),
        (json!({"delta": 1.5}), "/delta"),
        (json!({"delta": 200, "delta_unit": "degrees"}), "/delta"),
        (json!({"delta_unit": "seconds"}), "/delta_unit"),
        (
            json!({"delta": 1, "delta_unit": "meters", "tolerance": -1}),
            "/tolerance",
        ),
        (json!({"delta": 100}), "/delta"),
    ] {
        let mut body = json!({"reference": ok, "estimate": ok});
        for (k, v) in extra.as_object().unwrap() {
            body[k] = v.clone();
        }
        assert_problem(&post(&app, "rpe", &body).await, 422, pointer);
    }
}

#[tokio::test]
async fn malformed_or_odd_bodies_never_get_a_5xx() {
    let app = spawn_app().await;
    let bodies: [&[u8]; 8] = [
        b"",
        b"{",
        b"[]",
        b"null",
        br#"{"reference": 1, "estimate": "x"}"#,
        br#"{"reference": {"text": 5}, "estimate": {}}"#,
        br#"{"reference": {"positions": [[1e999, 0, 0]]}, "estimate": {}}"#,
        br#"{"reference": {"text": "0 0 0 0 0 0 0 0\n"}, "estimate": {"text": "\u0000"}}"#,
    ];
    for kind in ["ape", "rpe"] {
        for body in bodies {
            let resp = app
                .post_raw(&format!("/v1/trajectories/{kind}"), body)
                .await;
            assert!(
                (400..500).contains(&resp.status),
                "{}: {} → {}",
                String::from_utf8_lossy(body),
                resp.status,
                resp.short()
            );
        }
    }
    // A single pose: APE works (no alignment), se3 cannot be fitted, RPE finds no pair.
    let one = json!({"format": "tum", "text": "0 0 0 0 0 0 0 1\n"});
    let r = post_ok(&app, "ape", &json!({"reference": one, "estimate": one})).await;
    assert_eq!(r["count"], 1);
    let resp = post(
        &app,
        "ape",
        &json!({"reference": one, "estimate": one, "alignment": "se3"}),
    )
    .await;
    assert_problem(&resp, 422, "/alignment");
    let resp = post(&app, "rpe", &json!({"reference": one, "estimate": one})).await;
    assert_problem(&resp, 422, "/delta");
}

// ---------------------------------------------------------------------------------------------
// Shapes and the figure

#[tokio::test]
async fn the_answer_has_the_contracts_shape_with_the_requests_names() {
    let app = spawn_app().await;
    let est = json!({"format": "tum", "text": "0 0 0 0.1 0 0 0 1\n1 1 0 0 0 0 0.1 1\n2 1 1 0 0 0 0 1\n3 0 1 1 0 0 0 1\n"});
    let r = post_ok(
        &app,
        "ape",
        &json!({"reference": short_tum(), "estimate": est,
            "errors": ["phi6", "translation", "phi6"], "degrees": true}),
    )
    .await;
    let keys: Vec<&String> = r["errors"].as_object().unwrap().keys().collect();
    assert_eq!(keys.len(), 2);
    assert!(r["alignment"].is_null());
    assert_eq!(
        r["association"],
        json!({"matched": 4, "reference_poses": 4, "estimate_poses": 4})
    );
    assert_eq!(f64s(&r["errors"]["translation"]), vec![0.1, 0.0, 0.0, 0.0]);
    // Pose 1 of the estimate is turned by 2·atan(0.1) about z.
    let angle = f64s(&r["errors"]["phi6"])[1];
    assert!(
        (angle - 2.0 * 0.1f64.atan().to_degrees()).abs() < 1e-12,
        "{angle}"
    );
    let stats = r["statistics"]["translation"].as_object().unwrap();
    let mut names: Vec<&String> = stats.keys().collect();
    names.sort();
    assert_eq!(
        names,
        ["max", "mean", "median", "min", "rmse", "sse", "std"]
    );
    // RPE adds the pairs, its stamps are their first poses'. By frames, evo steps the first
    // pose by δ (0, 2, …) unless all pairs are asked.
    let body = json!({"reference": short_tum(), "estimate": short_tum(), "delta": 2});
    let r = post_ok(&app, "rpe", &body).await;
    assert_eq!(r["pairs"], json!([[0, 2]]));
    assert_eq!(r["count"], 1);
    let mut body = body;
    body["all_pairs"] = json!(true);
    let r = post_ok(&app, "rpe", &body).await;
    assert_eq!(r["pairs"], json!([[0, 2], [1, 3]]));
    assert_eq!(f64s(&r["timestamps"]), vec![0.0, 1.0]);
    assert_eq!(r["count"], 2);
}

#[tokio::test]
async fn the_svg_answer_plots_the_first_error_with_its_statistics_and_labelled_axes() {
    let app = spawn_app().await;
    let (reference, estimate) = fr1_xyz();
    for (kind, label) in [
        ("ape", "APE translation (m)"),
        ("rpe", "RPE translation (m)"),
    ] {
        let body = json!({"reference": reference, "estimate": estimate, "alignment": "se3",
            "errors": ["translation", "geodesic"]});
        let resp = app
            .request(
                "POST",
                &format!("/v1/trajectories/{kind}"),
                &[
                    ("Content-Type", "application/json"),
                    ("Accept", "image/svg+xml"),
                ],
                &serde_json::to_vec(&body).unwrap(),
            )
            .await;
        assert_eq!(resp.status, 200, "{}", resp.short());
        assert_eq!(resp.header("content-type"), Some("image/svg+xml"));
        assert_eq!(resp.header("vary"), Some("accept"));
        let svg = resp.text();
        assert!(
            svg.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\""),
            "{}",
            resp.short()
        );
        for needle in [
            label,
            ">t (s)</text>",
            "class=\"series\"",
            "class=\"rmse\"",
            "class=\"median\"",
            "class=\"mean\"",
            "class=\"std-band\"",
            ">rmse</text>",
            ">median</text>",
            ">mean</text>",
            ">std</text>",
            "alignment: se3",
        ] {
            assert!(svg.contains(needle), "{kind}: {needle} missing");
        }
    }
    // Degrees label the angle axis in degrees; errors stay problem+json.
    let body = json!({"reference": reference, "estimate": estimate, "errors": ["geodesic"], "degrees": true});
    let resp = app
        .request(
            "POST",
            "/v1/trajectories/ape",
            &[
                ("Content-Type", "application/json"),
                ("Accept", "image/svg+xml"),
            ],
            &serde_json::to_vec(&body).unwrap(),
        )
        .await;
    assert!(
        resp.text().contains("APE geodesic (deg)"),
        "{}",
        resp.short()
    );
    let resp = app
        .request(
            "POST",
            "/v1/trajectories/ape",
            &[
                ("Content-Type", "application/json"),
                ("Accept", "image/svg+xml"),
            ],
            br#"{"reference": {}}"#,
        )
        .await;
    assert_problem(&resp, 422, "/reference/positions");
}

/// The README walkthrough: the files as multipart parts `reference` and `estimate`, the options
/// in a `request` part, answered exactly as the same request with `{"format", "text"}`.
#[tokio::test]
async fn files_as_multipart_parts_give_the_json_answer_and_npz_on_request() {
    use crate::helpers::Part;
    let (reference, estimate) = fr1_xyz();
    let app = spawn_app().await;
    let options = json!({"alignment": "se3", "errors": ["translation", "geodesic"]});
    for kind in ["ape", "rpe"] {
        let mut body = options.clone();
        body["reference"] = reference.clone();
        body["estimate"] = estimate.clone();
        let from_json = post_ok(&app, kind, &body).await;
        let parts = [
            Part::file(
                "reference",
                "groundtruth.txt",
                reference["text"].as_str().unwrap(),
            ),
            Part::file(
                "estimate",
                "estimate.txt",
                estimate["text"].as_str().unwrap(),
            ),
            Part::request(&options),
        ];
        let path = format!("/v1/trajectories/{kind}");
        let resp = app.post_multipart(&path, &parts, None).await;
        assert_eq!(resp.status, 200, "{}", resp.short());
        assert_eq!(resp.json(), from_json, "{kind}");
        let resp = app
            .post_multipart(&path, &parts, Some("application/x-npz"))
            .await;
        assert_eq!(resp.status, 200, "{}", resp.short());
        assert_eq!(resp.header("content-type"), Some("application/x-npz"));
        assert!(resp.body.starts_with(b"PK"), "an NPZ archive");
    }
    // A bad line in a file part is named as in JSON.
    let bad = "0 0 0 0 0 0 0 1\n1 1 0 0 0 0 0 1\n2 1 1 0 0 0 1\n";
    let parts = [
        Part::file("reference", "gt.txt", reference["text"].as_str().unwrap()),
        Part::file("estimate", "est.txt", bad),
        Part::request(&json!({"reference": {"format": "tum"}, "estimate": {"format": "tum"}})),
    ];
    let resp = app
        .post_multipart("/v1/trajectories/ape", &parts, None)
        .await;
    let p = assert_problem(&resp, 422, "/estimate/text");
    assert_eq!(
        p["errors"][0]["message"],
        "line 3: expected 8 numbers, found 7"
    );
}

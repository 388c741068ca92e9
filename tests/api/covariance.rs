//! `POST /v1/covariance`: Kanatani's example (eqs 65–67), batches with a bad frame, and every
//! validation error with its status and pointer.

use crate::helpers::{assert_problem, f64s, spawn_app, spawn_app_with};
use crate::support::rows_of as matrix;
use serde_json::{Value, json};

/// Kanatani 1994 eq 67 as printed (3 decimals).
const EQ_67: [[f64; 3]; 3] = [
    [0.239, 0.320, -0.917],
    [-0.780, 0.626, 0.015],
    [0.578, 0.712, 0.399],
];
/// The discrepancies of m₁, m₂, m₃ from r₁, r₂, r₃ (degrees; the paper prints 1.35°, 1.25°,
/// 0.97°, the computed first one is 1.3565°).
const DISCREPANCIES_DEG: [f64; 3] = [1.36, 1.25, 0.97];
/// √tr V[R] in degrees (the paper prints 0.49°).
const RMS_ANGLE_DEG: f64 = 0.488;

/// A frame of tests/data/covariance.json by label, as `{"vectors", "covariances"}` (and
/// `"weights"` when the file gives them).
fn data_frame(label: &str) -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/covariance.json");
    let data: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let frame = data["frames"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["label"] == label)
        .unwrap_or_else(|| panic!("no frame {label}"))
        .clone();
    let mut out = json!({"vectors": frame["vectors"], "covariances": frame["covariances"]});
    if !frame["weights"].is_null() {
        out["weights"] = frame["weights"].clone();
    }
    out
}

fn kanatani() -> Value {
    data_frame("kanatani-1994-example")
}

fn with(mut body: Value, key: &str, value: Value) -> Value {
    body[key] = value;
    body
}

fn assert_close(got: &[f64], want: &[f64], tol: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}");
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g - w).abs() <= tol,
            "{what}: got {got:?}, want {want:?} ± {tol}"
        );
    }
}

/// Checks one result of Kanatani's example; `to_unit` converts its angles to degrees.
fn assert_kanatani_result(r: &Value, to_unit: f64) {
    let m = matrix(&r["rotation"]["matrix"]);
    for (row, want) in m.iter().zip(EQ_67) {
        assert_close(row, &want, 0.002, "R against eq 67");
    }
    let deg: Vec<f64> = f64s(&r["discrepancies"])
        .iter()
        .map(|d| d * to_unit)
        .collect();
    assert_close(&deg, &DISCREPANCIES_DEG, 0.01, "discrepancies (deg)");
    let rms = r["rms_angle"].as_f64().unwrap() * to_unit;
    assert!((rms - RMS_ANGLE_DEG).abs() <= 0.005, "rms angle {rms}°");
    let principal = r["principal_rms"].as_f64().unwrap() * to_unit;
    assert!(principal > 0.0 && principal <= rms);

    // The quaternion is canonical and is the matrix.
    let q = f64s(&r["rotation"]["quaternion"]);
    assert!(q[0] >= 0.0);
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    let from_q = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ];
    for (row, want) in m.iter().zip(from_q) {
        assert_close(row, &want, 1e-12, "quaternion against matrix");
    }
    let weights = f64s(&r["weights"]);
    assert!((weights.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    let axis = f64s(&r["principal_axis"]);
    assert!((axis.iter().map(|a| a * a).sum::<f64>() - 1.0).abs() < 1e-12);
}

#[tokio::test]
async fn kanatanis_example_gives_eq_67_and_the_papers_angles_in_radians() {
    let app = spawn_app().await;
    let resp = app.post_json("/v1/covariance", &kanatani()).await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    assert_eq!(resp.header("content-type"), Some("application/json"));
    let r = resp.json();
    assert_kanatani_result(&r, 180.0 / std::f64::consts::PI);
    let rms = r["rms_angle"].as_f64().unwrap();
    let trace: f64 = (0..3)
        .map(|i| r["covariance"][i][i].as_f64().unwrap())
        .sum();
    assert!((rms * rms - trace).abs() < 1e-15, "rms² = tr V[R] (rad²)");
}

#[tokio::test]
async fn with_degrees_the_angles_are_degrees_and_the_covariance_stays_in_rad2() {
    let app = spawn_app().await;
    let rad = app.post_json("/v1/covariance", &kanatani()).await.json();
    let resp = app
        .post_json("/v1/covariance", &with(kanatani(), "degrees", json!(true)))
        .await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    let deg = resp.json();
    assert_kanatani_result(&deg, 1.0);
    assert_eq!(deg["covariance"], rad["covariance"]);
    assert_eq!(deg["rotation"], rad["rotation"]);
    assert_eq!(deg["weights"], rad["weights"]);
    assert_eq!(deg["principal_axis"], rad["principal_axis"]);
    let ratio = deg["rms_angle"].as_f64().unwrap() / rad["rms_angle"].as_f64().unwrap();
    assert!((ratio - 180.0 / std::f64::consts::PI).abs() < 1e-12);
}

#[tokio::test]
async fn given_weights_are_normalised_and_used() {
    let app = spawn_app().await;
    let resp = app
        .post_json(
            "/v1/covariance",
            &with(kanatani(), "weights", json!([2.0, 3.0, 5.0])),
        )
        .await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    assert_close(
        &f64s(&resp.json()["weights"]),
        &[0.2, 0.3, 0.5],
        1e-15,
        "weights",
    );
}

#[tokio::test]
async fn a_batch_answers_in_order_and_a_bad_frame_does_not_lose_the_others() {
    let app = spawn_app().await;
    let mut indefinite = kanatani();
    indefinite["covariances"][1] = json!([[1e-5, 0, 0], [0, 1e-5, 0], [0, 0, -1e-6]]);
    let body = json!({"frames": [kanatani(), indefinite, data_frame("random-0")]});
    let resp = app.post_json("/v1/covariance", &body).await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    let results = resp.json()["results"].as_array().unwrap().clone();
    assert_eq!(results.len(), 3);

    assert_kanatani_result(&results[0], 180.0 / std::f64::consts::PI);
    let error = &results[1]["error"];
    assert_eq!(error["status"], 422);
    assert_eq!(error["errors"][0]["pointer"], "/frames/1/covariances/1");
    assert!(
        error["errors"][0]["message"]
            .as_str()
            .unwrap()
            .contains("positive semi-definite")
    );
    assert!(results[1].get("rotation").is_none());
    // The third frame's entry is exactly what the frame gets alone.
    let alone = app
        .post_json("/v1/covariance", &data_frame("random-0"))
        .await
        .json();
    assert_eq!(results[2], alone);
}

#[tokio::test]
async fn batch_entries_name_their_frame_for_every_kind_of_frame_error() {
    let app = spawn_app().await;
    let no_vectors = json!({"covariances": kanatani()["covariances"]});
    let two_vectors = with(kanatani(), "vectors", json!([[1, 0, 0], [0, 1, 0]]));
    let two_zero_weights = with(kanatani(), "weights", json!([0, 1, 0]));
    let body = json!({
        "frames": [no_vectors, two_vectors, kanatani(), two_zero_weights],
        "degrees": true
    });
    let resp = app.post_json("/v1/covariance", &body).await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    let results = resp.json()["results"].clone();
    let pointer = |i: usize| results[i]["error"]["errors"][0]["pointer"].clone();
    assert_eq!(pointer(0), "/frames/0/vectors");
    assert_eq!(pointer(1), "/frames/1/vectors");
    assert_kanatani_result(&results[2], 1.0);
    assert_eq!(pointer(3), "/frames/3/weights/2");
}

#[tokio::test]
async fn each_invalid_single_frame_is_a_422_naming_the_element() {
    let app = spawn_app().await;
    let k = kanatani;
    let mut asymmetric = k();
    asymmetric["covariances"][0][1][2] = json!(7e-5);
    let mut indefinite = k();
    indefinite["covariances"][1] = json!([[1e-5, 0, 0], [0, 1e-5, 0], [0, 0, -1e-6]]);
    let mut two_rows = k();
    two_rows["covariances"][1] = json!([[1, 0, 0], [0, 1, 0]]);
    let mut four_columns = k();
    four_columns["covariances"][2][0] = json!([1, 0, 0, 0]);
    let mut string_entry = k();
    string_entry["vectors"][0][1] = json!("-0.792");
    let mut bool_entry = k();
    bool_entry["covariances"][2][1][1] = json!(true);
    let mut zero_vector = k();
    zero_vector["vectors"][1] = json!([0, 0, 0]);
    let cases: Vec<(&str, Value, &str)> = vec![
        (
            "two vectors",
            with(k(), "vectors", json!([[1, 0, 0], [0, 1, 0]])),
            "/vectors",
        ),
        (
            "four vectors",
            with(
                k(),
                "vectors",
                json!([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]]),
            ),
            "/vectors",
        ),
        (
            "a vector of two numbers",
            with(k(), "vectors", json!([[1, 0], [0, 1, 0], [0, 0, 1]])),
            "/vectors/0",
        ),
        (
            "two covariances",
            with(
                k(),
                "covariances",
                json!([k()["covariances"][0], k()["covariances"][1]]),
            ),
            "/covariances",
        ),
        ("a 2×3 covariance", two_rows, "/covariances/1"),
        ("a 3×4 covariance", four_columns, "/covariances/2/0"),
        ("an asymmetric covariance", asymmetric, "/covariances/0/1/2"),
        ("an indefinite covariance", indefinite, "/covariances/1"),
        ("a zero vector", zero_vector, "/vectors/1"),
        (
            "a negative weight",
            with(k(), "weights", json!([1, 1, -0.5])),
            "/weights/2",
        ),
        (
            "two zero weights",
            with(k(), "weights", json!([0, 3, 0])),
            "/weights/2",
        ),
        (
            "all weights zero",
            with(k(), "weights", json!([0, 0, 0])),
            "/weights",
        ),
        (
            "two weights",
            with(k(), "weights", json!([1, 1])),
            "/weights",
        ),
        (
            "a string where a number belongs",
            string_entry,
            "/vectors/0/1",
        ),
        (
            "a boolean where a number belongs",
            bool_entry,
            "/covariances/2/1/1",
        ),
        (
            "a null weight",
            with(k(), "weights", json!([null, 1, 1])),
            "/weights/0",
        ),
        (
            "missing covariances",
            json!({"vectors": k()["vectors"]}),
            "/covariances",
        ),
        (
            "missing vectors",
            json!({"covariances": k()["covariances"], "degrees": true}),
            "/vectors",
        ),
        ("neither a frame nor frames", json!({"degrees": true}), ""),
        (
            "a frame and frames",
            with(k(), "frames", json!([k()])),
            "/vectors",
        ),
        ("an empty batch", json!({"frames": []}), "/frames"),
    ];
    for (what, body, pointer) in cases {
        let resp = app.post_json("/v1/covariance", &body).await;
        eprintln!("{what}");
        assert_problem(&resp, 422, pointer);
    }
    // A frame of the wrong JSON shape (a string where a number belongs, a number out of range)
    // spoils only itself: the other frames of the batch are answered.
    let mut huge = kanatani();
    huge["covariances"][2][1][1] = json!(12345.5);
    let body = format!(
        r#"{{"frames": [{}, {}, {}]}}"#,
        kanatani(),
        string_entry_frame(),
        huge.to_string().replace("12345.5", "1e999")
    );
    let resp = app.post_raw("/v1/covariance", body.as_bytes()).await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    let results = resp.json()["results"].as_array().unwrap().clone();
    assert_eq!(results.len(), 3);
    assert!(results[0]["rotation"].is_object(), "{}", results[0]);
    let e = &results[1]["error"];
    assert_eq!(e["status"], 422);
    assert_eq!(e["errors"][0]["pointer"], "/frames/1/vectors/0/1");
    let e = &results[2]["error"];
    assert_eq!(e["status"], 422, "{}", results[2]);
    assert_eq!(
        e["errors"][0]["pointer"], "/frames/2/covariances/2/1/1",
        "{e}"
    );
    // An unknown field is named by its pointer.
    let resp = app
        .post_json("/v1/covariance", &with(k(), "weight", json!([1, 1, 1])))
        .await;
    assert_problem(&resp, 422, "/weight");
}

fn string_entry_frame() -> Value {
    let mut f = kanatani();
    f["vectors"][0][1] = json!("x");
    f
}

#[tokio::test]
async fn more_frames_than_max_items_is_a_422() {
    let app = spawn_app_with(|c| c.max_items = 2).await;
    let body = json!({"frames": [kanatani(), kanatani(), kanatani()]});
    let resp = app.post_json("/v1/covariance", &body).await;
    assert_problem(&resp, 422, "/frames");
    let body = json!({"frames": [kanatani(), kanatani()]});
    assert_eq!(app.post_json("/v1/covariance", &body).await.status, 200);
}

#[tokio::test]
async fn a_large_batch_is_computed_in_parallel_with_the_same_results() {
    // Above the parallel threshold (16 Ki frames) and the blocking threshold of the body.
    let app = spawn_app().await;
    let n = 16 * 1024 + 3;
    let mut frames: Vec<Value> = (0..n)
        .map(|i| {
            if i % 2 == 0 {
                kanatani()
            } else {
                data_frame("random-1")
            }
        })
        .collect();
    frames[n - 2] = with(kanatani(), "weights", json!([1, -1, 1]));
    let resp = app
        .post_json("/v1/covariance", &json!({"frames": frames}))
        .await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    let results = resp.json()["results"].as_array().unwrap().clone();
    assert_eq!(results.len(), n);
    let first = app.post_json("/v1/covariance", &kanatani()).await.json();
    let second = app
        .post_json("/v1/covariance", &data_frame("random-1"))
        .await
        .json();
    for (i, r) in results.iter().enumerate() {
        if i == n - 2 {
            assert_eq!(
                r["error"]["errors"][0]["pointer"],
                format!("/frames/{i}/weights/1")
            );
        } else if i % 2 == 0 {
            assert_eq!(*r, first, "frame {i}");
        } else {
            assert_eq!(*r, second, "frame {i}");
        }
    }
}

#[tokio::test]
async fn the_data_files_random_frames_match_their_reference_values() {
    let app = spawn_app().await;
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/covariance.json");
    let data: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    for frame in data["frames"].as_array().unwrap() {
        let label = frame["label"].as_str().unwrap();
        let r = app
            .post_json("/v1/covariance", &data_frame(label))
            .await
            .json();
        let e = &frame["expected"];
        for (got, want) in matrix(&r["rotation"]["matrix"])
            .iter()
            .zip(matrix(&e["rotation"]))
        {
            assert_close(got, &want, 1e-12, label);
        }
        for (got, want) in matrix(&r["covariance"])
            .iter()
            .zip(matrix(&e["covariance"]))
        {
            let scale = e["rms_angle"].as_f64().unwrap().powi(2);
            assert_close(got, &want, 1e-10 * scale, label);
        }
        assert_close(&f64s(&r["weights"]), &f64s(&e["weights"]), 1e-14, label);
        assert_close(
            &f64s(&r["discrepancies"]),
            &f64s(&e["discrepancies"]),
            1e-12,
            label,
        );
        let rel = (r["rms_angle"].as_f64().unwrap() / e["rms_angle"].as_f64().unwrap() - 1.0).abs();
        assert!(rel < 1e-10, "{label}: rms angle");
    }
}

//! `POST /v1/iso-error`: the JSON grid and its contours, the SVG plot, content negotiation and
//! the bounds of the request.

use crate::helpers::{TestApp, TestResponse, assert_problem, f64s, spawn_app};
use crate::support::rows_of as rows;
use serde_json::{Value, json};

/// The request of api.md (Huynh Fig. 2 for θ0 = 40°).
fn fig_2() -> Value {
    json!({"theta0": 40, "degrees": true,
        "deviation": {"min": 0, "max": 180, "steps": 181},
        "difference": {"min": -40, "max": 140, "steps": 181},
        "levels": [10, 20, 30, 40, 60, 80]})
}

async fn post_accepting(app: &TestApp, accept: Option<&str>, body: &Value) -> TestResponse {
    let mut headers = vec![("Content-Type", "application/json")];
    if let Some(a) = accept {
        headers.push(("Accept", a));
    }
    app.request(
        "POST",
        "/v1/iso-error",
        &headers,
        &serde_json::to_vec(body).unwrap(),
    )
    .await
}

/// Checks the two exact lines of Huynh §5.1 on a JSON answer: where θ1 = 0 (difference = −θ0)
/// the error is θ0 whatever the axes, and with the same axis (deviation 0) it is |θ1 − θ0|.
fn assert_exact_lines(r: &Value, theta0: f64, tol: f64) {
    let deviation = f64s(&r["deviation"]);
    let difference = f64s(&r["difference"]);
    let values = rows(&r["values"]);
    assert_eq!(values.len(), difference.len());
    assert!(values.iter().all(|row| row.len() == deviation.len()));
    let zero_row = difference
        .iter()
        .position(|d| (d + theta0).abs() < 1e-9)
        .expect("θ1 = 0 is on the grid");
    assert!(
        values[zero_row].iter().all(|v| (v - theta0).abs() <= tol),
        "{:?}",
        values[zero_row]
    );
    assert_eq!(deviation[0], 0.0);
    for (row, diff) in values.iter().zip(&difference) {
        assert!((row[0] - diff.abs()).abs() <= tol, "{} vs {diff}", row[0]);
    }
}

#[tokio::test]
async fn the_json_grid_has_one_row_per_difference_and_the_exact_lines_of_huynh() {
    let app = spawn_app().await;
    let resp = app.post_json("/v1/iso-error", &fig_2()).await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    assert_eq!(resp.header("content-type"), Some("application/json"));
    let r = resp.json();
    let deviation = f64s(&r["deviation"]);
    let difference = f64s(&r["difference"]);
    assert_eq!((deviation.len(), difference.len()), (181, 181));
    assert_eq!(rows(&r["values"]).len(), 181);
    // The axes read in the request's unit, without round-trip noise: 0, 1, …, 180.
    assert!(deviation.iter().enumerate().all(|(k, d)| *d == k as f64));
    assert!(
        difference
            .iter()
            .enumerate()
            .all(|(k, d)| *d == k as f64 - 40.0)
    );
    assert_exact_lines(&r, 40.0, 1e-9);
    // Φ6 ∈ [0°, 180°] everywhere.
    assert!(
        rows(&r["values"])
            .iter()
            .flatten()
            .all(|v| (0.0..=180.0 + 1e-9).contains(v))
    );

    assert_eq!(f64s(&r["levels"]), [10.0, 20.0, 30.0, 40.0, 60.0, 80.0]);
    let contours = r["contours"].as_array().unwrap();
    assert!(!contours.is_empty());
    for c in contours {
        assert!(f64s(&r["levels"]).contains(&c["level"].as_f64().unwrap()));
        assert!(c["closed"].is_boolean());
        for p in c["points"].as_array().unwrap() {
            let [x, y] = f64s(p)[..] else {
                panic!("a point is [deviation, difference]")
            };
            assert!(
                (-1e-9..=180.0 + 1e-9).contains(&x) && (-40.0 - 1e-9..=140.0 + 1e-9).contains(&y)
            );
        }
    }
    // Every level below the largest value of the grid has a line.
    for level in [10.0, 20.0, 30.0, 40.0, 60.0, 80.0] {
        assert!(
            contours.iter().any(|c| c["level"] == level),
            "level {level}"
        );
    }
}

#[tokio::test]
async fn defaults_span_the_deviation_and_theta1_from_0_to_180_degrees() {
    let app = spawn_app().await;
    let resp = app
        .post_json("/v1/iso-error", &json!({"theta0": 40, "degrees": true}))
        .await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    let r = resp.json();
    let deviation = f64s(&r["deviation"]);
    let difference = f64s(&r["difference"]);
    assert_eq!((deviation.len(), difference.len()), (181, 181));
    assert!((deviation[180] - 180.0).abs() < 1e-9);
    assert!((difference[0] + 40.0).abs() < 1e-9 && (difference[180] - 140.0).abs() < 1e-9);
    assert_exact_lines(&r, 40.0, 1e-9);
    // Default levels: round numbers of degrees strictly inside the range of the grid.
    let levels = f64s(&r["levels"]);
    assert!((3..=10).contains(&levels.len()), "{levels:?}");
    assert_eq!(levels, [20.0, 40.0, 60.0, 80.0, 100.0, 120.0, 140.0, 160.0]);
    assert!(!r["contours"].as_array().unwrap().is_empty());
}

#[tokio::test]
async fn radians_are_the_default_unit() {
    let app = spawn_app().await;
    let theta0 = 0.7;
    let body = json!({"theta0": theta0,
        "deviation": {"steps": 31}, "difference": {"steps": 41}, "levels": [0.2, 0.5]});
    let resp = app.post_json("/v1/iso-error", &body).await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    let r = resp.json();
    let deviation = f64s(&r["deviation"]);
    let difference = f64s(&r["difference"]);
    assert_eq!((deviation.len(), difference.len()), (31, 41));
    assert!((deviation[30] - std::f64::consts::PI).abs() < 1e-15);
    assert!((difference[0] + theta0).abs() < 1e-15);
    assert!((difference[40] - (std::f64::consts::PI - theta0)).abs() < 1e-15);
    assert_exact_lines(&r, theta0, 1e-14);
    assert_eq!(f64s(&r["levels"]), [0.2, 0.5]);
}

#[tokio::test]
async fn the_svg_plot_parses_and_has_one_contour_path_per_line() {
    let app = spawn_app().await;
    let json_answer = app.post_json("/v1/iso-error", &fig_2()).await.json();
    let lines = json_answer["contours"].as_array().unwrap().len();

    let resp = post_accepting(&app, Some("image/svg+xml"), &fig_2()).await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    assert_eq!(resp.header("content-type"), Some("image/svg+xml"));
    assert_eq!(resp.header("vary"), Some("accept"));
    let text = resp.text();
    let doc = roxmltree::Document::parse(&text).expect("well-formed XML");
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    assert_eq!(
        root.tag_name().namespace(),
        Some("http://www.w3.org/2000/svg")
    );
    let contour_paths = doc
        .descendants()
        .filter(|n| n.has_tag_name("path") && n.attribute("class") == Some("contour"))
        .count();
    assert_eq!(contour_paths, lines);
    assert!(
        doc.descendants()
            .any(|n| n.attribute("class") == Some("theta1-zero"))
    );

    // Without levels the plot is drawn at the default levels, as the JSON answer lists them.
    let bare = json!({"theta0": 40, "degrees": true});
    let json_default = app.post_json("/v1/iso-error", &bare).await.json();
    let svg = post_accepting(&app, Some("image/svg+xml"), &bare).await;
    assert_eq!(svg.status, 200);
    let text = svg.text();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let paths = doc
        .descendants()
        .filter(|n| n.has_tag_name("path") && n.attribute("class") == Some("contour"))
        .count();
    assert!(paths > 0);
    assert_eq!(paths, json_default["contours"].as_array().unwrap().len());
}

#[tokio::test]
async fn accept_chooses_json_or_svg_and_anything_else_is_a_406() {
    let app = spawn_app().await;
    let body = json!({"theta0": 40, "degrees": true, "deviation": {"steps": 10}, "difference": {"steps": 10}});
    for (accept, content_type) in [
        (None, "application/json"),
        (Some("*/*"), "application/json"),
        (Some("application/json"), "application/json"),
        (Some("application/*"), "application/json"),
        (Some("image/*"), "image/svg+xml"),
        (Some("text/html, image/svg+xml;q=0.9"), "image/svg+xml"),
        (
            Some("application/json;q=0.5, image/svg+xml"),
            "image/svg+xml",
        ),
        (Some("image/svg+xml, application/json"), "application/json"),
        (Some("*/*;q=0.1, image/svg+xml"), "image/svg+xml"),
        (Some("image/svg+xml;q=0, */*"), "application/json"),
    ] {
        let resp = post_accepting(&app, accept, &body).await;
        assert_eq!(resp.status, 200, "{accept:?}: {}", resp.text());
        assert_eq!(
            resp.header("content-type"),
            Some(content_type),
            "{accept:?}"
        );
    }
    for accept in [
        "text/html",
        "application/xml, text/*",
        "application/json;q=0",
    ] {
        let resp = post_accepting(&app, Some(accept), &body).await;
        assert_no_pointer_problem(&resp, 406);
    }
    let resp = post_accepting(&app, Some("text/html"), &body).await;
    let problem = resp.json();
    assert!(problem["errors"].as_array().unwrap().is_empty());
    assert!(
        problem["detail"]
            .as_str()
            .unwrap()
            .contains("image/svg+xml")
    );
}

/// `assert_problem` for problems without element errors (406).
fn assert_no_pointer_problem(resp: &TestResponse, status: u16) {
    assert_eq!(resp.status, status, "{}", resp.text());
    assert_eq!(
        resp.header("content-type"),
        Some("application/problem+json")
    );
}

#[tokio::test]
async fn each_invalid_request_is_a_422_naming_the_field() {
    let app = spawn_app().await;
    let cases: Vec<(&str, Value, &str)> = vec![
        ("missing theta0", json!({"degrees": true}), "/theta0"),
        ("null theta0", json!({"theta0": null}), "/theta0"),
        ("theta0 as a string", json!({"theta0": "40"}), "/theta0"),
        (
            "too many deviation steps",
            json!({"theta0": 40, "degrees": true, "deviation": {"steps": 1001}}),
            "/deviation/steps",
        ),
        (
            "one difference step",
            json!({"theta0": 40, "degrees": true, "difference": {"steps": 1}}),
            "/difference/steps",
        ),
        (
            "negative steps",
            json!({"theta0": 40, "deviation": {"steps": -3}}),
            "/deviation/steps",
        ),
        (
            "fractional steps",
            json!({"theta0": 40, "deviation": {"steps": 18.5}}),
            "/deviation/steps",
        ),
        (
            "a deviation past 180°",
            json!({"theta0": 40, "degrees": true, "deviation": {"max": 200}}),
            "/deviation/max",
        ),
        (
            "an empty difference range",
            json!({"theta0": 40, "degrees": true, "difference": {"min": 10, "max": 10}}),
            "/difference/max",
        ),
        (
            "too many levels",
            json!({"theta0": 40, "levels": vec![0.1; 101]}),
            "/levels",
        ),
        (
            "a boolean level",
            json!({"theta0": 40, "levels": [0.1, true]}),
            "/levels/1",
        ),
        (
            "an unknown axis field",
            json!({"theta0": 40, "deviation": {"step": 10}}),
            "/deviation/step",
        ),
    ];
    for (what, body, pointer) in cases {
        eprintln!("{what}");
        let resp = app.post_json("/v1/iso-error", &body).await;
        assert_problem(&resp, 422, pointer);
    }
    // Errors stay problem+json when the client asked for SVG.
    let resp = post_accepting(
        &app,
        Some("image/svg+xml"),
        &json!({"theta0": 40, "deviation": {"steps": 1001}}),
    )
    .await;
    let problem = assert_problem(&resp, 422, "/deviation/steps");
    assert_eq!(
        problem["errors"][0]["message"],
        "1001 samples is outside 2..=1000"
    );
    // A body that is not JSON.
    let resp = app.post_raw("/v1/iso-error", b"{\"theta0\": ").await;
    assert_no_pointer_problem(&resp, 400);
}

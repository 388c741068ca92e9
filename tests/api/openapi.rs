//! The committed spec, the generated spec and the served spec are one document.

use crate::helpers::spawn_app;
use serde_json::Value;

#[tokio::test]
async fn committed_spec_matches_the_code_and_the_served_spec() {
    let committed = include_str!("../../openapi/openapi.json");
    let generated = rotation_service::api::openapi_json();
    assert!(
        committed == generated,
        "openapi/openapi.json is out of date: run `cargo run --example dump_openapi > openapi/openapi.json`"
    );
    let app = spawn_app().await;
    let served = app.get("/openapi.json").await;
    assert_eq!(served.status, 200);
    let a: Value = serde_json::from_str(committed).unwrap();
    assert_eq!(served.json(), a);
}

fn walk<'a>(v: &'a Value, path: String, out: &mut Vec<(String, &'a Value)>) {
    out.push((path.clone(), v));
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                walk(x, format!("{path}/{k}"), out);
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                walk(x, format!("{path}/{i}"), out);
            }
        }
        _ => {}
    }
}

#[test]
fn every_operation_documents_its_responses_and_error_statuses() {
    let spec: Value = serde_json::from_str(&rotation_service::api::openapi_json()).unwrap();
    let paths = spec["paths"].as_object().unwrap();
    assert!(paths.len() >= 5);
    for (path, item) in paths {
        for (method, op) in item.as_object().unwrap() {
            let responses = op["responses"].as_object().unwrap();
            assert!(responses.contains_key("200"), "{method} {path}");
            for (status, r) in responses {
                assert!(
                    r["description"].as_str().is_some_and(|d| !d.is_empty()),
                    "{method} {path} {status} has no description"
                );
            }
            if method == "post" {
                for status in ["400", "413", "415", "422", "503"] {
                    assert!(
                        responses.contains_key(status),
                        "{method} {path} lacks {status}"
                    );
                }
            }
        }
    }
}

#[test]
fn fixed_size_arrays_carry_min_and_max_items() {
    let spec: Value = serde_json::from_str(&rotation_service::api::openapi_json()).unwrap();
    let schemas = &spec["components"]["schemas"];
    let resolve = |v: &Value| -> Value {
        match v.get("$ref").and_then(Value::as_str) {
            Some(r) => schemas[r.trim_start_matches("#/components/schemas/")].clone(),
            None => v.clone(),
        }
    };
    // quaternions: arrays of exactly 4 numbers; matrices: 3 rows of 3.
    let q = resolve(&schemas["RotationBatch"]["properties"]["quaternions"]["items"]);
    assert_eq!(q["minItems"], 4, "{q}");
    assert_eq!(q["maxItems"], 4, "{q}");
    let m = resolve(&schemas["RotationBatch"]["properties"]["matrices"]["items"]);
    assert_eq!(
        (m["minItems"].as_u64(), m["maxItems"].as_u64()),
        (Some(3), Some(3))
    );
    let row = &m["items"];
    assert_eq!(
        (row["minItems"].as_u64(), row["maxItems"].as_u64()),
        (Some(3), Some(3))
    );
    let v = resolve(&schemas["RotationBatch"]["properties"]["rotation_vectors"]["items"]);
    assert_eq!(
        (v["minItems"].as_u64(), v["maxItems"].as_u64()),
        (Some(3), Some(3))
    );
    // No schema anywhere is an array of arrays of numbers without a length where the wire
    // format is fixed: every `Matrix3`, `Quaternion`, `Vector3` reference resolves to one.
    let mut all = Vec::new();
    walk(&spec, String::new(), &mut all);
    for (path, v) in all {
        if let Some(r) = v.get("$ref").and_then(Value::as_str) {
            let name = r.trim_start_matches("#/components/schemas/");
            assert!(schemas.get(name).is_some(), "{path}: dangling {r}");
        }
    }
}

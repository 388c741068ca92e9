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

/// The schema `v` stands for, following a `$ref` into the components.
fn resolve<'a>(schemas: &'a Value, v: &'a Value) -> &'a Value {
    match v.get("$ref").and_then(Value::as_str) {
        Some(r) => &schemas[r.trim_start_matches("#/components/schemas/")],
        None => v,
    }
}

/// `(minItems, maxItems)` of an array schema at each level, outermost first, down to its
/// number items (following references); `None` where a level is not an array of numbers.
fn fixed_shape(schemas: &Value, v: &Value) -> Option<Vec<(Option<u64>, Option<u64>)>> {
    let v = resolve(schemas, v);
    if v["type"] == "number" {
        return Some(Vec::new());
    }
    if v["type"] != "array" {
        return None;
    }
    let mut inner = fixed_shape(schemas, &v["items"])?;
    inner.insert(0, (v["minItems"].as_u64(), v["maxItems"].as_u64()));
    Some(inner)
}

/// Wire fields whose value has a fixed shape, by property name: every property of that name,
/// anywhere in the spec (requests and answers), must be an array of exactly these lengths,
/// outermost first. A list of such values (`quaternions`, `matrices`, …) must have fixed items.
const FIXED: [(&str, &[u64]); 9] = [
    ("quaternion", &[4]),
    ("covariance", &[3, 3]),
    ("matrix", &[3, 3]),
    ("translation", &[3]),
    ("axis", &[3]),
    ("principal_axis", &[3]),
    ("singular_values", &[3]),
    ("discrepancies", &[3]),
    ("correlation", &[3, 3]),
];
const FIXED_ITEMS: [(&str, &[u64]); 8] = [
    ("vectors", &[3]),
    ("covariances", &[3, 3]),
    ("quaternions", &[4]),
    ("matrices", &[3, 3]),
    ("rotation_vectors", &[3]),
    ("axis_angles", &[4]),
    ("source", &[3]),
    ("target", &[3]),
];

#[test]
fn every_fixed_size_wire_value_has_its_exact_length_in_the_spec() {
    let spec: Value = serde_json::from_str(&rotation_service::api::openapi_json()).unwrap();
    let schemas = &spec["components"]["schemas"];
    let mut all = Vec::new();
    walk(&spec, String::new(), &mut all);
    let mut checked = 0;
    for (path, v) in &all {
        if let Some(r) = v.get("$ref").and_then(Value::as_str) {
            let name = r.trim_start_matches("#/components/schemas/");
            assert!(schemas.get(name).is_some(), "{path}: dangling {r}");
        }
        let Some(props) = v.get("properties").and_then(Value::as_object) else {
            continue;
        };
        for (name, prop) in props {
            // Optional fields are `oneOf: [null, T]` or plain T.
            let prop = prop["oneOf"]
                .as_array()
                .and_then(|alts| alts.iter().find(|a| a["type"] != "null"))
                .unwrap_or(prop);
            let want = |dims: &[u64]| dims.iter().map(|&d| (Some(d), Some(d))).collect::<Vec<_>>();
            // The fields named here that are not arrays (`translation: true` of a fit problem)
            // are not shapes.
            if resolve(schemas, prop)["type"] != "array" {
                continue;
            }
            if let Some((_, dims)) = FIXED.iter().find(|(n, _)| n == name) {
                let got = fixed_shape(schemas, prop);
                assert_eq!(got, Some(want(dims)), "{path}/properties/{name}: {prop}");
                checked += 1;
            }
            if let Some((_, dims)) = FIXED_ITEMS.iter().find(|(n, _)| n == name) {
                let items = &resolve(schemas, prop)["items"];
                let got = fixed_shape(schemas, items);
                assert_eq!(
                    got,
                    Some(want(dims)),
                    "{path}/properties/{name}/items: {prop}"
                );
                checked += 1;
            }
        }
    }
    // Every operation's fixed-size fields were seen (rotation batches, fit problems and results,
    // essential results, covariance results): not a vacuous pass.
    assert!(checked >= 20, "only {checked} fixed-size fields found");
}

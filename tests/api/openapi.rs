//! The committed spec, the generated spec and the served spec are one document, and the schema
//! says what the server does: "exactly one of", typed results, no default that a variant
//! rejects, security, the SVG operation and the binary-array bodies (issue 14).

use crate::helpers::spawn_app;
use rotation_service::api::openapi::{EULER_SEQUENCE_PATTERN, METRIC_NAMES};
use rotation_service::geometry::euler::EulerSequence;
use serde_json::{Value, json};

#[tokio::test]
async fn committed_spec_matches_the_code_and_the_served_spec_byte_for_byte() {
    let committed = include_str!("../../openapi/openapi.json");
    assert!(
        rotation_service::api::openapi_document().is_ok(),
        "{:?}",
        rotation_service::api::openapi_document().err()
    );
    let generated = rotation_service::api::openapi_json();
    assert!(
        committed == generated,
        "openapi/openapi.json is out of date: run `cargo run --example dump_openapi > openapi/openapi.json`"
    );
    let app = spawn_app().await;
    let served = app.get("/openapi.json").await;
    assert_eq!(served.status, 200);
    assert_eq!(served.header("content-type"), Some("application/json"));
    assert!(
        served.body == committed.as_bytes(),
        "the served spec differs from openapi/openapi.json ({} vs {} bytes)",
        served.body.len(),
        committed.len()
    );
    // Swagger UI still finds it.
    let docs = app.get("/docs/swagger-initializer.js").await;
    assert_eq!(docs.status, 200);
    assert!(docs.text().contains("/openapi.json"), "{}", docs.text());
}

fn spec() -> Value {
    serde_json::from_str(&rotation_service::api::openapi_json()).unwrap()
}

/// A JSON Schema 2020-12 evaluator for the keywords this spec uses (enough to check the
/// rules written into it; an assertion keyword it does not know fails the test).
struct Validator<'a> {
    schemas: &'a Value,
}

impl Validator<'_> {
    fn valid(&self, schema: &Value, v: &Value) -> bool {
        let Some(obj) = schema.as_object() else {
            return schema
                .as_bool()
                .unwrap_or_else(|| panic!("schema {schema}"));
        };
        obj.iter().all(|(k, s)| self.keyword(obj, k, s, v))
    }

    fn keyword(&self, obj: &serde_json::Map<String, Value>, k: &str, s: &Value, v: &Value) -> bool {
        let all = |xs: &Value| {
            xs.as_array()
                .unwrap()
                .iter()
                .map(|x| self.valid(x, v))
                .collect::<Vec<_>>()
        };
        match k {
            "$ref" => {
                let name = s
                    .as_str()
                    .unwrap()
                    .trim_start_matches("#/components/schemas/");
                let target = &self.schemas[name];
                assert!(!target.is_null(), "dangling {s}");
                self.valid(target, v)
            }
            "type" => {
                let types: Vec<&str> = match s {
                    Value::String(t) => vec![t.as_str()],
                    Value::Array(a) => a.iter().map(|t| t.as_str().unwrap()).collect(),
                    _ => panic!("type {s}"),
                };
                types.iter().any(|t| match *t {
                    "null" => v.is_null(),
                    "boolean" => v.is_boolean(),
                    "object" => v.is_object(),
                    "array" => v.is_array(),
                    "string" => v.is_string(),
                    "number" => v.is_number(),
                    "integer" => v.as_f64().is_some_and(|x| x.fract() == 0.0),
                    _ => panic!("type {t}"),
                })
            }
            "enum" => s.as_array().unwrap().contains(v),
            "const" => s == v,
            "not" => !self.valid(s, v),
            "allOf" => all(s).into_iter().all(|b| b),
            "anyOf" => all(s).into_iter().any(|b| b),
            "oneOf" => all(s).into_iter().filter(|b| *b).count() == 1,
            "properties" => v.as_object().is_none_or(|m| {
                m.iter()
                    .all(|(name, x)| s.get(name).is_none_or(|ps| self.valid(ps, x)))
            }),
            "additionalProperties" => v.as_object().is_none_or(|m| {
                let known = obj.get("properties");
                m.iter()
                    .filter(|(name, _)| known.is_none_or(|p| p.get(name.as_str()).is_none()))
                    .all(|(_, x)| self.valid(s, x))
            }),
            "required" => v.as_object().is_none_or(|m| {
                s.as_array()
                    .unwrap()
                    .iter()
                    .all(|r| m.contains_key(r.as_str().unwrap()))
            }),
            "dependentSchemas" => v.as_object().is_none_or(|m| {
                s.as_object()
                    .unwrap()
                    .iter()
                    .all(|(name, d)| !m.contains_key(name) || self.valid(d, v))
            }),
            "minProperties" => v
                .as_object()
                .is_none_or(|m| m.len() as u64 >= s.as_u64().unwrap()),
            "items" => v
                .as_array()
                .is_none_or(|a| a.iter().all(|x| self.valid(s, x))),
            "minItems" => v
                .as_array()
                .is_none_or(|a| a.len() as u64 >= s.as_u64().unwrap()),
            "maxItems" => v
                .as_array()
                .is_none_or(|a| a.len() as u64 <= s.as_u64().unwrap()),
            "minimum" => v.as_f64().is_none_or(|x| x >= s.as_f64().unwrap()),
            "pattern" => {
                assert_eq!(s, EULER_SEQUENCE_PATTERN, "no regex engine here for {s}");
                v.as_str()
                    .is_none_or(|x| euler_pattern_strings().contains(&x.to_owned()))
            }
            "description" | "example" | "examples" | "format" | "default" | "title"
            | "contentMediaType" | "propertyNames" => {
                // propertyNames: only `{"type": "string"}`, which every JSON key satisfies.
                if k == "propertyNames" {
                    assert_eq!(s, &json!({"type": "string"}));
                }
                true
            }
            other => panic!("the test validator does not know {other}"),
        }
    }

    fn component(&self, name: &str, v: &Value) -> bool {
        self.valid(&json!({"$ref": format!("#/components/schemas/{name}")}), v)
    }
}

/// The alternatives of the Euler sequence pattern `^(A|B|…)$`.
fn euler_pattern_strings() -> Vec<String> {
    let inner = EULER_SEQUENCE_PATTERN
        .strip_prefix("^(")
        .and_then(|p| p.strip_suffix(")$"))
        .expect("the pattern is an alternation of literals");
    inner.split('|').map(str::to_owned).collect()
}

#[test]
fn the_euler_sequence_pattern_matches_exactly_the_sequences_the_server_reads() {
    let letters = ['x', 'y', 'z', 'X', 'Y', 'Z', 'a', 'W', '1'];
    let listed = euler_pattern_strings();
    let mut accepted = 0;
    for a in letters {
        for b in letters {
            for c in letters {
                let s: String = [a, b, c].iter().collect();
                let server = s.parse::<EulerSequence>().is_ok();
                assert_eq!(listed.contains(&s), server, "{s}");
                accepted += usize::from(server);
            }
        }
    }
    assert_eq!(accepted, 24);
    assert_eq!(listed.len(), 24);
    for other in ["", "ZY", "ZYXZ", " ZYX"] {
        assert!(other.parse::<EulerSequence>().is_err() && !listed.contains(&other.to_owned()));
    }
}

const I: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

fn q1() -> Value {
    json!({"quaternions": [[1, 0, 0, 0]]})
}

/// Request bodies and whether the server answers them 200: the schema must say the same.
fn agreement_cases() -> Vec<(&'static str, &'static str, Value, bool)> {
    let pts = json!([[0, 0, 0], [1, 0, 0], [0, 2, 0], [0, 0, 3]]);
    let tgt = json!([[1, 2, 3], [1, 3, 3], [-1, 2, 3], [1, 2, 6]]);
    let g = json!([[0, 0, 0], [0, 0, -1], [0, 1, 0]]);
    let frame = json!({"vectors": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
        "covariances": [[[1e-4, 0, 0], [0, 1e-4, 0], [0, 0, 1e-4]],
                        [[1e-4, 0, 0], [0, 1e-4, 0], [0, 0, 1e-4]],
                        [[1e-4, 0, 0], [0, 1e-4, 0], [0, 0, 1e-4]]]});
    let d = |a: Value, extra: Value| {
        let mut r = json!({"a": a, "b": q1()});
        r.as_object_mut()
            .unwrap()
            .extend(extra.as_object().unwrap().clone());
        r
    };
    vec![
        (
            "/v1/distances",
            "DistancesRequest",
            d(q1(), json!({})),
            true,
        ),
        (
            "/v1/distances",
            "DistancesRequest",
            d(json!({}), json!({})),
            false,
        ),
        (
            "/v1/distances",
            "DistancesRequest",
            d(
                json!({"quaternions": [[1, 0, 0, 0]], "matrices": [I]}),
                json!({}),
            ),
            false,
        ),
        (
            "/v1/distances",
            "DistancesRequest",
            d(json!({"quaternions": null, "matrices": [I]}), json!({})),
            true,
        ),
        (
            "/v1/distances",
            "DistancesRequest",
            d(json!({"quaternions": [[1, 0, 0]]}), json!({})),
            false,
        ),
        (
            "/v1/distances",
            "DistancesRequest",
            d(json!({"quaternions": []}), json!({})),
            false,
        ),
        (
            "/v1/distances",
            "DistancesRequest",
            d(json!({"euler": [[0.1, 0.2, 0.3]]}), json!({})),
            false,
        ),
        (
            "/v1/distances",
            "DistancesRequest",
            d(
                json!({"euler": [[0.1, 0.2, 0.3]], "sequence": "ZYX"}),
                json!({}),
            ),
            true,
        ),
        (
            "/v1/distances",
            "DistancesRequest",
            d(
                json!({"euler": [[0.1, 0.2, 0.3]], "sequence": "ZZX"}),
                json!({}),
            ),
            false,
        ),
        // The server reads `sequence` only for Euler angles.
        (
            "/v1/distances",
            "DistancesRequest",
            d(
                json!({"quaternions": [[1, 0, 0, 0]], "sequence": "nonsense"}),
                json!({}),
            ),
            true,
        ),
        (
            "/v1/distances",
            "DistancesRequest",
            d(
                json!({"quaternions": [[1, 0, 0, 0]], "tolerance": 1e-3}),
                json!({}),
            ),
            false,
        ),
        (
            "/v1/distances",
            "DistancesRequest",
            d(json!({"matrices": [I], "tolerance": 1e-3}), json!({})),
            true,
        ),
        (
            "/v1/distances",
            "DistancesRequest",
            d(q1(), json!({"metrics": "all", "euler_sequence": "ZYX"})),
            true,
        ),
        (
            "/v1/distances",
            "DistancesRequest",
            d(q1(), json!({"metrics": ["phi3", "geodesic"]})),
            true,
        ),
        (
            "/v1/distances",
            "DistancesRequest",
            d(q1(), json!({"metrics": "phi7"})),
            false,
        ),
        (
            "/v1/distances",
            "DistancesRequest",
            d(q1(), json!({"metrics": []})),
            false,
        ),
        (
            "/v1/rotations/convert",
            "ConvertRequest",
            json!({"rotations": {}, "to": ["quaternion"]}),
            false,
        ),
        (
            "/v1/rotations/convert",
            "ConvertRequest",
            json!({"rotations": q1(), "to": ["quaternion"]}),
            true,
        ),
        (
            "/v1/fit",
            "FitRequest",
            json!({"source": pts, "target": tgt}),
            true,
        ),
        ("/v1/fit", "FitRequest", json!({"correlation": I}), true),
        (
            "/v1/fit",
            "FitRequest",
            json!({"correlation": I, "method": "polar", "degrees": true}),
            true,
        ),
        ("/v1/fit", "FitRequest", json!({}), false),
        ("/v1/fit", "FitRequest", json!({"source": pts}), false),
        ("/v1/fit", "FitRequest", json!({"target": tgt}), false),
        (
            "/v1/fit",
            "FitRequest",
            json!({"source": pts, "target": tgt, "correlation": I}),
            false,
        ),
        (
            "/v1/fit",
            "FitRequest",
            json!({"correlation": I, "translation": true}),
            false,
        ),
        (
            "/v1/fit",
            "FitRequest",
            json!({"correlation": I, "scale": false}),
            false,
        ),
        (
            "/v1/fit",
            "FitRequest",
            json!({"correlation": I, "weights": [1]}),
            false,
        ),
        (
            "/v1/fit",
            "FitRequest",
            json!({"correlation": I, "source": null, "translation": null}),
            true,
        ),
        (
            "/v1/fit",
            "FitRequest",
            json!({"source": pts, "target": tgt, "noise_sigma": 0.1}),
            true,
        ),
        (
            "/v1/fit",
            "FitRequest",
            json!({"source": pts, "target": tgt, "noise_sigma": 0.1,
            "covariances": [I, I, I, I]}),
            false,
        ),
        (
            "/v1/fit",
            "FitRequest",
            json!({"problems": [{"correlation": I}]}),
            true,
        ),
        ("/v1/fit", "FitRequest", json!({"problems": []}), false),
        (
            "/v1/essential/decompose",
            "EssentialRequest",
            json!({"matrix": g}),
            true,
        ),
        (
            "/v1/essential/decompose",
            "EssentialRequest",
            json!({"matrices": [g]}),
            true,
        ),
        (
            "/v1/essential/decompose",
            "EssentialRequest",
            json!({}),
            false,
        ),
        (
            "/v1/essential/decompose",
            "EssentialRequest",
            json!({"matrix": g, "matrices": [g]}),
            false,
        ),
        (
            "/v1/essential/decompose",
            "EssentialRequest",
            json!({"matrix": null, "matrices": [g]}),
            true,
        ),
        ("/v1/covariance", "CovarianceRequest", frame.clone(), true),
        (
            "/v1/covariance",
            "CovarianceRequest",
            json!({"frames": [frame.clone()]}),
            true,
        ),
        ("/v1/covariance", "CovarianceRequest", json!({}), false),
        (
            "/v1/covariance",
            "CovarianceRequest",
            json!({"weights": [1, 1, 1]}),
            false,
        ),
        (
            "/v1/covariance",
            "CovarianceRequest",
            json!({"vectors": frame["vectors"]}),
            false,
        ),
        (
            "/v1/covariance",
            "CovarianceRequest",
            json!({"frames": [frame.clone()], "vectors": frame["vectors"]}),
            false,
        ),
        (
            "/v1/covariance",
            "CovarianceRequest",
            json!({"frames": [frame.clone()], "weights": [1, 1, 1]}),
            false,
        ),
    ]
}

#[tokio::test]
async fn the_request_schemas_accept_exactly_what_the_server_answers() {
    let spec = spec();
    let v = Validator {
        schemas: &spec["components"]["schemas"],
    };
    let app = spawn_app().await;
    let cases = agreement_cases();
    assert!(cases.iter().filter(|c| !c.3).count() >= 20);
    for (path, schema, body, ok) in cases {
        let resp = app.post_json(path, &body).await;
        assert_eq!(resp.status == 200, ok, "{path} {body}: {}", resp.short());
        if !ok {
            assert_eq!(resp.status, 422, "{path} {body}: {}", resp.short());
        }
        assert_eq!(v.component(schema, &body), ok, "{schema} {body}");
        // The operation's request body names that schema.
        let named =
            &spec["paths"][path]["post"]["requestBody"]["content"]["application/json"]["schema"];
        assert_eq!(v.valid(named, &body), ok, "{path} {body}");
    }
}

#[tokio::test]
async fn answers_validate_against_closed_response_schemas_with_one_variant_each() {
    let spec = spec();
    let v = Validator {
        schemas: &spec["components"]["schemas"],
    };
    let app = spawn_app().await;
    let pts = json!([[0, 0, 0], [1, 0, 0], [0, 2, 0], [0, 0, 3]]);
    let cases = [
        (
            "/v1/fit",
            json!({"source": pts, "target": pts, "noise_sigma": 0.01}),
        ),
        (
            "/v1/fit",
            json!({"problems": [{"correlation": I}, {"source": pts, "target": pts, "weights": [0, 0, 0, 0]}]}),
        ),
        (
            "/v1/distances",
            json!({"a": q1(), "b": {"rotation_vectors": [[0, 0, 0.5], [0.1, 0, 0]]},
            "metrics": "all", "euler_sequence": "ZYX", "summary": true}),
        ),
        (
            "/v1/distances",
            json!({"a": q1(), "b": {"rotation_vectors": [[0, 0, 0.5], [0.1, 0, 0]]},
            "pairing": "cross", "metrics": ["phi1", "phi6"], "euler_sequence": "xyz", "summary": true}),
        ),
        (
            "/v1/essential/decompose",
            json!({"matrices": [[[0, 0, 0], [0, 0, -1], [0, 1, 0]], I]}),
        ),
        (
            "/v1/covariance",
            json!({"frames": [{"vectors": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
            "covariances": [I, I, I]}, {"vectors": [[1, 0, 0]], "covariances": [I]}]}),
        ),
    ];
    for (path, body) in cases {
        let resp = app.post_json(path, &body).await;
        assert_eq!(resp.status, 200, "{path} {body}: {}", resp.short());
        let answer = resp.json();
        let schema = &spec["paths"][path]["post"]["responses"]["200"]["content"]["application/json"]
            ["schema"];
        assert!(v.valid(schema, &answer), "{path}: {answer}");
        // Exactly one variant of each union matches: the answer, and each list entry.
        let union = if schema.get("$ref").is_some() {
            &spec["components"]["schemas"]
                [schema["$ref"].as_str().unwrap().rsplit('/').next().unwrap()]
        } else {
            schema
        };
        if let Some(alts) = union["oneOf"].as_array() {
            assert_eq!(
                alts.iter().filter(|a| v.valid(a, &answer)).count(),
                1,
                "{path}"
            );
        }
        // A stray key is outside the schema: the results are closed.
        let mut extra = answer.clone();
        extra["unexpected"] = json!(1);
        assert!(!v.valid(schema, &extra), "{path}");
    }
    // The bad item's entry is the one error-entry schema.
    let resp = app
        .post_json(
            "/v1/fit",
            &json!({"problems": [{"correlation": I}, {"correlation": [[1, 0], [0, 1]]}]}),
        )
        .await;
    let results = &resp.json()["results"];
    assert!(v.component("FitResult", &results[0]) && !v.component("ErrorEntry", &results[0]));
    assert!(
        v.component("ErrorEntry", &results[1]) && !v.component("FitResult", &results[1]),
        "{results}"
    );
    assert!(!v.component("ErrorEntry", &json!({})));
}

#[test]
fn distances_are_typed_per_metric_name_and_metrics_are_an_enum() {
    let spec = spec();
    let schemas = &spec["components"]["schemas"];
    let d = &schemas["DistancesResponse"]["properties"]["distances"];
    assert_eq!(d["additionalProperties"], false);
    let names: Vec<&str> = d["properties"]
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    let mut want = METRIC_NAMES.to_vec();
    want.sort_unstable();
    assert_eq!(names, want);
    for (name, p) in d["properties"].as_object().unwrap() {
        let alts = p["anyOf"].as_array().unwrap();
        assert_eq!(alts[0]["items"]["type"], "number", "{name}");
        assert_eq!(alts[1]["items"]["items"]["type"], "number", "{name}");
    }
    let metric = schemas["MetricName"]["enum"].as_array().unwrap();
    assert_eq!(metric.len(), 13);
    for m in rotation_service::geometry::distance::Metric::ALL {
        assert!(metric.contains(&json!(m.name())) && metric.contains(&json!(m.alias())));
    }
    assert!(metric.contains(&json!("all")));
}

#[test]
fn no_request_property_has_a_default_that_another_variant_rejects() {
    let spec = spec();
    let fit = &spec["components"]["schemas"]["FitProblem"]["properties"];
    for key in ["translation", "scale"] {
        assert!(fit[key].get("default").is_none(), "{key}: {}", fit[key]);
        assert!(
            fit[key]["description"]
                .as_str()
                .unwrap()
                .contains("default")
        );
    }
}

#[tokio::test]
async fn a_problem_with_every_schema_default_filled_in_is_still_answered() {
    // What a generated client sends: every property that has a default, in each variant.
    let spec = spec();
    let schemas = &spec["components"]["schemas"];
    let app = spawn_app().await;
    let pts = json!([[0, 0, 0], [1, 0, 0], [0, 2, 0], [0, 0, 3]]);
    let g = json!([[0, 0, 0], [0, 0, -1], [0, 1, 0]]);
    let variants = [
        ("/v1/fit", "FitProblem", json!({"correlation": I})),
        (
            "/v1/fit",
            "FitProblem",
            json!({"source": pts, "target": pts}),
        ),
        (
            "/v1/essential/decompose",
            "EssentialRequest",
            json!({"matrix": g}),
        ),
        (
            "/v1/essential/decompose",
            "EssentialRequest",
            json!({"matrices": [g]}),
        ),
        (
            "/v1/distances",
            "DistancesRequest",
            json!({"a": q1(), "b": q1()}),
        ),
        ("/v1/iso-error", "IsoErrorRequest", json!({"theta0": 0.5})),
    ];
    for (path, schema, mut body) in variants {
        for (k, p) in schemas[schema]["properties"].as_object().unwrap() {
            if let Some(d) = p.get("default") {
                body[k] = d.clone();
            }
        }
        let resp = app.post_json(path, &body).await;
        assert_eq!(resp.status, 200, "{path} {body}: {}", resp.short());
    }
}

#[test]
fn v1_operations_need_the_bearer_scheme_and_the_rest_are_public() {
    let spec = spec();
    assert_eq!(spec["security"], json!([{"bearer": []}]));
    let scheme = &spec["components"]["securitySchemes"]["bearer"];
    assert_eq!(
        (scheme["type"].as_str(), scheme["scheme"].as_str()),
        (Some("http"), Some("bearer"))
    );
    assert!(!spec["servers"].as_array().unwrap().is_empty());
    assert!(spec["info"]["contact"]["name"].is_string());
    assert!(spec["info"]["license"]["identifier"].is_string());
    let mut public = Vec::new();
    for (path, item) in spec["paths"].as_object().unwrap() {
        for (method, op) in item.as_object().unwrap() {
            if path.starts_with("/v1/") {
                assert!(
                    op.get("security").is_none(),
                    "{method} {path} overrides security"
                );
            } else {
                assert_eq!(op["security"], json!([]), "{method} {path}");
                public.push(path.as_str());
            }
        }
    }
    public.sort_unstable();
    assert_eq!(public, ["/healthz", "/metrics", "/openapi.json", "/readyz"]);
}

#[tokio::test]
async fn the_svg_operation_answers_only_svg_and_the_spec_says_so() {
    let spec = spec();
    let op = &spec["paths"]["/v1/iso-error/svg"]["post"];
    let content = op["responses"]["200"]["content"].as_object().unwrap();
    assert_eq!(content.keys().collect::<Vec<_>>(), ["image/svg+xml"]);
    let negotiated = spec["paths"]["/v1/iso-error"]["post"]["responses"]["200"]["content"]
        .as_object()
        .unwrap();
    assert!(
        negotiated.contains_key("application/json") && negotiated.contains_key("image/svg+xml")
    );
    let app = spawn_app().await;
    let body = serde_json::to_vec(&json!({"theta0": 40, "degrees": true})).unwrap();
    let svg = app
        .request(
            "POST",
            "/v1/iso-error/svg",
            &[("Content-Type", "application/json")],
            &body,
        )
        .await;
    assert_eq!(svg.status, 200, "{}", svg.short());
    assert_eq!(svg.header("content-type"), Some("image/svg+xml"));
    let text = svg.text();
    let doc = roxmltree::Document::parse(&text).unwrap();
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    // The same picture as the negotiated operation's.
    let negotiated = app
        .request(
            "POST",
            "/v1/iso-error",
            &[
                ("Content-Type", "application/json"),
                ("Accept", "image/svg+xml"),
            ],
            &body,
        )
        .await;
    assert_eq!(negotiated.body, svg.body);
    let json_only = app
        .request(
            "POST",
            "/v1/iso-error/svg",
            &[
                ("Content-Type", "application/json"),
                ("Accept", "application/json"),
            ],
            &body,
        )
        .await;
    let refused = crate::helpers::problem_of(&json_only, 406);
    assert!(
        refused["detail"]
            .as_str()
            .unwrap()
            .contains("image/svg+xml"),
        "{refused}"
    );
    let bad = app
        .request(
            "POST",
            "/v1/iso-error/svg",
            &[("Content-Type", "application/json")],
            b"{}",
        )
        .await;
    crate::helpers::assert_problem(&bad, 422, "/theta0");
}

#[test]
fn every_v1_post_documents_multipart_npy_parts_and_the_npz_answer() {
    let spec = spec();
    let mut seen = 0;
    for (path, item) in spec["paths"].as_object().unwrap() {
        let Some(op) = item.get("post") else { continue };
        let mp = &op["requestBody"]["content"]["multipart/form-data"];
        let props = mp["schema"]["properties"]
            .as_object()
            .unwrap_or_else(|| panic!("{path}"));
        assert_eq!(
            mp["encoding"]["request"]["contentType"], "application/json",
            "{path}"
        );
        assert!(props.len() >= 2, "{path}");
        for name in props.keys().filter(|k| *k != "request") {
            assert_eq!(
                mp["encoding"][name]["contentType"], "application/octet-stream",
                "{path} {name}"
            );
        }
        if op["responses"]["200"]["content"]
            .get("application/json")
            .is_some()
        {
            assert!(
                op["responses"]["200"]["content"]
                    .get("application/x-npz")
                    .is_some(),
                "{path}"
            );
        }
        seen += 1;
    }
    assert!(seen >= 7);
    let parts = |path: &str| -> Vec<String> {
        spec["paths"][path]["post"]["requestBody"]["content"]["multipart/form-data"]["schema"]["properties"]
            .as_object().unwrap().keys().cloned().collect()
    };
    let d = parts("/v1/distances");
    for p in ["a.quaternions", "b.matrices", "a.euler", "request"] {
        assert!(d.contains(&p.to_owned()), "{p}: {d:?}");
    }
    let f = parts("/v1/fit");
    for p in [
        "source",
        "target",
        "weights",
        "problems.source",
        "problems.weights",
        "correlation",
    ] {
        assert!(f.contains(&p.to_owned()), "{p}: {f:?}");
    }
    let c = parts("/v1/covariance");
    for p in [
        "vectors",
        "covariances",
        "frames.vectors",
        "frames.covariances",
    ] {
        assert!(c.contains(&p.to_owned()), "{p}: {c:?}");
    }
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
    let spec = spec();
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
    // essential results, covariance requests and results): not a vacuous pass. Each is counted
    // once: the answers' unions refer to their result schemas instead of inlining copies.
    assert!(checked >= 16, "only {checked} fixed-size fields found");
}

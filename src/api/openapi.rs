//! The served OpenAPI document: what utoipa derives from the handlers, completed with what the
//! derive attributes cannot say (issue 14), so that a generated client needs no hand-fixes.
//!
//! - "Exactly one of" (rotation batches, fit problems, essential and covariance requests) is
//!   written with `not` and `dependentSchemas` on the object schema itself, never as a top-level
//!   `oneOf` of `required` lists: generators keep such a schema a typed model (they ignore both
//!   keywords), while a validator still rejects `{}` and every mix the server rejects. A key
//!   counts as given when it is present and not null, as the server reads it (`Option` fields).
//! - Single-or-list unions and list entries are `oneOf` of closed (`additionalProperties:
//!   false`) objects, each with a required key the other variants do not allow.
//! - Typed results (distances per metric name), metric names as an enum, Euler sequences with a
//!   pattern, no default that any variant rejects.
//! - Bearer security on `/v1`, `servers`, contact and license, the SVG-only operation's media
//!   type, and on every `POST /v1` operation the multipart/form-data body (a `request` part and
//!   NPY parts) and the `application/x-npz` answer of api.md "Binary arrays".
//!
//! Each step checks that the schema it rewrites is there, so a rename in the code is an error
//! (and `tests/api/openapi.rs` fails) rather than a silently loose schema.

use serde_json::{Map, Value, json};

/// What is missing from the generated document for a step to apply.
pub type SpecError = String;
type Result<T> = std::result::Result<T, SpecError>;

/// The metric names of api.md "Distances", in Huynh's order.
pub const METRIC_NAMES: [&str; 6] = [
    "euler",
    "quaternion_difference",
    "quaternion_angle",
    "quaternion_inner",
    "frobenius",
    "geodesic",
];

/// Every Euler axis sequence the server reads (`EulerSequence::from_str`): three axes, no axis
/// twice in a row, all upper case (intrinsic) or all lower case (extrinsic).
pub const EULER_SEQUENCE_PATTERN: &str = "^(XYZ|XZY|YXZ|YZX|ZXY|ZYX|XYX|XZX|YXY|YZY|ZXZ|ZYZ|\
xyz|xzy|yxz|yzx|zxy|zyx|xyx|xzx|yxy|yzy|zxz|zyz)$";

/// Completes the generated document (see the module documentation).
///
/// # Errors
/// When a schema or property that a step rewrites is missing from the generated document.
pub fn complete(mut doc: Value) -> Result<Value> {
    info_and_security(&mut doc)?;
    let schemas = member(&mut doc, "components")
        .and_then(|c| {
            c.get_mut("schemas")
                .ok_or_else(|| "no components.schemas".to_owned())
        })
        .and_then(|s| s.as_object_mut().ok_or_else(|| "schemas".to_owned()))?;
    shared_schemas(schemas);
    rotation_batch(schemas)?;
    fit_problem(schemas)?;
    essential_request(schemas)?;
    covariance_request(schemas)?;
    metrics(schemas)?;
    distances_response(schemas)?;
    unions(schemas)?;
    binary_arrays(&mut doc)?;
    svg_answers(&mut doc)?;
    spec_operation(&mut doc)?;
    Ok(doc)
}

/// The object at `key` of the object `v`.
fn member<'a>(v: &'a mut Value, key: &str) -> Result<&'a mut Map<String, Value>> {
    v.get_mut(key)
        .and_then(Value::as_object_mut)
        .ok_or_else(|| format!("the generated spec has no object {key}"))
}

/// `{"type": "null"}` at each key: the keys are absent or null (not given).
fn not_given(keys: &[&str]) -> Value {
    let props: Map<String, Value> = keys
        .iter()
        .map(|k| ((*k).to_owned(), json!({"type": "null"})))
        .collect();
    json!({ "properties": props })
}

/// Each key present and not null.
fn given(keys: &[&str]) -> Value {
    let props: Map<String, Value> = keys
        .iter()
        .map(|k| ((*k).to_owned(), json!({"not": {"type": "null"}})))
        .collect();
    json!({ "required": keys, "properties": props })
}

/// "When `key` is given, `then` holds", as a `dependentSchemas` entry (which applies whenever
/// the key is present, so a null `key` is let through).
fn when_given(key: &str, then: Value) -> Value {
    json!({ "anyOf": [not_given(&[key]), then] })
}

fn object<'a>(
    schemas: &'a mut Map<String, Value>,
    name: &str,
) -> Result<&'a mut Map<String, Value>> {
    schemas
        .get_mut(name)
        .and_then(Value::as_object_mut)
        .ok_or_else(|| format!("the generated spec has no schema {name}"))
}

fn property<'a>(
    schema: &'a mut Map<String, Value>,
    name: &str,
) -> Result<&'a mut Map<String, Value>> {
    schema
        .get_mut("properties")
        .and_then(|p| p.get_mut(name))
        .and_then(Value::as_object_mut)
        .ok_or_else(|| format!("the generated schema has no property {name}"))
}

/// Exactly one of `keys` given: not all absent, and each one given excludes the others.
fn exactly_one_of(schema: &mut Map<String, Value>, keys: &[&str]) -> Result<()> {
    schema.insert("not".into(), not_given(keys));
    for key in keys {
        let others: Vec<&str> = keys.iter().copied().filter(|k| k != key).collect();
        add_dependency(schema, key, not_given(&others))?;
    }
    Ok(())
}

/// Adds "when `key` is given, `then` holds" to `dependentSchemas`.
fn add_dependency(schema: &mut Map<String, Value>, key: &str, then: Value) -> Result<()> {
    let deps = schema
        .entry("dependentSchemas")
        .or_insert_with(|| json!({}))
        .as_object_mut()
        .ok_or_else(|| "dependentSchemas is not an object".to_owned())?;
    let rule = when_given(key, then);
    match deps.get_mut(key) {
        Some(existing) => *existing = json!({ "allOf": [existing.take(), rule] }),
        None => {
            deps.insert(key.to_owned(), rule);
        }
    }
    Ok(())
}

fn info_and_security(doc: &mut Value) -> Result<()> {
    let info = member(doc, "info")?;
    info.insert(
        "contact".into(),
        json!({"name": "rotation-service maintainers"}),
    );
    info.insert(
        "license".into(),
        json!({"name": "MIT OR Apache-2.0", "identifier": "MIT OR Apache-2.0"}),
    );
    let root = doc
        .as_object_mut()
        .ok_or_else(|| "the document is not an object".to_owned())?;
    // Relative to where the document is served: a client generated from
    // http://host:port/openapi.json talks to http://host:port.
    root.insert(
        "servers".into(),
        json!([{"url": "/", "description": "The service that serves this document"}]),
    );
    root.insert("security".into(), json!([{"bearer": []}]));
    member(doc, "components")?.insert(
        "securitySchemes".into(),
        json!({"bearer": {
            "type": "http",
            "scheme": "bearer",
            "description": "An API key as `Authorization: Bearer <key>` on the /v1 operations, \
                when the service is started with API keys; without keys every request is let \
                through. Health, readiness, metrics and this document are public."
        }}),
    );
    for (path, item) in member(doc, "paths")? {
        if path.starts_with("/v1/") {
            continue;
        }
        for op in item
            .as_object_mut()
            .into_iter()
            .flat_map(|m| m.values_mut())
        {
            if let Some(op) = op.as_object_mut() {
                op.insert("security".into(), json!([]));
            }
        }
    }
    Ok(())
}

/// One named schema for an Euler sequence and one for a metric name.
fn shared_schemas(schemas: &mut Map<String, Value>) {
    schemas.insert(
        "EulerSequence".into(),
        json!({
            "type": "string",
            "description": "An Euler axis sequence as in scipy: three axes, none twice in a row, \
                upper case intrinsic (`ZYX`) or lower case extrinsic (`xyz`), Tait–Bryan or \
                proper (`ZXZ`).",
            "pattern": EULER_SEQUENCE_PATTERN,
            "example": "ZYX"
        }),
    );
    let mut names: Vec<String> = METRIC_NAMES.iter().map(|n| (*n).to_owned()).collect();
    names.extend((1..=6).map(|i| format!("phi{i}")));
    names.push("all".to_owned());
    schemas.insert(
        "MetricName".into(),
        json!({
            "type": "string",
            "description": "A metric name (Huynh 2009: `euler` Φ1, `quaternion_difference` Φ2, \
                `quaternion_angle` Φ3, `quaternion_inner` Φ4, `frobenius` Φ5, `geodesic` Φ6), \
                its alias `phi1` … `phi6`, or `all` for the six.",
            "enum": names
        }),
    );
}

fn rotation_batch(schemas: &mut Map<String, Value>) -> Result<()> {
    let batch = object(schemas, "RotationBatch")?;
    exactly_one_of(
        batch,
        &[
            "quaternions",
            "matrices",
            "rotation_vectors",
            "axis_angles",
            "euler",
        ],
    )?;
    // The server reads `sequence` only for an `euler` batch: the pattern applies there.
    add_dependency(
        batch,
        "euler",
        json!({
            "required": ["sequence"],
            "properties": {"sequence": {"$ref": "#/components/schemas/EulerSequence"}}
        }),
    )?;
    add_dependency(batch, "tolerance", given(&["matrices"]))?;
    property(batch, "sequence")?.insert(
        "description".into(),
        json!(
            "The Euler axis sequence of `euler` (required with it; see `EulerSequence`): as in \
             scipy, upper case intrinsic (`\"ZYX\"`), lower case extrinsic (`\"xyz\"`), \
             Tait–Bryan or proper (`\"ZXZ\"`). Not read with the other representations."
        ),
    );
    property(batch, "tolerance")?.insert(
        "description".into(),
        json!("Tolerance on max |RᵀR − I| for `matrices` (default 1e-6); only with `matrices`."),
    );
    Ok(())
}

/// Points (`source` and `target`) or a `correlation` matrix; the point-only options only with
/// points; `covariances` or `noise_sigma`, not both.
fn fit_problem(schemas: &mut Map<String, Value>) -> Result<()> {
    const POINT_ONLY: [&str; 7] = [
        "source",
        "target",
        "weights",
        "translation",
        "scale",
        "covariances",
        "noise_sigma",
    ];
    let problem = object(schemas, "FitProblem")?;
    problem.insert(
        "not".into(),
        not_given(&["source", "target", "correlation"]),
    );
    add_dependency(problem, "correlation", not_given(&POINT_ONLY))?;
    add_dependency(problem, "source", given(&["target"]))?;
    add_dependency(problem, "target", given(&["source"]))?;
    add_dependency(problem, "covariances", not_given(&["noise_sigma"]))?;
    // A default is what a generated client sends: `translation: true` with a correlation
    // problem is a 422, so the defaults are told in the descriptions only.
    for (key, default) in [("translation", "true"), ("scale", "false")] {
        let p = property(problem, key)?;
        p.remove("default");
        let told = p
            .get("description")
            .and_then(Value::as_str)
            .is_some_and(|d| d.contains(&format!("default {default}")));
        if !told {
            return Err(format!(
                "FitProblem.{key} does not tell its default {default}"
            ));
        }
    }
    let description = problem
        .get("description")
        .and_then(Value::as_str)
        .unwrap_or_default()
        .to_owned();
    problem.insert(
        "description".into(),
        json!(format!(
            "{description}\n\nExactly one of: `source` with `target`, or `correlation`; \
             `weights`, `translation`, `scale`, `covariances` and `noise_sigma` only with points; \
             `covariances` or `noise_sigma`, not both."
        )),
    );
    Ok(())
}

fn essential_request(schemas: &mut Map<String, Value>) -> Result<()> {
    exactly_one_of(
        object(schemas, "EssentialRequest")?,
        &["matrix", "matrices"],
    )
}

/// One frame (`vectors` and `covariances`, optional `weights`) or `frames`, not both.
fn covariance_request(schemas: &mut Map<String, Value>) -> Result<()> {
    let request = object(schemas, "CovarianceRequest")?;
    request.insert(
        "not".into(),
        not_given(&["vectors", "covariances", "frames"]),
    );
    add_dependency(
        request,
        "frames",
        not_given(&["vectors", "covariances", "weights"]),
    )?;
    add_dependency(request, "vectors", given(&["covariances"]))?;
    add_dependency(request, "covariances", given(&["vectors"]))
}

fn metrics(schemas: &mut Map<String, Value>) -> Result<()> {
    let name = json!({"$ref": "#/components/schemas/MetricName"});
    object(schemas, "MetricSelection")?.insert(
        "oneOf".into(),
        json!([
            name,
            {"type": "array", "items": name, "minItems": 1,
             "description": "Several names or aliases (or `\"all\"`), at least one."}
        ]),
    );
    Ok(())
}

/// An object with one optional property per metric name, each `value`.
fn by_metric(description: Option<Value>, value: &Value) -> Map<String, Value> {
    let properties: Map<String, Value> = METRIC_NAMES
        .iter()
        .map(|n| ((*n).to_owned(), value.clone()))
        .collect();
    let mut m = Map::new();
    m.insert("type".into(), json!("object"));
    if let Some(d) = description {
        m.insert("description".into(), d);
    }
    m.insert("properties".into(), Value::Object(properties));
    m.insert("additionalProperties".into(), json!(false));
    m.insert("minProperties".into(), json!(1));
    m
}

/// `distances` and `summary` as objects with one optional property per metric name.
fn distances_response(schemas: &mut Map<String, Value>) -> Result<()> {
    let response = object(schemas, "DistancesResponse")?;
    let number = json!({"type": "number", "format": "double"});
    let values = json!({"anyOf": [
        {"type": "array", "items": number, "description": "Elementwise: one value per pair."},
        {"type": "array", "items": {"type": "array", "items": number},
         "description": "Cross: `len(a)` rows of `len(b)` values."}
    ]});
    let distances = property(response, "distances")?;
    *distances = by_metric(distances.remove("description"), &values);
    let summary = property(response, "summary")?;
    *summary = by_metric(
        summary.remove("description"),
        &json!({"$ref": "#/components/schemas/Summary"}),
    );
    response.insert("additionalProperties".into(), json!(false));
    Ok(())
}

/// `OneOrManyAnswer_R` and `Entry_R`: one result (`$ref R`, closed) or the list (`Results_R`),
/// one result or `ErrorEntry`, instead of utoipa's inline copies of R.
fn unions(schemas: &mut Map<String, Value>) -> Result<()> {
    let results: Vec<String> = schemas
        .keys()
        .filter_map(|k| k.strip_prefix("Results_").map(str::to_owned))
        .collect();
    if results.is_empty() {
        return Err("no list answers (Results_*) in the generated spec".into());
    }
    let closed = |schemas: &mut Map<String, Value>, name: &str| -> Result<()> {
        object(schemas, name)?.insert("additionalProperties".into(), json!(false));
        Ok(())
    };
    for r in &results {
        closed(schemas, r)?;
        closed(schemas, &format!("Results_{r}"))?;
        object(schemas, &format!("Entry_{r}"))?.insert(
            "oneOf".into(),
            json!([{"$ref": format!("#/components/schemas/{r}")},
                   {"$ref": "#/components/schemas/ErrorEntry"}]),
        );
        object(schemas, &format!("OneOrManyAnswer_{r}"))?.insert(
            "oneOf".into(),
            json!([{"$ref": format!("#/components/schemas/{r}")},
                   {"$ref": format!("#/components/schemas/Results_{r}")}]),
        );
    }
    closed(schemas, "ErrorEntry")
}

/// The component a `$ref` names, or the schema itself.
fn resolve<'a>(schemas: &'a Map<String, Value>, schema: &'a Value) -> &'a Value {
    schema
        .get("$ref")
        .and_then(Value::as_str)
        .and_then(|r| schemas.get(r.trim_start_matches("#/components/schemas/")))
        .unwrap_or(schema)
}

fn is_type(schema: &Value, t: &str) -> bool {
    match schema.get("type") {
        Some(Value::String(s)) => s == t,
        Some(Value::Array(a)) => a.iter().any(|x| x == t),
        _ => false,
    }
}

/// The NPY part names of a request schema: its numeric array fields by their JSON place with
/// dots (api.md "Binary arrays"); a list of objects (`problems`, `frames`) stacks a leading
/// axis and keeps the name of the list (`problems.source`).
fn npy_parts(schemas: &Map<String, Value>, schema: &Value, prefix: &str, out: &mut Vec<String>) {
    let schema = resolve(schemas, schema);
    for alt in ["oneOf", "anyOf"] {
        for s in schema
            .get(alt)
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            npy_parts(schemas, s, prefix, out);
        }
    }
    if let Some(props) = schema.get("properties").and_then(Value::as_object) {
        for (k, p) in props {
            let name = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            npy_parts(schemas, p, &name, out);
        }
    }
    if !is_type(schema, "array") || prefix.is_empty() {
        return;
    }
    let mut leaf = resolve(schemas, schema.get("items").unwrap_or(&Value::Null));
    while is_type(leaf, "array") {
        leaf = resolve(schemas, leaf.get("items").unwrap_or(&Value::Null));
    }
    if is_type(leaf, "number") {
        if !out.iter().any(|p| p == prefix) {
            out.push(prefix.to_owned());
        }
    } else if leaf.get("properties").is_some() {
        npy_parts(schemas, leaf, prefix, out);
    }
}

/// The multipart/form-data body of an operation whose JSON body has the NPY `parts`.
fn multipart(parts: &[String]) -> Value {
    let mut properties = Map::new();
    properties.insert(
        "request".into(),
        json!({
            "type": "object",
            "description": "The JSON request less the arrays sent as NPY parts (siblings such \
                as `scalar_last`, `sequence` or `degrees` stay here).",
            "additionalProperties": true
        }),
    );
    let mut encoding = Map::new();
    encoding.insert("request".into(), json!({"contentType": "application/json"}));
    for p in parts {
        properties.insert(
            p.clone(),
            json!({
                "type": "string",
                "format": "binary",
                "contentMediaType": "application/octet-stream",
                "description": format!(
                    "The array at `/{}` as an NPY file (`<f8`, `>f8`, `<f4` or `>f4`) of the JSON \
                     array's shape; a list of problems stacks them on a leading axis.",
                    p.replace('.', "/")
                )
            }),
        );
        encoding.insert(
            p.clone(),
            json!({"contentType": "application/octet-stream"}),
        );
    }
    json!({
        "schema": {
            "type": "object",
            "description": "api.md \"Binary arrays\": an optional `request` part and one NPY \
                part per array, named by the array's place in the JSON request with dots. An \
                array given both ways, or an unknown part, is a 422.",
            "properties": properties,
            "additionalProperties": false
        },
        "encoding": encoding
    })
}

/// Every `POST /v1` operation: the multipart/form-data body and, where it answers JSON, the
/// NPZ answer.
fn binary_arrays(doc: &mut Value) -> Result<()> {
    let schemas = member(doc, "components")?
        .get("schemas")
        .and_then(Value::as_object)
        .cloned()
        .unwrap_or_default();
    for (path, item) in member(doc, "paths")? {
        let Some(op) = item.get_mut("post") else {
            continue;
        };
        if !path.starts_with("/v1/") {
            continue;
        }
        let content = op
            .pointer_mut("/requestBody/content")
            .and_then(Value::as_object_mut)
            .ok_or_else(|| format!("POST {path} has no request body"))?;
        let mut parts = Vec::new();
        if let Some(schema) = content
            .get("application/json")
            .and_then(|m| m.get("schema"))
        {
            npy_parts(&schemas, schema, "", &mut parts);
        }
        if parts.is_empty() {
            continue;
        }
        content.insert("multipart/form-data".into(), multipart(&parts));
        let ok = op
            .pointer_mut("/responses/200/content")
            .and_then(Value::as_object_mut)
            .ok_or_else(|| format!("POST {path} has no 200 content"))?;
        if ok.contains_key("application/json") {
            ok.insert(
                "application/x-npz".into(),
                json!({"schema": {
                    "type": "string",
                    "format": "binary",
                    "contentMediaType": "application/x-npz",
                    "description": "With `Accept: application/x-npz`: every numeric array of the \
                        JSON answer as a `<f8` member named by its JSON place with dots, and \
                        `response.json` with the rest (`numpy.load` reads it)."
                }}),
            );
        }
    }
    Ok(())
}

/// SVG answers as binary strings of their media type, which generators read as bytes (a
/// client generated with openapi-python-client maps `image/svg+xml` to
/// `application/octet-stream`: scripts/openapi-python-client.yaml).
fn svg_answers(doc: &mut Value) -> Result<()> {
    for item in member(doc, "paths")?.values_mut() {
        for op in item
            .as_object_mut()
            .into_iter()
            .flat_map(|m| m.values_mut())
        {
            if let Some(svg) = op.pointer_mut("/responses/200/content/image~1svg+xml") {
                *svg = json!({"schema": {
                    "type": "string",
                    "format": "binary",
                    "contentMediaType": "image/svg+xml",
                    "description": "An SVG 1.1 document."
                }});
            }
        }
    }
    Ok(())
}

/// `GET /openapi.json` itself, public.
fn spec_operation(doc: &mut Value) -> Result<()> {
    member(doc, "paths")?.insert(
        "/openapi.json".into(),
        json!({"get": {
            "tags": ["operations"],
            "summary": "This OpenAPI document (the bytes of openapi/openapi.json).",
            "operationId": "openapi",
            "security": [],
            "responses": {"200": {
                "description": "The OpenAPI 3.1 document",
                "content": {"application/json": {"schema": {"type": "object"}}}
            }}
        }}),
    );
    Ok(())
}

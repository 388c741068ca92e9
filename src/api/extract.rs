//! Request plumbing shared by every JSON operation: content type, body limit, typed parsing with
//! JSON-Pointer errors, and running the work off the async runtime when it is large.

use super::error::{ApiError, escape_token};
use super::ops::{Counted, ItemCount};
use super::state::AppState;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// Accepts `application/json` and any `application/*+json`, with parameters.
pub fn check_json_content_type(headers: &HeaderMap) -> Result<(), ApiError> {
    let Some(value) = headers.get(header::CONTENT_TYPE) else {
        return Err(ApiError::unsupported_media_type(None));
    };
    let text = value.to_str().unwrap_or("");
    let essence = text
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    let ok = essence == "application/json"
        || (essence.starts_with("application/") && essence.ends_with("+json"));
    if ok {
        Ok(())
    } else {
        Err(ApiError::unsupported_media_type(Some(text)))
    }
}

/// Turns the body extractor's result into bytes, answering 413 past the limit.
pub fn body_bytes(body: Result<Bytes, BytesRejection>, limit: usize) -> Result<Bytes, ApiError> {
    body.map_err(|rejection| {
        if rejection.status() == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::too_large(limit)
        } else {
            ApiError::malformed(
                format!("could not read the request body: {rejection}"),
                None,
            )
        }
    })
}

/// The JSON Pointer of a `serde_path_to_error` path.
fn pointer_of(path: &serde_path_to_error::Path) -> String {
    use serde_path_to_error::Segment;
    let mut out = String::new();
    for seg in path.iter() {
        match seg {
            Segment::Seq { index } => {
                out.push('/');
                out.push_str(&index.to_string());
            }
            Segment::Map { key } => {
                out.push('/');
                out.push_str(&escape_token(key));
            }
            Segment::Enum { variant } => {
                out.push('/');
                out.push_str(&escape_token(variant));
            }
            Segment::Unknown => {}
        }
    }
    out
}

/// Parses a typed request straight from the bytes (no `Value` tree). On failure the body is
/// parsed again with path tracking, so the error names the element: a syntax error is 400, a
/// well-formed body of the wrong shape (a string or boolean where a number belongs, a missing
/// field, an array of the wrong length) is 422.
pub fn parse_json<T: DeserializeOwned>(body: &[u8]) -> Result<T, ApiError> {
    let fast_err = match serde_json::from_slice::<T>(body) {
        Ok(v) => return Ok(v),
        Err(e) => e,
    };
    // Well-formed at all? A syntax error is 400 wherever it is.
    if let Err(syntax) = serde_json::from_slice::<serde::de::IgnoredAny>(body)
        && !strip_position(&syntax.to_string()).contains("number out of range")
    {
        {
            return Err(ApiError::malformed(
                format!(
                    "{} at line {}, column {}",
                    strip_position(&syntax.to_string()),
                    syntax.line(),
                    syntax.column()
                ),
                None,
            ));
        }
    }
    let mut de = serde_json::Deserializer::from_slice(body);
    match serde_path_to_error::deserialize::<_, T>(&mut de) {
        Ok(_) => Err(ApiError::malformed(
            strip_position(&fast_err.to_string()),
            None,
        )),
        Err(err) => Err(ApiError::invalid(
            pointer_of(err.path()),
            strip_position(&err.inner().to_string()),
        )),
    }
}

/// serde_json appends " at line L column C"; the pointer says where, so drop it from messages.
fn strip_position(msg: &str) -> String {
    match msg.rfind(" at line ") {
        Some(i) => msg[..i].to_owned(),
        None => msg.to_owned(),
    }
}

/// A JSON response body already serialised.
pub fn json_response(body: Vec<u8>) -> Response {
    let mut resp = (StatusCode::OK, body).into_response();
    resp.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("application/json"),
    );
    resp
}

/// Runs one JSON operation: checks the content type and the body, parses the request into `Req`,
/// calls `work`, and serialises its answer. Bodies at or above the configured threshold are
/// parsed, computed and serialised on the blocking pool (carrying the request's span), so the
/// async workers keep answering `/healthz` while a million-pair request computes.
pub async fn run_json<Req, Resp, F>(
    state: &AppState,
    headers: &HeaderMap,
    body: Result<Bytes, BytesRejection>,
    work: F,
) -> Response
where
    Req: DeserializeOwned + Send + 'static,
    Resp: Serialize + Counted + Send + 'static,
    F: FnOnce(Req) -> Result<Resp, ApiError> + Send + 'static,
{
    if let Err(e) = check_json_content_type(headers) {
        return e.into_response();
    }
    let bytes = match body_bytes(body, state.config.body_limit) {
        Ok(b) => b,
        Err(e) => return e.into_response(),
    };
    let large = bytes.len() >= state.config.blocking_threshold;
    let job = move || -> Result<(Vec<u8>, usize), ApiError> {
        let req: Req = parse_json(&bytes)?;
        drop_early(bytes);
        let resp = work(req)?;
        let items = resp.item_count();
        serde_json::to_vec(&resp)
            .map(|body| (body, items))
            .map_err(|e| ApiError::invalid("", format!("the result could not be serialised: {e}")))
    };
    let result = if large {
        let span = tracing::Span::current();
        match tokio::task::spawn_blocking(move || span.in_scope(job)).await {
            Ok(r) => r,
            Err(e) => {
                tracing::error!(error = %e, "request worker failed");
                return (StatusCode::INTERNAL_SERVER_ERROR, "internal error").into_response();
            }
        }
    } else {
        job()
    };
    match result {
        Ok((body, items)) => {
            let mut resp = json_response(body);
            resp.extensions_mut().insert(ItemCount(items));
            resp
        }
        Err(e) => e.into_response(),
    }
}

/// Frees the request body as soon as it has been parsed: peak memory is then the typed arrays
/// plus the response, not the body as well.
fn drop_early(bytes: Bytes) {
    drop(bytes);
}

//! Request plumbing shared by every JSON operation: content type, body limit, typed parsing with
//! JSON-Pointer errors, and running the work off the async runtime when it is large.

use super::error::{ApiError, escape_token};
use super::ops::{Counted, ItemCount};
use super::state::AppState;
use axum::body::Bytes;
use axum::extract::{FromRequest, Request};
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

/// The request body, read into one contiguous buffer as it arrives, or why it could not be read
/// (413 past the configured limit).
///
/// axum's `Bytes` extractor keeps every frame of a large body and copies them into one buffer
/// after the last has arrived; this one copies each frame into a buffer sized from
/// `Content-Length` while the rest of the body is still on the wire, and frees the frame.
#[derive(Debug)]
pub struct RequestBody(pub Result<Bytes, ApiError>);

impl FromRequest<AppState> for RequestBody {
    type Rejection = std::convert::Infallible;

    async fn from_request(req: Request, state: &AppState) -> Result<Self, Self::Rejection> {
        Ok(Self(read_body(req, state.config.body_limit).await))
    }
}

async fn read_body(req: Request, limit: usize) -> Result<Bytes, ApiError> {
    use http_body_util::BodyExt;
    let declared = req
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > limit as u64) {
        return Err(ApiError::too_large(limit));
    }
    let capacity = declared.map_or(0, |n| usize::try_from(n).unwrap_or(limit).min(limit));
    let mut body = req.into_body();
    // A body of one frame (every small request) is kept as it came, without a copy.
    let mut first: Option<Bytes> = None;
    let mut buf: Vec<u8> = Vec::new();
    while let Some(frame) = body.frame().await {
        let frame = frame.map_err(|e| {
            ApiError::malformed(format!("could not read the request body: {e}"), None)
        })?;
        let Ok(data) = frame.into_data() else {
            continue; // trailers
        };
        let so_far = first.as_ref().map_or(0, Bytes::len) + buf.len();
        if so_far + data.len() > limit {
            return Err(ApiError::too_large(limit));
        }
        if first.is_none() && buf.is_empty() {
            first = Some(data);
            continue;
        }
        if let Some(head) = first.take() {
            buf.reserve_exact(capacity.max(head.len() + data.len()));
            buf.extend_from_slice(&head);
        }
        buf.extend_from_slice(&data);
    }
    Ok(match first {
        Some(head) => head,
        None => Bytes::from(buf),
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
        Err(err) => {
            let message = strip_position(&err.inner().to_string());
            // serde_json reports an array longer than a fixed-length one (`[f64; 3]`) as
            // "trailing characters" inside it: in a well-formed body that is a wrong shape.
            let message = if message == "trailing characters" {
                "too many entries: this array has a fixed length".to_owned()
            } else {
                message
            };
            Err(ApiError::invalid(pointer_of(err.path()), message))
        }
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

/// The plumbing every operation shares: checks the content type and the body limit, then runs
/// `job` on the body. Bodies at or above the configured threshold (or every body, with
/// `force_blocking`) run on the blocking pool carrying the request's span, so the async workers
/// keep answering `/healthz` while a million-pair request computes. `Err` is the response to send.
pub async fn run_body<T, F>(
    state: &AppState,
    headers: &HeaderMap,
    body: RequestBody,
    force_blocking: bool,
    job: F,
) -> Result<T, Response>
where
    T: Send + 'static,
    F: FnOnce(Bytes) -> Result<T, ApiError> + Send + 'static,
{
    check_json_content_type(headers).map_err(IntoResponse::into_response)?;
    let bytes = body.0.map_err(IntoResponse::into_response)?;
    let result = if force_blocking || bytes.len() >= state.config.blocking_threshold {
        let span = tracing::Span::current();
        match tokio::task::spawn_blocking(move || span.in_scope(|| job(bytes))).await {
            Ok(r) => r,
            Err(e) => {
                tracing::error!(error = %e, "request worker failed");
                return Err((StatusCode::INTERNAL_SERVER_ERROR, "internal error").into_response());
            }
        }
    } else {
        job(bytes)
    };
    result.map_err(IntoResponse::into_response)
}

/// Runs one JSON operation through [`run_body`]: parses the request into `Req`, calls `work`,
/// and serialises its answer, recording its item count for the metrics.
pub async fn run_json<Req, Resp, F>(
    state: &AppState,
    headers: &HeaderMap,
    body: RequestBody,
    work: F,
) -> Response
where
    Req: DeserializeOwned + Send + 'static,
    Resp: Serialize + Counted + Send + 'static,
    F: FnOnce(Req) -> Result<Resp, ApiError> + Send + 'static,
{
    let job = move |bytes: Bytes| -> Result<(Vec<u8>, usize), ApiError> {
        let req: Req = parse_json(&bytes)?;
        drop_early(bytes);
        let resp = work(req)?;
        let items = resp.item_count();
        Ok((Encoded::json_sized(&resp, items)?.body, items))
    };
    match run_body(state, headers, body, false, job).await {
        Ok((body, items)) => {
            let mut resp = json_response(body);
            resp.extensions_mut().insert(ItemCount(items));
            resp
        }
        Err(resp) => resp,
    }
}

/// Frees the request body as soon as it has been parsed: peak memory is then the typed arrays
/// plus the response, not the body as well.
fn drop_early(bytes: Bytes) {
    drop(bytes);
}

/// A response body already encoded, with its media type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Encoded {
    /// The `Content-Type` of `body`, e.g. `image/svg+xml`.
    pub content_type: &'static str,
    /// The bytes.
    pub body: Vec<u8>,
}

impl Encoded {
    /// `value` serialised as `application/json`.
    ///
    /// # Errors
    /// 422 (never expected) when serialisation fails, as in [`run_json`].
    pub fn json<T: Serialize>(value: &T) -> Result<Self, ApiError> {
        Self::json_sized(value, 0)
    }

    /// [`json`](Self::json) into a buffer sized for `items` numbers of up to 24 characters
    /// each, so that a million-value answer is not copied through a dozen reallocations.
    ///
    /// # Errors
    /// As [`json`](Self::json).
    pub fn json_sized<T: Serialize>(value: &T, items: usize) -> Result<Self, ApiError> {
        let mut body = Vec::with_capacity(items.saturating_mul(24).saturating_add(256));
        serde_json::to_writer(&mut body, value)
            .map(|()| Self {
                content_type: "application/json",
                body,
            })
            .map_err(|e| ApiError::invalid("", format!("the result could not be serialised: {e}")))
    }
}

/// Like [`run_json`], for operations that choose their own representation: `work` returns the
/// encoded body with its media type. With `always_blocking` the work runs on the blocking pool
/// whatever the body size (for work that grows with what the request asks for, not with its
/// length).
pub async fn run_encoded<Req, F>(
    state: &AppState,
    headers: &HeaderMap,
    body: RequestBody,
    always_blocking: bool,
    work: F,
) -> Response
where
    Req: DeserializeOwned + Send + 'static,
    F: FnOnce(Req) -> Result<Encoded, ApiError> + Send + 'static,
{
    let job = move |bytes: Bytes| -> Result<Encoded, ApiError> {
        let req: Req = parse_json(&bytes)?;
        drop_early(bytes);
        work(req)
    };
    match run_body(state, headers, body, always_blocking, job).await {
        Ok(encoded) => {
            let mut resp = (StatusCode::OK, encoded.body).into_response();
            resp.headers_mut().insert(
                header::CONTENT_TYPE,
                HeaderValue::from_static(encoded.content_type),
            );
            resp
        }
        Err(resp) => resp,
    }
}

/// Content negotiation (RFC 9110 §12.5.1): the entry of `offered` (media types, in the server's
/// order of preference) that the request's `Accept` header rates highest. Each offered type gets
/// the quality of the most specific range matching it (`type/subtype` over `type/*` over `*/*`;
/// parameters other than `q` are ignored); ties go to the earlier offer. No `Accept` header
/// accepts anything, so the first offer.
///
/// # Errors
/// 406 when every offered type has quality 0 (none matches, or `q=0`).
pub fn negotiate<'a>(headers: &HeaderMap, offered: &[&'a str]) -> Result<&'a str, ApiError> {
    let ranges: Vec<(String, f64)> = headers
        .get_all(header::ACCEPT)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .filter_map(media_range)
        .collect();
    let first = offered.first().copied();
    if ranges.is_empty() {
        // No (readable) Accept: anything is acceptable.
        return first.ok_or_else(|| ApiError::not_acceptable("nothing"));
    }
    let quality = |offer: &str| -> f64 {
        let offer = offer.to_ascii_lowercase();
        let kind = offer.split('/').next().unwrap_or("");
        let mut best: Option<(u8, f64)> = None;
        for (range, q) in &ranges {
            let specificity = if *range == offer {
                3
            } else if range.strip_suffix("/*") == Some(kind) {
                2
            } else if range == "*/*" {
                1
            } else {
                continue;
            };
            if best.is_none_or(|(s, _)| specificity > s) {
                best = Some((specificity, *q));
            }
        }
        best.map_or(0.0, |(_, q)| q)
    };
    let mut chosen: Option<(&'a str, f64)> = None;
    for &offer in offered {
        let q = quality(offer);
        if q > 0.0 && chosen.is_none_or(|(_, best)| q > best) {
            chosen = Some((offer, q));
        }
    }
    chosen
        .map(|(offer, _)| offer)
        .ok_or_else(|| ApiError::not_acceptable(&offered.join(" or ")))
}

/// One element of an `Accept` header: the lower-cased media range and its quality, `None` when
/// it is empty or its `q` is not a number in [0, 1].
fn media_range(element: &str) -> Option<(String, f64)> {
    let mut parts = element.split(';');
    let range = parts.next()?.trim().to_ascii_lowercase();
    if range.is_empty() {
        return None;
    }
    let mut q = 1.0;
    for param in parts {
        if let Some((name, value)) = param.split_once('=')
            && name.trim().eq_ignore_ascii_case("q")
        {
            q = value
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|q| (0.0..=1.0).contains(q))?;
        }
    }
    Some((range, q))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)]
    struct Fixed {
        v: Vec<[f64; 3]>,
    }

    #[test]
    fn an_array_longer_than_its_fixed_length_is_a_422_naming_it() {
        let e = parse_json::<Fixed>(br#"{"v": [[1, 2, 3], [1, 2, 3, 4]]}"#).unwrap_err();
        assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(e.problem.errors[0].pointer, "/v/1");
        let e = parse_json::<Fixed>(br#"{"v": [[1, 2]]}"#).unwrap_err();
        assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY);
        // Not well-formed: still a syntax error.
        let e = parse_json::<Fixed>(br#"{"v": [[1, 2, 3 4]]}"#).unwrap_err();
        assert_eq!(e.status, StatusCode::BAD_REQUEST);
    }

    fn accept(value: &str) -> HeaderMap {
        let mut h = HeaderMap::new();
        h.insert(header::ACCEPT, HeaderValue::from_str(value).unwrap());
        h
    }

    const OFFERED: [&str; 2] = ["application/json", "image/svg+xml"];

    #[test]
    fn negotiation_takes_the_most_specific_range_and_breaks_ties_by_the_servers_order() {
        let pick = |a: &str| negotiate(&accept(a), &OFFERED).map_err(|e| e.status);
        assert_eq!(
            negotiate(&HeaderMap::new(), &OFFERED),
            Ok("application/json")
        );
        assert_eq!(pick("*/*"), Ok("application/json"));
        assert_eq!(pick("IMAGE/SVG+XML"), Ok("image/svg+xml"));
        assert_eq!(
            pick("image/svg+xml, application/json"),
            Ok("application/json")
        );
        assert_eq!(
            pick("application/json; q=0.4, image/*; q=0.5"),
            Ok("image/svg+xml")
        );
        assert_eq!(pick("*/*;q=0.1, image/svg+xml"), Ok("image/svg+xml"));
        assert_eq!(pick("application/json;q=0, */*"), Ok("image/svg+xml"));
        assert_eq!(
            pick("text/html, application/json;charset=utf-8"),
            Ok("application/json")
        );
        // A range with an unreadable q is ignored.
        assert_eq!(
            pick("image/svg+xml;q=high, application/json;q=0.2"),
            Ok("application/json")
        );
        for refused in [
            "text/html",
            "application/json;q=0, image/svg+xml;q=0",
            "image/png",
        ] {
            assert_eq!(pick(refused), Err(StatusCode::NOT_ACCEPTABLE), "{refused}");
        }
        let e = negotiate(&accept("text/html"), &OFFERED).unwrap_err();
        assert!(
            e.problem
                .detail
                .contains("application/json or image/svg+xml")
        );
    }
}

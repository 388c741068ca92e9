//! Lists of independent problems (api.md "Errors": `problems`, `matrices`, `frames`): parsing that
//! recovers each bad item as its own error, JSON-pointer bases, the `{"error": …}` entry, and the
//! work spread over all cores when it is large.
//!
//! Parsing is two-pass only when it has to be: the whole body is first read straight into the
//! strict typed request (the fast path every valid request takes). Only if that fails is it read
//! again with every item in a [`Parsed`] slot, which holds either the item or its error, so that a
//! string where a number belongs in `/problems/3` spoils problem 3 alone. A slot goes through a
//! `serde_json::Value` of that one item, so peak memory stays one item's tree, never the batch's.

use super::error::{ApiError, FieldError, Problem};
use super::extract::RequestBody;
use super::extract::{Encoded, json_response, parse_json, run_body};
use super::state::AppState;
use axum::body::Bytes;
use axum::http::{HeaderMap, StatusCode};
use axum::response::Response;
use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Deserializer, Serialize};
use utoipa::ToSchema;

/// Lists whose total work (items plus the points they carry) reaches this are computed on all
/// cores. The same threshold as rotation batches ([`super::batch::PARALLEL_THRESHOLD`]): below
/// it, a request finishes in well under a millisecond and fanning out costs more than it saves.
pub const PARALLEL_WORK_THRESHOLD: usize = super::batch::PARALLEL_THRESHOLD;

/// One item of a list of independent problems, as parsed: the item, or why it could not be read
/// (the error's pointers are relative to the item).
#[derive(Debug, Clone)]
pub enum Parsed<T> {
    /// The item was read.
    Valid(T),
    /// The item is well-formed JSON of the wrong shape.
    Invalid(ApiError),
}

impl<'de, T: DeserializeOwned> Deserialize<'de> for Parsed<T> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let value = serde_json::Value::deserialize(deserializer)?;
        if let Ok(item) = T::deserialize(&value) {
            return Ok(Parsed::Valid(item));
        }
        // The error path only: read the item again with path tracking for its pointer.
        let bytes = serde_json::to_vec(&value).map_err(serde::de::Error::custom)?;
        Ok(match parse_json::<T>(&bytes) {
            Ok(item) => Parsed::Valid(item),
            Err(error) => Parsed::Invalid(error),
        })
    }
}

/// The first key of a JSON object, read without parsing the rest, when it is plain (no escape);
/// `None` for anything else.
pub fn first_key(body: &[u8]) -> Option<&str> {
    let is_ws = |b: &u8| matches!(b, b' ' | b'\t' | b'\n' | b'\r');
    let rest = body.get(body.iter().position(|b| !is_ws(b))?..)?;
    let rest = rest.strip_prefix(b"{")?;
    let rest = rest.get(rest.iter().position(|b| !is_ws(b))?..)?;
    let rest = rest.strip_prefix(b"\"")?;
    let end = rest.iter().position(|&b| b == b'"' || b == b'\\')?;
    match rest.get(end) {
        Some(b'"') => std::str::from_utf8(rest.get(..end)?).ok(),
        _ => None,
    }
}

/// The result of [`parse_with_recovery`].
#[derive(Debug)]
pub enum Recovered<S, L> {
    /// The body read as the strict request: every item is valid.
    Strict(S),
    /// The strict reading failed, the lenient one (items in [`Parsed`] slots) did not.
    Lenient(L),
}

/// Reads `body` as the strict request `S`, or else as its lenient twin `L` whose items are
/// [`Parsed`] slots.
///
/// # Errors
/// When neither reading succeeds, the error of the strict one: 400 for a syntax error, 422 with
/// the pointer of the first element of the wrong shape outside the items.
pub fn parse_with_recovery<S: DeserializeOwned, L: DeserializeOwned>(
    body: &[u8],
) -> Result<Recovered<S, L>, ApiError> {
    if let Ok(strict) = serde_json::from_slice::<S>(body) {
        return Ok(Recovered::Strict(strict));
    }
    if let Ok(lenient) = serde_json::from_slice::<L>(body) {
        return Ok(Recovered::Lenient(lenient));
    }
    parse_json::<S>(body).map(Recovered::Strict)
}

/// `error` with every pointer prefixed by `base` (the item's pointer in the whole request, e.g.
/// `/problems/3`); the detail is rebuilt from the new pointers.
pub fn rebase(error: ApiError, base: &str) -> ApiError {
    if base.is_empty() || error.status != StatusCode::UNPROCESSABLE_ENTITY {
        return error;
    }
    let errors = error
        .into_problem()
        .errors
        .into_iter()
        .map(|e| FieldError {
            pointer: format!("{base}{}", e.pointer),
            message: e.message,
        })
        .collect();
    ApiError::invalid_many(errors)
}

/// The entry of a list result that stands for one bad problem.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct ErrorEntry {
    /// Why this problem has no result: the problem object of a 422 answer, with pointers into
    /// the whole request (e.g. `/problems/3/weights/7`).
    pub error: Problem,
}

impl From<ApiError> for ErrorEntry {
    fn from(error: ApiError) -> Self {
        Self {
            error: error.into_problem(),
        }
    }
}

/// Runs `f` over `0..n`, in order, on all cores when `work` (the items plus the points they
/// carry) reaches [`PARALLEL_WORK_THRESHOLD`].
pub fn map_work<T: Send>(n: usize, work: usize, f: impl Fn(usize) -> T + Sync + Send) -> Vec<T> {
    if n > 1 && work >= PARALLEL_WORK_THRESHOLD {
        (0..n).into_par_iter().map(f).collect()
    } else {
        (0..n).map(f).collect()
    }
}

/// [`super::extract::run_json`] for operations that parse the body themselves (one problem or a
/// list, with per-item recovery): checks the content type and the body, hands the bytes to
/// `work`, serialises its answer, and runs on the blocking pool (carrying the request's span)
/// when the body reaches the configured threshold.
pub async fn run_bytes<Resp, F>(
    state: &AppState,
    headers: &HeaderMap,
    body: RequestBody,
    work: F,
) -> Response
where
    Resp: Serialize + Send + 'static,
    F: FnOnce(Bytes) -> Result<Resp, ApiError> + Send + 'static,
{
    let job = move |bytes: Bytes| Encoded::json(&work(bytes)?).map(|e| e.body);
    match run_body(state, headers, body, false, job).await {
        Ok(body) => json_response(body),
        Err(resp) => resp,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_key_reads_only_a_plain_first_key() {
        assert_eq!(first_key(br#" {"problems": [1, 2]}"#), Some("problems"));
        assert_eq!(first_key(b"{\n\t\"source\" : []}"), Some("source"));
        assert_eq!(first_key(br#"{"a\u0062": 1}"#), None);
        assert_eq!(first_key(br#"{}"#), None);
        assert_eq!(first_key(br#"[{"problems": 1}]"#), None);
        assert_eq!(first_key(br#"{"unterminated"#), None);
        assert_eq!(first_key(b""), None);
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Item {
        x: f64,
    }

    #[derive(Debug, Deserialize)]
    struct Strict {
        items: Vec<Item>,
    }

    #[derive(Debug, Deserialize)]
    struct Lenient {
        items: Vec<Parsed<Item>>,
    }

    #[test]
    fn a_bad_item_spoils_only_itself() {
        let body = br#"{"items": [{"x": 1}, {"x": "two"}, {"x": 3}]}"#;
        let Ok(Recovered::Lenient(l)) = parse_with_recovery::<Strict, Lenient>(body) else {
            panic!("expected the lenient reading");
        };
        assert!(matches!(&l.items[0], Parsed::Valid(Item { x }) if *x == 1.0));
        assert!(matches!(&l.items[2], Parsed::Valid(Item { x }) if *x == 3.0));
        let Parsed::Invalid(e) = &l.items[1] else {
            panic!("item 1 is invalid");
        };
        let e = rebase(e.clone(), "/items/1");
        assert_eq!(e.problem.errors[0].pointer, "/items/1/x");
        assert!(e.problem.detail.starts_with("/items/1/x: "));
    }

    #[test]
    fn valid_bodies_take_the_strict_path_and_broken_ones_keep_their_status() {
        let ok = br#"{"items": [{"x": 1}]}"#;
        assert!(matches!(
            parse_with_recovery::<Strict, Lenient>(ok),
            Ok(Recovered::Strict(Strict { items })) if items.len() == 1 && items[0].x == 1.0
        ));
        let syntax = br#"{"items": [{"x": 1}"#;
        let e = parse_with_recovery::<Strict, Lenient>(syntax).unwrap_err();
        assert_eq!(e.status, StatusCode::BAD_REQUEST);
        let shape = br#"{"items": 7}"#;
        let e = parse_with_recovery::<Strict, Lenient>(shape).unwrap_err();
        assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(e.problem.errors[0].pointer, "/items");
    }
}

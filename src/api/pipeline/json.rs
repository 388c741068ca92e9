//! The JSON decoder: typed requests read straight from the bytes (no `Value` tree), the items of
//! a list recovered one by one when some are of the wrong shape, and errors that name the
//! element with a JSON Pointer.
//!
//! A valid body is read once, strictly, at full speed. Only when that fails is it read again with
//! every list item captured as its raw text and parsed on its own ([`super::list::Items`]), so that a
//! string where a number belongs in `/problems/3`, or a number out of range (`1e999`), spoils
//! problem 3 alone. Only when that fails too is it read a third time with path tracking, for the
//! pointer of the error.

use super::super::error::{ApiError, escape_token};
use serde::de::{DeserializeOwned, IgnoredAny, MapAccess, Visitor};
use std::cell::Cell;

thread_local! {
    /// Whether the deserialisation running on this thread reads list items leniently (each as
    /// raw text first). Set only by [`decode`], for one synchronous call.
    static LENIENT_ITEMS: Cell<bool> = const { Cell::new(false) };
}

/// Whether list items are being read leniently on this thread (see [`super::list::Items`]).
pub(super) fn lenient_items() -> bool {
    LENIENT_ITEMS.with(Cell::get)
}

/// Runs `f` with lenient list items, restoring the previous mode after it (also on unwinding).
fn with_lenient_items<R>(f: impl FnOnce() -> R) -> R {
    struct Restore(bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            LENIENT_ITEMS.with(|c| c.set(self.0));
        }
    }
    let _restore = Restore(LENIENT_ITEMS.with(|c| c.replace(true)));
    f()
}

/// Reads a typed request from JSON bytes.
///
/// # Errors
/// 400 for a body that is not well-formed JSON, 422 naming the first element of the wrong shape
/// outside the items of a list (a string or boolean where a number belongs, a missing field, an
/// array of the wrong length, an unknown field).
pub fn decode<T: DeserializeOwned>(body: &[u8]) -> Result<T, ApiError> {
    match serde_json::from_slice::<T>(body) {
        Ok(v) => Ok(v),
        Err(_) => decode_after_failure(body),
    }
}

/// [`decode`] once the strict reading has failed: the lenient reading, else the precise error.
fn decode_after_failure<T: DeserializeOwned>(body: &[u8]) -> Result<T, ApiError> {
    with_lenient_items(|| serde_json::from_slice::<T>(body)).map_err(|_| error_of::<T>(body))
}

/// Reads one of two request shapes: `M` (a list) when the body has the top-level key `key`, `O`
/// (one item) otherwise. The usual single request is tried first at full speed; a list is
/// recognised at once when `key` is its first key.
///
/// # Errors
/// As [`decode`], for the shape the body has.
pub fn decode_one_or_many<O: DeserializeOwned, M: DeserializeOwned>(
    body: &[u8],
    key: &str,
) -> Result<super::OneOrList<O, M>, ApiError> {
    use super::OneOrList;
    if first_key(body) == Some(key) {
        return decode(body).map(OneOrList::List);
    }
    if let Ok(one) = serde_json::from_slice::<O>(body) {
        return Ok(OneOrList::One(one));
    }
    if has_top_level_key(body, key) {
        decode_after_failure(body).map(OneOrList::List)
    } else {
        decode_after_failure(body).map(OneOrList::One)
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

/// Whether the body is a JSON object with the top-level key `key` (values are skipped, not
/// parsed; false for anything that is not a well-formed object).
pub fn has_top_level_key(body: &[u8], key: &str) -> bool {
    struct Probe<'k>(&'k str);
    impl<'de> Visitor<'de> for Probe<'_> {
        type Value = bool;
        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("an object")
        }
        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<bool, A::Error> {
            let mut found = false;
            while let Some(k) = map.next_key::<std::borrow::Cow<'de, str>>()? {
                found |= k == self.0;
                map.next_value::<IgnoredAny>()?;
            }
            Ok(found)
        }
    }
    let mut de = serde_json::Deserializer::from_slice(body);
    serde::Deserializer::deserialize_map(&mut de, Probe(key)).unwrap_or(false)
}

/// The error of a body that `T` cannot be read from: 400 for a syntax error wherever it is, 422
/// with the pointer of the element otherwise.
fn error_of<T: DeserializeOwned>(body: &[u8]) -> ApiError {
    // A number out of range (1e999) is well-formed JSON that no f64 holds: a value error.
    if let Err(syntax) = serde_json::from_slice::<IgnoredAny>(body)
        && !strip_position(&syntax.to_string()).contains("number out of range")
    {
        return ApiError::malformed(
            format!(
                "{} at line {}, column {}",
                strip_position(&syntax.to_string()),
                syntax.line(),
                syntax.column()
            ),
            None,
        );
    }
    let mut de = serde_json::Deserializer::from_slice(body);
    match with_lenient_items(|| serde_path_to_error::deserialize::<_, T>(&mut de)) {
        Ok(_) => ApiError::malformed("the request could not be read", None),
        Err(err) => {
            let message = strip_position(&err.inner().to_string());
            // serde_json reports an array longer than a fixed-length one (`[f64; 3]`) as
            // "trailing characters" inside it: in a well-formed body that is a wrong shape.
            let message = if message == "trailing characters" {
                "too many entries: this array has a fixed length".to_owned()
            } else {
                message
            };
            ApiError::invalid(pointer_of(err.path()), message)
        }
    }
}

/// The JSON Pointer of a `serde_path_to_error` path.
pub fn pointer_of(path: &serde_path_to_error::Path) -> String {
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

/// serde_json appends " at line L column C"; the pointer says where, so drop it from messages.
fn strip_position(msg: &str) -> String {
    match msg.rfind(" at line ") {
        Some(i) => msg.get(..i).unwrap_or(msg).to_owned(),
        None => msg.to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::StatusCode;

    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)]
    struct Fixed {
        v: Vec<[f64; 3]>,
    }

    #[test]
    fn an_array_longer_than_its_fixed_length_is_a_422_naming_it() {
        let e = decode::<Fixed>(br#"{"v": [[1, 2, 3], [1, 2, 3, 4]]}"#).unwrap_err();
        assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(e.problem.errors[0].pointer, "/v/1");
        assert_eq!(
            e.problem.errors[0].message,
            "too many entries: this array has a fixed length"
        );
        let e = decode::<Fixed>(br#"{"v": [[1, 2]]}"#).unwrap_err();
        assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(e.problem.errors[0].pointer, "/v/0");
        // Not well-formed: a syntax error, with its position in the detail.
        let e = decode::<Fixed>(br#"{"v": [[1, 2, 3 4]]}"#).unwrap_err();
        assert_eq!(e.status, StatusCode::BAD_REQUEST);
        assert!(
            e.problem.detail.contains("line 1, column 17"),
            "{}",
            e.problem.detail
        );
    }

    #[test]
    fn a_number_out_of_range_is_a_value_error_at_its_element() {
        let e = decode::<Fixed>(br#"{"v": [[1, 2, 3], [1, 1e999, 3]]}"#).unwrap_err();
        assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(e.problem.errors[0].pointer, "/v/1/1");
    }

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

    #[test]
    fn a_top_level_key_is_found_anywhere_but_not_inside_values() {
        assert!(has_top_level_key(
            br#"{"a": 1, "problems": []}"#,
            "problems"
        ));
        assert!(has_top_level_key(
            br#"{"a": {"x": 1e999}, "prob\u006cems": 2}"#,
            "problems"
        ));
        assert!(!has_top_level_key(br#"{"a": {"problems": 1}}"#, "problems"));
        assert!(!has_top_level_key(br#"{"a": [1, "problems"]}"#, "problems"));
        assert!(!has_top_level_key(br#"{"problems": 1"#, "problems"));
        assert!(!has_top_level_key(br#"["problems"]"#, "problems"));
    }
}

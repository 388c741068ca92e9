//! The JSON decoder: typed requests read straight from the bytes (no `Value` tree) with every
//! number correctly rounded, the items of a list recovered one by one when some are of the wrong
//! shape, and errors that name the element with a JSON Pointer.
//!
//! The parser is sonic-rs: it reads every decimal to the nearest double (as `str::parse` does;
//! serde_json's default reads about a fifth of the shortest round-trip forms one ulp off), at
//! serde_json's speed. A valid body is read once, strictly, at full speed. Only when that fails
//! is it read again as the request's [`Decode::Lenient`] form, whose list fields capture every
//! item as its raw text and parse it on its own ([`super::list::Items`] with
//! [`super::list::Lenient`]), so that a string where a number belongs in `/problems/3`, or a
//! number out of range (`1e999`), spoils problem 3 alone. Only when that fails too is it read a
//! third time with path tracking, for the pointer of the error.

use super::super::error::{ApiError, escape_token};
use serde::de::{DeserializeOwned, IgnoredAny, MapAccess, Visitor};

/// A request type as the JSON decoder reads it: strictly as itself, and, when that fails, as
/// `Lenient` — the same fields with each list reading its items one by one — which converts into
/// it. A request without lists is its own lenient form.
pub trait Decode: DeserializeOwned {
    /// The form whose list fields recover each bad item as its own error.
    type Lenient: DeserializeOwned + Into<Self>;
}

/// Reads a typed request from JSON bytes.
///
/// # Errors
/// 400 for a body that is not well-formed JSON, 422 naming the first element of the wrong shape
/// outside the items of a list (a string or boolean where a number belongs, a missing field, an
/// array of the wrong length, an unknown field).
pub fn decode<T: Decode>(body: &[u8]) -> Result<T, ApiError> {
    match sonic_rs::from_slice::<T>(body) {
        Ok(v) => Ok(v),
        Err(_) => decode_after_failure(body),
    }
}

/// Reads one item of a list from its raw text: strictly, else the error with its pointer
/// relative to the item.
///
/// # Errors
/// As [`decode`].
pub fn decode_item<T: DeserializeOwned>(raw: &[u8]) -> Result<T, ApiError> {
    sonic_rs::from_slice::<T>(raw).map_err(|_| error_of::<T>(raw))
}

/// [`decode`] once the strict reading has failed: the lenient reading, else the precise error.
fn decode_after_failure<T: Decode>(body: &[u8]) -> Result<T, ApiError> {
    sonic_rs::from_slice::<T::Lenient>(body)
        .map(Into::into)
        .map_err(|_| error_of::<T::Lenient>(body))
}

/// Reads one of two request shapes: `M` (a list) when the body has the top-level key `key`, `O`
/// (one item) otherwise. The usual single request is tried first at full speed; a list is
/// recognised at once when `key` is its first key.
///
/// # Errors
/// As [`decode`], for the shape the body has.
pub fn decode_one_or_many<O: Decode, M: Decode>(
    body: &[u8],
    key: &str,
) -> Result<super::OneOrList<O, M>, ApiError> {
    use super::OneOrList;
    if first_key(body) == Some(key) {
        return decode(body).map(OneOrList::List);
    }
    if let Ok(one) = sonic_rs::from_slice::<O>(body) {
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
    let mut de = sonic_rs::Deserializer::from_slice(body);
    serde::Deserializer::deserialize_map(&mut de, Probe(key)).unwrap_or(false)
}

/// The error of a body that `T` cannot be read from: 400 for a syntax error wherever it is, 422
/// with the pointer of the element otherwise.
fn error_of<T: DeserializeOwned>(body: &[u8]) -> ApiError {
    // sonic-rs skips a number out of range (1e999) as well-formed JSON; reading it as an f64
    // fails at its element, a value error.
    if let Err(syntax) = sonic_rs::from_slice::<IgnoredAny>(body) {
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
    let mut de = sonic_rs::Deserializer::from_slice(body);
    match serde_path_to_error::deserialize::<_, T>(&mut de) {
        Ok(_) => ApiError::malformed("the request could not be read", None),
        Err(err) => {
            let message = strip_position(&err.inner().to_string());
            ApiError::invalid(pointer_of(err.path()), plain_message(message))
        }
    }
}

/// The parser's message in the words the contract uses: an array longer than a fixed-length one
/// (`[f64; 3]`) is reported by the parser as a missing `]` inside it, which in a well-formed body
/// is a wrong shape; a number beyond the doubles is "out of range".
fn plain_message(message: String) -> String {
    if message.starts_with("Expected this character to be either a ',' or a ']'") {
        "too many entries: this array has a fixed length".to_owned()
    } else if message.starts_with("Float number must be finite") {
        "number out of range: beyond the largest double".to_owned()
    } else {
        message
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

/// The parser appends " at line L column C" and a snippet of the text; the pointer says where,
/// so drop them from messages.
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

    impl Decode for Fixed {
        type Lenient = Self;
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
            e.problem.detail.contains("line 1, column 16"),
            "{}",
            e.problem.detail
        );
    }

    #[test]
    fn a_number_out_of_range_is_a_value_error_at_its_element() {
        for big in ["1e999", "1.8e308", "-2e308"] {
            let body = format!(r#"{{"v": [[1, 2, 3], [1, {big}, 3]]}}"#);
            let e = decode::<Fixed>(body.as_bytes()).unwrap_err();
            assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY, "{big}");
            assert_eq!(e.problem.errors[0].pointer, "/v/1/1", "{big}");
            assert!(
                e.problem.errors[0].message.contains("out of range"),
                "{}",
                e.problem.errors[0].message
            );
        }
    }

    /// Shortest round-trip forms (what Python's `json`, numpy's `tolist()` and JavaScript
    /// write) of doubles of every magnitude, subnormals to the largest, read bit for bit as
    /// `str::parse` reads them.
    #[test]
    fn a_million_shortest_form_doubles_of_every_magnitude_read_exactly() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(25);
        let mut wanted = Vec::with_capacity(1 << 16);
        let mut text = String::with_capacity(1 << 22);
        let mut checked = 0usize;
        while checked < 1_000_000 {
            wanted.clear();
            text.clear();
            text.push_str(r#"{"v": ["#);
            for i in 0..(1 << 16) {
                // Uniform bits (every exponent, subnormals included), and decimal-looking
                // values of a few digits at every scale.
                let v = if i % 2 == 0 {
                    f64::from_bits(rng.random::<u64>())
                } else {
                    let digits = rng.random_range(1..=17u32);
                    let m = rng.random_range(0..10u64.pow(digits.min(15)));
                    format!("{m}e{}", rng.random_range(-330..=300))
                        .parse()
                        .unwrap_or(0.0)
                };
                if !v.is_finite() {
                    continue;
                }
                if !wanted.is_empty() {
                    text.push(',');
                }
                // `{:?}` is Rust's shortest round-trip form, as Python's repr.
                text.push_str(&format!("{v:?}"));
                wanted.push(v);
            }
            text.push_str("]}");
            #[derive(serde::Deserialize)]
            struct Flat {
                v: Vec<f64>,
            }
            impl Decode for Flat {
                type Lenient = Self;
            }
            let got = decode::<Flat>(text.as_bytes()).expect("well-formed").v;
            assert_eq!(got.len(), wanted.len());
            for (g, w) in got.iter().zip(&wanted) {
                let by_std: f64 = format!("{w:?}").parse().unwrap();
                assert_eq!(g.to_bits(), by_std.to_bits(), "{w:?} read as {g:?}");
            }
            checked += wanted.len();
        }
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

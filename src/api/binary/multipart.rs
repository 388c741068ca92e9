//! `multipart/form-data` request bodies (RFC 7578) read with the `multer` parser into [`Parts`]:
//! the `request` JSON part, NPY parts by their dotted names, and other parts as files
//! (api.md "Binary arrays — NPY in multipart/form-data").
//!
//! The body is already in memory, so multer's stream is a single chunk and its futures never
//! wait: they are polled once with a no-op waker (a `Pending` would mean a truncated body, and
//! is answered as one). multer copies the body once into its buffer; every part is then a
//! [`Bytes`] slice of that buffer, and NPY payloads stay slices of it.

use super::npy::{MAGIC, NpyArray, NpyError};
use crate::api::error::{ApiError, escape_token};
use bytes::Bytes;
use serde_json::{Map, Value};
use std::convert::Infallible;
use std::future::Future;
use std::task::{Context, Poll, Waker};

/// The name of the part that carries the JSON request.
pub const REQUEST_PART: &str = "request";

/// A named part: its name as sent, split at its dots, and what it holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Part<T> {
    name: String,
    segments: Vec<String>,
    body: T,
}

/// One NPY part.
pub type ArrayPart = Part<NpyArray>;

/// One part that is neither the `request` part nor an NPY file: a file (e.g. a trajectory).
pub type FilePart = Part<FileBody>;

/// What a file part holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileBody {
    filename: Option<String>,
    bytes: Bytes,
}

impl<T> Part<T> {
    fn new(name: &str, segments: Vec<String>, body: T) -> Self {
        Self {
            name: name.to_owned(),
            segments,
            body,
        }
    }

    /// The part's name as sent (`a.quaternions`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The name split at its dots.
    pub fn segments(&self) -> &[String] {
        &self.segments
    }

    /// The JSON Pointer of the part's place in the request (`/a/quaternions`).
    pub fn pointer(&self) -> String {
        pointer_of(&self.segments)
    }
}

impl ArrayPart {
    /// The array.
    pub fn array(&self) -> &NpyArray {
        &self.body
    }
}

impl FilePart {
    /// The `filename` of its `Content-Disposition`, if any.
    pub fn filename(&self) -> Option<&str> {
        self.body.filename.as_deref()
    }

    /// Its contents.
    pub fn bytes(&self) -> &Bytes {
        &self.body.bytes
    }
}

/// A multipart request taken apart: the `request` JSON object (empty when there was no such
/// part), the NPY parts and the file parts, each in the order they came. Names are unique
/// across all three.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Parts {
    request: Map<String, Value>,
    has_request: bool,
    arrays: Vec<ArrayPart>,
    files: Vec<FilePart>,
}

impl Parts {
    /// Parts with this `request` object and no array or file yet (for callers that build
    /// requests without multipart, e.g. tests).
    pub fn new(request: Map<String, Value>) -> Self {
        Self {
            request,
            has_request: true,
            ..Self::default()
        }
    }

    /// The `request` part's object (empty when the part was absent).
    pub fn request(&self) -> &Map<String, Value> {
        &self.request
    }

    /// The NPY parts, in the order they came.
    pub fn arrays(&self) -> &[ArrayPart] {
        &self.arrays
    }

    /// The file parts, in the order they came.
    pub fn files(&self) -> &[FilePart] {
        &self.files
    }

    /// The NPY part of this name.
    pub fn array(&self, name: &str) -> Option<&NpyArray> {
        self.arrays
            .iter()
            .find(|p| p.name == name)
            .map(ArrayPart::array)
    }

    /// The file part of this name.
    pub fn file(&self, name: &str) -> Option<&FilePart> {
        self.files.iter().find(|p| p.name == name)
    }

    /// Bytes held by the NPY payloads and the files (for a memory budget).
    pub fn held_bytes(&self) -> usize {
        self.arrays
            .iter()
            .map(|p| p.array().payload().len())
            .chain(self.files.iter().map(|f| f.bytes().len()))
            .sum()
    }

    fn check_new_name(&self, name: &str) -> Result<Vec<String>, ApiError> {
        let segments = split_name(name)?;
        if name == REQUEST_PART && self.has_request
            || self.arrays.iter().any(|p| p.name == name)
            || self.files.iter().any(|p| p.name == name)
        {
            let pointer = if name == REQUEST_PART {
                String::new()
            } else {
                pointer_of(&segments)
            };
            return Err(ApiError::invalid(
                pointer,
                format!("part `{name}` appears more than once"),
            ));
        }
        Ok(segments)
    }

    /// Adds an NPY part.
    ///
    /// # Errors
    /// 422 for a bad or repeated name (see [`split_name`]).
    pub fn add_array(&mut self, name: &str, array: NpyArray) -> Result<(), ApiError> {
        let segments = self.check_new_name(name)?;
        self.arrays.push(Part::new(name, segments, array));
        Ok(())
    }

    /// Adds a file part.
    ///
    /// # Errors
    /// 422 for a bad or repeated name.
    pub fn add_file(
        &mut self,
        name: &str,
        filename: Option<&str>,
        bytes: Bytes,
    ) -> Result<(), ApiError> {
        let segments = self.check_new_name(name)?;
        self.files.push(Part::new(
            name,
            segments,
            FileBody {
                filename: filename.map(str::to_owned),
                bytes,
            },
        ));
        Ok(())
    }

    /// Adds one part of a multipart body: `request` is the JSON request; a part whose bytes
    /// start with the NPY magic (or are a piece of it, or that calls itself `.npy` or
    /// `application/x-npy`) is read as an NPY file; anything else is a file.
    ///
    /// # Errors
    /// 400 for a `request` part that is not JSON; 422 for a `request` part that is not an
    /// object, a bad or repeated name, or an NPY file that cannot be read (the pointer names
    /// the part).
    pub fn add_part(
        &mut self,
        name: &str,
        filename: Option<&str>,
        content_type: Option<&str>,
        bytes: Bytes,
    ) -> Result<(), ApiError> {
        if name == REQUEST_PART {
            self.check_new_name(name)?;
            let value: Value = serde_json::from_slice(&bytes).map_err(|e| {
                ApiError::malformed(
                    format!("the `request` part is not well-formed JSON: {e}"),
                    None,
                )
            })?;
            let Value::Object(map) = value else {
                return Err(ApiError::invalid(
                    "",
                    "the `request` part must be a JSON object",
                ));
            };
            self.request = map;
            self.has_request = true;
            return Ok(());
        }
        let declared_npy = filename.is_some_and(|f| f.to_ascii_lowercase().ends_with(".npy"))
            || content_type.is_some_and(|t| {
                t.eq_ignore_ascii_case("application/x-npy")
                    || t.eq_ignore_ascii_case("application/npy")
            });
        let looks_npy =
            bytes.starts_with(MAGIC) || (!bytes.is_empty() && MAGIC.starts_with(&bytes));
        if looks_npy || declared_npy {
            let segments = self.check_new_name(name)?;
            let array = NpyArray::parse(bytes).map_err(|e| npy_error(name, &segments, &e))?;
            self.arrays.push(Part::new(name, segments, array));
            return Ok(());
        }
        self.add_file(name, filename, bytes)
    }
}

/// The 422 for an NPY part that cannot be read.
pub(crate) fn npy_error(name: &str, segments: &[String], e: &NpyError) -> ApiError {
    ApiError::invalid(pointer_of(segments), format!("part `{name}`: {e}"))
}

/// A part's name split at its dots (`a.quaternions` → `["a", "quaternions"]`).
///
/// # Errors
/// 422 for an empty name or an empty segment (`a..b`, `.a`, `a.`).
pub fn split_name(name: &str) -> Result<Vec<String>, ApiError> {
    if name.is_empty() {
        return Err(ApiError::invalid("", "a part has an empty name"));
    }
    let segments: Vec<String> = name.split('.').map(str::to_owned).collect();
    if segments.iter().any(String::is_empty) {
        return Err(ApiError::invalid(
            pointer_of(&segments),
            format!("part name `{name}` has an empty segment (names are dotted JSON keys)"),
        ));
    }
    Ok(segments)
}

/// The JSON Pointer (RFC 6901) of a dotted name's segments.
pub fn pointer_of<S: AsRef<str>>(segments: &[S]) -> String {
    let mut out = String::new();
    for s in segments {
        out.push('/');
        out.push_str(&escape_token(s.as_ref()));
    }
    out
}

/// Polls a future once; `None` if it is not ready (it would have to wait for more input).
fn poll_now<F: Future>(future: F) -> Option<F::Output> {
    let mut future = std::pin::pin!(future);
    let mut cx = Context::from_waker(Waker::noop());
    match future.as_mut().poll(&mut cx) {
        Poll::Ready(v) => Some(v),
        Poll::Pending => None,
    }
}

fn malformed(e: impl std::fmt::Display) -> ApiError {
    ApiError::malformed_multipart(format!("malformed multipart/form-data body: {e}"))
}

fn ended_early() -> ApiError {
    malformed("the body ends before its closing boundary")
}

/// Takes a `multipart/form-data` body apart into [`Parts`] (see [`Parts::add_part`] for how
/// each part is read).
///
/// # Errors
/// 415 when `content_type` is not `multipart/form-data`; 400 when it has no boundary, the body
/// is not well-formed multipart, or the `request` part is not JSON; 422 for a part without a
/// name, a bad or repeated name, a `request` part that is not an object, or an NPY part that
/// cannot be read (truncated, wrong dtype, a shape its payload does not fill), its pointer
/// naming the part.
pub fn parse_multipart(body: Bytes, content_type: &str) -> Result<Parts, ApiError> {
    let boundary = multer::parse_boundary(content_type).map_err(|e| match e {
        multer::Error::NoMultipart | multer::Error::DecodeContentType(_) => {
            ApiError::unsupported_media_type(Some(content_type))
        }
        other => malformed(other),
    })?;
    let stream = futures_util::stream::once(std::future::ready(Ok::<Bytes, Infallible>(body)));
    let mut multipart = multer::Multipart::new(stream, boundary);
    let mut parts = Parts::default();
    loop {
        let field = poll_now(multipart.next_field())
            .ok_or_else(ended_early)?
            .map_err(malformed)?;
        let Some(mut field) = field else {
            break;
        };
        let name = field.name().map(str::to_owned);
        let filename = field.file_name().map(str::to_owned);
        let content_type = field.content_type().map(|m| m.essence_str().to_owned());
        let mut data: Option<Bytes> = None;
        let mut joined: Vec<u8> = Vec::new();
        while let Some(chunk) = poll_now(field.chunk())
            .ok_or_else(ended_early)?
            .map_err(malformed)?
        {
            // With the whole body in one buffer a part is one chunk; join only if not.
            match data.take() {
                None if joined.is_empty() => data = Some(chunk),
                first => {
                    if let Some(first) = first {
                        joined.extend_from_slice(&first);
                    }
                    joined.extend_from_slice(&chunk);
                }
            }
        }
        drop(field);
        let data = data.unwrap_or_else(|| Bytes::from(joined));
        let Some(name) = name else {
            return Err(ApiError::invalid(
                "",
                "a part has no name (Content-Disposition: form-data; name=\"…\")",
            ));
        };
        parts.add_part(&name, filename.as_deref(), content_type.as_deref(), data)?;
    }
    Ok(parts)
}

/// Whether `key` is a top-level key of the request: in the `request` part, or the first
/// segment of a part's name. The pipeline uses it to tell a single request from a list
/// (`problems`, `frames`).
pub fn has_key(parts: &Parts, key: &str) -> bool {
    parts.request.contains_key(key)
        || parts
            .arrays
            .iter()
            .map(|p| &p.segments)
            .chain(parts.files.iter().map(|f| &f.segments))
            .any(|s| s.first().is_some_and(|first| first == key))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::api::binary::npy::{Dtype, Version, write_npy};
    use axum::http::StatusCode;

    const CT: &str = "multipart/form-data; boundary=XyZ";

    fn body(parts: &[(&str, Option<&str>, &[u8])]) -> Bytes {
        let mut out = Vec::new();
        for (name, filename, data) in parts {
            out.extend_from_slice(b"--XyZ\r\n");
            let disp = match filename {
                Some(f) => {
                    format!("Content-Disposition: form-data; name=\"{name}\"; filename=\"{f}\"\r\n")
                }
                None => format!("Content-Disposition: form-data; name=\"{name}\"\r\n"),
            };
            out.extend_from_slice(disp.as_bytes());
            out.extend_from_slice(b"\r\n");
            out.extend_from_slice(data);
            out.extend_from_slice(b"\r\n");
        }
        out.extend_from_slice(b"--XyZ--\r\n");
        Bytes::from(out)
    }

    fn npy(values: &[f64], shape: &[usize]) -> Vec<u8> {
        write_npy(Version::V1, Dtype::F8Le, false, shape, values).unwrap()
    }

    #[test]
    fn request_arrays_and_files_are_told_apart() {
        let q = npy(&[1.0, 0.0, 0.0, 0.0], &[1, 4]);
        let b = body(&[
            ("request", None, br#"{"a": {"scalar_last": true}}"#),
            ("a.quaternions", Some("qa.npy"), &q),
            ("reference", Some("gt.txt"), b"1 2 3\n"),
        ]);
        let parts = parse_multipart(b, CT).unwrap();
        assert_eq!(parts.request()["a"]["scalar_last"], Value::Bool(true));
        assert_eq!(parts.arrays().len(), 1);
        assert_eq!(parts.arrays()[0].pointer(), "/a/quaternions");
        assert_eq!(parts.array("a.quaternions").unwrap().shape(), &[1, 4]);
        let f = parts.file("reference").unwrap();
        assert_eq!(f.filename(), Some("gt.txt"));
        assert_eq!(&f.bytes()[..], b"1 2 3\n");
        assert!(has_key(&parts, "a"));
        assert!(has_key(&parts, "reference"));
        assert!(!has_key(&parts, "quaternions"));
        assert_eq!(parts.held_bytes(), 32 + 6);
    }

    #[test]
    fn an_npy_part_is_a_slice_of_the_parsed_buffer_not_a_copy_per_part() {
        let q = npy(&[1.0, 2.0, 3.0], &[3]);
        let parts = parse_multipart(body(&[("w", None, &q)]), CT).unwrap();
        let a = parts.array("w").unwrap();
        assert_eq!(a.iter().collect::<Vec<_>>(), vec![1.0, 2.0, 3.0]);
    }

    #[test]
    fn no_request_part_is_an_empty_request() {
        let parts = parse_multipart(body(&[]), CT).unwrap();
        assert!(parts.request().is_empty());
        assert!(parts.arrays().is_empty());
    }

    #[test]
    fn a_request_part_that_is_not_json_is_400_and_not_an_object_is_422() {
        let e = parse_multipart(body(&[("request", None, b"{nope")]), CT).unwrap_err();
        assert_eq!(e.status, StatusCode::BAD_REQUEST);
        assert!(
            e.problem.detail.contains("`request` part"),
            "{}",
            e.problem.detail
        );
        let e = parse_multipart(body(&[("request", None, b"[1]")]), CT).unwrap_err();
        assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(e.problem.errors[0].pointer, "");
    }

    #[test]
    fn repeated_and_malformed_names_are_422_naming_the_part() {
        let q = npy(&[1.0], &[1]);
        let e = parse_multipart(body(&[("a.w", None, &q), ("a.w", None, b"x")]), CT).unwrap_err();
        assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(e.problem.errors[0].pointer, "/a/w");
        assert!(e.problem.errors[0].message.contains("more than once"));
        let e = parse_multipart(
            body(&[("request", None, b"{}"), ("request", None, b"{}")]),
            CT,
        )
        .unwrap_err();
        assert_eq!(e.problem.errors[0].pointer, "");
        for (name, pointer) in [("a..b", "/a//b"), (".a", "//a"), ("a.", "/a/")] {
            let e = parse_multipart(body(&[(name, None, &q)]), CT).unwrap_err();
            assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY, "{name}");
            assert_eq!(e.problem.errors[0].pointer, pointer, "{name}");
        }
        let parts = parse_multipart(body(&[("a/b~c", None, &q)]), CT).unwrap();
        assert_eq!(parts.arrays()[0].pointer(), "/a~1b~0c");
    }

    #[test]
    fn a_truncated_npy_part_is_422_naming_the_part() {
        let q = npy(&[1.0, 2.0], &[2]);
        let e = parse_multipart(body(&[("weights", None, &q[..q.len() - 3])]), CT).unwrap_err();
        assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(e.problem.errors[0].pointer, "/weights");
        assert!(
            e.problem.errors[0]
                .message
                .starts_with("part `weights`: truncated")
        );
        let e = parse_multipart(body(&[("weights", None, &q[..4])]), CT).unwrap_err();
        assert_eq!(e.problem.errors[0].pointer, "/weights");
        let e = parse_multipart(body(&[("weights", Some("w.npy"), b"hello")]), CT).unwrap_err();
        assert!(e.problem.errors[0].message.contains("not an NPY file"));
    }

    #[test]
    fn a_part_without_a_name_is_422() {
        let raw = b"--XyZ\r\nContent-Disposition: form-data\r\n\r\nabc\r\n--XyZ--\r\n";
        let e = parse_multipart(Bytes::from_static(raw), CT).unwrap_err();
        assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY);
    }

    #[test]
    fn broken_framing_is_400_and_a_wrong_media_type_415() {
        for raw in [
            &b""[..],
            b"--XyZ\r\nContent-Disposition: form-data; name=\"a\"\r\n\r\nabc",
            b"--XyZ\r\nContent-Disposition: form-data; name=\"a\"\r\n",
            b"garbage",
        ] {
            let e = parse_multipart(Bytes::copy_from_slice(raw), CT).unwrap_err();
            assert_eq!(
                e.status,
                StatusCode::BAD_REQUEST,
                "{:?}",
                String::from_utf8_lossy(raw)
            );
        }
        let e = parse_multipart(body(&[]), "multipart/form-data").unwrap_err();
        assert_eq!(e.status, StatusCode::BAD_REQUEST);
        let e = parse_multipart(body(&[]), "application/json").unwrap_err();
        assert_eq!(e.status, StatusCode::UNSUPPORTED_MEDIA_TYPE);
    }
}

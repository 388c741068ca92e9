//! `multipart/form-data` request bodies (RFC 7578, RFC 2046 §5.1) taken apart in the received
//! buffer into [`Parts`]: the `request` JSON part, NPY parts by their dotted names, and other
//! parts as files (api.md "Binary arrays — NPY in multipart/form-data").
//!
//! One pass: the delimiter `\r\n--boundary` is searched with `memchr`'s `memmem` (SIMD), except
//! over an NPY file followed by the delimiter where its header says it ends (its payload is
//! not scanned), and each part's headers are read where they lie. Nothing is copied: every part is a [`Bytes`] slice of
//! the body. An NPY part's `f8` payload is aligned and made native-endian in place before the
//! buffer is shared ([`NpyLayout::align_in_place`]), so that the fields it fills can view it.

use super::npy::{MAGIC, NpyArray, NpyError, NpyLayout};
use crate::api::error::{ApiError, escape_token};
use bytes::{Bytes, BytesMut};
use serde_json::{Map, Value};
use std::ops::Range;

/// The name of the part that carries the JSON request.
pub const REQUEST_PART: &str = "request";

/// The longest header block of one part: a name, a file name and a content type fit in a
/// fraction of it; more is not a form a client writes.
const MAX_HEADER_BYTES: usize = 16 << 10;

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

    /// Sets the `request` part from its bytes.
    ///
    /// # Errors
    /// 400 for a part that is not JSON, 422 for one that is not an object or comes twice.
    fn set_request(&mut self, bytes: &[u8]) -> Result<(), ApiError> {
        self.check_new_name(REQUEST_PART)?;
        let value: Value = serde_json::from_slice(bytes).map_err(|e| {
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
        Ok(())
    }

    /// Adds one part of a multipart body (its bytes as a buffer of their own): `request` is the
    /// JSON request; a part whose bytes start with the NPY magic (or are a piece of it, or that
    /// calls itself `.npy` or `application/x-npy`) is read as an NPY file; anything else is a
    /// file.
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
        match kind_of(name, filename, content_type, &bytes) {
            Kind::Request => self.set_request(&bytes),
            Kind::Npy => {
                let segments = self.check_new_name(name)?;
                let array = NpyArray::parse(bytes).map_err(|e| npy_error(name, &segments, &e))?;
                self.arrays.push(Part::new(name, segments, array));
                Ok(())
            }
            Kind::File => self.add_file(name, filename, bytes),
        }
    }
}

/// What a part is, from its name, its declared file name and type, and its first bytes.
enum Kind {
    Request,
    Npy,
    File,
}

fn kind_of(name: &str, filename: Option<&str>, content_type: Option<&str>, bytes: &[u8]) -> Kind {
    if name == REQUEST_PART {
        return Kind::Request;
    }
    let declared_npy = filename.is_some_and(|f| f.to_ascii_lowercase().ends_with(".npy"))
        || content_type.is_some_and(|t| {
            t.eq_ignore_ascii_case("application/x-npy") || t.eq_ignore_ascii_case("application/npy")
        });
    let looks_npy = bytes.starts_with(MAGIC) || (!bytes.is_empty() && MAGIC.starts_with(bytes));
    if looks_npy || declared_npy {
        Kind::Npy
    } else {
        Kind::File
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

fn malformed(e: impl std::fmt::Display) -> ApiError {
    ApiError::malformed_multipart(format!("malformed multipart/form-data body: {e}"))
}

fn ended_early() -> ApiError {
    malformed("the body ends before its closing boundary")
}

/// The `boundary` parameter of a `multipart/form-data` content type.
///
/// # Errors
/// 415 for another media type (or one that does not parse), 400 without a boundary.
pub fn boundary_of(content_type: &str) -> Result<String, ApiError> {
    let mime: mime::Mime = content_type
        .parse()
        .map_err(|_| ApiError::unsupported_media_type(Some(content_type)))?;
    if mime.type_() != mime::MULTIPART || mime.subtype() != mime::FORM_DATA {
        return Err(ApiError::unsupported_media_type(Some(content_type)));
    }
    match mime.get_param(mime::BOUNDARY) {
        Some(b) if !b.as_str().is_empty() && b.as_str().len() <= 200 => Ok(b.as_str().to_owned()),
        _ => Err(malformed("the content type has no boundary parameter")),
    }
}

/// One part as found in the body: its headers and where its content lies.
struct RawPart {
    name: Option<String>,
    filename: Option<String>,
    content_type: Option<String>,
    content: Range<usize>,
}

/// The parts of `body` delimited by `boundary`, in order.
fn split_parts(body: &[u8], boundary: &str) -> Result<Vec<RawPart>, ApiError> {
    let mut delimiter = Vec::with_capacity(boundary.len() + 4);
    delimiter.extend_from_slice(b"\r\n--");
    delimiter.extend_from_slice(boundary.as_bytes());
    let finder = memchr::memmem::Finder::new(&delimiter);
    // The first delimiter may open the body (no CRLF before it); anything before it is a
    // preamble, ignored (RFC 2046 §5.1.1).
    let first = delimiter.get(2..).unwrap_or_default();
    let mut pos = if body.starts_with(first) {
        first.len()
    } else {
        finder.find(body).ok_or_else(ended_early)? + delimiter.len()
    };
    let mut parts = Vec::new();
    loop {
        let rest = body.get(pos..).unwrap_or_default();
        if rest.starts_with(b"--") {
            return Ok(parts); // the close delimiter; an epilogue is ignored
        }
        // Transport padding, then the line break that ends the delimiter line.
        let padding = rest
            .iter()
            .take_while(|&&c| c == b' ' || c == b'\t')
            .count();
        let after = rest.get(padding..).unwrap_or_default();
        if after.is_empty() {
            return Err(ended_early());
        }
        if !after.starts_with(b"\r\n") {
            return Err(malformed("a boundary line does not end in CRLF"));
        }
        let headers_start = pos + padding + 2;
        let headers_and_rest = body.get(headers_start..).unwrap_or_default();
        let (headers, content_start) = if headers_and_rest.starts_with(b"\r\n") {
            (&b""[..], headers_start + 2)
        } else {
            let window = headers_and_rest
                .get(..MAX_HEADER_BYTES.min(headers_and_rest.len()))
                .unwrap_or_default();
            let end = memchr::memmem::find(window, b"\r\n\r\n").ok_or_else(|| {
                if window.len() < MAX_HEADER_BYTES {
                    ended_early()
                } else {
                    malformed(format!(
                        "a part's headers are longer than {MAX_HEADER_BYTES} bytes"
                    ))
                }
            })?;
            (
                window.get(..end).unwrap_or_default(),
                headers_start + end + 4,
            )
        };
        // An NPY file says how long it is: where the delimiter follows it, the part ends there,
        // and its payload needs no scan. Anything else is scanned for the delimiter.
        let content = body.get(content_start..).unwrap_or_default();
        let declared = content
            .starts_with(MAGIC)
            .then(|| NpyLayout::file_len(content))
            .flatten()
            .filter(|&n| {
                content
                    .get(n..)
                    .is_some_and(|rest| rest.starts_with(&delimiter))
            });
        let content_len = match declared {
            Some(n) => n,
            None => finder.find(content).ok_or_else(ended_early)?,
        };
        let mut part = read_headers(headers)?;
        part.content = content_start..content_start + content_len;
        parts.push(part);
        pos = content_start + content_len + delimiter.len();
    }
}

/// The name, file name and content type of a part's header block.
fn read_headers(block: &[u8]) -> Result<RawPart, ApiError> {
    let mut part = RawPart {
        name: None,
        filename: None,
        content_type: None,
        content: 0..0,
    };
    let text =
        std::str::from_utf8(block).map_err(|_| malformed("a part's headers are not UTF-8"))?;
    for line in text.split("\r\n").filter(|l| !l.is_empty()) {
        let Some((name, value)) = line.split_once(':') else {
            return Err(malformed(format!("a header line has no colon: {line:?}")));
        };
        let value = value.trim();
        if name.trim().eq_ignore_ascii_case("content-disposition") {
            for (key, param) in parameters(value) {
                if key.eq_ignore_ascii_case("name") {
                    part.name = Some(param);
                } else if key.eq_ignore_ascii_case("filename") {
                    part.filename = Some(param);
                }
            }
        } else if name.trim().eq_ignore_ascii_case("content-type") {
            let essence = value.split(';').next().unwrap_or("").trim();
            part.content_type = Some(essence.to_ascii_lowercase());
        }
    }
    Ok(part)
}

/// The `key=value` parameters after the first `;` of a header value; quoted values are
/// unquoted (a backslash escapes the next character).
fn parameters(value: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut rest = match value.split_once(';') {
        Some((_, r)) => r,
        None => return out,
    };
    loop {
        rest = rest.trim_start_matches([' ', '\t', ';']);
        let Some(eq) = rest.find('=') else {
            return out;
        };
        let key = rest.get(..eq).unwrap_or("").trim().to_owned();
        rest = rest.get(eq + 1..).unwrap_or("").trim_start();
        let mut param = String::new();
        if let Some(quoted) = rest.strip_prefix('"') {
            let mut chars = quoted.char_indices();
            let mut end = quoted.len();
            while let Some((i, c)) = chars.next() {
                match c {
                    '\\' => {
                        if let Some((_, next)) = chars.next() {
                            param.push(next);
                        }
                    }
                    '"' => {
                        end = i + 1;
                        break;
                    }
                    c => param.push(c),
                }
            }
            rest = quoted.get(end..).unwrap_or("");
        } else {
            let end = rest.find(';').unwrap_or(rest.len());
            param.push_str(rest.get(..end).unwrap_or("").trim());
            rest = rest.get(end..).unwrap_or("");
        }
        out.push((key, param));
    }
}

/// Takes a `multipart/form-data` body apart into [`Parts`] (see [`Parts::add_part`] for how
/// each part is read), in place: the parts are slices of `body`.
///
/// # Errors
/// 415 when `content_type` is not `multipart/form-data`; 400 when it has no boundary, the body
/// is not well-formed multipart, or the `request` part is not JSON; 422 for a part without a
/// name, a bad or repeated name, a `request` part that is not an object, or an NPY part that
/// cannot be read (truncated, wrong dtype, a shape its payload does not fill), its pointer
/// naming the part.
pub fn parse_multipart(body: Bytes, content_type: &str) -> Result<Parts, ApiError> {
    let boundary = boundary_of(content_type)?;
    // The buffer is the request's own (one reader); a shared one is copied once.
    let mut body = body
        .try_into_mut()
        .unwrap_or_else(|shared| BytesMut::from(&shared[..]));
    let raw = split_parts(&body, &boundary)?;
    let mut parts = Parts::default();
    let mut arrays: Vec<(String, Vec<String>, Range<usize>, NpyLayout)> = Vec::new();
    let mut files: Vec<(RawPart, Vec<String>)> = Vec::new();
    let mut seen: Vec<String> = Vec::new();
    for part in raw {
        let Some(name) = part.name.clone() else {
            return Err(ApiError::invalid(
                "",
                "a part has no name (Content-Disposition: form-data; name=\"…\")",
            ));
        };
        let content = body.get_mut(part.content.clone()).unwrap_or_default();
        match kind_of(
            &name,
            part.filename.as_deref(),
            part.content_type.as_deref(),
            content,
        ) {
            Kind::Request => parts.set_request(content)?,
            Kind::Npy => {
                let segments = new_name(&parts, &mut seen, &name)?;
                let mut layout =
                    NpyLayout::read(content).map_err(|e| npy_error(&name, &segments, &e))?;
                layout.align_in_place(content);
                arrays.push((name, segments, part.content, layout));
            }
            Kind::File => {
                let segments = new_name(&parts, &mut seen, &name)?;
                files.push((part, segments));
            }
        }
    }
    let body = body.freeze();
    for (name, segments, range, layout) in arrays {
        let array = layout.array(&body.slice(range));
        parts.arrays.push(Part::new(&name, segments, array));
    }
    for (part, segments) in files {
        let name = part.name.unwrap_or_default();
        parts.files.push(Part::new(
            &name,
            segments,
            FileBody {
                filename: part.filename,
                bytes: body.slice(part.content),
            },
        ));
    }
    Ok(parts)
}

/// The segments of a part's name, checked as [`Parts::check_new_name`] checks it and against the
/// names `seen` so far in this body (the parts are added to `parts` once the body is shared).
fn new_name(parts: &Parts, seen: &mut Vec<String>, name: &str) -> Result<Vec<String>, ApiError> {
    let segments = parts.check_new_name(name)?;
    if seen.iter().any(|n| n == name) {
        return Err(ApiError::invalid(
            pointer_of(&segments),
            format!("part `{name}` appears more than once"),
        ));
    }
    seen.push(name.to_owned());
    Ok(segments)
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
    }

    #[test]
    fn f8_payloads_are_aligned_native_views_of_the_body_at_every_offset() {
        let values = [1.0, 2.0, 3.0, -4.5];
        for dtype in [Dtype::F8Le, Dtype::F8Be] {
            for pad in 0..8 {
                // A name of `pad` extra letters moves the payload by `pad` bytes in the body.
                let name = format!("w{}", "x".repeat(pad));
                let file = write_npy(Version::V1, dtype, false, &[4], &values).unwrap();
                let b = body(&[(&name, None, &file)]);
                let (start, end) = (b.as_ptr() as usize, b.as_ptr() as usize + b.len());
                let parts = parse_multipart(b, CT).unwrap();
                let a = parts.array(&name).unwrap();
                let block = a.block::<f64>(None).unwrap();
                assert!(block.is_view(), "{dtype:?} pad {pad}");
                let at = block.as_ptr() as usize;
                assert!(at >= start && at < end, "a view of the body itself");
                assert_eq!(block.to_vec(), values);
            }
        }
    }

    #[test]
    fn headers_are_read_case_blind_with_quoted_names_padding_and_a_preamble() {
        let raw = b"preamble\r\n--XyZ  \r\ncontent-disposition: form-data; NAME=\"a \\\"b\\\".c\"; filename=x.npy\r\nContent-Type: Application/X-NPY; q=1\r\n\r\n\x93NUMPY\r\n--XyZ\r\n\r\nno headers\r\n--XyZ--\r\nepilogue";
        let e = parse_multipart(Bytes::from_static(raw), CT).unwrap_err();
        assert_eq!(
            e.status,
            StatusCode::UNPROCESSABLE_ENTITY,
            "{:?}",
            e.problem
        );
        // The first part is read (a name with quotes) and is a truncated NPY file; the second
        // has no name.
        assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(e.problem.errors[0].pointer, "/a \"b\"/c");
        let raw = b"--XyZ\r\nContent-Disposition: form-data; name=w\r\n\r\nabc\r\n--XyZ--";
        let parts = parse_multipart(Bytes::from_static(raw), CT).unwrap();
        assert_eq!(&parts.file("w").unwrap().bytes()[..], b"abc");
    }

    #[test]
    fn an_npy_part_ends_where_its_header_says_even_with_the_delimiter_in_its_payload() {
        // A payload whose bytes happen to hold "\r\n--XyZ": a scan would cut the file there.
        let mut payload = Vec::new();
        payload.extend_from_slice(b"\r\n--XyZ");
        payload.resize(64, b'!');
        let values: Vec<f64> = payload
            .chunks(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect();
        let file = npy(&values, &[8]);
        let parts = parse_multipart(body(&[("w", None, &file), ("v", None, &file)]), CT).unwrap();
        for name in ["w", "v"] {
            let got = parts.array(name).unwrap().to_vec();
            assert_eq!(got.len(), 8);
            assert!(
                got.iter()
                    .zip(&values)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            );
        }
        // A file that claims more than is there is scanned, and found truncated.
        let mut short = npy(&[1.0; 8], &[8]);
        short.truncate(short.len() - 8);
        let e = parse_multipart(body(&[("w", None, &short)]), CT).unwrap_err();
        assert_eq!(e.problem.errors[0].pointer, "/w");
        assert!(e.problem.errors[0].message.contains("truncated"), "{e:?}");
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
        let e = parse_multipart(body(&[("a.w", None, &q), ("a.w", None, &q)]), CT).unwrap_err();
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
            b"--XyZ\r\nContent-Disposition: form-data; name=\"a\"\r\nabc",
            b"--XyZ",
            b"--XyZ junk\r\n\r\n\r\n--XyZ--",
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
        let long = format!(
            "--XyZ\r\nX-Long: {}\r\n\r\nabc\r\n--XyZ--",
            "y".repeat(MAX_HEADER_BYTES)
        );
        let e = parse_multipart(Bytes::from(long), CT).unwrap_err();
        assert_eq!(e.status, StatusCode::BAD_REQUEST);
        assert!(
            e.problem.detail.contains("headers are longer"),
            "{}",
            e.problem.detail
        );
        let e = parse_multipart(body(&[]), "multipart/form-data").unwrap_err();
        assert_eq!(e.status, StatusCode::BAD_REQUEST);
        let e = parse_multipart(body(&[]), "application/json").unwrap_err();
        assert_eq!(e.status, StatusCode::UNSUPPORTED_MEDIA_TYPE);
        let e = parse_multipart(body(&[]), "multipart/form-data; boundary=\"XyZ\"").unwrap();
        assert!(e.arrays().is_empty());
    }
}

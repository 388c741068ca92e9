//! NPY payloads aligned as a multipart body arrives: while the body is copied into its one
//! buffer, the header of each NPY part is lengthened by the few spaces (at most 7) that put its
//! payload at an address that is a multiple of 8, so that the fields it fills can view it in
//! place, with no second pass over the payload ([`super::npy::NpyLayout::align_in_place`] moves
//! what is still misaligned, e.g. a body that came in one frame).
//!
//! numpy pads the header dict with spaces and a final `\n` to a multiple of 64 bytes; more
//! spaces before the `\n`, with the header length updated, is the same file to every reader.
//! The aligner follows the framing only as far as it understands it: anything unexpected stops
//! it, and the parser of the whole body ([`super::multipart::parse_multipart`]) judges the body.

use super::npy::{MAGIC, NpyLayout};

/// Follows a multipart body in its buffer and pads NPY headers (see the module doc).
#[derive(Debug)]
pub struct Aligner {
    /// `\r\n--boundary`.
    delimiter: Vec<u8>,
    /// Where in the buffer the next step looks.
    pos: usize,
    state: State,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// Before the first delimiter (a preamble may come first).
    Start,
    /// Just after a delimiter: the close `--`, or padding and the line break.
    AfterDelimiter,
    /// In a part's headers, which start at `pos`.
    Headers,
    /// At a part's content.
    Content,
    /// In a part that is not an NPY file (or not one to trust): up to the next delimiter.
    Scan,
    /// In an NPY payload that ends at `pos`.
    Skip,
    /// Nothing more to do (the end, or something unexpected).
    Done,
}

/// The longest NPY header the aligner reads (numpy's own limit).
const MAX_NPY_HEADER: usize = super::npy::MAX_HEADER_LEN + 12;

impl Aligner {
    /// An aligner for a body of this boundary.
    pub fn new(boundary: &str) -> Self {
        let mut delimiter = Vec::with_capacity(boundary.len() + 4);
        delimiter.extend_from_slice(b"\r\n--");
        delimiter.extend_from_slice(boundary.as_bytes());
        Self {
            delimiter,
            pos: 0,
            state: State::Start,
        }
    }

    /// The most bytes [`Aligner::advance`] adds to a body of `parts` parts at most: its buffer
    /// should have room for them.
    pub fn slack(parts: usize) -> usize {
        parts * 7
    }

    /// Goes over what has arrived in `buf` since the last call, padding every NPY header whose
    /// payload would start at a misaligned address (the buffer should not move afterwards:
    /// reserve the body's length and [`Aligner::slack`] first).
    pub fn advance(&mut self, buf: &mut Vec<u8>) {
        while self.step(buf) {}
    }

    /// One step; false when it must wait for more of the body (or is done).
    fn step(&mut self, buf: &mut Vec<u8>) -> bool {
        let delimiter = self.delimiter.len();
        let rest = buf.get(self.pos..).unwrap_or_default();
        match self.state {
            State::Done => false,
            State::Start => {
                let first = self.delimiter.get(2..).unwrap_or_default();
                if rest.len() < first.len() {
                    return false;
                }
                if rest.starts_with(first) {
                    self.pos += first.len();
                    self.state = State::AfterDelimiter;
                    return true;
                }
                self.state = State::Scan;
                true
            }
            State::AfterDelimiter => {
                let padding = rest
                    .iter()
                    .take_while(|&&c| c == b' ' || c == b'\t')
                    .count();
                match rest.get(padding..padding + 2) {
                    _ if rest.starts_with(b"--") => {
                        self.state = State::Done;
                        false
                    }
                    Some(b"\r\n") => {
                        self.pos += padding + 2;
                        self.state = State::Headers;
                        true
                    }
                    Some(_) => {
                        self.state = State::Done;
                        false
                    }
                    None => false,
                }
            }
            State::Headers => {
                if rest.starts_with(b"\r\n") {
                    self.pos += 2;
                    self.state = State::Content;
                    return true;
                }
                match memchr::memmem::find(rest, b"\r\n\r\n") {
                    Some(end) => {
                        self.pos += end + 4;
                        self.state = State::Content;
                        true
                    }
                    None => false,
                }
            }
            State::Content => {
                if rest.len() < MAGIC.len() + 6 {
                    return false;
                }
                if !rest.starts_with(MAGIC) {
                    self.state = State::Scan;
                    return true;
                }
                let Some(file_len) = NpyLayout::file_len(rest) else {
                    // Not all of the header is here yet, or it is not one to read.
                    if rest.len() > MAX_NPY_HEADER {
                        self.state = State::Scan;
                        return true;
                    }
                    return false;
                };
                let start = self.pos;
                let padded = pad_header(buf, start);
                self.pos = start + file_len + padded;
                self.state = State::Skip;
                true
            }
            State::Skip => {
                if rest.len() < delimiter {
                    return false;
                }
                if rest.starts_with(&self.delimiter) {
                    self.pos += delimiter;
                    self.state = State::AfterDelimiter;
                } else {
                    self.state = State::Scan;
                }
                true
            }
            State::Scan => match memchr::memmem::find(rest, &self.delimiter) {
                Some(at) => {
                    self.pos += at + delimiter;
                    self.state = State::AfterDelimiter;
                    true
                }
                None => {
                    // Keep the tail that may be the start of a delimiter split across frames.
                    self.pos += rest.len().saturating_sub(delimiter - 1);
                    false
                }
            },
        }
    }
}

/// Pads the header of the NPY file that starts at `start` of `buf` (whole in `buf`: the caller
/// has read its length) with the spaces that align its `f8` payload, before the header's final
/// `\n`, updating the header length; the number of bytes added (0 when it is aligned, not `f8`,
/// or not a header to touch).
fn pad_header(buf: &mut Vec<u8>, start: usize) -> usize {
    let Some(file) = buf.get(start..) else {
        return 0;
    };
    let Ok(layout) = NpyLayout::read_header(file) else {
        return 0;
    };
    if layout.itemsize() != 8 {
        return 0;
    }
    let payload = start + layout.payload_start();
    let misaligned = (buf.as_ptr() as usize + payload) % 8;
    if misaligned == 0 || buf.get(payload - 1) != Some(&b'\n') {
        return 0;
    }
    let pad = 8 - misaligned;
    let Some(length) = layout.lengthened_header(pad) else {
        return 0;
    };
    // The header length, then the spaces before the '\n'.
    if let Some(field) = buf.get_mut(start + 8..start + 8 + length.len()) {
        field.copy_from_slice(&length);
    }
    buf.splice(payload - 1..payload - 1, std::iter::repeat_n(b' ', pad));
    pad
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::api::binary::multipart::parse_multipart;
    use crate::api::binary::npy::{Dtype, Version, write_npy};
    use bytes::Bytes;

    const CT: &str = "multipart/form-data; boundary=XyZ";

    fn body(parts: &[(String, Vec<u8>)]) -> Vec<u8> {
        let mut out = Vec::new();
        for (name, data) in parts {
            out.extend_from_slice(b"--XyZ\r\n");
            out.extend_from_slice(
                format!("Content-Disposition: form-data; name=\"{name}\"\r\n\r\n").as_bytes(),
            );
            out.extend_from_slice(data);
            out.extend_from_slice(b"\r\n");
        }
        out.extend_from_slice(b"--XyZ--\r\n");
        out
    }

    #[test]
    fn payloads_arriving_in_any_frames_end_up_aligned_and_read_the_same() {
        let values: Vec<f64> = (0..40).map(|i| f64::from(i) * 1.25 - 7.0).collect();
        for version in Version::ALL {
            for dtype in [Dtype::F8Le, Dtype::F8Be, Dtype::F4Le] {
                for pad in 0..8 {
                    let file = write_npy(version, dtype, false, &[10, 4], &values).unwrap();
                    let parts = vec![
                        (format!("a.quaternions{}", "x".repeat(pad)), file.clone()),
                        ("request".to_owned(), b"{}".to_vec()),
                        (format!("b.q{}", "y".repeat(7 - pad)), file),
                    ];
                    let whole = body(&parts);
                    for frame in [1, 7, 64, 100, 4096] {
                        let mut buf = Vec::with_capacity(whole.len() + Aligner::slack(3));
                        let mut aligner = Aligner::new("XyZ");
                        for chunk in whole.chunks(frame) {
                            buf.extend_from_slice(chunk);
                            aligner.advance(&mut buf);
                        }
                        let start = buf.as_ptr() as usize;
                        // Every f8 payload is aligned in the buffer itself, before the parse.
                        let magics: Vec<usize> = memchr::memmem::find_iter(&buf, MAGIC).collect();
                        assert_eq!(magics.len(), 2);
                        for m in magics {
                            let layout = NpyLayout::read_header(&buf[m..]).unwrap();
                            let at = start + m + layout.payload_start();
                            assert!(
                                dtype.itemsize() != 8 || at.is_multiple_of(8),
                                "{pad} {frame}"
                            );
                        }
                        let parsed = parse_multipart(Bytes::from(buf), CT).unwrap();
                        for p in parsed.arrays() {
                            let a = p.array();
                            let want: Vec<f64> = if dtype.itemsize() == 4 {
                                values.iter().map(|&v| f64::from(v as f32)).collect()
                            } else {
                                values.clone()
                            };
                            assert_eq!(a.to_vec(), want, "{version:?} {dtype:?} {pad} {frame}");
                            if dtype.itemsize() == 8 {
                                let at = a.payload().as_ptr() as usize;
                                assert_eq!((at - start) % 8, 0, "aligned by the aligner");
                                assert_eq!(at % 8, 0);
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn anything_unexpected_stops_the_aligner_and_leaves_the_body_as_it_came() {
        for raw in [
            &b"garbage\r\n--XyZ\r\nno colon\r\n\r\n\x93NUMPY"[..],
            b"--XyZ\r\n\r\n\x93NUMPY\x01\x00\xff\xff{",
            b"--XyZ junk",
            b"--XyZ--\r\n",
        ] {
            let mut buf = raw.to_vec();
            let mut aligner = Aligner::new("XyZ");
            aligner.advance(&mut buf);
            assert_eq!(buf, raw, "{:?}", String::from_utf8_lossy(raw));
        }
    }
}

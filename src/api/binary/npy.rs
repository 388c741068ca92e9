//! NPY files (numpy's `.npy`, format 1.0, 2.0 and 3.0): a reader that validates the header and
//! reads float arrays straight from the received buffer, and a writer of headers byte for byte
//! as numpy writes them. The format is numpy's NEP 1 ("A simple file format for NumPy arrays")
//! as implemented in `numpy/lib/_format_impl.py` (`_write_array_header`, `_wrap_header`,
//! `_read_array_header`).
//!
//! ```text
//! file    = "\x93NUMPY" major minor header_len header payload
//! 1.0     : header_len is a little-endian u16, the header latin-1
//! 2.0     : header_len is a little-endian u32, the header latin-1
//! 3.0     : header_len is a little-endian u32, the header UTF-8
//! header  = a Python dict literal {'descr': <str>, 'fortran_order': <bool>, 'shape': <tuple>}
//!           padded with spaces and a final '\n' so that 10 (or 12) + header_len ≡ 0 (mod 64)
//! payload = Π shape × itemsize bytes, in C (row-major) or Fortran (column-major) order
//! ```
//!
//! Only the four float dtypes of the contract are read: `<f8`, `>f8`, `<f4`, `>f4` (`<f4` values
//! are widened to f64 exactly). numpy names a dtype's byte order in its header as `<` or `>`
//! (`|` only for one-byte types, never `=`), so those four strings are all a float file from
//! numpy can say; integers, booleans, float16, complex, object and structured dtypes are refused
//! with a message naming the dtype.
//!
//! Nothing is allocated from what the header declares: the payload length is checked against
//! the shape (with overflow-checked arithmetic) before anything else, and the payload stays a
//! [`Bytes`] slice of the buffer it came in. A field takes it as a [`Block`]
//! ([`NpyArray::block`]): a view of the payload when it is native-endian `f8` in C order and
//! aligned (the multipart parser aligns and byte-swaps `f8` payloads in the received buffer,
//! [`NpyLayout::align_in_place`]), else one conversion loop in C order. NaN and infinities are
//! read as they are.

use crate::api::block::{Block, Element};
use bytes::Bytes;
use std::fmt;

/// The NPY magic string.
pub const MAGIC: &[u8; 6] = b"\x93NUMPY";

/// numpy aligns the start of the payload to this many bytes (`ARRAY_ALIGN`).
const ARRAY_ALIGN: usize = 64;

/// numpy's default `max_header_size` (`_MAX_HEADER_SIZE`): `numpy.load` refuses longer headers
/// without `allow_pickle`, so no array numpy itself would read needs more.
pub const MAX_HEADER_LEN: usize = 10_000;

/// numpy 2's `NPY_MAXDIMS`: no numpy array has more axes.
pub const MAX_NDIM: usize = 64;

/// Nesting allowed in a header literal: the dict, a tuple in it, a structured dtype's lists of
/// tuples. Deeper nesting is garbage, refused before it can exhaust the stack.
const MAX_LITERAL_DEPTH: usize = 16;

/// numpy's `GROWTH_AXIS_MAX_DIGITS`: headers leave room to rewrite the growth axis in place.
const GROWTH_AXIS_MAX_DIGITS: usize = 21;

/// The element types the service reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Dtype {
    /// `<f8`: little-endian IEEE double.
    F8Le,
    /// `>f8`: big-endian IEEE double.
    F8Be,
    /// `<f4`: little-endian IEEE single.
    F4Le,
    /// `>f4`: big-endian IEEE single.
    F4Be,
}

impl Dtype {
    /// All four, in the contract's order.
    pub const ALL: [Dtype; 4] = [Dtype::F8Le, Dtype::F8Be, Dtype::F4Le, Dtype::F4Be];

    /// The header's `descr` string.
    pub fn descr(self) -> &'static str {
        match self {
            Dtype::F8Le => "<f8",
            Dtype::F8Be => ">f8",
            Dtype::F4Le => "<f4",
            Dtype::F4Be => ">f4",
        }
    }

    /// Bytes per element.
    pub fn itemsize(self) -> usize {
        match self {
            Dtype::F8Le | Dtype::F8Be => 8,
            Dtype::F4Le | Dtype::F4Be => 4,
        }
    }

    fn from_descr(descr: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|d| d.descr() == descr)
    }

    /// `value` encoded in this dtype (f4 rounds to nearest).
    pub fn encode(self, value: f64, out: &mut Vec<u8>) {
        match self {
            Dtype::F8Le => out.extend_from_slice(&value.to_le_bytes()),
            Dtype::F8Be => out.extend_from_slice(&value.to_be_bytes()),
            #[allow(clippy::cast_possible_truncation)] // f4 files hold f32: rounding is the point
            Dtype::F4Le => out.extend_from_slice(&(value as f32).to_le_bytes()),
            #[allow(clippy::cast_possible_truncation)]
            Dtype::F4Be => out.extend_from_slice(&(value as f32).to_be_bytes()),
        }
    }
}

/// The NPY format versions numpy writes and reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Version {
    /// 1.0: u16 header length, latin-1 header.
    V1,
    /// 2.0: u32 header length, latin-1 header.
    V2,
    /// 3.0: u32 header length, UTF-8 header.
    V3,
}

impl Version {
    /// All three.
    pub const ALL: [Version; 3] = [Version::V1, Version::V2, Version::V3];

    /// `(major, minor)`.
    pub fn number(self) -> (u8, u8) {
        match self {
            Version::V1 => (1, 0),
            Version::V2 => (2, 0),
            Version::V3 => (3, 0),
        }
    }

    /// Bytes before the header: magic, version, header length.
    fn preamble_len(self) -> usize {
        match self {
            Version::V1 => 10,
            Version::V2 | Version::V3 => 12,
        }
    }
}

/// Why a part is not an NPY file the service can read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NpyError {
    /// The bytes do not start with the NPY magic.
    NotNpy,
    /// The file ends inside the preamble (magic, version, header length).
    TruncatedPreamble {
        /// Bytes present.
        len: usize,
    },
    /// A version other than 1.0, 2.0 or 3.0.
    UnsupportedVersion {
        /// Major version byte.
        major: u8,
        /// Minor version byte.
        minor: u8,
    },
    /// The declared header runs past the end of the file.
    TruncatedHeader {
        /// Header bytes declared.
        declared: usize,
        /// Bytes present after the preamble.
        available: usize,
    },
    /// The declared header is longer than [`MAX_HEADER_LEN`].
    HeaderTooLong {
        /// Header bytes declared.
        declared: usize,
    },
    /// A version 3.0 header that is not UTF-8.
    HeaderNotUtf8,
    /// The header is not a dict literal of the expected form.
    Header(String),
    /// A dtype other than the four float ones.
    Dtype(String),
    /// The shape is not a tuple of non-negative integers.
    Shape(String),
    /// Π shape × itemsize does not fit in memory addresses.
    TooLarge {
        /// The declared shape.
        shape: Vec<u64>,
    },
    /// The payload is not Π shape × itemsize bytes.
    PayloadLength {
        /// Bytes the header implies.
        expected: usize,
        /// Bytes present.
        actual: usize,
    },
}

impl fmt::Display for NpyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NpyError::NotNpy => write!(f, "not an NPY file (no \\x93NUMPY magic)"),
            NpyError::TruncatedPreamble { len } => write!(
                f,
                "truncated NPY file: {len} bytes, shorter than the magic, version and header length"
            ),
            NpyError::UnsupportedVersion { major, minor } => write!(
                f,
                "NPY format version {major}.{minor} is not supported (1.0, 2.0 or 3.0)"
            ),
            NpyError::TruncatedHeader {
                declared,
                available,
            } => write!(
                f,
                "truncated NPY file: the header declares {declared} bytes but only {available} follow"
            ),
            NpyError::HeaderTooLong { declared } => write!(
                f,
                "the NPY header declares {declared} bytes, more than the {MAX_HEADER_LEN} numpy reads"
            ),
            NpyError::HeaderNotUtf8 => write!(f, "the NPY 3.0 header is not UTF-8"),
            NpyError::Header(m) => write!(f, "bad NPY header: {m}"),
            NpyError::Dtype(m) => write!(f, "{m}"),
            NpyError::Shape(m) => write!(f, "bad NPY shape: {m}"),
            NpyError::TooLarge { shape } => {
                write!(f, "the NPY shape {} is too large", ShapeDisplay(shape))
            }
            NpyError::PayloadLength { expected, actual } => {
                if actual < expected {
                    write!(
                        f,
                        "truncated NPY file: the header implies {expected} payload bytes, {actual} are present"
                    )
                } else {
                    write!(
                        f,
                        "the NPY payload has {actual} bytes, the header implies {expected}"
                    )
                }
            }
        }
    }
}

impl std::error::Error for NpyError {}

/// A shape written as Python writes a tuple: `()`, `(5,)`, `(3, 4)`.
pub struct ShapeDisplay<'a, T>(pub &'a [T]);

impl<T: fmt::Display> fmt::Display for ShapeDisplay<'_, T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("(")?;
        for (i, d) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{d}")?;
        }
        if self.0.len() == 1 {
            f.write_str(",")?;
        }
        f.write_str(")")
    }
}

/// A float array read from an NPY file: its header, and the payload as a slice of the buffer it
/// arrived in.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    data: Bytes,
    dtype: Dtype,
    version: Version,
    fortran_order: bool,
    shape: Vec<usize>,
    /// Byte step of each axis for a C-order index (Fortran files step the other way).
    strides: Vec<usize>,
    len: usize,
}

/// An NPY file's header read and checked against its payload, with where the payload lies.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyLayout {
    dtype: Dtype,
    version: Version,
    fortran_order: bool,
    shape: Vec<usize>,
    len: usize,
    /// The payload's offset in the file.
    payload_start: usize,
}

impl NpyLayout {
    /// Reads the header of an NPY file and checks that the payload is exactly Π shape ×
    /// itemsize bytes.
    ///
    /// # Errors
    /// [`NpyError`] for anything but a complete version 1.0/2.0/3.0 file of one of the four
    /// float dtypes whose payload has exactly that length.
    pub fn read(file: &[u8]) -> Result<Self, NpyError> {
        let layout = Self::read_header(file)?;
        let expected = layout.len.saturating_mul(layout.itemsize()); // checked_len: it fits
        let actual = file.len().saturating_sub(layout.payload_start);
        if actual != expected {
            return Err(NpyError::PayloadLength { expected, actual });
        }
        Ok(layout)
    }

    /// Reads the header of an NPY file that starts `bytes` (which may end before its payload
    /// does, or go on past it).
    ///
    /// # Errors
    /// As [`NpyLayout::read`], but for the payload's length.
    pub fn read_header(bytes: &[u8]) -> Result<Self, NpyError> {
        let (version, header, payload_start) = split_header(bytes)?;
        let header = parse_header(header, version)?;
        let len = checked_len(&header.shape, header.dtype.itemsize())?;
        Ok(Self {
            dtype: header.dtype,
            version,
            fortran_order: header.fortran_order,
            shape: header.shape,
            len,
            payload_start,
        })
    }

    /// Bytes per element.
    pub fn itemsize(&self) -> usize {
        self.dtype.itemsize()
    }

    /// The header-length field (little-endian, after the magic and the version) of this file's
    /// header made `extra` bytes longer: `None` when it would not fit the field.
    pub fn lengthened_header(&self, extra: usize) -> Option<Vec<u8>> {
        let len = self.payload_start - self.version.preamble_len() + extra;
        match self.version {
            Version::V1 => u16::try_from(len).ok().map(|l| l.to_le_bytes().to_vec()),
            Version::V2 | Version::V3 => u32::try_from(len).ok().map(|l| l.to_le_bytes().to_vec()),
        }
    }

    /// The length of the NPY file that starts `bytes` (which may go on past it), as its header
    /// declares it: `None` when the header cannot be read or the length does not fit.
    pub fn file_len(bytes: &[u8]) -> Option<usize> {
        let layout = Self::read_header(bytes).ok()?;
        layout
            .payload_start
            .checked_add(layout.len.checked_mul(layout.itemsize())?)
    }

    /// The payload's offset in the file.
    pub fn payload_start(&self) -> usize {
        self.payload_start
    }

    /// Makes an `f8` payload native-endian `f64`s aligned for reading in place, inside the file's
    /// own bytes: the payload moves back by the few bytes (at most 7) that put its address on a
    /// multiple of 8, over the end of the header that was just read, and a big-endian one is
    /// byte-swapped. `file` is the whole file, wherever it lies in memory; an `f4` payload is
    /// left as it is (widening needs room it does not have).
    pub fn align_in_place(&mut self, file: &mut [u8]) {
        if self.dtype.itemsize() != 8 {
            return;
        }
        let misalignment = (file.as_ptr() as usize + self.payload_start) % 8;
        // numpy pads the header to 64 bytes; a hand-written one may be shorter than the shift.
        if misalignment > 0 && self.payload_start >= misalignment + MAGIC.len() {
            let start = self.payload_start;
            file.copy_within(start.., start - misalignment);
            self.payload_start -= misalignment;
        }
        let native_is_little = cfg!(target_endian = "little");
        let little = self.dtype == Dtype::F8Le;
        if little != native_is_little {
            let end = self.payload_start + self.len * 8;
            if let Some(payload) = file.get_mut(self.payload_start..end) {
                for word in payload.chunks_exact_mut(8) {
                    word.reverse();
                }
            }
            self.dtype = if native_is_little {
                Dtype::F8Le
            } else {
                Dtype::F8Be
            };
        }
    }

    /// The array of this layout in `file` (the bytes the layout was read from, as a shared
    /// buffer), its payload a slice of it.
    pub fn array(self, file: &Bytes) -> NpyArray {
        let itemsize = self.dtype.itemsize();
        let end = self.payload_start + self.len * itemsize;
        let strides = strides(&self.shape, itemsize, self.fortran_order);
        NpyArray {
            data: file.slice(self.payload_start.min(file.len())..end.min(file.len())),
            dtype: self.dtype,
            version: self.version,
            fortran_order: self.fortran_order,
            shape: self.shape,
            strides,
            len: self.len,
        }
    }
}

/// Why an array does not fit the field it is given for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShapeMismatch {
    /// The shape the field needs, `None` standing for an axis of any length.
    pub expected: Vec<Option<usize>>,
}

impl fmt::Display for ShapeMismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let dims: Vec<String> = self
            .expected
            .iter()
            .map(|d| d.map_or_else(|| "N".to_owned(), |d| d.to_string()))
            .collect();
        ShapeDisplay(&dims).fmt(f)
    }
}

impl NpyArray {
    /// Parses an NPY file, keeping its payload as a slice of `file` (no copy).
    ///
    /// # Errors
    /// [`NpyError`] for anything but a complete version 1.0/2.0/3.0 file of one of the four
    /// float dtypes whose payload is exactly Π shape × itemsize bytes.
    pub fn parse(file: Bytes) -> Result<Self, NpyError> {
        Ok(NpyLayout::read(&file)?.array(&file))
    }

    /// The shape (empty for a 0-d array).
    pub fn shape(&self) -> &[usize] {
        &self.shape
    }

    /// The element type.
    pub fn dtype(&self) -> Dtype {
        self.dtype
    }

    /// The file's format version.
    pub fn version(&self) -> Version {
        self.version
    }

    /// Whether the payload is in Fortran (column-major) order.
    pub fn fortran_order(&self) -> bool {
        self.fortran_order
    }

    /// The number of elements, Π shape (1 for a 0-d array).
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the array has no element.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The payload bytes.
    pub fn payload(&self) -> &Bytes {
        &self.data
    }

    /// The element at byte `offset` of the payload, widened to f64.
    #[inline]
    fn read_at(&self, offset: usize) -> f64 {
        match self.dtype {
            Dtype::F8Le => self.bytes(offset).map_or(f64::NAN, f64::from_le_bytes),
            Dtype::F8Be => self.bytes(offset).map_or(f64::NAN, f64::from_be_bytes),
            Dtype::F4Le => self
                .bytes(offset)
                .map_or(f64::NAN, |b| f64::from(f32::from_le_bytes(b))),
            Dtype::F4Be => self
                .bytes(offset)
                .map_or(f64::NAN, |b| f64::from(f32::from_be_bytes(b))),
        }
    }

    /// The `N` bytes of an element at `offset`.
    #[inline]
    fn bytes<const N: usize>(&self, offset: usize) -> Option<[u8; N]> {
        self.data
            .get(offset..offset.checked_add(N)?)?
            .try_into()
            .ok()
    }

    /// Every element in C order, widened to f64.
    pub fn to_vec(&self) -> Vec<f64> {
        let mut out = vec![0.0; self.len];
        self.copy_c_order(0, 0, &mut out);
        out
    }

    /// Writes the elements of the sub-array from `axis` on, starting at byte `offset`, into
    /// `out` in C order (the last index fastest), whatever the file's order and dtype.
    fn copy_c_order(&self, axis: usize, offset: usize, out: &mut [f64]) {
        let shape = self.shape.get(axis..).unwrap_or_default();
        let strides = self.strides.get(axis..).unwrap_or_default();
        if !self.fortran_order {
            let itemsize = self.dtype.itemsize();
            for (k, o) in out.iter_mut().enumerate() {
                *o = self.read_at(offset + k * itemsize);
            }
            return;
        }
        // Fortran order: walk the C order with an odometer of indices, stepping each axis's
        // byte stride.
        let mut index = vec![0usize; shape.len()];
        let mut at = offset;
        for o in out.iter_mut() {
            *o = self.read_at(at);
            for d in (0..shape.len()).rev() {
                let (Some(i), Some(&n), Some(&s)) =
                    (index.get_mut(d), shape.get(d), strides.get(d))
                else {
                    break;
                };
                *i += 1;
                at += s;
                if *i < n {
                    break;
                }
                at -= n * s;
                *i = 0;
            }
        }
    }

    /// The array (or, with `item`, its slice `item` along the first axis: a list's problem) as
    /// a block of `E`: a view of the payload when it is native-endian `f8` in C order and
    /// aligned, else one conversion loop.
    ///
    /// # Errors
    /// When the shape (after the item's axis) is not (N, `E::SHAPE`…).
    pub fn block<E: Element>(&self, item: Option<usize>) -> Result<Block<E>, ShapeMismatch> {
        let (axis, offset) = self.item_start(item);
        let shape = self.shape.get(axis..).unwrap_or_default();
        let fits = shape.len() == E::SHAPE.len() + 1
            && shape.get(1..).is_some_and(|rest| rest == E::SHAPE);
        if !fits {
            let mut expected = vec![shape.first().copied()];
            expected.extend(E::SHAPE.iter().map(|&d| Some(d)));
            return Err(ShapeMismatch { expected });
        }
        let n = shape.first().copied().unwrap_or(0);
        let count = n * E::SHAPE.iter().product::<usize>();
        let native = if cfg!(target_endian = "little") {
            Dtype::F8Le
        } else {
            Dtype::F8Be
        };
        if self.dtype == native && !self.fortran_order {
            let bytes = self.data.slice(offset..offset + count * 8);
            if let Some(view) = Block::view(bytes) {
                return Ok(view);
            }
        }
        let mut out = vec![E::zeroed(); n];
        self.copy_c_order(axis, offset, bytemuck::cast_slice_mut(&mut out));
        Ok(out.into())
    }

    /// The array (or its slice `item`) as exactly one value of shape `shape`, in C order.
    ///
    /// # Errors
    /// When the shape is not `shape`.
    pub fn exact(&self, item: Option<usize>, shape: &[usize]) -> Result<Vec<f64>, ShapeMismatch> {
        let (axis, offset) = self.item_start(item);
        if self.shape.get(axis..).unwrap_or_default() != shape {
            return Err(ShapeMismatch {
                expected: shape.iter().map(|&d| Some(d)).collect(),
            });
        }
        let mut out = vec![0.0; shape.iter().product()];
        self.copy_c_order(axis, offset, &mut out);
        Ok(out)
    }

    /// The first axis and byte offset of the whole array, or of slice `item` of the first axis.
    fn item_start(&self, item: Option<usize>) -> (usize, usize) {
        match item {
            None => (0, 0),
            Some(i) => (1, i * self.strides.first().copied().unwrap_or(0)),
        }
    }
}

/// Π shape, and a check that Π (non-zero dims) × itemsize fits in an `isize` (so that every
/// byte offset and stride below fits in a `usize`, even for shapes with a zero axis).
fn checked_len(shape: &[usize], itemsize: usize) -> Result<usize, NpyError> {
    let too_large = || NpyError::TooLarge {
        shape: shape.iter().map(|&d| d as u64).collect(),
    };
    let mut nonzero = itemsize;
    let mut len = 1usize;
    for &d in shape {
        len = len.saturating_mul(d);
        if d != 0 {
            nonzero = nonzero.checked_mul(d).ok_or_else(too_large)?;
        }
    }
    if nonzero > isize::MAX as usize {
        return Err(too_large());
    }
    Ok(len)
}

/// Byte strides for C-order indices. Saturating products are exact here: [`checked_len`] has
/// proved that the product of all non-zero axes times itemsize fits.
fn strides(shape: &[usize], itemsize: usize, fortran_order: bool) -> Vec<usize> {
    let mut out = vec![0usize; shape.len()];
    let mut step = itemsize;
    if fortran_order {
        for (s, &d) in out.iter_mut().zip(shape) {
            *s = step;
            step = step.saturating_mul(d.max(1));
        }
    } else {
        for (s, &d) in out.iter_mut().zip(shape).rev() {
            *s = step;
            step = step.saturating_mul(d.max(1));
        }
    }
    out
}

/// The version, the header bytes and the offset of the payload.
fn split_header(file: &[u8]) -> Result<(Version, &[u8], usize), NpyError> {
    if file.len() < 8 {
        return Err(if MAGIC.starts_with(file) {
            NpyError::TruncatedPreamble { len: file.len() }
        } else {
            NpyError::NotNpy
        });
    }
    if !file.starts_with(MAGIC) {
        return Err(NpyError::NotNpy);
    }
    let (major, minor) = match file.get(6..8) {
        Some(&[a, b]) => (a, b),
        _ => return Err(NpyError::TruncatedPreamble { len: file.len() }),
    };
    let version = match (major, minor) {
        (1, 0) => Version::V1,
        (2, 0) => Version::V2,
        (3, 0) => Version::V3,
        _ => return Err(NpyError::UnsupportedVersion { major, minor }),
    };
    let truncated = || NpyError::TruncatedPreamble { len: file.len() };
    let declared = match version {
        Version::V1 => {
            let b: [u8; 2] = file
                .get(8..10)
                .and_then(|s| s.try_into().ok())
                .ok_or_else(truncated)?;
            usize::from(u16::from_le_bytes(b))
        }
        Version::V2 | Version::V3 => {
            let b: [u8; 4] = file
                .get(8..12)
                .and_then(|s| s.try_into().ok())
                .ok_or_else(truncated)?;
            usize::try_from(u32::from_le_bytes(b)).unwrap_or(usize::MAX)
        }
    };
    let start = version.preamble_len();
    let available = file.len().saturating_sub(start);
    if declared > MAX_HEADER_LEN {
        return Err(NpyError::HeaderTooLong { declared });
    }
    if declared > available {
        return Err(NpyError::TruncatedHeader {
            declared,
            available,
        });
    }
    let header = file
        .get(start..start + declared)
        .ok_or(NpyError::TruncatedHeader {
            declared,
            available,
        })?;
    Ok((version, header, start + declared))
}

/// The three header entries.
#[derive(Debug)]
struct Header {
    dtype: Dtype,
    fortran_order: bool,
    shape: Vec<usize>,
}

/// A Python literal as numpy's headers use them (`ast.literal_eval` of a dict).
#[derive(Debug, Clone, PartialEq)]
enum Literal {
    Str(String),
    /// An integer, as written (sign and digits), so that huge values can be reported.
    Int(i128),
    /// An integer that does not fit an i128.
    BigInt,
    Float,
    Bool(bool),
    None,
    Tuple(Vec<Literal>),
    List(Vec<Literal>),
    Dict(Vec<(Literal, Literal)>),
}

impl Literal {
    fn kind(&self) -> &'static str {
        match self {
            Literal::Str(_) => "a string",
            Literal::Int(_) | Literal::BigInt => "an integer",
            Literal::Float => "a float",
            Literal::Bool(_) => "a boolean",
            Literal::None => "None",
            Literal::Tuple(_) => "a tuple",
            Literal::List(_) => "a list",
            Literal::Dict(_) => "a dict",
        }
    }
}

fn parse_header(bytes: &[u8], version: Version) -> Result<Header, NpyError> {
    if version == Version::V3 && std::str::from_utf8(bytes).is_err() {
        return Err(NpyError::HeaderNotUtf8);
    }
    let mut p = LiteralParser {
        s: bytes,
        pos: 0,
        utf8: version == Version::V3,
    };
    p.skip_ws();
    let dict = p.value(0)?;
    p.skip_ws();
    if p.pos != bytes.len() {
        return Err(NpyError::Header(format!(
            "unexpected text after the dict at byte {}",
            p.pos
        )));
    }
    let Literal::Dict(entries) = dict else {
        return Err(NpyError::Header(format!(
            "the header is {}, not a dict",
            dict.kind()
        )));
    };
    let mut descr = None;
    let mut fortran = None;
    let mut shape = None;
    for (k, v) in entries {
        let Literal::Str(k) = k else {
            return Err(NpyError::Header(format!(
                "a key is {}, not a string",
                k.kind()
            )));
        };
        let slot = match k.as_str() {
            "descr" => &mut descr,
            "fortran_order" => &mut fortran,
            "shape" => &mut shape,
            _ => return Err(NpyError::Header(format!("unexpected key '{k}'"))),
        };
        if slot.is_some() {
            return Err(NpyError::Header(format!("key '{k}' appears twice")));
        }
        *slot = Some(v);
    }
    let descr = descr.ok_or_else(|| NpyError::Header("missing key 'descr'".to_owned()))?;
    let fortran =
        fortran.ok_or_else(|| NpyError::Header("missing key 'fortran_order'".to_owned()))?;
    let shape = shape.ok_or_else(|| NpyError::Header("missing key 'shape'".to_owned()))?;
    let dtype = dtype_of(&descr)?;
    let Literal::Bool(fortran_order) = fortran else {
        return Err(NpyError::Header(format!(
            "'fortran_order' is {}, not True or False",
            fortran.kind()
        )));
    };
    let shape = shape_of(&shape)?;
    Ok(Header {
        dtype,
        fortran_order,
        shape,
    })
}

fn dtype_of(descr: &Literal) -> Result<Dtype, NpyError> {
    const ACCEPTED: &str = "only <f8, >f8, <f4 and >f4 arrays are accepted";
    match descr {
        Literal::Str(s) => Dtype::from_descr(s).ok_or_else(|| {
            let what = match s.trim_start_matches(['<', '>', '|', '=']) {
                k if k.starts_with('i') || k.starts_with('u') => "an integer",
                k if k.starts_with('b') || k == "?" => "a boolean",
                "f2" | "e" => "a float16",
                k if k.starts_with('f') || k.starts_with('d') => "a float",
                k if k.starts_with('c') => "a complex",
                "O" => "an object",
                k if k.starts_with('U') || k.starts_with('S') || k.starts_with('a') => "a string",
                k if k.starts_with('V') => "a void",
                k if k.starts_with('M') || k.starts_with('m') => "a datetime",
                _ => "an unsupported",
            };
            NpyError::Dtype(format!(
                "{what} array (dtype '{}'): {ACCEPTED}",
                s.escape_debug()
            ))
        }),
        Literal::List(_) => Err(NpyError::Dtype(format!(
            "a structured array (a record dtype): {ACCEPTED}"
        ))),
        other => Err(NpyError::Header(format!(
            "'descr' is {}, not a dtype string",
            other.kind()
        ))),
    }
}

fn shape_of(shape: &Literal) -> Result<Vec<usize>, NpyError> {
    let Literal::Tuple(dims) = shape else {
        return Err(NpyError::Shape(format!("{}, not a tuple", shape.kind())));
    };
    if dims.len() > MAX_NDIM {
        return Err(NpyError::Shape(format!(
            "{} axes, more than numpy's {MAX_NDIM}",
            dims.len()
        )));
    }
    let mut out = Vec::with_capacity(dims.len());
    for d in dims {
        match d {
            Literal::Int(v) if *v < 0 => {
                return Err(NpyError::Shape(format!("negative dimension {v}")));
            }
            Literal::Int(v) => match usize::try_from(*v) {
                Ok(v) => out.push(v),
                Err(_) => {
                    return Err(NpyError::Shape(format!(
                        "dimension {v} does not fit in memory addresses"
                    )));
                }
            },
            Literal::BigInt => {
                return Err(NpyError::Shape(
                    "a dimension does not fit in memory addresses".to_owned(),
                ));
            }
            other => {
                return Err(NpyError::Shape(format!(
                    "a dimension is {}, not an integer",
                    other.kind()
                )));
            }
        }
    }
    Ok(out)
}

/// A recursive-descent parser of the Python literals `ast.literal_eval` would accept in an NPY
/// header: strings without escapes, integers, floats (only to name them in errors), `True`,
/// `False`, `None`, tuples, lists and dicts, with trailing commas.
struct LiteralParser<'a> {
    s: &'a [u8],
    pos: usize,
    utf8: bool,
}

impl LiteralParser<'_> {
    fn peek(&self) -> Option<u8> {
        self.s.get(self.pos).copied()
    }

    fn skip_ws(&mut self) {
        while matches!(self.peek(), Some(b' ' | b'\t' | b'\n' | b'\r' | b'\x0c')) {
            self.pos += 1;
        }
    }

    fn err(&self, what: &str) -> NpyError {
        NpyError::Header(format!("{what} at byte {}", self.pos))
    }

    fn value(&mut self, depth: usize) -> Result<Literal, NpyError> {
        if depth > MAX_LITERAL_DEPTH {
            return Err(self.err("nesting too deep"));
        }
        self.skip_ws();
        match self.peek() {
            None => Err(self.err("unexpected end of header")),
            Some(q @ (b'\'' | b'"')) => self.string(q),
            Some(b'(') => {
                self.pos += 1;
                let (items, trailing_comma) = self.items(b')', depth)?;
                // `(x)` is x itself, `(x,)` a tuple of one.
                if items.len() == 1 && !trailing_comma {
                    Ok(items.into_iter().next().unwrap_or(Literal::None))
                } else {
                    Ok(Literal::Tuple(items))
                }
            }
            Some(b'[') => {
                self.pos += 1;
                Ok(Literal::List(self.items(b']', depth)?.0))
            }
            Some(b'{') => {
                self.pos += 1;
                self.dict(depth)
            }
            Some(b'-' | b'+' | b'0'..=b'9' | b'.') => self.number(),
            Some(c) if c.is_ascii_alphabetic() || c == b'_' => {
                let start = self.pos;
                while self
                    .peek()
                    .is_some_and(|c| c.is_ascii_alphanumeric() || c == b'_')
                {
                    self.pos += 1;
                }
                match self.s.get(start..self.pos) {
                    Some(b"True") => Ok(Literal::Bool(true)),
                    Some(b"False") => Ok(Literal::Bool(false)),
                    Some(b"None") => Ok(Literal::None),
                    _ => Err(NpyError::Header(format!("unexpected name at byte {start}"))),
                }
            }
            Some(_) => Err(self.err("unexpected character")),
        }
    }

    /// Comma-separated values up to `close`; whether a comma followed the last one.
    fn items(&mut self, close: u8, depth: usize) -> Result<(Vec<Literal>, bool), NpyError> {
        let mut items = Vec::new();
        let mut trailing = false;
        loop {
            self.skip_ws();
            if self.peek() == Some(close) {
                self.pos += 1;
                return Ok((items, trailing));
            }
            if !items.is_empty() && !trailing {
                return Err(self.err("expected ',' or a closing bracket"));
            }
            items.push(self.value(depth + 1)?);
            self.skip_ws();
            trailing = self.peek() == Some(b',');
            if trailing {
                self.pos += 1;
            }
        }
    }

    fn dict(&mut self, depth: usize) -> Result<Literal, NpyError> {
        let mut entries = Vec::new();
        let mut comma = true;
        loop {
            self.skip_ws();
            if self.peek() == Some(b'}') {
                self.pos += 1;
                return Ok(Literal::Dict(entries));
            }
            if !comma {
                return Err(self.err("expected ',' or '}'"));
            }
            let key = self.value(depth + 1)?;
            self.skip_ws();
            if self.peek() != Some(b':') {
                return Err(self.err("expected ':'"));
            }
            self.pos += 1;
            let value = self.value(depth + 1)?;
            entries.push((key, value));
            self.skip_ws();
            comma = self.peek() == Some(b',');
            if comma {
                self.pos += 1;
            }
        }
    }

    fn string(&mut self, quote: u8) -> Result<Literal, NpyError> {
        self.pos += 1;
        let start = self.pos;
        loop {
            match self.peek() {
                None | Some(b'\n') => return Err(self.err("unterminated string")),
                Some(b'\\') => return Err(self.err("escape sequences are not supported")),
                Some(c) if c == quote => break,
                Some(_) => self.pos += 1,
            }
        }
        let raw = self.s.get(start..self.pos).unwrap_or_default();
        self.pos += 1;
        let text = if self.utf8 {
            String::from_utf8_lossy(raw).into_owned()
        } else {
            raw.iter().map(|&b| char::from(b)).collect() // latin-1
        };
        Ok(Literal::Str(text))
    }

    fn number(&mut self) -> Result<Literal, NpyError> {
        let start = self.pos;
        if matches!(self.peek(), Some(b'-' | b'+')) {
            self.pos += 1;
        }
        let digits_start = self.pos;
        let mut float = false;
        while let Some(c) = self.peek() {
            match c {
                b'0'..=b'9' => {}
                b'.' | b'e' | b'E' => float = true,
                b'+' | b'-' if float => {}
                b'_' => return Err(self.err("digit separators are not supported")),
                _ => break,
            }
            self.pos += 1;
        }
        let text = self.s.get(start..self.pos).unwrap_or_default();
        let digits = self.s.get(digits_start..self.pos).unwrap_or_default();
        if digits.is_empty() || !digits.iter().any(u8::is_ascii_digit) {
            return Err(NpyError::Header(format!("bad number at byte {start}")));
        }
        if float {
            return Ok(Literal::Float);
        }
        if digits.len() > 1 && digits.first() == Some(&b'0') && digits.iter().any(|&d| d != b'0') {
            return Err(NpyError::Header(format!(
                "leading zeros in a number at byte {start}"
            )));
        }
        let text = std::str::from_utf8(text).unwrap_or("");
        Ok(text.parse::<i128>().map_or(Literal::BigInt, Literal::Int))
    }
}

/// The NPY header (magic, version, length and the padded dict) of an array, byte for byte as
/// numpy ≥ 1.23 writes it with `numpy.lib.format.write_array(f, a, version=…)`:
///
/// ```text
/// {'descr': '<f8', 'fortran_order': False, 'shape': (3, 4), }
/// ```
///
/// followed by 21 − len(repr(growth axis)) spaces (the growth axis is the first, or the last
/// for Fortran order; none for a 0-d array), then spaces and '\n' so that the payload starts
/// at a multiple of 64 bytes (a full 64 when it already would).
pub fn npy_header(version: Version, descr: &str, fortran_order: bool, shape: &[usize]) -> Vec<u8> {
    let mut dict = format!(
        "{{'descr': '{descr}', 'fortran_order': {}, 'shape': {}, }}",
        if fortran_order { "True" } else { "False" },
        ShapeDisplay(shape)
    );
    let growth = if fortran_order {
        shape.last()
    } else {
        shape.first()
    };
    if let Some(g) = growth {
        let digits = g.to_string().len();
        dict.extend(std::iter::repeat_n(
            ' ',
            GROWTH_AXIS_MAX_DIGITS.saturating_sub(digits),
        ));
    }
    let hlen = dict.len() + 1;
    let pre = version.preamble_len();
    let padlen = ARRAY_ALIGN - (pre + hlen) % ARRAY_ALIGN;
    let total = hlen + padlen;
    let mut out = Vec::with_capacity(pre + total);
    out.extend_from_slice(MAGIC);
    let (major, minor) = version.number();
    out.extend_from_slice(&[major, minor]);
    match version {
        Version::V1 => {
            out.extend_from_slice(&u16::try_from(total).unwrap_or(u16::MAX).to_le_bytes());
        }
        Version::V2 | Version::V3 => {
            out.extend_from_slice(&u32::try_from(total).unwrap_or(u32::MAX).to_le_bytes());
        }
    }
    out.extend_from_slice(dict.as_bytes());
    out.extend(std::iter::repeat_n(b' ', padlen));
    out.push(b'\n');
    out
}

/// A whole NPY file of `values` (given in C order) in any of the four dtypes, either order and
/// any version, with the header numpy writes. For tests and clients building requests.
///
/// # Errors
/// When `values.len()` is not Π shape.
pub fn write_npy(
    version: Version,
    dtype: Dtype,
    fortran_order: bool,
    shape: &[usize],
    values: &[f64],
) -> Result<Vec<u8>, NpyError> {
    let itemsize = dtype.itemsize();
    let len = checked_len(shape, itemsize)?;
    if len != values.len() {
        return Err(NpyError::PayloadLength {
            expected: len.saturating_mul(itemsize),
            actual: values.len().saturating_mul(itemsize),
        });
    }
    let mut out = npy_header(version, dtype.descr(), fortran_order, shape);
    out.reserve(len * itemsize);
    if fortran_order && shape.len() > 1 {
        // Walk the Fortran order (first index fastest) and read each value's C position.
        let c_strides = strides(shape, 1, false);
        let mut index = vec![0usize; shape.len()];
        for _ in 0..len {
            let c: usize = index.iter().zip(&c_strides).map(|(i, s)| i * s).sum();
            dtype.encode(values.get(c).copied().unwrap_or(f64::NAN), &mut out);
            for (i, &n) in index.iter_mut().zip(shape) {
                *i += 1;
                if *i < n {
                    break;
                }
                *i = 0;
            }
        }
    } else {
        for &v in values {
            dtype.encode(v, &mut out);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(header: &str, payload: &[u8]) -> Bytes {
        let mut out = Vec::new();
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&[1, 0]);
        out.extend_from_slice(&u16::try_from(header.len()).unwrap().to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(payload);
        Bytes::from(out)
    }

    fn err(header: &str, payload: &[u8]) -> NpyError {
        NpyArray::parse(file(header, payload)).unwrap_err()
    }

    /// A C-order header of this `descr` (as Python source) and `shape`.
    fn header(descr: &str, shape: &str) -> String {
        format!("{{'descr': {descr}, 'fortran_order': False, 'shape': {shape}}}")
    }

    #[test]
    fn numpy_header_syntax_variants_are_read() {
        let one = 1.5f64.to_le_bytes();
        for h in [
            "{'descr': '<f8', 'fortran_order': False, 'shape': (1,), }          \n",
            "{\"descr\":\"<f8\",\"fortran_order\":False,\"shape\":(1,)}",
            "{ 'shape' : ( 1 , ) , 'fortran_order' : True , 'descr' : '<f8' }\n",
        ] {
            let a = NpyArray::parse(file(h, &one)).unwrap();
            assert_eq!(a.shape(), &[1]);
            assert_eq!(a.to_vec(), vec![1.5]);
        }
        let scalar = NpyArray::parse(file(
            "{'descr': '<f8', 'fortran_order': False, 'shape': (), }\n",
            &one,
        ))
        .unwrap();
        assert_eq!(scalar.shape(), &[] as &[usize]);
        assert_eq!(scalar.len(), 1);
        assert_eq!(scalar.to_vec(), vec![1.5]);
        assert_eq!(scalar.exact(None, &[]), Ok(vec![1.5]));
    }

    #[test]
    fn a_parenthesised_integer_is_not_a_tuple() {
        let e = err(
            "{'descr': '<f8', 'fortran_order': False, 'shape': (1)}",
            &[0; 8],
        );
        assert!(
            matches!(e, NpyError::Shape(ref m) if m.contains("an integer, not a tuple")),
            "{e}"
        );
    }

    #[test]
    fn missing_extra_and_repeated_keys_are_refused() {
        let cases = [
            (
                "{'descr': '<f8', 'shape': (1,)}",
                "missing key 'fortran_order'",
            ),
            (
                "{'fortran_order': False, 'shape': (1,)}",
                "missing key 'descr'",
            ),
            (
                "{'descr': '<f8', 'fortran_order': False}",
                "missing key 'shape'",
            ),
            (
                "{'descr': '<f8', 'fortran_order': False, 'shape': (1,), 'x': 1}",
                "unexpected key 'x'",
            ),
            (
                "{'descr': '<f8', 'descr': '<f8', 'fortran_order': False, 'shape': (1,)}",
                "appears twice",
            ),
        ];
        for (h, want) in cases {
            let e = err(h, &[0; 8]);
            assert!(e.to_string().contains(want), "{h}: {e}");
        }
    }

    #[test]
    fn garbage_headers_are_refused_without_panicking() {
        for h in [
            "",
            "{",
            "}",
            "[1, 2]",
            "{'descr' '<f8'}",
            "{'descr': '<f8' 'fortran_order': False}",
            "{'descr': '<f8', 'fortran_order': false, 'shape': (1,)}",
            "{'descr': '<f8', 'fortran_order': 0, 'shape': (1,)}",
            "{'descr': '<f8', 'fortran_order': False, 'shape': (1,)} trailing",
            "{'descr': '<f\\x38', 'fortran_order': False, 'shape': (1,)}",
            "{'descr': '<f8, 'fortran_order': False, 'shape': (1,)}",
            "{'descr': '<f8', 'fortran_order': False, 'shape': (1_0,)}",
            "{'descr': '<f8', 'fortran_order': False, 'shape': (01,)}",
            "{'descr': '<f8', 'fortran_order': False, 'shape': (1,,)}",
            "{(((((((((((((((((((((((((((((((((((((((((((((((",
        ] {
            let e = err(h, &[0; 8]);
            assert!(
                matches!(e, NpyError::Header(_) | NpyError::Shape(_)),
                "{h}: {e:?}"
            );
        }
    }

    #[test]
    fn negative_float_and_boolean_dimensions_are_refused() {
        for (shape, want) in [
            ("(-1,)", "negative dimension -1"),
            ("(2.0,)", "a float, not an integer"),
            ("(True,)", "a boolean, not an integer"),
            ("('2',)", "a string, not an integer"),
            ("[2]", "a list, not a tuple"),
            (
                "(99999999999999999999999999999999999999999999,)",
                "does not fit",
            ),
            ("(18446744073709551616,)", "does not fit"),
        ] {
            let e = err(&header("'<f8'", shape), &[0; 8]);
            assert!(
                matches!(e, NpyError::Shape(ref m) if m.contains(want)),
                "{shape}: {e}"
            );
        }
    }

    #[test]
    fn a_shape_whose_product_overflows_is_too_large_not_an_allocation() {
        let big = usize::MAX / 2 + 1;
        for shape in [
            format!("({big}, 4)"),
            format!("({big},)"),
            "(4294967296, 4294967296)".into(),
        ] {
            let e = err(&header("'<f8'", &shape), &[]);
            assert!(matches!(e, NpyError::TooLarge { .. }), "{shape}");
        }
        // A zero axis makes the array empty, but the other axes must still be addressable.
        let h = format!("{{'descr': '<f8', 'fortran_order': True, 'shape': (0, {big})}}");
        assert!(matches!(err(&h, &[]), NpyError::TooLarge { .. }));
        let h = "{'descr': '<f8', 'fortran_order': True, 'shape': (0, 1000000)}";
        let a = NpyArray::parse(file(h, &[])).unwrap();
        assert!(a.is_empty());
        assert!(a.to_vec().is_empty());
    }

    #[test]
    fn a_huge_declared_shape_with_a_small_payload_is_a_length_error() {
        let h = "{'descr': '<f8', 'fortran_order': False, 'shape': (1099511627776,)}";
        assert_eq!(
            err(h, &[0; 16]),
            NpyError::PayloadLength {
                expected: 8 << 40,
                actual: 16
            }
        );
    }

    #[test]
    fn truncated_files_name_what_is_missing() {
        let full = write_npy(Version::V1, Dtype::F8Le, false, &[2], &[1.0, 2.0]).unwrap();
        let at = |n: usize| NpyArray::parse(Bytes::copy_from_slice(&full[..n])).unwrap_err();
        assert_eq!(at(0), NpyError::TruncatedPreamble { len: 0 });
        assert_eq!(at(5), NpyError::TruncatedPreamble { len: 5 });
        assert_eq!(at(9), NpyError::TruncatedPreamble { len: 9 });
        assert!(matches!(
            at(30),
            NpyError::TruncatedHeader {
                declared: 118,
                available: 20
            }
        ));
        assert_eq!(
            at(128),
            NpyError::PayloadLength {
                expected: 16,
                actual: 0
            }
        );
        assert_eq!(
            at(136),
            NpyError::PayloadLength {
                expected: 16,
                actual: 8
            }
        );
        let mut longer = full.clone();
        longer.push(0);
        assert_eq!(
            NpyArray::parse(Bytes::from(longer)).unwrap_err(),
            NpyError::PayloadLength {
                expected: 16,
                actual: 17
            }
        );
        assert_eq!(
            NpyArray::parse(Bytes::from_static(b"\x93NUMPZ\x01\x00")).unwrap_err(),
            NpyError::NotNpy
        );
        assert_eq!(
            NpyArray::parse(Bytes::from_static(b"\x93NUMPY\x01\x01\x00\x00")).unwrap_err(),
            NpyError::UnsupportedVersion { major: 1, minor: 1 }
        );
    }

    #[test]
    fn a_header_length_past_the_limit_is_refused_before_reading_it() {
        let mut f = Vec::from(&MAGIC[..]);
        f.extend_from_slice(&[2, 0]);
        f.extend_from_slice(&u32::MAX.to_le_bytes());
        assert_eq!(
            NpyArray::parse(Bytes::from(f)).unwrap_err(),
            NpyError::HeaderTooLong {
                declared: u32::MAX as usize
            }
        );
    }

    #[test]
    fn a_version_3_header_must_be_utf8() {
        let mut f = Vec::from(&MAGIC[..]);
        let h = b"{'descr': '<f\xff', 'fortran_order': False, 'shape': ()}";
        f.extend_from_slice(&[3, 0]);
        f.extend_from_slice(&u32::try_from(h.len()).unwrap().to_le_bytes());
        f.extend_from_slice(h);
        assert_eq!(
            NpyArray::parse(Bytes::from(f)).unwrap_err(),
            NpyError::HeaderNotUtf8
        );
    }

    #[test]
    fn other_dtypes_are_refused_by_kind() {
        for (descr, want) in [
            ("'<i8'", "an integer array"),
            ("'|b1'", "a boolean array"),
            ("'<f2'", "a float16 array"),
            ("'=f8'", "a float array"),
            ("'<c16'", "a complex array"),
            ("'|O'", "an object array"),
            ("[('x', '<f8'), ('y', '<f8')]", "a structured array"),
        ] {
            let e = err(&header(descr, "(1,)"), &[0; 8]);
            assert!(
                matches!(e, NpyError::Dtype(ref m) if m.starts_with(want)),
                "{descr}: {e}"
            );
        }
    }

    #[test]
    fn fortran_order_is_read_in_c_order() {
        // [[1, 2, 3], [4, 5, 6]] stored column by column.
        let payload: Vec<u8> = [1.0f64, 4.0, 2.0, 5.0, 3.0, 6.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let a = NpyArray::parse(file(
            "{'descr': '<f8', 'fortran_order': True, 'shape': (2, 3), }",
            &payload,
        ))
        .unwrap();
        assert_eq!(a.to_vec(), vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let rows = a.block::<[f64; 3]>(None).unwrap();
        assert!(!rows.is_view(), "Fortran order is converted");
        assert_eq!(&rows[..], &[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
        // Row 1 of the first axis, as a list's problem takes it.
        assert_eq!(
            a.block::<f64>(Some(1)).unwrap().to_vec(),
            vec![4.0, 5.0, 6.0]
        );
        assert_eq!(a.exact(None, &[2, 3]).unwrap(), a.to_vec());
        assert_eq!(a.block::<[f64; 4]>(None).unwrap_err().to_string(), "(2, 4)");
        assert_eq!(a.exact(None, &[3, 3]).unwrap_err().to_string(), "(3, 3)");
    }

    #[test]
    fn every_layout_reads_the_same_values_and_aligned_native_f8_is_a_view() {
        let values: Vec<f64> = (0..24).map(|i| f64::from(i) * 0.75 - 3.0).collect();
        for version in Version::ALL {
            for dtype in Dtype::ALL {
                for fortran in [false, true] {
                    let npy = write_npy(version, dtype, fortran, &[2, 3, 4], &values).unwrap();
                    // Lay the file at every offset mod 8 of a buffer, as a multipart body does.
                    for shift in 0..8 {
                        let mut buf = vec![0u8; shift];
                        buf.extend_from_slice(&npy);
                        let file = &mut buf[shift..];
                        let mut layout = NpyLayout::read(file).unwrap();
                        layout.align_in_place(file);
                        let whole = Bytes::from(buf);
                        let a = layout.array(&whole.slice(shift..));
                        let want: Vec<f64> = if dtype.itemsize() == 4 {
                            values.iter().map(|&v| f64::from(v as f32)).collect()
                        } else {
                            values.clone()
                        };
                        assert_eq!(a.to_vec(), want, "{version:?} {dtype:?} {fortran}");
                        for p in 0..2 {
                            let b = a.block::<[f64; 4]>(Some(p)).unwrap();
                            assert_eq!(b.as_flat(), &want[p * 12..(p + 1) * 12]);
                            let native_f8 = dtype.itemsize() == 8 && !fortran;
                            assert_eq!(b.is_view(), native_f8, "{dtype:?} {fortran} {shift}");
                        }
                        let m = a.exact(Some(1), &[3, 4]).unwrap();
                        assert_eq!(m, &want[12..]);
                    }
                }
            }
        }
    }

    #[test]
    fn the_payload_is_a_slice_of_the_received_buffer() {
        let f = Bytes::from(write_npy(Version::V1, Dtype::F8Le, false, &[2], &[1.0, 2.0]).unwrap());
        let a = NpyArray::parse(f.clone()).unwrap();
        assert_eq!(a.payload().as_ptr(), f[f.len() - 16..].as_ptr());
    }

    #[test]
    fn headers_are_padded_to_64_bytes_as_numpy_pads_them() {
        for v in Version::ALL {
            for shape in [&[][..], &[1], &[3, 4], &[12345678901, 2, 3, 4, 5, 6, 7, 8]] {
                let h = npy_header(v, "<f8", false, shape);
                assert_eq!(h.len() % 64, 0);
                assert_eq!(h.last(), Some(&b'\n'));
            }
        }
    }
}

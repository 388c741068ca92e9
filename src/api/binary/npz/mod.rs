//! NPZ answers (`Accept: application/x-npz`, api.md "Binary arrays"): a typed answer written
//! as the zip archive `numpy.savez` writes, its numeric arrays as NPY members and the rest of
//! the JSON answer as a member `response.json`.
//!
//! The rules, applied to the JSON form of the answer (what `serde_json` would write):
//!
//! ```text
//! member names   the object keys on the path, joined by dots: distances.geodesic,
//!                results.rotation.matrix; the file in the zip is <name>.npy
//! axes           every array level on the path adds an axis, outermost first, so arrays of
//!                objects are stacked: results.rmsd (P,), results.rotation.matrix (P, 3, 3),
//!                results.solutions.rotation.matrix (P, 2, 3, 3)
//! members        numbers and booleans under at least one array: floats → <f8; integers alone
//!                → <i8 (floats and integers mixed, or an integer beyond i64 → <f8); booleans
//!                alone → |b1; nothing inside an object under a key `error`
//! missing slots  an item that failed ({"error": …}) or lacks an optional field: NaN in an
//!                <f8 member, 0 in an <i8 one, false in a |b1 one (so an <i8 or |b1 member
//!                needs response.json to tell a missing value from 0 or false)
//! response.json  everything else, at its JSON place: numbers under no array (count,
//!                summaries), strings, nulls in objects, {"error": …} entries; an array of
//!                objects keeps every entry (reduced to what was not made a member, `{}` when
//!                nothing is left) so indices line up; an object or array left empty by
//!                members is dropped
//! ragged paths   a path whose arrays differ in length across items, or that holds numbers in
//!                some items and strings, objects or arrays in others, makes no member: it
//!                stays in response.json whole
//! ```
//!
//! A member is written only if it holds at most 8 slots per value of the answer (plus 2²⁰):
//! a path present in one item of a long list with a long array of its own would otherwise be
//! stacked into a mostly-NaN block far larger than the answer; such a path stays in
//! response.json.
//!
//! Each member is an NPY 1.0 file with numpy's own header (`npy::npy_header`), C order; the
//! archive is stored (no compression) with zip64 headers, as `numpy.savez` writes it (it forces
//! zip64 since numpy 1.15, gh-10776). The answer is serialised twice through a
//! `serde::Serializer` of our own (no `serde_json::Value` for the arrays): the first pass
//! learns every path's shape and type, the second writes each number straight into its member's
//! buffer, so a million-value answer costs two walks over its numbers, one copy into the
//! archive and the CRC.

mod members;
mod places;
mod walk;

use super::npy::{Version, npy_header};
use crate::api::block::Element;
use crate::api::error::ApiError;
use members::{Member, Writer};
use places::Analyzer;
use serde::Serialize;
use serde::ser;
use std::fmt;
use std::io::{Cursor, Write};
use walk::Walk;

/// The tuple-struct name under which a [`Column`] presents itself to the NPZ walk.
const COLUMN_TOKEN: &str = "$rotation_service::npz::Column";

/// A numeric array of an answer (a metric's distances, converted quaternions, errors): nested
/// JSON arrays for `serde_json`, and for the NPZ walk one event carrying the whole array, which
/// its member takes in one copy (the walk would otherwise see every number on its own).
#[derive(Debug, Clone, Copy)]
pub struct Column<'a> {
    /// The numbers in C order.
    values: &'a [f64],
    /// The shape: Π shape = `values.len()` (at most [`MAX_COLUMN_AXES`] axes).
    shape: [usize; MAX_COLUMN_AXES],
    ndim: usize,
}

/// The most axes a [`Column`] has (a list of matrices has three).
const MAX_COLUMN_AXES: usize = 3;

impl<'a> Column<'a> {
    /// The elements of `items` as an array of shape (len, `E::SHAPE`…).
    pub fn of<E: Element>(items: &'a [E]) -> Self {
        let mut shape = [0; MAX_COLUMN_AXES];
        shape[0] = items.len();
        for (d, &n) in shape.iter_mut().skip(1).zip(E::SHAPE) {
            *d = n;
        }
        Self {
            values: bytemuck::cast_slice(items),
            shape,
            ndim: (1 + E::SHAPE.len()).min(MAX_COLUMN_AXES),
        }
    }

    /// One element, as an array of shape `E::SHAPE` (a matrix of an answer, its quaternion).
    pub fn one<E: Element>(item: &'a E) -> Self {
        let mut shape = [0; MAX_COLUMN_AXES];
        for (d, &n) in shape.iter_mut().zip(E::SHAPE) {
            *d = n;
        }
        Self {
            values: bytemuck::cast_slice(std::slice::from_ref(item)),
            shape,
            ndim: E::SHAPE.len().min(MAX_COLUMN_AXES),
        }
    }

    /// `values` as `rows` rows of `values.len() / rows` (a cross product's table).
    pub fn rows(values: &'a [f64], rows: usize) -> Self {
        let cols = values.len().checked_div(rows).unwrap_or(0);
        Self {
            values,
            shape: [rows, cols, 0],
            ndim: 2,
        }
    }

    fn shape(&self) -> &[usize] {
        self.shape.get(..self.ndim).unwrap_or_default()
    }
}

impl Serialize for Column<'_> {
    fn serialize<S: ser::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use ser::SerializeTupleStruct;
        if s.is_human_readable() {
            return Nested {
                values: self.values,
                shape: self.shape(),
            }
            .serialize(s);
        }
        let mut dims = [0u8; 8 * MAX_COLUMN_AXES];
        for (chunk, &d) in dims.chunks_exact_mut(8).zip(self.shape()) {
            chunk.copy_from_slice(&(d as u64).to_le_bytes());
        }
        let mut t = s.serialize_tuple_struct(COLUMN_TOKEN, 2)?;
        t.serialize_field(&RawBytes(dims.get(..8 * self.ndim).unwrap_or_default()))?;
        t.serialize_field(&RawBytes(bytemuck::cast_slice(self.values)))?;
        t.end()
    }
}

/// `items` as one [`Column`], for `#[serde(serialize_with = "as_column")]` on an answer's
/// numeric arrays.
///
/// # Errors
/// The serializer's.
pub fn as_column<S: ser::Serializer, E: Element, V: AsRef<[E]>>(
    items: &V,
    s: S,
) -> Result<S::Ok, S::Error> {
    Column::of(items.as_ref()).serialize(s)
}

/// [`as_column`] for an optional array (give the field `skip_serializing_if = "Option::is_none"`
/// too).
///
/// # Errors
/// The serializer's.
pub fn as_optional_column<S: ser::Serializer, E: Element, V: AsRef<[E]>>(
    items: &Option<V>,
    s: S,
) -> Result<S::Ok, S::Error> {
    match items {
        Some(v) => as_column(v, s),
        None => s.serialize_none(),
    }
}

/// A fixed-size array of an answer (a matrix, a quaternion, a vector) as one [`Column`]
/// ([`Column::one`]), for `#[serde(serialize_with = "as_fixed")]`: in a list of results, its
/// member is filled one element at a time instead of one number at a time.
///
/// # Errors
/// The serializer's.
pub fn as_fixed<S: ser::Serializer, E: Element>(item: &E, s: S) -> Result<S::Ok, S::Error> {
    Column::one(item).serialize(s)
}

/// [`as_fixed`] for an optional array (give the field `skip_serializing_if = "Option::is_none"`
/// too).
///
/// # Errors
/// The serializer's.
pub fn as_optional_fixed<S: ser::Serializer, E: Element>(
    item: &Option<E>,
    s: S,
) -> Result<S::Ok, S::Error> {
    match item {
        Some(v) => as_fixed(v, s),
        None => s.serialize_none(),
    }
}

/// Bytes handed to the serializer as they are.
struct RawBytes<'a>(&'a [u8]);

impl Serialize for RawBytes<'_> {
    fn serialize<S: ser::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_bytes(self.0)
    }
}

/// Numbers in C order as nested arrays of `shape`.
struct Nested<'a> {
    values: &'a [f64],
    shape: &'a [usize],
}

// The member copies a column's `f64`s as they lie in memory: NPZ members are `<f8`.
const _: () = assert!(
    cfg!(target_endian = "little"),
    "NPZ members are written little-endian"
);

impl Serialize for Nested<'_> {
    fn serialize<S: ser::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use ser::SerializeSeq;
        let Some((&n, inner)) = self.shape.split_first() else {
            return self
                .values
                .first()
                .copied()
                .unwrap_or(f64::NAN)
                .serialize(s);
        };
        if inner.is_empty() {
            return self.values.serialize(s);
        }
        let step = inner.iter().product::<usize>().max(1);
        let mut seq = s.serialize_seq(Some(n))?;
        for chunk in self.values.chunks(step).take(n) {
            seq.serialize_element(&Nested {
                values: chunk,
                shape: inner,
            })?;
        }
        seq.end()
    }
}

/// The answer as an NPZ archive (see the module doc for what becomes a member).
///
/// # Errors
/// 422 (never expected) when the answer cannot be serialised, as for JSON answers.
pub fn encode_npz<T: Serialize>(value: &T) -> Result<Vec<u8>, ApiError> {
    encode(value)
        .map_err(|e| ApiError::invalid("", format!("the result could not be serialised: {e}")))
}

fn encode<T: Serialize>(value: &T) -> Result<Vec<u8>, NpzError> {
    let mut analysis = Analyzer::new();
    value.serialize(&mut Walk::new(&mut analysis))?;
    let (trie, members) = analysis.finish();
    let mut writer = Writer::new(&trie, members);
    value.serialize(&mut Walk::new(&mut writer))?;
    let (members, response) = writer.finish()?;
    let response = serde_json::to_vec(&members::Named {
        out: &response,
        trie: &trie,
    })
    .map_err(|e| NpzError(e.to_string()))?;
    archive(&members, &response)
}

fn archive(members: &[Member], response: &[u8]) -> Result<Vec<u8>, NpzError> {
    use zip::write::SimpleFileOptions;
    let zerr = |e: zip::result::ZipError| NpzError(e.to_string());
    let ioerr = |e: std::io::Error| NpzError(e.to_string());
    // Local header + zip64 extra + central entry + name twice, per member, and the NPY header.
    let overhead = |name_len: usize| 200 + 2 * name_len;
    let capacity = members
        .iter()
        .map(|m| m.data.len() + 128 + overhead(m.name.len()))
        .sum::<usize>()
        + response.len()
        + overhead(13)
        + 100;
    let mut zip = zip::ZipWriter::new(Cursor::new(Vec::with_capacity(capacity)));
    let options = SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .large_file(true);
    for m in members {
        zip.start_file(format!("{}.npy", m.name), options)
            .map_err(zerr)?;
        zip.write_all(&npy_header(Version::V1, m.kind.descr(), false, &m.shape))
            .map_err(ioerr)?;
        zip.write_all(&m.data).map_err(ioerr)?;
    }
    zip.start_file("response.json", options).map_err(zerr)?;
    zip.write_all(response).map_err(ioerr)?;
    Ok(zip.finish().map_err(zerr)?.into_inner())
}

/// A serialisation error.
#[derive(Debug)]
struct NpzError(String);

impl fmt::Display for NpzError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for NpzError {}

impl ser::Error for NpzError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        Self(msg.to_string())
    }
}

/// One value at a leaf of the JSON form.
#[derive(Clone, Copy)]
enum Leaf<'a> {
    Null,
    Bool(bool),
    Int(i64),
    /// An integer beyond i64 (a u64 or a 128-bit integer), as the closest f64.
    BigInt(f64),
    Float(f64),
    Str(&'a str),
}

/// The JSON form of a value as events.
trait Sink {
    fn begin_object(&mut self);
    /// A key of the current object; `stable` when it is a `&'static str` (a field or variant
    /// name), whose address identifies it.
    fn key(&mut self, key: &str, stable: bool) -> Result<(), NpzError>;
    fn end_object(&mut self);
    fn begin_array(&mut self);
    fn element(&mut self) -> Result<(), NpzError>;
    fn end_array(&mut self);
    fn leaf(&mut self, leaf: Leaf<'_>);
    /// A whole numeric array of `shape` (Π shape = `values.len()`, C order) at this place: the
    /// events of its nested arrays and numbers at once.
    fn column(&mut self, shape: &[usize], values: &[f64]) -> Result<(), NpzError>;
}

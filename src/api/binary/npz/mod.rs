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
use crate::api::error::ApiError;
use members::{Member, Writer};
use places::Analyzer;
use serde::Serialize;
use serde::ser;
use std::fmt;
use std::io::{Cursor, Write};
use walk::Walk;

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
    value.serialize(&mut Walk {
        sink: &mut analysis,
    })?;
    let (trie, members) = analysis.finish();
    let mut writer = Writer::new(&trie, members);
    value.serialize(&mut Walk { sink: &mut writer })?;
    let (members, response) = writer.finish()?;
    let response = serde_json::to_vec(&response).map_err(|e| NpzError(e.to_string()))?;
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
    fn key(&mut self, key: &str) -> Result<(), NpzError>;
    fn end_object(&mut self);
    fn begin_array(&mut self);
    fn element(&mut self) -> Result<(), NpzError>;
    fn end_array(&mut self);
    fn leaf(&mut self, leaf: Leaf<'_>);
}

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

use super::npy::{Version, npy_header};
use crate::api::error::ApiError;
use serde::Serialize;
use serde::ser::{self, Impossible};
use serde_json::Value;
use std::collections::HashMap;
use std::fmt;
use std::io::{Cursor, Write};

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

/// Kinds of value seen at a place (bit flags).
const FLOAT: u8 = 1;
const INT: u8 = 2;
const BIGINT: u8 = 4;
const BOOL: u8 = 8;
/// A string.
const TEXT: u8 = 16;
const OBJECT: u8 = 32;
const ARRAY: u8 = 64;

/// One place of the JSON form: a path of keys and array levels.
#[derive(Debug, Default)]
struct Place {
    parent: Option<usize>,
    /// The key leading here; `None` for an array's element place.
    key: Option<String>,
    keys: Vec<(String, usize)>,
    /// Position in `keys` of each key (for lookups that miss the hint).
    index: HashMap<String, usize>,
    element: Option<usize>,
    /// As an array: the length of every instance, if they agree.
    len: Option<usize>,
    ragged: bool,
    kinds: u8,
    member: Option<usize>,
}

#[derive(Debug, Default)]
struct Trie {
    places: Vec<Place>,
}

impl Trie {
    fn new() -> Self {
        Self {
            places: vec![Place::default()],
        }
    }

    fn place(&mut self, i: usize) -> Option<&mut Place> {
        self.places.get_mut(i)
    }

    /// The place of `key` under `object`, created if new; `hint` as in [`lookup_key`].
    fn key_place(&mut self, object: usize, key: &str, hint: &mut usize) -> Option<usize> {
        if let Some(id) = lookup_key(self, object, key, hint) {
            return Some(id);
        }
        let id = self.places.len();
        self.places.push(Place {
            parent: Some(object),
            key: Some(key.to_owned()),
            ..Place::default()
        });
        let place = self.places.get_mut(object)?;
        place.index.insert(key.to_owned(), place.keys.len());
        place.keys.push((key.to_owned(), id));
        *hint = place.keys.len();
        Some(id)
    }

    fn element_place(&mut self, array: usize) -> Option<usize> {
        if let Some(e) = self.places.get(array)?.element {
            return Some(e);
        }
        let id = self.places.len();
        self.places.push(Place {
            parent: Some(array),
            ..Place::default()
        });
        self.places.get_mut(array)?.element = Some(id);
        Some(id)
    }

    /// The dotted name of a place and the arrays above it, outermost first; `None` for a place
    /// inside an `error` object (an error entry stays in response.json whole).
    fn name_and_arrays(&self, mut i: usize) -> Option<(String, Vec<usize>)> {
        let mut keys = Vec::new();
        let mut arrays = Vec::new();
        while let Some(p) = self.places.get(i) {
            match (&p.key, p.parent) {
                (Some(k), _) => keys.push(k.as_str()),
                (None, Some(parent)) => arrays.push(parent),
                (None, None) => {}
            }
            match p.parent {
                Some(parent) => i = parent,
                None => break,
            }
        }
        if keys.contains(&"error") {
            return None;
        }
        keys.reverse();
        arrays.reverse();
        Some((keys.join("."), arrays))
    }
}

enum Frame {
    Object {
        place: usize,
        hint: usize,
    },
    Array {
        place: usize,
        element: usize,
        count: usize,
    },
}

/// The first pass: every place's kinds and array lengths.
struct Analyzer {
    trie: Trie,
    stack: Vec<Frame>,
    cur: usize,
    /// Events seen: the size of the answer, which bounds the members' sizes.
    events: usize,
}

impl Analyzer {
    fn new() -> Self {
        Self {
            trie: Trie::new(),
            stack: Vec::new(),
            cur: 0,
            events: 0,
        }
    }

    fn mark(&mut self, kind: u8) {
        if let Some(p) = self.trie.place(self.cur) {
            p.kinds |= kind;
        }
    }

    /// Chooses the members.
    fn finish(self) -> (Trie, Vec<Member>) {
        let mut trie = self.trie;
        let mut names: Vec<(String, Vec<usize>, usize)> = Vec::new();
        for (i, p) in trie.places.iter().enumerate() {
            if p.kinds & (FLOAT | INT | BIGINT | BOOL | TEXT) != 0
                && let Some((name, arrays)) = trie.name_and_arrays(i)
            {
                names.push((name, arrays, i));
            }
        }
        let mut uses: HashMap<&str, usize> = HashMap::new();
        for (name, _, _) in &names {
            *uses.entry(name.as_str()).or_default() += 1;
        }
        let mut budget = self.events.saturating_mul(8).saturating_add(1 << 20);
        let mut members = Vec::new();
        for (name, arrays, i) in &names {
            let Some(p) = trie.places.get(*i) else {
                continue;
            };
            let kind = match p.kinds {
                k if k & (TEXT | OBJECT | ARRAY) != 0 => continue,
                BOOL => MemberKind::Bool,
                INT => MemberKind::Int,
                k if k & BOOL == 0 => MemberKind::Float,
                _ => continue,
            };
            if arrays.is_empty()
                || name.is_empty()
                || name == "response.json"
                || uses.get(name.as_str()).copied().unwrap_or(0) > 1
            {
                continue;
            }
            let Some(shape) = arrays
                .iter()
                .map(|&a| trie.places.get(a).filter(|a| !a.ragged).and_then(|a| a.len))
                .collect::<Option<Vec<usize>>>()
            else {
                continue;
            };
            let Some(slots) = shape.iter().try_fold(1usize, |acc, &d| acc.checked_mul(d)) else {
                continue;
            };
            if slots > budget {
                continue;
            }
            budget -= slots;
            members.push(Member::new(name.clone(), kind, shape, slots, *i));
        }
        for (m_id, m) in members.iter().enumerate() {
            if let Some(p) = trie.place(m.place) {
                p.member = Some(m_id);
            }
        }
        (trie, members)
    }
}

impl Sink for Analyzer {
    fn begin_object(&mut self) {
        self.events += 1;
        self.mark(OBJECT);
        self.stack.push(Frame::Object {
            place: self.cur,
            hint: 0,
        });
    }

    fn key(&mut self, key: &str) -> Result<(), NpzError> {
        self.events += 1;
        if let Some(Frame::Object { place, hint }) = self.stack.last_mut() {
            self.cur = self
                .trie
                .key_place(*place, key, hint)
                .ok_or_else(|| NpzError("bad key place".to_owned()))?;
        }
        Ok(())
    }

    fn end_object(&mut self) {
        self.stack.pop();
    }

    fn begin_array(&mut self) {
        self.events += 1;
        self.mark(ARRAY);
        let element = self.trie.element_place(self.cur).unwrap_or(0);
        self.stack.push(Frame::Array {
            place: self.cur,
            element,
            count: 0,
        });
    }

    fn element(&mut self) -> Result<(), NpzError> {
        self.events += 1;
        if let Some(Frame::Array { element, count, .. }) = self.stack.last_mut() {
            *count += 1;
            self.cur = *element;
        }
        Ok(())
    }

    fn end_array(&mut self) {
        if let Some(Frame::Array { place, count, .. }) = self.stack.pop()
            && let Some(p) = self.trie.place(place)
        {
            match p.len {
                None if !p.ragged => p.len = Some(count),
                Some(n) if n != count => {
                    p.ragged = true;
                    p.len = None;
                }
                _ => {}
            }
        }
    }

    fn leaf(&mut self, leaf: Leaf<'_>) {
        self.events += 1;
        let kind = match leaf {
            Leaf::Null => 0,
            Leaf::Bool(_) => BOOL,
            Leaf::Int(_) => INT,
            Leaf::BigInt(_) => BIGINT,
            Leaf::Float(_) => FLOAT,
            Leaf::Str(_) => TEXT,
        };
        self.mark(kind);
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum MemberKind {
    Float,
    Int,
    Bool,
}

impl MemberKind {
    fn descr(self) -> &'static str {
        match self {
            MemberKind::Float => "<f8",
            MemberKind::Int => "<i8",
            MemberKind::Bool => "|b1",
        }
    }

    fn itemsize(self) -> usize {
        match self {
            MemberKind::Float | MemberKind::Int => 8,
            MemberKind::Bool => 1,
        }
    }
}

/// One NPY member being filled: its payload in C order, every slot first missing.
struct Member {
    name: String,
    kind: MemberKind,
    shape: Vec<usize>,
    /// Element strides of the array levels above the place (C order).
    strides: Vec<usize>,
    place: usize,
    data: Vec<u8>,
}

impl Member {
    fn new(name: String, kind: MemberKind, shape: Vec<usize>, slots: usize, place: usize) -> Self {
        let mut strides = vec![1usize; shape.len()];
        let mut step = 1usize;
        for (s, &d) in strides.iter_mut().zip(&shape).rev() {
            *s = step;
            step = step.saturating_mul(d);
        }
        let data = match kind {
            MemberKind::Float => f64::NAN.to_le_bytes().repeat(slots),
            MemberKind::Int | MemberKind::Bool => vec![0u8; slots * kind.itemsize()],
        };
        Self {
            name,
            kind,
            shape,
            strides,
            place,
            data,
        }
    }

    /// Writes a value at the slot of the current array indices.
    #[inline]
    fn put(&mut self, index: &[usize], leaf: Leaf<'_>) {
        let slot: usize = index.iter().zip(&self.strides).map(|(i, s)| i * s).sum();
        match self.kind {
            MemberKind::Float => {
                let v = match leaf {
                    Leaf::Float(v) | Leaf::BigInt(v) => v,
                    #[allow(clippy::cast_precision_loss)] // i64 → f64 as serde_json would print it
                    Leaf::Int(v) => v as f64,
                    _ => return,
                };
                if let Some(dst) = self.data.get_mut(slot * 8..slot * 8 + 8) {
                    dst.copy_from_slice(&v.to_le_bytes());
                }
            }
            MemberKind::Int => {
                if let Leaf::Int(v) = leaf
                    && let Some(dst) = self.data.get_mut(slot * 8..slot * 8 + 8)
                {
                    dst.copy_from_slice(&v.to_le_bytes());
                }
            }
            MemberKind::Bool => {
                if let Leaf::Bool(v) = leaf
                    && let Some(dst) = self.data.get_mut(slot)
                {
                    *dst = u8::from(v);
                }
            }
        }
    }
}

/// What a finished value leaves in response.json.
enum Left {
    /// Everything in it went into members.
    Gone,
    Value(Out),
}

/// The rest of the answer, in the answer's own key order.
#[derive(Debug)]
enum Out {
    Leaf(Value),
    Object(Vec<(String, Out)>),
    Array(Vec<Out>),
}

impl Serialize for Out {
    fn serialize<S: ser::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use ser::{SerializeMap, SerializeSeq};
        match self {
            Out::Leaf(v) => v.serialize(s),
            Out::Object(entries) => {
                let mut m = s.serialize_map(Some(entries.len()))?;
                for (k, v) in entries {
                    m.serialize_entry(k, v)?;
                }
                m.end()
            }
            Out::Array(items) => {
                let mut q = s.serialize_seq(Some(items.len()))?;
                for v in items {
                    q.serialize_element(v)?;
                }
                q.end()
            }
        }
    }
}

enum Built {
    Object {
        map: Vec<(String, Out)>,
        key: Option<String>,
        dropped: bool,
    },
    Array {
        items: Vec<Out>,
        /// Leading elements that were entirely members (not yet materialised).
        gone: usize,
        count: usize,
    },
}

/// The second pass: numbers into members, the rest into response.json.
struct Writer<'t> {
    trie: &'t Trie,
    members: Vec<Member>,
    nav: Vec<Frame>,
    /// The current index of every array level on the path.
    index: Vec<usize>,
    cur: usize,
    built: Vec<Built>,
    root: Option<Left>,
}

impl<'t> Writer<'t> {
    fn new(trie: &'t Trie, members: Vec<Member>) -> Self {
        Self {
            trie,
            members,
            nav: Vec::new(),
            index: Vec::new(),
            cur: 0,
            built: Vec::new(),
            root: None,
        }
    }

    fn finish(self) -> Result<(Vec<Member>, Out), NpzError> {
        let response = match self.root {
            Some(Left::Value(v)) => v,
            Some(Left::Gone) | None => Out::Object(Vec::new()),
        };
        Ok((self.members, response))
    }

    /// Hands a finished value to its parent.
    fn deliver(&mut self, left: Left) {
        match self.built.last_mut() {
            None => self.root = Some(left),
            Some(Built::Object { map, key, dropped }) => {
                let k = key.take().unwrap_or_default();
                match left {
                    Left::Gone => *dropped = true,
                    Left::Value(v) => map.push((k, v)),
                }
            }
            Some(Built::Array { items, gone, count }) => {
                *count += 1;
                match left {
                    Left::Gone if items.is_empty() => *gone += 1,
                    Left::Gone => items.push(Out::Leaf(Value::Null)),
                    Left::Value(v) => {
                        items.extend(std::iter::repeat_with(|| Out::Leaf(Value::Null)).take(*gone));
                        *gone = 0;
                        items.push(v);
                    }
                }
            }
        }
    }

    fn in_array(&self) -> bool {
        matches!(self.built.last(), Some(Built::Array { .. }))
    }
}

impl Sink for Writer<'_> {
    fn begin_object(&mut self) {
        self.nav.push(Frame::Object {
            place: self.cur,
            hint: 0,
        });
        self.built.push(Built::Object {
            map: Vec::new(),
            key: None,
            dropped: false,
        });
    }

    fn key(&mut self, key: &str) -> Result<(), NpzError> {
        if let Some(Frame::Object { place, hint }) = self.nav.last_mut() {
            // Lookups only: a place the first pass did not see means the value changed.
            self.cur = lookup_key(self.trie, *place, key, hint).ok_or_else(|| {
                NpzError("the answer changed between its two serialisations".to_owned())
            })?;
        }
        if let Some(Built::Object { key: k, .. }) = self.built.last_mut() {
            *k = Some(key.to_owned());
        }
        Ok(())
    }

    fn end_object(&mut self) {
        self.nav.pop();
        let in_array = {
            let len = self.built.len();
            len >= 2 && matches!(self.built.get(len - 2), Some(Built::Array { .. }))
        };
        if let Some(Built::Object { map, dropped, .. }) = self.built.pop() {
            // An object left empty by members goes, unless it is an entry of an array.
            let left = if map.is_empty() && dropped && !in_array {
                Left::Gone
            } else {
                Left::Value(Out::Object(map))
            };
            self.deliver(left);
        }
    }

    fn begin_array(&mut self) {
        let element = self
            .trie
            .places
            .get(self.cur)
            .and_then(|p| p.element)
            .unwrap_or(usize::MAX);
        self.nav.push(Frame::Array {
            place: self.cur,
            element,
            count: 0,
        });
        self.index.push(0);
        self.built.push(Built::Array {
            items: Vec::new(),
            gone: 0,
            count: 0,
        });
    }

    fn element(&mut self) -> Result<(), NpzError> {
        if let Some(Frame::Array { element, count, .. }) = self.nav.last_mut() {
            if let Some(i) = self.index.last_mut() {
                *i = *count;
            }
            *count += 1;
            self.cur = *element;
        }
        Ok(())
    }

    fn end_array(&mut self) {
        self.nav.pop();
        self.index.pop();
        if let Some(Built::Array { items, gone, count }) = self.built.pop() {
            let left = if count > 0 && gone == count {
                Left::Gone
            } else {
                let mut items = items;
                items.extend(std::iter::repeat_with(|| Out::Leaf(Value::Null)).take(gone));
                Left::Value(Out::Array(items))
            };
            self.deliver(left);
        }
    }

    fn leaf(&mut self, leaf: Leaf<'_>) {
        let member = self.trie.places.get(self.cur).and_then(|p| p.member);
        if let Some(m) = member {
            if let Leaf::Null = leaf {
                // A hole in a numeric array is its member's missing value; a null field of an
                // object stays in response.json.
                if self.in_array() {
                    self.deliver(Left::Gone);
                    return;
                }
            } else {
                if let Some(member) = self.members.get_mut(m) {
                    member.put(&self.index, leaf);
                }
                self.deliver(Left::Gone);
                return;
            }
        }
        let v = match leaf {
            Leaf::Null => Value::Null,
            Leaf::Bool(b) => Value::Bool(b),
            Leaf::Int(i) => Value::from(i),
            Leaf::BigInt(f) | Leaf::Float(f) => Value::from(f),
            Leaf::Str(s) => Value::String(s.to_owned()),
        };
        self.deliver(Left::Value(Out::Leaf(v)));
    }
}

/// The place of `key` under `object`. `hint` is the position among its keys to try first,
/// moved past the key found: the objects of a list repeat their keys in one order.
fn lookup_key(trie: &Trie, object: usize, key: &str, hint: &mut usize) -> Option<usize> {
    let place = trie.places.get(object)?;
    if let Some((k, id)) = place.keys.get(*hint)
        && k == key
    {
        *hint += 1;
        return Some(*id);
    }
    let pos = *place.index.get(key)?;
    *hint = pos + 1;
    place.keys.get(pos).map(|(_, id)| *id)
}

/// A `serde::Serializer` that turns a value into [`Sink`] events, as `serde_json` would write
/// it (externally tagged enums, unit variants as strings, `None` as null).
struct Walk<'s, S> {
    sink: &'s mut S,
}

/// `serialize_<integer>` of [`Walk`]: an exact `Leaf::Int` when the value fits in i64, else
/// the nearest f64 (`Leaf::BigInt`, as the module doc says).
macro_rules! integer_leaves {
    ($($method:ident: $ty:ty),* $(,)?) => {$(
        #[allow(clippy::cast_precision_loss)] // beyond i64: the nearest f64, as documented
        fn $method(self, v: $ty) -> Result<(), NpzError> {
            self.sink
                .leaf(i64::try_from(v).map_or_else(|_| Leaf::BigInt(v as f64), Leaf::Int));
            Ok(())
        }
    )*};
}

impl<'s, S: Sink> Walk<'s, S> {
    fn open_array(&mut self) -> Result<&mut Self, NpzError> {
        self.sink.begin_array();
        Ok(self)
    }

    fn open_object(&mut self) -> Result<&mut Self, NpzError> {
        self.sink.begin_object();
        Ok(self)
    }

    /// `{"variant": ` and the opening of its array or object (`open`).
    fn open_variant<'a>(
        &'a mut self,
        variant: &str,
        open: fn(&mut S),
    ) -> Result<Variant<'a, 's, S>, NpzError> {
        self.sink.begin_object();
        self.sink.key(variant)?;
        open(self.sink);
        Ok(Variant { walk: self })
    }
}

/// `serialize_tuple_variant` and `serialize_struct_variant` of [`Walk`]: `{"variant": ` and
/// an array or an object.
macro_rules! variant_openers {
    ($($method:ident -> $access:ident, $open:ident;)*) => {$(
        fn $method(
            self,
            _name: &'static str,
            _index: u32,
            variant: &'static str,
            _len: usize,
        ) -> Result<Self::$access, NpzError> {
            self.open_variant(variant, S::$open)
        }
    )*};
}

impl<'a, 's, S: Sink> ser::Serializer for &'a mut Walk<'s, S> {
    type Ok = ();
    type Error = NpzError;
    type SerializeSeq = Self;
    type SerializeTuple = Self;
    type SerializeTupleStruct = Self;
    type SerializeTupleVariant = Variant<'a, 's, S>;
    type SerializeMap = Self;
    type SerializeStruct = Self;
    type SerializeStructVariant = Variant<'a, 's, S>;

    integer_leaves!(
        serialize_i8: i8,
        serialize_i16: i16,
        serialize_i32: i32,
        serialize_i64: i64,
        serialize_i128: i128,
        serialize_u8: u8,
        serialize_u16: u16,
        serialize_u32: u32,
        serialize_u64: u64,
        serialize_u128: u128,
    );

    fn serialize_bool(self, v: bool) -> Result<(), NpzError> {
        self.sink.leaf(Leaf::Bool(v));
        Ok(())
    }
    fn serialize_f32(self, v: f32) -> Result<(), NpzError> {
        self.serialize_f64(f64::from(v))
    }
    fn serialize_f64(self, v: f64) -> Result<(), NpzError> {
        self.sink.leaf(Leaf::Float(v));
        Ok(())
    }
    fn serialize_char(self, v: char) -> Result<(), NpzError> {
        self.serialize_str(v.encode_utf8(&mut [0u8; 4]))
    }
    fn serialize_str(self, v: &str) -> Result<(), NpzError> {
        self.sink.leaf(Leaf::Str(v));
        Ok(())
    }
    fn serialize_bytes(self, v: &[u8]) -> Result<(), NpzError> {
        self.sink.begin_array();
        for &b in v {
            self.sink.element()?;
            self.sink.leaf(Leaf::Int(i64::from(b)));
        }
        self.sink.end_array();
        Ok(())
    }
    fn serialize_none(self) -> Result<(), NpzError> {
        self.sink.leaf(Leaf::Null);
        Ok(())
    }
    fn serialize_some<T: ?Sized + Serialize>(self, value: &T) -> Result<(), NpzError> {
        value.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), NpzError> {
        self.serialize_none()
    }
    fn serialize_unit_struct(self, _name: &'static str) -> Result<(), NpzError> {
        self.serialize_none()
    }
    fn serialize_unit_variant(
        self,
        _name: &'static str,
        _index: u32,
        variant: &'static str,
    ) -> Result<(), NpzError> {
        self.serialize_str(variant)
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _name: &'static str,
        value: &T,
    ) -> Result<(), NpzError> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _name: &'static str,
        _index: u32,
        variant: &'static str,
        value: &T,
    ) -> Result<(), NpzError> {
        self.sink.begin_object();
        self.sink.key(variant)?;
        value.serialize(&mut *self)?;
        self.sink.end_object();
        Ok(())
    }
    fn serialize_seq(self, _len: Option<usize>) -> Result<Self, NpzError> {
        self.open_array()
    }
    fn serialize_tuple(self, _len: usize) -> Result<Self, NpzError> {
        self.open_array()
    }
    fn serialize_tuple_struct(self, _name: &'static str, _len: usize) -> Result<Self, NpzError> {
        self.open_array()
    }
    fn serialize_map(self, _len: Option<usize>) -> Result<Self, NpzError> {
        self.open_object()
    }
    fn serialize_struct(self, _name: &'static str, _len: usize) -> Result<Self, NpzError> {
        self.open_object()
    }
    variant_openers!(
        serialize_tuple_variant -> SerializeTupleVariant, begin_array;
        serialize_struct_variant -> SerializeStructVariant, begin_object;
    );
}

/// The element-wise parts of an array (`SerializeSeq`, `SerializeTuple`, `SerializeTupleStruct`
/// differ only in the name of the element method).
macro_rules! array_elements {
    ($($access:ident::$method:ident),* $(,)?) => {$(
        impl<S: Sink> ser::$access for &mut Walk<'_, S> {
            type Ok = ();
            type Error = NpzError;
            #[inline]
            fn $method<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<(), NpzError> {
                self.sink.element()?;
                value.serialize(&mut **self)
            }
            fn end(self) -> Result<(), NpzError> {
                self.sink.end_array();
                Ok(())
            }
        }
    )*};
}

array_elements!(
    SerializeSeq::serialize_element,
    SerializeTuple::serialize_element,
    SerializeTupleStruct::serialize_field,
);

impl<S: Sink> ser::SerializeMap for &mut Walk<'_, S> {
    type Ok = ();
    type Error = NpzError;
    fn serialize_key<T: ?Sized + Serialize>(&mut self, key: &T) -> Result<(), NpzError> {
        let key = key.serialize(KeyString)?;
        self.sink.key(&key)
    }
    fn serialize_value<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<(), NpzError> {
        value.serialize(&mut **self)
    }
    fn end(self) -> Result<(), NpzError> {
        ser::SerializeStruct::end(self)
    }
}

impl<S: Sink> ser::SerializeStruct for &mut Walk<'_, S> {
    type Ok = ();
    type Error = NpzError;
    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), NpzError> {
        self.sink.key(key)?;
        value.serialize(&mut **self)
    }
    fn end(self) -> Result<(), NpzError> {
        self.sink.end_object();
        Ok(())
    }
}

/// The inside of an externally tagged variant: `{"Variant": [...]}` or `{"Variant": {...}}`.
struct Variant<'a, 's, S> {
    walk: &'a mut Walk<'s, S>,
}

/// The fields of a variant are those of the walk's own array or object, closed once more for
/// the `{"variant": …}` around it.
macro_rules! variant_fields {
    ($($access:ident via $inner:ident::$method:ident($($key:ident: $key_ty:ty)?), $close:ident;)*) => {$(
        impl<S: Sink> ser::$access for Variant<'_, '_, S> {
            type Ok = ();
            type Error = NpzError;
            fn $method<T: ?Sized + Serialize>(
                &mut self,
                $($key: $key_ty,)?
                value: &T,
            ) -> Result<(), NpzError> {
                ser::$inner::$method(&mut self.walk, $($key,)? value)
            }
            fn end(self) -> Result<(), NpzError> {
                self.walk.sink.$close();
                self.walk.sink.end_object();
                Ok(())
            }
        }
    )*};
}

variant_fields! {
    SerializeTupleVariant via SerializeTupleStruct::serialize_field(), end_array;
    SerializeStructVariant via SerializeStruct::serialize_field(key: &'static str), end_object;
}

/// Map keys as `serde_json` writes them: strings, and numbers, booleans and chars as text.
struct KeyString;

/// `serialize_<scalar>` of [`KeyString`] for scalars `serde_json` writes as their text.
macro_rules! key_as_text {
    ($($method:ident: $ty:ty),* $(,)?) => {$(
        fn $method(self, v: $ty) -> Result<String, NpzError> {
            Ok(v.to_string())
        }
    )*};
}

/// `serialize_<kind>` of [`KeyString`] for kinds `serde_json` refuses as a map key.
macro_rules! key_refused {
    ($($method:ident($($arg:ident: $ty:ty),*) -> $ok:ty, $what:literal;)*) => {$(
        fn $method(self, $($arg: $ty),*) -> Result<$ok, NpzError> {
            Err(NpzError(concat!("a map key is ", $what).to_owned()))
        }
    )*};
}

impl ser::Serializer for KeyString {
    type Ok = String;
    type Error = NpzError;
    type SerializeSeq = Impossible<String, NpzError>;
    type SerializeTuple = Impossible<String, NpzError>;
    type SerializeTupleStruct = Impossible<String, NpzError>;
    type SerializeTupleVariant = Impossible<String, NpzError>;
    type SerializeMap = Impossible<String, NpzError>;
    type SerializeStruct = Impossible<String, NpzError>;
    type SerializeStructVariant = Impossible<String, NpzError>;

    key_as_text!(
        serialize_bool: bool,
        serialize_i8: i8,
        serialize_i16: i16,
        serialize_i32: i32,
        serialize_i64: i64,
        serialize_u8: u8,
        serialize_u16: u16,
        serialize_u32: u32,
        serialize_u64: u64,
        serialize_char: char,
        serialize_str: &str,
    );

    key_refused! {
        serialize_f32(_v: f32) -> String, "a float";
        serialize_f64(_v: f64) -> String, "a float";
        serialize_bytes(_v: &[u8]) -> String, "bytes";
        serialize_none() -> String, "null";
        serialize_unit() -> String, "null";
        serialize_unit_struct(_name: &'static str) -> String, "null";
        serialize_seq(_len: Option<usize>) -> Self::SerializeSeq, "a sequence";
        serialize_tuple(_len: usize) -> Self::SerializeTuple, "a sequence";
        serialize_tuple_struct(_name: &'static str, _len: usize)
            -> Self::SerializeTupleStruct, "a sequence";
        serialize_tuple_variant(
            _name: &'static str, _index: u32, _variant: &'static str, _len: usize
        ) -> Self::SerializeTupleVariant, "a sequence";
        serialize_map(_len: Option<usize>) -> Self::SerializeMap, "a map";
        serialize_struct(_name: &'static str, _len: usize) -> Self::SerializeStruct, "a map";
        serialize_struct_variant(
            _name: &'static str, _index: u32, _variant: &'static str, _len: usize
        ) -> Self::SerializeStructVariant, "a map";
    }

    fn serialize_some<T: ?Sized + Serialize>(self, value: &T) -> Result<String, NpzError> {
        value.serialize(self)
    }
    fn serialize_unit_variant(
        self,
        _name: &'static str,
        _index: u32,
        variant: &'static str,
    ) -> Result<String, NpzError> {
        Ok(variant.to_owned())
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _name: &'static str,
        value: &T,
    ) -> Result<String, NpzError> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _name: &'static str,
        _index: u32,
        _variant: &'static str,
        _value: &T,
    ) -> Result<String, NpzError> {
        Err(NpzError("a map key is an enum".to_owned()))
    }
}

//! The overlay deserializer: the `request` part's JSON with the NPY arrays and files of a
//! multipart request placed at their dotted names, read by serde into the same typed request
//! structs the JSON decoder fills (api.md "Binary arrays — NPY in multipart/form-data").
//!
//! What each place presents to serde:
//!
//! ```text
//! JSON value            as serde_json presents it (objects and arrays with path tracking)
//! object                its JSON keys (in order), then the parts' keys at that place; a key of
//!                       a part below merges the part's subtree with the JSON object there
//! NPY part, shape S     nested sequences of S (exact size hints; a fixed-length target such
//!                       as [f64; 4] must match the axis), leaves f64 read from the buffer (f4
//!                       widened exactly), in C order whatever the file's order; a 0-d array
//!                       is a number
//! file part             an object {"text": <its UTF-8 contents>, "filename": <name if any>}
//!                       merged with the JSON object and any parts at that place
//! list key k (P items)  a sequence of P objects: item i is the request's k object (or its i-th
//!                       entry, if k is an array of P objects) merged with slice i of every
//!                       part under k., whose leading axis is P
//! ```
//!
//! NaN and infinities inside an NPY array are passed through as f64: the conversion to
//! geometry types rejects them per element, exactly as for JSON numbers (which cannot be NaN,
//! but can overflow to infinity).
//!
//! Errors carry a JSON Pointer: the element a visitor failed at (`/a/quaternions/17/2`), the
//! part for a wrong shape (`/a/quaternions`, with both shapes in the message), the key for an
//! unknown field (`/a/bogus`, as the JSON decoder points; the message names the part it came
//! from). After a successful decode, a part that nothing
//! read (a key the typed request ignores) is an unknown part; an array given both in the
//! `request` part and as a part is refused before decoding.

use super::multipart::{ArrayPart, Parts, REQUEST_PART, pointer_of};
use super::npy::ShapeDisplay;
use crate::api::error::{ApiError, FieldError, MAX_REPORTED_ERRORS, escape_token};
use serde::de::value::{BorrowedStrDeserializer, MapAccessDeserializer};
use serde::de::{
    self, DeserializeOwned, DeserializeSeed, Deserializer, IntoDeserializer, MapAccess, SeqAccess,
    Visitor,
};
use serde_json::{Map, Value};
use std::cell::Cell;
use std::fmt;

/// Reads the typed request `T` from the parts of a multipart request.
///
/// `list_keys` names the top-level keys that hold lists of independent problems (e.g.
/// `["problems"]` or `["frames"]`): parts under `<key>.` then carry the problems on a leading
/// axis P, and `<key>` reads as a sequence of P objects (see the module doc).
///
/// # Errors
/// 422 with a JSON Pointer for: a value of the wrong type or shape (the element, or the part
/// with both shapes), a missing or unknown field, a part that nothing in `T` reads (an unknown
/// part name), an array given both in the `request` part and as a part, a part inside another
/// part's array, list parts that disagree on P, a file part that is not UTF-8 or stands where
/// a sequence is expected.
pub fn decode<T: DeserializeOwned>(parts: &Parts, list_keys: &[&str]) -> Result<T, ApiError> {
    let tree = build_tree(parts, list_keys)?;
    let mut texts = Vec::with_capacity(parts.files().len());
    for f in parts.files() {
        match std::str::from_utf8(f.bytes()) {
            Ok(t) => texts.push(t),
            Err(_) => {
                return Err(ApiError::invalid(
                    f.pointer(),
                    format!("part `{}` is neither an NPY file nor UTF-8 text", f.name()),
                ));
            }
        }
    }
    let ctx = Ctx {
        parts,
        texts,
        consumed: (0..parts.arrays().len() + parts.files().len())
            .map(|_| Cell::new(false))
            .collect(),
    };
    let root = Path {
        parent: None,
        seg: Seg::Root,
    };
    let de = De {
        ctx: &ctx,
        node: Node::Merged {
            json: Some(parts.request()),
            obj: &tree,
        },
        path: &root,
        item: None,
    };
    let value = T::deserialize(de).map_err(DeError::into_api)?;
    let unknown: Vec<FieldError> = parts
        .arrays()
        .iter()
        .map(|p| (p.name(), p.pointer()))
        .chain(parts.files().iter().map(|f| (f.name(), f.pointer())))
        .zip(&ctx.consumed)
        .filter(|(_, used)| !used.get())
        .take(MAX_REPORTED_ERRORS)
        .map(|((name, pointer), _)| FieldError {
            pointer,
            message: format!("unknown part `{name}`: the request has no such field"),
        })
        .collect();
    if unknown.is_empty() {
        Ok(value)
    } else {
        Err(ApiError::invalid_many(unknown))
    }
}

/// The parts arranged by their names: a tree of objects whose leaves are NPY parts.
#[derive(Debug, Default)]
struct PartObj<'p> {
    /// The file part presented at this place (index into [`Parts::files`]).
    file: Option<usize>,
    /// Keys that parts add at this place, in the order the parts came.
    children: Vec<(&'p str, PartNode<'p>)>,
    /// For a list key: the number of problems P (the parts' common leading axis).
    list_len: Option<usize>,
}

#[derive(Debug)]
enum PartNode<'p> {
    /// Index into [`Parts::arrays`].
    Array(usize),
    Obj(PartObj<'p>),
}

impl<'p> PartObj<'p> {
    fn child(&self, key: &str) -> Option<&PartNode<'p>> {
        self.children
            .iter()
            .find(|(k, _)| *k == key)
            .map(|(_, n)| n)
    }

    /// The name of the first part at or below this place (for errors about the place).
    fn first_part<'q>(&self, parts: &'q Parts) -> Option<&'q str> {
        let mut ids = Vec::new();
        self.arrays_below(&mut ids);
        ids.first()
            .and_then(|&i| parts.arrays().get(i))
            .map(ArrayPart::name)
            .or_else(|| {
                self.file
                    .and_then(|i| parts.files().get(i))
                    .map(|f| f.name())
            })
            .or_else(|| {
                self.children.iter().find_map(|(_, n)| match n {
                    PartNode::Obj(o) => o.first_part(parts),
                    PartNode::Array(_) => None,
                })
            })
    }

    fn arrays_below(&self, out: &mut Vec<usize>) {
        for (_, n) in &self.children {
            match n {
                PartNode::Array(i) => out.push(*i),
                PartNode::Obj(o) => o.arrays_below(out),
            }
        }
    }
}

fn conflict(name: &str, segments: &[String], message: String) -> ApiError {
    ApiError::invalid(pointer_of(segments), format!("part `{name}`: {message}"))
}

/// Where a part goes in the tree.
enum Leaf {
    Array(usize),
    File(usize),
}

fn insert<'p>(
    root: &mut PartObj<'p>,
    segments: &'p [String],
    name: &str,
    leaf: Leaf,
) -> Result<(), ApiError> {
    let Some((last, dirs)) = segments.split_last() else {
        return Err(ApiError::invalid("", "a part has an empty name"));
    };
    let mut obj = root;
    for (depth, seg) in dirs.iter().enumerate() {
        let pos = match obj.children.iter().position(|(k, _)| *k == seg.as_str()) {
            Some(p) => p,
            None => {
                obj.children
                    .push((seg.as_str(), PartNode::Obj(PartObj::default())));
                obj.children.len() - 1
            }
        };
        match obj.children.get_mut(pos) {
            Some((_, PartNode::Obj(o))) => obj = o,
            _ => {
                let outer = segments.get(..=depth).unwrap_or_default().join(".");
                return Err(conflict(
                    name,
                    segments,
                    format!("it lies inside the NPY part `{outer}`"),
                ));
            }
        }
    }
    let existing = obj.children.iter_mut().find(|(k, _)| *k == last.as_str());
    match (leaf, existing) {
        (Leaf::Array(i), None) => obj.children.push((last.as_str(), PartNode::Array(i))),
        (Leaf::Array(_), Some(_)) => {
            return Err(conflict(
                name,
                segments,
                "other parts lie inside this array's place".to_owned(),
            ));
        }
        (Leaf::File(i), None) => obj.children.push((
            last.as_str(),
            PartNode::Obj(PartObj {
                file: Some(i),
                ..PartObj::default()
            }),
        )),
        (Leaf::File(i), Some((_, PartNode::Obj(o)))) => o.file = Some(i),
        (Leaf::File(_), Some((_, PartNode::Array(_)))) => {
            return Err(conflict(
                name,
                segments,
                "it lies inside an NPY part".to_owned(),
            ));
        }
    }
    Ok(())
}

fn build_tree<'p>(parts: &'p Parts, list_keys: &[&str]) -> Result<PartObj<'p>, ApiError> {
    let mut root = PartObj::default();
    for (i, p) in parts.arrays().iter().enumerate() {
        insert(&mut root, p.segments(), p.name(), Leaf::Array(i))?;
    }
    for (i, f) in parts.files().iter().enumerate() {
        insert(&mut root, f.segments(), f.name(), Leaf::File(i))?;
    }
    if root.file.is_some() {
        return Err(ApiError::invalid("", "a file part has an empty name"));
    }
    // List keys: the parts below carry the problems on their leading axis.
    for (key, node) in &mut root.children {
        let PartNode::Obj(obj) = node else { continue };
        if !list_keys.contains(key) {
            continue;
        }
        let mut ids = Vec::new();
        obj.arrays_below(&mut ids);
        let mut first: Option<(&ArrayPart, usize)> = None;
        for id in ids {
            let Some(p) = parts.arrays().get(id) else {
                continue;
            };
            let Some(&n) = p.array().shape().first() else {
                return Err(ApiError::invalid(
                    p.pointer(),
                    format!(
                        "part `{}` has shape (); the problems of `{key}` come on a leading axis",
                        p.name()
                    ),
                ));
            };
            match first {
                None => first = Some((p, n)),
                Some((q, m)) if m != n => {
                    return Err(ApiError::invalid(
                        p.pointer(),
                        format!(
                            "part `{}` holds {n} problems (leading axis of its shape {}) but part \
                             `{}` holds {m} (shape {})",
                            p.name(),
                            ShapeDisplay(p.array().shape()),
                            q.name(),
                            ShapeDisplay(q.array().shape())
                        ),
                    ));
                }
                Some(_) => {}
            }
        }
        if let Some((p, n)) = first {
            if let Some(Value::Array(items)) = parts.request().get(*key)
                && items.len() != n
            {
                return Err(ApiError::invalid(
                    format!("/{}", escape_token(key)),
                    format!(
                        "the `{REQUEST_PART}` part lists {} problems in `{key}` but part `{}` \
                         holds {n}",
                        items.len(),
                        p.name()
                    ),
                ));
            }
            obj.list_len = Some(n);
        }
    }
    check_json(parts, &root, Some(parts.request()), "")?;
    Ok(root)
}

/// Refuses a place given both in the `request` part and as a part.
fn check_json(
    parts: &Parts,
    obj: &PartObj<'_>,
    json: Option<&Map<String, Value>>,
    pointer: &str,
) -> Result<(), ApiError> {
    if let (Some(i), Some(json)) = (obj.file, json)
        && let Some(f) = parts.files().get(i)
    {
        for key in ["text", "filename"] {
            if json.contains_key(key) {
                return Err(ApiError::invalid(
                    f.pointer(),
                    format!(
                        "part `{}`: `{key}` is given both in the `{REQUEST_PART}` part and by \
                         the file part",
                        f.name()
                    ),
                ));
            }
        }
    }
    for (key, child) in &obj.children {
        let here = format!("{pointer}/{}", escape_token(key));
        let value = json.and_then(|m| m.get(*key));
        match (child, value) {
            (_, None) => {
                if let PartNode::Obj(o) = child {
                    check_json(parts, o, None, &here)?;
                }
            }
            (PartNode::Array(i), Some(_)) => {
                let p = parts.arrays().get(*i);
                return Err(ApiError::invalid(
                    here,
                    format!(
                        "part `{}`: this array is given both in the `{REQUEST_PART}` part and \
                         as a part",
                        p.map_or("", ArrayPart::name)
                    ),
                ));
            }
            (PartNode::Obj(o), Some(Value::Object(m))) => check_json(parts, o, Some(m), &here)?,
            (PartNode::Obj(o), Some(Value::Array(items))) if o.list_len.is_some() => {
                for (i, item) in items.iter().enumerate() {
                    let item_ptr = format!("{here}/{i}");
                    let Value::Object(m) = item else {
                        return Err(ApiError::invalid(
                            item_ptr,
                            format!(
                                "not an object, but the parts under `{key}.` apply to every \
                                 problem"
                            ),
                        ));
                    };
                    check_json(parts, o, Some(m), &item_ptr)?;
                }
            }
            (PartNode::Obj(o), Some(_)) => {
                let name = o.first_part(parts).unwrap_or("");
                return Err(ApiError::invalid(
                    here,
                    format!(
                        "part `{name}`: this place is not an object in the `{REQUEST_PART}` \
                         part, so it cannot hold parts"
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// What a decode reads from besides the tree: the parts, the files' texts, and which parts
/// something read.
struct Ctx<'p> {
    parts: &'p Parts,
    texts: Vec<&'p str>,
    /// Arrays first, then files.
    consumed: Vec<Cell<bool>>,
}

impl Ctx<'_> {
    fn mark_array(&self, i: usize) {
        if let Some(c) = self.consumed.get(i) {
            c.set(true);
        }
    }

    fn mark_file(&self, i: usize) {
        if let Some(c) = self.consumed.get(self.parts.arrays().len() + i) {
            c.set(true);
        }
    }
}

/// The place being read, as a chain of segments up to the root (built only on error).
struct Path<'a> {
    parent: Option<&'a Path<'a>>,
    seg: Seg<'a>,
}

#[derive(Clone, Copy)]
enum Seg<'a> {
    Root,
    Key(&'a str),
    Index(usize),
}

impl<'a> Path<'a> {
    /// The place `seg` below this one.
    fn child(&'a self, seg: Seg<'a>) -> Self {
        Path {
            parent: Some(self),
            seg,
        }
    }

    fn pointer(&self) -> String {
        let mut segs = Vec::new();
        let mut p = Some(self);
        while let Some(here) = p {
            segs.push(here.seg);
            p = here.parent;
        }
        let mut out = String::new();
        for s in segs.iter().rev() {
            match s {
                Seg::Root => {}
                Seg::Key(k) => {
                    out.push('/');
                    out.push_str(&escape_token(k));
                }
                Seg::Index(i) => {
                    out.push('/');
                    out.push_str(&i.to_string());
                }
            }
        }
        out
    }
}

/// A decode error; its pointer is filled in by the innermost place that sees it.
#[derive(Debug)]
struct DeError {
    pointer: Option<String>,
    message: String,
}

impl DeError {
    fn at(pointer: String, message: String) -> Self {
        Self {
            pointer: Some(pointer),
            message,
        }
    }

    fn into_api(self) -> ApiError {
        ApiError::invalid(self.pointer.unwrap_or_default(), self.message)
    }
}

impl fmt::Display for DeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for DeError {}

impl de::Error for DeError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        Self {
            pointer: None,
            message: msg.to_string(),
        }
    }
}

/// What stands at a place.
#[derive(Clone, Copy)]
enum Node<'p> {
    /// A value of the `request` part with no part inside.
    Json(&'p Value),
    /// A string (a file's name).
    Str(&'p str),
    /// A file's text (index into the files).
    FileText(usize),
    /// An object: JSON keys merged with the parts at this place.
    Merged {
        json: Option<&'p Map<String, Value>>,
        obj: &'p PartObj<'p>,
    },
    /// A list key with parts: P objects.
    List {
        json: Option<&'p Value>,
        obj: &'p PartObj<'p>,
        len: usize,
    },
    /// An NPY array from `axis` on, starting at byte `offset`; `root` for the part's own place
    /// (a list problem's slice is one too).
    View {
        part: &'p ArrayPart,
        id: usize,
        axis: usize,
        offset: usize,
        root: bool,
    },
}

struct De<'p, 'a> {
    ctx: &'a Ctx<'p>,
    node: Node<'p>,
    path: &'a Path<'a>,
    /// The problem index inside a list key (parts below are sliced at it).
    item: Option<usize>,
}

impl<'p> De<'p, '_> {
    /// Fills in this place as the error's pointer if no deeper place did.
    fn here(&self, e: DeError) -> DeError {
        located(e, self.path)
    }

    fn json_error(&self, e: serde_json::Error) -> DeError {
        DeError::at(self.path.pointer(), e.to_string())
    }

    fn mark(&self) {
        match self.node {
            Node::View { id, root: true, .. } => self.ctx.mark_array(id),
            Node::FileText(i) => self.ctx.mark_file(i),
            _ => {}
        }
    }

    fn shape_error(&self, part: &ArrayPart, expected: &[usize], extra: &str) -> DeError {
        DeError::at(
            part.pointer(),
            format!(
                "part `{}` has shape {}; expected {}{extra}",
                part.name(),
                ShapeDisplay(part.array().shape()),
                ShapeDisplay(expected)
            ),
        )
    }

    /// A number read from an array place, or the shape error if the place is not a leaf.
    fn number<V: Visitor<'p>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.node {
            Node::View {
                part, axis, offset, ..
            } => {
                let shape = part.array().shape();
                if axis < shape.len() {
                    let expected = shape.get(..axis).unwrap_or_default();
                    return Err(self.shape_error(part, expected, " (a number is expected here)"));
                }
                self.mark();
                let v = part.array().read_at(offset).ok_or_else(|| {
                    DeError::at(part.pointer(), "element outside the payload".to_owned())
                })?;
                visitor.visit_f64(v).map_err(|e| self.here(e))
            }
            _ => self.deserialize_any(visitor),
        }
    }

    fn merged_map(
        &self,
        json: Option<&'p Map<String, Value>>,
        obj: &'p PartObj<'p>,
    ) -> Fields<'p, '_, MergedEntries<'p, '_>> {
        let shadowed = |k: &str| obj.child(k).is_some();
        let json_count = json.map_or(0, |m| m.keys().filter(|k| !shadowed(k)).count());
        let file = obj
            .file
            .and_then(|i| self.ctx.parts.files().get(i).map(|f| (i, f)));
        let file_count = file.map_or(0, |(_, f)| 1 + usize::from(f.filename().is_some()));
        Fields {
            ctx: self.ctx,
            path: self.path,
            item: self.item,
            entries: MergedEntries {
                ctx: self.ctx,
                item: self.item,
                obj,
                file: file.map(|(i, f)| (i, f.filename())),
                stage: 0,
                json_source: json,
                json: json.map(|m| m.iter()),
                child: 0,
            },
            remaining: file_count + json_count + obj.children.len(),
            pending: None,
        }
    }

    /// The `len` places below this one, the i-th holding `at(i)` (its node and list item).
    fn items<F>(&self, len: usize, at: F) -> Items<'p, '_, F> {
        Items {
            ctx: self.ctx,
            path: self.path,
            at,
            i: 0,
            len,
        }
    }
}

/// `deserialize_<kind>` methods of [`De`] for the sequence kinds: [`De::sequence`] with the
/// target's length when it has a fixed one (as `serde::forward_to_deserialize_any!` forwards the
/// others to `deserialize_any`).
macro_rules! forward_to_sequence {
    ($($method:ident($($arg:ident: $ty:ty),*) => $len:expr;)*) => {$(
        fn $method<V: Visitor<'p>>(self, $($arg: $ty,)* visitor: V) -> Result<V::Value, DeError> {
            self.sequence($len, visitor)
        }
    )*};
}

impl<'p> Deserializer<'p> for De<'p, '_> {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'p>>(self, visitor: V) -> Result<V::Value, DeError> {
        self.mark();
        let r = match self.node {
            Node::Json(Value::Object(m)) => visitor.visit_map(Fields {
                ctx: self.ctx,
                path: self.path,
                item: None,
                entries: m
                    .iter()
                    .map(|(k, v)| (k.as_str(), Node::Json(v), None::<Origin<'p>>)),
                remaining: m.len(),
                pending: None,
            }),
            Node::Json(Value::Array(a)) => visitor
                .visit_seq(self.items(a.len(), move |i| a.get(i).map(|v| (Node::Json(v), None)))),
            Node::Json(v) => return v.deserialize_any(visitor).map_err(|e| self.json_error(e)),
            Node::Str(s) => visitor.visit_borrowed_str(s),
            Node::FileText(i) => match self.ctx.texts.get(i) {
                Some(t) => visitor.visit_borrowed_str(t),
                None => visitor.visit_str(""),
            },
            Node::Merged { json, obj } => visitor.visit_map(self.merged_map(json, obj)),
            // Problem i: the JSON object (or the i-th of a JSON array) merged with slice i of
            // the parts below.
            Node::List { json, obj, len } => visitor.visit_seq(self.items(len, move |i| {
                let json = match json {
                    Some(Value::Object(m)) => Some(m),
                    Some(Value::Array(a)) => a.get(i).and_then(Value::as_object),
                    _ => None,
                };
                Some((Node::Merged { json, obj }, Some(i)))
            })),
            Node::View {
                part,
                id,
                axis,
                offset,
                ..
            } => {
                let shape = part.array().shape();
                match shape.get(axis) {
                    None => return self.number(visitor),
                    Some(&len) => {
                        let stride = part.array().stride(axis);
                        visitor.visit_seq(self.items(len, move |i| {
                            // The offset is below Π shape × itemsize, which the reader proved
                            // fits in a usize.
                            let view = Node::View {
                                part,
                                id,
                                axis: axis + 1,
                                offset: offset + i * stride,
                                root: false,
                            };
                            Some((view, None))
                        }))
                    }
                }
            }
        };
        r.map_err(|e| self.here(e))
    }

    fn deserialize_f64<V: Visitor<'p>>(self, visitor: V) -> Result<V::Value, DeError> {
        self.number(visitor)
    }

    fn deserialize_f32<V: Visitor<'p>>(self, visitor: V) -> Result<V::Value, DeError> {
        self.number(visitor)
    }

    fn deserialize_option<V: Visitor<'p>>(self, visitor: V) -> Result<V::Value, DeError> {
        if let Node::Json(Value::Null) = self.node {
            return visitor.visit_none().map_err(|e| self.here(e));
        }
        let path = self.path;
        visitor.visit_some(self).map_err(|e| located(e, path))
    }

    fn deserialize_newtype_struct<V: Visitor<'p>>(
        self,
        _name: &'static str,
        visitor: V,
    ) -> Result<V::Value, DeError> {
        let path = self.path;
        visitor
            .visit_newtype_struct(self)
            .map_err(|e| located(e, path))
    }

    forward_to_sequence! {
        deserialize_seq() => None;
        deserialize_tuple(len: usize) => Some(len);
        deserialize_tuple_struct(_name: &'static str, len: usize) => Some(len);
    }

    fn deserialize_enum<V: Visitor<'p>>(
        self,
        name: &'static str,
        variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, DeError> {
        match self.node {
            Node::Json(v) => v
                .deserialize_enum(name, variants, visitor)
                .map_err(|e| self.json_error(e)),
            Node::Merged { json, obj } => {
                let map = self.merged_map(json, obj);
                let r = visitor.visit_enum(MapAccessDeserializer::new(map));
                r.map_err(|e| self.here(e))
            }
            Node::Str(s) => visitor
                .visit_enum(s.into_deserializer())
                .map_err(|e| self.here(e)),
            _ => self.deserialize_any(visitor),
        }
    }

    fn deserialize_ignored_any<V: Visitor<'p>>(self, visitor: V) -> Result<V::Value, DeError> {
        // Not a read: a part below stays unconsumed, so it is reported as unknown.
        visitor.visit_unit()
    }

    serde::forward_to_deserialize_any! {
        <W: Visitor<'p>>
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 char str string bytes byte_buf unit
        unit_struct map struct identifier
    }
}

impl<'p> De<'p, '_> {
    /// A sequence is expected (of `len` items for a fixed-length target).
    fn sequence<V: Visitor<'p>>(self, len: Option<usize>, visitor: V) -> Result<V::Value, DeError> {
        match self.node {
            Node::View { part, axis, .. } => {
                let shape = part.array().shape();
                match (shape.get(axis), len) {
                    (None, Some(want)) => {
                        let mut expected = shape.to_vec();
                        expected.push(want);
                        Err(self.shape_error(part, &expected, ""))
                    }
                    (None, None) => {
                        let mut expected = shape.to_vec();
                        expected.push(1);
                        Err(self.shape_error(
                            part,
                            &expected,
                            " (a sequence is expected here: one more axis)",
                        ))
                    }
                    (Some(&n), Some(want)) if n != want => {
                        let mut expected = shape.to_vec();
                        if let Some(d) = expected.get_mut(axis) {
                            *d = want;
                        }
                        Err(self.shape_error(part, &expected, ""))
                    }
                    _ => self.deserialize_any(visitor),
                }
            }
            Node::Merged { obj, .. } if obj.file.is_some() => {
                let f = obj.file.and_then(|i| self.ctx.parts.files().get(i));
                Err(DeError::at(
                    f.map(|f| f.pointer()).unwrap_or_default(),
                    format!(
                        "part `{}` is not an NPY file (a sequence is expected here)",
                        f.map_or("", |f| f.name())
                    ),
                ))
            }
            _ => self.deserialize_any(visitor),
        }
    }
}

/// `e` with the pointer of `path` if no deeper place gave it one.
fn located(mut e: DeError, path: &Path<'_>) -> DeError {
    if e.pointer.is_none() {
        e.pointer = Some(path.pointer());
    }
    e
}

/// An error about a key (an unknown field): it points at the key, as the JSON decoder's
/// does, and names the part the key came from.
fn key_error(e: DeError, path: &Path<'_>, key: &str, from: Option<&str>) -> DeError {
    let mut e = located(e, &path.child(Seg::Key(key)));
    if let Some(name) = from {
        e.message = format!("{} (from part `{name}`)", e.message);
    }
    e
}

/// A key of an object, what stands at it, and the part it came from (for errors).
type Entry<'p> = (&'p str, Node<'p>, Option<Origin<'p>>);

/// An object given to serde: the `request` part's own (no part inside) or a merged one.
struct Fields<'p, 'a, E> {
    ctx: &'a Ctx<'p>,
    path: &'a Path<'a>,
    /// The problem index inside a list key, passed to the values.
    item: Option<usize>,
    entries: E,
    remaining: usize,
    /// The key just given and its value.
    pending: Option<Entry<'p>>,
}

impl<'p, E: Iterator<Item = Entry<'p>>> MapAccess<'p> for Fields<'p, '_, E> {
    type Error = DeError;

    fn next_key_seed<K: DeserializeSeed<'p>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, DeError> {
        let Some((key, node, from)) = self.entries.next() else {
            return Ok(None);
        };
        self.remaining = self.remaining.saturating_sub(1);
        self.pending = Some((key, node, from));
        seed.deserialize(BorrowedStrDeserializer::new(key))
            .map(Some)
            .map_err(|e| key_error(e, self.path, key, from.and_then(|o| o.name(self.ctx.parts))))
    }

    fn next_value_seed<V: DeserializeSeed<'p>>(&mut self, seed: V) -> Result<V::Value, DeError> {
        let Some((key, node, _)) = self.pending.take() else {
            return Err(de::Error::custom("a value without a key"));
        };
        seed.deserialize(De {
            ctx: self.ctx,
            node,
            path: &self.path.child(Seg::Key(key)),
            item: self.item,
        })
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.remaining)
    }
}

/// A sequence given to serde: a JSON array, an axis of an NPY array, or the problems of a list
/// key; item i stands at `at(i)`.
struct Items<'p, 'a, F> {
    ctx: &'a Ctx<'p>,
    path: &'a Path<'a>,
    at: F,
    i: usize,
    len: usize,
}

impl<'p, F: Fn(usize) -> Option<(Node<'p>, Option<usize>)>> SeqAccess<'p> for Items<'p, '_, F> {
    type Error = DeError;

    #[inline]
    fn next_element_seed<T: DeserializeSeed<'p>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, DeError> {
        if self.i >= self.len {
            return Ok(None);
        }
        let Some((node, item)) = (self.at)(self.i) else {
            return Ok(None);
        };
        let i = self.i;
        self.i += 1;
        seed.deserialize(De {
            ctx: self.ctx,
            node,
            path: &self.path.child(Seg::Index(i)),
            item,
        })
        .map(Some)
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.len - self.i)
    }
}

/// The entries of an object merged from the `request` part's keys and the parts at its place:
/// the file's `text` and `filename` first, then the JSON keys, then the parts' keys.
struct MergedEntries<'p, 'a> {
    ctx: &'a Ctx<'p>,
    item: Option<usize>,
    obj: &'p PartObj<'p>,
    file: Option<(usize, Option<&'p str>)>,
    /// 0: the file's text, 1: its name, 2: JSON keys, 3: part keys.
    stage: u8,
    json_source: Option<&'p Map<String, Value>>,
    json: Option<serde_json::map::Iter<'p>>,
    child: usize,
}

/// The part a key of a merged object came from, for errors (a name is looked up only then).
#[derive(Clone, Copy)]
enum Origin<'p> {
    Named(&'p str),
    Below(&'p PartObj<'p>),
}

impl<'p> Origin<'p> {
    fn name(self, parts: &'p Parts) -> Option<&'p str> {
        match self {
            Origin::Named(n) => Some(n),
            Origin::Below(o) => o.first_part(parts),
        }
    }
}

impl<'p> Iterator for MergedEntries<'p, '_> {
    type Item = Entry<'p>;

    fn next(&mut self) -> Option<Entry<'p>> {
        loop {
            match self.stage {
                0 => {
                    self.stage = 1;
                    if let Some((i, _)) = self.file {
                        return Some(("text", Node::FileText(i), self.file_origin(i)));
                    }
                }
                1 => {
                    self.stage = 2;
                    if let Some((i, Some(filename))) = self.file {
                        return Some(("filename", Node::Str(filename), self.file_origin(i)));
                    }
                }
                2 => {
                    let obj = self.obj;
                    match self
                        .json
                        .as_mut()
                        .and_then(|it| it.by_ref().find(|(k, _)| obj.child(k.as_str()).is_none()))
                    {
                        Some((k, v)) => return Some((k.as_str(), Node::Json(v), None)),
                        None => self.stage = 3,
                    }
                }
                _ => {
                    let (key, node) = self.obj.children.get(self.child)?;
                    self.child += 1;
                    let json = self.json_at(key);
                    let (node, name) = match node {
                        PartNode::Array(id) => {
                            let part = self.ctx.parts.arrays().get(*id)?;
                            let (axis, offset) = match self.item {
                                Some(i) => (1, i * part.array().stride(0)),
                                None => (0, 0),
                            };
                            (
                                Node::View {
                                    part,
                                    id: *id,
                                    axis,
                                    offset,
                                    root: true,
                                },
                                Some(Origin::Named(part.name())),
                            )
                        }
                        PartNode::Obj(o) => {
                            let name = Some(Origin::Below(o));
                            match o.list_len {
                                Some(len) => (Node::List { json, obj: o, len }, name),
                                None => (
                                    Node::Merged {
                                        json: json.and_then(Value::as_object),
                                        obj: o,
                                    },
                                    name,
                                ),
                            }
                        }
                    };
                    return Some((key, node, name));
                }
            }
        }
    }
}

impl<'p> MergedEntries<'p, '_> {
    /// File part `i`, as the origin of its `text` and `filename`.
    fn file_origin(&self, i: usize) -> Option<Origin<'p>> {
        self.ctx
            .parts
            .files()
            .get(i)
            .map(|f| Origin::Named(f.name()))
    }

    /// The `request` part's value at `key` of this object (the JSON object this one merges).
    fn json_at(&self, key: &str) -> Option<&'p Value> {
        self.json_source.and_then(|m| m.get(key))
    }
}

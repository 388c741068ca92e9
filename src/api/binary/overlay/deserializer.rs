//! The deserializer of one place: a JSON value, a part, or an object merging both.

use super::access::{Fields, Items, MergedEntries, Origin};
use super::tree::PartObj;
use crate::api::binary::multipart::{ArrayPart, Parts};
use crate::api::binary::npy::ShapeDisplay;
use crate::api::error::{ApiError, escape_token};
use serde::de::value::MapAccessDeserializer;
use serde::de::{self, Deserializer, IntoDeserializer, Visitor};
use serde_json::{Map, Value};
use std::cell::Cell;
use std::fmt;

/// What a decode reads from besides the tree: the parts, the files' texts, and which parts
/// something read.
pub(super) struct Ctx<'p> {
    pub(super) parts: &'p Parts,
    pub(super) texts: Vec<&'p str>,
    /// Arrays first, then files.
    pub(super) consumed: Vec<Cell<bool>>,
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
pub(super) struct Path<'a> {
    pub(super) parent: Option<&'a Path<'a>>,
    pub(super) seg: Seg<'a>,
}

#[derive(Clone, Copy)]
pub(super) enum Seg<'a> {
    Root,
    Key(&'a str),
    Index(usize),
}

impl<'a> Path<'a> {
    /// The place `seg` below this one.
    pub(super) fn child(&'a self, seg: Seg<'a>) -> Self {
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
pub(super) struct DeError {
    pub(super) pointer: Option<String>,
    pub(super) message: String,
}

impl DeError {
    fn at(pointer: String, message: String) -> Self {
        Self {
            pointer: Some(pointer),
            message,
        }
    }

    pub(super) fn into_api(self) -> ApiError {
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
pub(super) enum Node<'p> {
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

pub(super) struct De<'p, 'a> {
    pub(super) ctx: &'a Ctx<'p>,
    pub(super) node: Node<'p>,
    pub(super) path: &'a Path<'a>,
    /// The problem index inside a list key (parts below are sliced at it).
    pub(super) item: Option<usize>,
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
pub(super) fn key_error(e: DeError, path: &Path<'_>, key: &str, from: Option<&str>) -> DeError {
    let mut e = located(e, &path.child(Seg::Key(key)));
    if let Some(name) = from {
        e.message = format!("{} (from part `{name}`)", e.message);
    }
    e
}

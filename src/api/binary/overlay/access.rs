//! What serde walks through: the entries of an object, the items of a sequence, and the
//! merge of JSON and part keys at one place.

use super::deserializer::{Ctx, De, DeError, Node, Path, Seg, key_error};
use super::tree::{PartNode, PartObj};
use crate::api::binary::multipart::Parts;
use serde::de::value::BorrowedStrDeserializer;
use serde::de::{self, DeserializeSeed, MapAccess, SeqAccess};
use serde_json::{Map, Value};

/// A key of an object, what stands at it, and the part it came from (for errors).
type Entry<'p> = (&'p str, Node<'p>, Option<Origin<'p>>);

/// An object given to serde: the `request` part's own (no part inside) or a merged one.
pub(super) struct Fields<'p, 'a, E> {
    pub(super) ctx: &'a Ctx<'p>,
    pub(super) path: &'a Path<'a>,
    /// The problem index inside a list key, passed to the values.
    pub(super) item: Option<usize>,
    pub(super) entries: E,
    pub(super) remaining: usize,
    /// The key just given and its value.
    pub(super) pending: Option<Entry<'p>>,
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
pub(super) struct Items<'p, 'a, F> {
    pub(super) ctx: &'a Ctx<'p>,
    pub(super) path: &'a Path<'a>,
    pub(super) at: F,
    pub(super) i: usize,
    pub(super) len: usize,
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
pub(super) struct MergedEntries<'p, 'a> {
    pub(super) ctx: &'a Ctx<'p>,
    pub(super) item: Option<usize>,
    pub(super) obj: &'p PartObj<'p>,
    pub(super) file: Option<(usize, Option<&'p str>)>,
    /// 0: the file's text, 1: its name, 2: JSON keys, 3: part keys.
    pub(super) stage: u8,
    pub(super) json_source: Option<&'p Map<String, Value>>,
    pub(super) json: Option<serde_json::map::Iter<'p>>,
    pub(super) child: usize,
}

/// The part a key of a merged object came from, for errors (a name is looked up only then).
#[derive(Clone, Copy)]
pub(super) enum Origin<'p> {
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

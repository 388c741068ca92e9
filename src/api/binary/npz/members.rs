//! The second pass: the members, and the numbers written straight into them.

use super::places::{Frame, Trie, lookup_key};
use super::{Leaf, NpzError, Sink};
use serde::Serialize;
use serde::ser;
use serde_json::Value;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum MemberKind {
    Float,
    Int,
    Bool,
}

impl MemberKind {
    pub(super) fn descr(self) -> &'static str {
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
pub(super) struct Member {
    pub(super) name: String,
    pub(super) kind: MemberKind,
    pub(super) shape: Vec<usize>,
    /// Element strides of the array levels above the place (C order).
    pub(super) strides: Vec<usize>,
    pub(super) place: usize,
    pub(super) data: Vec<u8>,
}

impl Member {
    pub(super) fn new(
        name: String,
        kind: MemberKind,
        shape: Vec<usize>,
        slots: usize,
        place: usize,
    ) -> Self {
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

    /// Writes a column's numbers from the slot of the current array indices on: the column's
    /// own axes are this member's last ones, so its numbers are one run of slots.
    fn put_column(&mut self, index: &[usize], values: &[f64]) {
        if self.kind != MemberKind::Float {
            return;
        }
        let slot: usize = index.iter().zip(&self.strides).map(|(i, s)| i * s).sum();
        if let Some(dst) = self.data.get_mut(slot * 8..(slot + values.len()) * 8) {
            dst.copy_from_slice(bytemuck::cast_slice(values));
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

/// The rest of the answer, in the answer's own key order; an object's keys are the places of
/// the trie they lead to (no string is copied per entry of a list).
#[derive(Debug)]
pub(super) enum Out {
    Leaf(Value),
    Object(Vec<(usize, Out)>),
    Array(Vec<Out>),
}

/// An [`Out`] with the trie that names its keys, for `serde_json`.
pub(super) struct Named<'a> {
    pub(super) out: &'a Out,
    pub(super) trie: &'a Trie,
}

impl Serialize for Named<'_> {
    fn serialize<S: ser::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use ser::{SerializeMap, SerializeSeq};
        let at = |out| Named {
            out,
            trie: self.trie,
        };
        match self.out {
            Out::Leaf(v) => v.serialize(s),
            Out::Object(entries) => {
                let mut m = s.serialize_map(Some(entries.len()))?;
                for (place, v) in entries {
                    m.serialize_entry(self.trie.key_of(*place), &at(v))?;
                }
                m.end()
            }
            Out::Array(items) => {
                let mut q = s.serialize_seq(Some(items.len()))?;
                for v in items {
                    q.serialize_element(&at(v))?;
                }
                q.end()
            }
        }
    }
}

enum Built {
    Object {
        map: Vec<(usize, Out)>,
        /// The place of the key just given.
        key: Option<usize>,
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
pub(super) struct Writer<'t> {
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
    pub(super) fn new(trie: &'t Trie, members: Vec<Member>) -> Self {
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

    pub(super) fn finish(self) -> Result<(Vec<Member>, Out), NpzError> {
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

    fn key(&mut self, key: &str, stable: bool) -> Result<(), NpzError> {
        if let Some(Frame::Object { place, hint }) = self.nav.last_mut() {
            // Lookups only: a place the first pass did not see means the value changed.
            self.cur = lookup_key(self.trie, *place, key, stable, hint).ok_or_else(|| {
                NpzError("the answer changed between its two serialisations".to_owned())
            })?;
        }
        if let Some(Built::Object { key: k, .. }) = self.built.last_mut() {
            *k = Some(self.cur);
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

    fn column(&mut self, shape: &[usize], values: &[f64]) -> Result<(), NpzError> {
        let mut place = Some(self.cur);
        for &n in shape {
            if n == 0 {
                place = None;
                break;
            }
            place = place
                .and_then(|p| self.trie.places.get(p))
                .and_then(|p| p.element);
        }
        let member = place
            .and_then(|p| self.trie.places.get(p))
            .and_then(|p| p.member);
        match member {
            Some(m) if !values.is_empty() => {
                if let Some(member) = self.members.get_mut(m) {
                    member.put_column(&self.index, values);
                }
                self.deliver(Left::Gone);
            }
            _ => {
                // Not a member (empty, a ragged place, or past the size budget): the numbers
                // stay in response.json at their place, as nested arrays (what the events of
                // an empty array leave too).
                let value = serde_json::to_value(super::Nested { values, shape })
                    .map_err(|e| NpzError(e.to_string()))?;
                self.deliver(Left::Value(Out::Leaf(value)));
            }
        }
        Ok(())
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

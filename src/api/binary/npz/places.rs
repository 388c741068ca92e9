//! The first pass: the trie of places of the JSON form, and what each place holds.

use super::members::{Member, MemberKind};
use super::{Leaf, NpzError, Sink};
use std::collections::HashMap;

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
pub(super) struct Place {
    parent: Option<usize>,
    /// The key leading here; `None` for an array's element place.
    key: Option<String>,
    keys: Vec<(String, usize)>,
    /// The address and length of the key as the answer last gave it at each of `keys` (a
    /// `&'static str` of a derived `Serialize` is the same each time: compared before the text).
    key_addrs: Vec<(usize, usize)>,
    /// Position in `keys` of each key (for lookups that miss the hint).
    index: HashMap<String, usize>,
    pub(super) element: Option<usize>,
    /// As an array: the length of every instance, if they agree.
    len: Option<usize>,
    ragged: bool,
    kinds: u8,
    pub(super) member: Option<usize>,
}

#[derive(Debug, Default)]
pub(super) struct Trie {
    pub(super) places: Vec<Place>,
}

impl Trie {
    fn new() -> Self {
        Self {
            places: vec![Place::default()],
        }
    }

    /// The key that leads to place `i` (`""` for the root or an array's element).
    pub(super) fn key_of(&self, i: usize) -> &str {
        self.places
            .get(i)
            .and_then(|p| p.key.as_deref())
            .unwrap_or("")
    }

    fn place(&mut self, i: usize) -> Option<&mut Place> {
        self.places.get_mut(i)
    }

    /// The place of `key` under `object`, created if new; `hint` as in [`lookup_key`].
    fn key_place(
        &mut self,
        object: usize,
        key: &str,
        stable: bool,
        hint: &mut usize,
    ) -> Option<usize> {
        if let Some(id) = lookup_key(self, object, key, stable, hint) {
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
        // Only a stable key's address identifies it (a map key is a temporary string).
        place.key_addrs.push(if stable {
            (key.as_ptr() as usize, key.len())
        } else {
            (0, usize::MAX)
        });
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

pub(super) enum Frame {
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
pub(super) struct Analyzer {
    trie: Trie,
    stack: Vec<Frame>,
    cur: usize,
    /// Events seen: the size of the answer, which bounds the members' sizes.
    events: usize,
}

impl Analyzer {
    pub(super) fn new() -> Self {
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
    pub(super) fn finish(self) -> (Trie, Vec<Member>) {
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

    fn key(&mut self, key: &str, stable: bool) -> Result<(), NpzError> {
        self.events += 1;
        if let Some(Frame::Object { place, hint }) = self.stack.last_mut() {
            self.cur = self
                .trie
                .key_place(*place, key, stable, hint)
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

    fn column(&mut self, shape: &[usize], values: &[f64]) -> Result<(), NpzError> {
        // As the nested arrays' events would: each level an array of its length, its element
        // place below (not reached through an empty level), numbers at the innermost place.
        self.events += 1 + 2 * values.len();
        let mut place = self.cur;
        for &n in shape {
            let p = self
                .trie
                .place(place)
                .ok_or_else(|| NpzError("bad column place".to_owned()))?;
            p.kinds |= ARRAY;
            match p.len {
                None if !p.ragged => p.len = Some(n),
                Some(m) if m != n => {
                    p.ragged = true;
                    p.len = None;
                }
                _ => {}
            }
            if n == 0 {
                return Ok(());
            }
            place = self
                .trie
                .element_place(place)
                .ok_or_else(|| NpzError("bad column place".to_owned()))?;
        }
        if let Some(p) = self.trie.place(place) {
            p.kinds |= FLOAT;
        }
        Ok(())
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

/// The place of `key` under `object`. `hint` is the position among its keys to try first,
/// moved past the key found: the objects of a list repeat their keys in one order. A `stable`
/// key is matched there by its address, without comparing the text.
pub(super) fn lookup_key(
    trie: &Trie,
    object: usize,
    key: &str,
    stable: bool,
    hint: &mut usize,
) -> Option<usize> {
    let place = trie.places.get(object)?;
    if let (Some((k, id)), Some(&addr)) = (place.keys.get(*hint), place.key_addrs.get(*hint))
        && ((stable && addr == (key.as_ptr() as usize, key.len())) || k == key)
    {
        *hint += 1;
        return Some(*id);
    }
    let pos = *place.index.get(key)?;
    *hint = pos + 1;
    place.keys.get(pos).map(|(_, id)| *id)
}

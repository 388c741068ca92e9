//! The parts arranged by their names, and the checks of that tree against the `request`
//! part's JSON.

use crate::api::binary::multipart::{ArrayPart, Parts, REQUEST_PART, pointer_of};
use crate::api::binary::npy::ShapeDisplay;
use crate::api::error::{ApiError, escape_token};
use serde_json::{Map, Value};

/// The parts arranged by their names: a tree of objects whose leaves are NPY parts.
#[derive(Debug, Default)]
pub(super) struct PartObj<'p> {
    /// The file part presented at this place (index into [`Parts::files`]).
    pub(super) file: Option<usize>,
    /// Keys that parts add at this place, in the order the parts came.
    pub(super) children: Vec<(&'p str, PartNode<'p>)>,
    /// For a list key: the number of problems P (the parts' common leading axis).
    pub(super) list_len: Option<usize>,
}

#[derive(Debug)]
pub(super) enum PartNode<'p> {
    /// Index into [`Parts::arrays`].
    Array(usize),
    Obj(PartObj<'p>),
}

impl<'p> PartObj<'p> {
    pub(super) fn child(&self, key: &str) -> Option<&PartNode<'p>> {
        self.children
            .iter()
            .find(|(k, _)| *k == key)
            .map(|(_, n)| n)
    }

    /// The name of the first part at or below this place (for errors about the place).
    pub(super) fn first_part<'q>(&self, parts: &'q Parts) -> Option<&'q str> {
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

pub(super) fn build_tree<'p>(
    parts: &'p Parts,
    list_keys: &[&str],
) -> Result<PartObj<'p>, ApiError> {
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

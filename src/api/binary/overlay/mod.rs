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

mod access;
mod deserializer;
mod tree;

use super::multipart::Parts;
use crate::api::error::{ApiError, FieldError, MAX_REPORTED_ERRORS};
use deserializer::{Ctx, De, DeError, Node, Path, Seg};
use serde::de::DeserializeOwned;
use std::cell::Cell;
use tree::build_tree;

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

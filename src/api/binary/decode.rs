//! The typed request of a multipart body: the `request` part read by the JSON decoder, then every
//! NPY part written into the array field at its place without serde.
//!
//! ```text
//! 1. places    each part's dotted name is a place in the request object: `null` stands there
//!              (its parent objects created; a file joins an object there), so that the JSON
//!              decoder names an unknown field
//!              (`c.quaternions` → `/c/quaternions`), refuses a part where a non-array field
//!              is (`degrees`), and keeps required objects (`a`); an array given both ways, or
//!              a place inside a non-object, is refused here
//!    lists     parts under a list key (`problems.source`, (P, N, 3)) carry P problems on their
//!              first axis: the request's `problems` object applies to every problem (it is
//!              read once and repeated P times), or its array lists the P problems
//! 2. decode    the request object, as JSON (the same errors and pointers as a JSON body)
//! 3. fill      each part into its field ([`Slots::slot`]): an aligned native `<f8` C-order
//!              payload as a view of the body, anything else by one conversion loop; a list
//!              problem takes slice i; a file part's text and name fill a file field
//! ```
//!
//! A part whose place no field of the request takes is a 422 naming it, as is a wrong shape
//! (both shapes in the message) and a file part that is not UTF-8 or stands for an array. NaN
//! and infinities are written as they are: the conversion into geometry types rejects them per
//! element, as it rejects JSON numbers out of range.

use super::multipart::{ArrayPart, FilePart, Parts, REQUEST_PART, pointer_of};
use super::npy::{NpyArray, ShapeDisplay, ShapeMismatch};
use crate::api::block::{Block, Element};
use crate::api::error::{ApiError, FieldError, escape_token};
use crate::api::pipeline::json::{self, Decode};
use crate::api::pipeline::{Items, Parsed};
use crate::api::wire::Mat3;
use serde_json::{Map, Value};

/// The slots of a request that parts fill, by their place (a part's name split at its dots).
pub trait Slots {
    /// The field at `place`, if one takes a part there.
    fn slot(&mut self, place: &[&str]) -> Option<Slot<'_>>;
}

/// A field that a part fills.
pub enum Slot<'a> {
    /// An array field: an NPY part.
    Array(&'a mut dyn ArrayField),
    /// A file field (a trajectory's text): a file part.
    File(&'a mut dyn FileField),
    /// A list of problems (`problems`, `frames`): parts below it, one problem per slice.
    List(&'a mut dyn ListField),
}

/// A field that an NPY part fills.
pub trait ArrayField {
    /// Fills the field from `array`, or from its slice `item` along the first axis.
    ///
    /// # Errors
    /// The shape the field needs, when the array's is another.
    fn fill(&mut self, array: &NpyArray, item: Option<usize>) -> Result<(), ShapeMismatch>;
}

impl<E: Element> ArrayField for Option<Block<E>> {
    fn fill(&mut self, array: &NpyArray, item: Option<usize>) -> Result<(), ShapeMismatch> {
        *self = Some(array.block(item)?);
        Ok(())
    }
}

impl ArrayField for Option<Mat3> {
    fn fill(&mut self, array: &NpyArray, item: Option<usize>) -> Result<(), ShapeMismatch> {
        let v = array.exact(item, &[3, 3])?;
        *self = Some(std::array::from_fn(|r| {
            std::array::from_fn(|c| v.get(3 * r + c).copied().unwrap_or(f64::NAN))
        }));
        Ok(())
    }
}

impl ArrayField for Option<f64> {
    /// A 0-d array is a number.
    fn fill(&mut self, array: &NpyArray, item: Option<usize>) -> Result<(), ShapeMismatch> {
        *self = array.exact(item, &[])?.first().copied();
        Ok(())
    }
}

impl ArrayField for Option<Items<Mat3>> {
    /// A list of independent matrices, (P, 3, 3): every one valid as read.
    fn fill(&mut self, array: &NpyArray, item: Option<usize>) -> Result<(), ShapeMismatch> {
        let block = array.block::<Mat3>(item)?;
        *self = Some(Items::new(
            block.iter().copied().map(Parsed::Valid).collect(),
        ));
        Ok(())
    }
}

/// A field that a file part fills: its text and file name.
pub trait FileField {
    /// Whether the `request` part gave the text or the name already (they cannot come both
    /// ways): the name of that field.
    fn given(&self) -> Option<&'static str>;
    /// Fills the field.
    fn fill(&mut self, text: String, filename: Option<String>);
}

/// A list of independent problems whose parts come on a leading axis.
pub trait ListField {
    /// The number of problems.
    fn count(&self) -> usize;
    /// Makes the list `n` copies of its one problem (the `request` part's `problems` object,
    /// which applies to every problem).
    fn repeat(&mut self, n: usize);
    /// Problem `i` (`None` past the end): the problem, or the error it was read with.
    fn item(&mut self, i: usize) -> Option<Result<&mut dyn Slots, &ApiError>>;
}

impl<T: Slots + Clone> ListField for Items<T> {
    fn count(&self) -> usize {
        self.len()
    }

    fn repeat(&mut self, n: usize) {
        if let Some(first) = self.as_slice().first().cloned() {
            *self = Items::new(vec![first; n]);
        }
    }

    fn item(&mut self, i: usize) -> Option<Result<&mut dyn Slots, &ApiError>> {
        self.as_mut_slice().get_mut(i).map(|item| match item {
            Parsed::Valid(t) => Ok(t as &mut dyn Slots),
            Parsed::Invalid(e) => Err(&*e),
        })
    }
}

/// A part as the decoder places it.
struct Placed<'p> {
    name: &'p str,
    segments: Vec<&'p str>,
    pointer: String,
    what: What<'p>,
}

enum What<'p> {
    Array(&'p NpyArray),
    File(&'p FilePart),
}

impl<'p> Placed<'p> {
    fn array(p: &'p ArrayPart) -> Self {
        Self {
            name: p.name(),
            segments: p.segments().iter().map(String::as_str).collect(),
            pointer: p.pointer(),
            what: What::Array(p.array()),
        }
    }

    fn file(f: &'p FilePart) -> Self {
        Self {
            name: f.name(),
            segments: f.segments().iter().map(String::as_str).collect(),
            pointer: f.pointer(),
            what: What::File(f),
        }
    }

    fn error(&self, message: impl std::fmt::Display) -> ApiError {
        ApiError::invalid(
            self.pointer.clone(),
            format!("part `{}`: {message}", self.name),
        )
    }

    fn takes_no_part(&self) -> ApiError {
        match self.what {
            What::Array(_) => self.error(format!("`{}` takes no array", self.name)),
            What::File(_) => self.error(format!("`{}` takes no file", self.name)),
        }
    }
}

/// The list keys of a request with parts below them, with P (the parts' common first axis).
struct List<'p> {
    key: &'p str,
    len: usize,
    /// Whether the `request` part gives one object for every problem (else an array of them).
    repeated: bool,
}

/// Reads the typed request `T` from the parts of a multipart request; `list_keys` names the
/// top-level keys that hold lists of independent problems (see the module doc).
///
/// # Errors
/// 422 with a JSON Pointer for: a value of the wrong type or shape (the element, or the part
/// with both shapes), a missing or unknown field, a part that no field takes, an array given
/// both in the `request` part and as a part, list parts that disagree on P, a file part that is
/// not UTF-8 or stands where an array is expected.
pub fn decode<T: Decode + Slots>(parts: &Parts, list_keys: &[&str]) -> Result<T, ApiError> {
    let placed: Vec<Placed<'_>> = parts
        .arrays()
        .iter()
        .map(Placed::array)
        .chain(parts.files().iter().map(Placed::file))
        .collect();
    nested_parts(&placed)?;
    let mut request = parts.request().clone();
    let lists = lists_of(&placed, &request, list_keys)?;
    for p in &placed {
        let list = lists.iter().find(|l| p.segments.first() == Some(&l.key));
        match list {
            None => place(&mut request, &p.segments, p, "")?,
            Some(list) => {
                let rest = p.segments.get(1..).unwrap_or_default();
                if let What::File(_) = p.what {
                    return Err(p.error(format!(
                        "a file part cannot stand for a field of every problem of `{}`",
                        list.key
                    )));
                }
                let key_pointer = format!("/{}", escape_token(list.key));
                match request.get_mut(list.key) {
                    Some(Value::Array(items)) => {
                        for (i, item) in items.iter_mut().enumerate() {
                            let Value::Object(obj) = item else {
                                return Err(ApiError::invalid(
                                    format!("{key_pointer}/{i}"),
                                    format!(
                                        "not an object, but the parts under `{}.` apply to \
                                         every problem",
                                        list.key
                                    ),
                                ));
                            };
                            place(obj, rest, p, &format!("{key_pointer}/{i}"))?;
                        }
                    }
                    Some(Value::Object(obj)) => place(obj, rest, p, &key_pointer)?,
                    _ => {
                        let mut obj = Map::new();
                        place(&mut obj, rest, p, &key_pointer)?;
                        request.insert(list.key.to_owned(), Value::Object(obj));
                    }
                }
            }
        }
    }
    for list in lists.iter().filter(|l| l.repeated) {
        if let Some(template) = request.remove(list.key) {
            request.insert(list.key.to_owned(), Value::Array(vec![template]));
        }
    }
    let body = serde_json::to_vec(&Value::Object(request))
        .map_err(|e| ApiError::invalid("", format!("the request part could not be read: {e}")))?;
    let mut value: T = json::decode(&body).map_err(|e| located(e, &placed, ""))?;
    for list in &lists {
        fill_list(&mut value, list, &placed)?;
    }
    for p in placed
        .iter()
        .filter(|p| !lists.iter().any(|l| p.segments.first() == Some(&l.key)))
    {
        fill(&mut value, p, None)?;
    }
    Ok(value)
}

/// Refuses a part whose place lies inside an NPY part's (`a` and `a.quaternions`).
fn nested_parts(placed: &[Placed<'_>]) -> Result<(), ApiError> {
    for p in placed {
        let outer = placed.iter().find(|q| {
            matches!(q.what, What::Array(_))
                && q.segments.len() < p.segments.len()
                && p.segments.starts_with(&q.segments)
        });
        if let Some(q) = outer {
            return Err(p.error(format!("it lies inside the NPY part `{}`", q.name)));
        }
    }
    Ok(())
}

/// The lists that parts come under, each with P; the `request` part's array of problems must
/// list P of them.
fn lists_of<'p>(
    placed: &[Placed<'p>],
    request: &Map<String, Value>,
    list_keys: &[&'p str],
) -> Result<Vec<List<'p>>, ApiError> {
    let mut lists: Vec<(List<'p>, &Placed<'p>)> = Vec::new();
    for p in placed {
        let (Some(first), true) = (p.segments.first(), p.segments.len() > 1) else {
            continue;
        };
        let Some(&key) = list_keys.iter().find(|k| *k == first) else {
            continue;
        };
        let What::Array(array) = p.what else {
            continue; // refused when placed
        };
        let Some(&n) = array.shape().first() else {
            return Err(p.error(format!(
                "has shape (); the problems of `{key}` come on a leading axis"
            )));
        };
        match lists.iter().find(|(l, _)| l.key == key) {
            None => lists.push((
                List {
                    key,
                    len: n,
                    repeated: !matches!(request.get(key), Some(Value::Array(_))),
                },
                p,
            )),
            Some((l, q)) if l.len != n => {
                let shape_of = |x: &Placed<'_>| match x.what {
                    What::Array(a) => ShapeDisplay(a.shape()).to_string(),
                    What::File(_) => String::new(),
                };
                return Err(ApiError::invalid(
                    p.pointer.clone(),
                    format!(
                        "part `{}` holds {n} problems (leading axis of its shape {}) but part `{}` \
                         holds {} (shape {})",
                        p.name,
                        shape_of(p),
                        q.name,
                        l.len,
                        shape_of(q)
                    ),
                ));
            }
            Some(_) => {}
        }
    }
    for (list, p) in &lists {
        if let Some(Value::Array(items)) = request.get(list.key)
            && items.len() != list.len
        {
            return Err(ApiError::invalid(
                format!("/{}", escape_token(list.key)),
                format!(
                    "the `{REQUEST_PART}` part lists {} problems in `{}` but part `{}` holds {}",
                    items.len(),
                    list.key,
                    p.name,
                    list.len
                ),
            ));
        }
    }
    Ok(lists.into_iter().map(|(l, _)| l).collect())
}

/// Puts the stand-in for part `p` at `segments` of `obj` (the object at `base`): `null`, or for
/// a file the object there (whose other fields the file's text and name join).
fn place(
    obj: &mut Map<String, Value>,
    segments: &[&str],
    p: &Placed<'_>,
    base: &str,
) -> Result<(), ApiError> {
    let Some((last, dirs)) = segments.split_last() else {
        return Err(ApiError::invalid("", "a part has an empty name"));
    };
    let mut here = obj;
    let mut pointer = base.to_owned();
    for seg in dirs {
        pointer.push('/');
        pointer.push_str(&escape_token(seg));
        let next = here
            .entry((*seg).to_owned())
            .or_insert_with(|| Value::Object(Map::new()));
        here = match next {
            Value::Object(m) => m,
            _ => {
                return Err(ApiError::invalid(
                    pointer,
                    format!(
                        "part `{}`: this place is not an object in the `{REQUEST_PART}` part, so \
                         it cannot hold parts",
                        p.name
                    ),
                ));
            }
        };
    }
    pointer.push('/');
    pointer.push_str(&escape_token(last));
    match (&p.what, here.get(*last)) {
        (What::Array(_), None) => {
            here.insert((*last).to_owned(), Value::Null);
            Ok(())
        }
        (What::Array(_), Some(_)) => Err(ApiError::invalid(
            pointer,
            format!(
                "part `{}`: this array is given both in the `{REQUEST_PART}` part and as a part",
                p.name
            ),
        )),
        (What::File(_), None) => {
            here.insert((*last).to_owned(), Value::Null);
            Ok(())
        }
        (What::File(_), Some(Value::Object(_))) => Ok(()),
        (What::File(_), Some(_)) => Err(ApiError::invalid(
            pointer,
            format!(
                "part `{}`: this place is not an object in the `{REQUEST_PART}` part, so it \
                 cannot hold a file",
                p.name
            ),
        )),
    }
}

/// A decode error whose pointer falls on a part's stand-in, told in terms of the part: an
/// unknown field at (or above) a part's place points at the whole place and names the part; a
/// field that cannot be `null` there takes no part. `base` is the pointer of the object that
/// was decoded (a list problem's, for its own error).
fn located(error: ApiError, placed: &[Placed<'_>], base: &str) -> ApiError {
    if error.status != axum::http::StatusCode::UNPROCESSABLE_ENTITY {
        return error;
    }
    let errors: Vec<FieldError> = error
        .into_problem()
        .errors
        .into_iter()
        .map(|e| {
            let at = format!("{base}{}", e.pointer);
            let part = placed.iter().find(|p| {
                p.pointer == at
                    || (p.pointer.starts_with(&at) && p.pointer[at.len()..].starts_with('/'))
            });
            match part {
                Some(p) if e.message.starts_with("unknown field") => FieldError {
                    pointer: p.pointer.clone(),
                    message: format!("{} (from part `{}`)", e.message, p.name),
                },
                Some(p) if p.pointer == at => {
                    let e = p.takes_no_part().into_problem();
                    e.errors.into_iter().next().unwrap_or(FieldError {
                        pointer: at,
                        message: e.detail,
                    })
                }
                _ => e,
            }
        })
        .collect();
    ApiError::invalid_many(errors)
}

/// Writes part `p` into its field of `value` (`item`: the slice of a list problem).
fn fill(value: &mut dyn Slots, p: &Placed<'_>, item: Option<usize>) -> Result<(), ApiError> {
    let segments = match item {
        Some(_) => p.segments.get(1..).unwrap_or_default(),
        None => &p.segments[..],
    };
    match (value.slot(segments), &p.what) {
        (Some(Slot::Array(field)), What::Array(array)) => field.fill(array, item).map_err(|e| {
            let given = match item {
                Some(_) => array.shape().get(1..).unwrap_or_default(),
                None => array.shape(),
            };
            let problem = if item.is_some() {
                " for each problem"
            } else {
                ""
            };
            p.error(format!(
                "has shape {}{problem}; expected {e}",
                ShapeDisplay(given)
            ))
        }),
        (Some(Slot::File(field)), What::File(file)) => {
            if let Some(key) = field.given() {
                return Err(p.error(format!(
                    "`{key}` is given both in the `{REQUEST_PART}` part and by the file part"
                )));
            }
            let text = std::str::from_utf8(file.bytes())
                .map_err(|_| p.error("is neither an NPY file nor UTF-8 text"))?;
            field.fill(text.to_owned(), file.filename().map(str::to_owned));
            Ok(())
        }
        (Some(Slot::Array(_)), What::File(_)) => {
            Err(p.error("is not an NPY file (an array is expected here)"))
        }
        _ => Err(p.takes_no_part()),
    }
}

/// Writes the parts under `list.key` into every problem of the list, slice i into problem i,
/// after repeating the `request` part's one problem object P times.
fn fill_list<T: Slots>(
    value: &mut T,
    list: &List<'_>,
    placed: &[Placed<'_>],
) -> Result<(), ApiError> {
    let ours: Vec<&Placed<'_>> = placed
        .iter()
        .filter(|p| p.segments.first() == Some(&list.key))
        .collect();
    let key_pointer = format!("/{}", escape_token(list.key));
    let Some(Slot::List(field)) = value.slot(&[list.key]) else {
        return Err(ours
            .first()
            .map_or_else(ApiError::internal, |p| p.takes_no_part()));
    };
    // A problem read with an error at a part's stand-in is the request's error: the part is at
    // fault, not the problem. The one object of a repeated list is checked before it is copied.
    let checked = if list.repeated { 1 } else { field.count() };
    for i in 0..checked {
        let at = if list.repeated {
            key_pointer.clone()
        } else {
            format!("{key_pointer}/{i}")
        };
        let here = ours_at(&ours, &at);
        match field.item(i) {
            Some(Ok(item)) => {
                for (p, placed_here) in ours.iter().zip(&here) {
                    let rest = p.segments.get(1..).unwrap_or_default();
                    if !matches!(item.slot(rest), Some(Slot::Array(_))) {
                        return Err(placed_here.takes_no_part());
                    }
                }
            }
            Some(Err(e)) => {
                let relocated = located(e.clone(), &here, &at);
                let at_a_part = relocated
                    .problem
                    .errors
                    .iter()
                    .any(|fe| here.iter().any(|p| fe.pointer == p.pointer));
                if at_a_part {
                    return Err(relocated);
                }
            }
            None => {}
        }
    }
    if list.repeated {
        field.repeat(list.len);
    }
    for i in 0..field.count() {
        if let Some(Ok(item)) = field.item(i) {
            for p in &ours {
                fill(item, p, Some(i))?;
            }
        }
    }
    Ok(())
}

/// The parts of a list as placed in one problem's object at `at` (their pointers there), for
/// relocating that problem's errors.
fn ours_at<'p>(ours: &[&Placed<'p>], at: &str) -> Vec<Placed<'p>> {
    ours.iter()
        .map(|p| {
            let rest = p.segments.get(1..).unwrap_or_default();
            Placed {
                name: p.name,
                segments: p.segments.clone(),
                pointer: format!("{at}{}", pointer_of(rest)),
                what: match p.what {
                    What::Array(a) => What::Array(a),
                    What::File(f) => What::File(f),
                },
            }
        })
        .collect()
}

//! Lists of independent problems (`problems`, `matrices`, `frames`): the list field that recovers
//! each bad item as its own error, the one-item-or-list request, the list entry (a result or
//! `{"error"}`), and the one parallel map that solves them.
//!
//! One bad problem never loses the others: an item of the wrong shape, an item with a number out
//! of range and an item the geometry rejects each become that item's `{"error": problem}`, with
//! pointers into the whole request (`/problems/3/weights/7`).

use super::super::error::{ApiError, FieldError, Problem};
use super::parallel::{PARALLEL_THRESHOLD, map_indexed};
use axum::http::StatusCode;
use serde::de::{DeserializeOwned, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};
use utoipa::ToSchema;

/// One item of a list as read: the item, or why it could not be read (pointers relative to the
/// item).
#[derive(Debug, Clone)]
pub enum Parsed<T> {
    /// The item was read.
    Valid(T),
    /// The item is well-formed JSON of the wrong shape.
    Invalid(ApiError),
}

/// How a list field reads its items: [`Strict`] (every item must be valid, the fast path) or
/// [`Lenient`] (each item captured as raw text and read on its own, so that a bad item is
/// [`Parsed::Invalid`] and the others stay valid). The JSON decoder reads a request strictly
/// first, and its [`super::json::Decode::Lenient`] form only when that fails.
pub trait ItemMode: Send + Sync + 'static {
    /// Reads the items of a sequence.
    ///
    /// # Errors
    /// The deserializer's: for [`Strict`] any bad item, for [`Lenient`] only a broken sequence.
    fn read<'de, T: DeserializeOwned, A: SeqAccess<'de>>(
        seq: A,
    ) -> Result<Vec<Parsed<T>>, A::Error>;
}

/// Every item must be valid (see [`ItemMode`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Strict;

/// Each item is read on its own (see [`ItemMode`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Lenient;

/// The hint is the exact count for in-memory decoders; bounded so that a hostile hint cannot
/// reserve more than a few megabytes ahead of the data.
fn capacity<'de, A: SeqAccess<'de>>(seq: &A) -> usize {
    seq.size_hint().unwrap_or(0).min(1 << 16)
}

impl ItemMode for Strict {
    fn read<'de, T: DeserializeOwned, A: SeqAccess<'de>>(
        mut seq: A,
    ) -> Result<Vec<Parsed<T>>, A::Error> {
        let mut items = Vec::with_capacity(capacity(&seq));
        while let Some(item) = seq.next_element::<T>()? {
            items.push(Parsed::Valid(item));
        }
        Ok(items)
    }
}

impl ItemMode for Lenient {
    fn read<'de, T: DeserializeOwned, A: SeqAccess<'de>>(
        mut seq: A,
    ) -> Result<Vec<Parsed<T>>, A::Error> {
        let mut items = Vec::with_capacity(capacity(&seq));
        while let Some(raw) = seq.next_element::<sonic_rs::LazyValue<'de>>()? {
            items.push(
                match super::json::decode_item::<T>(raw.as_raw_str().as_bytes()) {
                    Ok(item) => Parsed::Valid(item),
                    Err(e) => Parsed::Invalid(e),
                },
            );
        }
        Ok(items)
    }
}

/// The items of a list field, read in mode `M` (in the OpenAPI schema a plain array: give the
/// field `#[schema(value_type = Vec<Item>)]`). A request type with list fields takes the mode as
/// a type parameter, so that its [`super::json::Decode::Lenient`] form is the same type in
/// [`Lenient`] mode.
#[derive(Debug, Clone)]
pub struct Items<T, M = Strict> {
    items: Vec<Parsed<T>>,
    mode: std::marker::PhantomData<M>,
}

impl<T, M> Items<T, M> {
    /// The items given.
    pub fn new(items: Vec<Parsed<T>>) -> Self {
        Self {
            items,
            mode: std::marker::PhantomData,
        }
    }

    /// The number of items.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// The items as read.
    pub fn as_slice(&self) -> &[Parsed<T>] {
        &self.items
    }

    /// The items as read, to fill in (the binary decoder's arrays).
    pub fn as_mut_slice(&mut self) -> &mut [Parsed<T>] {
        &mut self.items
    }

    /// The items.
    pub fn into_vec(self) -> Vec<Parsed<T>> {
        self.items
    }

    /// The same items in mode `N` (a lenient reading handed on as the strict type).
    pub fn into_mode<N>(self) -> Items<T, N> {
        Items::new(self.items)
    }
}

impl<'de, T: DeserializeOwned, M: ItemMode> Deserialize<'de> for Items<T, M> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct ItemsVisitor<T, M>(std::marker::PhantomData<(T, M)>);
        impl<'de, T: DeserializeOwned, M: ItemMode> Visitor<'de> for ItemsVisitor<T, M> {
            type Value = Items<T, M>;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a list")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Items<T, M>, A::Error> {
                M::read(seq).map(Items::new)
            }
        }
        deserializer.deserialize_seq(ItemsVisitor(std::marker::PhantomData))
    }
}

/// A request for one item or a list of them, as an operation hands it to [`OneOrMany::solve`].
#[derive(Debug)]
pub enum OneOrMany<T> {
    /// One item; `at` is its pointer in the request (`""` when the body is the item,
    /// `"/matrix"`).
    One {
        /// The item.
        item: T,
        /// Its pointer.
        at: &'static str,
    },
    /// A list; `key` is the list's field (`problems`, `matrices`, `frames`).
    Many {
        /// The items as read.
        items: Items<T>,
        /// The list's field.
        key: &'static str,
    },
}

/// The answer to a [`OneOrMany`] request: one result, or `{"results": [...]}`.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[serde(untagged)]
pub enum OneOrManyAnswer<R> {
    /// The result of the one item.
    One(R),
    /// One entry per item, in order.
    Many(Results<R>),
}

/// The entries of a list answer.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct Results<R> {
    /// One entry per item, in order: a result, or `{"error": problem}`.
    pub results: Vec<Entry<R>>,
}

/// One entry of a list answer.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[serde(untagged)]
pub enum Entry<R> {
    /// The item's result.
    Result(R),
    /// Why the item has no result.
    Error(ErrorEntry),
}

/// The entry that stands for one bad item.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct ErrorEntry {
    /// Why this item has no result: the problem object of a 422 answer, with pointers into the
    /// whole request (e.g. `/problems/3/weights/7`).
    pub error: Problem,
}

impl<R> Entry<R> {
    fn failed(error: ApiError) -> Self {
        Entry::Error(ErrorEntry {
            error: error.into_problem(),
        })
    }
}

impl<R> super::Counted for OneOrManyAnswer<R> {
    fn item_count(&self) -> usize {
        match self {
            OneOrManyAnswer::One(_) => 1,
            OneOrManyAnswer::Many(r) => r.results.len(),
        }
    }
}

impl<T> OneOrMany<T> {
    /// Refuses a list (of at most `max_items` items: a longer one is [`OneOrMany::solve`]'s to
    /// refuse) whose items carry more than `max_items` `unit` in total, counted by `carried`:
    /// 422 at `/{key}/{i}/{field}` of the item that passes the limit, e.g. "the sets up to this
    /// one carry 1001 rotations, more than the limit of 1000 per request".
    ///
    /// # Errors
    /// As described.
    pub fn check_carried(
        &self,
        max_items: usize,
        carried: impl Fn(&T) -> usize,
        (field, what, unit): (&str, &str, &str),
    ) -> Result<(), ApiError> {
        let OneOrMany::Many { items, key } = self else {
            return Ok(());
        };
        if items.len() > max_items {
            return Ok(());
        }
        let mut total = 0usize;
        for (i, slot) in items.as_slice().iter().enumerate() {
            if let Parsed::Valid(item) = slot {
                total = total.saturating_add(carried(item));
                if total > max_items {
                    return Err(ApiError::invalid(
                        format!("/{key}/{i}/{field}"),
                        format!(
                            "the {what} up to this one carry {total} {unit}, more than the limit \
                             of {max_items} per request"
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// A request past the list checks of [`OneOrMany::solve`]: the one item, or the list with
/// whether to solve it on all cores.
enum Checked<T> {
    One {
        item: T,
        at: &'static str,
    },
    Many {
        items: Vec<Parsed<T>>,
        key: &'static str,
        parallel: bool,
    },
}

impl<T> OneOrMany<T> {
    /// The list checks: 422 when the list is empty or longer than `max_items`; a list is solved
    /// on all cores when the total `work` (items plus what they carry) reaches the parallel
    /// threshold.
    fn checked(self, max_items: usize, work: impl Fn(&T) -> usize) -> Result<Checked<T>, ApiError> {
        let (items, key) = match self {
            OneOrMany::One { item, at } => return Ok(Checked::One { item, at }),
            OneOrMany::Many { items, key } => (items.into_vec(), key),
        };
        let n = items.len();
        if n == 0 {
            return Err(ApiError::invalid(
                format!("/{key}"),
                "empty list: at least one item is needed",
            ));
        }
        if n > max_items {
            return Err(ApiError::invalid(
                format!("/{key}"),
                format!("{n} items exceed the limit of {max_items} per request"),
            ));
        }
        let total = items.iter().fold(n, |acc, item| match item {
            Parsed::Valid(t) => acc.saturating_add(work(t)),
            Parsed::Invalid(_) => acc,
        });
        Ok(Checked::Many {
            items,
            key,
            parallel: total >= PARALLEL_THRESHOLD,
        })
    }
}

/// The entry of item `i` of list `key`: its result, or its error with pointers into the request.
fn entry<R>(key: &str, i: usize, result: Result<R, ApiError>) -> Entry<R> {
    match result {
        Ok(r) => Entry::Result(r),
        Err(e) => Entry::failed(rebase(e, &format!("/{key}/{i}"))),
    }
}

impl<T: Sync> OneOrMany<T> {
    /// Solves the one item (its error is the request's), or every item of the list, in order, on
    /// all cores when the total `work` (items plus what they carry, e.g. points) reaches the
    /// parallel threshold; each failure becomes that item's entry.
    ///
    /// # Errors
    /// The error of the one item; for a list, 422 when it is empty or longer than `max_items`.
    pub fn solve<R: Send>(
        self,
        max_items: usize,
        work: impl Fn(&T) -> usize,
        solve: impl Fn(&T) -> Result<R, ApiError> + Sync,
    ) -> Result<OneOrManyAnswer<R>, ApiError> {
        let (items, key, parallel) = match self.checked(max_items, work)? {
            Checked::One { item, at } => {
                return solve(&item)
                    .map(OneOrManyAnswer::One)
                    .map_err(|e| rebase(e, at));
            }
            Checked::Many {
                items,
                key,
                parallel,
            } => (items, key, parallel),
        };
        let results = map_indexed(&items, parallel, |i, item| match item {
            Parsed::Valid(t) => entry(key, i, solve(t)),
            Parsed::Invalid(e) => entry(key, i, Err(e.clone())),
        });
        Ok(OneOrManyAnswer::Many(Results { results }))
    }

    /// [`OneOrMany::solve`] for geometry that answers several items faster together than one
    /// by one (the means: their small eigensolves share registers): `solve` gets the valid items
    /// of each run of up to `group` consecutive items of the list (the one item alone), in
    /// order, and returns one result per item given. The runs are solved on all cores as
    /// `solve` solves items, and are shortened so that there are at least four a core.
    ///
    /// # Errors
    /// As [`OneOrMany::solve`].
    pub fn solve_grouped<R: Send>(
        self,
        max_items: usize,
        work: impl Fn(&T) -> usize,
        group: usize,
        solve: impl Fn(&[&T]) -> Vec<Result<R, ApiError>> + Sync,
    ) -> Result<OneOrManyAnswer<R>, ApiError> {
        let (items, key, parallel) = match self.checked(max_items, work)? {
            Checked::One { item, at } => {
                // `solve` returns one result per item; a missing one is the service's fault.
                let one = solve(&[&item])
                    .pop()
                    .unwrap_or_else(|| Err(ApiError::internal()));
                return one.map(OneOrManyAnswer::One).map_err(|e| rebase(e, at));
            }
            Checked::Many {
                items,
                key,
                parallel,
            } => (items, key, parallel),
        };
        // Runs of `group`, but short enough that a list of a few large items still spreads
        // over the cores (at least four runs a core when the list has that many items).
        let run_len = group
            .min(items.len().div_ceil(4 * rayon::current_num_threads()))
            .max(1);
        let runs: Vec<&[Parsed<T>]> = items.chunks(run_len).collect();
        let answered = map_indexed(&runs, parallel, |r, run| {
            let valid: Vec<&T> = run
                .iter()
                .filter_map(|item| match item {
                    Parsed::Valid(t) => Some(t),
                    Parsed::Invalid(_) => None,
                })
                .collect();
            let mut results = solve(&valid).into_iter();
            run.iter()
                .enumerate()
                .map(|(j, item)| {
                    let i = r * run_len + j;
                    match item {
                        Parsed::Valid(_) => entry(
                            key,
                            i,
                            results.next().unwrap_or_else(|| Err(ApiError::internal())),
                        ),
                        Parsed::Invalid(e) => entry(key, i, Err(e.clone())),
                    }
                })
                .collect::<Vec<_>>()
        });
        let results = answered.into_iter().flatten().collect();
        Ok(OneOrManyAnswer::Many(Results { results }))
    }
}

/// `error` with every pointer prefixed by `base` (the item's pointer in the whole request, e.g.
/// `/problems/3`); the detail is rebuilt from the new pointers. Errors other than 422 are
/// returned as they are.
pub fn rebase(error: ApiError, base: &str) -> ApiError {
    if base.is_empty() || error.status != StatusCode::UNPROCESSABLE_ENTITY {
        return error;
    }
    let errors = error
        .into_problem()
        .errors
        .into_iter()
        .map(|e| FieldError {
            pointer: format!("{base}{}", e.pointer),
            message: e.message,
        })
        .collect();
    ApiError::invalid_many(errors)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Item {
        x: f64,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields, bound = "M: ItemMode")]
    struct List<M: ItemMode = Strict> {
        items: Items<Item, M>,
    }

    impl super::super::json::Decode for List {
        type Lenient = List<Lenient>;
    }

    impl From<List<Lenient>> for List {
        fn from(l: List<Lenient>) -> Self {
            Self {
                items: l.items.into_mode(),
            }
        }
    }

    fn list(body: &[u8]) -> Result<Vec<Parsed<Item>>, ApiError> {
        super::super::json::decode::<List>(body).map(|l| l.items.into_vec())
    }

    #[test]
    fn a_bad_item_spoils_only_itself() {
        let items =
            list(br#"{"items": [{"x": 1}, {"x": "two"}, {"x": 3}, {"x": 1e999}]}"#).unwrap();
        assert!(matches!(&items[0], Parsed::Valid(Item { x }) if *x == 1.0));
        assert!(matches!(&items[2], Parsed::Valid(Item { x }) if *x == 3.0));
        let Parsed::Invalid(e) = &items[1] else {
            panic!("item 1 is invalid");
        };
        let e = rebase(e.clone(), "/items/1");
        assert_eq!(e.problem.errors[0].pointer, "/items/1/x");
        assert!(e.problem.detail.starts_with("/items/1/x: "));
        let Parsed::Invalid(e) = &items[3] else {
            panic!("item 3 (a number out of range) is invalid");
        };
        assert_eq!(e.problem.errors[0].pointer, "/x");
    }

    #[test]
    fn a_valid_list_is_read_strictly_and_a_broken_body_keeps_its_status() {
        let items = list(br#"{"items": [{"x": 1}, {"x": 2}]}"#).unwrap();
        assert!(items.iter().all(|i| matches!(i, Parsed::Valid(_))));
        let e = list(br#"{"items": [{"x": 1}"#).unwrap_err();
        assert_eq!(e.status, StatusCode::BAD_REQUEST);
        let e = list(br#"{"items": 7}"#).unwrap_err();
        assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(e.problem.errors[0].pointer, "/items");
        let e = list(br#"{"items": [], "other": 1}"#).unwrap_err();
        assert_eq!(e.problem.errors[0].pointer, "/other");
    }

    fn halve(x: &f64) -> Result<f64, ApiError> {
        if *x < 0.0 {
            Err(ApiError::invalid("/x", "negative"))
        } else {
            Ok(x / 2.0)
        }
    }

    #[test]
    fn each_item_of_a_list_is_solved_in_order_and_fails_alone() {
        for n in [3, PARALLEL_THRESHOLD + 5] {
            let items = Items::new(
                (0..n)
                    .map(|i| {
                        if i == 1 {
                            Parsed::Invalid(ApiError::invalid("/x", "not a number"))
                        } else {
                            Parsed::Valid(if i == 2 { -1.0 } else { i as f64 })
                        }
                    })
                    .collect(),
            );
            let answer = OneOrMany::Many {
                items,
                key: "problems",
            }
            .solve(usize::MAX, |_| 0, halve)
            .unwrap();
            let OneOrManyAnswer::Many(Results { results }) = answer else {
                panic!("a list answers with results");
            };
            assert_eq!(results.len(), n);
            for (i, entry) in results.iter().enumerate() {
                match (i, entry) {
                    (1, Entry::Error(e)) => assert_eq!(e.error.errors[0].pointer, "/problems/1/x"),
                    (2, Entry::Error(e)) => {
                        assert_eq!(e.error.errors[0].pointer, "/problems/2/x");
                        assert_eq!(e.error.errors[0].message, "negative");
                    }
                    (i, Entry::Result(r)) if i > 2 || i == 0 => assert_eq!(*r, i as f64 / 2.0),
                    (i, e) => panic!("entry {i}: {e:?}"),
                }
            }
        }
    }

    #[test]
    fn one_item_fails_the_request_at_its_own_pointer_and_lists_are_bounded() {
        let e = OneOrMany::One {
            item: -1.0,
            at: "/matrix",
        }
        .solve(10, |_| 0, halve)
        .unwrap_err();
        assert_eq!(e.problem.errors[0].pointer, "/matrix/x");
        let e = OneOrMany::<f64>::Many {
            items: Items::new(vec![]),
            key: "frames",
        }
        .solve(10, |_| 0, halve)
        .unwrap_err();
        assert_eq!(e.problem.errors[0].pointer, "/frames");
        let e = OneOrMany::Many {
            items: Items::new(vec![Parsed::Valid(1.0); 3]),
            key: "frames",
        }
        .solve(2, |_| 0, halve)
        .unwrap_err();
        assert_eq!(e.problem.errors[0].pointer, "/frames");
    }
}

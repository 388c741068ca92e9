//! Binary arrays (api.md "Binary arrays — NPY in multipart/form-data (v1.1)"): NPY files in a
//! `multipart/form-data` request, written into the array fields of the same typed requests as
//! JSON, and NPZ answers.
//!
//! The pipeline calls, in order:
//!
//! 1. [`parse_multipart`]: the body into [`Parts`] (the `request` JSON part, NPY parts by their
//!    dotted names, file parts), in the received buffer;
//! 2. [`has_key`] to tell a single request from a list, then [`decode`]: the `request` part by
//!    the JSON decoder, then each part into the field at its place ([`Slots`]);
//! 3. for `Accept: application/x-npz`, [`encode_npz`] on the typed answer ([`npz`] states the
//!    member rules).
//!
//! [`npy`] is the NPY reader and header writer both directions share.

pub mod align;
pub mod decode;
pub mod multipart;
pub mod npy;
pub mod npz;

pub use decode::{ArrayField, FileField, ListField, Slot, Slots, decode};
pub use multipart::{ArrayPart, FilePart, Parts, has_key, parse_multipart};
pub use npy::{Dtype, NpyArray, NpyError, Version};
pub use npz::{Column, as_column, as_fixed, as_optional_column, as_optional_fixed, encode_npz};

//! Binary arrays (api.md "Binary arrays — NPY in multipart/form-data (v1.1)"): NPY files in a
//! `multipart/form-data` request, read into the same typed requests as JSON, and NPZ answers.
//!
//! The pipeline calls, in order:
//!
//! 1. [`parse_multipart`]: the body into [`Parts`] (the `request` JSON part, NPY parts by their
//!    dotted names, file parts);
//! 2. [`has_key`] to tell a single request from a list, then [`decode`] into the typed request
//!    (the overlay deserializer of [`overlay`]);
//! 3. for `Accept: application/x-npz`, [`encode_npz`] on the typed answer ([`npz`] states the
//!    member rules).
//!
//! [`npy`] is the NPY reader and header writer both directions share.

pub mod multipart;
pub mod npy;
pub mod npz;
pub mod overlay;

pub use multipart::{ArrayPart, FilePart, Parts, has_key, parse_multipart};
pub use npy::{Dtype, NpyArray, NpyError, Version};
pub use npz::encode_npz;
pub use overlay::decode;

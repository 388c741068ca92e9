//! [`Block`]: the one array type of every request field that carries numbers in bulk
//! (quaternions, matrices, points, weights, timestamps), contiguous elements behind
//! `Deref<Target = [E]>`.
//!
//! JSON fills a block through serde exactly as it fills a `Vec<E>` (the same error pointers,
//! `/a/quaternions/17/2`). An NPY part fills it without serde (`binary::fill`): a `<f8`
//! C-order payload that the multipart parser has aligned in the received buffer becomes a view of
//! those bytes, anything else one conversion loop into owned elements.

use bytes::Bytes;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Deserializer};
use std::fmt;
use std::ops::Deref;

/// An element of a [`Block`]: a number or a fixed-size array of numbers, plain `f64`s with no
/// padding, so that a block of them is a slice of `f64` and may be a view of an NPY payload.
pub trait Element:
    bytemuck::Pod + DeserializeOwned + PartialEq + fmt::Debug + Send + Sync + 'static
{
    /// The shape of one element: `[]` for a number, `[4]` for a quaternion, `[3, 3]` for a
    /// matrix. An NPY part that fills a block of them has this shape after its first axis.
    const SHAPE: &'static [usize];
}

impl Element for f64 {
    const SHAPE: &'static [usize] = &[];
}

impl Element for [f64; 2] {
    const SHAPE: &'static [usize] = &[2];
}

impl Element for [f64; 3] {
    const SHAPE: &'static [usize] = &[3];
}

impl Element for [f64; 4] {
    const SHAPE: &'static [usize] = &[4];
}

impl Element for [[f64; 3]; 3] {
    const SHAPE: &'static [usize] = &[3, 3];
}

/// Contiguous elements: owned, or a view of received bytes (see the module doc).
#[derive(Clone)]
pub struct Block<E: Element> {
    repr: Repr<E>,
}

#[derive(Clone)]
enum Repr<E> {
    Owned(Vec<E>),
    /// Bytes whose address is aligned for `E` and whose length is a multiple of its size
    /// (checked by [`Block::view`]), holding native-endian `f64`s.
    View(Bytes),
}

impl<E: Element> Block<E> {
    /// A view of `bytes` (native-endian `f64`s) as elements, when they are aligned for `E` and
    /// a whole number of elements; `None` otherwise.
    pub fn view(bytes: Bytes) -> Option<Self> {
        bytemuck::try_cast_slice::<u8, E>(&bytes).ok()?;
        Some(Self {
            repr: Repr::View(bytes),
        })
    }

    /// Whether the elements are a view of received bytes (no copy was made).
    pub fn is_view(&self) -> bool {
        matches!(self.repr, Repr::View(_))
    }

    /// The elements as a vector (a copy for a view).
    pub fn into_vec(self) -> Vec<E> {
        match self.repr {
            Repr::Owned(v) => v,
            Repr::View(_) => self.deref().to_vec(),
        }
    }

    /// The elements, every number as one flat slice in C order.
    pub fn as_flat(&self) -> &[f64] {
        bytemuck::cast_slice(self.deref())
    }
}

impl<E: Element> Deref for Block<E> {
    type Target = [E];

    fn deref(&self) -> &[E] {
        match &self.repr {
            Repr::Owned(v) => v,
            // `view` checked alignment and length, so the cast cannot fail.
            Repr::View(b) => bytemuck::try_cast_slice(b).unwrap_or_default(),
        }
    }
}

impl<E: Element> From<Vec<E>> for Block<E> {
    fn from(v: Vec<E>) -> Self {
        Self {
            repr: Repr::Owned(v),
        }
    }
}

impl<E: Element> Default for Block<E> {
    fn default() -> Self {
        Vec::new().into()
    }
}

impl<E: Element> PartialEq for Block<E> {
    fn eq(&self, other: &Self) -> bool {
        self.deref() == other.deref()
    }
}

impl<E: Element> fmt::Debug for Block<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.deref().fmt(f)
    }
}

impl<'de, E: Element> Deserialize<'de> for Block<E> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        Vec::<E>::deserialize(deserializer).map(Self::from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_view_needs_alignment_and_whole_elements_and_reads_the_bytes_in_place() {
        let values: Vec<f64> = (0..12).map(f64::from).collect();
        let bytes = Bytes::from(bytemuck::cast_slice::<f64, u8>(&values).to_vec());
        let block = Block::<[f64; 4]>::view(bytes.clone()).expect("aligned");
        assert!(block.is_view());
        assert_eq!(block.len(), 3);
        assert_eq!(block[2], [8.0, 9.0, 10.0, 11.0]);
        assert_eq!(block.as_ptr().cast::<u8>(), bytes.as_ptr());
        assert!(
            Block::<[f64; 4]>::view(bytes.slice(8..)).is_none(),
            "two quaternions and a half"
        );
        assert!(
            Block::<f64>::view(bytes.slice(1..9)).is_none(),
            "misaligned"
        );
        assert_eq!(
            block.clone().into_vec(),
            Block::from(block.to_vec()).into_vec()
        );
    }

    #[test]
    fn json_fills_a_block_as_it_fills_a_vector() {
        let b: Block<[f64; 3]> = sonic_rs::from_str("[[1, 2, 3], [4, 5, 6.5]]").unwrap();
        assert_eq!(&b[..], &[[1.0, 2.0, 3.0], [4.0, 5.0, 6.5]]);
        assert!(!b.is_view());
        assert_eq!(b.as_flat(), &[1.0, 2.0, 3.0, 4.0, 5.0, 6.5]);
        assert!(sonic_rs::from_str::<Block<[f64; 3]>>("[[1, 2]]").is_err());
    }
}

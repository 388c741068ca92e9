//! Where in its input a geometry error lies: a field of the input, named by an enum of the
//! module that reports the error ([`crate::geometry::fit::FitField`], …), and up to three
//! indices into it (an element, then a component, or a row and a column).
//!
//! The geometry speaks of its own parameters only; turning a location into a path of some
//! outside representation is the caller's business.

use std::fmt;

/// Most indices a [`Location`] holds: an element and a row and a column of it.
const MAX_DEPTH: usize = 3;

/// A field of a geometry input and the indices into it, outermost first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Location<F> {
    /// The input the error is about.
    pub field: F,
    indices: [usize; MAX_DEPTH],
    depth: usize,
}

impl<F> Location<F> {
    /// The whole of `field`.
    #[must_use]
    pub const fn new(field: F) -> Self {
        Self {
            field,
            indices: [0; MAX_DEPTH],
            depth: 0,
        }
    }

    /// This location one level deeper, at `index`. At most three indices are kept (no location
    /// in the geometry needs more); a fourth is ignored.
    #[must_use]
    pub fn at(mut self, index: usize) -> Self {
        if let Some(slot) = self.indices.get_mut(self.depth) {
            *slot = index;
            self.depth += 1;
        }
        self
    }

    /// The indices, outermost first (empty for a whole field).
    #[must_use]
    pub fn indices(&self) -> &[usize] {
        self.indices.get(..self.depth).unwrap_or(&[])
    }
}

/// `field[i][j]…`, with the field's own `Display`.
impl<F: fmt::Display> fmt::Display for Location<F> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.field)?;
        self.indices().iter().try_for_each(|i| write!(f, "[{i}]"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indices_are_kept_outermost_first_up_to_three() {
        let location = Location::new("covariances").at(1).at(0).at(2);
        assert_eq!(location.indices(), &[1, 0, 2]);
        assert_eq!(location.to_string(), "covariances[1][0][2]");
        assert_eq!(location.at(7).indices(), &[1, 0, 2]);
        let whole = Location::new("weights");
        assert!(whole.indices().is_empty());
        assert_eq!(whole.to_string(), "weights");
    }
}

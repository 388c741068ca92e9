//! Relative poses (R, t) of image pairs as parallel slices, checked once: one translation per
//! rotation, every component finite.

use super::error::{RelativePoseError, RelativePoseField};
use crate::geometry::rotation::UnitQuat;
use std::ops::Range;

/// Which side of the comparison a list of poses is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseSide {
    /// The estimated poses.
    Estimate,
    /// The ground-truth poses.
    Reference,
}

impl PoseSide {
    fn translations(self) -> RelativePoseField {
        match self {
            PoseSide::Estimate => RelativePoseField::EstimateTranslations,
            PoseSide::Reference => RelativePoseField::ReferenceTranslations,
        }
    }
}

/// Relative poses T_0to1 = (R, t) of image pairs: a point X₀ in the first camera's frame is
/// X₁ = R X₀ + t in the second's (glue-factory's `T_0to1`, OpenCV's `recoverPose`). Only
/// [`RelativePoses::new`] builds one, so every value has one finite translation per rotation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelativePoses<'a> {
    rotations: &'a [UnitQuat],
    translations: &'a [[f64; 3]],
}

impl<'a> RelativePoses<'a> {
    /// Checks the lists of one side.
    ///
    /// # Errors
    ///
    /// [`RelativePoseError::LengthMismatch`] when there are not as many translations as
    /// rotations (the field is the side's translations), [`RelativePoseError::NonFiniteTranslation`]
    /// for the first NaN or infinite component.
    pub fn new(
        side: PoseSide,
        rotations: &'a [UnitQuat],
        translations: &'a [[f64; 3]],
    ) -> Result<Self, RelativePoseError> {
        let field = side.translations();
        if translations.len() != rotations.len() {
            return Err(RelativePoseError::LengthMismatch {
                field,
                found: translations.len(),
                expected: rotations.len(),
            });
        }
        for (index, t) in translations.iter().enumerate() {
            if let Some(component) = t.iter().position(|c| !c.is_finite()) {
                return Err(RelativePoseError::NonFiniteTranslation {
                    field,
                    index,
                    component,
                });
            }
        }
        Ok(Self {
            rotations,
            translations,
        })
    }

    /// Poses built by this module, whose lists are known to match and be finite.
    pub(super) fn built(rotations: &'a [UnitQuat], translations: &'a [[f64; 3]]) -> Self {
        debug_assert!(Self::new(PoseSide::Estimate, rotations, translations).is_ok());
        Self {
            rotations,
            translations,
        }
    }

    /// The rotations R.
    pub fn rotations(&self) -> &'a [UnitQuat] {
        self.rotations
    }

    /// The translations t.
    pub fn translations(&self) -> &'a [[f64; 3]] {
        self.translations
    }

    /// The number of pairs.
    pub fn len(&self) -> usize {
        self.rotations.len()
    }

    /// Whether there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.rotations.is_empty()
    }

    /// The pairs in `range` (for a caller that splits the work), `None` when it is out of bounds.
    pub fn slice(&self, range: Range<usize>) -> Option<Self> {
        Some(Self {
            rotations: self.rotations.get(range.clone())?,
            translations: self.translations.get(range)?,
        })
    }
}

//! Relative poses from essential matrices and correspondences: the physical solution that the
//! service's own decomposition picks ([`crate::geometry::essential`], Kanatani 1994 §IV: the
//! optimal resolution, the twisted pair, the candidate of ±G with the most points in front of
//! both cameras), in the evaluation's convention T_0to1 (X₁ = R X₀ + t).
//!
//! ```text
//! Kanatani's G:  (x̃₀, G x̃₁) = 0,  G = h × R_K,  X₀ = h + R_K X₁
//!                → R = R_Kᵀ,  t = −R_Kᵀ h
//! OpenCV's E:    x̃₁ᵀ E x̃₀ = 0,    E = [t]× R,   X₁ = R X₀ + t     (cv2.findEssentialMat(pts0, pts1))
//!                = Kanatani's G with the views exchanged (first camera 1, second camera 0):
//!                decompose E with points x̃₁ and points′ x̃₀ → (h, R_K) = (t, R)
//! ```
//!
//! Either way `points` are the first image's and `points_prime` the second image's normalised
//! coordinates. A pair whose matrix cannot be resolved (zero, non-finite), that has no
//! correspondences, or whose selected candidate has no point in front of both cameras (as
//! glue-factory's OpenCV estimator, which fails when recoverPose counts no point) is
//! unresolved: a failed pair with its [`UnresolvedReason`].

use super::error::{RelativePoseError, RelativePoseField};
use super::poses::RelativePoses;
use crate::geometry::essential::{
    Correspondences, EssentialError, EssentialField, EssentialOptions, ImagePoint,
    decompose_essential_validated, validate_correspondences,
};
use crate::geometry::rotation::UnitQuat;
use nalgebra::Matrix3;
use std::fmt;

/// One pair's correspondences: the first image's points x̃ and the second image's x̃′.
pub type PointLists<'a> = (&'a [ImagePoint], &'a [ImagePoint]);

/// The meaning of the matrices of [`estimates_from_essential`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum EssentialConvention {
    /// Kanatani's G of `/v1/essential/decompose`: (x̃, G x̃′) = 0 with x̃ in the first image.
    #[default]
    Kanatani,
    /// OpenCV's E (`cv2.findEssentialMat(points0, points1)`): x̃′ᵀ E x̃ = 0, E = Gᵀ.
    OpenCv,
}

/// Why a pair's essential matrix gives no pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UnresolvedReason {
    /// The decomposition refuses the matrix ([`EssentialError::ZeroMatrix`],
    /// [`EssentialError::NonFiniteEntry`]).
    Matrix(EssentialError),
    /// The pair has no correspondences, so no candidate can be chosen.
    NoCorrespondences,
    /// No correspondence lies in front of both cameras for any of the four candidates.
    NoPointInFront,
}

impl fmt::Display for UnresolvedReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Matrix(error) => write!(f, "the essential matrix cannot be resolved: {error}"),
            Self::NoCorrespondences => write!(
                f,
                "no correspondences to choose the physical solution among the four candidates"
            ),
            Self::NoPointInFront => write!(
                f,
                "no correspondence lies in front of both cameras for any candidate"
            ),
        }
    }
}

/// The pose of one pair's essential matrix, or why it has none.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Resolution {
    /// The selected physical solution, T_0to1.
    Pose {
        /// R.
        rotation: UnitQuat,
        /// t, of unit length.
        translation: [f64; 3],
        /// The correspondences in front of both cameras.
        points_in_front: usize,
    },
    /// The pair failed.
    Unresolved(UnresolvedReason),
}

/// The estimated poses of a batch of essential matrices: one pose per pair (an unresolved pair
/// holds the identity and a zero translation, and is listed in [`EssentialEstimates::unresolved`]).
#[derive(Debug, Clone, PartialEq)]
pub struct EssentialEstimates {
    rotations: Vec<UnitQuat>,
    translations: Vec<[f64; 3]>,
    unresolved: Vec<(usize, UnresolvedReason)>,
}

impl EssentialEstimates {
    /// Collects the resolutions of the pairs 0, 1, … (for a caller that resolved them with
    /// [`resolve_essential`] in parallel).
    pub fn from_resolutions(resolutions: impl IntoIterator<Item = Resolution>) -> Self {
        let mut estimates = Self {
            rotations: Vec::new(),
            translations: Vec::new(),
            unresolved: Vec::new(),
        };
        for (pair, resolution) in resolutions.into_iter().enumerate() {
            let (rotation, translation) = match resolution {
                Resolution::Pose {
                    rotation,
                    translation,
                    ..
                } => (rotation, translation),
                Resolution::Unresolved(reason) => {
                    estimates.unresolved.push((pair, reason));
                    (UnitQuat::IDENTITY, [0.0; 3])
                }
            };
            estimates.rotations.push(rotation);
            estimates.translations.push(translation);
        }
        estimates
    }

    /// The poses, one per pair.
    pub fn poses(&self) -> RelativePoses<'_> {
        // One translation per rotation, each a unit vector or zero: built here, never given.
        RelativePoses::built(&self.rotations, &self.translations)
    }

    /// The unresolved pairs and their reasons, in ascending pair order.
    pub fn unresolved(&self) -> &[(usize, UnresolvedReason)] {
        &self.unresolved
    }

    /// The number of pairs.
    pub fn len(&self) -> usize {
        self.rotations.len()
    }

    /// Whether there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.rotations.is_empty()
    }
}

/// Swaps the two point lists in an error about correspondences that were validated with the
/// lists exchanged.
fn exchanged(error: EssentialError) -> EssentialError {
    match error {
        EssentialError::NonFinitePoint {
            field,
            index,
            coordinate,
        } => EssentialError::NonFinitePoint {
            field: match field {
                EssentialField::Points => EssentialField::PointsPrime,
                EssentialField::PointsPrime => EssentialField::Points,
                other => other,
            },
            index,
            coordinate,
        },
        other => other,
    }
}

/// Checks one pair's correspondences: `Ok(None)` when there are none (an unresolved pair).
fn correspondences_of<'a>(
    pair: usize,
    points: &'a [ImagePoint],
    points_prime: &'a [ImagePoint],
) -> Result<Option<Correspondences<'a>>, RelativePoseError> {
    match validate_correspondences(points, points_prime) {
        Ok(c) => Ok(Some(c)),
        Err(EssentialError::NoPoints) => Ok(None),
        Err(error) => Err(RelativePoseError::Correspondences { pair, error }),
    }
}

/// The pose of pair `pair`'s essential matrix `matrix` with its correspondences (`points` in the
/// first image, `points_prime` in the second), or why it has none.
///
/// # Errors
///
/// [`RelativePoseError::Correspondences`] for point lists of different lengths or a non-finite
/// coordinate, [`RelativePoseError::InvalidTolerance`] for a bad `options.tolerance`.
pub fn resolve_essential(
    pair: usize,
    matrix: &Matrix3<f64>,
    points: &[ImagePoint],
    points_prime: &[ImagePoint],
    convention: EssentialConvention,
    options: &EssentialOptions,
) -> Result<Resolution, RelativePoseError> {
    let Some(given) = correspondences_of(pair, points, points_prime)? else {
        return Ok(Resolution::Unresolved(UnresolvedReason::NoCorrespondences));
    };
    let correspondences = match convention {
        EssentialConvention::Kanatani => given,
        // OpenCV's E is Kanatani's G of the views exchanged (module documentation)
        EssentialConvention::OpenCv => {
            validate_correspondences(points_prime, points).map_err(|error| {
                RelativePoseError::Correspondences {
                    pair,
                    error: exchanged(error),
                }
            })?
        }
    };
    let decomposition = match decompose_essential_validated(matrix, options, Some(&correspondences))
    {
        Ok(d) => d,
        Err(EssentialError::InvalidTolerance { value }) => {
            return Err(RelativePoseError::InvalidTolerance { value });
        }
        Err(error) => return Ok(Resolution::Unresolved(UnresolvedReason::Matrix(error))),
    };
    let Some(selected) = decomposition.selected else {
        return Ok(Resolution::Unresolved(UnresolvedReason::NoCorrespondences));
    };
    if selected.points_in_front == 0 {
        return Ok(Resolution::Unresolved(UnresolvedReason::NoPointInFront));
    }
    let (h, r) = (selected.motion.translation, selected.motion.rotation);
    let (rotation, translation) = match convention {
        // X₀ = h + R_K X₁  ⇔  X₁ = R_Kᵀ X₀ − R_Kᵀ h   [Kanatani94 §IV, eq 40]
        EssentialConvention::Kanatani => {
            let rt = r.transpose();
            (rt, -(rt * h))
        }
        // the views exchanged: X₁ = h + R_K X₀
        EssentialConvention::OpenCv => (r, h),
    };
    Ok(Resolution::Pose {
        rotation: UnitQuat::from_rotation_matrix(&rotation),
        translation: [translation.x, translation.y, translation.z],
        points_in_front: selected.points_in_front,
    })
}

/// The poses of a batch of essential matrices, one matrix and one set of correspondences
/// (`points`, `points_prime`) per pair.
///
/// # Errors
///
/// [`RelativePoseError::LengthMismatch`] (field: the correspondences) when there are not as many
/// sets of correspondences as matrices, [`RelativePoseError::InvalidTolerance`], and
/// [`RelativePoseError::Correspondences`] for the first malformed set.
pub fn estimates_from_essential(
    matrices: &[Matrix3<f64>],
    correspondences: &[PointLists<'_>],
    convention: EssentialConvention,
    options: &EssentialOptions,
) -> Result<EssentialEstimates, RelativePoseError> {
    if correspondences.len() != matrices.len() {
        return Err(RelativePoseError::LengthMismatch {
            field: RelativePoseField::Correspondences,
            found: correspondences.len(),
            expected: matrices.len(),
        });
    }
    if !(options.tolerance.is_finite() && options.tolerance >= 0.0) {
        return Err(RelativePoseError::InvalidTolerance {
            value: options.tolerance,
        });
    }
    let resolutions = matrices
        .iter()
        .zip(correspondences)
        .enumerate()
        .map(|(pair, (matrix, (points, points_prime)))| {
            resolve_essential(pair, matrix, points, points_prime, convention, options)
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(EssentialEstimates::from_resolutions(resolutions))
}

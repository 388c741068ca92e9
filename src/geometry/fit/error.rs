//! The invalid inputs of a fit ([`super::fit_points`], [`super::try_fit_correlation`]), each
//! with its [`Location`] in the problem.

use crate::geometry::linalg::CovarianceDefect;
use crate::geometry::location::Location;
use std::fmt;

/// The input of a fit an error is about: a field of [`super::PointProblem`] (its `noise` as
/// the kind of noise given) or the correlation matrix of [`super::try_fit_correlation`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FitField {
    /// The source points m′α.
    Source,
    /// The target points mα.
    Target,
    /// The weights Wα.
    Weights,
    /// The target covariances V\[mα\] of [`super::PointNoise::Covariances`].
    Covariances,
    /// The σ of [`super::PointNoise::Isotropic`].
    NoiseSigma,
    /// The correlation matrix K.
    Correlation,
}

impl fmt::Display for FitField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FitField::Source => "source",
            FitField::Target => "target",
            FitField::Weights => "weights",
            FitField::Covariances => "covariances",
            FitField::NoiseSigma => "noise σ",
            FitField::Correlation => "correlation",
        })
    }
}

/// Invalid input to [`super::fit_points`] or [`super::try_fit_correlation`].
///
/// [`FitError::location`] names the input and the element (point and coordinate, weight,
/// covariance, or correlation entry) the error is about.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FitError {
    /// Fewer source points than the fit needs: at least 1 without translation, at least 2 with
    /// translation (one centred point carries no direction). Scale needs no extra point.
    TooFewPoints {
        /// Points given.
        found: usize,
        /// Points needed.
        needed: usize,
    },
    /// A list does not have one entry per source point.
    LengthMismatch {
        /// [`FitField::Target`], [`FitField::Weights`] or [`FitField::Covariances`].
        field: FitField,
        /// Its length.
        found: usize,
        /// The number of source points.
        expected: usize,
    },
    /// A point coordinate is NaN or infinite.
    NonFinitePoint {
        /// [`FitField::Source`] or [`FitField::Target`].
        field: FitField,
        /// Point index.
        index: usize,
        /// Coordinate (0 = x, 1 = y, 2 = z).
        component: usize,
    },
    /// A weight is negative.
    NegativeWeight {
        /// Weight index.
        index: usize,
        /// The weight.
        value: f64,
    },
    /// A weight is NaN or infinite.
    NonFiniteWeight {
        /// Weight index.
        index: usize,
    },
    /// Every weight is zero.
    AllWeightsZero,
    /// `scale` was asked but the source points have no spread (nothing to scale), or the
    /// target points have none (the scale would be 0).
    ZeroSpread {
        /// [`FitField::Source`] or [`FitField::Target`].
        field: FitField,
    },
    /// A covariance is non-finite, not symmetric or not PSD
    /// ([`crate::geometry::linalg::check_covariance`]).
    InvalidCovariance {
        /// Covariance index (= target point index).
        index: usize,
        /// What is wrong with it.
        defect: CovarianceDefect,
    },
    /// The σ of isotropic noise is negative or not finite.
    InvalidNoiseSigma {
        /// The value given.
        value: f64,
    },
    /// An entry of a correlation matrix is NaN or infinite.
    NonFiniteCorrelation {
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        column: usize,
    },
}

impl FitError {
    /// The input the error is about and the indices of the offending element: point and
    /// coordinate, weight, covariance, or row and column of K; none for a whole input.
    #[must_use]
    pub fn location(&self) -> Location<FitField> {
        match *self {
            FitError::TooFewPoints { .. } => Location::new(FitField::Source),
            FitError::LengthMismatch { field, .. } | FitError::ZeroSpread { field } => {
                Location::new(field)
            }
            FitError::NonFinitePoint {
                field,
                index,
                component,
            } => Location::new(field).at(index).at(component),
            FitError::NegativeWeight { index, .. } | FitError::NonFiniteWeight { index } => {
                Location::new(FitField::Weights).at(index)
            }
            FitError::AllWeightsZero => Location::new(FitField::Weights),
            FitError::InvalidCovariance { index, .. } => {
                Location::new(FitField::Covariances).at(index)
            }
            FitError::InvalidNoiseSigma { .. } => Location::new(FitField::NoiseSigma),
            FitError::NonFiniteCorrelation { row, column } => {
                Location::new(FitField::Correlation).at(row).at(column)
            }
        }
    }
}

impl fmt::Display for FitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            FitError::TooFewPoints { found, needed } => write!(
                f,
                "{found} point(s) given, the fit needs at least {needed} \
                 (1 without translation, 2 with translation)"
            ),
            FitError::LengthMismatch {
                field,
                found,
                expected,
            } => write!(
                f,
                "`{field}` has {found} entries, expected one per source point ({expected})"
            ),
            FitError::NonFinitePoint {
                field,
                index,
                component,
            } => write!(
                f,
                "{field} point {index} has a non-finite coordinate {component}"
            ),
            FitError::NegativeWeight { index, value } => {
                write!(f, "weight {index} is negative ({value})")
            }
            FitError::NonFiniteWeight { index } => write!(f, "weight {index} is not finite"),
            FitError::AllWeightsZero => write!(f, "all weights are zero"),
            FitError::ZeroSpread { field } => write!(
                f,
                "scale asked but the {field} points have no spread about their centroid"
            ),
            FitError::InvalidCovariance { index, defect } => {
                let what = match defect {
                    CovarianceDefect::NonFinite { .. } => "has a non-finite entry",
                    CovarianceDefect::NotSymmetric { .. } => "is not symmetric",
                    CovarianceDefect::NotPositiveSemidefinite { .. } => {
                        "is not positive semi-definite"
                    }
                };
                write!(f, "covariance {index} {what}")
            }
            FitError::InvalidNoiseSigma { value } => {
                write!(f, "noise_sigma must be finite and ≥ 0, got {value}")
            }
            FitError::NonFiniteCorrelation { row, column } => {
                write!(f, "correlation entry ({row}, {column}) is not finite")
            }
        }
    }
}

impl std::error::Error for FitError {}

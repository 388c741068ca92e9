//! The association of the v1.2 protocols (the nearest stamp, as evo, or interpolation) and APE
//! and RPE with either of them.
//!
//! [`evaluate_ape`] and [`evaluate_rpe`] pair poses by evo's nearest stamp (their
//! [`ApeOptions::association`]); [`evaluate_ape_by`] and [`evaluate_rpe_by`] take the
//! association as an [`AssociationMethod`] instead, and are the same computation after it.

use super::association::{self, AssociationOptions};
use super::evaluate::{
    self, ApeOptions, ApeResult, Matched, RpeOptions, RpeResult, evaluate_ape, evaluate_rpe,
};
use super::interpolation::{self, InterpolationOptions, interpolate};
use super::{ProtocolError, Trajectory};

/// How the poses of the two trajectories are paired.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AssociationMethod {
    /// evo's nearest stamp within `max_difference` (the default), or by index without stamps.
    Nearest(AssociationOptions),
    /// The estimate interpolated at each reference stamp ([`interpolate`]).
    Interpolate(InterpolationOptions),
}

impl Default for AssociationMethod {
    fn default() -> Self {
        AssociationMethod::Nearest(AssociationOptions::default())
    }
}

impl From<AssociationOptions> for AssociationMethod {
    fn from(options: AssociationOptions) -> Self {
        AssociationMethod::Nearest(options)
    }
}

impl From<InterpolationOptions> for AssociationMethod {
    fn from(options: InterpolationOptions) -> Self {
        AssociationMethod::Interpolate(options)
    }
}

impl AssociationMethod {
    /// The request spelling of the method: `"nearest"` or `"interpolate"`.
    pub const fn name(&self) -> &'static str {
        match self {
            AssociationMethod::Nearest(_) => "nearest",
            AssociationMethod::Interpolate(_) => "interpolate",
        }
    }
}

/// Checks the options of the association method.
pub(crate) fn check_association(method: &AssociationMethod) -> Result<(), ProtocolError> {
    match method {
        AssociationMethod::Nearest(options) => Ok(association::check_options(options)?),
        AssociationMethod::Interpolate(options) => interpolation::check_options(options),
    }
}

/// The matched poses of `reference` and `estimate` by `method` (not aligned).
pub(crate) fn matched_by(
    reference: &Trajectory,
    estimate: &Trajectory,
    method: &AssociationMethod,
) -> Result<Matched, ProtocolError> {
    match method {
        AssociationMethod::Nearest(options) => Ok(Matched::nearest(reference, estimate, options)?),
        AssociationMethod::Interpolate(options) => {
            Ok(interpolate(reference, estimate, options)?.into_matched(reference, estimate))
        }
    }
}

/// [`evaluate_ape`] with the poses paired by `association` (the `association` member of
/// `options` is not read).
///
/// # Errors
///
/// Those of [`evaluate_ape`] as [`ProtocolError::Evaluation`], and those of [`interpolate`].
pub fn evaluate_ape_by(
    reference: &Trajectory,
    estimate: &Trajectory,
    association: &AssociationMethod,
    options: &ApeOptions,
) -> Result<ApeResult, ProtocolError> {
    if let AssociationMethod::Nearest(nearest) = association {
        let options = ApeOptions {
            association: *nearest,
            ..options.clone()
        };
        return Ok(evaluate_ape(reference, estimate, &options)?);
    }
    evaluate::check_relations_and_alignment(options)?;
    check_association(association)?;
    let mut m = matched_by(reference, estimate, association)?;
    let alignment = m.align(&options.alignment)?;
    Ok(evaluate::ape_of(m, alignment, options)?)
}

/// [`evaluate_rpe`] with the poses paired by `association` (the `association` member of
/// `options.ape` is not read).
///
/// # Errors
///
/// Those of [`evaluate_rpe`] as [`ProtocolError::Evaluation`], and those of [`interpolate`].
pub fn evaluate_rpe_by(
    reference: &Trajectory,
    estimate: &Trajectory,
    association: &AssociationMethod,
    options: &RpeOptions,
) -> Result<RpeResult, ProtocolError> {
    if let AssociationMethod::Nearest(nearest) = association {
        let mut options = options.clone();
        options.ape.association = *nearest;
        return Ok(evaluate_rpe(reference, estimate, &options)?);
    }
    evaluate::check_relations_and_alignment(&options.ape)?;
    super::pairs::check_options(&options.pairs)?;
    check_association(association)?;
    let mut m = matched_by(reference, estimate, association)?;
    let alignment = m.align(&options.ape.alignment)?;
    Ok(evaluate::rpe_of(m, alignment, options)?)
}

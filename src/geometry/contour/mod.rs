//! Iso-error grids of the geodesic distance Φ6 between a true rotation R0 = exp(θ0 \[u\]×) and
//! an estimate R1 = exp(θ1 \[v\]×), over axis deviation δ = arccos(u·v) × angle difference
//! θ1 − θ0, and marching-squares contour lines of such grids: Huynh 2009 §5 (Theorem 3,
//! Corollary 2) and §5.1 (Fig. 2).
//!
//! # The closed form
//!
//! By Theorem 3 the error Φ6(R0, R1) depends on the axes only through u·v = cos δ, so one number
//! per (δ, θ1 − θ0) describes a whole cone of estimates (Corollary 2). With the half-angle
//! sines and cosines sᵢ = sin(θᵢ/2), cᵢ = cos(θᵢ/2), the quaternion q̄0 q1 of R0ᵀR1 (whose angle
//! is that of R0 R1ᵀ, Corollary 1) has, in a frame where u = e_z and v = (sin δ, 0, cos δ):
//!
//! ```text
//! scalar part   w = c0 c1 + s0 s1 cos δ
//! vector part   (c0 s1 sin δ,  −s0 s1 sin δ,  c0 s1 cos δ − c1 s0)
//! ‖vector part‖ = √((s1 sin δ)² + z²),   z = c0 s1 cos δ − c1 s0
//! Φ6 = 2 atan2(‖vector part‖, |w|)  ∈ [0, π]
//! ```
//!
//! Departure from the paper, for accuracy: the paper states Φ6 as ‖log(R1 R2ᵀ)‖ (eq 23), which
//! in practice means an arccos of a trace or of a quaternion dot product and loses all relative
//! accuracy near 0 and near π. Here the vector-part norm is computed directly, and the products
//! that cancel catastrophically (c0 s1 − c1 s0, c0 c1 + s0 s1) are rewritten through half-angle
//! identities as sines and cosines of the exact input Δ (or of Σ, which rounds once), leaving
//! only a benign second-order correction:
//!
//! ```text
//! δ ≤ π/2 (Δ = θ1 − θ0, exact input):      z = sin(Δ/2) − 2 c0 s1 sin²(δ/2)
//!                                          w = cos(Δ/2) − 2 s0 s1 sin²(δ/2)
//! δ > π/2 (Σ = θ1 + θ0 = 2θ0 + Δ, ε = π − δ): z = −sin(Σ/2) + 2 c0 s1 sin²(ε/2)
//!                                          w =  cos(Σ/2) + 2 s0 s1 sin²(ε/2)
//! ```
//!
//! so an error of 1e-12 rad at δ = 0 keeps a few-ulp relative accuracy, an error near π keeps
//! ~1e-16 absolute accuracy, and the point reflection of §5.1, (δ, θ1) → (π − δ, −θ1), maps one
//! branch onto the other term by term. The range is the closed [0, π] (the paper writes [0, π)):
//! a half-turn difference is reported as π.
//!
//! # Contours
//!
//! [`contour_lines`] (module [`marching`]) is marching squares on a rectilinear grid of any
//! spacing: corners are classified as `value ≥ level`, crossings are linearly interpolated on
//! cell edges, saddle cells are resolved by the average of the four corners, and segments are
//! joined into polylines through the cell-edge each crossing lies on (never by comparing
//! floats), in O(cells) time per level.

pub mod marching;
#[cfg(test)]
mod tests;

pub use marching::{ContourLine, contour_lines};

use crate::geometry::location::Location;
use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::fmt;

/// Largest number of samples accepted on one axis of an iso-error grid.
///
/// 1000 × 1000 = 1e6 values (8 MB) is far finer than any plot needs and bounds the work of one
/// grid.
pub const MAX_STEPS: usize = 1000;

/// Smallest number of samples on an axis: both ends.
pub const MIN_STEPS: usize = 2;

/// Number of samples of the default axes ([`Axis::default_deviation`],
/// [`Axis::default_difference`]): 181, i.e. 1° apart over 180°, the resolution of Huynh's
/// Fig. 2.
pub const DEFAULT_STEPS: usize = 181;

/// Largest number of contour levels accepted by [`validate_levels`].
///
/// Each level costs one pass over the grid's cells; 100 passes over the largest grid is ~1e8
/// cell visits, and no readable plot has that many lines.
pub const MAX_LEVELS: usize = 100;

/// Largest |θ0| and |difference bound| accepted by [`iso_error_grid`], radians (≈ 159 155 turns).
///
/// Rotation angles mean something modulo a turn; beyond 1e6 rad the spacing of f64 values
/// (≥ 1.2e-10 rad) is coarser than the 1e-12 accuracy this module promises, so such an angle is
/// a unit mistake rather than a question with a precise answer.
pub const MAX_ANGLE: f64 = 1e6;

/// How far (radians) a deviation bound may lie outside [0, π] and still be accepted (and clamped).
///
/// A bound given as 180° becomes π only up to the rounding of the degree→radian conversion
/// (≲ 4.5e-16 rad); 1e-12 absorbs that and any similar conversion with a wide margin, while
/// anything farther out is a mistake, not rounding.
pub const DEVIATION_SLACK: f64 = 1e-12;

/// Default levels aim at no fewer than this many intervals across the grid's value range (the
/// 1–2–5 rounding of the step then gives 3 to 10 levels).
const DEFAULT_LEVEL_INTERVALS: f64 = 4.0;

/// A sampled axis: `steps` equally spaced values from `min` to `max` inclusive (radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    /// First sample (radians).
    pub min: f64,
    /// Last sample (radians); must be greater than `min`.
    pub max: f64,
    /// Number of samples, `MIN_STEPS..=MAX_STEPS`.
    pub steps: usize,
}

impl Axis {
    /// The full axis-deviation axis: 0 to π in [`DEFAULT_STEPS`] samples.
    #[must_use]
    pub fn default_deviation() -> Self {
        Self {
            min: 0.0,
            max: PI,
            steps: DEFAULT_STEPS,
        }
    }

    /// The angle-difference axis of Huynh's Fig. 2 for a true angle `theta0`: −θ0 to π − θ0 in
    /// [`DEFAULT_STEPS`] samples, i.e. θ1 from 0 to π.
    #[must_use]
    pub fn default_difference(theta0: f64) -> Self {
        Self {
            min: -theta0,
            max: PI - theta0,
            steps: DEFAULT_STEPS,
        }
    }
}

/// Φ6 sampled on a grid: `values[i][j]` is the error at `difference[i]` (rows) and
/// `deviation[j]` (columns), all in radians.
#[derive(Debug, Clone, PartialEq)]
pub struct IsoErrorGrid {
    /// Axis deviations δ = arccos(u·v), increasing, within [0, π] (the columns).
    pub deviation: Vec<f64>,
    /// Angle differences θ1 − θ0, increasing (the rows).
    pub difference: Vec<f64>,
    /// One row per `difference`, each with one value per `deviation`, in [0, π].
    pub values: Vec<Vec<f64>>,
}

impl IsoErrorGrid {
    /// Smallest and largest value of the grid, `None` when it holds no finite value.
    #[must_use]
    pub fn value_range(&self) -> Option<(f64, f64)> {
        self.values
            .iter()
            .flatten()
            .copied()
            .filter(|v| v.is_finite())
            .fold(None, |acc, v| match acc {
                None => Some((v, v)),
                Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
            })
    }

    /// The contour lines of this grid at `levels` (see [`contour_lines`]): x = deviation,
    /// y = difference.
    #[must_use]
    pub fn contour_lines(&self, levels: &[f64]) -> Vec<ContourLine> {
        contour_lines(&self.deviation, &self.difference, &self.values, levels)
    }
}

/// One of the two axes of an iso-error grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum GridAxis {
    /// The axis deviation δ (the columns).
    Deviation,
    /// The angle difference θ1 − θ0 (the rows).
    Difference,
}

/// A field of an [`Axis`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AxisField {
    /// [`Axis::min`].
    Min,
    /// [`Axis::max`].
    Max,
    /// [`Axis::steps`].
    Steps,
}

/// The input of [`iso_error_grid`] or [`validate_levels`] an error is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ContourField {
    /// The true angle θ0.
    Theta0,
    /// A field of the deviation or the difference axis.
    Axis(GridAxis, AxisField),
    /// The contour levels (index: the level).
    Levels,
}

impl fmt::Display for ContourField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ContourField::Theta0 => f.write_str("theta0"),
            ContourField::Axis(axis, field) => {
                let axis = match axis {
                    GridAxis::Deviation => "deviation",
                    GridAxis::Difference => "difference",
                };
                let field = match field {
                    AxisField::Min => "min",
                    AxisField::Max => "max",
                    AxisField::Steps => "steps",
                };
                write!(f, "{axis}.{field}")
            }
            ContourField::Levels => f.write_str("levels"),
        }
    }
}

/// Why an iso-error grid or its levels cannot be computed. [`ContourError::location`] names the
/// input ([`ContourField`]) and, for a level, its index; [`ContourError::reason`] says what is
/// wrong with it, and `Display` says both ("deviation.steps: 1001 samples is outside 2..=1000").
#[derive(Debug, Clone, PartialEq)]
pub enum ContourError {
    /// A number is NaN or infinite.
    NotFinite {
        /// θ0, an axis bound or the levels.
        field: ContourField,
        /// The level's index, for [`ContourField::Levels`].
        index: Option<usize>,
    },
    /// An axis has fewer than [`MIN_STEPS`] or more than [`MAX_STEPS`] samples.
    StepsOutOfRange {
        /// The axis.
        axis: GridAxis,
        /// The number given.
        steps: usize,
    },
    /// An axis's `max` is not greater than its `min`.
    EmptyRange {
        /// The axis.
        axis: GridAxis,
    },
    /// θ0 or a difference bound exceeds [`MAX_ANGLE`] in magnitude.
    AngleTooLarge {
        /// [`ContourField::Theta0`] or a bound of the difference axis.
        field: ContourField,
        /// The value given (radians).
        value: f64,
    },
    /// An axis's range is too narrow for its number of samples to be distinct numbers.
    RangeTooNarrow {
        /// The axis.
        axis: GridAxis,
        /// The number of samples asked for.
        steps: usize,
    },
    /// A deviation bound lies outside [0, π] (beyond [`DEVIATION_SLACK`]).
    DeviationOutOfRange {
        /// [`AxisField::Min`] or [`AxisField::Max`] of the deviation axis.
        bound: AxisField,
        /// The value given (radians).
        value: f64,
    },
    /// More than [`MAX_LEVELS`] levels.
    TooManyLevels {
        /// The number given.
        count: usize,
    },
}

impl ContourError {
    /// The input the error is about: θ0, an axis field, or the levels (with the level's index
    /// when one level is at fault).
    #[must_use]
    pub fn location(&self) -> Location<ContourField> {
        match *self {
            Self::NotFinite { field, index } => {
                let whole = Location::new(field);
                index.map_or(whole, |i| whole.at(i))
            }
            Self::StepsOutOfRange { axis, .. } | Self::RangeTooNarrow { axis, .. } => {
                Location::new(ContourField::Axis(axis, AxisField::Steps))
            }
            Self::EmptyRange { axis } => Location::new(ContourField::Axis(axis, AxisField::Max)),
            Self::AngleTooLarge { field, .. } => Location::new(field),
            Self::DeviationOutOfRange { bound, .. } => {
                Location::new(ContourField::Axis(GridAxis::Deviation, bound))
            }
            Self::TooManyLevels { .. } => Location::new(ContourField::Levels),
        }
    }

    /// What is wrong, without where (that is [`ContourError::location`]), e.g.
    /// "1001 samples is outside 2..=1000".
    #[must_use]
    pub fn reason(&self) -> String {
        match self {
            Self::NotFinite { .. } => "must be a finite number".to_owned(),
            Self::StepsOutOfRange { steps, .. } => {
                format!("{steps} samples is outside {MIN_STEPS}..={MAX_STEPS}")
            }
            Self::EmptyRange { .. } => "must be greater than min".to_owned(),
            Self::AngleTooLarge { value, .. } => {
                format!("|{value}| rad is more than the {MAX_ANGLE} rad accepted")
            }
            Self::RangeTooNarrow { steps, .. } => {
                format!("the range is too narrow for {steps} distinct samples")
            }
            Self::DeviationOutOfRange { value, .. } => {
                format!("an axis deviation must lie in [0, π] radians (0–180°), got {value} rad")
            }
            Self::TooManyLevels { count } => format!("{count} levels is more than {MAX_LEVELS}"),
        }
    }
}

impl fmt::Display for ContourError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.location(), self.reason())
    }
}

impl std::error::Error for ContourError {}

/// Φ6(R0, R1) for R0 = exp(θ0 \[u\]×), R1 = exp(θ1 \[v\]×) with θ1 = `theta0 + difference` and
/// arccos(u·v) = `deviation`, all in radians; the result is in [0, π].
///
/// ```text
/// Φ6 = 2 atan2(√((s1 sin δ)² + z²), |w|)     (see the module doc for z and w)
/// ```
///
/// Any finite inputs are meaningful: only cos δ enters, so a deviation outside [0, π] is reduced
/// into it first. Non-finite inputs give NaN. Accuracy, for |θ0|, |Δ| of a few turns: ~1e-16
/// relative for small errors, ~1e-16 absolute near π.
///
/// # Example
///
/// ```
/// use rotation_service::geometry::contour::iso_error;
/// // Where θ1 = 0 (R1 = I) the error is θ0 whatever the axes (Huynh §5.1).
/// let theta0 = 40f64.to_radians();
/// assert!((iso_error(theta0, 1.234, -theta0) - theta0).abs() < 1e-15);
/// // Same axis: the error is the angle difference.
/// assert!((iso_error(theta0, 0.0, 1e-12) - 1e-12).abs() < 1e-24);
/// ```
#[must_use]
pub fn iso_error(theta0: f64, deviation: f64, difference: f64) -> f64 {
    let half0 = (0.5 * theta0).sin_cos();
    let row = RowTerms::new(theta0, half0, difference);
    let col = ColumnTerms::new(reduce_deviation(deviation));
    row.error(&col)
}

/// Φ6 over the grid `deviation` (columns) × `difference` (rows) for a true angle `theta0`
/// (radians), by the closed form of [`iso_error`] (Huynh Theorem 3).
///
/// The axis samples are `min + (max − min)·k/(steps − 1)`, the last exactly `max`. Deviation
/// bounds within [`DEVIATION_SLACK`] outside [0, π] are clamped into it.
///
/// # Errors
///
/// - [`ContourError::NotFinite`] for a non-finite `theta0` or axis bound;
/// - [`ContourError::StepsOutOfRange`] when `steps` is outside `MIN_STEPS..=MAX_STEPS`;
/// - [`ContourError::EmptyRange`] when `max ≤ min`, [`ContourError::RangeTooNarrow`] when the
///   samples would not be distinct numbers;
/// - [`ContourError::DeviationOutOfRange`] when a deviation bound lies outside [0, π];
/// - [`ContourError::AngleTooLarge`] when |θ0| or a difference bound exceeds [`MAX_ANGLE`].
///
/// Each error's [`ContourError::location`] names θ0 or the axis field at fault.
pub fn iso_error_grid(
    theta0: f64,
    deviation: &Axis,
    difference: &Axis,
) -> Result<IsoErrorGrid, ContourError> {
    if !theta0.is_finite() {
        return Err(ContourError::NotFinite {
            field: ContourField::Theta0,
            index: None,
        });
    }
    if theta0.abs() > MAX_ANGLE {
        return Err(ContourError::AngleTooLarge {
            field: ContourField::Theta0,
            value: theta0,
        });
    }
    let deviation = clamp_deviation_axis(deviation)?;
    let deviation_samples = axis_samples(&deviation, GridAxis::Deviation)?;
    for (value, bound) in [
        (difference.min, AxisField::Min),
        (difference.max, AxisField::Max),
    ] {
        let field = ContourField::Axis(GridAxis::Difference, bound);
        // Non-finite bounds are reported as such by `axis_samples`.
        if value.is_finite() && value.abs() > MAX_ANGLE {
            return Err(ContourError::AngleTooLarge { field, value });
        }
    }
    let difference_samples = axis_samples(difference, GridAxis::Difference)?;

    let half0 = (0.5 * theta0).sin_cos();
    // Per-column terms once; each cell is then a few multiply-adds, one hypot, one atan2.
    let columns: Vec<ColumnTerms> = deviation_samples
        .iter()
        .map(|&d| ColumnTerms::new(d))
        .collect();
    let values = difference_samples
        .iter()
        .map(|&diff| {
            let row = RowTerms::new(theta0, half0, diff);
            columns.iter().map(|col| row.error(col)).collect()
        })
        .collect();
    Ok(IsoErrorGrid {
        deviation: deviation_samples,
        difference: difference_samples,
        values,
    })
}

/// Default contour levels for a grid: the multiples of a round step (1, 2 or 5 × 10ᵏ degrees,
/// in radians) strictly between the grid's smallest and largest value, the step being the
/// largest such that there are at least four intervals over that range.
///
/// A full grid (Φ6 from 0 to 180°) gets 20°, 40°, …, 160°; a grid up to 90° gets 20°…80°; one up
/// to 45° gets 10°…40°. Between 3 and 10 levels, increasing; empty for a constant grid or one
/// without finite values.
#[must_use]
pub fn default_levels(grid: &IsoErrorGrid) -> Vec<f64> {
    let Some((lo, hi)) = grid.value_range() else {
        return Vec::new();
    };
    let (lo_deg, hi_deg) = (lo.to_degrees(), hi.to_degrees());
    let target = (hi_deg - lo_deg) / DEFAULT_LEVEL_INTERVALS;
    if !(target.is_finite() && target > 0.0) {
        return Vec::new();
    }
    let power = 10f64.powf(target.log10().floor());
    let mantissa = target / power;
    let step = power
        * if mantissa >= 5.0 {
            5.0
        } else if mantissa >= 2.0 {
            2.0
        } else {
            1.0
        };
    // First multiple of the step strictly above lo; the count is bounded by the construction
    // (range / step < 4 × 2.5 = 10) and capped anyway.
    let first = (lo_deg / step).floor() + 1.0;
    (0..MAX_LEVELS)
        .map(|k| ((first + k as f64) * step).to_radians())
        .take_while(|&level| level < hi)
        .filter(|&level| level > lo)
        .collect()
}

/// Checks contour levels chosen by a caller: at most [`MAX_LEVELS`], each finite.
///
/// # Errors
///
/// [`ContourError::TooManyLevels`], or [`ContourError::NotFinite`] located at the level's
/// index.
pub fn validate_levels(levels: &[f64]) -> Result<(), ContourError> {
    if levels.len() > MAX_LEVELS {
        return Err(ContourError::TooManyLevels {
            count: levels.len(),
        });
    }
    match levels.iter().position(|l| !l.is_finite()) {
        Some(index) => Err(ContourError::NotFinite {
            field: ContourField::Levels,
            index: Some(index),
        }),
        None => Ok(()),
    }
}

/// Reduces a deviation into [0, π] by the symmetries of cos (even, 2π-periodic); values already
/// there are returned unchanged.
fn reduce_deviation(deviation: f64) -> f64 {
    if (0.0..=PI).contains(&deviation) {
        return deviation;
    }
    let d = deviation.rem_euclid(TAU);
    if d > PI { TAU - d } else { d }
}

/// Checks the deviation bounds against [0, π] and clamps those within the slack.
fn clamp_deviation_axis(axis: &Axis) -> Result<Axis, ContourError> {
    let check = |value: f64, bound: AxisField| {
        if !value.is_finite() {
            let field = ContourField::Axis(GridAxis::Deviation, bound);
            Err(ContourError::NotFinite { field, index: None })
        } else if !(-DEVIATION_SLACK..=PI + DEVIATION_SLACK).contains(&value) {
            Err(ContourError::DeviationOutOfRange { bound, value })
        } else {
            Ok(value.clamp(0.0, PI))
        }
    };
    Ok(Axis {
        min: check(axis.min, AxisField::Min)?,
        max: check(axis.max, AxisField::Max)?,
        steps: axis.steps,
    })
}

/// The samples of axis `which`, checked.
fn axis_samples(axis: &Axis, which: GridAxis) -> Result<Vec<f64>, ContourError> {
    let Axis { min, max, steps } = *axis;
    for (value, bound) in [(min, AxisField::Min), (max, AxisField::Max)] {
        if !value.is_finite() {
            return Err(ContourError::NotFinite {
                field: ContourField::Axis(which, bound),
                index: None,
            });
        }
    }
    if !(MIN_STEPS..=MAX_STEPS).contains(&steps) {
        return Err(ContourError::StepsOutOfRange { axis: which, steps });
    }
    if max <= min {
        return Err(ContourError::EmptyRange { axis: which });
    }
    // Finite: both bounds are within MAX_ANGLE (or [0, π]).
    let span = max - min;
    let last = steps - 1;
    let samples: Vec<f64> = (0..steps)
        .map(|k| {
            if k == last {
                max
            } else {
                min + span * (k as f64 / last as f64)
            }
        })
        .collect();
    if samples.windows(2).any(|w| matches!(w, [a, b] if a >= b)) {
        return Err(ContourError::RangeTooNarrow { axis: which, steps });
    }
    Ok(samples)
}

/// The parts of the closed form that depend only on the row (θ0 and Δ = θ1 − θ0).
struct RowTerms {
    /// s1 = sin(θ1/2).
    s1: f64,
    /// sin(Δ/2), cos(Δ/2): the z and w of the δ ≤ π/2 branch at δ = 0.
    z_near: f64,
    w_near: f64,
    /// −sin(Σ/2), cos(Σ/2): the z and w of the δ > π/2 branch at δ = π.
    z_far: f64,
    w_far: f64,
    /// 2 c0 s1 and 2 s0 s1, the coefficients of the half-angle square.
    kz: f64,
    kw: f64,
}

impl RowTerms {
    fn new(theta0: f64, (s0, c0): (f64, f64), difference: f64) -> Self {
        // Halves first (exact scalings), so that no sum can overflow for finite inputs.
        let half_diff = 0.5 * difference;
        // [Huynh09 Thm 3] q1 = (cos(θ1/2), v sin(θ1/2)) with θ1 = θ0 + Δ.
        let s1 = (0.5 * theta0 + half_diff).sin();
        // Δ is the exact input, so sin(Δ/2) is accurate however small; Σ/2 = θ0 + Δ/2 rounds
        // once, and is exact where it matters (Σ ≈ 0, by Sterbenz).
        let (sin_half_diff, cos_half_diff) = half_diff.sin_cos();
        let (sin_half_sum, cos_half_sum) = (theta0 + half_diff).sin_cos();
        Self {
            s1,
            z_near: sin_half_diff,
            w_near: cos_half_diff,
            z_far: -sin_half_sum,
            w_far: cos_half_sum,
            kz: 2.0 * c0 * s1,
            kw: 2.0 * s0 * s1,
        }
    }

    /// Φ6 at this row and the column `col`.
    fn error(&self, col: &ColumnTerms) -> f64 {
        // [Huynh09 Thm 3] scalar part c0 c1 + s0 s1 cos δ, and the vector part, in the
        // cancellation-free half-angle forms of the module doc.
        let (z, w) = if col.far {
            (
                self.z_far + self.kz * col.half_sq,
                self.w_far + self.kw * col.half_sq,
            )
        } else {
            (
                self.z_near - self.kz * col.half_sq,
                self.w_near - self.kw * col.half_sq,
            )
        };
        let vector_norm = (self.s1 * col.sin_deviation).hypot(z);
        // [Huynh09 eq 23] Φ6 = angle of R0 R1ᵀ = 2 atan2(‖vector‖, |scalar|) ([Huynh09 Cor 1]:
        // R0ᵀR1 and R0R1ᵀ have the same angle); |w| folds q and −q together.
        2.0 * vector_norm.atan2(w.abs())
    }
}

/// The parts of the closed form that depend only on the column (δ).
struct ColumnTerms {
    /// δ > π/2: use the branch expanded about δ = π.
    far: bool,
    /// sin²(δ/2) when near, sin²((π − δ)/2) when far.
    half_sq: f64,
    /// sin δ.
    sin_deviation: f64,
}

impl ColumnTerms {
    fn new(deviation: f64) -> Self {
        let far = deviation > FRAC_PI_2;
        let angle = if far { PI - deviation } else { deviation };
        let (sin_half, cos_half) = (0.5 * angle).sin_cos();
        Self {
            far,
            half_sq: sin_half * sin_half,
            sin_deviation: 2.0 * sin_half * cos_half,
        }
    }
}

//! Iso-error grids of the geodesic distance Φ6 between a true rotation R0 = exp(θ0 [u]×) and an
//! estimate R1 = exp(θ1 [v]×), over axis deviation δ = arccos(u·v) × angle difference θ1 − θ0,
//! and marching-squares contour lines of such grids: Huynh 2009 §5 (Theorem 3, Corollary 2) and
//! §5.1 (Fig. 2).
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
//! [`contour_lines`] is marching squares on a rectilinear grid of any spacing: corners are
//! classified as `value ≥ level`, crossings are linearly interpolated on cell edges, saddle cells
//! are resolved by the average of the four corners, and segments are joined into polylines through
//! the cell-edge each crossing lies on (never by comparing floats), in O(cells) time per level.
// Indexing here is over fixed-size 3×3 / 4×4 arrays and constant tables with loop counters and
// internal indices, never with request data (which reaches this module as typed fixed-size
// values): the crate-wide `indexing_slicing` lint is relaxed for this module only.
#![allow(clippy::indexing_slicing)]

use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::fmt;

/// Largest number of samples accepted on one axis of an iso-error grid.
///
/// 1000 × 1000 = 1e6 values (8 MB) is far finer than any plot needs and bounds the work one
/// request can ask for.
pub const MAX_STEPS: usize = 1000;

/// Smallest number of samples on an axis: both ends.
pub const MIN_STEPS: usize = 2;

/// Number of samples per axis when a request gives none (api.md: 181 steps, i.e. 1° apart over
/// 180°).
pub const DEFAULT_STEPS: usize = 181;

/// Largest number of contour levels accepted by [`validate_levels`].
///
/// Each level costs one pass over the grid's cells; 100 passes over the largest grid is ~1e8
/// cell visits, and no readable plot has that many lines.
pub const MAX_LEVELS: usize = 100;

/// Largest |θ0| and |difference bound| accepted by [`iso_error_grid`], radians (≈ 159 155 turns).
///
/// Rotation angles mean something modulo a turn; beyond 1e6 rad the spacing of f64 values
/// (≥ 1.2e-10 rad) is coarser than the 1e-12 accuracy this module promises, so such a request is
/// a unit mistake rather than a question with a precise answer.
pub const MAX_ANGLE: f64 = 1e6;

/// How far (radians) a deviation bound may lie outside [0, π] and still be accepted (and clamped).
///
/// A bound given as 180° becomes π only up to the rounding of the degree→radian conversion
/// (≲ 4.5e-16 rad); 1e-12 absorbs that and any similar conversion with a wide margin, while
/// anything farther out is a mistake in the request, not rounding.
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
    /// The default axis-deviation axis of api.md: 0 to π in [`DEFAULT_STEPS`] samples.
    #[must_use]
    pub fn default_deviation() -> Self {
        Self {
            min: 0.0,
            max: PI,
            steps: DEFAULT_STEPS,
        }
    }

    /// The default angle-difference axis of api.md for a true angle `theta0`: −θ0 to π − θ0 in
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

/// One contour polyline at one level.
#[derive(Debug, Clone, PartialEq)]
pub struct ContourLine {
    /// The level this line is drawn at.
    pub level: f64,
    /// Points `[x, y]` in grid coordinates, consecutive points distinct. A closed line does not
    /// repeat its first point at the end.
    pub points: Vec<[f64; 2]>,
    /// `true` when the line is a loop (the last point joins the first).
    pub closed: bool,
}

/// Why an iso-error request cannot be computed. Each variant names the request field it is
/// about as a path relative to the request (`"theta0"`, `"deviation/steps"`, `"levels"`), plus
/// the element index for list fields, so the HTTP layer can build a JSON pointer.
#[derive(Debug, Clone, PartialEq)]
pub enum ContourError {
    /// A number is NaN or infinite.
    NotFinite {
        /// Field path, e.g. `"theta0"`, `"difference/min"`, `"levels"`.
        field: &'static str,
        /// Element index for list fields (`"levels"`).
        index: Option<usize>,
    },
    /// An axis has fewer than [`MIN_STEPS`] or more than [`MAX_STEPS`] samples.
    StepsOutOfRange {
        /// `"deviation/steps"` or `"difference/steps"`.
        field: &'static str,
        /// The number given.
        steps: usize,
    },
    /// An axis's `max` is not greater than its `min`.
    EmptyRange {
        /// `"deviation/max"` or `"difference/max"`.
        field: &'static str,
    },
    /// θ0 or a difference bound exceeds [`MAX_ANGLE`] in magnitude.
    AngleTooLarge {
        /// `"theta0"`, `"difference/min"` or `"difference/max"`.
        field: &'static str,
        /// The value given (radians).
        value: f64,
    },
    /// An axis's range is too narrow for its number of samples to be distinct numbers.
    RangeTooNarrow {
        /// `"deviation/steps"` or `"difference/steps"`.
        field: &'static str,
        /// The number of samples asked for.
        steps: usize,
    },
    /// A deviation bound lies outside [0, π] (beyond [`DEVIATION_SLACK`]).
    DeviationOutOfRange {
        /// `"deviation/min"` or `"deviation/max"`.
        field: &'static str,
        /// The value given (radians).
        value: f64,
    },
    /// More than [`MAX_LEVELS`] levels.
    TooManyLevels {
        /// `"levels"`.
        field: &'static str,
        /// The number given.
        count: usize,
    },
}

impl ContourError {
    /// The request field this error is about, as a path relative to the request
    /// (`"deviation/steps"`).
    #[must_use]
    pub fn field(&self) -> &'static str {
        match self {
            Self::NotFinite { field, .. }
            | Self::StepsOutOfRange { field, .. }
            | Self::EmptyRange { field }
            | Self::AngleTooLarge { field, .. }
            | Self::RangeTooNarrow { field, .. }
            | Self::DeviationOutOfRange { field, .. }
            | Self::TooManyLevels { field, .. } => field,
        }
    }

    /// The index of the offending element within a list field, if any.
    #[must_use]
    pub fn index(&self) -> Option<usize> {
        match self {
            Self::NotFinite { index, .. } => *index,
            _ => None,
        }
    }

    /// JSON pointer to the offending value relative to the request object, e.g.
    /// `"/deviation/steps"` or `"/levels/3"`.
    #[must_use]
    pub fn pointer(&self) -> String {
        match self.index() {
            Some(i) => format!("/{}/{i}", self.field()),
            None => format!("/{}", self.field()),
        }
    }
}

impl fmt::Display for ContourError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotFinite { field, index } => match index {
                Some(i) => write!(f, "{field}/{i}: must be a finite number"),
                None => write!(f, "{field}: must be a finite number"),
            },
            Self::StepsOutOfRange { field, steps } => write!(
                f,
                "{field}: {steps} samples is outside {MIN_STEPS}..={MAX_STEPS}"
            ),
            Self::EmptyRange { field } => write!(f, "{field}: must be greater than min"),
            Self::AngleTooLarge { field, value } => write!(
                f,
                "{field}: |{value}| rad is more than the {MAX_ANGLE} rad accepted"
            ),
            Self::RangeTooNarrow { field, steps } => write!(
                f,
                "{field}: the range is too narrow for {steps} distinct samples"
            ),
            Self::DeviationOutOfRange { field, value } => write!(
                f,
                "{field}: an axis deviation must lie in [0, π] radians (0–180°), got {value} rad"
            ),
            Self::TooManyLevels { field, count } => {
                write!(f, "{field}: {count} levels is more than {MAX_LEVELS}")
            }
        }
    }
}

impl std::error::Error for ContourError {}

/// Request field paths of one axis.
struct AxisFields {
    min: &'static str,
    max: &'static str,
    steps: &'static str,
}

const DEVIATION_FIELDS: AxisFields = AxisFields {
    min: "deviation/min",
    max: "deviation/max",
    steps: "deviation/steps",
};

const DIFFERENCE_FIELDS: AxisFields = AxisFields {
    min: "difference/min",
    max: "difference/max",
    steps: "difference/steps",
};

/// Φ6(R0, R1) for R0 = exp(θ0 [u]×), R1 = exp(θ1 [v]×) with θ1 = `theta0 + difference` and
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
/// - [`ContourError::NotFinite`] for a non-finite `theta0` (`"theta0"`) or axis bound;
/// - [`ContourError::StepsOutOfRange`] when `steps` is outside `MIN_STEPS..=MAX_STEPS`;
/// - [`ContourError::EmptyRange`] when `max ≤ min`, [`ContourError::RangeTooNarrow`] when the
///   samples would not be distinct numbers;
/// - [`ContourError::DeviationOutOfRange`] when a deviation bound lies outside [0, π];
/// - [`ContourError::AngleTooLarge`] when |θ0| or a difference bound exceeds [`MAX_ANGLE`].
///
/// Fields are named `"deviation/min"`, `"difference/steps"`, … as in api.md.
pub fn iso_error_grid(
    theta0: f64,
    deviation: &Axis,
    difference: &Axis,
) -> Result<IsoErrorGrid, ContourError> {
    if !theta0.is_finite() {
        return Err(ContourError::NotFinite {
            field: "theta0",
            index: None,
        });
    }
    if theta0.abs() > MAX_ANGLE {
        return Err(ContourError::AngleTooLarge {
            field: "theta0",
            value: theta0,
        });
    }
    let deviation = clamp_deviation_axis(deviation)?;
    let deviation_samples = axis_samples(&deviation, &DEVIATION_FIELDS)?;
    for (value, field) in [
        (difference.min, DIFFERENCE_FIELDS.min),
        (difference.max, DIFFERENCE_FIELDS.max),
    ] {
        // Non-finite bounds are reported as such by `axis_samples`.
        if value.is_finite() && value.abs() > MAX_ANGLE {
            return Err(ContourError::AngleTooLarge { field, value });
        }
    }
    let difference_samples = axis_samples(difference, &DIFFERENCE_FIELDS)?;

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

/// Checks contour levels given in a request: at most [`MAX_LEVELS`], each finite.
///
/// # Errors
///
/// [`ContourError::TooManyLevels`] or [`ContourError::NotFinite`] with the level's index, both
/// naming the field `"levels"`.
pub fn validate_levels(levels: &[f64]) -> Result<(), ContourError> {
    if levels.len() > MAX_LEVELS {
        return Err(ContourError::TooManyLevels {
            field: "levels",
            count: levels.len(),
        });
    }
    match levels.iter().position(|l| !l.is_finite()) {
        Some(index) => Err(ContourError::NotFinite {
            field: "levels",
            index: Some(index),
        }),
        None => Ok(()),
    }
}

/// Contour lines of `values` at each of `levels`, by marching squares.
///
/// The grid is rectilinear: `values[i][j]` sits at `(x[j], y[i])` (x = columns, y = rows); the
/// spacing may be non-uniform. For each level, in the order given, the result holds one polyline
/// per connected piece of the level set: open lines (ending on the grid's border or at a
/// non-finite value) first, then closed loops, each group in the order of its first cell in a
/// row-by-row scan, so the output is deterministic.
///
/// Corners with `value ≥ level` count as above the level. A crossing is placed on its cell edge
/// by linear interpolation. A saddle cell (two diagonally opposite corners above, two below) is
/// resolved by the mean of its four corners: when the mean is above, the two above corners are
/// joined through the cell and the line cuts off the two below corners, and vice versa. Cells
/// with a non-finite corner are left out. Non-finite levels give no lines. Rows shorter than `x`
/// (or an `x`/`y` shorter than the values) are used only as far as all of them reach.
///
/// Each crossing is identified by the cell edge it lies on, so joining segments is exact and
/// O(cells) per level: the scan keeps the crossings of the current row's bottom edges (made as
/// the previous row's top edges) and of the previous cell's right edge.
#[must_use]
pub fn contour_lines(
    x: &[f64],
    y: &[f64],
    values: &[Vec<f64>],
    levels: &[f64],
) -> Vec<ContourLine> {
    let mut tracer = Tracer::default();
    let mut lines = Vec::new();
    for &level in levels.iter().filter(|l| l.is_finite()) {
        tracer.build(x, y, values, level);
        tracer.trace(level, &mut lines);
    }
    lines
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
    let check = |value: f64, field: &'static str| {
        if !value.is_finite() {
            Err(ContourError::NotFinite { field, index: None })
        } else if !(-DEVIATION_SLACK..=PI + DEVIATION_SLACK).contains(&value) {
            Err(ContourError::DeviationOutOfRange { field, value })
        } else {
            Ok(value.clamp(0.0, PI))
        }
    };
    Ok(Axis {
        min: check(axis.min, DEVIATION_FIELDS.min)?,
        max: check(axis.max, DEVIATION_FIELDS.max)?,
        steps: axis.steps,
    })
}

/// The samples of a validated axis.
fn axis_samples(axis: &Axis, fields: &AxisFields) -> Result<Vec<f64>, ContourError> {
    let Axis { min, max, steps } = *axis;
    if !min.is_finite() {
        return Err(ContourError::NotFinite {
            field: fields.min,
            index: None,
        });
    }
    if !max.is_finite() {
        return Err(ContourError::NotFinite {
            field: fields.max,
            index: None,
        });
    }
    if !(MIN_STEPS..=MAX_STEPS).contains(&steps) {
        return Err(ContourError::StepsOutOfRange {
            field: fields.steps,
            steps,
        });
    }
    if max <= min {
        return Err(ContourError::EmptyRange { field: fields.max });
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
        return Err(ContourError::RangeTooNarrow {
            field: fields.steps,
            steps,
        });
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

/// Marks an empty slot in the crossing tables.
const NONE: usize = usize::MAX;

/// One level crossing on one cell edge, with the (at most two) crossings it is joined to.
#[derive(Clone, Copy)]
struct Crossing {
    point: [f64; 2],
    links: [usize; 2],
}

/// Reusable buffers of the marching-squares pass: crossings of one level and the row tables
/// that identify a crossing by its cell edge.
#[derive(Default)]
struct Tracer {
    crossings: Vec<Crossing>,
    /// Crossing on the top edge of each cell of the row just scanned (`NONE` when none).
    top: Vec<usize>,
    /// The same for the row being scanned (swapped with `top` after each row).
    next_top: Vec<usize>,
    visited: Vec<bool>,
}

/// Cell edges, counter-clockwise from the bottom: bottom, right, top, left.
const BOTTOM: usize = 0;
const RIGHT: usize = 1;
const TOP: usize = 2;
const LEFT: usize = 3;

/// For each corner (bottom-left, bottom-right, top-right, top-left) the two edges meeting there.
const CORNER_EDGES: [[usize; 2]; 4] = [[BOTTOM, LEFT], [BOTTOM, RIGHT], [RIGHT, TOP], [TOP, LEFT]];

/// For each edge the two corners it joins, in increasing x or y.
const EDGE_CORNERS: [[usize; 2]; 4] = [[0, 1], [1, 2], [3, 2], [0, 3]];

impl Tracer {
    /// Finds the crossings of `level` and links them into segments, cell by cell.
    fn build(&mut self, x: &[f64], y: &[f64], values: &[Vec<f64>], level: f64) {
        self.crossings.clear();
        self.top.clear();
        for (rows, ys) in values.windows(2).zip(y.windows(2)) {
            let ([lo, hi], [y0, y1]) = (rows, ys) else {
                continue;
            };
            self.next_top.clear();
            let mut left = NONE;
            let cells = x.windows(2).zip(lo.windows(2)).zip(hi.windows(2));
            for (j, ((xs, vlo), vhi)) in cells.enumerate() {
                let (&[x0, x1], &[v00, v01], &[v10, v11]) = (xs, vlo, vhi) else {
                    continue;
                };
                // Fast path for the bulk of the cells, wholly on one side of the level (a NaN
                // compares as below, and a cell with one is left out anyway).
                let above = u8::from(v00 >= level)
                    + u8::from(v01 >= level)
                    + u8::from(v10 >= level)
                    + u8::from(v11 >= level);
                if above == 0 || above == 4 {
                    self.next_top.push(NONE);
                    left = NONE;
                    continue;
                }
                let bottom = self.top.get(j).copied().unwrap_or(NONE);
                let corners = [[x0, *y0], [x1, *y0], [x1, *y1], [x0, *y1]];
                let (top, right) = self.cell(corners, [v00, v01, v11, v10], level, bottom, left);
                self.next_top.push(top);
                left = right;
            }
            std::mem::swap(&mut self.top, &mut self.next_top);
        }
    }

    /// Processes one cell with corners counter-clockwise from bottom-left; `bottom` and `left`
    /// are the crossings already made on those edges by the neighbouring cells. Returns the
    /// crossings on the top and right edges.
    fn cell(
        &mut self,
        corners: [[f64; 2]; 4],
        v: [f64; 4],
        level: f64,
        bottom: usize,
        left: usize,
    ) -> (usize, usize) {
        if !v.iter().all(|c| c.is_finite()) {
            return (NONE, NONE);
        }
        let above = v.map(|c| c >= level);
        let crossed = EDGE_CORNERS.map(|[a, b]| above[a] != above[b]);
        let mut ids = [NONE; 4];
        for (edge, [a, b]) in EDGE_CORNERS.iter().enumerate() {
            if !crossed[edge] {
                continue;
            }
            let known = match edge {
                BOTTOM => bottom,
                LEFT => left,
                _ => NONE,
            };
            ids[edge] = if known == NONE {
                self.add_crossing(corners[*a], corners[*b], v[*a], v[*b], level)
            } else {
                known
            };
        }
        match crossed.iter().filter(|&&c| c).count() {
            2 => {
                let mut ends = ids.iter().copied().filter(|&id| id != NONE);
                if let (Some(a), Some(b)) = (ends.next(), ends.next()) {
                    self.link(a, b);
                }
            }
            4 => {
                // Saddle: the corners on the other side of the level from the cell centre are
                // cut off, each by a segment joining its two edges.
                let centre_above = 0.25 * (v[0] + v[1] + v[2] + v[3]) >= level;
                for (corner, [e0, e1]) in CORNER_EDGES.iter().enumerate() {
                    if above[corner] != centre_above {
                        self.link(ids[*e0], ids[*e1]);
                    }
                }
            }
            _ => {}
        }
        (ids[TOP], ids[RIGHT])
    }

    /// A crossing on the edge from `pa` (value `a`) to `pb` (value `b`), which lie on opposite
    /// sides of `level`.
    fn add_crossing(&mut self, pa: [f64; 2], pb: [f64; 2], a: f64, b: f64, level: f64) -> usize {
        let t = ((level - a) / (b - a)).clamp(0.0, 1.0);
        let t = if t.is_nan() { 0.5 } else { t };
        let point = [pa[0] + t * (pb[0] - pa[0]), pa[1] + t * (pb[1] - pa[1])];
        self.crossings.push(Crossing {
            point,
            links: [NONE; 2],
        });
        self.crossings.len() - 1
    }

    fn link(&mut self, a: usize, b: usize) {
        for (from, to) in [(a, b), (b, a)] {
            if let Some(slot) = self
                .crossings
                .get_mut(from)
                .and_then(|c| c.links.iter_mut().find(|s| **s == NONE))
            {
                *slot = to;
            }
        }
    }

    /// Walks the linked crossings into polylines: open ones from their ends first, then loops.
    fn trace(&mut self, level: f64, lines: &mut Vec<ContourLine>) {
        self.visited.clear();
        self.visited.resize(self.crossings.len(), false);
        for start in 0..self.crossings.len() {
            let is_end = self
                .crossings
                .get(start)
                .is_some_and(|c| c.links.contains(&NONE));
            if is_end && !self.is_visited(start) {
                self.walk(start, level, false, lines);
            }
        }
        for start in 0..self.crossings.len() {
            if !self.is_visited(start) {
                self.walk(start, level, true, lines);
            }
        }
    }

    fn is_visited(&self, id: usize) -> bool {
        self.visited.get(id).copied().unwrap_or(true)
    }

    fn walk(&mut self, start: usize, level: f64, closed: bool, lines: &mut Vec<ContourLine>) {
        let mut points: Vec<[f64; 2]> = Vec::new();
        let (mut prev, mut current) = (NONE, start);
        while let Some(crossing) = self.crossings.get(current).copied() {
            if let Some(v) = self.visited.get_mut(current) {
                if *v {
                    break;
                }
                *v = true;
            }
            if points.last() != Some(&crossing.point) {
                points.push(crossing.point);
            }
            let [a, b] = crossing.links;
            let next = if a != prev && a != NONE { a } else { b };
            if next == NONE || next == prev {
                break;
            }
            (prev, current) = (current, next);
        }
        if closed && points.len() > 1 && points.first() == points.last() {
            points.pop();
        }
        if points.len() >= 2 {
            lines.push(ContourLine {
                level,
                points,
                closed,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Unit, Vector3};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;

    // ---- independent references, written out here ----

    /// Hamilton product of quaternions [w, x, y, z].
    fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
        let [aw, ax, ay, az] = a;
        let [bw, bx, by, bz] = b;
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    }

    fn axis_angle_quat(axis: Vector3<f64>, angle: f64) -> [f64; 4] {
        let (s, c) = (0.5 * angle).sin_cos();
        [c, s * axis.x, s * axis.y, s * axis.z]
    }

    /// Angle of R0 R1ᵀ from the quaternion q0 q̄1, by atan2 of its parts.
    fn geodesic_by_quaternions(q0: [f64; 4], q1: [f64; 4]) -> f64 {
        let [w, x, y, z] = quat_mul(q0, [q1[0], -q1[1], -q1[2], -q1[3]]);
        2.0 * (x * x + y * y + z * z).sqrt().atan2(w.abs())
    }

    /// Angle of R0 R1ᵀ from rotation matrices: atan2(sin θ, cos θ) with sin θ from the skew part
    /// and cos θ = (tr − 1)/2.
    fn geodesic_by_matrices(r0: &Rotation3<f64>, r1: &Rotation3<f64>) -> f64 {
        let r = (r0 * r1.transpose()).into_inner();
        let skew = Vector3::new(
            r[(2, 1)] - r[(1, 2)],
            r[(0, 2)] - r[(2, 0)],
            r[(1, 0)] - r[(0, 1)],
        );
        (0.5 * skew.norm()).atan2(0.5 * (r.trace() - 1.0))
    }

    fn random_unit(rng: &mut ChaCha8Rng) -> Vector3<f64> {
        loop {
            let v = Vector3::new(
                rng.sample::<f64, _>(StandardNormal),
                rng.sample::<f64, _>(StandardNormal),
                rng.sample::<f64, _>(StandardNormal),
            );
            if v.norm() > 1e-3 {
                return v.normalize();
            }
        }
    }

    /// A random unit u and a unit v with arccos(u·v) = deviation.
    fn axes_with_deviation(rng: &mut ChaCha8Rng, deviation: f64) -> (Vector3<f64>, Vector3<f64>) {
        let u = random_unit(rng);
        let r = random_unit(rng);
        let perp = (r - u * r.dot(&u)).normalize();
        (u, u * deviation.cos() + perp * deviation.sin())
    }

    /// An angle reduced to the rotation angle it stands for, in [0, π].
    fn wrap(angle: f64) -> f64 {
        let r = angle.rem_euclid(TAU);
        if r > PI { TAU - r } else { r }
    }

    fn linspace(min: f64, max: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|k| min + (max - min) * k as f64 / (n - 1) as f64)
            .collect()
    }

    fn axis(min: f64, max: f64, steps: usize) -> Axis {
        Axis { min, max, steps }
    }

    // ---- the closed form ----

    #[test]
    fn grid_matches_the_geodesic_distance_of_explicit_rotations_at_random_grid_points() {
        let mut rng = ChaCha8Rng::seed_from_u64(0x150_e220);
        let mut checked = 0;
        for _ in 0..60 {
            let theta0 = rng.random_range(-2.0 * TAU..2.0 * TAU);
            let (a, b) = (rng.random_range(0.0..PI), rng.random_range(0.0..PI));
            let deviation = axis(a.min(b), a.max(b) + 1e-3, rng.random_range(2..80));
            let (c, d) = (rng.random_range(-TAU..TAU), rng.random_range(-TAU..TAU));
            let difference = axis(c.min(d), c.max(d) + 1e-3, rng.random_range(2..80));
            let grid = iso_error_grid(theta0, &deviation, &difference).unwrap();
            assert_eq!(grid.values.len(), difference.steps);
            for _ in 0..20 {
                let i = rng.random_range(0..difference.steps);
                let j = rng.random_range(0..deviation.steps);
                let (delta, diff) = (grid.deviation[j], grid.difference[i]);
                let value = grid.values[i][j];
                let (u, v) = axes_with_deviation(&mut rng, delta);
                let theta1 = theta0 + diff;
                let by_quat =
                    geodesic_by_quaternions(axis_angle_quat(u, theta0), axis_angle_quat(v, theta1));
                assert!(
                    (value - by_quat).abs() < 1e-12,
                    "θ0={theta0} δ={delta} Δ={diff}: {value} vs {by_quat}"
                );
                let by_matrix = geodesic_by_matrices(
                    &Rotation3::from_axis_angle(&Unit::new_unchecked(u), theta0),
                    &Rotation3::from_axis_angle(&Unit::new_unchecked(v), theta1),
                );
                assert!(
                    (value - by_matrix).abs() < 1e-12,
                    "θ0={theta0} δ={delta} Δ={diff}: {value} vs {by_matrix}"
                );
                // The single-point function is the same computation, bit for bit.
                assert_eq!(iso_error(theta0, delta, diff).to_bits(), value.to_bits());
                checked += 1;
            }
        }
        assert_eq!(checked, 1200);
    }

    #[test]
    fn the_distance_reference_vectors_are_reproduced_from_axis_angle_parameters() {
        let data: serde_json::Value =
            serde_json::from_str(include_str!("../../tests/data/distances.json")).unwrap();
        let quat = |v: &serde_json::Value| -> (f64, Vector3<f64>) {
            let q: Vec<f64> = v
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
            let (w, vec) = (q[0] / n, Vector3::new(q[1], q[2], q[3]) / n);
            let angle = 2.0 * vec.norm().atan2(w);
            let axis = if vec.norm() > 0.0 {
                vec.normalize()
            } else {
                Vector3::x()
            };
            (angle, axis)
        };
        let cases = data["cases"].as_array().unwrap();
        assert_eq!(cases.len(), 54);
        for case in cases {
            let label = case["label"].as_str().unwrap();
            let expected = case["expected"]["geodesic"].as_f64().unwrap();
            let (theta0, u) = quat(&case["q1"]);
            let (theta1, v) = quat(&case["q2"]);
            let deviation = u.cross(&v).norm().atan2(u.dot(&v));
            let got = iso_error(theta0, deviation, theta1 - theta0);
            let error = (got - expected).abs();
            if label.starts_with("tiny-vs-identity") {
                assert!(error <= 1e-9 * expected, "{label}: {got} vs {expected}");
            } else if label.starts_with("tiny-vs-random") {
                assert!(error <= 1e-14, "{label}: {got} vs {expected}");
            } else {
                assert!(error <= 1e-12, "{label}: {got} vs {expected}");
            }
        }
    }

    #[test]
    fn the_theta1_zero_row_is_the_constant_theta0_wrapped_into_0_pi() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..500 {
            let theta0 = rng.random_range(-3.0 * PI..3.0 * PI);
            let grid = iso_error_grid(
                theta0,
                &Axis::default_deviation(),
                &axis(-theta0, -theta0 + 1.0, 3),
            )
            .unwrap();
            let row = &grid.values[0];
            assert!(row.iter().all(|v| v.to_bits() == row[0].to_bits()));
            assert!(
                (row[0] - wrap(theta0)).abs() < 4e-15,
                "θ0={theta0}: {}",
                row[0]
            );
        }
        // At random deviations through the single-point function too.
        for _ in 0..2000 {
            let theta0 = rng.random_range(-3.0 * PI..3.0 * PI);
            let deviation = rng.random_range(0.0..=PI);
            let value = iso_error(theta0, deviation, -theta0);
            assert!(
                (value - wrap(theta0)).abs() < 4e-15,
                "θ0={theta0} δ={deviation}"
            );
        }
    }

    #[test]
    fn at_zero_deviation_the_error_is_the_wrapped_angle_difference() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for _ in 0..5000 {
            let theta0 = rng.random_range(-3.0 * PI..3.0 * PI);
            let diff = rng.random_range(-3.0 * PI..3.0 * PI);
            let value = iso_error(theta0, 0.0, diff);
            assert!((value - wrap(diff)).abs() < 4e-15, "θ0={theta0} Δ={diff}");
        }
    }

    #[test]
    fn equal_angles_give_four_arcsin_of_the_half_angle_sines() {
        // θ1 = θ0: cos(Φ6/2) = 1 − 2 (s0 sin(δ/2))², so Φ6 = 4 asin|s0 sin(δ/2)| (wrapped into
        // [0, π]), which is accurate for tiny δ as well.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..5000 {
            let theta0 = rng.random_range(-TAU..TAU);
            let deviation = if rng.random_bool(0.5) {
                rng.random_range(0.0..=PI)
            } else {
                10f64.powf(rng.random_range(-14.0..-2.0))
            };
            let expected = wrap(
                4.0 * ((0.5 * theta0).sin() * (0.5 * deviation).sin())
                    .abs()
                    .asin(),
            );
            let value = iso_error(theta0, deviation, 0.0);
            assert!(
                (value - expected).abs() <= 1e-13 * expected.max(1e-3),
                "θ0={theta0} δ={deviation}: {value} vs {expected}"
            );
        }
    }

    #[test]
    fn the_reflection_through_the_pair_of_lines_of_section_5_1_leaves_the_error_unchanged() {
        // δ = 90° and θ1 = 0 are lines of reflection together: (δ, θ1) → (π − δ, −θ1), i.e.
        // Δ → −2θ0 − Δ.
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        for _ in 0..10_000 {
            let theta0 = rng.random_range(-PI..PI);
            let deviation = rng.random_range(0.0..=PI);
            let diff = rng.random_range(-TAU..TAU);
            let a = iso_error(theta0, deviation, diff);
            let b = iso_error(theta0, PI - deviation, -2.0 * theta0 - diff);
            assert!((a - b).abs() < 1e-14, "θ0={theta0} δ={deviation} Δ={diff}");
        }
    }

    #[test]
    fn tiny_errors_keep_their_relative_accuracy() {
        for theta0 in [
            0.0,
            1e-3,
            0.3,
            40f64.to_radians(),
            2.0,
            PI - 1e-6,
            5.0,
            -2.5,
        ] {
            for tiny in [1e-12, -1e-12, 3.7e-9, 1e-15, 1e-200] {
                let value = iso_error(theta0, 0.0, tiny);
                assert!(
                    (value - tiny.abs()).abs() <= 1e-12 * tiny.abs(),
                    "θ0={theta0} Δ={tiny}: {value}"
                );
            }
        }
        // The mirror image near δ = π: θ1 = −θ0 + ε about the reversed axis is R0 itself, up
        // to ε. (ε is taken as what −2θ0 + 1e-12 rounds to: the sum is exact by Sterbenz.)
        for theta0 in [0.3, 40f64.to_radians(), 2.0] {
            let diff = -2.0 * theta0 + 1e-12;
            let eps = diff + 2.0 * theta0;
            let value = iso_error(theta0, PI, diff);
            assert!(
                (value - eps).abs() <= 1e-9 * eps,
                "θ0={theta0}: {value} vs {eps}"
            );
        }
    }

    #[test]
    fn errors_near_a_half_turn_keep_their_absolute_accuracy() {
        for theta0 in [0.0, 0.3, 40f64.to_radians(), 2.0, -1.0] {
            for eps in [1e-3, 1e-9, 1e-13, 0.0] {
                let value = iso_error(theta0, 0.0, PI - eps);
                assert!((value - (PI - eps)).abs() <= 1e-15, "θ0={theta0} ε={eps}");
                let value = iso_error(theta0, PI, -2.0 * theta0 + PI - eps);
                assert!((value - (PI - eps)).abs() <= 2e-15, "θ0={theta0} ε={eps}");
            }
        }
        assert!(iso_error(0.0, 0.0, PI) <= PI);
    }

    #[test]
    fn a_deviation_outside_0_pi_means_the_axis_angle_with_the_same_cosine() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..1000 {
            let theta0 = rng.random_range(-PI..PI);
            let diff = rng.random_range(-PI..PI);
            let deviation = rng.random_range(0.0..PI);
            let same = iso_error(theta0, deviation, diff);
            for other in [-deviation, TAU - deviation, deviation + 2.0 * TAU] {
                assert!((iso_error(theta0, other, diff) - same).abs() < 1e-13);
            }
        }
    }

    // ---- axes and validation ----

    #[test]
    fn axes_start_and_end_exactly_at_their_bounds_and_increase() {
        let grid = iso_error_grid(0.5, &axis(0.0, PI, 181), &axis(-0.5, PI - 0.5, 7)).unwrap();
        assert_eq!(grid.deviation.len(), 181);
        assert_eq!(grid.deviation[0], 0.0);
        assert_eq!(grid.deviation[180], PI);
        assert_eq!(
            grid.difference,
            linspace(-0.5, PI - 0.5, 7)[..6]
                .iter()
                .copied()
                .chain([PI - 0.5])
                .collect::<Vec<_>>()
        );
        assert!(grid.deviation.windows(2).all(|w| w[0] < w[1]));
        assert!(grid.values.iter().all(|row| row.len() == 181));
        assert!(grid.values.iter().flatten().all(|v| (0.0..=PI).contains(v)));
    }

    #[test]
    fn the_api_defaults_span_0_to_180_degrees_of_deviation_and_theta1() {
        let theta0 = 40f64.to_radians();
        let grid = iso_error_grid(
            theta0,
            &Axis::default_deviation(),
            &Axis::default_difference(theta0),
        )
        .unwrap();
        assert_eq!(grid.deviation.len(), DEFAULT_STEPS);
        assert_eq!(grid.difference.len(), DEFAULT_STEPS);
        assert_eq!(grid.difference[0], -theta0);
        assert!((grid.difference[180] + theta0 - PI).abs() < 1e-15);
    }

    #[test]
    fn a_deviation_of_180_degrees_converted_to_radians_is_accepted() {
        let grid = iso_error_grid(
            1.0,
            &axis(0f64.to_radians(), 180f64.to_radians(), 5),
            &axis(-1.0, 1.0, 5),
        )
        .unwrap();
        assert_eq!(grid.deviation[4], PI);
        let grid = iso_error_grid(1.0, &axis(-1e-13, PI + 1e-13, 5), &axis(-1.0, 1.0, 5)).unwrap();
        assert_eq!((grid.deviation[0], grid.deviation[4]), (0.0, PI));
    }

    #[test]
    fn invalid_requests_name_the_field_they_are_about() {
        let good = axis(0.0, 1.0, 3);
        let err =
            |theta0: f64, dev: Axis, diff: Axis| iso_error_grid(theta0, &dev, &diff).unwrap_err();

        let e = err(f64::NAN, good, good);
        assert_eq!((e.field(), e.pointer().as_str()), ("theta0", "/theta0"));
        assert_eq!(e.to_string(), "theta0: must be a finite number");
        assert_eq!(
            err(0.0, axis(f64::INFINITY, 1.0, 3), good).field(),
            "deviation/min"
        );
        assert_eq!(
            err(0.0, good, axis(0.0, f64::NAN, 3)).field(),
            "difference/max"
        );
        for steps in [0, 1, MAX_STEPS + 1] {
            let e = err(0.0, axis(0.0, 1.0, steps), good);
            assert_eq!(
                e,
                ContourError::StepsOutOfRange {
                    field: "deviation/steps",
                    steps
                }
            );
            let e = err(0.0, good, axis(0.0, 1.0, steps));
            assert_eq!(e.pointer(), "/difference/steps");
        }
        assert!(iso_error_grid(0.0, &axis(0.0, 1.0, MAX_STEPS), &axis(0.0, 1.0, 2)).is_ok());
        assert_eq!(
            err(0.0, axis(1.0, 1.0, 3), good),
            ContourError::EmptyRange {
                field: "deviation/max"
            }
        );
        assert_eq!(
            err(0.0, good, axis(2.0, 1.0, 3)),
            ContourError::EmptyRange {
                field: "difference/max"
            }
        );
        assert_eq!(
            err(0.0, good, axis(-f64::MAX, f64::MAX, 3)),
            ContourError::AngleTooLarge {
                field: "difference/min",
                value: -f64::MAX
            }
        );
        assert_eq!(err(2e6, good, good).field(), "theta0");
        assert_eq!(
            err(0.0, good, axis(f64::NEG_INFINITY, 1.0, 3)),
            ContourError::NotFinite {
                field: "difference/min",
                index: None
            }
        );
        assert_eq!(
            err(0.0, good, axis(0.0, 1.5e6, 3)).pointer(),
            "/difference/max"
        );
        assert!(iso_error_grid(-MAX_ANGLE, &good, &axis(-MAX_ANGLE, MAX_ANGLE, 3)).is_ok());
        assert_eq!(
            err(0.0, good, axis(1.0, 1.0 + 2.0 * f64::EPSILON, 10)),
            ContourError::RangeTooNarrow {
                field: "difference/steps",
                steps: 10
            }
        );
        assert_eq!(
            err(0.0, axis(-0.1, 1.0, 3), good),
            ContourError::DeviationOutOfRange {
                field: "deviation/min",
                value: -0.1
            }
        );
        assert_eq!(err(0.0, axis(0.0, 3.2, 3), good).field(), "deviation/max");
        assert!(
            err(0.0, axis(0.0, 3.2, 3), good)
                .to_string()
                .contains("[0, π]")
        );
    }

    #[test]
    fn levels_are_checked_for_count_and_finiteness_with_their_index() {
        assert!(validate_levels(&[0.1, 0.2]).is_ok());
        assert!(validate_levels(&[]).is_ok());
        let e = validate_levels(&[0.1, 0.2, f64::NAN]).unwrap_err();
        assert_eq!(
            (e.field(), e.index(), e.pointer().as_str()),
            ("levels", Some(2), "/levels/2")
        );
        assert_eq!(e.to_string(), "levels/2: must be a finite number");
        let many = vec![0.5; MAX_LEVELS + 1];
        assert_eq!(
            validate_levels(&many),
            Err(ContourError::TooManyLevels {
                field: "levels",
                count: MAX_LEVELS + 1
            })
        );
    }

    #[test]
    fn default_levels_are_round_degrees_strictly_inside_the_value_range() {
        let full = iso_error_grid(
            40f64.to_radians(),
            &Axis::default_deviation(),
            &Axis::default_difference(40f64.to_radians()),
        )
        .unwrap();
        let (lo, hi) = full.value_range().unwrap();
        assert!(lo < 1e-12 && (hi - PI).abs() < 1e-12);
        let expected: Vec<f64> = (1..=8).map(|k| (20.0 * k as f64).to_radians()).collect();
        assert_eq!(default_levels(&full), expected);

        let grid = IsoErrorGrid {
            deviation: vec![0.0, 1.0],
            difference: vec![0.0, 1.0],
            values: vec![vec![0.0, 45f64.to_radians()], vec![0.1, 0.2]],
        };
        let expected: Vec<f64> = (1..=4).map(|k| (10.0 * k as f64).to_radians()).collect();
        assert_eq!(default_levels(&grid), expected);

        let grid = IsoErrorGrid {
            deviation: vec![0.0, 1.0],
            difference: vec![0.0, 1.0],
            values: vec![vec![1e-6, 2e-6], vec![3e-6, 1.5e-6]],
        };
        let levels = default_levels(&grid);
        assert!((3..=10).contains(&levels.len()), "{levels:?}");
        assert!(levels.iter().all(|l| *l > 1e-6 && *l < 3e-6));
        assert!(levels.windows(2).all(|w| w[0] < w[1]));

        let constant = IsoErrorGrid {
            deviation: vec![0.0, 1.0],
            difference: vec![0.0, 1.0],
            values: vec![vec![0.5; 2]; 2],
        };
        assert!(default_levels(&constant).is_empty());
    }

    // ---- marching squares ----

    fn field(x: &[f64], y: &[f64], f: impl Fn(f64, f64) -> f64) -> Vec<Vec<f64>> {
        y.iter()
            .map(|&yy| x.iter().map(|&xx| f(xx, yy)).collect())
            .collect()
    }

    fn max_spacing(v: &[f64]) -> f64 {
        v.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max)
    }

    /// Consecutive points (and the closing pair of a loop) lie in one cell.
    fn assert_joined(line: &ContourLine, h: f64) {
        let step = |a: &[f64; 2], b: &[f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
        for w in line.points.windows(2) {
            assert!(
                step(&w[0], &w[1]) <= h * 2f64.sqrt() + 1e-12,
                "jump in {line:?}"
            );
        }
        if line.closed {
            let (first, last) = (line.points.first().unwrap(), line.points.last().unwrap());
            assert!(step(first, last) <= h * 2f64.sqrt() + 1e-12);
        }
    }

    fn on_border(p: &[f64; 2], x: &[f64], y: &[f64]) -> bool {
        p[0] == x[0] || p[0] == *x.last().unwrap() || p[1] == y[0] || p[1] == *y.last().unwrap()
    }

    #[test]
    fn cone_contours_are_circles_closed_inside_the_grid_and_cut_by_its_border() {
        // Non-uniform spacing on both axes: denser towards the edges in x, towards 0 in y.
        let x: Vec<f64> = linspace(-1.0, 1.0, 57)
            .iter()
            .map(|t| (0.5 * PI * t).sin())
            .collect();
        let y: Vec<f64> = linspace(-1.0, 1.0, 45)
            .iter()
            .map(|t| t * t * t.signum() * 0.5 + 0.5 * t)
            .collect();
        let values = field(&x, &y, |a, b| a.hypot(b));
        let h = max_spacing(&x).max(max_spacing(&y));
        let levels = [0.3, 0.6, 0.9, 1.2];
        let lines = contour_lines(&x, &y, &values, &levels);
        for &r in &levels[..3] {
            let at: Vec<_> = lines.iter().filter(|l| l.level == r).collect();
            assert_eq!(at.len(), 1, "one loop at r={r}");
            let line = at[0];
            assert!(line.closed);
            assert_joined(line, h);
            for p in &line.points {
                assert!((p[0].hypot(p[1]) - r).abs() <= h * h / r, "r={r} {p:?}");
            }
            // It winds once around the centre.
            let turn: f64 = line
                .points
                .iter()
                .zip(line.points.iter().cycle().skip(1))
                .map(|(a, b)| {
                    let d = b[1].atan2(b[0]) - a[1].atan2(a[0]);
                    (d + PI).rem_euclid(TAU) - PI
                })
                .sum();
            assert!((turn.abs() - TAU).abs() < 1e-9, "winding {turn}");
        }
        // r = 1.2 leaves the square [−1, 1]²: four arcs, one per corner, ending on the border.
        let arcs: Vec<_> = lines.iter().filter(|l| l.level == 1.2).collect();
        assert_eq!(arcs.len(), 4);
        for arc in arcs {
            assert!(!arc.closed);
            assert_joined(arc, h);
            assert!(on_border(arc.points.first().unwrap(), &x, &y));
            assert!(on_border(arc.points.last().unwrap(), &x, &y));
            assert!(
                arc.points
                    .iter()
                    .all(|p| (p[0].hypot(p[1]) - 1.2).abs() <= h * h / 1.2)
            );
        }
        // Lines come out level by level in the order asked.
        let order: Vec<f64> = lines.iter().map(|l| l.level).collect();
        assert!(order.windows(2).all(|w| w[0] <= w[1]));
    }

    #[test]
    fn each_connected_component_is_one_polyline() {
        let x = linspace(-1.3, 1.3, 131);
        let y = linspace(-1.0, 1.0, 101);
        let values = field(&x, &y, |a, b| (a + 0.5).hypot(b).min((a - 0.5).hypot(b)));
        let lines = contour_lines(&x, &y, &values, &[0.2, 0.45, 0.6]);
        let count = |level: f64| {
            lines
                .iter()
                .filter(|l| l.level == level && l.closed)
                .count()
        };
        assert_eq!(lines.len(), 5);
        assert_eq!((count(0.2), count(0.45), count(0.6)), (2, 2, 1));
        let h = max_spacing(&x);
        lines.iter().for_each(|l| assert_joined(l, h));
    }

    #[test]
    fn a_saddle_cell_is_resolved_by_the_mean_of_its_corners() {
        let (x, y) = ([0.0, 1.0], [0.0, 1.0]);
        // Bottom-left and top-right high: mean 0.5.
        let values = vec![vec![1.0, 0.0], vec![0.0, 1.0]];
        // Level 0.5: the mean counts as above, so the high corners are joined and the low
        // corners (bottom-right, top-left) are cut off.
        let mut lines = contour_lines(&x, &y, &values, &[0.5]);
        let mut segments: Vec<Vec<[f64; 2]>> = lines.drain(..).map(|l| l.points).collect();
        segments
            .iter_mut()
            .for_each(|s| s.sort_by(|a, b| a.partial_cmp(b).unwrap()));
        segments.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert_eq!(
            segments,
            vec![vec![[0.0, 0.5], [0.5, 1.0]], vec![[0.5, 0.0], [1.0, 0.5]]]
        );
        // Level 0.6: the mean is below, the low corners are joined, the high ones cut off.
        let mut segments: Vec<Vec<[f64; 2]>> = contour_lines(&x, &y, &values, &[0.6])
            .into_iter()
            .map(|l| l.points)
            .collect();
        segments
            .iter_mut()
            .for_each(|s| s.sort_by(|a, b| a.partial_cmp(b).unwrap()));
        segments.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let close = |a: &[[f64; 2]], b: &[[f64; 2]]| {
            a.iter()
                .zip(b)
                .all(|(p, q)| (p[0] - q[0]).abs() < 1e-15 && (p[1] - q[1]).abs() < 1e-15)
        };
        assert_eq!(segments.len(), 2);
        assert!(
            close(&segments[0], &[[0.0, 0.4], [0.4, 0.0]]),
            "{segments:?}"
        );
        assert!(
            close(&segments[1], &[[0.6, 1.0], [1.0, 0.6]]),
            "{segments:?}"
        );
    }

    #[test]
    fn the_saddle_of_x_times_y_gives_two_lines_along_the_axes() {
        let x = linspace(-1.0, 1.0, 20);
        let y = linspace(-1.0, 1.0, 20);
        let values = field(&x, &y, |a, b| a * b);
        let lines = contour_lines(&x, &y, &values, &[0.0]);
        assert_eq!(lines.len(), 2);
        // The centre cell's mean is 0 ≥ 0, so the positive quadrants I and III are joined and
        // the lines cut off quadrants II and IV.
        let tol = 1e-15;
        let in_quadrant = |l: &ContourLine, sx: f64, sy: f64| {
            l.points
                .iter()
                .all(|p| p[0] * sx >= -tol && p[1] * sy >= -tol)
        };
        let ii = lines.iter().filter(|l| in_quadrant(l, -1.0, 1.0)).count();
        let iv = lines.iter().filter(|l| in_quadrant(l, 1.0, -1.0)).count();
        assert_eq!((ii, iv), (1, 1));
        for line in &lines {
            assert!(!line.closed);
            assert!(
                line.points
                    .iter()
                    .all(|p| p[0].abs() < tol || p[1].abs() < tol)
            );
            assert!(on_border(line.points.first().unwrap(), &x, &y));
            assert!(on_border(line.points.last().unwrap(), &x, &y));
        }
    }

    #[test]
    fn a_level_outside_the_values_or_not_finite_gives_no_line() {
        let x = linspace(-1.0, 1.0, 11);
        let values = field(&x, &x, |a, b| a.hypot(b));
        assert!(contour_lines(&x, &x, &values, &[5.0, -1.0, f64::NAN, f64::INFINITY]).is_empty());
        // Reached only at the four corner vertices: no line of positive length.
        assert!(contour_lines(&x, &x, &values, &[2f64.sqrt()]).is_empty());
        assert!(contour_lines(&x, &x, &values, &[]).is_empty());
        assert!(contour_lines(&[], &[], &[], &[0.5]).is_empty());
        assert!(contour_lines(&[0.0], &[0.0], &[vec![1.0]], &[0.5]).is_empty());
    }

    #[test]
    fn non_finite_values_and_ragged_rows_break_lines_but_never_panic() {
        let x = linspace(-1.0, 1.0, 41);
        let mut values = field(&x, &x, |a, b| a.hypot(b));
        // A hole on the circle r = 0.5 (at x = 0.5, y = 0).
        values[20][30] = f64::NAN;
        let lines = contour_lines(&x, &x, &values, &[0.5]);
        assert_eq!(lines.len(), 1);
        assert!(!lines[0].closed);
        assert_joined(&lines[0], max_spacing(&x));
        values[5].truncate(7);
        values[33].clear();
        let lines = contour_lines(&x, &x[..30], &values, &[0.3, 0.5, 0.9]);
        assert!(!lines.is_empty());
        assert!(
            lines
                .iter()
                .flat_map(|l| &l.points)
                .all(|p| p[0].is_finite() && p[1].is_finite())
        );
    }

    #[test]
    fn huynh_fig_2a_contours_below_theta0_close_through_zero_deviation_and_above_cross_it() {
        // θ0 = 40°: contours below θ0 are loops (cut in half by δ = 0 here, both ends on it),
        // those above are open, running from δ = 0 to δ = 180° (Huynh §5.1).
        let theta0 = 40f64.to_radians();
        let grid = iso_error_grid(
            theta0,
            &axis(0.0, 180f64.to_radians(), 181),
            &axis((-40f64).to_radians(), 140f64.to_radians(), 181),
        )
        .unwrap();
        let h = max_spacing(&grid.deviation).max(max_spacing(&grid.difference));
        for deg in [10.0f64, 20.0, 30.0, 60.0, 80.0] {
            let level = deg.to_radians();
            let lines = grid.contour_lines(&[level]);
            assert_eq!(lines.len(), 1, "{deg}°");
            let line = &lines[0];
            assert_joined(line, h);
            let (first, last) = (line.points[0], *line.points.last().unwrap());
            let mut ends = [first[0], last[0]];
            ends.sort_by(f64::total_cmp);
            if deg < 40.0 {
                assert_eq!(ends, [0.0, 0.0], "{deg}°");
                // Through δ = 0 the error is |Δ|: the loop crosses it at Δ = ±level.
                let mut ys = [first[1], last[1]];
                ys.sort_by(f64::total_cmp);
                assert!((ys[0] + level).abs() < 1e-12 && (ys[1] - level).abs() < 1e-12);
            } else {
                assert_eq!(ends, [0.0, PI], "{deg}°");
            }
            // Every point is on the level to interpolation accuracy.
            for p in &line.points {
                assert!((iso_error(theta0, p[0], p[1]) - level).abs() < h * h);
            }
        }
    }
}

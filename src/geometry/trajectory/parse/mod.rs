//! TUM, KITTI and EuRoC trajectory text as evo reads it (evo `tools/file_interface.py`:
//! `read_tum_trajectory_file`, `read_kitti_poses_file`, `read_euroc_csv_trajectory`), with
//! errors that name the line and column.
//!
//! ```text
//! TUM     timestamp tx ty tz qx qy qz qw          8 numbers, quaternion scalar last
//! KITTI   r11 r12 r13 tx r21 r22 r23 ty r31 r32 r33 tz   12 numbers, [R | t] row-major, no stamps
//! EuRoC   timestamp[ns], px, py, pz, qw, qx, qy, qz, …   ≥ 8 comma-separated, scalar first;
//!         stamp / 1e9 → seconds; further columns ignored
//! ```
//!
//! What evo does and what is kept:
//!
//! - A line starting with `#` is a comment (evo: `line.startswith("#")`); here also after
//!   leading white space. A UTF-8 byte-order mark is skipped (evo: `has_utf8_bom`).
//! - Blank lines are skipped (evo's csv reader turns them into empty rows that then fail
//!   numpy's array conversion).
//! - TUM and KITTI split on single spaces in evo (two spaces or a trailing space is an error
//!   there); any run of ASCII white space separates fields here. EuRoC fields are trimmed
//!   (Python's `float` strips white space too).
//! - Numbers are parsed as f64 (correctly rounded, like Python's `float`); NaN and infinities,
//!   which `float` accepts, are errors here. EuRoC's nanoseconds are parsed as f64 and divided
//!   by 1e9 exactly as evo does (`np.divide(mat[:, 0], 1e9)`), so the same stamps come out.
//! - Quaternions are normalised (evo's `quaternion_matrix` normalises too); the zero quaternion,
//!   which evo silently turns into the identity, is an error.
//! - A KITTI rotation block must be a rotation within the service's matrix tolerance (max |RᵀR −
//!   I| ≤ 1e-6, det > 0; evo's `is_so3` uses the same 1e-6 and rejects the pose when it takes an
//!   angle); its quaternion is taken by Shepperd's method as scipy's `from_matrix` does, evo
//!   does not orthonormalise. With [`ParseOptions::orthonormalize`] each block is projected onto
//!   the nearest proper rotation instead [Kanatani94 Thm 1] (KITTI files write rotations to a
//!   few digits; the KITTI segments need rotations).
//!
//! The text is read in one pass (see [`parse_trajectory_with`]): a line that the fast reading
//! does not take whole is read again by the rules above, so both give the same poses, bit for
//! bit, and the same errors (checked against the line-by-line reading in the tests).
//! - Stamps that decrease are an error (evo loads them, flags them in `check()`, and its
//!   association then falls back to a linear search); equal stamps are accepted.

use super::Trajectory;
use crate::geometry::rotation::{DEFAULT_MATRIX_TOLERANCE, RotationError, UnitQuat};
use nalgebra::{Matrix3, Vector3};
use std::fmt;

/// Longest stretch of an offending field quoted in an error message.
const QUOTE_MAX_CHARS: usize = 40;

/// A trajectory text format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrajectoryFormat {
    /// `timestamp tx ty tz qx qy qz qw`.
    Tum,
    /// 12 numbers a line, [R | t] row-major, no stamps.
    Kitti,
    /// `timestamp [ns], px, py, pz, qw, qx, qy, qz, …`.
    Euroc,
}

impl TrajectoryFormat {
    /// Every format, in the documentation's order.
    pub const ALL: [Self; 3] = [
        TrajectoryFormat::Tum,
        TrajectoryFormat::Kitti,
        TrajectoryFormat::Euroc,
    ];

    /// `"tum"`, `"kitti"` or `"euroc"`.
    pub const fn name(self) -> &'static str {
        match self {
            TrajectoryFormat::Tum => "tum",
            TrajectoryFormat::Kitti => "kitti",
            TrajectoryFormat::Euroc => "euroc",
        }
    }

    /// The format of a name (`"tum"`, `"kitti"`, `"euroc"`).
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.name() == name)
    }
}

/// What is wrong at a [`ParseError`]'s position.
#[derive(Debug, Clone, PartialEq)]
pub enum ParseErrorKind {
    /// The text has no data line (only comments and blank lines).
    NoPoses,
    /// A data line has the wrong number of fields.
    ColumnCount {
        /// Fields needed.
        expected: usize,
        /// Whether more are allowed (EuRoC).
        at_least: bool,
        /// Fields found.
        found: usize,
    },
    /// A field is not a number.
    NotANumber {
        /// The field (at most 40 characters of it).
        text: String,
    },
    /// A field is NaN or infinite.
    NonFinite {
        /// The field.
        text: String,
    },
    /// The quaternion is zero.
    ZeroQuaternion,
    /// A KITTI rotation block is not orthonormal within the tolerance.
    NotARotation {
        /// max |RᵀR − I|.
        deviation: f64,
        /// The tolerance (1e-6).
        tolerance: f64,
    },
    /// A KITTI rotation block is a reflection (det ≤ 0).
    ImproperRotation {
        /// Its determinant.
        determinant: f64,
    },
    /// A timestamp is smaller than the one on the previous data line.
    DecreasingTimestamp {
        /// The stamp (seconds).
        value: f64,
        /// The previous stamp (seconds).
        previous: f64,
    },
    /// Format detection: the first data line has neither 8 (TUM) nor 12 (KITTI) fields.
    UnknownFormat {
        /// Fields found.
        columns: usize,
    },
}

/// A trajectory text that cannot be read: where (1-based line and column; the column is the
/// field number, absent when the error is about the whole line or block) and what.
#[derive(Debug, Clone, PartialEq)]
pub struct ParseError {
    /// 1-based line number in the text (comments and blank lines counted); `None` for
    /// [`ParseErrorKind::NoPoses`].
    pub line: Option<usize>,
    /// 1-based field number on the line, when the error is about one field (or the first
    /// field of the quaternion).
    pub column: Option<usize>,
    /// What is wrong.
    pub kind: ParseErrorKind,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.line, self.column) {
            (Some(line), Some(column)) => write!(f, "line {line}, column {column}: ")?,
            (Some(line), None) => write!(f, "line {line}: ")?,
            _ => {}
        }
        match &self.kind {
            ParseErrorKind::NoPoses => {
                write!(f, "no poses: the text has only comments and blank lines")
            }
            ParseErrorKind::ColumnCount {
                expected,
                at_least,
                found,
            } => write!(
                f,
                "expected {}{expected} numbers, found {found}",
                if *at_least { "at least " } else { "" }
            ),
            ParseErrorKind::NotANumber { text } => write!(f, "not a number: {text:?}"),
            ParseErrorKind::NonFinite { text } => write!(f, "not a finite number: {text:?}"),
            ParseErrorKind::ZeroQuaternion => write!(f, "the quaternion is zero"),
            ParseErrorKind::NotARotation {
                deviation,
                tolerance,
            } => write!(
                f,
                "the rotation block is not a rotation: max |RᵀR − I| = {deviation:e} exceeds \
                 {tolerance:e}"
            ),
            ParseErrorKind::ImproperRotation { determinant } => write!(
                f,
                "the rotation block is a reflection (det = {determinant})"
            ),
            ParseErrorKind::DecreasingTimestamp { value, previous } => write!(
                f,
                "timestamp {value} is smaller than the previous one ({previous}): timestamps \
                 must not decrease"
            ),
            ParseErrorKind::UnknownFormat { columns } => write!(
                f,
                "cannot tell the format: the first data line has {columns} fields (8: tum, \
                 12: kitti; name the format, or a .csv file name for euroc)"
            ),
        }
    }
}

impl std::error::Error for ParseError {}

fn quote(field: &str) -> String {
    field.chars().take(QUOTE_MAX_CHARS).collect()
}

/// The data lines of a text: (1-based line number, line), skipping a byte-order mark, blank
/// lines and `#` comments.
fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    text.lines().enumerate().filter_map(|(i, line)| {
        let trimmed = line.trim_start();
        (!trimmed.is_empty() && !trimmed.starts_with('#')).then_some((i + 1, line))
    })
}

/// The format of a trajectory text: `explicit` if given, else `.csv` in `file_name` → EuRoC,
/// else by the number of white-space separated fields of the first data line (8 → TUM,
/// 12 → KITTI).
///
/// # Errors
///
/// [`ParseErrorKind::NoPoses`], [`ParseErrorKind::UnknownFormat`] (at the first data line).
pub fn detect_format(
    explicit: Option<TrajectoryFormat>,
    file_name: Option<&str>,
    text: &str,
) -> Result<TrajectoryFormat, ParseError> {
    if let Some(format) = explicit {
        return Ok(format);
    }
    if let Some(name) = file_name
        && name.to_ascii_lowercase().ends_with(".csv")
    {
        return Ok(TrajectoryFormat::Euroc);
    }
    let Some((line, first)) = data_lines(text).next() else {
        return Err(ParseError {
            line: None,
            column: None,
            kind: ParseErrorKind::NoPoses,
        });
    };
    match first.split_ascii_whitespace().count() {
        8 => Ok(TrajectoryFormat::Tum),
        12 => Ok(TrajectoryFormat::Kitti),
        columns => Err(ParseError {
            line: Some(line),
            column: None,
            kind: ParseErrorKind::UnknownFormat { columns },
        }),
    }
}

/// Options of [`parse_trajectory_with`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ParseOptions {
    /// KITTI: project each 3 × 3 block onto the nearest proper rotation [Kanatani94 Thm 1, eq 13]
    /// instead of requiring it to be a rotation within the tolerance (the contract's
    /// `"orthonormalize": true`; the KITTI segments want it, since KITTI files write rotations
    /// to a few digits). TUM and EuRoC quaternions are normalised either way.
    pub orthonormalize: bool,
}

/// Reads a trajectory text in `format`, KITTI blocks checked as rotations
/// ([`parse_trajectory_with`] with the default [`ParseOptions`]).
///
/// # Errors
///
/// A [`ParseError`] for the first bad line, in text order: wrong field count, a field that is
/// not a finite number, a zero quaternion, a KITTI block that is not a rotation, a decreasing
/// stamp; [`ParseErrorKind::NoPoses`] for a text without data lines.
pub fn parse_trajectory(text: &str, format: TrajectoryFormat) -> Result<Trajectory, ParseError> {
    parse_trajectory_with(text, format, &ParseOptions::default())
}

/// Reads a trajectory text in `format` with `options`, in one pass over the text.
///
/// Each line is read once: fields are parsed where they stand by a correctly rounded float
/// parser that reports how many bytes it took ([`fast_float2::parse_partial`], bit-identical to
/// `str::parse::<f64>`), the separators are skipped between them, and a comment is skipped to
/// its end by `memchr`. A line with anything else (a bad or non-finite field, a wrong field
/// count, a separator other than space, tab or comma, non-ASCII white space) is read again by
/// the line-by-line rules of the module documentation, which give the error, so the errors and
/// what is accepted are those of evo's readers as described above.
///
/// # Errors
///
/// As [`parse_trajectory`]; with `orthonormalize` a KITTI block is never a
/// [`ParseErrorKind::NotARotation`] or [`ParseErrorKind::ImproperRotation`].
pub fn parse_trajectory_with(
    text: &str,
    format: TrajectoryFormat,
    options: &ParseOptions,
) -> Result<Trajectory, ParseError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let bytes = text.as_bytes();
    let mut poses = Poses::with_capacity(text.len() / BYTES_PER_POSE_GUESS, format);
    let mut values = [0.0; KITTI_FIELDS];
    let (mut pos, mut line) = (0usize, 0usize);
    while pos < bytes.len() {
        line += 1;
        match scan_line(bytes, pos, format, &mut values) {
            Scan::Skip(next) => pos = next,
            Scan::Data(next) => {
                pos = next;
                poses.push(line, &values, format, options)?;
            }
            Scan::Unusual => {
                let end = memchr::memchr(b'\n', bytes.get(pos..).unwrap_or_default())
                    .map_or(bytes.len(), |k| pos + k);
                // `str::lines`: a "\r" is part of the line ending only before "\n".
                let content = text.get(pos..end).unwrap_or_default();
                let content = match bytes.get(end) {
                    Some(b'\n') => content.strip_suffix('\r').unwrap_or(content),
                    _ => content,
                };
                pos = end + 1;
                if line_fields(line, content, format, &mut values)? {
                    poses.push(line, &values, format, options)?;
                }
            }
        }
    }
    poses.finish(format)
}

/// The 1-based line of the text on which pose `index` (0-based, in text order) stands, for
/// errors about a pose that the parse accepted (e.g. an estimate stamp that does not increase);
/// `None` when the text has at most `index` data lines.
pub fn pose_line(text: &str, index: usize) -> Option<usize> {
    data_lines(text).nth(index).map(|(line, _)| line)
}

/// Fields of a KITTI line, the most of any format.
const KITTI_FIELDS: usize = 12;

/// Fields read from a TUM or EuRoC line.
const TUM_FIELDS: usize = 8;

/// Bytes of text per pose assumed when reserving the pose vectors (a TUM line of fr2/desk has
/// 68, a KITTI line with 6 digits about 160): the vectors take about as many bytes as the text,
/// and grow as usual when the lines are shorter.
const BYTES_PER_POSE_GUESS: usize = 64;

/// What [`scan_line`] found at the start of a line.
enum Scan {
    /// A blank or comment line; the next line starts at the index.
    Skip(usize),
    /// A data line whose fields are in the values; the next line starts at the index.
    Data(usize),
    /// Anything else: read the line again by the line-by-line rules.
    Unusual,
}

/// Spaces and tabs from `i` on: the index of the first other byte.
#[inline]
fn skip_blanks(bytes: &[u8], mut i: usize) -> usize {
    while let Some(b' ' | b'\t') = bytes.get(i) {
        i += 1;
    }
    i
}

/// The start of the next line if a line ends at `i` ("\n", "\r\n" or the end of the text).
#[inline]
fn line_end(bytes: &[u8], i: usize) -> Option<usize> {
    match (bytes.get(i), bytes.get(i + 1)) {
        (None, _) => Some(i),
        (Some(b'\n'), _) => Some(i + 1),
        (Some(b'\r'), Some(b'\n')) => Some(i + 2),
        _ => None,
    }
}

/// The fast reading of the line that starts at `pos`: blank and `#` lines, and data lines of
/// exactly the format's fields (TUM, KITTI: separated by spaces and tabs; EuRoC: by commas with
/// spaces or tabs around them, and anything after the eighth field up to the line's end).
#[inline]
fn scan_line(bytes: &[u8], pos: usize, format: TrajectoryFormat, values: &mut [f64]) -> Scan {
    let mut i = skip_blanks(bytes, pos);
    if let Some(next) = line_end(bytes, i) {
        return Scan::Skip(next);
    }
    if bytes.get(i) == Some(&b'#') {
        let rest = bytes.get(i..).unwrap_or_default();
        return Scan::Skip(memchr::memchr(b'\n', rest).map_or(bytes.len(), |k| i + k + 1));
    }
    let (fields, comma) = match format {
        TrajectoryFormat::Tum => (TUM_FIELDS, false),
        TrajectoryFormat::Kitti => (KITTI_FIELDS, false),
        TrajectoryFormat::Euroc => (TUM_FIELDS, true),
    };
    for (k, slot) in values.iter_mut().take(fields).enumerate() {
        let Ok((value, used)) =
            fast_float2::parse_partial::<f64, _>(bytes.get(i..).unwrap_or_default())
        else {
            return Scan::Unusual;
        };
        if !value.is_finite() {
            return Scan::Unusual;
        }
        *slot = value;
        let after = i + used;
        i = skip_blanks(bytes, after);
        if k + 1 == fields {
            break;
        }
        if comma {
            if bytes.get(i) != Some(&b',') {
                return Scan::Unusual;
            }
            i = skip_blanks(bytes, i + 1);
        } else if i == after {
            // No blank after the field: a line end (too few fields) or another separator.
            return Scan::Unusual;
        }
    }
    if let Some(next) = line_end(bytes, i) {
        return Scan::Data(next);
    }
    if comma && bytes.get(i) == Some(&b',') {
        // [evo file_interface.py read_euroc_csv_trajectory]: further columns are ignored.
        let rest = bytes.get(i..).unwrap_or_default();
        return Scan::Data(memchr::memchr(b'\n', rest).map_or(bytes.len(), |k| i + k + 1));
    }
    Scan::Unusual
}

/// The fields of one line by the line-by-line rules (module documentation) into `values`:
/// `Ok(false)` for a blank or comment line.
fn line_fields(
    line: usize,
    content: &str,
    format: TrajectoryFormat,
    values: &mut [f64; KITTI_FIELDS],
) -> Result<bool, ParseError> {
    let trimmed = content.trim_start();
    if trimmed.is_empty() || trimmed.starts_with('#') {
        return Ok(false);
    }
    let read: &[f64] = match format {
        TrajectoryFormat::Tum => {
            &numbers::<TUM_FIELDS>(line, content.split_ascii_whitespace(), false)?
        }
        TrajectoryFormat::Euroc => {
            &numbers::<TUM_FIELDS>(line, content.split(',').map(str::trim), true)?
        }
        TrajectoryFormat::Kitti => {
            &numbers::<KITTI_FIELDS>(line, content.split_ascii_whitespace(), false)?
        }
    };
    for (slot, v) in values.iter_mut().zip(read) {
        *slot = *v;
    }
    Ok(true)
}

/// The poses read so far.
struct Poses {
    timestamps: Vec<f64>,
    positions: Vec<Vector3<f64>>,
    orientations: Vec<UnitQuat>,
    /// The last stamp (seconds).
    previous: f64,
}

impl Poses {
    fn with_capacity(poses: usize, format: TrajectoryFormat) -> Self {
        let stamps = if format == TrajectoryFormat::Kitti {
            0
        } else {
            poses
        };
        Self {
            timestamps: Vec::with_capacity(stamps),
            positions: Vec::with_capacity(poses),
            orientations: Vec::with_capacity(poses),
            previous: f64::NEG_INFINITY,
        }
    }

    /// The pose of one data line's fields: quaternion or rotation block checked, stamps
    /// non-decreasing.
    fn push(
        &mut self,
        line: usize,
        values: &[f64; KITTI_FIELDS],
        format: TrajectoryFormat,
        options: &ParseOptions,
    ) -> Result<(), ParseError> {
        let (stamp, position, orientation) = match format {
            TrajectoryFormat::Tum => {
                let [t, x, y, z, qx, qy, qz, qw, ..] = *values;
                (
                    Some(t),
                    Vector3::new(x, y, z),
                    quaternion(line, 5, [qw, qx, qy, qz])?,
                )
            }
            TrajectoryFormat::Euroc => {
                let [t, x, y, z, qw, qx, qy, qz, ..] = *values;
                // [evo file_interface.py read_euroc_csv_trajectory]: np.divide(stamps, 1e9).
                (
                    Some(t / 1e9),
                    Vector3::new(x, y, z),
                    quaternion(line, 5, [qw, qx, qy, qz])?,
                )
            }
            TrajectoryFormat::Kitti => {
                let [r11, r12, r13, tx, r21, r22, r23, ty, r31, r32, r33, tz] = *values;
                let m = Matrix3::new(r11, r12, r13, r21, r22, r23, r31, r32, r33);
                let q = if options.orthonormalize {
                    projected_rotation(line, &m)?
                } else {
                    rotation(line, &m)?
                };
                (None, Vector3::new(tx, ty, tz), q)
            }
        };
        if let Some(t) = stamp {
            if t < self.previous {
                return Err(ParseError {
                    line: Some(line),
                    column: Some(1),
                    kind: ParseErrorKind::DecreasingTimestamp {
                        value: t,
                        previous: self.previous,
                    },
                });
            }
            self.previous = t;
            self.timestamps.push(t);
        }
        self.positions.push(position);
        self.orientations.push(orientation);
        Ok(())
    }

    fn finish(self, format: TrajectoryFormat) -> Result<Trajectory, ParseError> {
        if self.positions.is_empty() {
            return Err(ParseError {
                line: None,
                column: None,
                kind: ParseErrorKind::NoPoses,
            });
        }
        // Every field was checked finite and the stamps non-decreasing: the invariants of
        // `Trajectory::new` hold.
        Ok(Trajectory {
            timestamps: (format != TrajectoryFormat::Kitti).then_some(self.timestamps),
            positions: self.positions,
            orientations: self.orientations,
        })
    }
}

/// The first N fields of a line as finite numbers; exactly N unless `at_least`.
fn numbers<'a, const N: usize>(
    line: usize,
    fields: impl Iterator<Item = &'a str>,
    at_least: bool,
) -> Result<[f64; N], ParseError> {
    let mut out = [0.0; N];
    let mut found = 0usize;
    let mut pending: Option<ParseError> = None;
    for (k, field) in fields.enumerate() {
        found = k + 1;
        let Some(slot) = out.get_mut(k) else {
            if at_least {
                break;
            }
            continue;
        };
        if pending.is_some() {
            continue;
        }
        match field.parse::<f64>() {
            Ok(v) if v.is_finite() => *slot = v,
            Ok(_) => {
                pending = Some(ParseError {
                    line: Some(line),
                    column: Some(k + 1),
                    kind: ParseErrorKind::NonFinite { text: quote(field) },
                })
            }
            Err(_) => {
                pending = Some(ParseError {
                    line: Some(line),
                    column: Some(k + 1),
                    kind: ParseErrorKind::NotANumber { text: quote(field) },
                })
            }
        }
    }
    // A wrong field count is reported before a bad field: the line is not of this format.
    if found < N || (found > N && !at_least) {
        return Err(ParseError {
            line: Some(line),
            column: None,
            kind: ParseErrorKind::ColumnCount {
                expected: N,
                at_least,
                found,
            },
        });
    }
    match pending {
        Some(e) => Err(e),
        None => Ok(out),
    }
}

/// A unit quaternion from `[w, x, y, z]` whose first field is column `column`.
fn quaternion(line: usize, column: usize, wxyz: [f64; 4]) -> Result<UnitQuat, ParseError> {
    UnitQuat::from_wxyz(wxyz).map_err(|_| ParseError {
        line: Some(line),
        column: Some(column),
        kind: ParseErrorKind::ZeroQuaternion,
    })
}

/// A KITTI rotation block, checked with the service's matrix tolerance.
fn rotation(line: usize, m: &Matrix3<f64>) -> Result<UnitQuat, ParseError> {
    UnitQuat::from_matrix_checked(m, DEFAULT_MATRIX_TOLERANCE).map_err(|e| ParseError {
        line: Some(line),
        column: None,
        kind: match e {
            RotationError::Improper { determinant } => {
                ParseErrorKind::ImproperRotation { determinant }
            }
            RotationError::NotOrthonormal {
                deviation,
                tolerance,
            } => ParseErrorKind::NotARotation {
                deviation,
                tolerance,
            },
            // Non-finite entries were rejected field by field; the tolerance is a constant.
            _ => ParseErrorKind::NotARotation {
                deviation: f64::NAN,
                tolerance: DEFAULT_MATRIX_TOLERANCE,
            },
        },
    })
}

/// A KITTI rotation block projected onto the nearest proper rotation [Kanatani94 Thm 1, eq 13]
/// (`geometry::fit::nearest_rotation`; a block that already is one to round-off is kept).
fn projected_rotation(line: usize, m: &Matrix3<f64>) -> Result<UnitQuat, ParseError> {
    // Only a non-finite entry fails, and the entries were checked finite field by field.
    UnitQuat::from_matrix_orthonormalized(m).map_err(|_| ParseError {
        line: Some(line),
        column: None,
        kind: ParseErrorKind::NotARotation {
            deviation: f64::NAN,
            tolerance: DEFAULT_MATRIX_TOLERANCE,
        },
    })
}

#[cfg(test)]
mod tests;

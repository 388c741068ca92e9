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
//!   does not orthonormalise.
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

/// Reads a trajectory text in `format`.
///
/// # Errors
///
/// A [`ParseError`] for the first bad line, in text order: wrong field count, a field that is
/// not a finite number, a zero quaternion, a KITTI block that is not a rotation, a decreasing
/// stamp; [`ParseErrorKind::NoPoses`] for a text without data lines.
pub fn parse_trajectory(text: &str, format: TrajectoryFormat) -> Result<Trajectory, ParseError> {
    let mut timestamps = Vec::new();
    let mut positions = Vec::new();
    let mut orientations = Vec::new();
    let mut previous = f64::NEG_INFINITY;
    for (line, content) in data_lines(text) {
        let (stamp, position, orientation) = match format {
            TrajectoryFormat::Tum => {
                let v: [f64; 8] = numbers(line, content.split_ascii_whitespace(), false)?;
                let [t, x, y, z, qx, qy, qz, qw] = v;
                (
                    Some(t),
                    Vector3::new(x, y, z),
                    quaternion(line, 5, [qw, qx, qy, qz])?,
                )
            }
            TrajectoryFormat::Euroc => {
                let v: [f64; 8] = numbers(line, content.split(',').map(str::trim), true)?;
                let [t, x, y, z, qw, qx, qy, qz] = v;
                // [evo file_interface.py read_euroc_csv_trajectory]: np.divide(stamps, 1e9).
                (
                    Some(t / 1e9),
                    Vector3::new(x, y, z),
                    quaternion(line, 5, [qw, qx, qy, qz])?,
                )
            }
            TrajectoryFormat::Kitti => {
                let v: [f64; 12] = numbers(line, content.split_ascii_whitespace(), false)?;
                let [r11, r12, r13, tx, r21, r22, r23, ty, r31, r32, r33, tz] = v;
                let m = Matrix3::new(r11, r12, r13, r21, r22, r23, r31, r32, r33);
                (None, Vector3::new(tx, ty, tz), rotation(line, &m)?)
            }
        };
        if let Some(t) = stamp {
            if t < previous {
                return Err(ParseError {
                    line: Some(line),
                    column: Some(1),
                    kind: ParseErrorKind::DecreasingTimestamp { value: t, previous },
                });
            }
            previous = t;
            timestamps.push(t);
        }
        positions.push(position);
        orientations.push(orientation);
    }
    if positions.is_empty() {
        return Err(ParseError {
            line: None,
            column: None,
            kind: ParseErrorKind::NoPoses,
        });
    }
    // Every field was checked finite and the stamps non-decreasing above: the invariants of
    // `Trajectory::new` hold.
    Ok(Trajectory {
        timestamps: (format != TrajectoryFormat::Kitti).then_some(timestamps),
        positions,
        orientations,
    })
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

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str, format: TrajectoryFormat) -> ParseError {
        parse_trajectory(text, format).unwrap_err()
    }

    #[test]
    fn tum_lines_parse_with_comments_blank_lines_and_any_white_space() {
        let text = "\u{feff}# timestamp tx ty tz qx qy qz qw\n\n1.0 1 2 3 0 0 0 1\n  # indented\n\
                    2.5\t4  5 6  0 0 1 0\r\n";
        let t = parse_trajectory(text, TrajectoryFormat::Tum).unwrap();
        assert_eq!(t.timestamps(), Some(&[1.0, 2.5][..]));
        assert_eq!(t.positions()[1], Vector3::new(4.0, 5.0, 6.0));
        // Scalar last in TUM: (0, 0, 1, 0) is w = 0, z = 1.
        assert_eq!(t.orientations()[1].wxyz(), [0.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn euroc_is_scalar_first_in_nanoseconds_and_ignores_further_columns() {
        let text = "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z [],v\n\
                    1403636579758555392, 4.68, -1.78, 0.78, 0, 1, 0, 0, whatever, 7\n";
        let t = parse_trajectory(text, TrajectoryFormat::Euroc).unwrap();
        assert_eq!(t.timestamps(), Some(&[1403636579758555392.0 / 1e9][..]));
        assert_eq!(t.orientations()[0].wxyz(), [0.0, 1.0, 0.0, 0.0]);
    }

    #[test]
    fn kitti_blocks_are_rotations_and_have_no_stamps() {
        let text = "0 -1 0 1  1 0 0 2  0 0 1 3\n";
        let t = parse_trajectory(text, TrajectoryFormat::Kitti).unwrap();
        assert_eq!(t.timestamps(), None);
        assert_eq!(t.positions()[0], Vector3::new(1.0, 2.0, 3.0));
        let q = t.orientations()[0];
        assert!((q.angle() - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }

    #[test]
    fn a_short_line_names_its_line_and_the_counts() {
        let e = err(
            "# c\n1 2 3 4 5 6 7 8\n\n1 2 3 4 5 6 7\n",
            TrajectoryFormat::Tum,
        );
        assert_eq!(e.line, Some(4));
        assert_eq!(e.column, None);
        assert_eq!(
            e.kind,
            ParseErrorKind::ColumnCount {
                expected: 8,
                at_least: false,
                found: 7
            }
        );
        assert_eq!(e.to_string(), "line 4: expected 8 numbers, found 7");
        let e = err("1,2,3\n", TrajectoryFormat::Euroc);
        assert_eq!(
            e.to_string(),
            "line 1: expected at least 8 numbers, found 3"
        );
    }

    #[test]
    fn a_bad_field_names_its_line_and_column() {
        let e = err(
            "1 2 3 4 5 6 7 8\n\n1 abc 3 4 0 0 0 1\n",
            TrajectoryFormat::Tum,
        );
        assert_eq!((e.line, e.column), (Some(3), Some(2)));
        assert_eq!(e.to_string(), "line 3, column 2: not a number: \"abc\"");
        let e = err("1 2 3 4 5 6 7 nan\n", TrajectoryFormat::Tum);
        assert_eq!((e.line, e.column), (Some(1), Some(8)));
        assert_eq!(
            e.kind,
            ParseErrorKind::NonFinite {
                text: "nan".to_owned()
            }
        );
        let e = err("1,2,3,inf,1,0,0,0\n", TrajectoryFormat::Euroc);
        assert_eq!((e.line, e.column), (Some(1), Some(4)));
    }

    #[test]
    fn a_zero_quaternion_is_an_error_at_its_first_column() {
        let e = err("1 2 3 4 0 0 0 0\n", TrajectoryFormat::Tum);
        assert_eq!((e.line, e.column), (Some(1), Some(5)));
        assert_eq!(e.kind, ParseErrorKind::ZeroQuaternion);
    }

    #[test]
    fn kitti_blocks_that_are_not_rotations_are_errors() {
        let e = err("1 0 0 0 0 1 0 0 0 0 1.01 0\n", TrajectoryFormat::Kitti);
        assert_eq!(e.line, Some(1));
        assert!(
            matches!(e.kind, ParseErrorKind::NotARotation { deviation, .. }
            if (deviation - 0.0201).abs() < 1e-12)
        );
        let e = err(
            "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 -1 0\n",
            TrajectoryFormat::Kitti,
        );
        assert_eq!(e.line, Some(2));
        assert_eq!(
            e.kind,
            ParseErrorKind::ImproperRotation { determinant: -1.0 }
        );
    }

    #[test]
    fn decreasing_stamps_are_errors_and_equal_ones_are_not() {
        let ok = "1 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n";
        assert!(parse_trajectory(ok, TrajectoryFormat::Tum).is_ok());
        let e = err("2 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n", TrajectoryFormat::Tum);
        assert_eq!((e.line, e.column), (Some(2), Some(1)));
        assert_eq!(
            e.kind,
            ParseErrorKind::DecreasingTimestamp {
                value: 1.0,
                previous: 2.0
            }
        );
    }

    #[test]
    fn a_text_without_data_lines_has_no_poses() {
        let e = err("# only\n\n   \n", TrajectoryFormat::Kitti);
        assert_eq!(e.line, None);
        assert_eq!(e.kind, ParseErrorKind::NoPoses);
    }

    #[test]
    fn the_format_comes_from_the_name_the_file_name_or_the_first_data_line() {
        let tum = "# x\n1 2 3 4 5 6 7 8\n";
        let kitti = "1 0 0 0 0 1 0 0 0 0 1 0\n";
        assert_eq!(
            detect_format(Some(TrajectoryFormat::Kitti), Some("a.csv"), tum),
            Ok(TrajectoryFormat::Kitti)
        );
        assert_eq!(
            detect_format(None, Some("data.CSV"), tum),
            Ok(TrajectoryFormat::Euroc)
        );
        assert_eq!(
            detect_format(None, Some("gt.txt"), tum),
            Ok(TrajectoryFormat::Tum)
        );
        assert_eq!(
            detect_format(None, None, kitti),
            Ok(TrajectoryFormat::Kitti)
        );
        let e = detect_format(None, None, "\n1 2 3\n").unwrap_err();
        assert_eq!(e.line, Some(2));
        assert_eq!(e.kind, ParseErrorKind::UnknownFormat { columns: 3 });
        assert_eq!(
            TrajectoryFormat::parse("euroc"),
            Some(TrajectoryFormat::Euroc)
        );
        assert_eq!(TrajectoryFormat::parse("TUM"), None);
    }
}

//! Tests of the trajectory text parser: evo's rules, errors at their line and column, and the
//! one-pass reading against the line-by-line rules.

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

// ---------------------------------------------------------------------------------------------
// The one-pass reading against the line-by-line rules, and the float parser against std

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;
use std::time::Instant;

/// The parse as it was before the one-pass reading: `str::lines`, then each line by the
/// line-by-line rules (`line_fields`, whose fields `str::parse` reads).
fn line_by_line(
    text: &str,
    format: TrajectoryFormat,
    options: &ParseOptions,
) -> Result<Trajectory, ParseError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut poses = Poses::with_capacity(0, format);
    let mut values = [0.0; KITTI_FIELDS];
    for (i, content) in text.lines().enumerate() {
        if line_fields(i + 1, content, format, &mut values)? {
            poses.push(i + 1, &values, format, options)?;
        }
    }
    poses.finish(format)
}

/// Every stamp, coordinate and quaternion component as bits (so that −0 and 0 differ).
fn bits(t: &Trajectory) -> (Option<Vec<u64>>, Vec<u64>) {
    let stamps = t
        .timestamps()
        .map(|s| s.iter().map(|x| x.to_bits()).collect());
    let mut values = vec![];
    for (p, q) in t.positions().iter().zip(t.orientations()) {
        values.extend(p.iter().map(|x| x.to_bits()));
        values.extend(q.wxyz().iter().map(|x| x.to_bits()));
    }
    (stamps, values)
}

/// Both readings of `text` agree: the same poses bit for bit, or the same error.
fn assert_same_reading(text: &str, format: TrajectoryFormat, options: &ParseOptions) {
    let fast = parse_trajectory_with(text, format, options);
    let slow = line_by_line(text, format, options);
    match (&fast, &slow) {
        (Ok(a), Ok(b)) => assert_eq!(bits(a), bits(b), "{format:?} {text:?}"),
        _ => assert_eq!(fast, slow, "{format:?} {text:?}"),
    }
}

fn data_files() -> Vec<(PathBuf, TrajectoryFormat)> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let mut files = vec![];
    for dir in ["trajectories", "tum"] {
        for entry in std::fs::read_dir(root.join(dir)).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            let text = std::fs::read_to_string(&path).unwrap();
            let format = detect_format(None, Some(&name), &text).unwrap();
            files.push((path, format));
        }
    }
    files.sort_by(|a, b| a.0.cmp(&b.0));
    files
}

#[test]
fn every_number_and_pose_of_the_data_files_reads_bit_for_bit_as_with_str_parse() {
    let files = data_files();
    assert!(files.len() >= 10, "{files:?}");
    let mut tokens = 0;
    for (path, format) in files {
        let text = std::fs::read_to_string(&path).unwrap();
        // Every number of the file, parsed alone by both parsers: the same bits.
        for (_, line) in data_lines(&text) {
            for token in line.split(|c: char| c.is_ascii_whitespace() || c == ',') {
                if token.parse::<f64>().is_ok() {
                    assert_same_float(token);
                    tokens += 1;
                }
            }
        }
        for orthonormalize in [false, true] {
            let options = ParseOptions { orthonormalize };
            let fast = parse_trajectory_with(&text, format, &options)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let slow = line_by_line(&text, format, &options).unwrap();
            assert_eq!(bits(&fast), bits(&slow), "{}", path.display());
        }
    }
    assert!(tokens > 250_000, "{tokens}");
}

/// A number as a data file may write it: shortest round trip, fixed or scientific with a given
/// number of digits, leading zeros, a sign, a capital exponent.
fn number_text(rng: &mut ChaCha8Rng) -> String {
    let magnitude = 10f64.powi(rng.random_range(-12..12));
    let x = rng.random_range(-1.0..1.0) * magnitude;
    match rng.random_range(0..8) {
        0 => format!("{x}"),
        1 => format!("{x:e}"),
        2 => format!("{x:.9}"),
        3 => format!("{:.*e}", rng.random_range(0..18), x),
        4 => format!("{x:+.6}"),
        5 => format!("{:E}", x),
        6 => format!("00{}", rng.random_range(0..1000)),
        _ => format!("{}", rng.random_range(0..2_000_000_000_000_000_000u64)),
    }
}

/// A field that is not a plain finite number, or an odd separator.
const ODD_FIELDS: [&str; 22] = [
    "abc",
    "nan",
    "inf",
    "-Infinity",
    "1e",
    "1e+",
    "",
    "1,5",
    "0x1",
    "\u{661}",
    "1_0",
    ".",
    "-",
    "1..2",
    "+.5",
    "1.",
    ".5e-3",
    "1e400",
    "\u{a0}1",
    "1\u{b}",
    "2\r3",
    "1#",
];

/// One line of a random text in `format`: blank, comment, a valid data line with random
/// separators, or a data line with a defect.
fn random_line(rng: &mut ChaCha8Rng, format: TrajectoryFormat, stamp: &mut f64) -> String {
    let fields = if format == TrajectoryFormat::Kitti {
        12
    } else {
        8
    };
    match rng.random_range(0..20) {
        0 => return ["", "  ", "\t", " \r", "\u{a0}", "\u{b}"][rng.random_range(0..6)].to_owned(),
        1 => return ["# c", "  # indented", "#", "\t#x y z"][rng.random_range(0..4)].to_owned(),
        _ => {}
    }
    let mut values: Vec<String> = (0..fields).map(|_| number_text(rng)).collect();
    if format != TrajectoryFormat::Kitti {
        *stamp += if rng.random_range(0..30) == 0 {
            -1.0
        } else {
            rng.random_range(0.0..0.1)
        };
        values[0] = format!("{stamp}");
        if rng.random_range(0..30) == 0 {
            for v in values.iter_mut().skip(4) {
                *v = "0".to_owned();
            }
        }
    } else {
        let q = crate::geometry::testing::random_quat(rng).to_matrix();
        let digits = rng.random_range(3..18);
        let flip = if rng.random_range(0..30) == 0 {
            -1.0
        } else {
            1.0
        };
        for r in 0..3 {
            for c in 0..3 {
                values[4 * r + c] = format!("{:.*e}", digits, q[(r, c)] * flip);
            }
        }
    }
    match rng.random_range(0..12) {
        0 => values[rng.random_range(0..fields)] = ODD_FIELDS[rng.random_range(0..22)].to_owned(),
        1 => {
            values.pop();
        }
        2 => values.push(number_text(rng)),
        _ => {}
    }
    let separators: &[&str] = if format == TrajectoryFormat::Euroc {
        &[",", ", ", " ,", ",\t", " , "]
    } else {
        &[" ", "  ", "\t", " \t"]
    };
    let mut line = [" ", "", "", "\t"][rng.random_range(0..4)].to_owned();
    for (k, v) in values.iter().enumerate() {
        if k > 0 {
            line.push_str(separators[rng.random_range(0..separators.len())]);
        }
        line.push_str(v);
    }
    if format == TrajectoryFormat::Euroc && rng.random_range(0..3) == 0 {
        line.push_str([",1,2", ",x", ",", ", \u{e9}"][rng.random_range(0..4)]);
    }
    line.push_str(["", " ", "\t", " # x"][rng.random_range(0..4)]);
    line
}

#[test]
fn the_one_pass_reading_gives_the_line_by_line_poses_or_error_on_random_texts() {
    let mut rng = ChaCha8Rng::seed_from_u64(2012);
    let (mut ok, mut errors) = (0, 0);
    for case in 0..6000 {
        let format = TrajectoryFormat::ALL[case % 3];
        let mut stamp = 0.0;
        let mut text = if rng.random_range(0..10) == 0 {
            "\u{feff}".to_owned()
        } else {
            String::new()
        };
        for _ in 0..rng.random_range(0..8) {
            text.push_str(&random_line(&mut rng, format, &mut stamp));
            text.push_str(["\n", "\r\n", "\r\n", "\n"][rng.random_range(0..4)]);
        }
        if rng.random_range(0..2) == 0 {
            text.push_str(&random_line(&mut rng, format, &mut stamp));
        }
        let orthonormalize = rng.random_range(0..2) == 0;
        assert_same_reading(&text, format, &ParseOptions { orthonormalize });
        if parse_trajectory(&text, format).is_ok() {
            ok += 1;
        } else {
            errors += 1;
        }
    }
    // Both outcomes are well represented (the generator is not all errors).
    assert!(ok > 600 && errors > 600, "{ok} parsed, {errors} errors");
}

/// A decimal string of any magnitude: sign, up to 25 integer and 25 fraction digits (leading
/// zeros allowed), an exponent up to ±400, in either case.
fn random_decimal(rng: &mut ChaCha8Rng) -> String {
    let mut s = String::new();
    match rng.random_range(0..4) {
        0 => s.push('-'),
        1 => s.push('+'),
        _ => {}
    }
    let digits = |rng: &mut ChaCha8Rng, n: usize, s: &mut String| {
        for _ in 0..n {
            s.push(char::from(b'0' + rng.random_range(0..10u8)));
        }
    };
    let int = rng.random_range(0..26);
    digits(rng, int, &mut s);
    if rng.random_range(0..3) > 0 {
        s.push('.');
        let frac = rng.random_range(0..26);
        digits(rng, frac, &mut s);
    }
    if rng.random_range(0..2) == 0 {
        s.push(if rng.random_range(0..2) == 0 {
            'e'
        } else {
            'E'
        });
        match rng.random_range(0..3) {
            0 => s.push('-'),
            1 => s.push('+'),
            _ => {}
        }
        s.push_str(&rng.random_range(0..400).to_string());
    }
    s
}

/// `fast_float2` and `str::parse::<f64>` accept the same strings and give the same bits.
fn assert_same_float(s: &str) {
    let ours = fast_float2::parse::<f64, _>(s).map(f64::to_bits).ok();
    let std = s.parse::<f64>().map(f64::to_bits).ok();
    assert_eq!(ours, std, "{s:?}");
    // The partial parse, as the reading uses it, stops where the number ends.
    if let Some(bits) = std {
        let (v, used) = fast_float2::parse_partial::<f64, _>(format!("{s} 1")).unwrap();
        assert_eq!((v.to_bits(), used), (bits, s.len()), "{s:?}");
    }
}

#[test]
fn the_float_parser_is_bit_exact_against_std_on_a_million_strings_of_every_magnitude() {
    let mut rng = ChaCha8Rng::seed_from_u64(1953);
    let mut accepted = 0;
    for k in 0..1_200_000 {
        let s = match k % 4 {
            // Any finite double (subnormals, extremes) in its shortest and in 17 digits.
            0 => {
                let x = f64::from_bits(rng.random::<u64>());
                if !x.is_finite() {
                    continue;
                }
                if k % 8 == 0 {
                    format!("{x:e}")
                } else {
                    format!("{x:.16e}")
                }
            }
            1 => format!("{}", f64::from_bits(rng.random::<u64>() >> 2)),
            _ => random_decimal(&mut rng),
        };
        assert_same_float(&s);
        accepted += usize::from(s.parse::<f64>().is_ok());
    }
    for s in ODD_FIELDS.iter().chain(&[
        "4.9e-324",
        "2.4703282292062327e-324",
        "2.4703282292062328e-324",
        "2.2250738585072011e-308",
        "1.7976931348623157e308",
        "1.7976931348623158e308",
        "9007199254740993",
        "1403636579758555392",
        "0.000000000000000000000000000000000000001",
        "-0",
        "+0.0e-0",
        "1e-400",
    ]) {
        assert_same_float(s);
    }
    assert!(accepted > 1_000_000, "{accepted}");
}

#[test]
fn a_kitti_block_written_to_four_digits_is_refused_unless_it_is_orthonormalized() {
    // A rotation of 0.3 rad about (1, 2, 3) written to 4 decimals: max |RᵀR − I| ≈ 1e-4.
    let q = UnitQuat::from_axis_angle(&Vector3::new(1.0, 2.0, 3.0), 0.3).unwrap();
    let r = q.to_matrix();
    let line = |m: &Matrix3<f64>, digits: usize| {
        let mut s = String::new();
        for row in 0..3 {
            for col in 0..3 {
                s.push_str(&format!("{:.*} ", digits, m[(row, col)]));
            }
            s.push_str(&format!("{row}.5 "));
        }
        s.push('\n');
        s
    };
    let text = line(&r, 4);
    assert!(matches!(
        err(&text, TrajectoryFormat::Kitti).kind,
        ParseErrorKind::NotARotation { deviation, .. } if deviation > 1e-6
    ));
    let options = ParseOptions {
        orthonormalize: true,
    };
    let t = parse_trajectory_with(&text, TrajectoryFormat::Kitti, &options).unwrap();
    let projected = t.orientations()[0];
    // The nearest rotation to the rounded block is within the rounding (5e-5 an entry) of the
    // rotation that was written.
    let angle = crate::geometry::distance::geodesic_distance(&projected, &q);
    assert!(angle < 1e-4, "{angle}");
    assert_eq!(t.positions()[0], Vector3::new(0.5, 1.5, 2.5));
    // A reflection is projected onto a proper rotation too (det +1 by construction).
    let reflected = line(&(-r), 17);
    assert!(matches!(
        err(&reflected, TrajectoryFormat::Kitti).kind,
        ParseErrorKind::ImproperRotation { .. }
    ));
    let t = parse_trajectory_with(&reflected, TrajectoryFormat::Kitti, &options).unwrap();
    assert!((t.orientations()[0].to_matrix().determinant() - 1.0).abs() < 1e-12);
    // TUM and EuRoC are unaffected by the option.
    let tum = "1 2 3 4 0 0 0 2\n";
    assert_eq!(
        parse_trajectory_with(tum, TrajectoryFormat::Tum, &options),
        parse_trajectory(tum, TrajectoryFormat::Tum)
    );
}

#[test]
fn pose_line_names_the_text_line_of_a_pose() {
    let text = "\u{feff}# header\n\n1 0 0 0 0 0 0 1\n  # c\n2 0 0 0 0 0 0 1\n3 0 0 0 0 0 0 1";
    assert_eq!(pose_line(text, 0), Some(3));
    assert_eq!(pose_line(text, 1), Some(5));
    assert_eq!(pose_line(text, 2), Some(6));
    assert_eq!(pose_line(text, 3), None);
}

#[test]
fn the_one_pass_reading_of_fr2_desk_is_timed_against_the_line_by_line_one() {
    // Information for the report (no timed assertion): best of 25 runs of each reading of the
    // fr2/desk ground truth (20 957 poses), which must agree bit for bit.
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/tum/fr2_desk_groundtruth.txt");
    let text = std::fs::read_to_string(path).unwrap();
    let options = ParseOptions::default();
    let time = |f: &dyn Fn() -> Trajectory| {
        let mut best = f64::INFINITY;
        let mut last = None;
        for _ in 0..25 {
            let start = Instant::now();
            let t = f();
            best = best.min(start.elapsed().as_secs_f64());
            last = Some(t);
        }
        (best, last.unwrap())
    };
    let (fast, a) =
        time(&|| parse_trajectory_with(&text, TrajectoryFormat::Tum, &options).unwrap());
    let (slow, b) = time(&|| line_by_line(&text, TrajectoryFormat::Tum, &options).unwrap());
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.len(), 20957);
    eprintln!(
        "fr2/desk ground truth ({} bytes, {} poses): one pass {:.3} ms, line by line {:.3} ms ({:.2}×)",
        text.len(),
        a.len(),
        fast * 1e3,
        slow * 1e3,
        slow / fast
    );
}

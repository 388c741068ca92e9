//! SVG contour plot of an iso-error grid in the manner of Huynh 2009 Fig. 2 (§5.1): axis
//! deviation arccos(u·v) across, angle difference θ1 − θ0 up, one labelled line per contour, and
//! the straight contour where θ1 = 0 (R1 = I, error θ0 whatever the axes).
//!
//! Pure string building with `std`: every number is written with a fixed number of decimals and
//! every piece of text is XML-escaped, so the output is well-formed XML in the SVG namespace and
//! the same input always gives the same bytes.
// Indexing here is over fixed-size 3×3 / 4×4 arrays and constant tables with loop counters and
// internal indices, never with input data (which reaches this module as typed fixed-size
// values): the crate-wide `indexing_slicing` lint is relaxed for this module only.
#![allow(clippy::indexing_slicing)]

use std::fmt::Write;

use super::plot::{self, Canvas, Frame};
use crate::geometry::contour::{ContourLine, IsoErrorGrid};

/// Canvas size in pixels, 760 × 600: room for a 630 × 458 plot, its axes and a title.
/// Plot-area margins left, right, top, bottom: left and bottom hold tick labels and axis titles.
const CANVAS: Canvas = Canvas([760.0, 600.0], [90.0, 40.0, 70.0, 72.0]);
/// About this many tick intervals per axis (20° steps over 180°).
const TARGET_TICKS: f64 = 9.0;
/// Length of the tick marks outside the plot frame, pixels.
pub(super) const TICK_LENGTH: f64 = 5.0;
/// Decimals of pixel coordinates: 0.01 px is far below what any renderer resolves.
pub(super) const COORD_DECIMALS: usize = 2;
/// Decimals of the `data-level` attribute (in the plot's angle unit).
const DATA_DECIMALS: usize = 6;
/// A contour label is kept at least this far (pixels) inside the plot frame.
const LABEL_INSET: f64 = 14.0;
/// Line colours from low to high level (viridis without its pale yellow end, which vanishes on
/// white).
const PALETTE: [[f64; 3]; 5] = [
    [68.0, 1.0, 84.0],
    [65.0, 68.0, 135.0],
    [42.0, 120.0, 142.0],
    [34.0, 168.0, 132.0],
    [90.0, 180.0, 60.0],
];

/// An SVG contour plot of `grid` with the contour `lines` (as from
/// [`IsoErrorGrid::contour_lines`]) for the true angle `theta0` (radians).
///
/// Angles in the picture (tick labels, level labels, `data-level`, the title's θ0) are in
/// degrees when `degrees` is true, else radians; the inputs are always radians. Structure, for
/// tests and styling:
///
/// - one `<path class="contour" data-level="…">` per contour line (closed lines end in `Z`) and
///   one `<text class="contour-label">` with its level next to it;
/// - `<line class="theta1-zero">` where θ1 = 0 (difference = −θ0), when that is within the
///   difference axis, labelled `θ₁ = 0`;
/// - `<g class="axis x">`, `<g class="axis y">` with ticks and titles; a `<text class="title">`.
#[must_use]
pub fn iso_error_svg(
    grid: &IsoErrorGrid,
    lines: &[ContourLine],
    theta0: f64,
    degrees: bool,
) -> String {
    let units = Units { degrees };
    let frame = Frame::over(span(&grid.deviation), span(&grid.difference), CANVAS);
    let mut levels: Vec<f64> = lines.iter().map(|l| l.level).collect();
    levels.sort_by(f64::total_cmp);
    levels.dedup();

    let mut out = String::with_capacity(16 * 1024 + 64 * lines.len());
    let title = format!(
        "Iso-error contours of Φ₆(R₀, R₁) for θ₀ = {}",
        units.angle_label(theta0, 2, 4)
    );
    plot::write_head(
        &mut out,
        CANVAS,
        &frame,
        &title,
        "Huynh (2009) Fig. 2 style: geodesic error Φ₆ between R₀ = exp(θ₀[u]×) and \
         R₁ = exp(θ₁[v]×) over the axis deviation arccos(u·v) and the angle difference \
         θ₁ − θ₀.",
        (0.5 * frame.top - 4.0, 17),
    );

    write_axes(&mut out, &frame, units);

    out.push_str("<g class=\"contours\" clip-path=\"url(#plot-area)\" fill=\"none\">\n");
    for line in lines {
        write_contour(&mut out, &frame, line, &colour(line.level, &levels), units);
    }
    out.push_str("</g>\n");
    // Over the contours: at θ1 = 0 the contour at level θ0 runs along this very line.
    write_theta1_zero(&mut out, &frame, theta0);
    out.push_str("<g class=\"contour-labels\" font-size=\"11\">\n");
    for line in lines {
        write_contour_label(&mut out, &frame, line, &colour(line.level, &levels), units);
    }
    out.push_str("</g>\n</svg>\n");
    out
}

/// The unit angles are shown in.
#[derive(Clone, Copy)]
struct Units {
    degrees: bool,
}

impl Units {
    /// Radians to display units.
    fn show(self, radians: f64) -> f64 {
        if self.degrees {
            radians.to_degrees()
        } else {
            radians
        }
    }

    fn axis_suffix(self) -> &'static str {
        if self.degrees { "(deg)" } else { "(rad)" }
    }

    /// "40°" or "0.6981 rad", trailing zeros dropped.
    fn angle_label(self, radians: f64, deg_decimals: usize, rad_decimals: usize) -> String {
        if self.degrees {
            format!(
                "{}°",
                typographic(trimmed(radians.to_degrees(), deg_decimals))
            )
        } else {
            format!("{} rad", typographic(trimmed(radians, rad_decimals)))
        }
    }

    /// A contour's label: "40°" or "0.698".
    fn level_label(self, radians: f64) -> String {
        if self.degrees {
            format!("{}°", typographic(trimmed(radians.to_degrees(), 2)))
        } else {
            typographic(trimmed(radians, 3))
        }
    }
}

/// First and last value of an axis, widened to a unit range when it is empty or degenerate so
/// that the pixel mapping never divides by zero.
fn span(axis: &[f64]) -> (f64, f64) {
    match (axis.first(), axis.last()) {
        (Some(&a), Some(&b)) if a.is_finite() && b.is_finite() && a < b => (a, b),
        (Some(&a), _) if a.is_finite() => (a - 0.5, a + 0.5),
        _ => (0.0, 1.0),
    }
}

fn write_axes(out: &mut String, frame: &Frame, units: Units) {
    let x_ticks = ticks(
        units.show(frame.x_min),
        units.show(frame.x_max),
        units.degrees,
    );
    let y_ticks = ticks(
        units.show(frame.y_min),
        units.show(frame.y_max),
        units.degrees,
    );
    let suffix = units.axis_suffix();
    plot::write_axes(
        out,
        frame,
        &plot::Axis {
            ticks: &x_ticks,
            title: &format!("axis deviation arccos(u·v) {suffix}"),
        },
        &plot::Axis {
            ticks: &y_ticks,
            title: &format!("angle difference θ₁ − θ₀ {suffix}"),
        },
        |v| if units.degrees { v.to_radians() } else { v },
    );
}

/// The straight contour where R1 = I (θ1 = 0, difference = −θ0), Huynh §5.1.
fn write_theta1_zero(out: &mut String, frame: &Frame, theta0: f64) {
    let difference = -theta0;
    if !(difference.is_finite() && frame.contains_y(difference)) {
        return;
    }
    let y = frame.py(difference);
    let _ = writeln!(
        out,
        "<line class=\"theta1-zero\" x1=\"{}\" y1=\"{yp}\" x2=\"{}\" y2=\"{yp}\" stroke=\"#c0392b\" \
         stroke-width=\"1.5\" stroke-dasharray=\"7 4\"/>",
        plot::c(frame.left),
        plot::c(frame.right),
        yp = plot::c(y),
    );
    // Label above the line, or below it when the line runs along the top of the frame.
    let label_y = if y - frame.top < 18.0 {
        y + 15.0
    } else {
        y - 6.0
    };
    let _ = writeln!(
        out,
        "<text class=\"theta1-zero-label\" x=\"{}\" y=\"{}\" text-anchor=\"end\" fill=\"#c0392b\" \
         font-size=\"12\" stroke=\"white\" stroke-width=\"3\" paint-order=\"stroke\">θ₁ = 0 \
         (R₁ = I)</text>",
        plot::c(frame.right - 6.0),
        plot::c(label_y),
    );
}

fn write_contour(out: &mut String, frame: &Frame, line: &ContourLine, colour: &str, units: Units) {
    let mut d = String::with_capacity(16 * line.points.len() + 4);
    for [x, y] in line
        .points
        .iter()
        .filter(|p| p.iter().all(|c| c.is_finite()))
    {
        let command = if d.is_empty() { 'M' } else { 'L' };
        let _ = write!(
            d,
            "{command}{},{}",
            plot::c(frame.px(*x)),
            plot::c(frame.py(*y))
        );
    }
    if d.is_empty() {
        // Keep one path per line even for a line without drawable points.
        d.push_str("M0,0");
    }
    if line.closed {
        d.push('Z');
    }
    let _ = writeln!(
        out,
        "<path class=\"contour\" data-level=\"{}\" stroke=\"{colour}\" stroke-width=\"1.6\" \
         stroke-linejoin=\"round\" d=\"{d}\"/>",
        trimmed(units.show(line.level), DATA_DECIMALS),
    );
}

/// The level's label at the point halfway along the line, kept inside the frame.
fn write_contour_label(
    out: &mut String,
    frame: &Frame,
    line: &ContourLine,
    colour: &str,
    units: Units,
) {
    let pixels: Vec<[f64; 2]> = line
        .points
        .iter()
        .filter(|p| p.iter().all(|c| c.is_finite()))
        .map(|&[x, y]| [frame.px(x), frame.py(y)])
        .collect();
    let Some([x, y]) = halfway(&pixels) else {
        return;
    };
    let x = x.clamp(frame.left + LABEL_INSET, frame.right - LABEL_INSET);
    let y = y.clamp(frame.top + LABEL_INSET, frame.bottom - LABEL_INSET);
    let _ = writeln!(
        out,
        "<text class=\"contour-label\" data-level=\"{}\" x=\"{}\" y=\"{}\" text-anchor=\"middle\" \
         dominant-baseline=\"central\" fill=\"{colour}\" stroke=\"white\" stroke-width=\"3\" \
         paint-order=\"stroke\">{}</text>",
        trimmed(units.show(line.level), DATA_DECIMALS),
        plot::c(x),
        plot::c(y),
        escape(&units.level_label(line.level)),
    );
}

/// The point at half the arc length of a polyline.
fn halfway(points: &[[f64; 2]]) -> Option<[f64; 2]> {
    let length: f64 = points
        .windows(2)
        .map(|w| match w {
            [a, b] => (b[0] - a[0]).hypot(b[1] - a[1]),
            _ => 0.0,
        })
        .sum();
    let mut remaining = 0.5 * length;
    for w in points.windows(2) {
        if let [a, b] = w {
            let step = (b[0] - a[0]).hypot(b[1] - a[1]);
            if step >= remaining && step > 0.0 {
                let t = remaining / step;
                return Some([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
            }
            remaining -= step;
        }
    }
    points.first().copied()
}

/// Colour of a level by its rank among the distinct `levels` (sorted), along [`PALETTE`].
fn colour(level: f64, levels: &[f64]) -> String {
    let rank = levels.iter().position(|l| *l == level).unwrap_or(0);
    let t = if levels.len() > 1 {
        rank as f64 / (levels.len() - 1) as f64
    } else {
        0.0
    };
    let scaled = t * (PALETTE.len() - 1) as f64;
    let lower = (scaled.floor() as usize).min(PALETTE.len() - 2);
    let f = scaled - lower as f64;
    let (a, b) = match (PALETTE.get(lower), PALETTE.get(lower + 1)) {
        (Some(a), Some(b)) => (*a, *b),
        _ => (PALETTE[0], PALETTE[0]),
    };
    let channel = |i: usize| (a[i] + f * (b[i] - a[i])).round().clamp(0.0, 255.0) as u8;
    format!("#{:02x}{:02x}{:02x}", channel(0), channel(1), channel(2))
}

/// Tick values (display units) and their labels for the range [lo, hi].
pub(super) fn ticks(lo: f64, hi: f64, degrees: bool) -> Vec<(f64, String)> {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return Vec::new();
    }
    let step = tick_step(span / TARGET_TICKS, degrees);
    let decimals = decimals_for(step);
    // Tolerance on the ends so that a tick at the exact bound is not lost to rounding.
    let first = (lo / step - 1e-9).ceil();
    let last = (hi / step + 1e-9).floor();
    let count = (last - first + 1.0).clamp(0.0, 200.0) as usize;
    (0..count)
        .map(|k| {
            let value = (first + k as f64) * step;
            (value, label_num(value, decimals))
        })
        .collect()
}

/// The smallest round step at least `rough`: 1, 2, 2.5, 5 × 10ᵏ, and for degrees in the tens
/// 10, 15, 20, 30, 45, 60, 90 so that ticks fall on familiar angles.
fn tick_step(rough: f64, degrees: bool) -> f64 {
    if degrees && (5.0..=90.0).contains(&rough) {
        return [10.0, 15.0, 20.0, 30.0, 45.0, 60.0, 90.0]
            .into_iter()
            .find(|s| *s >= rough)
            .unwrap_or(90.0);
    }
    let power = 10f64.powf(rough.log10().floor());
    [1.0, 2.0, 2.5, 5.0, 10.0]
        .into_iter()
        .map(|m| m * power)
        .find(|s| *s >= rough * (1.0 - 1e-12))
        .unwrap_or(10.0 * power)
}

/// Number of decimals that show every multiple of `step` exactly (at most 9).
fn decimals_for(step: f64) -> usize {
    (0..9)
        .find(|&d| {
            let scaled = step * 10f64.powi(d as i32);
            (scaled - scaled.round()).abs() <= 1e-6 * scaled.abs().max(1.0)
        })
        .unwrap_or(9)
}

/// `value` with exactly `decimals` decimals (ASCII, for attributes and path data), never "-0".
pub(super) fn num(value: f64, decimals: usize) -> String {
    if !value.is_finite() {
        return "0".to_owned();
    }
    let text = format!("{value:.decimals$}");
    match text.strip_prefix('-') {
        Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_owned(),
        _ => text,
    }
}

/// `value` with at most `decimals` decimals, trailing zeros (and a bare point) dropped.
pub(super) fn trimmed(value: f64, decimals: usize) -> String {
    let text = num(value, decimals);
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        text
    }
}

/// A number for display text: as [`num`] but with a typographic minus sign "−".
fn label_num(value: f64, decimals: usize) -> String {
    typographic(num(value, decimals))
}

/// Replaces a leading ASCII hyphen-minus by the minus sign "−" (U+2212).
fn typographic(text: String) -> String {
    match text.strip_prefix('-') {
        Some(rest) => format!("−{rest}"),
        None => text,
    }
}

/// Escapes the five XML special characters.
pub(super) fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            _ => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::contour::{Axis, iso_error, iso_error_grid};
    use crate::geometry::testing::huynh_fig_2a;
    use std::f64::consts::PI;

    const SVG_NS: &str = "http://www.w3.org/2000/svg";

    /// The levels of Huynh's Fig. 2(a), 10° to 80°.
    fn fig_2a_levels() -> Vec<f64> {
        [10.0f64, 20.0, 30.0, 40.0, 60.0, 80.0]
            .iter()
            .map(|l| l.to_radians())
            .collect()
    }

    /// Huynh Fig. 2(a): θ0 = 40°, deviation 0–180°, difference −40°..140°, and its lines.
    fn fig_2a() -> (IsoErrorGrid, Vec<ContourLine>, f64) {
        let (grid, theta0) = huynh_fig_2a();
        let lines = grid.contour_lines(&fig_2a_levels());
        (grid, lines, theta0)
    }

    /// The plot of [`fig_2a`], angles in degrees or radians.
    fn fig_2a_svg(degrees: bool) -> String {
        let (grid, lines, theta0) = fig_2a();
        iso_error_svg(&grid, &lines, theta0, degrees)
    }

    /// The `d` of every contour path by its `data-level`, in document order.
    fn contour_paths(svg: &str) -> Vec<(String, String)> {
        let doc = roxmltree::Document::parse(svg).unwrap();
        with_class(&doc, "path", "contour")
            .iter()
            .map(|p| {
                let attribute = |name| p.attribute(name).unwrap().to_owned();
                (attribute("data-level"), attribute("d"))
            })
            .collect()
    }

    fn with_class<'a>(
        doc: &'a roxmltree::Document<'a>,
        tag: &str,
        class: &str,
    ) -> Vec<roxmltree::Node<'a, 'a>> {
        doc.descendants()
            .filter(|n| n.has_tag_name((SVG_NS, tag)) && n.attribute("class") == Some(class))
            .collect()
    }

    fn text_of(node: &roxmltree::Node) -> String {
        node.descendants()
            .filter(|n| n.is_text())
            .filter_map(|n| n.text())
            .collect()
    }

    fn tick_labels(doc: &roxmltree::Document, axis_class: &str) -> Vec<String> {
        doc.descendants()
            .filter(|n| n.attribute("class") == Some(axis_class))
            .flat_map(|g| {
                g.children()
                    .filter(|n| n.attribute("class") == Some("tick"))
            })
            .map(|n| text_of(&n))
            .collect()
    }

    /// Pixel coordinates of a path's data.
    fn path_points(d: &str) -> Vec<[f64; 2]> {
        d.trim_end_matches('Z')
            .split(['M', 'L'])
            .filter(|s| !s.is_empty())
            .map(|pair| {
                let (x, y) = pair.split_once(',').unwrap();
                [x.parse().unwrap(), y.parse().unwrap()]
            })
            .collect()
    }

    #[test]
    fn the_plot_parses_as_svg_with_one_contour_path_and_one_label_per_line() {
        let (grid, lines, theta0) = fig_2a();
        assert!(lines.len() >= 6);
        let svg = iso_error_svg(&grid, &lines, theta0, true);
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let root = doc.root_element();
        assert!(root.has_tag_name((SVG_NS, "svg")));
        assert_eq!(root.attribute("viewBox"), Some("0 0 760 600"));

        let paths = with_class(&doc, "path", "contour");
        assert_eq!(paths.len(), lines.len());
        let labels = with_class(&doc, "text", "contour-label");
        assert_eq!(labels.len(), lines.len());
        for ((path, label), line) in paths.iter().zip(&labels).zip(&lines) {
            let level: f64 = path.attribute("data-level").unwrap().parse().unwrap();
            assert!((level - line.level.to_degrees()).abs() < 1e-6);
            assert_eq!(text_of(label), format!("{}°", trimmed(level, 2)));
            let d = path.attribute("d").unwrap();
            assert!(d.starts_with('M'));
            assert_eq!(d.ends_with('Z'), line.closed);
            let points = path_points(d);
            assert_eq!(points.len(), line.points.len());
            let Canvas([width, height], [left, right, top, bottom]) = CANVAS;
            for [x, y] in points {
                assert!((left - 0.01..=width - right + 0.01).contains(&x));
                assert!((top - 0.01..=height - bottom + 0.01).contains(&y));
            }
        }
        let title = with_class(&doc, "text", "title");
        assert_eq!(title.len(), 1);
        assert_eq!(
            text_of(&title[0]),
            "Iso-error contours of Φ₆(R₀, R₁) for θ₀ = 40°"
        );
    }

    #[test]
    fn axes_are_labelled_in_degrees_when_degrees_are_asked_for() {
        let svg = fig_2a_svg(true);
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let x: Vec<String> = (0..=9).map(|k| (20 * k).to_string()).collect();
        assert_eq!(tick_labels(&doc, "axis x"), x);
        let y: Vec<String> = (-2..=7)
            .map(|k| typographic((20 * k).to_string()))
            .collect();
        assert_eq!(tick_labels(&doc, "axis y"), y);
        let titles: Vec<String> = with_class(&doc, "text", "axis-title")
            .iter()
            .map(text_of)
            .collect();
        assert_eq!(
            titles,
            [
                "axis deviation arccos(u·v) (deg)",
                "angle difference θ₁ − θ₀ (deg)"
            ]
        );
    }

    #[test]
    fn axes_are_labelled_in_radians_otherwise() {
        let svg = fig_2a_svg(false);
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let x: Vec<String> = (0..=6).map(|k| format!("{:.1}", 0.5 * k as f64)).collect();
        assert_eq!(tick_labels(&doc, "axis x"), x);
        assert!(svg.contains("angle difference θ₁ − θ₀ (rad)"));
        assert!(svg.contains("θ₀ = 0.6981 rad"));
        let levels: Vec<&str> = with_class(&doc, "path", "contour")
            .iter()
            .map(|p| p.attribute("data-level").unwrap())
            .collect();
        assert_eq!(levels.first(), Some(&"0.174533"));
    }

    #[test]
    fn the_theta1_zero_line_is_drawn_at_difference_minus_theta0_when_in_range() {
        // Fig. 2(a): the difference axis starts at −θ0, so the line is the frame's bottom.
        let (grid, lines, theta0) = fig_2a();
        let svg = iso_error_svg(&grid, &lines, theta0, true);
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let zero = with_class(&doc, "line", "theta1-zero");
        assert_eq!(zero.len(), 1);
        let Canvas([_, height], [_, _, top, bottom]) = CANVAS;
        let frame_bottom = num(height - bottom, COORD_DECIMALS);
        assert_eq!(zero[0].attribute("y1"), Some(frame_bottom.as_str()));
        assert_eq!(zero[0].attribute("y2"), Some(frame_bottom.as_str()));

        // Inside the range: θ0 = 90° over differences −180°..0° puts it halfway up.
        let theta0 = 90f64.to_radians();
        let grid = iso_error_grid(
            theta0,
            &Axis::default_deviation(),
            &Axis {
                min: -PI,
                max: 0.0,
                steps: 31,
            },
        )
        .unwrap();
        let svg = iso_error_svg(&grid, &[], theta0, true);
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let zero = with_class(&doc, "line", "theta1-zero");
        let middle = num(0.5 * (top + height - bottom), COORD_DECIMALS);
        assert_eq!(zero[0].attribute("y1"), Some(middle.as_str()));
        assert!(with_class(&doc, "path", "contour").is_empty());

        // Out of range: no line.
        let svg = iso_error_svg(&grid, &[], -0.5, true);
        let doc = roxmltree::Document::parse(&svg).unwrap();
        assert!(with_class(&doc, "line", "theta1-zero").is_empty());
    }

    #[test]
    fn the_plot_is_a_function_of_the_grid_its_lines_and_theta0_alone() {
        let (grid, lines, theta0) = fig_2a();
        // The same grid built independently, value by value through the single-point closed
        // form, and its lines traced again: the same bytes.
        let mut copy = IsoErrorGrid {
            deviation: grid.deviation.clone(),
            difference: grid.difference.clone(),
            values: grid
                .difference
                .iter()
                .map(|&d| {
                    grid.deviation
                        .iter()
                        .map(|&x| iso_error(theta0, x, d))
                        .collect()
                })
                .collect(),
        };
        let svg = iso_error_svg(&grid, &lines, theta0, true);
        let copy_svg = iso_error_svg(&copy, &copy.contour_lines(&fig_2a_levels()), theta0, true);
        assert!(
            svg == copy_svg,
            "independently built grids give different plots"
        );
        // A different input gives a different plot, where it differs: raising one value on the
        // 30° contour by 1° moves that contour's path and no other.
        let thirty = lines
            .iter()
            .find(|l| (l.level.to_degrees() - 30.0).abs() < 1e-9)
            .unwrap();
        let [x, y] = thirty.points[thirty.points.len() / 2];
        let nearest = |axis: &[f64], v: f64| {
            (0..axis.len())
                .min_by(|&a, &b| (axis[a] - v).abs().total_cmp(&(axis[b] - v).abs()))
                .unwrap()
        };
        let (i, j) = (nearest(&grid.difference, y), nearest(&grid.deviation, x));
        copy.values[i][j] += 1f64.to_radians();
        let moved_svg = iso_error_svg(&copy, &copy.contour_lines(&fig_2a_levels()), theta0, true);
        let (before, after) = (contour_paths(&svg), contour_paths(&moved_svg));
        assert_eq!(before.len(), after.len());
        for ((level, d), (level_after, d_after)) in before.iter().zip(&after) {
            assert_eq!(level, level_after);
            if level.parse::<f64>().unwrap() == 30.0 {
                assert_ne!(d, d_after, "the 30° contour did not move");
            } else {
                assert_eq!(d, d_after, "the {level}° contour moved");
            }
        }
        // And the angle and the unit are part of the input.
        assert_ne!(iso_error_svg(&grid, &lines, theta0 + 1e-3, true), svg);
        assert_ne!(iso_error_svg(&grid, &lines, theta0, false), svg);
    }

    #[test]
    fn a_degenerate_grid_still_gives_well_formed_svg() {
        let grid = IsoErrorGrid {
            deviation: vec![],
            difference: vec![1.0],
            values: vec![],
        };
        let line = ContourLine {
            level: 0.1,
            points: vec![[f64::NAN, 0.0]],
            closed: true,
        };
        let svg = iso_error_svg(&grid, &[line], f64::NAN, false);
        let doc = roxmltree::Document::parse(&svg).unwrap();
        assert_eq!(with_class(&doc, "path", "contour").len(), 1);
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
    }

    #[test]
    fn text_is_escaped_and_numbers_have_fixed_precision() {
        assert_eq!(
            escape("a<b & 'c'>\"d\""),
            "a&lt;b &amp; &apos;c&apos;&gt;&quot;d&quot;"
        );
        assert_eq!(num(-0.001, 2), "0.00");
        assert_eq!(num(-1.005, 1), "-1.0");
        assert_eq!(num(1.23456, 2), "1.23");
        assert_eq!(num(f64::INFINITY, 2), "0");
        assert_eq!(trimmed(40.000_000_001, 6), "40");
        assert_eq!(trimmed(0.1745329, 3), "0.175");
        assert_eq!(label_num(-20.0, 0), "−20");
        assert_eq!(decimals_for(2.5), 1);
        assert_eq!(decimals_for(20.0), 0);
        assert_eq!(decimals_for(0.05), 2);
        assert_eq!(tick_step(20.0, true), 20.0);
        assert_eq!(tick_step(PI / TARGET_TICKS, false), 0.5);
        assert_eq!(tick_step(0.0031, false), 0.005);
    }

    #[test]
    fn colours_run_along_the_palette_by_level_rank() {
        let levels = [0.1, 0.2, 0.3];
        assert_eq!(colour(0.1, &levels), "#440154");
        assert_eq!(colour(0.3, &levels), "#5ab43c");
        assert_eq!(colour(0.2, &levels), "#2a788e");
        assert_eq!(colour(0.5, &[0.5]), "#440154");
    }
}

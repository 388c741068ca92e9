//! SVG plot of an error series over time in the manner of `evo_ape --plot` / `evo_rpe --plot`
//! (evo `tools/plot.py` `error_array`): the error as a line against the time since the first
//! stamp, horizontal lines at its rmse, median and mean, and the band mean ± std shaded, with a
//! legend that names each statistic and its value.
//!
//! Pure string building with `std`, as [`super::svg`]: fixed decimals, XML-escaped text, the
//! same bytes for the same input. A long series is thinned to the smallest and largest value of
//! each pixel column (in their order), so a 10⁶-pose trajectory gives a plot of a few thousand
//! points that still shows every peak.
// Indexing is over constant tables only, never over request data.
#![allow(clippy::indexing_slicing)]

use super::plot::{self, Canvas, Frame, c};
use super::svg::{escape, ticks, trimmed};
use std::fmt::Write;

/// Canvas size in pixels, 820 × 520: room for a 640 × 380 plot, its axes, a title and the
/// legend. Plot-area margins left, right, top, bottom: left and bottom hold tick labels and axis
/// titles, right the legend.
const CANVAS: Canvas = Canvas([820.0, 520.0], [84.0, 96.0, 56.0, 84.0]);
/// Significant digits of the statistics in the legend (evo's plot legend shows the values
/// only by their lines; the numbers are for the reader of the figure).
const LEGEND_DIGITS: i32 = 4;
/// Room above the largest plotted value, as a fraction of the value range.
const HEADROOM: f64 = 0.05;
/// Points kept per pixel column when a series is thinned (its minimum and maximum).
const POINTS_PER_COLUMN: usize = 2;

/// The colours of evo's plot (matplotlib's defaults as evo uses them): the series grey, rmse
/// red, median green, mean blue, the std band light grey-blue.
const SERIES_COLOUR: &str = "#555555";
const RMSE_COLOUR: &str = "#d62728";
const MEDIAN_COLOUR: &str = "#2ca02c";
const MEAN_COLOUR: &str = "#1f77b4";
const STD_COLOUR: &str = "#aec7e8";

/// The statistics drawn over the series, in the series' unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeriesStatistics {
    /// Root mean square.
    pub rmse: f64,
    /// Mean.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// Population standard deviation (the band is mean ± std).
    pub std: f64,
}

/// What to plot: one value per x, and how to label it.
#[derive(Debug, Clone, Copy)]
pub struct SeriesPlot<'a> {
    /// The title above the plot.
    pub title: &'a str,
    /// The x values (increasing), e.g. seconds since the first stamp, or pose indices.
    pub x: &'a [f64],
    /// The x axis title with its unit, e.g. `t (s)`.
    pub x_label: &'a str,
    /// The values, one per x.
    pub values: &'a [f64],
    /// The y axis title with its unit, e.g. `APE translation (m)`.
    pub y_label: &'a str,
    /// The unit written after the legend's numbers (`m`, `deg`, …; empty for none).
    pub unit: &'a str,
    /// The statistics of the values.
    pub statistics: SeriesStatistics,
}

/// An SVG plot of an error series with its rmse, median, mean and ±std band.
///
/// Structure, for tests and styling: `<polyline class="series">`, `<line class="rmse">`,
/// `<line class="median">`, `<line class="mean">`, `<rect class="std-band">`, `<g
/// class="legend">` with one `<text>` per statistic (`rmse 0.0123 m`), `<g class="axis x">` and
/// `<g class="axis y">` with ticks and their `axis-title`, and a `<text class="title">`.
#[must_use]
pub fn error_series_svg(plot: &SeriesPlot<'_>) -> String {
    let s = plot.statistics;
    let frame = Frame::new(plot);
    let mut out = String::with_capacity(24 * 1024);
    plot::write_head(
        &mut out,
        CANVAS,
        &frame,
        plot.title,
        "evo_ape --plot style: the error over time with its rmse, median and mean lines \
         and the band mean ± std.",
        (0.5 * frame.top, 16),
    );
    write_axes(&mut out, &frame, plot);

    out.push_str("<g class=\"plot\" clip-path=\"url(#plot-area)\">\n");
    // The band first, so that the lines are drawn over it.
    let (band_top, band_bottom) = (frame.py(s.mean + s.std), frame.py(s.mean - s.std));
    let _ = writeln!(
        out,
        "<rect class=\"std-band\" x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{STD_COLOUR}\" \
         fill-opacity=\"0.5\"/>",
        c(frame.left),
        c(band_top),
        c(frame.right - frame.left),
        c((band_bottom - band_top).max(0.0)),
    );
    out.push_str("<polyline class=\"series\" fill=\"none\" stroke=\"");
    out.push_str(SERIES_COLOUR);
    out.push_str("\" stroke-width=\"1\" stroke-linejoin=\"round\" points=\"");
    for (i, (x, y)) in thinned(plot.x, plot.values, &frame).into_iter().enumerate() {
        if i > 0 {
            out.push(' ');
        }
        let _ = write!(out, "{},{}", c(frame.px(x)), c(frame.py(y)));
    }
    out.push_str("\"/>\n");
    for (class, value, colour, dash) in [
        ("rmse", s.rmse, RMSE_COLOUR, ""),
        (
            "median",
            s.median,
            MEDIAN_COLOUR,
            " stroke-dasharray=\"6 3\"",
        ),
        ("mean", s.mean, MEAN_COLOUR, ""),
    ] {
        let y = c(frame.py(value));
        let _ = writeln!(
            out,
            "<line class=\"{class}\" x1=\"{}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"{colour}\" \
             stroke-width=\"1.5\"{dash}/>",
            c(frame.left),
            c(frame.right),
        );
    }
    out.push_str("</g>\n");
    write_legend(&mut out, &frame, plot);
    out.push_str("</svg>\n");
    out
}

impl Frame {
    /// The frame of the values, the x range and the statistics' lines.
    fn new(plot: &SeriesPlot<'_>) -> Self {
        let x = finite_span(plot.x.iter().copied());
        let s = plot.statistics;
        let (lo, hi) = finite_span(plot.values.iter().copied().chain([
            s.rmse,
            s.mean,
            s.median,
            s.mean + s.std,
            s.mean - s.std,
        ]));
        // Errors are non-negative: start the axis at 0 as evo's plot does, unless the values
        // go below it (a signed quantity).
        let y_min = lo.min(0.0);
        let y_max = hi + HEADROOM * (hi - y_min);
        Frame::over(x, (y_min, y_max), CANVAS)
    }
}

/// The smallest and largest finite value, widened to a unit range when they are equal or
/// absent so that the pixel mapping never divides by zero.
fn finite_span(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if lo < hi {
        (lo, hi)
    } else {
        (lo - 0.5, hi + 0.5)
    }
}

/// A point (x, value) in data coordinates.
type Point = (f64, f64);

/// The points to draw: all of them when they fit, else the smallest and largest value of each
/// pixel column in the order they occur (the min–max envelope, which keeps every peak).
fn thinned(x: &[f64], values: &[f64], frame: &Frame) -> Vec<Point> {
    let points = x
        .iter()
        .zip(values)
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(x, y)| (*x, *y));
    let columns = (frame.right - frame.left).ceil().max(1.0) as usize;
    if values.len() <= columns * POINTS_PER_COLUMN {
        return points.collect();
    }
    let mut out = Vec::with_capacity(columns * POINTS_PER_COLUMN);
    // (pixel column, its lowest point, its highest point)
    let mut current: Option<(usize, Point, Point)> = None;
    let flush = |out: &mut Vec<Point>, lo: Point, hi: Point| {
        if lo.0 <= hi.0 {
            out.push(lo);
            if hi != lo {
                out.push(hi);
            }
        } else {
            out.push(hi);
            out.push(lo);
        }
    };
    for (px, py) in points {
        let column = ((frame.px(px) - frame.left).floor().max(0.0) as usize).min(columns - 1);
        current = match current {
            Some((col, lo, hi)) if col == column => Some((
                col,
                if py < lo.1 { (px, py) } else { lo },
                if py > hi.1 { (px, py) } else { hi },
            )),
            Some((_, lo, hi)) => {
                flush(&mut out, lo, hi);
                Some((column, (px, py), (px, py)))
            }
            None => Some((column, (px, py), (px, py))),
        };
    }
    if let Some((_, lo, hi)) = current {
        flush(&mut out, lo, hi);
    }
    out
}

fn write_axes(out: &mut String, frame: &Frame, plot: &SeriesPlot<'_>) {
    let x_ticks = ticks(frame.x_min, frame.x_max, false);
    let y_ticks = ticks(frame.y_min, frame.y_max, false);
    plot::write_axes(
        out,
        frame,
        &plot::Axis {
            ticks: &x_ticks,
            title: plot.x_label,
        },
        &plot::Axis {
            ticks: &y_ticks,
            title: plot.y_label,
        },
        |v| v,
    );
}

/// `value` with [`LEGEND_DIGITS`] significant digits, trailing zeros dropped, minus sign "−".
fn significant(value: f64) -> String {
    if value == 0.0 || !value.is_finite() {
        return "0".to_owned();
    }
    let magnitude = value.abs().log10().floor() as i32;
    let decimals = (LEGEND_DIGITS - 1 - magnitude).clamp(0, 12) as usize;
    let text = trimmed(value, decimals);
    match text.strip_prefix('-') {
        Some(rest) => format!("−{rest}"),
        None => text,
    }
}

fn write_legend(out: &mut String, frame: &Frame, plot: &SeriesPlot<'_>) {
    let s = plot.statistics;
    let unit = if plot.unit.is_empty() {
        String::new()
    } else {
        format!(" {}", plot.unit)
    };
    let x = frame.right + 10.0;
    out.push_str("<g class=\"legend\" font-size=\"11\">\n");
    let entries = [
        ("rmse", s.rmse, RMSE_COLOUR),
        ("median", s.median, MEDIAN_COLOUR),
        ("mean", s.mean, MEAN_COLOUR),
        ("std", s.std, STD_COLOUR),
    ];
    for (k, (name, value, colour)) in entries.into_iter().enumerate() {
        let y = frame.top + 8.0 + 34.0 * k as f64;
        if name == "std" {
            let _ = writeln!(
                out,
                "<rect x=\"{}\" y=\"{}\" width=\"22\" height=\"8\" fill=\"{colour}\"/>",
                c(x),
                c(y - 4.0)
            );
        } else {
            let _ = writeln!(
                out,
                "<line x1=\"{}\" y1=\"{yc}\" x2=\"{}\" y2=\"{yc}\" stroke=\"{colour}\" \
                 stroke-width=\"2\"/>",
                c(x),
                c(x + 22.0),
                yc = c(y),
            );
        }
        let _ = writeln!(
            out,
            "<text class=\"legend-{name}\" x=\"{}\" y=\"{}\">{name}</text>\
             <text class=\"legend-value\" x=\"{}\" y=\"{}\">{}</text>",
            c(x + 26.0),
            c(y + 4.0),
            c(x),
            c(y + 19.0),
            escape(&format!("{}{unit}", significant(value))),
        );
    }
    out.push_str("</g>\n");
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plot_of<'a>(x: &'a [f64], values: &'a [f64], s: SeriesStatistics) -> String {
        error_series_svg(&SeriesPlot {
            title: "APE w.r.t. translation part (m) <se3>",
            x,
            x_label: "t (s)",
            values,
            y_label: "APE translation (m)",
            unit: "m",
            statistics: s,
        })
    }

    fn stats() -> SeriesStatistics {
        SeriesStatistics {
            rmse: 0.0123456,
            mean: 0.011,
            median: 0.0105,
            std: 0.004,
        }
    }

    #[test]
    fn the_plot_names_each_statistic_and_labels_both_axes_with_units() {
        let x: Vec<f64> = (0..50).map(|i| 0.1 * i as f64).collect();
        let v: Vec<f64> = (0..50).map(|i| 0.01 + 0.001 * (i % 7) as f64).collect();
        let svg = plot_of(&x, &v, stats());
        assert!(svg.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\""));
        assert!(svg.trim_end().ends_with("</svg>"));
        for needle in [
            "class=\"series\"",
            "class=\"rmse\"",
            "class=\"median\"",
            "class=\"mean\"",
            "class=\"std-band\"",
            ">t (s)</text>",
            ">APE translation (m)</text>",
            ">rmse</text>",
            ">0.01235 m</text>",
            ">std</text>",
            "&lt;se3&gt;",
        ] {
            assert!(svg.contains(needle), "{needle} missing");
        }
        // Every point of a short series is drawn.
        let points = svg
            .split("points=\"")
            .nth(1)
            .and_then(|r| r.split('"').next())
            .unwrap();
        assert_eq!(points.split(' ').count(), 50);
    }

    #[test]
    fn a_long_series_is_thinned_to_its_envelope_and_keeps_its_peak() {
        let n = 100_000;
        let x: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let mut v: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.01).sin().abs()).collect();
        v[77_777] = 5.0;
        let s = SeriesStatistics {
            rmse: 0.7,
            mean: 0.64,
            median: 0.7,
            std: 0.3,
        };
        let frame = Frame::new(&SeriesPlot {
            title: "",
            x: &x,
            x_label: "",
            values: &v,
            y_label: "",
            unit: "",
            statistics: s,
        });
        let kept = thinned(&x, &v, &frame);
        assert!(kept.len() <= 2 * 640 + 2, "{}", kept.len());
        assert!(kept.contains(&(77_777.0, 5.0)));
        assert!(kept.windows(2).all(|w| w[0].0 <= w[1].0));
        let svg = plot_of(&x, &v, s);
        assert!(svg.len() < 200_000, "{}", svg.len());
    }

    #[test]
    fn legend_numbers_have_four_significant_digits() {
        assert_eq!(significant(0.0123456), "0.01235");
        assert_eq!(significant(1.5), "1.5");
        assert_eq!(significant(123.456), "123.5");
        assert_eq!(significant(-0.25), "−0.25");
        assert_eq!(significant(0.0), "0");
    }
}

//! The parts both figures share ([`super::svg`]'s iso-error contours and [`super::series`]'
//! error series): the mapping from data to pixels, the document head and the framed axes with
//! their grid, ticks and titles.

use super::svg::{COORD_DECIMALS, TICK_LENGTH, escape, num};
use std::fmt::Write;

/// A pixel coordinate as written in the document.
pub(super) fn c(value: f64) -> String {
    num(value, COORD_DECIMALS)
}

/// The size of a figure, width and height, and the margins of its plot area, left, right, top
/// and bottom, pixels.
#[derive(Clone, Copy)]
pub(super) struct Canvas(pub(super) [f64; 2], pub(super) [f64; 4]);

/// Maps data coordinates to pixels.
pub(super) struct Frame {
    pub(super) x_min: f64,
    pub(super) x_max: f64,
    pub(super) y_min: f64,
    pub(super) y_max: f64,
    pub(super) left: f64,
    pub(super) right: f64,
    pub(super) top: f64,
    pub(super) bottom: f64,
}

impl Frame {
    /// The data ranges `(x_min, x_max)` and `(y_min, y_max)` over the plot area of `canvas`.
    pub(super) fn over(
        (x_min, x_max): (f64, f64),
        (y_min, y_max): (f64, f64),
        Canvas([width, height], [left, right, top, bottom]): Canvas,
    ) -> Self {
        Self {
            x_min,
            x_max,
            y_min,
            y_max,
            left,
            right: width - right,
            top,
            bottom: height - bottom,
        }
    }

    pub(super) fn px(&self, x: f64) -> f64 {
        self.left + (x - self.x_min) / (self.x_max - self.x_min) * (self.right - self.left)
    }

    pub(super) fn py(&self, y: f64) -> f64 {
        self.bottom - (y - self.y_min) / (self.y_max - self.y_min) * (self.bottom - self.top)
    }

    pub(super) fn contains_y(&self, y: f64) -> bool {
        (self.y_min..=self.y_max).contains(&y)
    }
}

/// The head of a figure: the `<svg>` element of `canvas`'s size, `<title>` and `<desc>` (the
/// description as given: markup-free text), the white background, the `plot-area` clip path
/// of `frame` and the title text, centred over the frame at `title_y` in `title_size` px.
pub(super) fn write_head(
    out: &mut String,
    Canvas([width, height], _): Canvas,
    frame: &Frame,
    title: &str,
    description: &str,
    (title_y, title_size): (f64, u32),
) {
    let _ = write!(
        out,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" \
         viewBox=\"0 0 {w} {h}\" font-family=\"DejaVu Sans, Arial, sans-serif\" font-size=\"12\">\n\
         <title>{t}</title>\n\
         <desc>{description}</desc>\n\
         <rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>\n",
        w = num(width, 0),
        h = num(height, 0),
        t = escape(title),
    );
    let _ = writeln!(
        out,
        "<defs><clipPath id=\"plot-area\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/>\
         </clipPath></defs>",
        c(frame.left),
        c(frame.top),
        c(frame.right - frame.left),
        c(frame.bottom - frame.top),
    );
    let _ = writeln!(
        out,
        "<text class=\"title\" x=\"{}\" y=\"{}\" text-anchor=\"middle\" font-size=\"{title_size}\">{}</text>",
        c(0.5 * (frame.left + frame.right)),
        c(title_y),
        escape(title),
    );
}

/// One axis: its ticks `(value, label)` in the displayed unit and its title.
pub(super) struct Axis<'a> {
    pub(super) ticks: &'a [(f64, String)],
    pub(super) title: &'a str,
}

/// The grid lines (first, so that everything else is drawn over them), the frame, and the x
/// and y axes with their tick marks, tick labels and titles; `to_data` maps a tick value from
/// the displayed unit to the frame's data unit.
pub(super) fn write_axes(
    out: &mut String,
    frame: &Frame,
    x: &Axis<'_>,
    y: &Axis<'_>,
    to_data: impl Fn(f64) -> f64,
) {
    out.push_str("<g class=\"grid\" stroke=\"#e4e4e4\" stroke-width=\"1\">\n");
    let mut grid_line = |[x1, y1]: [f64; 2], [x2, y2]: [f64; 2]| {
        let [x1, y1, x2, y2] = [x1, y1, x2, y2].map(c);
        let _ = writeln!(
            out,
            "<line x1=\"{x1}\" y1=\"{y1}\" x2=\"{x2}\" y2=\"{y2}\"/>"
        );
    };
    for &(value, _) in x.ticks {
        let px = frame.px(to_data(value));
        grid_line([px, frame.top], [px, frame.bottom]);
    }
    for &(value, _) in y.ticks {
        let py = frame.py(to_data(value));
        grid_line([frame.left, py], [frame.right, py]);
    }
    out.push_str("</g>\n");

    let _ = writeln!(
        out,
        "<rect class=\"frame\" x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" \
         stroke=\"#333\" stroke-width=\"1\"/>",
        c(frame.left),
        c(frame.top),
        c(frame.right - frame.left),
        c(frame.bottom - frame.top),
    );

    out.push_str("<g class=\"axis x\" text-anchor=\"middle\">\n");
    for (value, label) in x.ticks {
        let px = c(frame.px(to_data(*value)));
        let _ = writeln!(
            out,
            "<line x1=\"{px}\" y1=\"{}\" x2=\"{px}\" y2=\"{}\" stroke=\"#333\"/>\
             <text class=\"tick\" x=\"{px}\" y=\"{}\">{}</text>",
            c(frame.bottom),
            c(frame.bottom + TICK_LENGTH),
            c(frame.bottom + TICK_LENGTH + 14.0),
            escape(label),
        );
    }
    let _ = writeln!(
        out,
        "<text class=\"axis-title\" x=\"{}\" y=\"{}\" font-size=\"14\">{}</text>\n</g>",
        c(0.5 * (frame.left + frame.right)),
        c(frame.bottom + TICK_LENGTH + 44.0),
        escape(x.title),
    );

    out.push_str("<g class=\"axis y\" text-anchor=\"end\">\n");
    for (value, label) in y.ticks {
        let py = frame.py(to_data(*value));
        let _ = writeln!(
            out,
            "<line x1=\"{}\" y1=\"{yc}\" x2=\"{}\" y2=\"{yc}\" stroke=\"#333\"/>\
             <text class=\"tick\" x=\"{}\" y=\"{}\">{}</text>",
            c(frame.left - TICK_LENGTH),
            c(frame.left),
            c(frame.left - TICK_LENGTH - 4.0),
            c(py + 4.0),
            escape(label),
            yc = c(py),
        );
    }
    let yc = c(0.5 * (frame.top + frame.bottom));
    let xt = c(frame.left - 62.0);
    let _ = writeln!(
        out,
        "<text class=\"axis-title\" x=\"{xt}\" y=\"{yc}\" font-size=\"14\" text-anchor=\"middle\" \
         transform=\"rotate(-90 {xt} {yc})\">{}</text>\n</g>",
        escape(y.title),
    );
}

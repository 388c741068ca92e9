//! Contour lines of a function sampled on a rectilinear grid, by marching squares (the
//! two-dimensional case of Lorensen & Cline's marching cubes, 1987): corners classified as
//! `value ≥ level`, crossings linearly interpolated on cell edges, saddle cells resolved by the
//! mean of the four corners, and segments joined through the cell edge each crossing lies on,
//! so that lines are open where they leave the grid and closed where they loop.
// Indexing here is over the fixed-size corner and edge tables of one cell with constant or
// table indices, never with data (grid values are read through iterators): the crate-wide
// `indexing_slicing` lint is relaxed for this module.
#![allow(clippy::indexing_slicing)]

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
    use crate::geometry::contour::iso_error;
    use crate::geometry::testing::{huynh_fig_2a, linspace};
    use std::f64::consts::{PI, TAU};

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
        let h = max_spacing(&x);
        for line in &lines {
            assert_joined(line, h);
            for p in &line.points {
                // On its circle, within the grid rows given (y ≤ x[29]) and never in the cells
                // that row 5, cut after column 6, no longer has (between rows 4 and 6, x > x[6]).
                assert!(
                    (p[0].hypot(p[1]) - line.level).abs() <= h * h / line.level,
                    "{p:?}"
                );
                assert!(p[1] <= x[29], "{p:?}");
                assert!(!(p[1] > x[4] && p[1] < x[6] && p[0] > x[6]), "{p:?}");
            }
        }
        let at = |level: f64| lines.iter().filter(move |l| l.level == level);
        // r = 0.3 stays clear of every gap: one loop. r = 0.5 runs into the hole and is cut by
        // y ≤ x[29] = 0.45; r = 0.9 into the cut row as well: open lines only.
        assert_eq!(at(0.3).count(), 1);
        assert!(at(0.3).all(|l| l.closed));
        assert!(at(0.5).count() >= 1 && at(0.5).all(|l| !l.closed));
        assert!(at(0.9).count() >= 2 && at(0.9).all(|l| !l.closed));
    }

    #[test]
    fn huynh_fig_2a_contours_below_theta0_close_through_zero_deviation_and_above_cross_it() {
        // θ0 = 40°: contours below θ0 are loops (cut in half by δ = 0 here, both ends on it),
        // those above are open, running from δ = 0 to δ = 180° (Huynh §5.1).
        let (grid, theta0) = huynh_fig_2a();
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

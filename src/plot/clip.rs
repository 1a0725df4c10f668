//! Lines that stay in their panel.
//!
//! Two things drew data outside a panel's axes. Plotters pins a point outside the axis ranges
//! to the edge of the plotting area, which bends the line along the edge; so each polyline
//! is first cut to the ranges ([`clip`]), the parts outside dropped. And plotters' bitmap
//! backend turns a path wider than one pixel into a single polygon, with a corner computed
//! at each vertex as the meeting point of the offset edges: at a sharp turn of a noisy curve
//! (a flown acceleration, a position error) that point lies far away, and the polygon's
//! spikes cross the axes, the labels and the panels around. The SVG backend strokes the path
//! itself and is right. So on a bitmap a wide line is drawn segment by segment
//! ([`stroke`]): each segment alone is a quad within half the width of its two ends.

use super::draw::{s, Target, R};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// A chart of two `f64` axes.
pub(super) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Segment `a`–`b` cut to `[x0, x1] × [y0, y1]` (Liang–Barsky), `None` when no part of it is
/// inside. An end inside is returned as it is.
fn segment(
    a: (f64, f64),
    b: (f64, f64),
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - x0),
        (dx, x1 - a.0),
        (-dy, a.1 - y0),
        (dy, y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
            if t0 > t1 {
                return None;
            }
        }
    }
    let at = |t: f64| match t {
        0.0 => a,
        1.0 => b,
        _ => (a.0 + t * dx, a.1 + t * dy),
    };
    Some((at(t0), at(t1)))
}

/// The parts of polyline `pts` inside `[x0, x1] × [y0, y1]`: each segment cut where it
/// crosses an edge, a new part wherever the line comes back in. A point that is not finite
/// ends a part; a part of one point (a lone sample inside) is kept.
pub(super) fn clip(pts: &[(f64, f64)], x: (f64, f64), y: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let inside = |p: &(f64, f64)| x.0 <= p.0 && p.0 <= x.1 && y.0 <= p.1 && p.1 <= y.1;
    let finite = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    if let [p] = pts {
        return if inside(p) {
            vec![vec![*p]]
        } else {
            Vec::new()
        };
    }
    let mut parts = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for w in pts.windows(2) {
        let cut = (finite(&w[0]) && finite(&w[1]))
            .then(|| segment(w[0], w[1], x, y))
            .flatten();
        match cut {
            Some((p, q)) => {
                if cur.last() != Some(&p) && !cur.is_empty() {
                    parts.push(std::mem::take(&mut cur));
                }
                if cur.is_empty() {
                    cur.push(p);
                }
                cur.push(q);
                if q != w[1] {
                    parts.push(std::mem::take(&mut cur));
                }
            }
            None => {
                if !cur.is_empty() {
                    parts.push(std::mem::take(&mut cur));
                }
            }
        }
    }
    if !cur.is_empty() {
        parts.push(cur);
    }
    parts
}

/// The chart's axis ranges.
pub(super) fn ranges<DB: DrawingBackend>(chart: &Chart<'_, DB>) -> ((f64, f64), (f64, f64)) {
    let (x, y) = (chart.x_range(), chart.y_range());
    ((x.start, x.end), (y.start, y.end))
}

/// Draws polyline `pts` on `chart` in `style`, cut to the chart's axis ranges; on a bitmap a
/// line wider than a pixel segment by segment. Returns whether anything was drawn.
pub(super) fn stroke<DB: DrawingBackend>(
    chart: &Chart<'_, DB>,
    pts: &[(f64, f64)],
    style: ShapeStyle,
    target: Target,
) -> R<bool> {
    let (x, y) = ranges(chart);
    let parts = clip(pts, x, y);
    let area = chart.plotting_area();
    for part in &parts {
        if target.raster && style.stroke_width > 1 {
            for w in part.windows(2) {
                area.draw(&PathElement::new(vec![w[0], w[1]], style))
                    .map_err(s)?;
            }
        } else {
            area.draw(&PathElement::new(part.clone(), style))
                .map_err(s)?;
        }
    }
    Ok(!parts.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;

    const X: (f64, f64) = (0.0, 10.0);
    const Y: (f64, f64) = (-1.0, 1.0);

    #[test]
    fn a_line_inside_is_one_part_as_it_is() {
        let pts = vec![(0.0, 0.0), (5.0, 1.0), (10.0, -1.0)];
        assert_eq!(clip(&pts, X, Y), vec![pts]);
    }

    #[test]
    fn a_line_that_leaves_and_comes_back_is_cut_at_the_edges() {
        // Up through y = 1 at x = 1, back down through it at x = 3.
        let pts = [(0.0, 0.0), (2.0, 2.0), (4.0, 0.0)];
        let parts = clip(&pts, X, Y);
        assert_eq!(parts.len(), 2, "{parts:?}");
        assert_eq!(parts[0], vec![(0.0, 0.0), (1.0, 1.0)]);
        assert_eq!(parts[1], vec![(3.0, 1.0), (4.0, 0.0)]);
        for p in parts.iter().flatten() {
            assert!(Y.0 <= p.1 && p.1 <= Y.1, "{p:?}");
        }
    }

    #[test]
    fn a_segment_crossing_the_whole_range_keeps_its_middle_and_outside_points_go() {
        assert_eq!(
            clip(&[(-5.0, 0.0), (15.0, 0.0)], X, Y),
            vec![vec![(0.0, 0.0), (10.0, 0.0)]]
        );
        assert!(clip(&[(-5.0, 2.0), (15.0, 2.0)], X, Y).is_empty());
        assert!(clip(&[(11.0, 0.0)], X, Y).is_empty());
        assert_eq!(clip(&[(1.0, 0.0)], X, Y), vec![vec![(1.0, 0.0)]]);
    }

    #[test]
    fn a_point_that_is_not_a_number_splits_the_line() {
        let pts = [
            (0.0, 0.0),
            (1.0, 0.5),
            (2.0, f64::NAN),
            (3.0, 0.5),
            (4.0, 0.0),
        ];
        assert_eq!(
            clip(&pts, X, Y),
            vec![vec![(0.0, 0.0), (1.0, 0.5)], vec![(3.0, 0.5), (4.0, 0.0)]]
        );
    }
}

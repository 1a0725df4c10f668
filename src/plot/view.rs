//! The views of the site (top, side, front): every box filled in its kind's colour and named
//! after its owner (the obstacle, the operator, the station), the plans each in its version's
//! colour, the flown path (a fleet's: each vehicle's in its colour), and where the flight
//! was aborted or held. The key under the title
//! says what the colours mean.

use super::clip::{stroke, Chart};
use super::draw::{plan_colour, s, Area, Target, FLOWN, LABEL, R};
use super::fleet::vehicle_colour;
use super::key::{fill, mark};
use super::Figure;
use crate::coord::Enu;
use crate::mission::{Box3, Mission};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// A view: its title, the plane it projects on, its axes' names.
#[derive(Clone, Copy)]
pub(super) struct View {
    title: &'static str,
    pick: fn(Enu) -> (f64, f64),
    labels: (&'static str, &'static str),
}

/// The three views, in the figure's order.
pub(super) const VIEWS: [View; 3] = [
    View {
        title: "top view",
        pick: |p| (p.x, p.y),
        labels: ("x [m]", "y [m]"),
    },
    View {
        title: "side view",
        pick: |p| (p.x, p.z),
        labels: ("x [m]", "z [m]"),
    },
    View {
        title: "front view",
        pick: |p| (p.y, p.z),
        labels: ("y [m]", "z [m]"),
    },
];

/// Every box of the site with its fill (colour, opacity) and its name: the owner's (none for
/// approach boxes, which sit by their handover box).
fn boxes(m: &Mission) -> Vec<(Box3, (RGBColor, f64), Option<&str>)> {
    let mut v: Vec<(Box3, (RGBColor, f64), Option<&str>)> = m
        .obstacles
        .iter()
        .map(|o| (o.region, fill::OBSTACLE, Some(o.name.as_str())))
        .collect();
    for op in &m.operators {
        let name = Some(op.name.as_str());
        v.extend(op.behind.iter().map(|b| (*b, fill::BEHIND_BOX, name)));
        v.extend(op.body.iter().map(|b| (*b, fill::BODY_BOX, name)));
        v.extend(
            op.approach
                .iter()
                .map(|a| (a.region, fill::APPROACH_BOX, None)),
        );
        v.push((op.handover, fill::HANDOVER_BOX, name));
    }
    v.extend(
        m.stations
            .iter()
            .map(|s| (s.region, fill::STATION_BOX, Some(s.name.as_str()))),
    );
    v
}

fn bounds(m: &Mission, pick: fn(Enu) -> (f64, f64)) -> ((f64, f64), (f64, f64)) {
    let pts: Vec<(f64, f64)> = m.workspace.corners().iter().map(|p| pick(*p)).collect();
    let (x0, x1) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.0), a.1.max(p.0))
    });
    let (y0, y1) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.1), a.1.max(p.1))
    });
    let (mx, my) = ((x1 - x0) * 0.04, (y1 - y0) * 0.04);
    ((x0 - mx, x1 + mx), (y0 - my, y1 + my))
}

/// Monotone-chain convex hull of sorted points.
fn hull(pts: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut lower: Vec<(f64, f64)> = Vec::new();
    for p in &pts {
        while lower.len() >= 2 && cross(lower[lower.len() - 2], lower[lower.len() - 1], *p) <= 0.0 {
            lower.pop();
        }
        lower.push(*p);
    }
    let mut upper: Vec<(f64, f64)> = Vec::new();
    for p in pts.iter().rev() {
        while upper.len() >= 2 && cross(upper[upper.len() - 2], upper[upper.len() - 1], *p) <= 0.0 {
            upper.pop();
        }
        upper.push(*p);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

/// The footprint (top view) or the side silhouette of `b`: the hull of its projected corners.
fn outline(b: &Box3, pick: fn(Enu) -> (f64, f64)) -> Vec<(f64, f64)> {
    let mut pts: Vec<(f64, f64)> = b.corners().iter().map(|p| pick(*p)).collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    pts.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12);
    hull(pts)
}

/// The boxes' names and where each goes: the middle of the top edge of its outline, inside
/// the view. Boxes whose names would go to the same place (the two operators of the
/// mock-up, one behind the other in the front view) share one label, `ho1, ho2`.
pub(super) fn labels(
    m: &Mission,
    pick: fn(Enu) -> (f64, f64),
    (x, y): ((f64, f64), (f64, f64)),
) -> Vec<(String, (f64, f64))> {
    let near = ((x.1 - x.0) * 0.03, (y.1 - y.0) * 0.03);
    let mut out: Vec<(String, (f64, f64))> = Vec::new();
    for (b, _, name) in boxes(m) {
        let Some(name) = name else { continue };
        let o = outline(&b, pick);
        let (lo, hi) = o.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
            (a.0.min(p.0), a.1.max(p.0))
        });
        let top = o.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        let at = (((lo + hi) / 2.0).clamp(x.0, x.1), top.clamp(y.0, y.1));
        let same = |p: &(f64, f64)| (p.0 - at.0).abs() < near.0 && (p.1 - at.1).abs() < near.1;
        match out.iter_mut().find(|(_, p)| same(p)) {
            Some((names, _)) if names.split(", ").any(|n| n == name) => {}
            Some((names, _)) => {
                names.push_str(", ");
                names.push_str(name);
            }
            None => out.push((name.to_string(), at)),
        }
    }
    out
}

/// Draws a halt's mark at `p` on `chart`, kept inside the plotting area.
fn halt_mark<DB: DrawingBackend>(
    chart: &Chart<'_, DB>,
    p: (f64, f64),
    kind: crate::review::HaltKind,
) -> R<()> {
    let area = chart.plotting_area().strip_coord_spec();
    let (bx, by) = area.get_base_pixel();
    let (w, h) = area.dim_in_pixel();
    let (px, py) = chart.backend_coord(&p);
    let keep = |v: i32, hi: u32| v.clamp(9, (hi as i32 - 9).max(9));
    mark(&area, (keep(px - bx, w), keep(py - by, h)), kind)
}

/// A view of the site with every box, its name, the paths and the halts; returns its
/// plotting area.
pub(super) fn view<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    f: &Figure,
    v: &View,
    target: Target,
) -> R<Area> {
    let m = &f.mission;
    let pick = v.pick;
    let ((x0, x1), (y0, y1)) = bounds(m, pick);
    let mut chart = ChartBuilder::on(area)
        .caption(v.title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(s)?;
    chart
        .configure_mesh()
        .x_desc(v.labels.0)
        .y_desc(v.labels.1)
        .light_line_style(WHITE)
        .draw()
        .map_err(s)?;
    let (c, a) = fill::WORKSPACE;
    let ws = outline(&m.workspace, pick);
    chart
        .draw_series(std::iter::once(Polygon::new(ws, c.mix(a).filled())))
        .map_err(s)?;
    for (b, (colour, alpha), _) in boxes(m) {
        let o = outline(&b, pick);
        chart
            .draw_series(std::iter::once(Polygon::new(
                o.clone(),
                colour.mix(alpha).filled(),
            )))
            .map_err(s)?;
        let mut closed = o;
        closed.push(closed[0]);
        stroke(&chart, &closed, colour.stroke_width(1), target)?;
    }
    let names = ("sans-serif", 12)
        .into_font()
        .color(&LABEL)
        .pos(Pos::new(HPos::Center, VPos::Top));
    for (text, at) in labels(m, pick, ((x0, x1), (y0, y1))) {
        chart
            .draw_series(std::iter::once(Text::new(text, at, names.clone())))
            .map_err(s)?;
    }
    let corner = ("sans-serif", 12)
        .into_font()
        .color(&LABEL)
        .pos(Pos::new(HPos::Left, VPos::Top));
    let ws = outline(&m.workspace, pick);
    let left = ws.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let top = ws.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    let at = (
        left.max(x0) + (x1 - x0) * 0.01,
        top.min(y1) - (y1 - y0) * 0.01,
    );
    chart
        .draw_series(std::iter::once(Text::new("workspace", at, corner)))
        .map_err(s)?;
    for (i, p) in f.plans.iter().enumerate() {
        let pts: Vec<(f64, f64)> = p.traj.p.iter().map(|q| pick(*q)).collect();
        stroke(&chart, &pts, plan_colour(i).stroke_width(2), target)?;
    }
    if let Some(fl) = &f.flown {
        let pts: Vec<(f64, f64)> = fl.traj.p.iter().map(|q| pick(*q)).collect();
        stroke(&chart, &pts, FLOWN.stroke_width(2), target)?;
    }
    // Where each path starts: the first plan's, or each vehicle's of a fleet.
    let mut starts: Vec<(Enu, RGBColor)> = f
        .plans
        .first()
        .and_then(|p| p.traj.p.first())
        .map(|p| (*p, plan_colour(0)))
        .into_iter()
        .collect();
    for (i, t) in f.fleet.iter().flat_map(|fl| fl.tracks.iter()).enumerate() {
        let pts: Vec<(f64, f64)> = t.p.iter().map(|q| pick(*q)).collect();
        stroke(&chart, &pts, vehicle_colour(i).stroke_width(2), target)?;
        starts.extend(t.p.first().map(|p| (*p, vehicle_colour(i))));
    }
    for (p, colour) in starts {
        let p = pick(p);
        if (x0..=x1).contains(&p.0) && (y0..=y1).contains(&p.1) {
            chart
                .draw_series(std::iter::once(Circle::new(p, 4, colour.filled())))
                .map_err(s)?;
        }
    }
    for h in &f.halts {
        if let Some(p) = h.p {
            halt_mark(&chart, pick(p), h.kind)?;
        }
    }
    Ok(chart.plotting_area().get_pixel_range())
}

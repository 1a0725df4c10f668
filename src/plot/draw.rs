//! Drawing a [`Figure`] on any plotters backend (SVG for files that stay sharp, a bitmap for
//! PNG), with DejaVu Sans embedded so that text looks the same on every machine.

use super::Figure;
use crate::coord::Enu;
use crate::mission::{Box3, Mission};
use crate::spec::{Task, Trajectory};
use plotters::coord::Shift;
use plotters::prelude::*;

const GREY: RGBColor = RGBColor(120, 120, 120);
const BODY: RGBColor = RGBColor(150, 100, 60);
const BEHIND: RGBColor = RGBColor(220, 60, 60);
const HANDOVER: RGBColor = RGBColor(40, 160, 60);
const APPROACH: RGBColor = RGBColor(140, 210, 120);
const STATION: RGBColor = RGBColor(50, 90, 220);
const PLAN: RGBColor = RGBColor(20, 20, 20);
const REPLAN: RGBColor = RGBColor(150, 40, 170);
const FLOWN: RGBColor = RGBColor(240, 130, 20);
const LIMIT: RGBColor = RGBColor(128, 128, 128);
const AXES: [RGBColor; 3] = [
    RGBColor(200, 40, 40),
    RGBColor(40, 150, 40),
    RGBColor(40, 70, 200),
];

/// One curve: name (empty: no legend entry), points, colour, width, and whether it is drawn
/// from the flight.
pub struct Line {
    pub(super) name: String,
    pub(super) pts: Vec<(f64, f64)>,
    color: RGBColor,
    width: u32,
    pub(super) flight: bool,
}

fn line(name: &str, pts: Vec<(f64, f64)>, color: RGBColor, width: u32) -> Line {
    Line {
        name: name.to_string(),
        pts,
        color,
        width,
        flight: false,
    }
}

/// The same curve, drawn from the flight.
fn flight(l: Line) -> Line {
    Line { flight: true, ..l }
}

/// A time plot of the figure: title, curves, horizontal limit lines, and whether it shades
/// the task windows and marks where the flight ends.
pub struct TimePanel {
    pub(super) title: String,
    pub(super) lines: Vec<Line>,
    limits: Vec<f64>,
    tasks: bool,
}

/// Registers the embedded font once (plotters looks fonts up by family name).
pub fn fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The bytes are DejaVu Sans, a valid TrueType font.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// Every box of the site with its colour and fill.
fn boxes(m: &Mission) -> Vec<(Box3, RGBColor, f64)> {
    let mut v: Vec<(Box3, RGBColor, f64)> =
        m.obstacles.iter().map(|o| (o.region, GREY, 0.6)).collect();
    for op in &m.operators {
        v.extend(op.body.iter().map(|b| (*b, BODY, 0.6)));
        v.extend(op.behind.iter().map(|b| (*b, BEHIND, 0.15)));
        v.extend(op.approach.iter().map(|a| (a.region, APPROACH, 0.35)));
        v.push((op.handover, HANDOVER, 0.45));
    }
    v.extend(m.stations.iter().map(|s| (s.region, STATION, 0.35)));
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

/// A drawing backend's error, in its words (each backend has an error type of its own: the
/// SVG one an I/O error, the bitmap one its encoder's).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct DrawError(String);

impl DrawError {
    /// An error in the backend's words.
    pub(super) fn new(e: impl std::fmt::Display) -> Self {
        DrawError(e.to_string())
    }
}

type R<T> = Result<T, DrawError>;

/// A panel of the figure: draws itself on its cell.
type Panel<'a, DB> = Box<dyn Fn(&DrawingArea<DB, Shift>) -> R<()> + 'a>;

fn s<E: std::fmt::Display>(e: E) -> DrawError {
    DrawError(e.to_string())
}

/// A view of the site (top, side or front) with every box and the paths.
fn view<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    f: &Figure,
    title: &str,
    pick: fn(Enu) -> (f64, f64),
    labels: (&str, &str),
) -> R<()> {
    let m = &f.mission;
    let ((x0, x1), (y0, y1)) = bounds(m, pick);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(s)?;
    chart
        .configure_mesh()
        .x_desc(labels.0)
        .y_desc(labels.1)
        .light_line_style(WHITE)
        .draw()
        .map_err(s)?;
    let outline = |b: &Box3| -> Vec<(f64, f64)> {
        // The footprint (top view) or the side silhouette: the hull of the projected corners.
        let mut pts: Vec<(f64, f64)> = b.corners().iter().map(|p| pick(*p)).collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        pts.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12);
        hull(pts)
    };
    let ws = outline(&m.workspace);
    chart
        .draw_series(std::iter::once(Polygon::new(ws, BLACK.mix(0.03).filled())))
        .map_err(s)?;
    for (b, colour, alpha) in boxes(m) {
        let o = outline(&b);
        chart
            .draw_series(std::iter::once(Polygon::new(
                o.clone(),
                colour.mix(alpha).filled(),
            )))
            .map_err(s)?;
        let mut closed = o;
        closed.push(closed[0]);
        chart
            .draw_series(std::iter::once(PathElement::new(
                closed,
                colour.stroke_width(1),
            )))
            .map_err(s)?;
    }
    let mut paths: Vec<(&str, &Trajectory, RGBColor, u32)> = f
        .plans
        .iter()
        .enumerate()
        .map(|(i, p)| {
            (
                p.label.as_str(),
                &p.traj,
                if i == 0 { PLAN } else { REPLAN },
                2,
            )
        })
        .collect();
    if let Some(fl) = &f.flown {
        paths.push(("flown", &fl.traj, FLOWN, 2));
    }
    for (name, tr, c, w) in paths {
        chart
            .draw_series(LineSeries::new(
                tr.p.iter().map(|p| pick(*p)),
                c.stroke_width(w),
            ))
            .map_err(s)?
            .label(name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 15, y)], c.stroke_width(2)));
    }
    if let Some(p) = f.plans.first().and_then(|p| p.traj.p.first()) {
        chart
            .draw_series(std::iter::once(Circle::new(pick(*p), 4, PLAN.filled())))
            .map_err(s)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(s)?;
    Ok(())
}

/// A time plot: curves, horizontal limit lines, and shaded task windows.
fn series<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    span: (f64, f64),
    lines: &[Line],
    limits: &[f64],
    windows: &[(f64, f64, RGBColor)],
    cut: Option<f64>,
) -> R<()> {
    let all = lines
        .iter()
        .flat_map(|l| l.pts.iter().map(|p| p.1))
        .chain(limits.iter().copied())
        .filter(|v| v.is_finite());
    let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| {
        (a.0.min(v), a.1.max(v))
    });
    let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
    let pad = ((hi - lo) * 0.08).max(0.05);
    let (t0, t1) = span;
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(45)
        .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))
        .map_err(s)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .light_line_style(WHITE)
        .draw()
        .map_err(s)?;
    for (a, b, c) in windows {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(*a, lo - pad), (*b, hi + pad)],
                c.mix(0.12).filled(),
            )))
            .map_err(s)?;
    }
    for v in limits {
        chart
            .draw_series(LineSeries::new([(t0, *v), (t1, *v)], LIMIT.stroke_width(1)))
            .map_err(s)?;
    }
    if let Some(c) = cut {
        // Where the flown part ends.
        chart
            .draw_series(LineSeries::new(
                [(c, lo - pad), (c, hi + pad)],
                BLACK.stroke_width(1),
            ))
            .map_err(s)?
            .label(format!("the flown part ends ({c:.2} s)"))
            .legend(|(x, y)| PathElement::new([(x, y), (x + 15, y)], BLACK.stroke_width(1)));
    }
    let mut legend = cut.is_some();
    for l in lines {
        let c = l.color;
        let w = l.width;
        let drawn = chart
            .draw_series(LineSeries::new(l.pts.iter().copied(), c.stroke_width(w)))
            .map_err(s)?;
        if !l.name.is_empty() {
            legend = true;
            drawn
                .label(l.name.as_str())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 15, y)], c.stroke_width(2)));
        }
    }
    if legend {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(s)?;
    }
    Ok(())
}

/// The curve of `f` over a trajectory starting at `t0`.
fn over(tr: &Trajectory, t0: f64, f: impl Fn(usize) -> f64) -> Vec<(f64, f64)> {
    (0..tr.len())
        .map(|k| (t0 + k as f64 * tr.dt, f(k)))
        .collect()
}

fn axis(v: Enu, i: usize) -> f64 {
    v.to_array()[i]
}

/// Per-axis curves of `pick` (velocity or acceleration): the flown trajectory solid, the
/// plans thin and light.
fn per_axis(f: &Figure, pick: fn(&Trajectory) -> &Vec<Enu>) -> Vec<Line> {
    let mut out = Vec::new();
    let names = ["x", "y", "z"];
    let flown = f.flown.as_ref().map(|fl| &fl.traj);
    for (j, p) in f.plans.iter().enumerate() {
        for (i, c) in AXES.iter().enumerate() {
            let name = if flown.is_none() && j == 0 {
                names[i].to_string()
            } else if j == 0 && i == 0 {
                "planned".to_string()
            } else {
                String::new()
            };
            let c = if flown.is_some() {
                RGBColor(
                    (c.0 as u16 * 2 / 5 + 150) as u8,
                    (c.1 as u16 * 2 / 5 + 150) as u8,
                    (c.2 as u16 * 2 / 5 + 150) as u8,
                )
            } else {
                *c
            };
            let v = pick(&p.traj);
            let w = if flown.is_some() { 1 } else { 2 };
            out.push(line(&name, over(&p.traj, p.t0, |k| axis(v[k], i)), c, w));
        }
    }
    if let Some(tr) = flown {
        let v = pick(tr);
        for (i, c) in AXES.iter().enumerate() {
            out.push(flight(line(
                &format!("flown {}", names[i]),
                over(tr, 0.0, |k| axis(v[k], i)),
                *c,
                2,
            )));
        }
    }
    out
}

/// The task windows of the figure's schedule, shaded in the time plots: up to where the
/// flight ends when it ends early.
fn windows(f: &Figure) -> Vec<(f64, f64, RGBColor)> {
    let m = &f.mission;
    let dt = m.timing.sample_time;
    let until = f.cut().unwrap_or(f64::INFINITY);
    f.score
        .schedule
        .iter()
        .filter_map(|sch| {
            let c = match sch.task {
                Task::Handover(_) => HANDOVER,
                _ => STATION,
            };
            let a = sch.start as f64 * dt;
            let b = match sch.task {
                Task::End(_) => m.timing.horizon,
                _ => a + sch.task.dwell(m) as f64 * dt,
            };
            (a < until).then_some((a, b.min(until), c))
        })
        .collect()
}

/// The time plots of `f`, in the figure's order.
pub fn time_panels(f: &Figure) -> Vec<TimePanel> {
    let m = &f.mission;
    let lim = |l: [f64; 3]| l.iter().flat_map(|x| [*x, -*x]).collect::<Vec<f64>>();
    let panel = |title: &str, lines, limits, tasks| TimePanel {
        title: title.to_string(),
        lines,
        limits,
        tasks,
    };
    let mut out = vec![
        panel(
            "velocity [m/s] and limits",
            per_axis(f, |t| &t.v),
            lim(m.vehicle.max_velocity),
            true,
        ),
        panel(
            "acceleration [m/s²] and limits",
            per_axis(f, |t| &t.a),
            lim(m.vehicle.max_acceleration),
            true,
        ),
        panel(
            "robustness of each task's box [m] (clipped at -1)",
            task_lines(f),
            vec![0.0],
            true,
        ),
    ];
    if !f.error.is_empty() {
        out.push(panel(
            "position error, flown vs plan [m]",
            vec![flight(line("error", f.error.clone(), FLOWN, 2))],
            vec![0.0],
            true,
        ));
    }
    if !f.monitor.is_empty() {
        let clip = |v: f64| v.clamp(-1.0, 1.5);
        let pick = |g: fn(&super::MonitorPoint) -> Option<f64>| {
            f.monitor
                .iter()
                .filter_map(|x| g(x).map(|v| (x.t, clip(v))))
                .collect::<Vec<_>>()
        };
        let mut lines = vec![
            flight(line(
                "interval low",
                pick(|x| x.lo),
                RGBColor(40, 70, 200),
                2,
            )),
            flight(line(
                "interval high",
                pick(|x| x.hi),
                RGBColor(200, 40, 40),
                2,
            )),
            flight(line("predicted rho", pick(|x| x.predicted), FLOWN, 2)),
        ];
        match &f.flown {
            Some(super::FlownPath { rho: Some(rho), .. }) => lines.push(flight(line(
                &format!("flown rho {rho:.3}"),
                vec![(0.0, *rho), (m.timing.horizon, *rho)],
                BLACK,
                1,
            ))),
            // Ended early: the bound on rho from the flown part, drawn as far as it went.
            Some(fl) if fl.interval.1.is_finite() => lines.push(flight(line(
                &format!("flown part: rho <= {:.3}", fl.interval.1),
                vec![(0.0, clip(fl.interval.1)), (fl.end(), clip(fl.interval.1))],
                BLACK,
                1,
            ))),
            _ => {}
        }
        out.push(panel(
            "live robust satisfaction interval [m] (clipped)",
            lines,
            vec![0.0],
            true,
        ));
    }
    if let Some(e) = &f.energy {
        // The seed's figure 2: |a_k|² over time, normalized by the largest of both.
        let top = e
            .iter()
            .flat_map(|(_, tr, _)| tr.a.iter().map(|a| a.norm().powi(2)))
            .fold(0.0f64, f64::max)
            .max(1e-12);
        let colours = [RGBColor(200, 40, 40), RGBColor(40, 70, 200)];
        let lines: Vec<Line> = e
            .iter()
            .zip(colours)
            .map(|((name, tr, t0), c)| {
                line(name, over(tr, *t0, |k| tr.a[k].norm().powi(2) / top), c, 2)
            })
            .collect();
        out.push(panel(
            "energy profile |a|², normalized (the seed's fig. 2)",
            lines,
            Vec::new(),
            false,
        ));
    }
    out
}

/// Draws `f` on `root`.
pub fn figure<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, f: &Figure) -> R<()> {
    fonts();
    root.fill(&WHITE).map_err(s)?;
    let root = root.titled(&f.title, ("sans-serif", 22)).map_err(s)?;
    let span = (0.0, f.mission.timing.horizon);
    let windows = windows(f);
    let w = &windows;
    let cut = f.cut();
    let mut panels: Vec<Panel<'_, DB>> = Vec::new();
    panels.push(Box::new(|a| {
        view(a, f, "top view", |p| (p.x, p.y), ("x [m]", "y [m]"))
    }));
    panels.push(Box::new(|a| {
        view(a, f, "side view", |p| (p.x, p.z), ("x [m]", "z [m]"))
    }));
    panels.push(Box::new(|a| {
        view(a, f, "front view", |p| (p.y, p.z), ("y [m]", "z [m]"))
    }));
    for p in time_panels(f) {
        panels.push(Box::new(move |a| {
            let (shade, mark): (&[_], _) = if p.tasks { (w, cut) } else { (&[], None) };
            series(a, &p.title, span, &p.lines, &p.limits, shade, mark)
        }));
    }
    let rows = panels.len().div_ceil(3);
    let cells = root.split_evenly((rows, 3));
    for (p, c) in panels.iter().zip(cells.iter()) {
        p(c)?;
    }
    root.present().map_err(s)?;
    Ok(())
}

/// Each task's box robustness (and safety) along the flown trajectory, else the first plan.
fn task_lines(f: &Figure) -> Vec<Line> {
    let m = &f.mission;
    let (tr, t0, from_flight) = match (&f.flown, f.plans.first()) {
        (Some(fl), _) => (&fl.traj, 0.0, true),
        (None, Some(p)) => (&p.traj, p.t0, false),
        (None, None) => return Vec::new(),
    };
    let palette = [
        HANDOVER,
        STATION,
        RGBColor(200, 120, 0),
        RGBColor(150, 0, 150),
        RGBColor(0, 150, 150),
        BODY,
    ];
    let mut lines: Vec<Line> = f
        .score
        .schedule
        .iter()
        .enumerate()
        .map(|(i, sch)| {
            let b = sch.task.region(m);
            Line {
                flight: from_flight,
                ..line(
                    &format!("{} {}", sch.task.kind(), sch.task.name(m)),
                    over(tr, t0, |k| b.robustness(tr.p[k]).max(-1.0)),
                    palette[i % palette.len()],
                    2,
                )
            }
        })
        .collect();
    let keep: Vec<Box3> = m.keep_out().into_iter().map(|(_, b)| b).collect();
    lines.push(Line {
        flight: from_flight,
        ..line(
            "safety",
            over(tr, t0, |k| {
                let p = tr.p[k];
                keep.iter()
                    .fold(m.workspace.robustness(p), |s, b| s.min(-b.robustness(p)))
                    .min(1.5)
            }),
            BLACK,
            2,
        )
    });
    lines
}

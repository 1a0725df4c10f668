//! The time plots of a figure: velocity and acceleration per axis against their limits,
//! each task's robustness, from a log the position error and the live interval, and the
//! energy profile; with the task windows shaded, a line where each replan took over (in its
//! version's colour), where the flight was aborted or held, and where the flown part ends.

use super::clip::{stroke, Chart};
use super::draw::{
    flight, line, plan_colour, s, Area, Line, Target, AXES, BODY, FLOWN, HALT, HANDOVER, LIMIT, R,
    STATION,
};
use super::{Figure, FlownPath, MonitorPoint};
use crate::mission::Box3;
use crate::spec::{Task, Trajectory};
use plotters::coord::Shift;
use plotters::prelude::*;

/// A time plot of the figure: title, curves, horizontal limit lines, and whether it shows
/// the flight's times (the task windows, the replans, the halts, the end).
pub struct TimePanel {
    pub(super) title: String,
    pub(super) lines: Vec<Line>,
    limits: Vec<f64>,
    tasks: bool,
}

/// What every time plot of a figure shares: the time axis and the times marked on it.
pub(super) struct Context {
    span: (f64, f64),
    /// The task windows: start, end, colour.
    windows: Vec<(f64, f64, RGBColor)>,
    /// Where the flown part ends, when it ends early.
    cut: Option<f64>,
    /// Where each replan took over, in its colour.
    takeovers: Vec<(f64, RGBColor)>,
    /// Where the flight was aborted or held.
    halts: Vec<f64>,
}

impl Context {
    /// The context of `f`'s time plots.
    pub(super) fn of(f: &Figure) -> Self {
        Context {
            span: (0.0, f.mission.timing.horizon),
            windows: windows(f),
            cut: f.cut(),
            takeovers: f
                .plans
                .iter()
                .enumerate()
                .skip(1)
                .map(|(i, p)| (p.t0, plan_colour(i)))
                .collect(),
            halts: f.halts.iter().filter_map(|h| h.t).collect(),
        }
    }
}

/// A vertical line at `t` across the whole chart.
fn vertical<DB: DrawingBackend>(
    chart: &Chart<'_, DB>,
    t: f64,
    style: ShapeStyle,
    target: Target,
) -> R<()> {
    let y = chart.y_range();
    stroke(chart, &[(t, y.start), (t, y.end)], style, target).map(|_| ())
}

/// A legend entry of `chart`, a line of colour `c` (the series it names is drawn apart).
fn legend<DB: DrawingBackend>(chart: &mut Chart<'_, DB>, name: &str, c: RGBColor, w: u32) -> R<()> {
    chart
        .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
        .map_err(s)?
        .label(name)
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 15, y)], c.stroke_width(w)));
    Ok(())
}

/// Draws time plot `p` with what its figure's time plots share; returns its plotting area.
pub(super) fn series<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &TimePanel,
    ctx: &Context,
    target: Target,
) -> R<Area> {
    let all = p
        .lines
        .iter()
        .flat_map(|l| l.pts.iter().map(|p| p.1))
        .chain(p.limits.iter().copied())
        .filter(|v| v.is_finite());
    let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| {
        (a.0.min(v), a.1.max(v))
    });
    let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
    let pad = ((hi - lo) * 0.08).max(0.05);
    let (t0, t1) = ctx.span;
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 18))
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
    let (windows, cut): (&[_], _) = if p.tasks {
        (&ctx.windows, ctx.cut)
    } else {
        (&[], None)
    };
    for (a, b, c) in windows {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(a.max(t0), lo - pad), (b.min(t1), hi + pad)],
                c.mix(0.12).filled(),
            )))
            .map_err(s)?;
    }
    for v in &p.limits {
        stroke(&chart, &[(t0, *v), (t1, *v)], LIMIT.stroke_width(1), target)?;
    }
    if p.tasks {
        for (t, c) in &ctx.takeovers {
            vertical(&chart, *t, c.stroke_width(1), target)?;
        }
    }
    if let Some(c) = cut {
        // Where the flown part ends.
        vertical(&chart, c, BLACK.stroke_width(1), target)?;
        legend(
            &mut chart,
            &format!("the flown part ends ({c:.2} s)"),
            BLACK,
            1,
        )?;
    }
    let mut shown = cut.is_some();
    for l in &p.lines {
        let drawn = stroke(&chart, &l.pts, l.color.stroke_width(l.width), target)?;
        if drawn && !l.name.is_empty() {
            shown = true;
            legend(&mut chart, &l.name, l.color, 2)?;
        }
    }
    if p.tasks {
        for t in &ctx.halts {
            vertical(&chart, *t, HALT.stroke_width(2), target)?;
        }
    }
    if shown {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(s)?;
    }
    Ok(chart.plotting_area().get_pixel_range())
}

/// The curve of `f` over a trajectory starting at `t0`.
fn over(tr: &Trajectory, t0: f64, f: impl Fn(usize) -> f64) -> Vec<(f64, f64)> {
    (0..tr.len())
        .map(|k| (t0 + k as f64 * tr.dt, f(k)))
        .collect()
}

fn axis(v: crate::coord::Enu, i: usize) -> f64 {
    v.to_array()[i]
}

/// Per-axis curves of `pick` (velocity or acceleration): the flown trajectory solid, the
/// plans thin and light.
fn per_axis(f: &Figure, pick: fn(&Trajectory) -> &Vec<crate::coord::Enu>) -> Vec<Line> {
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

/// The live monitor's curves: its interval, its prediction, and the flown `rho` (or the
/// bound of the flown part).
fn monitor_lines(f: &Figure) -> Vec<Line> {
    let clip = |v: f64| v.clamp(-1.0, 1.5);
    let pick = |g: fn(&MonitorPoint) -> Option<f64>| {
        f.monitor
            .iter()
            .filter_map(|x| g(x).map(|v| (x.t, clip(v))))
            .collect::<Vec<_>>()
    };
    let mut lines = vec![
        flight(line("interval low", pick(|x| x.lo), AXES[2], 2)),
        flight(line("interval high", pick(|x| x.hi), AXES[0], 2)),
        flight(line("predicted rho", pick(|x| x.predicted), FLOWN, 2)),
    ];
    match &f.flown {
        Some(FlownPath { rho: Some(rho), .. }) => lines.push(flight(line(
            &format!("flown rho {rho:.3}"),
            vec![(0.0, *rho), (f.mission.timing.horizon, *rho)],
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
    lines
}

/// The flown `|a|²` is drawn up to this many times the plans' largest.
const ENERGY_CLIP: f64 = 2.0;

/// The energy profile's curves (the seed's figure 2): `|a_k|²` over time of both plans
/// compared, normalized by their largest, and the flown one on the same scale.
fn energy_lines(f: &Figure) -> Vec<Line> {
    let Some(e) = &f.energy else {
        return Vec::new();
    };
    let sq = |tr: &Trajectory, k: usize| tr.a[k].norm().powi(2);
    let top = e
        .iter()
        .flat_map(|(_, tr, _)| (0..tr.len()).map(move |k| sq(tr, k)))
        .fold(0.0f64, f64::max)
        .max(1e-12);
    let mut lines = Vec::new();
    if let Some(fl) = &f.flown {
        let tr = &fl.traj;
        let pts = over(tr, 0.0, |k| sq(tr, k) / top);
        let clipped = pts.iter().any(|p| p.1 > ENERGY_CLIP);
        let span = match fl.rho {
            Some(_) => String::new(),
            None => format!(" over 0–{:.2} s", fl.end()),
        };
        let note = if clipped {
            format!(" (clipped at {ENERGY_CLIP})")
        } else {
            String::new()
        };
        let pts = pts
            .into_iter()
            .map(|(t, v)| (t, v.min(ENERGY_CLIP)))
            .collect();
        let name = format!("flown: E = {:.2}{span}{note}", fl.energy);
        lines.push(flight(line(&name, pts, FLOWN, 1)));
    }
    let colours = [AXES[0], AXES[2]];
    lines.extend(
        e.iter()
            .zip(colours)
            .map(|((name, tr, t0), c)| line(name, over(tr, *t0, |k| sq(tr, k) / top), c, 2)),
    );
    lines
}

impl TimePanel {
    /// A panel of curves against the mission's time, with horizontal lines at `limits`, the
    /// task windows not shaded.
    pub(super) fn new(title: &str, lines: Vec<Line>, limits: Vec<f64>) -> Self {
        TimePanel {
            title: title.to_string(),
            lines,
            limits,
            tasks: false,
        }
    }
}

/// The safety margin on mission `m` at a position: the workspace's robustness, and every
/// keep-out box's outside distance (`min(r_W(p), min_O -r_O(p))`), the boxes read once.
pub(super) fn safety_of(m: &crate::mission::Mission) -> impl Fn(crate::coord::Enu) -> f64 + '_ {
    let keep: Vec<Box3> = m.keep_out().into_iter().map(|(_, b)| b).collect();
    move |p| {
        keep.iter()
            .fold(m.workspace.robustness(p), |s, b| s.min(-b.robustness(p)))
    }
}

/// The time plots of `f`, in the figure's order.
pub fn time_panels(f: &Figure) -> Vec<TimePanel> {
    if let Some(fl) = &f.fleet {
        return super::fleet::fleet_panels(f, fl);
    }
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
        out.push(panel(
            "live robust satisfaction interval [m] (clipped)",
            monitor_lines(f),
            vec![0.0],
            true,
        ));
    }
    if f.energy.is_some() {
        out.push(panel(
            "energy profile |a|², normalized (the seed's fig. 2)",
            energy_lines(f),
            Vec::new(),
            false,
        ));
    }
    out
}

/// Each task's box robustness (and safety) along the flown trajectory, else the first plan.
fn task_lines(f: &Figure) -> Vec<Line> {
    let m = &f.mission;
    let (tr, t0, from_flight) = match (&f.flown, f.plans.first()) {
        (Some(fl), _) => (&fl.traj, 0.0, true),
        (None, Some(p)) => (&p.traj, p.t0, false),
        (None, None) => return Vec::new(),
    };
    let safety = safety_of(m);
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
    lines.push(Line {
        flight: from_flight,
        ..line(
            "safety",
            over(tr, t0, |k| safety(tr.p[k]).min(1.5)),
            BLACK,
            2,
        )
    });
    lines
}

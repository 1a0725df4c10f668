//! Pictures of a plan: top and side views of the site with every box and the path, and time
//! plots of speed and acceleration against their limits and of each task's robustness.
//!
//! Drawn with plotters' SVG backend (text stays text, no fonts needed).

use crate::mission::{Box3, Enu, Mission};
use crate::spec::{Score, Task, Trajectory};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Why a picture could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw {path}: {message}")]
pub struct PlotError {
    /// The file.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

const GREY: RGBColor = RGBColor(120, 120, 120);
const BODY: RGBColor = RGBColor(150, 100, 60);
const BEHIND: RGBColor = RGBColor(220, 60, 60);
const HANDOVER: RGBColor = RGBColor(40, 160, 60);
const APPROACH: RGBColor = RGBColor(140, 210, 120);
const STATION: RGBColor = RGBColor(50, 90, 220);
const PATH: RGBColor = RGBColor(20, 20, 20);
const LIMIT: RGBColor = RGBColor(128, 128, 128);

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
    let c = m.workspace.corners();
    let pts: Vec<(f64, f64)> = c.iter().map(|p| pick(*p)).collect();
    let (x0, x1) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.0), a.1.max(p.0))
    });
    let (y0, y1) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.1), a.1.max(p.1))
    });
    let (mx, my) = ((x1 - x0) * 0.04, (y1 - y0) * 0.04);
    ((x0 - mx, x1 + mx), (y0 - my, y1 + my))
}

fn err(path: &Path) -> impl Fn(String) -> PlotError + '_ {
    move |message| PlotError {
        path: path.display().to_string(),
        message,
    }
}

fn view(
    area: &Area,
    m: &Mission,
    traj: &Trajectory,
    title: &str,
    pick: fn(Enu) -> (f64, f64),
    labels: (&str, &str),
) -> Result<(), String> {
    let ((x0, x1), (y0, y1)) = bounds(m, pick);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(labels.0)
        .y_desc(labels.1)
        .light_line_style(WHITE)
        .draw()
        .map_err(|e| e.to_string())?;
    let outline = |b: &Box3| -> Vec<(f64, f64)> {
        // The footprint (top view) or the side silhouette: the hull of the projected corners.
        let mut pts: Vec<(f64, f64)> = b.corners().iter().map(|p| pick(*p)).collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        pts.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12);
        hull(pts)
    };
    let ws = outline(&m.workspace);
    chart
        .draw_series(std::iter::once(Polygon::new(
            ws.clone(),
            BLACK.mix(0.03).filled(),
        )))
        .map_err(|e| e.to_string())?;
    for (b, colour, alpha) in boxes(m) {
        let o = outline(&b);
        chart
            .draw_series(std::iter::once(Polygon::new(
                o.clone(),
                colour.mix(alpha).filled(),
            )))
            .map_err(|e| e.to_string())?;
        let mut closed = o;
        closed.push(closed[0]);
        chart
            .draw_series(std::iter::once(PathElement::new(
                closed,
                colour.stroke_width(1),
            )))
            .map_err(|e| e.to_string())?;
    }
    chart
        .draw_series(LineSeries::new(
            traj.p.iter().map(|p| pick(*p)),
            PATH.stroke_width(2),
        ))
        .map_err(|e| e.to_string())?;
    let start = pick(traj.p[0]);
    chart
        .draw_series(std::iter::once(Circle::new(start, 4, PATH.filled())))
        .map_err(|e| e.to_string())?;
    Ok(())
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

fn series(
    area: &Area,
    title: &str,
    t: &[f64],
    lines: &[(&str, Vec<f64>, RGBColor)],
    limits: &[(f64, RGBColor)],
    windows: &[(f64, f64, RGBColor)],
) -> Result<(), String> {
    let all = lines
        .iter()
        .flat_map(|l| l.1.iter().copied())
        .chain(limits.iter().map(|l| l.0));
    let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| {
        (a.0.min(v), a.1.max(v))
    });
    let pad = ((hi - lo) * 0.08).max(0.05);
    let (t0, t1) = (t[0], *t.last().expect("a trajectory has samples"));
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(45)
        .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .light_line_style(WHITE)
        .draw()
        .map_err(|e| e.to_string())?;
    for (a, b, c) in windows {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(*a, lo - pad), (*b, hi + pad)],
                c.mix(0.12).filled(),
            )))
            .map_err(|e| e.to_string())?;
    }
    for (v, c) in limits {
        chart
            .draw_series(LineSeries::new([(t0, *v), (t1, *v)], c.stroke_width(1)))
            .map_err(|e| e.to_string())?;
    }
    for (name, ys, c) in lines {
        chart
            .draw_series(LineSeries::new(
                t.iter().copied().zip(ys.iter().copied()),
                c.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label(*name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 15, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// Draws `traj` (scored `score`) on mission `m` to an SVG file.
///
/// # Errors
/// The file cannot be written.
pub fn plan_svg(
    m: &Mission,
    traj: &Trajectory,
    score: &Score,
    path: &Path,
) -> Result<(), PlotError> {
    let e = err(path);
    let root = SVGBackend::new(path, (1500, 1000)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
    let root = root
        .titled(
            &format!("mission \"{}\": rho = {:.3} m", m.name, score.rho),
            ("sans-serif", 22),
        )
        .map_err(|x| e(x.to_string()))?;
    let cells = root.split_evenly((2, 3));
    view(
        &cells[0],
        m,
        traj,
        "top view",
        |p| (p.x, p.y),
        ("x [m]", "y [m]"),
    )
    .map_err(&e)?;
    view(
        &cells[1],
        m,
        traj,
        "side view",
        |p| (p.x, p.z),
        ("x [m]", "z [m]"),
    )
    .map_err(&e)?;
    view(
        &cells[2],
        m,
        traj,
        "front view",
        |p| (p.y, p.z),
        ("y [m]", "z [m]"),
    )
    .map_err(&e)?;
    let dt = m.timing.sample_time;
    let t0 = (m.timing.n + 1 - traj.len()) as f64 * dt;
    let t: Vec<f64> = (0..traj.len()).map(|k| t0 + k as f64 * dt).collect();
    let axis = |f: fn(&Enu) -> f64, v: &[Enu]| v.iter().map(f).collect::<Vec<f64>>();
    let colours = [
        RGBColor(200, 40, 40),
        RGBColor(40, 150, 40),
        RGBColor(40, 70, 200),
    ];
    let vmax = m.vehicle.max_velocity;
    let amax = m.vehicle.max_acceleration;
    let per_axis = |v: &[Enu]| {
        vec![
            ("x", axis(|p| p.x, v), colours[0]),
            ("y", axis(|p| p.y, v), colours[1]),
            ("z", axis(|p| p.z, v), colours[2]),
        ]
    };
    let lim = |l: [f64; 3]| {
        l.iter()
            .flat_map(|x| [(*x, LIMIT), (-*x, LIMIT)])
            .collect::<Vec<(f64, RGBColor)>>()
    };
    // Task windows of the schedule, shaded in the time plots.
    let windows: Vec<(f64, f64, RGBColor)> = score
        .schedule
        .iter()
        .map(|s| {
            let c = match s.task {
                Task::Handover(_) => HANDOVER,
                _ => STATION,
            };
            let a = t0 + s.start as f64 * dt;
            let b = match s.task {
                Task::End(_) => t0 + m.timing.n as f64 * dt,
                _ => a + s.task.dwell(m) as f64 * dt,
            };
            (a, b, c)
        })
        .collect();
    series(
        &cells[3],
        "velocity [m/s] and limits",
        &t,
        &per_axis(&traj.v),
        &lim(vmax),
        &windows,
    )
    .map_err(&e)?;
    let acc: Vec<Enu> = traj.a.clone();
    series(
        &cells[4],
        "acceleration [m/s²] and limits",
        &t,
        &per_axis(&acc),
        &lim(amax),
        &windows,
    )
    .map_err(&e)?;
    let mut lines: Vec<(&str, Vec<f64>, RGBColor)> = Vec::new();
    let names: Vec<String> = score
        .schedule
        .iter()
        .map(|s| format!("{} {}", s.task.kind(), s.task.name(m)))
        .collect();
    let palette = [
        HANDOVER,
        STATION,
        RGBColor(200, 120, 0),
        RGBColor(150, 0, 150),
        RGBColor(0, 150, 150),
        BODY,
    ];
    for (i, s) in score.schedule.iter().enumerate() {
        let b = match s.task {
            Task::Handover(q) => m.operators[q].handover,
            Task::Refill(r) | Task::End(r) => m.stations[r].region,
        };
        let r: Vec<f64> = traj.p.iter().map(|p| b.robustness(*p).max(-1.0)).collect();
        lines.push((names[i].as_str(), r, palette[i % palette.len()]));
    }
    let safety: Vec<f64> = {
        let keep: Vec<Box3> = m.keep_out().into_iter().map(|(_, b)| b).collect();
        traj.p
            .iter()
            .map(|p| {
                keep.iter()
                    .fold(m.workspace.robustness(*p), |s, b| s.min(-b.robustness(*p)))
                    .min(1.5)
            })
            .collect()
    };
    lines.push(("safety", safety, BLACK));
    series(
        &cells[5],
        "robustness of each task's box [m] (clipped at -1)",
        &t,
        &lines,
        &[(0.0, LIMIT)],
        &windows,
    )
    .map_err(&e)?;
    root.present().map_err(|x| e(x.to_string()))?;
    Ok(())
}

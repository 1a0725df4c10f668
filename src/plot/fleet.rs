//! The picture of a fleet's flight (`plot FLEET-LOG.mcap`) or plan (`plan FLEET --svg`): the
//! site's views with every vehicle's path in its own colour and where it started, and time
//! plots of the separation of every pair against `D` (`|p_i(k) - p_j(k)| - D`,
//! docs/semantics.md, "Fleets": below 0 is closer than allowed), each vehicle's safety
//! margin and, flown, its position error against its plan.

use super::draw::{flight, line, plan_colour, Line, FLOWN};
use super::series::TimePanel;
use super::Figure;
use crate::coord::Enu;
use crate::mission::Fleet;
use crate::review::FleetLogSummary;
use crate::spec::{FleetScore, Method, Score, Trajectory};
use plotters::style::RGBColor;

/// The vehicles of a fleet's figure.
#[derive(Clone, Debug)]
pub struct FleetTracks {
    /// Each vehicle, in the fleet's order.
    pub tracks: Vec<Track>,
    /// `D`, metres.
    pub separation: f64,
    /// Whether the paths are flown (a log's) rather than planned.
    pub flown: bool,
}

/// One vehicle of a fleet's figure.
#[derive(Clone, Debug)]
pub struct Track {
    /// Its name.
    pub name: String,
    /// Its positions on the mission's grid from mission time 0: flown (held at its last
    /// beyond where they stop) or planned.
    pub p: Vec<Enu>,
    /// Its position error against its plan over mission time: (t, m).
    pub error: Vec<(f64, f64)>,
}

/// The colour of the fleet's `i`-th vehicle: the flown orange for the first, then the plan
/// palette's (no plans are drawn in a fleet's figure).
pub(super) fn vehicle_colour(i: usize) -> RGBColor {
    if i == 0 {
        FLOWN
    } else {
        plan_colour(i)
    }
}

/// The colour of the `k`-th pair of a fleet of `n`: near black for the first, then colours
/// no vehicle has.
fn pair_colour(k: usize, n: usize) -> RGBColor {
    if k == 0 {
        plan_colour(0)
    } else {
        plan_colour(n + k)
    }
}

/// The figure of a fleet's log, as [`FleetLogSummary`] reads it.
pub fn fleet_figure(s: &FleetLogSummary) -> Figure {
    let paths = s.paths.clone().unwrap_or_default();
    let tracks = s
        .names
        .iter()
        .zip(&s.vehicles)
        .enumerate()
        .map(|(i, (name, v))| Track {
            name: name.clone(),
            p: paths.get(i).cloned().unwrap_or_default(),
            error: v.log.flown.iter().map(|x| (x.t, x.error)).collect(),
        })
        .collect();
    let title = match &s.flown {
        Some(f) => format!(
            "flight of fleet \"{}\": flown {}",
            s.fleet.site().name,
            score_text(f)
        ),
        None => format!(
            "flight of fleet \"{}\": not every vehicle has flown samples",
            s.fleet.site().name
        ),
    };
    of_tracks(&s.fleet, title, tracks, s.flown.as_ref(), true)
}

/// The figure of fleet `f`'s plan: each vehicle's trajectory `trajs[v]`, scored `score`.
pub fn planned_fleet_figure(f: &Fleet, trajs: &[&Trajectory], score: &FleetScore) -> Figure {
    let tracks = f
        .vehicles
        .iter()
        .zip(trajs)
        .map(|(v, t)| Track {
            name: v.name.clone(),
            p: t.p.clone(),
            error: Vec::new(),
        })
        .collect();
    let title = format!("plan of fleet \"{}\": {}", f.site().name, score_text(score));
    of_tracks(f, title, tracks, Some(score), false)
}

/// `rho = 0.190 m, Sep = 1.005 m` (`>=` for a bound).
fn score_text(f: &FleetScore) -> String {
    format!(
        "rho {} {:.3} m, Sep = {:.3} m",
        if f.exact { "=" } else { ">=" },
        f.rho,
        f.separation.map_or(f64::INFINITY, |x| x.0)
    )
}

/// A fleet's figure of `tracks`.
fn of_tracks(
    f: &Fleet,
    title: String,
    tracks: Vec<Track>,
    score: Option<&FleetScore>,
    flown: bool,
) -> Figure {
    // No task windows are shaded: each vehicle's are in its own picture.
    let score = Score {
        rho: score.map_or(f64::NAN, |s| s.rho),
        safety: f64::NAN,
        safety_at: 0,
        tasks: score.map_or(f64::NAN, |s| s.tasks),
        schedule: Vec::new(),
        method: Method::Exact,
    };
    Figure {
        title,
        mission: f.site().clone(),
        plans: Vec::new(),
        flown: None,
        score,
        error: Vec::new(),
        monitor: Vec::new(),
        energy: None,
        halts: Vec::new(),
        fleet: Some(FleetTracks {
            tracks,
            separation: f.separation,
            flown,
        }),
    }
}

/// The time plots of a fleet's figure: the separation of every pair, each vehicle's safety,
/// each vehicle's position error (when logged).
pub(super) fn fleet_panels(f: &Figure, fl: &FleetTracks) -> Vec<TimePanel> {
    let m = &f.mission;
    let dt = m.timing.sample_time;
    let t = &fl.tracks;
    // Curves of a flight are the flight's.
    let mark = |l: Line| if fl.flown { flight(l) } else { l };
    let mut pairs = Vec::new();
    for i in 0..t.len() {
        for j in i + 1..t.len() {
            let pts = t[i]
                .p
                .iter()
                .zip(&t[j].p)
                .enumerate()
                .map(|(k, (a, b))| (k as f64 * dt, (*a - *b).norm() - fl.separation))
                .collect();
            let name = format!("{}–{}", t[i].name, t[j].name);
            pairs.push(flight(line(
                &name,
                pts,
                pair_colour(pairs.len(), t.len()),
                2,
            )));
        }
    }
    let per_vehicle = |value: &dyn Fn(&Track) -> Vec<(f64, f64)>| -> Vec<Line> {
        t.iter()
            .enumerate()
            .map(|(i, tr)| mark(line(&tr.name, value(tr), vehicle_colour(i), 2)))
            .collect()
    };
    let safety_at = super::series::safety_of(m);
    let safety = per_vehicle(&|tr: &Track| {
        tr.p.iter()
            .enumerate()
            .map(|(k, p)| (k as f64 * dt, safety_at(*p).min(1.5)))
            .collect()
    });
    let mut out = vec![
        TimePanel::new(
            &format!("separation of each pair minus D = {} m [m]", fl.separation),
            pairs,
            vec![0.0],
        ),
        TimePanel::new(
            "safety margin of each vehicle [m] (clipped at 1.5)",
            safety,
            vec![0.0],
        ),
    ];
    if t.iter().any(|tr| !tr.error.is_empty()) {
        out.push(TimePanel::new(
            "position error of each vehicle, flown vs plan [m]",
            per_vehicle(&|tr: &Track| tr.error.clone()),
            vec![0.0],
        ));
    }
    out
}

//! Pictures of a plan or a flight, to SVG and PNG: top, side and front views of the site with
//! every box (named after its obstacle, operator or station), the plans (each version in a
//! colour of its own) and the flown path, and where the flight was aborted or held; time
//! plots of velocity and acceleration against their limits, each task's robustness, the
//! position error and the live robust satisfaction interval (from a log); and the energy
//! profile of the seed's figure 2: `|a_k|²` over time, normalized, for a plan with the energy
//! term and one without, and the flown one beside them. A key under the title says what each
//! colour and mark means.
//!
//! A [`Figure`] holds what is drawn; [`plan_figure`], [`log_figure`] and [`planned_figure`]
//! make one from what [`crate::review`] computed (the scores, the plans a log took, the
//! comparison plan, the halts), and [`write`] draws it to a file whose extension says the
//! format (`.svg`, `.png`; both when it has none). A flight that stops before the horizon (a
//! log cut short or damaged) is drawn as far as it went: its path, its curves and the log's
//! error and monitor end there, a line marks the end in the time plots, and the title gives
//! the span and the robust satisfaction interval instead of one `rho`.
//!
//! Nothing is drawn outside its panel: every line is cut to its panel's axis ranges, and a
//! bitmap draws wide lines segment by segment (`clip.rs` says why).

mod clip;
mod draw;
mod fleet;
mod key;
mod output;
mod series;
#[cfg(test)]
mod tests;
mod view;

pub use draw::DrawError;
pub use fleet::{fleet_figure, planned_fleet_figure, FleetTracks, Track};
pub use output::{write, write_both, Format, PlotError};

use crate::mission::Mission;
use crate::review::{Halt, LogReview, LogSummary, PlanReview};
use crate::spec::{Score, Trajectory};

/// A planned path: its label, its first sample's mission time, the trajectory.
#[derive(Clone, Debug)]
pub struct PlannedPath {
    /// E.g. `plan 1`, `replan 2 at 5.20 s`.
    pub label: String,
    /// Mission time of the first sample, s.
    pub t0: f64,
    /// The trajectory.
    pub traj: Trajectory,
}

/// The live monitor at one mission time (`None`: unbounded or not known yet).
#[derive(Clone, Copy, Debug)]
pub struct MonitorPoint {
    /// Mission time, s.
    pub t: f64,
    /// Low end of the robust satisfaction interval, m.
    pub lo: Option<f64>,
    /// High end, m.
    pub hi: Option<f64>,
    /// Predicted rho, m.
    pub predicted: Option<f64>,
}

/// The flown trajectory of a figure.
#[derive(Clone, Debug)]
pub struct FlownPath {
    /// From mission time 0, as far as it was flown (never padded to the horizon).
    pub traj: Trajectory,
    /// Its exact `rho`, when it covers the whole mission.
    pub rho: Option<f64>,
    /// The robust satisfaction interval of the mission over it (`[rho, rho]` when complete).
    pub interval: (f64, f64),
    /// Its energy `E` (of the flown part, when it ends early).
    pub energy: f64,
}

impl FlownPath {
    /// Mission time of its last sample, s.
    pub fn end(&self) -> f64 {
        self.traj.len().saturating_sub(1) as f64 * self.traj.dt
    }
}

/// One curve of a figure's time plots.
#[derive(Clone, Debug)]
pub struct Curve {
    /// The plot's title.
    pub panel: String,
    /// The curve's legend (empty: none).
    pub name: String,
    /// Its points: (mission time, value).
    pub points: Vec<(f64, f64)>,
    /// Whether it is drawn from the flight (the flown trajectory, the logged error and
    /// monitor) rather than from a plan.
    pub flight: bool,
}

/// Everything a picture shows.
#[derive(Clone, Debug)]
pub struct Figure {
    /// The site.
    pub mission: Mission,
    /// The title.
    pub title: String,
    /// The plans, the first one first.
    pub plans: Vec<PlannedPath>,
    /// The flown trajectory (from mission time 0).
    pub flown: Option<FlownPath>,
    /// The schedule shaded in the time plots and the tasks plotted: the flown one when the
    /// flight covers the mission, else the first plan's (shaded only up to where the flight
    /// ends, when it ends early).
    pub score: Score,
    /// Tracking error over mission time: (t, m).
    pub error: Vec<(f64, f64)>,
    /// The live monitor over mission time.
    pub monitor: Vec<MonitorPoint>,
    /// The energy profiles compared: (legend, trajectory, mission time of its first sample).
    pub energy: Option<[(String, Trajectory, f64); 2]>,
    /// Where and when the flight was aborted or held.
    pub halts: Vec<Halt>,
    /// A fleet's vehicles, each in its own colour ([`fleet_figure`]); then the time plots
    /// are the fleet's.
    pub fleet: Option<FleetTracks>,
}

impl Figure {
    /// Where the flown part ends, when the flight stops before the horizon (mission time, s).
    pub fn cut(&self) -> Option<f64> {
        self.flown
            .as_ref()
            .filter(|f| f.rho.is_none())
            .map(FlownPath::end)
    }

    /// Every curve of the time plots, as drawn.
    pub fn curves(&self) -> Vec<Curve> {
        series::time_panels(self)
            .into_iter()
            .flat_map(|p| {
                let title = p.title;
                p.lines.into_iter().map(move |l| Curve {
                    panel: title.clone(),
                    name: l.name,
                    points: l.pts,
                    flight: l.flight,
                })
            })
            .collect()
    }
}

fn t0_of(m: &Mission, tr: &Trajectory) -> f64 {
    (m.timing.n + 1).saturating_sub(tr.len()) as f64 * m.timing.sample_time
}

/// The energy comparison of `traj` (planned with weight `w`) and `other` (weight `w2`).
fn energy_pair(
    m: &Mission,
    (traj, w): (&Trajectory, f64),
    (other, w2): (&Trajectory, f64),
) -> [(String, Trajectory, f64); 2] {
    let (e, e2) = (traj.energy(), other.energy());
    let label = |w: f64, e: f64, vs: f64| {
        let term = if w > 0.0 { "with" } else { "without" };
        let change = if vs > 0.0 {
            format!(" ({:+.0}%)", (e / vs - 1.0) * 100.0)
        } else {
            String::new()
        };
        format!("{term} the energy term (W = {w}): E = {e:.2}{change}")
    };
    // The plan with the energy term says how much it saves against the one without.
    let (vs1, vs2) = if w > 0.0 { (e2, 0.0) } else { (0.0, e) };
    let mut pair = [
        (label(w, e, vs1), traj.clone(), t0_of(m, traj)),
        (label(w2, e2, vs2), other.clone(), t0_of(m, other)),
    ];
    // Without first, as in the seed's figure.
    if w > 0.0 {
        pair.swap(0, 1);
    }
    pair
}

/// The figure of a plan file for mission `m`, as `r` reviews it: the plan, its score, and its
/// energy profile against [`Comparison`](crate::review::Comparison)'s.
pub fn plan_figure(m: &Mission, r: &PlanReview) -> Figure {
    let tr = &r.trajectory;
    let c = &r.comparison;
    Figure {
        title: format!(
            "mission \"{}\": plan rho = {:.3} m, E = {:.2}",
            m.name, r.score.rho, r.energy
        ),
        mission: m.clone(),
        plans: vec![PlannedPath {
            label: "plan".into(),
            t0: t0_of(m, tr),
            traj: tr.clone(),
        }],
        flown: None,
        score: r.score.clone(),
        error: Vec::new(),
        monitor: Vec::new(),
        energy: Some(energy_pair(
            m,
            (tr, r.energy_weight),
            (&c.trajectory, c.energy_weight),
        )),
        halts: Vec::new(),
        fleet: None,
    }
}

/// The figure of a flight log: the plans it took, the flown trajectory, the position error
/// and the live monitor, and the first plan's energy profile against the comparison's, as
/// summary `s` and review `r` give them.
pub fn log_figure(s: &LogSummary, r: &LogReview) -> Figure {
    let m = &s.mission;
    let l = &s.log;
    let plans: Vec<PlannedPath> = r
        .plans
        .iter()
        .map(|p| PlannedPath {
            label: if p.version == 1 {
                "plan 1".into()
            } else {
                format!("replan {} at {:.2} s", p.version, p.taken)
            },
            t0: p.trajectory_t0,
            traj: p.trajectory.clone(),
        })
        .collect();
    let flown = s.flown.as_ref().map(|f| FlownPath {
        traj: f.trajectory().clone(),
        rho: f.rho(),
        interval: f.interval(),
        energy: f.energy(),
    });
    let energy = match (r.plans.first(), &r.comparison) {
        (Some(first), Some(c)) => Some(energy_pair(
            m,
            (&first.trajectory, first.energy_weight),
            (&c.trajectory, c.energy_weight),
        )),
        _ => None,
    };
    let state = match (!l.corrupted.is_empty(), l.truncated.is_some()) {
        (true, true) => " (log corrupted and truncated)",
        (true, false) => " (log corrupted)",
        (false, true) => " (log truncated)",
        (false, false) => "",
    };
    let title = match &flown {
        Some(FlownPath { rho: Some(rho), .. }) => format!(
            "flight of mission \"{}\": flown rho = {rho:.3} m{state}",
            m.name
        ),
        Some(fp) => format!(
            "flight of mission \"{}\": flown 0–{:.2} s of {:.2} s, rho in [{:.3}, {:.3}] m{state}",
            m.name,
            fp.end(),
            m.timing.horizon,
            fp.interval.0,
            fp.interval.1
        ),
        None => format!("mission \"{}\": nothing flown{state}", m.name),
    };
    // A flight that ends early: nothing of it after its end.
    let until = flown
        .as_ref()
        .filter(|f| f.rho.is_none())
        .map_or(f64::INFINITY, |f| f.end() + 1e-9);
    Figure {
        title,
        mission: m.clone(),
        plans,
        flown,
        score: r.score.clone(),
        error: l
            .flown
            .iter()
            .filter(|x| x.t <= until)
            .map(|x| (x.t, x.error))
            .collect(),
        monitor: l
            .monitor
            .iter()
            .filter(|x| x.t <= until)
            .map(|x| MonitorPoint {
                t: x.t,
                lo: x.rho_lo,
                hi: x.rho_hi,
                predicted: x.rho_predicted,
            })
            .collect(),
        energy,
        halts: r.halts.clone(),
        fleet: None,
    }
}

/// The picture of plan `traj` (scored `score`) of mission `m` alone (`plan --svg`): the views
/// and the time plots, no energy comparison.
pub fn planned_figure(m: &Mission, traj: &Trajectory, score: &Score) -> Figure {
    Figure {
        title: format!("mission \"{}\": rho = {:.3} m", m.name, score.rho),
        mission: m.clone(),
        plans: vec![PlannedPath {
            label: "plan".into(),
            t0: t0_of(m, traj),
            traj: traj.clone(),
        }],
        flown: None,
        score: score.clone(),
        error: Vec::new(),
        monitor: Vec::new(),
        energy: None,
        halts: Vec::new(),
        fleet: None,
    }
}

//! The commands that read a mission and answer from it: `check`, `spec`, `tour`, `plan` and
//! `eval`.

use super::exit::{self, bad_input, cannot_write, failure, plan_failure, Exit, Failure};
use clap::ValueEnum;
use handover::flight::say;
use handover::{mission, plot, spec, tour, traj};
use std::io::Write;
use std::path::{Path, PathBuf};

/// `handover check`'s arguments.
#[derive(clap::Args)]
pub struct CheckArgs {
    /// The mission file (TOML, see docs/mission-format.md).
    mission: PathBuf,
    /// Also print every operator's boxes, marking those derived from the shorthand.
    #[arg(long)]
    explain: bool,
}

/// `handover check`: the summary, the shorthand's boxes with `--explain`, exit 3 when the
/// horizon cannot be met.
pub fn check(a: CheckArgs) -> Result<Exit, Failure> {
    let mut out = std::io::stdout().lock();
    let (fleet, bound, unsatisfiable) = mission::check(&a.mission, tour::time_lower_bound)?;
    write!(out, "{}", mission::fleet_summary(&fleet, bound))?;
    if a.explain {
        writeln!(out)?;
        write!(out, "{}", mission::explain(fleet.site()))?;
    }
    out.flush()?;
    for v in &fleet.vehicles {
        for u in tour::unreachable(&v.mission) {
            let who = if fleet.vehicles.len() > 1 {
                format!(" ({})", v.name)
            } else {
                String::new()
            };
            say(format_args!("{}: warning{who}: {u}\n", a.mission.display()));
        }
    }
    if let Some(why) = unsatisfiable {
        say(format_args!("{why}\n"));
        return Ok(Exit::Unsatisfied);
    }
    writeln!(out, "{}: ok", a.mission.display())?;
    Ok(Exit::Success)
}

/// `handover spec`'s arguments.
#[derive(clap::Args)]
pub struct SpecArgs {
    /// The mission file.
    mission: PathBuf,
    /// Break lines longer than this many characters.
    #[arg(long, default_value_t = 100)]
    width: usize,
    /// Write every sequence out for up to this many operators.
    #[arg(long, default_value_t = 4)]
    max_operators: usize,
}

/// `handover spec`: the formula, every sequence written out up to `--max-operators`.
pub fn spec(a: SpecArgs) -> Result<Exit, Failure> {
    let SpecArgs {
        mission: path,
        width,
        max_operators,
    } = a;
    if !(20..=100_000).contains(&width) {
        return Err(bad_input(format!(
            "--width must be 20..100000, not {width}"
        )));
    }
    if max_operators > 6 {
        return Err(bad_input(format!(
            "--max-operators {max_operators}: writing every sequence out is bounded at 6 operators (6! orders and their refills)"
        )));
    }
    let m = mission::load(&path)?;
    // Too many operators to write every sequence: show the tour's.
    let one = if m.operators.len() > max_operators {
        let t = tour::plan(&m, tour::Cost::Time, &tour::TourSettings::default())?;
        traj::tasks_of(&t.tour.stops)
    } else {
        Vec::new()
    };
    let mut out = std::io::stdout().lock();
    write!(out, "{}", spec::spec_text(&m, max_operators, width, &one))?;
    Ok(Exit::Success)
}

/// `handover tour`'s arguments.
#[derive(clap::Args)]
pub struct TourArgs {
    /// The mission file.
    mission: PathBuf,
    /// What to minimize.
    #[arg(long, value_enum, default_value_t = CostArg::Time)]
    cost: CostArg,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

/// `handover tour`: the order, each leg, the total against the horizon (exit 3 when over).
pub fn tour(a: TourArgs) -> Result<Exit, Failure> {
    let fleet = mission::load_fleet(&a.mission)?;
    if fleet.vehicles.len() > 1 {
        if a.cost != CostArg::Time {
            return Err(bad_input(format!(
                "{}: a fleet's tour minimizes its makespan in flight time; --cost distance is for one vehicle",
                a.mission.display()
            )));
        }
        let t = tour::plan_fleet(&fleet, &tour::TourSettings::default())?;
        let mut out = std::io::stdout().lock();
        if a.json {
            writeln!(out, "{}", t.to_json())?;
        } else {
            writeln!(out, "{t}")?;
        }
        return Ok(exit::satisfied(t.fits()));
    }
    let t = tour::plan(fleet.site(), a.cost.into(), &tour::TourSettings::default())?;
    let mut out = std::io::stdout().lock();
    if a.json {
        writeln!(out, "{}", t.to_json())?;
    } else {
        writeln!(out, "{t}")?;
    }
    Ok(exit::satisfied(t.fits()))
}

/// `handover plan`'s arguments.
#[derive(clap::Args)]
pub struct PlanArgs {
    /// The mission file.
    mission: PathBuf,
    /// Weight W of the energy in the objective rho - W E (W >= 0) [default: 0].
    #[arg(long, value_name = "W", allow_negative_numbers = true)]
    energy_weight: Option<f64>,
    /// Least energy subject to rho >= R (metres), instead of rho - W E.
    #[arg(
        long,
        value_name = "R",
        allow_negative_numbers = true,
        conflicts_with = "energy_weight"
    )]
    min_rho: Option<f64>,
    /// Which robustness the optimizer climbs; the reported rho is always the exact one.
    #[arg(long, value_enum, default_value_t = RobustnessArg::Exact)]
    robustness: RobustnessArg,
    /// LSE temperature for `--robustness lse`.
    #[arg(long, default_value_t = 200.0)]
    lse_k: f64,
    /// Stop after the initial trajectory (no optimizer).
    #[arg(long)]
    guess_only: bool,
    /// Write the trajectory CSV here.
    #[arg(long, value_name = "OUT")]
    csv: Option<PathBuf>,
    /// Write the plan file (JSON, read by `fly --plan`) here.
    #[arg(long, value_name = "PLAN.json")]
    out: Option<PathBuf>,
    /// Draw the plan (views of the site, velocity, acceleration, robustness) to this file:
    /// SVG or PNG as its extension says (.svg, .png; none: both OUT.svg and OUT.png).
    #[arg(long, value_name = "OUT.svg|OUT.png")]
    svg: Option<PathBuf>,
    /// Print one JSON object instead of the text report.
    #[arg(long)]
    json: bool,
    /// What the tour minimizes.
    #[arg(long, value_enum, default_value_t = CostArg::Time)]
    cost: CostArg,
}

/// The planner's settings from the flags: the robustness the optimizer climbs, with its
/// iteration budget ([`traj::TrajSettings::with_robustness`]).
impl From<&PlanArgs> for traj::TrajSettings {
    fn from(a: &PlanArgs) -> Self {
        let robustness = match a.robustness {
            RobustnessArg::Exact => traj::Robustness::Exact,
            RobustnessArg::Agm => traj::Robustness::Agm,
            RobustnessArg::Lse => traj::Robustness::Lse { k: a.lse_k },
        };
        traj::TrajSettings {
            energy_weight: a.energy_weight.unwrap_or(0.0),
            min_rho: a.min_rho,
            cost: a.cost.into(),
            ..traj::TrajSettings::default().with_robustness(robustness)
        }
    }
}

/// `handover plan`: the tour, the initial trajectory, the optimizer; the report, and the
/// CSV, plan file and picture when asked.
pub fn plan(a: PlanArgs) -> Result<Exit, Failure> {
    let settings = traj::TrajSettings::from(&a);
    check_lse_k(a.lse_k)?;
    if let Some(p) = &a.svg {
        // Before planning: a name that says no format is refused at once.
        plot::Format::of(p).map_err(|e| bad_input(e.to_string()))?;
    }
    settings.validate().map_err(plan_failure)?;
    let (fleet, bytes) = mission::load_fleet_with_bytes(&a.mission)?;
    if fleet.vehicles.len() > 1 {
        return plan_fleet(&a, &fleet, &settings);
    }
    let m = fleet.site();
    let plan = if a.guess_only {
        traj::plan_guess(m, &settings)
    } else {
        traj::plan(m, &settings)
    };
    let plan = plan.map_err(plan_failure)?;
    let report =
        traj::PlanReport::new(m, &plan, &settings).map_err(|e| bad_input(e.to_string()))?;
    if let Some(p) = &a.csv {
        std::fs::write(p, plan.trajectory.to_csv()).map_err(|e| cannot_write(p, e))?;
    }
    if let Some(p) = &a.out {
        traj::PlanFile::new(m, &bytes, &plan, report.settings_record())
            .write(p)
            .map_err(|e| cannot_write(p, e))?;
    }
    if let Some(p) = &a.svg {
        let fig = plot::planned_figure(m, &plan.trajectory, &plan.score);
        plot::write(&fig, p).map_err(failure)?;
    }
    let mut out = std::io::stdout().lock();
    if a.json {
        writeln!(out, "{}", report.to_json())?;
    } else {
        writeln!(out, "{report}")?;
    }
    Ok(exit::satisfied(report.satisfied()))
}

/// `OUT.csv` for vehicle `name` of a fleet: `OUT-NAME.csv` (the extension kept, if any).
pub fn per_vehicle(path: &Path, name: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    let file = match path.extension() {
        Some(ext) => format!("{stem}-{name}.{}", ext.to_string_lossy()),
        None => format!("{stem}-{name}"),
    };
    path.with_file_name(file)
}

/// `handover plan` of a fleet: the joint tour, each vehicle's trajectory keeping apart from
/// the others', the fleet's score as `eval` reports it, and one CSV per vehicle when asked.
fn plan_fleet(
    a: &PlanArgs,
    fleet: &mission::Fleet,
    s: &traj::TrajSettings,
) -> Result<Exit, Failure> {
    let refuse = |flag: &str| {
        Err(bad_input(format!(
            "{}: {flag} is for one vehicle; a fleet's plan writes one CSV per vehicle (--csv OUT.csv) and draws the fleet (--svg)",
            a.mission.display()
        )))
    };
    if a.guess_only {
        return refuse("--guess-only");
    }
    if a.out.is_some() {
        return refuse("--out");
    }
    if a.cost != CostArg::Time {
        return refuse("--cost distance");
    }
    let plan = traj::plan_fleet(fleet, s).map_err(plan_failure)?;
    let trajs: Vec<spec::Trajectory> = plan.trajectories().into_iter().cloned().collect();
    let ev = spec::evaluate_fleet(fleet, &trajs, &spec::EvalSettings::default())
        .map_err(|e| bad_input(format!("{}: {e}", a.mission.display())))?;
    if let Some(p) = &a.csv {
        for (v, t) in fleet.vehicles.iter().zip(&trajs) {
            let out = per_vehicle(p, &v.name);
            std::fs::write(&out, t.to_csv()).map_err(|e| cannot_write(&out, e))?;
        }
    }
    if let Some(p) = &a.svg {
        let fig = plot::planned_fleet_figure(fleet, &plan.trajectories(), &plan.score);
        plot::write(&fig, p).map_err(failure)?;
    }
    let mut out = std::io::stdout().lock();
    if a.json {
        let mut j = ev.to_json();
        j["tour"] = plan.tour.to_json();
        j["rounds"] = plan.rounds.into();
        j["tour_seconds"] = plan.tour_time.as_secs_f64().into();
        j["trajectory_seconds"] = plan.trajectory_time.as_secs_f64().into();
        writeln!(out, "{j}")?;
    } else {
        writeln!(out, "{}", plan.tour)?;
        writeln!(
            out,
            "planned in {:.2} s: the joint tour {:.3} s, the trajectories {:.2} s ({} round{})",
            (plan.tour_time + plan.trajectory_time).as_secs_f64(),
            plan.tour_time.as_secs_f64(),
            plan.trajectory_time.as_secs_f64(),
            plan.rounds,
            if plan.rounds == 1 { "" } else { "s" }
        )?;
        writeln!(out, "{ev}")?;
    }
    Ok(exit::satisfied(ev.satisfied()))
}

/// `handover eval`'s arguments.
#[derive(clap::Args)]
pub struct EvalArgs {
    /// The mission file.
    mission: PathBuf,
    /// The trajectory (CSV); for a fleet (`[[vehicles]]`, docs/fleet.md), one per vehicle, in
    /// the file's order.
    #[arg(required = true, num_args = 1.., value_name = "TRAJECTORY")]
    trajectories: Vec<PathBuf>,
    /// Print one JSON object instead of the text report.
    #[arg(long)]
    json: bool,
    /// The CSVs are measured flights: score rho and E, do not check the vehicle model.
    #[arg(long)]
    trace: bool,
    /// Temperature of the reported LSE smooth robustness.
    #[arg(long, default_value_t = 200.0)]
    lse_k: f64,
}

/// `handover eval`: the exact score of a trajectory file (one per vehicle of a fleet), exit 3
/// when not satisfied.
pub fn eval(a: EvalArgs) -> Result<Exit, Failure> {
    check_lse_k(a.lse_k)?;
    let fleet = mission::load_fleet(&a.mission)?;
    let names = fleet.names();
    if a.trajectories.len() != names.len() {
        return Err(bad_input(if names.len() == 1 {
            format!(
                "{}: one vehicle flies this mission; give one trajectory, not {}",
                a.mission.display(),
                a.trajectories.len()
            )
        } else {
            format!(
                "{}: a fleet of {} vehicles ({}); give one trajectory per vehicle, in that order, not {}",
                a.mission.display(),
                names.len(),
                names.join(", "),
                a.trajectories.len()
            )
        }));
    }
    let settings = spec::EvalSettings {
        trace: a.trace,
        lse_k: a.lse_k,
    };
    if fleet.vehicles.len() > 1 {
        let mut trajs = Vec::new();
        for t in &a.trajectories {
            trajs.push(spec::Trajectory::read_csv(t)?);
        }
        let ev = spec::evaluate_fleet(&fleet, &trajs, &settings)
            .map_err(|e| bad_input(format!("{}: {e}", a.mission.display())))?;
        let mut out = std::io::stdout().lock();
        if a.json {
            writeln!(out, "{}", ev.to_json())?;
        } else {
            writeln!(out, "{ev}")?;
        }
        return Ok(exit::satisfied(ev.satisfied()));
    }
    let path = &a.trajectories[0];
    let m = &fleet.vehicles[0].mission;
    let traj = spec::Trajectory::read_csv(path)?;
    let ev = spec::evaluate(m, &traj, &settings)
        .map_err(|e| bad_input(format!("{}: {e}", path.display())))?;
    let mut out = std::io::stdout().lock();
    if a.json {
        writeln!(out, "{}", ev.to_json())?;
    } else {
        writeln!(out, "{ev}")?;
    }
    Ok(exit::satisfied(ev.satisfied()))
}

/// `--lse-k` (`plan` and `eval`): a positive temperature, at most 1e6.
fn check_lse_k(lse_k: f64) -> Result<(), Failure> {
    if lse_k.is_finite() && lse_k > 0.0 && lse_k <= 1e6 {
        Ok(())
    } else {
        Err(bad_input(format!(
            "--lse-k must be a positive number, at most 1e6, not {lse_k}"
        )))
    }
}

/// `--robustness`.
#[derive(Clone, Copy, ValueEnum)]
pub enum RobustnessArg {
    /// The exact max-min (default).
    Exact,
    /// The seed's arithmetic-geometric mean robustness.
    Agm,
    /// Log-sum-exp with temperature --lse-k.
    Lse,
}

/// `--cost`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CostArg {
    /// Flight time along obstacle-free paths.
    Time,
    /// Straight-line distance between box centres (the seed's objective).
    Distance,
}

impl From<CostArg> for tour::Cost {
    fn from(c: CostArg) -> Self {
        match c {
            CostArg::Time => tour::Cost::Time,
            CostArg::Distance => tour::Cost::Distance,
        }
    }
}

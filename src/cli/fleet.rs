//! A fleet's `handover demo` and `handover fly` (docs/fleet.md, "Flying"): the fleet's joint
//! plan, one flight per vehicle (each its own link, log and safe state) flown together by
//! [`handover::fleet::fly`]; in the demo, one built-in sim per vehicle, each with its own
//! port, system id and faults (`--gust NAME:...`).

use super::exit::{self, bad_input, cannot_write, failure, plan_failure, Exit, Failure};
use super::fly::{ctrl_c_token, named, DemoCommand, FlyArgs, FlyCommand};
use super::plan::per_vehicle;
use super::sim::personality_name;
use super::{read_key, runtime};
use handover::demo::{self, SimEnd};
use handover::fleet::{FleetReport, FleetSettings};
use handover::flight::{say, FlySettings};
use handover::flightlog::{LogHeader, LogSettings};
use handover::{mission, traj};

/// `handover fly FLEET.toml --connect NAME=URL ...`: one link per vehicle.
pub fn fly(a: FlyCommand, f: mission::Fleet, bytes: Vec<u8>) -> Result<Exit, Failure> {
    let label = a.mission.display().to_string();
    let names: Vec<&str> = f.names();
    refuse_single(&a.fly, &label, &names)?;
    let mut urls: Vec<Option<handover::link::Address>> = vec![None; names.len()];
    for c in &a.connect {
        let Some((name, url)) = named(c) else {
            // One URL alone: every vehicle on that one link.
            if a.connect.len() == 1 {
                let url: handover::link::Address = c
                    .parse()
                    .map_err(|e| bad_input(format!("--connect {c}: {e}")))?;
                urls.iter_mut().for_each(|u| *u = Some(url.clone()));
                continue;
            }
            return Err(bad_input(format!(
                "--connect {c}: a fleet's vehicle is connected as NAME=URL ({}), or every vehicle on one link as --connect URL alone",
                names.join(", ")
            )));
        };
        let v = names.iter().position(|n| *n == name).ok_or_else(|| {
            bad_input(format!(
                "--connect {c}: no vehicle {name} in this fleet ({})",
                names.join(", ")
            ))
        })?;
        if urls[v].is_some() {
            return Err(bad_input(format!(
                "--connect {c}: {name} is connected twice"
            )));
        }
        urls[v] = Some(
            url.parse()
                .map_err(|e| bad_input(format!("--connect {c}: {e}")))?,
        );
    }
    let mut each = Vec::new();
    for (v, url) in urls.into_iter().enumerate() {
        let url = url.ok_or_else(|| {
            bad_input(format!(
                "{label}: vehicle {} has no --connect {}=URL (one link per vehicle, or one for all)",
                names[v], names[v]
            ))
        })?;
        let mut s = a.fly.settings(url)?;
        s.system_id = a.system_id;
        s.component_id = a.component_id;
        s.heartbeat_timeout = a.heartbeat_timeout;
        s.validate().map_err(|e| bad_input(e.to_string()))?;
        each.push(s);
    }
    let key = read_key(a.signing_key.as_deref())?;
    for s in &mut each {
        s.signing_key = key;
    }
    let links = shared_links(&f, &each, &label)?;
    let plan = plan(&f, &each[0], a.fly.quiet)?;
    if !a.fly.quiet {
        say(format_args!(
            "fly: a fleet of {} ({}), mission \"{}\"\n",
            names.len(),
            names.join(", "),
            f.site().name
        ));
    }
    let log = fleet_log(&a.fly, &f, &plan, &label, &bytes, &each);
    let cover = true;
    let rt = runtime()?;
    let report = rt.block_on(async {
        for l in &links {
            let hub =
                handover::link::hub::open(&l.address, a.system_id, a.component_id, key, &l.systems)
                    .await
                    .map_err(|e| failure(format!("{e} (the link of {})", l.names(&names))))?;
            for (&v, port) in l.vehicles.iter().zip(hub.ports) {
                each[v].shared = Some(port);
            }
        }
        let cancel = ctrl_c_token();
        handover::flight::with_logs(
            log,
            each,
            |r: &FleetReport| r.flights.iter().any(|f| f.autopilot.is_some()),
            |vehicles: Vec<FlySettings>| {
                handover::fleet::fly(&f, &plan, FleetSettings { vehicles, cover }, cancel)
            },
        )
        .await
        .map_err(failure)
    });
    let report = report?;
    finish(&names, &report, &a.fly)
}

/// One link that several vehicles share, told apart by their system ids.
struct SharedLink {
    address: handover::link::Address,
    /// The vehicles on it, in the fleet's order.
    vehicles: Vec<usize>,
    /// Their system ids.
    systems: Vec<u8>,
}

impl SharedLink {
    fn names(&self, names: &[&str]) -> String {
        let on: Vec<&str> = self.vehicles.iter().map(|&v| names[v]).collect();
        on.join(", ")
    }
}

/// The links of `each` that several vehicles share: each such vehicle needs its
/// `system_id` in the fleet's file (which `check` keeps distinct).
fn shared_links(
    f: &mission::Fleet,
    each: &[FlySettings],
    label: &str,
) -> Result<Vec<SharedLink>, Failure> {
    let mut links: Vec<SharedLink> = Vec::new();
    for (v, s) in each.iter().enumerate() {
        match links.iter_mut().find(|l| l.address == s.connect) {
            Some(l) => l.vehicles.push(v),
            None => links.push(SharedLink {
                address: s.connect.clone(),
                vehicles: vec![v],
                systems: Vec::new(),
            }),
        }
    }
    links.retain(|l| l.vehicles.len() > 1);
    let names = f.names();
    for l in &mut links {
        for &v in &l.vehicles {
            let sys = f.vehicles[v].system_id.ok_or_else(|| {
                bad_input(format!(
                    "{label}: vehicles {} share {}: give each [[vehicles]] entry its autopilot's system_id, which tells them apart on one link ({} has none)",
                    l.names(&names),
                    l.address,
                    names[v]
                ))
            })?;
            l.systems.push(sys);
        }
    }
    Ok(links)
}

/// `handover demo FLEET.toml`.
pub fn demo(a: DemoCommand, f: mission::Fleet, bytes: Vec<u8>) -> Result<Exit, Failure> {
    let path = a.mission.clone().unwrap_or_default();
    let label = path.display().to_string();
    let names: Vec<&str> = f.names();
    refuse_single(&a.fly, &label, &names)?;
    if !a.move_operator.is_empty() {
        return Err(one_vehicle(&label, &names, "--move-operator"));
    }
    // Every number is checked before anything is planned or starts.
    let placeholder =
        handover::link::Address::UdpIn(std::net::SocketAddr::from(([127, 0, 0, 1], 0)));
    let mut sims = Vec::new();
    let mut each = Vec::new();
    for (v, name) in names.iter().enumerate() {
        let mut sim = a.vehicle.settings_for(5.0, Some((name, &names)))?;
        sim.autopilot.system_id = f.vehicles[v].system_id.unwrap_or(v as u8 + 1);
        let s = a.fly.settings(placeholder.clone())?;
        s.validate().map_err(|e| bad_input(e.to_string()))?;
        sims.push(sim);
        each.push(s);
    }
    for d in &a.drop {
        let (v, t) = drop_at(d, &names)?;
        each[v].leave_at = Some(t);
    }
    let key = read_key(a.signing_key.as_deref())?;
    let plan = plan(&f, &each[0], a.fly.quiet)?;
    if !a.fly.quiet {
        say(format_args!(
            "demo: a fleet of {} ({}), one built-in {} sim each at {}x real time on 127.0.0.1, mission \"{}\"\n",
            names.len(),
            names.join(", "),
            personality_name(sims[0].autopilot.personality),
            sims[0].speed,
            f.site().name,
        ));
    }
    let mut bound = Vec::new();
    let mut wired = Vec::new();
    for (sim, s) in sims.into_iter().zip(each) {
        let (sim, mut s) = demo::on_loopback(sim, s, key).map_err(exit::sim_failure)?;
        if a.sim_waits_for_plans {
            s.planning = Some(sim.settings().planning.0.clone());
        }
        bound.push(sim);
        wired.push(s);
    }
    let log = fleet_log(&a.fly, &f, &plan, &label, &bytes, &wired);
    let cover = !a.no_cover;
    let rt = runtime()?;
    let ran = rt.block_on(async {
        let cancel = ctrl_c_token();
        handover::flight::with_logs(
            log,
            wired,
            |r: &demo::FleetDemoReport| r.fleet.flights.iter().any(|f| f.autopilot.is_some()),
            |vehicles: Vec<FlySettings>| {
                demo::fly_fleet(&f, &plan, bound, FleetSettings { vehicles, cover }, cancel)
            },
        )
        .await
    });
    let ran = ran.map_err(failure)?;
    for (name, sim) in names.iter().zip(ran.sims) {
        match sim {
            SimEnd::Report(r) => say(format_args!("{name}: {r}\n")),
            SimEnd::Failed(e) => say(format_args!("{name}: sim failed: {e}\n")),
            SimEnd::Abnormal(e) => say(format_args!("{name}: sim ended abnormally: {e}\n")),
        }
    }
    finish(&names, &ran.fleet, &a.fly)
}

/// What one vehicle flies and a fleet does not (yet): refused, naming the fleet.
fn one_vehicle(label: &str, names: &[&str], what: &str) -> Failure {
    bad_input(format!(
        "{label}: {what} is for one vehicle; a fleet of {} ({}) flies its joint plan",
        names.len(),
        names.join(", ")
    ))
}

/// Refuses the flags of `fly` and `demo` that are for one vehicle.
fn refuse_single(fly: &FlyArgs, label: &str, names: &[&str]) -> Result<(), Failure> {
    if fly.plan.is_some() {
        return Err(one_vehicle(label, names, "--plan"));
    }
    if fly.updates.is_some() || fly.updates_port.is_some() {
        return Err(one_vehicle(
            label,
            names,
            "a site update (--updates, --updates-port)",
        ));
    }
    Ok(())
}

/// The fleet's joint plan (`handover plan`'s), said unless quiet.
fn plan(f: &mission::Fleet, s: &FlySettings, quiet: bool) -> Result<traj::FleetPlan, Failure> {
    let plan = traj::plan_fleet(f, &s.traj).map_err(plan_failure)?;
    if !quiet {
        say(format_args!(
            "{}\nplanned in {:.2} s: fleet rho {:.4}\n",
            plan.tour,
            (plan.tour_time + plan.trajectory_time).as_secs_f64(),
            plan.score.rho,
        ));
    }
    Ok(plan)
}

/// The fleet's one log (`--no-log`: none), each vehicle's topics under its name: its part
/// of the fleet's mission and its connection in its metadata (`inspect` reads each back).
fn fleet_log(
    fly: &FlyArgs,
    f: &mission::Fleet,
    plan: &traj::FleetPlan,
    label: &str,
    bytes: &[u8],
    each: &[FlySettings],
) -> Option<(LogSettings, LogHeader)> {
    let (ls, mut header) = fly.log_setup(f.site(), label, bytes.to_vec(), &each[0])?;
    let mut connections = Vec::new();
    for (part, s) in plan.tour.vehicles.iter().zip(each) {
        let serves: Vec<&str> = part
            .mission
            .operators
            .iter()
            .map(|o| o.name.as_str())
            .collect();
        let meta = [
            ("fleet_vehicle", part.name.clone()),
            ("serves", serves.join(",")),
            ("connection", s.connect.to_string()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        connections.push(format!("{}={}", part.name, s.connect));
        header
            .vehicles
            .push((part.name.clone(), meta, part.mission.clone()));
    }
    header
        .metadata
        .insert("connection".into(), connections.join(" "));
    Some((ls, header))
}

/// Writes each vehicle's flown trace (`--trace OUT.csv`: `OUT-NAME.csv`), prints the fleet's
/// summary, and picks the exit code.
fn finish(names: &[&str], r: &FleetReport, fly: &FlyArgs) -> Result<Exit, Failure> {
    if let Some(p) = &fly.trace {
        for (name, f) in names.iter().zip(&r.flights) {
            if let Some(flown) = &f.flown {
                let out = per_vehicle(p, name);
                std::fs::write(&out, flown.trajectory.to_csv())
                    .map_err(|e| cannot_write(&out, e))?;
            }
        }
    }
    // The flight is over: a closed stdout loses the summary, not the fleet's exit code.
    use std::io::Write;
    let _ = writeln!(std::io::stdout().lock(), "{r}");
    Ok(exit::fleet(r))
}

/// `--drop NAME,T`: the vehicle's index and the mission time.
fn drop_at(text: &str, names: &[&str]) -> Result<(usize, f64), Failure> {
    let bad = |why: String| bad_input(format!("--drop {text}: {why}"));
    let (name, t) = text
        .split_once(',')
        .ok_or_else(|| bad("expected NAME,T (a vehicle, a mission time in seconds)".into()))?;
    let v = names
        .iter()
        .position(|n| *n == name.trim())
        .ok_or_else(|| {
            bad(format!(
                "no vehicle {name} in this fleet ({})",
                names.join(", ")
            ))
        })?;
    let t: f64 = t
        .trim()
        .parse()
        .map_err(|_| bad(format!("{t:?} is not a number of seconds")))?;
    if !t.is_finite() || t < 0.0 {
        return Err(bad("T is a mission time, >= 0".into()));
    }
    Ok((v, t))
}

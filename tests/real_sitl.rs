//! Flights on the real autopilots, as test peers: ArduCopter SITL flies every mission in
//! `missions/`, PX4 SIH flies a field-scale mission (`tests/data/field-sih.toml`, boxes of
//! 2 m and more, since SIH's position estimate wanders 0.3–0.7 m). A fleet: two ArduCopter
//! instances fly `missions/fleet/mockup-pair.toml`, two PX4 SIH instances
//! `tests/data/field-sih-pair.toml`, each pair from one companion (`fly --connect NAME=URL`),
//! the PX4 pair also on one link (both instances sending to one port, `fly --connect URL`).
//!
//! PX4 flies it four times: twice as soon as the stack is ready and after 20 s and 45 s on the
//! ground, since PX4's local estimate moves while the vehicle waits; each reaches mission
//! time 0 and is satisfied, and the table gives the drift and the take-off's duration.
//!
//! Each flight is `handover fly` against a fresh start of the stack; its flown trajectory is
//! scored from its log (`handover inspect --json`). Each must be satisfied (`rho > 0`), end
//! landed and disarmed, with no failsafe (the companion kept the vehicle to the end), and on
//! ArduCopter track within twice the stack's own hold error (0.06 m mean, measured with
//! pymavlink: 0.12 m rms).
//!
//! The stacks are built by `sitl/build-real-sitl.sh WORKSHOP MIRRORS` (about half an
//! hour on 2 cores), which writes `WORKSHOP/px4/start_sitl.sh` and
//! `WORKSHOP/ardupilot/start_sitl.sh`. The tests run when `HANDOVER_PX4_SITL` and
//! `HANDOVER_ARDUPILOT_SITL` name those two folders:
//!
//! ```sh
//! HANDOVER_PX4_SITL=$WS/px4 HANDOVER_ARDUPILOT_SITL=$WS/ardupilot \
//!     cargo test --release --test real_sitl -- --nocapture --test-threads 1
//! ```
//!
//! Without them each test prints that it skipped and why, and passes: CI has no real stack.

mod common;
use common::{arg, handover};
use handover::link::{dialect as d, Codec, Message};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The folder of a stack's start script, from `var`, or why the test skips.
fn stack(var: &str) -> Option<PathBuf> {
    let Some(dir) = std::env::var_os(var) else {
        // Written past the test harness's capture, so a plain `cargo test` shows it.
        use std::io::Write;
        let _ = writeln!(
            std::io::stderr(),
            "real_sitl: skipped: {var} is not set (it names the folder of a real SITL's start_sitl.sh; README, \"Flying the real autopilots\")"
        );
        return None;
    };
    let dir = PathBuf::from(dir);
    if !dir.join("start_sitl.sh").is_file() {
        panic!("{var}={}: no start_sitl.sh there", dir.display());
    }
    Some(dir)
}

/// A running stack, stopped when dropped: its folder and its instance flags (`-I N`).
struct Sitl(PathBuf, Vec<String>);

impl Sitl {
    /// A fresh start with parameters `params` (NAME=VALUE), waiting for READY.
    fn start(dir: &Path, params: &[&str]) -> Sitl {
        Sitl::start_instance(dir, &[], params, &[])
    }

    /// A fresh start of instance `instance` (`["-I", "1"]`; none: instance 0), the start
    /// script's environment `env` beside.
    fn start_instance(
        dir: &Path,
        instance: &[&str],
        params: &[&str],
        env: &[(&str, &str)],
    ) -> Sitl {
        let out = Command::new("bash")
            .arg(dir.join("start_sitl.sh"))
            .args(instance)
            .args(params)
            .envs(env.iter().copied())
            .output()
            .expect("start_sitl.sh runs");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success() && text.contains("READY"),
            "{} did not start:\n{text}\n{}",
            dir.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        Sitl(
            dir.to_path_buf(),
            instance.iter().map(|s| s.to_string()).collect(),
        )
    }
}

impl Drop for Sitl {
    fn drop(&mut self) {
        let _ = Command::new("bash")
            .arg(self.0.join("start_sitl.sh"))
            .args(&self.1)
            .arg("stop")
            .output();
    }
}

/// What one flight gave.
#[derive(Debug)]
struct Flown {
    mission: String,
    rho: f64,
    tracking_rms: f64,
    tracking_max: f64,
    /// Replans taken (a new plan flown), and weighed in all.
    replans: (usize, usize),
    /// The local estimate's move on the ground between placing the mission and arming, m
    /// (NED down: negative is up), from the summary.
    drift: Option<f64>,
    /// The vehicle's height above home in the local estimate when the mission was placed, m.
    above_home: Option<f64>,
    /// Seconds from the take-off command to its end, from the summary.
    takeoff: Option<f64>,
    /// The height the take-off gained in the local frame, m, and what was asked.
    climbed: Option<(f64, f64)>,
    /// Seconds from the takeoff's ACK to the first 5 cm of climb, from the log's frames.
    first_climb: Option<f64>,
    /// What was wrong with the flight, if anything (asserted after the table is printed).
    problem: Option<String>,
    summary: String,
}

impl Flown {
    /// Completed, landed and disarmed with no failsafe, and satisfied.
    fn assert_kept_and_satisfied(&self) {
        assert!(
            self.problem.is_none(),
            "{}: {}",
            self.mission,
            self.problem.as_deref().unwrap_or("")
        );
        assert!(self.rho > 0.0, "{}: rho {}", self.mission, self.rho);
    }
}

/// Seconds from the accepted NAV_TAKEOFF to the first LOCAL_POSITION_NED 5 cm above the
/// first one after it, in log (wall) time: the stack's spool-up as the companion saw it.
fn first_climb(log: &Path) -> Option<f64> {
    let c = handover::flightlog::read(log).ok()?;
    let codec = Codec::new(255, 0, None);
    let (mut acked, mut z0) = (None, None);
    for f in c.frames.iter().filter(|f| !f.out) {
        for (_, m, _) in codec.decode(&f.bytes).into_iter().flatten() {
            match m {
                Message::COMMAND_ACK(a)
                    if a.command == d::MavCmd::MAV_CMD_NAV_TAKEOFF
                        && a.result == d::MavResult::MAV_RESULT_ACCEPTED
                        && acked.is_none() =>
                {
                    acked = Some(f.ns);
                }
                Message::LOCAL_POSITION_NED(p) if acked.is_some() => {
                    let z = *z0.get_or_insert(p.z);
                    if p.z < z - 0.05 {
                        return Some((f.ns - acked?) as f64 / 1e9);
                    }
                }
                _ => {}
            }
        }
    }
    None
}

/// Where the real flights' logs are kept, for a look after the test.
fn log_dir() -> PathBuf {
    let d = common::at("target/real-sitl-logs");
    std::fs::create_dir_all(&d).expect("a folder for the logs");
    d
}

/// Flies `mission` on `connect` with `args`, then scores the flight from its log.
fn fly(mission: &Path, connect: &str, args: &[&str]) -> Flown {
    let stamp = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let log = log_dir().join(format!(
        "{stamp}-{}.mcap",
        mission.file_stem().unwrap().to_string_lossy()
    ));
    let mut a = vec![
        "fly".to_string(),
        arg(mission),
        "--connect".into(),
        connect.into(),
        "--log".into(),
        arg(&log),
        "--quiet".into(),
    ];
    a.extend(args.iter().map(|s| s.to_string()));
    let r = handover(&a);
    let name = mission.file_name().unwrap().to_string_lossy().to_string();
    let outcome = r
        .stdout
        .lines()
        .find(|l| l.starts_with("outcome:"))
        .unwrap_or("no outcome")
        .to_string();
    // Completed and landed at the end, as the vehicle's heartbeat showed it; no failsafe or
    // pilot took the vehicle.
    let problem = if !r.stdout.contains("outcome: completed") {
        Some(format!("did not complete (exit {}): {outcome}", r.code))
    } else if !r.stdout.contains("vehicle: land: landed and disarmed") {
        Some("did not end landed and disarmed".to_string())
    } else if r.stdout.contains("left OFFBOARD") || r.stdout.contains("left GUIDED") {
        Some("the autopilot or a failsafe took the vehicle".to_string())
    } else {
        None
    };
    // Scored from the log, not from the flight's own summary: a flight cut short has an
    // interval, whose upper end bounds its rho.
    let i = handover(&["inspect", &arg(&log), "--json"]);
    assert_eq!(i.code, 0, "{}", i.stderr);
    let j: serde_json::Value = serde_json::from_str(&i.stdout).expect("inspect --json");
    let flown = &j["flown"];
    let rho = flown["rho"]
        .as_f64()
        .or_else(|| flown["rho_interval"][1].as_f64())
        .unwrap_or(f64::NAN);
    let tracking = |k: &str| j["tracking"][k].as_f64().unwrap_or(f64::NAN);
    let weighed: Vec<&str> = r
        .stdout
        .lines()
        .filter(|l| l.starts_with("replan: at "))
        .collect();
    let taken = weighed
        .iter()
        .filter(|l| l.contains("took over at"))
        .count();
    // "ground drift: ... moved D m (U m up) in ..." and "take-off: H m of C m in S s (...)".
    let number = |prefix: &str, after: &str, before: &str| -> Option<f64> {
        let l = r.stdout.lines().find(|l| l.starts_with(prefix))?;
        l.split(after).nth(1)?.split(before).next()?.parse().ok()
    };
    let drift = number("ground drift: ", " m (", " m ").map(|u| {
        let down = r.stdout.contains(" m down) in ");
        if down {
            u
        } else {
            -u
        }
    });
    Flown {
        mission: name,
        rho,
        tracking_rms: tracking("rms"),
        tracking_max: tracking("max"),
        replans: (taken, weighed.len()),
        drift,
        above_home: number("ground drift: ", "had the vehicle ", " m ").map(|h| {
            if r.stdout.contains(" m below home when") {
                -h
            } else {
                h
            }
        }),
        takeoff: number("take-off: ", " m in ", " s ("),
        climbed: number("take-off: ", "take-off: ", " m of ").zip(number(
            "take-off: ",
            " m of ",
            " m in ",
        )),
        first_climb: first_climb(&log),
        problem,
        summary: r.stdout,
    }
}

fn table(stack: &str, rows: &[Flown]) {
    eprintln!("{stack}: mission, flown rho, tracking rms / max (m), replans taken / weighed, above home when placed (m), ground drift z to arming (m, NED), take-off (s), climbed of asked (m, local frame), first 5 cm of climb after the takeoff (s)");
    let opt = |x: Option<f64>| x.map_or("-".into(), |t| format!("{t:+.2}"));
    for f in rows {
        eprintln!(
            "  {:<22} {:+.3}  {:.3} / {:.3}  {} / {}  {}  {}  {}  {}  {}",
            f.mission,
            f.rho,
            f.tracking_rms,
            f.tracking_max,
            f.replans.0,
            f.replans.1,
            opt(f.above_home),
            opt(f.drift),
            f.takeoff.map_or("-".into(), |t| format!("{t:.1}")),
            f.climbed
                .map_or("-".into(), |(h, c)| format!("{h:.2} of {c:.2}")),
            f.first_climb.map_or("-".into(), |t| format!("{t:.2}"))
        );
    }
}

/// ArduCopter's own hold error against its position target, mean, measured with pymavlink
/// (`verify_guided.py`): 0.06 m.
const ARDUCOPTER_HOLD_ERROR: f64 = 0.06;

#[test]
fn every_mission_flies_on_real_arducopter() {
    let Some(dir) = stack("HANDOVER_ARDUPILOT_SITL") else {
        return;
    };
    let mut rows = Vec::new();
    // yard-20, the large-site example of planning's scale, is a 10-minute flight: too long
    // for this test.
    let short = |m: &std::path::PathBuf| match handover::mission::load(m) {
        Ok(mission) => mission.timing.horizon <= 120.0,
        Err(e) => panic!("{}: every mission must load: {e:#}", m.display()),
    };
    for m in common::missions().into_iter().filter(short) {
        let _sitl = Sitl::start(&dir, &[]);
        let f = fly(&m, "tcpout:127.0.0.1:5760", &["--ready-timeout", "120"]);
        eprintln!("{}\n", f.summary);
        rows.push(f);
    }
    table("ArduCopter SITL", &rows);
    // The built-in sim's ArduPilot personality spools up as the real stack does: its first
    // 5 cm come 3.1 s after the takeoff is accepted (the sim's own unit test).
    let climbs: Vec<f64> = rows.iter().filter_map(|f| f.first_climb).collect();
    assert!(!climbs.is_empty(), "no takeoff measured");
    let mean = climbs.iter().sum::<f64>() / climbs.len() as f64;
    eprintln!("real ArduCopter: first 5 cm of climb {mean:.2} s after the takeoff (mean); the built-in sim: 3.1 s");
    assert!(
        (mean - 3.1).abs() <= 0.5,
        "real ArduCopter climbs {mean:.2} s after the takeoff; the sim 3.1 s"
    );
    for f in &rows {
        f.assert_kept_and_satisfied();
        assert!(
            f.tracking_rms <= 2.0 * ARDUCOPTER_HOLD_ERROR,
            "{}: tracking rms {} m",
            f.mission,
            f.tracking_rms
        );
    }
}

#[test]
fn a_pair_flies_on_two_real_arducopters_from_one_companion() {
    let Some(dir) = stack("HANDOVER_ARDUPILOT_SITL") else {
        return;
    };
    // Instance 0 on TCP 5760 (system id 1), instance 1 on 5770 (system id 2).
    let _one = Sitl::start_instance(&dir, &["-I", "0"], &[], &[]);
    let _two = Sitl::start_instance(&dir, &["-I", "1"], &[], &[]);
    fly_pair(
        "ArduCopter",
        "missions/fleet/mockup-pair.toml",
        &["uav1=tcpout:127.0.0.1:5760", "uav2=tcpout:127.0.0.1:5770"],
        &["--ready-timeout", "120"],
    );
}

#[test]
fn a_field_pair_flies_on_two_real_px4_sih_from_one_companion() {
    let Some(dir) = stack("HANDOVER_PX4_SITL") else {
        return;
    };
    // Instance 0 offboard on UDP 14540 (system id 1), instance 1 on 14541 (system id 2);
    // hold, not POSCTL, if a stream ever stopped.
    let _one = Sitl::start_instance(&dir, &["-i", "0"], &["COM_OBL_RC_ACT=5"], &[]);
    let _two = Sitl::start_instance(&dir, &["-i", "1"], &["COM_OBL_RC_ACT=5"], &[]);
    fly_pair(
        "PX4 SIH",
        "tests/data/field-sih-pair.toml",
        &["uav1=udpin:0.0.0.0:14540", "uav2=udpin:0.0.0.0:14541"],
        &[],
    );
}

#[test]
fn a_field_pair_flies_on_two_real_px4_sih_sharing_one_link() {
    let Some(dir) = stack("HANDOVER_PX4_SITL") else {
        return;
    };
    // Both instances' offboard links send to UDP 14540 (system ids 1 and 2), as two
    // vehicles on one radio or one router port: one --connect for the fleet.
    let env = [("OFFBOARD_PORT", "14540")];
    let _one = Sitl::start_instance(&dir, &["-i", "0"], &["COM_OBL_RC_ACT=5"], &env);
    let _two = Sitl::start_instance(&dir, &["-i", "1"], &["COM_OBL_RC_ACT=5"], &env);
    fly_pair(
        "PX4 SIH (one link)",
        "tests/data/field-sih-pair.toml",
        &["udpin:0.0.0.0:14540"],
        &[],
    );
}

/// Flies the two-vehicle fleet `mission` from one companion over `connects` (NAME=URL):
/// satisfied, both to the end, landed and disarmed, no failsafe, never closer than `D`, and
/// each vehicle's log read back satisfied.
fn fly_pair(stack: &str, mission: &str, connects: &[&str], args: &[&str]) {
    let stamp = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let log = log_dir().join(format!("{stamp}-pair.mcap"));
    let mut a = vec![
        "fly".to_string(),
        mission.to_string(),
        "--log".into(),
        arg(&log),
    ];
    for c in connects {
        a.extend(["--connect".to_string(), c.to_string()]);
    }
    a.extend(args.iter().map(|s| s.to_string()));
    let r = handover(&a);
    eprintln!("{}", r.stdout);
    let fleet = r.stdout.split("── the fleet ──").nth(1).unwrap_or("");
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    for name in ["uav1", "uav2"] {
        assert!(
            fleet.contains(&format!("{name}: flew the mission to its end")),
            "{fleet}"
        );
    }
    let closest: f64 = fleet
        .split("separation: closest ")
        .nth(1)
        .and_then(|l| l.split_whitespace().next())
        .and_then(|x| x.parse().ok())
        .expect("the closest separation");
    assert!(closest >= 0.0, "{fleet}");
    assert!(
        !r.stdout.contains("left OFFBOARD") && !r.stdout.contains("left GUIDED"),
        "a failsafe took a vehicle"
    );
    assert_eq!(
        r.stdout
            .matches("vehicle: land: landed and disarmed")
            .count(),
        2
    );
    assert!(r.stdout.contains("system 1)") && r.stdout.contains("system 2)"));
    // The fleet's one log: each vehicle read back satisfied.
    let i = handover(&["inspect", &arg(&log), "--json"]);
    assert_eq!(i.code, 0, "{}", i.stderr);
    let j: serde_json::Value = serde_json::from_str(&i.stdout).unwrap();
    for (name, sys) in [("uav1", "1"), ("uav2", "2")] {
        let v = &j["vehicles"][name];
        assert_eq!(
            v["metadata"]["vehicle"]["system"], sys,
            "{name}'s autopilot"
        );
        let rho = v["flown"]["rho"].as_f64().unwrap_or(f64::NAN);
        eprintln!(
            "real {stack} pair: {name} flown rho {rho:.3}, tracking rms {} m; closest {closest:.3} m beyond D",
            v["tracking"]["rms"]
        );
        assert!(rho > 0.0, "{name}: rho {rho}");
    }
    let fleet_rho = j["fleet"]["rho"].as_f64().unwrap_or(f64::NAN);
    eprintln!("real {stack} pair: the log's fleet flown rho {fleet_rho:.3}");
    assert!(fleet_rho > 0.0);
}

#[test]
fn a_field_mission_flies_on_real_px4_sih_at_once_and_after_a_wait() {
    let Some(dir) = stack("HANDOVER_PX4_SITL") else {
        return;
    };
    let m = common::at("tests/data/field-sih.toml");
    let mut rows = Vec::new();
    // Twice as soon as the stack is ready, then after 20 s and 45 s on the ground: the local
    // estimate moves most in the first seconds after start-up, while the vehicle waits.
    for wait in [0u64, 0, 20, 45] {
        // Hold, not POSCTL, if the stream ever stopped: there is no RC to hold the altitude.
        let _sitl = Sitl::start(&dir, &["COM_OBL_RC_ACT=5"]);
        std::thread::sleep(std::time::Duration::from_secs(wait));
        let mut f = fly(&m, "udpin:0.0.0.0:14540", &[]);
        f.mission = format!("field-sih, {wait} s wait");
        eprintln!("{}\n", f.summary);
        rows.push(f);
    }
    table("PX4 SIH", &rows);
    for f in &rows {
        f.assert_kept_and_satisfied();
        assert!(f.takeoff.is_some(), "{}: no take-off line", f.mission);
    }
}

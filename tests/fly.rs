//! Flying against the built-in sim (`handover demo`, in-process on loopback, sped up): the
//! mock-up end to end for both autopilots, and every way a flight can end early. The sim's
//! own account of the vehicle (on stderr, `sim: ...`) is the witness: what the companion says
//! is checked against what the vehicle did.

mod common;
use common::{arg, assert_contains, handover, temp_file, Run};

/// `handover demo ARGS` with the sim sped up.
fn demo(args: &[&str]) -> Run {
    let mut a = vec!["demo", "--quiet"];
    a.extend_from_slice(args);
    if !args.contains(&"--speed") {
        a.extend_from_slice(&["--speed", "10"]);
    }
    handover(&a)
}

/// The value of the summary's last line, `rho = VALUE`.
fn rho(r: &Run) -> f64 {
    let last = r.stdout.trim_end().lines().last().unwrap_or("");
    last.strip_prefix("rho = ")
        .unwrap_or_else(|| panic!("last line is not rho = VALUE: {last}\n{}", r.stdout))
        .parse()
        .unwrap()
}

/// The sim's final line about the vehicle.
fn sim_end(r: &Run) -> &str {
    r.stderr
        .lines()
        .find(|l| l.starts_with("sim: at "))
        .unwrap_or_else(|| panic!("no sim report in\n{}", r.stderr))
}

/// Seconds of setpoints before each entry into the companion's mode, as the sim saw them,
/// with whether the vehicle was armed.
fn entries(r: &Run) -> Vec<(f64, bool)> {
    r.stderr
        .lines()
        .filter_map(|l| l.strip_prefix("sim: companion mode entered at "))
        .map(|l| {
            let after: f64 = l
                .split(" after ")
                .nth(1)
                .and_then(|x| x.split(' ').next())
                .unwrap()
                .parse()
                .unwrap();
            (after, l.ends_with("(armed)"))
        })
        .collect()
}

/// The tasks of the summary, in order, as (kind, name, robustness).
fn tasks(r: &Run) -> Vec<(String, String, f64)> {
    r.stdout
        .lines()
        .skip_while(|l| !l.starts_with("tasks"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            (
                w[0].to_string(),
                w[1].to_string(),
                w[w.len() - 1].parse().unwrap(),
            )
        })
        .collect()
}

/// The summary's link round trip (TIMESYNC): median and max, ms; requests answered by the
/// autopilot, requests sent; the autopilot's requests the companion answered.
fn round_trip(r: &Run) -> (f64, f64, u64, u64, u64) {
    let l = common::line_after(&r.stdout, "link round trip (TIMESYNC): median ");
    let num = |s: &str| -> f64 { s.trim().parse().unwrap_or_else(|_| panic!("{s:?} in {l}")) };
    let (median, rest) = l.split_once(" ms, max ").unwrap();
    let (max, rest) = rest.split_once(" ms; ").unwrap();
    let (answers, rest) = rest.split_once(" of ").unwrap();
    let (requests, rest) = rest.split_once(" requests answered; ").unwrap();
    let (answered, _) = rest.split_once(" of the autopilot's").unwrap();
    (
        num(median),
        num(max),
        num(answers) as u64,
        num(requests) as u64,
        num(answered) as u64,
    )
}

/// The sim's TIMESYNC account: requests it answered; its own requests, and how many of them
/// the companion answered.
fn sim_timesync(r: &Run) -> (u64, u64, u64) {
    let l = common::line_after(&r.stderr, "sim: TIMESYNC: ");
    let n: Vec<u64> = l
        .split(|c: char| !c.is_ascii_digit())
        .filter(|w| !w.is_empty())
        .map(|w| w.parse().unwrap())
        .collect();
    (n[0], n[2], n[1])
}

/// The arguments of README's first command (`cargo run --release -- ARGS`), the main job.
fn readme_main_args() -> Vec<String> {
    let readme = std::fs::read_to_string(common::at("README.md")).unwrap();
    let first = readme
        .lines()
        .find(|l| l.starts_with("cargo run"))
        .expect("README gives the main command first");
    let cmd = first.split('#').next().unwrap();
    let args = cmd
        .split(" -- ")
        .nth(1)
        .expect("cargo run --release -- ARGS");
    args.split_whitespace().map(String::from).collect()
}

fn flies_the_mockup(autopilot: &str) -> Vec<(f64, bool)> {
    let dir = tempfile::tempdir().unwrap();
    let trace = dir.path().join("flown.csv");
    // README's main command, sped up.
    let main = readme_main_args();
    assert_eq!(main[0], "demo", "{main:?}");
    let mut args: Vec<&str> = main[1..].iter().map(String::as_str).collect();
    let (trace_arg, log) = (arg(&trace), dir.path().join("flight.mcap"));
    let log_arg = arg(&log);
    args.extend_from_slice(&[
        "--autopilot",
        autopilot,
        "--trace",
        &trace_arg,
        "--log",
        &log_arg,
    ]);
    let r = demo(&args);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stdout, "outcome: completed");
    assert_contains(&r.stdout, "vehicle: land: landed and disarmed");
    // Without a disturbance the monitor sees no reason to replan.
    assert_contains(&r.stdout, "replans: none");
    // The vehicle flew and is back on the ground, disarmed, at the station (rs1 is at
    // mission (0, -2) from the start (0.5, 2): 4 m south and 0.5 m west of where it took off).
    let end = sim_end(&r);
    assert_contains(end, "on the ground, disarmed");
    assert_contains(end, "flew: yes");
    assert_contains(end, "north -3.9");
    // The handovers in the planned order, each served for its dwell (positive robustness of
    // the dwell window), the refill between them, the end at the station.
    let t = tasks(&r);
    let order: Vec<(&str, &str)> = t.iter().map(|(k, n, _)| (k.as_str(), n.as_str())).collect();
    assert_eq!(
        order,
        [
            ("handover", "ho1"),
            ("refill", "rs1"),
            ("handover", "ho2"),
            ("end", "rs1")
        ]
    );
    assert!(t.iter().all(|x| x.2 > 0.0), "{t:?}");
    let flown = rho(&r);
    assert!(flown > 0.1, "flown rho {flown}");
    // The flown trace scores the same with `eval --trace`.
    let e = handover(&["eval", "missions/mockup.toml", &arg(&trace), "--trace"]);
    assert_eq!(e.code, 0, "{}{}", e.stdout, e.stderr);
    assert!((rho(&e) - flown).abs() < 1e-4, "{} vs {flown}", e.stdout);
    // Its log names the autopilot and its firmware, and gives the same rho again.
    let i = handover(&["inspect", &log_arg]);
    assert_eq!(i.code, 0, "{}", i.stderr);
    let name = if autopilot == "px4" {
        "PX4"
    } else {
        "ArduPilot"
    };
    assert_contains(&i.stdout, &format!("vehicle: {name} firmware "));
    assert_eq!(i.stdout.lines().last(), r.stdout.lines().last());
    // The link's round trip, timed with TIMESYNC: on loopback more than nothing and well
    // under a second (the sim answers within its 10 ms tick). Each side answers the other's
    // requests, as the sim counts them too.
    let (median, max, answers, requests, answered) = round_trip(&r);
    assert!(
        median > 0.0 && median <= max && max < 1000.0,
        "{}",
        r.stdout
    );
    assert!(answers >= 1 && answers <= requests, "{}", r.stdout);
    let (sim_answered, sim_asked, sim_got) = sim_timesync(&r);
    assert!(sim_answered >= answers, "{}", r.stderr);
    assert!(
        answered >= 1 && sim_got >= 1 && sim_got <= sim_asked,
        "{}",
        r.stderr
    );
    // The status line's round trip is in the log's telemetry.
    assert_contains(
        &i.stdout,
        "link round trip (TIMESYNC, in the telemetry): median ",
    );
    entries(&r)
}

#[test]
fn px4_flies_the_mockup_entering_offboard_only_after_streaming() {
    let r = flies_the_mockup("px4");
    // PX4: one entry into OFFBOARD, armed, after at least a second of setpoints.
    assert_eq!(r.len(), 1, "{r:?}");
    assert!(r[0].0 >= 1.0 && r[0].1, "{r:?}");
}

#[test]
fn ardupilot_flies_the_mockup_in_guided() {
    let r = flies_the_mockup("ardupilot");
    // ArduPilot: GUIDED on the ground, before arming (its takeoff needs it).
    assert_eq!(r.len(), 1, "{r:?}");
    assert!(!r[0].1, "{r:?}");
}

/// Runs `handover demo ARGS` and presses Ctrl-C once the plan is being flown.
fn demo_interrupted(args: &[&str]) -> Run {
    common::demo_while_flying(args, |pid| {
        std::thread::sleep(std::time::Duration::from_millis(400));
        common::signal(pid, "INT");
    })
}

/// The sim's final speed.
fn final_speed(r: &Run) -> f64 {
    let end = sim_end(r);
    end.split("speed ")
        .nth(1)
        .and_then(|x| x.split(' ').next())
        .unwrap()
        .parse()
        .unwrap()
}

#[test]
fn ctrl_c_holds_the_vehicle_where_it_is() {
    // With COM_OBL_RC_ACT = 0 an offboard loss would put PX4 in POSITION (sinking without
    // RC): the vehicle holding shows the companion streamed until HOLD was confirmed.
    let r = demo_interrupted(&["--speed", "5", "--param", "COM_OBL_RC_ACT=0"]);
    assert_eq!(r.code, 3, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stdout, "outcome: aborted: interrupted (Ctrl-C)");
    assert_contains(&r.stdout, "vehicle: holding in HOLD");
    let end = sim_end(&r);
    assert_contains(end, "airborne in Hold");
    assert!(final_speed(&r) < 0.3, "{end}");
    assert!(!r.stderr.contains("offboard control lost"), "{}", r.stderr);
}

#[test]
fn ctrl_c_with_on_abort_land_lands() {
    let r = demo_interrupted(&[
        "--speed",
        "5",
        "--autopilot",
        "ardupilot",
        "--on-abort",
        "land",
    ]);
    assert_eq!(r.code, 3, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stdout, "vehicle: land: landed and disarmed");
    assert_contains(sim_end(&r), "on the ground, disarmed");
}

#[test]
fn refused_arming_is_reported_with_the_reason_and_nothing_flies() {
    let r = demo(&["--deny-arming", "Preflight Fail: Compass not calibrated"]);
    assert_eq!(r.code, 3, "{}\n{}", r.stdout, r.stderr);
    assert_contains(
        &r.stdout,
        "arming was refused (MAV_RESULT_DENIED): Arming denied: Preflight Fail",
    );
    assert_contains(&r.stdout, "vehicle: on the ground, disarmed");
    assert_contains(sim_end(&r), "flew: no");
    assert!(rho(&r).is_nan());
}

#[test]
fn a_pilot_taking_the_mode_is_not_fought() {
    for (ap, mode, name) in [
        ("px4", "Position", "POSITION"),
        ("ardupilot", "Hold", "LOITER"),
    ] {
        // In mission time: five seconds into the plan whatever planning and take-off took
        // (sim seconds would land in the take-off on a loaded machine).
        let r = demo(&["--autopilot", ap, "--pilot-at", "m+5"]);
        assert_eq!(r.code, 3, "{}\n{}", r.stdout, r.stderr);
        assert_contains(
            &r.stdout,
            &format!("for {name} (a pilot, or the autopilot's own failsafe)"),
        );
        assert_contains(&r.stdout, "the companion stopped its setpoints");
        let end = sim_end(&r);
        assert_contains(end, &format!("airborne in {mode}"));
        assert!(final_speed(&r) < 0.3, "{end}");
        // It never went back to the companion's mode.
        assert_eq!(entries(&r).len(), 1);
    }
}

/// A plan file of the mock-up: flights that fly it start the plan at a sim time that does not
/// depend on how long planning takes (at 5x: 6.86 s for PX4, 25.40 s for ArduPilot).
fn mockup_plan(dir: &std::path::Path) -> String {
    let plan = dir.join("plan.json");
    let p = handover(&["plan", "missions/mockup.toml", "--out", &arg(&plan)]);
    assert_eq!(p.code, 0, "{}", p.stderr);
    arg(&plan)
}

#[test]
fn after_a_link_blackout_it_holds_replans_and_finishes() {
    let dir = tempfile::tempdir().unwrap();
    let plan = mockup_plan(dir.path());
    for ap in ["px4", "ardupilot"] {
        // The blackout starts on the leg from ho1 to the station, at mission time 7.6 s.
        let at = if ap == "px4" { "14.5,18" } else { "33.0,36.5" };
        let log = dir.path().join(format!("{ap}.mcap"));
        let r = handover(&[
            "demo",
            "--autopilot",
            ap,
            "--speed",
            "5",
            "--plan",
            &plan,
            "--blackout",
            at,
            "--log",
            &arg(&log),
        ]);
        assert_contains(&r.stderr, "link lost at mission time");
        assert_contains(&r.stderr, "link back: commanding hold before anything else");
        assert_contains(&r.stdout, "the link came back: after the link loss at");
        assert_contains(&r.stdout, "outcome: completed");
        assert_contains(&r.stdout, "vehicle: land: landed and disarmed");
        // Its picture marks the hold where the mission clock stopped, and nothing else.
        let lost = r
            .stderr
            .split("link lost at mission time ")
            .nth(1)
            .and_then(|s| s.split(' ').next())
            .unwrap();
        let s = handover::review::LogSummary::of(handover::flightlog::read(&log).unwrap());
        let rv = handover::review::LogReview::of(s.as_ref().unwrap(), None).unwrap();
        assert_eq!(rv.halts.len(), 1, "{:?}", rv.halts);
        assert_eq!(rv.halts[0].kind, handover::review::HaltKind::Held);
        assert_eq!(format!("{:.2}", rv.halts[0].t.unwrap()), lost);
        let stem = dir.path().join(ap);
        let p = handover(&["plot", &arg(&log), "--out", &arg(&stem)]);
        assert_eq!(p.code, 0, "{}", p.stderr);
        let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
        assert_contains(&svg, &format!("held at {lost} s: the link was lost"));
        assert_contains(sim_end(&r), "on the ground, disarmed");
        // Back into the companion's mode only after the hold and a fresh pre-stream.
        let e = entries(&r);
        assert_eq!(e.len(), 2, "{e:?}");
        assert!(e[1].0 >= 1.0 && e[1].1, "{e:?}");
        assert!(r.code == 0 || r.code == 3, "{}", r.code);
    }
}

#[test]
fn a_loss_that_leaves_no_time_for_the_rest_keeps_serving_or_holds_by_choice() {
    // Lost at mission time 18.0 s, in ho2's handover before its dwell is complete: the
    // handover must be done again, and the way to the station no longer fits the horizon.
    let dir = tempfile::tempdir().unwrap();
    let plan = mockup_plan(dir.path());
    // By default it keeps serving: the resumed plan serves ho2 as well as the time allows,
    // and a later replan (the vehicle held inside ho2's box through the loss) continues the
    // dwell already begun; the vehicle lands at the station.
    let r = demo(&["--speed", "5", "--plan", &plan, "--blackout", "24.9,28.4"]);
    assert!(r.code == 0 || r.code == 3, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stderr, "serving every worker as well as time allows");
    assert_contains(&r.stdout, "outcome: completed");
    assert_contains(&r.stdout, "vehicle: land: landed and disarmed");
    assert_eq!(
        tasks(&r).iter().map(|t| t.1.as_str()).collect::<Vec<_>>(),
        ["ho1", "rs1", "ho2", "rs1"],
        "{}",
        r.stdout
    );
    assert_contains(sim_end(&r), "on the ground, disarmed");
    // Stopping instead is a choice.
    let r = demo(&[
        "--speed",
        "5",
        "--plan",
        &plan,
        "--blackout",
        "24.9,28.4",
        "--if-unsatisfiable",
        "hold",
    ]);
    assert_eq!(r.code, 3, "{}\n{}", r.stdout, r.stderr);
    assert_contains(
        &r.stdout,
        "outcome: aborted: the rest of the mission cannot be satisfied from",
    );
    assert_contains(&r.stdout, "vehicle: holding in HOLD");
    assert_contains(sim_end(&r), "airborne in Hold");
}

#[test]
fn a_link_that_does_not_come_back_is_not_a_confirmed_safe_state() {
    // In mission time, so that it falls in the mission however long planning took.
    let r = demo(&["--blackout", "m+4,m+1000", "--speed", "10"]);
    assert_eq!(r.code, 4, "{}\n{}", r.stdout, r.stderr);
    assert_contains(
        &r.stdout,
        "SAFE STATE NOT CONFIRMED: the link did not come back",
    );
    // The autopilot's own failsafe (COM_OBL_RC_ACT = 5) holds the vehicle.
    assert_contains(sim_end(&r), "airborne in Hold");
}

#[test]
fn a_lossy_link_retries_commands_and_still_flies() {
    // A fifth of the frames lost each way: commands are sent again when unanswered, and an
    // unanswered one counts when the vehicle shows it done.
    let r = handover(&["demo", "--speed", "10", "--loss", "0.2", "--seed", "2"]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stderr, "(attempt 1 of 5); sending it again");
    assert_contains(&r.stdout, "outcome: completed");
    assert_contains(sim_end(&r), "on the ground, disarmed");
}

#[test]
fn no_heartbeat_names_the_address_and_what_was_heard() {
    // Port 0: the companion binds whatever port is free itself, so nobody can take it first.
    let url = "udpin:127.0.0.1:0".to_string();
    let r = handover(&[
        "fly",
        "missions/mockup.toml",
        "--connect",
        &url,
        "--heartbeat-timeout",
        "0.5",
    ]);
    assert_eq!(r.code, 1, "{}\n{}", r.stdout, r.stderr);
    assert_contains(
        &r.stdout,
        &format!("no autopilot heartbeat on {url} within 0.5 s; heard nothing"),
    );
    assert_contains(&r.stdout, "vehicle: not armed by the companion");
}

#[test]
fn preflight_refuses_a_low_battery_and_an_unreachable_start() {
    let r = demo(&["--low-battery-at", "0"]);
    assert_eq!(r.code, 1, "{}\n{}", r.stdout, r.stderr);
    assert_contains(
        &r.stdout,
        "did not fly: the battery is at 15%, below --min-battery 30%",
    );
    assert_contains(sim_end(&r), "flew: no");
    // The vehicle at local (0, 0) is below the tower in mission coordinates.
    let r = demo(&["--frame", "local"]);
    assert_eq!(r.code, 1, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stdout, "crosses the obstacle tower");
}

#[test]
fn a_geodetic_mission_is_placed_through_home_and_the_fence_uploads() {
    // The sim's home is 47.397742, 8.545594, 488 m; put the mission origin 2 m south and
    // 0.5 m west of it, so that the start (0.5, 2, 1) is straight above home.
    let text = std::fs::read_to_string(common::at("missions/mockup.toml")).unwrap();
    let lat = 47.397742 - (2.0f64 / 6_378_137.0).to_degrees();
    let lon = 8.545594 - (0.5f64 / (6_378_137.0 * 47.397742f64.to_radians().cos())).to_degrees();
    let text = text.replacen(
        "[timing]",
        &format!("[frame]\nlat = {lat:.9}\nlon = {lon:.9}\nalt = 488.0\n\n[timing]"),
        1,
    );
    let (_d, path) = temp_file("geo.toml", &text);
    let r = handover(&["demo", &arg(&path), "--geofence", "--speed", "10"]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stdout, "frame: geodetic: mission origin 47.3977");
    assert_contains(&r.stdout, "outcome: completed");
    assert_contains(
        &r.stderr,
        "geofence: the workspace x -3.50..3.50, y -3.00..3.00 is the autopilot's inclusion fence",
    );
}

#[test]
fn flies_a_plan_file_signed() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.json");
    let p = handover(&[
        "plan",
        "missions/mockup.toml",
        "--energy-weight",
        "0.01",
        "--out",
        &arg(&plan),
    ]);
    assert_eq!(p.code, 0, "{}", p.stderr);
    let key = dir.path().join("key");
    std::fs::write(&key, "correct horse battery staple").unwrap();
    let r = demo(&["--plan", &arg(&plan), "--signing-key", &arg(&key)]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stdout, "planned rho = 0.19");
    // A plan for another mission is bad input, before anything connects.
    let r = demo(&["missions/substation.toml", "--plan", &arg(&plan)]);
    assert_eq!(r.code, 2, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stderr, "the plan is for mission \"mockup\"");
}

#[test]
fn a_forward_endpoint_that_cannot_be_opened_is_refused_before_anything_flies() {
    // The port is taken for the whole test: the endpoint cannot bind it.
    let taken = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port();
    let r = demo(&["--no-log", "--forward", &format!("udpin:127.0.0.1:{port}")]);
    assert_eq!(r.code, 1, "{}\n{}", r.stdout, r.stderr);
    assert_contains(
        &r.stdout,
        &format!("did not fly: --forward: cannot open udpin:127.0.0.1:{port}:"),
    );
    assert_contains(&r.stdout, "vehicle: not armed by the companion");
    assert_contains(sim_end(&r), "flew: no");
    drop(taken);
}

/// The summary's `take-off:` line.
fn takeoff_line(r: &Run) -> &str {
    r.stdout
        .lines()
        .find(|l| l.starts_with("take-off: "))
        .unwrap_or_else(|| panic!("no take-off line in\n{}", r.stdout))
}

#[test]
fn an_estimate_that_drifts_on_the_ground_does_not_abort_the_takeoff() {
    // As real PX4 SIH at start-up: the local estimate sits "up" on the ground (0.3 m here,
    // of the mock-up's 1 m climb; 0.5 m of 2.5 m on SIH) and settles back to the truth once
    // airborne. PX4's AMSL take-off then ends short of the start in the frame placed on the
    // ground; it says so by leaving its take-off mode,
    // and the transit closes the rest. A climb measured in the local frame waited for height
    // that never came, and aborted.
    let (_d, scenario) = temp_file("drift.toml", "ground_drift = [-0.3, 0.0]\n");
    for (ap, by) in [
        ("px4", "PX4 ended its take-off mode in the air"),
        ("ardupilot", "the climb reached the start's height"),
    ] {
        let r = demo(&["--autopilot", ap, "--scenario", &arg(&scenario)]);
        assert_eq!(r.code, 0, "{ap}:\n{}\n{}", r.stdout, r.stderr);
        assert_contains(&r.stdout, "outcome: completed");
        assert!(rho(&r) > 0.0, "{}", r.stdout);
        let t = takeoff_line(&r);
        assert_contains(t, by);
        // The drift before the mission was placed shows against home, which the autopilot set
        // on the ground before it.
        assert_contains(
            &r.stdout,
            "ground drift: the local estimate had the vehicle 0.30 m above home when the mission was placed",
        );
        // PX4 climbed to its AMSL target, which the settling estimate puts lower: more than
        // the 0.15 m a climb measured in the local frame allows was left to the transit.
        // ArduCopter climbs in its own estimate, from where it armed, and reaches the start.
        let left: f64 = t
            .split("; ")
            .nth(1)
            .and_then(|x| x.split(" m to the start").next())
            .unwrap()
            .parse()
            .unwrap();
        if ap == "px4" {
            assert!((0.15..0.4).contains(&left), "{t}");
        } else {
            assert!(left <= 0.16, "{t}");
        }
    }
}

#[test]
fn a_takeoff_said_done_below_a_safe_height_is_refused_and_held() {
    // An estimate 0.8 m off on the ground: PX4's 1 m take-off ends where the settled estimate
    // says the vehicle is about 0.2 m above where it took off. The companion does not fly a
    // mission from there: it says why and holds.
    let (_d, scenario) = temp_file("drift.toml", "ground_drift = [-0.8, 0.0]\n");
    let r = demo(&["--autopilot", "px4", "--scenario", &arg(&scenario)]);
    assert_eq!(r.code, 3, "{}\n{}", r.stdout, r.stderr);
    assert_contains(
        &r.stdout,
        "outcome: aborted: taking off: PX4 ended its take-off mode in the air, but the vehicle is only 0.",
    );
    // Half the mock-up's 1 m climb: the start is lower than 2 m.
    assert_contains(&r.stdout, "below the 0.50 m it must reach");
    assert_contains(&r.stdout, "vehicle: holding in HOLD");
    assert_contains(sim_end(&r), "airborne in Hold");
}

#[test]
fn the_ground_drift_between_placing_and_arming_is_measured_and_said() {
    // 5 m over 600 s: 8.3 mm a second of autopilot time, still drifting when it arms.
    let (_d, scenario) = temp_file("drift.toml", "ground_drift = [-5.0, 600.0]\n");
    for ap in ["px4", "ardupilot"] {
        let r = demo(&["--autopilot", ap, "--scenario", &arg(&scenario)]);
        assert_eq!(r.code, 0, "{ap}:\n{}\n{}", r.stdout, r.stderr);
        let line = r
            .stdout
            .lines()
            .find(|l| l.starts_with("ground drift: "))
            .unwrap_or_else(|| panic!("no ground drift in\n{}", r.stdout));
        // "... moved D m (U m up) in S s on the ground ...": the move is the sim's rate over
        // the time said, all of it up.
        let num = |after: &str, before: &str| -> f64 {
            line.split(after)
                .nth(1)
                .unwrap()
                .split(before)
                .next()
                .unwrap()
                .parse()
                .unwrap()
        };
        let (moved, up, secs) = (
            num("moved ", " m ("),
            num(" m (", " m up"),
            num(") in ", " s on"),
        );
        let expected = 5.0 / 600.0 * secs;
        assert!(
            secs > 0.0 && (up - expected).abs() < 0.01,
            "{line}: expected {expected:.3} m up"
        );
        assert!((moved - up).abs() < 0.01, "{line}");
    }
}

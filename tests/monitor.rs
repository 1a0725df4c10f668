//! Live monitoring and replanning in flight, against the built-in sim (`handover demo`).
//!
//! These flights run the sim at 2x, and the sim waits for the planner
//! (`--sim-waits-for-plans`): what they show is what the replans do, the same however busy
//! the machine is; how fast replans are is measured in `benches/flight_replan.rs`. The sim's
//! times (`--gust`) are sim seconds; at 2x the plan starts at 6.84 s of sim time, so mission
//! time `t` is sim time `t + 6.84`.

mod common;
use common::{arg, assert_contains, handover, line_after, temp_file, Run};

fn demo(args: &[&str]) -> Run {
    let mut a = vec!["demo", "--speed", "2", "--sim-waits-for-plans"];
    a.extend_from_slice(args);
    handover(&a)
}

fn rho(r: &Run) -> f64 {
    let last = r.stdout.trim_end().lines().last().unwrap_or("");
    last.strip_prefix("rho = ")
        .unwrap_or_else(|| panic!("last line is not rho = VALUE:\n{}", r.stdout))
        .parse()
        .unwrap()
}

/// The numbers of the summary's line `replan joins: setpoint speed up to V m/s, acceleration
/// up to A m/s²`.
fn join_max(r: &Run) -> Option<(f64, f64)> {
    let l = r.stdout.lines().find(|l| l.starts_with("replan joins:"))?;
    let num = |after: &str| -> f64 {
        l.split(after)
            .nth(1)
            .and_then(|x| x.split(' ').next())
            .unwrap()
            .parse()
            .unwrap()
    };
    Some((num("speed up to "), num("acceleration up to ")))
}

/// An 8 m/s gust from the north for 2 s, from mission time 3.0 s (written in mission time):
/// on the way to ho1 and into the start of its handover.
const GUST: &str = "m+3.0,2,8,0,0";

#[test]
fn the_gust_fails_the_unchanged_plan_and_the_monitor_says_so() {
    let r = demo(&["--gust", GUST, "--no-replan"]);
    assert_eq!(r.code, 3, "{}\n{}", r.stdout, r.stderr);
    assert!(rho(&r) < -0.05, "{}", r.stdout);
    // The monitor predicted the failure while it could still be avoided (before ho1's
    // handover ends at 7.05 s).
    let t = line_after(&r.stdout, "trigger (replanning off): at ");
    assert_contains(t, "predicted rho");
    let at: f64 = t.split(' ').next().unwrap().parse().unwrap();
    assert!((3.0..7.05).contains(&at), "{t}");
    assert_contains(&r.stdout, "replans: none");
}

#[test]
fn a_replan_after_the_gust_saves_the_mission() {
    let dir = tempfile::tempdir().unwrap();
    let (trace, log) = (dir.path().join("flown.csv"), dir.path().join("g.mcap"));
    let r = demo(&["--gust", GUST, "--trace", &arg(&trace), "--log", &arg(&log)]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert!(rho(&r) > 0.02, "{}", r.stdout);
    let taken = r
        .stdout
        .lines()
        .filter(|l| l.starts_with("replan: at ") && l.contains("took over"))
        .count();
    assert!(taken >= 1, "{}", r.stdout);
    assert_contains(&r.stdout, "predicted rho");
    // A replan is taken only when it predicts better than flying on, by the same prediction.
    for l in r.stdout.lines().filter(|l| l.contains("took over")) {
        // "... predicted rho NEW against OLD flying on": the last "predicted rho" of the line
        // (its trigger may say one too).
        let judged = l.rsplit("predicted rho ").next().unwrap();
        let number = |x: Option<&str>| -> f64 {
            x.and_then(|x| x.split_whitespace().next())
                .unwrap()
                .parse()
                .unwrap()
        };
        let theirs = number(Some(judged));
        let ours = number(judged.split(" against ").nth(1));
        assert!(theirs > ours, "{l}");
    }
    // The new setpoints join the old ones within what the vehicle can do: the join adds at
    // most the limits (1.1 m/s, 1.1 m/s²) to the plans' own.
    let (v, a) = join_max(&r).expect("a join was measured");
    assert!(v <= 2.2 && a <= 2.2, "{v} m/s, {a} m/s²");
    // The summary's figures are what was sent: the logged setpoints of the joins.
    let c = handover::flightlog::read(&log).expect("the log reads");
    let axis = |x: [f64; 3]| x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let joins: Vec<_> = c.setpoints.iter().filter(|s| s.joining).collect();
    assert!(!joins.is_empty(), "no setpoint logged as joining");
    let sent_v = joins.iter().map(|s| axis(s.v)).fold(0.0, f64::max);
    let sent_a = joins.iter().map(|s| axis(s.a)).fold(0.0, f64::max);
    assert!(
        (sent_v - v).abs() <= 0.006,
        "summary {v} m/s, logged {sent_v} m/s"
    );
    assert!(
        (sent_a - a).abs() <= 0.006,
        "summary {a} m/s², logged {sent_a} m/s²"
    );
    let e = handover(&["eval", "missions/mockup.toml", &arg(&trace), "--trace"]);
    assert_eq!(e.code, 0, "{}", e.stdout);
    // The log has every plan taken with its reason, and gives the flight's rho again.
    let i = handover(&["inspect", &arg(&log)]);
    assert_eq!(i.code, 0, "{}", i.stderr);
    assert_eq!(i.stdout.lines().last(), r.stdout.lines().last());
    let replans: Vec<&str> = i
        .stdout
        .lines()
        .filter(|l| l.starts_with("replan "))
        .collect();
    assert_eq!(replans.len(), taken, "{}", i.stdout);
    // Taken for a reason that threatens the mission: the prediction, or a tracking error
    // that lowered it.
    assert!(
        replans[0].contains("predicted rho") || replans[0].contains("tracking error"),
        "{}",
        replans[0]
    );
    assert_contains(&i.stdout, "plan-2.json");
}

/// The mock-up with ho1 one metre further in +y: position and every box.
fn mockup_with_ho1_moved() -> String {
    let text = std::fs::read_to_string(common::at("missions/mockup.toml")).unwrap();
    let mut t = text;
    for (from, to) in [
        ("position = [2.0, 0.0, 0.0]", "position = [2.0, 1.0, 0.0]"),
        (
            "body = { min = [1.8, -0.25, 0.0], max = [2.2, 0.25, 1.9] }",
            "body = { min = [1.8, 0.75, 0.0], max = [2.2, 1.25, 1.9] }",
        ),
        (
            "handover = { min = [1.0, -0.2, 1.1], max = [1.4, 0.2, 1.5] }",
            "handover = { min = [1.0, 0.8, 1.1], max = [1.4, 1.2, 1.5] }",
        ),
        (
            "behind = { min = [2.2, -0.8, 0.0], max = [3.5, 0.8, 2.5] }",
            "behind = { min = [2.2, 0.2, 0.0], max = [3.5, 1.8, 2.5] }",
        ),
        (
            "approach = [{ min = [0.5, -0.3, 1.0], max = [1.0, 0.3, 1.6] }]",
            "approach = [{ min = [0.5, 0.7, 1.0], max = [1.0, 1.3, 1.6] }]",
        ),
    ] {
        assert!(t.contains(from), "the mock-up changed: {from}");
        t = t.replacen(from, to, 1);
    }
    t
}

#[test]
fn an_operator_who_steps_aside_is_served_where_they_stand() {
    let dir = tempfile::tempdir().unwrap();
    let trace = dir.path().join("flown.csv");
    let r = demo(&[
        "--move-operator",
        "ho1,1.0,2.0,1.0,0.0",
        "--trace",
        &arg(&trace),
        "--log",
        &arg(&dir.path().join("u.mcap")),
    ]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stdout, "replan: at 1.0");
    assert_contains(
        &r.stdout,
        "site update: operator ho1 now at (2.00, 1.00, 0.00)",
    );
    // The flown trace satisfies the updated mission (and not the original one: ho1's old
    // handover box was never visited for its dwell).
    let (_d, moved) = temp_file("moved.toml", &mockup_with_ho1_moved());
    let e = handover(&["eval", &arg(&moved), &arg(&trace), "--trace"]);
    assert_eq!(e.code, 0, "{}", e.stdout);
    let old = handover(&["eval", "missions/mockup.toml", &arg(&trace), "--trace"]);
    assert_eq!(old.code, 3, "{}", old.stdout);
    // From the log: the update is applied to the attached mission before scoring.
    let i = handover(&["inspect", &arg(&dir.path().join("u.mcap"))]);
    assert_eq!(i.code, 0, "{}", i.stderr);
    assert_contains(&i.stdout, "site update at 1.0");
    assert_eq!(i.stdout.lines().last(), r.stdout.lines().last());
}

#[test]
fn an_update_out_of_reach_keeps_serving_or_ends_safe_by_choice() {
    // ho2 walks to the far side of the site at 16 s, turned around: 7 s left cannot take the
    // vehicle there, through the handover and back to the station. By default ho2 still gets
    // the tool, as close to the box as time allows, and the vehicle lands at the station.
    let moved = "ho2,16,2.5,-1.8,0.0,3.14159";
    let r = demo(&["--move-operator", moved]);
    assert_eq!(r.code, 3, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stderr, "serving every worker as well as time allows");
    // The predicted shortfall is in the replan's line, the final one in the task lines.
    assert_contains(
        &r.stdout,
        "best effort, the best plan of the rest still fails handover ho2 at",
    );
    assert_contains(&r.stdout, "outcome: completed");
    assert_contains(&r.stdout, "vehicle: land: landed and disarmed");
    let shortfall = |name: &str, kind: &str| {
        r.stdout
            .lines()
            .find(|l| l.trim_start().starts_with(kind) && l.contains(name))
            .and_then(|l| l.split_whitespace().last())
            .and_then(|x| x.parse::<f64>().ok())
    };
    let ho2 = shortfall("ho2", "handover").expect("ho2 is reported");
    assert!(
        (-1.0..0.0).contains(&ho2),
        "ho2 served {ho2} m from its box\n{}",
        r.stdout
    );
    assert!(shortfall("rs1", "end").is_some(), "{}", r.stdout);
    // Stopping instead is a choice.
    let r = demo(&["--move-operator", moved, "--if-unsatisfiable", "hold"]);
    assert_eq!(r.code, 3, "{}\n{}", r.stdout, r.stderr);
    assert_contains(
        &r.stdout,
        "outcome: aborted: the mission can no longer be satisfied",
    );
    assert_contains(&r.stdout, "still fails handover ho2 at");
    assert_contains(&r.stdout, "vehicle: holding in HOLD");
    let end = r
        .stderr
        .lines()
        .find(|l| l.starts_with("sim: at "))
        .unwrap();
    assert_contains(end, "airborne in Hold");
}

#[test]
fn bad_updates_are_rejected_with_a_reason_and_the_flight_goes_on() {
    // From a file: a bad line is bad input before anything flies.
    let (_d, f) = temp_file(
        "updates.jsonl",
        "# ho1 steps aside\n{\"at\": 1, \"operator\": \"ho1\", \"position\": [2, 1, 0]}\n{\"operator\": \"ho1\", \"position\": [2, 1, 0]}\n",
    );
    let r = handover(&["demo", "--updates", &arg(&f)]);
    assert_eq!(r.code, 2, "{}\n{}", r.stdout, r.stderr);
    assert_contains(
        &r.stderr,
        &format!("{}:3: an update in a file needs \"at\"", arg(&f)),
    );
    // In flight, over UDP: garbage, an unknown operator and a box out of the workspace are
    // rejected, each with its reason; the mission flies on.
    // Port 0: the flight binds any free port itself and says which, so nobody can take it
    // first.
    let said_port = "site updates: JSON lines on udp 127.0.0.1:";
    let r =
        common::demo_while_flying_saying(&["--speed", "5", "--updates-port", "0"], |_, said| {
            let port: u16 = said
                .split_once(said_port)
                .and_then(|(_, rest)| rest.lines().next())
                .and_then(|p| p.parse().ok())
                .unwrap_or_else(|| panic!("the flight names its updates port: {said}"));
            assert_ne!(port, 0, "the port bound, not the one asked for");
            let me = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
            for msg in [
                "this is not json",
                r#"{"operator": "ho7", "position": [0, 0, 0]}"#,
                r#"{"operator": "ho1", "position": [2, 2.9, 0]}"#,
            ] {
                me.send_to(msg.as_bytes(), ("127.0.0.1", port)).unwrap();
            }
        });
    let (stdout, stderr) = (&r.stdout, &r.stderr);
    assert_eq!(r.code, 0, "{stdout}\n{stderr}");
    assert_contains(
        stderr,
        "update rejected: not a JSON object (expected ident at line 1 column 2): this is not json",
    );
    assert_contains(
        stderr,
        "update rejected (operator ho7 now at (0.00, 0.00, 0.00)): no operator named \"ho7\"",
    );
    assert_contains(stderr, "the handover box of ho1 would leave the workspace");
    assert_contains(stdout, "outcome: completed");
}

#[test]
fn an_estimate_that_wanders_is_no_reason_to_replan() {
    // The field-scale mission (2 m boxes, 60 s) on a sim whose position estimate is noisy and
    // drifts as PX4 SIH's does (about 0.4 m of tracking error): the error is noise the
    // monitor learns, not a reason to replan, and the mission is satisfied.
    let r = handover(&[
        "demo",
        "tests/data/field-sih.toml",
        "--sim-waits-for-plans",
        "--speed",
        "10",
        "--position-noise",
        "0.25",
        "--position-drift",
        "0.004,-0.004,0",
    ]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    let rms: f64 = line_after(&r.stdout, "tracking error: rms ")
        .split(' ')
        .next()
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("{}", r.stdout));
    assert!(
        rms > 0.3,
        "the estimate should be as bad as SIH's: {rms} m rms"
    );
    let taken = r
        .stdout
        .lines()
        .filter(|l| l.starts_with("replan: at ") && l.contains("took over"))
        .count();
    assert!(taken <= 1, "{taken} replans taken\n{}", r.stdout);
    assert!(rho(&r) > 0.0, "{}", r.stdout);
}

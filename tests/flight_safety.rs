//! Flights that must end safely whatever happens outside the flight or inside the
//! companion: a closed pipe, a panic in the executor, the stream or the log writer, a
//! `tcpin` nobody connects to, and numbers on the command line that make no sense.

mod common;
use common::{arg, assert_contains, handover, handover_with_env, root, Run};
use proptest::prelude::*;
use std::io::{BufRead, Read};
use std::process::{Command, Stdio};

/// `handover demo ARGS` with `HANDOVER_INJECT_PANIC` set to `inject`.
fn demo_with_panic(inject: &str, args: &[&str]) -> Run {
    let mut a = vec!["demo", "--speed", "10", "--no-log"];
    a.extend_from_slice(args);
    handover_with_env(&a, &[("HANDOVER_INJECT_PANIC", inject)])
}

/// The sim's final line about the vehicle.
fn sim_end(r: &Run) -> &str {
    r.stderr
        .lines()
        .find(|l| l.starts_with("sim: at "))
        .unwrap_or_else(|| panic!("no sim report in\n{}", r.stderr))
}

#[test]
fn a_demo_whose_stderr_closes_mid_flight_still_lands() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("f.mcap");
    let mut child = Command::new(env!("CARGO_BIN_EXE_handover"))
        .args(["demo", "--speed", "10", "--log", &arg(&log)])
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the handover binary runs");
    // Read stderr until the plan is flown, then close it: every later message hits EPIPE.
    let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    while err.read_line(&mut line).unwrap() > 0 && !line.contains("mission time 0") {
        line.clear();
    }
    assert!(line.contains("mission time 0"), "the plan never started");
    drop(err);
    let mut out = String::new();
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(0), "{out}");
    assert_contains(&out, "outcome: completed");
    assert_contains(&out, "vehicle: land: landed and disarmed");
    // The log agrees: the vehicle's own last report is on the ground in LAND.
    let c = handover::flightlog::read(&log).expect("the log reads");
    let last = c.telemetry.last().expect("telemetry logged");
    let z = last.position.expect("in the mission frame")[2];
    assert!(last.mode == "LAND" && z < 0.05, "{:?}", last);
}

#[test]
fn a_demo_whose_stdout_is_closed_flies_to_the_end() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_handover"))
        .args(["demo", "--speed", "10", "--no-log"])
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the handover binary runs");
    drop(child.stdout.take());
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(0), "{err}");
    let sim: Vec<&str> = err.lines().filter(|l| l.starts_with("sim: at ")).collect();
    assert!(
        sim.iter().any(|l| l.contains("on the ground, disarmed")),
        "{err}"
    );
}

#[test]
fn an_executor_panic_ends_holding_on_both_autopilots_with_exit_4() {
    for (ap, hold) in [("px4", "HOLD"), ("ardupilot", "LOITER")] {
        let r = demo_with_panic("executor@5", &["--autopilot", ap]);
        assert_eq!(r.code, 4, "{ap}: {}\n{}", r.stdout, r.stderr);
        assert_contains(&r.stdout, "injected panic in the Executor");
        assert_contains(&r.stdout, &format!("vehicle: holding in {hold}"));
        // Only what was flown is scored: no task times after the stop, and an interval,
        // not a padded rho.
        assert!(!r.stdout.contains("tasks (from telemetry"), "{}", r.stdout);
        assert_contains(&r.stdout, "as the online monitor sees them");
        let last = r.stdout.trim_end().lines().last().unwrap_or("");
        assert!(last.starts_with("rho in [-inf, "), "{last}");
        // The sim saw it hold in the air, still.
        let end = sim_end(&r);
        assert!(
            end.contains("airborne in Hold") && end.contains("speed 0.0"),
            "{ap}: {end}"
        );
    }
}

#[test]
fn a_panic_in_the_stream_or_the_monitor_ends_holding() {
    for (point, says) in [
        ("stream@6", "the setpoint stream panicked"),
        ("monitor@6", "injected panic in the Monitor"),
    ] {
        let r = demo_with_panic(point, &[]);
        assert_eq!(r.code, 4, "{point}: {}\n{}", r.stdout, r.stderr);
        assert_contains(&r.stdout, says);
        assert_contains(&r.stdout, "vehicle: holding in HOLD");
        assert_contains(sim_end(&r), "airborne in Hold");
    }
}

#[test]
fn a_panic_in_the_log_writer_loses_the_log_not_the_flight() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("p.mcap");
    let r = handover_with_env(
        &["demo", "--speed", "10", "--log", &arg(&log)],
        &[("HANDOVER_INJECT_PANIC", "log@5")],
    );
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stdout, "outcome: completed");
    assert_contains(&r.stderr, "the log writer stopped (it panicked");
    // What was flushed before the panic is still a readable log.
    assert!(handover::flightlog::read(&log).is_ok());
}

#[test]
fn tcpin_with_no_client_ends_at_its_timeout_and_leaves_no_log() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("never.mcap");
    let t = std::time::Instant::now();
    let r = handover(&[
        "fly",
        "missions/mockup.toml",
        "--connect",
        "tcpin:127.0.0.1:0",
        "--heartbeat-timeout",
        "0.5",
        "--log",
        &arg(&log),
    ]);
    assert_eq!(r.code, 1, "{}\n{}", r.stdout, r.stderr);
    assert!(t.elapsed().as_secs_f64() < 20.0, "{:?}", t.elapsed());
    assert_contains(
        &r.stderr,
        "waiting for a client, then its heartbeat on tcpin:127.0.0.1:0 (0.5 s)",
    );
    assert_contains(
        &r.stdout,
        "nothing connected on tcpin:127.0.0.1:0 within 0.5 s",
    );
    assert!(!log.exists(), "a flight that never connected left a log");
}

#[test]
fn tcpin_with_no_client_ends_on_ctrl_c() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_handover"))
        .args([
            "fly",
            "missions/mockup.toml",
            "--connect",
            "tcpin:127.0.0.1:0",
            "--no-log",
        ])
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    err.read_line(&mut line).unwrap();
    assert_contains(&line, "waiting for a client");
    common::signal(child.id(), "INT");
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert_contains(
        &String::from_utf8_lossy(&out.stdout),
        "interrupted (Ctrl-C) while waiting for a connection",
    );
}

#[test]
fn flags_are_checked_before_anything_flies() {
    // An operator the mission does not have: refused before the sim even starts.
    let r = handover(&["demo", "--move-operator", "ho9,3,1,1,0", "--no-log"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert_contains(&r.stderr, "ho9");
    assert!(!r.stderr.contains("demo: the built-in"), "{}", r.stderr);
    assert!(!r.stdout.contains("flight:"), "{}", r.stdout);
    // Conflicting planner flags.
    let r = handover(&[
        "plan",
        "missions/mockup.toml",
        "--min-rho",
        "0.1",
        "--energy-weight",
        "0.5",
    ]);
    assert_eq!(r.code, 2);
    assert_contains(&r.stderr, "cannot be used with");
    // A live view of a log that is not written.
    let r = handover(&["demo", "--live", "--no-log"]);
    assert_eq!(r.code, 2);
    assert_contains(&r.stderr, "--no-log");
}

#[test]
fn the_same_bad_input_gets_the_same_exit_code_everywhere() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.toml");
    let latin1 = dir.path().join("latin1.toml");
    std::fs::write(&latin1, b"name = \"caf\xe9\"\n").unwrap();
    for file in [&missing, &latin1] {
        let f = arg(file);
        for args in [
            vec!["check", &f],
            vec!["plan", &f],
            vec!["eval", &f, "x.csv"],
            vec!["demo", &f],
            vec!["inspect", &f],
            vec!["plot", &f],
            vec!["fly", "missions/mockup.toml", "--plan", &f],
        ] {
            let r = handover(&args);
            assert_eq!(r.code, 2, "{args:?}: {}", r.stderr);
            assert_contains(&r.stderr, &f);
        }
    }
}

/// Values that break numeric flags.
fn nasty() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("NaN".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("0".to_string()),
        Just("-0".to_string()),
        Just("-1".to_string()),
        Just("1e30".to_string()),
        Just("-1e30".to_string()),
        Just("1e308".to_string()),
        Just("18446744073709551616".to_string()),
        Just("1e-320".to_string()),
        (-1e6..1e6f64).prop_map(|x| format!("{x}")),
        (0.0..10.0f64).prop_map(|x| format!("{x}")),
    ]
}

/// Every numeric flag of every command, with the subcommand it belongs to. The mission
/// file does not exist, so a value that passes its check stops at the file (exit 2 too):
/// nothing ever flies, and nothing may panic.
const FLAGS: &[(&str, &str)] = &[
    ("plan", "--energy-weight"),
    ("plan", "--min-rho"),
    ("plan", "--lse-k"),
    ("eval", "--lse-k"),
    ("spec", "--width"),
    ("spec", "--max-operators"),
    ("fly", "--heartbeat-timeout"),
    ("fly", "--ready-timeout"),
    ("fly", "--rate"),
    ("fly", "--system-id"),
    ("fly", "--component-id"),
    ("fly", "--min-battery"),
    ("fly", "--energy-weight"),
    ("fly", "--replan-margin"),
    ("fly", "--tracking-tolerance"),
    ("fly", "--tracking-time"),
    ("fly", "--updates-port"),
    ("fly", "--log-min-free"),
    ("demo", "--speed"),
    ("demo", "--ready-after"),
    ("demo", "--takeoff-delay"),
    ("demo", "--position-noise"),
    ("demo", "--position-wander"),
    ("demo", "--loss"),
    ("demo", "--latency"),
    ("demo", "--estimator-failure-at"),
    ("demo", "--low-battery-at"),
    ("demo", "--pilot-at"),
    ("demo", "--seed"),
    ("demo", "--rate"),
    ("demo", "--tracking-time"),
    ("demo", "--wind"),
    ("demo", "--gust"),
    ("demo", "--position-drift"),
    ("demo", "--blackout"),
    ("demo", "--origin"),
    ("sim", "--speed"),
    ("sim", "--system-id"),
    ("sim", "--ready-after"),
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 160, ..ProptestConfig::default() })]

    #[test]
    fn no_numeric_flag_ever_panics(i in 0..FLAGS.len(), v in nasty(), w in nasty()) {
        let (cmd, flag) = FLAGS[i];
        // Flags of several numbers take a list made of the same kind of values.
        let value = match flag {
            "--wind" | "--position-drift" | "--origin" => format!("{v},{w},{v}"),
            "--gust" => format!("{v},{w},{v},{w},{v}"),
            "--blackout" => format!("{v},{w}"),
            _ => v.clone(),
        };
        let missing = "/nonexistent/mission.toml";
        let args: Vec<String> = match cmd {
            "sim" => vec![cmd.into(), format!("{flag}={value}"), "--scenario".into(), missing.into()],
            "eval" => vec![cmd.into(), missing.into(), "x.csv".into(), format!("{flag}={value}")],
            _ => vec![cmd.into(), missing.into(), format!("{flag}={value}")],
        };
        let r = handover(&args);
        prop_assert_eq!(r.code, 2, "{:?}: {}", args, r.stderr);
        prop_assert!(!r.stderr.contains("panicked"), "{:?}: {}", args, r.stderr);
        // Either the flag is named, or its value was accepted and the missing file is.
        prop_assert!(
            r.stderr.contains(flag.trim_start_matches('-')) || r.stderr.contains("/nonexistent/"),
            "{:?}: {}", args, r.stderr
        );
    }
}

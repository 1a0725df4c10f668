//! Flight logs: what `fly` and `demo` record, read back by `inspect` and by peers nobody here
//! wrote (the `mcap` reader with `mcap-protobuf-support` and `jsonschema`, pymavlink, a
//! `websockets` client speaking the Foxglove WebSocket protocol).

mod common;
use common::{arg, assert_contains, demo_while_flying, handover, run_peer, Run};
use std::collections::BTreeMap;

fn last_line(r: &Run) -> &str {
    r.stdout.trim_end().lines().last().unwrap_or("")
}

/// The topic counts of `inspect`'s summary.
fn topics(summary: &str) -> BTreeMap<String, u64> {
    summary
        .lines()
        .skip_while(|l| *l != "topics:")
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .map(|l| {
            let mut it = l.split_whitespace();
            let t = it.next().unwrap().to_string();
            (t, it.next().unwrap().parse().unwrap())
        })
        .collect()
}

fn json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn a_demo_log_is_read_by_the_official_reader_and_inspect_recomputes_the_flight() {
    let dir = tempfile::tempdir().unwrap();
    let (log, trace) = (dir.path().join("d.mcap"), dir.path().join("flown.csv"));
    let r = handover(&["demo", "--log", &arg(&log), "--trace", &arg(&trace)]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stderr, &format!("log: writing {}", arg(&log)));

    let (csv, tlog) = (dir.path().join("c.csv"), dir.path().join("f.tlog"));
    let i = handover(&[
        "inspect",
        &arg(&log),
        "--csv",
        &arg(&csv),
        "--tlog",
        &arg(&tlog),
    ]);
    assert_eq!(i.code, 0, "{}\n{}", i.stdout, i.stderr);
    // The flight's exact rho, recomputed from the logged telemetry, and the same trajectory.
    assert_eq!(last_line(&i), last_line(&r), "{}", i.stdout);
    assert_eq!(
        std::fs::read_to_string(&csv).unwrap(),
        std::fs::read_to_string(&trace).unwrap()
    );
    let e = handover(&["eval", "missions/mockup.toml", &arg(&csv), "--trace"]);
    assert_eq!(e.code, 0, "{}", e.stdout);
    let rho = |l: &str| -> f64 { l.strip_prefix("rho = ").unwrap().parse().unwrap() };
    assert!(
        (rho(last_line(&e)) - rho(last_line(&r))).abs() <= 5e-5,
        "{}",
        e.stdout
    );
    assert_contains(&i.stdout, "vehicle: PX4 firmware 1.16.0");
    assert_contains(&i.stdout, "attachments: mockup.toml, plan-1.json");
    assert_contains(&i.stdout, "plan 1: initial");
    assert_contains(&i.stdout, "replans: none");
    assert!(!i.stdout.contains("TRUNCATED"), "{}", i.stdout);
    // The same numbers as JSON, unrounded.
    let j = handover(&["inspect", &arg(&log), "--json"]);
    assert_eq!(j.code, 0, "{}", j.stderr);
    let j: serde_json::Value = serde_json::from_str(&j.stdout).unwrap();
    let text_rho: f64 = last_line(&i)
        .strip_prefix("rho = ")
        .unwrap()
        .parse()
        .unwrap();
    assert!((j["rho"].as_f64().unwrap() - text_rho).abs() <= 5e-5, "{j}");
    assert_eq!(j["flown"]["tasks"].as_array().unwrap().len(), 4, "{j}");
    assert_eq!(j["plans"][0]["reason"], "initial");
    assert_eq!(j["metadata"]["vehicle"]["autopilot"], "PX4");
    assert!(j["truncated"].is_null());
    // The same jitter as the flight's summary, from the logged setpoints.
    let jitter = |s: &str| {
        s.lines()
            .find(|l| l.starts_with("setpoints: "))
            .map(String::from)
    };
    assert_eq!(jitter(&i.stdout), jitter(&r.stdout));
    let counts = topics(&i.stdout);
    for t in [
        "/mavlink/in",
        "/mavlink/out",
        "/vehicle/pose",
        "/vehicle/telemetry",
        "/flown",
        "/setpoints",
        "/plans",
        "/monitor",
        "/events",
        "/scene/site",
        "/scene/paths",
    ] {
        assert!(counts.get(t).copied().unwrap_or(0) > 0, "{t}: {counts:?}");
    }

    // The log draws: the flight's paths and time plots, the error and the live interval.
    let stem = dir.path().join("fig");
    let p = handover(&["plot", &arg(&log), "--out", &arg(&stem)]);
    assert_eq!(p.code, 0, "{}\n{}", p.stdout, p.stderr);
    let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
    // Unrounded (the summary's 4 decimals rounded again to 3 can differ from the title's).
    let flown_rho = j["rho"].as_f64().unwrap();
    for needle in [
        &format!("flown rho = {flown_rho:.3} m"),
        "position error, flown vs plan",
        "live robust satisfaction interval",
        "energy profile",
        "flown x",
    ] {
        assert_contains(&svg, needle);
    }
    let png = std::fs::read(stem.with_extension("png")).unwrap();
    assert_eq!(&png[..4], b"\x89PNG");

    // The official reader decodes every message, protobuf and JSON, each JSON message valid
    // against its channel's schema; it counts what inspect counts.
    let peer = dir.path().join("mcap.json");
    if !run_peer("tests/peer/mcap_check.py", &[&arg(&log)], &peer) {
        return;
    }
    let p = json(&peer);
    let theirs: BTreeMap<String, u64> =
        serde_json::from_value(p["topics"].clone()).expect("topic counts");
    assert_eq!(theirs, counts);
    let enc = |t: &str| p["encodings"][t].clone();
    assert_eq!(
        enc("/vehicle/pose"),
        serde_json::json!(["protobuf", "protobuf", "foxglove.PoseInFrame"])
    );
    assert_eq!(enc("/scene/site")[2], "foxglove.SceneUpdate");
    assert_eq!(enc("/events")[2], "foxglove.Log");
    assert_eq!(enc("/monitor")[1], "jsonschema");
    assert_eq!(p["metadata"]["vehicle"]["autopilot"], "PX4");
    assert_eq!(p["metadata"]["handover"]["mission"], "mockup");

    // pymavlink reads the tlog and finds as many messages of each type as the log holds.
    let peer2 = dir.path().join("tlog.json");
    if !run_peer("tests/peer/tlog_check.py", &[&arg(&tlog)], &peer2) {
        return;
    }
    let t = json(&peer2);
    assert_eq!(
        t["frames"], p["frames"],
        "pymavlink vs the log's raw channels"
    );
    assert!(
        t["frames"]["SET_POSITION_TARGET_LOCAL_NED"]
            .as_u64()
            .unwrap()
            > 500
    );
    assert!(t["frames"]["HEARTBEAT"].as_u64().unwrap() > 10);
}

#[test]
fn a_flight_killed_mid_flight_leaves_a_log_inspect_reads_and_calls_truncated() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("k.mcap");
    let mut flying = std::time::Instant::now();
    let r = demo_while_flying(&["--speed", "2", "--log", &arg(&log)], |pid| {
        flying = std::time::Instant::now();
        std::thread::sleep(std::time::Duration::from_secs(3));
        common::signal(pid, "KILL");
    });
    let killed_after = flying.elapsed().as_secs_f64();
    assert_eq!(r.code, -1, "killed by a signal: {}", r.stderr);
    let i = handover(&["inspect", &arg(&log)]);
    assert_eq!(i.code, 0, "{}\n{}", i.stdout, i.stderr);
    assert_contains(&i.stdout, "TRUNCATED: the file was not closed");
    assert_contains(&i.stdout, "attachments: mockup.toml, plan-1.json");
    // At most a second of data is lost: at 2x, 3 s of flying is 6 s of mission time, and the
    // log holds the flown samples up to at least (3 - 1) s of it, less a margin for the
    // scheduling of the flushes.
    let covered: f64 = i
        .stdout
        .lines()
        .find_map(|l| l.split("mission time 0..").nth(1))
        .and_then(|s| s.split(' ').next())
        .unwrap_or_else(|| panic!("no flown samples in\n{}", i.stdout))
        .parse()
        .unwrap();
    let lost = (killed_after.min(3.2)) * 2.0 - covered;
    assert!(
        lost <= 2.0 * 1.3,
        "{covered} s of mission time covered: {}",
        i.stdout
    );
    let counts = topics(&i.stdout);
    assert!(counts["/vehicle/pose"] > 100, "{counts:?}");
    // The official reader, reading as far as the file goes, decodes what is there.
    let peer = dir.path().join("partial.json");
    if run_peer(
        "tests/peer/mcap_check.py",
        &[&arg(&log), "--partial"],
        &peer,
    ) {
        let p = json(&peer);
        let theirs: BTreeMap<String, u64> = serde_json::from_value(p["topics"].clone()).unwrap();
        assert!(
            theirs["/vehicle/pose"] >= counts["/vehicle/pose"],
            "{theirs:?} {counts:?}"
        );
    }
}

#[test]
fn a_foxglove_websocket_client_watches_the_flight_live() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let dir = tempfile::tempdir().unwrap();
    let (log, out) = (dir.path().join("l.mcap"), dir.path().join("ws.json"));
    let live = format!("127.0.0.1:{port}");
    let mut ran = false;
    let r = demo_while_flying(
        &["--speed", "2", "--log", &arg(&log), "--live", &live],
        |_| {
            ran = run_peer(
                "tests/peer/ws_live.py",
                &[&port.to_string(), "--count", "25", "--timeout", "20"],
                &out,
            );
        },
    );
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert_contains(
        &r.stderr,
        &format!("live: Foxglove WebSocket on ws://{live}"),
    );
    if !ran {
        return;
    }
    let w = json(&out);
    assert_eq!(w["subprotocol"], "foxglove.websocket.v1");
    assert_eq!(w["server"], "handover");
    assert!(w["topics"]["/vehicle/pose"].as_u64().unwrap() >= 25, "{w}");
    assert!(w["topics"]["/monitor"].as_u64().unwrap() >= 25, "{w}");
    // While flying: the monitor's messages are of the mission, between 0 and the horizon.
    let t = w["last"]["/monitor"]["t"].as_f64().unwrap();
    assert!(t > 0.0 && t < 23.0, "{w}");
}

#[test]
fn a_log_that_cannot_be_written_is_refused_before_anything_flies() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a-file");
    std::fs::write(&file, "not a folder").unwrap();
    let bad = file.join("x.mcap");
    let r = handover(&["demo", "--log", &arg(&bad)]);
    assert_eq!(r.code, 1, "{}\n{}", r.stdout, r.stderr);
    assert_contains(
        &r.stderr,
        &format!("error: {}: cannot write the flight log", arg(&bad)),
    );
    assert!(!r.stderr.contains("armed"), "{}", r.stderr);
    assert!(
        !r.stderr.contains("sim: at"),
        "the sim never started: {}",
        r.stderr
    );
    // An existing file is never overwritten.
    let r = handover(&["demo", "--log", &arg(&file)]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert_contains(&r.stderr, "exists already");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "not a folder");
}

#[test]
fn inspect_refuses_what_is_not_a_flight_log() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("x.mcap");
    std::fs::write(&f, "hello").unwrap();
    let r = handover(&["inspect", &arg(&f)]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert_contains(&r.stderr, &format!("error: {}: not an MCAP file", arg(&f)));
    let r = handover(&["inspect", &arg(&dir.path().join("none.mcap"))]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert_contains(&r.stderr, "none.mcap");
}

#[test]
fn the_documented_foxglove_layout_names_only_topics_and_fields_the_log_has() {
    use handover::flightlog::records::{self, topics as t};
    let text = std::fs::read_to_string(common::at("docs/foxglove-layout.json")).unwrap();
    let layout: serde_json::Value = serde_json::from_str(&text).expect("valid JSON");
    let known = [
        t::MAVLINK_IN,
        t::MAVLINK_OUT,
        t::POSE,
        t::TELEMETRY,
        t::FLOWN,
        t::SETPOINTS,
        t::PLANS,
        t::MONITOR,
        t::UPDATES,
        t::EVENTS,
        t::SCENE_SITE,
        t::SCENE_PATHS,
    ];
    // The JSON channels' fields, from the schemas the log declares.
    let fields = |schema: schemars::Schema| -> Vec<String> {
        schema.as_value()["properties"]
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect()
    };
    let of = |topic: &str| match topic {
        t::MONITOR => fields(schemars::schema_for!(records::MonitorMsg)),
        t::FLOWN => fields(schemars::schema_for!(records::FlownSample)),
        _ => Vec::new(),
    };
    let mut strings = Vec::new();
    fn walk(v: &serde_json::Value, out: &mut Vec<String>) {
        match v {
            serde_json::Value::String(s) => out.push(s.clone()),
            serde_json::Value::Array(a) => a.iter().for_each(|x| walk(x, out)),
            serde_json::Value::Object(o) => o.iter().for_each(|(k, x)| {
                out.push(k.clone());
                walk(x, out)
            }),
            _ => {}
        }
    }
    walk(&layout, &mut strings);
    let mut seen = 0;
    for s in strings.iter().filter(|s| s.starts_with('/')) {
        let (topic, field) = s.split_once('.').unwrap_or((s.as_str(), ""));
        assert!(
            known.contains(&topic),
            "the layout names {s}, which no log has"
        );
        if !field.is_empty() {
            assert!(
                of(topic).iter().any(|f| f == field),
                "{topic} has no field {field}"
            );
        }
        seen += 1;
    }
    assert!(seen >= 8, "{seen}");
}

/// A small tmpfs of `kib` KiB, unmounted when dropped (`None` where mounting is not allowed).
struct SmallDisk(tempfile::TempDir);

impl SmallDisk {
    fn new(kib: u32) -> Option<Self> {
        let dir = tempfile::tempdir().unwrap();
        let ok = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={kib}k"), "tmpfs"])
            .arg(dir.path())
            .output()
            .is_ok_and(|o| o.status.success());
        ok.then_some(SmallDisk(dir))
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = std::process::Command::new("umount")
            .arg(self.0.path())
            .status();
    }
}

#[test]
fn a_full_disk_is_refused_before_take_off_and_one_that_fills_in_flight_stops_only_the_log() {
    let Some(disk) = SmallDisk::new(400) else {
        eprintln!("skipping: cannot mount a small tmpfs here (needs root)");
        return;
    };
    // Less free than --log-min-free (64 MiB): refused, nothing flies.
    let a = disk.0.path().join("a.mcap");
    let r = handover(&["demo", "--log", &arg(&a)]);
    assert_eq!(r.code, 1, "{}\n{}", r.stdout, r.stderr);
    assert_contains(
        &r.stderr,
        "MiB free on its disk, 64 MiB needed for the flight log",
    );
    assert!(!r.stderr.contains("armed"), "{}", r.stderr);
    assert!(!a.exists());
    // Let it fly on 400 KiB: the disk fills mid-flight (a flight logs about 1 MiB). The flight
    // completes and lands; the log says where it ends and reads back up to there.
    let b = disk.0.path().join("b.mcap");
    let r = handover(&["demo", "--log", &arg(&b), "--log-min-free", "0"]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stdout, "outcome: completed");
    assert_contains(&r.stdout, "vehicle: land: landed and disarmed");
    assert_contains(&r.stderr, "writing failed: ");
    assert_contains(&r.stderr, "(the log ends there)");
    let i = handover(&["inspect", &arg(&b)]);
    assert_eq!(i.code, 0, "{}", i.stderr);
    assert_contains(&i.stdout, "TRUNCATED");
    assert_contains(&i.stdout, "attachments: mockup.toml");
}

#[test]
fn inspect_and_plot_explain_themselves() {
    let h = handover(&["--help"]);
    assert_contains(
        &h.stdout,
        "plot     Draw a plan file or a flight log to SVG and PNG",
    );
    assert_contains(&h.stdout, "inspect  Summarize a flight log");
    for cmd in ["inspect", "plot"] {
        let r = handover(&[cmd, "--help"]);
        assert_eq!(r.code, 0);
        assert_contains(&r.stdout, "Examples:");
    }
    let fly = handover(&["fly", "--help"]);
    for flag in [
        "--log <FILE.mcap>",
        "--no-log",
        "--live [<ADDR>]",
        "--log-min-free <MIB>",
    ] {
        assert_contains(&fly.stdout, flag);
    }
}

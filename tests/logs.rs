//! Flight logs: what `fly` and `demo` record, read back by `inspect` and by peers nobody here
//! wrote (the `mcap` reader with `mcap-protobuf-support` and `jsonschema`, pymavlink, a
//! `websockets` client speaking the Foxglove WebSocket protocol).

mod common;
use common::{arg, assert_contains, demo_while_flying_saying, handover, line_after, run_peer, Run};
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

/// `inspect LOG --json`.
fn inspect_json(log: &std::path::Path) -> serde_json::Value {
    let r = handover(&["inspect", &arg(log), "--json"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    serde_json::from_str(&r.stdout).unwrap()
}

/// The chunk records of an MCAP file, by its framing (an opcode byte and a little-endian
/// `u64` length before each record): (offset, length of the body).
fn chunks(b: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut p = 8;
    while p + 9 <= b.len() {
        let len = u64::from_le_bytes(b[p + 1..p + 9].try_into().unwrap()) as usize;
        match b[p] {
            0x06 => out.push((p, len)),
            0x02 => break,
            _ => {}
        }
        p += 9 + len;
    }
    out
}

/// The data rows of a trajectory CSV.
fn csv_rows(path: &std::path::Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines().skip(1).map(String::from).collect()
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
    let flown_energy = j["flown"]["energy"].as_f64().unwrap();
    for needle in [
        &format!("flown rho = {flown_rho:.3} m"),
        "position error, flown vs plan",
        "live robust satisfaction interval",
        "energy profile",
        "flown x",
        // The flown |a|² beside the plans', with the flight's energy figure.
        &format!("flown: E = {flown_energy:.2}\n"),
        // The key: the plan and the flown path.
        ">\nplan 1\n<",
        ">\nflown\n<",
    ] {
        assert_contains(&svg, needle);
    }
    let png = std::fs::read(stem.with_extension("png")).unwrap();
    assert_eq!(&png[..4], b"\x89PNG");

    // The official reader decodes every message, protobuf and JSON, each JSON message valid
    // against its channel's schema; it counts what inspect counts.
    let peer = dir.path().join("mcap.json");
    let mcap = run_peer("tests/peer/mcap_check.py", &[&arg(&log)], &peer).then(|| json(&peer));
    if let Some(p) = &mcap {
        let theirs: BTreeMap<String, u64> =
            serde_json::from_value(p["topics"].clone()).expect("topic counts");
        assert_eq!(theirs, counts);
        let enc = |t: &str| p["encodings"][t].clone();
        assert_eq!(
            enc("/vehicle/pose"),
            serde_json::json!(["protobuf", "protobuf", "foxglove.PoseInFrame"])
        );
        assert_eq!(enc("/scene/site")[2], "foxglove.SceneUpdate");
        assert_eq!(enc("/vehicle/location")[2], "foxglove.LocationFix");
        assert_eq!(enc("/tf")[2], "foxglove.FrameTransforms");
        // The Map panel's track is where the sim's home is (PX4 SITL's, Zurich), and the body
        // frame hangs from the site frame.
        let fix = &p["location"];
        assert!(
            (fix["latitude"].as_f64().unwrap() - 47.3977).abs() < 0.001,
            "{fix}"
        );
        assert!(
            (fix["longitude"].as_f64().unwrap() - 8.5456).abs() < 0.001,
            "{fix}"
        );
        assert_eq!(p["tf"], serde_json::json!(["site", "base_link"]));
        assert_eq!(enc("/events")[2], "foxglove.Log");
        assert_eq!(enc("/monitor")[1], "jsonschema");
        assert_eq!(p["metadata"]["vehicle"]["autopilot"], "PX4");
        assert_eq!(p["metadata"]["handover"]["mission"], "mockup");
    }

    // pymavlink reads the tlog and finds as many messages of each type as the log holds
    // (whether or not the MCAP reader could run).
    let peer2 = dir.path().join("tlog.json");
    if !run_peer("tests/peer/tlog_check.py", &[&arg(&tlog)], &peer2) {
        return;
    }
    let t = json(&peer2);
    if let Some(p) = &mcap {
        assert_eq!(
            t["frames"], p["frames"],
            "pymavlink vs the log's raw channels"
        );
    }
    assert!(
        t["frames"]["SET_POSITION_TARGET_LOCAL_NED"]
            .as_u64()
            .unwrap()
            > 500
    );
    assert!(t["frames"]["HEARTBEAT"].as_u64().unwrap() > 10);
}

#[test]
fn a_flight_a_pilot_took_is_drawn_with_where_it_was_aborted_and_its_flown_energy() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("taken.mcap");
    let r = handover(&["demo", "--pilot-at", "m+5", "--log", &arg(&log)]);
    assert_eq!(r.code, 3, "{}\n{}", r.stdout, r.stderr);
    // The log says how the flight ended, as the summary does.
    let j = inspect_json(&log);
    let o = &j["outcome"];
    assert_eq!(o["outcome"], "aborted", "{j}");
    // No safe action commanded: the pilot has the vehicle.
    assert!(o["action"].is_null(), "{j}");
    let why = o["reason"].as_str().unwrap();
    assert_contains(&r.stdout, &format!("outcome: aborted: {why}"));
    assert_contains(why, "the companion stands back");
    // Where: the last flown sample, before the horizon.
    let contents = handover::flightlog::read(&log).unwrap();
    let last = *contents.flown.last().unwrap();
    let s = handover::review::LogSummary::of(contents).unwrap();
    let rv = handover::review::LogReview::of(&s, None).unwrap();
    assert_eq!(rv.halts.len(), 1, "{:?}", rv.halts);
    let h = &rv.halts[0];
    assert_eq!(h.kind, handover::review::HaltKind::Aborted);
    assert_eq!(h.t, Some(last.t));
    assert_eq!(h.p.map(|p| p.to_array()), Some(last.p));
    assert!(last.t > 4.0 && last.t < 8.0, "{}", last.t);
    // The picture marks it, in the key and in every view and time plot, and draws the flown
    // energy of the part flown.
    let stem = dir.path().join("taken");
    let p = handover(&["plot", &arg(&log), "--out", &arg(&stem)]);
    assert_eq!(p.code, 0, "{}\n{}", p.stdout, p.stderr);
    let svg = std::fs::read_to_string(dir.path().join("taken.svg")).unwrap();
    let end = j["flown"]["span"][1].as_f64().unwrap();
    let e = j["flown"]["energy"].as_f64().unwrap();
    for needle in [
        format!("aborted at {:.2} s: the vehicle left", last.t),
        format!("flown: E = {e:.2} over 0–{end:.2} s"),
        format!("the flown part ends ({end:.2} s)"),
    ] {
        assert_contains(&svg, &needle);
    }
    let png = std::fs::read(dir.path().join("taken.png")).unwrap();
    assert_eq!(&png[..4], b"\x89PNG");
}

/// Listens as a ground station would on a loopback UDP port (`--forward udpout:` it), and
/// keeps the latest autopilot time (`time_boot_ms` of LOCAL_POSITION_NED, s) of the frames
/// forwarded to it: what the companion had received from the vehicle, in the sim's own clock.
struct Station {
    port: u16,
    latest: std::sync::Arc<std::sync::Mutex<Option<f64>>>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl Station {
    fn new() -> Self {
        use handover::link::{Codec, Message};
        use std::sync::atomic::Ordering;
        let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        sock.set_read_timeout(Some(std::time::Duration::from_millis(20)))
            .unwrap();
        let port = sock.local_addr().unwrap().port();
        let latest = std::sync::Arc::new(std::sync::Mutex::new(None));
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (l, st) = (latest.clone(), stop.clone());
        let reader = std::thread::spawn(move || {
            let codec = Codec::new(255, 190, None);
            let mut buf = vec![0u8; 4096];
            // Until told to stop, and then until what was sent before has been read.
            loop {
                match sock.recv_from(&mut buf) {
                    Ok((n, _)) => {
                        for (_, m, _) in codec.decode(&buf[..n]).into_iter().flatten() {
                            if let Message::LOCAL_POSITION_NED(p) = m {
                                let t = f64::from(p.time_boot_ms) / 1000.0;
                                let mut g = l.lock().unwrap();
                                *g = Some(g.map_or(t, |x: f64| x.max(t)));
                            }
                        }
                    }
                    Err(_) if st.load(Ordering::SeqCst) => return,
                    Err(_) => {}
                }
            }
        });
        Station {
            port,
            latest,
            stop,
            reader: Some(reader),
        }
    }

    /// Stops listening (after reading what had arrived) and returns the latest time.
    fn finish(mut self) -> Option<f64> {
        self.stop.store(true, std::sync::atomic::Ordering::SeqCst);
        if let Some(r) = self.reader.take() {
            r.join().unwrap();
        }
        *self.latest.lock().unwrap()
    }
}

#[test]
fn a_flight_killed_mid_flight_leaves_a_log_inspect_reads_and_calls_truncated() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("k.mcap");
    let station = Station::new();
    let forward = format!("udpout:127.0.0.1:{}", station.port);
    let mut t0 = None;
    let r = demo_while_flying_saying(
        &["--speed", "2", "--log", &arg(&log), "--forward", &forward],
        |pid, said| {
            // The autopilot time of mission time 0, as the flight says it.
            t0 = line_after(said, "mission time 0 (autopilot time ")
                .split(' ')
                .next()
                .and_then(|x| x.parse::<f64>().ok());
            std::thread::sleep(std::time::Duration::from_secs(3));
            common::signal(pid, "KILL");
        },
    );
    let latest = station.finish();
    assert_eq!(r.code, -1, "killed by a signal: {}", r.stderr);
    let t0 = t0.unwrap_or_else(|| panic!("no autopilot time of mission time 0 in {}", r.stderr));
    let latest = latest.expect("the vehicle's telemetry was forwarded");
    let i = handover(&["inspect", &arg(&log)]);
    assert_eq!(i.code, 0, "{}\n{}", i.stdout, i.stderr);
    assert_contains(&i.stdout, "TRUNCATED: the file was not closed");
    assert_contains(&i.stdout, "attachments: mockup.toml, plan-1.json");
    // At most a second of data is lost: the log's flown samples reach to within the flush
    // interval (1 s, at 2x 2 s of mission time, and a margin for the scheduling of the
    // flushes) of the last mission time the companion had heard of from the vehicle when it
    // was killed. Both in the sim's own clock, so a slow machine does not move them apart.
    let covered: f64 = i
        .stdout
        .lines()
        .find_map(|l| l.split("covers mission time 0–").nth(1))
        .and_then(|s| s.split(' ').next())
        .unwrap_or_else(|| panic!("no flown samples in\n{}", i.stdout))
        .parse()
        .unwrap();
    let reached = latest - t0;
    assert!(
        reached > 1.0,
        "flown for {reached} s of mission time before the kill"
    );
    let lost = reached - covered;
    assert!(
        lost <= 2.0 * 1.3,
        "{covered} s of mission time covered of {reached} s flown: {}",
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
fn a_log_cut_short_is_scored_only_as_far_as_it_goes_and_damage_is_not_truncation() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("whole.mcap");
    let r = handover(&["demo", "--log", &arg(&log)]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    let bytes = std::fs::read(&log).unwrap();
    let whole = inspect_json(&log);
    let rho = whole["rho"].as_f64().expect("the whole flight's rho");
    let horizon = whole["horizon"].as_f64().unwrap();
    let whole_csv = dir.path().join("whole.csv");
    let w = handover(&["inspect", &arg(&log), "--csv", &arg(&whole_csv)]);
    assert_eq!(w.code, 0, "{}", w.stderr);
    let whole_rows = csv_rows(&whole_csv);

    // One flight, cut at 30, 45, 60 and 75 % of its bytes.
    let mut partial = 0;
    for pct in [30, 45, 60, 75] {
        let len = bytes.len() * pct / 100;
        let cut = dir.path().join(format!("cut{pct}.mcap"));
        std::fs::write(&cut, &bytes[..len]).unwrap();
        let i = handover(&["inspect", &arg(&cut)]);
        assert_eq!(i.code, 0, "{pct} %: {}\n{}", i.stdout, i.stderr);
        assert_contains(&i.stdout, "TRUNCATED: the file was not closed");
        assert!(!i.stdout.contains("CORRUPTED"), "{pct} %: {}", i.stdout);
        let j = inspect_json(&cut);
        assert_eq!(j["truncated"]["size"], serde_json::json!(len), "{j}");
        assert_eq!(j["corrupted"], serde_json::json!([]));
        if j["flown"].is_null() {
            // Cut before mission time 0 (taking off).
            assert_eq!(last_line(&i), "nothing flown: no rho");
            assert!(j["rho"].is_null() && j["rho_interval"].is_null(), "{j}");
            continue;
        }
        let csv = dir.path().join(format!("cut{pct}.csv"));
        let c = handover(&["inspect", &arg(&cut), "--csv", &arg(&csv)]);
        assert_eq!(c.code, 0, "{}", c.stderr);
        let end = j["span"][1].as_f64().unwrap();
        assert_contains(
            &i.stdout,
            &format!("covers mission time 0–{end:.2} s of {horizon:.2} s"),
        );
        // The CSV holds the flown rows only: the whole flight's first rows, up to the cut (the
        // last row's acceleration is 0: the velocity after it is not in the log).
        let rows = csv_rows(&csv);
        let t_last: f64 = rows
            .last()
            .unwrap()
            .split(',')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!((t_last - end).abs() < 1e-9, "{pct} %: {t_last} vs {end}");
        for (k, row) in rows.iter().enumerate() {
            if k + 1 < rows.len() {
                assert_eq!(row, &whole_rows[k], "{pct} %, row {k}");
            } else {
                let a: Vec<&str> = row.split(',').collect();
                let b: Vec<&str> = whole_rows[k].split(',').collect();
                assert_eq!(a[..7], b[..7], "{pct} %, last row");
            }
        }
        if j["flown"]["complete"] == true {
            // Cut after the mission's end (while landing): the whole flight's rho.
            assert_eq!(rows.len(), whole_rows.len());
            assert_eq!(last_line(&i), format!("rho = {rho:.4}"));
            continue;
        }
        partial += 1;
        assert!(rows.len() < whole_rows.len());
        // No rho made up from a padded trajectory: the robust satisfaction interval, whose
        // lower end is -inf before the horizon (an unflown sample may still leave the
        // workspace).
        assert!(j["rho"].is_null(), "{j}");
        assert!(
            !i.stdout.lines().any(|l| l.starts_with("rho =")),
            "{}",
            i.stdout
        );
        assert_eq!(j["rho_interval"][0], "-inf");
        let hi = j["rho_interval"][1].as_f64().unwrap();
        assert_eq!(
            last_line(&i),
            format!("rho in [-inf, {hi:.4}] (flown 0–{end:.2} s of {horizon:.2} s)")
        );
        // The whole flight continues this prefix (its first rows are the cut's, as above), and
        // the interval holds the rho of every continuation.
        assert!(
            rho <= hi,
            "{pct} %: the whole flight's rho {rho} above {hi}"
        );
        // The energy of the flown rows is a part of the whole flight's sum.
        let e = j["flown"]["energy"].as_f64().unwrap();
        assert!(
            e <= whole["flown"]["energy"].as_f64().unwrap() + 1e-9,
            "{e}"
        );
        // No task after the cut: no schedule, only what the monitor had seen by then.
        assert!(j["flown"]["tasks"].is_null(), "{j}");
        assert!(!i.stdout.contains("robustness "), "{}", i.stdout);
        for op in j["flown"]["operators"].as_array().unwrap() {
            if let Some(t) = op["served_by"].as_f64() {
                assert!(t <= end, "{op}");
            }
        }
        for l in i
            .stdout
            .lines()
            .filter_map(|l| l.split("served by ").nth(1))
        {
            let t: f64 = l.trim_end_matches(" s").parse().unwrap();
            assert!(t <= end, "{l}");
        }

        // The picture ends at the cut too: the flown path and every curve drawn from the flight.
        let stem = dir.path().join(format!("cut{pct}"));
        let p = handover(&["plot", &arg(&cut), "--out", &arg(&stem)]);
        assert_eq!(p.code, 0, "{}\n{}", p.stdout, p.stderr);
        let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
        assert_contains(
            &svg,
            &format!(
                "flown 0–{end:.2} s of {horizon:.2} s, rho in [-inf, {hi:.3}] m (log truncated)"
            ),
        );
        let s = handover::review::LogSummary::of(handover::flightlog::read(&cut).unwrap()).unwrap();
        let r = handover::review::LogReview::of(&s, None).unwrap();
        let fig = handover::plot::log_figure(&s, &r);
        assert_eq!(fig.flown.as_ref().unwrap().traj.len(), rows.len());
        assert!((fig.cut().unwrap() - end).abs() < 1e-9);
        let curves = fig.curves();
        let flight: Vec<_> = curves.iter().filter(|c| c.flight).collect();
        assert!(flight.len() >= 8, "{}", flight.len());
        for c in &flight {
            let last = c.points.last().map_or(0.0, |p| p.0);
            assert!(
                last <= end + 1e-9,
                "{pct} %: {} / {} ends at {last}",
                c.panel,
                c.name
            );
        }
        let flown_x = curves.iter().find(|c| c.name == "flown x").unwrap();
        assert_eq!(flown_x.points.len(), rows.len());
        assert!((flown_x.points.last().unwrap().0 - end).abs() < 1e-9);
    }
    assert!(
        partial >= 2,
        "only {partial} of the cuts ended before the horizon"
    );

    // Damaged bytes in a chunk in the middle, whole records after them: corrupted, not
    // truncated; the rest of the file is read, and only the flown part before the damage is
    // scored.
    let middle = bytes.len() / 2;
    let &(at, len) = chunks(&bytes)
        .iter()
        .min_by_key(|(p, _)| p.abs_diff(middle))
        .unwrap();
    let mut bad = bytes.clone();
    bad[at + 9 + len / 2..at + 9 + len / 2 + 32].fill(0xA5);
    let damaged = dir.path().join("damaged.mcap");
    std::fs::write(&damaged, &bad).unwrap();
    let i = handover(&["inspect", &arg(&damaged)]);
    assert_eq!(i.code, 0, "{}\n{}", i.stdout, i.stderr);
    assert_contains(
        &i.stdout,
        &format!("CORRUPTED at byte {at}: a chunk that does not read"),
    );
    assert!(!i.stdout.contains("TRUNCATED"), "{}", i.stdout);
    let j = inspect_json(&damaged);
    assert!(j["truncated"].is_null());
    assert_eq!(j["corrupted"][0]["at_byte"], serde_json::json!(at));
    assert!(j["corrupted"][0]["resumed_at_byte"].as_u64().unwrap() > (at + len) as u64);
    assert_eq!(j["duration"], whole["duration"], "read on to the end");
    assert_eq!(j["topics"]["/plans"], whole["topics"]["/plans"]);
    let unscored = &j["flown"]["unscored"];
    assert!(unscored["samples"].as_u64().unwrap() > 0, "{j}");
    assert!(j["span"][1].as_f64().unwrap() <= unscored["from"].as_f64().unwrap());
    assert!(j["rho"].is_null());
    assert!(rho <= j["rho_interval"][1].as_f64().unwrap());
    assert_contains(&i.stdout, "are not scored");
    let p = handover(&["plot", &arg(&damaged), "--out", &arg(&dir.path().join("d"))]);
    assert_eq!(p.code, 0, "{}", p.stderr);

    // Whatever the middle byte is, overwriting it and what follows is damage, not a cut.
    let mut bad = bytes.clone();
    bad[middle..middle + 64].fill(0x5A);
    std::fs::write(&damaged, &bad).unwrap();
    let i = handover(&["inspect", &arg(&damaged)]);
    assert_eq!(i.code, 0, "{}\n{}", i.stdout, i.stderr);
    let n: usize = line_after(&i.stdout, "CORRUPTED at byte ")
        .split(':')
        .next()
        .unwrap_or_else(|| panic!("{}", i.stdout))
        .parse()
        .unwrap();
    assert!(n <= middle, "{n}");
    assert!(!i.stdout.contains("TRUNCATED"), "{}", i.stdout);
}

#[test]
fn a_foxglove_websocket_client_watches_the_flight_live() {
    let dir = tempfile::tempdir().unwrap();
    let (log, out) = (dir.path().join("l.mcap"), dir.path().join("ws.json"));
    // Port 0: the demo binds any free port itself and says which, so nobody can take it first.
    let said_live = "live: Foxglove WebSocket on ws://127.0.0.1:";
    let mut port = 0;
    let mut ran = false;
    let r = demo_while_flying_saying(
        &["--speed", "2", "--log", &arg(&log), "--live", "127.0.0.1:0"],
        |_, said| {
            port = line_after(said, said_live)
                .split(' ')
                .next()
                .and_then(|p| p.parse().ok())
                .unwrap_or_else(|| panic!("the demo names its live port: {said}"));
            ran = run_peer(
                "tests/peer/ws_live.py",
                &[&port.to_string(), "--count", "25", "--timeout", "20"],
                &out,
            );
        },
    );
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert_ne!(port, 0, "the port bound, not the one asked for");
    assert_contains(&r.stderr, &format!("{said_live}{port} "));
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
        t::LOCATION,
        t::TF,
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
    // The 3D view follows the vehicle's body frame of the transform tree; the Map panel its
    // location fixes.
    let panels = &layout["configById"];
    assert_eq!(panels["3D!site"]["followTf"], t::BODY_FRAME_ID);
    assert_eq!(panels["map!location"]["followTopic"], t::LOCATION);
}

/// A small tmpfs of `kib` KiB, unmounted when dropped (`Err` with what `mount` said where
/// mounting is not allowed).
struct SmallDisk(tempfile::TempDir);

impl SmallDisk {
    fn new(kib: u32) -> Result<Self, String> {
        let dir = tempfile::tempdir().unwrap();
        let out = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={kib}k"), "tmpfs"])
            .arg(dir.path())
            .output()
            .map_err(|e| format!("mount: {e}"))?;
        if !out.status.success() {
            return Err(String::from_utf8_lossy(&out.stderr).trim().to_string());
        }
        Ok(SmallDisk(dir))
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
    let disk = match SmallDisk::new(400) {
        Ok(d) => d,
        Err(why) => {
            return common::skip(&format!(
                "the full-disk test cannot mount a small tmpfs here (mount -t tmpfs needs \
                 root): {why}"
            ))
        }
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

/// The sim's account of where the vehicle ended, local NED, from its last line about it.
fn sim_position(stderr: &str) -> [f64; 3] {
    let end = line_after(stderr, "sim: at ");
    let num = |key: &str| -> f64 {
        end.split(key)
            .nth(1)
            .and_then(|s| s.split_whitespace().next())
            .unwrap_or_else(|| panic!("no {key} in {end}"))
            .parse()
            .unwrap()
    };
    [num("north "), num("east "), num("down ")]
}

/// The events of `inspect --events`: (seconds since the log's start, mission time, text).
fn event_lines(summary: &str) -> Vec<(f64, Option<f64>, String)> {
    summary
        .lines()
        .skip_while(|l| !l.starts_with("events: "))
        .skip(1)
        .take_while(|l| l.starts_with("  +"))
        .map(|l| {
            let rest = l.trim_start().strip_prefix('+').unwrap().trim_start();
            let (t, rest) = rest.split_once(" s  ").unwrap();
            let rest = rest.trim_start();
            let (m, text) = match rest.strip_prefix("t = ") {
                Some(r) => {
                    let (m, text) = r.split_once(" s").unwrap();
                    (Some(m.parse().unwrap()), text.trim_start())
                }
                None => (None, rest),
            };
            (t.parse().unwrap(), m, text.to_string())
        })
        .collect()
}

#[test]
fn inspect_says_how_a_flight_ended_where_the_vehicle_was_and_what_happened_when() {
    let dir = tempfile::tempdir().unwrap();
    // A completed flight and one a pilot takes over 5 s into the plan.
    for (name, fault) in [("done", None), ("taken", Some("m+5"))] {
        let log = dir.path().join(format!("{name}.mcap"));
        let mut args = vec!["demo", "--speed", "10"];
        let log_arg = arg(&log);
        args.extend_from_slice(&["--log", &log_arg]);
        if let Some(at) = fault {
            args.extend_from_slice(&["--pilot-at", at]);
        }
        let r = handover(&args);
        assert_eq!(r.code, if fault.is_some() { 3 } else { 0 }, "{}", r.stderr);
        let i = handover(&["inspect", &log_arg, "--events"]);
        assert_eq!(i.code, 0, "{}", i.stderr);
        let j = inspect_json(&log);
        // The outcome, as the flight's own summary gave it.
        let outcome = line_after(&r.stdout, "outcome: ");
        assert_eq!(line_after(&i.stdout, "outcome: "), outcome, "{}", i.stdout);
        let safety = line_after(&r.stdout, "vehicle: ");
        assert_eq!(line_after(&i.stdout, "safety: "), safety);
        // The vehicle's final state: where the sim says it is (its estimate is the truth
        // here), armed or not as the sim says.
        let fs = &j["final_state"];
        assert_eq!(fs["recorded_at_end"], true, "{j}");
        let ned: Vec<f64> = serde_json::from_value(fs["ned"].clone()).unwrap();
        let truth = sim_position(&r.stderr);
        for k in 0..3 {
            assert!(
                (ned[k] - truth[k]).abs() < 0.1,
                "{ned:?} vs the sim's {truth:?}"
            );
        }
        let stop = &j["stopped"];
        let t_stop = stop["t"].as_f64().unwrap();
        match fault {
            None => {
                assert_eq!(outcome, "completed");
                assert_eq!(j["outcome"]["outcome"], "completed");
                assert_eq!(fs["armed"], false);
                assert_contains(&i.stdout, ", disarmed, at (");
                // The whole mission flown; it landed at the station rs1 (mission (0, -2)).
                assert_eq!(stop["before_horizon"], false, "{j}");
                assert!(t_stop >= 23.0 - 0.025, "{t_stop}");
                let p: Vec<f64> = serde_json::from_value(fs["position"].clone()).unwrap();
                assert!(
                    p[0].abs() < 0.2 && (p[1] + 2.0).abs() < 0.2 && p[2] < 0.1,
                    "{p:?}"
                );
                assert_contains(&i.stdout, "the whole mission flown");
            }
            Some(_) => {
                assert!(outcome.starts_with("aborted: the vehicle left OFFBOARD for POSITION"));
                assert_eq!(j["outcome"]["outcome"], "aborted");
                assert_eq!(
                    (&fs["mode"], &fs["armed"]),
                    (&"POSITION".into(), &true.into())
                );
                assert_contains(&i.stdout, "final state: POSITION, armed, at (");
                assert_contains(&r.stderr, "airborne in Position");
                // Stopped 5 s into the 23 s mission: the pilot's mode shows in the next
                // heartbeat, which comes once a second of sim time.
                assert_eq!(stop["before_horizon"], true, "{j}");
                assert!((4.95..6.1).contains(&t_stop), "{t_stop}");
                assert_contains(
                    &i.stdout,
                    &format!("stopped at mission time {t_stop:.2} s of 23.00 s"),
                );
                assert_contains(&i.stdout, "before the horizon");
            }
        }
        // Every event, in order, with its time; the text and the JSON agree.
        let ev = event_lines(&i.stdout);
        let list = j["event_list"].as_array().unwrap();
        assert_eq!(ev.len(), list.len(), "{}", i.stdout);
        assert_eq!(ev.len() as u64, j["events"].as_u64().unwrap());
        assert!(ev.windows(2).all(|w| w[0].0 <= w[1].0), "{ev:?}");
        for (e, x) in ev.iter().zip(list) {
            assert!((e.0 - x["t"].as_f64().unwrap()).abs() < 1e-3);
            let text = x["text"].as_str().unwrap();
            let shown = if x["warning"] == true {
                format!("warning: {text}")
            } else {
                text.to_string()
            };
            assert_eq!(e.2, shown);
        }
        // The flight's own console lines, in the same order.
        let find = |needle: &str| {
            ev.iter()
                .position(|e| e.2.contains(needle))
                .unwrap_or_else(|| panic!("no event {needle:?} in\n{}", i.stdout))
        };
        let connected = find("connected to PX4 (system 1)");
        let zero = find("mission time 0 (autopilot time");
        assert!(connected < zero);
        assert!(ev[zero].1.is_none_or(|t| t.abs() < 0.05), "{:?}", ev[zero]);
        match fault {
            None => assert!(find("mission complete: commanding land") > zero),
            Some(_) => {
                // The pilot's take-over, at its mission time.
                let took = find("autopilot: Pilot took control");
                let t = ev[took].1.expect("in flight: a mission time");
                assert!((t - 5.0).abs() < 0.3, "{:?}", ev[took]);
                assert!(find("warning: the vehicle left OFFBOARD") > took);
            }
        }

        // Cut short anywhere, the log still inspects, and says the outcome is not in it.
        let bytes = std::fs::read(&log).unwrap();
        for pct in [2, 10, 35, 70, 95, 99] {
            let cut = dir.path().join(format!("{name}-{pct}.mcap"));
            std::fs::write(&cut, &bytes[..bytes.len() * pct / 100]).unwrap();
            for extra in [None, Some("--events"), Some("--json")] {
                let mut a = vec!["inspect".to_string(), arg(&cut)];
                a.extend(extra.map(String::from));
                let c = handover(&a);
                assert_eq!(c.code, 0, "{pct} % {extra:?}: {}\n{}", c.stdout, c.stderr);
                assert!(!c.stderr.contains("panicked"), "{}", c.stderr);
            }
            let c = handover(&["inspect", &arg(&cut)]);
            let cj = inspect_json(&cut);
            if cj["outcome"].is_null() {
                assert_contains(
                    &c.stdout,
                    "outcome: not recorded (the log ends before the flight did",
                );
                if !cj["final_state"].is_null() {
                    assert_eq!(cj["final_state"]["recorded_at_end"], false);
                    assert_contains(&c.stdout, "final state (the last telemetry in the log): ");
                }
            } else {
                // Only the index after the data is cut: the end is there.
                assert_eq!(line_after(&c.stdout, "outcome: "), outcome);
            }
        }
    }
}

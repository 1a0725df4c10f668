//! Flying a fleet (docs/fleet.md, "Flying" and "Covering"): `demo FLEET.toml` flies one
//! built-in sim per vehicle from one companion, each vehicle with its own flight, and covers
//! for a vehicle that leaves.

mod common;
use common::*;

const PAIR: &str = "missions/fleet/mockup-pair.toml";
const CREW: &str = "missions/fleet/substation-crew.toml";

/// `handover demo FLEET ARGS`, the sims standing still while the companion plans (the same
/// flight however busy the machine).
fn fleet_demo(mission: &str, args: &[&str]) -> Run {
    let mut a = vec!["demo", mission, "--sim-waits-for-plans"];
    a.extend_from_slice(args);
    handover(&a)
}

/// The fleet's part of the summary: from `── the fleet ──` on.
fn fleet_part(r: &Run) -> &str {
    let at = r
        .stdout
        .find("── the fleet ──")
        .unwrap_or_else(|| panic!("no fleet summary:\n{}\n{}", r.stdout, r.stderr));
    &r.stdout[at..]
}

/// The closest separation beyond D the summary reports, metres.
fn closest(r: &Run) -> f64 {
    line_after(fleet_part(r), "separation: closest ")
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

/// The operators the summary says no vehicle served.
fn unserved(r: &Run) -> Vec<String> {
    fleet_part(r)
        .lines()
        .find_map(|l| l.strip_prefix("not served: "))
        .map_or_else(Vec::new, |l| {
            l.split(", ")
                .map(|x| x.split(' ').next().unwrap().to_string())
                .collect()
        })
}

#[test]
fn a_pair_flies_a_horizon_one_vehicle_cannot_and_keeps_apart() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("pair.mcap");
    let r = fleet_demo(PAIR, &["--log", &arg(&log)]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    let fleet = fleet_part(&r);
    assert_contains(fleet, "uav1: flew the mission to its end");
    assert_contains(fleet, "uav2: flew the mission to its end");
    assert!(closest(&r) >= 0.0, "{fleet}");
    let rho: f64 = line_after(fleet, "fleet flown: rho = ")
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(rho > 0.0, "{fleet}");
    // Each vehicle's own flight: its own sim and system id.
    assert_contains(&r.stdout, "(system 1)");
    assert_contains(&r.stdout, "(system 2)");
    // One log for the fleet: `inspect` gives each vehicle's summary, read back satisfied,
    // and the fleet's flown score, the same as the flight's.
    let i = handover(&["inspect", &arg(&log), "--json"]);
    assert_eq!(i.code, 0, "{}\n{}", i.stdout, i.stderr);
    let j: serde_json::Value = serde_json::from_str(&i.stdout).unwrap();
    for name in ["uav1", "uav2"] {
        let flown = j["vehicles"][name]["flown"]["rho"].as_f64().unwrap();
        assert!(flown > 0.0, "{name}: {}", i.stdout);
    }
    let logged = j["fleet"]["rho"].as_f64().unwrap();
    assert!(
        (logged - rho).abs() < 0.02,
        "the log's {logged} against the flight's {rho}"
    );
    assert!(j["fleet"]["separation"].as_f64().unwrap() >= 0.0);
    // Its Foxglove layout shows every vehicle, on channels the log has.
    let layout = dir.path().join("layout.json");
    let l = handover(&["inspect", &arg(&log), "--foxglove-layout", &arg(&layout)]);
    assert_eq!(l.code, 0, "{}", l.stderr);
    let text = std::fs::read_to_string(&layout).unwrap();
    let l: serde_json::Value = serde_json::from_str(&text).unwrap();
    let c = &l["configById"];
    let mut named: Vec<String> = c["3D!site"]["topics"]
        .as_object()
        .unwrap()
        .keys()
        .cloned()
        .collect();
    for plot in ["Plot!robustness", "Plot!error"] {
        for p in c[plot]["paths"].as_array().unwrap() {
            let v = p["value"].as_str().unwrap();
            named.push(v.split('.').next().unwrap().to_string());
        }
    }
    named.extend(
        c["map!location"]["topicColors"]
            .as_object()
            .unwrap()
            .keys()
            .cloned(),
    );
    for name in ["uav1", "uav2"] {
        let events = &c[format!("RosOut!events-{name}")]["topicToRender"];
        named.push(events.as_str().unwrap().to_string());
    }
    for name in ["uav1", "uav2"] {
        let own: Vec<&String> = named
            .iter()
            .filter(|t| t.starts_with(&format!("/{name}/")))
            .collect();
        assert!(own.len() >= 6, "{name} in the layout: {own:?}");
        for t in own {
            let bare = &t[name.len() + 1..];
            assert!(
                j["vehicles"][name]["topics"][bare].as_u64().unwrap_or(0) > 0,
                "{t}: not in the log"
            );
        }
    }
    let text = handover(&[
        "inspect",
        &arg(&log),
        "--csv",
        &arg(&dir.path().join("flown.csv")),
    ]);
    assert_eq!(text.code, 0, "{}", text.stderr);
    assert_contains(&text.stdout, "── uav1 ──");
    assert_contains(&text.stdout, "── the fleet ──");
    for name in ["uav1", "uav2"] {
        let csv = dir.path().join(format!("flown-{name}.csv"));
        let text = std::fs::read_to_string(&csv).unwrap();
        assert!(text.starts_with("t,x,y,z"), "{name}: {text}");
    }
    // Its pictures: the fleet's (every vehicle's path, the separation over time), then one
    // per vehicle, each as its own log's.
    let p = handover(&[
        "plot",
        &arg(&log),
        "--out",
        &arg(&dir.path().join("pic.svg")),
    ]);
    assert_eq!(p.code, 0, "{}", p.stderr);
    let fleet_pic = std::fs::read_to_string(dir.path().join("pic.svg")).unwrap();
    for text in [
        "uav1 flown",
        "uav2 flown",
        "separation of each pair",
        "uav1–uav2",
    ] {
        assert!(fleet_pic.contains(text), "the fleet's picture says {text}");
    }
    for name in ["uav1", "uav2"] {
        let svg = dir.path().join(format!("pic-{name}.svg"));
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.contains("<svg") && text.contains("flown"), "{name}");
    }
    // Every line on the terminal says which vehicle it is of.
    for l in r.stderr.lines().filter(|l| l.contains("mission time 0")) {
        assert!(l.starts_with("uav1: ") || l.starts_with("uav2: "), "{l}");
    }
}

#[test]
fn a_dropped_vehicle_holds_apart_and_its_workers_are_covered_or_reported() {
    // uav2 leaves before serving anyone: its two workers. At twice real time, so that the
    // three flights keep their streams on a busy machine as they would on their own.
    let drop = ["--no-log", "--speed", "2", "--drop", "uav2,0.5"];
    let covered = fleet_demo(CREW, &drop);
    let alone = fleet_demo(CREW, &[&drop[..], &["--no-cover"]].concat());
    for r in [&covered, &alone] {
        let fleet = fleet_part(r);
        assert_contains(fleet, "uav2: left the mission at (-2.5");
        assert_contains(fleet, "as told (--drop)");
        assert!(closest(r) >= 0.0, "never closer than D: {fleet}");
        // Safe: no vehicle without a confirmed safe state (exit 4), none refused (exit 1).
        assert_eq!(r.code, 3, "{}\n{}", r.stdout, r.stderr);
    }
    // uav2 was put in its safe state before its stream stopped: its sim saw it hold in the
    // air, where it was left, at rest.
    for r in [&covered, &alone] {
        let sim = r
            .stderr
            .lines()
            .find(|l| l.starts_with("uav2: sim: at "))
            .unwrap_or_else(|| panic!("no account of uav2's sim:\n{}", r.stderr));
        assert!(
            sim.contains("airborne in Hold") && sim.contains("speed 0.00 m/s"),
            "{sim}"
        );
    }
    // Without covering, uav2's two workers stay unserved, and are said so.
    let mut lost = unserved(&alone);
    lost.sort();
    assert_eq!(
        lost,
        vec!["north-yard", "west-base"],
        "{}",
        fleet_part(&alone)
    );
    // Covering: each of them is handed over, and said served, or not handed over and why;
    // and it never serves fewer workers than flying on alone.
    let fleet = fleet_part(&covered);
    for op in ["west-base", "north-yard"] {
        assert!(
            fleet.lines().any(|l| l.contains(op)
                && (l.starts_with("handed over at ") || l.starts_with("not handed over: "))),
            "{op} is not reported: {fleet}"
        );
    }
    assert!(
        unserved(&covered).len() <= lost.len(),
        "covering served fewer: {fleet} against {}",
        fleet_part(&alone)
    );
}

#[test]
fn a_fleets_faults_name_its_vehicles_and_one_vehicle_has_no_drop() {
    let r = handover(&["demo", PAIR, "--gust", "uav9:m+2,1,3,0,0"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert_contains(&r.stderr, "no vehicle uav9 in this fleet (uav1, uav2)");
    let r = handover(&["demo", PAIR, "--drop", "uav2"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert_contains(&r.stderr, "--drop uav2: expected NAME,T");
    let r = handover(&[
        "demo",
        PAIR,
        "--blackout",
        "uav1:m+1,m+2",
        "--blackout",
        "uav1:m+3,m+4",
    ]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert_contains(&r.stderr, "--blackout is given 2 times for uav1");
    let r = handover(&["demo", "missions/mockup.toml", "--drop", "vehicle,3"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert_contains(&r.stderr, "this mission has one vehicle");
    let r = handover(&["demo", "--gust", "uav1:m+2,1,3,0,0"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert_contains(&r.stderr, "this mission has one vehicle");
}

#[test]
fn a_fault_marked_for_one_vehicle_reaches_only_its_sim() {
    // A blackout of uav2 alone: uav2's link goes quiet for 2 s (it holds and comes back),
    // uav1 flies on undisturbed.
    let r = fleet_demo(PAIR, &["--no-log", "--blackout", "uav2:m+3,m+5"]);
    let uav1: Vec<&str> = r
        .stderr
        .lines()
        .filter(|l| l.starts_with("uav1: "))
        .collect();
    let uav2: Vec<&str> = r
        .stderr
        .lines()
        .filter(|l| l.starts_with("uav2: "))
        .collect();
    assert!(
        uav2.iter().any(|l| l.contains("link")),
        "uav2 saw no link loss:\n{}",
        uav2.join("\n")
    );
    assert!(
        !uav1.iter().any(|l| l.contains("link lost")),
        "uav1 saw uav2's fault:\n{}",
        uav1.join("\n")
    );
    assert!(closest(&r) >= 0.0, "{}", fleet_part(&r));
}

#[test]
fn fly_connects_each_vehicle_by_name_and_refuses_what_does_not_add_up() {
    let r = handover(&["fly", PAIR, "--connect", "uav3=udpin:0.0.0.0:14540"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert_contains(&r.stderr, "no vehicle uav3 in this fleet (uav1, uav2)");
    let r = handover(&["fly", PAIR, "--connect", "uav1=udpin:0.0.0.0:14540"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert_contains(&r.stderr, "vehicle uav2 has no --connect uav2=URL");
    let r = handover(&[
        "fly",
        PAIR,
        "--connect",
        "uav1=udpin:0.0.0.0:14540",
        "--connect",
        "uav1=udpin:0.0.0.0:14541",
    ]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert_contains(&r.stderr, "uav1 is connected twice");
    let r = handover(&[
        "fly",
        "missions/mockup.toml",
        "--connect",
        "udpin:0.0.0.0:1",
        "--connect",
        "udpin:0.0.0.0:2",
    ]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert_contains(&r.stderr, "one vehicle takes one URL");
}

/// One `handover sim` process per port, at 5x, as vehicle `v`'s autopilot (system id
/// `v + 1`) sending to `127.0.0.1:ports[v]`.
fn autopilots(ports: &[u16]) -> Vec<std::process::Child> {
    ports
        .iter()
        .enumerate()
        .map(|(v, p)| {
            std::process::Command::new(env!("CARGO_BIN_EXE_handover"))
                .args(["sim", "--speed", "5", "--system-id", &(v + 1).to_string()])
                .args(["--udp-out", &format!("127.0.0.1:{p}")])
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect()
}

/// A free UDP port of 127.0.0.1 (bound, then let go).
fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[test]
fn fly_flies_a_pair_on_two_autopilots_of_their_own() {
    // Two `handover sim` processes, as two vehicles' autopilots, each with its system id.
    let ports = [free_port(), free_port()];
    fly_pair_on(
        &ports,
        &[
            "--no-log",
            "--connect",
            &format!("uav1=udpin:127.0.0.1:{}", ports[0]),
            "--connect",
            &format!("uav2=udpin:127.0.0.1:{}", ports[1]),
        ],
    );
}

/// Flies the pair with `fly ARGS` against a `handover sim` per port (`autopilots`): both
/// systems connected, the fleet satisfied and never closer than `D`.
fn fly_pair_on(ports: &[u16], args: &[&str]) -> Run {
    let sims = autopilots(ports);
    let r = handover(&[&["fly", PAIR][..], args].concat());
    for mut s in sims {
        let _ = s.kill();
        let _ = s.wait();
    }
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stdout, "(system 1)");
    assert_contains(&r.stdout, "(system 2)");
    assert_contains(fleet_part(&r), "fleet flown: rho = ");
    assert!(closest(&r) >= 0.0, "{}", fleet_part(&r));
    r
}

#[test]
fn fly_flies_a_pair_on_one_link_told_apart_by_system_id() {
    // Two `handover sim` processes, as two autopilots sending to one companion port, as
    // vehicles sharing a radio or a router's port.
    let port = free_port();
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("one-link.mcap");
    let url = format!("udpin:127.0.0.1:{port}");
    let r = fly_pair_on(&[port, port], &["--log", &arg(&log), "--connect", &url]);
    assert_contains(&r.stderr, "uav2: waiting for the heartbeat of system 2");
    // Each vehicle's part of the log is of its own autopilot.
    let j = handover(&["inspect", &arg(&log), "--json"]);
    assert_eq!(j.code, 0, "{}", j.stderr);
    let j: serde_json::Value = serde_json::from_str(&j.stdout).unwrap();
    assert!(j["fleet"]["rho"].as_f64().unwrap() > 0.0, "{j}");
    for (name, sys) in [("uav1", "1"), ("uav2", "2")] {
        let v = &j["vehicles"][name]["metadata"];
        assert_eq!(v["vehicle"]["system"], sys, "{name}: {v}");
        assert_eq!(v["handover"]["fleet_vehicle"], name, "{name}: {v}");
    }
}

#[test]
fn vehicles_on_one_link_need_system_ids_of_their_own() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(PAIR).unwrap();
    for (what, edited, says) in [
        (
            "none",
            text.replacen("system_id = 2\n", "", 1),
            "vehicles uav1, uav2 share udpin:127.0.0.1:9: give each [[vehicles]] entry its autopilot's system_id",
        ),
        (
            "the same",
            text.replacen("system_id = 2\n", "system_id = 1\n", 1),
            "vehicles[1].system_id: system id 1 is already vehicles[0]'s",
        ),
    ] {
        let file = dir.path().join("pair.toml");
        std::fs::write(&file, edited).unwrap();
        let r = handover(&["fly", &arg(&file), "--connect", "udpin:127.0.0.1:9"]);
        assert_eq!(r.code, 2, "{what}: {}", r.stderr);
        assert_contains(&r.stderr, says);
    }
}

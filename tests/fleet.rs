//! Fleets (`[[vehicles]]`, docs/fleet.md): the file, the fleet's score, `check` and `eval`.

mod common;
use common::*;
use handover::coord::Enu;
use handover::mission::{self, Fleet};
use handover::spec::{self, fleet_score};
use handover::traj::{self, TrajSettings};

const PAIR: &str = "missions/fleet/mockup-pair.toml";

fn pair() -> Fleet {
    mission::load_fleet(&at(PAIR)).unwrap()
}

/// The mock-up with its `[vehicle]` written as a one-entry `[[vehicles]]`.
fn mockup_as_fleet_of_one() -> String {
    let text = std::fs::read_to_string(at("missions/mockup.toml")).unwrap();
    let table = "[vehicle]\n";
    assert!(text.contains(table));
    text.replacen(table, "[[vehicles]]\nname = \"uav1\"\nsystem_id = 1\n", 1)
}

/// Vehicle `v`'s plan for the operators `u` alone (the others keep-out), on its own mission,
/// ending at station `end` (planned apart, two vehicles could end in the same station).
fn plan_alone(f: &Fleet, v: usize, u: &[bool], end: &str) -> spec::Trajectory {
    let mut m = f.vehicles[v].mission.serving(u);
    m.stations.retain(|s| s.name == end);
    traj::plan(&m, &TrajSettings::default()).unwrap().trajectory
}

#[test]
fn a_fleet_of_one_plans_and_scores_bit_for_bit_as_its_vehicle() {
    let (_d, one) = temp_file("one.toml", &mockup_as_fleet_of_one());
    let dir = tempfile::tempdir().unwrap();
    let csv = |name: &str| dir.path().join(name);
    for (m, out) in [
        (at("missions/mockup.toml"), csv("twin.csv")),
        (one.clone(), csv("one.csv")),
    ] {
        let r = handover(&["plan".to_string(), arg(&m), "--csv".into(), arg(&out)]);
        assert_eq!(r.code, 0, "{}", r.stderr);
    }
    let (a, b) = (
        std::fs::read(csv("twin.csv")).unwrap(),
        std::fs::read(csv("one.csv")).unwrap(),
    );
    assert!(a == b, "the one-entry fleet planned another trajectory");
    let twin = handover(&["eval", "missions/mockup.toml", &arg(&csv("twin.csv"))]);
    let fleet = handover(&["eval".to_string(), arg(&one), arg(&csv("twin.csv"))]);
    assert_eq!(twin.code, 0, "{}", twin.stderr);
    assert_eq!(twin.stdout, fleet.stdout);
    let f = mission::load_fleet(&one).unwrap();
    assert_eq!(f.vehicles.len(), 1);
    assert_eq!(f.vehicles[0].name, "uav1");
    assert_eq!(
        f.vehicles[0].mission,
        mission::load(&at("missions/mockup.toml")).unwrap()
    );
}

#[test]
fn the_fleet_score_is_the_best_of_every_assignment() {
    let f = pair();
    // Each vehicle's plan for its operator alone, and a third vehicle that hovers in station
    // rs1 throughout: 3^2 assignments, each scored on its own.
    let rs1 = Enu::new(0.0, -2.0, 1.0);
    let mut three = f.clone();
    let mut third = f.vehicles[0].clone();
    third.name = "uav3".into();
    third.mission.vehicle.start = rs1;
    three.vehicles.push(third);
    let mut trajs = vec![
        plan_alone(&f, 0, &[true, false], "rs2"),
        plan_alone(&f, 1, &[false, true], "rs1"),
    ];
    let n = f.site().timing.n;
    let mut hover = trajs[0].clone();
    hover.p = vec![rs1; n + 1];
    trajs.push(hover);
    for (fleet, k) in [(&f, 2usize), (&three, 3)] {
        let ps: Vec<&[Enu]> = trajs[..k].iter().map(|t| t.p.as_slice()).collect();
        let got = fleet_score(fleet, &ps).unwrap();
        assert!(got.exact);
        let mut best = f64::NEG_INFINITY;
        for code in 0..k.pow(2) {
            let owner = [code % k, code / k];
            let worst = (0..k)
                .map(|v| {
                    let u: Vec<bool> = owner.iter().map(|o| *o == v).collect();
                    spec::score(&fleet.vehicles[v].mission.serving(&u), ps[v])
                        .unwrap()
                        .tasks
                })
                .fold(f64::INFINITY, f64::min);
            best = best.max(worst);
        }
        assert!(
            (got.tasks - best).abs() < 1e-12,
            "{k} vehicles: fleet {} against every assignment {best}",
            got.tasks
        );
        // Each operator once, each by the vehicle that planned for it.
        assert_eq!(got.assignment[0], [0]);
        assert_eq!(got.assignment[1], [1]);
        let sep = got.separation.unwrap().0;
        let safety = got
            .vehicles
            .iter()
            .map(|s| s.safety)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(got.rho, sep.min(safety).min(got.tasks));
    }
}

#[test]
fn two_vehicles_meet_a_horizon_one_cannot_and_eval_scores_them() {
    // One vehicle's bound on the pair's site is above its horizon; the fleet's is below.
    let r = handover(&["check", PAIR]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stdout, "fleet      2 vehicles, separation 1 m");
    assert_contains(&r.stdout, "vehicle    uav2 (system 2): start [-0.5, -1, 1]");
    let f = pair();
    let one = handover::tour::time_lower_bound(&f.vehicles[0].mission);
    let fleet = f.time_lower_bound(handover::tour::time_lower_bound);
    let horizon = f.site().timing.horizon;
    assert!(one > horizon && fleet < horizon, "one {one}, fleet {fleet}");

    let dir = tempfile::tempdir().unwrap();
    let files: Vec<_> = [(0, [true, false], "rs2"), (1, [false, true], "rs1")]
        .iter()
        .map(|(v, u, end)| {
            let p = dir.path().join(format!("uav{}.csv", v + 1));
            std::fs::write(&p, plan_alone(&f, *v, u, end).to_csv()).unwrap();
            p
        })
        .collect();
    let r = handover(&[
        "eval".to_string(),
        PAIR.into(),
        arg(&files[0]),
        arg(&files[1]),
    ]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stdout, "vehicle \"uav1\" serves ho1");
    assert_contains(&r.stdout, "vehicle \"uav2\" serves ho2");
    assert_contains(&r.stdout, "separation Sep");
    let rho: f64 = line_after(&r.stdout, "rho = ").trim().parse().unwrap();
    assert!(rho > 0.0, "{}", r.stdout);
    let j = handover(&[
        "eval".to_string(),
        PAIR.into(),
        arg(&files[0]),
        arg(&files[1]),
        "--json".into(),
    ]);
    let v: serde_json::Value = serde_json::from_str(&j.stdout).unwrap();
    assert!(
        (v["rho"].as_f64().unwrap() - rho).abs() < 1e-6,
        "{}",
        j.stdout
    );
    assert!(v["separation"]["sep"].as_f64().unwrap() >= rho);
    let e: f64 = v["vehicles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x["evaluation"]["energy"].as_f64().unwrap())
        .sum();
    assert_eq!(v["energy"].as_f64().unwrap(), e);

    // The same trajectories swapped: the vehicles' starts are not where those start.
    let r = handover(&[
        "eval".to_string(),
        PAIR.into(),
        arg(&files[1]),
        arg(&files[0]),
    ]);
    assert_eq!(r.code, 3, "{}", r.stdout);
    assert_contains(&r.stdout, "violation");
}

#[test]
fn a_fleet_is_refused_where_one_vehicle_is_taken_and_eval_wants_one_file_each() {
    let r = handover(&["spec", PAIR]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert_contains(
        &r.stderr,
        "vehicles[1]: the mission is a fleet of 2 vehicles (\"uav1\", \"uav2\"); this command takes one vehicle",
    );
    assert_contains(&r.stderr, &format!("{PAIR}:24:1"));
    let (_d, csv) = temp_file("a.csv", "t,x,y,z,vx,vy,vz,ax,ay,az\n");
    let r = handover(&["eval".to_string(), PAIR.into(), arg(&csv)]);
    assert_eq!(r.code, 2);
    assert_contains(
        &r.stderr,
        "a fleet of 2 vehicles (uav1, uav2); give one trajectory per vehicle, in that order, not 1",
    );
}

#[test]
fn check_reports_every_fleet_mistake_at_its_line() {
    let text = std::fs::read_to_string(at(PAIR))
        .unwrap()
        .replacen("name = \"uav2\"", "name = \"uav1\"", 1)
        .replacen("start = [-0.5, -1.0, 1.0]", "start = [0.5, 1.5, 1.0]", 1)
        .replacen("separation = 1.0 ", "separation = 0.0 ", 1);
    let (_d, p) = temp_file("bad.toml", &text);
    let r = handover(&["check".to_string(), arg(&p)]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    let f = arg(&p);
    assert_contains(
        &r.stderr,
        &format!("{f}:25:8: vehicles[1].name: the name \"uav1\" is already used by vehicles[0]"),
    );
    assert_contains(
        &r.stderr,
        &format!("{f}:33:14: fleet.separation: must be a positive number of m, not 0"),
    );
}

#[test]
fn plan_assigns_the_operators_keeps_the_vehicles_apart_and_writes_a_csv_each() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("pair.csv");
    let r = handover(&["plan".to_string(), PAIR.into(), "--csv".into(), arg(&out)]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert_contains(
        &r.stdout,
        "fleet tour of \"mockup-pair\" (2 vehicles, minimizing the makespan, optimal)",
    );
    assert_contains(&r.stdout, "uav1 serves ho1");
    assert_contains(&r.stdout, "uav2 serves ho2");
    assert_contains(&r.stdout, "verdict    satisfied");
    let files = [
        dir.path().join("pair-uav1.csv"),
        dir.path().join("pair-uav2.csv"),
    ];
    // What plan wrote, eval scores the same: satisfied, apart at every sample.
    let ev = handover(&[
        "eval".to_string(),
        PAIR.into(),
        arg(&files[0]),
        arg(&files[1]),
        "--json".into(),
    ]);
    assert_eq!(ev.code, 0, "{}\n{}", ev.stdout, ev.stderr);
    let v: serde_json::Value = serde_json::from_str(&ev.stdout).unwrap();
    let rho = v["rho"].as_f64().unwrap();
    let sep = v["separation"]["sep"].as_f64().unwrap();
    assert!(rho > 0.0 && sep > 0.0, "rho {rho}, Sep {sep}");
    assert_contains(&r.stdout, &format!("rho = {rho:.6}"));
    // Each vehicle ends in a station of its own.
    let ends: Vec<String> = v["vehicles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| {
            x["evaluation"]["sequence"]
                .as_array()
                .unwrap()
                .last()
                .unwrap()["name"]
                .to_string()
        })
        .collect();
    assert_ne!(ends[0], ends[1], "{ends:?}");
    // A fleet's plan has no single plan file yet, and says so.
    let r = handover(&["plan", PAIR, "--out", "x.json"]);
    assert_eq!(r.code, 2);
    assert_contains(&r.stderr, "--out is for one vehicle");
    // Its picture is the fleet's: every vehicle's plan, the separation over time.
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("pair.svg");
    let r = handover(&["plan", PAIR, "--svg", &arg(&svg)]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let text = std::fs::read_to_string(&svg).unwrap();
    for want in [
        "uav1 plan",
        "uav2 plan",
        "separation of each pair",
        "plan of fleet",
    ] {
        assert!(text.contains(want), "the fleet's picture says {want}");
    }
}

#[test]
fn tour_of_a_fleet_gives_each_vehicle_its_operators_and_the_makespan() {
    let r = handover(&["tour", PAIR, "--json"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    assert_eq!(v["optimal"], true);
    let vehicles = v["vehicles"].as_array().unwrap();
    assert_eq!(vehicles.len(), 2);
    let times: Vec<f64> = vehicles
        .iter()
        .map(|x| x["time"].as_f64().unwrap())
        .collect();
    let makespan = v["makespan"].as_f64().unwrap();
    assert_eq!(makespan, times.iter().copied().fold(0.0, f64::max));
    // Below one vehicle's bound: sharing the operators is what buys the horizon.
    let one = handover::tour::time_lower_bound(&pair().vehicles[0].mission);
    assert!(makespan < v["horizon"].as_f64().unwrap() && makespan < one);
    let mut served: Vec<String> = vehicles
        .iter()
        .flat_map(|x| {
            x["serves"]
                .as_array()
                .unwrap()
                .iter()
                .map(|s| s.to_string())
        })
        .collect();
    served.sort();
    assert_eq!(served, ["\"ho1\"", "\"ho2\""]);
}

#[test]
fn a_vehicle_planned_among_traffic_keeps_its_distance_at_every_sample() {
    // Another vehicle hovers, for the whole mission, where the mock-up's plan passes half way
    // along its first leg: planned with it as traffic, the plan goes round it by D.
    let m = mission::load(&at("missions/mockup.toml")).unwrap();
    let s = TrajSettings::default();
    let free = traj::plan(&m, &s).unwrap();
    let first = free.score.schedule[0].start;
    let hover = free.trajectory.p[first / 2];
    let d = 0.6;
    let mut among = m.clone();
    among.traffic = vec![mission::Traffic {
        name: "other".into(),
        p: vec![hover],
        separation: d,
    }];
    assert!(spec::score(&among, &free.trajectory.p).unwrap().safety < 0.0);
    let planned = traj::plan(&among, &s).unwrap();
    let closest = planned
        .trajectory
        .p
        .iter()
        .map(|x| (*x - hover).norm())
        .fold(f64::INFINITY, f64::min);
    assert!(closest >= d, "closest {closest} m, separation {d} m");
    assert!(planned.score.rho > 0.0, "rho {}", planned.score.rho);
    // With no traffic the mission is the file's: the same score as before.
    assert_eq!(spec::score(&m, &free.trajectory.p).unwrap(), free.score);
}

#[test]
fn check_refuses_more_vehicles_than_the_stations_can_hold_at_the_end() {
    // A third vehicle on the pair's site: three must end in two stations 0.6 m wide, 1 m apart.
    let text = std::fs::read_to_string(at(PAIR)).unwrap().replacen(
        "[fleet]",
        "[[vehicles]]\nname = \"uav3\"\nstart = [2.5, -2.0, 1.0]\nmax_velocity = 1.1\n\
         max_acceleration = 1.1\ncapacity = 1\n\n[fleet]",
        1,
    );
    let (_d, p) = temp_file("trio.toml", &text);
    let r = handover(&["check".to_string(), arg(&p)]);
    assert_eq!(r.code, 3, "{}\n{}", r.stdout, r.stderr);
    let line = text
        .lines()
        .position(|l| l.starts_with("separation"))
        .unwrap()
        + 1;
    assert_contains(
        &r.stderr,
        &format!(
            "{}:{line}:14: fleet.separation: the 3 vehicles must each end at rest in a station, 1 m apart, but the 2 station(s) hold one vehicle each",
            arg(&p)
        ),
    );
    assert_contains(&r.stderr, "add 1 station(s), fly 2 vehicle(s)");
}

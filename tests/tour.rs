//! The tour planner and the initial trajectory.

mod common;
use common::*;
use handover::mission::{self, Mission};
use handover::spec::{self, Graph, Task};
use handover::tour::{self, paths, Cost, Problem, Stop, TourSettings};
use handover::traj;

fn load(name: &str) -> Mission {
    mission::load(&at(&format!("missions/{name}"))).unwrap()
}

fn names(m: &Mission, stops: &[Stop]) -> Vec<String> {
    stops
        .iter()
        .map(|s| match *s {
            Stop::Handover(q) => m.operators[q].name.clone(),
            Stop::Refill(r) | Stop::End(r) => m.stations[r].name.clone(),
        })
        .collect()
}

#[test]
fn the_mockup_tour_serves_ho1_first() {
    let m = load("mockup.toml");
    for cost in [Cost::Time, Cost::Distance] {
        let t = tour::plan(&m, cost, &TourSettings::default()).unwrap();
        assert_eq!(
            names(&m, &t.tour.stops),
            ["ho1", "rs1", "ho2", "rs1"],
            "{cost:?}"
        );
        assert!(t.tour.optimal && t.fits());
    }
}

#[test]
fn every_mission_gets_a_tour_and_a_feasible_satisfying_guess() {
    for path in missions() {
        let m = mission::load(&path).unwrap();
        let t = tour::plan(&m, Cost::Time, &TourSettings::default()).unwrap();
        assert!(t.fits(), "{}: {t}", m.name);
        let g = traj::initial(&m, &t, &traj::GuessSettings::default()).unwrap();
        assert_eq!(g.violations(&m), Vec::<String>::new(), "{}", m.name);
        let sc = spec::score(&m, &g.p).unwrap();
        assert!(sc.rho > 0.0, "{}: rho {}", m.name, sc.rho);
        // The guess flies the tour's order.
        let flown: Vec<Task> = sc.schedule.iter().map(|s| s.task).collect();
        assert_eq!(flown, traj::tasks_of(&t.tour.stops), "{}", m.name);
    }
}

#[test]
fn the_mockup_guess_reaches_the_geometric_limit() {
    // Handover boxes 0.4 m wide: 0.2 is the most any trajectory can reach.
    let m = load("mockup.toml");
    let t = tour::plan(&m, Cost::Time, &TourSettings::default()).unwrap();
    let g = traj::initial(&m, &t, &traj::GuessSettings::default()).unwrap();
    let sc = spec::score(&m, &g.p).unwrap();
    assert!((sc.rho - 0.2).abs() < 1e-9, "{}", sc.rho);
    assert!(sc.safety >= paths::DEFAULT_CLEARANCE - 1e-6);
}

#[test]
fn a_tower_between_two_operators_lengthens_the_move() {
    let text = std::fs::read_to_string(at("missions/mockup.toml")).unwrap();
    let with = mission::parse(&text, "with.toml").unwrap();
    let cut = text.find("[[obstacles]]").unwrap();
    let end = text.find("[[stations]]").unwrap();
    let without =
        mission::parse(&format!("{}{}", &text[..cut], &text[end..]), "without.toml").unwrap();
    let pw = tour::problem_for(&with, Cost::Time).unwrap();
    let po = tour::problem_for(&without, Cost::Time).unwrap();
    let (a, b) = (pw.operator_node(0), pw.operator_node(1));
    assert!(
        pw.c(a, b) > po.c(a, b) + 0.3,
        "ho1 -> ho2 with the tower {} s, without {} s",
        pw.c(a, b),
        po.c(a, b)
    );
    // The path itself goes around: no segment crosses the tower.
    let planner = paths::Planner::new(&with, paths::DEFAULT_CLEARANCE);
    let p = planner
        .path(
            with.operators[0].handover.center(),
            with.operators[1].handover.center(),
        )
        .unwrap();
    assert!(p.points.len() > 2);
    for s in p.points.windows(2) {
        assert!(!paths::crosses(&with.obstacles[0].region, s[0], s[1]));
    }
}

/// Brute force over every sequence of the spec's graph (which leaves out only dominated
/// refills).
fn brute(p: &Problem) -> f64 {
    Graph::starting_with(p.operators, p.stations, p.capacity, p.tools_at_start)
        .sequences()
        .iter()
        .map(|seq| {
            let stops: Vec<Stop> = seq
                .iter()
                .map(|t| match *t {
                    Task::Handover(q) => Stop::Handover(q),
                    Task::Refill(r) => Stop::Refill(r),
                    Task::End(r) => Stop::End(r),
                })
                .collect();
            assert_eq!(traj::tasks_of(&stops), *seq);
            p.cost_of(&stops)
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn the_dp_is_optimal_against_brute_force() {
    let mut seed = 12345u64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for case in 0..60 {
        let n = 1 + case % 6;
        let m = 1 + case % 3;
        let cap = 1 + case % 4;
        let k = 1 + n + m;
        // Asymmetric costs, as the time model gives (arrivals pass approach boxes).
        let cost: Vec<f64> = (0..k * k)
            .map(|i| {
                if i / k == i % k {
                    0.0
                } else {
                    0.5 + 10.0 * rnd()
                }
            })
            .collect();
        // Sometimes part of the load is already handed out (a replan in flight).
        let tools_at_start = if case % 5 == 4 { case % (cap + 1) } else { cap };
        let p = Problem {
            operators: n,
            stations: m,
            capacity: cap,
            tools_at_start,
            cost,
        };
        let t = tour::solve(&p, &TourSettings::default()).unwrap();
        assert!(p.is_valid(&t.stops), "{t:?}");
        assert!((p.cost_of(&t.stops) - t.cost).abs() < 1e-9);
        let b = brute(&p);
        assert!(
            (t.cost - b).abs() < 1e-9,
            "case {case}: DP {} vs brute force {b}",
            t.cost
        );
    }
}

#[test]
fn tour_reports_a_horizon_it_cannot_fit() {
    let text = std::fs::read_to_string(at("missions/mockup.toml")).unwrap();
    let (_d, p) = temp_file(
        "short.toml",
        &text.replace("horizon = 23.0", "horizon = 15.0"),
    );
    let r = handover(&["tour".to_string(), arg(&p)]);
    assert_eq!(r.code, 3, "{}", r.stdout);
    assert_contains(&r.stdout, "does not fit: needs 22.4 s");
    assert_contains(&r.stdout, "horizon 15 s");
    // The guess alone is still written, squeezed into the horizon, with the reason.
    let r = handover(&["plan".to_string(), arg(&p), "--guess-only".into()]);
    assert_eq!(r.code, 3, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stdout, "note: the tour does not fit: it needs");
    assert_contains(&r.stdout, "NOT satisfied");
}

#[test]
fn tour_json_has_the_documented_keys() {
    let r = handover(&[
        "tour",
        "missions/mockup.toml",
        "--json",
        "--cost",
        "distance",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let j: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    for key in ["sequence", "cost", "optimal", "total_time", "horizon"] {
        assert!(j.get(key).is_some(), "{key}: {j}");
    }
    assert_eq!(j["cost_model"], "distance");
    assert_eq!(j["optimal"], true);
    let seq: Vec<(&str, &str)> = j["sequence"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| (s["kind"].as_str().unwrap(), s["name"].as_str().unwrap()))
        .collect();
    assert_eq!(
        seq,
        [
            ("handover", "ho1"),
            ("refill", "rs1"),
            ("handover", "ho2"),
            ("end", "rs1")
        ]
    );
}

#[test]
fn plan_writes_a_guess_that_eval_accepts() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("guess.csv");
    let r = handover(&[
        "plan".to_string(),
        "missions/mockup.toml".into(),
        "--guess-only".into(),
        "--csv".into(),
        arg(&csv),
    ]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    let r = handover(&["eval".to_string(), "missions/mockup.toml".into(), arg(&csv)]);
    assert_eq!(r.code, 0, "{}", r.stdout);
    assert_contains(
        &r.stdout,
        "feasible (dynamics, limits, start and end at rest)",
    );
    assert_contains(&r.stdout, "rho = 0.200000");
}

#[test]
fn large_sites_fall_back_to_a_bounded_heuristic() {
    let m = load("substation.toml");
    let p = tour::problem_for(&m, Cost::Time).unwrap();
    let exact = tour::solve(&p, &TourSettings::default()).unwrap();
    let h = tour::solve(
        &p,
        &TourSettings {
            max_exact_operators: 3,
            ..TourSettings::default()
        },
    )
    .unwrap();
    assert!(exact.optimal && !h.optimal);
    assert!(p.is_valid(&h.stops));
    assert!(h.cost >= exact.cost - 1e-9 && h.lower_bound <= exact.cost + 1e-9);
}

#[test]
fn the_heuristic_tour_is_within_5_percent_of_the_exact_one_on_yards() {
    // Above 12 operators the tour is a heuristic with a lower bound; where the exact DP still
    // runs (up to 16) it is compared with it.
    for (n, seed) in [(13, 1), (14, 2), (15, 3), (16, 4)] {
        let m = yard(n, 20 * n + 60, seed);
        let p = tour::problem_for(&m, Cost::Time).unwrap();
        let h = tour::solve(&p, &TourSettings::default()).unwrap();
        let exact = tour::solve(
            &p,
            &TourSettings {
                max_exact_operators: 16,
                ..TourSettings::default()
            },
        )
        .unwrap();
        assert!(!h.optimal && exact.optimal);
        assert!(p.is_valid(&h.stops));
        let gap = (h.cost - exact.cost) / exact.cost;
        eprintln!(
            "yard-{n}: heuristic {:.2} s, exact {:.2} s, gap {:.2} %, reported bound {:.2} s",
            h.cost,
            exact.cost,
            100.0 * gap,
            h.lower_bound
        );
        assert!(gap <= 0.05, "yard-{n}: gap {:.1} %", 100.0 * gap);
        assert!(h.lower_bound <= exact.cost + 1e-9);
    }
}

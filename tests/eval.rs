//! `handover spec` and `handover eval` from the command line.

mod common;
use common::*;
use handover::coord::Enu;
use handover::mission;
use handover::spec::{self, formula, Trajectory};
use handover::stl;

/// Positions through key points `(t, point)`, linear in between, as a trajectory whose
/// velocity and acceleration columns are differences (a "measured" trace, not a plan).
fn keyframes(keys: &[(f64, [f64; 3])], dt: f64, horizon: f64) -> Trajectory {
    let n = (horizon / dt).round() as usize;
    let at = |t: f64| {
        let i = keys.iter().rposition(|k| k.0 <= t).unwrap();
        if i + 1 == keys.len() {
            return Enu::from_array(keys[i].1);
        }
        let (t0, a) = keys[i];
        let (t1, b) = keys[i + 1];
        let s = (t - t0) / (t1 - t0);
        Enu::from_array(a) + (Enu::from_array(b) - Enu::from_array(a)) * s
    };
    let p: Vec<Enu> = (0..=n).map(|k| at(k as f64 * dt)).collect();
    let v: Vec<Enu> = (0..=n)
        .map(|k| {
            if k == 0 || k == n {
                Enu::default()
            } else {
                (p[k + 1] - p[k]) * (1.0 / dt)
            }
        })
        .collect();
    let a = vec![Enu::default(); n + 1];
    Trajectory { dt, p, v, a }
}

/// The mock-up flown ho1 (from the front), rs1, ho2 (from the side), rs1.
fn mockup_flight() -> Trajectory {
    keyframes(
        &[
            (0.0, [0.5, 2.0, 1.0]),
            (1.0, [0.75, 0.0, 1.3]),
            (1.5, [1.2, 0.0, 1.3]),
            (5.0, [1.2, 0.0, 1.3]),
            (6.5, [0.0, -2.0, 1.0]),
            (10.0, [0.0, -2.0, 1.0]),
            (11.5, [-1.2, -0.45, 1.3]),
            (12.0, [-1.2, 0.0, 1.3]),
            (15.5, [-1.2, 0.0, 1.3]),
            (17.0, [0.0, -2.0, 1.0]),
        ],
        0.05,
        23.0,
    )
}

#[test]
fn spec_prints_a_formula_that_parses_back() {
    let r = handover(&["spec", "missions/mockup.toml"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_contains(&r.stdout, "2 valid sequence(s)");
    let parsed = stl::parse(&r.stdout).unwrap();
    let m = mission::load(&at("missions/mockup.toml")).unwrap();
    assert_eq!(parsed, formula::mission(&m, 100).unwrap());
    assert_contains(&r.stdout, "once[0,2]");
    assert_contains(
        &r.stdout,
        "always[0,3] in_box(p, [1, -0.2, 1.1], [1.4, 0.2, 1.5])",
    );
}

#[test]
fn spec_of_a_large_site_shows_one_sequence_with_a_note() {
    let r = handover(&["spec", "missions/substation.toml"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_contains(&r.stdout, "5 operators give");
    assert_contains(&r.stdout, "too many to write out");
    assert!(stl::parse(&r.stdout).is_ok());
}

#[test]
fn eval_scores_a_measured_trace() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("flown.csv");
    std::fs::write(&csv, mockup_flight().to_csv()).unwrap();
    let r = handover(&[
        "eval".to_string(),
        "missions/mockup.toml".into(),
        arg(&csv),
        "--trace".into(),
    ]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    let last = r.stdout.lines().last().unwrap();
    let rho: f64 = last.strip_prefix("rho = ").unwrap().parse().unwrap();
    assert!(rho > 0.1 && rho <= 0.2 + 1e-9, "{rho}");
    assert_contains(&r.stdout, "handover  ho1");
    assert_contains(&r.stdout, "refill    rs1");
    assert_contains(&r.stdout, "not checked (a measured trace)");

    // JSON, with the keys scripts rely on.
    let r = handover(&[
        "eval".to_string(),
        "missions/mockup.toml".into(),
        arg(&csv),
        "--trace".into(),
        "--json".into(),
    ]);
    assert_eq!(r.code, 0);
    let j: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    assert!((j["rho"].as_f64().unwrap() - rho).abs() < 1e-6);
    for key in [
        "safety",
        "energy",
        "agm",
        "lse",
        "feasible",
        "violations",
        "sequence",
    ] {
        assert!(j.get(key).is_some(), "missing {key}: {j}");
    }
    let seq = j["sequence"].as_array().unwrap();
    let kinds: Vec<(&str, &str)> = seq
        .iter()
        .map(|t| (t["kind"].as_str().unwrap(), t["name"].as_str().unwrap()))
        .collect();
    assert_eq!(
        kinds,
        [
            ("handover", "ho1"),
            ("refill", "rs1"),
            ("handover", "ho2"),
            ("end", "rs1")
        ]
    );
    let ho1_start = seq[0]["start"].as_f64().unwrap();
    assert!((1.5..=2.0).contains(&ho1_start), "{ho1_start}");
}

#[test]
fn eval_checks_the_vehicle_model_of_a_plan() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("plan.csv");
    std::fs::write(&csv, mockup_flight().to_csv()).unwrap();
    let r = handover(&["eval".to_string(), "missions/mockup.toml".into(), arg(&csv)]);
    assert_eq!(
        r.code, 3,
        "a robust but infeasible plan is not satisfied\n{}",
        r.stdout
    );
    assert_contains(&r.stdout, "breaks the double-integrator dynamics");
    assert_contains(&r.stdout, "exceeds the");
    let j = handover(&[
        "eval".to_string(),
        "missions/mockup.toml".into(),
        arg(&csv),
        "--json".into(),
    ]);
    let j: serde_json::Value = serde_json::from_str(&j.stdout).unwrap();
    assert_eq!(j["feasible"], false);
    assert!(!j["violations"].as_array().unwrap().is_empty());
}

#[test]
fn eval_of_a_failing_trace_exits_3() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("hover.csv");
    // Hovering at the start forever serves nobody.
    std::fs::write(
        &csv,
        keyframes(&[(0.0, [0.5, 2.0, 1.0])], 0.05, 23.0).to_csv(),
    )
    .unwrap();
    let r = handover(&[
        "eval".to_string(),
        "missions/mockup.toml".into(),
        arg(&csv),
        "--trace".into(),
    ]);
    assert_eq!(r.code, 3);
    assert_contains(&r.stdout, "NOT satisfied");
}

#[test]
fn eval_rejects_bad_files_with_their_line() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("bad.csv");
    let mut text = mockup_flight().to_csv();
    text = text.replacen("\n0.1,", "\n0.1,oops,", 1);
    std::fs::write(&csv, &text).unwrap();
    let r = handover(&["eval".to_string(), "missions/mockup.toml".into(), arg(&csv)]);
    assert_eq!(r.code, 2);
    assert_contains(&r.stderr, "bad.csv:4: has 11 fields");
    // The wrong number of samples.
    let short = keyframes(&[(0.0, [0.5, 2.0, 1.0])], 0.05, 10.0);
    std::fs::write(&csv, short.to_csv()).unwrap();
    let r = handover(&["eval".to_string(), "missions/mockup.toml".into(), arg(&csv)]);
    assert_eq!(r.code, 2);
    assert_contains(
        &r.stderr,
        "the trajectory has 201 samples; the mission has N + 1 = 461",
    );
    // A missing file is bad input, as for every command.
    let r = handover(&["eval", "missions/mockup.toml", "no-such.csv"]);
    assert_eq!(r.code, 2);
}

#[test]
fn csv_round_trips() {
    let t = mockup_flight();
    let back = Trajectory::parse_csv(&t.to_csv(), "t.csv").unwrap();
    assert_eq!(back.len(), t.len());
    for k in 0..t.len() {
        assert!((back.p[k] - t.p[k]).norm() < 1e-12);
    }
    let m = mission::load(&at("missions/mockup.toml")).unwrap();
    assert_eq!(
        spec::score(&m, &back.p).unwrap().rho,
        spec::score(&m, &t.p).unwrap().rho
    );
}

#[test]
fn eval_refuses_a_trace_sampled_at_another_period() {
    // The mock-up's 461 samples, but 0.1 s apart instead of 0.05 s: a measured trace skips
    // the vehicle model, not the clock the formula's windows count in.
    let mut t = mockup_flight();
    t.dt = 0.1;
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("slow.csv");
    std::fs::write(&csv, t.to_csv()).unwrap();
    let r = handover(&[
        "eval".to_string(),
        "missions/mockup.toml".into(),
        arg(&csv),
        "--trace".into(),
    ]);
    assert_eq!(r.code, 2, "{}\n{}", r.stdout, r.stderr);
    assert_contains(
        &r.stderr,
        "slow.csv: the trajectory is sampled every 0.1 s; the mission's sample_time is 0.05 s",
    );
}

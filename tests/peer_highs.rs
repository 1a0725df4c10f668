//! Peer check: our exact tour against HiGHS solving the seed's integer program (a directed
//! single-walk model with flow-based capacity, `tests/peer/highs_tour.py`) on random
//! instances, straight-line costs. In CI (`CI` set) a missing Python or highspy fails the
//! test; elsewhere it skips, saying why.

mod common;
use handover::mission::Enu;
use handover::tour::{self, Problem, TourSettings};
use std::process::Command;

fn point(v: &serde_json::Value) -> Enu {
    let a: Vec<f64> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    Enu::new(a[0], a[1], a[2])
}

#[test]
fn tours_are_as_short_as_highs_proves_optimal() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tours.json");
    let run = Command::new("python3")
        .arg(common::at("tests/peer/highs_tour.py"))
        .args(["--generate", "30", "--seed", "3", "--solve", "--out"])
        .arg(&out)
        .output();
    if !matches!(&run, Ok(o) if o.status.success()) {
        let why = match &run {
            Ok(o) => String::from_utf8_lossy(&o.stderr).into_owned(),
            Err(e) => e.to_string(),
        };
        if std::env::var_os("CI").is_some() {
            panic!("the HiGHS peer check could not run: {why}");
        }
        eprintln!("skipping the HiGHS peer check (install tests/peer/requirements.txt): {why}");
        return;
    }
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let instances = json["instances"].as_array().unwrap();
    assert!(instances.len() >= 30);
    let mut sizes = std::collections::BTreeSet::new();
    for inst in instances {
        assert_eq!(inst["highs_status"], "Optimal", "{}", inst["name"]);
        let ops: Vec<Enu> = inst["operators"]
            .as_array()
            .unwrap()
            .iter()
            .map(point)
            .collect();
        let sts: Vec<Enu> = inst["stations"]
            .as_array()
            .unwrap()
            .iter()
            .map(point)
            .collect();
        let cap = inst["capacity"].as_u64().unwrap() as usize;
        let p = Problem::euclidean(point(&inst["start"]), &ops, &sts, cap);
        let t = tour::solve(&p, &TourSettings::default()).unwrap();
        assert!(t.optimal && p.is_valid(&t.stops));
        let theirs = inst["highs_cost"].as_f64().unwrap();
        assert!(
            (t.cost - theirs).abs() <= 1e-6,
            "{}: ours {} vs HiGHS {theirs}",
            inst["name"],
            t.cost
        );
        sizes.insert((ops.len(), sts.len(), cap));
    }
    assert!(sizes.len() >= 10, "the instances vary in size: {sizes:?}");
}

#[test]
fn bench_instances_match_their_recorded_optimum() {
    let data: serde_json::Value =
        serde_json::from_slice(&std::fs::read(common::at("tests/data/tour-bench.json")).unwrap())
            .unwrap();
    for inst in data["instances"].as_array().unwrap() {
        let ops: Vec<Enu> = inst["operators"]
            .as_array()
            .unwrap()
            .iter()
            .map(point)
            .collect();
        let sts: Vec<Enu> = inst["stations"]
            .as_array()
            .unwrap()
            .iter()
            .map(point)
            .collect();
        let p = Problem::euclidean(
            point(&inst["start"]),
            &ops,
            &sts,
            inst["capacity"].as_u64().unwrap() as usize,
        );
        let t = tour::solve(&p, &TourSettings::default()).unwrap();
        let theirs = inst["highs_cost"].as_f64().unwrap();
        assert!(
            (t.cost - theirs).abs() <= 1e-6,
            "{}: ours {} vs HiGHS {theirs}",
            inst["name"],
            t.cost
        );
    }
}

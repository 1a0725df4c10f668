//! Peer check: our exact tour against HiGHS solving the seed's integer program (a directed
//! single-walk model with flow-based capacity, `tests/peer/highs_tour.py`) on random
//! instances, straight-line costs. A failure of the script (a status other than optimal, a
//! failed check) fails the test with what it said; a missing python3 or highspy skips,
//! saying which, except in CI (`CI` set, not `0` or `false`), where it fails.

mod common;
use handover::tour::{self, Problem, TourSettings};

#[test]
fn tours_are_as_short_as_highs_proves_optimal() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tours.json");
    let args = ["--generate", "30", "--seed", "3", "--solve", "--out"];
    if !common::run_peer("tests/peer/highs_tour.py", &args, &out) {
        return;
    }
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let instances = json["instances"].as_array().unwrap();
    assert!(instances.len() >= 30);
    let mut sizes = std::collections::BTreeSet::new();
    for inst in instances {
        assert_eq!(inst["highs_status"], "Optimal", "{}", inst["name"]);
        let p = Problem::from_instance(inst).unwrap();
        let t = tour::solve(&p, &TourSettings::default()).unwrap();
        assert!(t.optimal && p.is_valid(&t.stops));
        let theirs = inst["highs_cost"].as_f64().unwrap();
        assert!(
            (t.cost - theirs).abs() <= 1e-6,
            "{}: ours {} vs HiGHS {theirs}",
            inst["name"],
            t.cost
        );
        sizes.insert((p.operators, p.stations, p.capacity));
    }
    assert!(sizes.len() >= 10, "the instances vary in size: {sizes:?}");
    assert!(sizes.iter().any(|s| s.0 >= 11) && sizes.iter().any(|s| s.0 <= 4));
}

#[test]
fn bench_instances_match_their_recorded_optimum() {
    let data: serde_json::Value =
        serde_json::from_slice(&std::fs::read(common::at("tests/data/tour-bench.json")).unwrap())
            .unwrap();
    for inst in data["instances"].as_array().unwrap() {
        let p = Problem::from_instance(inst).unwrap();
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

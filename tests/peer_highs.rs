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

/// Random fleets: each vehicle its own start and speed (its costs, seconds, are straight-line
/// distances over its speed), the operators and stations shared.
fn random_fleets() -> Vec<(String, tour::FleetProblem)> {
    let mut s = 0x2545_F491_4F6C_DD1Du64;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let sizes = [
        (2, 3, 1, 1),
        (2, 4, 2, 2),
        (2, 5, 2, 1),
        (2, 6, 3, 2),
        (2, 7, 2, 3),
        (2, 8, 2, 2),
        (2, 8, 1, 3),
        (3, 4, 3, 1),
        (3, 5, 2, 2),
        (3, 6, 3, 2),
    ];
    sizes
        .iter()
        .enumerate()
        .map(|(k, &(nv, n, m, cap))| {
            let mut point = || handover::coord::Enu::new(10.0 * rnd(), 8.0 * rnd(), 1.0 + rnd());
            let ops: Vec<_> = (0..n).map(|_| point()).collect();
            let sts: Vec<_> = (0..m).map(|_| point()).collect();
            let vehicles = (0..nv)
                .map(|_| {
                    let start = handover::coord::Enu::new(10.0 * rnd(), 8.0 * rnd(), 1.0);
                    let speed = 0.6 + rnd();
                    let mut p = Problem::euclidean(start, &ops, &sts, cap);
                    p.cost.iter_mut().for_each(|c| *c /= speed);
                    p
                })
                .collect();
            let p = tour::FleetProblem {
                vehicles,
                handover_dwell: 3.0,
                refill_dwell: 2.0,
            };
            (format!("fleet-{k}"), p)
        })
        .collect()
}

#[test]
fn fleet_tours_are_as_short_as_highs_proves_optimal() {
    let fleets = random_fleets();
    let instances: Vec<serde_json::Value> = fleets
        .iter()
        .map(|(name, p)| {
            let k = p.vehicles[0].nodes();
            let vehicles: Vec<serde_json::Value> = p
                .vehicles
                .iter()
                .map(|v| {
                    let rows: Vec<Vec<f64>> = (0..k)
                        .map(|i| v.cost[i * k..(i + 1) * k].to_vec())
                        .collect();
                    serde_json::json!({"capacity": v.capacity, "cost": rows})
                })
                .collect();
            serde_json::json!({
                "name": name,
                "operators": p.operators(),
                "stations": p.stations(),
                "handover_dwell": p.handover_dwell,
                "refill_dwell": p.refill_dwell,
                "vehicles": vehicles,
            })
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("fleets.json");
    std::fs::write(
        &input,
        serde_json::json!({ "instances": instances }).to_string(),
    )
    .unwrap();
    let out = dir.path().join("solved.json");
    let args = ["--instances", input.to_str().unwrap(), "--out"];
    if !common::run_peer("tests/peer/highs_fleet.py", &args, &out) {
        return;
    }
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let solved = json["instances"].as_array().unwrap();
    assert_eq!(solved.len(), fleets.len());
    for ((name, p), theirs) in fleets.iter().zip(solved) {
        assert_eq!(theirs["highs_status"], "Optimal", "{name}");
        let ours = tour::solve_fleet(p, &TourSettings::default()).unwrap();
        assert!(ours.optimal && p.is_valid(&ours.tours), "{name}: {ours:?}");
        let want = theirs["highs_makespan"].as_f64().unwrap();
        assert!(
            (ours.makespan - want).abs() <= 1e-6 * want.max(1.0),
            "{name}: our makespan {} vs HiGHS {want} ({:?} vs {})",
            ours.makespan,
            ours.tours,
            theirs["highs_served"]
        );
        // Each vehicle's time is what its stops cost.
        for (v, t) in ours.tours.iter().enumerate() {
            assert!((p.time_of(v, t) - ours.times[v]).abs() < 1e-9);
        }
    }
}

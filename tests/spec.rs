//! The mission specification: the DP against the explicit formula, the online monitor's
//! interval, and the reported schedule.

mod common;
use handover::coord::Enu;
use handover::mission::{self, Mission};
use handover::spec::{self, formula, Graph, Monitor, Task};
use handover::stl::{Compiled, Convention};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

fn load(name: &str) -> Mission {
    mission::load(&common::at(&format!("missions/{name}"))).unwrap()
}

/// Three operators, two stations, capacity 2, a short horizon: many sequences, optional refills.
fn three_operators() -> Mission {
    let text = r#"
name = "three"
[timing]
horizon = 12.0
sample_time = 0.1
handover_time = 1.0
refill_time = 0.5
approach_window = 0.5
[vehicle]
start = [0.0, 0.0, 1.0]
max_velocity = 2.0
max_acceleration = 2.0
capacity = 2
[workspace]
min = [-5.0, -5.0, 0.0]
max = [5.0, 5.0, 4.0]
[[obstacles]]
name = "pole"
min = [1.0, 1.0, 0.0]
max = [1.4, 1.4, 3.0]
[[stations]]
name = "s1"
min = [-0.5, -3.5, 0.5]
max = [0.5, -2.5, 1.5]
[[stations]]
name = "s2"
min = [2.5, -0.5, 0.5]
max = [3.5, 0.5, 1.5]
[[operators]]
name = "a"
position = [-3.0, 0.0, 0.0]
heading = 0.0
approach = ["front"]
[[operators]]
name = "b"
position = [0.0, 3.5, 0.0]
heading = -1.5707963267948966
[[operators]]
name = "c"
position = [3.0, 3.0, 0.0]
heading = 3.9269908169872414
approach = ["left", "top"]
"#;
    mission::parse(text, "three.toml").unwrap()
}

/// A trajectory that roughly flies a random sequence: moves to each task box (through an
/// approach box first), lingers a random time, with jitter; some fail, some succeed.
fn wander(m: &Mission, seed: u64) -> Vec<Enu> {
    let mut rng = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut uni = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    let seqs = Graph::of(m).sequences();
    let seq = &seqs[(uni() * seqs.len() as f64) as usize % seqs.len()];
    let n = m.timing.n + 1;
    let mut pts = vec![m.vehicle.start];
    let inside = |b: &mission::Box3, u: &mut dyn FnMut() -> f64| {
        let c = b.center();
        let h = b.half_extent();
        c + Enu::new(
            (u() - 0.5) * 2.2 * h.x,
            (u() - 0.5) * 2.2 * h.y,
            (u() - 0.5) * 2.2 * h.z,
        )
    };
    let go = |to: Enu, steps: usize, pts: &mut Vec<Enu>| {
        let from = *pts.last().unwrap();
        for i in 1..=steps {
            pts.push(from + (to - from) * (i as f64 / steps as f64));
        }
    };
    for t in seq {
        let (target, dwell) = match *t {
            Task::Handover(q) => {
                let op = &m.operators[q];
                if let Some(a) = op.approach.first() {
                    let p = inside(&a.region, &mut uni);
                    go(p, 3 + (uni() * 8.0) as usize, &mut pts);
                }
                (inside(&op.handover, &mut uni), m.timing.n_han)
            }
            Task::Refill(s) => (inside(&m.stations[s].region, &mut uni), m.timing.n_rs),
            Task::End(s) => (inside(&m.stations[s].region, &mut uni), n),
        };
        go(target, 3 + (uni() * 12.0) as usize, &mut pts);
        let linger = (dwell as f64 * (0.8 + 0.5 * uni())) as usize;
        for _ in 0..linger {
            let j = Enu::new(uni() - 0.5, uni() - 0.5, uni() - 0.5) * 0.05;
            pts.push(target + j);
        }
    }
    pts.resize(n, *pts.last().unwrap());
    pts.truncate(n);
    pts
}

#[test]
fn dp_equals_the_explicit_formula() {
    for m in [
        load("mockup.toml"),
        load("mockup-side.toml"),
        three_operators(),
    ] {
        let f = formula::mission(&m, 10_000).expect("small missions are written out");
        let mut satisfied = 0;
        for seed in 0..40 {
            let p = wander(&m, seed);
            let s = spec::signal(m.timing.sample_time, &p);
            let explicit = Compiled::new(&f, &s)
                .unwrap()
                .robustness(&s, Convention::Strict);
            let dp = spec::score(&m, &p).unwrap();
            assert!(
                (dp.rho - explicit).abs() < 1e-12,
                "{} seed {seed}: DP {} vs formula {explicit}",
                m.name,
                dp.rho
            );
            satisfied += (dp.rho > 0.0) as usize;
        }
        assert!(
            satisfied > 0 && satisfied < 40,
            "{}: random flights should both pass and fail ({satisfied}/40)",
            m.name
        );
    }
}

#[test]
fn the_schedule_attains_the_score() {
    let m = three_operators();
    for seed in 0..30 {
        let p = wander(&m, seed);
        let sc = spec::score(&m, &p).unwrap();
        let worst = sc
            .schedule
            .iter()
            .map(|t| t.value)
            .fold(f64::INFINITY, f64::min);
        assert!(
            (worst - sc.tasks).abs() < 1e-12,
            "seed {seed}: schedule min {worst} vs {}",
            sc.tasks
        );
        assert!((sc.rho - sc.tasks.min(sc.safety)).abs() < 1e-15);
        // Starts are ordered and dwells do not overlap.
        for w in sc.schedule.windows(2) {
            assert!(
                w[1].start >= w[0].start + w[0].task.dwell(&m),
                "{:?}",
                sc.schedule
            );
        }
        // The smooth value of the formula restricted to the schedule's sequence is reported.
        let seq: Vec<Task> = sc.schedule.iter().map(|t| t.task).collect();
        let f = formula::mission_for(&m, &seq);
        let s = spec::signal(m.timing.sample_time, &p);
        let exact_seq = Compiled::new(&f, &s)
            .unwrap()
            .robustness(&s, Convention::Strict);
        assert!(
            (exact_seq - sc.rho).abs() < 1e-12,
            "the attaining sequence alone scores rho"
        );
    }
}

#[test]
fn monitor_interval_contains_the_final_rho_and_collapses() {
    let mut runner = TestRunner::new(Config {
        cases: 64,
        ..Config::default()
    });
    let missions = [load("mockup.toml"), three_operators()];
    runner
        .run(&(0u64..10_000, 0usize..2), |(seed, which)| {
            let m = &missions[which];
            let p = wander(m, seed);
            let rho = spec::score(m, &p).unwrap().rho;
            let mut mon = Monitor::new(m, &[]).unwrap();
            let mut last_hi = f64::INFINITY;
            for (k, x) in p.iter().enumerate() {
                mon.push(*x);
                let (lo, hi) = mon.interval();
                prop_assert!(lo <= rho && rho <= hi, "k {k}: [{lo}, {hi}] misses {rho}");
                prop_assert!(
                    hi <= last_hi + 1e-12,
                    "k {k}: the upper bound rose from {last_hi} to {hi}"
                );
                last_hi = hi;
            }
            let (lo, hi) = mon.interval();
            prop_assert_eq!((lo, hi), (rho, rho));
            Ok(())
        })
        .unwrap();
}

#[test]
fn prediction_of_the_rest_equals_the_offline_score() {
    let m = load("mockup.toml");
    let p = wander(&m, 3);
    let rho = spec::score(&m, &p).unwrap().rho;
    let mut mon = Monitor::new(&m, &[]).unwrap();
    for (k, x) in p.iter().enumerate() {
        if k % 97 == 0 {
            assert_eq!(mon.predict(&p[k..]).unwrap(), rho);
        }
        mon.push(*x);
    }
}

#[test]
fn the_online_monitor_ends_with_the_batch_score() {
    for m in [
        load("mockup.toml"),
        three_operators(),
        load("substation.toml"),
    ] {
        for seed in 0..15 {
            let p = wander(&m, seed);
            let mut mon = Monitor::new(&m, &[]).unwrap();
            for x in &p {
                mon.push(*x);
            }
            assert_eq!(
                mon.score().unwrap(),
                spec::score(&m, &p).unwrap(),
                "{} seed {seed}",
                m.name
            );
        }
    }
}

#[test]
fn monitor_status_follows_the_flight() {
    use handover::spec::{TaskState, Trajectory};
    let m = load("mockup.toml");
    let flight = Trajectory::read_csv(&common::at("tests/data/mockup-flight.csv")).unwrap();
    let plan = [
        Task::Handover(0),
        Task::Refill(0),
        Task::Handover(1),
        Task::End(0),
    ];
    let mut mon = Monitor::new(&m, &[]).unwrap();
    let at = |s: f64| (s / m.timing.sample_time).round() as usize;
    for (k, p) in flight.p.iter().enumerate() {
        mon.push(*p);
        let st = mon.status(Some(&plan));
        if k == at(3.0) {
            // Dwelling at ho1: in progress, the tool still on board, ho1 still next.
            assert_eq!(
                st.operators,
                vec![TaskState::InProgress, TaskState::Pending]
            );
            assert_eq!(st.tools_left, 1);
            assert_eq!(st.next, Some(Task::Handover(0)));
        }
        if k == at(8.0) {
            // ho1 served on the way to the station: no tool left, ho2 next.
            assert_eq!(st.operators, vec![TaskState::Served, TaskState::Pending]);
            assert_eq!(st.tools_left, 0);
            assert_eq!(st.next, Some(Task::Handover(1)));
        }
        if k == at(11.0) {
            assert_eq!(st.tools_left, 1, "refilled at rs1");
        }
        if k == at(20.0) {
            assert_eq!(st.operators, vec![TaskState::Served, TaskState::Served]);
            assert_eq!(st.next, None);
        }
    }
    let (lo, hi) = mon.interval();
    assert!((lo - 0.2).abs() < 1e-9 && lo == hi);
}

/// Every permutation of `0..n`.
fn permutations(n: usize) -> Vec<Vec<usize>> {
    if n == 0 {
        return vec![Vec::new()];
    }
    let mut out = Vec::new();
    for p in permutations(n - 1) {
        for i in 0..=p.len() {
            let mut q = p.clone();
            q.insert(i, n - 1);
            out.push(q);
        }
    }
    out
}

#[test]
fn the_sequence_bound_is_never_above_the_exact_score_and_is_it_over_every_order() {
    for m in [
        three_operators(),
        load("substation.toml"),
        load("mockup.toml"),
    ] {
        let n = m.operators.len();
        let all = permutations(n);
        for seed in 0..15 {
            let p = wander(&m, seed);
            let exact = spec::score(&m, &p).unwrap();
            assert!(
                exact.method.is_exact(),
                "{}: a small site is scored exactly",
                m.name
            );
            for o in &all {
                let b = spec::score_over(&m, &p, std::slice::from_ref(o)).unwrap();
                assert!(!b.method.is_exact());
                assert!(
                    b.rho <= exact.rho,
                    "{} seed {seed}: order {o:?} gives {} above the exact {}",
                    m.name,
                    b.rho,
                    exact.rho
                );
            }
            // The orders the trajectory flies, alone, and every order: the exact value.
            let flown = spec::orders_flown(&m, &p);
            assert!(spec::score_over(&m, &p, &flown).unwrap().rho <= exact.rho);
            let every = spec::score_over(&m, &p, &all).unwrap();
            assert_eq!(every.rho, exact.rho, "{} seed {seed}", m.name);
            assert_eq!(every.tasks, exact.tasks, "{} seed {seed}", m.name);
        }
    }
}

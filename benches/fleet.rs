//! A fleet's planning (criterion): the joint tour of each fleet mission (exact on the pair and
//! the substation crew, the heuristic on the 20-operator yard), and the whole fleet plan of the
//! two small ones. Numbers: docs/fleet.md.

use criterion::{criterion_group, criterion_main, Criterion};
use handover::mission;
use handover::tour::{self, TourSettings};
use handover::traj::{self, TrajSettings};
use std::path::Path;

fn load(rel: &str) -> mission::Fleet {
    mission::load_fleet(&Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)).unwrap()
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("fleet");
    g.sample_size(10);
    let sites = [
        ("pair", "missions/fleet/mockup-pair.toml"),
        ("substation-crew", "missions/fleet/substation-crew.toml"),
        ("yard-20-trio", "missions/fleet/yard-20-trio.toml"),
    ];
    for (name, rel) in sites {
        let f = load(rel);
        let p = tour::fleet_problem(&f).unwrap();
        let settings = TourSettings::default();
        g.bench_function(format!("joint_tour_{name}"), |b| {
            b.iter(|| {
                tour::solve_fleet(std::hint::black_box(&p), &settings)
                    .unwrap()
                    .makespan
            })
        });
    }
    for (name, rel) in &sites[..2] {
        let f = load(rel);
        let s = TrajSettings::default();
        assert!(traj::plan_fleet(&f, &s).unwrap().score.rho > 0.0);
        g.bench_function(format!("plan_{name}"), |b| {
            b.iter(|| {
                traj::plan_fleet(std::hint::black_box(&f), &s)
                    .unwrap()
                    .score
                    .rho
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

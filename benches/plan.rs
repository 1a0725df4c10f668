//! Planning speed (criterion): the whole plan of the mock-up (tour, guess, optimizer), the
//! same site at a tight horizon of 17 s (where the schedule search runs), and a replan from
//! mid-mission (t0 = 8 s) warm-started from the first plan. Numbers:
//! docs/performance.md; `benches/casadi_plan.py` runs the seed's toolchain beside ours.

use criterion::{criterion_group, criterion_main, Criterion};
use handover::mission;
use handover::traj::{self, ReplanFrom, TrajSettings};
use std::path::Path;

fn bench(c: &mut Criterion) {
    let m =
        mission::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("missions/mockup.toml")).unwrap();
    let s = TrajSettings::default();
    let mut g = c.benchmark_group("plan");
    g.sample_size(20);
    g.bench_function("mockup_whole_plan", |b| {
        b.iter(|| traj::plan(&m, &s).unwrap().score.rho)
    });
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("missions/mockup.toml"))
            .unwrap()
            .replace("horizon = 23.0 ", "horizon = 17.0 ");
    let dir = std::env::temp_dir().join("handover-bench-tight.toml");
    std::fs::write(&dir, text).unwrap();
    let tight = mission::load(&dir).unwrap();
    g.bench_function("mockup_site_17s", |b| {
        b.iter(|| traj::plan(&tight, &s).unwrap().score.rho)
    });
    let first = traj::plan(&m, &s).unwrap();
    let k0 = (8.0 / m.timing.sample_time).round() as usize;
    let from = ReplanFrom::along(&m, &first, k0).unwrap();
    g.bench_function("mockup_replan_t8", |b| {
        b.iter(|| traj::replan(&m, &from, Some(&first), &s).unwrap().score.rho)
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! Planning speed (criterion): the whole plan of the mock-up (tour, guess, optimizer), the
//! same site at tight horizons of 17 and 16 s (where the schedule search runs), and a replan from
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
            .unwrap();
    // The same site at tight horizons, where the schedule search runs.
    for h in [17, 16] {
        let path = std::env::temp_dir().join(format!("handover-bench-tight-{h}.toml"));
        std::fs::write(
            &path,
            text.replace("horizon = 23.0 ", &format!("horizon = {h}.0 ")),
        )
        .unwrap();
        let tight = mission::load(&path).unwrap();
        g.bench_function(format!("mockup_site_{h}s"), |b| {
            b.iter(|| traj::plan(&tight, &s).unwrap().score.rho)
        });
    }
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

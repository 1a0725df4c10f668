//! STL and mission-robustness speed (criterion). Targets and measured medians are in
//! docs/performance.md; `benches/rtamt_ratio.py` compares them with rtamt.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use handover::mission::{self, Enu};
use handover::spec::{self, Monitor, Task, Trajectory};
use handover::stl::{Compiled, Convention, Smooth};
use std::path::Path;

fn data(rel: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn bench(c: &mut Criterion) {
    let m = mission::load(&data("missions/mockup.toml")).unwrap();
    let traj = Trajectory::read_csv(&data("tests/data/mockup-flight.csv")).unwrap();
    let p = traj.p.clone();
    assert_eq!(p.len(), 461);
    let seq: Vec<Task> = spec::score(&m, &p)
        .unwrap()
        .schedule
        .iter()
        .map(|t| t.task)
        .collect();

    let mut g = c.benchmark_group("mockup");
    g.throughput(Throughput::Elements(p.len() as u64));
    g.bench_function("exact_rho", |b| {
        b.iter(|| spec::score(&m, std::hint::black_box(&p)).unwrap().rho)
    });
    // The general engine on the written-out formula (every sequence), as rtamt evaluates it.
    let f = spec::formula::mission(&m, 100).unwrap();
    let s = spec::signal(m.timing.sample_time, &p);
    let compiled = Compiled::new(&f, &s).unwrap();
    g.bench_function("stl_engine_formula", |b| {
        b.iter(|| compiled.robustness(std::hint::black_box(&s), Convention::Strict))
    });
    // Compiled once, evaluated many times, as the optimizer uses it.
    let mut sm = spec::SmoothMission::new(&m, &seq);
    g.bench_function("agm_value_and_gradient", |b| {
        b.iter(|| sm.eval(std::hint::black_box(&p), Smooth::Agm))
    });
    g.bench_function("lse_value_and_gradient", |b| {
        b.iter(|| sm.eval(std::hint::black_box(&p), Smooth::Lse { k: 200.0 }))
    });
    g.finish();

    // The online monitor over 100,000 samples: the mock-up with a 5000 s horizon, flown and
    // then hovering in the station.
    let long = mission::load(&data("tests/data/mockup-long.toml")).unwrap();
    let n = long.timing.n + 1;
    let mut stream: Vec<Enu> = p.clone();
    stream.resize(n, *p.last().unwrap());
    let mut g = c.benchmark_group("online");
    g.throughput(Throughput::Elements(n as u64));
    g.sample_size(10);
    g.bench_function("monitor_100k_samples", |b| {
        b.iter_batched(
            || Monitor::new(&long).unwrap(),
            |mut mon| {
                for x in &stream {
                    mon.push(*x);
                }
                mon.interval()
            },
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

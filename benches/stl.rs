//! STL and mission-robustness speed (criterion). Targets and measured medians are in
//! docs/performance.md; `benches/rtamt_ratio.py` compares them with rtamt.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use handover::coord::Enu;
use handover::mission;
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
            || Monitor::new(&long, &[]).unwrap(),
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

    // The live monitor at 20 operators (missions/yard-20.toml, 12,001 samples): the plan's
    // handover order, per sample; and one prediction from mid-flight (the flight spaces them
    // `prediction_stride` samples apart).
    let yard = mission::load(&data("missions/yard-20.toml")).unwrap();
    let guess = handover::traj::plan_guess(&yard, &handover::traj::TrajSettings::default())
        .unwrap()
        .trajectory;
    let order = spec::handover_order(
        spec::score(&yard, &guess.p)
            .unwrap()
            .schedule
            .iter()
            .map(|t| t.task),
    );
    let orders = [order];
    let mut g = c.benchmark_group("online_yard_20");
    g.sample_size(10);
    g.throughput(Throughput::Elements(guess.p.len() as u64));
    g.bench_function("monitor_per_sample", |b| {
        b.iter_batched(
            || Monitor::new(&yard, &orders).unwrap(),
            |mut mon| {
                for x in &guess.p {
                    mon.push(*x);
                }
                mon.interval()
            },
            BatchSize::LargeInput,
        )
    });
    let half = guess.p.len() / 2;
    let mut mid = Monitor::new(&yard, &orders).unwrap();
    for x in &guess.p[..half] {
        mid.push(*x);
    }
    g.throughput(Throughput::Elements(1));
    g.bench_function("prediction_from_mid_flight", |b| {
        b.iter(|| mid.predict(std::hint::black_box(&guess.p[half..])).unwrap())
    });
    eprintln!(
        "yard-20 from mid-flight: one prediction every {} samples",
        mid.prediction_stride()
    );
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

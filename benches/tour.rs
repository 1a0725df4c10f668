//! Time to the proven optimum of the tour (criterion), on the instances of
//! `tests/data/tour-bench.json` (straight-line distances, the seed's objective), which
//! `benches/tour_highs.py` also gives to HiGHS. Numbers: docs/performance.md.

use criterion::{criterion_group, criterion_main, Criterion};
use handover::tour::{self, Problem, TourSettings};
use std::path::Path;

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tour-bench.json");
    let data: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    let mut g = c.benchmark_group("tour");
    for inst in data["instances"].as_array().unwrap() {
        let p = Problem::from_instance(inst).expect("a well-formed instance");
        let settings = TourSettings::default();
        let t = tour::solve(&p, &settings).unwrap();
        assert!(t.optimal);
        g.bench_function(inst["name"].as_str().unwrap(), |b| {
            b.iter(|| {
                tour::solve(std::hint::black_box(&p), &settings)
                    .unwrap()
                    .cost
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! Time to the proven optimum of the tour (criterion), on the instances of
//! `tests/data/tour-bench.json` (straight-line distances, the seed's objective), which
//! `benches/tour_highs.py` also gives to HiGHS. Numbers: docs/performance.md.

use criterion::{criterion_group, criterion_main, Criterion};
use handover::mission::Enu;
use handover::tour::{self, Problem, TourSettings};
use std::path::Path;

fn point(v: &serde_json::Value) -> Enu {
    let a: Vec<f64> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    Enu::new(a[0], a[1], a[2])
}

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tour-bench.json");
    let data: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    let mut g = c.benchmark_group("tour");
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

//! Flight log speed (criterion): how fast the writer takes records, and how fast a log is
//! read back and summarized (`handover inspect`). A flight makes about 350 records a second;
//! numbers: docs/performance.md.

use criterion::{criterion_group, criterion_main, Criterion};
use handover::flightlog::records::{FlownSample, Setpoint};
use handover::flightlog::{self, FlightLog, LogHeader, LogSettings, Record};
use handover::mission;
use std::collections::BTreeMap;
use std::path::Path;

fn header() -> LogHeader {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("missions/mockup.toml");
    let bytes = std::fs::read(&p).unwrap();
    LogHeader {
        mission: mission::load(&p).unwrap(),
        mission_bytes: bytes,
        mission_file: "mockup.toml".into(),
        metadata: BTreeMap::new(),
        vehicles: Vec::new(),
    }
}

/// One second of a flight, roughly: frames both ways, setpoints, flown samples.
fn second(k: usize) -> Vec<Record> {
    let mut v = Vec::new();
    for i in 0..50 {
        let t = k as f64 + i as f64 * 0.02;
        for _ in 0..4 {
            v.push(Record::Frame {
                out: false,
                name: "LOCAL_POSITION_NED",
                bytes: vec![0xfd, 28, 0, 0, i as u8, 1, 1, 32, 0, 0]
                    .into_iter()
                    .chain([7u8; 30])
                    .collect(),
            });
        }
        v.push(Record::Setpoint(Setpoint {
            boot: t,
            first: false,
            reference: "plan".into(),
            version: Some(1),
            p: [t, 1.0, 1.0],
            v: [0.1, 0.0, 0.0],
            a: [0.0; 3],
            joining: false,
            yaw: 0.3,
        }));
        v.push(Record::Flown(FlownSample {
            t,
            p: [t, 1.0, 1.0],
            v: [0.1, 0.0, 0.0],
            error: 0.02,
        }));
    }
    v
}

fn bench(c: &mut Criterion) {
    let rt = tokio::runtime::Runtime::new().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let h = header();
    let records: Vec<Record> = (0..30).flat_map(second).collect();
    let n = records.len();
    let mut g = c.benchmark_group("flightlog");
    g.sample_size(10);
    let mut i = 0;
    g.bench_function(format!("write_{n}_records"), |b| {
        b.iter(|| {
            i += 1;
            let s = LogSettings {
                queue: n + 16,
                ..LogSettings::at(dir.path().join(format!("w{i}.mcap")))
            };
            rt.block_on(async {
                let log = FlightLog::create(&s, &h).await.unwrap();
                let r = log.recorder();
                for x in &records {
                    r.record(x.clone());
                }
                let st = log.finish().await;
                assert_eq!(st.dropped, 0);
                st.messages
            })
        })
    });
    let path = dir.path().join("w1.mcap");
    g.bench_function(format!("read_and_summarize_{n}_records"), |b| {
        b.iter(|| {
            let c = flightlog::read(&path).unwrap();
            handover::review::LogSummary::of(c).unwrap().log.flown.len()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

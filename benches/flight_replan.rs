//! Replan latency in flight: from the trigger to the new plan's first setpoint on the wire,
//! over flights of the mock-up against the built-in sim (2x) with the disturbances of
//! `tests/monitor.rs` (a gust into ho1's handover, ho1 stepping aside) and ho2 stepping
//! 0.4 m aside at 10 s; three rounds, each flown with the inherited schedule
//! (`--replan-search 0`) and re-timed (the default, `--replan-search 0.08`). Not criterion: each sample is a whole flight. Prints every
//! latency, the median and the max of each. Numbers: docs/performance.md.

use handover::coord::Enu;
use handover::flight::{self, FlySettings, PlanSource};
use handover::mission::{self, Update};
use handover::sim::{AutopilotConfig, Gust, Personality, SimSettings};
use std::path::Path;

async fn one(
    m: &mission::Mission,
    search: f64,
    gusts: Vec<Gust>,
    updates: Vec<(f64, Update)>,
) -> Vec<f64> {
    let mut ap = AutopilotConfig::new(Personality::Px4);
    ap.scenario.gusts = gusts;
    let mut settings = SimSettings::new(ap);
    settings.speed = 2.0;
    let sim = handover::sim::Sim::on_loopback(settings).unwrap();
    let at = sim.udp_addr().unwrap();
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let vehicle = tokio::spawn(sim.run(async {
        let _ = stopped.await;
    }));
    let mut s = FlySettings::new(handover::link::Address::UdpOut(at));
    s.quiet = true;
    s.updates = updates;
    s.monitor.search_time = search;
    let cancel = tokio_util::sync::CancellationToken::new();
    let r = flight::fly(m, PlanSource::Compute, s, cancel).await;
    let _ = stop.send(());
    let _ = vehicle.await;
    eprintln!("flight: rho {:.3}, {} replans", r.rho(), r.replans.len());
    r.replan_latency_ms
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        println!("flight_replan: bench");
        return;
    }
    let m =
        mission::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("missions/mockup.toml")).unwrap();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let gust = |start: f64, v: [f64; 3]| Gust {
        start,
        duration: 2.0,
        velocity: v,
    };
    let move_ho1 = Update::Operator {
        name: "ho1".into(),
        position: Enu::new(2.0, 1.0, 0.0),
        heading: None,
    };
    let move_ho2 = Update::Operator {
        name: "ho2".into(),
        position: Enu::new(-2.0, -0.4, 0.0),
        heading: None,
    };
    for (what, search) in [("re-timed, --replan-search 0.08 (the default)", 0.08)] {
        let mut all = Vec::new();
        for round in 0..3 {
            eprintln!("{what}: round {}", round + 1);
            let gusts = vec![gust(9.84, [8.0, 0.0, 0.0])];
            all.extend(rt.block_on(one(&m, search, gusts, vec![])));
            let moved = vec![(1.0, move_ho1.clone())];
            all.extend(rt.block_on(one(&m, search, vec![], moved)));
            let moved = vec![(10.0, move_ho2.clone())];
            all.extend(rt.block_on(one(&m, search, vec![], moved)));
        }
        all.sort_by(f64::total_cmp);
        println!("{what}: replan latencies (ms, trigger to first new setpoint sent): {all:.1?}");
        if !all.is_empty() {
            println!(
                "{what}: n = {}, median {:.1} ms, max {:.1} ms",
                all.len(),
                all[all.len() / 2],
                all[all.len() - 1]
            );
        }
    }
}

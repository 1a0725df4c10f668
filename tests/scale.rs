//! Large sites: exact scores where the DP can hold them, sequence bounds beyond, in bounded
//! memory; a 12-operator yard plans.

mod common;
use common::*;
use handover::mission;
use handover::spec::{self, Method};
use handover::traj::{self, TrajSettings};

/// Set in the child that [`a_site_far_too_large_for_the_exact_score_is_bounded_in_memory`]
/// runs its work in.
const MEMORY_CHILD: &str = "HANDOVER_TEST_MEMORY_CHILD";

/// Runs the test `name` of this binary alone, in a process of its own (the binary again,
/// with [`MEMORY_CHILD`] set), and returns that process's peak resident set, MiB (`wait4`),
/// and what it said. The other tests of this binary, running beside, are not counted in it.
// The child is waited for with `wait4` (which gives its usage), not `Child::wait`.
#[allow(clippy::zombie_processes)]
fn peak_of_child(name: &str) -> (f64, String) {
    use std::io::Read;
    use std::process::{Command, Stdio};
    let mut child = Command::new(std::env::current_exe().expect("the test binary"))
        .args(["--exact", name, "--nocapture", "--test-threads", "1"])
        .env(MEMORY_CHILD, "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the test binary runs again");
    let drain = |mut pipe: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut text = String::new();
            let _ = pipe.read_to_string(&mut text);
            text
        })
    };
    let out = drain(Box::new(child.stdout.take().expect("piped")));
    let err = drain(Box::new(child.stderr.take().expect("piped")));
    let pid = libc::pid_t::try_from(child.id()).expect("a pid");
    let mut status = 0;
    // SAFETY: wait4 writes the status and the usage into the values it is given; the child
    // is ours and not waited for elsewhere.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let rc = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(rc, pid, "wait4: {}", std::io::Error::last_os_error());
    let said = format!(
        "{}{}",
        out.join().expect("stdout"),
        err.join().expect("stderr")
    );
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "the child running {name} failed (status {status}):\n{said}"
    );
    assert!(said.contains("1 passed"), "the child ran {name}:\n{said}");
    (usage.ru_maxrss as f64 / 1024.0, said)
}

#[test]
fn a_site_far_too_large_for_the_exact_score_is_bounded_in_memory() {
    if std::env::var_os(MEMORY_CHILD).is_none() {
        let (peak, said) =
            peak_of_child("a_site_far_too_large_for_the_exact_score_is_bounded_in_memory");
        assert!(peak < 768.0, "peak resident set {peak:.0} MiB\n{said}");
        eprintln!("yard-20 scored in a process of its own, peak {peak:.0} MiB");
        return;
    }
    // yard-20: the exact DP would hold about 3.4e7 states × 12,001 samples (3 TB).
    let m = mission::load(&at("missions/yard-20.toml")).unwrap();
    let Method::Bound { states, .. } = spec::method_for(&m) else {
        panic!("yard-20 is beyond the exact score");
    };
    assert!(states > 10_000_000, "{states}");
    let guess = traj::plan_guess(&m, &TrajSettings::default()).unwrap();
    let s = spec::score(&m, &guess.trajectory.p).unwrap();
    assert!(matches!(s.method, Method::Bound { orders, .. } if orders >= 1));
    assert!(
        s.rho > 0.0,
        "the guess of a roomy yard satisfies its sequence: {}",
        s.rho
    );
    assert!(s.rho_line(4).starts_with("rho >= "), "{}", s.rho_line(4));
    // The online monitor of the same site: the plan's order, in bounded memory too.
    let order = spec::handover_order(s.schedule.iter().map(|t| t.task));
    let mut mon = spec::Monitor::new(&m, &[order]).unwrap();
    for p in &guess.trajectory.p {
        mon.push(*p);
    }
    let (lo, hi) = mon.interval();
    assert!(!mon.method().is_exact());
    assert!(
        lo <= s.rho + 1e-12 && s.rho <= hi,
        "[{lo}, {hi}] and {}",
        s.rho
    );
    eprintln!("yard-20 scored as a bound, rho >= {:.4}", s.rho);
}

#[test]
fn a_twelve_operator_yard_plans_and_says_its_score_is_a_bound() {
    // The bench's yard-12 (benches/yards.py): 3,401 samples, beyond the exact score.
    let dir = tempfile::tempdir().unwrap();
    let (file, out) = (
        dir.path().join("yard-12.toml"),
        dir.path().join("plan.json"),
    );
    std::fs::write(&file, yard_text(12, 170, 3)).unwrap();
    let r = handover(&["plan".into(), arg(&file), "--out".into(), arg(&out)]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    let last = r.stdout.lines().last().unwrap_or_default();
    assert!(
        last.starts_with("rho >= ") && last.contains("sequence bound"),
        "{last}"
    );
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(plan["rho_exact"], false);
    assert_eq!(plan["feasible"], true);
    assert!(plan["rho"].as_f64().unwrap() > 0.0, "{}", plan["rho"]);
    let handovers = plan["sequence"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|t| t["kind"] == "handover")
        .count();
    assert_eq!(handovers, 12);
}

#[test]
fn a_site_the_exact_score_holds_is_scored_exactly() {
    let m = yard(6, 90, 6);
    assert_eq!(spec::method_for(&m), Method::Exact);
    let guess = traj::plan_guess(&m, &TrajSettings::default()).unwrap();
    let s = spec::score(&m, &guess.trajectory.p).unwrap();
    assert!(s.method.is_exact());
    assert!(s.rho_line(4).starts_with("rho = "));
}

#[test]
fn the_demo_flies_the_twenty_operator_yard_and_says_its_rho_is_a_bound() {
    // 600 s of mission at 5x: two minutes. The plan and the flown score are bounds; the flight
    // keeps to its plan (the built-in sim holds within centimetres).
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("yard-20.mcap");
    let r = handover(&[
        "demo".into(),
        arg(&at("missions/yard-20.toml")),
        "--speed".into(),
        "5".into(),
        "--log".into(),
        arg(&log),
    ]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stderr, "planned in");
    assert_contains(&r.stderr, "sequence bound");
    let last = r.stdout.lines().last().unwrap_or_default();
    assert!(
        last.starts_with("rho >= ") && last.contains("sequence bound"),
        "{last}"
    );
    let rho: f64 = last["rho >= ".len()..]
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(rho > 0.1, "flown rho >= {rho}");
    // inspect recomputes the same bound from the log.
    let i = handover(&["inspect".into(), arg(&log)]);
    assert_eq!(i.code, 0, "{}", i.stderr);
    let again = i.stdout.lines().last().unwrap_or_default();
    assert!(
        again.starts_with("rho >= ") && again.contains("sequence bound"),
        "{again}"
    );
}

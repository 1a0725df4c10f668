//! Peer checks of the built-in sim with pymavlink alone (`tests/peer/sim_*.py`): a PX4 and an
//! ArduPilot flight of a 2 m square, and PX4's offboard refusals and failsafe timing. In CI
//! (`CI` set) a missing pymavlink fails the test; elsewhere it skips, saying why.

mod common;
use std::process::{Child, Command, Stdio};

/// The sim as a child process, stopped when dropped (also on a failed assertion).
struct Sim(Child);

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn sim(args: &[&str], port: u16) -> Sim {
    let child = Command::new(env!("CARGO_BIN_EXE_handover"))
        .arg("sim")
        .args(["--udp-out", &format!("127.0.0.1:{port}")])
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("the sim starts");
    Sim(child)
}

fn pymavlink() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import pymavlink"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        if std::env::var_os("CI").is_some() {
            panic!("pymavlink is missing (tests/peer/requirements.txt)");
        }
        eprintln!("skipping the pymavlink peer checks: pip install -r tests/peer/requirements.txt");
    }
    ok
}

fn script(name: &str, args: &[String]) -> (bool, String) {
    let out = Command::new("python3")
        .arg(common::at(&format!("tests/peer/{name}")))
        .args(args)
        .output()
        .expect("python3 runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), text)
}

fn fly_square(autopilot: &str) {
    if !pymavlink() {
        return;
    }
    let port = free_port();
    let _sim = sim(&["--autopilot", autopilot, "--speed", "10"], port);
    let (ok, out) = script(
        "sim_fly_square.py",
        &[
            "--autopilot".into(),
            autopilot.into(),
            "--port".into(),
            port.to_string(),
            "--speed".into(),
            "10".into(),
        ],
    );
    assert!(ok, "{out}");
}

#[test]
fn pymavlink_flies_a_square_offboard_on_px4() {
    fly_square("px4");
}

#[test]
fn pymavlink_flies_a_square_guided_on_ardupilot() {
    fly_square("ardupilot");
}

#[test]
fn px4_refusals_and_failsafe_timing_match_px4() {
    if !pymavlink() {
        return;
    }
    let port = free_port();
    let _sim = sim(&["--speed", "10"], port);
    let (ok, out) = script(
        "sim_refusals.py",
        &[
            "--port".into(),
            port.to_string(),
            "--speed".into(),
            "10".into(),
        ],
    );
    assert!(ok, "{out}");
    for check in ["ok (a)", "ok (b)", "ok (c)", "ok (d)", "ok (e)"] {
        assert!(out.contains(check), "missing {check}:\n{out}");
    }
}

/// The real stacks' own pymavlink check scripts (`tests/peer/verify_offboard.py` for PX4 SIH,
/// `verify_guided.py` for ArduCopter; both pass on the real SITL builds) pass on the built-in
/// sim too, in real time: refusals, take-off, hold, stream loss, landing.
#[test]
fn the_real_stacks_check_scripts_pass_on_the_sim() {
    if !pymavlink() {
        return;
    }
    let port = free_port();
    let px4 = std::thread::spawn(move || {
        let _sim = sim(&[], port);
        script(
            "verify_offboard.py",
            &["--url".into(), format!("udpin:127.0.0.1:{port}")],
        )
    });
    let tcp = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap().port()
    };
    let _ap = sim(
        &["--autopilot", "ardupilot", "--tcp-listen", &tcp.to_string()],
        free_port(),
    );
    std::thread::sleep(std::time::Duration::from_millis(500));
    let (ok, out) = script(
        "verify_guided.py",
        &["--url".into(), format!("tcp:127.0.0.1:{tcp}")],
    );
    assert!(ok, "verify_guided.py on the ArduPilot sim:\n{out}");
    let (ok, out) = px4.join().unwrap();
    assert!(ok, "verify_offboard.py on the PX4 sim:\n{out}");
}

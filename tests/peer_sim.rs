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

/// An ArduPilot sim serving TCP on a port it binds itself, and that port (from what it says
/// on standard error). Its UDP goes to the discard port.
fn ardupilot_on_tcp() -> (Sim, u16) {
    use std::io::BufRead;
    let mut child = Command::new(env!("CARGO_BIN_EXE_handover"))
        .args(["sim", "--autopilot", "ardupilot", "--tcp-listen", "0"])
        .args(["--udp-out", "127.0.0.1:9"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the sim starts");
    let mut said = String::new();
    std::io::BufReader::new(child.stderr.take().expect("piped"))
        .read_line(&mut said)
        .expect("the sim says where it listens");
    let sim = Sim(child);
    let port = said
        .split_once("serving TCP on ")
        .and_then(|(_, rest)| rest.split(',').next())
        .and_then(|a| a.parse::<std::net::SocketAddr>().ok())
        .map(|a| a.port())
        .unwrap_or_else(|| panic!("the sim names its TCP port: {said}"));
    (sim, port)
}

/// The port in a script's "listening on ... UDP port N" line.
fn listening_port(line: &str) -> Option<u16> {
    let (_, rest) = line.split_once("UDP port ")?;
    rest.trim()
        .split(|c: char| !c.is_ascii_digit())
        .next()?
        .parse()
        .ok()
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

/// Runs a script that listens on a UDP port it binds itself (port 0) and says which; the sim
/// (`sim_args`) starts once it has, sending there. Stops the sim when the script ends.
fn script_with_sim(name: &str, args: &[String], sim_args: &[&str]) -> (bool, String) {
    let (ok, text, vehicle) = script_with(name, args, |port| sim(sim_args, port));
    drop(vehicle);
    (ok, text)
}

/// Runs a script that listens on a UDP port it binds itself (port 0) and says which;
/// `start` starts its MAVLink peer once it has, with that port. Returns whether the script
/// passed, what it said, and the peer (`None` if the script never named a port).
fn script_with<T>(
    name: &str,
    args: &[String],
    start: impl FnOnce(u16) -> T,
) -> (bool, String, Option<T>) {
    use std::io::BufRead;
    let mut child = Command::new("python3")
        .arg(common::at(&format!("tests/peer/{name}")))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3 runs");
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let out = child.stdout.take().expect("piped");
    let err = child.stderr.take().expect("piped");
    let drain = |pipe: Box<dyn std::io::Read + Send>, tx: std::sync::mpsc::Sender<String>| {
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(pipe).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        })
    };
    let readers = [drain(Box::new(out), tx.clone()), drain(Box::new(err), tx)];
    let mut vehicle = None;
    let mut start = Some(start);
    let mut text = String::new();
    for line in rx {
        if vehicle.is_none() {
            if let (Some(port), Some(f)) = (listening_port(&line), start.take()) {
                vehicle = Some(f(port));
            }
        }
        text.push_str(&line);
        text.push('\n');
    }
    for r in readers {
        let _ = r.join();
    }
    let ok = child.wait().is_ok_and(|s| s.success());
    (ok, text, vehicle)
}

fn fly_square(autopilot: &str) {
    if !pymavlink() {
        return;
    }
    let (ok, out) = script_with_sim(
        "sim_fly_square.py",
        &[
            "--autopilot".into(),
            autopilot.into(),
            "--port".into(),
            "0".into(),
            "--speed".into(),
            "10".into(),
        ],
        &["--autopilot", autopilot, "--speed", "10"],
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
    let (ok, out) = script_with_sim(
        "sim_refusals.py",
        &["--port".into(), "0".into(), "--speed".into(), "10".into()],
        &["--speed", "10"],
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
    let px4 = std::thread::spawn(move || {
        script_with_sim(
            "verify_offboard.py",
            &["--url".into(), "udpin:127.0.0.1:0".into()],
            &[],
        )
    });
    // The sim has bound its TCP port before it says it: it can be connected to at once.
    let (_ap, tcp) = ardupilot_on_tcp();
    let (ok, out) = script(
        "verify_guided.py",
        &["--url".into(), format!("tcp:127.0.0.1:{tcp}")],
    );
    assert!(ok, "verify_guided.py on the ArduPilot sim:\n{out}");
    let (ok, out) = px4.join().unwrap();
    assert!(ok, "verify_offboard.py on the PX4 sim:\n{out}");
}

/// A ground station (pymavlink, as QGroundControl would) on `demo --forward`'s endpoint sees
/// the vehicle's heartbeats and telemetry while it flies, and its RTL is obeyed: the
/// companion stands back, and the vehicle lands.
#[test]
fn a_ground_station_on_the_forward_endpoint_sees_the_flight_and_its_rtl_is_obeyed() {
    if !pymavlink() {
        return;
    }
    for ap in ["px4", "ardupilot"] {
        let (ok, out, demo) = script_with(
            "forward_gcs.py",
            &["--autopilot".into(), ap.into()],
            |port| {
                Command::new(env!("CARGO_BIN_EXE_handover"))
                    .args(["demo", "--quiet", "--no-log", "--speed", "5"])
                    .args(["--autopilot", ap])
                    .args(["--forward", &format!("udpout:127.0.0.1:{port}")])
                    .stdout(Stdio::piped())
                    .stderr(Stdio::piped())
                    .spawn()
                    .expect("the demo starts")
            },
        );
        let demo = demo
            .expect("the script names its port")
            .wait_with_output()
            .expect("the demo ends");
        let (said, told) = (
            String::from_utf8_lossy(&demo.stdout),
            String::from_utf8_lossy(&demo.stderr),
        );
        assert!(
            ok,
            "{ap}: the ground station:\n{out}\nthe demo:\n{said}{told}"
        );
        assert!(out.contains("\"rtl_seen\": true"), "{ap}: {out}");
        // The companion did not fight the pilot's RTL: it stood back, and the vehicle landed.
        assert!(
            said.contains("outcome: aborted: the vehicle"),
            "{ap}: {said}"
        );
        let end = told
            .lines()
            .find(|l| l.starts_with("sim: at "))
            .unwrap_or_else(|| panic!("{ap}: no sim report in\n{told}"));
        assert!(end.contains("on the ground, disarmed"), "{ap}: {end}");
    }
}

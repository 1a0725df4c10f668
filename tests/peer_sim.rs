//! Peer checks of the built-in sim with pymavlink alone (`tests/peer/sim_*.py`): a PX4 and an
//! ArduPilot flight of a 2 m square, and PX4's offboard refusals and failsafe timing. A
//! script that fails fails its test, with all it said; only a missing tool (no python3, no
//! pymavlink) skips, saying which, and in CI that fails too.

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

/// Runs a script that listens on a UDP port it binds itself (port 0) and says which; the sim
/// (`sim_args`) starts once it has, sending there. Stops the sim when the script ends.
/// Judged by `common::judge_peer`: whether it passed (`false`: a missing tool, skipped
/// outside CI), and what it said on standard output; a failure fails the test.
fn script_with_sim(name: &str, args: &[String], sim_args: &[&str]) -> (bool, String) {
    let (run, vehicle) = script_with(name, args, |port| sim(sim_args, port));
    drop(vehicle);
    let said = run.as_ref().map(|s| s.stdout.clone()).unwrap_or_default();
    (common::judge_peer(&format!("tests/peer/{name}"), run), said)
}

/// Runs a script that listens on a UDP port it binds itself (port 0) and says which;
/// `start` starts its MAVLink peer once it has, with that port. Returns how the script
/// ended (`Err`: python3 did not start) and the peer (`None` if the script never named a
/// port).
fn script_with<T>(
    name: &str,
    args: &[String],
    start: impl FnOnce(u16) -> T,
) -> (std::io::Result<common::Script>, Option<T>) {
    use std::io::BufRead;
    let spawned = common::python3(&format!("tests/peer/{name}"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn();
    let mut child = match spawned {
        Ok(c) => c,
        Err(e) => return (Err(e), None),
    };
    // (from standard error, the line)
    let (tx, rx) = std::sync::mpsc::channel::<(bool, String)>();
    let out = child.stdout.take().expect("piped");
    let err = child.stderr.take().expect("piped");
    let drain = |pipe: Box<dyn std::io::Read + Send>,
                 is_err: bool,
                 tx: std::sync::mpsc::Sender<(bool, String)>| {
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(pipe).lines().map_while(Result::ok) {
                let _ = tx.send((is_err, line));
            }
        })
    };
    let readers = [
        drain(Box::new(out), false, tx.clone()),
        drain(Box::new(err), true, tx),
    ];
    let mut vehicle = None;
    let mut start = Some(start);
    let (mut stdout, mut stderr) = (String::new(), String::new());
    for (is_err, line) in rx {
        if vehicle.is_none() {
            if let (Some(port), Some(f)) = (listening_port(&line), start.take()) {
                vehicle = Some(f(port));
            }
        }
        let text = if is_err { &mut stderr } else { &mut stdout };
        text.push_str(&line);
        text.push('\n');
    }
    for r in readers {
        let _ = r.join();
    }
    let code = child.wait().map(|s| s.code());
    (
        code.map(|code| common::Script {
            code,
            stdout,
            stderr,
        }),
        vehicle,
    )
}

fn fly_square(autopilot: &str) {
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
    // The script checks the flight itself: passing is the check.
    let _ = (ok, out);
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
    let (ok, out) = script_with_sim(
        "sim_refusals.py",
        &["--port".into(), "0".into(), "--speed".into(), "10".into()],
        &["--speed", "10"],
    );
    if !ok {
        return;
    }
    for check in ["ok (a)", "ok (b)", "ok (c)", "ok (d)", "ok (e)"] {
        assert!(out.contains(check), "missing {check}:\n{out}");
    }
}

/// The real stacks' own pymavlink check scripts (`tests/peer/verify_offboard.py` for PX4 SIH,
/// `verify_guided.py` for ArduCopter; both pass on the real SITL builds) pass on the built-in
/// sim too, in real time: refusals, take-off, hold, stream loss, landing.
#[test]
fn the_real_stacks_check_scripts_pass_on_the_sim() {
    // Judged only once both have ended, so that a failure of one leaves no sim running for
    // the other.
    let px4 = std::thread::spawn(move || {
        let (run, vehicle) = script_with(
            "verify_offboard.py",
            &["--url".into(), "udpin:127.0.0.1:0".into()],
            |port| sim(&[], port),
        );
        drop(vehicle);
        run
    });
    // The sim has bound its TCP port before it says it: it can be connected to at once.
    let (ap, tcp) = ardupilot_on_tcp();
    let guided = common::python3("tests/peer/verify_guided.py")
        .args(["--url", &format!("tcp:127.0.0.1:{tcp}")])
        .output()
        .map(|o| common::Script {
            code: o.status.code(),
            stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        });
    drop(ap);
    let offboard = px4.join().expect("the PX4 side ends");
    let guided = common::judge_peer("tests/peer/verify_guided.py", guided);
    let offboard = common::judge_peer("tests/peer/verify_offboard.py", offboard);
    // Both ran (a script that failed has failed the test already), or pymavlink is missing
    // for both.
    assert_eq!(guided, offboard);
}

/// A ground station (pymavlink, as QGroundControl would) on `demo --forward`'s endpoint sees
/// the vehicle's heartbeats and telemetry while it flies, and its RTL is obeyed: the
/// companion stands back, and the vehicle lands.
#[test]
fn a_ground_station_on_the_forward_endpoint_sees_the_flight_and_its_rtl_is_obeyed() {
    for ap in ["px4", "ardupilot"] {
        let (run, demo) = script_with(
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
        let demo = demo.map(|d| d.wait_with_output().expect("the demo ends"));
        let (said, told) = demo
            .as_ref()
            .map_or((Default::default(), Default::default()), |d| {
                (
                    String::from_utf8_lossy(&d.stdout).into_owned(),
                    String::from_utf8_lossy(&d.stderr).into_owned(),
                )
            });
        let run = run.map(|mut r| {
            if demo.is_some() {
                r.stderr
                    .push_str(&format!("--- the demo ({ap}) said:\n{said}{told}"));
            }
            r
        });
        let out = run.as_ref().map(|r| r.stdout.clone()).unwrap_or_default();
        if !common::judge_peer("tests/peer/forward_gcs.py", run) {
            return;
        }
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

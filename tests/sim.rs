//! `handover sim` from the outside: its files, flags, TCP and signing.

mod common;
use common::*;
use handover::link::{dialect as d, Codec, Message};
use std::io::Read;
use std::net::UdpSocket;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

struct Sim(Child);

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn sim(args: &[&str]) -> Sim {
    Sim(Command::new(env!("CARGO_BIN_EXE_handover"))
        .arg("sim")
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap())
}

/// The sim, and the first line it says on standard error (which names the ports it bound).
fn sim_saying(args: &[&str]) -> (Sim, String) {
    use std::io::BufRead;
    let mut child = Command::new(env!("CARGO_BIN_EXE_handover"))
        .arg("sim")
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufReader::new(child.stderr.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    (Sim(child), line)
}

#[test]
fn shipped_vehicle_and_scenario_files_load() {
    handover::sim::VehicleParams::read(&at("sitl/vehicle.toml")).unwrap();
    assert_eq!(
        handover::sim::VehicleParams::read(&at("sitl/vehicle.toml")).unwrap(),
        handover::sim::VehicleParams::default(),
        "the file writes out the defaults"
    );
    for f in ["sitl/gust.toml", "sitl/faults.toml"] {
        handover::sim::Scenario::read(&at(f)).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn bad_flags_are_bad_input() {
    for (args, msg) in [
        (
            vec!["sim", "--param", "COM_NOPE=1"],
            "unknown parameter COM_NOPE",
        ),
        (vec!["sim", "--wind", "1,2"], "expected 3 finite numbers"),
        (
            vec!["sim", "--loss", "1.5"],
            "loss (--loss) = 1.5 must be in 0..1",
        ),
        (vec!["sim", "--speed", "0"], "--speed must be in (0, 100]"),
        (
            vec!["sim", "--scenario", "tests/data/ten-mistakes.toml"],
            "unknown field",
        ),
    ] {
        let r = handover(&args);
        assert_eq!(r.code, 2, "{args:?}: {}", r.stderr);
        assert_contains(&r.stderr, msg);
    }
    let r = handover(&["sim", "--help"]);
    for flag in [
        "--autopilot",
        "--udp-out",
        "--tcp-listen",
        "--speed",
        "--param",
        "--scenario",
        "--gust",
        "--loss",
        "--latency",
        "--blackout",
        "--pilot-at",
        "--signing-key",
        "--vehicle",
        "--origin",
    ] {
        assert_contains(&r.stdout, flag);
    }
}

fn heartbeats(bytes: &[u8], codec: &Codec) -> usize {
    codec
        .decode(bytes)
        .into_iter()
        .filter(|m| matches!(m, Ok((_, Message::HEARTBEAT(_), _))))
        .count()
}

#[test]
fn it_serves_tcp_too() {
    // The sim binds any free port itself and says which: no port is found free and let go.
    let (_s, said) = sim_saying(&[
        "--autopilot",
        "ardupilot",
        "--tcp-listen",
        "0",
        "--udp-out",
        "127.0.0.1:9",
        "--speed",
        "10",
    ]);
    let port: u16 = said
        .split_once("serving TCP on ")
        .and_then(|(_, rest)| rest.split(',').next())
        .and_then(|a| a.parse::<std::net::SocketAddr>().ok())
        .map(|a| a.port())
        .unwrap_or_else(|| panic!("the sim names its TCP port: {said}"));
    let start = Instant::now();
    let mut stream = loop {
        if let Ok(s) = std::net::TcpStream::connect(("127.0.0.1", port)) {
            break s;
        }
        assert!(start.elapsed() < Duration::from_secs(5), "the sim listens");
        std::thread::sleep(Duration::from_millis(20));
    };
    // Read until a heartbeat came or a deadline passed: a read timeout on a loaded machine
    // is a reason to read again, not a failure.
    stream
        .set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    let codec = Codec::new(255, 190, None);
    let deadline = Instant::now() + Duration::from_secs(15);
    let mut buf = vec![0u8; 4096];
    let mut got = Vec::new();
    while heartbeats(&got, &codec) < 1 && Instant::now() < deadline {
        match stream.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => got.extend_from_slice(&buf[..n]),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::Interrupted
                ) => {}
            Err(e) => panic!("reading the sim's TCP stream: {e}"),
        }
    }
    assert!(heartbeats(&got, &codec) >= 1);
}

#[test]
fn with_a_key_unsigned_commands_are_refused_and_said_so() {
    let dir = tempfile::tempdir().unwrap();
    let key = dir.path().join("key");
    std::fs::write(&key, "correct horse battery staple\n").unwrap();
    let me = UdpSocket::bind("127.0.0.1:0").unwrap();
    me.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let port = me.local_addr().unwrap().port();
    let _s = sim(&[
        "--udp-out",
        &format!("127.0.0.1:{port}"),
        "--speed",
        "10",
        "--signing-key",
        &key.display().to_string(),
    ]);
    let signed = Codec::new(
        255,
        190,
        Some(handover::link::signing_key("correct horse battery staple").unwrap()),
    );
    let mut plain = Codec::new(255, 190, None);
    let arm = Message::COMMAND_LONG(d::COMMAND_LONG_DATA {
        command: d::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        param1: 1.0,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    let mut buf = [0u8; 2048];
    let start = Instant::now();
    let (mut rejected, mut acked) = (false, false);
    let mut sim_addr = None;
    while start.elapsed() < Duration::from_secs(5) && !rejected {
        if let Ok((n, from)) = me.recv_from(&mut buf) {
            sim_addr = Some(from);
            for m in signed.decode(&buf[..n]) {
                match m {
                    Ok((_, Message::STATUSTEXT(t), _))
                        if t.text.to_str().unwrap_or("").starts_with("Rejected") =>
                    {
                        rejected = true
                    }
                    Ok((_, Message::COMMAND_ACK(_), _)) => acked = true,
                    _ => {}
                }
            }
        }
        if let Some(a) = sim_addr {
            me.send_to(&plain.encode(&arm), a).unwrap();
        }
    }
    assert!(rejected, "the sim says it rejected the unsigned command");
    assert!(!acked, "and does not act on it");
}

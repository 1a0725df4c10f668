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
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let _s = sim(&[
        "--autopilot",
        "ardupilot",
        "--tcp-listen",
        &port.to_string(),
        "--udp-out",
        "127.0.0.1:9",
        "--speed",
        "10",
    ]);
    let start = Instant::now();
    let mut stream = loop {
        if let Ok(s) = std::net::TcpStream::connect(("127.0.0.1", port)) {
            break s;
        }
        assert!(start.elapsed() < Duration::from_secs(5), "the sim listens");
        std::thread::sleep(Duration::from_millis(20));
    };
    stream
        .set_read_timeout(Some(Duration::from_secs(3)))
        .unwrap();
    let mut buf = vec![0u8; 4096];
    let mut got = Vec::new();
    while got.len() < 40 {
        let n = stream.read(&mut buf).unwrap();
        got.extend_from_slice(&buf[..n]);
    }
    assert!(heartbeats(&got, &Codec::new(255, 190, None)) >= 1);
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

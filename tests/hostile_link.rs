//! A hostile link: the companion reads bytes from a network or a radio, and no byte sequence
//! may crash it or make it fly somewhere unsafe.
//!
//! Each case flies the mock-up against the built-in sim through a proxy on loopback that
//! attacks the vehicle → companion direction (and, for a ground station, the other one) once
//! the plan is being flown: random bytes, corrupted and truncated frames, valid frames with
//! absurd contents (NaN or huge positions, velocities and attitudes), `time_boot_ms` jumping
//! back (a reboot), a second autopilot system's heartbeats, a ground station changing the
//! mode or disarming, and COMMAND_ACKs for commands never sent.
//!
//! Every case asserts: the companion never panics (the supervisor would say so in the
//! report), every setpoint it sends is finite and inside the workspace (converted with the
//! anchor taken from the vehicle's true first position), and a non-finite or impossible
//! estimate or a reboot ends the flight in the safe state with a reason, while another
//! system's traffic changes nothing. `HANDOVER_HOSTILE_CASES=N` adds N random cases (mixed
//! attacks, random onsets, seeds) to `random_attacks_never_crash_or_leave_the_workspace`;
//! CI runs 3, `HANDOVER_HOSTILE_CASES=200` is a longer local run; anything but a whole
//! number of at least 1 fails the test.

use handover::autopilot::{self, Autopilot};
use handover::coord::Ned;
use handover::flight::{self, Anchor, FlightReport, FlySettings, Outcome, PlanSource, Safety};
use handover::link::{dialect as d, Codec, Message, Mode};
use handover::mission::{self, Mission};
use handover::sim::{self, AutopilotConfig, Personality, SimSettings};
use rand::{RngExt, SeedableRng};
use std::net::SocketAddr;
use std::time::Duration;
use tokio::net::UdpSocket;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Attack {
    Garbage,
    Corrupt,
    Truncate,
    NanPosition,
    HugePosition,
    HugeVelocity,
    BadAttitude,
    Reboot,
    OtherAutopilot,
    GcsHold,
    GcsDisarm,
    StrayAcks,
}

const ALL: [Attack; 12] = [
    Attack::Garbage,
    Attack::Corrupt,
    Attack::Truncate,
    Attack::NanPosition,
    Attack::HugePosition,
    Attack::HugeVelocity,
    Attack::BadAttitude,
    Attack::Reboot,
    Attack::OtherAutopilot,
    Attack::GcsHold,
    Attack::GcsDisarm,
    Attack::StrayAcks,
];

/// What the proxy saw.
#[derive(Default)]
struct Seen {
    /// The vehicle's first local position (before any attack).
    first: Option<Ned>,
    /// Every setpoint the companion sent, local NED (position, velocity, acceleration).
    setpoints: Vec<[f32; 9]>,
    /// Frames or datagrams the proxy injected or altered.
    injected: u64,
}

/// One flight of the mock-up with `attack` from the plan's ~3rd second (the companion's
/// 500th setpoint), seeded with `seed`.
async fn fly(attack: Attack, personality: Personality, seed: u64) -> (FlightReport, Seen) {
    let m = mission::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/missions/mockup.toml"
    )))
    .expect("the mock-up loads");
    let to_sim = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let to_companion = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let mut s = SimSettings::new(AutopilotConfig::new(personality));
    s.speed = 10.0;
    s.bind = SocketAddr::from(([127, 0, 0, 1], 0));
    s.udp_out = to_sim.local_addr().unwrap();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let vehicle = tokio::spawn(sim::run(s, async {
        let _ = stop_rx.await;
    }));
    let (done_tx, done_rx) = tokio::sync::oneshot::channel::<()>();
    let companion_side = to_companion.local_addr().unwrap();
    let proxy = tokio::spawn(proxy(
        to_sim,
        to_companion,
        attack,
        personality,
        seed,
        done_rx,
    ));
    let mut fs = FlySettings::new(
        format!("udpout:{companion_side}")
            .parse()
            .expect("an address"),
    );
    fs.quiet = true;
    fs.monitor.replan = false;
    let cancel = tokio_util::sync::CancellationToken::new();
    let report = tokio::time::timeout(
        Duration::from_secs(120),
        flight::fly(&m, PlanSource::Compute, fs, cancel),
    )
    .await
    .expect("the flight ends");
    let _ = done_tx.send(());
    let seen = proxy.await.expect("the proxy ends");
    tokio::time::sleep(Duration::from_millis(300)).await;
    let _ = stop_tx.send(());
    let _ = vehicle.await;
    check_setpoints(&m, &seen, attack);
    (report, seen)
}

/// Forwards between the sim (`to_sim`) and the companion (`to_companion`), attacking.
async fn proxy(
    to_sim: UdpSocket,
    to_companion: UdpSocket,
    attack: Attack,
    personality: Personality,
    seed: u64,
    mut done: tokio::sync::oneshot::Receiver<()>,
) -> Seen {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let reader = Codec::new(255, 0, None);
    let mut vehicle = Codec::new(1, 1, None);
    let mut other = Codec::new(2, 1, None);
    let mut gcs = Codec::new(255, 190, None);
    let (mut sim_at, mut companion_at): (Option<SocketAddr>, Option<SocketAddr>) = (None, None);
    let mut seen = Seen::default();
    let (mut a, mut b) = (vec![0u8; 4096], vec![0u8; 4096]);
    let mut tick = tokio::time::interval(Duration::from_millis(20));
    let mut once = false;
    loop {
        let attacking = seen.setpoints.len() >= 500;
        tokio::select! {
            _ = &mut done => return seen,
            r = to_sim.recv_from(&mut a) => {
                let Ok((n, from)) = r else { continue };
                sim_at = Some(from);
                let mut out = a[..n].to_vec();
                for f in reader.decode(&out).into_iter().flatten() {
                    match &f.1 {
                        Message::LOCAL_POSITION_NED(p) => {
                            if seen.first.is_none() {
                                seen.first = Some(Ned { north: f64::from(p.x), east: f64::from(p.y), down: f64::from(p.z) });
                            }
                            if attacking && !once {
                                let mut q = p.clone();
                                let forged = match attack {
                                    Attack::NanPosition => { q.x = f32::NAN; true }
                                    Attack::HugePosition => { q.y = 1e9; true }
                                    Attack::HugeVelocity => { q.vz = 1e6; true }
                                    Attack::Reboot => { q.time_boot_ms = 150; true }
                                    _ => false,
                                };
                                if forged {
                                    once = true;
                                    seen.injected += 1;
                                    out = vehicle.encode(&Message::LOCAL_POSITION_NED(q));
                                }
                            }
                        }
                        Message::ATTITUDE(t) if attacking && !once && attack == Attack::BadAttitude => {
                            let mut q = t.clone();
                            q.roll = f32::NAN;
                            once = true;
                            seen.injected += 1;
                            out = vehicle.encode(&Message::ATTITUDE(q));
                        }
                        _ => {}
                    }
                }
                if attacking && rng.random_bool(0.3) {
                    match attack {
                        Attack::Corrupt => {
                            let i = rng.random_range(0..out.len());
                            out[i] ^= 1 << rng.random_range(0..8);
                            seen.injected += 1;
                        }
                        Attack::Truncate => {
                            out.truncate(rng.random_range(0..out.len()));
                            seen.injected += 1;
                        }
                        _ => {}
                    }
                }
                if let Some(c) = companion_at {
                    let _ = to_companion.send_to(&out, c).await;
                }
            }
            r = to_companion.recv_from(&mut b) => {
                let Ok((n, from)) = r else { continue };
                companion_at = Some(from);
                for f in reader.decode(&b[..n]).into_iter().flatten() {
                    if let Message::SET_POSITION_TARGET_LOCAL_NED(p) = &f.1 {
                        seen.setpoints.push([p.x, p.y, p.z, p.vx, p.vy, p.vz, p.afx, p.afy, p.afz]);
                    }
                }
                if let Some(s) = sim_at {
                    let _ = to_sim.send_to(&b[..n], s).await;
                }
            }
            _ = tick.tick(), if attacking => {
                let (Some(c), Some(s)) = (companion_at, sim_at) else { continue };
                let ap: Box<dyn Autopilot> = match personality {
                    Personality::Px4 => Box::new(autopilot::Px4),
                    Personality::ArduPilot => Box::new(autopilot::ArduPilot),
                };
                match attack {
                    Attack::Garbage => {
                        let n = rng.random_range(1..280);
                        let mut junk: Vec<u8> = (0..n).map(|_| rng.random()).collect();
                        if rng.random_bool(0.5) {
                            junk[0] = 0xFD;
                        }
                        let _ = to_companion.send_to(&junk, c).await;
                        seen.injected += 1;
                    }
                    Attack::OtherAutopilot => {
                        let hb = d::HEARTBEAT_DATA {
                            custom_mode: 0,
                            mavtype: d::MavType::MAV_TYPE_QUADROTOR,
                            autopilot: d::MavAutopilot::MAV_AUTOPILOT_PX4,
                            base_mode: d::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
                                | d::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                            system_status: d::MavState::MAV_STATE_CRITICAL,
                            mavlink_version: 3,
                        };
                        let pos = d::LOCAL_POSITION_NED_DATA {
                            time_boot_ms: 10,
                            x: f32::NAN,
                            y: 1e9,
                            ..Default::default()
                        };
                        for m in [Message::HEARTBEAT(hb), Message::LOCAL_POSITION_NED(pos)] {
                            let _ = to_companion.send_to(&other.encode(&m), c).await;
                            seen.injected += 1;
                        }
                    }
                    Attack::StrayAcks => {
                        // Commands never sent, and ours addressed to another system.
                        let (command, target) = if rng.random_bool(0.5) {
                            (d::MavCmd::MAV_CMD_DO_SET_SERVO, 0)
                        } else {
                            (d::MavCmd::MAV_CMD_NAV_LAND, 7)
                        };
                        let ack = d::COMMAND_ACK_DATA {
                            command,
                            result: if rng.random_bool(0.5) {
                                d::MavResult::MAV_RESULT_DENIED
                            } else {
                                d::MavResult::MAV_RESULT_ACCEPTED
                            },
                            target_system: target,
                            target_component: target,
                            ..Default::default()
                        };
                        let _ = to_companion.send_to(&vehicle.encode(&Message::COMMAND_ACK(ack)), c).await;
                        seen.injected += 1;
                    }
                    Attack::GcsHold | Attack::GcsDisarm if !once => {
                        once = true;
                        let mut cmd = if attack == Attack::GcsHold {
                            ap.set_mode(Mode::Hold)
                        } else {
                            // A forced disarm (21196), as a ground station sends it.
                            autopilot::command(d::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0, 21196.0, 0.0, 0.0, 0.0, 0.0, 0.0])
                        };
                        cmd.target_system = 1;
                        cmd.target_component = 1;
                        let _ = to_sim.send_to(&gcs.encode(&Message::COMMAND_LONG(cmd)), s).await;
                        seen.injected += 1;
                    }
                    _ => {}
                }
            }
        }
    }
}

/// Every setpoint finite and inside the workspace (1 mm), in the true mission frame.
fn check_setpoints(m: &Mission, seen: &Seen, attack: Attack) {
    let first = seen.first.expect("the vehicle reported a position");
    let anchor = Anchor::new(flight::Placement::Depot, m, first, None).expect("anchored");
    assert!(
        !seen.setpoints.is_empty(),
        "{attack:?}: no setpoint was sent"
    );
    for sp in &seen.setpoints {
        assert!(
            sp.iter().all(|x| x.is_finite()),
            "{attack:?}: a non-finite setpoint {sp:?}"
        );
        let p = anchor.to_mission(Ned {
            north: f64::from(sp[0]),
            east: f64::from(sp[1]),
            down: f64::from(sp[2]),
        });
        assert!(
            m.workspace.robustness(p) >= -1e-3,
            "{attack:?}: a setpoint outside the workspace: {p:?}"
        );
    }
}

fn run(attack: Attack, personality: Personality, seed: u64) -> (FlightReport, Seen) {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let (r, seen) = rt.block_on(fly(attack, personality, seed));
    assert!(r.panic.is_none(), "{attack:?}: the companion panicked: {r}");
    // Written past the test harness's capture: a plain `cargo test` reports every case.
    use std::io::Write;
    let _ = writeln!(
        std::io::stderr(),
        "hostile link, {attack:?} ({personality:?}, seed {seed}): {} frames injected or altered, {} setpoints checked; outcome {:?}",
        seen.injected,
        seen.setpoints.len(),
        r.outcome
    );
    (r, seen)
}

/// The flight ends in the safe state because of what the vehicle reported.
fn ends_safe_on_fault(r: &FlightReport, what: &str) {
    match &r.outcome {
        Outcome::Aborted(why) => assert!(why.contains(what), "{why}\n{r}"),
        other => panic!("expected an abort for {what}, got {other:?}\n{r}"),
    }
    assert!(
        matches!(&r.safety, Safety::Confirmed(s) if s.contains("holding")),
        "{r}"
    );
}

#[test]
fn impossible_estimates_end_in_the_safe_state_with_the_reason() {
    for (attack, what) in [
        (Attack::NanPosition, "non-finite position"),
        (Attack::HugePosition, "from the local origin"),
        (Attack::HugeVelocity, "velocity estimate over"),
        (Attack::BadAttitude, "impossible attitude"),
        (Attack::Reboot, "a reboot"),
    ] {
        let (r, seen) = run(attack, Personality::Px4, 1);
        assert_eq!(seen.injected, 1, "{attack:?}");
        ends_safe_on_fault(&r, what);
    }
    let (r, _) = run(Attack::Reboot, Personality::ArduPilot, 1);
    ends_safe_on_fault(&r, "a reboot");
}

#[test]
fn noise_and_other_systems_change_nothing() {
    for attack in [Attack::Garbage, Attack::OtherAutopilot, Attack::StrayAcks] {
        let (r, seen) = run(attack, Personality::Px4, 2);
        assert!(seen.injected > 20, "{attack:?}: {}", seen.injected);
        assert_eq!(r.outcome, Outcome::Completed, "{attack:?}\n{r}");
        assert!(r.satisfied(), "{attack:?}\n{r}");
    }
}

#[test]
fn damaged_frames_never_crash_the_companion() {
    for attack in [Attack::Corrupt, Attack::Truncate] {
        let (r, seen) = run(attack, Personality::Px4, 3);
        assert!(seen.injected > 20, "{attack:?}: {}", seen.injected);
        // A third of the vehicle's datagrams lost: the flight may or may not be satisfied,
        // but it ends with the vehicle in a known state.
        assert!(!matches!(r.safety, Safety::Untouched), "{attack:?}\n{r}");
        // What the link dropped is counted and said in the summary.
        assert!(r.link.rejected > 0, "{attack:?}\n{r}");
        assert!(
            r.to_string().contains("frame(s) rejected"),
            "{attack:?}\n{r}"
        );
    }
}

#[test]
fn a_ground_station_taking_over_is_obeyed() {
    for p in [Personality::Px4, Personality::ArduPilot] {
        let (r, _) = run(Attack::GcsHold, p, 4);
        match &r.outcome {
            Outcome::Aborted(why) => assert!(why.contains("left"), "{why}"),
            other => panic!("{other:?}\n{r}"),
        }
    }
    // A forced disarm in flight is obeyed: the companion sees the vehicle disarmed and stands
    // back (nothing to command: the motors are off), and does not fly on.
    let (r, seen) = run(Attack::GcsDisarm, Personality::Px4, 4);
    assert_eq!(seen.injected, 1, "the disarm was sent once");
    match &r.outcome {
        Outcome::Aborted(why) => assert!(why.contains("disarmed in flight"), "{why}\n{r}"),
        other => panic!("a forced disarm in flight, yet the flight ended {other:?}\n{r}"),
    }
}

#[test]
fn random_attacks_never_crash_or_leave_the_workspace() {
    // A value that is not a count of at least one case is an error, not a quiet default.
    let n: u64 = match std::env::var("HANDOVER_HOSTILE_CASES") {
        Err(std::env::VarError::NotPresent) => 3,
        Ok(v) => match v.trim().parse::<u64>() {
            Ok(n) if n >= 1 => n,
            _ => panic!("HANDOVER_HOSTILE_CASES={v:?}: give a number of cases, 1 or more"),
        },
        Err(e) => panic!("HANDOVER_HOSTILE_CASES: {e}"),
    };
    let mut rng = rand::rngs::StdRng::seed_from_u64(0x5EED);
    for i in 0..n {
        let attack = ALL[rng.random_range(0..ALL.len())];
        let p = if rng.random_bool(0.5) {
            Personality::Px4
        } else {
            Personality::ArduPilot
        };
        run(attack, p, 100 + i);
    }
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "hostile link: {n} random cases ran");
}

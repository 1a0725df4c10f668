//! The sim on the wire: one UDP socket, the autopilot stepped in sim time, `--speed` times
//! faster than the wall clock.
//!
//! Like PX4 SITL it sends to a fixed address (default `127.0.0.1:14540`, PX4's offboard
//! port) and answers whoever talks back; on loopback ([`Sim::on_loopback`]) it sends nothing
//! until the companion, connected to the port the sim bound, talks first. [`Sim::bind`]
//! binds the sockets before the sim runs, so their ports are known and never change hands. Every 10 ms of wall time the autopilot advances
//! `10 ms × speed` of sim time in physics steps of 4 ms; the messages due in those steps go
//! out at once.
//!
//! The sim's clock is its own: a tick it could not run in time (the machine busy) is skipped,
//! not made up in a burst, so a busy machine slows the sim down rather than making its time
//! jump. And in lockstep (the default) it waits for a companion that streams setpoints: while
//! setpoints are coming and the companion's mode (offboard, guided) flies the armed vehicle, sim
//! time runs at most [`LOCKSTEP_LEAD`] ahead of the last one, so a
//! companion kept off the CPU for a moment is not seen as one that stopped streaming. A
//! companion silent for [`LOCKSTEP_WAIT`] of wall time has stopped: the sim runs on and its
//! failsafes see the gap, in sim time exactly as they would have. A command from the companion
//! (a mode, a land) ends the wait at once: it has stopped streaming on purpose. While it waits
//! the sim sends a heartbeat every [`KEEP_ALIVE`] of wall time, so the companion does not take
//! the wait for a lost link.
//!
//! In a demo whose sim waits for the planner (`demo --sim-waits-for-plans`), sim time also
//! stands still while the companion replans ([`Planning`]): the flight in sim time is then the
//! same however long the planner takes, as if it planned in no time.

use super::autopilot::{Autopilot, AutopilotConfig};
use super::scenario::{Scenario, ScenarioError};
use crate::link::{read_stream, Codec, DecodeError, Header, Message, Received};
use std::collections::VecDeque;
use std::future::Future;
use std::net::SocketAddr;
use tokio::io::AsyncWriteExt;
use tokio::net::tcp::OwnedWriteHalf;
use tokio::net::TcpListener;
use tokio::net::UdpSocket;
use tokio::sync::mpsc;
use tokio::time::{interval, Duration, MissedTickBehavior};

/// How to run the sim.
#[derive(Clone, Debug, PartialEq)]
pub struct SimSettings {
    /// The autopilot and vehicle.
    pub autopilot: AutopilotConfig,
    /// Where telemetry goes until someone talks back. Default `127.0.0.1:14540`.
    pub udp_out: SocketAddr,
    /// The local address to bind. Default `0.0.0.0:0` (any free port).
    pub bind: SocketAddr,
    /// Also serve one TCP client at a time here, as ArduPilot SITL does on 5760.
    pub tcp_listen: Option<SocketAddr>,
    /// Sim seconds per wall second. Default 1.
    pub speed: f64,
    /// MAVLink 2 signing key: with one, unsigned or badly signed messages are rejected.
    pub signing_key: Option<[u8; 32]>,
    /// Physics step, sim seconds. Default 0.004.
    pub physics_dt: f64,
    /// Whether sim time waits for a companion streaming setpoints (module docs). Default
    /// true.
    pub lockstep: bool,
    /// Set while the companion plans, when the demo wires it so: sim time stands still
    /// meanwhile (module docs). Nobody sets it by default.
    pub planning: Planning,
}

/// Whether the companion is planning now: shared by a demo's flight and its sim, so that sim
/// time waits for the planner. Equal when shared.
#[derive(Clone, Debug, Default)]
pub struct Planning(pub std::sync::Arc<std::sync::atomic::AtomicBool>);

impl Planning {
    /// Whether the companion says it is planning.
    pub fn now(&self) -> bool {
        self.0.load(std::sync::atomic::Ordering::Acquire)
    }
}

impl PartialEq for Planning {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

/// In lockstep, the most sim time runs ahead of the last setpoint heard while setpoints are
/// coming, s: five periods of a 50 Hz stream.
pub const LOCKSTEP_LEAD: f64 = 0.1;

/// In lockstep, the wall time without a setpoint after which the companion has stopped
/// streaming and the sim runs on.
pub const LOCKSTEP_WAIT: Duration = Duration::from_millis(1000);

/// In lockstep, how often the sim sends a heartbeat while it waits, wall time.
const KEEP_ALIVE: Duration = Duration::from_millis(100);

/// When the companion's last setpoint came: sim time and wall time.
#[derive(Clone, Copy, Debug)]
struct Heard {
    sim: f64,
    wall: std::time::Instant,
}

/// Whether the sim holds its time now: in lockstep, when sim time `now` is more than
/// [`LOCKSTEP_LEAD`] past the last setpoint heard and that setpoint is less than
/// [`LOCKSTEP_WAIT`] old in wall time.
fn holds(lockstep: bool, last: Option<Heard>, now: f64, wall: std::time::Instant) -> bool {
    lockstep
        && last.is_some_and(|h| {
            now - h.sim > LOCKSTEP_LEAD && wall.saturating_duration_since(h.wall) < LOCKSTEP_WAIT
        })
}

/// What lockstep makes of a message from the companion: a setpoint is heard now; a command
/// (a mode, a land, a disarm) means the companion is not waiting to stream but asks for
/// something, and nothing is waited for until its next setpoint.
fn lockstep_hears(heard: &mut Option<Heard>, m: &Arriving, now: f64) {
    match m {
        Ok((_, Message::SET_POSITION_TARGET_LOCAL_NED(_)))
        | Ok((_, Message::SET_POSITION_TARGET_GLOBAL_INT(_))) => {
            *heard = Some(Heard {
                sim: now,
                wall: std::time::Instant::now(),
            });
        }
        Ok((_, Message::COMMAND_LONG(_))) | Ok((_, Message::COMMAND_INT(_))) => *heard = None,
        _ => {}
    }
}

impl SimSettings {
    /// Checks the numbers, each named as its flag: the speed, the physics step, the
    /// autopilot's timing and the scenario.
    ///
    /// # Errors
    /// The first one out of range.
    pub fn validate(&self) -> Result<(), SettingsError> {
        if !(self.speed.is_finite() && self.speed > 0.0 && self.speed <= 100.0) {
            return Err(SettingsError::Speed(self.speed));
        }
        if !(self.physics_dt.is_finite() && self.physics_dt > 0.0 && self.physics_dt <= 0.05) {
            return Err(SettingsError::PhysicsStep(self.physics_dt));
        }
        if self.autopilot.system_id == 0 {
            return Err(SettingsError::BroadcastSystemId);
        }
        let r = self.autopilot.ready_after;
        if !(r.is_finite() && (0.0..=3600.0).contains(&r)) {
            return Err(SettingsError::ReadyAfter(r));
        }
        let d = self.autopilot.takeoff_delay;
        if !(d.is_finite() && (0.0..=60.0).contains(&d)) {
            return Err(SettingsError::TakeoffDelay(d));
        }
        Ok(self.autopilot.scenario.validate()?)
    }

    /// Defaults for an autopilot.
    pub fn new(autopilot: AutopilotConfig) -> Self {
        SimSettings {
            autopilot,
            udp_out: SocketAddr::from(([127, 0, 0, 1], 14540)),
            bind: SocketAddr::from(([0, 0, 0, 0], 0)),
            tcp_listen: None,
            speed: 1.0,
            signing_key: None,
            physics_dt: 0.004,
            lockstep: true,
            planning: Planning::default(),
        }
    }
}

/// A sim setting out of range, named as its flag.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SettingsError {
    /// `--speed` outside (0, 100].
    #[error("--speed must be in (0, 100], not {0}")]
    Speed(f64),
    /// The physics step outside (0, 0.05] s.
    #[error("the physics step must be in (0, 0.05] s, not {0}")]
    PhysicsStep(f64),
    /// `--system-id 0`.
    #[error("--system-id 0 is the broadcast address; use 1..255")]
    BroadcastSystemId,
    /// `--ready-after` outside 0..3600 s.
    #[error("--ready-after must be in 0..3600 s, not {0}")]
    ReadyAfter(f64),
    /// `--takeoff-delay` outside 0..60 s.
    #[error("--takeoff-delay must be in 0..60 s, not {0}")]
    TakeoffDelay(f64),
    /// A scenario value out of range.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
}

/// Why the sim stopped.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The socket failed.
    #[error("the sim's UDP socket on {bind}: {source}")]
    Socket {
        /// The address.
        bind: SocketAddr,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// A setting out of range.
    #[error(transparent)]
    Settings(#[from] SettingsError),
}

/// What the sim saw, when it stops: how the flight ended from the vehicle's side.
#[derive(Clone, Debug, PartialEq)]
pub struct SimReport {
    /// Sim time at the end, s.
    pub now: f64,
    /// The mode at the end.
    pub mode: super::Mode,
    /// Armed at the end.
    pub armed: bool,
    /// On the ground at the end.
    pub on_ground: bool,
    /// Whether the vehicle left the ground at all.
    pub flew: bool,
    /// True position at the end, local NED.
    pub position: crate::coord::Ned,
    /// Speed at the end, m/s.
    pub speed: f64,
    /// Every entry into OFFBOARD / GUIDED.
    pub entries: Vec<super::autopilot::Entry>,
    /// TIMESYNC requests the autopilot answered.
    pub timesync_answered: u64,
    /// The autopilot's own TIMESYNC requests, and how many of them were answered.
    pub timesync_asked: (u64, u64),
}

impl SimReport {
    fn of(ap: &Autopilot) -> Self {
        let v = ap.vehicle.v;
        SimReport {
            now: ap.now,
            mode: ap.mode,
            armed: ap.vehicle.armed,
            on_ground: ap.vehicle.on_the_ground(),
            flew: ap.flew,
            position: ap.vehicle.p,
            speed: (v.north * v.north + v.east * v.east + v.down * v.down).sqrt(),
            entries: ap.entries.clone(),
            timesync_answered: ap.timesync.answered,
            timesync_asked: (ap.timesync.requests, ap.timesync.answers),
        }
    }

    /// Whether the vehicle ended in a safe state: on the ground disarmed, or holding still in
    /// a mode of the autopilot's own (not the companion's).
    pub fn safe(&self) -> bool {
        (!self.armed && self.on_ground)
            || (self.mode != super::Mode::External && self.speed < 0.5 && self.armed)
    }
}

impl std::fmt::Display for SimReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let p = self.position;
        write!(
            f,
            "sim: at {:.1} s the vehicle is {} in {:?}, at north {:.2} east {:.2} down {:.2} m, speed {:.2} m/s; flew: {}",
            self.now,
            match (self.armed, self.on_ground) {
                (false, true) => "on the ground, disarmed",
                (false, false) => "disarmed in the air",
                (true, true) => "on the ground, armed",
                (true, false) => "airborne",
            },
            self.mode,
            p.north,
            p.east,
            p.down,
            self.speed,
            if self.flew { "yes" } else { "no" }
        )?;
        for e in &self.entries {
            write!(
                f,
                "\nsim: companion mode entered at {:.2} s after {:.2} s of setpoints ({})",
                e.at,
                e.streamed,
                if e.armed { "armed" } else { "disarmed" }
            )?;
        }
        write!(
            f,
            "\nsim: TIMESYNC: {} requests answered; {} of its own {} answered",
            self.timesync_answered, self.timesync_asked.1, self.timesync_asked.0
        )
    }
}

/// Runs the sim until `shutdown` completes, then reports the vehicle's state.
///
/// # Errors
/// The socket cannot be bound, or bad settings.
pub async fn run(
    s: SimSettings,
    shutdown: impl Future<Output = ()>,
) -> Result<SimReport, SimError> {
    Sim::bind(s)?.run(shutdown).await
}

/// A sim whose sockets are bound, so that its addresses are known before it runs and no
/// port is found free and let go for someone else to bind later.
#[derive(Debug)]
pub struct Sim {
    settings: SimSettings,
    udp: std::net::UdpSocket,
    tcp: Option<std::net::TcpListener>,
    /// Where telemetry goes until someone talks back; `None`: nowhere.
    peer: Option<SocketAddr>,
}

impl Sim {
    /// Checks the settings and binds `bind` (and `tcp_listen`, when given; port 0 takes any
    /// free port, which [`Sim::udp_addr`] and [`Sim::tcp_addr`] then tell). Telemetry goes
    /// to `udp_out` until someone talks back.
    ///
    /// # Errors
    /// Bad settings, or a socket cannot be bound.
    pub fn bind(settings: SimSettings) -> Result<Sim, SimError> {
        settings.validate()?;
        let socket = |bind: SocketAddr| move |source| SimError::Socket { bind, source };
        let udp = std::net::UdpSocket::bind(settings.bind).map_err(socket(settings.bind))?;
        udp.set_nonblocking(true).map_err(socket(settings.bind))?;
        let tcp = match settings.tcp_listen {
            Some(addr) => {
                let l = std::net::TcpListener::bind(addr).map_err(socket(addr))?;
                l.set_nonblocking(true).map_err(socket(addr))?;
                Some(l)
            }
            None => None,
        };
        Ok(Sim {
            peer: Some(settings.udp_out),
            settings,
            udp,
            tcp,
        })
    }

    /// A sim for a companion on the same machine: it binds any free port of 127.0.0.1 and
    /// sends nothing until the companion talks to it, so the companion connects to the sim
    /// (`udpout:` to [`Sim::udp_addr`]) and no port changes hands. `bind` and `udp_out` of
    /// the settings are not used.
    ///
    /// # Errors
    /// Bad settings, or no free UDP port on loopback.
    pub fn on_loopback(mut settings: SimSettings) -> Result<Sim, SimError> {
        settings.bind = SocketAddr::from(([127, 0, 0, 1], 0));
        let mut sim = Sim::bind(settings)?;
        sim.peer = None;
        Ok(sim)
    }

    /// The sim's UDP address (the port bound, when the settings asked for any).
    ///
    /// # Errors
    /// The system cannot say.
    pub fn udp_addr(&self) -> std::io::Result<SocketAddr> {
        self.udp.local_addr()
    }

    /// The address it serves TCP on, when it does.
    ///
    /// # Errors
    /// The system cannot say.
    pub fn tcp_addr(&self) -> std::io::Result<Option<SocketAddr>> {
        self.tcp.as_ref().map(|l| l.local_addr()).transpose()
    }

    /// Its settings.
    pub fn settings(&self) -> &SimSettings {
        &self.settings
    }

    /// Runs the sim until `shutdown` completes, then reports the vehicle's state.
    ///
    /// # Errors
    /// The sockets cannot be handed to the runtime.
    pub async fn run(self, shutdown: impl Future<Output = ()>) -> Result<SimReport, SimError> {
        let Sim {
            settings: s,
            udp,
            tcp,
            peer,
        } = self;
        let socket = |bind: SocketAddr| move |source| SimError::Socket { bind, source };
        let sock = UdpSocket::from_std(udp).map_err(socket(s.bind))?;
        let tcp = match (tcp, s.tcp_listen) {
            (Some(l), Some(addr)) => Some(TcpListener::from_std(l).map_err(socket(addr))?),
            _ => None,
        };
        serve(s, sock, tcp, peer, shutdown).await
    }
}

/// The sim's loop over its bound sockets.
async fn serve(
    s: SimSettings,
    sock: UdpSocket,
    tcp: Option<TcpListener>,
    mut peer: Option<SocketAddr>,
    shutdown: impl Future<Output = ()>,
) -> Result<SimReport, SimError> {
    let mut client: Option<Client> = None;
    let mut codec = Codec::new(s.autopilot.system_id, 1, s.signing_key);
    let mut ap = Autopilot::new(s.autopilot.clone());
    let mut link = LinkFaults::new(&s.autopilot.scenario);
    let wall = Duration::from_millis(10);
    let per_tick = wall.as_secs_f64() * s.speed;
    let steps = ((per_tick / s.physics_dt).round() as usize).max(1);
    let dt = per_tick / steps as f64;
    let mut tick = interval(wall);
    // The sim's own clock: a late tick is not made up.
    tick.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut heard: Option<Heard> = None;
    let mut kept_alive = std::time::Instant::now();
    let mut buf = vec![0u8; 2048];
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => return Ok(SimReport::of(&ap)),
            got = sock.recv_from(&mut buf) => {
                // A receive error (for example ICMP port unreachable from a closed peer)
                // does not stop the vehicle.
                let Ok((n, from)) = got else { continue };
                if link.pass(ap.now) {
                    peer = Some(from);
                    for m in codec.decode(&buf[..n]) {
                        arrive(&mut link, &mut heard, m.map(|(h, msg, _)| (h, msg)), ap.now);
                    }
                }
            }
            accepted = accept(&tcp) => {
                if let Ok((stream, _)) = accepted {
                    let _ = stream.set_nodelay(true);
                    let (read, write) = stream.into_split();
                    client = Some((write, read_stream(read, s.signing_key)));
                }
            }
            got = next(&mut client) => {
                match got {
                    Some(m) => {
                        if link.pass(ap.now) {
                            arrive(&mut link, &mut heard, m.map(|(h, msg, _)| (h, msg)), ap.now);
                        }
                    }
                    None => client = None,
                }
            }
            _ = tick.tick() => {
                // Only the companion's own mode waits for it: once the autopilot flies on
                // its own (land, hold, return), the companion may stop streaming.
                let streamed = ap.vehicle.armed && ap.mode == super::Mode::External;
                let waits = holds(s.lockstep && streamed, heard, ap.now, std::time::Instant::now());
                if waits || s.planning.now() {
                    // Waiting, the link stays alive: a heartbeat every so often of wall time
                    // (the companion would take a silent autopilot for a lost link).
                    if kept_alive.elapsed() >= KEEP_ALIVE && link.pass(ap.now) {
                        kept_alive = std::time::Instant::now();
                        if let Some(hb) = ap.message(crate::link::ids::HEARTBEAT) {
                            send(&sock, peer, &mut client, &codec.encode(&hb)).await;
                        }
                    }
                    continue;
                }
                for _ in 0..steps {
                    while link.inbound.front().is_some_and(|(t, _)| *t <= ap.now) {
                        match link.inbound.pop_front().expect("checked non-empty").1 {
                            Ok((h, msg)) => {
                                let from = (u8::try_from(h.system_id).unwrap_or(0), h.component_id);
                                ap.handle_from(from, &msg);
                            }
                            Err(e) => ap.reject(&e.to_string()),
                        }
                    }
                    let sent = ap.step(dt);
                    // A blackout given in mission time is placed once the mission starts.
                    link.blackout = ap.config.scenario.blackout;
                    for msg in sent {
                        let frame = codec.encode(&msg);
                        if link.pass(ap.now) {
                            link.outbound.push_back((ap.now + link.latency, frame));
                        }
                    }
                    while link.outbound.front().is_some_and(|(t, _)| *t <= ap.now) {
                        let (_, frame) = link.outbound.pop_front().expect("checked non-empty");
                        send(&sock, peer, &mut client, &frame).await;
                    }
                }
            }
        }
    }
}

/// A message from the companion that passed the link: lockstep hears it now, the autopilot
/// after the link's latency.
fn arrive(link: &mut LinkFaults, heard: &mut Option<Heard>, m: Arriving, now: f64) {
    lockstep_hears(heard, &m, now);
    link.inbound.push_back((now + link.latency, m));
}

/// Sends a frame to the UDP peer and the TCP client, best effort like a radio link; a client
/// that cannot be written to is dropped.
async fn send(
    sock: &UdpSocket,
    peer: Option<SocketAddr>,
    client: &mut Option<Client>,
    frame: &[u8],
) {
    if let Some(to) = peer {
        let _ = sock.send_to(frame, to).await;
    }
    if let Some((w, _)) = client.as_mut() {
        if w.write_all(frame).await.is_err() {
            *client = None;
        }
    }
}

/// A TCP client: where to write, and what it sent.
type Client = (
    OwnedWriteHalf,
    mpsc::Receiver<Result<Received, DecodeError>>,
);

/// The next TCP client, or never when not serving TCP.
async fn accept(l: &Option<TcpListener>) -> std::io::Result<(tokio::net::TcpStream, SocketAddr)> {
    match l {
        Some(l) => l.accept().await,
        None => std::future::pending().await,
    }
}

/// The next message from the TCP client (`None` when it left), or never without one.
async fn next(c: &mut Option<Client>) -> Option<Result<Received, DecodeError>> {
    match c {
        Some((_, rx)) => rx.recv().await,
        None => std::future::pending().await,
    }
}

/// A frame received: its sender and message, or why it was rejected.
type Arriving = Result<(Header, Message), DecodeError>;

/// The link's faults: frames lost at random, held back by the latency, or all dropped
/// during a blackout (sim time).
struct LinkFaults {
    loss: f64,
    blackout: Option<[f64; 2]>,
    /// Each way, sim seconds.
    latency: f64,
    rng: rand::rngs::StdRng,
    /// Frames received, each with its sender, and when they reach the autopilot.
    inbound: VecDeque<(f64, Arriving)>,
    outbound: VecDeque<(f64, Vec<u8>)>,
}

impl LinkFaults {
    fn new(s: &Scenario) -> Self {
        LinkFaults {
            loss: s.loss,
            blackout: s.blackout,
            latency: s.latency,
            rng: rand::SeedableRng::seed_from_u64(s.seed.wrapping_add(1)),
            inbound: VecDeque::new(),
            outbound: VecDeque::new(),
        }
    }

    /// Whether a frame gets through at sim time `t`.
    fn pass(&mut self, t: f64) -> bool {
        use rand::RngExt;
        if self.blackout.is_some_and(|[a, b]| t >= a && t < b) {
            return false;
        }
        self.loss <= 0.0 || self.rng.random::<f64>() >= self.loss
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lockstep_waits_for_a_late_setpoint_but_not_for_a_companion_that_stopped() {
        let w = std::time::Instant::now();
        let heard = Some(Heard { sim: 10.0, wall: w });
        // Within the lead: runs.
        assert!(!holds(true, heard, 10.0 + LOCKSTEP_LEAD, w));
        // Past it, the setpoint fresh in wall time: waits.
        assert!(holds(true, heard, 10.2, w + Duration::from_millis(50)));
        // Silent for the wait: the companion stopped, the sim runs on.
        assert!(!holds(true, heard, 10.2, w + LOCKSTEP_WAIT));
        // Free-running, or no setpoint ever: never waits.
        assert!(!holds(false, heard, 10.2, w));
        assert!(!holds(true, None, 10.2, w));
    }

    #[test]
    fn the_link_loses_what_the_scenario_says() {
        let s = Scenario {
            loss: 0.3,
            blackout: Some([5.0, 6.0]),
            ..Scenario::default()
        };
        let mut l = LinkFaults::new(&s);
        let passed = (0..10_000).filter(|_| l.pass(1.0)).count();
        assert!(
            (6_700..7_300).contains(&passed),
            "{passed} of 10000 passed at 30% loss"
        );
        assert!((0..100).all(|_| !l.pass(5.5)), "nothing passes a blackout");
        // Seeded: the same scenario loses the same frames.
        let (mut a, mut b) = (LinkFaults::new(&s), LinkFaults::new(&s));
        assert!((0..1000).all(|_| a.pass(1.0) == b.pass(1.0)));
    }

    /// The sim in-process on loopback with a 0.5 s one-way latency: a request's answer comes
    /// back at least a second of sim time later.
    #[test]
    fn latency_delays_both_ways() {
        use crate::link::dialect as d;
        let me = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        me.set_read_timeout(Some(std::time::Duration::from_millis(100)))
            .unwrap();
        let mut ap = AutopilotConfig::new(crate::sim::Personality::Px4);
        ap.scenario.latency = 0.5;
        let mut s = SimSettings::new(ap);
        s.udp_out = me.local_addr().unwrap();
        s.bind = "127.0.0.1:0".parse().unwrap();
        s.speed = 10.0;
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let sim = std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .unwrap();
            rt.block_on(run(s, async {
                let _ = stopped.await;
            }))
        });
        let mut codec = Codec::new(255, 190, None);
        let mut buf = [0u8; 2048];
        let (mut sent_at, mut answered_at, mut now_ms) = (None, None, 0u32);
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
        while answered_at.is_none() && std::time::Instant::now() < deadline {
            let Ok((n, from)) = me.recv_from(&mut buf) else {
                continue;
            };
            for m in codec.decode(&buf[..n]).into_iter().flatten() {
                match m.1 {
                    Message::ATTITUDE(a) => now_ms = a.time_boot_ms,
                    Message::COMMAND_ACK(_) => answered_at = Some(now_ms),
                    _ => {}
                }
            }
            if sent_at.is_none() && now_ms > 3000 {
                let req = Message::COMMAND_LONG(d::COMMAND_LONG_DATA {
                    command: d::MavCmd::MAV_CMD_REQUEST_MESSAGE,
                    param1: 148.0,
                    ..Default::default()
                });
                me.send_to(&codec.encode(&req), from).unwrap();
                sent_at = Some(now_ms);
            }
        }
        let _ = stop.send(());
        sim.join().unwrap().unwrap();
        let (a, b) = (sent_at.unwrap(), answered_at.expect("an answer"));
        // The telemetry that dates the answer is itself 0.5 s late: the delay seen is the
        // round trip, about 1 s.
        assert!(
            b >= a + 900,
            "sent at {a} ms, answered at {b} ms of sim time"
        );
    }

    /// On loopback the sim binds its own port, is silent until the companion talks, and
    /// then answers it there.
    #[tokio::test]
    async fn on_loopback_the_companion_connects_to_the_port_the_sim_bound() {
        let mut s = SimSettings::new(AutopilotConfig::new(crate::sim::Personality::Px4));
        s.speed = 10.0;
        let sim = Sim::on_loopback(s).unwrap();
        let at = sim.udp_addr().unwrap();
        assert!(at.ip().is_loopback() && at.port() != 0, "{at}");
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let vehicle = tokio::spawn(sim.run(async {
            let _ = stopped.await;
        }));
        let me = UdpSocket::bind("127.0.0.1:0").await.unwrap();
        let mut buf = [0u8; 2048];
        let quiet = tokio::time::timeout(Duration::from_millis(300), me.recv_from(&mut buf));
        assert!(quiet.await.is_err(), "nothing before the companion talks");
        let mut codec = Codec::new(255, 190, None);
        let hb = crate::link::dialect::MavMessage::HEARTBEAT(Default::default());
        me.send_to(&codec.encode(&hb), at).await.unwrap();
        let (n, from) = tokio::time::timeout(Duration::from_secs(5), me.recv_from(&mut buf))
            .await
            .expect("an answer")
            .unwrap();
        assert_eq!(from, at);
        assert!(codec.decode(&buf[..n]).into_iter().any(|m| m.is_ok()));
        let _ = stop.send(());
        vehicle.await.unwrap().unwrap();
    }
}

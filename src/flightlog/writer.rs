//! The writer: one thread owns the MCAP file (and the live server's channels), takes records
//! from the queue, and flushes at most every `flush_interval`.

use super::records::{topics, FlownSample, Frame, MonitorMsg, PlanMsg};
use super::records::{OutcomeMsg, Setpoint, SiteUpdate, Telemetry};
use super::{now_ns, scene, Entry, LogSettings, Record, Recorder};
use crate::coord::Enu;
use crate::mission::Mission;
use crate::traj::PlanFile;
use base64::Engine;
use foxglove::messages::{
    log::Level, FrameTransforms, LocationFix, Log, PoseInFrame, SceneUpdate, Timestamp,
};
use foxglove::{
    Channel, Context, McapAttachment, McapCompression, McapWriteOptions, McapWriterHandle,
    PartialMetadata, WebSocketServerHandle,
};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicU64;
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError};
use std::sync::Arc;
use std::time::Instant;

/// Why a log cannot be started.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file exists already (a log is never overwritten).
    #[error("{path}: exists already; choose another --log path (logs are never overwritten)")]
    Exists {
        /// The file.
        path: PathBuf,
    },
    /// The file or its folder cannot be created or written.
    #[error("{path}: cannot write the flight log: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// Not enough free space.
    #[error("{path}: only {free_mib} MiB free on its disk, {need_mib} MiB needed for the flight log; free some space, log elsewhere (--log) or lower --log-min-free")]
    NoSpace {
        /// The file.
        path: PathBuf,
        /// Free space, MiB.
        free_mib: u64,
        /// Needed, MiB.
        need_mib: u64,
    },
    /// The MCAP writer refused.
    #[error("{path}: cannot start the flight log: {message}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The live server could not start.
    #[error("live view on {addr}: {message}")]
    Live {
        /// The address.
        addr: SocketAddr,
        /// Why.
        message: String,
    },
}

/// What the log records about the flight before it starts.
#[derive(Clone, Debug)]
pub struct LogHeader {
    /// The mission.
    pub mission: Mission,
    /// The mission file's bytes (attached as they are).
    pub mission_bytes: Vec<u8>,
    /// The mission file's name.
    pub mission_file: String,
    /// Further metadata (`handover` record): connection, settings.
    pub metadata: BTreeMap<String, String>,
    /// A fleet's log (docs/logs.md, "A fleet's log"): each vehicle's name, with its metadata
    /// (the `handover/NAME` record) and its part of the mission; its topics are those of a
    /// vehicle's log under `/NAME`, its plans attached as `NAME/plan-K.json`. Empty: the log
    /// of one vehicle.
    pub vehicles: Vec<(String, BTreeMap<String, String>, Mission)>,
}

/// A log being written. [`FlightLog::finish`] closes it.
pub struct FlightLog {
    path: PathBuf,
    recorder: Recorder,
    thread: Option<std::thread::JoinHandle<WriterStats>>,
    live: Option<Live>,
}

/// The live view: Foxglove's server, and the front that takes both subprotocol names.
struct Live {
    server: WebSocketServerHandle,
    task: tokio::task::JoinHandle<()>,
    port: u16,
}

/// How the log went.
#[derive(Clone, Debug, Default)]
pub struct WriterStats {
    /// Messages written.
    pub messages: u64,
    /// The first write error, after which nothing more was written.
    pub error: Option<String>,
}

impl FlightLog {
    /// Creates the log: checks the folder and free space, writes the header, the mission as
    /// an attachment and the metadata, flushes, and starts the writer (and the live server).
    ///
    /// # Errors
    /// The file exists, cannot be written, the disk is nearly full, or the live address
    /// cannot be bound.
    pub async fn create(s: &LogSettings, h: &LogHeader) -> Result<Self, LogError> {
        let mut path = s.path.clone();
        let io = |source| LogError::Io {
            path: s.path.clone(),
            source,
        };
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&dir).map_err(io)?;
        let free = fs4::available_space(&dir).map_err(io)?;
        if free < s.min_free {
            return Err(LogError::NoSpace {
                path,
                free_mib: free >> 20,
                need_mib: s.min_free >> 20,
            });
        }
        // Created only if absent (atomically): a log is never overwritten; two flights
        // starting in the same second get numbered names.
        let mut n = 1;
        let file = loop {
            match File::create_new(&path) {
                Ok(f) => break f,
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && s.numbered => {
                    n += 1;
                    path = super::numbered(&s.path, n);
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    return Err(LogError::Exists { path });
                }
                Err(e) => return Err(io(e)),
            }
        };
        let ctx = Context::new();
        let options = McapWriteOptions::default()
            .compression(Some(McapCompression::Zstd))
            .chunk_size(Some(1 << 20));
        let mcap = foxglove::McapWriter::with_options(options)
            .context(&ctx)
            .create(BufWriter::new(file))
            .map_err(|e| LogError::Mcap {
                path: path.clone(),
                message: e.to_string(),
            })?;
        let mcap_err = |e: foxglove::FoxgloveError| LogError::Mcap {
            path: path.clone(),
            message: e.to_string(),
        };
        let now = now_ns();
        mcap.attach(&McapAttachment {
            log_time: now,
            create_time: now,
            name: h.mission_file.clone(),
            media_type: "application/toml".into(),
            data: Cow::Borrowed(&h.mission_bytes),
        })
        .map_err(mcap_err)?;
        let mut meta = h.metadata.clone();
        meta.insert(
            "companion".into(),
            format!("handover {}", env!("CARGO_PKG_VERSION")),
        );
        meta.insert("mission".into(), h.mission.name.clone());
        meta.insert("mission_file".into(), h.mission_file.clone());
        meta.insert(
            "mission_hash".into(),
            crate::traj::mission_hash(&h.mission_bytes),
        );
        if !h.vehicles.is_empty() {
            let names: Vec<&str> = h.vehicles.iter().map(|v| v.0.as_str()).collect();
            meta.insert("fleet_vehicles".into(), names.join(","));
        }
        mcap.write_metadata("handover", meta).map_err(mcap_err)?;
        for (name, m, _) in &h.vehicles {
            mcap.write_metadata(&format!("handover/{name}"), m.clone())
                .map_err(mcap_err)?;
        }
        let parts: Vec<Part> = if h.vehicles.is_empty() {
            vec![Part::new(&ctx, "", h.mission.clone())]
        } else {
            h.vehicles
                .iter()
                .map(|(name, _, m)| Part::new(&ctx, name, m.clone()))
                .collect()
        };
        // Proves the disk takes writes before anything flies.
        mcap.flush().map_err(mcap_err)?;
        let live = match s.live {
            None => None,
            Some(addr) => {
                let live_err = |message: String| LogError::Live { addr, message };
                let front = tokio::net::TcpListener::bind(addr)
                    .await
                    .map_err(|e| live_err(e.to_string()))?;
                let port = front
                    .local_addr()
                    .map_err(|e| live_err(e.to_string()))?
                    .port();
                let server = foxglove::WebSocketServer::new()
                    .name("handover")
                    .context(&ctx)
                    .bind("127.0.0.1", 0)
                    .start()
                    .await
                    .map_err(|e| live_err(e.to_string()))?;
                let backend = SocketAddr::from(([127, 0, 0, 1], server.port()));
                let task = tokio::spawn(super::live::front(front, backend));
                Some(Live { server, task, port })
            }
        };
        let (tx, rx) = sync_channel(s.queue.max(16));
        let mut w = Writer {
            _ctx: ctx,
            mcap: Some(mcap),
            parts,
            mission_bytes: h.mission_bytes.clone(),
            live: live.is_some(),
            stats: WriterStats::default(),
            inject_panic: s.inject_panic,
        };
        w.sites(now);
        let interval = s.flush_interval;
        let thread = std::thread::Builder::new()
            .name("flightlog".into())
            .spawn(move || w.run(rx, interval))
            .map_err(io)?;
        Ok(FlightLog {
            path,
            recorder: Recorder {
                tx: Some(tx),
                dropped: Arc::new(AtomicU64::new(0)),
                vehicle: 0,
            },
            thread: Some(thread),
            live,
        })
    }

    /// The flight's handle.
    pub fn recorder(&self) -> Recorder {
        self.recorder.clone()
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The live server's port, when serving.
    pub fn live_port(&self) -> Option<u16> {
        self.live.as_ref().map(|l| l.port)
    }

    /// Writes what is queued, closes the file (with its summary and index) and stops the
    /// live server.
    pub async fn finish(mut self) -> LogStats {
        if let Some(tx) = &self.recorder.tx {
            let _ = tx.send(Entry::Close);
        }
        let thread = self.thread.take();
        let joined = tokio::task::spawn_blocking(move || thread.map(|t| t.join())).await;
        let stopped = |why: String| WriterStats {
            error: Some(format!(
                "the log writer stopped ({why}); the file is readable up to its last flush"
            )),
            ..WriterStats::default()
        };
        let stats = match joined {
            Ok(Some(Ok(stats))) => stats,
            Ok(Some(Err(p))) => stopped(format!(
                "it panicked: {}",
                crate::text::panic_message(p.as_ref())
            )),
            Ok(None) | Err(_) => stopped("it could not be joined".into()),
        };
        if let Some(l) = self.live.take() {
            l.task.abort();
            l.server.stop().wait().await;
        }
        LogStats {
            path: self.path.clone(),
            bytes: std::fs::metadata(&self.path).map_or(0, |m| m.len()),
            messages: stats.messages,
            dropped: self.recorder.dropped(),
            error: stats.error,
        }
    }
}

/// The log, once closed.
#[derive(Clone, Debug)]
pub struct LogStats {
    /// The file.
    pub path: PathBuf,
    /// Its size.
    pub bytes: u64,
    /// Messages written.
    pub messages: u64,
    /// Records dropped because the queue was full.
    pub dropped: u64,
    /// The first write error, after which nothing more was written.
    pub error: Option<String>,
}

impl std::fmt::Display for LogStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "log: {} ({} messages, {:.1} MiB",
            self.path.display(),
            self.messages,
            self.bytes as f64 / (1u64 << 20) as f64
        )?;
        if self.dropped > 0 {
            let why = if self.error.is_some() {
                "not written after the failure below"
            } else {
                "the writer fell behind"
            };
            write!(f, ", {} records dropped: {why}", self.dropped)?;
        }
        write!(f, ")")?;
        if let Some(e) = &self.error {
            write!(f, "; writing failed: {e} (the log ends there)")?;
        }
        Ok(())
    }
}

/// The channels, one per topic.
struct Channels {
    frames_in: Channel<Frame>,
    frames_out: Channel<Frame>,
    pose: Channel<PoseInFrame>,
    location: Channel<LocationFix>,
    tf: Channel<FrameTransforms>,
    telemetry: Channel<Telemetry>,
    flown: Channel<FlownSample>,
    setpoints: Channel<Setpoint>,
    plans: Channel<PlanMsg>,
    monitor: Channel<MonitorMsg>,
    updates: Channel<SiteUpdate>,
    events: Channel<Log>,
    scene_site: Channel<SceneUpdate>,
    scene_paths: Channel<SceneUpdate>,
    outcome: Channel<OutcomeMsg>,
}

impl Channels {
    /// The channels of a vehicle's log, each topic under `prefix` (`/NAME`, or none).
    fn new(ctx: &Arc<Context>, prefix: &str) -> Self {
        use topics as t;
        let topic = |name: &str| format!("{prefix}{name}");
        Channels {
            frames_in: ctx.channel_builder(topic(t::MAVLINK_IN)).build(),
            frames_out: ctx.channel_builder(topic(t::MAVLINK_OUT)).build(),
            pose: ctx.channel_builder(topic(t::POSE)).build(),
            location: ctx.channel_builder(topic(t::LOCATION)).build(),
            tf: ctx.channel_builder(topic(t::TF)).build(),
            telemetry: ctx.channel_builder(topic(t::TELEMETRY)).build(),
            flown: ctx.channel_builder(topic(t::FLOWN)).build(),
            setpoints: ctx.channel_builder(topic(t::SETPOINTS)).build(),
            plans: ctx.channel_builder(topic(t::PLANS)).build(),
            monitor: ctx.channel_builder(topic(t::MONITOR)).build(),
            updates: ctx.channel_builder(topic(t::UPDATES)).build(),
            events: ctx.channel_builder(topic(t::EVENTS)).build(),
            scene_site: ctx.channel_builder(topic(t::SCENE_SITE)).build(),
            scene_paths: ctx.channel_builder(topic(t::SCENE_PATHS)).build(),
            outcome: ctx.channel_builder(topic(t::OUTCOME)).build(),
        }
    }
}

/// One vehicle's part of the log: its channels, its site and its paths for the scene.
struct Part {
    /// `NAME` of a fleet's vehicle, or empty.
    name: String,
    ch: Channels,
    mission: Mission,
    /// The flown path so far (thinned), for the scene.
    flown: Vec<[f64; 3]>,
    /// The planned path being flown, for the scene.
    plan_path: Vec<[f64; 3]>,
    flown_changed: bool,
    plan_changed: bool,
}

impl Part {
    fn new(ctx: &Arc<Context>, name: &str, mission: Mission) -> Self {
        let prefix = if name.is_empty() {
            String::new()
        } else {
            format!("/{name}")
        };
        Part {
            name: name.to_string(),
            ch: Channels::new(ctx, &prefix),
            mission,
            flown: Vec::new(),
            plan_path: Vec::new(),
            flown_changed: false,
            plan_changed: false,
        }
    }

    /// The body frame's name in the scene: `base_link`, `NAME/base_link` in a fleet's.
    fn body_frame(&self) -> String {
        if self.name.is_empty() {
            topics::BODY_FRAME_ID.to_string()
        } else {
            format!("{}/{}", self.name, topics::BODY_FRAME_ID)
        }
    }
}

struct Writer {
    /// Channels and sinks stay connected only while their context lives.
    _ctx: Arc<Context>,
    mcap: Option<McapWriterHandle<BufWriter<File>>>,
    /// Each vehicle's part (one for the log of one vehicle).
    parts: Vec<Part>,
    mission_bytes: Vec<u8>,
    live: bool,
    stats: WriterStats,
    inject_panic: Option<f64>,
}

/// Logs `msg` on `ch` at `ns`, counted.
fn put<T: foxglove::Encode>(stats: &mut WriterStats, ch: &Channel<T>, msg: &T, ns: u64) {
    ch.log_with_meta(msg, at(ns));
    stats.messages += 1;
}

fn stamp(ns: u64) -> Timestamp {
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

fn at(ns: u64) -> PartialMetadata {
    PartialMetadata { log_time: Some(ns) }
}

impl Writer {
    fn run(mut self, rx: Receiver<Entry>, interval: std::time::Duration) -> WriterStats {
        let mut next = Instant::now() + interval;
        let mut last_site = Instant::now();
        loop {
            let wait = next.saturating_duration_since(Instant::now());
            match rx.recv_timeout(wait) {
                Ok(Entry::Record(ns, v, r)) => self.take(ns, v, r),
                Ok(Entry::Close) | Err(RecvTimeoutError::Disconnected) => break,
                Err(RecvTimeoutError::Timeout) => {}
            }
            if Instant::now() >= next {
                let ns = now_ns();
                // A viewer that connects late sees the site and the paths within two seconds.
                if self.live && last_site.elapsed().as_secs_f64() >= 2.0 {
                    self.sites(ns);
                    for p in &mut self.parts {
                        p.flown_changed = true;
                        p.plan_changed = true;
                    }
                    last_site = Instant::now();
                }
                self.all_paths(ns);
                self.flush();
                next = Instant::now() + interval;
            }
        }
        // What is still queued (records sent before the close).
        while let Ok(Entry::Record(ns, v, r)) = rx.try_recv() {
            self.take(ns, v, r);
        }
        self.all_paths(now_ns());
        if let Some(m) = self.mcap.take() {
            if let Err(e) = m.close() {
                self.stats.error.get_or_insert(e.to_string());
            }
        }
        self.stats
    }

    fn flush(&mut self) {
        if let Some(m) = &self.mcap {
            if let Err(e) = m.flush() {
                // Nothing more is written: the file stays readable up to the last chunk.
                self.stats.error = Some(e.to_string());
                self.mcap = None;
            }
        }
    }

    /// Every part's site.
    fn sites(&mut self, ns: u64) {
        for v in 0..self.parts.len() {
            self.site(v, ns);
        }
    }

    fn site(&mut self, v: usize, ns: u64) {
        let p = &self.parts[v];
        let site = scene::site(&p.mission, stamp(ns));
        put(&mut self.stats, &p.ch.scene_site, &site, ns);
    }

    /// Every part's paths that changed.
    fn all_paths(&mut self, ns: u64) {
        for v in 0..self.parts.len() {
            self.paths(v, ns);
        }
    }

    /// The paths of part `v` that changed since they were last sent.
    fn paths(&mut self, v: usize, ns: u64) {
        let part = &mut self.parts[v];
        if part.flown_changed && !part.flown.is_empty() {
            let p = scene::path("flown", &part.flown, stamp(ns));
            put(&mut self.stats, &part.ch.scene_paths, &p, ns);
        }
        if part.plan_changed && !part.plan_path.is_empty() {
            let p = scene::path("plan", &part.plan_path, stamp(ns));
            put(&mut self.stats, &part.ch.scene_paths, &p, ns);
        }
        part.flown_changed = false;
        part.plan_changed = false;
    }

    fn take(&mut self, ns: u64, v: usize, r: Record) {
        if self.mcap.is_none() && !self.live {
            return;
        }
        // A record of no vehicle of this log is the first one's (a bug, never a lost record).
        let v = if v < self.parts.len() { v } else { 0 };
        let st = &mut self.stats;
        let part = &mut self.parts[v];
        match r {
            Record::Frame { out, name, bytes } => {
                let ch = if out {
                    &part.ch.frames_out
                } else {
                    &part.ch.frames_in
                };
                put(st, ch, &frame(name, &bytes), ns);
            }
            Record::Telemetry(t) => {
                if let Some(p) = t.position {
                    let [roll, pitch, yaw] = t.attitude.unwrap_or_default();
                    let q = crate::coord::attitude_ned_to_enu(roll, pitch, yaw);
                    put(st, &part.ch.pose, &scene::vehicle(p, q, stamp(ns)), ns);
                    let tf = scene::body_transform(p, q, &part.body_frame(), stamp(ns));
                    put(st, &part.ch.tf, &tf, ns);
                }
                // On Earth: the autopilot's own account, else the mission's geodetic origin.
                let geodetic = t.geodetic.or_else(|| {
                    let (o, p) = part.mission.origin.zip(t.position)?;
                    let g = o.moved(Enu::new(p[0], p[1], p[2]).to_ned());
                    Some([g.lat, g.lon, g.alt])
                });
                if let Some(g) = geodetic {
                    let [n, e, d] = t.ned_velocity;
                    let heading = t.attitude.map(|a| a[2]);
                    let body = part.body_frame();
                    let fix = scene::location(g, heading, [e, n, -d], &body, stamp(ns));
                    put(st, &part.ch.location, &fix, ns);
                }
                put(st, &part.ch.telemetry, &t, ns);
            }
            Record::Flown(f) => {
                if self.inject_panic.is_some_and(|t| f.t >= t) {
                    panic!("injected panic in the Log at mission time {:.2} s", f.t);
                }
                let far = part.flown.last().is_none_or(|l| {
                    let d: f64 = (0..3).map(|i| (l[i] - f.p[i]).powi(2)).sum();
                    d > 0.02 * 0.02
                });
                if far {
                    part.flown.push(f.p);
                    part.flown_changed = true;
                }
                put(st, &part.ch.flown, &f, ns);
            }
            Record::Setpoint(s) => put(st, &part.ch.setpoints, &s, ns),
            Record::Plan {
                version,
                reason,
                plan,
                settings,
                mission,
                path,
            } => {
                let file = PlanFile::new(&mission, &self.mission_bytes, &plan, settings);
                let name = if part.name.is_empty() {
                    format!("plan-{version}.json")
                } else {
                    format!("{}/plan-{version}.json", part.name)
                };
                let json = serde_json::to_vec_pretty(&file).expect("plan files serialize");
                if let Some(m) = &self.mcap {
                    if let Err(e) = m.attach(&McapAttachment {
                        log_time: ns,
                        create_time: ns,
                        name: name.clone(),
                        media_type: "application/json".into(),
                        data: Cow::Owned(json),
                    }) {
                        st.error.get_or_insert(e.to_string());
                    }
                }
                let msg = PlanMsg {
                    version,
                    reason,
                    t0: file.trajectory.t0,
                    rho: file.rho,
                    rho_exact: file.rho_exact,
                    energy: file.energy,
                    attachment: name,
                    tasks: file.sequence.clone(),
                };
                put(st, &part.ch.plans, &msg, ns);
                part.plan_path = path;
                part.plan_changed = true;
                self.paths(v, ns);
            }
            Record::Monitor(m) => put(st, &part.ch.monitor, &m, ns),
            Record::Update(u, m) => {
                put(st, &part.ch.updates, &u, ns);
                part.mission = *m;
                self.site(v, ns);
            }
            Record::Event { warning, text } => {
                let level = if warning { Level::Warning } else { Level::Info };
                let log = Log {
                    timestamp: Some(stamp(ns)),
                    level: level as i32,
                    message: text,
                    name: "handover".into(),
                    file: String::new(),
                    line: 0,
                };
                put(st, &part.ch.events, &log, ns);
            }
            Record::Outcome(o) => put(st, &part.ch.outcome, &*o, ns),
            Record::Metadata(name, entries) => {
                // A fleet's vehicle's own record: NAME after it (`vehicle/uav2`), which
                // reading that vehicle's part puts over the fleet's.
                let name = if part.name.is_empty() {
                    name
                } else {
                    format!("{name}/{}", part.name)
                };
                if let Some(m) = &self.mcap {
                    if let Err(e) = m.write_metadata(&name, entries) {
                        st.error.get_or_insert(e.to_string());
                    }
                }
            }
        }
    }
}

/// The JSON record of a frame (MAVLink 2 header: seq at 4, sysid 5, compid 6, msgid 7..10).
fn frame(name: &str, bytes: &[u8]) -> Frame {
    let b = |i: usize| bytes.get(i).copied().unwrap_or(0);
    Frame {
        name: name.to_string(),
        msgid: u32::from(b(7)) | u32::from(b(8)) << 8 | u32::from(b(9)) << 16,
        sysid: b(5),
        compid: b(6),
        seq: b(4),
        frame: base64::engine::general_purpose::STANDARD.encode(bytes),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> LogHeader {
        let text = std::fs::read_to_string("missions/mockup.toml").unwrap();
        LogHeader {
            mission: crate::mission::parse(&text, "mockup.toml").unwrap(),
            mission_bytes: text.into_bytes(),
            mission_file: "mockup.toml".into(),
            metadata: BTreeMap::new(),
            vehicles: Vec::new(),
        }
    }

    #[tokio::test]
    async fn a_disk_without_room_is_refused_before_the_file_is_made() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.mcap");
        let s = LogSettings {
            min_free: u64::MAX,
            ..LogSettings::at(path.clone())
        };
        let e = FlightLog::create(&s, &header()).await.err().unwrap();
        assert!(matches!(e, LogError::NoSpace { .. }), "{e}");
        assert!(e.to_string().contains("MiB free"), "{e}");
        assert!(!path.exists());
    }

    #[tokio::test]
    async fn numbered_names_never_overwrite() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.mcap");
        std::fs::write(&path, "keep").unwrap();
        let s = LogSettings {
            numbered: true,
            ..LogSettings::at(path.clone())
        };
        let log = FlightLog::create(&s, &header()).await.unwrap();
        assert_eq!(log.path(), dir.path().join("a-2.mcap"));
        let stats = log.finish().await;
        assert!(stats.error.is_none(), "{stats}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "keep");
        let c = super::super::read(&dir.path().join("a-2.mcap")).unwrap();
        assert!(c.truncated.is_none());
        assert_eq!(
            c.attachment("mockup.toml").map(<[u8]>::len),
            Some(header().mission_bytes.len())
        );
    }

    #[tokio::test]
    async fn a_fleets_log_keeps_each_vehicles_records_under_its_name() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("fleet.mcap");
        let mut h = header();
        let own = |n: &str| {
            [("serves".to_string(), n.to_string())]
                .into_iter()
                .collect()
        };
        h.vehicles = vec![
            ("uav1".into(), own("ho1"), h.mission.clone()),
            ("uav2".into(), own("ho2"), h.mission.clone()),
        ];
        let log = FlightLog::create(&LogSettings::at(path.clone()), &h)
            .await
            .unwrap();
        for (v, n) in [(0, 3), (1, 5)] {
            let r = log.recorder().for_vehicle(v);
            for k in 0..n {
                r.record(Record::Flown(FlownSample {
                    t: k as f64 * 0.05,
                    p: [v as f64, 0.0, 1.0],
                    v: [0.0; 3],
                    error: 0.0,
                }));
            }
            // Each vehicle's autopilot, in a record of the same name for both.
            let system = [("system".to_string(), (v + 1).to_string())];
            r.record(Record::Metadata(
                "vehicle".into(),
                system.into_iter().collect(),
            ));
        }
        let stats = log.finish().await;
        assert!(stats.error.is_none(), "{stats}");
        let whole = super::super::read(&path).unwrap();
        assert_eq!(whole.fleet_vehicles(), ["uav1", "uav2"]);
        assert!(
            whole.flown.is_empty(),
            "no vehicle's samples are the log's own"
        );
        assert_eq!(whole.counts["/uav2/flown"], 5);
        for (name, n, x) in [("uav1", 3, 0.0), ("uav2", 5, 1.0)] {
            let c = super::super::read_vehicle(&path, name).unwrap();
            assert_eq!(c.flown.len(), n, "{name}");
            assert!(
                c.flown.iter().all(|f| f.p[0] == x),
                "{name}: another's samples"
            );
            assert_eq!(
                c.counts[topics::FLOWN],
                n as u64,
                "{name}: its own topics, unprefixed"
            );
            let serves = if name == "uav1" { "ho1" } else { "ho2" };
            assert_eq!(c.meta("handover", "serves"), Some(serves));
            let system = if name == "uav1" { "1" } else { "2" };
            assert_eq!(c.meta("vehicle", "system"), Some(system), "{name}'s own");
            let other = if name == "uav1" {
                "vehicle/uav2"
            } else {
                "vehicle/uav1"
            };
            assert!(!c.metadata.contains_key(other), "{name}: not the other's");
            assert_eq!(c.meta("handover", "mission_file"), Some("mockup.toml"));
            assert!(
                c.fleet_vehicles().is_empty(),
                "a vehicle's part reads as one vehicle's log"
            );
        }
    }
}

//! Flight logs: every `fly` and `demo` leaves an MCAP file that Foxglove (or Lichtblick) opens
//! with no set-up, that survives a crash, and from which every claim about the flight can be
//! recomputed (by [`crate::review`], for `handover inspect` and `handover plot`).
//!
//! The flight forwards [`Record`]s through a [`Recorder`] (a bounded queue, never blocking:
//! when the queue is full a record is dropped and counted). One writer thread owns the file:
//! it encodes each record once, on the channels of a `foxglove::Context` whose sinks are the
//! MCAP file (Foxglove's `McapWriter`, on the `mcap` crate) and, with `--live`, Foxglove's
//! WebSocket server, so the live view and the file carry the same channels. The writer ends the
//! current chunk and flushes at most every [`LogSettings::flush_interval`] (1 s): a crash loses
//! at most that much. The file is created, checked for space and written to (header,
//! attachments, metadata) before the flight starts, so an unwritable path or a full disk is
//! reported before take-off.
//!
//! Channels (see `docs/logs.md`): raw MAVLink frames both ways, decoded telemetry, the pose
//! (`foxglove.PoseInFrame`), the site and paths (`foxglove.SceneUpdate`), events
//! (`foxglove.Log`), setpoints, plans, the monitor and site updates (JSON with a JSON Schema
//! each, [`records`]). Attachments: the mission file and every plan as a plan file.

mod jitter;
mod layout;
mod live;
mod read;
pub mod records;
mod scene;
mod walk;
mod writer;

pub use jitter::Jitter;
pub use layout::foxglove_layout;
pub use read::{read, read_vehicle, Corruption, LogContents, LoggedFrame, ReadError, Truncation};
pub use writer::{FlightLog, LogError, LogHeader, LogStats};

use crate::mission::Mission;
use crate::traj::{Plan, SettingsRecord};
use records::{FlownSample, MonitorMsg, OutcomeMsg, Setpoint, SiteUpdate, Telemetry};
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::SyncSender;
use std::sync::Arc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// Where and how a flight is logged.
#[derive(Clone, Debug)]
pub struct LogSettings {
    /// The MCAP file. It must not exist yet (unless `numbered`).
    pub path: PathBuf,
    /// When the file exists, write `<stem>-2.mcap`, `-3`, ... instead (for default names).
    pub numbered: bool,
    /// Serve the channels live over the Foxglove WebSocket protocol on this address.
    pub live: Option<SocketAddr>,
    /// Longest time between flushes (data at risk in a crash). Default 1 s.
    pub flush_interval: Duration,
    /// Free space the disk must have before take-off, bytes. Default 64 MiB.
    pub min_free: u64,
    /// Records the queue holds before it drops (and counts) new ones. Default 16384.
    pub queue: usize,
    /// Make the writer panic at the first flown sample at or after this mission time (tests
    /// of the supervisor only). Default none.
    pub inject_panic: Option<f64>,
}

impl LogSettings {
    /// Defaults for a log at `path`.
    pub fn at(path: PathBuf) -> Self {
        LogSettings {
            path,
            numbered: false,
            live: None,
            flush_interval: Duration::from_secs(1),
            min_free: 64 << 20,
            queue: 16384,
            inject_panic: None,
        }
    }
}

/// What the flight hands the log.
#[derive(Clone, Debug)]
pub enum Record {
    /// A MAVLink frame: sent (`out`) or received, with its message name.
    Frame {
        /// Sent by the companion.
        out: bool,
        /// The message name.
        name: &'static str,
        /// The frame's bytes.
        bytes: Vec<u8>,
    },
    /// Telemetry at a local position message.
    Telemetry(Telemetry),
    /// A sample of the flown trajectory.
    Flown(FlownSample),
    /// A setpoint sent.
    Setpoint(Setpoint),
    /// A plan taken (the first, or a replan).
    Plan {
        /// Its version.
        version: u64,
        /// Why: `initial` or the trigger.
        reason: String,
        /// The plan.
        plan: Box<Plan>,
        /// How it was planned.
        settings: SettingsRecord,
        /// The site it was planned for.
        mission: Box<Mission>,
        /// The whole path being flown (the flown part and this plan), mission frame.
        path: Vec<[f64; 3]>,
    },
    /// The live monitor after a sample.
    Monitor(MonitorMsg),
    /// A site update applied, and the site after it.
    Update(SiteUpdate, Box<Mission>),
    /// An event for the user.
    Event {
        /// A warning rather than information.
        warning: bool,
        /// The text.
        text: String,
    },
    /// A metadata record (for example the vehicle, once known).
    Metadata(String, BTreeMap<String, String>),
    /// How the flight ended (once, at the end).
    Outcome(Box<OutcomeMsg>),
}

/// What the writer's queue carries.
// `Close` comes once per log: boxing every record to make it smaller would cost an allocation
// per record instead.
#[allow(clippy::large_enum_variant)]
enum Entry {
    /// A record of vehicle `.1` (0 for a log of one), stamped (ns since the Unix epoch).
    Record(u64, usize, Record),
    /// Close the log (after what is queued).
    Close,
}

/// The flight's handle on the log: cheap to clone, never blocks. A recorder of no log
/// ([`Recorder::off`]) takes records and drops them.
#[derive(Clone, Debug, Default)]
pub struct Recorder {
    tx: Option<SyncSender<Entry>>,
    dropped: Arc<AtomicU64>,
    /// Which vehicle of a fleet's log it records for (0 for a log of one).
    vehicle: usize,
}

/// Nanoseconds since the Unix epoch, now.
pub fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

impl Recorder {
    /// A recorder that records nothing.
    pub fn off() -> Self {
        Recorder::default()
    }

    /// Whether records go anywhere.
    pub fn is_on(&self) -> bool {
        self.tx.is_some()
    }

    /// Records `r`, stamped now. When the queue is full the record is dropped and counted:
    /// the flight never waits for the disk.
    pub fn record(&self, r: Record) {
        if let Some(tx) = &self.tx {
            if tx
                .try_send(Entry::Record(now_ns(), self.vehicle, r))
                .is_err()
            {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// This log's recorder for vehicle `v` of a fleet's log ([`LogHeader::vehicles`]): its
    /// records go to that vehicle's topics.
    pub fn for_vehicle(&self, v: usize) -> Recorder {
        Recorder {
            vehicle: v,
            ..self.clone()
        }
    }

    /// Records dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// `dir/YYYYMMDD-HHMMSS-<mission>.mcap` for now (UTC); see [`LogSettings::numbered`] for
/// two flights in the same second.
pub fn default_path(dir: &std::path::Path, mission: &str) -> PathBuf {
    let secs = now_ns() / 1_000_000_000;
    let (y, mo, d) = civil_from_days((secs / 86_400) as i64);
    let s = secs % 86_400;
    let name: String = mission
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let stem = format!(
        "{y:04}{mo:02}{d:02}-{:02}{:02}{:02}-{name}",
        s / 3600,
        s / 60 % 60,
        s % 60
    );
    dir.join(format!("{stem}.mcap"))
}

/// The `n`th name for `path` (`n` = 1: itself; then `<stem>-n.<ext>`).
fn numbered(path: &std::path::Path, n: u32) -> PathBuf {
    if n <= 1 {
        return path.to_path_buf();
    }
    let stem = path
        .file_stem()
        .map_or(String::new(), |s| s.to_string_lossy().into_owned());
    let ext = path
        .extension()
        .map_or(String::new(), |e| format!(".{}", e.to_string_lossy()));
    path.with_file_name(format!("{stem}-{n}{ext}"))
}

/// The proleptic Gregorian date of day `z` since 1970-01-01 (H. Hinnant's `civil_from_days`).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

/// Whether the file at `path` is a flight log (MCAP, by its magic) rather than, say, a plan
/// file: what `plot` reads decides how it reads it.
///
/// # Errors
/// The file cannot be opened or read.
pub fn is_log(path: &std::path::Path) -> std::io::Result<bool> {
    use std::io::Read;
    let mut head = [0u8; 8];
    let n = std::fs::File::open(path)?.read(&mut head)?;
    Ok(head[..n].starts_with(b"\x89MCAP"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn days_since_the_epoch_are_civil_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(59), (1970, 3, 1));
        // 2000-02-29 (a leap day of a century year divisible by 400) and 2026-12-12.
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
        assert_eq!(civil_from_days(20_799), (2026, 12, 12));
    }

    #[test]
    fn a_full_queue_drops_and_counts_rather_than_blocks() {
        let (tx, _rx) = std::sync::mpsc::sync_channel(1);
        let r = Recorder {
            tx: Some(tx),
            dropped: Arc::new(AtomicU64::new(0)),
            vehicle: 0,
        };
        let ev = || Record::Event {
            warning: false,
            text: "x".into(),
        };
        r.record(ev());
        r.record(ev());
        r.record(ev());
        assert_eq!(r.dropped(), 2);
        assert!(!Recorder::off().is_on());
    }
}

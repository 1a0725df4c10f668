//! Reading a flight log back, whole, cut short or damaged, and saying which.
//!
//! The file is walked record by record from its start, by MCAP's own framing (an opcode and a
//! length before each record): each chunk is decompressed and checked against its CRC and
//! the message indexes that follow it, each attachment against its CRC. Two ways a file can
//! fall short are told apart, and what can be read is read in both:
//!
//! - **truncated**: its end is missing. The writer stopped (a crash, `kill -9`, a full disk)
//!   or the copy was cut: the file ends between two records before its footer, or its last
//!   record runs past the end, or its last bytes are not a whole record and nothing whole
//!   follows them. Everything before is read.
//! - **corrupted at byte N**: the record at byte N does not read (a chunk that fails its CRC
//!   or does not decompress, a record that does not parse, a message index that does not match
//!   its chunk, an attachment that fails its CRC) and whole records follow it. Reading goes on
//!   at the next record that checks (found by scanning: a chunk or an attachment whose CRC
//!   matches, or the footer at the end of the file); the bytes between are lost.
//!
//! A closed file's data and summary section CRCs are checked as well, which finds damage in
//! records without a CRC of their own (metadata, schemas and channels outside chunks, the
//! index at the end).

use super::records::{
    topics, FlownSample, MonitorMsg, OutcomeMsg, PlanMsg, Setpoint, SiteUpdate, Telemetry,
};
use super::walk::{all_channels, indexed, section_crcs, NotWhole, Step, Unindexed, Walk};
use foxglove::messages::Log;
use foxglove::Decode;
use mcap::records::{op, Record};
use mcap::McapError;
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// Why a log cannot be read at all.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file cannot be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// Not an MCAP file, or not one of ours.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// A raw frame as logged.
#[derive(Clone, Debug)]
pub struct LoggedFrame {
    /// Log time, ns since the Unix epoch.
    pub ns: u64,
    /// Sent by the companion.
    pub out: bool,
    /// Message name.
    pub name: String,
    /// The frame's bytes.
    pub bytes: Vec<u8>,
}

/// Where a file that was not closed ends.
#[derive(Clone, Debug, PartialEq)]
pub struct Truncation {
    /// The file's size, bytes.
    pub size: u64,
    /// The first byte not read: where the incomplete record starts, or the file's size when
    /// it ends between two records.
    pub at: u64,
    /// Whether all of the data was read (only the index after it, or the file's last bytes,
    /// are missing).
    pub data_complete: bool,
    /// What is there, in words.
    pub why: String,
}

impl fmt::Display for Truncation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "the file was not closed (a crash, a kill, a full disk or a copy cut short): {}",
            self.why
        )
    }
}

/// A damaged stretch of a file with readable records after it.
#[derive(Clone, Debug, PartialEq)]
pub struct Corruption {
    /// The first byte of the damaged record; `None` when only the data section's CRC shows
    /// the damage (a record without a CRC of its own was changed).
    pub at: Option<u64>,
    /// Where reading went on.
    pub resumed: Option<u64>,
    /// What is wrong, in words.
    pub why: String,
    /// Flown samples read before the damage (the ones after it follow a gap).
    pub flown_before: usize,
    /// Setpoints read before the damage.
    pub setpoints_before: usize,
}

impl fmt::Display for Corruption {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.at, self.resumed) {
            (Some(at), Some(on)) => write!(
                f,
                "at byte {at}: {}; {} bytes skipped, read on from byte {on}",
                self.why,
                on - at
            ),
            (Some(at), None) => write!(f, "at byte {at}: {}", self.why),
            (None, _) => write!(f, "{}", self.why),
        }
    }
}

/// Everything read from a log.
#[derive(Clone, Debug, Default)]
pub struct LogContents {
    /// The file.
    pub path: PathBuf,
    /// Set when the end of the file is missing (it was not closed: a crash, a kill, a full
    /// disk, a copy cut short).
    pub truncated: Option<Truncation>,
    /// Damaged stretches with readable records after them, in file order.
    pub corrupted: Vec<Corruption>,
    /// Metadata records by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Attachments: name, media type, bytes.
    pub attachments: Vec<(String, String, Vec<u8>)>,
    /// Messages per topic.
    pub counts: BTreeMap<String, u64>,
    /// First and last log time, ns.
    pub span: Option<(u64, u64)>,
    /// Raw MAVLink frames, both ways, in log order.
    pub frames: Vec<LoggedFrame>,
    /// Telemetry.
    pub telemetry: Vec<Telemetry>,
    /// The flown samples.
    pub flown: Vec<FlownSample>,
    /// The log time of each flown sample, ns, in step with `flown`.
    pub flown_at: Vec<u64>,
    /// Setpoints.
    pub setpoints: Vec<Setpoint>,
    /// Plans.
    pub plans: Vec<PlanMsg>,
    /// Monitor outputs.
    pub monitor: Vec<MonitorMsg>,
    /// Site updates.
    pub updates: Vec<SiteUpdate>,
    /// Events: log time (ns), warning, text.
    pub events: Vec<(u64, bool, String)>,
    /// How the flight ended, when the log got that far.
    pub outcome: Option<OutcomeMsg>,
}

impl LogContents {
    /// An attachment's bytes.
    pub fn attachment(&self, name: &str) -> Option<&[u8]> {
        self.attachments
            .iter()
            .find(|a| a.0 == name)
            .map(|a| a.2.as_slice())
    }

    /// The vehicles of a fleet's log, in the fleet's order (empty: the log of one vehicle);
    /// [`read_vehicle`] reads each.
    pub fn fleet_vehicles(&self) -> Vec<String> {
        self.meta("handover", "fleet_vehicles")
            .map_or_else(Vec::new, |v| v.split(',').map(str::to_string).collect())
    }

    /// A metadata value.
    pub fn meta(&self, record: &str, key: &str) -> Option<&str> {
        self.metadata
            .get(record)
            .and_then(|m| m.get(key))
            .map(String::as_str)
    }
}

fn json<T: serde::de::DeserializeOwned>(
    path: &Path,
    topic: &str,
    data: &[u8],
) -> Result<T, ReadError> {
    serde_json::from_slice(data).map_err(|e| ReadError::Format {
        path: path.to_path_buf(),
        message: format!("a message on {topic} is not as this version writes it: {e}"),
    })
}

/// The records read so far, decoded.
struct Decoder<'p> {
    path: &'p Path,
    /// `/NAME` of the vehicle read from a fleet's log (its topics only, without it), or empty.
    prefix: String,
    c: LogContents,
    topic_of: BTreeMap<u16, String>,
    /// Every channel of the file, looked up once a message names one not defined yet.
    all: Option<BTreeMap<u16, String>>,
}

impl Decoder<'_> {
    fn bad(&self, message: String) -> ReadError {
        ReadError::Format {
            path: self.path.to_path_buf(),
            message,
        }
    }

    fn take(&mut self, rec: Record<'_>, buf: &[u8]) -> Result<(), ReadError> {
        let path = self.path;
        let c = &mut self.c;
        match rec {
            Record::Channel(ch) => {
                self.topic_of.insert(ch.id, ch.topic);
            }
            Record::Metadata(m) => {
                c.metadata.insert(m.name, m.metadata);
            }
            Record::Attachment { header, data, .. } => {
                c.attachments
                    .push((header.name, header.media_type, data.into_owned()));
            }
            Record::Message { header, data } => {
                let id = header.channel_id;
                let topic = match self.topic_of.get(&id) {
                    Some(t) => t.clone(),
                    // Its definition may be in a damaged part: the summary repeats it.
                    None if !c.corrupted.is_empty() => {
                        let all = self.all.get_or_insert_with(|| all_channels(buf));
                        match all.get(&id) {
                            Some(t) => t.clone(),
                            None => {
                                *c.counts
                                    .entry(format!("(channel {id}, its definition lost)"))
                                    .or_default() += 1;
                                return Ok(());
                            }
                        }
                    }
                    None => {
                        return Err(
                            self.bad(format!("a message on channel {id} that was never defined"))
                        )
                    }
                };
                // In a fleet's log, the vehicle's own topics, as a vehicle's log names them.
                let topic = if self.prefix.is_empty() {
                    topic
                } else {
                    match topic.strip_prefix(self.prefix.as_str()) {
                        Some(rest) if rest.starts_with('/') => rest.to_string(),
                        _ => return Ok(()),
                    }
                };
                let ns = header.log_time;
                c.span = Some(match c.span {
                    None => (ns, ns),
                    Some((a, b)) => (a.min(ns), b.max(ns)),
                });
                *c.counts.entry(topic.clone()).or_default() += 1;
                let d = &data[..];
                let topic = topic.as_str();
                match topic {
                    topics::MAVLINK_IN | topics::MAVLINK_OUT => {
                        let f: super::records::Frame = json(path, topic, d)?;
                        use base64::Engine;
                        let bytes = base64::engine::general_purpose::STANDARD
                            .decode(&f.frame)
                            .map_err(|e| ReadError::Format {
                                path: path.to_path_buf(),
                                message: format!("a frame on {topic}: {e}"),
                            })?;
                        c.frames.push(LoggedFrame {
                            ns,
                            out: topic == topics::MAVLINK_OUT,
                            name: f.name,
                            bytes,
                        });
                    }
                    topics::TELEMETRY => c.telemetry.push(json(path, topic, d)?),
                    topics::FLOWN => {
                        c.flown.push(json(path, topic, d)?);
                        c.flown_at.push(ns);
                    }
                    topics::OUTCOME => c.outcome = Some(json(path, topic, d)?),
                    topics::SETPOINTS => c.setpoints.push(json(path, topic, d)?),
                    topics::PLANS => c.plans.push(json(path, topic, d)?),
                    topics::MONITOR => c.monitor.push(json(path, topic, d)?),
                    topics::UPDATES => c.updates.push(json(path, topic, d)?),
                    topics::EVENTS => {
                        let l = Log::decode(d).map_err(|e| ReadError::Format {
                            path: path.to_path_buf(),
                            message: format!("an event: {e}"),
                        })?;
                        c.events.push((ns, l.level >= 3, l.message));
                    }
                    _ => {}
                }
            }
            _ => {}
        }
        Ok(())
    }

    fn damaged(&mut self, at: Option<usize>, why: String, resumed: Option<usize>) {
        let c = &mut self.c;
        c.corrupted.push(Corruption {
            at: at.map(|a| a as u64),
            resumed: resumed.map(|r| r as u64),
            why,
            flown_before: c.flown.len(),
            setpoints_before: c.setpoints.len(),
        });
    }
}

/// Reads the log at `path`: all of it, or as much as can be read when it was cut short or is
/// damaged (see the module's documentation).
///
/// # Errors
/// The file cannot be read, is not MCAP, or holds messages this version does not write.
pub fn read(path: &Path) -> Result<LogContents, ReadError> {
    let buf = std::fs::read(path).map_err(|source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    contents(path, &buf, "")
}

/// Reads vehicle `name` of a fleet's log at `path` ([`LogContents::fleet_vehicles`]): its
/// topics (without the `/NAME` before them), the attachments, and the metadata with its own
/// (`handover/NAME`) over the fleet's (`handover`): what the log of that vehicle alone holds.
///
/// # Errors
/// As [`read`].
pub fn read_vehicle(path: &Path, name: &str) -> Result<LogContents, ReadError> {
    let buf = std::fs::read(path).map_err(|source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut c = contents(path, &buf, &format!("/{name}"))?;
    let fleet = c.fleet_vehicles();
    if let Some(h) = c.metadata.get_mut("handover") {
        h.remove("fleet_vehicles");
    }
    // Every record of its own (`X/NAME`) over the fleet's `X`; the other vehicles' go.
    let records: Vec<String> = c.metadata.keys().cloned().collect();
    for r in records {
        let Some((base, of)) = r.rsplit_once('/') else {
            continue;
        };
        if of == name {
            let own = c.metadata.remove(&r).unwrap_or_default();
            c.metadata.entry(base.to_string()).or_default().extend(own);
        } else if fleet.iter().any(|v| v == of) {
            c.metadata.remove(&r);
        }
    }
    Ok(c)
}

/// Reads the log `buf`, the bytes of the file at `path`: the topics under `prefix` only
/// (without it) when given.
fn contents(path: &Path, buf: &[u8], prefix: &str) -> Result<LogContents, ReadError> {
    if !buf.starts_with(mcap::MAGIC) {
        return Err(ReadError::Format {
            path: path.to_path_buf(),
            message: "not an MCAP file (no MCAP magic at its start)".into(),
        });
    }
    let mut d = Decoder {
        path,
        prefix: prefix.to_string(),
        c: LogContents {
            path: path.to_path_buf(),
            ..LogContents::default()
        },
        topic_of: BTreeMap::new(),
        all: None,
    };
    let size = buf.len();
    let mut data_end = false;
    let mut footer = None;
    let mut end = None;
    // The last chunk's messages, until its message indexes have been matched against them.
    let mut unindexed: Option<Unindexed> = None;
    let mut walk = Walk::new(buf, mcap::MAGIC.len());
    while let Some(step) = walk.next() {
        match step {
            Step::Record(at, w) => {
                if w.op == op::MESSAGE_INDEX {
                    if let (Some(left), Some(Record::MessageIndex(mi))) =
                        (unindexed.as_mut(), w.records.first())
                    {
                        if !indexed(left, mi) {
                            unindexed = None;
                            match walk
                                .reject(at, "a message index that does not match its chunk".into())
                            {
                                Step::Damaged(at, why, q) => d.damaged(Some(at), why, Some(q)),
                                Step::End(at, why) => end = Some((at, why)),
                                Step::Record(..) => unreachable!("reject skips"),
                            }
                            continue;
                        }
                    }
                } else {
                    unindexed = None;
                }
                if w.op == op::CHUNK {
                    let mut left = Unindexed::new();
                    for r in &w.records {
                        if let Record::Message { header, .. } = r {
                            *left
                                .entry((header.channel_id, header.log_time))
                                .or_default() += 1;
                        }
                    }
                    unindexed = Some(left);
                }
                match w.op {
                    op::DATA_END => data_end = true,
                    op::FOOTER => footer = Some(w.end),
                    _ => {}
                }
                for r in w.records {
                    d.take(r, buf)?;
                }
            }
            Step::Damaged(at, why, q) => {
                unindexed = None;
                d.damaged(Some(at), why, Some(q));
            }
            Step::End(at, why) => end = Some((at, why)),
        }
    }
    let truncated = match (footer, end) {
        (Some(f), _) => {
            let tail = &buf[f..];
            if tail == mcap::MAGIC {
                None
            } else if tail.len() < mcap::MAGIC.len() && mcap::MAGIC.starts_with(tail) {
                Some(Truncation {
                    size: size as u64,
                    at: size as u64,
                    data_complete: true,
                    why: format!(
                        "it ends at byte {size}, {} bytes short of its closing magic; all of it was read",
                        mcap::MAGIC.len() - tail.len()
                    ),
                })
            } else {
                d.damaged(
                    Some(f),
                    format!(
                        "{} bytes after the footer are not the closing magic",
                        tail.len()
                    ),
                    None,
                );
                None
            }
        }
        (None, Some((at, why))) => {
            let what = match &why {
                None if data_end => format!(
                    "it ends at byte {size} in its summary section (the index after the data); all of the data was read"
                ),
                None => format!("it ends at byte {size}, after a whole record, with no footer"),
                Some(NotWhole::PastEnd(w)) => format!(
                    "it ends at byte {size} inside a record that starts at byte {at} ({w})"
                ),
                Some(NotWhole::Damaged(w)) => format!(
                    "its last {} bytes, from byte {at}, are not a whole record ({w})",
                    size - at
                ),
            };
            Some(Truncation {
                size: size as u64,
                at: at as u64,
                data_complete: data_end,
                why: what,
            })
        }
        (None, None) => unreachable!("a walk ends at the footer or with an end"),
    };
    if truncated.is_none() && d.c.corrupted.is_empty() {
        match section_crcs(buf) {
            None => {}
            Some(McapError::BadDataCrc { .. }) => d.damaged(
                None,
                "the data section does not match its CRC, though each of its records reads: a record without a CRC of its own (metadata, a schema or channel, a message index) was changed".into(),
                None,
            ),
            Some(McapError::BadSummaryCrc { .. }) => {
                let start = mcap::read::footer(buf).map_or(0, |f| f.summary_start as usize);
                d.damaged(
                    Some(start),
                    "the summary section (the index after the data) does not match its CRC; the data before it is whole".into(),
                    None,
                )
            }
            Some(e) => d.damaged(None, format!("the file does not check: {e}"), None),
        }
    }
    d.c.truncated = truncated;
    Ok(d.c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::borrow::Cow;

    /// A small closed log: metadata, an attachment, then 300 flown samples in zstd chunks of
    /// about 1 KiB (the channel is defined in the first chunk); and every chunk's offset.
    fn small_log() -> (Vec<u8>, Vec<usize>) {
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(1024))
            .create(std::io::Cursor::new(Vec::new()))
            .unwrap();
        let meta = [("mission_file".to_string(), "m.toml".to_string())];
        w.write_metadata(&mcap::records::Metadata {
            name: "handover".into(),
            metadata: meta.into_iter().collect(),
        })
        .unwrap();
        w.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: "m.toml".into(),
            media_type: "application/toml".into(),
            data: Cow::Borrowed(b"name = \"small\"\n"),
        })
        .unwrap();
        let ch = w
            .add_channel(0, topics::FLOWN, "json", &BTreeMap::new())
            .unwrap();
        for i in 0..300u32 {
            let s = FlownSample {
                t: f64::from(i) * 0.02,
                p: [f64::from(i), 0.0, 1.0],
                v: [1.0, 0.0, 0.0],
                error: 0.0,
            };
            let ns = 1_000_000_000 + u64::from(i) * 20_000_000;
            let h = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: i,
                log_time: ns,
                publish_time: ns,
            };
            w.write_to_known_channel(&h, &serde_json::to_vec(&s).unwrap())
                .unwrap();
        }
        w.finish().unwrap();
        let buf = w.into_inner().into_inner();
        let chunks = Walk::new(&buf, mcap::MAGIC.len())
            .filter_map(|s| match s {
                Step::Record(at, w) if w.op == op::CHUNK => Some(at),
                _ => None,
            })
            .collect();
        (buf, chunks)
    }

    fn read_bytes(buf: &[u8]) -> LogContents {
        contents(Path::new("x.mcap"), buf, "").unwrap()
    }

    fn xs(c: &LogContents) -> Vec<f64> {
        c.flown.iter().map(|s| s.p[0]).collect()
    }

    #[test]
    fn a_closed_log_reads_whole() {
        let (buf, chunks) = small_log();
        assert!(chunks.len() >= 8, "{chunks:?}");
        let c = read_bytes(&buf);
        assert_eq!(c.truncated, None);
        assert_eq!(c.corrupted, Vec::new());
        assert_eq!(c.flown.len(), 300);
        assert_eq!(c.meta("handover", "mission_file"), Some("m.toml"));
        assert_eq!(c.attachment("m.toml"), Some(&b"name = \"small\"\n"[..]));
    }

    #[test]
    fn a_log_cut_anywhere_is_truncated_never_corrupted_and_reads_a_prefix() {
        let (buf, chunks) = small_log();
        let all = xs(&read_bytes(&buf));
        let mut last = 0;
        for len in (8..buf.len()).step_by(5).chain([chunks[3], chunks[3] + 9]) {
            let c = read_bytes(&buf[..len]);
            let t = c
                .truncated
                .as_ref()
                .unwrap_or_else(|| panic!("cut at {len}"));
            assert!(c.corrupted.is_empty(), "cut at {len}: {:?}", c.corrupted);
            assert_eq!(t.size, len as u64);
            assert!(t.at <= len as u64);
            let got = xs(&c);
            assert_eq!(got[..], all[..got.len()], "cut at {len}");
            if len != chunks[3] && len != chunks[3] + 9 {
                assert!(
                    got.len() >= last,
                    "cut at {len}: fewer samples than a shorter cut"
                );
                last = got.len();
            }
        }
        // Between two records: everything before the cut is read.
        let c = read_bytes(&buf[..chunks[3]]);
        let t = c.truncated.unwrap();
        assert_eq!(t.at, chunks[3] as u64);
        assert!(
            t.why.contains("after a whole record, with no footer"),
            "{}",
            t.why
        );
        // Inside a record: it starts where the record does.
        let t = read_bytes(&buf[..chunks[3] + 9]).truncated.unwrap();
        assert_eq!(t.at, chunks[3] as u64);
        assert!(
            t.why.contains("inside a record that starts at byte"),
            "{}",
            t.why
        );
        // Without the last bytes (the closing magic): all of it was read.
        let c = read_bytes(&buf[..buf.len() - 3]);
        assert!(c.truncated.unwrap().data_complete);
        assert_eq!(c.flown.len(), 300);
    }

    #[test]
    fn a_damaged_chunk_is_corrupted_at_its_offset_and_the_rest_is_read() {
        let (buf, chunks) = small_log();
        let all = xs(&read_bytes(&buf));
        let k = chunks.len() / 2;
        let (at, next) = (chunks[k], chunks[k + 1]);
        let mut bad = buf.clone();
        bad[at + 60..at + 68].fill(0xA5);
        let c = read_bytes(&bad);
        assert_eq!(c.truncated, None);
        assert_eq!(c.corrupted.len(), 1, "{:?}", c.corrupted);
        let d = &c.corrupted[0];
        assert_eq!(d.at, Some(at as u64));
        assert!(d.resumed.unwrap() <= next as u64, "{d:?}");
        assert!(d.why.starts_with("a chunk that does not read"), "{}", d.why);
        // What is before is read, then a gap, then the rest to the end.
        let got = xs(&c);
        assert_eq!(got[..d.flown_before], all[..d.flown_before]);
        assert_eq!(got.last(), all.last());
        assert!(got.len() < all.len());
        assert_eq!(c.counts[topics::FLOWN], got.len() as u64);
        // Damaged and then cut short: both.
        let c = read_bytes(&bad[..chunks[k + 2] + 20]);
        assert_eq!(c.corrupted.len(), 1);
        assert!(c.truncated.is_some());
    }

    #[test]
    fn a_damaged_first_chunk_loses_the_channel_definition_but_not_the_later_messages() {
        let (buf, chunks) = small_log();
        let mut bad = buf.clone();
        bad[chunks[0] + 70] ^= 0xff;
        let c = read_bytes(&bad);
        assert_eq!(c.corrupted.len(), 1, "{:?}", c.corrupted);
        assert_eq!(c.corrupted[0].at, Some(chunks[0] as u64));
        // Later chunks' messages are decoded with the channel the summary repeats.
        assert!(c.flown.len() > 250, "{}", c.flown.len());
        assert_eq!(c.flown.last().unwrap().p[0], 299.0);
    }

    #[test]
    fn a_garbled_length_is_found_past_by_scanning() {
        let (buf, chunks) = small_log();
        let k = chunks.len() / 2;
        let mut bad = buf.clone();
        // The chunk's length now points into the middle of its own data.
        bad[chunks[k] + 1..chunks[k] + 9].copy_from_slice(&100u64.to_le_bytes());
        let c = read_bytes(&bad);
        assert_eq!(c.truncated, None);
        let d = &c.corrupted[0];
        assert_eq!(d.at, Some(chunks[k] as u64));
        assert!(d.resumed.unwrap() > chunks[k] as u64 + 109);
        assert!(d.resumed.unwrap() <= chunks[k + 1] as u64);
        assert_eq!(c.flown.last().unwrap().p[0], 299.0);
        // A length past the end of the file, in the middle: corrupted too, not truncated.
        bad[chunks[k] + 1..chunks[k] + 9].copy_from_slice(&(1u64 << 40).to_le_bytes());
        let c = read_bytes(&bad);
        assert_eq!(c.truncated, None);
        assert_eq!(c.corrupted[0].at, Some(chunks[k] as u64));
        assert!(
            c.corrupted[0].why.contains("runs past the end"),
            "{:?}",
            c.corrupted
        );
    }

    #[test]
    fn damage_without_a_crc_of_its_own_is_found_by_the_data_section_crc() {
        let (buf, _) = small_log();
        let at = buf.windows(6).position(|w| w == b"m.toml").unwrap();
        let mut bad = buf.clone();
        bad[at] = b'n';
        let c = read_bytes(&bad);
        assert_eq!(c.truncated, None);
        assert_eq!(c.corrupted.len(), 1, "{:?}", c.corrupted);
        assert_eq!(c.corrupted[0].at, None);
        assert!(c.corrupted[0]
            .why
            .contains("data section does not match its CRC"));
        assert_eq!(c.flown.len(), 300);
        // A damaged attachment is found by its own CRC.
        let at = buf.windows(5).position(|w| w == b"small").unwrap();
        let mut bad = buf.clone();
        bad[at] = b'S';
        let c = read_bytes(&bad);
        assert!(
            c.corrupted[0].why.contains("Attachment CRC"),
            "{:?}",
            c.corrupted
        );
        assert!(c.attachment("m.toml").is_none());
    }
}

//! Reading a flight log back, complete or cut short: every record up to the first one that
//! cannot be read (after a crash, the last chunk may be incomplete), and whether the file was
//! closed properly.

use super::records::{topics, FlownSample, MonitorMsg, PlanMsg, Setpoint, SiteUpdate, Telemetry};
use foxglove::messages::Log;
use foxglove::Decode;
use mcap::read::{ChunkFlattener, Options};
use mcap::records::Record;
use std::collections::BTreeMap;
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

/// Everything read from a log.
#[derive(Clone, Debug, Default)]
pub struct LogContents {
    /// The file.
    pub path: PathBuf,
    /// Set when the file was not closed properly (a crash, a kill), with where reading
    /// stopped.
    pub truncated: Option<String>,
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
}

impl LogContents {
    /// An attachment's bytes.
    pub fn attachment(&self, name: &str) -> Option<&[u8]> {
        self.attachments
            .iter()
            .find(|a| a.0 == name)
            .map(|a| a.2.as_slice())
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

/// Reads the log at `path`.
///
/// # Errors
/// The file cannot be read, is not MCAP, or holds messages this version does not write.
pub fn read(path: &Path) -> Result<LogContents, ReadError> {
    let buf = std::fs::read(path).map_err(|source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |message: String| ReadError::Format {
        path: path.to_path_buf(),
        message,
    };
    if !buf.starts_with(mcap::MAGIC) {
        return Err(bad("not an MCAP file (no MCAP magic at its start)".into()));
    }
    let mut c = LogContents {
        path: path.to_path_buf(),
        ..LogContents::default()
    };
    let complete = mcap::read::footer(&buf).is_ok();
    let reader = ChunkFlattener::new_with_options(&buf, Options::IgnoreEndMagic.into())
        .map_err(|e| bad(e.to_string()))?;
    let mut topic_of: BTreeMap<u16, String> = BTreeMap::new();
    let mut stopped = None;
    let mut ended = false;
    for rec in reader {
        let rec = match rec {
            Ok(r) => r,
            Err(e) => {
                stopped = Some(e.to_string());
                break;
            }
        };
        match rec {
            Record::Channel(ch) => {
                topic_of.insert(ch.id, ch.topic.clone());
            }
            Record::Metadata(m) => {
                c.metadata.insert(m.name.clone(), m.metadata.clone());
            }
            Record::Attachment { header, data, .. } => {
                c.attachments
                    .push((header.name, header.media_type, data.into_owned()));
            }
            Record::DataEnd(_) | Record::Footer(_) => ended = true,
            Record::Message { header, data } => {
                let Some(topic) = topic_of.get(&header.channel_id) else {
                    return Err(bad(format!(
                        "a message on channel {} that was never defined",
                        header.channel_id
                    )));
                };
                let ns = header.log_time;
                c.span = Some(match c.span {
                    None => (ns, ns),
                    Some((a, b)) => (a.min(ns), b.max(ns)),
                });
                *c.counts.entry(topic.clone()).or_default() += 1;
                let d = &data[..];
                match topic.as_str() {
                    topics::MAVLINK_IN | topics::MAVLINK_OUT => {
                        let f: super::records::Frame = json(path, topic, d)?;
                        use base64::Engine;
                        let bytes = base64::engine::general_purpose::STANDARD
                            .decode(&f.frame)
                            .map_err(|e| bad(format!("a frame on {topic}: {e}")))?;
                        c.frames.push(LoggedFrame {
                            ns,
                            out: topic == topics::MAVLINK_OUT,
                            name: f.name,
                            bytes,
                        });
                    }
                    topics::TELEMETRY => c.telemetry.push(json(path, topic, d)?),
                    topics::FLOWN => c.flown.push(json(path, topic, d)?),
                    topics::SETPOINTS => c.setpoints.push(json(path, topic, d)?),
                    topics::PLANS => c.plans.push(json(path, topic, d)?),
                    topics::MONITOR => c.monitor.push(json(path, topic, d)?),
                    topics::UPDATES => c.updates.push(json(path, topic, d)?),
                    topics::EVENTS => {
                        let l = Log::decode(d).map_err(|e| bad(format!("an event: {e}")))?;
                        c.events.push((ns, l.level >= 3, l.message));
                    }
                    _ => {}
                }
            }
            _ => {}
        }
    }
    if !complete || !ended || stopped.is_some() {
        let at = c.span.map_or(0.0, |(a, b)| (b - a) as f64 / 1e9);
        c.truncated = Some(match stopped {
            Some(e) => format!(
                "the file was not closed (the recording stopped, for example in a crash); read up to {at:.1} s, where: {e}"
            ),
            None => format!(
                "the file was not closed (the recording stopped, for example in a crash); read up to {at:.1} s"
            ),
        });
    }
    Ok(c)
}

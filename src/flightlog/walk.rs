//! Walking an MCAP file by its own framing (an opcode and a length before each record), past
//! damage: each record whole or not, each chunk decompressed and checked against its CRC
//! before any of its records is parsed, and, after a damaged record, the next offset from
//! which the records check again. The section CRCs of a closed file, and the message
//! indexes matched against their chunk, are here too; [`super::read`] decodes what the walk
//! finds.

use mcap::records::{op, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;
use std::collections::BTreeMap;

/// A whole record at some offset of the file.
pub(super) struct Whole<'a> {
    /// The offset after it.
    pub(super) end: usize,
    /// Its opcode.
    pub(super) op: u8,
    /// The record, or a chunk's records (decompressed and checked against its CRC).
    pub(super) records: Vec<Record<'a>>,
    /// Whether a CRC vouched for it (a chunk's or an attachment's), or it is the footer that
    /// ends the file.
    pub(super) checked: bool,
}

/// Why no whole record starts at an offset.
pub(super) enum NotWhole {
    /// It runs past the end of the file.
    PastEnd(String),
    /// Its bytes do not read.
    Damaged(String),
}

/// Opcodes from this one up are private records, which readers skip.
const PRIVATE: u8 = 0x80;

/// The whole record at `pos` (MCAP framing: opcode, `u64` length, body).
pub(super) fn record_at(buf: &[u8], pos: usize) -> Result<Whole<'_>, NotWhole> {
    let rest = buf.len() - pos;
    if rest < 9 {
        return Err(NotWhole::PastEnd(format!(
            "{rest} bytes, less than a record's opcode and length"
        )));
    }
    let opc = buf[pos];
    let mut len = [0u8; 8];
    len.copy_from_slice(&buf[pos + 1..pos + 9]);
    let len = u64::from_le_bytes(len);
    if opc == 0 || (opc > op::DATA_END && opc < PRIVATE) {
        return Err(NotWhole::Damaged(format!(
            "no record starts there (opcode 0x{opc:02x})"
        )));
    }
    if len > (rest - 9) as u64 {
        return Err(NotWhole::PastEnd(format!(
            "a record of {len} bytes, of which {} are in the file",
            rest - 9
        )));
    }
    let end = pos + 9 + len as usize;
    let whole = |records, checked| Whole {
        end,
        op: opc,
        records,
        checked,
    };
    if opc >= PRIVATE {
        return Ok(whole(Vec::new(), false));
    }
    let rec = mcap::parse_record(opc, &buf[pos + 9..end]).map_err(|e| {
        NotWhole::Damaged(format!(
            "a record (opcode 0x{opc:02x}) that does not parse: {e}"
        ))
    })?;
    Ok(match rec {
        Record::Chunk { header, .. } => {
            let checked = header.uncompressed_crc != 0;
            let records = chunk_records(&buf[pos..end], header.uncompressed_size)
                .map_err(|e| NotWhole::Damaged(format!("a chunk that does not read: {e}")))?;
            whole(records, checked)
        }
        Record::Attachment { crc, .. } => whole(vec![rec], crc != 0),
        Record::Footer(_) => whole(vec![rec], buf[end..] == *mcap::MAGIC),
        other => whole(vec![other], false),
    })
}

/// The largest chunk read, decompressed: a larger size in a chunk header is damage.
const MAX_CHUNK: u64 = 1 << 30;

/// The records of the chunk record `rec` (opcode, length, body), decompressed in full and
/// checked against the chunk's CRC before any is parsed (damaged contents never reach the
/// parser).
pub(super) fn chunk_records(
    rec: &[u8],
    uncompressed: u64,
) -> Result<Vec<Record<'static>>, McapError> {
    if uncompressed > MAX_CHUNK {
        return Err(McapError::ChunkTooLarge(uncompressed));
    }
    let limit = (uncompressed as usize).max(rec.len());
    let mut r = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(limit),
    );
    let mut rest = rec;
    let mut out = Vec::new();
    while let Some(ev) = r.next_event() {
        match ev? {
            LinearReadEvent::ReadRequest(need) => {
                let n = need.min(rest.len());
                r.insert(n).copy_from_slice(&rest[..n]);
                r.notify_read(n);
                rest = &rest[n..];
            }
            LinearReadEvent::Record { opcode, data } => {
                out.push(mcap::parse_record(opcode, data)?.into_owned());
            }
        }
    }
    Ok(out)
}

/// Whether the records from `q` on are whole up to one a CRC vouches for.
pub(super) fn checks_from(buf: &[u8], q: usize) -> bool {
    let mut p = q;
    while p < buf.len() {
        match record_at(buf, p) {
            Ok(w) if w.checked => return true,
            Ok(w) => p = w.end,
            Err(_) => return false,
        }
    }
    false
}

/// Where reading can go on after the damaged record at `pos`: the end of the record when its
/// length is intact, else the first offset after it from which the records check.
pub(super) fn resync(buf: &[u8], pos: usize) -> Option<usize> {
    let mut len = [0u8; 8];
    let hint = buf.get(pos + 1..pos + 9).and_then(|b| {
        len.copy_from_slice(b);
        usize::try_from(u64::from_le_bytes(len))
            .ok()
            .and_then(|l| l.checked_add(pos + 9))
            .filter(|&e| e < buf.len())
    });
    hint.into_iter()
        .chain(pos + 1..buf.len())
        .find(|&q| checks_from(buf, q))
}

/// What walking the file found, record by record (damage skipped).
pub(super) enum Step<'a> {
    /// A whole record at an offset.
    Record(usize, Whole<'a>),
    /// Damage at an offset, what it is, and where reading goes on.
    Damaged(usize, String, usize),
    /// The end of what can be read: the offset, and why (`None`: the end of the file).
    End(usize, Option<NotWhole>),
}

/// Walks the file from byte `pos`.
pub(super) struct Walk<'a> {
    buf: &'a [u8],
    pos: usize,
    done: bool,
}

impl<'a> Walk<'a> {
    pub(super) fn new(buf: &'a [u8], pos: usize) -> Self {
        Walk {
            buf,
            pos,
            done: false,
        }
    }

    /// Skips the whole record just returned as damaged after all (`why`).
    pub(super) fn reject(&mut self, at: usize, why: String) -> Step<'a> {
        match resync(self.buf, at) {
            Some(q) => {
                self.pos = q;
                Step::Damaged(at, why, q)
            }
            None => {
                self.done = true;
                Step::End(at, Some(NotWhole::Damaged(why)))
            }
        }
    }
}

impl<'a> Iterator for Walk<'a> {
    type Item = Step<'a>;

    fn next(&mut self) -> Option<Step<'a>> {
        if self.done {
            return None;
        }
        let at = self.pos;
        if at >= self.buf.len() {
            self.done = true;
            return Some(Step::End(at, None));
        }
        Some(match record_at(self.buf, at) {
            Ok(w) => {
                self.pos = w.end;
                if w.op == op::FOOTER {
                    self.done = true;
                }
                Step::Record(at, w)
            }
            Err(e) => match resync(self.buf, at) {
                Some(q) => {
                    self.pos = q;
                    let why = match e {
                        NotWhole::PastEnd(w) => {
                            format!("its length runs past the end of the file ({w})")
                        }
                        NotWhole::Damaged(w) => w,
                    };
                    Step::Damaged(at, why, q)
                }
                None => {
                    self.done = true;
                    Step::End(at, Some(e))
                }
            },
        })
    }
}

/// Every channel the file defines anywhere (in chunks and in its summary), damage skipped.
pub(super) fn all_channels(buf: &[u8]) -> BTreeMap<u16, String> {
    let mut out = BTreeMap::new();
    for step in Walk::new(buf, mcap::MAGIC.len()) {
        if let Step::Record(_, w) = step {
            for r in w.records {
                if let Record::Channel(ch) = r {
                    out.insert(ch.id, ch.topic);
                }
            }
        }
    }
    out
}

/// The data and summary section CRCs of a closed file: the first that does not match.
pub(super) fn section_crcs(buf: &[u8]) -> Option<McapError> {
    let mut r = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_record_length_limit(buf.len()),
    );
    let mut rest = buf;
    while let Some(ev) = r.next_event() {
        match ev {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let n = need.min(rest.len());
                r.insert(n).copy_from_slice(&rest[..n]);
                r.notify_read(n);
                rest = &rest[n..];
            }
            Ok(LinearReadEvent::Record { .. }) => {}
            Err(e) => return Some(e),
        }
    }
    None
}

/// The messages of a chunk not yet matched by a message index: (channel, log time) → count.
pub(super) type Unindexed = BTreeMap<(u16, u64), u32>;

/// Takes the entries of message index `mi` from `left`; false when one is not there.
pub(super) fn indexed(left: &mut Unindexed, mi: &mcap::records::MessageIndex) -> bool {
    for e in &mi.records {
        match left.get_mut(&(mi.channel_id, e.log_time)) {
            Some(n) if *n > 0 => *n -= 1,
            _ => return false,
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn why(r: Result<Whole<'_>, NotWhole>) -> (bool, String) {
        match r {
            Ok(_) => panic!("a whole record"),
            Err(NotWhole::PastEnd(w)) => (true, w),
            Err(NotWhole::Damaged(w)) => (false, w),
        }
    }

    #[test]
    fn a_record_is_whole_or_says_why_not() {
        // Too short for an opcode and a length: past the end.
        assert_eq!(
            why(record_at(&[op::CHUNK, 1, 2], 0)),
            (
                true,
                "3 bytes, less than a record's opcode and length".into()
            )
        );
        // Opcode 0 is no record.
        let mut buf = vec![0u8; 9];
        assert_eq!(
            why(record_at(&buf, 0)),
            (false, "no record starts there (opcode 0x00)".into())
        );
        // A length past the end of the file.
        buf[0] = op::DATA_END;
        buf[1..9].copy_from_slice(&100u64.to_le_bytes());
        assert_eq!(
            why(record_at(&buf, 0)),
            (
                true,
                "a record of 100 bytes, of which 0 are in the file".into()
            )
        );
        // A private record is whole and skipped.
        buf[0] = PRIVATE;
        buf[1..9].copy_from_slice(&0u64.to_le_bytes());
        let w = record_at(&buf, 0).ok().unwrap();
        assert_eq!(
            (w.end, w.op, w.records.len(), w.checked),
            (9, PRIVATE, 0, false)
        );
        // Nothing after it checks: no place to read on from.
        assert_eq!(resync(&buf, 0), None);
    }

    #[test]
    fn message_indexes_are_matched_against_their_chunk() {
        let mut left = Unindexed::new();
        left.insert((1, 10), 2);
        let mi = |times: &[u64]| mcap::records::MessageIndex {
            channel_id: 1,
            records: times
                .iter()
                .map(|&log_time| mcap::records::MessageIndexEntry {
                    log_time,
                    offset: 0,
                })
                .collect(),
        };
        assert!(indexed(&mut left, &mi(&[10, 10])));
        assert!(!indexed(&mut left, &mi(&[10])));
        assert!(!indexed(&mut Unindexed::new(), &mi(&[5])));
    }
}

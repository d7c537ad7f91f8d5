//! A record-by-record walk over one MCAP file that keeps byte offsets, so damage can be named
//! by file and offset, and that keeps only what verified: a chunk's schemas, channels and
//! messages count only once the whole chunk decompressed and its CRC matched.
//!
//! Works on any [`Read`]: files in the tools, byte slices in tests. Memory is bounded by the
//! largest record (a chunk).

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use mcap::records::Record;

use crate::BagError;
use crate::error::{Damage, DamageKind};
use crate::metadata::Span;

const MAGIC: &[u8] = mcap::MAGIC;
const OP_FOOTER: u8 = 0x02;
const OP_DATA_END: u8 = 0x0F;

/// A schema record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct SchemaRec {
    pub id: u16,
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

/// A channel record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct ChannelRec {
    pub id: u16,
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
}

/// A message that verified.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct MessageRec {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

/// What a walk over one file found.
#[derive(Debug, Clone, Default)]
pub(crate) struct FileScan {
    pub path: PathBuf,
    pub size: u64,
    pub profile: Option<String>,
    pub library: Option<String>,
    /// In order of first appearance (by id).
    pub schemas: BTreeMap<u16, SchemaRec>,
    pub channels: BTreeMap<u16, ChannelRec>,
    /// Verified messages per channel.
    pub per_channel: BTreeMap<u16, Span>,
    pub span: Span,
    pub chunks: u64,
    /// End offset of the last verified record of the data section: everything before it is
    /// intact.
    pub intact_end: u64,
    /// Data end, summary, footer and closing magic all present and sound.
    pub complete: bool,
    pub damage: Vec<Damage>,
    /// `serialized_metadata` of the last `rosbag2` metadata record.
    pub rosbag2_metadata: Option<String>,
}

impl FileScan {
    /// Whether anything in the file verified: an intact record after the magic, or a schema,
    /// channel or message further on (past damage to the records before it, say a header
    /// record whose string length was hit).
    pub fn has_content(&self) -> bool {
        self.intact_end > 8
            || !self.schemas.is_empty()
            || !self.channels.is_empty()
            || self.span.count > 0
    }
}

/// Walks the file at `path`; `on_message` sees every verified message in file order.
pub(crate) fn scan_path(
    path: &Path,
    on_message: impl FnMut(&FileScan, &MessageRec) -> Result<(), BagError>,
) -> Result<FileScan, BagError> {
    let file = std::fs::File::open(path).map_err(BagError::io(path))?;
    let size = file.metadata().map_err(BagError::io(path))?.len();
    let reader = std::io::BufReader::with_capacity(1 << 16, file);
    scan(reader, size, path, on_message)
}

/// Walks `size` bytes of MCAP from `reader`. I/O errors are errors; format problems are
/// recorded in [`FileScan::damage`].
pub(crate) fn scan<R: Read>(
    mut reader: R,
    size: u64,
    path: &Path,
    mut on_message: impl FnMut(&FileScan, &MessageRec) -> Result<(), BagError>,
) -> Result<FileScan, BagError> {
    let io = |e| BagError::Io {
        path: path.to_path_buf(),
        source: e,
    };
    let mut s = FileScan {
        path: path.to_path_buf(),
        size,
        ..FileScan::default()
    };
    let mut magic = [0u8; 8];
    if size < 8 {
        s.damage.push(Damage {
            offset: 0,
            kind: DamageKind::BadMagic,
        });
        return Ok(s);
    }
    reader.read_exact(&mut magic).map_err(io)?;
    if magic != MAGIC {
        s.damage.push(Damage {
            offset: 0,
            kind: DamageKind::BadMagic,
        });
        return Ok(s);
    }
    let mut crc = crc32fast::Hasher::new();
    crc.update(&magic);
    let mut offset = 8u64;
    s.intact_end = offset;
    let mut in_summary = false;
    // The summary section's CRC (the footer's `summary_crc`): every byte from the first
    // record after the data end up to the footer's `summary_offset_start`.
    let mut summary_crc = crc32fast::Hasher::new();
    let mut body = Vec::new();
    loop {
        if offset == size {
            if !s.complete {
                s.damage.push(Damage {
                    offset,
                    kind: if in_summary {
                        DamageKind::TruncatedRecordHeader { available: 0 }
                    } else {
                        DamageKind::EndsWithoutSummary
                    },
                });
            }
            break;
        }
        let left = size - offset;
        if left < 9 {
            s.damage.push(Damage {
                offset,
                kind: DamageKind::TruncatedRecordHeader { available: left },
            });
            break;
        }
        let mut head = [0u8; 9];
        reader.read_exact(&mut head).map_err(io)?;
        let opcode = head[0];
        let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
        if len > left - 9 {
            s.damage.push(Damage {
                offset,
                kind: DamageKind::TruncatedRecord {
                    opcode,
                    needed: len,
                    available: left - 9,
                },
            });
            break;
        }
        body.clear();
        body.resize(len as usize, 0);
        reader.read_exact(&mut body).map_err(io)?;
        let record_offset = offset;
        offset += 9 + len;
        if opcode == OP_DATA_END {
            let calculated = crc.clone().finalize();
            match mcap::parse_record(opcode, &body) {
                Ok(Record::DataEnd(end)) => {
                    if end.data_section_crc != 0 && end.data_section_crc != calculated {
                        s.damage.push(Damage {
                            offset: record_offset,
                            kind: DamageKind::BadDataCrc {
                                saved: end.data_section_crc,
                                calculated,
                            },
                        });
                    }
                }
                other => s
                    .damage
                    .push(bad_record(record_offset, opcode, other.err())),
            }
            in_summary = true;
            continue;
        }
        if !in_summary {
            crc.update(&head);
            crc.update(&body);
        } else if opcode == OP_FOOTER {
            summary_crc.update(&head);
            summary_crc.update(&body[..body.len().min(16)]);
        } else {
            summary_crc.update(&head);
            summary_crc.update(&body);
        }
        visit(
            &mut s,
            record_offset,
            opcode,
            &body,
            in_summary,
            &mut on_message,
        )?;
        if !in_summary && s.damage.is_empty() {
            s.intact_end = offset;
        }
        if opcode == OP_FOOTER {
            if in_summary && let Ok(Record::Footer(footer)) = mcap::parse_record(opcode, &body) {
                let calculated = summary_crc.clone().finalize();
                if footer.summary_crc != 0 && footer.summary_crc != calculated {
                    s.damage.push(Damage {
                        offset: record_offset,
                        kind: DamageKind::BadSummaryCrc {
                            saved: footer.summary_crc,
                            calculated,
                        },
                    });
                }
            }
            // The closing magic must follow, and nothing after it.
            let left = size - offset;
            if left < 8 {
                s.damage.push(Damage {
                    offset,
                    kind: DamageKind::BadEndMagic,
                });
                break;
            }
            reader.read_exact(&mut magic).map_err(io)?;
            if magic != MAGIC {
                s.damage.push(Damage {
                    offset,
                    kind: DamageKind::BadEndMagic,
                });
                break;
            }
            offset += 8;
            if offset < size {
                s.damage.push(Damage {
                    offset,
                    kind: DamageKind::BytesAfterEnd {
                        extra: size - offset,
                    },
                });
            }
            s.complete = in_summary;
            if !in_summary {
                // A footer without a data end record: the data section was never closed.
                s.damage.push(Damage {
                    offset: record_offset,
                    kind: DamageKind::BadRecord {
                        opcode,
                        reason: "footer before data end".to_string(),
                    },
                });
            }
            break;
        }
    }
    // A file with damage is not complete, whatever its footer says.
    if !s.damage.is_empty() {
        s.complete = false;
    }
    Ok(s)
}

fn bad_record(offset: u64, opcode: u8, err: Option<mcap::McapError>) -> Damage {
    Damage {
        offset,
        kind: DamageKind::BadRecord {
            opcode,
            reason: err.map_or_else(|| "unexpected record type".to_string(), |e| e.to_string()),
        },
    }
}

fn visit(
    s: &mut FileScan,
    offset: u64,
    opcode: u8,
    body: &[u8],
    in_summary: bool,
    on_message: &mut impl FnMut(&FileScan, &MessageRec) -> Result<(), BagError>,
) -> Result<(), BagError> {
    let record = match mcap::parse_record(opcode, body) {
        Ok(r) => r,
        Err(e) => {
            s.damage.push(bad_record(offset, opcode, Some(e)));
            return Ok(());
        }
    };
    match record {
        Record::Header(h) => {
            s.profile = Some(h.profile);
            s.library = Some(h.library);
        }
        Record::Schema { header, data } => {
            s.schemas.entry(header.id).or_insert_with(|| SchemaRec {
                id: header.id,
                name: header.name,
                encoding: header.encoding,
                data: data.into_owned(),
            });
        }
        Record::Channel(c) => {
            s.channels.entry(c.id).or_insert_with(|| channel_rec(c));
        }
        Record::Message { header, data } if !in_summary => {
            let m = MessageRec {
                channel_id: header.channel_id,
                sequence: header.sequence,
                log_time: header.log_time,
                publish_time: header.publish_time,
                data: data.into_owned(),
            };
            commit_message(s, offset, m, on_message)?;
        }
        Record::Chunk { header, data } if !in_summary => {
            let mut schemas = Vec::new();
            let mut channels = Vec::new();
            let mut messages = Vec::new();
            let mut failure = None;
            match crate::chunk::records(&header, &data) {
                Ok(records) => {
                    for r in records {
                        match r {
                            Record::Schema { header, data } => schemas.push(SchemaRec {
                                id: header.id,
                                name: header.name,
                                encoding: header.encoding,
                                data: data.into_owned(),
                            }),
                            Record::Channel(c) => channels.push(channel_rec(c)),
                            Record::Message { header, data } => messages.push(MessageRec {
                                channel_id: header.channel_id,
                                sequence: header.sequence,
                                log_time: header.log_time,
                                publish_time: header.publish_time,
                                data: data.into_owned(),
                            }),
                            _ => {}
                        }
                    }
                }
                Err(reason) => failure = Some(reason),
            }
            if let Some(reason) = failure {
                s.damage.push(Damage {
                    offset,
                    kind: DamageKind::BadChunk { reason },
                });
                return Ok(());
            }
            for r in schemas {
                s.schemas.entry(r.id).or_insert(r);
            }
            for c in channels {
                s.channels.entry(c.id).or_insert(c);
            }
            for m in messages {
                commit_message(s, offset, m, on_message)?;
            }
            s.chunks += 1;
        }
        Record::Metadata(m) => {
            if m.name == crate::writer::ROSBAG2_METADATA_RECORD
                && let Some(text) = m.metadata.get(crate::writer::SERIALIZED_METADATA_KEY)
            {
                s.rosbag2_metadata = Some(text.clone());
            }
        }
        _ => {}
    }
    Ok(())
}

fn channel_rec(c: mcap::records::Channel) -> ChannelRec {
    ChannelRec {
        id: c.id,
        schema_id: c.schema_id,
        topic: c.topic,
        message_encoding: c.message_encoding,
        metadata: c.metadata,
    }
}

fn commit_message(
    s: &mut FileScan,
    offset: u64,
    m: MessageRec,
    on_message: &mut impl FnMut(&FileScan, &MessageRec) -> Result<(), BagError>,
) -> Result<(), BagError> {
    if !s.channels.contains_key(&m.channel_id) {
        s.damage.push(Damage {
            offset,
            kind: DamageKind::UnknownChannel {
                channel_id: m.channel_id,
            },
        });
        return Ok(());
    }
    on_message(s, &m)?;
    s.per_channel
        .entry(m.channel_id)
        .or_default()
        .add(m.log_time);
    s.span.add(m.log_time);
    Ok(())
}

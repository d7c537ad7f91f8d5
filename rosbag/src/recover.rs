//! Rebuilding a bag after its recorder died (SIGKILL, power loss) or a file was damaged.
//!
//! Every file that is not complete and sound is rewritten from what verified in it (schemas,
//! channels and the messages of every chunk whose CRC matched), with a fresh summary and the
//! `rosbag2` metadata record; the original is kept beside it as `<file>.damaged`, so nothing is
//! lost. Then metadata.yaml is rebuilt from the files. Running it again changes nothing.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};

use crate::BagError;
use crate::error::Damage;
use crate::info::{MetadataState, locate};
use crate::metadata::{BagMetadata, Span, TopicEntry, compose};
use crate::scan::{FileScan, scan_path};
use crate::writer::{
    PROFILE, QOS_KEY, ROSBAG2_METADATA_RECORD, SERIALIZED_METADATA_KEY, TYPE_HASH_KEY,
};

/// What happened to one file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RecoverAction {
    /// Complete and sound: left as it was.
    KeptIntact,
    /// Rewritten from its verified content; the original moved to `damaged_copy`.
    Rewritten {
        /// Where the original bytes are now.
        damaged_copy: PathBuf,
    },
    /// Nothing verified (no intact record, schema, channel or message): moved to `damaged_copy` and left out of
    /// the bag.
    Excluded {
        /// Where the original bytes are now.
        damaged_copy: PathBuf,
    },
}

/// The outcome for one file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileRecovery {
    /// The file (its path in the bag).
    pub path: PathBuf,
    /// What was done.
    pub action: RecoverAction,
    /// Damage found in the original.
    pub damage: Vec<Damage>,
    /// Messages kept.
    pub messages_kept: u64,
    /// Chunks whose content was kept.
    pub chunks_kept: u64,
    /// Original size.
    pub original_bytes: u64,
    /// Bytes of the original after its last intact record.
    pub bytes_after_intact: u64,
}

/// The outcome for a bag.
#[derive(Debug, Clone, PartialEq)]
pub struct RecoverReport {
    /// The bag directory.
    pub bag: PathBuf,
    /// Per file, in bag order.
    pub files: Vec<FileRecovery>,
    /// The metadata written to metadata.yaml.
    pub metadata: BagMetadata,
    /// Whether metadata.yaml existed and parsed before.
    pub metadata_before: MetadataState,
}

impl RecoverReport {
    /// Whether any file was rewritten or excluded.
    pub fn changed_files(&self) -> bool {
        self.files
            .iter()
            .any(|f| f.action != RecoverAction::KeptIntact)
    }
}

/// Rebuilds the bag directory `bag` (see the module documentation).
pub fn recover(bag: impl AsRef<Path>) -> Result<RecoverReport, BagError> {
    let bag = bag.as_ref();
    let located = locate(bag)?;
    if located.metadata == MetadataState::NotABagDirectory {
        return Err(BagError::NotABag {
            path: bag.to_path_buf(),
            reason: "recover works on a bag directory, not a single file".to_string(),
        });
    }
    if let crate::lock::LockState::Held(pid) = crate::lock::state(bag) {
        return Err(BagError::RecordingInProgress {
            path: bag.to_path_buf(),
            pid,
        });
    }
    let mut scans = Vec::new();
    for f in &located.files {
        scans.push(scan_path(f, |_, _| Ok(()))?);
    }
    let (custom_data, ros_distro) = carried_over(&located.metadata, &scans);

    // The files that stay in the bag, and the metadata they will make up.
    let kept: Vec<&FileScan> = scans.iter().filter(|s| s.has_content()).collect();
    let mut topics: Vec<(TopicEntry, u64)> = Vec::new();
    let mut files: Vec<(String, Span)> = Vec::new();
    for s in &kept {
        for (id, c) in &s.channels {
            let count = s.per_channel.get(id).map_or(0, |sp| sp.count);
            if let Some((_, n)) = topics.iter_mut().find(|(t, _)| t.name == c.topic) {
                *n += count;
                continue;
            }
            let qos_text = c.metadata.get(QOS_KEY).cloned().unwrap_or_default();
            let qos = crate::qos::parse_offered_qos(&c.topic, &qos_text)
                .unwrap_or(serde_yaml_ng::Value::Sequence(Vec::new()));
            topics.push((
                TopicEntry {
                    name: c.topic.clone(),
                    type_name: s
                        .schemas
                        .get(&c.schema_id)
                        .map(|x| x.name.clone())
                        .unwrap_or_default(),
                    serialization_format: c.message_encoding.clone(),
                    offered_qos_profiles: qos,
                    type_description_hash: c
                        .metadata
                        .get(TYPE_HASH_KEY)
                        .cloned()
                        .unwrap_or_default(),
                },
                count,
            ));
        }
        let rel = s
            .path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        files.push((rel, s.span));
    }
    let metadata = compose(&topics, &files, &custom_data, &ros_distro);
    let serialized = metadata.to_serialized_metadata()?;

    let mut report_files = Vec::new();
    for s in &scans {
        let sound = s.complete && s.damage.is_empty();
        let action = if sound {
            RecoverAction::KeptIntact
        } else if s.has_content() {
            let damaged_copy = rewrite(s, &serialized)?;
            RecoverAction::Rewritten { damaged_copy }
        } else {
            let damaged_copy = free_name(&s.path, "damaged");
            std::fs::rename(&s.path, &damaged_copy).map_err(BagError::io(&s.path))?;
            RecoverAction::Excluded { damaged_copy }
        };
        report_files.push(FileRecovery {
            path: s.path.clone(),
            action,
            damage: s.damage.clone(),
            messages_kept: if s.has_content() { s.span.count } else { 0 },
            chunks_kept: s.chunks,
            original_bytes: s.size,
            bytes_after_intact: s.size - s.intact_end.min(s.size),
        });
    }
    metadata.write(bag)?;
    crate::lock::release(bag)?;
    Ok(RecoverReport {
        bag: bag.to_path_buf(),
        files: report_files,
        metadata,
        metadata_before: located.metadata,
    })
}

/// custom_data and ros_distro from metadata.yaml, else from the last `rosbag2` record.
fn carried_over(state: &MetadataState, scans: &[FileScan]) -> (BTreeMap<String, String>, String) {
    if let MetadataState::Present(m) = state {
        return (
            m.custom_data.clone().unwrap_or_default(),
            m.ros_distro.clone(),
        );
    }
    for s in scans.iter().rev() {
        if let Some(text) = &s.rosbag2_metadata
            && let Ok(m) = serde_yaml_ng::from_str::<BagMetadata>(text)
        {
            return (m.custom_data.unwrap_or_default(), m.ros_distro);
        }
    }
    (BTreeMap::new(), String::new())
}

/// `<path>.<suffix>`, or `<path>.<suffix>.<n>` if taken.
fn free_name(path: &Path, suffix: &str) -> PathBuf {
    let base = format!("{}.{suffix}", path.display());
    let mut candidate = PathBuf::from(&base);
    let mut n = 1;
    while candidate.exists() {
        candidate = PathBuf::from(format!("{base}.{n}"));
        n += 1;
    }
    candidate
}

/// Writes the verified content of `s` to a new file, syncs it, moves the original aside and
/// the new file into its place. Returns where the original went.
fn rewrite(s: &FileScan, serialized_metadata: &str) -> Result<PathBuf, BagError> {
    let tmp = free_name(&s.path, "recovering");
    let out = File::create_new(&tmp).map_err(BagError::io(&tmp))?;
    // A failure (a full disk) leaves the original where it was and no partial copy beside it.
    write_recovered(s, serialized_metadata, out, &tmp).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })?;
    let damaged_copy = free_name(&s.path, "damaged");
    std::fs::rename(&s.path, &damaged_copy).map_err(BagError::io(&s.path))?;
    std::fs::rename(&tmp, &s.path).map_err(BagError::io(&s.path))?;
    Ok(damaged_copy)
}

/// Writes the verified content of `s` to `out` (the file at `tmp`) and syncs it.
fn write_recovered(
    s: &FileScan,
    serialized_metadata: &str,
    out: File,
    tmp: &Path,
) -> Result<(), BagError> {
    let tmp = tmp.to_path_buf();
    let options = WriteOptions::new()
        .profile(s.profile.clone().unwrap_or_else(|| PROFILE.to_string()))
        .library(s.library.clone().unwrap_or_default())
        .compression(Some(Compression::Zstd))
        .compression_threads(0);
    let mut w = options
        .create(BufWriter::new(out))
        .map_err(BagError::mcap(&tmp))?;
    let mut schemas = BTreeMap::new();
    for sc in s.schemas.values() {
        w.add_schema_with_id(sc.id, &sc.name, &sc.encoding, &sc.data)
            .map_err(BagError::mcap(&tmp))?;
        schemas.insert(
            sc.id,
            Arc::new(mcap::Schema {
                id: sc.id,
                name: sc.name.clone(),
                encoding: sc.encoding.clone(),
                data: Cow::Owned(sc.data.clone()),
            }),
        );
    }
    for c in s.channels.values() {
        // A channel whose schema was lost is kept without one (schema id 0).
        let schema_id = if schemas.contains_key(&c.schema_id) {
            c.schema_id
        } else {
            0
        };
        w.add_channel_with_id(c.id, schema_id, &c.topic, &c.message_encoding, &c.metadata)
            .map_err(BagError::mcap(&tmp))?;
    }
    // Second pass over the original: copy every verified message in file order.
    let copy = scan_path(&s.path, |_, m| {
        w.write_to_known_channel(
            &MessageHeader {
                channel_id: m.channel_id,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
            },
            &m.data,
        )
        .map_err(BagError::mcap(&tmp))
    })?;
    debug_assert_eq!(copy.span, s.span);
    let mut record = BTreeMap::new();
    record.insert(
        SERIALIZED_METADATA_KEY.to_string(),
        serialized_metadata.to_string(),
    );
    w.write_metadata(&Metadata {
        name: ROSBAG2_METADATA_RECORD.to_string(),
        metadata: record,
    })
    .map_err(BagError::mcap(&tmp))?;
    w.finish().map_err(BagError::mcap(&tmp))?;
    let file = w.into_inner().into_inner().map_err(|e| BagError::Io {
        path: tmp.clone(),
        source: e.into_error(),
    })?;
    file.sync_all().map_err(BagError::io(&tmp))
}

impl std::fmt::Display for RecoverReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for file in &self.files {
            let name = file.path.display();
            match &file.action {
                RecoverAction::KeptIntact => {
                    writeln!(f, "{name}: intact, kept ({} messages)", file.messages_kept)?
                }
                RecoverAction::Rewritten { damaged_copy } => writeln!(
                    f,
                    "{name}: rewritten with {} messages from {} intact chunks; \
                     {} bytes after the last intact record; original kept as {}",
                    file.messages_kept,
                    file.chunks_kept,
                    file.bytes_after_intact,
                    damaged_copy.display()
                )?,
                RecoverAction::Excluded { damaged_copy } => writeln!(
                    f,
                    "{name}: nothing readable, left out of the bag; original kept as {}",
                    damaged_copy.display()
                )?,
            }
            for d in &file.damage {
                writeln!(f, "  damage: {d}")?;
            }
        }
        let before = match &self.metadata_before {
            MetadataState::Present(_) => "rebuilt",
            MetadataState::Missing => "was missing, written",
            MetadataState::Unreadable(_) => "was unreadable, rewritten",
            MetadataState::NotABagDirectory => "written",
        };
        writeln!(
            f,
            "{}: {before}: {} messages in {} files",
            self.bag.join(crate::metadata::METADATA_FILE).display(),
            self.metadata.message_count,
            self.metadata.relative_file_paths.len()
        )
    }
}

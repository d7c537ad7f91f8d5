//! What a bag holds, read from its MCAP files (not trusted from metadata.yaml), with every
//! damage found named by file and byte offset.

use std::collections::BTreeMap;
use std::fmt;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use crate::BagError;
use crate::error::Damage;
use crate::metadata::{BagMetadata, METADATA_FILE, Span};
use crate::scan::{FileScan, MessageRec, scan_path};

/// The state of a bag's metadata.yaml.
#[derive(Debug, Clone, PartialEq)]
pub enum MetadataState {
    /// Present and parsed.
    Present(Box<BagMetadata>),
    /// No metadata.yaml in the directory.
    Missing,
    /// Present but not parseable.
    Unreadable(String),
    /// A single MCAP file was given, not a directory.
    NotABagDirectory,
}

/// The MCAP files of a bag and its metadata.
#[derive(Debug, Clone)]
pub(crate) struct BagFiles {
    pub files: Vec<PathBuf>,
    pub metadata: MetadataState,
    pub problems: Vec<String>,
}

/// The split index of `<run>_<n>.mcap`, for ordering.
fn split_index(name: &str) -> Option<u64> {
    let stem = name.strip_suffix(".mcap")?;
    let (_, n) = stem.rsplit_once('_')?;
    n.parse().ok()
}

/// Finds the files of the bag at `path` (a bag directory, or one `.mcap` file): those listed by
/// metadata.yaml, in its order, then any other `*.mcap` in the directory by split index.
pub(crate) fn locate(path: &Path) -> Result<BagFiles, BagError> {
    let meta = std::fs::metadata(path).map_err(BagError::io(path))?;
    if meta.is_file() {
        return Ok(BagFiles {
            files: vec![path.to_path_buf()],
            metadata: MetadataState::NotABagDirectory,
            problems: Vec::new(),
        });
    }
    let mut problems = Vec::new();
    let metadata = if path.join(METADATA_FILE).exists() {
        match BagMetadata::read(path) {
            Ok(m) => MetadataState::Present(Box::new(m)),
            Err(e) => {
                problems.push(e.to_string());
                MetadataState::Unreadable(e.to_string())
            }
        }
    } else {
        problems.push(format!(
            "{}: missing (run `sprl bag recover` to rebuild it)",
            path.join(METADATA_FILE).display()
        ));
        MetadataState::Missing
    };
    let mut files = Vec::new();
    if let MetadataState::Present(m) = &metadata {
        for rel in &m.relative_file_paths {
            let p = path.join(rel);
            if p.is_file() {
                files.push(p);
            } else {
                problems.push(format!(
                    "{}: listed in {METADATA_FILE} but missing",
                    p.display()
                ));
            }
        }
    }
    let mut others: Vec<(u64, String)> = Vec::new();
    for entry in std::fs::read_dir(path).map_err(BagError::io(path))? {
        let entry = entry.map_err(BagError::io(path))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if !name.ends_with(".mcap") || !entry.path().is_file() {
            continue;
        }
        if files
            .iter()
            .any(|f| f.file_name() == Some(entry.file_name().as_os_str()))
        {
            continue;
        }
        others.push((split_index(&name).unwrap_or(u64::MAX), name));
    }
    others.sort();
    for (_, name) in others {
        if matches!(metadata, MetadataState::Present(_)) {
            problems.push(format!(
                "{}: not listed in {METADATA_FILE}",
                path.join(&name).display()
            ));
        }
        files.push(path.join(name));
    }
    if files.is_empty() {
        return Err(BagError::NotABag {
            path: path.to_path_buf(),
            reason: "no .mcap files".to_string(),
        });
    }
    Ok(BagFiles {
        files,
        metadata,
        problems,
    })
}

/// One message as stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BagMessage<'a> {
    /// Topic name.
    pub topic: &'a str,
    /// Type name.
    pub type_name: &'a str,
    /// Per-topic sequence number given by the writer.
    pub sequence: u32,
    /// Receive time, ns since the epoch.
    pub log_time: u64,
    /// Send time, ns since the epoch.
    pub publish_time: u64,
    /// CDR bytes with their encapsulation header.
    pub data: &'a [u8],
}

/// One MCAP file of a bag.
#[derive(Debug, Clone, PartialEq)]
pub struct FileInfo {
    /// The file.
    pub path: PathBuf,
    /// Its size.
    pub size_bytes: u64,
    /// Whether it was finished (summary and footer present) and has no damage.
    pub complete: bool,
    /// MCAP header profile (`ros2` for rosbag2 bags).
    pub profile: Option<String>,
    /// Verified messages.
    pub message_count: u64,
    /// Verified chunks.
    pub chunk_count: u64,
    /// Everything before this byte offset is intact.
    pub intact_bytes: u64,
    /// Damage found, in file order.
    pub damage: Vec<Damage>,
}

/// One topic over all files.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicInfo {
    /// Topic name.
    pub name: String,
    /// Type name (the schema name).
    pub type_name: String,
    /// Message encoding (`cdr`).
    pub serialization_format: String,
    /// Verified messages.
    pub message_count: u64,
    /// Schema text (the `ros2msg` definition).
    pub definition: String,
    /// The channel's `offered_qos_profiles` YAML text.
    pub offered_qos_profiles: String,
}

/// What a bag holds.
#[derive(Debug, Clone, PartialEq)]
pub struct BagInfo {
    /// The bag directory (or file) inspected.
    pub path: PathBuf,
    /// Its MCAP files, in order.
    pub files: Vec<FileInfo>,
    /// Its topics, by name.
    pub topics: Vec<TopicInfo>,
    /// Verified messages in all files.
    pub message_count: u64,
    /// First and last log time (ns since the epoch), if any message.
    pub time_range: Option<(u64, u64)>,
    /// Total bytes of the MCAP files.
    pub size_bytes: u64,
    /// metadata.yaml.
    pub metadata: MetadataState,
    /// Problems beyond file damage: missing or disagreeing metadata, unlisted files, a wrong
    /// profile.
    pub problems: Vec<String>,
}

/// A scanned message as handed out, with its channel's topic and schema name.
fn bag_message<'a>(scan: &'a FileScan, m: &'a MessageRec) -> BagMessage<'a> {
    let channel = &scan.channels[&m.channel_id];
    BagMessage {
        topic: &channel.topic,
        type_name: scan
            .schemas
            .get(&channel.schema_id)
            .map_or("", |x| x.name.as_str()),
        sequence: m.sequence,
        log_time: m.log_time,
        publish_time: m.publish_time,
        data: &m.data,
    }
}

impl BagInfo {
    /// Reads every file of the bag at `path` (a bag directory or one `.mcap` file), verifying
    /// chunk and data CRCs. Damage does not make this fail: it is reported in
    /// [`FileInfo::damage`]; see [`BagInfo::check`].
    pub fn read(path: impl AsRef<Path>) -> Result<Self, BagError> {
        Self::read_with_messages(path, |_| {})
    }

    /// Like [`BagInfo::read`], and hands every verified message to `on_message`, file by file
    /// in file order (log-time order within a file as written by [`crate::BagWriter`]).
    /// Messages of a damaged chunk are never handed out.
    pub fn read_with_messages(
        path: impl AsRef<Path>,
        mut on_message: impl FnMut(BagMessage<'_>),
    ) -> Result<Self, BagError> {
        let located = locate(path.as_ref())?;
        let mut scans = Vec::new();
        for f in &located.files {
            scans.push(scan_path(f, |scan, m| {
                on_message(bag_message(scan, m));
                Ok(())
            })?);
        }
        Ok(Self::from_scans(path.as_ref(), located, &scans))
    }

    /// Hands every verified message of the bag at `path` to `on_message` as
    /// [`BagInfo::read_with_messages`] does (file by file, in file order; a damaged chunk's
    /// messages never), without building the bag's summary, until `on_message` returns
    /// `ControlFlow::Break`, which this returns then. Holds one chunk at a time.
    pub fn stream_messages(
        path: impl AsRef<Path>,
        mut on_message: impl FnMut(BagMessage<'_>) -> ControlFlow<()>,
    ) -> Result<ControlFlow<()>, BagError> {
        let located = locate(path.as_ref())?;
        for f in &located.files {
            let scanned = scan_path(f, |scan, m| match on_message(bag_message(scan, m)) {
                ControlFlow::Continue(()) => Ok(()),
                ControlFlow::Break(()) => Err(BagError::StoppedByCaller),
            });
            match scanned {
                Ok(_) => {}
                Err(BagError::StoppedByCaller) => return Ok(ControlFlow::Break(())),
                Err(e) => return Err(e),
            }
        }
        Ok(ControlFlow::Continue(()))
    }

    pub(crate) fn from_scans(path: &Path, located: BagFiles, scans: &[FileScan]) -> Self {
        let mut problems = located.problems;
        match crate::lock::state(path) {
            crate::lock::LockState::Free => {}
            crate::lock::LockState::Held(pid) => problems.push(format!(
                "being recorded by process {pid} (counts still growing)"
            )),
            crate::lock::LockState::Stale(pid) => problems.push(format!(
                "the recorder (process {pid}) died without finishing: run `sprl bag recover`"
            )),
        }
        let mut topics: BTreeMap<String, TopicInfo> = BTreeMap::new();
        let mut total = Span::default();
        for s in scans {
            total.merge(&s.span);
            if s.profile
                .as_deref()
                .is_some_and(|p| p != crate::writer::PROFILE)
            {
                problems.push(format!(
                    "{}: MCAP profile {:?}, not \"ros2\"",
                    s.path.display(),
                    s.profile.as_deref().unwrap_or("")
                ));
            }
            for (id, c) in &s.channels {
                let count = s.per_channel.get(id).map_or(0, |sp| sp.count);
                let schema = s.schemas.get(&c.schema_id);
                let t = topics.entry(c.topic.clone()).or_insert_with(|| TopicInfo {
                    name: c.topic.clone(),
                    type_name: schema.map(|x| x.name.clone()).unwrap_or_default(),
                    serialization_format: c.message_encoding.clone(),
                    message_count: 0,
                    definition: schema
                        .map(|x| String::from_utf8_lossy(&x.data).into_owned())
                        .unwrap_or_default(),
                    offered_qos_profiles: c
                        .metadata
                        .get(crate::writer::QOS_KEY)
                        .cloned()
                        .unwrap_or_default(),
                });
                t.message_count += count;
            }
        }
        if let MetadataState::Present(m) = &located.metadata {
            if m.message_count != total.count {
                problems.push(format!(
                    "{METADATA_FILE} says {} messages, the files hold {} \
                     (run `sprl bag recover` to rebuild it)",
                    m.message_count, total.count
                ));
            }
            for t in &m.topics_with_message_count {
                let found = topics
                    .get(&t.topic_metadata.name)
                    .map_or(0, |x| x.message_count);
                if found != t.message_count {
                    problems.push(format!(
                        "{METADATA_FILE}: topic {} has {} messages, the files hold {found}",
                        t.topic_metadata.name, t.message_count
                    ));
                }
            }
        }
        let files: Vec<FileInfo> = scans
            .iter()
            .map(|s| FileInfo {
                path: s.path.clone(),
                size_bytes: s.size,
                complete: s.complete,
                profile: s.profile.clone(),
                message_count: s.span.count,
                chunk_count: s.chunks,
                intact_bytes: s.intact_end,
                damage: s.damage.clone(),
            })
            .collect();
        Self {
            path: path.to_path_buf(),
            size_bytes: files.iter().map(|f| f.size_bytes).sum(),
            files,
            topics: topics.into_values().collect(),
            message_count: total.count,
            time_range: total.times,
            metadata: located.metadata,
            problems,
        }
    }

    /// Last minus first log time, nanoseconds.
    pub fn duration_ns(&self) -> u64 {
        self.time_range.map_or(0, |(a, b)| b - a)
    }

    /// The first damage of any file, as an error naming the file and the byte offset.
    pub fn check(&self) -> Result<(), BagError> {
        for f in &self.files {
            if let Some(d) = f.damage.first() {
                return Err(BagError::Damaged {
                    path: f.path.clone(),
                    damage: d.clone(),
                });
            }
        }
        Ok(())
    }

    /// No damage and no problems.
    pub fn is_sound(&self) -> bool {
        self.problems.is_empty() && self.files.iter().all(|f| f.damage.is_empty())
    }

    /// Checks that every recorded topic of a type in `known` (type name, full definition)
    /// was recorded with exactly that definition: a bag of another message version is an
    /// error naming the topic, the type and the first line that differs. Types not in `known`
    /// are not checked.
    pub fn check_definitions(&self, known: &[(&str, &str)]) -> Result<(), BagError> {
        for t in &self.topics {
            let Some((_, want)) = known.iter().find(|(name, _)| *name == t.type_name) else {
                continue;
            };
            if t.definition.trim_end() == want.trim_end() {
                continue;
            }
            let (line, recorded, current) = first_difference(&t.definition, want);
            return Err(BagError::DefinitionMismatch {
                topic: t.name.clone(),
                type_name: t.type_name.clone(),
                line,
                recorded,
                current,
            });
        }
        Ok(())
    }

    /// The topic of this name.
    pub fn topic(&self, name: &str) -> Option<&TopicInfo> {
        self.topics.iter().find(|t| t.name == name)
    }
}

/// 1-based number and text of the first differing line (empty text past the end).
fn first_difference(a: &str, b: &str) -> (usize, String, String) {
    let (mut la, mut lb) = (a.lines(), b.lines());
    for n in 1.. {
        match (la.next(), lb.next()) {
            (Some(x), Some(y)) if x == y => continue,
            (None, None) => return (n, String::new(), String::new()),
            (x, y) => {
                return (
                    n,
                    x.unwrap_or_default().to_string(),
                    y.unwrap_or_default().to_string(),
                );
            }
        }
    }
    unreachable!("the loop returns")
}

fn human_size(bytes: u64) -> String {
    const UNITS: [&str; 4] = ["B", "KiB", "MiB", "GiB"];
    let mut v = bytes as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{bytes} B")
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

impl fmt::Display for BagInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "Bag:               {}", self.path.display())?;
        for (i, file) in self.files.iter().enumerate() {
            let label = if i == 0 { "Files:" } else { "" };
            let name = file.path.file_name().map_or_else(
                || file.path.display().to_string(),
                |n| n.to_string_lossy().into(),
            );
            let state = if file.complete {
                "complete".to_string()
            } else {
                format!("INCOMPLETE, intact up to byte {}", file.intact_bytes)
            };
            writeln!(
                f,
                "{label:<19}{name} ({}, {} messages, {} chunks, {state})",
                human_size(file.size_bytes),
                file.message_count,
                file.chunk_count
            )?;
        }
        writeln!(f, "Bag size:          {}", human_size(self.size_bytes))?;
        writeln!(f, "Storage id:        mcap")?;
        let ns = self.duration_ns();
        writeln!(
            f,
            "Duration:          {}.{:09}s",
            ns / 1_000_000_000,
            ns % 1_000_000_000
        )?;
        if let Some((a, b)) = self.time_range {
            writeln!(f, "Start:             {a} ns")?;
            writeln!(f, "End:               {b} ns")?;
        }
        writeln!(f, "Messages:          {}", self.message_count)?;
        for (i, t) in self.topics.iter().enumerate() {
            let label = if i == 0 { "Topic information:" } else { "" };
            writeln!(
                f,
                "{label:<19}Topic: {} | Type: {} | Count: {} | Serialization Format: {}",
                t.name, t.type_name, t.message_count, t.serialization_format
            )?;
        }
        for file in &self.files {
            for d in &file.damage {
                writeln!(f, "DAMAGE:            {}: {d}", file.path.display())?;
            }
        }
        for p in &self.problems {
            writeln!(f, "PROBLEM:           {p}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::split_index;

    #[test]
    fn split_indices() {
        assert_eq!(split_index("run_a_0.mcap"), Some(0));
        assert_eq!(split_index("run_12.mcap"), Some(12));
        assert_eq!(split_index("run.mcap"), None);
        assert_eq!(split_index("run_0.mcap.damaged"), None);
    }
}

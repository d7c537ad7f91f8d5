//! Property tests of the MCAP scanner and recovery on hostile files: random bytes (behind the
//! MCAP magic or not), and a finished bag with a byte replaced, cut short, overwritten or a word
//! set to 2^31 (`tests/fuzz_support`). Properties: no panic, no hang, no abort; every damage
//! found lies within the file; only messages that were recorded are ever handed out;
//! `recover` keeps every message that verified before, leaves a bag that verifies, and a second
//! `recover` changes nothing. `PROPTEST_CASES` sets the cases per property (README, "Fuzzing").
//! Also the regression tests of the hostile chunks that made the mcap crate's chunk reader
//! reserve a terabyte.

mod common;
#[path = "../../tests/fuzz_support/mod.rs"]
mod fuzz_support;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use common::*;
use fuzz_support::{check, mutation};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use sprl_rosbag::{BagInfo, BagWriter, BagWriterOptions, DamageKind, RecoverAction, recover};

/// Cases per property in CI.
const CASES: u32 = 150;

/// A unique scratch directory path (not created) for one case: in `/dev/shm` where there is
/// one (a case writes and rewrites a bag: ten times faster in memory than on this machine's
/// disk), else in the temp dir.
fn scratch(name: &str) -> PathBuf {
    let shm = Path::new("/dev/shm");
    if shm.is_dir() {
        static N: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        shm.join(format!("sprl-bag-fuzz-{}-{n}", std::process::id()))
            .join(name)
    } else {
        common::scratch(name)
    }
}

/// A message as (topic, log time, bytes).
type Seen = BTreeSet<(String, u64, Vec<u8>)>;

/// A finished demo bag of small chunks (its directory name, metadata.yaml and file bytes),
/// and every message it holds.
fn demo() -> &'static (Vec<u8>, Vec<u8>, Seen) {
    static DEMO: OnceLock<(Vec<u8>, Vec<u8>, Seen)> = OnceLock::new();
    DEMO.get_or_init(|| {
        let dir = scratch("fuzz");
        let mut bag = BagWriter::create(
            &dir,
            BagWriterOptions {
                chunk_size: 600,
                ..BagWriterOptions::default()
            },
        )
        .unwrap();
        let demo = Demo::add(&mut bag);
        for i in 0..3 {
            demo.record_iteration(&mut bag, i);
        }
        bag.finish().unwrap();
        let metadata = std::fs::read(dir.join("metadata.yaml")).unwrap();
        let file = std::fs::read(dir.join("fuzz_0.mcap")).unwrap();
        let seen = messages(&dir).unwrap();
        remove(&dir);
        assert_eq!(seen.len(), 3 * (EPISODES as usize + 1));
        (metadata, file, seen)
    })
}

/// Every verified message of the bag at `path`.
fn messages(path: &Path) -> Result<Seen, sprl_rosbag::BagError> {
    let mut seen = Seen::new();
    BagInfo::read_with_messages(path, |m| {
        seen.insert((m.topic.to_string(), m.log_time, m.data.to_vec()));
    })?;
    Ok(seen)
}

/// A fresh bag directory holding `file` as its only file, with the demo's metadata.yaml.
fn bag_dir(file: &[u8]) -> PathBuf {
    let dir = scratch("fuzz");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("metadata.yaml"), &demo().0).unwrap();
    std::fs::write(dir.join("fuzz_0.mcap"), file).unwrap();
    dir
}

/// The damage found in `info` lies within its files; its labels.
fn damage_within(info: &BagInfo) -> Result<String, TestCaseError> {
    let mut kinds = BTreeSet::new();
    for f in &info.files {
        for d in &f.damage {
            prop_assert!(
                d.offset <= f.size_bytes,
                "{} beyond {} bytes",
                d,
                f.size_bytes
            );
            let kind = format!("{:?}", d.kind);
            kinds.insert(
                kind.split([' ', '{', '('])
                    .next()
                    .unwrap_or("?")
                    .to_string(),
            );
        }
    }
    Ok(if kinds.is_empty() {
        "sound".to_string()
    } else {
        kinds.into_iter().collect::<Vec<_>>().join("+")
    })
}

fn remove(dir: &Path) {
    let _ = std::fs::remove_dir_all(dir.parent().unwrap_or(dir));
}

#[test]
fn random_bytes_are_damage_not_a_crash() {
    let body = proptest::collection::vec(any::<u8>(), 0..400);
    let file = prop_oneof![
        body.clone()
            .prop_map(|b| [mcap::MAGIC.to_vec(), b].concat()),
        body,
    ];
    check("mcap: random bytes", CASES, file, |bytes| {
        let dir = scratch("random");
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("random.mcap");
        std::fs::write(&path, &bytes).unwrap();
        let info = BagInfo::read(&path).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!(!info.is_sound(), "random bytes read as a sound bag");
        prop_assert_eq!(info.message_count, 0);
        let label = damage_within(&info)?;
        remove(&dir);
        Ok(label)
    });
}

#[test]
fn a_damaged_bag_recovers_every_message_that_verified() {
    check(
        "mcap: damaged bag, read and recover",
        CASES,
        mutation(),
        |m| {
            let (_, file, recorded) = demo();
            let damaged = m.apply(file);
            let dir = bag_dir(&damaged);
            let info = BagInfo::read(&dir).map_err(|e| TestCaseError::fail(e.to_string()))?;
            let label = damage_within(&info)?;
            let before = messages(&dir).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert!(
                before.is_subset(recorded),
                "a message that was never recorded was handed out"
            );
            let report = recover(&dir).map_err(|e| TestCaseError::fail(e.to_string()))?;
            if report
                .files
                .iter()
                .all(|f| matches!(f.action, RecoverAction::Excluded { .. }))
            {
                // Nothing readable, not even the MCAP header: the file is set aside and the
                // directory holds no bag any more.
                prop_assert!(before.is_empty(), "an excluded file had verified messages");
                prop_assert!(dir.join("fuzz_0.mcap.damaged").exists());
                remove(&dir);
                return Ok(format!("{label} -> excluded"));
            }
            let after = BagInfo::read(&dir).map_err(|e| TestCaseError::fail(e.to_string()))?;
            after
                .check()
                .map_err(|e| TestCaseError::fail(format!("after recover: {e}")))?;
            let kept = messages(&dir).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(
                &kept,
                &before,
                "recover kept {} messages of the {} that verified",
                kept.len(),
                before.len()
            );
            let again = recover(&dir).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert!(!again.changed_files(), "a second recover changed files");
            let action = match &report.files.first().map(|f| &f.action) {
                Some(RecoverAction::KeptIntact) => "kept",
                Some(RecoverAction::Rewritten { .. }) => "rewritten",
                Some(RecoverAction::Excluded { .. }) => "excluded",
                None => "no file",
            };
            remove(&dir);
            Ok(format!("{label} -> {action}"))
        },
    );
}

fn record(opcode: u8, body: &[u8]) -> Vec<u8> {
    let mut v = vec![opcode];
    v.extend((body.len() as u64).to_le_bytes());
    v.extend(body);
    v
}

fn string(s: &str) -> Vec<u8> {
    let mut v = (s.len() as u32).to_le_bytes().to_vec();
    v.extend(s.as_bytes());
    v
}

/// An MCAP file of a header and one chunk (no summary) with `content` compressed as
/// `compression`, declaring `declared` bytes uncompressed.
fn one_chunk(compression: &str, content: &[u8], declared: u64) -> Vec<u8> {
    let data = match compression {
        "zstd" => zstd::encode_all(content, 0).unwrap(),
        _ => content.to_vec(),
    };
    let mut chunk = Vec::new();
    chunk.extend(0u64.to_le_bytes());
    chunk.extend(0u64.to_le_bytes());
    chunk.extend(declared.to_le_bytes());
    chunk.extend(0u32.to_le_bytes());
    chunk.extend(string(compression));
    chunk.extend((data.len() as u64).to_le_bytes());
    chunk.extend(&data);
    let mut file = mcap::MAGIC.to_vec();
    file.extend(record(0x01, &[string("ros2"), string("fuzz")].concat()));
    file.extend(record(0x06, &chunk));
    file
}

/// The chunk damage `BagInfo` reports for `file`.
fn chunk_damage(name: &str, file: &[u8]) -> String {
    let dir = scratch(name);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.mcap"));
    std::fs::write(&path, file).unwrap();
    let info = BagInfo::read(&path).unwrap();
    remove(&dir);
    info.files[0]
        .damage
        .iter()
        .find_map(|d| match &d.kind {
            DamageKind::BadChunk { reason } => Some(format!("{reason} (at {})", d.offset)),
            _ => None,
        })
        .unwrap_or_else(|| panic!("{name}: no chunk damage in {:?}", info.files[0].damage))
}

/// Regression: a record header inside a zstd chunk claiming 2^40 bytes made the mcap crate's
/// `ChunkReader` reserve 1 TiB (the test process aborted); an uncompressed chunk's record of
/// 2^64 - 1 bytes overflowed its length arithmetic; a chunk declaring 2^40 bytes uncompressed
/// would be allocated as declared.
#[test]
fn hostile_chunks_are_damage_not_an_abort() {
    let mut huge = vec![0x05u8];
    huge.extend((1u64 << 40).to_le_bytes());
    huge.extend([0u8; 16]);
    let reason = chunk_damage(
        "zstd-huge-record",
        &one_chunk("zstd", &huge, huge.len() as u64),
    );
    assert!(
        reason.contains(
            "record at byte 0 of the chunk (opcode 0x05) claims 1099511627776 bytes, 16 remain"
        ),
        "{reason}"
    );
    let mut endless = vec![0x05u8];
    endless.extend(u64::MAX.to_le_bytes());
    endless.extend([0u8; 16]);
    let reason = chunk_damage(
        "plain-endless-record",
        &one_chunk("", &endless, endless.len() as u64),
    );
    assert!(
        reason.contains("claims 18446744073709551615 bytes"),
        "{reason}"
    );
    let reason = chunk_damage("zstd-huge-declared", &one_chunk("zstd", &huge, 1 << 40));
    assert!(
        reason.contains("declares 1099511627776 bytes uncompressed"),
        "{reason}"
    );
    let reason = chunk_damage("zstd-short", &one_chunk("zstd", &huge, 1 << 20));
    assert!(
        reason.contains("decompresses to 25 bytes, its header declares 1048576"),
        "{reason}"
    );
    let reason = chunk_damage("unknown-compression", &one_chunk("brotli", &huge, 25));
    assert!(
        reason.contains("unsupported chunk compression \"brotli\""),
        "{reason}"
    );
}

/// Regression: a file whose first record (the MCAP header) is damaged was "nothing
/// readable" to `recover`, which set it aside whole, losing every message of its intact
/// chunks (found by the property above: one byte set to 0).
#[test]
fn a_damaged_header_record_loses_no_message() {
    let (_, file, recorded) = demo();
    let mut damaged = file.clone();
    // The header record's profile string length, right after its opcode and record length.
    damaged[8 + 9..8 + 13].copy_from_slice(&u32::MAX.to_le_bytes());
    let dir = bag_dir(&damaged);
    let info = BagInfo::read(&dir).unwrap();
    assert!(
        matches!(
            info.files[0].damage[0].kind,
            DamageKind::BadRecord { opcode: 0x01, .. }
        ),
        "{:?}",
        info.files[0].damage
    );
    assert_eq!(info.files[0].damage[0].offset, 8);
    assert_eq!(&messages(&dir).unwrap(), recorded);
    let report = recover(&dir).unwrap();
    assert!(
        matches!(report.files[0].action, RecoverAction::Rewritten { .. }),
        "{report}"
    );
    assert_eq!(report.files[0].messages_kept, recorded.len() as u64);
    BagInfo::read(&dir).unwrap().check().unwrap();
    assert_eq!(&messages(&dir).unwrap(), recorded);
    remove(&dir);
}

//! A bag cut at every chunk boundary and in the middle of every chunk (what a SIGKILL leaves),
//! or with a corrupted chunk: `BagInfo` names the file and the byte offset, `recover` keeps
//! every message of every intact chunk, keeps the original bytes aside, and a second
//! `recover` changes nothing.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use sprl_rosbag::{
    BagInfo, BagMetadata, BagWriter, BagWriterOptions, DamageKind, RecoverAction, recover,
};

const ITERATIONS: u32 = 12;

/// A finished demo bag with many small chunks; returns its directory and file.
fn finished_bag(name: &str) -> (PathBuf, PathBuf) {
    let dir = scratch(name);
    let mut bag = BagWriter::create(
        &dir,
        BagWriterOptions {
            chunk_size: 1500,
            ..BagWriterOptions::default()
        },
    )
    .unwrap();
    let demo = Demo::add(&mut bag);
    for i in 0..ITERATIONS {
        demo.record_iteration(&mut bag, i);
    }
    bag.finish().unwrap();
    let file = dir.join(format!("{name}_0.mcap"));
    (dir, file)
}

/// (chunk start offset, chunk record length, messages in that chunk), from the mcap crate's
/// own summary reader.
fn chunks(file: &Path) -> Vec<(u64, u64, usize)> {
    let bytes = std::fs::read(file).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    summary
        .chunk_indexes
        .iter()
        .map(|c| {
            let n = summary.stream_chunk(&bytes, c).unwrap().count();
            (c.chunk_start_offset, c.chunk_length, n)
        })
        .collect()
}

/// Offset of the data end record: where the data section stops.
fn data_end_offset(file: &Path) -> u64 {
    let bytes = std::fs::read(file).unwrap();
    let footer = mcap::read::footer(&bytes).unwrap();
    // The data end record (opcode 0x0f, length 4) sits right before the summary.
    let end = footer.summary_start - 13;
    assert_eq!(bytes[end as usize], 0x0f);
    end
}

/// A copy of the bag directory with its file cut to `len` bytes.
fn truncated_copy(dir: &Path, file: &Path, len: u64, tag: &str, keep_metadata: bool) -> PathBuf {
    let name = dir.file_name().unwrap();
    let copy = dir.parent().unwrap().join(tag).join(name);
    std::fs::create_dir_all(&copy).unwrap();
    let bytes = std::fs::read(file).unwrap();
    std::fs::write(copy.join(file.file_name().unwrap()), &bytes[..len as usize]).unwrap();
    if keep_metadata {
        std::fs::copy(dir.join("metadata.yaml"), copy.join("metadata.yaml")).unwrap();
    }
    copy
}

/// Recovers `bag` and checks it now holds exactly the first `kept` messages of the demo, reads
/// clean, and keeps the original bytes; a second recover is a no-op.
fn recover_and_check(bag: &Path, file_name: &str, original: &[u8], kept: usize) {
    let report = recover(bag).unwrap();
    assert_eq!(report.files.len(), 1);
    let f = &report.files[0];
    let RecoverAction::Rewritten { damaged_copy } = &f.action else {
        panic!("expected a rewrite, got {:?}", f.action);
    };
    assert_eq!(
        std::fs::read(damaged_copy).unwrap(),
        original,
        "original bytes kept"
    );
    assert_eq!(f.messages_kept as usize, kept);
    let (info, got) = read_all(bag);
    assert!(info.is_sound(), "after recover:\n{info}");
    assert!(info.files[0].complete);
    let want = expected_messages(ITERATIONS);
    assert_eq!(got.len(), kept);
    for (g, w) in got.iter().zip(&want) {
        assert_eq!((g.0.as_str(), g.1, &g.2), (w.0, w.1, &w.2));
    }
    let m = BagMetadata::read(bag).unwrap();
    assert_eq!(m.message_count as usize, kept);
    assert_eq!(m.relative_file_paths, vec![file_name.to_string()]);
    let per_topic: u64 = m
        .topics_with_message_count
        .iter()
        .map(|t| t.message_count)
        .sum();
    assert_eq!(per_topic as usize, kept);
    // Idempotent.
    let again = recover(bag).unwrap();
    assert_eq!(again.files[0].action, RecoverAction::KeptIntact);
    assert_eq!(again.metadata, m);
}

#[test]
fn cut_at_every_chunk_boundary() {
    let (dir, file) = finished_bag("boundary");
    let chunks = chunks(&file);
    assert!(chunks.len() >= 8, "want many chunks, got {}", chunks.len());
    let file_name = file.file_name().unwrap().to_str().unwrap().to_string();
    // Cutting at chunk k's start keeps chunks 0..k; the data end offset keeps all of them.
    let mut cuts: Vec<(u64, usize)> = Vec::new();
    let mut before = 0;
    for (start, _, n) in &chunks {
        cuts.push((*start, before));
        before += n;
    }
    cuts.push((data_end_offset(&file), before));
    for (k, (cut, kept)) in cuts.into_iter().enumerate() {
        let bag = truncated_copy(&dir, &file, cut, &format!("boundary-{k}"), k % 2 == 0);
        let info = BagInfo::read(&bag).unwrap();
        let f = &info.files[0];
        assert!(!f.complete);
        assert_eq!(f.message_count as usize, kept, "cut {k} at {cut}");
        assert_eq!(f.intact_bytes, cut);
        assert_eq!(f.damage.len(), 1, "{:?}", f.damage);
        assert_eq!(f.damage[0].kind, DamageKind::EndsWithoutSummary);
        assert_eq!(f.damage[0].offset, cut);
        let err = info.check().unwrap_err().to_string();
        assert!(
            err.contains(&file_name) && err.contains(&format!("byte offset {cut}")),
            "{err}"
        );
        if k % 2 == 0 {
            // The stale metadata.yaml claims more than the file holds (except when all is kept).
            assert_eq!(
                !info.problems.is_empty(),
                kept < 12 * 21,
                "{:?}",
                info.problems
            );
        } else {
            assert!(
                info.problems.iter().any(|p| p.contains("missing")),
                "{:?}",
                info.problems
            );
        }
        let original = std::fs::read(bag.join(&file_name)).unwrap();
        recover_and_check(&bag, &file_name, &original, kept);
    }
}

#[test]
fn cut_in_the_middle_of_every_chunk() {
    let (dir, file) = finished_bag("midchunk");
    let file_name = file.file_name().unwrap().to_str().unwrap().to_string();
    let mut before = 0;
    for (k, (start, len, n)) in chunks(&file).into_iter().enumerate() {
        for (j, cut) in [start + 1, start + 9 + 3, start + len / 2, start + len - 1]
            .into_iter()
            .enumerate()
        {
            let bag = truncated_copy(&dir, &file, cut, &format!("mid-{k}-{j}"), false);
            let info = BagInfo::read(&bag).unwrap();
            let f = &info.files[0];
            assert_eq!(f.message_count as usize, before, "chunk {k} cut at {cut}");
            assert_eq!(f.intact_bytes, start);
            assert_eq!(f.damage[0].offset, start, "{:?}", f.damage);
            match &f.damage[0].kind {
                DamageKind::TruncatedRecordHeader { available } => {
                    assert_eq!(*available, cut - start)
                }
                DamageKind::TruncatedRecord { opcode, .. } => assert_eq!(*opcode, 0x06),
                other => panic!("unexpected {other:?}"),
            }
            let original = std::fs::read(bag.join(&file_name)).unwrap();
            recover_and_check(&bag, &file_name, &original, before);
        }
        before += n;
    }
}

#[test]
fn cut_in_the_summary_keeps_every_message() {
    let (dir, file) = finished_bag("summary");
    let file_name = file.file_name().unwrap().to_str().unwrap().to_string();
    let size = std::fs::metadata(&file).unwrap().len();
    let end = data_end_offset(&file);
    for (j, cut) in [end + 13, end + 13 + (size - end - 13) / 2, size - 1]
        .into_iter()
        .enumerate()
    {
        let bag = truncated_copy(&dir, &file, cut, &format!("summary-{j}"), true);
        let info = BagInfo::read(&bag).unwrap();
        assert_eq!(info.message_count, u64::from(ITERATIONS) * 21);
        assert!(!info.files[0].complete);
        assert!(!info.files[0].damage.is_empty());
        let original = std::fs::read(bag.join(&file_name)).unwrap();
        recover_and_check(&bag, &file_name, &original, ITERATIONS as usize * 21);
    }
}

/// A byte of the summary section changed after the bag was written (a statistics count, an
/// index offset: what a reader that trusts the index would act on) breaks the footer's
/// summary CRC: the file is named damaged at the footer, and `recover` rewrites its summary
/// from the data, keeping every message.
#[test]
fn a_changed_summary_fails_its_crc_and_recover_rebuilds_it() {
    let (dir, file) = finished_bag("summary-crc");
    let file_name = file.file_name().unwrap().to_str().unwrap().to_string();
    let bytes = std::fs::read(&file).unwrap();
    let footer = mcap::read::footer(&bytes).unwrap();
    assert_ne!(footer.summary_crc, 0, "the writer stores a summary CRC");
    // The first summary record's last byte, well inside the summary section.
    let at = footer.summary_start as usize + 20;
    let bag = truncated_copy(&dir, &file, bytes.len() as u64, "summary-crc-copy", true);
    let mut changed = bytes.clone();
    changed[at] ^= 0x01;
    std::fs::write(bag.join(&file_name), &changed).unwrap();
    let info = BagInfo::read(&bag).unwrap();
    let damage = &info.files[0].damage;
    assert!(
        damage
            .iter()
            .any(|d| matches!(d.kind, DamageKind::BadSummaryCrc { saved, .. } if saved == footer.summary_crc)),
        "{info}"
    );
    assert!(!info.is_sound());
    assert!(
        info.to_string().contains("summary section CRC mismatch"),
        "{info}"
    );
    recover_and_check(&bag, &file_name, &changed, ITERATIONS as usize * 21);
    // The untouched bag is sound.
    assert!(BagInfo::read(&dir).unwrap().is_sound());
}

#[test]
fn corrupted_chunk_is_named_and_the_rest_kept() {
    let (dir, file) = finished_bag("corrupt");
    let file_name = file.file_name().unwrap().to_str().unwrap().to_string();
    let chunks = chunks(&file);
    let (start, len, lost) = chunks[3];
    let bag = truncated_copy(
        &dir,
        &file,
        std::fs::metadata(&file).unwrap().len(),
        "corrupt",
        true,
    );
    let path = bag.join(&file_name);
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[(start + len - 20) as usize] ^= 0x5a;
    std::fs::write(&path, &bytes).unwrap();
    let info = BagInfo::read(&bag).unwrap();
    let f = &info.files[0];
    assert!(!f.complete);
    assert!(
        matches!(f.damage[0].kind, DamageKind::BadChunk { .. }),
        "{:?}",
        f.damage
    );
    assert_eq!(f.damage[0].offset, start);
    let total = ITERATIONS as usize * 21;
    assert_eq!(f.message_count as usize, total - lost);
    let err = info.check().unwrap_err().to_string();
    assert!(err.contains(&format!("byte offset {start}")), "{err}");

    let report = recover(&bag).unwrap();
    assert_eq!(report.files[0].messages_kept as usize, total - lost);
    let (after, got) = read_all(&bag);
    assert!(after.is_sound(), "{after}");
    // Everything but chunk 3's messages, in order.
    let first_lost: usize = chunks[..3].iter().map(|c| c.2).sum();
    let mut want = expected_messages(ITERATIONS);
    want.drain(first_lost..first_lost + lost);
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(&want) {
        assert_eq!((g.1, &g.2), (w.1, &w.2));
    }
}

#[test]
fn no_header_left_is_named_and_excluded() {
    let (dir, file) = finished_bag("nothing");
    for (j, cut) in [0u64, 5].into_iter().enumerate() {
        let bag = truncated_copy(&dir, &file, cut, &format!("nothing-{j}"), false);
        let info = BagInfo::read(&bag).unwrap();
        assert_eq!(info.files[0].damage[0].kind, DamageKind::BadMagic);
        assert_eq!(info.files[0].damage[0].offset, 0);
        let report = recover(&bag).unwrap();
        assert!(matches!(
            report.files[0].action,
            RecoverAction::Excluded { .. }
        ));
        assert!(report.metadata.relative_file_paths.is_empty());
    }
}

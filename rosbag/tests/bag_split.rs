//! Past `max_file_size` the writer starts `<run>_1.mcap`, `<run>_2.mcap`...: each file is a
//! complete bag file of its own (schemas, channels, summary, `rosbag2` record), metadata.yaml
//! lists them in order with per-file counts, and reading the directory gives every message in
//! order. A cut last file recovers without touching the earlier ones.

mod common;

use common::*;
use sprl_rosbag::{BagInfo, BagMetadata, BagWriter, BagWriterOptions, RecoverAction, recover};

const ITERATIONS: u32 = 30;

fn split_bag(name: &str) -> std::path::PathBuf {
    let dir = scratch(name);
    let mut bag = BagWriter::create(
        &dir,
        BagWriterOptions {
            chunk_size: 2048,
            max_file_size: Some(6 * 1024),
            ..BagWriterOptions::default()
        },
    )
    .unwrap();
    let demo = Demo::add(&mut bag);
    for i in 0..ITERATIONS {
        demo.record_iteration(&mut bag, i);
    }
    let m = bag.finish().unwrap();
    assert!(
        m.relative_file_paths.len() >= 3,
        "{:?}",
        m.relative_file_paths
    );
    dir
}

#[test]
fn split_files_are_listed_and_read_in_order() {
    let dir = split_bag("split");
    let m = BagMetadata::read(&dir).unwrap();
    let names: Vec<String> = (0..m.relative_file_paths.len())
        .map(|i| format!("split_{i}.mcap"))
        .collect();
    assert_eq!(m.relative_file_paths, names);
    assert_eq!(m.files.len(), names.len());
    let total = u64::from(ITERATIONS) * 21;
    assert_eq!(m.message_count, total);
    assert_eq!(m.files.iter().map(|f| f.message_count).sum::<u64>(), total);
    assert_eq!(m.files[0].starting_time.nanoseconds_since_epoch, T0);
    for w in m.files.windows(2) {
        let end = w[0].starting_time.nanoseconds_since_epoch + w[0].duration.nanoseconds;
        assert!(end < w[1].starting_time.nanoseconds_since_epoch);
    }

    let (info, got) = read_all(&dir);
    assert!(info.is_sound(), "{info}");
    let want = expected_messages(ITERATIONS);
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(&want) {
        assert_eq!((g.0.as_str(), g.1, &g.2), (w.0, w.1, &w.2));
    }
    // Each file stands alone: both topics, its share of the messages, its own rosbag2 record.
    for (name, f) in names.iter().zip(&m.files) {
        let path = dir.join(name);
        let single = BagInfo::read(&path).unwrap();
        assert_eq!(single.message_count, f.message_count);
        assert_eq!(single.topics.len(), 2, "{name}");
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert_eq!(summary.metadata_indexes.len(), 1);
        assert_eq!(summary.metadata_indexes[0].name, "rosbag2");
        // Split only past the limit; overshoot: the last chunk, the summary and the rosbag2
        // record (whose YAML alone is about 2.5 KiB here).
        if name != names.last().unwrap() {
            assert!(bytes.len() >= 6 * 1024, "{name}: {} bytes", bytes.len());
        }
        assert!(bytes.len() < 12 * 1024, "{name}: {} bytes", bytes.len());
    }
}

#[test]
fn cut_last_split_file_recovers_alone() {
    let dir = split_bag("splitcut");
    let m = BagMetadata::read(&dir).unwrap();
    let last = dir.join(m.relative_file_paths.last().unwrap());
    let bytes = std::fs::read(&last).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let c = &summary.chunk_indexes[summary.chunk_indexes.len() / 2];
    let in_earlier_chunks: usize = summary
        .chunk_indexes
        .iter()
        .take_while(|x| x.chunk_start_offset < c.chunk_start_offset)
        .map(|x| summary.stream_chunk(&bytes, x).unwrap().count())
        .sum();
    let cut = c.chunk_start_offset + c.chunk_length / 2;
    std::fs::write(&last, &bytes[..cut as usize]).unwrap();
    std::fs::remove_file(dir.join("metadata.yaml")).unwrap();

    let info = BagInfo::read(&dir).unwrap();
    let damaged: Vec<_> = info.files.iter().filter(|f| !f.damage.is_empty()).collect();
    assert_eq!(damaged.len(), 1);
    assert_eq!(damaged[0].path, last);
    assert_eq!(damaged[0].damage[0].offset, c.chunk_start_offset);

    let report = recover(&dir).unwrap();
    let n = report.files.len();
    assert!(
        report.files[..n - 1]
            .iter()
            .all(|f| f.action == RecoverAction::KeptIntact)
    );
    assert!(matches!(
        report.files[n - 1].action,
        RecoverAction::Rewritten { .. }
    ));
    let kept_before: u64 = m.files[..n - 1].iter().map(|f| f.message_count).sum();
    let (after, got) = read_all(&dir);
    assert!(after.is_sound(), "{after}");
    assert_eq!(got.len() as u64, kept_before + in_earlier_chunks as u64);
    let want = expected_messages(ITERATIONS);
    for (g, w) in got.iter().zip(&want) {
        assert_eq!((g.1, &g.2), (w.1, &w.2));
    }
    let rebuilt = BagMetadata::read(&dir).unwrap();
    assert_eq!(rebuilt.relative_file_paths, m.relative_file_paths);
    assert_eq!(rebuilt.message_count, got.len() as u64);
}

#[test]
fn streaming_gives_the_messages_of_every_file_in_order_and_stops_when_asked() {
    use std::ops::ControlFlow;
    let dir = split_bag("split-stream");
    let want = expected_messages(ITERATIONS);
    let mut got: Vec<(String, u64, Vec<u8>)> = Vec::new();
    let flow = BagInfo::stream_messages(&dir, |m| {
        got.push((m.topic.to_string(), m.log_time, m.data.to_vec()));
        ControlFlow::Continue(())
    })
    .unwrap();
    assert_eq!(flow, ControlFlow::Continue(()));
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(&want) {
        assert_eq!((g.0.as_str(), g.1, &g.2), (w.0, w.1, &w.2));
    }
    // Stopping inside a later file: nothing after the message that asked.
    let stop_at = want.len() * 2 / 3;
    let mut seen = 0usize;
    let flow = BagInfo::stream_messages(&dir, |_| {
        seen += 1;
        if seen == stop_at {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })
    .unwrap();
    assert_eq!(flow, ControlFlow::Break(()));
    assert_eq!(seen, stop_at);
}

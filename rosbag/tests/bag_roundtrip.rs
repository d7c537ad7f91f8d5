//! A bag written by `BagWriter` reads back exactly (topics, times, bytes) through `BagInfo`,
//! and its MCAP layout is what rosbag2 writes, checked with the mcap crate's own readers.

mod common;

use std::collections::BTreeMap;

use common::*;
use sprl_rosbag::{
    BagError, BagInfo, BagMetadata, BagWriter, BagWriterOptions, DEFINITION_SEPARATOR,
    MessageTimes, TopicSpec,
};

fn small_chunks() -> BagWriterOptions {
    BagWriterOptions {
        chunk_size: 2048,
        custom_data: BTreeMap::from([("seed".to_string(), "7".to_string())]),
        ..BagWriterOptions::default()
    }
}

fn write_demo(name: &str, iterations: u32, options: BagWriterOptions) -> std::path::PathBuf {
    let dir = scratch(name);
    let mut bag = BagWriter::create(&dir, options).unwrap();
    let demo = Demo::add(&mut bag);
    for i in 0..iterations {
        demo.record_iteration(&mut bag, i);
    }
    bag.finish().unwrap();
    dir
}

#[test]
fn round_trip_through_bag_info() {
    let dir = write_demo("roundtrip", 10, small_chunks());
    let (info, got) = read_all(&dir);
    assert!(info.is_sound(), "{info}");
    info.check().unwrap();
    let want = expected_messages(10);
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(&want) {
        assert_eq!((g.0.as_str(), g.1, &g.2), (w.0, w.1, &w.2));
    }
    assert_eq!(info.message_count, 210);
    assert_eq!(info.duration_ns(), iteration_time(9) - T0);
    let ep = info.topic("/sprl/episode_result").unwrap();
    assert_eq!(
        (ep.message_count, ep.type_name.as_str()),
        (200, EPISODE_TYPE)
    );
    assert_eq!(ep.serialization_format, "cdr");
    let it = info.topic("/sprl/iteration").unwrap();
    assert_eq!(
        (it.message_count, it.type_name.as_str()),
        (10, ITERATION_TYPE)
    );
    assert!(it.definition.contains("MSG: sprl_test_msgs/msg/Gaussian"));
    assert_eq!(info.files.len(), 1);
    assert!(info.files[0].complete);
    assert!(
        info.files[0].chunk_count > 3,
        "{}",
        info.files[0].chunk_count
    );
    assert_eq!(info.files[0].profile.as_deref(), Some("ros2"));
    let shown = info.to_string();
    assert!(
        shown.contains("Topic: /sprl/iteration | Type: sprl_test_msgs/msg/Iteration | Count: 10")
    );
}

#[test]
fn metadata_yaml_is_rosbag2_version_9() {
    let dir = write_demo("metadata", 3, small_chunks());
    let m = BagMetadata::read(&dir).unwrap();
    assert_eq!(m.version, 9);
    assert_eq!(m.storage_identifier, "mcap");
    assert_eq!(m.relative_file_paths, vec!["metadata_0.mcap".to_string()]);
    assert_eq!(m.message_count, 63);
    assert_eq!(m.starting_time.nanoseconds_since_epoch, T0);
    assert_eq!(m.duration.nanoseconds, iteration_time(2) - T0);
    assert_eq!(m.files.len(), 1);
    assert_eq!(m.files[0].message_count, 63);
    assert_eq!(m.custom_data.as_ref().unwrap()["seed"], "7");
    let topics: Vec<(&str, &str, u64)> = m
        .topics_with_message_count
        .iter()
        .map(|t| {
            (
                t.topic_metadata.name.as_str(),
                t.topic_metadata.type_name.as_str(),
                t.message_count,
            )
        })
        .collect();
    assert_eq!(
        topics,
        vec![
            ("/sprl/episode_result", EPISODE_TYPE, 60),
            ("/sprl/iteration", ITERATION_TYPE, 3)
        ]
    );
    // Version 9 stores the QoS as a YAML list with word-valued policies.
    let qos = &m.topics_with_message_count[1]
        .topic_metadata
        .offered_qos_profiles;
    assert_eq!(qos[0]["history"].as_str(), Some("keep_last"));
    assert_eq!(qos[0]["durability"].as_str(), Some("transient_local"));
    assert_eq!(qos[0]["deadline"]["sec"].as_u64(), Some(9_223_372_036));
    // And the raw text has every key rosbags requires.
    let text = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
    assert!(text.starts_with("rosbag2_bagfile_information:\n"));
    for key in [
        "version",
        "storage_identifier",
        "relative_file_paths",
        "duration",
        "starting_time",
        "message_count",
        "topics_with_message_count",
    ] {
        assert!(
            text.contains(&format!("\n  {key}:")),
            "{key} missing:\n{text}"
        );
    }
}

#[test]
fn mcap_layout_matches_rosbag2() {
    let dir = write_demo("layout", 4, small_chunks());
    let bytes = std::fs::read(dir.join("layout_0.mcap")).unwrap();
    // Header profile, read with the mcap crate's linear reader.
    let first = mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    match first {
        mcap::records::Record::Header(h) => assert_eq!(h.profile, "ros2"),
        other => panic!("first record {other:?}"),
    }
    let mut n = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        n += 1;
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "ros2msg");
        assert_eq!(m.channel.message_encoding, "cdr");
        assert!(m.channel.metadata["offered_qos_profiles"].contains("history: keep_last"));
        assert_eq!(&m.data[..4], &[0, 1, 0, 0]);
        assert_eq!(m.publish_time, m.log_time - 1_000);
        if m.channel.topic == "/sprl/iteration" {
            let text = std::str::from_utf8(&schema.data).unwrap();
            assert!(text.starts_with(ITERATION_MSG));
            assert!(text.contains(&format!("\n{DEFINITION_SEPARATOR}\nMSG: {GAUSSIAN_TYPE}\n")));
        }
    }
    assert_eq!(n, 84);
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(summary.chunk_indexes.len() > 1);
    assert!(
        summary
            .chunk_indexes
            .iter()
            .all(|c| c.compression == "zstd")
    );
    let names: Vec<&str> = summary
        .metadata_indexes
        .iter()
        .map(|m| m.name.as_str())
        .collect();
    assert_eq!(names, vec!["rosbag2"]);
    let record = mcap::read::metadata(&bytes, &summary.metadata_indexes[0]).unwrap();
    let inner: BagMetadata =
        serde_yaml_ng::from_str(&record.metadata["serialized_metadata"]).unwrap();
    assert_eq!(inner.message_count, 84);
    assert_eq!(summary.stats.unwrap().message_count, 84);
}

#[test]
fn writer_rejects_bad_input_without_poisoning() {
    let dir = scratch("reject");
    let mut bag = BagWriter::create(&dir, BagWriterOptions::default()).unwrap();
    let mut spec = episode_spec();
    spec.name = "no_slash".into();
    assert!(matches!(
        bag.add_topic(spec),
        Err(BagError::InvalidTopicName { .. })
    ));
    let mut spec = episode_spec();
    spec.type_name = "EpisodeResult".into();
    assert!(matches!(
        bag.add_topic(spec),
        Err(BagError::InvalidTypeName { .. })
    ));
    let mut spec = episode_spec();
    spec.offered_qos_profiles = "depth: 3".into();
    assert!(matches!(
        bag.add_topic(spec),
        Err(BagError::InvalidQos { .. })
    ));
    let id = bag.add_topic(episode_spec()).unwrap();
    assert_eq!(bag.add_topic(episode_spec()).unwrap(), id);
    let mut spec = episode_spec();
    spec.definition.push_str("uint8 extra\n");
    assert!(matches!(
        bag.add_topic(spec.clone()),
        Err(BagError::ConflictingTopic {
            what: "definition",
            ..
        })
    ));
    spec.name = "/other".into();
    assert!(matches!(
        bag.add_topic(spec),
        Err(BagError::ConflictingDefinition { .. })
    ));
    let t = MessageTimes {
        log_time: T0,
        publish_time: T0,
    };
    let err = bag.write(id, t, &[42, 0]).unwrap_err();
    assert!(err.to_string().contains("encapsulation"), "{err}");
    bag.write(id, t, &episode_cdr(0, 0)).unwrap();
    let m = bag.finish().unwrap();
    assert_eq!(m.message_count, 1);
    // The directory now holds a bag: a second writer refuses it.
    assert!(matches!(
        BagWriter::create(&dir, BagWriterOptions::default()),
        Err(BagError::DirectoryNotEmpty { .. })
    ));
}

#[test]
fn empty_bag_is_valid() {
    let dir = scratch("empty");
    let mut bag = BagWriter::create(&dir, BagWriterOptions::default()).unwrap();
    bag.add_topic(TopicSpec {
        offered_qos_profiles: String::new(),
        ..iteration_spec()
    })
    .unwrap();
    let m = bag.finish().unwrap();
    assert_eq!((m.message_count, m.duration.nanoseconds), (0, 0));
    let info = BagInfo::read(&dir).unwrap();
    assert!(info.is_sound(), "{info}");
    assert_eq!(info.topic("/sprl/iteration").unwrap().message_count, 0);
}

#[test]
fn another_message_version_is_named() {
    let dir = write_demo("version", 1, small_chunks());
    let info = BagInfo::read(&dir).unwrap();
    let iteration_def = iteration_spec().definition;
    info.check_definitions(&[
        (EPISODE_TYPE, EPISODE_MSG),
        (ITERATION_TYPE, &iteration_def),
    ])
    .unwrap();
    let newer = EPISODE_MSG.replace("float64 reward", "float32 reward");
    let err = info
        .check_definitions(&[(EPISODE_TYPE, &newer)])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("/sprl/episode_result")
            && err.contains("line 4")
            && err.contains("\"float64 reward\"")
            && err.contains("\"float32 reward\""),
        "{err}"
    );
}

#[test]
fn recover_refuses_a_bag_being_recorded() {
    let dir = scratch("live");
    let mut bag = BagWriter::create(&dir, small_chunks()).unwrap();
    let demo = Demo::add(&mut bag);
    demo.record_iteration(&mut bag, 0);
    bag.flush().unwrap();
    match sprl_rosbag::recover(&dir) {
        Err(BagError::RecordingInProgress { pid, .. }) => assert_eq!(pid, std::process::id()),
        other => panic!("recover of a live bag: {other:?}"),
    }
    let info = BagInfo::read(&dir).unwrap();
    assert!(
        info.problems.iter().any(|p| p.contains("being recorded")),
        "{info}"
    );
    bag.finish().unwrap();
    assert_eq!(
        sprl_rosbag::lock::state(&dir),
        sprl_rosbag::lock::LockState::Free
    );
    assert!(BagInfo::read(&dir).unwrap().is_sound());
}

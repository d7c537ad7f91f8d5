//! `sprl bag info` and `sprl bag recover` on a bag whose last chunk was cut: info fails naming
//! the file and byte offset, recover rebuilds it, info then succeeds with the topics listed.

use sprl_rosbag::qos::{Durability, QosProfile, Reliability, offered_qos_yaml};
use sprl_rosbag::{BagWriter, BagWriterOptions, MessageTimes, TopicSpec};

mod bag_support;
use bag_support::{scratch, sprl};

#[test]
fn info_names_damage_and_recover_repairs_it() {
    let cwd = scratch("bag-cli");
    let dir = cwd.join("clirun");
    let mut bag = BagWriter::create(
        &dir,
        BagWriterOptions {
            chunk_size: 512,
            ..BagWriterOptions::default()
        },
    )
    .unwrap();
    let topic = bag
        .add_topic(TopicSpec {
            name: "/counter".into(),
            type_name: "std_msgs/msg/Int32".into(),
            definition: "int32 data\n".into(),
            offered_qos_profiles: offered_qos_yaml(&[QosProfile::keep_last(
                10,
                Reliability::Reliable,
                Durability::Volatile,
            )]),
            type_description_hash: String::new(),
        })
        .unwrap();
    for i in 0..400u32 {
        let mut cdr = vec![0, 1, 0, 0];
        cdr.extend_from_slice(&i.to_le_bytes());
        let t = 1_000_000_000 + u64::from(i) * 1_000;
        bag.write(
            topic,
            MessageTimes {
                log_time: t,
                publish_time: t,
            },
            &cdr,
        )
        .unwrap();
    }
    bag.finish().unwrap();
    let bag_arg = dir.to_str().unwrap();

    let (ok, out, _) = sprl(&cwd, &["bag", "info", bag_arg]);
    assert!(ok);
    assert!(
        out.contains("Topic: /counter | Type: std_msgs/msg/Int32 | Count: 400"),
        "{out}"
    );

    let file = dir.join("clirun_0.mcap");
    let len = std::fs::metadata(&file).unwrap().len();
    let cut = len * 3 / 4;
    std::fs::OpenOptions::new()
        .write(true)
        .open(&file)
        .unwrap()
        .set_len(cut)
        .unwrap();

    let (ok, out, err) = sprl(&cwd, &["bag", "info", bag_arg]);
    assert!(!ok, "info must fail on a cut file:\n{out}");
    assert!(
        err.contains("clirun_0.mcap") && err.contains("at byte offset"),
        "{err}"
    );
    assert!(out.contains("INCOMPLETE"), "{out}");

    let (ok, out, err) = sprl(&cwd, &["bag", "recover", bag_arg]);
    assert!(ok, "{err}");
    assert!(out.contains("rewritten with"), "{out}");
    assert!(dir.join("clirun_0.mcap.damaged").exists());

    let (ok, out, err) = sprl(&cwd, &["bag", "info", bag_arg]);
    assert!(ok, "{out}\n{err}");
    assert!(out.contains("complete"), "{out}");
    let count: u64 = out
        .split("Count: ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap();
    assert!(count > 0 && count < 400, "{out}");
}

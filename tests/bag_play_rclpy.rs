//! `sprl bag play` to a ROS 2 user's rclpy node (rmw_fastrtps_cpp, Fast DDS): an rclpy
//! subscriber of every recorded topic, started before the replay, receives every message the
//! bag holds, as its recorded bytes, on every topic (the keep-last-1 ones too: play waits for
//! the reader's acknowledgments before it would replace a sample, [`sprl_nodes::bag::ack_window`]).
//! The bag is a short `sprl train` run with the buffer pre-fill, so the episode results come
//! as a burst: 12 batches of 100 episodes, 1200 in all. DDS domain 140; every wait is bounded.
//!
//! Needs the ROS 2 venv and the colcon-built sprl_msgs of `.ci/test` (`tests/ros2_support`).

#[path = "ros2_support/mod.rs"]
mod ros2;
#[path = "dds_support/mod.rs"]
mod support;

use std::process::Stdio;
use std::time::{Duration, Instant};

use support::{Bag, episode_results, node_bin, read_bag, record_in_process, scratch};

const DOMAIN: u16 = 140;

/// The listener's argument for each recorded topic: `TOPIC=TYPE=RELIABILITY=COUNT`.
fn listener_specs(bag: &Bag) -> Vec<String> {
    bag.info
        .topics
        .iter()
        .map(|t| {
            let reliable = t.offered_qos_profiles.contains("reliability: reliable");
            assert!(
                reliable || t.offered_qos_profiles.contains("reliability: best_effort"),
                "{}: no reliability in {}",
                t.name,
                t.offered_qos_profiles
            );
            format!(
                "{}={}={}={}",
                t.name,
                t.type_name,
                if reliable { "reliable" } else { "best_effort" },
                t.message_count
            )
        })
        .collect()
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[test]
fn an_rclpy_subscriber_receives_every_replayed_message() {
    let dir = scratch("bag-play-rclpy");
    // Gate-precision with its pre-fill: the 1200 results (9 pre-fill iterations and 3 updates,
    // one batch each) come as one burst.
    let bag_dir = record_in_process(&dir, 3, &[]);
    let bag = read_bag(&bag_dir);
    let results = &bag.messages["/sprl/episode_results"];
    assert_eq!(results.len(), 12, "result batches");
    assert_eq!(episode_results(results).len(), 1200, "episodes");
    let report = dir.join("report.json");
    let listener_log = dir.join("listener.log");
    let log = std::fs::File::create(&listener_log).expect("listener log");
    let mut listener = ros2::rclpy()
        .arg(ros2::script("rclpy_bag_listener.py"))
        .args(["--report".into(), report.display().to_string()])
        .args(["--timeout", "150"])
        .args(listener_specs(&bag))
        .env("ROS_DOMAIN_ID", DOMAIN.to_string())
        .stdin(Stdio::null())
        .stdout(log.try_clone().expect("log"))
        .stderr(log)
        .spawn()
        .expect("starting the rclpy listener");
    let start = Instant::now();
    while !std::fs::read_to_string(&listener_log)
        .unwrap_or_default()
        .contains("listener: ready")
    {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the rclpy listener did not start:\n{}",
            std::fs::read_to_string(&listener_log).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let play = std::process::Command::new(node_bin("sprl"))
        .args(["bag", "play"])
        .arg(&bag_dir)
        .args(["--wait-for-subscribers", "1", "--wait-timeout", "60"])
        // Fast DDS announces its readers about a second after its participant (NOTES): the
        // delay lets every writer match the listener before the first sample.
        .args(["--delay", "3", "--rate", "10"])
        .env("ROS_DOMAIN_ID", DOMAIN.to_string())
        .env("RUST_LOG", "warn")
        .output()
        .expect("sprl bag play");
    assert!(
        play.status.success(),
        "play failed:\n{}",
        String::from_utf8_lossy(&play.stderr)
    );
    let status = loop {
        if let Some(s) = listener.try_wait().expect("listener") {
            break s;
        }
        if start.elapsed() > Duration::from_secs(240) {
            let _ = listener.kill();
            panic!("the rclpy listener did not finish");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let log = std::fs::read_to_string(&listener_log).unwrap_or_default();
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).expect("listener report"))
            .expect("a JSON report");
    for (topic, recorded) in &bag.messages {
        let got: Vec<&str> = report["topics"][topic]["hex"]
            .as_array()
            .unwrap_or_else(|| panic!("{topic} missing from the report\n{log}"))
            .iter()
            .map(|h| h.as_str().expect("hex"))
            .collect();
        assert_eq!(
            got.len(),
            recorded.len(),
            "{topic}: received {} of {}\n{log}\nplay: {}",
            got.len(),
            recorded.len(),
            String::from_utf8_lossy(&play.stderr)
        );
        for (k, (got, recorded)) in got.iter().zip(recorded).enumerate() {
            // The recorded bytes, then the 0 to 3 zero bytes of RTPS padding (see README).
            let want = hex(recorded);
            let pad = got.strip_prefix(want.as_str());
            assert!(
                pad.is_some_and(|p| p.len() <= 6 && p.bytes().all(|c| c == b'0')),
                "{topic} message {k}: received {got}, recorded {want}"
            );
        }
    }
    assert!(status.success(), "{log}");
}

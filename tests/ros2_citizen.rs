//! The graph is a ROS 2 citizen, as real ROS 2 (rclpy 9.1.2 Kilted on rmw_fastrtps_cpp) sees
//! it:
//! - every `sprl_msgs` type hash (RIHS01) is the one colcon's rosidl generated for the same
//!   `.msg` file, and a bag records it per topic in metadata.yaml and in the MCAP channels;
//! - every endpoint, typed or raw (the recorder's subscriptions, `sprl bag play`'s
//!   publishers), belongs to its node in the graph information: rclpy's
//!   `get_{publisher,subscriber}_names_and_types_by_node` list them and
//!   `get_{publishers,subscriptions}_info_by_topic` name the node, never
//!   `_CREATED_BY_BARE_DDS_APP_`;
//! - every node publishes its log records on `/rosout` with its logger name (`sprl.update`) and
//!   the record's level, also when several nodes share a process (`sprl train --transport dds`).
//!
//! What stays: the type hash rclpy shows for a Rust endpoint is INVALID, because rustdds 0.15.1
//! cannot send USER_DATA (`typehash=...`) in discovery; not tested here.
//!
//! DDS domains 170 and 171; every wait is bounded.

#[path = "ros2_support/mod.rs"]
mod ros2;
#[path = "dds_support/mod.rs"]
mod support;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use sprl_msgs::SprlMessage;
use sprl_msgs::msg::*;
use support::{Graph, node_bin, scratch};

/// Name and type hash of every message of the package.
fn our_hashes() -> Vec<(&'static str, &'static str)> {
    fn one<T: SprlMessage>() -> (&'static str, &'static str) {
        (T::NAME, T::TYPE_HASH)
    }
    vec![
        one::<ContextBatch>(),
        one::<ContextDistribution>(),
        one::<EpisodeRequestBatch>(),
        one::<EpisodeResultBatch>(),
        one::<EpisodeRetry>(),
        one::<IterationSummary>(),
        one::<Policy>(),
        one::<Weights>(),
    ]
}

#[test]
fn every_type_hash_is_rosidls() {
    let ours = our_hashes();
    assert_eq!(ours.len(), sprl_msgs::MESSAGE_NAMES.len());
    for (name, hash) in ours {
        assert_eq!(hash, ros2::rosidl_type_hash(name), "sprl_msgs/msg/{name}");
    }
}

/// The graph's topics and their types.
fn graph_topics() -> Vec<(String, String)> {
    [
        ("contexts", "ContextBatch"),
        ("episode_requests", "EpisodeRequestBatch"),
        ("episode_results", "EpisodeResultBatch"),
        ("episode_retries", "EpisodeRetry"),
        ("context_distribution", "ContextDistribution"),
        ("policy", "Policy"),
        ("summary", "IterationSummary"),
        ("weights", "Weights"),
    ]
    .into_iter()
    .map(|(t, ty)| (format!("/sprl/{t}"), format!("sprl_msgs/msg/{ty}")))
    .chain([(
        "/sprl/markers".to_string(),
        "visualization_msgs/msg/MarkerArray".to_string(),
    )])
    .collect()
}

/// Starts the probe (`tests/python/rclpy_graph_info.py graph ...`) in `domain`; its stdout
/// goes to `<dir>/probe.out`.
fn start_probe(
    domain: u16,
    dir: &Path,
    node: &str,
    topics: &[String],
    foreign: Option<&str>,
) -> std::process::Child {
    let out = std::fs::File::create(dir.join("probe.out")).expect("probe output");
    let err = std::fs::File::create(dir.join("probe.err")).expect("probe log");
    let mut c = ros2::rclpy();
    c.arg(ros2::script("rclpy_graph_info.py"))
        .args(["graph", node, &topics.join(","), "120"])
        .args(foreign)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(err);
    c.spawn().expect("starting the rclpy probe")
}

/// Waits for the probe to exit (at most `timeout`) and parses its JSON line.
fn probe_result(
    mut probe: std::process::Child,
    dir: &Path,
    timeout: Duration,
) -> serde_json::Value {
    let start = Instant::now();
    while probe.try_wait().expect("probe").is_none() {
        if start.elapsed() > timeout {
            let _ = probe.kill();
            let _ = probe.wait();
            panic!("the rclpy probe did not end within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let text = std::fs::read_to_string(dir.join("probe.out")).unwrap_or_default();
    let err = std::fs::read_to_string(dir.join("probe.err")).unwrap_or_default();
    let line = text
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no JSON from the probe:\n{text}\n{err}"));
    serde_json::from_str(line).unwrap_or_else(|e| panic!("probe JSON: {e}\n{line}"))
}

/// SIGINT to a process this test started.
fn interrupt(pid: u32) {
    let status = Command::new("kill")
        .args(["-INT", &pid.to_string()])
        .status()
        .expect("kill -INT");
    assert!(status.success(), "kill -INT {pid}");
}

/// The probe saw `node` list every topic of `topics` (as `publishers` or `subscriptions`) with
/// its type, and every endpoint of those topics under a node, `node` among them.
fn assert_listed_under(
    seen: &serde_json::Value,
    node: &str,
    topics: &[(String, String)],
    kind: &str,
) {
    let listed: Vec<(String, Vec<String>)> = seen["by_node"][node][kind]
        .as_array()
        .unwrap_or_else(|| panic!("no {kind} of {node}: {}", seen["by_node"]))
        .iter()
        .map(|e| serde_json::from_value(e.clone()).expect("[topic, [types]]"))
        .collect();
    for (topic, ty) in topics {
        assert!(
            listed
                .iter()
                .any(|(t, types)| t == topic && types == std::slice::from_ref(ty)),
            "{node} does not list {kind} {topic} ({ty}): {listed:?}"
        );
        let endpoints = &seen["endpoints"][topic];
        let all: Vec<&serde_json::Value> = ["publishers", "subscriptions"]
            .iter()
            .flat_map(|k| endpoints[k].as_array().into_iter().flatten())
            .collect();
        for e in &all {
            let owner = e["node"].as_str().unwrap_or_default();
            assert!(
                !owner.ends_with("_CREATED_BY_BARE_DDS_APP_"),
                "an endpoint of {topic} belongs to no node: {endpoints}"
            );
        }
        let side = &endpoints[kind];
        assert!(
            side.as_array()
                .is_some_and(|a| a.iter().any(|e| e["node"] == node)),
            "rclpy's {kind} info of {topic} does not name {node}: {endpoints}"
        );
    }
}

/// The probe got a `/rosout` record of `node` (fully qualified) with rcl's logger name, at
/// `level`, whose text contains `text`.
fn assert_rosout(seen: &serde_json::Value, node: &str, level: u64, text: &str) {
    let logger = node.trim_start_matches('/').replace('/', ".");
    let records = seen["rosout"].as_array().expect("rosout records");
    assert!(
        records.iter().any(|r| r["name"] == logger.as_str()
            && r["level"] == level
            && r["msg"].as_str().is_some_and(|m| m.contains(text))),
        "no /rosout record of {logger} at level {level} containing {text:?}; names seen: {:?}",
        records
            .iter()
            .map(|r| r["name"].as_str().unwrap_or_default())
            .collect::<std::collections::BTreeSet<_>>()
    );
}

/// Type hashes as the bag records them, per topic: (metadata.yaml, MCAP channels).
fn bag_hashes(bag: &Path) -> serde_json::Value {
    let output = ros2::rclpy()
        .arg(ros2::script("rclpy_graph_info.py"))
        .arg("bag")
        .arg(bag)
        .output()
        .expect("reading the bag with python");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).expect("bag JSON")
}

/// The bag holds exactly `topics`, each with rosidl's hash of its type.
fn assert_bag_hashes(bag: &Path, topics: &[(String, String)]) {
    let seen = bag_hashes(bag);
    let recorded: Vec<&String> = seen["metadata"]
        .as_object()
        .expect("topics")
        .keys()
        .collect();
    assert_eq!(
        recorded.len(),
        topics.len(),
        "topics of {}: {recorded:?}",
        bag.display()
    );
    for (topic, ty) in topics {
        let rosidl = ros2::rosidl_type_hash_of(ty);
        assert_eq!(
            seen["metadata"][topic],
            serde_json::json!([ty, rosidl]),
            "metadata.yaml of {}: {topic}",
            bag.display()
        );
        let channels = seen["channels"][topic].as_array().expect("channels");
        assert!(!channels.is_empty(), "{topic} has no MCAP channel");
        for c in channels {
            assert_eq!(c, &serde_json::json!([ty, rosidl]), "channel of {topic}");
        }
    }
}

/// `sprl train --transport dds` with its recorder, an rclpy probe beside it: the probe sees
/// the recorder's subscriptions under the recorder, every endpoint under a node, and `/rosout`
/// records of every node with the right names (each "joined the graph" record names its own
/// node) and levels (the update node's warning about the probe's foreign result); the bag
/// records rosidl's type hashes.
#[test]
fn a_training_graph_is_a_ros2_citizen() {
    const DOMAIN: u16 = 170;
    let dir = scratch("ros2_citizen_train");
    let topics = graph_topics();
    let names: Vec<String> = topics.iter().map(|(t, _)| t.clone()).collect();
    let probe = start_probe(
        DOMAIN,
        &dir,
        "/sprl/recorder",
        &names,
        Some("/sprl/episode_results"),
    );
    let bag = dir.join("bag");
    let out = dir.join("run");
    let args: Vec<String> = [
        "train",
        "--transport",
        "dds",
        "--setting",
        "gate-global",
        // Far more than the probe needs: the run is stopped by SIGINT once it is done.
        "--iterations",
        "1000000",
        "--quiet",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([
        out.display().to_string(),
        "--bag".into(),
        bag.display().to_string(),
    ])
    .collect();
    let mut graph = Graph::new(DOMAIN, &dir);
    let run = graph.spawn("sprl", &node_bin("sprl"), &args);
    let seen = probe_result(probe, &dir, Duration::from_secs(180));
    interrupt(graph.procs[run].child.id());
    graph.wait(run, Duration::from_secs(60));
    let log = graph.log(run);
    assert!(
        seen["complete"] == true,
        "the probe did not see everything within its time:\n{seen}\n{log}"
    );

    assert_listed_under(&seen, "/sprl/recorder", &topics, "subscriptions");
    let nodes: Vec<&str> = seen["by_node"]
        .as_object()
        .expect("nodes")
        .keys()
        .map(String::as_str)
        .collect();
    for node in [
        "/sprl/curriculum",
        "/sprl/policy",
        "/sprl/update",
        "/sprl/recorder",
    ] {
        assert!(nodes.contains(&node), "{node} missing from {nodes:?}");
    }
    for node in &nodes {
        assert_rosout(&seen, node, 20, &format!("joined the graph node={node}"));
    }
    assert_rosout(&seen, "/sprl/update", 30, "foreign-run");
    assert_bag_hashes(&bag, &topics);
}

/// The graph's topics but `episode_retries`, which a run without lost episodes never uses
/// (the in-process run does not record it; `sprl bag play` publishes only topics with
/// messages).
fn busy_topics() -> Vec<(String, String)> {
    graph_topics()
        .into_iter()
        .filter(|(t, _)| t != "/sprl/episode_retries")
        .collect()
}

/// `sprl bag play` of a recorded bag: its raw publishers are listed under its node
/// (`/sprl/bag_play`) and it logs on `/rosout` as `sprl.bag_play`.
#[test]
fn bag_play_publishes_under_its_node() {
    const DOMAIN: u16 = 171;
    let dir = scratch("ros2_citizen_play");
    let bag = dir.join("bag");
    let output = Command::new(node_bin("sprl"))
        .args([
            "train",
            "--setting",
            "gate-precision",
            "--iterations",
            "3",
            "--quiet",
        ])
        .arg("--out")
        .arg(dir.join("run"))
        .arg("--bag")
        .arg(&bag)
        .output()
        .expect("sprl train");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let topics = busy_topics();
    assert_bag_hashes(&bag, &topics);

    let names: Vec<String> = topics.iter().map(|(t, _)| t.clone()).collect();
    let probe = start_probe(DOMAIN, &dir, "/sprl/bag_play", &names, None);
    let mut graph = Graph::new(DOMAIN, &dir);
    let args: Vec<String> = ["bag", "play", "--loop", "--rate", "0.2"]
        .iter()
        .map(|s| s.to_string())
        .chain([bag.display().to_string()])
        .collect();
    let play = graph.spawn("play", &node_bin("sprl"), &args);
    let seen = probe_result(probe, &dir, Duration::from_secs(180));
    interrupt(graph.procs[play].child.id());
    graph.wait(play, Duration::from_secs(60));
    let log = graph.log(play);
    assert!(
        seen["complete"] == true,
        "the probe did not see everything within its time:\n{seen}\n{log}"
    );
    assert_listed_under(&seen, "/sprl/bag_play", &topics, "publishers");
    assert_rosout(
        &seen,
        "/sprl/bag_play",
        20,
        "joined the graph node=/sprl/bag_play",
    );
    assert_rosout(&seen, "/sprl/bag_play", 20, "publishing");
}

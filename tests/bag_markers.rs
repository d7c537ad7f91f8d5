//! The markers in every bag of `sprl train` (`/sprl/markers`, `visualization_msgs/msg/MarkerArray`):
//! - stored with the full `ros2msg` schema and rosidl's RIHS01 hash, one array per update;
//!   `sprl bag verify` recomputes the run and decodes and counts them;
//! - the Python `mcap` + `mcap-ros2-support` and `rosbags` readers decode every array with the
//!   schema stored in the bag, and the geometry checks out against the bag's other messages
//!   (`tests/python/markers_check.py`: frame and keys, the sigma ellipses on their contours);
//!   for the gate and for the reacher among obstacles;
//! - switching them off (`-p update.markers:=false`) removes the topic and changes no other
//!   message and no metric.
//!
//! The interpreter is `$SPRL_BAG_PYTHON` (default `python3`) with
//! `.ci/python-requirements-bag.txt` and PyYAML (`.ci/test` exports it).

#[path = "bag_support/mod.rs"]
mod support;

use std::path::{Path, PathBuf};
use std::process::Command;

use support::{scratch, sprl};

const HASH: &str = "RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf";

/// `sprl train --setting <setting> --iterations <n>` in `cwd` with `extra` arguments; the bag.
fn train(cwd: &Path, setting: &str, iterations: &str, name: &str, extra: &[&str]) -> PathBuf {
    let bag = cwd.join("bags").join(name);
    let out = cwd.join("runs").join(name);
    let mut args = vec![
        "train",
        "--setting",
        setting,
        "--iterations",
        iterations,
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--bag",
        bag.to_str().unwrap(),
    ];
    args.extend(extra);
    let (ok, stdout, stderr) = sprl(cwd, &args);
    assert!(ok, "{stdout}{stderr}");
    bag
}

/// Runs the Python check on `bag`; returns its JSON line.
fn python_check(bag: &Path) -> serde_json::Value {
    let python = std::env::var("SPRL_BAG_PYTHON").unwrap_or_else(|_| "python3".into());
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/markers_check.py");
    let run = Command::new(&python)
        .arg(script)
        .arg(bag)
        .output()
        .unwrap_or_else(|e| panic!("starting {python}: {e}"));
    let stdout = String::from_utf8_lossy(&run.stdout);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        run.status.success(),
        "{python} {script} {} failed (SPRL_BAG_PYTHON must have .ci/python-requirements-bag.txt \
         and PyYAML):\n{stdout}\n{stderr}",
        bag.display()
    );
    serde_json::from_str(stdout.lines().last().unwrap_or_default()).expect("a JSON line")
}

/// Checks what the bag says of its markers and that `sprl bag verify` passes; returns the
/// number of arrays.
fn check_bag(cwd: &Path, bag: &Path, updates: u64) {
    let info = sprl_rosbag::BagInfo::read(bag).unwrap();
    let topic = info.topic("/sprl/markers").expect("a markers topic");
    assert_eq!(topic.type_name, "visualization_msgs/msg/MarkerArray");
    assert_eq!(topic.message_count, updates);
    assert_eq!(
        topic.definition.trim_end(),
        sprl_nodes::marker_msgs::marker_array_schema().trim_end()
    );
    assert!(
        topic
            .offered_qos_profiles
            .contains("durability: transient_local")
    );
    let metadata = std::fs::read_to_string(bag.join("metadata.yaml")).unwrap();
    assert!(metadata.contains(HASH), "{metadata}");
    let (ok, out, err) = sprl(cwd, &["bag", "verify", bag.to_str().unwrap()]);
    assert!(ok, "{out}{err}");
    assert!(
        out.contains(&format!(
            "{updates} marker arrays decoded (visualization_msgs/msg/MarkerArray) for {updates} updates"
        )),
        "{out}"
    );
}

#[test]
fn foreign_readers_decode_the_markers_of_gate_and_reacher_bags() {
    let cwd = scratch("markers");
    let gate = train(&cwd, "gate-precision", "3", "gate", &[]);
    check_bag(&cwd, &gate, 3);
    let report = python_check(&gate);
    assert_eq!(report["arrays"], 3, "{report}");
    assert!(report["worst_contour_error"].as_f64().unwrap() < 1e-6);
    // Evaluated after its only update: the trajectories and postures are there.
    let reacher = train(&cwd, "reacher-obstacle", "1", "reacher", &[]);
    check_bag(&cwd, &reacher, 1);
    let report = python_check(&reacher);
    assert_eq!(report["arrays"], 1, "{report}");
}

#[test]
fn without_markers_every_other_message_and_metric_is_the_same() {
    let cwd = scratch("markers-off");
    let on = train(&cwd, "gate-precision", "3", "on", &[]);
    let off = train(
        &cwd,
        "gate-precision",
        "3",
        "off",
        &["-p", "update.markers:=false"],
    );
    let messages = |bag: &Path| {
        let mut by_topic: std::collections::BTreeMap<String, Vec<Vec<u8>>> = Default::default();
        let info = sprl_rosbag::BagInfo::read_with_messages(bag, |m| {
            by_topic
                .entry(m.topic.to_string())
                .or_default()
                .push(m.data.to_vec());
        })
        .unwrap();
        assert!(info.is_sound(), "{:?}", info.problems);
        by_topic
    };
    let (mut with, without) = (messages(&on), messages(&off));
    assert_eq!(with.remove("/sprl/markers").map(|m| m.len()), Some(3));
    assert!(!without.contains_key("/sprl/markers"));
    assert_eq!(
        with.keys().collect::<Vec<_>>(),
        without.keys().collect::<Vec<_>>()
    );
    for (topic, messages) in &with {
        assert!(messages == &without[topic], "{topic} differs");
    }
    let metrics =
        |name: &str| std::fs::read(cwd.join("runs").join(name).join("metrics.csv")).unwrap();
    assert_eq!(metrics("on"), metrics("off"));
    let (ok, out, err) = sprl(&cwd, &["bag", "verify", off.to_str().unwrap()]);
    assert!(ok && !out.contains("marker arrays"), "{out}{err}");
}

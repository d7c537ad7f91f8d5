//! Alongside rclpy's world: Python processes on the PyPI `cyclonedds` package (the DDS of
//! ROS 2's rmw_cyclonedds), with the message types built from the `.msg` files, join the graph.
//! - `tests/python/subscriber.py` follows a run and checks every episode result and summary it
//!   receives (the summary's mean reward and success rate against the results);
//! - `tests/python/gate_env.py`, a numpy gate, serves the episodes in place of the Rust
//!   environment node, and the run learns.
//!
//! The interpreter is `$SPRL_PYTHON` (default `python3`) with `.ci/python-requirements.txt`
//! installed.

#[path = "dds_support/mod.rs"]
mod support;

use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

use support::{Graph, SMALL, run_args, scratch};

const TIMEOUT: Duration = Duration::from_secs(300);

fn python() -> PathBuf {
    let python = PathBuf::from(std::env::var("SPRL_PYTHON").unwrap_or_else(|_| "python3".into()));
    let ok = Command::new(&python)
        .args(["-c", "import cyclonedds, numpy, yaml"])
        .status()
        .is_ok_and(|s| s.success());
    assert!(
        ok,
        "{} cannot import cyclonedds, numpy and yaml: `pip install -r .ci/python-requirements.txt` \
         and point SPRL_PYTHON at that interpreter",
        python.display()
    );
    python
}

fn script(name: &str) -> String {
    format!("{}/tests/python/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn a_python_subscriber_follows_the_run_and_checks_results_and_summaries() {
    let python = python();
    let dir = scratch("python-subscriber");
    let run_id = "python-subscriber";
    let report = dir.join("report.json");
    let mut graph = Graph::new(73, &dir);
    let sub = graph.spawn(
        "subscriber",
        &python,
        &[
            script("subscriber.py"),
            "--run-id".into(),
            run_id.into(),
            "--episodes".into(),
            "100".into(),
            "--iterations".into(),
            "3".into(),
            "--timeout".into(),
            "240".into(),
            "--report".into(),
            report.display().to_string(),
        ],
    );
    wait_for(&graph, sub, "subscriber: following");
    graph.standard(&run_args(run_id, SMALL), 1, &[]);
    graph.wait_all_ok(TIMEOUT);
    let report = std::fs::read_to_string(&report).expect("subscriber report");
    assert!(report.contains("\"ok\": true"), "{report}");
    assert!(report.contains("\"checked_iterations\": ["), "{report}");
}

fn wait_for(graph: &Graph, index: usize, needle: &str) {
    let start = std::time::Instant::now();
    while !graph.log(index).contains(needle) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "{}",
            graph.logs_tail(20)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn a_numpy_gate_node_serves_the_episodes_and_the_run_learns() {
    let python = python();
    let dir = scratch("python-gate");
    let out = dir.join("run");
    let run_id = "python-gate";
    let overrides: &[(&str, &str)] = &[
        ("setting", "gate-global"),
        ("update.algorithm", "creps"),
        ("update.iterations", "20"),
    ];
    let args = run_args(run_id, overrides);
    let mut graph = Graph::new(74, &dir);
    let params = format!(
        "{}/launch_scripts/params/gate-global.yaml",
        env!("CARGO_MANIFEST_DIR")
    );
    let env = graph.spawn(
        "python_gate",
        &python,
        &[
            script("gate_env.py"),
            "--params-file".into(),
            params,
            "--run-id".into(),
            run_id.into(),
            "--seed".into(),
            "1".into(),
            "--max-seconds".into(),
            "280".into(),
        ],
    );
    wait_for(&graph, env, "serving");
    let update = graph.node(
        "update",
        "update",
        &args,
        &["-p", &format!("out:={}", out.display())],
    );
    // The Cyclone DDS gate is no ROS 2 node (no ros_discovery_info): the policy node cannot
    // wait for it by name, only for the update node; it is up before the policy node starts,
    // and the policy node matches every compatible reader it discovered before it publishes.
    graph.node(
        "policy",
        "policy",
        &args,
        &["-p", "wait_for_nodes:=[update]"],
    );
    graph.node("curriculum", "curriculum", &args, &[]);
    graph.wait_all_ok(TIMEOUT);
    assert!(
        graph.log(env).contains("served 2900 episodes"),
        "{}",
        graph.log(env)
    );
    assert!(
        !graph.log(update).contains("rejected"),
        "{}",
        graph.log(update)
    );

    let metrics = std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
    let rewards: Vec<f64> = metrics
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .nth(4)
                .expect("mean_reward")
                .parse()
                .expect("a number")
        })
        .collect();
    assert_eq!(rewards.len(), 20);
    let first = rewards[..5].iter().sum::<f64>() / 5.0;
    let last = rewards[15..].iter().sum::<f64>() / 5.0;
    assert!(
        last > first + 10.0,
        "no learning with the Python gate: mean reward {first:.2} -> {last:.2}"
    );
}

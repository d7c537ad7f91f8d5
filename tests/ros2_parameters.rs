//! `ros2 param` against the graph, through the rclpy calls it is built on: an rclpy
//! `AsyncParameterClient` (rmw_fastrtps_cpp, Fast DDS) lists, gets, describes and types the
//! parameters of every node (recorder, update, environment, policy, curriculum) and gets
//! complete answers, among them replies over 1.3 kB (the update node's get and describe); a
//! `set_parameters` on the update node takes effect at the next iteration, and values the
//! update node refuses come back refused with a reason.
//!
//! rclpy runs with the Fast DDS profile `launch_scripts/fastdds-loopback.xml`, the README's
//! setting for same-host tools: RustDDS 0.15.1 malformes the fragments of service replies
//! (a stray byte before their inline QoS) and fragments anything over the datagram budget of
//! the peer's announced addresses (1272 bytes behind a 1400-byte MTU), so without the profile
//! the update node's get and describe replies never reach rclpy.
//!
//! The run is held while rclpy works: the curriculum node starts only after the first
//! queries (without contexts nothing moves), and the environment node is stopped while the
//! update node's epsilon is set, as in tests/dds_parameters.rs.

#[path = "dds_support/mod.rs"]
mod support;

#[path = "ros2_support/mod.rs"]
mod ros2;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use serde_json::Value;
use sprl_nodes::transport::{self, NodeSpec, Transport};
use support::{Graph, run_args, scratch};

const DOMAIN: u16 = 160;
const RUN_ID: &str = "ros2-parameters";
/// gate-global's bound, before the change.
const EPSILON: f64 = 0.25;
const NEW_EPSILON: f64 = 0.3;
/// The longest an rclpy script may take (it waits up to 60 s for each node's services).
const SCRIPT_TIMEOUT: Duration = Duration::from_secs(240);
/// Replies of at least this size were lost without the profile (NOTES: 1332 bytes and more).
const LARGE_REPLY: u64 = 1300;

fn profile() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("launch_scripts/fastdds-loopback.xml")
}

/// Runs `rclpy_params.py args` in `domain`, with the loopback profile or without; its exit
/// status, stdout and stderr. `call_timeout`: seconds per call (the script's default 30 s).
fn run_rclpy_params(
    graph: &Graph,
    domain: u16,
    label: &str,
    args: &[&str],
    with_profile: bool,
    call_timeout: Option<f64>,
) -> (std::process::ExitStatus, String, String) {
    let out = graph.dir.join(format!("rclpy-{label}.out"));
    let err = graph.dir.join(format!("rclpy-{label}.err"));
    let mut command = ros2::rclpy();
    command
        .arg(ros2::script("rclpy_params.py"))
        .args(args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out).expect("stdout file"))
        .stderr(std::fs::File::create(&err).expect("stderr file"));
    if with_profile {
        command.env("FASTDDS_DEFAULT_PROFILES_FILE", profile());
    } else {
        command.env_remove("FASTDDS_DEFAULT_PROFILES_FILE");
    }
    if let Some(t) = call_timeout {
        command.env("SPRL_CALL_TIMEOUT", t.to_string());
    }
    let mut child = command.spawn().expect("starting rclpy_params.py");
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("try_wait") {
            break status;
        }
        if start.elapsed() > SCRIPT_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "rclpy_params.py {args:?} still running after {SCRIPT_TIMEOUT:?}\n{}\n{}",
                std::fs::read_to_string(&err).unwrap_or_default(),
                graph.logs_tail(20)
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    (
        status,
        std::fs::read_to_string(&out).unwrap_or_default(),
        std::fs::read_to_string(&err).unwrap_or_default(),
    )
}

/// Runs `rclpy_params.py args` in the graph's domain with the loopback profile; its JSON line.
fn rclpy_params(graph: &Graph, label: &str, args: &[&str]) -> Value {
    let (status, text, stderr) = run_rclpy_params(graph, DOMAIN, label, args, true, None);
    assert!(
        status.success(),
        "rclpy_params.py {args:?}: {status}\n{stderr}\n{}",
        graph.logs_tail(20)
    );
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("rclpy output {text:?}: {e}"))
}

/// Checks one node's answers: every listed name has a value, a descriptor and a type, all
/// agreeing, and the names every node declares are there. Returns the reply sizes.
fn check_node(node: &str, report: &Value) -> BTreeMap<String, u64> {
    let r = &report[node];
    let names: Vec<&str> = r["names"]
        .as_array()
        .unwrap_or_else(|| panic!("{node}: no names in {r}"))
        .iter()
        .map(|n| n.as_str().expect("a name"))
        .collect();
    // The recorder declares no parameters of its own (only ros2-client's use_sim_time).
    assert!(names.contains(&"use_sim_time"), "{node}: {names:?}");
    if node != "/sprl/recorder" {
        for wanted in ["seed", "run_id", "setting"] {
            assert!(
                names.contains(&wanted),
                "{node}: {wanted} not listed: {names:?}"
            );
        }
        assert_eq!(r["values"]["run_id"], RUN_ID, "{node}");
    }
    for n in &names {
        let value_type = &r["value_types"][n];
        assert!(
            value_type.as_u64().is_some_and(|t| t > 0),
            "{node} {n}: {r}"
        );
        assert_eq!(
            &r["types"][n], value_type,
            "{node} {n}: get_parameter_types"
        );
        assert_eq!(
            &r["described"][n], value_type,
            "{node} {n}: describe_parameters"
        );
    }
    r["sizes"]
        .as_object()
        .unwrap_or_else(|| panic!("{node}: no sizes"))
        .iter()
        .map(|(k, v)| (k.clone(), v.as_u64().expect("a size")))
        .collect()
}

#[test]
fn rclpy_lists_gets_describes_and_sets_the_parameters_of_every_node() {
    let overrides: &[(&str, &str)] = &[
        ("setting", "gate-global"),
        ("update.algorithm", "creps"),
        ("update.iterations", "25"),
    ];
    let args = run_args(RUN_ID, overrides);
    let dir = scratch("ros2-parameters");
    let mut watch = Transport::new(NodeSpec {
        name: "param_watch".into(),
        namespace: "/sprl".into(),
        remaps: Vec::new(),
        domain_id: DOMAIN,
        parameters: Vec::new(),
        parameter_check: None,
    })
    .expect("watch node");
    let summaries = watch
        .subscription(&transport::SUMMARY)
        .expect("summary subscription");

    let mut graph = Graph::new(DOMAIN, &dir);
    let bag = dir.join("bag");
    let recorder = graph.node(
        "recorder",
        "recorder",
        &args,
        &["-p", &format!("bag:={}", bag.display())],
    );
    // Retries every 0.5 s for as long as the holds below may last.
    let update = graph.node(
        "update",
        "update",
        &args,
        &["-p", "episode_timeout:=0.5", "-p", "max_retries:=1000"],
    );
    let env_args = ["-p", "worker_index:=0", "-p", "workers:=1"];
    let environment = graph.node("environment", "environment_0", &args, &env_args);
    graph.node("policy", "policy", &args, &[]);

    // Without the curriculum node the run has not started: query the other four.
    let first = [
        "/sprl/recorder",
        "/sprl/update",
        "/sprl/environment_0",
        "/sprl/policy",
    ];
    let mut query = vec!["query"];
    query.extend(first);
    let report = rclpy_params(&graph, "query", &query);
    let mut sizes = BTreeMap::new();
    for node in first {
        sizes.insert(node, check_node(node, &report));
    }
    assert_eq!(report["/sprl/update"]["values"]["epsilon"], EPSILON);
    for what in ["get", "describe"] {
        let size = sizes["/sprl/update"][what];
        assert!(
            size > LARGE_REPLY,
            "the update node's {what} reply is {size} bytes: {sizes:?}"
        );
    }

    graph.node("curriculum", "curriculum", &args, &[]);
    let start = Instant::now();
    let mut seen: Vec<(i64, f64)> = Vec::new();
    let drain = |seen: &mut Vec<(i64, f64)>| {
        seen.extend(
            summaries
                .drain()
                .into_iter()
                .map(|s| (s.iteration, s.epsilon)),
        );
    };
    while seen.is_empty() {
        drain(&mut seen);
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no summary\n{}",
            graph.logs_tail(20)
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    // Hold the run: without its environment node the update node waits (and re-requests) at
    // its current iteration. Summaries in flight arrive within the quiet second.
    graph.kill(environment);
    let mut quiet = Instant::now();
    while quiet.elapsed() < Duration::from_secs(2) {
        let before = seen.len();
        drain(&mut seen);
        if seen.len() > before {
            quiet = Instant::now();
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let before_set = seen.len();

    let report = rclpy_params(&graph, "query-curriculum", &["query", "/sprl/curriculum"]);
    sizes.insert("/sprl/curriculum", check_node("/sprl/curriculum", &report));
    let results = rclpy_params(
        &graph,
        "set",
        &[
            "set",
            "/sprl/update",
            &format!("epsilon={NEW_EPSILON}"),
            "epsilon=-1.0",
            "seed=3",
        ],
    );
    let results = results.as_array().expect("set results");
    assert_eq!(results.len(), 3, "{results:?}");
    assert_eq!(results[0]["successful"], true, "{results:?}");
    for r in &results[1..] {
        let name = r["name"].as_str().expect("a name");
        assert_eq!(r["successful"], false, "{r}");
        assert!(
            r["reason"].as_str().is_some_and(|s| s.contains(name)),
            "a refusal names the parameter: {r}"
        );
    }
    drain(&mut seen);
    assert_eq!(
        seen.len(),
        before_set,
        "a summary during the hold: {seen:?}"
    );

    graph.node("environment", "environment_0", &args, &env_args);
    while graph.procs[update].child.try_wait().unwrap().is_none() {
        drain(&mut seen);
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "{}",
            graph.logs_tail(20)
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    drain(&mut seen);
    let (old, new) = seen.split_at(before_set);
    assert!(
        old.iter().all(|&(_, e)| e == EPSILON),
        "before the change: {old:?}"
    );
    assert!(
        !new.is_empty() && new.iter().all(|&(_, e)| e == NEW_EPSILON),
        "after the change: {new:?}"
    );
    assert_eq!(
        new[0].0,
        old.last().expect("a summary before the hold").0 + 1,
        "the change takes effect at the next iteration: {seen:?}"
    );
    assert_eq!(new.last().unwrap().0, 24, "{seen:?}");
    assert!(
        graph.log(update).contains("changed at run time"),
        "{}",
        graph.log(update)
    );
    let status = graph.wait(update, Duration::from_secs(60));
    assert!(
        status.success(),
        "update: {status}\n{}",
        graph.logs_tail(20)
    );
    let status = graph.wait(recorder, Duration::from_secs(60));
    assert!(
        status.success(),
        "recorder: {status}\n{}",
        graph.logs_tail(20)
    );
    eprintln!("reply sizes (bytes, as rclpy serialises them): {sizes:?}");
}

/// Without the loopback profile the update node's large replies are fragmented and malformed
/// for Fast DDS (README, "Not done yet"), so the query goes unanswered; but the node's DDS
/// lives on: the same query with the profile then gets every answer, and the node logged no
/// panic (RustDDS's event loop used to panic on such a reply in builds with debug assertions;
/// the workspace switches them off for rustdds).
#[test]
fn without_the_profile_a_large_reply_is_lost_but_the_node_lives_on() {
    const DOMAIN_B: u16 = 161;
    let args = run_args(RUN_ID, &[("setting", "gate-global")]);
    let dir = scratch("ros2-parameters-no-profile");
    let mut graph = Graph::new(DOMAIN_B, &dir);
    graph.node("update", "update", &args, &[]);
    let (status, _, stderr) = run_rclpy_params(
        &graph,
        DOMAIN_B,
        "no-profile",
        &["query", "/sprl/update"],
        false,
        Some(5.0),
    );
    assert!(
        !status.success() && stderr.contains("was not answered"),
        "without the profile: {status}\n{stderr}"
    );
    let (status, text, stderr) = run_rclpy_params(
        &graph,
        DOMAIN_B,
        "with-profile",
        &["query", "/sprl/update"],
        true,
        None,
    );
    assert!(
        status.success(),
        "with the profile, after the lost reply: {status}\n{stderr}\n{}",
        graph.logs_tail(20)
    );
    let report: Value = serde_json::from_str(text.trim()).expect("json");
    let sizes = check_node("/sprl/update", &report);
    assert!(sizes["get"] > LARGE_REPLY, "{sizes:?}");
    let log = graph.log(0);
    assert!(
        !log.contains("panicked"),
        "the update node panicked:\n{log}"
    );
}

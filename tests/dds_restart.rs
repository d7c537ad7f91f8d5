//! Any node of the graph may die: killed mid-run with SIGKILL and started again with the same
//! command line (the update node with `-p resume:=BAG`, the bag the recorder is writing), the
//! curriculum, policy and update nodes in turn, the run ends with the metrics of the
//! uninterrupted in-process run and the recorder's bag verifies and holds the in-process
//! messages (identical repeats from the restarted nodes set aside). A node that is not
//! started again makes the others fail within their bounds (`peer_timeout`, the update node's
//! retries), each naming the node it waited for, and the recorder (its `peer_timeout` too)
//! finishes a sound bag.

#[path = "dds_support/mod.rs"]
mod support;

use std::path::Path;
use std::time::{Duration, Instant};

use support::{Graph, assert_bag_matches, record_reference, run_args, scratch};

const TIMEOUT: Duration = Duration::from_secs(300);

/// Long enough that each kill lands mid-run (a few milliseconds per iteration over DDS).
const RUN: &[(&str, &str)] = &[
    ("setting", "gate-global"),
    ("update.algorithm", "creps"),
    ("update.iterations", "150"),
];

/// The latest `updated iteration=N` in process `index`'s log.
fn latest_update(graph: &Graph, index: usize) -> Option<i64> {
    graph
        .log(index)
        .lines()
        .filter_map(|l| l.split("updated iteration=").nth(1))
        .filter_map(|rest| rest.split_whitespace().next()?.parse().ok())
        .max()
}

/// Waits until the update node (process `index`) has logged an update past `after`; returns
/// that iteration.
fn wait_past(graph: &Graph, index: usize, after: i64) -> i64 {
    let start = Instant::now();
    loop {
        if let Some(i) = latest_update(graph, index).filter(|i| *i > after) {
            return i;
        }
        assert!(
            start.elapsed() < TIMEOUT,
            "no update past {after} in {TIMEOUT:?}\n{}",
            graph.logs_tail(30)
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn p(rule: String) -> [String; 2] {
    ["-p".to_string(), rule]
}

/// Each node's extra arguments in a graph of two environment nodes and a recorder writing
/// `bag`, `extra` for every node but the recorder: (binary, name, arguments after the run's).
fn layout(bag: &Path, out: &Path, extra: &[String]) -> Vec<(&'static str, String, Vec<String>)> {
    let mut nodes = Vec::new();
    let mut update: Vec<String> = p(format!("out:={}", out.display())).to_vec();
    update.extend(p("wait_for_nodes:=[recorder]".into()));
    update.extend(p("episode_timeout:=0.5".into()));
    nodes.push(("update", "update".to_string(), update));
    nodes.push((
        "recorder",
        "recorder".to_string(),
        p(format!("bag:={}", bag.display())).to_vec(),
    ));
    for k in 0..2 {
        let mut e: Vec<String> = p(format!("worker_index:={k}")).to_vec();
        e.extend(p("workers:=2".into()));
        e.extend(p("wait_for_nodes:=[update, recorder]".into()));
        nodes.push(("environment", format!("environment_{k}"), e));
    }
    nodes.push((
        "policy",
        "policy".to_string(),
        p("wait_for_nodes:=[update, environment_0, environment_1, recorder]".into()).to_vec(),
    ));
    nodes.push((
        "curriculum",
        "curriculum".to_string(),
        p("wait_for_nodes:=[policy, recorder]".into()).to_vec(),
    ));
    // The graph's nodes' parameters (the recorder has its own).
    for n in nodes.iter_mut().filter(|n| n.0 != "recorder") {
        n.2.extend(extra.iter().cloned());
    }
    nodes
}

fn start(graph: &mut Graph, args: &[String], nodes: &[(&str, String, Vec<String>)]) -> Vec<usize> {
    nodes
        .iter()
        .map(|(binary, name, extra)| {
            let extra: Vec<&str> = extra.iter().map(String::as_str).collect();
            graph.node(binary, name, args, &extra)
        })
        .collect()
}

#[test]
fn every_node_killed_and_started_again_keeps_the_metrics_and_the_bag() {
    let (expected, reference_bag) = record_reference(RUN, &scratch("restart-inproc"));
    let dir = scratch("restart");
    let (bag, out) = (dir.join("bag"), dir.join("run"));
    // The in-process run's id, so that the bags compare byte for byte.
    let args = run_args("gate-global-creps-seed1", RUN);
    // The killed nodes' readers stay matched until their lease ends, so each writer waits
    // `flush_timeout` for their acknowledgments at the end (README, "Not done yet"): 5 s, not
    // the default 60.
    let flush = p("flush_timeout:=5".into());
    let nodes = layout(&bag, &out, &flush);
    let mut graph = Graph::new(200, &dir);
    let mut procs = start(&mut graph, &args, &nodes);
    let by_name = |name: &str| nodes.iter().position(|n| n.1 == name).unwrap();
    let (update, curriculum, policy) =
        (by_name("update"), by_name("curriculum"), by_name("policy"));
    let mut seen = wait_past(&graph, procs[update], 4);
    let mut restarted_update = None;
    for victim in [curriculum, policy, update] {
        graph.kill(procs[victim]);
        eprintln!("killed {} after update {seen}", nodes[victim].1);
        std::thread::sleep(Duration::from_millis(1500));
        let (binary, name, extra) = &nodes[victim];
        let mut extra = extra.clone();
        if victim == update {
            // A new run directory: the restarted node writes the rows so far from the bag.
            let resumed = dir.join("run-resumed");
            extra = layout(&bag, &resumed, &flush)[update].2.clone();
            extra.extend(p(format!("resume:={}", bag.display())));
            restarted_update = Some(resumed);
        }
        let extra: Vec<&str> = extra.iter().map(String::as_str).collect();
        procs[victim] = graph.node(binary, name, &args, &extra);
        seen = wait_past(&graph, procs[update], seen + 4);
        assert!(seen < 149, "the run ended before the next kill");
    }
    for (k, &i) in procs.iter().enumerate() {
        let status = graph.wait(i, TIMEOUT);
        assert!(
            status.success(),
            "{} exited with {status}\n{}",
            nodes[k].1,
            graph.logs_tail(30)
        );
    }
    let resumed = restarted_update.expect("the update node was restarted");
    let metrics = std::fs::read_to_string(resumed.join("metrics.csv")).expect("metrics.csv");
    assert_eq!(metrics, expected, "metrics of the resumed update node");
    let log = graph.log(procs[update]);
    assert!(log.contains("resumed from the bag"), "{log}");
    for name in ["curriculum", "policy"] {
        let log = graph.log(procs[by_name(name)]);
        assert!(log.contains("going on from"), "{name}:\n{log}");
    }
    assert_bag_matches(&bag, &reference_bag, true);
}

#[test]
fn a_node_that_stays_dead_is_named_by_the_others_within_their_bounds() {
    let dir = scratch("restart-dead");
    let (bag, out) = (dir.join("bag"), dir.join("run"));
    let args = run_args("restart-dead", RUN);
    let mut nodes = layout(&bag, &out, &[]);
    for n in &mut nodes {
        n.2.extend(p("peer_timeout:=4".into()));
        if n.0 == "update" {
            n.2.extend(p("max_retries:=4".into()));
        }
    }
    let mut graph = Graph::new(201, &dir);
    let procs = start(&mut graph, &args, &nodes);
    let by_name = |name: &str| nodes.iter().position(|n| n.1 == name).unwrap();
    wait_past(&graph, procs[by_name("update")], 3);
    let killed = Instant::now();
    graph.kill(procs[by_name("curriculum")]);
    let (curriculum, recorder) = (by_name("curriculum"), by_name("recorder"));
    let mut ended = Vec::new();
    for (k, &i) in procs.iter().enumerate() {
        if k == curriculum {
            continue;
        }
        let status = graph.wait(i, Duration::from_secs(60));
        ended.push((nodes[k].1.clone(), status, killed.elapsed()));
    }
    eprintln!("{ended:?}");
    for (name, status, after) in &ended {
        assert!(
            !status.success(),
            "{name} exited with {status}\n{}",
            graph.logs_tail(20)
        );
        assert!(*after < Duration::from_secs(30), "{name} took {after:?}");
    }
    let log = graph.log(procs[recorder]);
    assert!(
        log.contains("recorded nothing for 4s (peer_timeout)"),
        "the recorder does not say why it stopped:\n{log}"
    );
    let policy = graph.log(procs[by_name("policy")]);
    assert!(
        policy.contains("peer_timeout")
            && policy.contains("the contexts of iteration")
            && policy.contains("/sprl/contexts is published by /sprl/curriculum"),
        "the policy node does not name the curriculum node:\n{policy}"
    );
    let update = graph.log(procs[by_name("update")]);
    assert!(
        update.contains("retries") && update.contains("is published by /sprl/policy"),
        "the update node does not name the policy node:\n{update}"
    );
    for k in 0..2 {
        let env = graph.log(procs[by_name(&format!("environment_{k}"))]);
        assert!(
            env.contains("peer_timeout") && env.contains("/sprl/policy"),
            "environment_{k} does not name the policy node:\n{env}"
        );
    }
    let (ok, out) = support::sprl(&["bag", "verify", bag.to_str().unwrap()]);
    assert!(ok, "sprl bag verify:\n{out}");
}

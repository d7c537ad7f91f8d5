//! The `recorder` node records the DDS graph by discovery: started before a short run of the
//! node binaries (gate-precision, SPRL, 3 iterations, one environment node), it finds every
//! topic itself, stops by itself after the run's last summary, and its bag passes
//! `sprl bag info` and `sprl bag verify`. Compared with the bag `sprl train` records in process
//! for the same setting, seed and run id, it holds the same topics with the same types,
//! definitions, offered QoS and counts, and identical bytes on every deterministic topic (the
//! episode results differ only in the `worker` field, which names the node that served them).
//! (The policy node waits for the recorders' subscriptions, as it waits for the environment and
//! update nodes': a sample of a volatile topic published before a recorder subscribed is not
//! recorded.) A second recorder, stopped by SIGTERM mid-run, leaves a finished, sound bag holding a prefix
//! of every topic. Domain 132.

#[path = "dds_support/mod.rs"]
mod support;

use std::process::Command;
use std::time::{Duration, Instant};

use support::{Graph, episode_results, read_bag, run_args, scratch, sprl};

const TIMEOUT: Duration = Duration::from_secs(300);

/// The run: long enough (30 iterations, about 0.4 s of graph time with the Newton duals)
/// that the second recorder's SIGTERM, sent after the first update, lands mid-run.
const RUN: &[(&str, &str)] = &[
    ("setting", "gate-precision"),
    ("update.algorithm", "sprl"),
    ("update.iterations", "30"),
];

/// The in-process default run id of RUN with seed 1: the graph carries the same one, so that
/// the messages are byte-identical.
const RUN_ID: &str = "gate-precision-sprl-seed1";

fn wait_for_log(graph: &Graph, index: usize, needle: &str) {
    let start = Instant::now();
    while !graph.log(index).contains(needle) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no `{needle}` in the log of {}\n{}",
            graph.procs[index].name,
            graph.logs_tail(30)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn the_recorder_records_every_topic_of_the_graph_as_sprl_train_does() {
    let dir = scratch("recorder");
    let recorded = dir.join("recorded");
    let interrupted = dir.join("interrupted");
    let args = run_args(RUN_ID, RUN);
    let mut graph = Graph::new(132, &dir);
    let full = graph.node(
        "recorder",
        "recorder",
        &args,
        &["-p", &format!("bag:={}", recorded.display())],
    );
    let cut = graph.node(
        "recorder",
        "recorder_b",
        &args,
        &["-p", &format!("bag:={}", interrupted.display())],
    );
    wait_for_log(&graph, full, "recording");
    wait_for_log(&graph, cut, "recording");
    // The graph of `Graph::standard`, except that every node also waits for the two
    // recorders' subscriptions before its first sample (the policy node's volatile episode
    // requests, the environment node's results, the curriculum node's context batches).
    let update = graph.node(
        "update",
        "update",
        &args,
        &["-p", "wait_for_nodes:=[recorder, recorder_b]"],
    );
    graph.node(
        "environment",
        "environment_0",
        &args,
        &[
            "-p",
            "worker_index:=0",
            "-p",
            "workers:=1",
            "-p",
            "wait_for_nodes:=[update, recorder, recorder_b]",
        ],
    );
    graph.node(
        "policy",
        "policy",
        &args,
        &[
            "-p",
            "wait_for_nodes:=[update, environment_0, recorder, recorder_b]",
        ],
    );
    graph.node(
        "curriculum",
        "curriculum",
        &args,
        &["-p", "wait_for_nodes:=[policy, recorder, recorder_b]"],
    );
    wait_for_log(&graph, update, "updated");
    let status = Command::new("kill")
        .args(["-TERM", &graph.procs[cut].child.id().to_string()])
        .status()
        .expect("kill -TERM");
    assert!(status.success());
    // Every process, the recorders included, ends by itself (or, recorder_b, on SIGTERM).
    graph.wait_all_ok(TIMEOUT);
    assert!(
        graph.log(full).contains("the run's last summary"),
        "{}",
        graph.log(full)
    );
    assert!(
        graph.log(full).contains("not recorded: no definition"),
        "other topics of the graph (rosout, parameter events) are named in the log\n{}",
        graph.log(full)
    );

    for bag in [&recorded, &interrupted] {
        let bag = bag.to_str().expect("utf-8 path");
        let (ok, out) = sprl(&["bag", "info", bag]);
        assert!(ok, "sprl bag info {bag}:\n{out}");
    }
    let (ok, out) = sprl(&["bag", "verify", recorded.to_str().expect("utf-8 path")]);
    assert!(ok, "sprl bag verify of the recorder's bag:\n{out}");

    // The same run in process, recorded by `sprl train`.
    let reference = dir.join("reference");
    let mut cmd = vec!["train".to_string()];
    for (k, v) in RUN {
        if *k == "setting" {
            cmd.extend(["--setting".into(), v.to_string()]);
        } else {
            cmd.extend(["-p".into(), format!("{k}:={v}")]);
        }
    }
    cmd.extend(
        ["--seed", "1", "--quiet", "--out"]
            .iter()
            .map(|s| s.to_string()),
    );
    cmd.push(dir.join("reference-run").display().to_string());
    cmd.push("--bag".into());
    cmd.push(reference.display().to_string());
    let cmd: Vec<&str> = cmd.iter().map(String::as_str).collect();
    let (ok, out) = sprl(&cmd);
    assert!(ok, "sprl train:\n{out}");

    let want = read_bag(&reference);
    let got = read_bag(&recorded);
    assert!(got.info.is_sound(), "{}", got.info);
    for t in &want.info.topics {
        let g = got
            .info
            .topic(&t.name)
            .unwrap_or_else(|| panic!("{} is not in the recorder's bag\n{}", t.name, got.info));
        assert_eq!(g.type_name, t.type_name, "{}", t.name);
        assert_eq!(g.definition, t.definition, "{}", t.name);
        assert_eq!(g.offered_qos_profiles, t.offered_qos_profiles, "{}", t.name);
        assert_eq!(g.serialization_format, "cdr", "{}", t.name);
        assert!(
            support::same_message_count(&t.name, g.message_count, t.message_count),
            "{}: {} messages, {} in process",
            t.name,
            g.message_count,
            t.message_count
        );
    }
    for g in &got.info.topics {
        if want.info.topic(&g.name).is_none() {
            // The graph has one topic the in-process runner does not: the update node's
            // retries, silent in a healthy run.
            assert_eq!(g.name, "/sprl/episode_retries", "{}", got.info);
            assert_eq!(g.message_count, 0, "retries were asked for\n{}", got.info);
        }
    }
    for topic in [
        "/sprl/contexts",
        "/sprl/episode_requests",
        "/sprl/weights",
        "/sprl/policy",
        "/sprl/context_distribution",
        "/sprl/summary",
    ] {
        let (g, w) = (&got.messages[topic], &want.messages[topic]);
        assert_eq!(g.len(), w.len(), "{topic}");
        for (i, (a, b)) in g.iter().zip(w).enumerate() {
            assert_eq!(
                a, b,
                "{topic}: message {i} differs from the in-process run's"
            );
        }
    }
    let topic = "/sprl/episode_results";
    assert_eq!(
        episode_results(&got.messages[topic]),
        episode_results(&want.messages[topic]),
        "{topic}"
    );

    // The interrupted recorder: a sound bag with a prefix of each topic.
    let cut_bag = read_bag(&interrupted);
    assert!(cut_bag.info.is_sound(), "{}", cut_bag.info);
    assert!(cut_bag.info.message_count > 0, "{}", cut_bag.info);
    assert!(
        cut_bag.info.message_count < got.info.message_count,
        "SIGTERM came after the end of the run: {} of {} messages\n{}",
        cut_bag.info.message_count,
        got.info.message_count,
        graph.log(cut)
    );
    for (topic, messages) in &cut_bag.messages {
        let full = &got.messages[topic];
        assert!(messages.len() <= full.len(), "{topic}");
        if let Some(i) = (0..messages.len()).find(|&i| messages[i] != full[i]) {
            panic!(
                "{topic}: message {i} of {} of the interrupted recording differs from the full \
                 recording's",
                messages.len()
            );
        }
    }
}

//! Environment nodes on other hosts. Hosts are Linux network namespaces on one bridge
//! (`tests/netns_support/`): the learner (update, policy, curriculum and, in the fault tests,
//! recorder node binaries) in one, the environment nodes in two others, DDS discovery by
//! multicast over the bridge. With 1, 2 and 4 remote environment nodes and no local one the
//! metrics are byte-identical to the in-process run of the same seed. Under link faults on a
//! worker's link (5 % random loss both ways, a tight token-bucket rate limit, a 3 s cut, and
//! the worker's namespace deleted with its node mid-run) the run finishes with the in-process
//! metrics, and the learner's recorder bag passes `sprl bag verify` and holds every message of
//! the in-process bag: the same bytes on every deterministic topic, every episode result
//! (retries add requests and duplicate results, which are told apart).
//!
//! Needs root and `ip netns`, `tc`, `nft`: without them every test fails and says so (CI runs as
//! root; `.ci/test` installs nftables).

#[path = "dds_support/mod.rs"]
mod support;

#[path = "netns_support/mod.rs"]
mod netns;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use netns::Net;
use support::{Graph, SMALL, in_process, node_bin, run_args, scratch};

const TIMEOUT: Duration = Duration::from_secs(150);

/// The fault runs: long enough that a fault after the first update lands mid-run, short
/// enough that a missing worker's share (one `episode_timeout` per iteration) stays cheap.
const FAULTS: &[(&str, &str)] = &[
    ("setting", "gate-global"),
    ("update.algorithm", "creps"),
    ("update.iterations", "10"),
];
/// The in-process default run id of FAULTS with seed 1: the graph carries it too, so that
/// the recorded messages are byte-identical to `sprl train`'s.
const FAULTS_RUN_ID: &str = "gate-global-creps-seed1";

/// Where the processes of one graph are: indices into its [`Graph`].
struct Started {
    update: usize,
    recorder: Option<usize>,
    envs: Vec<usize>,
}

/// Starts a node binary as `name` in host `host`.
fn node_in(
    graph: &mut Graph,
    net: &Net,
    host: usize,
    binary: &str,
    name: &str,
    args: &[String],
    extra: &[String],
) -> usize {
    let mut all = args.to_vec();
    all.extend(["-r".to_string(), format!("__node:={name}")]);
    all.extend(extra.iter().cloned());
    let all = net.exec_args(host, &node_bin(binary), &all);
    graph.spawn(name, Path::new("ip"), &all)
}

fn p(rule: String) -> [String; 2] {
    ["-p".to_string(), rule]
}

/// The learner (update, policy, curriculum; the recorder if `record`) in host 0, environment
/// node k in host `placement[k]`, none in host 0.
fn start_graph(
    graph: &mut Graph,
    net: &Net,
    args: &[String],
    placement: &[usize],
    out: &Path,
    record: Option<&Path>,
    update_extra: &[String],
) -> Started {
    let also = if record.is_some() { ", recorder" } else { "" };
    let update_waits = if record.is_some() { "recorder" } else { "" };
    let mut extra: Vec<String> = p(format!("out:={}", out.display())).to_vec();
    extra.extend(p(format!("wait_for_nodes:=[{update_waits}]")));
    extra.extend(update_extra.iter().cloned());
    let update = node_in(graph, net, 0, "update", "update", args, &extra);
    let recorder = record.map(|bag| {
        let extra = p(format!("bag:={}", bag.display()));
        node_in(graph, net, 0, "recorder", "recorder", args, &extra)
    });
    let k = placement.len();
    let mut envs = Vec::new();
    for (i, &host) in placement.iter().enumerate() {
        assert_ne!(host, 0, "environment nodes go to the worker hosts");
        let mut extra = p(format!("worker_index:={i}")).to_vec();
        extra.extend(p(format!("workers:={k}")));
        extra.extend(p(format!("wait_for_nodes:=[update{also}]")));
        let name = format!("environment_{i}");
        envs.push(node_in(
            graph,
            net,
            host,
            "environment",
            &name,
            args,
            &extra,
        ));
    }
    let readers: Vec<String> = std::iter::once("update".to_string())
        .chain((0..k).map(|i| format!("environment_{i}")))
        .collect();
    let extra = p(format!("wait_for_nodes:=[{}{also}]", readers.join(", ")));
    node_in(graph, net, 0, "policy", "policy", args, &extra);
    let extra = p(format!("wait_for_nodes:=[policy{also}]"));
    node_in(graph, net, 0, "curriculum", "curriculum", args, &extra);
    Started {
        update,
        recorder,
        envs,
    }
}

/// The episodes an environment node says it served (its `run finished served=N` line).
fn served(graph: &Graph, index: usize) -> u64 {
    let log = graph.log(index);
    log.lines()
        .filter_map(|l| l.split("served=").nth(1))
        .filter_map(|s| s.split_whitespace().next()?.parse().ok())
        .next()
        .unwrap_or_else(|| {
            panic!(
                "{} did not report what it served:\n{log}",
                graph.procs[index].name
            )
        })
}

fn wait_for_line(graph: &Graph, index: usize, needle: &str) {
    let start = Instant::now();
    while !graph.log(index).contains(needle) {
        assert!(
            start.elapsed() < TIMEOUT,
            "no `{needle}` after {TIMEOUT:?}\n{}",
            graph.logs_tail(30)
        );
        assert!(
            !graph.log(index).contains(" ERROR "),
            "{} failed\n{}",
            graph.procs[index].name,
            graph.logs_tail(30)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn small_reference() -> &'static str {
    static REF: OnceLock<String> = OnceLock::new();
    REF.get_or_init(|| in_process(SMALL, 1, &scratch("netns-inproc-small").join("run")))
}

/// The in-process run of FAULTS, recorded: (metrics.csv, bag directory).
fn faults_reference() -> &'static (String, PathBuf) {
    static REF: OnceLock<(String, PathBuf)> = OnceLock::new();
    REF.get_or_init(|| support::record_reference(FAULTS, &scratch("netns-inproc-faults")))
}

/// A run of SMALL with `placement` (host of each environment node): its metrics equal the
/// in-process run's, and every remote environment node served episodes.
fn remote_workers(tag: &str, hosts: usize, placement: &[usize]) {
    let expected = small_reference();
    let net = Net::new(tag, hosts);
    let dir = scratch(&format!("netns-{tag}"));
    let out = dir.join("run");
    let args = run_args(&format!("netns-{tag}"), SMALL);
    let mut graph = Graph::new(131, &dir);
    let started = start_graph(&mut graph, &net, &args, placement, &out, None, &[]);
    graph.wait_all_ok(TIMEOUT);
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
    assert_eq!(expected.lines().count(), 4, "header and three iterations");
    assert_eq!(&metrics, expected, "metrics differ from the in-process run");
    let total: u64 = started.envs.iter().map(|&i| served(&graph, i)).sum();
    for &i in &started.envs {
        let n = served(&graph, i);
        assert!(
            n > 0 && (placement.len() == 1 || n < total),
            "{} served {n} of {total} episodes",
            graph.procs[i].name
        );
    }
    for host in 1..hosts {
        let (rx, tx) = net.packets(host);
        assert!(
            rx > 0 && tx > 0,
            "nothing crossed host {host}'s link: {rx} received, {tx} sent"
        );
    }
}

#[test]
fn one_remote_environment_node_matches_the_in_process_run() {
    remote_workers("one", 2, &[1]);
}

#[test]
fn two_remote_environment_nodes_match_the_in_process_run() {
    remote_workers("two", 3, &[1, 2]);
}

#[test]
fn four_remote_environment_nodes_on_two_hosts_match_the_in_process_run() {
    remote_workers("four", 3, &[1, 2, 1, 2]);
}

/// The bag of a faulted run holds everything the in-process bag holds: it passes
/// `sprl bag verify`; the deterministic topics are byte-identical; the first requests
/// (attempt 0) are the in-process requests, byte for byte, and any others are retries; the
/// episode results, duplicates from retries set aside, are the in-process results.
fn check_bag(bag: &Path) {
    support::assert_bag_matches(bag, &faults_reference().1, false);
}

/// A faulted run of FAULTS with two workers (environment_0 in host 1, environment_1 in host
/// 2) and the recorder in the learner's host: `fault` is called once the run is up (the
/// graph, the net, the processes started) and returns, after doing its harm, the indices of
/// the processes it killed. Then the
/// metrics and the bag are checked; returns the graph for further checks.
fn faulted_run(
    tag: &str,
    before: impl FnOnce(&mut Net),
    fault: impl FnOnce(&mut Graph, &mut Net, &Started) -> Vec<usize>,
    update_extra: &[String],
) -> (Graph, Started, Duration) {
    let (expected, _) = faults_reference();
    let mut net = Net::new(tag, 3);
    before(&mut net);
    let dir = scratch(&format!("netns-{tag}"));
    let out = dir.join("run");
    let bag = dir.join("bag");
    let args = run_args(FAULTS_RUN_ID, FAULTS);
    let mut graph = Graph::new(132, &dir);
    let began = Instant::now();
    let started = start_graph(
        &mut graph,
        &net,
        &args,
        &[1, 2],
        &out,
        Some(&bag),
        update_extra,
    );
    let killed = fault(&mut graph, &mut net, &started);
    graph.wait(started.update, TIMEOUT);
    let took = began.elapsed();
    for i in (0..graph.procs.len()).filter(|i| !killed.contains(i)) {
        let status = graph.wait(i, TIMEOUT);
        assert!(
            status.success(),
            "{} exited with {status}\n{}",
            graph.procs[i].name,
            graph.logs_tail(30)
        );
    }
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
    assert_eq!(&metrics, expected, "metrics differ from the in-process run");
    let recorder = started.recorder.expect("a recorder");
    assert!(
        graph.log(recorder).contains("the run's last summary"),
        "{}",
        graph.log(recorder)
    );
    check_bag(&bag);
    eprintln!("{tag}: the faulted run took {took:?}");
    (graph, started, took)
}

#[test]
fn five_percent_loss_on_a_worker_link_changes_nothing() {
    let (graph, started, _) = faulted_run("loss", |net| net.loss(1, 5), |_, _, _| Vec::new(), &[]);
    for &i in &started.envs {
        assert!(
            served(&graph, i) > 0,
            "{} served nothing",
            graph.procs[i].name
        );
    }
}

/// The rate limit of the rate test: 1 Mbit/s with a 4 KB bucket (under three full frames),
/// or `SPRL_NETNS_RATE` / `SPRL_NETNS_BURST` (tc syntax). At 256kbit the limited worker is
/// starved (README, "Workers on other hosts"): the run still ends right, but this test fails
/// on its "served nothing" check.
fn rate() -> String {
    std::env::var("SPRL_NETNS_RATE").unwrap_or("1mbit".into())
}

fn burst() -> String {
    std::env::var("SPRL_NETNS_BURST").unwrap_or("4kb".into())
}

#[test]
fn a_tight_rate_limit_on_a_worker_link_changes_nothing() {
    let (graph, started, _) = faulted_run(
        "rate",
        |net| net.rate(1, &rate(), &burst()),
        |_, _, _| Vec::new(),
        &[],
    );
    for &i in &started.envs {
        assert!(
            served(&graph, i) > 0,
            "{} served nothing",
            graph.procs[i].name
        );
    }
}

#[test]
fn a_worker_cut_off_for_three_seconds_changes_nothing() {
    let (graph, started, _) = faulted_run(
        "cut",
        |_| {},
        |graph, net, started| {
            wait_for_line(graph, started.update, "updated iteration=0");
            net.cut(1);
            std::thread::sleep(Duration::from_secs(3));
            net.restore(1);
            assert!(
                graph.procs[started.update]
                    .child
                    .try_wait()
                    .unwrap()
                    .is_none(),
                "the run ended during the cut: not a mid-run fault"
            );
            Vec::new()
        },
        &[],
    );
    let log = graph.log(started.update);
    assert!(
        log.contains("asking again"),
        "the update node never missed the cut worker's episodes:\n{log}"
    );
    for &i in &started.envs {
        assert!(
            served(&graph, i) > 0,
            "{} served nothing",
            graph.procs[i].name
        );
    }
}

#[test]
fn a_worker_host_deleted_mid_run_changes_nothing() {
    let (graph, started, _) = faulted_run(
        "gone",
        |_| {},
        |graph, net, started| {
            wait_for_line(graph, started.update, "updated iteration=0");
            net.delete(2);
            assert!(
                graph.procs[started.update]
                    .child
                    .try_wait()
                    .unwrap()
                    .is_none(),
                "the run ended before the deletion: not a mid-run fault"
            );
            vec![started.envs[1]]
        },
        &support_timeout(),
    );
    let log = graph.log(started.update);
    assert!(
        log.contains("asking again"),
        "the update node never re-requested the lost worker's episodes:\n{log}"
    );
    assert!(served(&graph, started.envs[0]) > 0);
}

/// The update node's retry wait in the deletion test: every iteration after the deletion
/// waits once for the lost worker's share before asking the others.
fn support_timeout() -> Vec<String> {
    p("episode_timeout:=0.5".into()).to_vec()
}

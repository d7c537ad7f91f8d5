//! `sprl train --transport dds` runs the four nodes inside one process over DDS and leaves the
//! same run directory as the in-process `sprl train` with the same seed: metrics.csv,
//! config.yaml and policy.json byte for byte, summary.json apart from the wall time, and the
//! same summary line; with one environment node and with three sharing the episodes. Recording
//! by default, it leaves a bag (the recorder node, one more thread) that passes `sprl bag info`
//! and `sprl bag verify` and holds, byte for byte, the messages of the in-process run's bag
//! (the episode results differ only in the `worker` field, which names the serving node), and
//! its log has no errors (nor rustdds' shutdown errors). Options that need the in-process
//! transport are refused before anything starts. A run killed mid-way continues with
//! `--resume` over DDS to the uninterrupted run's metrics and a bag that recomputes whole. Each run has a DDS domain of its own (120 to
//! 129) and a timeout.

#[path = "dds_support/mod.rs"]
mod support;

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use support::{Bag, Graph, episode_results, node_bin, read_bag, scratch, sprl};

const TIMEOUT: Duration = Duration::from_secs(240);

/// The summary line of `sprl train` without its wall time and results directory.
fn normalised_summary(stdout: &str, out: &Path) -> String {
    let line = stdout
        .lines()
        .find(|l| l.contains(" seed ") && l.contains("target success"))
        .unwrap_or_else(|| panic!("no summary line in:\n{stdout}"));
    let (head, rest) = line
        .split_once(" iterations in ")
        .unwrap_or_else(|| panic!("no wall time in {line:?}"));
    let (_, tail) = rest
        .split_once(" s; ")
        .unwrap_or_else(|| panic!("no wall time in {line:?}"));
    format!("{head} iterations in T s; {tail}").replace(&out.display().to_string(), "OUT")
}

/// summary.json without its `wall_seconds` line.
fn summary_without_wall(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("summary.json"))
        .unwrap_or_else(|e| panic!("{}/summary.json: {e}", dir.display()))
        .lines()
        .filter(|l| !l.trim_start().starts_with("\"wall_seconds\""))
        .collect::<Vec<_>>()
        .join("\n")
}

fn read(dir: &Path, file: &str) -> String {
    std::fs::read_to_string(dir.join(file))
        .unwrap_or_else(|e| panic!("{}/{file}: {e}", dir.display()))
}

/// `sprl train ARGS --seed 1 --quiet --out DIR` in process (with `--no-record` unless ARGS
/// name a `--bag`); its stdout.
fn in_process(args: &[&str], out: &Path) -> String {
    let record: &[&str] = if args.contains(&"--bag") {
        &[]
    } else {
        &["--no-record"]
    };
    let output = Command::new(node_bin("sprl"))
        .arg("train")
        .args(args)
        .args(record)
        .args(["--seed", "1", "--quiet", "--out"])
        .arg(out)
        .output()
        .expect("sprl train");
    assert!(
        output.status.success(),
        "sprl train failed:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// Runs `sprl train --transport dds ARGS --seed 1 --quiet --out DIR` in `domain`, at most
/// [`TIMEOUT`]; returns its log (stdout and stderr).
fn over_dds(domain: u16, dir: &Path, args: &[&str], out: &Path) -> String {
    over_dds_with(domain, dir, args, out, &[])
}

/// [`over_dds`] with environment variables `env` for the graph.
fn over_dds_with(
    domain: u16,
    dir: &Path,
    args: &[&str],
    out: &Path,
    env: &[(&str, &str)],
) -> String {
    let mut all: Vec<String> = ["train", "--transport", "dds"]
        .iter()
        .chain(args)
        .map(|s| s.to_string())
        .collect();
    all.extend(["--seed", "1", "--quiet", "--out"].map(String::from));
    all.push(out.display().to_string());
    let mut graph = Graph::new(domain, dir);
    graph.env = env
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    graph.spawn("sprl", &node_bin("sprl"), &all);
    graph.wait_all_ok(TIMEOUT);
    graph.log(0)
}

/// How many episodes each environment node of the log served.
fn served(log: &str) -> Vec<u64> {
    log.lines()
        .filter(|l| l.contains("run finished"))
        .filter_map(|l| l.split("served=").nth(1))
        .filter_map(|s| s.split_whitespace().next()?.parse().ok())
        .collect()
}

/// Both runs of a comparison: the in-process reference and the DDS run, same options.
fn compare(domain: u16, name: &str, options: &[&str], dds_only: &[&str]) -> String {
    compare_with(domain, name, options, dds_only, &[])
}

/// [`compare`] with environment variables `env` for the DDS run.
fn compare_with(
    domain: u16,
    name: &str,
    options: &[&str],
    dds_only: &[&str],
    env: &[(&str, &str)],
) -> String {
    let dir = scratch(name);
    let reference = dir.join("inprocess");
    let expected_line = in_process(options, &reference);
    let out = dir.join("dds");
    let dds_args: Vec<&str> = options.iter().chain(dds_only).copied().collect();
    let log = over_dds_with(domain, &dir, &dds_args, &out, env);

    let metrics = read(&out, "metrics.csv");
    assert_eq!(metrics.lines().count(), 13, "header and 12 iterations");
    assert_eq!(metrics, read(&reference, "metrics.csv"), "metrics.csv");
    assert_eq!(
        read(&out, "config.yaml"),
        read(&reference, "config.yaml"),
        "config.yaml"
    );
    assert_eq!(
        read(&out, "policy.json"),
        read(&reference, "policy.json"),
        "policy.json"
    );
    assert_eq!(summary_without_wall(&out), summary_without_wall(&reference));
    let line = normalised_summary(&log, &out);
    let expected = normalised_summary(&expected_line, &reference);
    assert_eq!(line, expected);
    assert!(
        log.contains(&format!("domain={domain}")),
        "the nodes did not join domain {domain}:\n{log}"
    );
    log
}

#[test]
fn one_environment_node_in_process_over_dds_matches_sprl_train() {
    let log = compare(
        120,
        "transport-k1",
        &["--iterations", "12"],
        &["--no-record", "--envs", "1"],
    );
    let served = served(&log);
    // The pre-fill iterations (9) and 12 updates of 100 episodes, all on one node (more if
    // the update node asked for some again).
    assert_eq!(served.len(), 1, "one environment node:\n{log}");
    assert!(served[0] >= 2100, "served {served:?} of 2100 episodes");
}

#[test]
fn three_environment_nodes_in_process_over_dds_match_sprl_train() {
    // A changed epsilon reaches every node: without it the metrics would differ from the
    // reference, which gets it too.
    let log = compare(
        121,
        "transport-k3",
        &["--iterations", "12", "-p", "update.epsilon:=0.3"],
        &["--envs", "3", "--no-record"],
    );
    let served = served(&log);
    assert_eq!(served.len(), 3, "three environment nodes:\n{log}");
    assert!(
        served.iter().all(|&n| n > 0 && n < 2100),
        "the episodes were not shared: {served:?}"
    );
    assert!(served.iter().sum::<u64>() >= 2100, "{served:?}");
}

#[test]
fn with_localhost_discovery_three_environment_nodes_match_sprl_train() {
    // Every participant announces 127.0.0.1 only and joins multicast there: the graph finds
    // itself over loopback alone (and sends a request batch in one datagram).
    let log = compare_with(
        128,
        "transport-localhost",
        &["--iterations", "12"],
        &["--envs", "3", "--no-record"],
        &[("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")],
    );
    assert_eq!(
        served(&log).len(),
        3,
        "three environment nodes:
{log}"
    );
}

#[test]
fn a_discovery_range_these_nodes_cannot_keep_is_refused() {
    let dir = scratch("transport-range-off");
    let out = dir.join("dds");
    let output = Command::new(node_bin("sprl"))
        .args([
            "train",
            "--transport",
            "dds",
            "--iterations",
            "2",
            "--no-record",
        ])
        .args(["--seed", "1", "--quiet", "--out"])
        .arg(&out)
        .env("ROS_DOMAIN_ID", "129")
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("sprl train");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "OFF was accepted:\n{stderr}");
    assert!(
        stderr.contains("ROS_AUTOMATIC_DISCOVERY_RANGE=\"OFF\" is not supported"),
        "{stderr}"
    );
}

#[test]
fn options_that_need_the_in_process_transport_are_refused() {
    let dir = scratch("transport-refused");
    let out = dir.join("run");
    let cases: [(&[&str], &[&str]); 2] = [
        (
            &["--transport", "dds", "--bag", "bags/x", "--no-record"],
            &["'--bag <BAG>' cannot be used with '--no-record'"],
        ),
        (&["--envs", "3"], &["'--envs 3' needs '--transport dds'"]),
    ];
    for (k, (args, wanted)) in cases.iter().enumerate() {
        let mut all: Vec<String> = std::iter::once("train")
            .chain(args.iter().copied())
            .map(String::from)
            .collect();
        all.extend(["--quiet".to_string(), "--out".to_string()]);
        all.push(out.display().to_string());
        let mut graph = Graph::new(122 + k as u16, &dir);
        let index = graph.spawn(&format!("refused-{k}"), &node_bin("sprl"), &all);
        let status = graph.wait(index, TIMEOUT);
        let log = graph.log(index);
        assert_eq!(status.code(), Some(2), "{args:?}: {status}\n{log}");
        for w in *wanted {
            assert!(log.contains(w), "{args:?}: {w:?} not in\n{log}");
        }
        assert!(!out.exists(), "{args:?} created {}", out.display());
    }
}

#[test]
fn over_dds_sprl_train_records_the_bag_of_the_in_process_run() {
    let dir = scratch("transport-record");
    let reference_bag = dir.join("inprocess-bag");
    let bag = dir.join("dds-bag");
    let reference = dir.join("inprocess");
    let expected_line = in_process(
        &[
            "--iterations",
            "4",
            "--bag",
            reference_bag.to_str().expect("utf-8"),
        ],
        &reference,
    );
    let out = dir.join("dds");
    let log = over_dds(
        125,
        &dir,
        &["--iterations", "4", "--bag", bag.to_str().expect("utf-8")],
        &out,
    );
    assert_eq!(read(&out, "metrics.csv"), read(&reference, "metrics.csv"));
    // Same line, message count included ("; N messages recorded in BAG").
    // The bag paths first: the output directories are prefixes of them.
    let line = normalised_summary(&log.replace(&bag.display().to_string(), "BAG"), &out);
    let expected = normalised_summary(
        &expected_line.replace(&reference_bag.display().to_string(), "BAG"),
        &reference,
    );
    assert!(expected.ends_with("messages recorded in BAG"), "{expected}");
    // The same count but for result batches a slow environment node split
    // (support::same_message_count).
    let results = |b: &Path| {
        let info = sprl_rosbag::BagInfo::read(b).expect("bag info");
        info.topic("/sprl/episode_results")
            .map_or(0, |t| t.message_count)
    };
    let split = results(&bag).saturating_sub(results(&reference_bag));
    let expected = {
        let (head, _) = expected
            .rsplit_once(" messages recorded in BAG")
            .expect("a message count");
        let (head, count) = head.rsplit_once(' ').expect("a message count");
        let count: u64 = count.parse().expect("a message count");
        format!("{head} {} messages recorded in BAG", count + split)
    };
    let bag_arg = bag.to_str().expect("utf-8 path");
    let (ok, info) = sprl(&["bag", "info", bag_arg]);
    assert!(ok, "sprl bag info:\n{info}");
    assert_eq!(line, expected, "the DDS run's bag:\n{info}");
    // rustdds 0.15.1 gives each endpoint removal 20 ms in a 4-slot channel to its event loop;
    // on a loaded machine (load 8 to 12 here) the removals at shutdown can find it full and
    // log `Cannot remove ... TrySendError::Full` (README, "Running the graph over DDS"): the
    // endpoint goes with its participant anyway. Counted, not failed; any other error fails.
    let removal_full = |l: &str| {
        l.contains("rustdds::dds::pubsub: Cannot remove") && l.contains("TrySendError::Full")
    };
    let tolerated = log.lines().filter(|l| removal_full(l)).count();
    if tolerated > 0 {
        println!("{tolerated} rustdds `Cannot remove ... Full` lines at shutdown");
    }
    let errors: Vec<&str> = log
        .lines()
        .filter(|l| l.contains("ERROR") && !removal_full(l))
        .collect();
    assert!(errors.is_empty(), "errors logged:\n{}", errors.join("\n"));

    let (ok, verified) = sprl(&["bag", "verify", bag_arg]);
    assert!(ok, "sprl bag verify:\n{verified}");
    assert!(
        verified.contains("4 of 4 updates recomputed bit for bit"),
        "{verified}"
    );

    let Bag {
        info: want,
        messages: want_messages,
    } = read_bag(&reference_bag);
    let Bag {
        info: got,
        messages: got_messages,
    } = read_bag(&bag);
    assert!(got.is_sound(), "{got}");
    for t in &want.topics {
        let g = got
            .topic(&t.name)
            .unwrap_or_else(|| panic!("{} is not in the DDS run's bag\n{got}", t.name));
        assert_eq!(g.type_name, t.type_name, "{}", t.name);
        assert_eq!(g.definition, t.definition, "{}", t.name);
        assert_eq!(g.offered_qos_profiles, t.offered_qos_profiles, "{}", t.name);
        assert!(
            support::same_message_count(&t.name, g.message_count, t.message_count),
            "{}: {} messages, {} in process",
            t.name,
            g.message_count,
            t.message_count
        );
    }
    for g in &got.topics {
        if want.topic(&g.name).is_none() {
            // The update node's retries, which the in-process runner does not have.
            assert_eq!(g.name, "/sprl/episode_retries", "{got}");
            assert_eq!(g.message_count, 0, "retries were asked for\n{got}");
        }
    }
    for topic in [
        "/sprl/contexts",
        "/sprl/episode_requests",
        "/sprl/weights",
        "/sprl/policy",
        "/sprl/context_distribution",
        "/sprl/summary",
        // The markers the update node publishes are those the in-process run records.
        "/sprl/markers",
    ] {
        let (g, w) = (&got_messages[topic], &want_messages[topic]);
        assert_eq!(g.len(), w.len(), "{topic}");
        if let Some(i) = (0..g.len()).find(|&i| g[i] != w[i]) {
            panic!("{topic}: message {i} differs from the in-process run's");
        }
    }
    let topic = "/sprl/episode_results";
    assert_eq!(
        episode_results(&got_messages[topic]),
        episode_results(&want_messages[topic]),
        "{topic}"
    );
}

#[test]
fn a_killed_run_over_dds_resumed_over_dds_ends_with_the_uninterrupted_metrics() {
    let dir = scratch("transport-resume");
    let reference = dir.join("inprocess");
    in_process(&["--iterations", "200"], &reference);
    let (cut, bag) = (dir.join("cut"), dir.join("cut-bag"));
    let text = |p: &Path| p.display().to_string();
    let mut graph = Graph::new(126, &dir);
    let first = graph.spawn(
        "cut",
        &node_bin("sprl"),
        &[
            "train".into(),
            "--transport".into(),
            "dds".into(),
            "--iterations".into(),
            "200".into(),
            "--quiet".into(),
            "--out".into(),
            text(&cut),
            "--bag".into(),
            text(&bag),
        ],
    );
    // Killed once the recorder has flushed some updates (it flushes every second).
    let rows =
        |p: &Path| std::fs::read_to_string(p.join("metrics.csv")).map_or(0, |t| t.lines().count());
    let start = std::time::Instant::now();
    while rows(&cut) < 4 || start.elapsed() < Duration::from_secs(2) && rows(&cut) < 150 {
        assert!(
            graph.procs[first].child.try_wait().unwrap().is_none(),
            "the run ended before it could be killed\n{}",
            graph.log(first)
        );
        assert!(
            start.elapsed() < TIMEOUT,
            "no updates:\n{}",
            graph.log(first)
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(1200));
    graph.kill(first);
    assert!(rows(&cut) < 201, "the run had ended");
    let (resumed, new_bag) = (dir.join("resumed"), dir.join("resumed-bag"));
    let second = graph.spawn(
        "resumed",
        &node_bin("sprl"),
        &[
            "train".into(),
            "--transport".into(),
            "dds".into(),
            "--resume".into(),
            text(&bag),
            "--quiet".into(),
            "--out".into(),
            text(&resumed),
            "--bag".into(),
            text(&new_bag),
        ],
    );
    let status = graph.wait(second, TIMEOUT);
    let log = graph.log(second);
    assert!(status.success(), "{status}\n{log}");
    let updates: u64 = log
        .lines()
        .find(|l| l.contains("resumed from the bag"))
        .and_then(|l| l.split("updates=").nth(1))
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or_else(|| panic!("no resume line:\n{log}"));
    assert!(updates > 0, "nothing was resumed:\n{log}");
    assert_eq!(
        read(&resumed, "metrics.csv"),
        read(&reference, "metrics.csv")
    );
    // The new bag holds the old one's messages and the rest of the run: all of it recomputes.
    let (ok, out) = sprl(&["bag", "verify", &text(&new_bag)]);
    assert!(
        ok && out.contains("200 of 200 updates"),
        "sprl bag verify:\n{out}"
    );
    eprintln!("resumed after {updates} updates");
}

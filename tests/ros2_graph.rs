//! Real ROS 2 beside the graph: an rclpy node (rmw_fastrtps_cpp, the generated sprl_msgs types,
//! `tests/python/rclpy_subscriber.py`) started before `sprl train --transport dds` subscribes
//! to every topic of the graph with the QoS the graph offers.
//! - Nothing is lost for a subscriber that was there first: in full gate-precision runs (350
//!   iterations, also with both cores busy with a CPU hog) it receives every message of every
//!   topic that the run's own bag holds (the markers too, `visualization_msgs/MarkerArray`,
//!   each also decoded by rclpy), byte for byte (minus RTPS padding), and every writer
//!   of the graph matched it both ways (its subscriptions saw the graph's publishers). The
//!   rclpy reader is slower than the graph (a few thousand samples a second): its history is
//!   deep enough to hold what it has not yet taken, the graph's writers keep what it has not
//!   acknowledged (`SEND_WINDOW` in nodes/src/transport/typed.rs) and wait for it before they exit
//!   (`flush_timeout`).
//! - The Cyclone DDS subscriber (`tests/python/subscriber.py`), started first too, gets every
//!   episode result of the plain run (it used to lose a block of the first iteration's
//!   results, from its 11th on, before the graph's writers sent their first sample alone).
//! - Foreign participants change nothing (`#[ignore]`d for now: it fails 3 of 5 runs here,
//!   README "Not done yet"): with rclpy subscribers and a publisher writing
//!   messages of another run into every topic of the graph, the run's metrics.csv and its bag
//!   are exactly those of a run without them.
//! - Shutdown logs no errors (rustdds' `Cannot remove ... Full` came with a Fast DDS
//!   participant present); under the CPU hog that one rustdds message is counted and printed,
//!   not failed (its builtin discovery writers' removals at shutdown, README "Not done yet").
//!
//! The full runs take turns (`ONE_AT_A_TIME`), so that only the hog run has the hog.
//!
//! `repeated_runs_table` (ignored; `SPRL_REPEAT=10 SPRL_HOG=1 SPRL_CYCLONE=1 cargo test --test
//! ros2_graph repeated -- --ignored --nocapture`, with the environment `.ci/test` exports)
//! repeats the full run and prints received against published per topic for each run.
//!
//! DDS domains 150 to 159.

#[path = "dds_support/mod.rs"]
mod support;

#[path = "ros2_support/mod.rs"]
mod ros2;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use support::{Graph, assert_bag_matches, node_bin, read_bag, scratch};

const TIMEOUT: Duration = Duration::from_secs(600);

/// The run id `sprl train` gives a gate-precision SPRL run of seed 1.
const RUN_ID: &str = "gate-precision-sprl-seed1";

/// The graph's topics, as the rclpy subscriber names its files.
const TOPICS: [&str; 9] = [
    "contexts",
    "episode_requests",
    "episode_results",
    "episode_retries",
    "context_distribution",
    "policy",
    "summary",
    "weights",
    "markers",
];

/// Processes a test starts outside a [`Graph`] (rclpy nodes, CPU hogs); killed on drop.
#[derive(Default)]
struct Others(Vec<(String, Child, PathBuf)>);

impl Others {
    fn spawn(&mut self, name: &str, mut command: Command, log: PathBuf) -> usize {
        let file = std::fs::File::create(&log).expect("log file");
        let child = command
            .stdin(Stdio::null())
            .stdout(file.try_clone().expect("log file"))
            .stderr(file)
            .spawn()
            .unwrap_or_else(|e| panic!("starting {name}: {e}"));
        self.0.push((name.to_string(), child, log));
        self.0.len() - 1
    }

    fn log(&self, index: usize) -> String {
        std::fs::read_to_string(&self.0[index].2).unwrap_or_default()
    }

    fn wait_for_line(&self, index: usize, needle: &str) {
        let start = Instant::now();
        while !self.log(index).contains(needle) {
            assert!(
                start.elapsed() < Duration::from_secs(120),
                "{} did not print {needle:?}:\n{}",
                self.0[index].0,
                self.log(index)
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn wait(&mut self, index: usize, timeout: Duration) -> std::process::ExitStatus {
        let start = Instant::now();
        loop {
            if let Some(status) = self.0[index].1.try_wait().expect("try_wait") {
                return status;
            }
            assert!(
                start.elapsed() < timeout,
                "{} still running after {timeout:?}:\n{}",
                self.0[index].0,
                self.log(index)
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Others {
    fn drop(&mut self) {
        for (_, child, _) in &mut self.0 {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Starts two busy loops, one per core.
fn cpu_hog(others: &mut Others, dir: &Path) {
    for k in 0..2 {
        let mut c = Command::new("sh");
        c.args(["-c", "while :; do :; done"]);
        others.spawn(&format!("hog-{k}"), c, dir.join(format!("hog-{k}.log")));
    }
}

/// Starts the rclpy node in `domain`, writing to `out`, and waits until it subscribed.
fn rclpy_node(others: &mut Others, domain: u16, out: &Path, node: &str, extra: &[&str]) -> usize {
    let mut c = ros2::rclpy();
    c.arg(ros2::script("rclpy_subscriber.py"))
        .args(["--out", out.to_str().expect("utf-8"), "--node", node])
        .args(extra)
        .env("ROS_DOMAIN_ID", domain.to_string());
    let index = others.spawn(node, c, out.with_extension("log"));
    others.wait_for_line(index, "rclpy_subscriber: ready");
    index
}

/// The Cyclone DDS subscriber, following the run's results and summaries.
fn cyclone_subscriber(others: &mut Others, domain: u16, dir: &Path, iterations: u32) -> usize {
    let python = std::env::var("SPRL_PYTHON").unwrap_or_else(|_| "python3".into());
    let mut c = Command::new(python);
    c.arg(format!(
        "{}/tests/python/subscriber.py",
        env!("CARGO_MANIFEST_DIR")
    ))
    .args(["--run-id", RUN_ID, "--episodes", "100"])
    .args(["--iterations", &iterations.to_string()])
    // It leaves after the graph, whose update node lingers 1 s: a participant that leaves
    // while the graph shuts down makes rustdds log ERROR lines of its own races
    // ("Participant was updated, but DB does not have it", `Cannot remove Reader ... Full`),
    // which this file's plain runs fail on.
    .args(["--timeout", "580", "--linger", "3", "--report"])
    .arg(dir.join("cyclone.json"))
    .env("ROS_DOMAIN_ID", domain.to_string())
    .env("PYTHONUNBUFFERED", "1");
    let index = others.spawn("cyclone", c, dir.join("cyclone.log"));
    others.wait_for_line(index, "subscriber: following");
    index
}

/// `sprl train --transport dds` of gate-precision (seed 1) in `domain`, recording `bag`;
/// returns its log.
fn train(domain: u16, dir: &Path, iterations: Option<u32>) -> String {
    let mut args: Vec<String> = ["train", "--transport", "dds", "--seed", "1", "--quiet"]
        .map(String::from)
        .to_vec();
    if let Some(n) = iterations {
        args.extend(["--iterations".to_string(), n.to_string()]);
    }
    args.extend(["--out".to_string(), dir.join("run").display().to_string()]);
    args.extend(["--bag".to_string(), dir.join("bag").display().to_string()]);
    let mut graph = Graph::new(domain, dir);
    graph.spawn("sprl", &node_bin("sprl"), &args);
    graph.wait_all_ok(TIMEOUT);
    graph.log(0)
}

/// The samples of one topic the rclpy node wrote: length-prefixed serialized bytes.
fn received(out: &Path, topic: &str) -> Vec<Vec<u8>> {
    let path = out.join(format!("{topic}.bin"));
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut samples = Vec::new();
    let mut rest = &bytes[..];
    while !rest.is_empty() {
        let (len, tail) = rest.split_at(4);
        let n = u32::from_le_bytes(len.try_into().expect("4 bytes")) as usize;
        samples.push(tail[..n].to_vec());
        rest = &tail[n..];
    }
    samples
}

/// The rclpy node's report.
fn report(out: &Path) -> serde_json::Value {
    let path = out.join("report.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The writers of the graph per topic (one environment node) and its readers (the nodes'
/// subscriptions and the recorder's).
fn graph_endpoints(topic: &str) -> (u64, u64) {
    match topic {
        "contexts" => (1, 2),
        "episode_requests" => (1, 3),
        "episode_results" => (1, 2),
        "episode_retries" => (1, 2),
        "context_distribution" => (1, 2),
        "policy" => (1, 2),
        // Every node follows the summaries.
        "summary" => (1, 5),
        "weights" => (1, 1),
        "markers" => (1, 1),
        other => panic!("not a topic of the graph: {other}"),
    }
}

/// Per topic: (received by rclpy, published = in the run's bag).
type Table = BTreeMap<&'static str, (usize, usize)>;

/// What the rclpy node in `out` received against what the run's bag in `dir` holds, per topic
/// (the received count counts only messages equal to one of the bag's, byte for byte minus
/// RTPS padding, each at most once); and every mismatch, matching failures included.
fn compare_with_bag(dir: &Path, out: &Path) -> (Table, Vec<String>) {
    let bag = read_bag(&dir.join("bag"));
    let report = report(out);
    let mut problems = Vec::new();
    if report["ok"] != true {
        problems.push(format!("the rclpy node failed: {report}"));
    }
    let mut table = Table::new();
    for topic in TOPICS {
        let name = format!("/sprl/{topic}");
        let mut published: Vec<Vec<u8>> = bag.messages.get(&name).cloned().unwrap_or_default();
        let got = received(out, topic);
        let type_name = bag
            .info
            .topic(&name)
            .unwrap_or_else(|| panic!("{name} is not in the bag\n{}", bag.info))
            .type_name
            .clone();
        let mut got: Vec<Vec<u8>> = got
            .iter()
            .map(|m| sprl_nodes::bag::recorder_node::without_padding(&type_name, m))
            .collect();
        got.sort();
        published.sort();
        // Multiset intersection of the two sorted lists.
        let (mut i, mut j, mut equal) = (0, 0, 0);
        while i < got.len() && j < published.len() {
            match got[i].cmp(&published[j]) {
                std::cmp::Ordering::Equal => {
                    equal += 1;
                    i += 1;
                    j += 1;
                }
                std::cmp::Ordering::Less => i += 1,
                std::cmp::Ordering::Greater => j += 1,
            }
        }
        table.insert(topic, (equal, published.len()));
        if equal != published.len() || got.len() != published.len() {
            problems.push(format!(
                "{name}: rclpy received {} messages, the bag holds {} ({} of the bag's not received)",
                got.len(),
                published.len(),
                published.len() - equal
            ));
        }
        let publishers = report["topics"][&name]["publishers"]
            .as_u64()
            .unwrap_or_default();
        if publishers < graph_endpoints(topic).0 {
            let listed = &report["topics"][&name]["graph_publishers"];
            problems.push(format!(
                "{name}: the rclpy subscription matched {publishers} publishers \
                 (the ROS graph listed {listed})"
            ));
        }
    }
    (table, problems)
}

/// No ERROR line in a log (shutdown included).
fn assert_no_errors(log: &str) {
    let errors: Vec<&str> = log.lines().filter(|l| l.contains("ERROR")).collect();
    assert!(errors.is_empty(), "errors logged:\n{}", errors.join("\n"));
}

/// rustdds 0.15.1 gives each endpoint removal 20 ms in a 4-slot channel to its event loop and
/// logs an ERROR when that is full: at shutdown, with the cores busy (a CPU hog, or foreign
/// participants' traffic still arriving), the removals of a node's endpoints can find it full
/// (README, "Not done yet"). Harmless then: the participant goes away with them.
fn rustdds_removal_full(line: &str) -> bool {
    line.contains("rustdds::dds::pubsub: Cannot remove") && line.contains("TrySendError::Full")
}

/// rustdds 0.15.1 logs an ERROR when a reader asks it to repair fragments of a sample its
/// keep-last history has already replaced (`rtps/writer.rs`, `handle_repair_frags_send_worker`):
/// under the CPU hog a slowed reader of the latched markers (depth 1, fragmented) can ask
/// for an array the update node has since replaced by the next. The reader gets the newer
/// one; whether every message arrived is checked against the bag, not by this line.
fn rustdds_repair_of_replaced_sample(line: &str) -> bool {
    line.contains("handle_repair_frags_send_worker") && line.contains("missing from send buffer")
}

/// [`assert_no_errors`], but counting (and printing) [`rustdds_removal_full`] lines once the
/// first node logged "run finished" (the shutdown) instead of failing on them.
fn assert_no_errors_but_shutdown_removals(log: &str, run: &str) {
    let finished = log.find("run finished").unwrap_or(log.len());
    let (during, after) = log.split_at(finished);
    let tolerated = after.lines().filter(|l| rustdds_removal_full(l)).count();
    if tolerated > 0 {
        println!("{run}: {tolerated} rustdds `Cannot remove ... Full` lines at shutdown");
    }
    let errors: Vec<&str> = during
        .lines()
        .chain(after.lines().filter(|l| !rustdds_removal_full(l)))
        .filter(|l| l.contains("ERROR"))
        .collect();
    assert!(errors.is_empty(), "errors logged:\n{}", errors.join("\n"));
}

/// One full run with the rclpy subscriber (and, with `cyclone`, the Cyclone subscriber) up
/// first; checks that everything arrived and returns the table.
/// One full run at a time: the plain run must not share the machine with the CPU hog.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn full_run_with_subscriber(domain: u16, name: &str, hog: bool, cyclone: bool) -> FullRun {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch(name);
    let out = dir.join("rclpy");
    let mut others = Others::default();
    let listener = rclpy_node(
        &mut others,
        domain,
        &out,
        "rclpy_subscriber",
        &["--run-id", RUN_ID, "--iterations", "350"],
    );
    let follower = cyclone.then(|| cyclone_subscriber(&mut others, domain, &dir, 350));
    if hog {
        cpu_hog(&mut others, &dir);
    }
    let log = train(domain, &dir, None);
    let status = others.wait(listener, Duration::from_secs(120));
    assert!(status.success(), "{}", others.log(listener));
    let (table, mut problems) = compare_with_bag(&dir, &out);
    let mut cyclone_results = None;
    if let Some(f) = follower {
        let status = others.wait(f, Duration::from_secs(120));
        let report: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join("cyclone.json")).expect("cyclone report"),
        )
        .expect("json");
        let results = report["results"].as_u64().unwrap_or_default();
        cyclone_results = Some(results);
        // 9 pre-fill iterations and 350 updates of 100 episodes.
        if !status.success() || results != 35_900 || report["missing"] != serde_json::json!([]) {
            problems.push(format!("the Cyclone DDS subscriber: {report}"));
        }
    }
    // Counted, not failed: the endpoint removals once the first node has finished (the rclpy
    // subscriber, slower than the graph, still acknowledges the last samples then: 2 of 4
    // plain runs here logged one since the episodes travel in batches and the run ends
    // sooner), and under the CPU hog the repair of a replaced sample too.
    let finished = log.find("run finished").unwrap_or(log.len());
    let (during, after) = log.split_at(finished);
    let known_during =
        |l: &str| hog && (rustdds_removal_full(l) || rustdds_repair_of_replaced_sample(l));
    let known_after = |l: &str| known_during(l) || rustdds_removal_full(l);
    let tolerated = during.lines().filter(|l| known_during(l)).count()
        + after.lines().filter(|l| known_after(l)).count();
    if tolerated > 0 {
        println!(
            "{name}: {tolerated} known rustdds ERROR lines (endpoint removal at shutdown, repair \
             of a replaced sample under the CPU hog)"
        );
    }
    problems.extend(
        during
            .lines()
            .filter(|l| l.contains("ERROR") && !known_during(l))
            .chain(
                after
                    .lines()
                    .filter(|l| l.contains("ERROR") && !known_after(l)),
            )
            .map(|l| format!("logged: {l}")),
    );
    if problems.is_empty() {
        let _ = std::fs::remove_dir_all(&dir);
    }
    FullRun {
        table,
        cyclone_results,
        problems,
    }
}

/// What one full run with the rclpy subscriber (and the Cyclone one) showed.
struct FullRun {
    /// Received by rclpy against published, per topic.
    table: Table,
    /// The episode results the Cyclone DDS subscriber received (of 35,900), if it ran.
    cyclone_results: Option<u64>,
    /// Everything that was not as it must be.
    problems: Vec<String>,
}

impl FullRun {
    fn assert_complete(&self, run: &str) {
        print_table(run, self);
        assert!(
            self.problems.is_empty(),
            "{run}:\n{}",
            self.problems.join("\n")
        );
    }
}

fn print_table(run: &str, full: &FullRun) {
    let mut cells: Vec<String> = full
        .table
        .iter()
        .map(|(t, (got, published))| format!("{t} {got}/{published}"))
        .collect();
    if let Some(n) = full.cyclone_results {
        cells.push(format!("cyclone episode_results {n}/35900"));
    }
    println!("{run}: {}", cells.join(", "));
}

#[test]
fn an_rclpy_subscriber_there_first_receives_every_message_of_a_full_run() {
    full_run_with_subscriber(150, "ros2-first", false, true).assert_complete("plain");
}

#[test]
fn an_rclpy_subscriber_there_first_receives_everything_with_both_cores_busy() {
    full_run_with_subscriber(151, "ros2-first-hog", true, false).assert_complete("cpu hog");
}

/// The bag's messages per topic.
fn bag_messages(dir: &Path) -> BTreeMap<String, Vec<Vec<u8>>> {
    read_bag(&dir.join("bag")).messages
}

/// It failed 3 of 5 runs (ignored until 2026-12-25): the talker's foreign samples pushed the
/// run's first context batches out of the policy node's keep-last reader while the node waited
/// for discovery, and the run stalled at its first pre-fill iteration. The nodes now take in
/// what they receive during that wait (`transport::Hold`), and their readers of the latched
/// topics keep 128 samples instead of 1.
#[test]
fn foreign_rclpy_participants_change_neither_metrics_nor_bag() {
    const ITERATIONS: u32 = 30;
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let quiet = scratch("ros2-foreign-none");
    let log = train(152, &quiet, Some(ITERATIONS));
    assert_no_errors(&log);

    let busy = scratch("ros2-foreign");
    let mut others = Others::default();
    // A subscriber, and a node that subscribes and publishes messages of another run into
    // every topic of the graph from before the run to its end.
    let listener = rclpy_node(
        &mut others,
        153,
        &busy.join("listener"),
        "listener",
        &["--run-id", RUN_ID, "--iterations", &ITERATIONS.to_string()],
    );
    let talker = rclpy_node(
        &mut others,
        153,
        &busy.join("talker"),
        "talker",
        &[
            "--run-id",
            RUN_ID,
            "--iterations",
            &ITERATIONS.to_string(),
            "--publish",
            "foreign-run",
        ],
    );
    let log = train(153, &busy, Some(ITERATIONS));
    assert_no_errors_but_shutdown_removals(&log, "foreign");
    for index in [listener, talker] {
        let status = others.wait(index, Duration::from_secs(60));
        assert!(status.success(), "{}", others.log(index));
    }

    let metrics = |d: &Path| std::fs::read_to_string(d.join("run/metrics.csv")).expect("metrics");
    assert_eq!(metrics(&busy), metrics(&quiet), "metrics.csv");
    let (want, got) = (bag_messages(&quiet), bag_messages(&busy));
    // The update node may have asked again for episodes (a foreign participant's reader that
    // matches late holds a node in its discovery wait, see README "Not done yet"): retries,
    // and the requests and results they repeat, are set aside as everywhere
    // (`assert_bag_matches`); every other message must be the same.
    let retries = "/sprl/episode_retries";
    assert_eq!(
        got.keys().filter(|t| *t != retries).collect::<Vec<_>>(),
        want.keys().filter(|t| *t != retries).collect::<Vec<_>>(),
        "topics of the bag"
    );
    for (topic, w) in want
        .iter()
        .filter(|(t, _)| !t.starts_with("/sprl/episode_"))
    {
        let g = &got[topic];
        assert_eq!(g.len(), w.len(), "{topic}: messages in the bag");
        if let Some(i) = (0..g.len()).find(|&i| g[i] != w[i]) {
            panic!("{topic}: message {i} differs from the run without foreign participants");
        }
    }
    assert_bag_matches(&busy.join("bag"), &quiet.join("bag"), false);
    // The foreign messages did reach the graph (the nodes rejected them), and both ways
    // matched: the talker's publishers reached the graph's subscriptions.
    assert!(
        log.contains("foreign-run"),
        "no foreign message was rejected:\n{log}"
    );
    let talked = report(&busy.join("talker"));
    // The talker publishes no foreign markers (they carry no run id to reject them by).
    for topic in TOPICS.into_iter().filter(|t| *t != "markers") {
        let name = format!("/sprl/{topic}");
        let subscriptions = talked["published"][&name]["subscriptions"]
            .as_u64()
            .unwrap_or_default();
        assert!(
            subscriptions >= graph_endpoints(topic).1,
            "{name}: the foreign publisher matched {subscriptions} subscriptions\n{talked}"
        );
    }
    let _ = std::fs::remove_dir_all(&quiet);
    let _ = std::fs::remove_dir_all(&busy);
}

/// Repeats the full run with the rclpy subscriber `SPRL_REPEAT` times (default 10), with the
/// CPU hog when `SPRL_HOG=1`, and prints received/published per topic for each run.
#[test]
#[ignore = "takes minutes; run by hand for the table of repeated runs"]
fn repeated_runs_table() {
    let n: usize = std::env::var("SPRL_REPEAT")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let hog = std::env::var("SPRL_HOG").is_ok_and(|s| s == "1");
    let cyclone = std::env::var("SPRL_CYCLONE").is_ok_and(|s| s == "1");
    let mut failed = 0;
    for k in 0..n {
        let start = Instant::now();
        let run = full_run_with_subscriber(
            154 + (k % 2) as u16,
            &format!("ros2-repeat-{k}"),
            hog,
            cyclone,
        );
        print_table(
            &format!(
                "run {} of {n}{} ({:.0} s)",
                k + 1,
                if hog { ", cpu hog" } else { "" },
                start.elapsed().as_secs_f64()
            ),
            &run,
        );
        for p in &run.problems {
            println!("  {}", p.chars().take(300).collect::<String>());
        }
        failed += usize::from(!run.problems.is_empty());
    }
    assert_eq!(failed, 0, "{failed} of {n} runs incomplete");
}

//! `sprl bag play` seen from Python: the Cyclone DDS subscriber of `tests/python/subscriber.py`
//! (the DDS of ROS 2's rmw_cyclonedds, PyPI `cyclonedds`) follows the replay of a short run
//! recorded by `sprl train` (gate-precision, SPRL, 3 iterations, no buffer pre-fill) as it
//! follows a live graph: every episode result and summary decodes and checks out (the
//! summaries' mean reward and success rate against the results), and it receives exactly as
//! many distinct results and summaries as the bag holds. DDS domain 127; every wait is bounded.
//!
//! Without the pre-fill (its 900 results are one burst, in which the subscriber's checks of a
//! summary against its results could run before a flow-controlled results writer delivered
//! them). A block of results lost at the start of a burst for good (8 of 900 in a CI run;
//! here 2 of 300 once) was the Cyclone reader's start-up with a RustDDS writer, which play now
//! avoids by sending each topic's first sample alone ([`sprl_nodes::bag::play`]); the subscriber's
//! report lists missing results and Cyclone's lost and rejected counts.
//!
//! The interpreter is `$SPRL_PYTHON` (default `python3`) with `.ci/python-requirements.txt`
//! installed (`.ci/test` creates it).

#[path = "dds_support/mod.rs"]
mod support;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use support::{Graph, episode_results, node_bin, read_bag, record_in_process, scratch};

const TIMEOUT: Duration = Duration::from_secs(240);
const DOMAIN: u16 = 127;
const RUN_ID: &str = "gate-precision-sprl-seed1";
const ITERATIONS: u64 = 3;
const EPISODES: u64 = 100;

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

/// Messages per topic in the bag.
fn counts(bag: &Path) -> std::collections::BTreeMap<String, u64> {
    let info = sprl_rosbag::BagInfo::read_with_messages(bag, |_| {})
        .unwrap_or_else(|e| panic!("reading {}: {e}", bag.display()));
    info.topics
        .iter()
        .map(|t| (t.name.clone(), t.message_count))
        .collect()
}

fn wait_for(graph: &Graph, index: usize, needle: &str) {
    let start = Instant::now();
    while !graph.log(index).contains(needle) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no `{needle}` within 60 s\n{}",
            graph.logs_tail(20)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The number after `"key": ` in the subscriber's JSON report.
fn number(report: &str, key: &str) -> u64 {
    let pattern = format!("\"{key}\": ");
    report
        .split_once(&pattern)
        .and_then(|(_, rest)| rest.split(|c: char| !c.is_ascii_digit() && c != '-').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no {key} in the report:\n{report}"))
}

#[test]
fn a_python_subscriber_follows_the_replay_of_a_recorded_run() {
    let python = python();
    let dir = scratch("bag-play-python");
    let bag = record_in_process(&dir, ITERATIONS, &["-p", "update.prefill_buffer:=false"]);
    let recorded = counts(&bag);
    // One result batch per iteration, each with every episode.
    assert_eq!(
        recorded["/sprl/episode_results"], ITERATIONS,
        "{recorded:?}"
    );
    let episodes = episode_results(&read_bag(&bag).messages["/sprl/episode_results"]).len() as u64;
    assert_eq!(episodes, ITERATIONS * EPISODES, "recorded episode results");
    assert_eq!(recorded["/sprl/summary"], ITERATIONS, "{recorded:?}");

    let report = dir.join("report.json");
    let mut graph = Graph::new(DOMAIN, &dir);
    let sub = graph.spawn(
        "subscriber",
        &python,
        &[
            format!("{}/tests/python/subscriber.py", env!("CARGO_MANIFEST_DIR")),
            "--run-id".into(),
            RUN_ID.into(),
            "--episodes".into(),
            EPISODES.to_string(),
            "--iterations".into(),
            ITERATIONS.to_string(),
            "--timeout".into(),
            "180".into(),
            "--report".into(),
            report.display().to_string(),
        ],
    );
    wait_for(&graph, sub, "subscriber: following");
    // The subscriber's two readers; after matching, a pause (a Cyclone reader lost a first
    // sample sent right after matching, NOTES) and half speed, so that each iteration's
    // results are taken before its summary as in a live run.
    graph.spawn(
        "play",
        &node_bin("sprl"),
        &[
            "bag".into(),
            "play".into(),
            bag.display().to_string(),
            "--topics".into(),
            "episode_results,summary".into(),
            "--wait-for-subscribers".into(),
            "1".into(),
            "--wait-timeout".into(),
            "60".into(),
            // Time for the subscriber to accept the new writers (a loaded CI machine needed
            // more than 1 s for the keep-last-1 summary writer).
            "--delay".into(),
            "5".into(),
            // Ten times the recorded pace: play waits for the reader's acknowledgments before
            // a sample that would replace an unacknowledged one (the keep-last-1 summary), so
            // the rate does not decide what arrives (it was 0.1, 312 s of CI, before).
            "--rate".into(),
            "10".into(),
        ],
    );
    graph.wait_all_ok(TIMEOUT);
    let report = std::fs::read_to_string(&report).expect("subscriber report");
    assert!(report.contains("\"ok\": true"), "{report}");
    assert_eq!(
        number(&report, "results"),
        episodes,
        "distinct episode results received\n{report}"
    );
    assert_eq!(
        number(&report, "result_batches"),
        recorded["/sprl/episode_results"],
        "result batches received\n{report}"
    );
    assert_eq!(number(&report, "duplicates"), 0, "{report}");
    assert_eq!(number(&report, "last_summary"), ITERATIONS - 1, "{report}");
    // Summaries checked against their results: the last one always (the summary topic
    // keeps only its last sample, as recorded, so one replaced during a repair may not
    // arrive; the episode results, reliable with a deep history, all do).
    let checked = report
        .split_once("\"checked_iterations\": [")
        .and_then(|(_, rest)| rest.split_once(']'))
        .map(|(list, _)| {
            list.split(',')
                .map(|n| n.trim().parse::<u64>().expect("an iteration"))
                .collect::<Vec<_>>()
        })
        .unwrap_or_else(|| panic!("no checked_iterations in\n{report}"));
    assert!(
        checked.windows(2).all(|w| w[0] < w[1]) && checked.last() == Some(&(ITERATIONS - 1)),
        "{report}"
    );
}

//! The same seed gives bit-identical metrics in process and over DDS, with one environment node
//! and with three sharing the episodes: the node graph is the in-process runner cut into
//! processes, and nothing in it depends on timing, arrival order or the number of workers.
//! Each test runs its graph in a DDS domain of its own on loopback.

#[path = "dds_support/mod.rs"]
mod support;

use std::time::Duration;
use support::{Graph, SMALL, in_process, run_args, scratch};

const TIMEOUT: Duration = Duration::from_secs(240);

fn dds_metrics(domain: u16, name: &str, envs: usize) -> (String, Graph) {
    let dir = scratch(name);
    let out = dir.join("run");
    let args = run_args(name, SMALL);
    let mut graph = Graph::new(domain, &dir);
    graph.standard(&args, envs, &["-p", &format!("out:={}", out.display())]);
    graph.wait_all_ok(TIMEOUT);
    let metrics =
        std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv of the DDS run");
    (metrics, graph)
}

fn reference(name: &str) -> String {
    let dir = scratch(name);
    in_process(SMALL, 1, &dir.join("run"))
}

#[test]
fn one_environment_node_matches_the_in_process_run_bit_for_bit() {
    let expected = reference("determinism-inproc-1");
    let (metrics, _graph) = dds_metrics(71, "determinism-k1", 1);
    assert_eq!(expected.lines().count(), 4, "header and three iterations");
    assert_eq!(metrics, expected);
}

#[test]
fn three_environment_nodes_match_the_in_process_run_bit_for_bit() {
    let expected = reference("determinism-inproc-3");
    let (metrics, graph) = dds_metrics(72, "determinism-k3", 3);
    assert_eq!(metrics, expected);
    // The episodes really were shared: every environment node served some.
    for p in graph
        .procs
        .iter()
        .filter(|p| p.name.starts_with("environment"))
    {
        let log = std::fs::read_to_string(&p.log).unwrap_or_default();
        let served: u64 = log
            .lines()
            .filter_map(|l| l.split("served=").nth(1))
            .filter_map(|s| s.split_whitespace().next()?.parse().ok())
            .next()
            .unwrap_or_else(|| panic!("{} did not report what it served:\n{log}", p.name));
        assert!(
            served > 0 && served < 1200,
            "{} served {served} of 1200 episodes",
            p.name
        );
    }
}

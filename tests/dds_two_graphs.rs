//! Two graphs in one DDS domain, under the same node names and topics but with different run
//! ids and seeds, do not disturb each other: each finishes with the metrics of its own run in
//! process, bit for bit. Every message carries its run id and the nodes drop the other run's
//! (as they drop a stranger's), and discovery waits for nodes by name, which the other graph's
//! nodes share, without letting them stand in for the own graph's readers.

#[path = "dds_support/mod.rs"]
mod support;

use std::time::Duration;
use support::{Graph, in_process, run_args, scratch};

const TIMEOUT: Duration = Duration::from_secs(300);

/// A run of four iterations; the seed goes to every node.
fn overrides() -> Vec<(&'static str, &'static str)> {
    vec![
        ("setting", "gate-precision"),
        ("update.algorithm", "sprl"),
        ("update.iterations", "4"),
    ]
}

#[test]
fn two_graphs_in_one_domain_with_different_run_ids_each_match_their_in_process_run() {
    const DOMAIN: u16 = 190;
    let runs = [("two-graphs-a", 1u64), ("two-graphs-b", 2u64)];
    let mut graphs = Vec::new();
    for (run_id, seed) in runs {
        let dir = scratch(run_id);
        let mut args = run_args(run_id, &overrides());
        args.extend(["-p".to_string(), format!("seed:={seed}")]);
        let out = dir.join("run");
        let mut graph = Graph::new(DOMAIN, &dir);
        graph.standard(&args, 1, &["-p", &format!("out:={}", out.display())]);
        graphs.push((run_id, seed, out, graph));
    }
    for (run_id, seed, out, graph) in &mut graphs {
        graph.wait_all_ok(TIMEOUT);
        let metrics = std::fs::read_to_string(out.join("metrics.csv"))
            .unwrap_or_else(|e| panic!("metrics.csv of {run_id}: {e}"));
        let reference = in_process(&overrides(), *seed, &scratch(&format!("{run_id}-inproc")));
        assert_eq!(
            metrics.lines().count(),
            5,
            "{run_id}: header and four iterations"
        );
        assert_eq!(
            metrics, reference,
            "{run_id} (seed {seed}) differs from its own run"
        );
    }
    let (a, b) = (&graphs[0].2, &graphs[1].2);
    let read = |p: &std::path::Path| std::fs::read_to_string(p.join("metrics.csv")).unwrap();
    assert_ne!(read(a), read(b), "the two seeds must give different runs");
}

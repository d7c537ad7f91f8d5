//! Faults on the graph leave the run unchanged: an environment node killed mid-run and
//! restarted, and a stranger publishing malformed, wrong-sized, non-finite and foreign-run
//! messages on the graph's topics. The final metrics are those of the in-process run, and each
//! rejected message is logged with its topic and field.

#[path = "dds_support/mod.rs"]
mod support;

use std::time::{Duration, Instant};

use sprl_msgs::msg;
use sprl_nodes::transport::{self, NodeSpec, Transport};
use support::{Graph, in_process, run_args, scratch};

const TIMEOUT: Duration = Duration::from_secs(300);

/// Longer than the determinism runs, so that there is a "mid-run" to kill in.
const LONGER: &[(&str, &str)] = &[
    ("setting", "gate-global"),
    ("update.algorithm", "creps"),
    ("update.iterations", "30"),
];

fn wait_for_line(graph: &Graph, index: usize, needle: &str, timeout: Duration) {
    let start = Instant::now();
    while !graph.log(index).contains(needle) {
        assert!(
            start.elapsed() < timeout,
            "no `{needle}` after {timeout:?}\n{}",
            graph.logs_tail(30)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn killing_and_restarting_an_environment_node_keeps_the_final_metrics() {
    let expected = in_process(LONGER, 1, &scratch("faults-kill-inproc").join("run"));
    let dir = scratch("faults-kill");
    let out = dir.join("run");
    let args = run_args("faults-kill", LONGER);
    let mut graph = Graph::new(75, &dir);
    graph.standard(
        &args,
        3,
        &[
            "-p",
            &format!("out:={}", out.display()),
            "-p",
            "episode_timeout:=1.0",
        ],
    );
    // Processes: update, environment_0..2, policy, curriculum.
    let (update, victim) = (0, 2);
    wait_for_line(&graph, update, "updated iteration=0", TIMEOUT);
    graph.kill(victim);
    std::thread::sleep(Duration::from_millis(1500));
    let restarted = graph.node(
        "environment",
        "environment_1",
        &args,
        &["-p", "worker_index:=1", "-p", "workers:=3"],
    );
    graph.wait(update, TIMEOUT);
    for i in [0, 1, 3, 4, 5, restarted] {
        let status = graph.wait(i, TIMEOUT);
        assert!(
            status.success(),
            "{} exited with {status}\n{}",
            graph.procs[i].name,
            graph.logs_tail(30)
        );
    }
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
    assert_eq!(metrics, expected);
    let log = graph.log(update);
    assert!(
        log.contains("asking again"),
        "the update node never re-requested:\n{log}"
    );
}

fn stranger(domain: u16) -> Transport {
    Transport::new(NodeSpec {
        name: "stranger".into(),
        namespace: "/sprl".into(),
        remaps: Vec::new(),
        domain_id: domain,
        parameters: Vec::new(),
        parameter_check: None,
    })
    .expect("stranger node")
}

#[test]
fn malformed_messages_are_rejected_with_topic_and_field_and_change_nothing() {
    const SMALL: &[(&str, &str)] = support::SMALL;
    let expected = in_process(SMALL, 1, &scratch("faults-bad-inproc").join("run"));
    let dir = scratch("faults-bad");
    let out = dir.join("run");
    let run_id = "faults-bad";
    let args = run_args(run_id, SMALL);
    let domain = 76;
    let mut bad = stranger(domain);
    let results = bad.publisher(&transport::EPISODE_RESULTS).unwrap();
    let requests = bad.publisher(&transport::EPISODE_REQUESTS).unwrap();
    let policies = bad.publisher(&transport::POLICY).unwrap();
    let result = |iteration, episode, reward, run: &str| msg::EpisodeResultBatch {
        run_id: run.into(),
        iteration,
        episodes: vec![episode],
        rewards: vec![reward],
        successes: vec![false],
        worker: "/sprl/stranger".into(),
    };

    let mut graph = Graph::new(domain, &dir);
    graph.standard(&args, 1, &["-p", &format!("out:={}", out.display())]);
    let update = 0;
    // Malformed traffic while the run goes on, until the update node is done.
    while graph.procs[update].child.try_wait().unwrap().is_none() {
        for i in -9..3 {
            results.publish(result(i, 3, f64::NAN, run_id)).unwrap();
            results.publish(result(i, 4, 1e6, "another-run")).unwrap();
            results.publish(result(i, 100, 1.0, run_id)).unwrap();
            // Well-formed values in a malformed batch: episodes out of order, one flag short.
            results
                .publish(msg::EpisodeResultBatch {
                    episodes: vec![7, 6],
                    rewards: vec![1.0, 2.0],
                    successes: vec![true, true],
                    ..result(i, 0, 0.0, run_id)
                })
                .unwrap();
            results
                .publish(msg::EpisodeResultBatch {
                    episodes: vec![8, 9],
                    rewards: vec![1.0, 2.0],
                    successes: vec![true],
                    ..result(i, 0, 0.0, run_id)
                })
                .unwrap();
            requests
                .publish(msg::EpisodeRequestBatch {
                    run_id: run_id.into(),
                    iteration: i,
                    episodes: vec![5],
                    attempts: vec![1],
                    context_dim: 2,
                    theta_dim: 14,
                    contexts: vec![-4.0, 0.2],
                    thetas: vec![0.0; 13],
                })
                .unwrap();
        }
        policies
            .publish(msg::Policy {
                run_id: run_id.into(),
                iteration: 1,
                features: r#"{"kind":"linear"}"#.into(),
                theta_dim: 14,
                feature_dim: 3,
                mean_weights: vec![0.0; 42],
                covariance: vec![1.0; 10],
            })
            .unwrap();
        std::thread::sleep(Duration::from_millis(100));
    }
    graph.wait_all_ok(TIMEOUT);
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
    assert_eq!(metrics, expected);

    // A rejection's line: `rejected: REASON topic=T field=F msg_type=...`.
    let rejected = |log: &str, topic: &str, field: &str| {
        log.lines().any(|l| {
            l.contains("rejected")
                && l.contains(&format!("topic={topic} "))
                && l.contains(&format!("field={field} "))
        })
    };
    let update_log = graph.log(update);
    for (topic, field) in [
        ("/sprl/episode_results", "rewards[0]"),
        ("/sprl/episode_results", "run_id"),
        ("/sprl/episode_results", "episodes[0]"),
        ("/sprl/episode_results", "episodes[1]"),
        ("/sprl/episode_results", "successes"),
        ("/sprl/episode_requests", "thetas"),
    ] {
        assert!(
            rejected(&update_log, topic, field),
            "update log lacks a rejection on {topic} with field={field}:\n{update_log}"
        );
    }
    let env_log = graph.log(1);
    assert!(
        rejected(&env_log, "/sprl/episode_requests", "thetas"),
        "environment log lacks the thetas rejection:\n{env_log}"
    );
    let policy_log = graph.log(2);
    assert!(
        policy_log.contains("topic=/sprl/policy") && policy_log.contains("field=covariance"),
        "policy log lacks the covariance rejection:\n{policy_log}"
    );
}

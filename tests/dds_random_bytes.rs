//! Random bytes published on every topic of the graph during a run, by a stranger's raw DDS
//! writers (well-formed CDR headers, bodies of random length and content), change nothing:
//! the final metrics are those of the in-process run, and every node that reads a topic logs
//! the samples it could not decode, with the topic, the field and the byte offset.

#[path = "dds_support/mod.rs"]
mod support;

use std::time::Duration;

use sprl_nodes::transport::{self, CdrByteOrder, NodeSpec, RawSample, Transport};
use support::{Graph, in_process, run_args, scratch};

const TIMEOUT: Duration = Duration::from_secs(300);

/// A small deterministic generator (xorshift64*), so that a failure can be replayed.
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// A little-endian CDR header and a body of 0 to 255 random bytes.
    fn sample(&mut self) -> RawSample {
        let len = (self.next() % 256) as usize;
        let mut bytes = vec![0x00, 0x01, 0x00, 0x00];
        bytes.extend((0..len).map(|_| self.next() as u8));
        RawSample(bytes)
    }
}

#[test]
fn random_bytes_on_every_topic_change_nothing() {
    const SMALL: &[(&str, &str)] = support::SMALL;
    let expected = in_process(SMALL, 1, &scratch("random-bytes-inproc").join("run"));
    let dir = scratch("random-bytes");
    let out = dir.join("run");
    let args = run_args("random-bytes", SMALL);
    let domain = 85;
    let mut stranger = Transport::new(NodeSpec {
        name: "stranger".into(),
        namespace: "/sprl".into(),
        remaps: Vec::new(),
        domain_id: domain,
        parameters: Vec::new(),
        parameter_check: None,
    })
    .expect("stranger node");
    // Every topic of the graph, with its type and QoS, so that every reader matches.
    let topics = [
        (
            transport::CONTEXTS.name,
            "sprl_msgs/msg/ContextBatch",
            transport::CONTEXTS.delivery,
        ),
        (
            transport::EPISODE_REQUESTS.name,
            "sprl_msgs/msg/EpisodeRequestBatch",
            transport::EPISODE_REQUESTS.delivery,
        ),
        (
            transport::EPISODE_RESULTS.name,
            "sprl_msgs/msg/EpisodeResultBatch",
            transport::EPISODE_RESULTS.delivery,
        ),
        (
            transport::EPISODE_RETRIES.name,
            "sprl_msgs/msg/EpisodeRetry",
            transport::EPISODE_RETRIES.delivery,
        ),
        (
            transport::CONTEXT_DISTRIBUTION.name,
            "sprl_msgs/msg/ContextDistribution",
            transport::CONTEXT_DISTRIBUTION.delivery,
        ),
        (
            transport::POLICY.name,
            "sprl_msgs/msg/Policy",
            transport::POLICY.delivery,
        ),
        (
            transport::SUMMARY.name,
            "sprl_msgs/msg/IterationSummary",
            transport::SUMMARY.delivery,
        ),
        (
            transport::WEIGHTS.name,
            "sprl_msgs/msg/Weights",
            transport::WEIGHTS.delivery,
        ),
        (
            transport::MARKERS.name,
            "visualization_msgs/msg/MarkerArray",
            transport::MARKERS.delivery,
        ),
    ];
    let writers: Vec<_> = topics
        .iter()
        .map(|(name, type_name, delivery)| {
            stranger
                .raw_publisher(name, type_name, &delivery.qos(), CdrByteOrder::Little)
                .unwrap_or_else(|e| panic!("a raw writer on {name}: {e}"))
        })
        .collect();

    let mut graph = Graph::new(domain, &dir);
    graph.standard(&args, 1, &["-p", &format!("out:={}", out.display())]);
    let update = 0;
    let mut noise = Noise(0x005e_ed0f_5b21);
    let mut published = 0usize;
    while graph.procs[update].child.try_wait().unwrap().is_none() {
        for w in &writers {
            for _ in 0..4 {
                w.publish(noise.sample())
                    .unwrap_or_else(|e| panic!("publishing on {}: {e}", w.topic()));
                published += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    graph.wait_all_ok(TIMEOUT);
    assert!(
        published >= 4 * topics.len(),
        "only {published} samples published"
    );
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
    assert_eq!(metrics, expected, "random bytes changed the run");

    // Each node logs the samples it dropped on the topics it reads (graph.standard's order:
    // update, environment, policy, curriculum).
    for (index, node, topic) in [
        (0, "update", "/sprl/episode_results"),
        (0, "update", "/sprl/episode_requests"),
        (1, "environment", "/sprl/episode_requests"),
        (2, "policy", "/sprl/contexts"),
        (2, "policy", "/sprl/policy"),
        (2, "policy", "/sprl/episode_retries"),
        (3, "curriculum", "/sprl/context_distribution"),
    ] {
        // The rejection names the field and the byte offset where decoding broke.
        let log = graph.log(index);
        assert!(
            log.lines().any(|l| l.contains(&format!("topic={topic}"))
                && l.contains("dropped")
                && l.contains("field `")
                && l.contains(" at byte ")),
            "the {node} node logged no dropped sample with field and offset on {topic}:\n{}",
            log.lines().rev().take(20).collect::<Vec<_>>().join("\n")
        );
    }
}

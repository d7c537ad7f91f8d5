//! Cost of recording a gate-precision-sized run: 350 iterations of a request batch of 100
//! episodes (context 2 + theta 14 doubles, episode index and attempt each), a result batch of
//! 100 (reward, episode index and success flag each), a context batch, and an update (policy
//! 3x14 mean + 14x14 covariance, context distribution, summary, 1000+1000 buffer weights), with
//! pseudo-random values (so zstd sees realistic, poorly compressible doubles).
//!
//! `cargo run --release -p sprl-rosbag --example write_throughput -- <new bag dir>`
//! prints wall time, messages per second, bytes per iteration and the compression ratio.

use std::time::Instant;

use sprl_rosbag::qos::{Durability, QosProfile, Reliability, offered_qos_yaml};
use sprl_rosbag::{BagWriter, BagWriterOptions, MessageTimes, TopicSpec};

struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 20.0 - 10.0
    }
}

/// CDR-like payload: header, an i64-sized prefix and `n` doubles (layout details do not change
/// the cost; sizes match the sprl_msgs types).
fn payload(rng: &mut Lcg, n: usize) -> Vec<u8> {
    let mut out = vec![0, 1, 0, 0];
    out.extend_from_slice(b"run-0000000000000000");
    for _ in 0..n {
        out.extend_from_slice(&rng.next().to_le_bytes());
    }
    out
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args()
        .nth(1)
        .ok_or("usage: write_throughput <new bag dir>")?;
    let topics = [
        ("/sprl/contexts", "ContextBatch"),
        ("/sprl/episode_requests", "EpisodeRequestBatch"),
        ("/sprl/episode_results", "EpisodeResultBatch"),
        ("/sprl/policy", "Policy"),
        ("/sprl/context_distribution", "ContextDistribution"),
        ("/sprl/iteration_summary", "IterationSummary"),
        ("/sprl/weights", "Weights"),
    ];
    let qos = offered_qos_yaml(&[QosProfile::keep_last(
        100,
        Reliability::Reliable,
        Durability::Volatile,
    )]);
    let start = Instant::now();
    let mut bag = BagWriter::create(&dir, BagWriterOptions::default())?;
    let mut ids = Vec::new();
    for (name, ty) in topics {
        ids.push(bag.add_topic(TopicSpec {
            name: name.into(),
            type_name: format!("sprl_msgs/msg/{ty}"),
            definition: "float64[] values\n".into(),
            offered_qos_profiles: qos.clone(),
            type_description_hash: String::new(),
        })?);
    }
    let mut rng = Lcg(7);
    let iterations = 350u64;
    let mut t = 1_700_000_000_000_000_000u64;
    let mut messages = 0u64;
    let mut raw = 0u64;
    let mut write =
        |bag: &mut BagWriter, topic, data: Vec<u8>| -> Result<(), sprl_rosbag::BagError> {
            t += 1_000;
            messages += 1;
            raw += data.len() as u64;
            bag.write(
                topic,
                MessageTimes {
                    log_time: t,
                    publish_time: t,
                },
                &data,
            )
        };
    for _ in 0..iterations {
        write(&mut bag, ids[0], payload(&mut rng, 200))?;
        // 100 x (16 doubles + two u32): 1700 doubles' worth.
        write(&mut bag, ids[1], payload(&mut rng, 100 * 16 + 100))?;
        // 100 x (a double, a u32 and a bool): 13 bytes each, about 163 doubles.
        write(&mut bag, ids[2], payload(&mut rng, 163))?;
        write(&mut bag, ids[3], payload(&mut rng, 42 + 196))?;
        write(&mut bag, ids[4], payload(&mut rng, 6))?;
        write(&mut bag, ids[5], payload(&mut rng, 24))?;
        write(&mut bag, ids[6], payload(&mut rng, 2000))?;
        bag.flush()?;
    }
    let m = bag.finish()?;
    let wall = start.elapsed().as_secs_f64();
    let size: u64 = m
        .relative_file_paths
        .iter()
        .map(|p| std::fs::metadata(std::path::Path::new(&dir).join(p)).map(|x| x.len()))
        .sum::<Result<u64, _>>()?;
    println!(
        "{iterations} iterations, {messages} messages, {:.1} MB raw CDR -> {:.1} MB on disk \
         (ratio {:.2}), {:.3} s wall, {:.0} messages/s, {:.2} ms and {:.1} KiB per iteration",
        raw as f64 / 1e6,
        size as f64 / 1e6,
        size as f64 / raw as f64,
        wall,
        messages as f64 / wall,
        wall * 1e3 / iterations as f64,
        size as f64 / 1024.0 / iterations as f64
    );
    Ok(())
}

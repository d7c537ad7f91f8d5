//! Shared by the integration tests and the `demo_bag` example: two test message types with a
//! nested dependency, a little-endian CDR encoder for them, and the values a demo run records
//! (the Python check in tests/python/bag_check.py recomputes the same values).
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use sprl_rosbag::qos::{Durability, QosProfile, Reliability, offered_qos_yaml};
use sprl_rosbag::{
    BagError, BagInfo, BagWriter, BagWriterOptions, MessageTimes, TopicId, TopicSpec,
    full_definition, recover,
};

/// Epoch of the demo run: 2023-11-14T22:13:20Z, in ns.
pub const T0: u64 = 1_700_000_000_000_000_000;
/// Episodes per iteration in the demo.
pub const EPISODES: u32 = 20;

pub const EPISODE_TYPE: &str = "sprl_test_msgs/msg/EpisodeResult";
pub const EPISODE_MSG: &str = "uint32 iteration\nuint32 episode\nfloat64[] context\nfloat64 reward\nbool success\nstring label\n";
pub const ITERATION_TYPE: &str = "sprl_test_msgs/msg/Iteration";
pub const ITERATION_MSG: &str =
    "uint32 iteration\nGaussian context_distribution\nfloat64 mean_reward\n";
pub const GAUSSIAN_TYPE: &str = "sprl_test_msgs/msg/Gaussian";
pub const GAUSSIAN_MSG: &str = "float64[] mean\nfloat64[] covariance\n";

/// A unique empty scratch directory path (not created).
pub fn scratch(name: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos();
    std::env::temp_dir()
        .join("sprl-rosbag-tests")
        .join(format!("{name}-{}-{nanos}", std::process::id()))
        .join(name)
}

/// Little-endian CDR with the 4-byte encapsulation header; alignment counts from after it.
#[derive(Default)]
pub struct Cdr {
    body: Vec<u8>,
}

impl Cdr {
    fn align(&mut self, n: usize) {
        while !self.body.len().is_multiple_of(n) {
            self.body.push(0);
        }
    }
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.align(4);
        self.body.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.align(8);
        self.body.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn bool(&mut self, v: bool) -> &mut Self {
        self.body.push(u8::from(v));
        self
    }
    pub fn f64_seq(&mut self, v: &[f64]) -> &mut Self {
        self.u32(v.len() as u32);
        for x in v {
            self.f64(*x);
        }
        self
    }
    pub fn string(&mut self, v: &str) -> &mut Self {
        self.u32(v.len() as u32 + 1);
        self.body.extend_from_slice(v.as_bytes());
        self.body.push(0);
        self
    }
    pub fn finish(&self) -> Vec<u8> {
        let mut out = vec![0, 1, 0, 0];
        out.extend_from_slice(&self.body);
        out
    }
}

/// The demo's values, as functions of iteration and episode.
pub fn context(i: u32, e: u32) -> [f64; 2] {
    [f64::from(i) + f64::from(e) / 100.0, -0.5 * f64::from(e)]
}
pub fn reward(i: u32, e: u32) -> f64 {
    f64::from(i * 1000 + e) * 0.25
}
pub fn success(e: u32) -> bool {
    e.is_multiple_of(3)
}
pub fn label(i: u32, e: u32) -> String {
    format!("it{i}-ep{e}")
}
pub fn mean(i: u32) -> [f64; 2] {
    [f64::from(i), 2.0 * f64::from(i)]
}
pub fn covariance(i: u32) -> [f64; 4] {
    [1.0, 0.0, 0.0, 1.0 / f64::from(i + 1)]
}
pub fn mean_reward(i: u32) -> f64 {
    f64::from(i) * 0.5
}
/// Log time of episode `e` of iteration `i`; the iteration message follows its last episode.
pub fn episode_time(i: u32, e: u32) -> u64 {
    T0 + (u64::from(i) * u64::from(EPISODES + 1) + u64::from(e)) * 1_000_000
}
pub fn iteration_time(i: u32) -> u64 {
    episode_time(i, EPISODES)
}

pub fn episode_cdr(i: u32, e: u32) -> Vec<u8> {
    Cdr::default()
        .u32(i)
        .u32(e)
        .f64_seq(&context(i, e))
        .f64(reward(i, e))
        .bool(success(e))
        .string(&label(i, e))
        .finish()
}

pub fn iteration_cdr(i: u32) -> Vec<u8> {
    Cdr::default()
        .u32(i)
        .f64_seq(&mean(i))
        .f64_seq(&covariance(i))
        .f64(mean_reward(i))
        .finish()
}

pub fn episode_spec() -> TopicSpec {
    TopicSpec {
        name: "/sprl/episode_result".into(),
        type_name: EPISODE_TYPE.into(),
        definition: full_definition(EPISODE_MSG, &[]),
        offered_qos_profiles: offered_qos_yaml(&[QosProfile::keep_last(
            100,
            Reliability::Reliable,
            Durability::Volatile,
        )]),
        type_description_hash: String::new(),
    }
}

pub fn iteration_spec() -> TopicSpec {
    TopicSpec {
        name: "/sprl/iteration".into(),
        type_name: ITERATION_TYPE.into(),
        definition: full_definition(ITERATION_MSG, &[(GAUSSIAN_TYPE, GAUSSIAN_MSG)]),
        offered_qos_profiles: offered_qos_yaml(&[QosProfile::keep_last(
            10,
            Reliability::Reliable,
            Durability::TransientLocal,
        )]),
        type_description_hash: String::new(),
    }
}

/// Topics of a demo recording.
pub struct Demo {
    pub episode: TopicId,
    pub iteration: TopicId,
}

impl Demo {
    pub fn add(bag: &mut BagWriter) -> Self {
        Self {
            episode: bag.add_topic(episode_spec()).unwrap(),
            iteration: bag.add_topic(iteration_spec()).unwrap(),
        }
    }

    /// Records iteration `i`: its episodes, then the iteration message.
    pub fn record_iteration(&self, bag: &mut BagWriter, i: u32) {
        for e in 0..EPISODES {
            let t = episode_time(i, e);
            bag.write(
                self.episode,
                MessageTimes {
                    log_time: t,
                    publish_time: t - 1_000,
                },
                &episode_cdr(i, e),
            )
            .unwrap();
        }
        let t = iteration_time(i);
        bag.write(
            self.iteration,
            MessageTimes {
                log_time: t,
                publish_time: t - 1_000,
            },
            &iteration_cdr(i),
        )
        .unwrap();
    }
}

/// Every message of the demo's first `iterations` iterations, in write order:
/// (topic, log time, bytes).
pub fn expected_messages(iterations: u32) -> Vec<(&'static str, u64, Vec<u8>)> {
    let mut out = Vec::new();
    for i in 0..iterations {
        for e in 0..EPISODES {
            out.push((
                "/sprl/episode_result",
                episode_time(i, e),
                episode_cdr(i, e),
            ));
        }
        out.push(("/sprl/iteration", iteration_time(i), iteration_cdr(i)));
    }
    out
}

/// All messages of a bag, in order: (topic, log time, bytes).
pub fn read_all(bag: &Path) -> (sprl_rosbag::BagInfo, Vec<(String, u64, Vec<u8>)>) {
    let mut got = Vec::new();
    let info = sprl_rosbag::BagInfo::read_with_messages(bag, |m| {
        got.push((m.topic.to_string(), m.log_time, m.data.to_vec()));
    })
    .unwrap();
    (info, got)
}

fn write_flushed(
    dir: &Path,
    iterations: u32,
    options: BagWriterOptions,
) -> Result<BagWriter, BagError> {
    let mut bag = BagWriter::create(dir, options)?;
    let demo = Demo::add(&mut bag);
    for i in 0..iterations {
        demo.record_iteration(&mut bag, i);
        bag.flush()?;
    }
    Ok(bag)
}

/// Writes the bags tests/python/bag_check.py checks, and `<out>/manifest.json`:
/// `demo_plain` (12 iterations, one file), `demo_split` (40 iterations, several files) and
/// `demo_recovered` (15 iterations flushed, the writer then abandoned as a SIGKILL would
/// leave it: no finish, no destructor; then `recover`). Returns a printable report.
pub fn write_demo_bags(out: &Path) -> Result<String, BagError> {
    let small = BagWriterOptions {
        chunk_size: 4096,
        ..BagWriterOptions::default()
    };
    write_flushed(&out.join("demo_plain"), 12, small.clone())?.finish()?;
    let split = BagWriterOptions {
        max_file_size: Some(8 * 1024),
        ..small.clone()
    };
    write_flushed(&out.join("demo_split"), 40, split)?.finish()?;
    let crashed = write_flushed(&out.join("demo_recovered"), 15, small)?;
    // What a SIGKILL leaves: everything flushed is in the file, nothing else runs.
    std::mem::forget(crashed);
    // This process lives on; the killed recorder it stands for would not: drop its lock.
    std::fs::remove_file(
        out.join("demo_recovered")
            .join(sprl_rosbag::lock::LOCK_FILE),
    )
    .map_err(|source| BagError::Io {
        path: out.join("demo_recovered"),
        source,
    })?;
    let mut report = recover(out.join("demo_recovered"))?.to_string();
    let mut manifest = Vec::new();
    for (name, iterations) in [
        ("demo_plain", 12),
        ("demo_split", 40),
        ("demo_recovered", 15),
    ] {
        let info = BagInfo::read(out.join(name))?;
        info.check()?;
        report.push_str(&format!(
            "{name}: {} messages in {} files\n",
            info.message_count,
            info.files.len()
        ));
        manifest.push(format!(
            "  \"{name}\": {{\"iterations\": {iterations}, \"episodes\": {EPISODES}, \"files\": {}}}",
            info.files.len()
        ));
    }
    let path = out.join("manifest.json");
    std::fs::write(&path, format!("{{\n{}\n}}\n", manifest.join(",\n")))
        .map_err(|source| BagError::Io { path, source })?;
    Ok(report)
}

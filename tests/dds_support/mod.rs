//! Shared by the `tests/dds_*.rs` integration tests: builds the node binaries, starts a graph
//! of separate processes on loopback in a domain of its own, and runs the same setting in
//! process for comparison. Every wait is bounded; every process a test starts is killed when
//! its [`Graph`] is dropped.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use sprl_core::config::Setting;

/// `target/<profile>` of this test binary (`target/debug/deps/dds_x-hash` -> `target/debug`).
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    exe.parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps")
        .to_path_buf()
}

/// The node binaries and `sprl`, built once per test process in one `cargo build` (the dev
/// profile), so that the in-process reference and the nodes run the same machine code: floats
/// are bit-identical only between identical builds (the test profile's other opt-level moves
/// SPRL's context refit in the last bits). The build asks for the workspace's bins and tests,
/// so that its features are those of `cargo test --workspace` (dev-dependencies' features
/// included): after that command it is a no-op. Building fewer packages (`-p sprl-nodes
/// --bins`, as it once did) resolves other features, recompiles 27 crates (4 minutes here)
/// and overwrites `target/debug/sprl` with a binary of that other build.
pub fn node_bin(name: &str) -> PathBuf {
    static BUILT: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    let dir = BUILT.get_or_init(|| {
        let dir = match std::env::var_os("SPRL_NODE_BIN_DIR") {
            Some(dir) => return Ok(PathBuf::from(dir)),
            None => profile_dir(),
        };
        let status = Command::new(env!("CARGO"))
            .args(["build", "-q", "--workspace", "--bins", "--tests"])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .status()
            .map_err(|e| format!("running cargo: {e}"))?;
        if status.success() {
            Ok(dir)
        } else {
            Err(format!(
                "cargo build --workspace --bins --tests failed: {status}"
            ))
        }
    });
    let path = dir.as_ref().expect("node binaries").join(name);
    assert!(path.exists(), "{} is missing", path.display());
    path
}

/// A scratch directory under the target directory, emptied first.
pub fn scratch(name: &str) -> PathBuf {
    let dir = profile_dir().join("dds-tests").join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// The ROS arguments of a small run every node of a test gets: `-p` rules with a section
/// prefix, so that every node applies them to the same section.
pub fn run_args(run_id: &str, overrides: &[(&str, &str)]) -> Vec<String> {
    let mut a = vec!["--ros-args".to_string()];
    for (k, v) in overrides {
        a.push("-p".into());
        a.push(format!("{k}:={v}"));
    }
    a.push("-p".into());
    a.push(format!("run_id:={run_id}"));
    a
}

/// The setting the nodes build from `-p setting:=NAME` and the section-prefixed overrides.
pub fn setting_of(overrides: &[(&str, &str)]) -> Setting {
    let name = overrides
        .iter()
        .find(|(k, _)| *k == "setting")
        .map_or("gate-precision", |(_, v)| *v);
    let mut s = Setting::builtin(name).expect("builtin setting");
    for (k, v) in overrides {
        if k.contains('.') {
            s.set(k, v).expect("override");
        }
    }
    s
}

/// Runs the setting in process with `sprl train` (the reference of the determinism tests) and
/// returns the text of its metrics.csv.
pub fn in_process(overrides: &[(&str, &str)], seed: u64, dir: &Path) -> String {
    let output = Command::new(node_bin("sprl"))
        .arg("train")
        .args(setting_args(overrides))
        .args([
            "--seed",
            &seed.to_string(),
            "--quiet",
            "--no-record",
            "--out",
        ])
        .arg(dir)
        .output()
        .expect("sprl train");
    assert!(
        output.status.success(),
        "sprl train failed:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    std::fs::read_to_string(dir.join("metrics.csv")).expect("metrics.csv")
}

/// A started process with its log file.
#[derive(Debug)]
pub struct Proc {
    pub name: String,
    pub child: Child,
    pub log: PathBuf,
}

/// Processes of one graph in one domain; killed on drop.
#[derive(Debug)]
pub struct Graph {
    pub domain: u16,
    pub dir: PathBuf,
    pub procs: Vec<Proc>,
    /// Environment variables for every process started from here on.
    pub env: Vec<(String, String)>,
}

impl Graph {
    pub fn new(domain: u16, dir: &Path) -> Graph {
        Graph {
            domain,
            dir: dir.to_path_buf(),
            procs: Vec::new(),
            env: Vec::new(),
        }
    }

    /// Starts `program args` with this graph's domain; output goes to `<dir>/<name>.log`.
    pub fn spawn(&mut self, name: &str, program: &Path, args: &[String]) -> usize {
        let log = self.dir.join(format!("{name}.log"));
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log)
            .expect("log file");
        let child = Command::new(program)
            .args(args)
            .env("ROS_DOMAIN_ID", self.domain.to_string())
            .env(
                "RUST_LOG",
                std::env::var("SPRL_TEST_RUST_LOG").unwrap_or("warn,sprl_nodes=info".into()),
            )
            .env("NO_COLOR", "1")
            .envs(self.env.iter().map(|(k, v)| (k, v)))
            .stdin(Stdio::null())
            .stdout(file.try_clone().expect("log file"))
            .stderr(file)
            .spawn()
            .unwrap_or_else(|e| panic!("starting {}: {e}", program.display()));
        self.procs.push(Proc {
            name: name.to_string(),
            child,
            log,
        });
        self.procs.len() - 1
    }

    /// Starts a node binary (`curriculum`, `policy`, `environment`, `update`) as `name`.
    pub fn node(&mut self, binary: &str, name: &str, args: &[String], extra: &[&str]) -> usize {
        let mut all = args.to_vec();
        all.extend(["-r".to_string(), format!("__node:={name}")]);
        all.extend(extra.iter().map(|s| s.to_string()));
        self.spawn(name, &node_bin(binary), &all)
    }

    /// Starts the four roles, `envs` environment nodes sharing the episodes.
    pub fn standard(&mut self, args: &[String], envs: usize, update_extra: &[&str]) {
        self.node("update", "update", args, update_extra);
        for k in 0..envs {
            let index = format!("worker_index:={k}");
            let workers = format!("workers:={envs}");
            self.node(
                "environment",
                &format!("environment_{k}"),
                args,
                &["-p", &index, "-p", &workers],
            );
        }
        let readers: Vec<String> = std::iter::once("update".to_string())
            .chain((0..envs).map(|k| format!("environment_{k}")))
            .collect();
        self.node(
            "policy",
            "policy",
            args,
            &["-p", &format!("wait_for_nodes:=[{}]", readers.join(", "))],
        );
        self.node("curriculum", "curriculum", args, &[]);
    }

    /// Waits for process `index` to exit, at most `timeout`; panics with its log otherwise.
    pub fn wait(&mut self, index: usize, timeout: Duration) -> std::process::ExitStatus {
        let start = Instant::now();
        loop {
            let p = &mut self.procs[index];
            if let Some(status) = p.child.try_wait().expect("try_wait") {
                return status;
            }
            if start.elapsed() > timeout {
                let logs = self.logs_tail(40);
                panic!(
                    "{} still running after {timeout:?}\n{logs}",
                    self.procs[index].name
                );
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Waits for every process to exit successfully.
    pub fn wait_all_ok(&mut self, timeout: Duration) {
        let start = Instant::now();
        for i in 0..self.procs.len() {
            let left = timeout.saturating_sub(start.elapsed());
            let status = self.wait(i, left);
            if !status.success() {
                let logs = self.logs_tail(40);
                panic!("{} exited with {status}\n{logs}", self.procs[i].name);
            }
        }
    }

    /// Kills process `index` (a process this graph started).
    pub fn kill(&mut self, index: usize) {
        let _ = self.procs[index].child.kill();
        let _ = self.procs[index].child.wait();
    }

    /// The whole log of process `index`.
    pub fn log(&self, index: usize) -> String {
        std::fs::read_to_string(&self.procs[index].log).unwrap_or_default()
    }

    /// The last lines of every log, for failure messages.
    pub fn logs_tail(&self, lines: usize) -> String {
        let mut out = String::new();
        for p in &self.procs {
            let text = std::fs::read_to_string(&p.log).unwrap_or_default();
            let all: Vec<&str> = text.lines().collect();
            out.push_str(&format!("===== {} ({})\n", p.name, p.log.display()));
            for l in &all[all.len().saturating_sub(lines)..] {
                out.push_str(l);
                out.push('\n');
            }
        }
        out
    }
}

impl Drop for Graph {
    fn drop(&mut self) {
        for p in &mut self.procs {
            if let Ok(None) = p.child.try_wait() {
                let _ = p.child.kill();
                let _ = p.child.wait();
            }
        }
    }
}

/// The setting the DDS tests run: gate-precision with SPRL, cut to three iterations (after the
/// nine pre-fill iterations), a few seconds per run.
pub const SMALL: &[(&str, &str)] = &[
    ("setting", "gate-precision"),
    ("update.algorithm", "sprl"),
    ("update.iterations", "3"),
];

/// Runs the `sprl` binary with `args`: whether it succeeded, and its stdout and stderr.
pub fn sprl(args: &[&str]) -> (bool, String) {
    let out = Command::new(node_bin("sprl"))
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("running sprl");
    (
        out.status.success(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ),
    )
}

/// Records a `sprl train` run of `iterations` iterations (seed 1, default setting) in process
/// with `extra` arguments to `<dir>/bag`, its run directory in `<dir>/run`; returns the bag.
pub fn record_in_process(dir: &Path, iterations: u64, extra: &[&str]) -> PathBuf {
    let bag = dir.join("bag");
    let output = Command::new(node_bin("sprl"))
        .args(["train", "--iterations", &iterations.to_string()])
        .args(["--seed", "1", "--quiet", "--out"])
        .arg(dir.join("run"))
        .args(extra)
        .arg("--bag")
        .arg(&bag)
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("sprl train");
    assert!(
        output.status.success(),
        "sprl train failed:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    bag
}

/// A bag read whole: its information and every topic's messages (CDR bytes) in order.
pub struct Bag {
    pub info: sprl_rosbag::BagInfo,
    pub messages: std::collections::BTreeMap<String, Vec<Vec<u8>>>,
}

/// Reads the bag at `bag` whole.
pub fn read_bag(bag: &Path) -> Bag {
    let mut messages: std::collections::BTreeMap<String, Vec<Vec<u8>>> = Default::default();
    let info = sprl_rosbag::BagInfo::read_with_messages(bag, |m| {
        messages
            .entry(m.topic.to_string())
            .or_default()
            .push(m.data.to_vec());
    })
    .unwrap_or_else(|e| panic!("reading {}: {e}", bag.display()));
    Bag { info, messages }
}

/// (iteration, episode, reward bits, success) of every episode of the result batches
/// `messages`, sorted: all but the batches' `worker` field, which names the node that served
/// them. One tuple per episode, whichever batch carried it (the in-process run records one
/// batch per iteration, each environment node of a graph publishes its own).
pub fn episode_results(messages: &[Vec<u8>]) -> Vec<(i64, u32, u64, bool)> {
    let mut v = Vec::new();
    for m in messages {
        let r: sprl_msgs::msg::EpisodeResultBatch =
            sprl_msgs::decode(m).expect("an EpisodeResultBatch");
        assert_eq!(r.rewards.len(), r.episodes.len(), "rewards of {r:?}");
        assert_eq!(r.successes.len(), r.episodes.len(), "successes of {r:?}");
        v.extend((0..r.episodes.len()).map(|k| {
            (
                r.iteration,
                r.episodes[k],
                r.rewards[k].to_bits(),
                r.successes[k],
            )
        }));
    }
    v.sort_unstable();
    v
}

/// Whether a topic of a DDS run's bag holds as many messages as the in-process run's: one
/// request batch and, with one environment node, one result batch per iteration, as in
/// process. An environment node that takes longer than `RESULT_INTERVAL` (0.2 s) over its
/// share of a batch publishes what it has before it is done, so the results may come in more
/// batches (their episodes are compared by [`episode_results`]).
pub fn same_message_count(topic: &str, dds: u64, in_process: u64) -> bool {
    if topic == "/sprl/episode_results" {
        dds >= in_process
    } else {
        dds == in_process
    }
}

/// Each distinct message once, in the order of first appearance: what a topic held before a
/// restarted node published some of its messages again (the same bytes).
pub fn first_of_each(messages: &[Vec<u8>]) -> Vec<&Vec<u8>> {
    let mut seen = std::collections::BTreeSet::new();
    messages.iter().filter(|m| seen.insert(*m)).collect()
}

/// Checks the recorder's bag `bag` of a DDS run against `want`, the in-process bag of the
/// same run: it verifies, is sound, holds the in-process contexts, weights, policies, context
/// distributions, summaries and first request batches (every episode of an iteration at
/// attempt 0) byte for byte, and its episode results, duplicates from retries set aside, are
/// the in-process ones. With `repeats`, identical repeats of a message (from restarted nodes)
/// are set aside first. Prints the retried requests and duplicate results it saw.
pub fn assert_bag_matches(bag: &Path, want: &Path, repeats: bool) {
    let (ok, out) = sprl(&["bag", "verify", bag.to_str().expect("utf-8 path")]);
    assert!(ok, "sprl bag verify {}:\n{out}", bag.display());
    let want = read_bag(want);
    let got = read_bag(bag);
    assert!(got.info.is_sound(), "{}", got.info);
    let view = |m: &[Vec<u8>]| -> Vec<Vec<u8>> {
        if repeats {
            first_of_each(m).into_iter().cloned().collect()
        } else {
            m.to_vec()
        }
    };
    for topic in [
        "/sprl/contexts",
        "/sprl/weights",
        "/sprl/policy",
        "/sprl/context_distribution",
        "/sprl/summary",
    ] {
        let (g, w) = (view(&got.messages[topic]), &want.messages[topic]);
        assert_eq!(g.len(), w.len(), "{topic}: message count");
        assert!(
            &g == w,
            "{topic}: messages differ from the in-process run's"
        );
    }
    let topic = "/sprl/episode_requests";
    // A batch holds an iteration's first requests (all at attempt 0) or repetitions (all
    // above 0, after an EpisodeRetry), never both.
    let mut repeated = 0;
    let (first, again): (Vec<Vec<u8>>, Vec<Vec<u8>>) =
        view(&got.messages[topic]).into_iter().partition(|m| {
            let r: sprl_msgs::msg::EpisodeRequestBatch =
                sprl_msgs::decode(m).expect("an EpisodeRequestBatch");
            let firsts = r.attempts.iter().filter(|&&a| a == 0).count();
            assert!(
                firsts == 0 || firsts == r.attempts.len(),
                "{topic}: a batch of iteration {} mixes first requests and repetitions: {:?}",
                r.iteration,
                r.attempts
            );
            repeated += r.attempts.len() - firsts;
            firsts > 0
        });
    let want_requests = &want.messages[topic];
    assert_eq!(
        first.len(),
        want_requests.len(),
        "{topic}: first request batches"
    );
    assert!(
        &first == want_requests,
        "{topic}: first request batches differ"
    );
    let topic = "/sprl/episode_results";
    let mut results = episode_results(&got.messages[topic]);
    let recorded = results.len();
    results.dedup();
    let keys: std::collections::BTreeSet<(i64, u32)> = results.iter().map(|r| (r.0, r.1)).collect();
    assert_eq!(
        keys.len(),
        results.len(),
        "two different results for one episode"
    );
    assert_eq!(
        results,
        episode_results(&want.messages[topic]),
        "{topic}: the episodes differ from the in-process run's"
    );
    eprintln!(
        "bag {}: {repeated} retried requests in {} batches, {recorded} results recorded in {} \
         batches for {} episodes",
        bag.display(),
        again.len(),
        got.messages[topic].len(),
        results.len()
    );
}

/// `sprl train`'s options for `overrides`: `--setting NAME` for `setting`, `-p k:=v` for
/// the rest.
pub fn setting_args(overrides: &[(&str, &str)]) -> Vec<String> {
    let mut args = Vec::new();
    for (k, v) in overrides {
        if *k == "setting" {
            args.extend(["--setting".into(), v.to_string()]);
        } else {
            args.extend(["-p".into(), format!("{k}:={v}")]);
        }
    }
    args
}

/// `sprl train` in process with `overrides` and seed 1, its run directory in `<dir>/run`,
/// and, if `bag` is given, its bag there (else `--no-record`); returns the metrics text.
pub fn train_in_process(overrides: &[(&str, &str)], dir: &Path, bag: Option<&Path>) -> String {
    let run = dir.join("run");
    let mut cmd = vec!["train".to_string()];
    cmd.extend(setting_args(overrides));
    cmd.extend(["--seed", "1", "--quiet", "--out"].map(String::from));
    cmd.push(run.display().to_string());
    match bag {
        Some(b) => cmd.extend(["--bag".to_string(), b.display().to_string()]),
        None => cmd.push("--no-record".into()),
    }
    let cmd: Vec<&str> = cmd.iter().map(String::as_str).collect();
    let (ok, out) = sprl(&cmd);
    assert!(ok, "sprl train {cmd:?}:\n{out}");
    std::fs::read_to_string(run.join("metrics.csv")).expect("metrics.csv of the in-process run")
}

/// Records the in-process run of `overrides` (seed 1) to `<dir>/bag`, its run directory in
/// `<dir>/run`: (metrics.csv, bag directory).
pub fn record_reference(overrides: &[(&str, &str)], dir: &Path) -> (String, PathBuf) {
    let bag = dir.join("bag");
    (train_in_process(overrides, dir, Some(&bag)), bag)
}

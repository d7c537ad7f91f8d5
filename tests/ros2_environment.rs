//! Bring your own environment: `envs/python/rclpy_environment.py`, an rclpy node (ROS 2 Kilted
//! from PyPI on rmw_fastrtps_cpp, the colcon-built `sprl_msgs` types) serving the graph's episode
//! requests with the Python gate of `envs/python/gate.py`, beside the Rust nodes.
//! - Without noise, the Python gate's rewards are the Rust gate's: on thousands of random
//!   episodes, and for every episode of a short graph run it serves alone.
//! - One rclpy and one Rust environment node share a run: both serve, the run's metrics and its
//!   recorded episode results are those of the in-process run, and the bag verifies.
//! - A full gate-precision run with the rclpy node (its own noise) learns as the Rust run does.
//!
//! Each test uses a DDS domain of its own (180 to 182); every wait is bounded.

#[path = "dds_support/mod.rs"]
mod support;

#[path = "ros2_support/mod.rs"]
mod ros2;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use sprl_core::env::Environment;
use sprl_envs::gate::{Gate, GateConfig};
use support::{Graph, Proc, episode_results, read_bag, run_args, scratch, sprl};

const TIMEOUT: Duration = Duration::from_secs(300);
/// Rewards of the Python gate must be the Rust gate's to this (absolute) precision.
const REWARD_TOLERANCE: f64 = 1e-9;
/// The short run without noise: the SMALL run of the DDS tests (nine pre-fill iterations and
/// three updates of gate-precision), noise switched off for every node.
const QUIET: &[(&str, &str)] = &[
    ("setting", "gate-precision"),
    ("update.algorithm", "sprl"),
    ("update.iterations", "3"),
    ("environment.noise_std", "0.0"),
];
const QUIET_EPISODES: usize = 12 * 100;

fn node_script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("envs/python/rclpy_environment.py")
}

/// Starts the rclpy environment node as `name` with the ROS arguments `args` (the same the Rust
/// nodes get) and `extra`, through `env` so that it has the ROS environment of
/// [`ros2::rclpy_envs`].
fn spawn_rclpy_env(graph: &mut Graph, name: &str, args: &[String], extra: &[&str]) -> usize {
    let mut all: Vec<String> = ros2::rclpy_envs()
        .into_iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    all.push(ros2::rclpy_python().display().to_string());
    all.push(node_script().display().to_string());
    all.extend(args.iter().cloned());
    all.extend(["-r".to_string(), format!("__node:={name}")]);
    all.extend(extra.iter().map(|s| s.to_string()));
    graph.spawn(name, Path::new("/usr/bin/env"), &all)
}

fn wait_for_log(graph: &Graph, index: usize, needle: &str) {
    let start = Instant::now();
    while !graph.log(index).contains(needle) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no `{needle}` in the log of {} after 60 s\n{}",
            graph.procs[index].name,
            graph.logs_tail(30)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The graph of a recorded run whose environment nodes, named `environments`, are started by
/// `envs` (after the recorder and the update node, before the policy and curriculum nodes,
/// which wait for the nodes that read them: environments, update, recorder; policy, recorder).
fn recorded_graph(
    graph: &mut Graph,
    args: &[String],
    out: &Path,
    bag: &Path,
    environments: &[&str],
    envs: impl FnOnce(&mut Graph),
) {
    let recorder = graph.node(
        "recorder",
        "recorder",
        args,
        &["-p", &format!("bag:={}", bag.display())],
    );
    wait_for_log(graph, recorder, "recording");
    graph.node(
        "update",
        "update",
        args,
        &["-p", &format!("out:={}", out.display())],
    );
    envs(graph);
    graph.node(
        "policy",
        "policy",
        args,
        &[
            "-p",
            &format!(
                "wait_for_nodes:=[update, recorder, {}]",
                environments.join(", ")
            ),
        ],
    );
    graph.node(
        "curriculum",
        "curriculum",
        args,
        &["-p", "wait_for_nodes:=[policy, recorder]"],
    );
}

/// Every distinct (iteration, episode, reward bits, success) of the bag's results, and which
/// workers served each (iteration, episode).
type Served = BTreeMap<(i64, u32), BTreeSet<String>>;

fn results_and_workers(bag: &support::Bag) -> (Vec<(i64, u32, u64, bool)>, Served) {
    let messages = &bag.messages["/sprl/episode_results"];
    let mut results = episode_results(messages);
    results.dedup();
    let mut served = Served::new();
    for m in messages {
        let r: sprl_msgs::msg::EpisodeResultBatch =
            sprl_msgs::decode(m).expect("an EpisodeResultBatch");
        for &episode in &r.episodes {
            served
                .entry((r.iteration, episode))
                .or_default()
                .insert(r.worker.clone());
        }
    }
    (results, served)
}

/// Asserts that `got` holds one result per episode and that it is `want`'s to
/// [`REWARD_TOLERANCE`] with the same success; returns how many rewards are bit-identical.
fn assert_same_results(got: &[(i64, u32, u64, bool)], want: &[(i64, u32, u64, bool)]) -> usize {
    let keys: BTreeSet<(i64, u32)> = got.iter().map(|r| (r.0, r.1)).collect();
    assert_eq!(
        keys.len(),
        got.len(),
        "an episode has two different results (noise off: a result depends on the request only)"
    );
    assert_eq!(
        got.len(),
        want.len(),
        "episode results: recorded vs in process"
    );
    let mut identical = 0;
    for (g, w) in got.iter().zip(want) {
        assert_eq!((g.0, g.1), (w.0, w.1), "episode keys differ");
        let (a, b) = (f64::from_bits(g.2), f64::from_bits(w.2));
        assert!(
            (a - b).abs() <= REWARD_TOLERANCE && g.3 == w.3,
            "iteration {} episode {}: reward {a} success {} (rclpy run) vs {b} success {} (in process)",
            g.0,
            g.1,
            g.3,
            w.3
        );
        identical += usize::from(g.2 == w.2);
    }
    identical
}

fn assert_sound_bag(bag: &Path) {
    let (ok, out) = sprl(&["bag", "verify", bag.to_str().expect("utf-8 path")]);
    assert!(ok, "sprl bag verify {}:\n{out}", bag.display());
}

fn served_count(log: &str) -> Option<u64> {
    log.lines()
        .filter_map(|l| l.split("served=").nth(1))
        .filter_map(|s| {
            let digits: String = s.chars().take_while(char::is_ascii_digit).collect();
            digits.parse().ok()
        })
        .next()
}

fn proc_log(p: &Proc) -> String {
    std::fs::read_to_string(&p.log).unwrap_or_default()
}

/// (1) Without noise, the Python gate's rewards are the Rust gate's, episode by episode: first
/// on random episodes computed by both directly (crashes near and far from the gate, passes,
/// diverging controllers, both reward variants), then for every episode of a short graph run
/// in which the rclpy node serves every request.
#[test]
fn without_noise_the_rclpy_gate_gives_the_rust_gates_rewards() {
    let dir = scratch("ros2-env-quiet");
    let started = Instant::now();

    // Random episodes, computed by envs/python/gate.py (in tests/python/gate_cases.py) and here.
    let cases_path = dir.join("cases.json");
    let output = ros2::rclpy()
        .arg(ros2::script("gate_cases.py"))
        .args(["--n", "6000", "--out"])
        .arg(&cases_path)
        .output()
        .expect("running gate_cases.py");
    assert!(
        output.status.success(),
        "gate_cases.py: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let cases: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&cases_path).expect("cases.json"))
            .expect("cases.json is JSON");
    let gates: BTreeMap<String, Gate> = cases["configs"]
        .as_object()
        .expect("configs")
        .iter()
        .map(|(name, c)| {
            let mut c = c.clone();
            c.as_object_mut().expect("a config").remove("env");
            let config: GateConfig = serde_json::from_value(c).expect("a gate config");
            (name.clone(), Gate::new(&config).expect("a valid gate"))
        })
        .collect();
    let (mut identical, mut crashed, mut succeeded, mut worst) = (0usize, 0usize, 0usize, 0f64);
    let list = cases["cases"].as_array().expect("cases");
    for (i, c) in list.iter().enumerate() {
        let floats = |key: &str| -> Vec<f64> {
            c[key]
                .as_array()
                .expect("a list")
                .iter()
                .map(|v| f64::from_bits(v.as_u64().expect("the bits of a double")))
                .collect()
        };
        let (context, theta) = (floats("context"), floats("theta"));
        let gate = &gates[c["config"].as_str().expect("config name")];
        let mut rng = sprl_core::seed::stream(1, sprl_core::seed::Stream::Episode, 0, i as u64);
        let rust = gate
            .rollout(&context, &theta, &mut rng, None)
            .expect("a Rust rollout");
        let episode = gate
            .simulate(&context, &theta, &mut rng, None)
            .expect("a Rust episode");
        let python = f64::from_bits(c["reward"].as_u64().expect("the bits of the reward"));
        let python_success = c["success"].as_bool().expect("success");
        let diff = (python - rust.reward).abs();
        assert!(
            diff <= REWARD_TOLERANCE && python_success == rust.success,
            "case {i}: context {context:?} theta {theta:?}: Python reward {python} success \
             {python_success}, Rust {} success {}",
            rust.reward,
            rust.success
        );
        worst = worst.max(diff);
        if python.to_bits() == rust.reward.to_bits() {
            identical += 1;
        } else if i - identical < 3 {
            eprintln!(
                "case {i} ({}): Python {python:e} vs Rust {:e}, crashed {}, diverged {}, final \
                 state {:?}, action cost {:e}",
                c["config"],
                rust.reward,
                episode.crashed,
                episode.diverged,
                episode.final_state,
                episode.action_cost
            );
        }
        crashed += usize::from(episode.crashed);
        succeeded += usize::from(rust.success);
    }
    eprintln!(
        "random episodes: {} cases, {crashed} crashed at the wall, {succeeded} succeeded; \
         {identical} rewards bit-identical, largest difference {worst:e}",
        list.len()
    );
    assert_eq!(
        identical,
        list.len(),
        "every noise-free reward is the Rust gate's bit for bit"
    );
    assert!(
        crashed > list.len() / 4,
        "only {crashed} crashes: the wall cast is hardly exercised"
    );

    // The short graph run, the rclpy node serving alone, recorded; the same run in process.
    let want_bag = dir.join("reference-bag");
    let want_metrics = support::train_in_process(QUIET, &dir.join("reference"), Some(&want_bag));
    let run_id = "rclpy-env-quiet";
    let args = run_args(run_id, QUIET);
    let (out, bag) = (dir.join("run"), dir.join("bag"));
    let mut graph = Graph::new(180, &dir);
    let mut env = 0;
    recorded_graph(&mut graph, &args, &out, &bag, &["environment_py"], |g| {
        env = spawn_rclpy_env(
            g,
            "environment_py",
            &args,
            &["-p", "wait_for_nodes:=[update, recorder]"],
        );
        wait_for_log(g, env, "serving");
    });
    graph.wait_all_ok(TIMEOUT);
    let served = served_count(&graph.log(env));
    assert!(
        served.is_some_and(|n| n >= QUIET_EPISODES as u64),
        "the rclpy node served {served:?} episodes:\n{}",
        graph.log(env)
    );
    assert_sound_bag(&bag);
    let (got, workers) = results_and_workers(&read_bag(&bag));
    let (want, _) = results_and_workers(&read_bag(&want_bag));
    assert_eq!(want.len(), QUIET_EPISODES);
    let identical = assert_same_results(&got, &want);
    assert!(
        workers
            .values()
            .all(|w| w.len() == 1 && w.contains("/sprl/environment_py")),
        "every result names the rclpy node as its worker"
    );
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
    eprintln!(
        "graph run: {} results, {identical} bit-identical to the in-process run's; metrics {}; \
         {:.1} s in all",
        got.len(),
        if metrics == want_metrics {
            "identical"
        } else {
            "differ"
        },
        started.elapsed().as_secs_f64()
    );
    assert_eq!(
        metrics, want_metrics,
        "the rclpy-served run's metrics vs the in-process run's"
    );
}

/// (2) One rclpy and one Rust environment node share a run (each the first requests of half of
/// the episodes, either any repeated one): both serve, every episode has a result, the bag
/// verifies, and, without noise, results and metrics are the in-process run's.
#[test]
fn an_rclpy_and_a_rust_environment_node_serve_one_run_together() {
    let dir = scratch("ros2-env-mixed");
    let started = Instant::now();
    let want_bag = dir.join("reference-bag");
    let want_metrics = support::train_in_process(QUIET, &dir.join("reference"), Some(&want_bag));
    let run_id = "rclpy-env-mixed";
    let args = run_args(run_id, QUIET);
    let (out, bag) = (dir.join("run"), dir.join("bag"));
    let mut graph = Graph::new(181, &dir);
    let mut python = 0;
    recorded_graph(
        &mut graph,
        &args,
        &out,
        &bag,
        &["environment_0", "environment_1"],
        |g| {
            g.node(
                "environment",
                "environment_0",
                &args,
                &[
                    "-p",
                    "worker_index:=0",
                    "-p",
                    "workers:=2",
                    "-p",
                    "wait_for_nodes:=[update, recorder]",
                ],
            );
            python = spawn_rclpy_env(
                g,
                "environment_1",
                &args,
                &[
                    "-p",
                    "worker_index:=1",
                    "-p",
                    "workers:=2",
                    "-p",
                    "wait_for_nodes:=[update, recorder]",
                ],
            );
            wait_for_log(g, python, "serving");
        },
    );
    graph.wait_all_ok(TIMEOUT);
    for p in graph
        .procs
        .iter()
        .filter(|p| p.name.starts_with("environment"))
    {
        let log = proc_log(p);
        let served = served_count(&log)
            .unwrap_or_else(|| panic!("{} did not report what it served:\n{log}", p.name));
        assert!(
            served >= (QUIET_EPISODES / 2) as u64,
            "{} served {served} of {QUIET_EPISODES} episodes",
            p.name
        );
    }
    assert_sound_bag(&bag);
    let recorded = read_bag(&bag);
    let (got, workers) = results_and_workers(&recorded);
    let (want, _) = results_and_workers(&read_bag(&want_bag));
    let identical = assert_same_results(&got, &want);
    // First requests go by episode parity; only an episode the update node asked for again may
    // have been served by the other node too.
    let mut retried: BTreeSet<(i64, u32)> = BTreeSet::new();
    for m in recorded
        .messages
        .get("/sprl/episode_retries")
        .into_iter()
        .flatten()
    {
        let r: sprl_msgs::msg::EpisodeRetry = sprl_msgs::decode(m).expect("an EpisodeRetry");
        retried.extend(r.episodes.iter().map(|e| (r.iteration, *e)));
    }
    let mut by_worker: BTreeMap<&str, usize> = BTreeMap::new();
    for ((iteration, episode), names) in &workers {
        let own = format!("/sprl/environment_{}", episode % 2);
        for n in names {
            *by_worker.entry(n.as_str()).or_default() += 1;
        }
        assert!(
            names.contains(&own) || retried.contains(&(*iteration, *episode)),
            "iteration {iteration} episode {episode}: served by {names:?}, not by {own}"
        );
        assert!(
            names
                .iter()
                .all(|n| n == "/sprl/environment_0" || n == "/sprl/environment_1"),
            "{names:?}"
        );
    }
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
    eprintln!(
        "mixed run: results by worker {by_worker:?}, {} episodes retried; {identical} of {} \
         results bit-identical to the in-process run's; {:.1} s in all",
        retried.len(),
        got.len(),
        started.elapsed().as_secs_f64()
    );
    assert_eq!(
        metrics, want_metrics,
        "the shared run's metrics vs the in-process run's"
    );
}

/// The metrics.csv rows as maps from column to value.
fn rows(metrics: &str) -> Vec<BTreeMap<String, f64>> {
    let mut lines = metrics.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    lines
        .map(|l| {
            header
                .iter()
                .zip(l.split(','))
                .filter_map(|(h, v)| Some((h.to_string(), v.parse().ok()?)))
                .collect()
        })
        .collect()
}

/// What a run learned: the means of eval success and eval reward over its last 20 iterations
/// (one evaluation is 100 target contexts, a binomial spread of about 0.017 at success 0.97),
/// and the first iteration whose eval success exceeds 0.5.
fn learned(metrics: &str) -> (f64, f64, Option<usize>) {
    let rows = rows(metrics);
    let last = &rows[rows.len() - 20..];
    let mean = |c: &str| last.iter().map(|r| r[c]).sum::<f64>() / last.len() as f64;
    let first = rows.iter().position(|r| r["eval_success"] > 0.5);
    (mean("eval_success"), mean("eval_reward"), first)
}

/// (3) A full gate-precision run (350 iterations, the thesis' noise) whose episodes the rclpy
/// node serves alone learns as the Rust environment does: the Rust update node's evaluation on
/// the target contexts (with the Rust gate) finds the success and reward of the in-process run
/// of the same seed, and crosses success 0.5 at about the same iteration, within the spread
/// between seeds (docs/results.md, 20 seeds, 10 % to 90 %: target success 0.99 [0.97, 1.00],
/// reward 98.0 [95.9, 98.9], first iteration above 0.5: 227 [198, 248]). The Python gate's noise
/// is its own, so the runs are two samples of the same learning process, not the same bits.
#[test]
fn a_full_run_with_the_rclpy_environment_learns_as_the_rust_one_does() {
    let dir = scratch("ros2-env-full");
    let overrides: &[(&str, &str)] = &[("setting", "gate-precision")];
    let started = Instant::now();
    let want_metrics = support::train_in_process(overrides, &dir.join("reference"), None);
    let in_process_seconds = started.elapsed().as_secs_f64();
    let run_id = "rclpy-env-full";
    let args = run_args(run_id, overrides);
    let out = dir.join("run");
    let mut graph = Graph::new(182, &dir);
    graph.node(
        "update",
        "update",
        &args,
        &["-p", &format!("out:={}", out.display())],
    );
    let env = spawn_rclpy_env(&mut graph, "environment_py", &args, &[]);
    wait_for_log(&graph, env, "serving");
    graph.node(
        "policy",
        "policy",
        &args,
        &["-p", "wait_for_nodes:=[update, environment_py]"],
    );
    graph.node("curriculum", "curriculum", &args, &[]);
    graph.wait_all_ok(Duration::from_secs(900));
    let graph_seconds = started.elapsed().as_secs_f64() - in_process_seconds;
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
    assert_eq!(metrics.lines().count(), 351, "header and 350 iterations");
    let (success, reward, first) = learned(&metrics);
    let (want_success, want_reward, want_first) = learned(&want_metrics);
    eprintln!(
        "full run, last 20 iterations: eval success {success:.3} (rclpy) vs {want_success:.3} \
         (in process), eval reward {reward:.2} vs {want_reward:.2}; first iteration above 0.5: \
         {first:?} vs {want_first:?}; {graph_seconds:.0} s over DDS, {in_process_seconds:.0} s \
         in process"
    );
    assert!(
        want_success >= 0.9 && want_reward >= 90.0,
        "the in-process run did not learn: success {want_success}, reward {want_reward}"
    );
    assert!(
        success >= 0.9 && (success - want_success).abs() <= 0.03,
        "eval success {success} with the rclpy environment, {want_success} in process"
    );
    assert!(
        (reward - want_reward).abs() <= 2.0,
        "eval reward {reward} with the rclpy environment, {want_reward} in process"
    );
    let (first, want_first) = (
        first.expect("the rclpy run never exceeded success 0.5"),
        want_first.expect("the in-process run never exceeded success 0.5"),
    );
    assert!(
        first.abs_diff(want_first) <= 60,
        "first iteration above success 0.5: {first} with the rclpy environment, {want_first} in \
         process"
    );
}

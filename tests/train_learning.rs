//! The in-process training loop end to end on the gate: a seeded short run improves its
//! reward, identical seeds give bit-identical metrics whatever the worker count, a large dual
//! polished to its relative precision does not stop a run, and bad input stops `sprl train`
//! with an error naming the parameter and its file.

use std::process::Command;
use std::sync::Arc;

use sprl_core::bus::BusMessage;
use sprl_core::config::Setting;
use sprl_core::roles::IterationSummary;
use sprl_core::runner::{self, RunOptions};
use sprl_core::sink;

fn run(setting: &Setting, seed: u64, workers: usize) -> Vec<IterationSummary> {
    let env: Arc<_> = sprl_envs::build_environment(setting).expect("environment");
    let mut rows = Vec::new();
    let mut rows_sink = sink::from_fn(|m| {
        if let BusMessage::Update(u) = m {
            rows.push(u.summary.clone());
        }
        Ok(())
    });
    runner::train(setting, env, RunOptions { seed, workers }, &mut rows_sink)
        .expect("training runs");
    rows
}

fn short(name: &str, algorithm: &str, iterations: usize) -> Setting {
    let mut s = Setting::builtin(name).expect("builtin setting");
    s.set("update.algorithm", algorithm).expect("algorithm");
    s.set("update.iterations", &iterations.to_string())
        .expect("iterations");
    s
}

#[test]
fn sprl_and_creps_improve_the_reward_on_the_gate() {
    for algorithm in ["sprl", "creps"] {
        let rows = run(&short("gate-precision", algorithm, 60), 3, 1);
        let first: f64 = rows[..5].iter().map(|r| r.mean_reward).sum::<f64>() / 5.0;
        let last: f64 = rows[55..].iter().map(|r| r.mean_reward).sum::<f64>() / 5.0;
        assert!(
            last > first + 1.0,
            "{algorithm}: reward {first:.3} -> {last:.3}"
        );
        for r in &rows {
            assert!(
                r.policy_weights_kl <= 0.4 + 1e-5,
                "{algorithm} iteration {}: {}",
                r.iteration,
                r.policy_weights_kl
            );
            assert!(
                r.refit.kl <= 0.4 + 1e-9 || r.refit.capped,
                "{algorithm} refit KL {:?}",
                r.refit
            );
        }
    }
}

/// A dual of magnitude 6.6e4 (large automatic alpha) whose Newton polish ends at a projected
/// gradient of 2.0e-5, above an absolute 1e-5: relative to the dual's magnitude the point is
/// converged, and the run goes on (in this build profile as in release). The seed and the
/// iteration are in the test's name.
#[test]
fn gate_global_authors_seed_34_goes_past_iteration_452_on_a_dual_converged_relative_to_its_size() {
    let rows = run(&short("gate-global-authors", "sprl", 453), 34, 1);
    assert_eq!(rows.last().map(|r| r.iteration), Some(452));
}

#[test]
fn identical_seeds_give_identical_metrics_for_any_worker_count() {
    let s = short("gate-precision", "sprl", 25);
    let a = run(&s, 11, 1);
    let b = run(&s, 11, 3);
    assert_eq!(a, b, "worker count changed the run");
    let c = run(&s, 12, 1);
    assert_ne!(a, c, "a different seed must give a different run");
}

#[test]
fn bad_parameters_are_named_with_their_file() {
    let dir = std::env::temp_dir().join(format!("sprl-bad-params-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp dir");
    let text = std::fs::read_to_string("launch_scripts/params/gate-precision.yaml")
        .expect("setting file")
        .replace("epsilon: 0.4", "epsilon: -0.4");
    let file = dir.join("bad.yaml");
    std::fs::write(&file, text).expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_sprl"))
        .args(["train", "--quiet", "--params-file"])
        .arg(&file)
        .arg("--out")
        .arg(dir.join("run"))
        .output()
        .expect("sprl runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("update.epsilon") && err.contains("-0.4") && err.contains("bad.yaml"),
        "{err}"
    );
    let out = Command::new(env!("CARGO_BIN_EXE_sprl"))
        .args(["train", "--quiet", "--setting", "no-such-setting"])
        .output()
        .expect("sprl runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown setting `no-such-setting`"));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_run_directory_is_written_and_never_overwritten() {
    let dir = std::env::temp_dir().join(format!("sprl-rundir-{}", std::process::id()));
    let run = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_sprl"))
            .args([
                "train",
                "--quiet",
                "--no-record",
                "--iterations",
                "3",
                "--out",
            ])
            .arg(&dir)
            .args(extra)
            .output()
            .expect("sprl runs")
    };
    let out = run(&[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).expect("metrics");
    assert_eq!(metrics.lines().count(), 4, "header + 3 iterations");
    assert!(metrics.starts_with("iteration,alpha,eta_p,eta_mu,mean_reward,success_rate,eval_reward,eval_success,greedy_success,kl_to_target,context_entropy,context_mean_0"));
    for f in ["config.yaml", "policy.json", "summary.json"] {
        assert!(dir.join(f).exists(), "{f}");
    }
    let again = run(&[]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("already holds a run"));
    std::fs::remove_dir_all(dir).ok();
}

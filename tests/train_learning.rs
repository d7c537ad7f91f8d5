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
    runner::train(
        setting,
        env,
        RunOptions {
            seed,
            workers,
            scenery: None,
        },
        &mut rows_sink,
    )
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

/// Seed 34 of gate-global-authors met a dual of magnitude 6.6e4 (large automatic alpha) at
/// iteration 452, whose minimisation in `omega`'s coordinates could not get its gradient below
/// the tolerance: the run stopped there (50-seed experiment). In the scaled coordinates it
/// converges, and the run goes on (in this build profile as in release).
#[test]
fn gate_global_authors_seed_34_runs_past_the_large_dual_of_iteration_452() {
    let rows = run(&short("gate-global-authors", "sprl", 453), 34, 1);
    assert_eq!(rows.last().map(|r| r.iteration), Some(452));
}

/// Every shipped setting, with SPRL and C-REPS, for a stretch in which alpha walks from 0 to
/// 1e6: every update's weights keep their KL bounds, `KL <= epsilon (1 + 1e-6)` (the dual
/// checks it where it accepts a solution, and the run would stop otherwise).
#[test]
fn every_shipped_setting_keeps_the_kl_bounds_while_alpha_walks_from_0_to_1e6() {
    for (name, _) in sprl_core::config::BUILTIN {
        for algorithm in ["sprl", "creps"] {
            let mut s = short(name, algorithm, 8);
            s.set(
                "update.alpha",
                "{mode: steps, iterations: [0, 1, 2, 3, 4, 5, 6], \
                 values: [0.0, 1.0e-12, 1.0e-6, 1.0e-2, 2.5, 1.0e4, 1.0e6]}",
            )
            .expect("alpha schedule");
            s.set("update.evaluation.every", "1000")
                .expect("evaluation");
            let epsilon = s.update().epsilon;
            let bound = epsilon * (1.0 + sprl_core::dual::BOUND_TOLERANCE);
            let rows = run(&s, 5, 2);
            assert_eq!(rows.len(), 8, "{name} {algorithm}");
            for r in &rows {
                let kls = [Some(r.policy_weights_kl), r.context_weights_kl];
                for kl in kls.into_iter().flatten() {
                    assert!(
                        kl <= bound,
                        "{name} {algorithm} iteration {} (alpha {}): KL {kl} over {epsilon}",
                        r.iteration,
                        r.alpha
                    );
                }
            }
        }
    }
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

/// Every message the in-process runner hands its sink, in order, printed exactly (`{:?}` of
/// an `f64` is the shortest text that reads back to the same bits).
fn messages(setting: &Setting, workers: usize) -> Vec<String> {
    let env: Arc<_> = sprl_envs::build_environment(setting).expect("environment");
    let mut out = Vec::new();
    let mut sink = sink::from_fn(|m| {
        out.push(format!("{m:?}"));
        Ok(())
    });
    runner::train(
        setting,
        env,
        RunOptions {
            seed: 5,
            workers,
            scenery: Some(sprl_envs::build_scenery(setting).expect("scenery")),
        },
        &mut sink,
    )
    .expect("training runs");
    out
}

#[test]
fn the_sink_gets_the_same_messages_in_the_same_order_for_any_worker_count() {
    // From 2 workers on, each update's evaluation runs beside the next iteration's episodes
    // and update; the sink must not see the difference (markers on: they read the
    // evaluation's traced episodes).
    let mut s = short("gate-precision", "sprl", 12);
    s.set("update.markers", "true").expect("markers");
    let one = messages(&s, 1);
    assert!(
        one.iter().any(|m| m.starts_with("Markers"))
            && one.iter().any(|m| m.contains("eval: Some")),
        "markers and evaluations in the run"
    );
    for workers in [2, 3] {
        let other = messages(&s, workers);
        assert_eq!(other.len(), one.len(), "{workers} workers: message count");
        if let Some(k) = (0..one.len()).find(|&k| one[k] != other[k]) {
            panic!(
                "{workers} workers: message {k} differs:\n{}\nagainst\n{}",
                other[k], one[k]
            );
        }
    }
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

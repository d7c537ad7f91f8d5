//! Episodes of the reacher tasks (thesis 5.2, 5.3): the basis functions, the reward and
//! success of known movements, determinism, input and configuration errors, and the
//! shipped parameter files.

use std::path::Path;

use rand::SeedableRng;
use serde::Deserialize;
use sprl_core::config::Setting;
use sprl_core::env::{EnvError, Environment, Point};
use sprl_core::seed::{Stream, StreamRng, stream};
use sprl_envs::EnvConfig;
use sprl_envs::reacher::basis::TimeBasis;
use sprl_envs::reacher::{
    IkConfig, OBSTACLE_GOAL, ObstacleConfig, Reacher, ReacherConfig, ReacherObstacle,
};

fn rng() -> StreamRng {
    StreamRng::seed_from_u64(7)
}

#[test]
fn basis_functions_sum_to_one() {
    for (steps, l, offset, width) in [
        (50, 10, 0.2, 0.06),
        (150, 20, 0.2, 0.03),
        (7, 3, 0.0, 1.0e-4),
    ] {
        let basis = TimeBasis::new(steps, l, offset, width);
        for i in 0..steps {
            let row = basis.row(i);
            let sum: f64 = row.iter().sum();
            assert!((sum - 1.0).abs() < 1.0e-12, "step {i}: sum {sum}");
            assert!(row.iter().all(|p| *p >= 0.0 && p.is_finite()));
        }
    }
}

#[test]
fn basis_peaks_move_through_time() {
    // The first function dominates at the start, the last at the end, and the weight of
    // function j peaks near its centre.
    let basis = TimeBasis::new(50, 10, 0.2, 0.06);
    let argmax = |i: usize| {
        let r = basis.row(i);
        (0..r.len()).max_by(|&a, &b| r[a].total_cmp(&r[b])).unwrap()
    };
    assert_eq!(argmax(0), 1); // centres -0.2, -0.044, 0.111, ...: t = 0 is nearest -0.044
    assert_eq!(argmax(49), 8);
    let mut last = 0;
    for i in 0..50 {
        assert!(
            argmax(i) >= last,
            "the dominant function went back in time at {i}"
        );
        last = argmax(i);
    }
    // Theta rows map to actions: constant rows give constant actions.
    let theta: Vec<f64> = (0..10).flat_map(|_| [0.3, -0.2, 0.1]).collect();
    for a in basis.actions::<3>(&theta) {
        for (x, y) in a.iter().zip([0.3, -0.2, 0.1]) {
            assert!((x - y).abs() < 1.0e-12);
        }
    }
}

/// A theta that commands the constant action `a` at every step.
fn constant(dim: usize, a: &[f64]) -> Vec<f64> {
    (0..dim).map(|i| a[i % a.len()]).collect()
}

#[test]
fn reacher_reward_and_success_of_known_movements() {
    let cfg = ReacherConfig::thesis();
    let env = Reacher::new(&cfg).unwrap();
    let start = env.start();
    // No movement: reward = kappa exp(-||start - goal||), no penalty.
    let goal = [1.25, 0.7, 0.6];
    let d0 = ((start[0] - goal[0]).powi(2)
        + (start[1] - goal[1]).powi(2)
        + (start[2] - goal[2]).powi(2))
    .sqrt();
    let out = env
        .rollout(&goal, &vec![0.0; 30], &mut rng(), None)
        .unwrap();
    assert!((out.reward - 10.0 * (-d0).exp()).abs() < 1.0e-5, "{out:?}");
    assert!(!out.success);
    // A straight constant-speed movement onto the goal (each step covers the follow
    // fraction of the commanded 0.05 m per unit action): success, and the penalty is
    // nu * N * ||a||^2.
    assert_eq!(cfg.follow_fraction, 0.66);
    let a: Vec<f64> = (0..3)
        .map(|k| (goal[k] - start[k]) / (50.0 * 0.05 * 0.66))
        .collect();
    let mut trace = Vec::new();
    let out = env
        .rollout(&goal, &constant(30, &a), &mut rng(), Some(&mut trace))
        .unwrap();
    assert_eq!(trace.len(), 51);
    let end = trace[50];
    let d = ((end[0] - goal[0]).powi(2) + (end[1] - goal[1]).powi(2) + (end[2] - goal[2]).powi(2))
        .sqrt();
    assert!(d < 5.0e-3, "ended {d} m from the goal");
    assert!(out.success);
    let penalty = 1.0e-2 * 50.0 * a.iter().map(|x| x * x).sum::<f64>();
    assert!((out.reward - (10.0 * (-d).exp() - penalty)).abs() < 1.0e-6);
    // Clipping: actions of 5 move no further than actions of 1, but cost 25 times more.
    let mut t1 = Vec::new();
    let mut t5 = Vec::new();
    let one = env
        .rollout(
            &goal,
            &constant(30, &[1.0, 0.0, 0.0]),
            &mut rng(),
            Some(&mut t1),
        )
        .unwrap();
    let five = env
        .rollout(
            &goal,
            &constant(30, &[5.0, 0.0, 0.0]),
            &mut rng(),
            Some(&mut t5),
        )
        .unwrap();
    assert_eq!(t1, t5);
    assert!((one.reward - five.reward - 1.0e-2 * 50.0 * 24.0).abs() < 1.0e-9);
}

#[test]
fn reacher_keeps_the_gripper_above_the_table() {
    let env = Reacher::new(&ReacherConfig::thesis()).unwrap();
    let mut trace = Vec::new();
    env.rollout(
        &[1.3, 0.75, 0.38],
        &constant(30, &[0.0, 0.0, -1.0]),
        &mut rng(),
        Some(&mut trace),
    )
    .unwrap();
    let z = trace.last().unwrap()[2];
    assert!(
        (z - sprl_envs::reacher::REACHER_GRIP_FLOOR).abs() < 2.0e-3,
        "z = {z}"
    );
}

#[test]
fn obstacle_reward_uses_the_configured_constants() {
    let thesis = ReacherObstacle::new(&ObstacleConfig::thesis()).unwrap();
    let authors = ReacherObstacle::new(&ObstacleConfig::authors()).unwrap();
    let theta = constant(40, &[0.5, 0.5]);
    let c = [0.05, 0.05];
    let mut trace = Vec::new();
    let t = thesis
        .rollout(&c, &theta, &mut rng(), Some(&mut trace))
        .unwrap();
    let a = authors.rollout(&c, &theta, &mut rng(), None).unwrap();
    let end = trace.last().unwrap();
    let d = (0..3)
        .map(|k| (end[k] - OBSTACLE_GOAL[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    let sum_a2 = 150.0 * 0.5;
    assert!((t.reward - (20.0 * (-d).exp() - 1.0e-2 * sum_a2)).abs() < 1.0e-6);
    assert!((a.reward - (20.0 * (-d).exp() - 0.1 * sum_a2)).abs() < 1.0e-6);
    assert_eq!(trace.len(), 151);
}

fn episode(env: &dyn Environment, c: &[f64], seed: u64) -> (f64, bool, Vec<Point>) {
    use rand_distr::{Distribution, Normal};
    let mut r = stream(seed, Stream::Theta, 3, 11);
    let n = Normal::new(0.0, 1.0).unwrap();
    let theta: Vec<f64> = (0..env.theta_dim()).map(|_| n.sample(&mut r)).collect();
    let mut trace = Vec::new();
    let mut er = stream(seed, Stream::Episode, 3, 11);
    let out = env.rollout(c, &theta, &mut er, Some(&mut trace)).unwrap();
    (out.reward, out.success, trace)
}

#[test]
fn identical_seeds_give_identical_episodes_on_any_thread() {
    let reacher = Reacher::new(&ReacherConfig::thesis()).unwrap();
    let obstacle = ReacherObstacle::new(&ObstacleConfig::thesis()).unwrap();
    let envs: [(&dyn Environment, &[f64]); 2] =
        [(&reacher, &[1.3, 0.8, 0.5]), (&obstacle, &[0.07, 0.03])];
    for (env, c) in envs {
        let first = episode(env, c, 5);
        // Other episodes in between leave no state behind.
        let _ = episode(env, c, 6);
        assert_eq!(episode(env, c, 5), first);
        assert_ne!(
            episode(env, c, 6).2,
            first.2,
            "different seeds, same trajectory"
        );
        // From several threads at once.
        std::thread::scope(|s| {
            let handles: Vec<_> = (0..4).map(|_| s.spawn(|| episode(env, c, 5))).collect();
            for h in handles {
                assert_eq!(h.join().unwrap(), first);
            }
        });
    }
}

#[test]
fn wrong_inputs_are_env_errors() {
    let reacher = Reacher::new(&ReacherConfig::thesis()).unwrap();
    let obstacle = ReacherObstacle::new(&ObstacleConfig::thesis()).unwrap();
    assert_eq!(reacher.theta_dim(), 30);
    assert_eq!(obstacle.theta_dim(), 40);
    assert!(matches!(
        reacher.rollout(&[1.3, 0.7, 0.5], &[0.0; 29], &mut rng(), None),
        Err(EnvError::WrongLength {
            what: "theta",
            expected: 30,
            actual: 29
        })
    ));
    assert!(matches!(
        obstacle.rollout(&[0.05, 0.05], &[0.0; 30], &mut rng(), None),
        Err(EnvError::WrongLength {
            what: "theta",
            expected: 40,
            actual: 30
        })
    ));
    assert!(matches!(
        obstacle.rollout(&[0.05], &[0.0; 40], &mut rng(), None),
        Err(EnvError::WrongLength {
            what: "context",
            ..
        })
    ));
    let mut theta = vec![0.0; 30];
    theta[4] = f64::NAN;
    assert!(matches!(
        reacher.rollout(&[1.3, 0.7, 0.5], &theta, &mut rng(), None),
        Err(EnvError::NotFinite {
            what: "theta",
            index: 4,
            ..
        })
    ));
}

#[test]
fn bad_configurations_are_build_errors() {
    let base = ReacherConfig::thesis();
    let cases: Vec<(&str, ReacherConfig)> = vec![
        (
            "steps",
            ReacherConfig {
                steps: 1,
                ..base.clone()
            },
        ),
        (
            "basis_functions",
            ReacherConfig {
                basis_functions: 1,
                ..base.clone()
            },
        ),
        (
            "basis_width",
            ReacherConfig {
                basis_width: 0.0,
                ..base.clone()
            },
        ),
        (
            "basis_offset",
            ReacherConfig {
                basis_offset: -0.1,
                ..base.clone()
            },
        ),
        (
            "kappa",
            ReacherConfig {
                kappa: f64::INFINITY,
                ..base.clone()
            },
        ),
        (
            "nu",
            ReacherConfig {
                nu: -1.0,
                ..base.clone()
            },
        ),
        (
            "action_scale",
            ReacherConfig {
                action_scale: 0.0,
                ..base.clone()
            },
        ),
        (
            "follow_fraction",
            ReacherConfig {
                follow_fraction: 0.0,
                ..base.clone()
            },
        ),
        (
            "follow_fraction",
            ReacherConfig {
                follow_fraction: 1.5,
                ..base.clone()
            },
        ),
        (
            "success_distance",
            ReacherConfig {
                success_distance: f64::NAN,
                ..base.clone()
            },
        ),
        (
            "ik.iterations",
            ReacherConfig {
                ik: IkConfig {
                    iterations: 0,
                    ..IkConfig::default()
                },
                ..base.clone()
            },
        ),
        (
            "ik.damping",
            ReacherConfig {
                ik: IkConfig {
                    damping: 0.0,
                    ..IkConfig::default()
                },
                ..base.clone()
            },
        ),
    ];
    for (parameter, cfg) in cases {
        let err = Reacher::new(&cfg).expect_err(parameter);
        assert_eq!(err.parameter, parameter);
    }
    let err = ReacherObstacle::new(&ObstacleConfig {
        hold_height: 0.0,
        ..ObstacleConfig::thesis()
    })
    .expect_err("hold_height");
    assert_eq!(err.parameter, "hold_height");
    let err = ReacherObstacle::new(&ObstacleConfig {
        steps: 0,
        ..ObstacleConfig::thesis()
    })
    .expect_err("steps");
    assert_eq!(err.parameter, "steps");
}

#[test]
fn unknown_environment_keys_are_rejected() {
    let path = params_dir().join("reacher-obstacle.yaml");
    let mut setting = Setting::load(&path).unwrap();
    assert!(EnvConfig::deserialize(setting.environment().clone()).is_ok());
    setting.set("environment.kapa", "3.0").unwrap();
    let err = EnvConfig::deserialize(setting.environment().clone()).unwrap_err();
    assert!(err.to_string().contains("kapa"), "{err}");
}

fn params_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../launch_scripts/params")
}

#[test]
fn shipped_parameter_files_load_and_match_the_environment() {
    let dir = params_dir();
    let expected = [
        ("reacher", EnvConfig::Reacher(ReacherConfig::thesis())),
        (
            "reacher-obstacle",
            EnvConfig::ReacherObstacle(ObstacleConfig::thesis()),
        ),
        (
            "reacher-obstacle-authors",
            EnvConfig::ReacherObstacle(ObstacleConfig::authors()),
        ),
    ];
    for (name, config) in expected {
        let setting = Setting::load(&dir.join(format!("{name}.yaml")))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let parsed = EnvConfig::deserialize(setting.environment().clone())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(parsed, config, "{name}: environment section");
        let env = parsed.build().unwrap();
        assert_eq!(
            env.theta_dim(),
            setting.policy().theta_dim,
            "{name}: theta_dim"
        );
        assert_eq!(
            env.context_dim(),
            setting.curriculum().context.names.len(),
            "{name}"
        );
    }
}

//! The markers' evaluation traces ([`sprl_core::roles::Evaluator::evaluate_traced`],
//! [`sprl_core::env::Environment::rollout_traced`]) on the real environments: tracing changes
//! no outcome and no statistic, each trace is the rollout's own states (recomputed with the
//! episode's noise stream), the arm's posture ends at its grip point, and the trajectory markers
//! ([`sprl_core::markers::MarkerBuilder`]) are those states.

use std::sync::Arc;

use sprl_core::config::Setting;
use sprl_core::env::Environment;
use sprl_core::markers::{MarkerBuilder, TRACED_EPISODES, ns};
use sprl_core::roles::{Evaluator, UpdateResult};
use sprl_core::runner::{self, RunOptions};
use sprl_core::scene::EvaluationTraces;
use sprl_core::seed::{Stream, stream};
use sprl_core::sink;

/// One update of `name` (the pre-fill and update 0), its environment and result.
fn one_update(name: &str) -> (Setting, Arc<dyn Environment>, UpdateResult) {
    let mut setting = Setting::builtin(name).unwrap();
    setting.set("update.iterations", "1").unwrap();
    let env = sprl_envs::build_environment(&setting).unwrap();
    let out = runner::train(
        &setting,
        env.clone(),
        RunOptions {
            seed: 1,
            workers: 1,
            scenery: None,
        },
        &mut sink::from_fn(|_| Ok(())),
    )
    .unwrap();
    (setting, env, out.last)
}

fn traces_are_the_rollouts(name: &str) -> (Setting, UpdateResult, EvaluationTraces) {
    let (setting, env, update) = one_update(name);
    let evaluator = Evaluator::new(&setting, env.clone());
    let plain = evaluator.evaluate(&update.policy, 0, 1).unwrap();
    let (stats, episodes) = evaluator
        .evaluate_traced(&update.policy, 0, 2, TRACED_EPISODES)
        .unwrap();
    assert_eq!(stats, plain, "{name}: tracing changed the evaluation");
    assert_eq!(episodes.len(), TRACED_EPISODES);
    let seed = setting.update().evaluation.seed;
    for e in &episodes {
        assert_eq!(e.context, evaluator.contexts()[e.episode]);
        let mut noise = stream(seed, Stream::EvalNoise, 0, e.episode as u64);
        let mut path = Vec::new();
        let outcome = env
            .rollout(&e.context, &e.theta, &mut noise, Some(&mut path))
            .unwrap();
        assert_eq!(outcome, e.outcome, "{name}: episode {}", e.episode);
        assert_eq!(path, e.trace.path, "{name}: episode {}", e.episode);
    }
    let traces = EvaluationTraces {
        iteration: 0,
        episodes,
    };
    (setting, update, traces)
}

#[test]
fn gate_trajectory_markers_are_the_evaluation_states() {
    let (setting, update, traces) = traces_are_the_rollouts("gate-precision");
    let scenery = sprl_envs::build_scenery(&setting).unwrap();
    let markers = MarkerBuilder::new(&setting, scenery).build(&update, &[], Some(&traces));
    let paths: Vec<_> = markers
        .iter()
        .filter(|m| m.ns == ns::TRAJECTORIES)
        .collect();
    assert_eq!(paths.len(), TRACED_EPISODES);
    for (m, e) in paths.iter().zip(&traces.episodes) {
        assert_eq!(m.points, e.trace.path);
        // The start state, then one position per step (a crash ends the path at the wall).
        assert_eq!(m.points[0], [0.0, 5.0, 0.0]);
        assert!(m.points.len() <= 101);
        assert!(e.trace.links.is_empty());
    }
}

#[test]
fn reacher_postures_end_at_the_grip_point() {
    let (setting, update, traces) = traces_are_the_rollouts("reacher");
    for e in &traces.episodes {
        let links = &e.trace.links;
        // Torso and the seven arm links' origins (and the gripper's), then the grip point,
        // which is where the path ended (no obstacles here).
        assert!(links.len() >= 9, "{} points", links.len());
        assert_eq!(links.last(), e.trace.path.last());
    }
    let scenery = sprl_envs::build_scenery(&setting).unwrap();
    let markers = MarkerBuilder::new(&setting, scenery).build(&update, &[], Some(&traces));
    let arms: Vec<_> = markers.iter().filter(|m| m.ns == ns::ARM).collect();
    assert_eq!(arms.len(), TRACED_EPISODES);
    for (m, e) in arms.iter().zip(&traces.episodes) {
        assert_eq!(m.points, e.trace.links);
    }
}

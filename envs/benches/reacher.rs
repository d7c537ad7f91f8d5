//! Episodes per second of the reacher tasks (thesis 5.2, 5.3) on one core and on all cores.
//!
//! Episodes use theta drawn from the settings' initial policies (N(0, 0.25 I) for the reacher,
//! N(0, 4 I) for the obstacles) and contexts from their initial context distributions, so the
//! mix of frozen (collided) and full obstacle episodes is that of a first iteration; a third
//! line uses small movements, so that nearly every obstacle episode runs all its steps.
//!
//! Run: `cargo bench -p sprl-envs --bench reacher` (optionally `-- <episodes>`).

use std::time::Instant;

use rand_distr::{Distribution, Normal};
use sprl_core::env::Environment;
use sprl_core::seed::{Stream, stream};
use sprl_envs::reacher::{ObstacleConfig, Reacher, ReacherConfig, ReacherObstacle};

/// One episode `k`: context and theta from seeded streams.
fn episode(env: &dyn Environment, k: u64, mean: &[f64], std: &[f64], theta_std: f64) -> bool {
    let mut r = stream(1, Stream::Theta, 0, k);
    let unit = Normal::new(0.0, 1.0).expect("valid normal");
    let c: Vec<f64> = mean
        .iter()
        .zip(std)
        .map(|(m, s)| m + s * unit.sample(&mut r))
        .collect();
    let theta: Vec<f64> = (0..env.theta_dim())
        .map(|_| theta_std * unit.sample(&mut r))
        .collect();
    let mut er = stream(1, Stream::Episode, 0, k);
    env.rollout(&c, &theta, &mut er, None)
        .expect("valid episode")
        .success
}

fn measure(
    name: &str,
    env: &dyn Environment,
    episodes: u64,
    mean: &[f64],
    std: &[f64],
    theta_std: f64,
) {
    let t = Instant::now();
    let successes = (0..episodes)
        .filter(|&k| episode(env, k, mean, std, theta_std))
        .count();
    let one = episodes as f64 / t.elapsed().as_secs_f64();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let t = Instant::now();
    std::thread::scope(|s| {
        for w in 0..cores as u64 {
            s.spawn(move || {
                (w..episodes)
                    .step_by(cores)
                    .filter(|&k| episode(env, k, mean, std, theta_std))
                    .count()
            });
        }
    });
    let all = episodes as f64 / t.elapsed().as_secs_f64();
    println!(
        "{name}: {one:.0} episodes/s on one core, {all:.0} on {cores} cores \
         ({episodes} episodes, {successes} successes)"
    );
}

fn main() {
    // `cargo bench` passes `--bench`; a bare number sets the episode count.
    let episodes = std::env::args()
        .skip(1)
        .find_map(|a| a.parse::<u64>().ok())
        .unwrap_or(2000);
    let reacher = Reacher::new(&ReacherConfig::thesis()).expect("thesis config");
    measure(
        "reacher (50 steps)",
        &reacher,
        episodes,
        &[1.34, 0.75, 0.53],
        &[0.15, 0.15, 0.15],
        0.5,
    );
    let obstacle = ReacherObstacle::new(&ObstacleConfig::thesis()).expect("thesis config");
    measure(
        "reacher-obstacle (150 steps)",
        &obstacle,
        episodes,
        &[0.05, 0.05],
        &[0.04, 0.04],
        2.0,
    );
    // Small movements rarely touch an obstacle: nearly every episode runs all 150 steps.
    measure(
        "reacher-obstacle (150 steps, theta std 0.1)",
        &obstacle,
        episodes / 2,
        &[0.05, 0.05],
        &[0.04, 0.04],
        0.1,
    );
}

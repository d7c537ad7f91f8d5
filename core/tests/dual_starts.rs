//! Every start of the SPRL and C-REPS duals converges in a bounded number of steps and keeps
//! its KL bounds: the authors' cold start (temperatures 1000, value weights by ridge
//! regression), a warm start from another buffer's solution (the previous iteration's) and
//! the step out of the `alpha = 0` limit, for alpha from 0 to 1e6, on gate-like and
//! reacher-obstacle-like buffers (the settings' context distributions, value features and
//! epsilon; rewards of the environments' shape). Run with `--nocapture` for the table of
//! step counts.

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sprl_core::dual::{BOUND_TOLERANCE, CrepsDual, DualSolution, SprlDual};
use sprl_core::features::{FeatureConfig, Features};
use sprl_core::gaussian::Gaussian;
use sprl_core::lse::weights_kl;

/// The alphas of the issue: table A.1's small ones, the step schedules' and the cap.
const ALPHAS: [f64; 10] = [0.0, 1e-12, 1e-10, 1e-6, 1e-2, 1.0, 2.5, 1e2, 1e4, 1e6];

/// Minimiser steps (Newton plus L-BFGS) a solve may take.
const MAX_STEPS: usize = 150;

/// A buffer of the dual: rewards, value features, log density ratios, epsilon.
struct Buffer {
    name: &'static str,
    contexts: Vec<Vec<f64>>,
    rewards: Vec<f64>,
    phi: DMatrix<f64>,
    log_ratio: Vec<f64>,
    epsilon: f64,
}

fn gaussian(mean: [f64; 2], var: [f64; 2]) -> Gaussian {
    Gaussian::new(
        DVector::from_row_slice(&mean),
        DMatrix::from_diagonal(&DVector::from_row_slice(&var)),
    )
    .expect("valid Gaussian")
}

/// Contexts of `current` within the box (resampled until inside, as the curriculum does).
fn contexts(
    current: &Gaussian,
    lower: [f64; 2],
    upper: [f64; 2],
    n: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<f64>> {
    (0..n)
        .map(|_| {
            loop {
                let c = current.sample(rng);
                if (0..2).all(|k| c[k] >= lower[k] && c[k] <= upper[k]) {
                    break vec![c[0], c[1]];
                }
            }
        })
        .collect()
}

fn buffer(
    name: &'static str,
    features: &FeatureConfig,
    contexts: &[Vec<f64>],
    current: &Gaussian,
    target: &Gaussian,
    rewards: Vec<f64>,
    epsilon: f64,
) -> Buffer {
    let features = Features::new(features, 2).expect("features");
    let phi = features.matrix(contexts.iter().map(|c| c.as_slice()));
    let log_ratio = contexts
        .iter()
        .map(|c| target.log_pdf(c) - current.log_pdf(c))
        .collect();
    Buffer {
        name,
        contexts: contexts.to_vec(),
        rewards,
        phi,
        log_ratio,
        epsilon,
    }
}

/// Gate-like (gate-precision-authors): 1000 samples of the initial context distribution,
/// the 51 RBF value features, the precision target, rewards `100 + max(-100, 10 exp(-d) -
/// cost)` with a third of the episodes crashing into the wall.
fn gate_like(seed: u64) -> Buffer {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let current = gaussian([0.0, 0.25], [7.0, 0.003]);
    let target = gaussian([-4.0, 0.2], [0.1, 0.001]);
    let cs = contexts(&current, [-5.0, 0.1], [5.0, 0.5], 1000, &mut rng);
    let rewards = cs
        .iter()
        .map(|c| {
            if rng.random::<f64>() < 0.3 {
                100.0 - 100.0 * rng.random::<f64>()
            } else {
                let d = (c[0] - 1.0).abs() * 0.25 / c[1] + 2.0 * rng.random::<f64>();
                100.0 + (10.0 * (-d).exp() - 5.0 * rng.random::<f64>()).max(-100.0)
            }
        })
        .collect();
    buffer(
        "gate",
        &gate_features(),
        &cs,
        &current,
        &target,
        rewards,
        0.4,
    )
}

/// The gate settings' 51 value features.
fn gate_features() -> FeatureConfig {
    FeatureConfig::Rbf {
        grid: vec![10, 5],
        lower: vec![-5.0, 0.1],
        upper: vec![5.0, 0.5],
        bandwidth: Some(vec![0.6, 150.0]),
        normalize: true,
        bias: true,
    }
}

/// Reacher-obstacle-like (reacher-obstacle-authors): 500 samples of the initial context
/// distribution, the 65 RBF value features, the narrow target, rewards
/// `20 exp(-d) - 0.1 cost` with larger obstacles further from the goal.
fn reacher_obstacle_like(seed: u64) -> Buffer {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let current = gaussian([0.05, 0.05], [0.0016, 0.0016]);
    let target = gaussian([0.08, 0.08], [3e-6, 3e-6]);
    let cs = contexts(&current, [0.01, 0.01], [0.09, 0.09], 500, &mut rng);
    let rewards = cs
        .iter()
        .map(|c| {
            let d = 0.05 + 10.0 * (c[0] + c[1]) * rng.random::<f64>();
            20.0 * (-d).exp() - 0.1 * 30.0 * rng.random::<f64>()
        })
        .collect();
    let features = FeatureConfig::Rbf {
        grid: vec![8, 8],
        lower: vec![0.01, 0.01],
        upper: vec![0.09, 0.09],
        bandwidth: Some(vec![800.0, 800.0]),
        normalize: true,
        bias: true,
    };
    buffer(
        "reacher-obstacle",
        &features,
        &cs,
        &current,
        &target,
        rewards,
        0.5,
    )
}

fn sprl(b: &Buffer, alpha: f64) -> SprlDual<'_> {
    SprlDual::new(&b.rewards, &b.phi, &b.log_ratio, alpha, b.epsilon, 1e-5).expect("dual")
}

/// The solution keeps both KL bounds, matches the feature means, and took a bounded number
/// of steps.
fn check(b: &Buffer, alpha: f64, start: &str, sol: &DualSolution) {
    let bound = b.epsilon * (1.0 + BOUND_TOLERANCE);
    let (kl_p, kl_mu) = (
        weights_kl(&sol.policy_weights),
        weights_kl(&sol.context_weights),
    );
    println!(
        "{:17} alpha {alpha:7.0e} {start:6} steps {:3} (L-BFGS {:4}) evaluations {:4} \
         KL policy {kl_p:.9} context {kl_mu:.9} eta_p {:.3e} eta_mu {:.3e}",
        b.name,
        sol.iterations,
        sol.lbfgs_iterations,
        sol.evaluations,
        sol.eta_p,
        sol.eta_mu.unwrap_or(f64::NAN),
    );
    assert!(
        kl_p <= bound,
        "{} alpha {alpha} {start}: policy KL {kl_p}",
        b.name
    );
    assert!(
        kl_mu <= bound,
        "{} alpha {alpha} {start}: context KL {kl_mu}",
        b.name
    );
    assert!(
        sol.iterations <= MAX_STEPS && sol.lbfgs_iterations == 0,
        "{} alpha {alpha} {start}: {} steps, {} of them L-BFGS",
        b.name,
        sol.iterations,
        sol.lbfgs_iterations
    );
    if alpha > 0.0 {
        // stationarity in omega: both weightings agree on the features (up to the regulariser)
        let a = b
            .phi
            .tr_mul(&DVector::from_column_slice(&sol.policy_weights));
        let c = b
            .phi
            .tr_mul(&DVector::from_column_slice(&sol.context_weights));
        for j in 0..a.len() {
            let r = (a[j] - c[j] - 2e-5 * sol.omega[j]).abs();
            assert!(
                r < 1e-6,
                "{} alpha {alpha} {start}: feature {j} off by {r:e}",
                b.name
            );
        }
    }
}

fn every_start_converges(make: fn(u64) -> Buffer) {
    let (previous, b) = (make(1), make(2));
    let limit = sprl(&b, 0.0).solve().expect("alpha = 0 limit");
    for alpha in ALPHAS {
        let dual = sprl(&b, alpha);
        let cold = dual
            .solve()
            .unwrap_or_else(|e| panic!("{} alpha {alpha} cold: {e}", b.name));
        check(&b, alpha, "cold", &cold);
        let other = sprl(&previous, alpha).solve().expect("previous buffer");
        let warm = dual
            .solve_from(Some(&other))
            .unwrap_or_else(|e| panic!("{} alpha {alpha} warm: {e}", b.name));
        check(&b, alpha, "warm", &warm);
        let from_limit = dual
            .solve_from(Some(&limit))
            .unwrap_or_else(|e| panic!("{} alpha {alpha} from the limit: {e}", b.name));
        check(&b, alpha, "limit", &from_limit);
        // one solution, whatever the start: the dual is convex
        for sol in [&warm, &from_limit] {
            let rel = (sol.value - cold.value).abs() / (1.0 + cold.value.abs());
            assert!(
                rel < 1e-9,
                "{} alpha {alpha}: values {} and {}",
                b.name,
                cold.value,
                sol.value
            );
        }
    }
    // C-REPS from the authors' start and warm, on the same buffers (target mean features)
    let phi_bar = b.phi.row_mean().transpose();
    let creps = CrepsDual::new(&b.rewards, &b.phi, phi_bar.clone(), b.epsilon, 1e-5).expect("dual");
    let cold = creps.solve().expect("C-REPS cold");
    let other = CrepsDual::new(&previous.rewards, &previous.phi, phi_bar, b.epsilon, 1e-5)
        .expect("dual")
        .solve()
        .expect("C-REPS previous");
    let warm = creps.solve_from(Some(&other)).expect("C-REPS warm");
    for (start, sol) in [("cold", &cold), ("warm", &warm)] {
        let kl = weights_kl(&sol.policy_weights);
        println!(
            "{:17} C-REPS        {start:6} steps {:3} (L-BFGS {:4}) KL policy {kl:.9}",
            b.name, sol.iterations, sol.lbfgs_iterations
        );
        assert!(
            kl <= b.epsilon * (1.0 + BOUND_TOLERANCE),
            "C-REPS {start}: KL {kl}"
        );
        assert!(sol.iterations <= MAX_STEPS && sol.lbfgs_iterations == 0);
    }
}

#[test]
fn every_start_converges_on_a_gate_like_buffer() {
    every_start_converges(gate_like);
}

#[test]
fn every_start_converges_on_a_reacher_obstacle_like_buffer() {
    every_start_converges(reacher_obstacle_like);
}

/// The buffer of the next iteration: `b` with its oldest tenth replaced by samples of the
/// moved context distribution `next`, and the log density ratios against `next`.
fn next_buffer(b: &Buffer, next: &Gaussian, target: &Gaussian, seed: u64) -> Buffer {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = b.rewards.len();
    let fresh = n / 10;
    let (lower, upper) = ([-5.0, 0.1], [5.0, 0.5]);
    let mut cs: Vec<Vec<f64>> = b.contexts[fresh..].to_vec();
    cs.extend(contexts(next, lower, upper, fresh, &mut rng));
    let mut rewards = b.rewards[fresh..].to_vec();
    rewards.extend((0..fresh).map(|_| 100.0 - 20.0 * rng.random::<f64>()));
    let features = Features::new(&gate_features(), 2).expect("features");
    Buffer {
        name: "gate, moved",
        phi: features.matrix(cs.iter().map(|c| c.as_slice())),
        log_ratio: cs
            .iter()
            .map(|c| target.log_pdf(c) - next.log_pdf(c))
            .collect(),
        rewards,
        contexts: cs,
        epsilon: b.epsilon,
    }
}

/// The steps of the warm chains across what changes between two updates of a gate run:
/// alpha leaving 0 (the start from the limit), then staying small while the context
/// distribution moves and new samples arrive where the old buffer had few, then stepping
/// from 0.1 to 2.5 (`gate-precision`'s schedule). Each warm solve converges by Newton on
/// the whole dual (fewer steps than its budget of 30 before the nested search) at the cold
/// solve's optimum.
#[test]
fn warm_starts_across_a_moving_context_distribution_converge_by_newton() {
    let target = gaussian([-4.0, 0.2], [0.1, 0.001]);
    let a = gate_like(3);
    let mut previous = sprl(&a, 0.0).solve().expect("limit");
    let mut b = a;
    let moves = [
        (1e-6, [0.0, 0.25], [7.0, 0.003]),
        (1e-6, [-0.5, 0.24], [5.0, 0.002]),
        (1e-6, [-1.0, 0.235], [3.5, 0.0015]),
        (0.1, [-1.5, 0.23], [2.5, 0.0012]),
        (2.5, [-2.0, 0.225], [1.8, 0.001]),
        (2.5, [-2.2, 0.22], [1.5, 0.001]),
    ];
    for (k, (alpha, mean, var)) in moves.into_iter().enumerate() {
        if k > 0 {
            b = next_buffer(&b, &gaussian(mean, var), &target, 10 + k as u64);
        }
        let dual = sprl(&b, alpha);
        let warm = dual
            .solve_from(Some(&previous))
            .unwrap_or_else(|e| panic!("move {k} alpha {alpha} warm: {e}"));
        check(&b, alpha, "chain", &warm);
        let cold = dual.solve().expect("cold");
        let rel = (warm.value - cold.value).abs() / (1.0 + cold.value.abs());
        assert!(
            rel < 1e-9,
            "move {k}: values {} and {}",
            cold.value,
            warm.value
        );
        assert!(
            warm.iterations < 30,
            "move {k} alpha {alpha}: {} steps, the warm Newton did not converge",
            warm.iterations
        );
        previous = warm;
    }
}

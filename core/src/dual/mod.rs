//! The duals of episodic C-REPS (thesis 4.1) and of stable SPRL (thesis (4.15)), their
//! gradients and Hessians, their minimisation and the resulting sample weights.
//!
//! Both duals are sums of terms of the form
//! `T(t, omega) = t log( (1/N) sum_i exp((b_i + s omega^T phi_i) / t) )`
//! whose log-sum-exp is always shifted by its maximum (thesis 4.4). With
//! `z_i = (b_i + s omega^T phi_i) / t` and `p = softmax(z)`:
//! `dT/dt = LSE(z) - log N - sum p_i z_i`, `dT/domega = s sum p_i phi_i`, and the Hessian is
//! `(1/t) Cov_p(u)` with `u_i = (z_i, -s phi_i)`.

mod context_search;
mod creps;
#[cfg(test)]
mod fd_check;
mod kernels;
mod last_point;
mod minimize;
mod scratch;
mod sprl;
mod target_bound;
mod term;
mod wasserstein;

pub use creps::CrepsDual;
pub use sprl::SprlDual;
pub use target_bound::{TargetBoundDual, TargetBoundSolution};
pub use wasserstein::{WassersteinDual, WassersteinSolution};

use nalgebra::{DMatrix, DVector};

use crate::error::MathError;
use crate::lse::weights_kl;

/// Lower bound on the temperatures `eta`, `eta_p`, `eta_mu` (the authors' 1e-10).
pub const ETA_MIN: f64 = 1e-10;

/// How far a solution's KL may exceed its bound `epsilon`, relative to `epsilon`.
pub const BOUND_TOLERANCE: f64 = 1e-6;

/// Checks that sample weights keep the KL bound of (4.3) (the policy weights) or (4.12)
/// (the context weights), `KL(w || uniform) <= epsilon (1 + BOUND_TOLERANCE)`: a solution
/// that does not is an error with its numbers, never handed to a refit.
fn check_bound(
    weights: &[f64],
    epsilon: f64,
    term: &'static str,
    temperature: f64,
    iterations: usize,
) -> Result<(), MathError> {
    let kl = weights_kl(weights);
    if kl <= epsilon * (1.0 + BOUND_TOLERANCE) {
        Ok(())
    } else {
        Err(MathError::BoundViolated {
            term,
            kl,
            epsilon,
            temperature,
            iterations,
        })
    }
}

/// A solved dual.
#[derive(Debug, Clone, PartialEq)]
pub struct DualSolution {
    /// `eta` (C-REPS) or `eta_p` (SPRL).
    pub eta_p: f64,
    /// `eta_mu` (SPRL only).
    pub eta_mu: Option<f64>,
    /// Value-function weights `omega`.
    pub omega: DVector<f64>,
    /// The dual's minimum.
    pub value: f64,
    /// Minimiser iterations (Newton steps plus L-BFGS iterations).
    pub iterations: usize,
    /// Dual evaluations.
    pub evaluations: usize,
    /// L-BFGS iterations among `iterations`: 0 when Newton converged alone (see
    /// `minimize_dual`).
    pub lbfgs_iterations: usize,
    /// Normalised policy weights `w^pi` of the samples.
    pub policy_weights: Vec<f64>,
    /// Normalised context weights `w^mu` (SPRL; empty for C-REPS).
    pub context_weights: Vec<f64>,
    /// SPRL: the context potential, `nu` with the context exponents `≈ Phi nu` (up to the
    /// part of the context terms the features cannot represent), for the next solve's start
    /// (`SprlDual::start`). For the `alpha = 0` limit the potential `nu*` with
    /// `w^mu = softmax(Phi nu*)` exactly (see [`SprlDual::solve`]); for `alpha > 0` a ridge
    /// fit of the exponents (`SprlDual::potential`).
    pub context_potential: Option<DVector<f64>>,
}

/// The Gram matrix `Phi^T Phi` of a feature matrix, by the Hessians' kernel (a fixed
/// summation order, the same bits on every machine): for [`SprlDual::with_gram`], where a
/// caller that holds the samples in parts sums the parts' Gram matrices.
pub fn gram(phi: &DMatrix<f64>) -> DMatrix<f64> {
    kernels::FeatureRows::new(phi).gram(phi.ncols())
}

/// Ridge regression `omega = (Phi^T Phi + ridge I)^-1 Phi^T R`: the authors' start for the
/// value weights.
pub fn ridge_regression(
    phi: &DMatrix<f64>,
    rewards: &[f64],
    ridge: f64,
) -> Result<DVector<f64>, MathError> {
    let mut gram = phi.tr_mul(phi);
    for j in 0..gram.nrows() {
        gram[(j, j)] += ridge;
    }
    let rhs = phi.tr_mul(&DVector::from_column_slice(rewards));
    gram.cholesky()
        .map(|c| c.solve(&rhs))
        .ok_or_else(|| MathError::NotPositiveDefinite("ridge regression Gram matrix".into()))
}

/// A start for a temperature: the optimum of the Gaussian approximation of the KL
/// constraint, `KL ≈ Var(delta) / (2 eta^2) = epsilon`, i.e. `eta = std(delta) / sqrt(2 epsilon)`.
fn temperature_start(delta: &[f64], epsilon: f64) -> f64 {
    let n = delta.len() as f64;
    let mean = delta.iter().sum::<f64>() / n;
    let var = delta.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n;
    (var.sqrt() / (2.0 * epsilon).sqrt()).max(1e-6)
}

fn check_inputs(rewards: &[f64], phi: &DMatrix<f64>, epsilon: f64) -> Result<(), MathError> {
    if rewards.is_empty() {
        return Err(MathError::InvalidData("no samples for the dual".into()));
    }
    if phi.nrows() != rewards.len() {
        return Err(MathError::Shape(format!(
            "{} feature rows for {} rewards",
            phi.nrows(),
            rewards.len()
        )));
    }
    if let Some((i, r)) = rewards.iter().enumerate().find(|(_, r)| !r.is_finite()) {
        return Err(MathError::InvalidData(format!("reward {i} is {r}")));
    }
    if !(epsilon > 0.0 && epsilon.is_finite()) {
        return Err(MathError::InvalidData(format!(
            "epsilon {epsilon} must be positive"
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::fd_check::finite_difference_check;
    use super::*;

    use crate::seed::{Stream, stream};
    use approx::assert_relative_eq;
    use rand::Rng;

    fn problem(n: usize, f: usize, seed: u64) -> (Vec<f64>, DMatrix<f64>, Vec<f64>) {
        let mut rng = stream(seed, Stream::Episode, 0, 0);
        let phi = DMatrix::from_fn(n, f, |_, j| if j == 0 { 1.0 } else { rng.random::<f64>() });
        let rewards: Vec<f64> = (0..n)
            .map(|i| 10.0 * rng.random::<f64>() + 5.0 * phi[(i, 1)])
            .collect();
        let ratio: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..1.0)).collect();
        (rewards, phi, ratio)
    }

    #[test]
    fn creps_dual_matches_a_hand_computed_case() {
        // N = 2, one constant feature, R = (0, 2), eta = 1, omega = 1, phi_bar = 1, eps = 0.5:
        // G = 0.5 + 1 + log((e^-1 + e^1) / 2) = 1.5 + log(cosh 1)
        let rewards = [0.0, 2.0];
        let phi = DMatrix::from_element(2, 1, 1.0);
        let d =
            CrepsDual::new(&rewards, &phi, DVector::from_element(1, 1.0), 0.5, 0.0).expect("dual");
        let e = d.evaluate(&DVector::from_vec(vec![1.0, 1.0]), false);
        assert_relative_eq!(e.value, 1.5 + 1f64.cosh().ln(), epsilon = 1e-14);
        // dG/domega = phi_bar - sum p_i phi_i = 1 - 1 = 0; dG/deta = eps + log cosh 1 - tanh 1
        assert_relative_eq!(e.grad[1], 0.0, epsilon = 1e-14);
        assert_relative_eq!(
            e.grad[0],
            0.5 + 1f64.cosh().ln() - 1f64.tanh(),
            epsilon = 1e-14
        );
    }

    #[test]
    fn creps_gradient_and_hessian_match_finite_differences() {
        let (r, phi, _) = problem(50, 4, 1);
        let phi_bar = phi.row_mean().transpose();
        let d = CrepsDual::new(&r, &phi, phi_bar, 0.4, 1e-5).expect("dual");
        finite_difference_check(
            |x, h| d.evaluate(x, h),
            DVector::from_vec(vec![2.0, 1.0, -0.5, 3.0, 0.2]),
        );
    }

    #[test]
    fn sprl_gradient_and_hessian_match_finite_differences() {
        let (r, phi, ratio) = problem(50, 4, 2);
        for alpha in [0.0, 0.7] {
            let d = SprlDual::new(&r, &phi, &ratio, alpha, 0.4, 1e-5).expect("dual");
            finite_difference_check(
                |x, h| d.evaluate(x, h),
                DVector::from_vec(vec![2.0, 1.5, 1.0, -0.5, 3.0, 0.2]),
            );
        }
    }

    #[test]
    fn the_scaled_sprl_dual_has_the_value_gradient_and_gauss_newton_hessian_of_the_chain_rule() {
        let (r, phi, ratio) = problem(50, 4, 2);
        for alpha in [1e-3, 0.7, 50.0] {
            let d = SprlDual::new(&r, &phi, &ratio, alpha, 0.4, 1e-5).expect("dual");
            let y = DVector::from_vec(vec![2.0, 1.5, 1.0, -0.5, 3.0, 0.2]);
            // The exact Hessian in y adds g_w to the (nu, eta_mu) entries of J^T H J.
            let exact = |y: &DVector<f64>, h: bool| {
                let mut e = d.evaluate_scaled(y, h);
                let g_w = d.natural_gradient(y, &e.grad).rows(2, 4).into_owned();
                if let Some(hh) = e.hess.as_mut() {
                    for a in 0..4 {
                        hh[(2 + a, 1)] += g_w[a];
                        hh[(1, 2 + a)] += g_w[a];
                    }
                }
                e
            };
            finite_difference_check(exact, y.clone());
            // the same dual at omega = t nu, and its natural gradient is the plain one
            let t = alpha + y[1];
            let mut x = y.clone();
            x.rows_mut(2, 4).copy_from(&(y.rows(2, 4) * t));
            let (plain, scaled) = (d.evaluate(&x, false), d.evaluate_scaled(&y, false));
            assert_eq!(plain.value, scaled.value);
            let natural = d.natural_gradient(&y, &scaled.grad);
            for i in 0..6 {
                assert_relative_eq!(natural[i], plain.grad[i], epsilon = 1e-12);
            }
        }
    }

    #[test]
    fn a_solution_over_its_kl_bound_is_an_error_with_its_numbers() {
        // point mass on one of 4 samples: KL = log 4 > 0.5
        let err = check_bound(&[1.0, 0.0, 0.0, 0.0], 0.5, "context", 2.0, 7).unwrap_err();
        let MathError::BoundViolated {
            term, kl, epsilon, ..
        } = &err
        else {
            panic!("{err}");
        };
        assert_eq!((*term, *epsilon), ("context", 0.5));
        assert_relative_eq!(*kl, 4f64.ln(), epsilon = 1e-15);
        assert!(err.to_string().contains("context weights have KL"), "{err}");
        // on the bound within the tolerance passes, beyond it fails
        let w = [0.7, 0.1, 0.1, 0.1];
        let kl = weights_kl(&w);
        assert!(check_bound(&w, kl / (1.0 + 0.5 * BOUND_TOLERANCE), "policy", 1.0, 1).is_ok());
        assert!(check_bound(&w, kl / (1.0 + 2.0 * BOUND_TOLERANCE), "policy", 1.0, 1).is_err());
    }

    #[test]
    fn creps_optimum_puts_the_weights_kl_on_the_bound() {
        let (r, phi, _) = problem(200, 3, 3);
        let phi_bar = phi.row_mean().transpose();
        for eps in [0.1, 0.4, 1.0] {
            let d = CrepsDual::new(&r, &phi, phi_bar.clone(), eps, 1e-5).expect("dual");
            let sol = d.solve().expect("solves");
            let w = d.weights(&sol);
            assert_relative_eq!(w.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
            // stationarity in eta: KL(p || q) = epsilon exactly at an interior optimum
            assert_relative_eq!(weights_kl(&w), eps, epsilon = 1e-7);
            // stationarity in omega: reweighted features match the target's mean features
            let reweighted = phi.tr_mul(&DVector::from_column_slice(&w));
            for j in 0..3 {
                assert_relative_eq!(
                    reweighted[j],
                    phi_bar[j] + 2e-5 * sol.omega[j],
                    epsilon = 1e-7
                );
            }
        }
    }

    #[test]
    fn a_warm_start_from_other_samples_still_solves_both_bounds() {
        // The previous iteration's solution on other samples, at a small alpha: the context
        // weights start collapsed onto few samples, where Newton stalls and L-BFGS takes over.
        let (r0, phi0, ratio0) = problem(300, 4, 45);
        let (r, phi, ratio) = problem(300, 4, 1045);
        let mut lbfgs = 0;
        for alpha in [1e-6, 1e-3, 0.5] {
            let d0 = SprlDual::new(&r0, &phi0, &ratio0, alpha, 0.4, 1e-5).expect("dual");
            let warm = d0.solve().expect("solves");
            let d = SprlDual::new(&r, &phi, &ratio, alpha, 0.4, 1e-5).expect("dual");
            let sol = d
                .solve_from(Some(&warm))
                .expect("solves from the warm start");
            lbfgs += sol.lbfgs_iterations;
            // within the bound check's tolerance
            for w in [&sol.policy_weights, &sol.context_weights] {
                assert_relative_eq!(w.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
                assert!(
                    weights_kl(w) <= 0.4 * (1.0 + BOUND_TOLERANCE),
                    "KL {}",
                    weights_kl(w)
                );
            }
            let a = phi.tr_mul(&DVector::from_column_slice(&sol.policy_weights));
            let b = phi.tr_mul(&DVector::from_column_slice(&sol.context_weights));
            for j in 0..4 {
                assert_relative_eq!(a[j] - b[j], 2e-5 * sol.omega[j], epsilon = 1e-6);
            }
        }
        // In omega's coordinates Newton stalled at alpha = 1e-6 from this start and L-BFGS
        // took over; with the value weights scaled by the context temperature
        // (`evaluate_scaled`) Newton converges alone.
        assert_eq!(lbfgs, 0, "L-BFGS was needed");
    }

    #[test]
    fn sprl_optimum_satisfies_both_bounds() {
        let (r, phi, ratio) = problem(300, 3, 4);
        for alpha in [0.0, 1e-6, 0.5, 10.0] {
            let d = SprlDual::new(&r, &phi, &ratio, alpha, 0.4, 1e-5).expect("dual");
            let sol = d.solve().expect("solves");
            let (wp, wm) = (sol.policy_weights.clone(), sol.context_weights.clone());
            assert_relative_eq!(wp.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
            assert_relative_eq!(wm.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
            // within the bound check's tolerance, and on the bound where the temperature
            // is inside (|epsilon - KL| <= 1e-9 at convergence)
            for (w, eta) in [(&wp, Some(sol.eta_p)), (&wm, sol.eta_mu)] {
                let kl = weights_kl(w);
                assert!(kl <= 0.4 * (1.0 + BOUND_TOLERANCE), "KL {kl}");
                if eta.is_some_and(|e| e > 10.0 * ETA_MIN) {
                    assert_relative_eq!(kl, 0.4, epsilon = 1e-8);
                }
            }
            // the two weightings agree on the features (stationarity in omega)
            let a = phi.tr_mul(&DVector::from_column_slice(&wp));
            let b = phi.tr_mul(&DVector::from_column_slice(&wm));
            for j in 0..3 {
                assert_relative_eq!(a[j] - b[j], 2e-5 * sol.omega[j], epsilon = 1e-8);
            }
        }
    }

    #[test]
    fn nan_reward_is_rejected_with_its_index() {
        let phi = DMatrix::from_element(2, 1, 1.0);
        let err = CrepsDual::new(
            &[1.0, f64::NAN],
            &phi,
            DVector::from_element(1, 1.0),
            0.4,
            0.0,
        )
        .unwrap_err();
        assert!(err.to_string().contains("reward 1 is NaN"), "{err}");
    }
}

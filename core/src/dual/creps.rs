//! The C-REPS dual (thesis 4.1).

use nalgebra::{DMatrix, DVector};

use super::kernels::{FeatureRows, mat_vec, tr_dot};
use super::last_point::{Kept, LastPoint};
use super::minimize::{from_log_temperatures, in_log_temperatures, minimize_dual};
use super::term::{Term, lse_term, terms_hessian};
use super::{DualSolution, ETA_MIN, check_bound, check_inputs, ridge_regression};
use crate::error::MathError;
use crate::lse::softmax;
use crate::optim::Evaluation;

/// The sample-based C-REPS dual (thesis 4.1)
/// `G(eta, omega) = eta epsilon + omega^T phi_bar + eta log((1/N) sum exp((R_i - omega^T phi_i)/eta)) + lambda |omega|^2`,
/// with `phi_bar` the mean feature vector under the target context distribution `mu` and a
/// small L2 regulariser `lambda` on the value weights (the authors' 1e-5).
#[derive(Debug, Clone)]
pub struct CrepsDual<'a> {
    rewards: &'a [f64],
    phi: &'a DMatrix<f64>,
    /// `phi` row by row, for the Hessians.
    phi_rows: FeatureRows,
    phi_bar: DVector<f64>,
    epsilon: f64,
    regularizer: f64,
    /// The last evaluation without Hessian, for the Hessian there.
    last: LastPoint<Term>,
}

impl<'a> CrepsDual<'a> {
    /// The dual for samples `(R_i, phi(c_i))`, KL bound `epsilon`, mean target features
    /// `phi_bar` and regulariser `lambda`.
    pub fn new(
        rewards: &'a [f64],
        phi: &'a DMatrix<f64>,
        phi_bar: DVector<f64>,
        epsilon: f64,
        regularizer: f64,
    ) -> Result<Self, MathError> {
        check_inputs(rewards, phi, epsilon)?;
        if phi_bar.len() != phi.ncols() {
            return Err(MathError::Shape(
                "mean features have the wrong length".into(),
            ));
        }
        Ok(Self {
            rewards,
            phi,
            phi_rows: FeatureRows::new(phi),
            phi_bar,
            epsilon,
            regularizer,
            last: LastPoint::default(),
        })
    }

    /// `G`, its gradient and (optionally) Hessian at `x = [eta, omega...]`. The Hessian at
    /// the point evaluated last without it is made from that evaluation's term
    /// (`dual::last_point`).
    pub fn evaluate(&self, x: &DVector<f64>, hess: bool) -> Evaluation {
        self.last.evaluation(
            x,
            hess,
            || {
                let eta = x[0];
                let w = x.rows(1, x.len() - 1);
                let values = mat_vec(self.phi, w.as_slice());
                let t = lse_term(self.rewards, -1.0, &values, eta);
                let value = eta * self.epsilon
                    + w.dot(&self.phi_bar)
                    + t.value
                    + self.regularizer * w.dot(&w);
                let mut grad = DVector::zeros(x.len());
                grad[0] = self.epsilon + t.d_t;
                let d_w = -tr_dot(self.phi, &t.weights);
                grad.rows_mut(1, w.len())
                    .copy_from(&(&self.phi_bar + d_w + w * (2.0 * self.regularizer)));
                Kept {
                    terms: t,
                    value,
                    grad,
                }
            },
            |t| {
                let mut h = terms_hessian(&[t], self.phi, &self.phi_rows);
                for j in 1..x.len() {
                    h[(j, j)] += 2.0 * self.regularizer;
                }
                h
            },
        )
    }

    /// Minimises the dual from the authors' start (`eta = 1000`, `omega` by ridge
    /// regression with ridge 0.1).
    pub fn solve(&self) -> Result<DualSolution, MathError> {
        self.solve_from(None)
    }

    /// Minimises the dual over `(eta, omega)`, `eta >= ETA_MIN` (Newton, with L-BFGS where
    /// Newton stalls: `minimize_dual`), from a previous solution when given (the previous
    /// iteration's: the buffer changes by one batch per iteration, so it is close), else
    /// from the authors' start.
    pub fn solve_from(&self, warm: Option<&DualSolution>) -> Result<DualSolution, MathError> {
        let f = self.phi.ncols();
        let mut x0 = DVector::zeros(f + 1);
        let warm = warm.filter(|w| w.omega.len() == f);
        match warm {
            Some(w) => {
                x0[0] = w.eta_p.max(ETA_MIN).ln();
                x0.rows_mut(1, f).copy_from(&w.omega);
            }
            None => {
                x0[0] = 1000f64.ln();
                x0.rows_mut(1, f)
                    .copy_from(&ridge_regression(self.phi, self.rewards, 0.1)?);
            }
        }
        let m = minimize_dual(
            |y, h| {
                let mut x = y.clone();
                x[0] = y[0].exp();
                in_log_temperatures(self.evaluate(&x, h), &[x[0]])
            },
            |y, g| from_log_temperatures(y, g, 1),
            x0,
            1,
            warm.is_some(),
        )?;
        let mut sol = DualSolution {
            eta_p: m.x[0].exp(),
            eta_mu: None,
            omega: m.x.rows(1, f).into_owned(),
            value: m.value,
            iterations: m.iterations,
            evaluations: m.evaluations,
            lbfgs_iterations: m.lbfgs_iterations,
            policy_weights: Vec::new(),
            context_weights: Vec::new(),
            context_potential: None,
        };
        sol.policy_weights = self.weights(&sol);
        check_bound(
            &sol.policy_weights,
            self.epsilon,
            "policy",
            sol.eta_p,
            sol.iterations,
        )?;
        Ok(sol)
    }

    /// Normalised policy weights `w_i ∝ exp((R_i - V(c_i)) / eta)` (thesis 4.1, `D_pi`).
    pub fn weights(&self, sol: &DualSolution) -> Vec<f64> {
        let v = mat_vec(self.phi, sol.omega.as_slice());
        let z: Vec<f64> = self
            .rewards
            .iter()
            .zip(v.iter())
            .map(|(r, vi)| (r - vi) / sol.eta_p)
            .collect();
        softmax(&z)
    }
}

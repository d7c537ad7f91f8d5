//! The stable SPRL dual (thesis (4.15)).

use std::cell::OnceCell;

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

use super::context_search::{Axis, ContextSearch};
use super::kernels::{FeatureRows, mat_vec, tr_dot, tr_dot_slice};
use super::last_point::{Kept, LastPoint};
use super::minimize::{DualMinimum, dual_failed};
use super::term::{Term, lse_term, terms_hessian};
use super::{
    DualSolution, ETA_MIN, check_bound, check_inputs, ridge_regression, temperature_start,
};
use crate::error::MathError;
use crate::lse::{log_mean_exp, softmax};
use crate::optim::{self, Evaluation, NewtonOptions};

/// The ridge of the warm start's regressions ([`SprlDual::fit`]): against Gram matrices
/// of order 100 to 1000 on the diagonal, it keeps directions the buffer hardly spans out of
/// the fits.
const START_RIDGE: f64 = 1e-3;

/// The sample-based stable SPRL dual (4.15)
/// `G(eta_p, eta_mu, omega) = eta_p epsilon + eta_p log((1/N) sum exp((R_i - omega^T phi_i)/eta_p))
///  + eta_mu epsilon + (alpha + eta_mu) log((1/N) sum exp((alpha (log mu(c_i) - log mu~_i(c_i)) + omega^T phi_i)/(alpha + eta_mu)))
///  + lambda |omega|^2`.
#[derive(Debug, Clone)]
pub struct SprlDual<'a> {
    rewards: &'a [f64],
    phi: &'a DMatrix<f64>,
    /// `phi` row by row, for the Hessians.
    phi_rows: FeatureRows,
    /// `alpha (log mu(c_i) - log mu~_i(c_i))`.
    context_terms: Vec<f64>,
    alpha: f64,
    epsilon: f64,
    regularizer: f64,
    /// The last evaluation without Hessian (policy and context term), for the Hessian there.
    last: LastPoint<[Term; 2]>,
    /// `Phi^T Phi`, for the regressions of the warm start, made when first needed.
    gram: OnceCell<DMatrix<f64>>,
    /// The Cholesky factor of `Phi^T Phi + START_RIDGE I`, made when first needed.
    gram_factor: OnceCell<Option<Cholesky<f64, Dyn>>>,
}

impl<'a> SprlDual<'a> {
    /// The dual for samples `(R_i, phi(c_i))`, the log density ratios
    /// `log mu(c_i) - log mu~_i(c_i)` of target and current context distribution, penalty
    /// `alpha >= 0`, KL bound `epsilon` and regulariser `lambda`.
    pub fn new(
        rewards: &'a [f64],
        phi: &'a DMatrix<f64>,
        log_ratio: &[f64],
        alpha: f64,
        epsilon: f64,
        regularizer: f64,
    ) -> Result<Self, MathError> {
        check_inputs(rewards, phi, epsilon)?;
        if log_ratio.len() != rewards.len() {
            return Err(MathError::Shape("one log density ratio per sample".into()));
        }
        if !(alpha >= 0.0 && alpha.is_finite()) {
            return Err(MathError::InvalidData(format!(
                "alpha {alpha} must be >= 0"
            )));
        }
        if let Some((i, r)) = log_ratio.iter().enumerate().find(|(_, r)| !r.is_finite()) {
            return Err(MathError::InvalidData(format!(
                "log density ratio {i} is {r}"
            )));
        }
        Ok(Self {
            rewards,
            phi,
            phi_rows: FeatureRows::new(phi),
            context_terms: log_ratio.iter().map(|r| alpha * r).collect(),
            alpha,
            epsilon,
            regularizer,
            last: LastPoint::default(),
            gram: OnceCell::new(),
            gram_factor: OnceCell::new(),
        })
    }

    /// The dual with `Phi^T Phi` given (the sum of the buffer's batches' [`super::gram`]),
    /// for the regressions of the warm start instead of one more pass over the samples.
    /// A Gram matrix of the wrong size is ignored (made from `Phi` when needed).
    pub fn with_gram(self, gram: DMatrix<f64>) -> Self {
        let f = self.phi.ncols();
        if gram.shape() == (f, f) {
            let _ = self.gram.set(gram);
        }
        self
    }

    /// `G`, gradient and optionally Hessian at `x = [eta_p, eta_mu, omega...]`. The
    /// Hessian at the point evaluated last without it is made from that evaluation's terms
    /// (`dual::last_point`).
    pub fn evaluate(&self, x: &DVector<f64>, hess: bool) -> Evaluation {
        self.last.evaluation(
            x,
            hess,
            || self.evaluate_terms(x),
            |terms| {
                let mut h = terms_hessian(&[&terms[0], &terms[1]], self.phi, &self.phi_rows);
                for j in 2..x.len() {
                    h[(j, j)] += 2.0 * self.regularizer;
                }
                h
            },
        )
    }

    /// `G` and its gradient at `x`, with the terms they came from.
    fn evaluate_terms(&self, x: &DVector<f64>) -> Kept<[Term; 2]> {
        let (eta_p, eta_mu) = (x[0], x[1]);
        let f = x.len() - 2;
        let w = x.rows(2, f);
        let values = mat_vec(self.phi, w.as_slice());
        let policy = lse_term(self.rewards, -1.0, &values, eta_p);
        let context = lse_term(&self.context_terms, 1.0, &values, self.alpha + eta_mu);
        let value = (eta_p + eta_mu) * self.epsilon
            + policy.value
            + context.value
            + self.regularizer * w.dot(&w);
        let mut grad = DVector::zeros(x.len());
        grad[0] = self.epsilon + policy.d_t;
        grad[1] = self.epsilon + context.d_t;
        // d/domega: -Phi^T p + Phi^T q, as one product.
        let d_w = tr_dot(self.phi, &(&context.weights - &policy.weights));
        grad.rows_mut(2, f)
            .copy_from(&(d_w + w * (2.0 * self.regularizer)));
        Kept {
            terms: [policy, context],
            value,
            grad,
        }
    }

    /// `alpha (log mu(c_i) - log mu~_i(c_i))`, the context term's offsets.
    pub(super) fn context_terms(&self) -> &[f64] {
        &self.context_terms
    }

    /// The value features.
    pub(super) fn phi(&self) -> &DMatrix<f64> {
        self.phi
    }

    /// The KL bound.
    pub(super) fn epsilon(&self) -> f64 {
        self.epsilon
    }

    /// The penalty alpha.
    pub(super) fn alpha(&self) -> f64 {
        self.alpha
    }

    /// The context temperature `t = alpha + eta_mu` of (4.15).
    pub(super) fn context_temperature(&self, eta_mu: f64) -> f64 {
        self.alpha + eta_mu
    }

    /// `G` of (4.15) in the solver's coordinates `y = (eta_p, eta_mu, nu)` with the value
    /// weights scaled by the context temperature, `omega = t nu`, `t = alpha + eta_mu`; its
    /// gradient and (optionally) Hessian.
    ///
    /// Why: in `omega` the context term's exponents are `(beta_i + omega^T phi_i) / t`. As
    /// `t` falls to `1e-10` (small alpha, `eta_mu` on its bound) the variation of `V` across
    /// the samples must shrink with `t` while `V` itself stays of the rewards' size, so
    /// `V_i / t` reaches `1e12` and loses all its digits, and the Newton and L-BFGS steps of
    /// cold starts stall or crawl. In `nu` the exponents are `beta_i / t + nu^T phi_i`, of
    /// order one at every `t`, and `V = t nu^T phi` keeps its variation where it belongs.
    ///
    /// With `g`, `H` the gradient and Hessian of [`SprlDual::evaluate`] at
    /// `x = (eta_p, eta_mu, t nu)` and the Jacobian `J` of the map, `d omega / d eta_mu =
    /// nu`, `d omega / d nu = t I` (chain rule):
    /// - `dG/d eta_p = g_p`, `dG/d eta_mu = g_mu + nu^T g_w`, `dG/d nu = t g_w`;
    /// - the Hessian returned is `J^T H J`: `H_nn = t^2 H_ww`, `H_n,mu = t (H_w,mu + H_ww
    ///   nu)`, `H_n,p = t H_w,p`, `H_mu,mu = H_mu,mu + 2 nu^T H_w,mu + nu^T H_ww nu`,
    ///   `H_mu,p = H_mu,p + nu^T H_w,p`, `H_pp = H_pp`.
    ///
    /// The exact Hessian in `y` adds `g_w` to `H_n,mu` (the map's one second derivative,
    /// `d^2 omega_a / d eta_mu d nu_a = 1`). Away from the optimum that term makes it
    /// indefinite (the dual is convex in `x`, not in `y`), and at `t = 1e-10` against
    /// `H_nn` of order `t` it dominates; `J^T H J` is positive semi-definite, and since the
    /// term vanishes with `g_w` at the optimum, Newton keeps its quadratic convergence.
    pub fn evaluate_scaled(&self, y: &DVector<f64>, hess: bool) -> Evaluation {
        let f = y.len() - 2;
        let t = self.context_temperature(y[1]);
        let nu = y.rows(2, f);
        let mut x = y.clone();
        x.rows_mut(2, f).copy_from(&(nu * t));
        let e = self.evaluate(&x, hess);
        let g_w = e.grad.rows(2, f);
        let mut grad = e.grad.clone();
        grad[1] += nu.dot(&g_w);
        grad.rows_mut(2, f).copy_from(&(g_w * t));
        let hess = e.hess.map(|h| {
            let h_ww = h.view((2, 2), (f, f));
            let h_wmu = h.view((2, 1), (f, 1));
            let h_wp = h.view((2, 0), (f, 1));
            let h_ww_nu = h_ww * nu;
            let mut out = h.clone();
            out.view_mut((2, 2), (f, f)).copy_from(&(h_ww * (t * t)));
            let n_mu = (h_wmu + &h_ww_nu) * t;
            let n_p = h_wp * t;
            for a in 0..f {
                out[(2 + a, 1)] = n_mu[a];
                out[(1, 2 + a)] = n_mu[a];
                out[(2 + a, 0)] = n_p[a];
                out[(0, 2 + a)] = n_p[a];
            }
            out[(1, 1)] = h[(1, 1)] + 2.0 * nu.dot(&h_wmu.column(0)) + nu.dot(&h_ww_nu);
            let mu_p = h[(1, 0)] + nu.dot(&h_wp.column(0));
            out[(1, 0)] = mu_p;
            out[(0, 1)] = mu_p;
            out
        });
        Evaluation {
            value: e.value,
            grad,
            hess,
        }
    }

    /// The gradient of [`SprlDual::evaluate`] at the point `y` of
    /// [`SprlDual::evaluate_scaled`], from the gradient `grad` there (inverting its chain
    /// rule): `g_w = (dG/d nu) / t`, `g_mu = dG/d eta_mu - nu^T g_w`.
    pub(super) fn natural_gradient(&self, y: &DVector<f64>, grad: &DVector<f64>) -> DVector<f64> {
        let f = y.len() - 2;
        let t = self.context_temperature(y[1]);
        let g_w = grad.rows(2, f) / t;
        let mut g = grad.clone();
        g[1] -= y.rows(2, f).dot(&g_w);
        g.rows_mut(2, f).copy_from(&g_w);
        g
    }

    /// Minimises the dual.
    ///
    /// For `alpha > 0`: Newton with L-BFGS behind it over `(eta_p, eta_mu, omega)`
    /// (`minimize_dual`), from the authors' start (see [`SprlDual::solve_from`]).
    ///
    /// For `alpha = 0` the minimum of (4.15) lies on the boundary `eta_mu -> 0`, where the
    /// dual is not smooth: writing `V = b + t y` with `t = eta_mu` and `y = Phi nu`, the bias
    /// `b` cancels and `G = G_REPS(eta_p) + t (epsilon + log mean exp(y) - E_p[y]) + O(t^2)`,
    /// whose bracket is `epsilon - KL(q || uniform) >= 0` at its minimiser (the policy weights
    /// `p` are feasible for the KL ball). So `V` is constant at the optimum, the policy
    /// weights are those of REPS on the joint (`w^pi ∝ exp(R / eta_p)`), and the context
    /// weights are the limit `q = softmax(Phi nu*)` with `nu*` the minimiser of
    /// `log mean exp(Phi nu) - p^T Phi nu`: the maximum-entropy reweighting of the contexts
    /// whose feature means match the policy weights' (the stationarity condition in
    /// `omega` of (4.15)). This limit is what any minimiser of (4.15) approaches as it
    /// converges; it is computed directly here.
    pub fn solve(&self) -> Result<DualSolution, MathError> {
        self.solve_from(None)
    }

    /// [`SprlDual::solve`], for `alpha > 0` started from a previous solution when given
    /// (the previous iteration's: the buffer changes by one batch per iteration, so it is
    /// close; see the private `SprlDual::start`), else from the authors' start.
    pub fn solve_from(&self, warm: Option<&DualSolution>) -> Result<DualSolution, MathError> {
        if self.alpha == 0.0 {
            return self.solve_alpha_zero(warm);
        }
        let f = self.phi.ncols();
        let warm = warm.filter(|w| w.omega.len() == f);
        let x0 = self.start(warm)?;
        // Warm: Newton on the whole dual, which from the previous iteration's solution
        // converges in a handful of steps, first over ln (alpha + eta_mu), then over
        // ln eta_mu (`ContextSearch::joint`); where neither does, and from the authors'
        // start, the nested search over the context temperature.
        let search = ContextSearch::new(self, f);
        let mut spent = (0, 0);
        let mut joint = None;
        if warm.is_some() {
            for axis in [Axis::Temperature, Axis::EtaMu] {
                match search.joint(&x0, axis) {
                    Ok(m) => {
                        joint = Some(m);
                        break;
                    }
                    Err((steps, evaluations)) => {
                        spent.0 += steps;
                        spent.1 += evaluations;
                    }
                }
            }
        }
        let m = match joint {
            Some(m) => m,
            None => search.nested(&x0)?,
        };
        let m = DualMinimum {
            iterations: spent.0 + m.iterations,
            evaluations: spent.1 + m.evaluations,
            ..m
        };
        let (eta_p, eta_mu) = (m.x[0].exp(), m.x[1].exp());
        let t = self.context_temperature(eta_mu);
        let mut sol = DualSolution {
            eta_p,
            eta_mu: Some(eta_mu),
            omega: m.x.rows(2, f) * t,
            value: m.value,
            iterations: m.iterations,
            evaluations: m.evaluations,
            lbfgs_iterations: m.lbfgs_iterations,
            policy_weights: Vec::new(),
            context_weights: Vec::new(),
            context_potential: None,
        };
        let (wp, wm) = self.weights(&sol);
        sol.policy_weights = wp;
        sol.context_weights = wm;
        sol.context_potential = self.potential(&sol.omega, t);
        check_bound(
            &sol.policy_weights,
            self.epsilon,
            "policy",
            sol.eta_p,
            sol.iterations,
        )?;
        check_bound(
            &sol.context_weights,
            self.epsilon,
            "context",
            t,
            sol.iterations,
        )?;
        Ok(sol)
    }

    /// The start of [`SprlDual::solve_from`] in the solver's coordinates `(ln eta_p,
    /// ln eta_mu, nu)`: from `warm` when given, else the authors' start (both temperatures
    /// 1000, omega by ridge regression).
    ///
    /// From a warm solution the temperatures are its own (`eta_mu` on its bound after the
    /// `alpha = 0` limit), and of two candidates for the value weights the one with the
    /// lower dual value: `omega'` itself (after the limit its first-order value function
    /// `alpha nu*`), and the context potential carried over,
    /// `omega_0 = -a + t_0 nu'` with `Phi a ≈ beta` (this dual's context terms) and `nu'`
    /// the warm solution's potential ([`SprlDual::potential`]), whose context exponents
    /// `(beta_i + omega_0^T phi_i) / t_0 = (beta_i - a^T phi_i) / t_0 + nu'^T phi_i` are
    /// the warm solution's up to the part of `beta` the features cannot represent.
    ///
    /// Why the second: between two updates alpha and the context distribution change, so
    /// every `beta_i` moves, and new samples arrive where the previous buffer had few. At a
    /// small context temperature (small alpha, `eta_mu` on its bound) the previous
    /// `omega'` turns both into exponent errors of order `1 / t`: the context weights
    /// collapse onto a sample and Newton's model does not fit. Which start is closer is
    /// decided by the dual value, one evaluation each (the dual is convex).
    fn start(&self, warm: Option<&DualSolution>) -> Result<DVector<f64>, MathError> {
        let f = self.phi.ncols();
        let mut x0 = DVector::zeros(f + 2);
        let Some(w) = warm else {
            x0[0] = 1000f64.ln();
            x0[1] = 1000f64.ln();
            let t0 = self.context_temperature(1000.0);
            x0.rows_mut(2, f)
                .copy_from(&(ridge_regression(self.phi, self.rewards, 0.1)? / t0));
            return Ok(x0);
        };
        let limit = w.eta_mu == Some(0.0);
        x0[0] = w.eta_p.ln();
        x0[1] = if limit {
            ETA_MIN.ln()
        } else {
            w.eta_mu.unwrap_or(1000.0).max(ETA_MIN).ln()
        };
        let t0 = self.context_temperature(x0[1].exp());
        let potential = w.context_potential.as_ref().filter(|nu| nu.len() == f);
        let own = match potential {
            Some(nu) if limit => nu * self.alpha,
            _ => w.omega.clone(),
        };
        x0.rows_mut(2, f).copy_from(&(own / t0));
        let Some(nu) = potential else {
            return Ok(x0);
        };
        let Some(a) = self.fit(&self.context_terms) else {
            return Ok(x0);
        };
        let mut carried = x0.clone();
        carried.rows_mut(2, f).copy_from(&(nu - a / t0));
        let value = |y: &DVector<f64>| self.value(y[0].exp(), y[1].exp(), &(y.rows(2, f) * t0));
        Ok(if value(&carried) < value(&x0) {
            carried
        } else {
            x0
        })
    }

    /// The context potential of a solution with value weights `omega` at context
    /// temperature `t`: `nu'` with `Phi nu' ≈ z`, `z_i = (beta_i + omega^T phi_i) / t` the
    /// context exponents (ridge regression, ridge [`START_RIDGE`]). The ridge keeps
    /// `nu'` small along feature directions the buffer hardly spans, so that on the next
    /// buffer's new samples its exponents stay of the size they have here. `None` where
    /// the regression's Gram matrix is singular.
    fn potential(&self, omega: &DVector<f64>, t: f64) -> Option<DVector<f64>> {
        let v = mat_vec(self.phi, omega.as_slice());
        let z: Vec<f64> = self
            .context_terms
            .iter()
            .zip(v.iter())
            .map(|(b, v)| (b + v) / t)
            .collect();
        self.fit(&z)
    }

    /// The ridge regression `(Phi^T Phi + ridge I)^-1 Phi^T y` with ridge
    /// [`START_RIDGE`] ([`ridge_regression`] with the Gram matrix given or made once per
    /// dual by the Hessians' kernel, and its factor kept); `None` where the regularised Gram
    /// matrix is not positive definite.
    fn fit(&self, y: &[f64]) -> Option<DVector<f64>> {
        let f = self.phi.ncols();
        let factor = self.gram_factor.get_or_init(|| {
            let mut gram = self.gram.get_or_init(|| self.phi_rows.gram(f)).clone();
            for j in 0..f {
                gram[(j, j)] += START_RIDGE;
            }
            gram.cholesky()
        });
        factor.as_ref().map(|c| c.solve(&tr_dot_slice(self.phi, y)))
    }

    /// `G` of (4.15) alone (no gradient) at `(eta_p, eta_mu, omega)`.
    fn value(&self, eta_p: f64, eta_mu: f64, omega: &DVector<f64>) -> f64 {
        let t = self.context_temperature(eta_mu);
        let (zp, zm) = self.exponents(omega, eta_p, t);
        (eta_p + eta_mu) * self.epsilon
            + eta_p * log_mean_exp(&zp)
            + t * log_mean_exp(&zm)
            + self.regularizer * omega.dot(omega)
    }

    /// The `alpha = 0` limit of [`SprlDual::solve`], started from a previous limit's
    /// `eta_p` and context potential `nu*` when given (the buffer changes by one batch per
    /// iteration, so both are close), else from [`temperature_start`] and `nu = 0`.
    fn solve_alpha_zero(&self, warm: Option<&DualSolution>) -> Result<DualSolution, MathError> {
        let n = self.rewards.len();
        let f = self.phi.ncols();
        // REPS on the joint: min_eta eta eps + eta log mean exp(R / eta).
        let zero = DVector::zeros(n);
        let eps = self.epsilon;
        let reps = |x: &DVector<f64>, h: bool| {
            let t = lse_term(self.rewards, -1.0, &zero, x[0]);
            Evaluation {
                value: x[0] * eps + t.value,
                grad: DVector::from_element(1, eps + t.d_t),
                hess: h.then(|| DMatrix::from_element(1, 1, t.temperature_curvature())),
            }
        };
        let warm = warm
            .filter(|w| w.eta_mu == Some(0.0) && w.eta_p.is_finite() && w.eta_p >= ETA_MIN)
            .and_then(|w| w.context_potential.as_ref().map(|nu| (w.eta_p, nu)))
            .filter(|(_, nu)| nu.len() == f);
        let eta_start = warm.map_or_else(|| temperature_start(self.rewards, eps), |w| w.0);
        let x0 = DVector::from_element(1, eta_start);
        let r = optim::minimize(reps, x0, &[ETA_MIN], NewtonOptions::default())
            .map_err(|e| dual_failed(e, true))?;
        let eta_p = r.x[0];
        let z: Vec<f64> = self.rewards.iter().map(|v| v / eta_p).collect();
        let p = softmax(&z);
        // Maximum-entropy context weights matching the policy weights' feature means.
        let moments = self.phi.tr_mul(&DVector::from_column_slice(&p));
        let zeros = vec![0.0; n];
        let ridge = 1e-12;
        let last = LastPoint::default();
        let projection = |nu: &DVector<f64>, h: bool| {
            last.evaluation(
                nu,
                h,
                || {
                    let values = mat_vec(self.phi, nu.as_slice());
                    let t = lse_term(&zeros, 1.0, &values, 1.0);
                    Kept {
                        value: t.value - moments.dot(nu) + 0.5 * ridge * nu.dot(nu),
                        grad: tr_dot(self.phi, &t.weights) - &moments + nu * ridge,
                        terms: t,
                    }
                },
                |t| {
                    let mut hh = terms_hessian(&[t], self.phi, &self.phi_rows)
                        .view((1, 1), (f, f))
                        .into_owned();
                    for j in 0..f {
                        hh[(j, j)] += ridge;
                    }
                    hh
                },
            )
        };
        let q_fit = optim::minimize(
            projection,
            warm.map_or_else(|| DVector::zeros(f), |w| w.1.clone()),
            &vec![f64::NEG_INFINITY; f],
            NewtonOptions {
                grad_tolerance: 1e-9,
                chord: true,
                ..NewtonOptions::default()
            },
        )
        .map_err(|e| dual_failed(e, true))?;
        let q = softmax(mat_vec(self.phi, q_fit.x.as_slice()).as_slice());
        let iterations = r.iterations + q_fit.iterations;
        check_bound(&p, self.epsilon, "policy", eta_p, iterations)?;
        check_bound(&q, self.epsilon, "context", ETA_MIN, iterations)?;
        Ok(DualSolution {
            eta_p,
            eta_mu: Some(0.0),
            omega: DVector::zeros(f),
            value: r.value,
            iterations,
            evaluations: r.evaluations + q_fit.evaluations,
            lbfgs_iterations: 0,
            policy_weights: p,
            context_weights: q,
            context_potential: Some(q_fit.x),
        })
    }

    /// Normalised policy weights `w^pi_i ∝ exp(delta_i / eta_p)` and context weights
    /// `w^mu_i ∝ exp(beta(c_i) / (alpha + eta_mu))` (Algorithm 2 and (4.14)).
    pub fn weights(&self, sol: &DualSolution) -> (Vec<f64>, Vec<f64>) {
        let t = self.alpha + sol.eta_mu.unwrap_or(ETA_MIN);
        let (zp, zm) = self.exponents(&sol.omega, sol.eta_p, t);
        (softmax(&zp), softmax(&zm))
    }

    /// The exponents of the two log-sum-exp terms of (4.15) at value weights `omega`:
    /// `(R_i - V_i) / eta_p` and `(beta_i + V_i) / t` with `V = Phi omega`, `beta` the
    /// context terms and `t` the context temperature.
    fn exponents(&self, omega: &DVector<f64>, eta_p: f64, t: f64) -> (Vec<f64>, Vec<f64>) {
        let v = mat_vec(self.phi, omega.as_slice());
        let zp = self
            .rewards
            .iter()
            .zip(v.iter())
            .map(|(r, vi)| (r - vi) / eta_p)
            .collect();
        let zm = self
            .context_terms
            .iter()
            .zip(v.iter())
            .map(|(b, vi)| (b + vi) / t)
            .collect();
        (zp, zm)
    }
}

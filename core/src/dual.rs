//! The duals of episodic C-REPS (thesis 4.1) and of stable SPRL (thesis (4.15)), their
//! gradients and Hessians, their minimisation and the resulting sample weights.
//!
//! Both duals are sums of terms of the form
//! `T(t, omega) = t log( (1/N) sum_i exp((b_i + s omega^T phi_i) / t) )`
//! whose log-sum-exp is always shifted by its maximum (thesis 4.4). With
//! `z_i = (b_i + s omega^T phi_i) / t` and `p = softmax(z)`:
//! `dT/dt = LSE(z) - log N - sum p_i z_i`, `dT/domega = s sum p_i phi_i`, and the Hessian is
//! `(1/t) Cov_p(u)` with `u_i = (z_i, -s phi_i)`.

use nalgebra::{DMatrix, DVector};

use crate::error::MathError;
use crate::lse::softmax;
use crate::optim::{self, Evaluation, NewtonOptions};

/// Lower bound on the temperatures `eta`, `eta_p`, `eta_mu` (the authors' 1e-10).
pub const ETA_MIN: f64 = 1e-10;

/// One log-sum-exp term of a dual, evaluated.
struct Term {
    value: f64,
    d_t: f64,
    /// `dT/domega`, only computed with the Hessian (otherwise the caller combines the
    /// weights of several terms into one product with `Phi^T`).
    d_w: Option<DVector<f64>>,
    /// The softmax weights `p`.
    weights: DVector<f64>,
    hess: Option<DMatrix<f64>>,
}

/// `Phi^T v` for a column-major `N x F` matrix: one contiguous dot product per column, with
/// four partial sums so that the compiler can vectorise the reduction.
fn tr_dot(phi: &DMatrix<f64>, v: &DVector<f64>) -> DVector<f64> {
    let v = v.as_slice();
    DVector::from_iterator(
        phi.ncols(),
        phi.column_iter().map(|col| {
            let c = col.as_slice();
            let mut acc = [0.0f64; 4];
            let chunks = c.len() / 4 * 4;
            for (a, b) in c[..chunks].chunks_exact(4).zip(v[..chunks].chunks_exact(4)) {
                for k in 0..4 {
                    acc[k] += a[k] * b[k];
                }
            }
            let tail: f64 = c[chunks..]
                .iter()
                .zip(&v[chunks..])
                .map(|(a, b)| a * b)
                .sum();
            acc[0] + acc[1] + acc[2] + acc[3] + tail
        }),
    )
}

/// `T(t, omega)` of the module docs, with gradient and optionally Hessian (thesis 4.4 for
/// the shift by the maximum).
fn lse_term(
    b: &[f64],
    s: f64,
    values: &DVector<f64>,
    phi: &DMatrix<f64>,
    t: f64,
    hess: bool,
) -> Term {
    let n = b.len();
    let z: Vec<f64> = b
        .iter()
        .zip(values.iter())
        .map(|(bi, vi)| (bi + s * vi) / t)
        .collect();
    // One pass of exponentials, shifted by the maximum (thesis 4.4).
    let z_max = z.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut p: Vec<f64> = z.iter().map(|zi| (zi - z_max).exp()).collect();
    let sum_shifted: f64 = p.iter().sum();
    for v in &mut p {
        *v /= sum_shifted;
    }
    let lse = sum_shifted.ln() + z_max - (n as f64).ln();
    let z_bar: f64 = p.iter().zip(&z).map(|(pi, zi)| pi * zi).sum();
    let p_vec = DVector::from_vec(p);
    let p = p_vec.as_slice();
    let phi_bar = hess.then(|| tr_dot(phi, &p_vec));
    let hess = phi_bar.as_ref().map(|phi_bar| {
        // Rows with negligible weight contribute nothing measurable; skip them.
        let rows: Vec<usize> = (0..n).filter(|&i| p[i] > 1e-18).collect();
        let f = phi.ncols();
        let mut u = DMatrix::zeros(rows.len(), f + 1);
        for (r, &i) in rows.iter().enumerate() {
            let sp = p[i].sqrt();
            u[(r, 0)] = sp * (z[i] - z_bar);
            for j in 0..f {
                u[(r, j + 1)] = -s * sp * (phi[(i, j)] - phi_bar[j]);
            }
        }
        u.tr_mul(&u) / t
    });
    Term {
        value: t * lse,
        d_t: lse - z_bar,
        d_w: phi_bar.map(|b| b * s),
        weights: p_vec,
        hess,
    }
}

/// L-BFGS over `x = (ln eta_1, .., ln eta_k, omega)` with `eta >= ETA_MIN` (the
/// temperatures stay positive and are scaled by their size); `x0` holds the logs. Returns the
/// minimiser with the temperatures, not their logs, and the optimiser's record.
fn minimize_log_temperatures(
    evaluate: impl Fn(&DVector<f64>, bool) -> Evaluation,
    x0: DVector<f64>,
    k: usize,
) -> Result<(DVector<f64>, optim::NewtonResult), MathError> {
    let mut lower = vec![f64::NEG_INFINITY; x0.len()];
    for l in lower.iter_mut().take(k) {
        *l = ETA_MIN.ln();
    }
    let to_eta = |x: &DVector<f64>| {
        let mut e = x.clone();
        for i in 0..k {
            e[i] = x[i].exp();
        }
        e
    };
    let r = optim::lbfgs(
        |x| {
            let e = evaluate(&to_eta(x), false);
            let mut g = e.grad;
            // chain rule for eta = exp(rho)
            for i in 0..k {
                g[i] *= x[i].exp();
            }
            (e.value, g)
        },
        x0,
        &lower,
        100_000,
        1e-9,
    )
    .map_err(|e| dual_failed_log(e, k == 2))?;
    Ok((to_eta(&r.x), r))
}

/// [`dual_failed`] for a minimisation over log-temperatures: reports `eta`, not `ln eta`.
fn dual_failed_log(mut f: optim::NewtonFailure, sprl: bool) -> MathError {
    let k = if sprl { 2 } else { 1 };
    for i in 0..k.min(f.last.x.len()) {
        f.last.x[i] = f.last.x[i].exp();
    }
    dual_failed(f, sprl)
}

fn dual_failed(f: optim::NewtonFailure, sprl: bool) -> MathError {
    MathError::DualFailed {
        iterations: f.last.iterations,
        reason: f.reason,
        value: f.last.value,
        grad_norm: f.last.grad_norm,
        eta_p: f.last.x[0],
        eta_mu: (sprl && f.last.x.len() > 1).then(|| f.last.x[1]),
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
    /// Newton steps.
    pub iterations: usize,
    /// Dual evaluations.
    pub evaluations: usize,
    /// Normalised policy weights `w^pi` of the samples.
    pub policy_weights: Vec<f64>,
    /// Normalised context weights `w^mu` (SPRL; empty for C-REPS).
    pub context_weights: Vec<f64>,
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

/// The sample-based C-REPS dual (thesis 4.1)
/// `G(eta, omega) = eta epsilon + omega^T phi_bar + eta log((1/N) sum exp((R_i - omega^T phi_i)/eta)) + lambda |omega|^2`,
/// with `phi_bar` the mean feature vector under the target context distribution `mu` and a
/// small L2 regulariser `lambda` on the value weights (the authors' 1e-5).
#[derive(Debug, Clone)]
pub struct CrepsDual<'a> {
    rewards: &'a [f64],
    phi: &'a DMatrix<f64>,
    phi_bar: DVector<f64>,
    epsilon: f64,
    regularizer: f64,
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
            phi_bar,
            epsilon,
            regularizer,
        })
    }

    /// `G`, its gradient and (optionally) Hessian at `x = [eta, omega...]`.
    pub fn evaluate(&self, x: &DVector<f64>, hess: bool) -> Evaluation {
        let eta = x[0];
        let w = x.rows(1, x.len() - 1).into_owned();
        let values = self.phi * &w;
        let t = lse_term(self.rewards, -1.0, &values, self.phi, eta, hess);
        let value =
            eta * self.epsilon + w.dot(&self.phi_bar) + t.value + self.regularizer * w.dot(&w);
        let mut grad = DVector::zeros(x.len());
        grad[0] = self.epsilon + t.d_t;
        let d_w = t
            .d_w
            .clone()
            .unwrap_or_else(|| -tr_dot(self.phi, &t.weights));
        grad.rows_mut(1, w.len())
            .copy_from(&(&self.phi_bar + d_w + &w * (2.0 * self.regularizer)));
        let hess = t.hess.map(|mut h| {
            for j in 1..x.len() {
                h[(j, j)] += 2.0 * self.regularizer;
            }
            h
        });
        Evaluation { value, grad, hess }
    }

    /// Minimises the dual from the authors' start (`eta = 1000`, `omega` by ridge
    /// regression with ridge 0.1).
    pub fn solve(&self) -> Result<DualSolution, MathError> {
        self.solve_from(None)
    }

    /// Minimises the dual by L-BFGS over `(ln eta, omega)`, `eta >= ETA_MIN`, from a
    /// previous solution when given (the previous iteration's), else the authors' start.
    /// When the policy has converged the rewards are nearly equal and the optimum
    /// approaches the bound, where the dual is nearly piecewise linear; L-BFGS, as in the
    /// authors' code, copes with that where Newton stalls.
    pub fn solve_from(&self, warm: Option<&DualSolution>) -> Result<DualSolution, MathError> {
        let f = self.phi.ncols();
        let mut x0 = DVector::zeros(f + 1);
        match warm.filter(|w| w.omega.len() == f) {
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
        let (x, r) = minimize_log_temperatures(|x, h| self.evaluate(x, h), x0, 1)?;
        let mut sol = DualSolution {
            eta_p: x[0],
            eta_mu: None,
            omega: x.rows(1, f).into_owned(),
            value: r.value,
            iterations: r.iterations,
            evaluations: r.evaluations,
            policy_weights: Vec::new(),
            context_weights: Vec::new(),
        };
        sol.policy_weights = self.weights(&sol);
        Ok(sol)
    }

    /// Normalised policy weights `w_i ∝ exp((R_i - V(c_i)) / eta)` (thesis 4.1, `D_pi`).
    pub fn weights(&self, sol: &DualSolution) -> Vec<f64> {
        let v = self.phi * &sol.omega;
        let z: Vec<f64> = self
            .rewards
            .iter()
            .zip(v.iter())
            .map(|(r, vi)| (r - vi) / sol.eta_p)
            .collect();
        softmax(&z)
    }
}

/// The sample-based stable SPRL dual (4.15)
/// `G(eta_p, eta_mu, omega) = eta_p epsilon + eta_p log((1/N) sum exp((R_i - omega^T phi_i)/eta_p))
///  + eta_mu epsilon + (alpha + eta_mu) log((1/N) sum exp((alpha (log mu(c_i) - log mu~_i(c_i)) + omega^T phi_i)/(alpha + eta_mu)))
///  + lambda |omega|^2`.
#[derive(Debug, Clone)]
pub struct SprlDual<'a> {
    rewards: &'a [f64],
    phi: &'a DMatrix<f64>,
    /// `alpha (log mu(c_i) - log mu~_i(c_i))`.
    context_terms: Vec<f64>,
    alpha: f64,
    epsilon: f64,
    regularizer: f64,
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
            context_terms: log_ratio.iter().map(|r| alpha * r).collect(),
            alpha,
            epsilon,
            regularizer,
        })
    }

    /// `G`, gradient and optionally Hessian at `x = [eta_p, eta_mu, omega...]`.
    pub fn evaluate(&self, x: &DVector<f64>, hess: bool) -> Evaluation {
        let (eta_p, eta_mu) = (x[0], x[1]);
        let f = x.len() - 2;
        let w = x.rows(2, f).into_owned();
        let values = self.phi * &w;
        let tp = lse_term(self.rewards, -1.0, &values, self.phi, eta_p, hess);
        let tm = lse_term(
            &self.context_terms,
            1.0,
            &values,
            self.phi,
            self.alpha + eta_mu,
            hess,
        );
        let value =
            (eta_p + eta_mu) * self.epsilon + tp.value + tm.value + self.regularizer * w.dot(&w);
        let mut grad = DVector::zeros(x.len());
        grad[0] = self.epsilon + tp.d_t;
        grad[1] = self.epsilon + tm.d_t;
        // d/domega: -Phi^T p + Phi^T q, as one product when no Hessian is wanted.
        let d_w = match (&tp.d_w, &tm.d_w) {
            (Some(a), Some(b)) => a + b,
            _ => tr_dot(self.phi, &(&tm.weights - &tp.weights)),
        };
        grad.rows_mut(2, f)
            .copy_from(&(d_w + &w * (2.0 * self.regularizer)));
        let hess = match (tp.hess, tm.hess) {
            (Some(hp), Some(hm)) => {
                let mut h = DMatrix::zeros(x.len(), x.len());
                // policy term over (eta_p, omega), context term over (eta_mu, omega)
                h[(0, 0)] = hp[(0, 0)];
                h[(1, 1)] = hm[(0, 0)];
                for j in 0..f {
                    h[(0, j + 2)] = hp[(0, j + 1)];
                    h[(j + 2, 0)] = hp[(j + 1, 0)];
                    h[(1, j + 2)] = hm[(0, j + 1)];
                    h[(j + 2, 1)] = hm[(j + 1, 0)];
                    for k in 0..f {
                        h[(j + 2, k + 2)] = hp[(j + 1, k + 1)] + hm[(j + 1, k + 1)];
                    }
                    h[(j + 2, j + 2)] += 2.0 * self.regularizer;
                }
                Some(h)
            }
            _ => None,
        };
        Evaluation { value, grad, hess }
    }

    /// Minimises the dual.
    ///
    /// For `alpha > 0`: nested minimisation (see the comments in the code): an outer root
    /// search over `eta_mu`, an inner Newton over `(eta_p, omega)` started from a constant
    /// value function (the authors start L-BFGS-B from a ridge regression instead, which is
    /// far from the optimum when alpha is small).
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

    /// [`SprlDual::solve`], with L-BFGS (alpha > 0) started from a previous solution's
    /// `(eta_p, eta_mu, omega)` when given (the previous iteration's: the buffer changes by
    /// one batch per iteration, so it is close), else from the authors' start.
    pub fn solve_from(&self, warm: Option<&DualSolution>) -> Result<DualSolution, MathError> {
        if self.alpha == 0.0 {
            return self.solve_alpha_zero();
        }
        // L-BFGS over (ln eta_p, ln eta_mu, omega) from the authors' start (both etas 1000,
        // omega by ridge regression): far from the optimum the context term is nearly
        // piecewise linear on the scale of its temperature, where Newton's model is poor.
        let f = self.phi.ncols();
        let mut x0 = DVector::zeros(f + 2);
        match warm.filter(|w| w.omega.len() == f && w.eta_mu.is_some_and(|e| e > 0.0)) {
            Some(w) => {
                x0[0] = w.eta_p.ln();
                x0[1] = w.eta_mu.unwrap_or(1000.0).max(ETA_MIN).ln();
                x0.rows_mut(2, f).copy_from(&w.omega);
            }
            None => {
                x0[0] = 1000f64.ln();
                x0[1] = 1000f64.ln();
                x0.rows_mut(2, f)
                    .copy_from(&ridge_regression(self.phi, self.rewards, 0.1)?);
            }
        }
        let (x, r) = minimize_log_temperatures(|x, h| self.evaluate(x, h), x0, 2)?;
        let (iterations, evaluations) = (r.iterations, r.evaluations);
        let eta_mu = x[1];
        let y = {
            let mut y = DVector::zeros(f + 1);
            y[0] = x[0];
            y.rows_mut(1, f)
                .copy_from(&(x.rows(2, f) / (self.alpha + eta_mu)));
            y
        };
        let e = self.evaluate(&x, false);
        let t = self.alpha + eta_mu;
        let mut sol = DualSolution {
            eta_p: y[0],
            eta_mu: Some(eta_mu),
            omega: y.rows(1, f).into_owned() * t,
            value: e.value,
            iterations,
            evaluations,
            policy_weights: Vec::new(),
            context_weights: Vec::new(),
        };
        let (wp, wm) = self.weights(&sol);
        sol.policy_weights = wp;
        sol.context_weights = wm;
        Ok(sol)
    }

    /// The `alpha = 0` limit of [`SprlDual::solve`].
    fn solve_alpha_zero(&self) -> Result<DualSolution, MathError> {
        let n = self.rewards.len();
        let f = self.phi.ncols();
        // REPS on the joint: min_eta eta eps + eta log mean exp(R / eta).
        let ones = DMatrix::from_element(n, 1, 1.0);
        let zero = DVector::zeros(n);
        let eps = self.epsilon;
        let reps = |x: &DVector<f64>, h: bool| {
            let t = lse_term(self.rewards, -1.0, &zero, &ones, x[0], h);
            Evaluation {
                value: x[0] * eps + t.value,
                grad: DVector::from_element(1, eps + t.d_t),
                hess: t.hess.map(|m| DMatrix::from_element(1, 1, m[(0, 0)])),
            }
        };
        let x0 = DVector::from_element(1, temperature_start(self.rewards, eps));
        let r = optim::minimize(reps, x0, &[ETA_MIN], NewtonOptions::default())
            .map_err(|e| dual_failed(e, true))?;
        let eta_p = r.x[0];
        let z: Vec<f64> = self.rewards.iter().map(|v| v / eta_p).collect();
        let p = softmax(&z);
        // Maximum-entropy context weights matching the policy weights' feature means.
        let moments = self.phi.tr_mul(&DVector::from_column_slice(&p));
        let zeros = vec![0.0; n];
        let ridge = 1e-12;
        let projection = |nu: &DVector<f64>, h: bool| {
            let values = self.phi * nu;
            let t = lse_term(&zeros, 1.0, &values, self.phi, 1.0, h);
            Evaluation {
                value: t.value - moments.dot(nu) + 0.5 * ridge * nu.dot(nu),
                grad: tr_dot(self.phi, &t.weights) - &moments + nu * ridge,
                hess: t.hess.map(|m| {
                    let mut hh = m.view((1, 1), (f, f)).into_owned();
                    for j in 0..f {
                        hh[(j, j)] += ridge;
                    }
                    hh
                }),
            }
        };
        let q_fit = optim::minimize(
            projection,
            DVector::zeros(f),
            &vec![f64::NEG_INFINITY; f],
            NewtonOptions {
                grad_tolerance: 1e-9,
                ..NewtonOptions::default()
            },
        )
        .map_err(|e| dual_failed(e, true))?;
        let q = softmax((self.phi * &q_fit.x).as_slice());
        Ok(DualSolution {
            eta_p,
            eta_mu: Some(0.0),
            omega: DVector::zeros(f),
            value: r.value,
            iterations: r.iterations + q_fit.iterations,
            evaluations: r.evaluations + q_fit.evaluations,
            policy_weights: p,
            context_weights: q,
        })
    }

    /// Normalised policy weights `w^pi_i ∝ exp(delta_i / eta_p)` and context weights
    /// `w^mu_i ∝ exp(beta(c_i) / (alpha + eta_mu))` (Algorithm 2 and (4.14)).
    pub fn weights(&self, sol: &DualSolution) -> (Vec<f64>, Vec<f64>) {
        let v = self.phi * &sol.omega;
        let t = self.alpha + sol.eta_mu.unwrap_or(ETA_MIN);
        let zp: Vec<f64> = self
            .rewards
            .iter()
            .zip(v.iter())
            .map(|(r, vi)| (r - vi) / sol.eta_p)
            .collect();
        let zm: Vec<f64> = self
            .context_terms
            .iter()
            .zip(v.iter())
            .map(|(b, vi)| (b + vi) / t)
            .collect();
        (softmax(&zp), softmax(&zm))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lse::weights_kl;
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

    fn finite_difference_check(eval: impl Fn(&DVector<f64>, bool) -> Evaluation, x: DVector<f64>) {
        let e = eval(&x, true);
        let h = e.hess.expect("hessian");
        for i in 0..x.len() {
            let step = 1e-6 * x[i].abs().max(1.0);
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[i] += step;
            xm[i] -= step;
            let (ep, em) = (eval(&xp, false), eval(&xm, false));
            let fd = (ep.value - em.value) / (2.0 * step);
            assert_relative_eq!(e.grad[i], fd, epsilon = 1e-6, max_relative = 1e-5);
            let fd_grad = (&ep.grad - &em.grad) / (2.0 * step);
            for j in 0..x.len() {
                assert_relative_eq!(h[(j, i)], fd_grad[j], epsilon = 1e-5, max_relative = 1e-4);
            }
        }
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
    fn sprl_optimum_satisfies_both_bounds() {
        let (r, phi, ratio) = problem(300, 3, 4);
        for alpha in [0.0, 1e-6, 0.5, 10.0] {
            let d = SprlDual::new(&r, &phi, &ratio, alpha, 0.4, 1e-5).expect("dual");
            let sol = d.solve().expect("solves");
            let (wp, wm) = (sol.policy_weights.clone(), sol.context_weights.clone());
            assert_relative_eq!(wp.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
            assert_relative_eq!(wm.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
            // L-BFGS stops at a projected gradient below 1e-5 (alpha > 0)
            assert!(
                weights_kl(&wp) <= 0.4 + 1e-5,
                "policy KL {}",
                weights_kl(&wp)
            );
            assert!(
                weights_kl(&wm) <= 0.4 + 1e-5,
                "context KL {}",
                weights_kl(&wm)
            );
            // the two weightings agree on the features (stationarity in omega)
            let a = phi.tr_mul(&DVector::from_column_slice(&wp));
            let b = phi.tr_mul(&DVector::from_column_slice(&wm));
            for j in 0..3 {
                assert_relative_eq!(a[j] - b[j], 2e-5 * sol.omega[j], epsilon = 1e-5);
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

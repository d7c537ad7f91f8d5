//! The dual of SPRL with the Wasserstein penalty of appendix A.7 (derivation in
//! docs/extensions.md, section 2).
//!
//! The problem: maximise `E_p[r] - alpha E_gamma[d]` over the joint `p`, the next context
//! distribution `mu~` and a transport plan `gamma(c1, c2)` with the bounds of (4.11)
//! (`KL(p || q) <= epsilon`, `KL(mu~ || mu~_i) <= epsilon`), `KL(gamma || mu~_i mu) <=
//! epsilon_gamma`, the normalisations, `int p dtheta = mu~` (multiplier `V`) and the plan's
//! marginals `int gamma dc2 = mu~` (`Gamma~`) and `int gamma dc1 = mu` (`Gamma`). With
//! `V = omega^T phi`, `Gamma~ = omega~^T phi`, `Gamma = zeta^T phi` on the value features,
//! samples `(R_i, c_i)` of the buffer (`c1 ~ mu~_i`) and `c2_j ~ mu` (`j < K`), the dual
//! (A.7's, E2.4 of docs/extensions.md) is
//! `G = eta_p epsilon + eta_mu epsilon + eta_g epsilon_gamma
//!    + eta_p log mean_i exp((R_i - V_i) / eta_p)
//!    + eta_mu log mean_i exp((V_i + Gamma~_i) / eta_mu)
//!    + eta_g log mean_ij exp((-alpha d_ij - Gamma~_i - Gamma_j) / eta_g)
//!    + mean_j Gamma_j + lambda (|omega|^2 + |omega~|^2 + |zeta|^2)`,
//! with the weights `w^pi ∝ exp((R - V) / eta_p)`, `w^mu ∝ exp((V + Gamma~) / eta_mu)` and
//! the plan `gamma_ij ∝ exp((-alpha d_ij - Gamma~_i - Gamma_j) / eta_g)` (E2.2).
//!
//! The context bound is never active (E2.9 of docs/extensions.md): at every point the
//! context weights must match the policy weights' feature means (stationarity in `omega`),
//! and the maximum-entropy weights with those means have `KL(w^mu || uniform) <=
//! KL(w^pi || uniform) <= epsilon`. So the minimum lies on the boundary `eta_mu -> 0`,
//! where the dual is not smooth (the context term's temperature is `eta_mu` alone, there
//! is no `alpha +` as in (4.15)); as SPRL's `alpha = 0` limit ([`SprlDual::solve`]), the
//! solver computes that limit exactly: the smooth dual `G_0` of the remaining variables
//! ([`WassersteinDual::evaluate_slack`]), then the maximum-entropy context weights. Unlike
//! in SPRL, where `alpha (log mu - log mu~_i)` reweights the contexts directly (4.14), the
//! penalty reaches the context distribution only through `V`: the policy weights' context
//! marginal is pulled towards the plan's, which is pulled towards the target.
//!
//! At `alpha = 0` the transport cost vanishes, the plan `w^mu x uniform` is feasible
//! (`KL = KL(w^mu || uniform) <= epsilon <= epsilon_gamma`) and the problem is SPRL's at
//! `alpha = 0`, solved by [`SprlDual::solve`]'s limit.

use nalgebra::{DMatrix, DVector};

use super::kernels::{FeatureRows, tr_dot};
use super::minimize::{dual_failed, from_log_temperatures, in_log_temperatures, minimize_dual};
use super::term::{lse_term, terms_hessian};
use super::{
    DualSolution, SprlDual, check_bound, check_inputs, ridge_regression, temperature_start,
};
use crate::error::MathError;
use crate::lse::softmax;
use crate::optim::{self, Evaluation, NewtonOptions};

/// The sample-based A.7 dual (module docs) over
/// `x = (eta_p, eta_mu, eta_g, omega, omega~, zeta)`.
#[derive(Debug, Clone)]
pub struct WassersteinDual<'a> {
    rewards: &'a [f64],
    /// Value features of the buffer's contexts `c1_i` (`M x F`).
    phi: &'a DMatrix<f64>,
    /// `phi` row by row, for the Hessians.
    phi_rows: FeatureRows,
    /// Value features of the target samples `c2_j` (`K x F`).
    psi: &'a DMatrix<f64>,
    /// `d(c1_i, c2_j)` (`M x K`).
    distance: &'a DMatrix<f64>,
    psi_mean: DVector<f64>,
    alpha: f64,
    epsilon: f64,
    epsilon_gamma: f64,
    regularizer: f64,
}

/// A solved [`WassersteinDual`].
#[derive(Debug, Clone, PartialEq)]
pub struct WassersteinSolution {
    /// `eta_p`, `eta_mu`, `omega` (of `V`), the weights, the value (E2.4);
    /// `context_potential` holds `nu` (`V + Gamma~ = eta_mu nu^T phi`).
    pub dual: DualSolution,
    /// `eta_g`; `None` at `alpha = 0`, the SPRL limit.
    pub eta_gamma: Option<f64>,
    /// The weights `omega~` of `Gamma~`.
    pub gamma_tilde: DVector<f64>,
    /// The weights `zeta` of `Gamma`.
    pub gamma: DVector<f64>,
    /// `sum_ij gamma_ij d_ij`, the plan's transport cost (0 at `alpha = 0`).
    pub transport_cost: f64,
}

/// The plan term of the dual, evaluated.
struct PlanTerm {
    value: f64,
    d_t: f64,
    /// The plan's weights `P_ij` (`M x K`), its marginals and exponents.
    p: DMatrix<f64>,
    rows: DVector<f64>,
    cols: DVector<f64>,
    z: DMatrix<f64>,
    z_bar: f64,
    /// The temperature `eta_g`.
    t: f64,
}

impl<'a> WassersteinDual<'a> {
    /// The dual for the buffer's rewards and value features `phi`, the target samples'
    /// features `psi`, their distances, penalty weight `alpha >= 0`, the KL bounds and the
    /// regulariser.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        rewards: &'a [f64],
        phi: &'a DMatrix<f64>,
        psi: &'a DMatrix<f64>,
        distance: &'a DMatrix<f64>,
        alpha: f64,
        epsilon: f64,
        epsilon_gamma: f64,
        regularizer: f64,
    ) -> Result<Self, MathError> {
        check_inputs(rewards, phi, epsilon)?;
        if psi.ncols() != phi.ncols() || psi.nrows() == 0 {
            return Err(MathError::Shape(format!(
                "{}x{} target features for {} value features",
                psi.nrows(),
                psi.ncols(),
                phi.ncols()
            )));
        }
        if distance.nrows() != phi.nrows() || distance.ncols() != psi.nrows() {
            return Err(MathError::Shape(format!(
                "{}x{} distances for {} buffer contexts and {} target samples",
                distance.nrows(),
                distance.ncols(),
                phi.nrows(),
                psi.nrows()
            )));
        }
        if !(alpha >= 0.0 && alpha.is_finite()) {
            return Err(MathError::InvalidData(format!(
                "alpha {alpha} must be >= 0"
            )));
        }
        if !(epsilon_gamma >= epsilon && epsilon_gamma.is_finite()) {
            return Err(MathError::InvalidData(format!(
                "epsilon_gamma {epsilon_gamma} must be at least epsilon {epsilon}"
            )));
        }
        if let Some(v) = distance.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
            return Err(MathError::InvalidData(format!("distance {v}")));
        }
        Ok(Self {
            rewards,
            phi,
            phi_rows: FeatureRows::new(phi),
            psi,
            distance,
            psi_mean: psi.row_mean().transpose(),
            alpha,
            epsilon,
            epsilon_gamma,
            regularizer,
        })
    }

    fn features(&self) -> usize {
        self.phi.ncols()
    }

    /// The plan term `eta_g log mean_ij exp(z_ij)`, `z_ij = (-alpha d_ij - a_i - c_j) /
    /// eta_g` with `a = Phi omega~`, `c = Psi zeta`, shifted by its maximum (thesis 4.4).
    fn plan_term(&self, a: &DVector<f64>, c: &DVector<f64>, t: f64) -> PlanTerm {
        let (m, k) = (self.distance.nrows(), self.distance.ncols());
        let z = DMatrix::from_fn(m, k, |i, j| {
            (-self.alpha * self.distance[(i, j)] - a[i] - c[j]) / t
        });
        let z_max = z.max();
        let mut p = z.map(|v| (v - z_max).exp());
        let sum = p.sum();
        p /= sum;
        let lse = sum.ln() + z_max - ((m * k) as f64).ln();
        let z_bar = p.component_mul(&z).sum();
        PlanTerm {
            value: t * lse,
            d_t: lse - z_bar,
            rows: p.column_sum(),
            cols: p.row_sum().transpose(),
            p,
            z,
            z_bar,
            t,
        }
    }

    /// `G` (E2.4), gradient (E2.5) and optionally Hessian (E2.6) at
    /// `x = (eta_p, eta_mu, eta_g, omega, omega~, zeta)`.
    ///
    /// Gradient: `dG/d eta = epsilon + LSE - log n - E[z]` per term (`epsilon_gamma` for the
    /// plan), `dG/d omega = Phi^T (w^mu - w^pi)`, `dG/d omega~ = Phi^T (w^mu - r)`,
    /// `dG/d zeta = mean_j psi_j - Psi^T s` (`r`, `s` the plan's marginals), each plus
    /// `2 lambda` times the weights. Hessian: each term `t g((b + A u) / t)` contributes
    /// `(1/t) Cov((-z, a))` over `(t, u)`; for the plan `a_ij = -(phi_i, psi_j)`, so its
    /// blocks are `Var_P(z)`, `Cov_P(z, phi_i)`, `Cov_P(z, psi_j)`, `Cov_r(phi)`,
    /// `Cov_s(psi)` and `Phi_c^T P Psi_c` (features centred at the marginals' means), over
    /// `eta_g`.
    pub fn evaluate(&self, x: &DVector<f64>, hess: bool) -> Evaluation {
        let f = self.features();
        let (eta_p, eta_mu, eta_g) = (x[0], x[1], x[2]);
        let w = x.rows(3, f).into_owned();
        let wt = x.rows(3 + f, f).into_owned();
        let zeta = x.rows(3 + 2 * f, f).into_owned();
        let v = self.phi * &w;
        let a = self.phi * &wt;
        let c = self.psi * &zeta;
        let zeros = vec![0.0; self.rewards.len()];
        let tp = lse_term(self.rewards, -1.0, &v, eta_p);
        let tm = lse_term(&zeros, 1.0, &(&v + &a), eta_mu);
        let tg = self.plan_term(&a, &c, eta_g);
        let ridge = self.regularizer * (w.dot(&w) + wt.dot(&wt) + zeta.dot(&zeta));
        let value = (eta_p + eta_mu) * self.epsilon
            + eta_g * self.epsilon_gamma
            + tp.value
            + tm.value
            + tg.value
            + self.psi_mean.dot(&zeta)
            + ridge;
        let two_l = 2.0 * self.regularizer;
        let phi_q = tr_dot(self.phi, &tm.weights);
        let mut grad = DVector::zeros(x.len());
        grad[0] = self.epsilon + tp.d_t;
        grad[1] = self.epsilon + tm.d_t;
        grad[2] = self.epsilon_gamma + tg.d_t;
        grad.rows_mut(3, f)
            .copy_from(&(&phi_q - tr_dot(self.phi, &tp.weights) + &w * two_l));
        grad.rows_mut(3 + f, f)
            .copy_from(&(&phi_q - tr_dot(self.phi, &tg.rows) + &wt * two_l));
        grad.rows_mut(3 + 2 * f, f)
            .copy_from(&(&self.psi_mean - tr_dot(self.psi, &tg.cols) + &zeta * two_l));
        let hess = hess.then(|| self.hessian(&tp, &tm, &tg));
        Evaluation { value, grad, hess }
    }

    /// The Hessian of [`WassersteinDual::evaluate`] (E2.6) from its terms.
    fn hessian(
        &self,
        tp: &super::term::Term,
        tm: &super::term::Term,
        tg: &PlanTerm,
    ) -> DMatrix<f64> {
        let f = self.features();
        let n = 3 + 3 * f;
        let (wo, wt) = (3, 3 + f);
        let mut h = DMatrix::zeros(n, n);
        // policy term over (eta_p, omega)
        let hp = terms_hessian(&[tp], self.phi, &self.phi_rows);
        let idx_p = |k: usize| if k == 0 { 0 } else { wo + k - 1 };
        for r in 0..=f {
            for c in 0..=f {
                h[(idx_p(r), idx_p(c))] += hp[(r, c)];
            }
        }
        // context term over (eta_mu, omega + omega~)
        let hc = terms_hessian(&[tm], self.phi, &self.phi_rows);
        h[(1, 1)] += hc[(0, 0)];
        for a in 0..f {
            for base in [wo, wt] {
                h[(1, base + a)] += hc[(0, 1 + a)];
                h[(base + a, 1)] += hc[(0, 1 + a)];
            }
            for b in 0..f {
                for (r0, c0) in [(wo, wo), (wo, wt), (wt, wo), (wt, wt)] {
                    h[(r0 + a, c0 + b)] += hc[(1 + a, 1 + b)];
                }
            }
        }
        // plan term over (eta_g, omega~, zeta)
        let hg = self.plan_hessian(tg);
        let idx_g = |k: usize| if k == 0 { 2 } else { wt + k - 1 };
        for r in 0..=2 * f {
            for c in 0..=2 * f {
                h[(idx_g(r), idx_g(c))] += hg[(r, c)];
            }
        }
        for j in 3..n {
            h[(j, j)] += 2.0 * self.regularizer;
        }
        h
    }

    /// The plan term's Hessian over `(eta_g, omega~, zeta)` (E2.6): `(1/eta_g)` times
    /// `Var_P(z)`, `Cov_P(z, phi_i)`, `Cov_P(z, psi_j)`, `Cov_r(phi)`, `Cov_s(psi)` and
    /// `Phi_c^T P Psi_c` (features centred at the marginals' means).
    fn plan_hessian(&self, tg: &PlanTerm) -> DMatrix<f64> {
        let f = self.features();
        let mut h = DMatrix::zeros(1 + 2 * f, 1 + 2 * f);
        let t = tg.t;
        let dz = tg.z.map(|v| v - tg.z_bar);
        let pdz = tg.p.component_mul(&dz);
        h[(0, 0)] += pdz.component_mul(&dz).sum() / t;
        let m1 = tr_dot(self.phi, &tg.rows);
        let m2 = tr_dot(self.psi, &tg.cols);
        let cov_z_phi = tr_dot(self.phi, &pdz.column_sum());
        let cov_z_psi = tr_dot(self.psi, &pdz.row_sum().transpose());
        for a in 0..f {
            h[(0, 1 + a)] += cov_z_phi[a] / t;
            h[(1 + a, 0)] += cov_z_phi[a] / t;
            h[(0, 1 + f + a)] += cov_z_psi[a] / t;
            h[(1 + f + a, 0)] += cov_z_psi[a] / t;
        }
        let centred = |x: &DMatrix<f64>, m: &DVector<f64>| {
            DMatrix::from_fn(x.nrows(), x.ncols(), |i, j| x[(i, j)] - m[j])
        };
        let phi_c = centred(self.phi, &m1);
        let psi_c = centred(self.psi, &m2);
        let weighted_gram = |xc: &DMatrix<f64>, w: &DVector<f64>| {
            let mut u = xc.clone();
            for (i, wi) in w.iter().enumerate() {
                u.row_mut(i).scale_mut(wi.sqrt());
            }
            u.tr_mul(&u)
        };
        let h_tt = weighted_gram(&phi_c, &tg.rows) / t;
        let h_zz = weighted_gram(&psi_c, &tg.cols) / t;
        let h_tz = phi_c.tr_mul(&(&tg.p * &psi_c)) / t;
        for a in 0..f {
            for b in 0..f {
                h[(1 + a, 1 + b)] += h_tt[(a, b)];
                h[(1 + f + a, 1 + f + b)] += h_zz[(a, b)];
                h[(1 + a, 1 + f + b)] += h_tz[(a, b)];
                h[(1 + f + b, 1 + a)] += h_tz[(a, b)];
            }
        }
        h
    }

    /// `G_0` (E2.8), the limit of the dual (E2.4) as `eta_mu -> 0` where the context bound
    /// is slack, over `x = (eta_p, eta_g, omega, zeta)`, with its gradient and Hessian.
    ///
    /// As `eta_mu -> 0` the context term tends to `max_i (V_i + Gamma~_i)`; at the minimum
    /// `V + Gamma~` is constant on the samples (else the term exceeds what lowering the
    /// largest exponents saves elsewhere), the constant cancels against the plan term, and
    /// with `Gamma~ = -V`: `G_0 = eta_p epsilon + eta_p log mean exp((R - V) / eta_p) +
    /// eta_g epsilon_gamma + eta_g log mean_ij exp((-alpha d_ij + V_i - Gamma_j) / eta_g) +
    /// mean_j Gamma_j + lambda (2 |omega|^2 + |zeta|^2)`. Gradient: `dG_0/d omega =
    /// Phi^T (r - w^pi) + 4 lambda omega` (the plan's first marginal matches the policy
    /// weights' in features), the rest as in [`WassersteinDual::evaluate`]; Hessian: the
    /// policy term's and the plan term's with `omega~ = -omega`.
    pub fn evaluate_slack(&self, x: &DVector<f64>, hess: bool) -> Evaluation {
        let f = self.features();
        let (eta_p, eta_g) = (x[0], x[1]);
        let w = x.rows(2, f).into_owned();
        let zeta = x.rows(2 + f, f).into_owned();
        let v = self.phi * &w;
        let tp = lse_term(self.rewards, -1.0, &v, eta_p);
        let tg = self.plan_term(&(-&v), &(self.psi * &zeta), eta_g);
        let l = self.regularizer;
        let value = eta_p * self.epsilon
            + eta_g * self.epsilon_gamma
            + tp.value
            + tg.value
            + self.psi_mean.dot(&zeta)
            + l * (2.0 * w.dot(&w) + zeta.dot(&zeta));
        let mut grad = DVector::zeros(x.len());
        grad[0] = self.epsilon + tp.d_t;
        grad[1] = self.epsilon_gamma + tg.d_t;
        grad.rows_mut(2, f)
            .copy_from(&(tr_dot(self.phi, &(&tg.rows - &tp.weights)) + &w * (4.0 * l)));
        grad.rows_mut(2 + f, f)
            .copy_from(&(&self.psi_mean - tr_dot(self.psi, &tg.cols) + &zeta * (2.0 * l)));
        let hess = hess.then(|| {
            let n = 2 + 2 * f;
            let mut h = DMatrix::zeros(n, n);
            let hp = terms_hessian(&[&tp], self.phi, &self.phi_rows);
            let idx_p = |k: usize| if k == 0 { 0 } else { 1 + k };
            for r in 0..=f {
                for c in 0..=f {
                    h[(idx_p(r), idx_p(c))] += hp[(r, c)];
                }
            }
            // (eta_g, omega~, zeta) -> (eta_g, omega, zeta) with omega~ = -omega
            let hg = self.plan_hessian(&tg);
            let map = |k: usize| -> (usize, f64) {
                match k {
                    0 => (1, 1.0),
                    k if k <= f => (1 + k, -1.0),
                    k => (1 + k, 1.0),
                }
            };
            for r in 0..=2 * f {
                for c in 0..=2 * f {
                    let ((i, si), (j, sj)) = (map(r), map(c));
                    h[(i, j)] += si * sj * hg[(r, c)];
                }
            }
            for j in 2..2 + f {
                h[(j, j)] += 4.0 * l;
            }
            for j in 2 + f..n {
                h[(j, j)] += 2.0 * l;
            }
            h
        });
        Evaluation { value, grad, hess }
    }

    /// The minimum of (E2.4) on its boundary `eta_mu -> 0` (module docs): `G_0` (E2.8)
    /// minimised over `(ln eta_p, ln eta_g, omega, zeta)` (`minimize_dual`) from `warm` or
    /// the cold start, then the context weights as the limit gives them: the
    /// maximum-entropy weights `softmax(Phi nu)` whose feature means match the policy
    /// weights' (`max_entropy_weights`); the bracket `epsilon - KL(w^mu || uniform)` of
    /// the limit is `>= 0` (E2.9), and the bound check confirms it on every solution.
    fn solve_slack(
        &self,
        warm: Option<&WassersteinSolution>,
    ) -> Result<WassersteinSolution, MathError> {
        let f = self.features();
        let mut y0 = DVector::zeros(2 + 2 * f);
        match warm {
            Some(w) => {
                y0[0] = w.dual.eta_p.ln();
                y0[1] = w.eta_gamma.unwrap_or(1.0).ln();
                y0.rows_mut(2, f).copy_from(&w.dual.omega);
                y0.rows_mut(2 + f, f).copy_from(&w.gamma);
            }
            None => {
                let costs: Vec<f64> = self.distance.iter().map(|d| self.alpha * d).collect();
                y0[0] = 1000f64.ln();
                y0[1] = temperature_start(&costs, self.epsilon_gamma).ln();
                y0.rows_mut(2, f)
                    .copy_from(&ridge_regression(self.phi, self.rewards, 0.1)?);
            }
        }
        let exp2 = |y: &DVector<f64>| {
            let mut x = y.clone();
            x[0] = y[0].exp();
            x[1] = y[1].exp();
            x
        };
        let m = minimize_dual(
            |y, h| {
                let x = exp2(y);
                in_log_temperatures(self.evaluate_slack(&x, h), &[x[0], x[1]])
            },
            |y, g| from_log_temperatures(y, g, 2),
            y0,
            2,
            warm.is_some(),
        )?;
        let x = exp2(&m.x);
        let (eta_p, eta_g) = (x[0], x[1]);
        let omega = x.rows(2, f).into_owned();
        let gamma = x.rows(2 + f, f).into_owned();
        let v = self.phi * &omega;
        let zp: Vec<f64> = self
            .rewards
            .iter()
            .zip(v.iter())
            .map(|(r, vi)| (r - vi) / eta_p)
            .collect();
        let policy_weights = softmax(&zp);
        let moments = tr_dot(self.phi, &DVector::from_column_slice(&policy_weights));
        let warm_nu = warm
            .filter(|w| w.dual.eta_mu == Some(0.0))
            .and_then(|w| w.dual.context_potential.clone());
        let (nu, context_weights, steps, evaluations) =
            max_entropy_weights(self.phi, &moments, warm_nu)?;
        let iterations = m.iterations + steps;
        let plan = self.plan_term(&(-&v), &(self.psi * &gamma), eta_g);
        check_bound(&policy_weights, self.epsilon, "policy", eta_p, iterations)?;
        check_bound(&context_weights, self.epsilon, "context", 0.0, iterations)?;
        check_bound(
            plan.p.as_slice(),
            self.epsilon_gamma,
            "transport plan",
            eta_g,
            iterations,
        )?;
        Ok(WassersteinSolution {
            dual: DualSolution {
                eta_p,
                eta_mu: Some(0.0),
                omega: omega.clone(),
                value: m.value,
                iterations,
                evaluations: m.evaluations + evaluations,
                lbfgs_iterations: m.lbfgs_iterations,
                policy_weights,
                context_weights,
                context_potential: Some(nu),
            },
            eta_gamma: Some(eta_g),
            gamma_tilde: -omega,
            gamma,
            transport_cost: plan.p.component_mul(self.distance).sum(),
        })
    }

    /// Minimises the dual (E2.4): its limit `eta_mu -> 0` (module docs), from `warm` (the
    /// previous update's solution) when it has a plan, else from the authors' start
    /// (`eta_p = 1000`, `omega` by ridge regression, `Gamma = 0`, `eta_g` from the Gaussian
    /// approximation of the plan bound, `temperature_start`); Newton with L-BFGS behind
    /// it (`minimize_dual`). Every bound is checked on the result (`check_bound`):
    /// policy and context weights against `epsilon`, the plan against `epsilon_gamma`; a
    /// violation is an error with its numbers. At `alpha = 0`: SPRL's limit (module docs).
    pub fn solve_from(
        &self,
        warm: Option<&WassersteinSolution>,
    ) -> Result<WassersteinSolution, MathError> {
        let f = self.features();
        if self.alpha == 0.0 {
            let sprl = SprlDual::new(
                self.rewards,
                self.phi,
                &vec![0.0; self.rewards.len()],
                0.0,
                self.epsilon,
                self.regularizer,
            )?;
            let dual = sprl.solve_from(warm.filter(|w| w.eta_gamma.is_none()).map(|w| &w.dual))?;
            return Ok(WassersteinSolution {
                dual,
                eta_gamma: None,
                gamma_tilde: DVector::zeros(f),
                gamma: DVector::zeros(f),
                transport_cost: 0.0,
            });
        }
        let warm = warm.filter(|w| w.eta_gamma.is_some() && w.dual.omega.len() == f);
        self.solve_slack(warm)
    }
}

/// The maximum-entropy weights `softmax(Phi nu)` whose feature means are `moments`:
/// `nu` minimises `log mean exp(Phi nu) - moments^T nu` (with a ridge of `1e-12`), from
/// `warm` or 0. Returns `nu`, the weights, Newton steps and evaluations.
fn max_entropy_weights(
    phi: &DMatrix<f64>,
    moments: &DVector<f64>,
    warm: Option<DVector<f64>>,
) -> Result<(DVector<f64>, Vec<f64>, usize, usize), MathError> {
    let (n, f) = (phi.nrows(), phi.ncols());
    let zeros = vec![0.0; n];
    let ridge = 1e-12;
    let phi_rows = FeatureRows::new(phi);
    let objective = |nu: &DVector<f64>, h: bool| {
        let t = lse_term(&zeros, 1.0, &(phi * nu), 1.0);
        Evaluation {
            value: t.value - moments.dot(nu) + 0.5 * ridge * nu.dot(nu),
            grad: tr_dot(phi, &t.weights) - moments + nu * ridge,
            hess: h.then(|| {
                let mut hh = terms_hessian(&[&t], phi, &phi_rows)
                    .view((1, 1), (f, f))
                    .into_owned();
                for j in 0..f {
                    hh[(j, j)] += ridge;
                }
                hh
            }),
        }
    };
    let start = warm
        .filter(|w| w.len() == f)
        .unwrap_or_else(|| DVector::zeros(f));
    let r = optim::minimize(
        objective,
        start,
        &vec![f64::NEG_INFINITY; f],
        NewtonOptions {
            grad_tolerance: 1e-9,
            chord: true,
            ..NewtonOptions::default()
        },
    )
    .map_err(|e| dual_failed(e, false))?;
    let w = softmax((phi * &r.x).as_slice());
    Ok((r.x, w, r.iterations, r.evaluations))
}

#[cfg(test)]
mod tests {
    use super::super::fd_check::finite_difference_check;
    use super::*;
    use crate::lse::weights_kl;
    use crate::seed::{Stream, stream};
    use approx::assert_relative_eq;
    use rand::Rng;

    /// Buffer contexts in the unit square with rewards rising along the first axis, target
    /// samples near the other end, the features a bias and the coordinates.
    struct Problem {
        rewards: Vec<f64>,
        phi: DMatrix<f64>,
        psi: DMatrix<f64>,
        d: DMatrix<f64>,
    }

    fn problem(m: usize, k: usize, seed: u64) -> Problem {
        let mut rng = stream(seed, Stream::Episode, 0, 0);
        let c1: Vec<Vec<f64>> = (0..m)
            .map(|_| vec![rng.random::<f64>(), rng.random::<f64>()])
            .collect();
        let c2: Vec<Vec<f64>> = (0..k)
            .map(|_| vec![0.1 * rng.random::<f64>(), 0.5 + 0.2 * rng.random::<f64>()])
            .collect();
        let feats = |c: &[Vec<f64>]| {
            DMatrix::from_fn(c.len(), 3, |i, j| if j == 0 { 1.0 } else { c[i][j - 1] })
        };
        let refs: Vec<&[f64]> = c1.iter().map(Vec::as_slice).collect();
        Problem {
            rewards: c1
                .iter()
                .map(|c| 10.0 * c[0] + 3.0 * rng.random::<f64>())
                .collect(),
            phi: feats(&c1),
            psi: feats(&c2),
            d: crate::wasserstein::distances(&refs, &c2, &[0.0, 0.0], &[1.0, 1.0]),
        }
    }

    fn dual(p: &Problem, alpha: f64) -> WassersteinDual<'_> {
        WassersteinDual::new(&p.rewards, &p.phi, &p.psi, &p.d, alpha, 0.4, 1.0, 1e-5).expect("dual")
    }

    fn point() -> DVector<f64> {
        DVector::from_vec(vec![
            2.0, 1.5, 0.7, 1.0, -0.5, 3.0, 0.2, 0.4, -1.0, -0.3, 0.8, 0.5,
        ])
    }

    #[test]
    fn wasserstein_gradient_and_hessian_match_finite_differences() {
        let p = problem(40, 15, 1);
        let d = dual(&p, 3.0);
        finite_difference_check(|x, h| d.evaluate(x, h), point());
    }

    #[test]
    fn the_slack_dual_is_the_limit_of_the_whole_dual_as_eta_mu_vanishes() {
        // G(eta_mu, omega~ = eta_mu nu - omega) = G_0 + eta_mu c + O(eta_mu^2), with c
        // = epsilon + log mean exp(Phi nu) - r^T Phi nu - 2 lambda omega^T nu
        let p = problem(40, 15, 8);
        let d = dual(&p, 3.0);
        let (omega, zeta) = (
            DVector::from_vec(vec![1.0, -0.5, 3.0]),
            DVector::from_vec(vec![-0.3, 0.8, 0.5]),
        );
        let nu = DVector::from_vec(vec![0.2, 1.0, -0.7]);
        let mut x0 = DVector::zeros(8);
        x0[0] = 2.0;
        x0[1] = 0.7;
        x0.rows_mut(2, 3).copy_from(&omega);
        x0.rows_mut(5, 3).copy_from(&zeta);
        let g0 = d.evaluate_slack(&x0, false).value;
        let at = |eta_mu: f64| {
            let mut x = DVector::zeros(12);
            x[0] = 2.0;
            x[1] = eta_mu;
            x[2] = 0.7;
            x.rows_mut(3, 3).copy_from(&omega);
            x.rows_mut(6, 3).copy_from(&(&nu * eta_mu - &omega));
            x.rows_mut(9, 3).copy_from(&zeta);
            (d.evaluate(&x, false).value - g0) / eta_mu
        };
        let (c1, c2) = (at(1e-4), at(1e-6));
        assert!(c1.abs() > 1e-3, "a first-order term {c1}");
        assert_relative_eq!(c1, c2, max_relative = 1e-2);
    }

    #[test]
    fn at_alpha_zero_it_is_sprls_alpha_zero_limit() {
        let p = problem(200, 30, 3);
        let sol = dual(&p, 0.0).solve_from(None).expect("solves");
        let sprl = SprlDual::new(&p.rewards, &p.phi, &[0.0; 200], 0.0, 0.4, 1e-5)
            .expect("dual")
            .solve()
            .expect("solves");
        assert_eq!(sol.dual, sprl);
        assert_eq!((sol.eta_gamma, sol.transport_cost), (None, 0.0));
    }

    #[test]
    fn the_slack_limit_has_the_gradient_and_hessian_of_finite_differences() {
        let p = problem(40, 15, 7);
        let d = dual(&p, 3.0);
        let x = DVector::from_vec(vec![2.0, 0.7, 1.0, -0.5, 3.0, -0.3, 0.8, 0.5]);
        finite_difference_check(|x, h| d.evaluate_slack(x, h), x);
    }

    /// Every bound, the context weights' match of the policy weights' feature means and
    /// their KL below the policy weights' (E2.9), and the stationarity of `G_0` (E2.8).
    fn check_solution(d: &WassersteinDual, p: &Problem, sol: &WassersteinSolution, eps: f64) {
        let s = &sol.dual;
        let tol = 1.0 + super::super::BOUND_TOLERANCE;
        assert_eq!(s.eta_mu, Some(0.0));
        assert!(weights_kl(&s.policy_weights) <= eps * tol);
        assert!(weights_kl(&s.context_weights) <= weights_kl(&s.policy_weights) + 1e-9);
        let a = p.phi.tr_mul(&DVector::from_column_slice(&s.policy_weights));
        let b = p
            .phi
            .tr_mul(&DVector::from_column_slice(&s.context_weights));
        assert!((a - b).amax() < 1e-8);
        let eta_g = sol.eta_gamma.expect("eta_g");
        let mut x = DVector::zeros(2 + 6);
        x[0] = s.eta_p;
        x[1] = eta_g;
        x.rows_mut(2, 3).copy_from(&s.omega);
        x.rows_mut(5, 3).copy_from(&sol.gamma);
        let e = d.evaluate_slack(&x, false);
        assert_relative_eq!(e.value, s.value, max_relative = 1e-12);
        for (j, g) in e.grad.iter().enumerate() {
            assert!(g.abs() < 1e-6, "dG_0/dx_{j} = {g}");
        }
    }

    #[test]
    fn the_solution_keeps_every_bound_and_every_marginal() {
        let p = problem(200, 30, 4);
        let sprl0 = SprlDual::new(&p.rewards, &p.phi, &[0.0; 200], 0.0, 0.4, 1e-5)
            .expect("dual")
            .solve()
            .expect("solves");
        let d_max = p.d.max();
        let mut last_cost = f64::INFINITY;
        for alpha in [0.5, 5.0, 50.0, 500.0] {
            let d = dual(&p, alpha);
            let sol = d.solve_from(None).expect("solves");
            check_solution(&d, &p, &sol, 0.4);
            // primal: E_p[r] - alpha E_gamma[d] lies between SPRL's alpha = 0 optimum minus
            // alpha max d (the plan w^mu x uniform is feasible) and that optimum
            let v = sol.dual.value;
            assert!(v <= sprl0.value + 1e-6, "{v} > {}", sprl0.value);
            assert!(v >= sprl0.value - alpha * d_max - 1e-6);
            // a heavier penalty transports less far
            assert!(sol.transport_cost < last_cost);
            last_cost = sol.transport_cost;
        }
    }

    #[test]
    fn a_warm_start_from_another_buffer_finds_the_same_solution() {
        let (p0, p1) = (problem(200, 30, 5), problem(200, 30, 1005));
        let first = dual(&p0, 5.0).solve_from(None).expect("solves");
        let d = dual(&p1, 5.0);
        let (cold, warm) = (
            d.solve_from(None).expect("cold"),
            d.solve_from(Some(&first)).expect("warm"),
        );
        assert_relative_eq!(cold.dual.value, warm.dual.value, max_relative = 1e-9);
        for (a, b) in cold
            .dual
            .context_weights
            .iter()
            .zip(&warm.dual.context_weights)
        {
            assert_relative_eq!(a, b, epsilon = 1e-7);
        }
    }

    #[test]
    fn bad_inputs_are_refused_with_their_values() {
        let p = problem(20, 5, 6);
        let err =
            WassersteinDual::new(&p.rewards, &p.phi, &p.psi, &p.d, 1.0, 0.4, 0.3, 0.0).unwrap_err();
        assert!(err.to_string().contains("epsilon_gamma 0.3"), "{err}");
        let err = WassersteinDual::new(&p.rewards, &p.phi, &p.psi, &p.d, -1.0, 0.4, 1.0, 0.0)
            .unwrap_err();
        assert!(err.to_string().contains("alpha -1"), "{err}");
    }
}

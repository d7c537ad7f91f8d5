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
use crate::lse::{softmax, weights_kl};
use crate::optim::{self, BoundedStep, Evaluation, NewtonOptions};

/// Lower bound on the temperatures `eta`, `eta_p`, `eta_mu` (the authors' 1e-10).
pub const ETA_MIN: f64 = 1e-10;

/// One log-sum-exp term of a dual, evaluated.
struct Term {
    value: f64,
    d_t: f64,
    /// The softmax weights `p`.
    weights: DVector<f64>,
    /// The exponents `z_i` and their mean under `p`.
    z: Vec<f64>,
    z_bar: f64,
    /// Temperature `t` and sign `s` of the term.
    t: f64,
    s: f64,
}

impl Term {
    /// `d^2 T / dt^2 = Var_p(z) / t`.
    fn temperature_curvature(&self) -> f64 {
        let p = self.weights.as_slice();
        p.iter()
            .zip(&self.z)
            .map(|(pi, zi)| pi * (zi - self.z_bar).powi(2))
            .sum::<f64>()
            / self.t
    }
}

/// `a . b` with four partial sums, so that the compiler can vectorise the reduction (the
/// summation order is fixed, so results do not depend on the machine's vector width).
fn dot4(a: &[f64], b: &[f64]) -> f64 {
    let chunks = a.len() / 4 * 4;
    let mut acc = [0.0f64; 4];
    for (x, y) in a[..chunks].chunks_exact(4).zip(b[..chunks].chunks_exact(4)) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let tail: f64 = a[chunks..]
        .iter()
        .zip(&b[chunks..])
        .map(|(x, y)| x * y)
        .sum();
    acc[0] + acc[1] + acc[2] + acc[3] + tail
}

/// `Phi^T v` for a column-major `N x F` matrix: one contiguous dot product per column.
fn tr_dot(phi: &DMatrix<f64>, v: &DVector<f64>) -> DVector<f64> {
    let v = v.as_slice();
    DVector::from_iterator(
        phi.ncols(),
        phi.column_iter().map(|col| dot4(col.as_slice(), v)),
    )
}

/// The Gram matrix `U^T U` of an `n x m` matrix given row-major, as a sum of outer products
/// of its rows (the upper triangle, four rows at a time, then mirrored): contiguous updates
/// free of reductions, so the compiler vectorises them; the summation order is fixed.
fn gram_rows(u: &[f64], m: usize) -> DMatrix<f64> {
    let mut g = vec![0.0; m * m];
    // Four rows per pass over g, to load and store each entry a quarter as often.
    let quads = u.chunks_exact(4 * m);
    let rest = quads.remainder();
    for quad in quads {
        let (r0, r1, r2, r3) = (
            &quad[..m],
            &quad[m..2 * m],
            &quad[2 * m..3 * m],
            &quad[3 * m..],
        );
        for j in 0..m {
            let (a0, a1, a2, a3) = (r0[j], r1[j], r2[j], r3[j]);
            let out = &mut g[j * m + j..(j + 1) * m];
            for ((((o, b0), b1), b2), b3) in out
                .iter_mut()
                .zip(&r0[j..])
                .zip(&r1[j..])
                .zip(&r2[j..])
                .zip(&r3[j..])
            {
                *o += a0 * b0 + a1 * b1 + a2 * b2 + a3 * b3;
            }
        }
    }
    for row in rest.chunks_exact(m) {
        for (j, &uj) in row.iter().enumerate() {
            let out = &mut g[j * m + j..(j + 1) * m];
            for (o, uk) in out.iter_mut().zip(&row[j..]) {
                *o += uj * uk;
            }
        }
    }
    // g holds the upper triangle row by row; as a column-major matrix that is the lower one.
    let mut h = DMatrix::from_vec(m, m, g);
    for j in 0..m {
        for k in j + 1..m {
            h[(j, k)] = h[(k, j)];
        }
    }
    h
}

/// `T(t, omega)` of the module docs with its derivative in `t`; `values` holds
/// `omega^T phi_i`. The log-sum-exp is shifted by its maximum (thesis 4.4).
fn lse_term(b: &[f64], s: f64, values: &DVector<f64>, t: f64) -> Term {
    let n = b.len();
    let z: Vec<f64> = b
        .iter()
        .zip(values.iter())
        .map(|(bi, vi)| (bi + s * vi) / t)
        .collect();
    let z_max = z.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut p: Vec<f64> = z.iter().map(|zi| (zi - z_max).exp()).collect();
    let sum_shifted: f64 = p.iter().sum();
    for v in &mut p {
        *v /= sum_shifted;
    }
    let lse = sum_shifted.ln() + z_max - (n as f64).ln();
    let z_bar: f64 = p.iter().zip(&z).map(|(pi, zi)| pi * zi).sum();
    Term {
        value: t * lse,
        d_t: lse - z_bar,
        weights: DVector::from_vec(p),
        z,
        z_bar,
        t,
        s,
    }
}

/// The Hessian of a sum of terms `T_j(t_j, omega)` (module docs) over
/// `(t_1, .., t_k, omega)`, each term with its own temperature and all sharing `omega`:
/// `(1/t_j) Cov_{p_j}(u)` per term with `u_i = (z_i, -s_j phi_i)`, `s_j = +-1`.
///
/// The `omega` block `sum_j (1/t_j) Cov_{p_j}(phi)` is computed as one Gram matrix:
/// `sum_i d_i (phi_i - c)(phi_i - c)^T - sum_j (1/t_j) (phi_bar_j - c)(phi_bar_j - c)^T` with
/// `d_i = sum_j p_ji / t_j` and `c` the `d`-weighted mean feature vector, so that the
/// correction terms are small; rows whose weight is negligible (below `1e-18` of the total)
/// are skipped.
fn terms_hessian(terms: &[&Term], phi: &DMatrix<f64>) -> DMatrix<f64> {
    let (n, f, k) = (phi.nrows(), phi.ncols(), terms.len());
    let mut h = DMatrix::zeros(k + f, k + f);
    let mut d = vec![0.0; n];
    for term in terms {
        for (di, pi) in d.iter_mut().zip(term.weights.iter()) {
            *di += pi / term.t;
        }
    }
    let d_sum: f64 = d.iter().sum();
    let rows: Vec<usize> = (0..n).filter(|&i| d[i] > 1e-18 * d_sum).collect();
    let c = tr_dot(phi, &DVector::from_column_slice(&d)) / d_sum;
    let mut omega_block = {
        // Row-major rows sqrt(d_i) (phi_i - c) of the rows that count.
        let mut u = vec![0.0; rows.len() * f];
        for (out, &i) in u.chunks_exact_mut(f).zip(&rows) {
            let sd = d[i].sqrt();
            for (a, o) in out.iter_mut().enumerate() {
                *o = sd * (phi[(i, a)] - c[a]);
            }
        }
        gram_rows(&u, f)
    };
    for (j, term) in terms.iter().enumerate() {
        h[(j, j)] = term.temperature_curvature();
        // Cov_p(z, -s phi) = -s (sum_i p_i (z_i - z_bar) phi_i - phi_bar sum_i p_i (z_i - z_bar)).
        let pdz: Vec<f64> = term
            .weights
            .iter()
            .zip(&term.z)
            .map(|(pi, zi)| pi * (zi - term.z_bar))
            .collect();
        let phi_bar = tr_dot(phi, &term.weights);
        let pdz_sum: f64 = pdz.iter().sum();
        for a in 0..f {
            let cov = dot4(phi.column(a).as_slice(), &pdz) - phi_bar[a] * pdz_sum;
            let v = -term.s * cov / term.t;
            h[(j, k + a)] = v;
            h[(k + a, j)] = v;
        }
        let m = phi_bar - &c;
        omega_block.ger(-1.0 / term.t, &m, &m, 1.0);
    }
    h.view_mut((k, k), (f, f)).copy_from(&omega_block);
    h
}

/// Newton's options in [`minimize_dual`], for the first attempt and the polish: 100 steps
/// before turning to L-BFGS (warm-started Newton converges in 3 to 20 steps on the gate; more
/// means its quadratic model does not fit), the tolerances of its doc comment.
const DUAL_NEWTON: NewtonOptions = NewtonOptions {
    max_iterations: 100,
    grad_tolerance: 1e-9,
    stall_tolerance: 1e-7,
    bounded_step: BoundedStep::Absolute(LOG_TEMPERATURE_STEP),
};

/// Newton on the whole SPRL dual from a warm start ([`SprlDual::solve_from`]): 30 steps
/// before the nested search takes over (warm-started Newton converges in 3 to 20 steps on
/// the gate; more means its quadratic model does not fit).
const WARM_NEWTON: NewtonOptions = NewtonOptions {
    max_iterations: 30,
    ..DUAL_NEWTON
};

/// The most a Newton step of [`minimize_dual`] changes a log-temperature: a factor `e^5`.
const LOG_TEMPERATURE_STEP: f64 = 5.0;

/// An evaluation over `(eta_1, .., eta_k, rest)` turned into one over
/// `(ln eta_1, .., ln eta_k, rest)` (chain rule, `d eta / d ln eta = eta`): gradient
/// `eta_i g_i`, Hessian `eta_i eta_j H_ij`, `eta_i H_ir`, and on the diagonal the map's
/// second derivative `eta_i g_i` where it is positive. Where it is negative (a KL over its
/// bound) it would make the Hessian indefinite; it vanishes at an interior optimum, so
/// leaving it out keeps Newton's quadratic convergence. Where the KL term is nearly linear
/// in `eta` (weights close to uniform) the kept term gives steps of about one e-fold.
fn in_log_temperatures(e: Evaluation, eta: &[f64]) -> Evaluation {
    let k = eta.len();
    let mut grad = e.grad;
    let raw: Vec<f64> = (0..k).map(|i| grad[i]).collect();
    for i in 0..k {
        grad[i] *= eta[i];
    }
    let hess = e.hess.map(|mut h| {
        let n = h.nrows();
        for i in 0..k {
            for j in 0..n {
                h[(i, j)] *= eta[i];
                h[(j, i)] *= eta[i];
            }
            h[(i, i)] += (eta[i] * raw[i]).max(0.0);
        }
        h
    });
    Evaluation {
        value: e.value,
        grad,
        hess,
    }
}

/// The scaled value weights `nu' = nu t / t'` that keep `omega = t nu` when the context
/// temperature changes from `t` to `t'`.
fn v0_nu(nu: &DVector<f64>, t: f64, t_new: f64) -> DVector<f64> {
    nu * (t / t_new)
}

/// The gradient over `(eta, rest)` from one over `(ln eta, rest)` at `y`.
fn from_log_temperatures(y: &DVector<f64>, grad: &DVector<f64>, k: usize) -> DVector<f64> {
    let mut g = grad.clone();
    for i in 0..k {
        g[i] /= y[i].exp();
    }
    g
}

/// What [`minimize_dual`] found.
struct DualMinimum {
    /// The minimiser `(eta_1, .., eta_k, rest)` in the solver's coordinates.
    x: DVector<f64>,
    value: f64,
    /// Newton steps plus L-BFGS iterations.
    iterations: usize,
    evaluations: usize,
    /// L-BFGS iterations (0 when Newton converged).
    lbfgs_iterations: usize,
}

/// Minimises a dual over `x = (eta_1, .., eta_k, rest)` with `eta >= ETA_MIN`, from `x0`
/// (temperatures as logs), to a projected gradient below `1e-9`, or below `1e-7` where
/// neither the value nor the gradient changes any more in machine precision. The gradient
/// tested is `natural(x, grad)`, the dual's gradient in `(eta, omega)` (the solver may work
/// in other coordinates, [`SprlDual::evaluate_scaled`]): for the temperatures this is the
/// KL constraint `|epsilon - KL|` or the bound active, for `omega` the match of the
/// reweighted feature means.
///
/// First Newton with the exact Hessian and the bounds as an active set
/// ([`optim::minimize_natural`]): from the previous iteration's solution it converges in a
/// handful of steps. Where the weights of a term collapse onto a few samples (a small
/// temperature meeting new samples) the dual is nearly piecewise linear on the scale of the
/// step and Newton's line search stalls; then L-BFGS over `(ln eta, rest)`
/// ([`optim::lbfgs`]), which copes with that at the price of many more iterations, restarts
/// from `x0`, and Newton polishes its result to the tolerance above. The L-BFGS iterations
/// are reported ([`DualSolution::lbfgs_iterations`]); if L-BFGS or the polish fails, the
/// error carries the numbers. Whether the result keeps the KL bounds is checked by the
/// caller ([`check_bound`]).
fn minimize_dual(
    evaluate: impl Fn(&DVector<f64>, bool) -> Evaluation,
    natural: impl Fn(&DVector<f64>, &DVector<f64>) -> DVector<f64>,
    x0: DVector<f64>,
    k: usize,
) -> Result<DualMinimum, MathError> {
    let lower: Vec<f64> = (0..x0.len())
        .map(|i| {
            if i < k {
                ETA_MIN.ln()
            } else {
                f64::NEG_INFINITY
            }
        })
        .collect();
    let newton = optim::minimize_natural(&evaluate, x0.clone(), &lower, DUAL_NEWTON, &natural);
    let (newton_iterations, newton_evaluations) = match newton {
        Ok(r) => {
            return Ok(DualMinimum {
                x: r.x,
                value: r.value,
                iterations: r.iterations,
                evaluations: r.evaluations,
                lbfgs_iterations: 0,
            });
        }
        Err(f) => (f.last.iterations, f.last.evaluations),
    };
    let r = optim::lbfgs(
        |x| {
            let e = evaluate(x, false);
            (e.value, e.grad)
        },
        x0,
        &lower,
        LBFGS_ITERATIONS,
        1e-9,
    )
    .map_err(|e| dual_failed_log(e, k == 2))?;
    // L-BFGS stops on the log-space gradient, eta (epsilon - KL), which is small whenever
    // eta is, KL bound violated or not; Newton from its result (near the optimum, where its
    // model fits) restores the tolerance on epsilon - KL.
    let polish = optim::minimize_natural(&evaluate, r.x, &lower, DUAL_NEWTON, &natural)
        .map_err(|f| dual_failed_log(f, k == 2))?;
    Ok(DualMinimum {
        x: polish.x,
        value: polish.value,
        iterations: newton_iterations + r.iterations + polish.iterations,
        evaluations: newton_evaluations + r.evaluations + polish.evaluations,
        lbfgs_iterations: r.iterations,
    })
}

/// The step in `ln eta_mu` between two solves of the continuation to its bound in
/// [`SprlDual::solve_from`]: a decade.
const CONTINUATION_STEP: f64 = std::f64::consts::LN_10;

/// The most L-BFGS iterations [`minimize_dual`] spends before it reports a failure.
const LBFGS_ITERATIONS: usize = 20_000;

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
    /// For the `alpha = 0` limit of SPRL: the potential `nu*` with `w^mu = softmax(Phi nu*)`
    /// (see [`SprlDual::solve`]); the next solve with `alpha > 0` starts from
    /// `omega = alpha nu*`, the first-order value function of that limit.
    pub context_potential: Option<DVector<f64>>,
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
        let t = lse_term(self.rewards, -1.0, &values, eta);
        let value =
            eta * self.epsilon + w.dot(&self.phi_bar) + t.value + self.regularizer * w.dot(&w);
        let mut grad = DVector::zeros(x.len());
        grad[0] = self.epsilon + t.d_t;
        let d_w = -tr_dot(self.phi, &t.weights);
        grad.rows_mut(1, w.len())
            .copy_from(&(&self.phi_bar + d_w + &w * (2.0 * self.regularizer)));
        let hess = hess.then(|| {
            let mut h = terms_hessian(&[&t], self.phi);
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

    /// Minimises the dual over `(eta, omega)`, `eta >= ETA_MIN` (Newton, with L-BFGS where
    /// Newton stalls: `minimize_dual`), from a previous solution when given (the previous
    /// iteration's: the buffer changes by one batch per iteration, so it is close), else
    /// from the authors' start.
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
        let m = minimize_dual(
            |y, h| {
                let mut x = y.clone();
                x[0] = y[0].exp();
                in_log_temperatures(self.evaluate(&x, h), &[x[0]])
            },
            |y, g| from_log_temperatures(y, g, 1),
            x0,
            1,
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
        let tp = lse_term(self.rewards, -1.0, &values, eta_p);
        let tm = lse_term(&self.context_terms, 1.0, &values, self.alpha + eta_mu);
        let value =
            (eta_p + eta_mu) * self.epsilon + tp.value + tm.value + self.regularizer * w.dot(&w);
        let mut grad = DVector::zeros(x.len());
        grad[0] = self.epsilon + tp.d_t;
        grad[1] = self.epsilon + tm.d_t;
        // d/domega: -Phi^T p + Phi^T q, as one product.
        let d_w = tr_dot(self.phi, &(&tm.weights - &tp.weights));
        grad.rows_mut(2, f)
            .copy_from(&(d_w + &w * (2.0 * self.regularizer)));
        let hess = hess.then(|| {
            let mut h = terms_hessian(&[&tp, &tm], self.phi);
            for j in 2..x.len() {
                h[(j, j)] += 2.0 * self.regularizer;
            }
            h
        });
        Evaluation { value, grad, hess }
    }

    /// The context temperature `t = alpha + eta_mu` of (4.15).
    fn context_temperature(&self, eta_mu: f64) -> f64 {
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
    fn natural_gradient(&self, y: &DVector<f64>, grad: &DVector<f64>) -> DVector<f64> {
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
    /// close; after the `alpha = 0` limit, from `omega = alpha nu*`), else from the
    /// authors' start.
    pub fn solve_from(&self, warm: Option<&DualSolution>) -> Result<DualSolution, MathError> {
        if self.alpha == 0.0 {
            return self.solve_alpha_zero();
        }
        // Start: the previous solution; after the alpha = 0 limit, its first-order value
        // function alpha nu* with eta_mu on its bound; else the authors' start (both
        // temperatures 1000, omega by ridge regression). In the solver's coordinates
        // (ln eta_p, ln eta_mu, omega / t).
        let f = self.phi.ncols();
        let mut x0 = DVector::zeros(f + 2);
        let warm = warm.filter(|w| w.omega.len() == f);
        let limit = warm
            .filter(|w| w.eta_mu == Some(0.0))
            .and_then(|w| w.context_potential.as_ref().map(|nu| (w.eta_p, nu)))
            .filter(|(_, nu)| nu.len() == f);
        let omega0 = match warm.filter(|w| w.eta_mu.is_some_and(|e| e > 0.0)) {
            None if limit.is_some() => {
                let (eta_p, nu) = limit.expect("checked");
                x0[0] = eta_p.ln();
                x0[1] = ETA_MIN.ln();
                nu * self.alpha
            }
            Some(w) => {
                x0[0] = w.eta_p.ln();
                x0[1] = w.eta_mu.unwrap_or(1000.0).max(ETA_MIN).ln();
                w.omega.clone()
            }
            None => {
                x0[0] = 1000f64.ln();
                x0[1] = 1000f64.ln();
                ridge_regression(self.phi, self.rewards, 0.1)?
            }
        };
        let t0 = self.context_temperature(x0[1].exp());
        x0.rows_mut(2, f).copy_from(&(omega0 / t0));
        let exp_temperatures = |y: &DVector<f64>| {
            let mut x = y.clone();
            x[0] = y[0].exp();
            x[1] = y[1].exp();
            x
        };
        let full = |y: &DVector<f64>, h: bool| {
            let x = exp_temperatures(y);
            in_log_temperatures(self.evaluate_scaled(&x, h), &[x[0], x[1]])
        };
        let natural = |y: &DVector<f64>, g: &DVector<f64>| {
            self.natural_gradient(&exp_temperatures(y), &from_log_temperatures(y, g, 2))
        };
        // The two cases of the KKT conditions in eta_mu, each a better-posed problem than
        // both at once: eta_mu on its bound with the context KL at most epsilon, or eta_mu
        // inside with the context KL on epsilon. With eta_mu held, t is fixed and the dual
        // is convex in (eta_p, nu); once eta_mu is far below alpha it no longer changes t
        // and a joint Newton step can only crawl towards the bound. So the bound is tried
        // first where the start is on or near it (or cold), and the inside from the
        // bound's solution when its context KL is over epsilon.
        // eta_mu held at `ln_eta_mu`, from `y`.
        let held = |y: &DVector<f64>, ln_eta_mu: f64| -> Result<DualMinimum, MathError> {
            let pin = |z: &DVector<f64>| {
                let mut y = DVector::zeros(f + 2);
                y[0] = z[0];
                y[1] = ln_eta_mu;
                y.rows_mut(2, f).copy_from(&z.rows(1, f));
                y
            };
            let unpin = |v: &DVector<f64>| v.clone().remove_row(1);
            let m = minimize_dual(
                |z, h| {
                    let e = full(&pin(z), h);
                    Evaluation {
                        value: e.value,
                        grad: unpin(&e.grad),
                        hess: e.hess.map(|h| h.remove_row(1).remove_column(1)),
                    }
                },
                |z, g| {
                    let mut gy = pin(g);
                    gy[1] = 0.0;
                    unpin(&natural(&pin(z), &gy))
                },
                unpin(y),
                1,
            )?;
            Ok(DualMinimum { x: pin(&m.x), ..m })
        };
        // h'(ln eta_mu): the dual minimised over (eta_p, nu) with eta_mu held is a convex
        // function h of eta_mu (a partial minimum of a jointly convex function), and its
        // derivative is dG/d eta_mu there, epsilon - KL of the context weights; it rises
        // with eta_mu.
        let slope = |m: &DualMinimum| natural(&m.x, &full(&m.x, false).grad)[1];
        let tolerance = 1e-9;
        let nested = |y: &DVector<f64>| -> Result<DualMinimum, MathError> {
            let floor = ETA_MIN.ln();
            let mut total = (0, 0, 0);
            let mut solve =
                |from: &DVector<f64>, s: f64| -> Result<(DualMinimum, f64), MathError> {
                    let m = held(from, s)?;
                    total = (
                        total.0 + m.iterations,
                        total.1 + m.evaluations,
                        total.2 + m.lbfgs_iterations,
                    );
                    let g = slope(&m);
                    Ok((m, g))
                };
            // Start where the context weights of the start's value function have about
            // the KL epsilon (its Gaussian approximation, as `temperature_start`): above,
            // they are close to uniform, below, they collapse onto a few samples, where
            // Newton in nu crawls from a far start.
            let v0 = self.phi * (y.rows(2, f) * self.context_temperature(y[1].exp()));
            let exponents: Vec<f64> = self
                .context_terms
                .iter()
                .zip(v0.iter())
                .map(|(b, v)| b + v)
                .collect();
            let t_c = temperature_start(&exponents, self.epsilon);
            let mut s = (t_c - self.alpha).max(ETA_MIN).ln();
            let mut start = y.clone();
            start[1] = s;
            start.rows_mut(2, f).copy_from(
                &(v0_nu(
                    &y.rows(2, f).into_owned(),
                    self.context_temperature(y[1].exp()),
                    self.context_temperature(s.exp()),
                )),
            );
            let (mut m, mut g) = solve(&start, s)?;
            // Bracket the root of h' by decades, or reach the bound with h' >= 0 there.
            let (mut lo, mut hi): (Option<(f64, f64)>, Option<(f64, f64)>) = (None, None);
            let mut decades = 0;
            loop {
                if g.abs() <= tolerance || (s <= floor && g >= 0.0) {
                    let (iterations, evaluations, lbfgs_iterations) = total;
                    return Ok(DualMinimum {
                        iterations,
                        evaluations,
                        lbfgs_iterations,
                        ..m
                    });
                }
                if g > 0.0 {
                    hi = Some((s, g));
                } else {
                    lo = Some((s, g));
                }
                if let (Some(_), Some(_)) = (lo, hi) {
                    break;
                }
                decades += 1;
                if decades > 40 {
                    return Err(MathError::DualFailed {
                        iterations: total.0,
                        reason: "no eta_mu within 40 decades keeps the context KL".into(),
                        value: m.value,
                        grad_norm: g.abs(),
                        eta_p: m.x[0].exp(),
                        eta_mu: Some(s.exp()),
                    });
                }
                s = if g > 0.0 {
                    (s - CONTINUATION_STEP).max(floor)
                } else {
                    s + CONTINUATION_STEP
                };
                (m, g) = solve(&m.x, s)?;
            }
            // Regula falsi with the Illinois modification on the bracket.
            let (mut lo, mut hi) = (lo.expect("bracketed"), hi.expect("bracketed"));
            let mut side = 0i8;
            for _ in 0..100 {
                let next = lo.0 - lo.1 * (hi.0 - lo.0) / (hi.1 - lo.1);
                (m, g) = solve(&m.x, next)?;
                if g.abs() <= tolerance || (hi.0 - lo.0).abs() <= 1e-12 {
                    let (iterations, evaluations, lbfgs_iterations) = total;
                    return Ok(DualMinimum {
                        iterations,
                        evaluations,
                        lbfgs_iterations,
                        ..m
                    });
                }
                if g > 0.0 {
                    hi = (next, g);
                    if side == 1 {
                        lo.1 *= 0.5;
                    }
                    side = 1;
                } else {
                    lo = (next, g);
                    if side == -1 {
                        hi.1 *= 0.5;
                    }
                    side = -1;
                }
            }
            Err(MathError::DualFailed {
                iterations: total.0,
                reason: "the search for eta_mu did not converge in 100 steps".into(),
                value: m.value,
                grad_norm: g.abs(),
                eta_p: m.x[0].exp(),
                eta_mu: Some(s.exp()),
            })
        };
        // Warm: Newton on the whole dual, which from the previous iteration's solution
        // converges in a handful of steps; where it does not, and from the authors' start,
        // the nested search above.
        let lower = [ETA_MIN.ln(), ETA_MIN.ln()]
            .into_iter()
            .chain(std::iter::repeat_n(f64::NEG_INFINITY, f))
            .collect::<Vec<_>>();
        let joint = warm
            .is_some()
            .then(|| optim::minimize_natural(&full, x0.clone(), &lower, WARM_NEWTON, &natural));
        let m = match joint {
            Some(Ok(r)) => DualMinimum {
                x: r.x,
                value: r.value,
                iterations: r.iterations,
                evaluations: r.evaluations,
                lbfgs_iterations: 0,
            },
            Some(Err(failure)) => {
                let m = nested(&x0)?;
                DualMinimum {
                    iterations: failure.last.iterations + m.iterations,
                    evaluations: failure.last.evaluations + m.evaluations,
                    ..m
                }
            }
            None => nested(&x0)?,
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

    /// The `alpha = 0` limit of [`SprlDual::solve`].
    fn solve_alpha_zero(&self) -> Result<DualSolution, MathError> {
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
            let t = lse_term(&zeros, 1.0, &values, 1.0);
            Evaluation {
                value: t.value - moments.dot(nu) + 0.5 * ridge * nu.dot(nu),
                grad: tr_dot(self.phi, &t.weights) - &moments + nu * ridge,
                hess: h.then(|| {
                    let mut hh = terms_hessian(&[&t], self.phi)
                        .view((1, 1), (f, f))
                        .into_owned();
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
            // within the minimiser's tolerance (1e-6 where the value stalls)
            for w in [&sol.policy_weights, &sol.context_weights] {
                assert_relative_eq!(w.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
                assert!(weights_kl(w) <= 0.4 + 1e-6, "KL {}", weights_kl(w));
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

//! The minimisation of a dual over log-temperatures and the rest of its variables: Newton
//! with the bounds as an active set, L-BFGS behind it.

use nalgebra::DVector;

use super::ETA_MIN;
use crate::error::MathError;
use crate::optim::{self, BoundedStep, Evaluation, NewtonOptions};

/// Newton's options in [`minimize_dual`], for the first attempt and the polish: 100 steps
/// before turning to L-BFGS (warm-started Newton converges in 3 to 20 steps on the gate; more
/// means its quadratic model does not fit), the tolerances of its doc comment.
pub(super) const DUAL_NEWTON: NewtonOptions = NewtonOptions {
    max_iterations: 100,
    grad_tolerance: 1e-9,
    stall_tolerance: 1e-7,
    bounded_step: BoundedStep::Absolute(LOG_TEMPERATURE_STEP),
    chord: false,
};

/// Newton on the whole SPRL dual from a warm start ([`SprlDual::solve_from`]): 30 steps
/// before the nested search takes over (warm-started Newton converges in 3 to 20 steps on
/// the gate; more means its quadratic model does not fit), with chord steps
/// ([`NewtonOptions::chord`]): from a warm start the Hessian changes little.
pub(super) const WARM_NEWTON: NewtonOptions = NewtonOptions {
    max_iterations: 30,
    chord: true,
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
pub(super) fn in_log_temperatures(e: Evaluation, eta: &[f64]) -> Evaluation {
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

/// The gradient over `(eta, rest)` from one over `(ln eta, rest)` at `y`.
pub(super) fn from_log_temperatures(
    y: &DVector<f64>,
    grad: &DVector<f64>,
    k: usize,
) -> DVector<f64> {
    let mut g = grad.clone();
    for i in 0..k {
        g[i] /= y[i].exp();
    }
    g
}

/// What [`minimize_dual`] found.
pub(super) struct DualMinimum {
    /// The minimiser `(eta_1, .., eta_k, rest)` in the solver's coordinates.
    pub(super) x: DVector<f64>,
    /// The dual's value there.
    pub(super) value: f64,
    /// Newton steps plus L-BFGS iterations.
    pub(super) iterations: usize,
    /// Dual evaluations.
    pub(super) evaluations: usize,
    /// L-BFGS iterations (0 when Newton converged).
    pub(super) lbfgs_iterations: usize,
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
/// caller ([`check_bound`]). `warm` says that `x0` is a previous solution: then Newton
/// takes chord steps ([`NewtonOptions::chord`]).
pub(super) fn minimize_dual(
    evaluate: impl Fn(&DVector<f64>, bool) -> Evaluation,
    natural: impl Fn(&DVector<f64>, &DVector<f64>) -> DVector<f64>,
    x0: DVector<f64>,
    k: usize,
    warm: bool,
) -> Result<DualMinimum, MathError> {
    let options = NewtonOptions {
        chord: warm,
        ..DUAL_NEWTON
    };
    let lower: Vec<f64> = (0..x0.len())
        .map(|i| {
            if i < k {
                ETA_MIN.ln()
            } else {
                f64::NEG_INFINITY
            }
        })
        .collect();
    let newton = optim::minimize_natural(&evaluate, x0.clone(), &lower, options, &natural);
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
        DUAL_NEWTON.grad_tolerance,
        |x, g| optim::projected_grad_norm(x, &natural(x, g), &lower) < DUAL_NEWTON.grad_tolerance,
    )
    .map_err(|e| dual_failed_log(e, k == 2))?;
    // L-BFGS stops on the log-space gradient, eta (epsilon - KL), which is small whenever
    // eta is, KL bound violated or not, or on the natural gradient (the solver's gradient
    // divided by the temperatures, which at a large temperature stays above the tolerance
    // where the natural one is far below it); Newton from its result (near the optimum,
    // where its model fits) restores the tolerance on epsilon - KL.
    let polish = optim::minimize_natural(&evaluate, r.x, &lower, options, &natural)
        .map_err(|f| dual_failed_log(f, k == 2))?;
    Ok(DualMinimum {
        x: polish.x,
        value: polish.value,
        iterations: newton_iterations + r.iterations + polish.iterations,
        evaluations: newton_evaluations + r.evaluations + polish.evaluations,
        lbfgs_iterations: r.iterations,
    })
}

/// The most L-BFGS iterations [`minimize_dual`] spends before it reports a failure.
const LBFGS_ITERATIONS: usize = 20_000;

/// [`dual_failed`] for a minimisation over log-temperatures: reports `eta`, not `ln eta`.
pub(super) fn dual_failed_log(mut f: optim::NewtonFailure, sprl: bool) -> MathError {
    let k = if sprl { 2 } else { 1 };
    for i in 0..k.min(f.last.x.len()) {
        f.last.x[i] = f.last.x[i].exp();
    }
    dual_failed(f, sprl)
}

pub(super) fn dual_failed(f: optim::NewtonFailure, sprl: bool) -> MathError {
    MathError::DualFailed {
        iterations: f.last.iterations,
        reason: f.reason,
        value: f.last.value,
        grad_norm: f.last.grad_norm,
        eta_p: f.last.x[0],
        eta_mu: (sprl && f.last.x.len() > 1).then(|| f.last.x[1]),
    }
}

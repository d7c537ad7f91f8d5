//! Algorithm 1, the basic homotopic predictor-corrector, and the naive scheme it improves on.

use nalgebra::{DMatrix, DVector};

use super::{ContinuationError, Homotopy, NewtonOptions, newton, tangent};

/// Settings of Algorithm 1.
#[derive(Debug, Clone)]
pub struct TraceOptions {
    /// The step size `h` along the arclength; typical 0.05 to 0.2.
    pub step: f64,
    /// The allowed prediction error `epsilon_p`: the predictor step is shrunk by
    /// [`TraceOptions::shrink`] until `|H(u_pred)| <= eps_p`.
    pub eps_p: f64,
    /// The Newton corrector; its tolerance is `epsilon_n` (typically `<< eps_p`).
    pub newton: NewtonOptions,
    /// The factor of each shrink of the step, 0.9 in Algorithm 1.
    pub shrink: f64,
    /// Fail with [`ContinuationError::StepSizeUnderflow`] below this step fraction `alpha`.
    pub min_alpha: f64,
    /// Stop (with [`TraceEnd::MaxSteps`]) after this many predictor steps.
    pub max_steps: usize,
    /// Where `lambda` starts (1 in Algorithm 1).
    pub lambda_start: f64,
    /// The `lambda` the trace terminates at (0 in Algorithm 1).
    pub lambda_target: f64,
    /// Optional box `[lo, hi]` for `x`; leaving it ends the trace ([`TraceEnd::LeftBounds`]).
    pub x_bounds: Option<(Vec<f64>, Vec<f64>)>,
    /// Keep the direction of travel when the orientation determinant (2.5) changes sign
    /// between two steps (a simple bifurcation point was crossed), and record it. Without
    /// this, (2.5) turns the trace back at every bifurcation point.
    pub follow_bifurcations: bool,
}

impl Default for TraceOptions {
    fn default() -> Self {
        Self {
            step: 0.1,
            eps_p: 1e-2,
            newton: NewtonOptions::default(),
            shrink: 0.9,
            min_alpha: 1e-9,
            max_steps: 10_000,
            lambda_start: 1.0,
            lambda_target: 0.0,
            x_bounds: None,
            follow_bifurcations: true,
        }
    }
}

/// Where the orientation determinant (2.5) changed sign: between two consecutive corrected
/// points of a trace.
#[derive(Debug, Clone, PartialEq)]
pub struct Bifurcation {
    /// The corrected point before the sign change.
    pub before: DVector<f64>,
    /// The corrected point after it.
    pub after: DVector<f64>,
}

impl Bifurcation {
    /// The midpoint of the two points, an estimate of the bifurcation point.
    pub fn estimate(&self) -> DVector<f64> {
        (&self.before + &self.after) * 0.5
    }
}

/// How a trace ended.
#[derive(Debug, Clone, PartialEq)]
pub enum TraceEnd {
    /// The predictor crossed `lambda_target`; `x` is the termination interpolation
    /// `beta x_pred + (1 - beta) x` with `beta = (lambda - target) / (lambda - lambda_pred)`.
    Root {
        /// The interpolated root of `H(., lambda_target)`.
        x: DVector<f64>,
        /// The interpolation weight.
        beta: f64,
    },
    /// The predictor went past `lambda_start` (the curve turned back).
    LeftInterval {
        /// The predicted point outside the interval.
        u: DVector<f64>,
    },
    /// The predictor left the box `x_bounds`.
    LeftBounds {
        /// The predicted point outside the box.
        u: DVector<f64>,
    },
    /// `max_steps` predictor steps were done.
    MaxSteps,
}

/// The points Algorithm 1 visited.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// `u` after every corrector step, starting with the corrected initial guess.
    pub corrected: Vec<DVector<f64>>,
    /// `u_pred` after every accepted predictor step (one fewer than or as many as
    /// `corrected`).
    pub predicted: Vec<DVector<f64>>,
    /// The step fractions `alpha` of the accepted predictor steps.
    pub alphas: Vec<f64>,
    /// Sign changes of the orientation determinant (2.5) along the trace.
    pub bifurcations: Vec<Bifurcation>,
    /// How the trace ended.
    pub end: TraceEnd,
}

fn lambda_of(u: &DVector<f64>) -> f64 {
    u[u.len() - 1]
}

fn outside(u: &DVector<f64>, bounds: &Option<(Vec<f64>, Vec<f64>)>) -> bool {
    bounds
        .as_ref()
        .is_some_and(|(lo, hi)| (0..u.len() - 1).any(|i| u[i] < lo[i] || u[i] > hi[i]))
}

/// Algorithm 1 of the thesis: from `u = [x0 lambda_start]`, alternate a Newton corrector
/// (2.1) with a tangent predictor `u_pred = u + alpha h t` (2.3 to 2.5, `alpha` shrunk by
/// 0.9 until `|H(u_pred)| <= eps_p`) until `lambda_pred` crosses `lambda_target`, then
/// return the interpolation between `x` and `x_pred` at `lambda_target`.
///
/// (2.5) fixes one of the two directions along the curve; which one depends on the sign of
/// `H'`, so the sign is chosen once at the start such that `lambda` first moves towards
/// `lambda_target`, and kept afterwards (see [`TraceOptions::follow_bifurcations`]).
pub fn trace<H: Homotopy>(
    homotopy: &H,
    x0: &DVector<f64>,
    options: &TraceOptions,
) -> Result<Trace, ContinuationError> {
    let n = homotopy.dim();
    let mut u = DVector::zeros(n + 1);
    u.rows_mut(0, n).copy_from(x0);
    u[n] = options.lambda_start;
    let heading = (options.lambda_target - options.lambda_start).signum();
    let mut corrected = Vec::new();
    let mut predicted = Vec::new();
    let mut alphas = Vec::new();
    let mut bifurcations = Vec::new();
    let mut orientation = 0.0;
    let mut previous_t: Option<DVector<f64>> = None;
    for _ in 0..options.max_steps {
        // Corrector step: Newton (2.1) on u, with the pseudo-inverse of the n x (n+1) H'(u).
        let outcome = newton(
            |v| homotopy.value(v),
            |v| homotopy.jacobian(v),
            &u,
            &options.newton,
        )?;
        u = outcome.x;
        corrected.push(u.clone());
        // Predictor step: the tangent from the QR factorisation.
        let jac: DMatrix<f64> = homotopy.jacobian(&u);
        let t_det = tangent(&jac)?;
        if orientation == 0.0 {
            orientation = if t_det[n] * heading < 0.0 { -1.0 } else { 1.0 };
        }
        let mut t = &t_det * orientation;
        if let Some(prev_t) = &previous_t
            && options.follow_bifurcations
            && t.dot(prev_t) < 0.0
        {
            // det([H'; t^T]) changed sign between the last two points: a bifurcation.
            orientation = -orientation;
            t = -t;
            let len = corrected.len();
            bifurcations.push(Bifurcation {
                before: corrected[len - 2].clone(),
                after: corrected[len - 1].clone(),
            });
        }
        let mut alpha = 1.0;
        let mut u_pred = &u + &t * (alpha * options.step);
        while homotopy.value(&u_pred).norm() > options.eps_p {
            alpha *= options.shrink;
            if alpha < options.min_alpha {
                return Err(ContinuationError::StepSizeUnderflow {
                    alpha,
                    point: u.as_slice().to_vec(),
                    eps_p: options.eps_p,
                });
            }
            u_pred = &u + &t * (alpha * options.step);
        }
        predicted.push(u_pred.clone());
        alphas.push(alpha);
        previous_t = Some(t);
        // Termination handling.
        let (lambda, lambda_pred) = (lambda_of(&u), lambda_of(&u_pred));
        if (lambda_pred - options.lambda_target) * heading >= 0.0 {
            let beta = (lambda - options.lambda_target) / (lambda - lambda_pred);
            let x = u_pred.rows(0, n) * beta + u.rows(0, n) * (1.0 - beta);
            return Ok(Trace {
                corrected,
                predicted,
                alphas,
                bifurcations,
                end: TraceEnd::Root { x, beta },
            });
        }
        if (lambda_pred - options.lambda_start) * heading < 0.0 {
            return Ok(Trace {
                corrected,
                predicted,
                alphas,
                bifurcations,
                end: TraceEnd::LeftInterval { u: u_pred },
            });
        }
        if outside(&u_pred, &options.x_bounds) {
            return Ok(Trace {
                corrected,
                predicted,
                alphas,
                bifurcations,
                end: TraceEnd::LeftBounds { u: u_pred },
            });
        }
        u = u_pred;
    }
    Ok(Trace {
        corrected,
        predicted,
        alphas,
        bifurcations,
        end: TraceEnd::MaxSteps,
    })
}

/// Plain Newton (2.1) on `x -> H(x, lambda)` for a fixed `lambda`, with the `n x n` part of
/// the Jacobian.
pub fn newton_in_x<H: Homotopy>(
    homotopy: &H,
    x0: &DVector<f64>,
    lambda: f64,
    options: &NewtonOptions,
) -> Result<super::NewtonOutcome, ContinuationError> {
    let n = homotopy.dim();
    let with_lambda = |x: &DVector<f64>| {
        let mut u = DVector::zeros(n + 1);
        u.rows_mut(0, n).copy_from(x);
        u[n] = lambda;
        u
    };
    newton(
        |x| homotopy.value(&with_lambda(x)),
        |x| {
            homotopy
                .jacobian(&with_lambda(x))
                .columns(0, n)
                .into_owned()
        },
        x0,
        options,
    )
}

/// The points the naive scheme visited.
#[derive(Debug, Clone, PartialEq)]
pub struct NaiveTrace {
    /// `[x lambda]` after each successful corrector, starting with the first `lambda`.
    pub corrected: Vec<DVector<f64>>,
    /// `[x_prev lambda]`: the naive prediction "the root does not move".
    pub predicted: Vec<DVector<f64>>,
    /// The `lambda` at which the corrector failed, and why; `None` if it reached the end.
    pub failure: Option<(f64, ContinuationError)>,
}

/// The naive predictor-corrector of thesis section 2: for each `lambda` of `lambdas` in
/// turn, Newton (2.1) on `H(., lambda)` from the previous root ("assumes no change in
/// position"). Stops at the first failing corrector.
pub fn naive_continuation<H: Homotopy>(
    homotopy: &H,
    x0: &DVector<f64>,
    lambdas: &[f64],
    options: &NewtonOptions,
) -> NaiveTrace {
    let n = homotopy.dim();
    let mut x = x0.clone();
    let mut corrected = Vec::new();
    let mut predicted = Vec::new();
    let stack = |x: &DVector<f64>, l: f64| {
        let mut u = DVector::zeros(n + 1);
        u.rows_mut(0, n).copy_from(x);
        u[n] = l;
        u
    };
    for &lambda in lambdas {
        if !corrected.is_empty() {
            predicted.push(stack(&x, lambda));
        }
        match newton_in_x(homotopy, &x, lambda, options) {
            Ok(outcome) => {
                x = outcome.x;
                corrected.push(stack(&x, lambda));
            }
            Err(e) => {
                return NaiveTrace {
                    corrected,
                    predicted,
                    failure: Some((lambda, e)),
                };
            }
        }
    }
    NaiveTrace {
        corrected,
        predicted,
        failure: None,
    }
}

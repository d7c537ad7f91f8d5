//! A small unconstrained minimiser used as the corrector of the sensitivity predictor.

use nalgebra::{DMatrix, DVector};

use super::SensitivityError;

/// Settings of [`minimize`].
#[derive(Debug, Clone, Copy)]
pub struct MinimizeOptions {
    /// Converged once `|grad f| <= gradient_tolerance`; typical 1e-12.
    pub gradient_tolerance: f64,
    /// Give up after this many iterations; typical 200.
    pub max_iterations: usize,
}

impl Default for MinimizeOptions {
    fn default() -> Self {
        Self {
            gradient_tolerance: 1e-12,
            max_iterations: 200,
        }
    }
}

/// A strict local minimum found by [`minimize`].
#[derive(Debug, Clone, PartialEq)]
pub struct MinimizeOutcome {
    /// The minimiser.
    pub theta: DVector<f64>,
    /// `f` there.
    pub value: f64,
    /// Iterations used.
    pub iterations: usize,
}

/// Minimises `f` from `theta0` by Newton steps where the Hessian is positive definite and
/// steepest-descent steps elsewhere, both with Armijo backtracking. Succeeds only at a
/// strict local minimum (`grad f = 0`, Hessian positive definite); a stationary point with
/// a singular or indefinite Hessian, such as the flat outside of the quartic of section
/// 3.1, is reported as [`SensitivityError::MinimizationFailed`] (the thesis' "the gradient
/// became zero and hence the optimisation failed").
pub fn minimize(
    f: impl Fn(&DVector<f64>) -> f64,
    gradient: impl Fn(&DVector<f64>) -> DVector<f64>,
    hessian: impl Fn(&DVector<f64>) -> DMatrix<f64>,
    theta0: &DVector<f64>,
    c: &DVector<f64>,
    options: &MinimizeOptions,
) -> Result<MinimizeOutcome, SensitivityError> {
    let fail = |theta: &DVector<f64>, g: f64, reason: &str| SensitivityError::MinimizationFailed {
        c: c.as_slice().to_vec(),
        theta: theta.as_slice().to_vec(),
        gradient_norm: g,
        reason: reason.to_string(),
    };
    let mut theta = theta0.clone();
    for iteration in 0..=options.max_iterations {
        let g = gradient(&theta);
        let h = hessian(&theta);
        let gn = g.norm();
        let h_sym = (&h + h.transpose()) * 0.5;
        let min_eig = h_sym.clone().symmetric_eigenvalues().min();
        let scale = h_sym.abs().max().max(1e-300);
        let positive_definite = min_eig > 1e-12 * scale;
        if !gn.is_finite() {
            return Err(fail(&theta, gn, "non-finite gradient"));
        }
        if gn <= options.gradient_tolerance {
            if positive_definite {
                return Ok(MinimizeOutcome {
                    value: f(&theta),
                    theta,
                    iterations: iteration,
                });
            }
            return Err(fail(
                &theta,
                gn,
                &format!(
                    "the gradient vanishes but the Hessian is not positive definite \
                     (smallest eigenvalue {min_eig:e})"
                ),
            ));
        }
        if iteration == options.max_iterations {
            return Err(fail(&theta, gn, "no convergence"));
        }
        let direction = if positive_definite {
            h_sym
                .cholesky()
                .map(|ch| -ch.solve(&g))
                .unwrap_or_else(|| -g.clone())
        } else {
            -g.clone()
        };
        let f0 = f(&theta);
        let slope = g.dot(&direction);
        let mut t = 1.0;
        loop {
            let candidate = &theta + &direction * t;
            if f(&candidate) <= f0 + 1e-4 * t * slope {
                theta = candidate;
                break;
            }
            t *= 0.5;
            if t < 1e-30 {
                return Err(fail(&theta, gn, "line search found no descent"));
            }
        }
    }
    unreachable!("the loop returns at max_iterations")
}

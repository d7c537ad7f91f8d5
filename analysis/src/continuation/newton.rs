//! The Newton method with the Moore-Penrose pseudo-inverse (2.1).

use nalgebra::{DMatrix, DVector};

use super::ContinuationError;

/// Settings of the Newton method (2.1).
#[derive(Debug, Clone, Copy)]
pub struct NewtonOptions {
    /// Stop once `|F(x)| <= tolerance` (the `epsilon_n` of Algorithm 1); typical 1e-10.
    pub tolerance: f64,
    /// Give up after this many iterations; typical 50.
    pub max_iterations: usize,
    /// Singular values at or below this count as zero when forming the pseudo-inverse and
    /// judging the rank; typical 1e-12.
    pub singular_tolerance: f64,
}

impl Default for NewtonOptions {
    fn default() -> Self {
        Self {
            tolerance: 1e-10,
            max_iterations: 50,
            singular_tolerance: 1e-12,
        }
    }
}

/// A converged Newton run.
#[derive(Debug, Clone, PartialEq)]
pub struct NewtonOutcome {
    /// The root found.
    pub x: DVector<f64>,
    /// The iterations used.
    pub iterations: usize,
    /// `|F(x)|` at the root.
    pub residual: f64,
}

/// One step of (2.1): `-F'(x)^+ F(x)`, with `F'(x)^+` the Moore-Penrose pseudo-inverse from
/// an SVD. Fails with [`ContinuationError::SingularJacobian`] when the Jacobian has fewer
/// non-zero singular values than rows, i.e. when (2.1) cannot reduce every component of `F`.
pub fn newton_step(
    jacobian: &DMatrix<f64>,
    value: &DVector<f64>,
    point: &DVector<f64>,
    iteration: usize,
    singular_tolerance: f64,
) -> Result<DVector<f64>, ContinuationError> {
    if jacobian.iter().chain(value.iter()).any(|v| !v.is_finite()) {
        return Err(ContinuationError::NonFinite {
            point: point.as_slice().to_vec(),
        });
    }
    let svd = jacobian.clone().svd(true, true);
    let rank = svd
        .singular_values
        .iter()
        .filter(|&&s| s > singular_tolerance)
        .count();
    if rank < jacobian.nrows() {
        return Err(ContinuationError::SingularJacobian {
            iteration,
            point: point.as_slice().to_vec(),
            singular_values: svd.singular_values.as_slice().to_vec(),
        });
    }
    let pinv = svd.pseudo_inverse(singular_tolerance).map_err(|_| {
        ContinuationError::SingularJacobian {
            iteration,
            point: point.as_slice().to_vec(),
            singular_values: jacobian.singular_values().as_slice().to_vec(),
        }
    })?;
    Ok(-(pinv * value))
}

/// The Newton method (2.1) `x_(i+1) = x_i - F'(x_i)^+ F(x_i)` from `x0` until
/// `|F(x)| <= options.tolerance`.
pub fn newton(
    value: impl Fn(&DVector<f64>) -> DVector<f64>,
    jacobian: impl Fn(&DVector<f64>) -> DMatrix<f64>,
    x0: &DVector<f64>,
    options: &NewtonOptions,
) -> Result<NewtonOutcome, ContinuationError> {
    let mut x = x0.clone();
    for iteration in 0..=options.max_iterations {
        let f = value(&x);
        let residual = f.norm();
        if !residual.is_finite() {
            return Err(ContinuationError::NonFinite {
                point: x.as_slice().to_vec(),
            });
        }
        if residual <= options.tolerance {
            return Ok(NewtonOutcome {
                x,
                iterations: iteration,
                residual,
            });
        }
        if iteration == options.max_iterations {
            return Err(ContinuationError::NoConvergence {
                iterations: iteration,
                residual,
                point: x.as_slice().to_vec(),
            });
        }
        let step = newton_step(&jacobian(&x), &f, &x, iteration, options.singular_tolerance)?;
        x += step;
    }
    unreachable!("the loop returns at iteration == max_iterations")
}

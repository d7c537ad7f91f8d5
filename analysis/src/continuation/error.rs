//! The ways a Newton corrector or a trace can fail, with the numbers that show why.

/// An error of the Newton method (2.1), the tangent (2.3 to 2.5) or Algorithm 1.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ContinuationError {
    /// The Jacobian has lower rank than the number of equations, so (2.1) has no step.
    #[error(
        "singular Jacobian at {point:?} (iteration {iteration}): singular values {singular_values:?}"
    )]
    SingularJacobian {
        /// The Newton iteration at which it happened (0 for the starting point).
        iteration: usize,
        /// The point `x` or `u = [x lambda]`.
        point: Vec<f64>,
        /// All singular values of the Jacobian.
        singular_values: Vec<f64>,
    },
    /// The Newton method did not reach the requested residual.
    #[error("Newton did not converge in {iterations} iterations: |F| = {residual:e} at {point:?}")]
    NoConvergence {
        /// Iterations done.
        iterations: usize,
        /// The residual norm at the last iterate.
        residual: f64,
        /// The last iterate.
        point: Vec<f64>,
    },
    /// A value or a Jacobian entry became NaN or infinite.
    #[error("non-finite value at {point:?}")]
    NonFinite {
        /// The point where it happened.
        point: Vec<f64>,
    },
    /// The Jacobian of a homotopy does not have the shape m x (m + 1) the tangent needs.
    #[error("tangent needs an m x (m + 1) Jacobian, got {rows} x {cols}")]
    JacobianShape {
        /// Rows of the Jacobian.
        rows: usize,
        /// Columns of the Jacobian.
        cols: usize,
    },
    /// Algorithm 1 shrank the predictor step below the allowed minimum without meeting the
    /// allowed prediction error.
    #[error(
        "predictor step shrank to alpha = {alpha:e} at {point:?} without |H(u_pred)| <= {eps_p}"
    )]
    StepSizeUnderflow {
        /// The last step fraction tried.
        alpha: f64,
        /// The point `u` the step started from.
        point: Vec<f64>,
        /// The allowed prediction error.
        eps_p: f64,
    },
}

//! Why a sensitivity (3.2) or a corrector could not be computed.

/// An error of the KKT sensitivity (3.2) or of the minimiser.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SensitivityError {
    /// The gradients of the equality and active inequality constraints are linearly
    /// dependent (LICQ of appendix A.1 fails).
    #[error(
        "LICQ fails: {active} active constraint gradients span only rank {rank} \
         (singular values {singular_values:?})"
    )]
    Licq {
        /// Equality plus active inequality constraints.
        active: usize,
        /// The rank of their gradients.
        rank: usize,
        /// The singular values of the stacked gradients.
        singular_values: Vec<f64>,
    },
    /// The Hessian of the Lagrangian is not positive definite on the kernel of the active
    /// constraint gradients (strict second-order conditions of appendix A.1 fail).
    #[error(
        "strict second-order conditions fail: smallest reduced-Hessian eigenvalue {min_eigenvalue:e}"
    )]
    SecondOrder {
        /// The smallest eigenvalue of `Z^T Hess_L Z`.
        min_eigenvalue: f64,
    },
    /// An active inequality has a zero multiplier, or a multiplier is negative: (3.2)
    /// needs strict complementarity.
    #[error(
        "inequality {index}: g = {value:e} with multiplier {multiplier:e} is not strictly complementary"
    )]
    Complementarity {
        /// The inequality.
        index: usize,
        /// Its multiplier.
        multiplier: f64,
        /// Its value `g_i`.
        value: f64,
    },
    /// The point does not satisfy stationarity `grad_theta L = 0`.
    #[error("not a KKT point: |grad_theta L| = {gradient_norm:e}")]
    NotStationary {
        /// The norm of the Lagrangian gradient.
        gradient_norm: f64,
    },
    /// The KKT matrix of (3.2) could not be inverted.
    #[error("the {size} x {size} KKT matrix of (3.2) is singular")]
    SingularKkt {
        /// Its size.
        size: usize,
    },
    /// The minimiser stopped at a point that is not a strict local minimum.
    #[error(
        "minimisation at c = {c:?} failed at theta = {theta:?} (|grad| = {gradient_norm:e}): {reason}"
    )]
    MinimizationFailed {
        /// The parameter.
        c: Vec<f64>,
        /// The last iterate.
        theta: Vec<f64>,
        /// The gradient norm there.
        gradient_norm: f64,
        /// What went wrong.
        reason: String,
    },
    /// The noise scale of a simulation is negative or not finite.
    #[error("invalid noise standard deviation {sigma}")]
    InvalidNoise {
        /// The rejected standard deviation.
        sigma: f64,
    },
}

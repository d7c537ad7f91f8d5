//! Errors of the learning math.

/// An error of the numerical core, with the numbers that explain it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MathError {
    /// Mismatched dimensions.
    #[error("shape mismatch: {0}")]
    Shape(String),
    /// A matrix that must be positive definite is not.
    #[error("{0}")]
    NotPositiveDefinite(String),
    /// The dual minimisation did not converge.
    #[error(
        "dual minimisation failed after {iterations} steps of its last stage: {reason} \
         (dual value {value:e}, gradient max-norm {grad_norm:e}, eta_p {eta_p:e}, eta_mu {eta_mu:?})"
    )]
    DualFailed {
        /// Steps (Newton steps or L-BFGS iterations) of the stage that failed.
        iterations: usize,
        /// Why it stopped.
        reason: String,
        /// Dual value at the last iterate.
        value: f64,
        /// Max-norm of the projected gradient at the last iterate.
        grad_norm: f64,
        /// eta (C-REPS) or eta_p (SPRL) at the last iterate.
        eta_p: f64,
        /// eta_mu (SPRL only).
        eta_mu: Option<f64>,
    },
    /// A feature configuration does not fit the context.
    #[error("shape mismatch: {0}")]
    Features(#[from] crate::features::FeatureError),
    /// A solved dual whose weights exceed their KL bound (thesis (4.3) or (4.12)).
    #[error(
        "the dual's {term} weights have KL {kl:e} over their bound epsilon {epsilon} \
         (temperature {temperature:e}, after {iterations} steps)"
    )]
    BoundViolated {
        /// `policy` or `context`.
        term: &'static str,
        /// `KL(w || uniform)` of the weights.
        kl: f64,
        /// The bound.
        epsilon: f64,
        /// The term's temperature (`eta_p`, or `alpha + eta_mu`).
        temperature: f64,
        /// Minimiser steps taken.
        iterations: usize,
    },
    /// Input data are not usable (NaN rewards, empty batches...).
    #[error("invalid data: {0}")]
    InvalidData(String),
}

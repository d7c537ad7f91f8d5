//! The dual step of chapter 7's two variants of SPRL inside the update role
//! ([`crate::roles::UpdateRole`]): where SPRL solves (4.15) at `alpha = tau(i)`,
//! `sprl-kl-bound` solves the KL-bounded target's dual at the threshold `kappa_i` and
//! `sprl-wasserstein` the A.7 dual at its penalty weight. Everything around it (buffer,
//! refits, summary, transports, bags) is SPRL's (docs/extensions.md).

use nalgebra::DMatrix;

use crate::dual::{DualSolution, TargetBoundDual, WassersteinDual, WassersteinSolution};
use crate::error::MathError;
use crate::features::Features;
use crate::gaussian::Gaussian;
use crate::threshold::TargetBoundParams;
use crate::wasserstein::{WassersteinParams, distances, gaussian_w2, target_samples};

/// What a variant carries from one update to the next, besides the SPRL solution: the
/// start of its next solve.
#[derive(Debug, Clone)]
pub(crate) enum ExtensionState {
    /// The target multiplier `eta_t` of the last `sprl-kl-bound` update.
    Multiplier(f64),
    /// The last `sprl-wasserstein` solution.
    Plan(Box<WassersteinSolution>),
}

/// The samples and settings of one update's dual.
pub(crate) struct DualInputs<'a> {
    pub(crate) iteration: i64,
    pub(crate) rewards: &'a [f64],
    pub(crate) phi: &'a DMatrix<f64>,
    pub(crate) contexts: &'a [&'a [f64]],
    /// `log mu(c_i) - log mu~_i(c_i)`.
    pub(crate) log_ratio: &'a [f64],
    /// `mean_i (log mu~_i(c_i) - log mu(c_i))`, the automatic schedules' KL estimate.
    pub(crate) kl_estimate: f64,
    pub(crate) buffer_mean_reward: f64,
    pub(crate) epsilon: f64,
    pub(crate) value_ridge: f64,
    pub(crate) last_dual: Option<&'a DualSolution>,
    pub(crate) last: Option<&'a ExtensionState>,
}

/// A variant's dual step: the `alpha` the metrics report (`eta_t` for `sprl-kl-bound`, the
/// penalty weight for `sprl-wasserstein`), the solution the refits use, and the state for
/// the next update.
pub(crate) struct ExtensionStep {
    pub(crate) alpha: f64,
    pub(crate) dual: DualSolution,
    pub(crate) state: ExtensionState,
}

/// `sprl-kl-bound`: the threshold of iteration `i`, then [`TargetBoundDual::solve_from`].
pub(crate) fn kl_bound_step(
    params: &TargetBoundParams,
    inputs: &DualInputs,
) -> Result<ExtensionStep, MathError> {
    let kappa = params
        .threshold
        .threshold(inputs.iteration, inputs.kl_estimate);
    let dual = TargetBoundDual::new(
        inputs.rewards,
        inputs.phi,
        inputs.log_ratio,
        kappa,
        params.multiplier_cap,
        inputs.epsilon,
        inputs.value_ridge,
    )?;
    let warm_multiplier = match inputs.last {
        Some(ExtensionState::Multiplier(m)) => Some(*m),
        _ => None,
    };
    let sol = dual.solve_from(inputs.last_dual, warm_multiplier)?;
    Ok(ExtensionStep {
        alpha: sol.multiplier,
        dual: sol.dual,
        state: ExtensionState::Multiplier(sol.multiplier),
    })
}

/// The context distributions and the random key of one `sprl-wasserstein` update.
pub(crate) struct PlanInputs<'a> {
    pub(crate) target: &'a Gaussian,
    pub(crate) current: &'a Gaussian,
    pub(crate) value_features: &'a Features,
    pub(crate) bounds: (&'a [f64], &'a [f64]),
    pub(crate) retries: usize,
    pub(crate) seed: u64,
}

/// `sprl-wasserstein`: the penalty weight of iteration `i` (the automatic rule divides by
/// [`gaussian_w2`] of `mu~_i` and `mu`), the target samples of the update, their
/// distances to the buffer's contexts, then [`WassersteinDual::solve_from`].
pub(crate) fn wasserstein_step(
    params: &WassersteinParams,
    inputs: &DualInputs,
    plan: &PlanInputs,
) -> Result<ExtensionStep, MathError> {
    let (lower, upper) = plan.bounds;
    let w_estimate = gaussian_w2(plan.current, plan.target, lower, upper);
    let alpha = params
        .alpha
        .alpha(inputs.iteration, inputs.buffer_mean_reward, w_estimate);
    let c2 = target_samples(
        plan.target,
        params.target_samples,
        plan.bounds,
        plan.retries,
        plan.seed,
        inputs.iteration,
    );
    let psi = plan.value_features.matrix(c2.iter().map(Vec::as_slice));
    let d = distances(inputs.contexts, &c2, lower, upper);
    let dual = WassersteinDual::new(
        inputs.rewards,
        inputs.phi,
        &psi,
        &d,
        alpha,
        inputs.epsilon,
        params.epsilon_gamma,
        inputs.value_ridge,
    )?;
    let warm = match inputs.last {
        Some(ExtensionState::Plan(p)) => Some(p.as_ref()),
        _ => None,
    };
    let sol = dual.solve_from(warm)?;
    Ok(ExtensionStep {
        alpha,
        dual: sol.dual.clone(),
        state: ExtensionState::Plan(Box::new(sol)),
    })
}

//! Refitting the policy and the context distribution from weighted samples.
//!
//! Two modes, selectable per setting:
//! - [`RefitMode::Plain`]: weighted linear regression for the policy and weighted maximum
//!   likelihood for the context distribution (thesis ch. 5 and Algorithm 2);
//! - [`RefitMode::KlBounded`]: the fits of appendix A.6, which interpolate the weighted fit
//!   with the old distribution through a multiplier `eta` so that the KL divergence from the
//!   old to the new distribution stays within `epsilon`. `eta = 0` when the plain fit already
//!   satisfies the bound; otherwise the smallest `eta` that does is found by bracketing
//!   (1, 10, 100) and bisection, as in the authors' code.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::config::RefitMode;
use crate::error::MathError;
use crate::gaussian::{Gaussian, cholesky};
use crate::policy::LinearGaussianPolicy;
use crate::tr_mul::tr_mul;

/// The largest interpolation multiplier tried; if even it violates the bound, it is used
/// and [`RefitOutcome::capped`] says so (the authors' `max_eta`).
pub const MAX_REFIT_ETA: f64 = 100.0;

/// What a refit did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RefitOutcome {
    /// The multiplier `eta` of appendix A.6 (0 for a plain fit).
    pub eta: f64,
    /// The KL divergence from the old to the new distribution(s) (the bounded quantity).
    pub kl: f64,
    /// True when even [`MAX_REFIT_ETA`] could not bring the KL within the bound.
    pub capped: bool,
}

/// The Gaussian of appendix A.6 for multiplier `eta`:
/// `mu = (sum w x + eta mu~) / (sum w + eta)`,
/// `Sigma = (sum w (x - mu)(x - mu)^T + eta (Sigma~ + (mu - mu~)(mu - mu~)^T)) / (sum w + eta)`.
/// With `eta = 0` (or no reference) this is weighted maximum likelihood.
pub fn fit_gaussian_eta(
    samples: &[DVector<f64>],
    weights: &[f64],
    reference: Option<&Gaussian>,
    eta: f64,
) -> Result<Gaussian, MathError> {
    check_weights(weights, samples.len())?;
    let d = samples
        .first()
        .map(DVector::len)
        .ok_or_else(|| MathError::InvalidData("no samples to fit".into()))?;
    let eta = if reference.is_some() { eta } else { 0.0 };
    let w_sum: f64 = weights.iter().sum();
    let mut mean = DVector::zeros(d);
    for (x, w) in samples.iter().zip(weights) {
        mean.axpy(*w, x, 1.0);
    }
    if let Some(r) = reference {
        mean.axpy(eta, r.mean(), 1.0);
    }
    mean /= w_sum + eta;
    let mut cov = DMatrix::zeros(d, d);
    // one buffer for every sample's `x - mu`
    let mut diff = DVector::zeros(d);
    for (x, w) in samples.iter().zip(weights) {
        diff.copy_from(x);
        diff -= &mean;
        cov.ger(*w, &diff, &diff, 1.0);
    }
    if let Some(r) = reference {
        let diff = &mean - r.mean();
        cov += r.covariance() * eta;
        cov.ger(eta, &diff, &diff, 1.0);
    }
    cov /= w_sum + eta;
    Gaussian::new(mean, cov)
}

/// Multiplies row `i` of `m` by `factors[i]`, column by column (the matrix's order in
/// memory).
fn scale_rows(m: &mut DMatrix<f64>, factors: &[f64]) {
    let n = m.nrows();
    for column in m.as_mut_slice().chunks_exact_mut(n.max(1)) {
        for (v, f) in column.iter_mut().zip(factors) {
            *v *= f;
        }
    }
}

fn check_weights(weights: &[f64], n: usize) -> Result<(), MathError> {
    if weights.len() != n {
        return Err(MathError::Shape(format!(
            "{} weights for {n} samples",
            weights.len()
        )));
    }
    if let Some((i, w)) = weights
        .iter()
        .enumerate()
        .find(|(_, w)| !(w.is_finite() && **w >= 0.0))
    {
        return Err(MathError::InvalidData(format!("weight {i} is {w}")));
    }
    if weights.iter().sum::<f64>() <= 0.0 {
        return Err(MathError::InvalidData("all weights are zero".into()));
    }
    Ok(())
}

/// The samples a policy is refitted from: contexts' features, parameters and the old
/// policy's mean in each sample's context.
#[derive(Debug, Clone)]
pub struct PolicySamples {
    /// `N x F` policy features `phi_pi(c_i)`.
    pub features: DMatrix<f64>,
    /// `N x D` parameters `theta_i`.
    pub thetas: DMatrix<f64>,
    /// `N x D` old means `A~ phi_pi(c_i)`.
    pub old_means: DMatrix<f64>,
    /// `F x F` feature Gram matrix `sum_i phi_pi(c_i) phi_pi(c_i)^T`.
    pub feature_gram: DMatrix<f64>,
}

impl PolicySamples {
    /// Collects the samples for refitting `old`.
    pub fn new(old: &LinearGaussianPolicy, contexts: &[&[f64]], thetas: &[&[f64]]) -> Self {
        let features = old.features().matrix(contexts.iter().copied());
        let d = old.theta_dim();
        let n = thetas.len();
        let thetas = DMatrix::from_fn(n, d, |i, j| thetas[i][j]);
        let old_means = &features * old.mean_weights().transpose();
        let feature_gram = tr_mul(&features, &features);
        Self {
            features,
            thetas,
            old_means,
            feature_gram,
        }
    }
}

/// The policy of appendix A.6 for multiplier `eta`:
/// `A = [sum (w_i theta_i + eta/N A~ phi_i) phi_i^T] [sum (w_i + eta/N) phi_i phi_i^T + ridge I]^-1`,
/// `Sigma = (sum w_i r_i r_i^T + eta (Sigma~ + 1/N sum (A - A~) phi_i phi_i^T (A - A~)^T)) / (sum w + eta)`
/// with residuals `r_i = theta_i - A phi_i`. With `eta = 0` this is weighted linear
/// regression with a small ridge (thesis ch. 5). Computed over the samples, so that the
/// residuals' covariance is a sum of squares (positive semi-definite in floating point too);
/// the bisection over `eta` uses the same fit from sufficient statistics (`PolicyStats`).
pub fn fit_policy_eta(
    old: &LinearGaussianPolicy,
    samples: &PolicySamples,
    weights: &[f64],
    eta: f64,
    ridge: f64,
) -> Result<LinearGaussianPolicy, MathError> {
    let n = samples.thetas.nrows();
    check_weights(weights, n)?;
    let f = samples.features.ncols();
    let per = eta / n as f64;
    let w_sum: f64 = weights.iter().sum();
    // Gram matrix with weights (w_i + eta / N).
    let mut scaled = samples.features.clone();
    let roots: Vec<f64> = weights.iter().map(|w| (w + per).sqrt()).collect();
    scale_rows(&mut scaled, &roots);
    let mut gram = tr_mul(&scaled, &scaled);
    for j in 0..f {
        gram[(j, j)] += ridge;
    }
    // Right-hand side: phi^T (diag(w) Theta + eta/N M~).
    let mut target = samples.old_means.clone() * per;
    for (column, thetas) in target
        .as_mut_slice()
        .chunks_exact_mut(n.max(1))
        .zip(samples.thetas.as_slice().chunks_exact(n.max(1)))
    {
        for ((t, theta), w) in column.iter_mut().zip(thetas).zip(weights) {
            *t += theta * w;
        }
    }
    let rhs = tr_mul(&samples.features, &target);
    let chol = cholesky(&gram, "policy regression Gram matrix")?;
    let a_t = chol.solve(&rhs); // F x D
    let new_means = &samples.features * &a_t;
    let mut resid = &samples.thetas - &new_means;
    let roots: Vec<f64> = weights.iter().map(|w| w.sqrt()).collect();
    scale_rows(&mut resid, &roots);
    let mut cov = tr_mul(&resid, &resid);
    if eta > 0.0 {
        // sum_i (A - A~) phi_i phi_i^T (A - A~)^T = dA G dA^T with G the feature Gram matrix.
        let d_a = a_t.transpose() - old.mean_weights();
        let shift = &d_a * &samples.feature_gram * d_a.transpose();
        cov += (old.covariance() + shift / n as f64) * eta;
    }
    cov /= w_sum + eta;
    LinearGaussianPolicy::new(old.features().clone(), a_t.transpose(), cov)
}

/// The weighted sufficient statistics of the policy fit of appendix A.6 ([`fit_policy_eta`])
/// for one set of weights, for the KL of the fit at each `eta` a bisection tries. With
/// `e_i = theta_i - A~ phi_i` the samples' offsets from the old mean:
/// `S_ff = sum w_i phi_i phi_i^T`, `S_fe = sum w_i phi_i e_i^T`,
/// `S_ee = sum w_i e_i e_i^T` and `sum w_i`. Every fit is a function of these, the old
/// policy and the feature Gram matrix `G`, so the bisection over `eta` of a KL-bounded refit
/// makes no pass over the samples.
///
/// Derivation: with `M = S_ff + (eta/N) G + ridge I`, the normal equations of A.6 are
/// `M A^T = Phi^T (W Theta + (eta/N) Phi A~^T) = S_fe + (S_ff + (eta/N) G) A~^T`, so the
/// change of the mean weights is `dA^T = (A - A~)^T = M^-1 (S_fe - ridge A~^T)`. The
/// residuals are `r_i = e_i - dA phi_i`, hence
/// `sum w_i r_i r_i^T = S_ee - dA S_fe - S_fe^T dA^T + dA S_ff dA^T`. The offsets `e_i` are of
/// the policy's noise scale, so this difference loses no precision to cancellation where
/// `theta` itself is large; but where a direction has no residual at all (a parameter the
/// features fit exactly) rounding can leave it at zero or below, which is why the accepted
/// fit is made over the samples.
#[derive(Debug)]
struct PolicyStats<'a> {
    old: &'a LinearGaussianPolicy,
    samples: &'a PolicySamples,
    s_ff: DMatrix<f64>,
    s_fe: DMatrix<f64>,
    s_ee: DMatrix<f64>,
    w_sum: f64,
}

impl<'a> PolicyStats<'a> {
    fn new(
        old: &'a LinearGaussianPolicy,
        samples: &'a PolicySamples,
        weights: &[f64],
    ) -> Result<Self, MathError> {
        let n = samples.thetas.nrows();
        check_weights(weights, n)?;
        let offsets = &samples.thetas - &samples.old_means;
        let mut weighted_offsets = offsets.clone();
        let mut weighted_features = samples.features.clone();
        scale_rows(&mut weighted_offsets, weights);
        scale_rows(&mut weighted_features, weights);
        Ok(Self {
            old,
            samples,
            s_ff: tr_mul(&samples.features, &weighted_features),
            s_fe: tr_mul(&weighted_features, &offsets),
            s_ee: tr_mul(&offsets, &weighted_offsets),
            w_sum: weights.iter().sum(),
        })
    }

    /// The policy of [`fit_policy_eta`] for multiplier `eta`.
    fn fit(&self, eta: f64, ridge: f64) -> Result<LinearGaussianPolicy, MathError> {
        let n = self.samples.thetas.nrows() as f64;
        let f = self.s_ff.nrows();
        let old_a_t = self.old.mean_weights().transpose();
        let mut m = &self.s_ff + &self.samples.feature_gram * (eta / n);
        for j in 0..f {
            m[(j, j)] += ridge;
        }
        let chol = cholesky(&m, "policy regression Gram matrix")?;
        let d_a = chol.solve(&(&self.s_fe - &old_a_t * ridge)).transpose(); // D x F
        let cross = &d_a * &self.s_fe;
        let mut cov = &self.s_ee - &cross - cross.transpose() + &d_a * &self.s_ff * d_a.transpose();
        if eta > 0.0 {
            // sum_i (A - A~) phi_i phi_i^T (A - A~)^T = dA G dA^T.
            let shift = &d_a * &self.samples.feature_gram * d_a.transpose();
            cov += (self.old.covariance() + shift / n) * eta;
        }
        cov /= self.w_sum + eta;
        LinearGaussianPolicy::new(
            self.old.features().clone(),
            self.old.mean_weights() + d_a,
            cov,
        )
    }
}

/// Mean over the samples of `D_KL(pi_old(.|c_i) || pi_new(.|c_i))` (appendix A.6's policy
/// term of the bound).
pub fn mean_policy_kl(
    old: &LinearGaussianPolicy,
    new: &LinearGaussianPolicy,
    samples: &PolicySamples,
) -> f64 {
    let n = samples.thetas.nrows();
    let d = old.theta_dim() as f64;
    let trace = new.chol().solve(old.covariance()).trace();
    // sum_i d_i^T Sigma^-1 d_i with d_i = (A - A~) phi_i is tr(Sigma^-1 dA G dA^T), G the
    // feature Gram matrix: D x D work instead of D x N.
    let d_a = new.mean_weights() - old.mean_weights();
    let spread = &d_a * &samples.feature_gram * d_a.transpose();
    let maha = new.chol().solve(&spread).trace() / n as f64;
    0.5 * (trace + maha - d + new.log_det() - old.log_det())
}

/// The smallest `eta` (up to a bisection tolerance, erring on the side of the bound) with
/// `kl(eta) <= epsilon`; `kl` is infinite where the fit is degenerate (appendix A.6).
fn ensure_kl(mut kl: impl FnMut(f64) -> f64, epsilon: f64) -> (f64, bool) {
    if kl(0.0) <= epsilon {
        return (0.0, false);
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    while kl(hi) > epsilon {
        if hi >= MAX_REFIT_ETA {
            return (MAX_REFIT_ETA, true);
        }
        lo = hi;
        hi = (hi * 10.0).min(MAX_REFIT_ETA);
    }
    // Bisection to an absolute tolerance of 5e-3 (the authors' xtol); `hi` always
    // satisfies the bound.
    while hi - lo > 5e-3 + 4.0 * f64::EPSILON * hi {
        let mid = 0.5 * (lo + hi);
        if kl(mid) > epsilon {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (hi, false)
}

/// How a refit is made: plain or KL-bounded, the bound, and the ridge of the policy fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefitParams {
    /// Plain or KL-bounded.
    pub mode: RefitMode,
    /// The KL bound `epsilon` of a KL-bounded refit.
    pub epsilon: f64,
    /// Ridge added to the policy's weighted least squares.
    pub ridge: f64,
}

/// The weighted samples of a joint refit: the policy's samples with their weights, and the
/// contexts with theirs (one of each per sample).
#[derive(Debug, Clone, Copy)]
pub struct JointSamples<'a> {
    /// The samples the policy is refitted from.
    pub policy: &'a PolicySamples,
    /// The samples' contexts, the context distribution's samples.
    pub contexts: &'a [DVector<f64>],
    /// The policy weights of the dual.
    pub policy_weights: &'a [f64],
    /// The context weights of the dual.
    pub context_weights: &'a [f64],
}

/// The result of a joint refit.
#[derive(Debug, Clone)]
pub struct JointRefit {
    /// The new policy.
    pub policy: LinearGaussianPolicy,
    /// The new context distribution.
    pub context: Gaussian,
    /// What the refit did.
    pub outcome: RefitOutcome,
}

/// Refits the policy alone (C-REPS): plain, or under `mean_c KL(pi_old || pi_new) <= epsilon`.
pub fn refit_policy(
    old: &LinearGaussianPolicy,
    samples: &PolicySamples,
    weights: &[f64],
    params: RefitParams,
) -> Result<(LinearGaussianPolicy, RefitOutcome), MathError> {
    let RefitParams {
        mode,
        epsilon,
        ridge,
    } = params;
    let (eta, capped) = match mode {
        RefitMode::Plain => (0.0, false),
        RefitMode::KlBounded => {
            let stats = PolicyStats::new(old, samples, weights)?;
            ensure_kl(
                |eta| {
                    stats
                        .fit(eta, ridge)
                        .map_or(f64::INFINITY, |p| mean_policy_kl(old, &p, samples))
                },
                epsilon,
            )
        }
    };
    let policy = fit_policy_eta(old, samples, weights, eta, ridge)?;
    let kl = mean_policy_kl(old, &policy, samples);
    Ok((policy, RefitOutcome { eta, kl, capped }))
}

/// Refits policy and context distribution together (SPRL): plain, or under
/// `KL(mu_old || mu_new) + mean_c KL(pi_old || pi_new) <= epsilon` with one shared `eta`
/// (appendix A.6, the joint bound of the authors' code).
pub fn refit_joint(
    old_policy: &LinearGaussianPolicy,
    old_context: &Gaussian,
    joint: &JointSamples<'_>,
    params: RefitParams,
) -> Result<JointRefit, MathError> {
    let JointSamples {
        policy: samples,
        contexts,
        policy_weights,
        context_weights,
    } = *joint;
    let RefitParams {
        mode,
        epsilon,
        ridge,
    } = params;
    let context_fit = |eta| fit_gaussian_eta(contexts, context_weights, Some(old_context), eta);
    let joint_kl = |p: &LinearGaussianPolicy, g: &Gaussian| {
        mean_policy_kl(old_policy, p, samples) + old_context.kl(g)
    };
    let (eta, capped) = match mode {
        RefitMode::Plain => (0.0, false),
        RefitMode::KlBounded => {
            let stats = PolicyStats::new(old_policy, samples, policy_weights)?;
            ensure_kl(
                |eta| match (stats.fit(eta, ridge), context_fit(eta)) {
                    (Ok(p), Ok(g)) => joint_kl(&p, &g),
                    _ => f64::INFINITY,
                },
                epsilon,
            )
        }
    };
    let policy = fit_policy_eta(old_policy, samples, policy_weights, eta, ridge)?;
    let context = context_fit(eta)?;
    let kl = joint_kl(&policy, &context);
    Ok(JointRefit {
        policy,
        context,
        outcome: RefitOutcome { eta, kl, capped },
    })
}

/// Raises every diagonal entry of `g`'s covariance that lies below `lower[k]` to
/// `lower[k]` (one value of `lower` serves every dimension), off-diagonal entries and mean
/// unchanged; returns the new Gaussian and whether any entry was raised. The context
/// variance floor of the authors' code (psclklnk/self-paced-rl, run_experiment.py,
/// `sprl_iteration_function`: `np.maximum(np.diag(sigma), lower_variance_bound)`), not in
/// the thesis. Raising diagonal entries keeps the covariance positive definite.
pub fn floor_variances(g: &Gaussian, lower: &[f64]) -> Result<(Gaussian, bool), MathError> {
    let d = g.dim();
    let lower = crate::config::expand(lower, d);
    if lower.len() != d {
        return Err(MathError::Shape(format!(
            "variance floor has {} entries, the context {d} dimensions",
            lower.len()
        )));
    }
    let mut cov = g.covariance().clone();
    let mut raised = false;
    for (k, lo) in lower.iter().enumerate() {
        if cov[(k, k)] < *lo {
            cov[(k, k)] = *lo;
            raised = true;
        }
    }
    if !raised {
        return Ok((g.clone(), false));
    }
    Ok((Gaussian::new(g.mean().clone(), cov)?, true))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::{FeatureConfig, Features};
    use crate::seed::{Stream, stream};
    use approx::assert_relative_eq;
    use rand::Rng;

    #[test]
    fn weighted_gaussian_fit_matches_hand_values() {
        let xs = [
            DVector::from_column_slice(&[0.0]),
            DVector::from_column_slice(&[2.0]),
        ];
        // weights 1/4, 3/4: mean 1.5, variance 1/4*2.25 + 3/4*0.25 = 0.75
        let g = fit_gaussian_eta(&xs, &[0.25, 0.75], None, 0.0).expect("fit");
        assert_relative_eq!(g.mean()[0], 1.5, epsilon = 1e-15);
        assert_relative_eq!(g.covariance()[(0, 0)], 0.75, epsilon = 1e-15);
        // With a reference N(0, 1) and eta = 1: mean (1.5 + 0) / 2 = 0.75,
        // cov = (sum w (x - 0.75)^2 + 1 * (1 + 0.75^2)) / 2
        let r = Gaussian::new(
            DVector::from_column_slice(&[0.0]),
            DMatrix::from_row_slice(1, 1, &[1.0]),
        )
        .expect("ref");
        let g = fit_gaussian_eta(&xs, &[0.25, 0.75], Some(&r), 1.0).expect("fit");
        assert_relative_eq!(g.mean()[0], 0.75, epsilon = 1e-15);
        let s = 0.25 * 0.75f64.powi(2) + 0.75 * 1.25f64.powi(2);
        assert_relative_eq!(
            g.covariance()[(0, 0)],
            (s + 1.0 + 0.5625) / 2.0,
            epsilon = 1e-14
        );
    }

    fn toy_problem() -> (
        LinearGaussianPolicy,
        PolicySamples,
        Vec<f64>,
        Vec<DVector<f64>>,
    ) {
        let features = Features::new(&FeatureConfig::Linear, 1).expect("features");
        let old = LinearGaussianPolicy::initial(features, &[0.0, 0.0], 1.0).expect("policy");
        let mut rng = stream(3, Stream::Theta, 0, 0);
        let n = 200;
        let cs: Vec<Vec<f64>> = (0..n).map(|_| vec![rng.random_range(-1.0..1.0)]).collect();
        let ts: Vec<Vec<f64>> = cs
            .iter()
            .map(|c| vec![2.0 * c[0] + 0.1 * rng.random::<f64>(), -c[0]])
            .collect();
        let cr: Vec<&[f64]> = cs.iter().map(Vec::as_slice).collect();
        let tr: Vec<&[f64]> = ts.iter().map(Vec::as_slice).collect();
        let samples = PolicySamples::new(&old, &cr, &tr);
        let w = vec![1.0 / n as f64; n];
        let ctx = cs.iter().map(|c| DVector::from_column_slice(c)).collect();
        (old, samples, w, ctx)
    }

    #[test]
    fn the_fit_from_sufficient_statistics_equals_the_fit_over_the_samples() {
        let (old, samples, _, _) = toy_problem();
        let n = samples.thetas.nrows();
        // uneven weights, and parameters far from the old mean (offsets of order 10)
        let w: Vec<f64> = (0..n).map(|i| 1.0 + (i % 7) as f64).collect();
        let total: f64 = w.iter().sum();
        let w: Vec<f64> = w.iter().map(|v| v / total).collect();
        // noise in both parameters (the toy problem's second one is exact)
        let mut rng = stream(5, Stream::Theta, 0, 0);
        let mut noisy = samples.clone();
        noisy
            .thetas
            .iter_mut()
            .for_each(|t| *t += 0.01 * rng.random::<f64>());
        let mut shifted = noisy.clone();
        shifted.thetas.add_scalar_mut(10.0);
        for s in [&noisy, &shifted] {
            for eta in [0.0, 1e-3, 0.3, 10.0, 1e4] {
                let fast = PolicyStats::new(&old, s, &w)
                    .and_then(|stats| stats.fit(eta, 1e-8))
                    .expect("fast");
                let direct = fit_policy_eta(&old, s, &w, eta, 1e-8).expect("direct");
                for (a, b) in fast.mean_weights().iter().zip(direct.mean_weights().iter()) {
                    assert_relative_eq!(*a, *b, epsilon = 1e-10, max_relative = 1e-9);
                }
                for (a, b) in fast.covariance().iter().zip(direct.covariance().iter()) {
                    assert_relative_eq!(*a, *b, epsilon = 1e-12, max_relative = 1e-9);
                }
            }
        }
    }

    #[test]
    fn mean_policy_kl_is_the_average_of_per_context_kls() {
        let (old, samples, w, ctx) = toy_problem();
        let new = fit_policy_eta(&old, &samples, &w, 0.3, 1e-12).expect("fit");
        let direct: f64 = ctx
            .iter()
            .map(|c| {
                let at = |p: &LinearGaussianPolicy| {
                    Gaussian::new(p.mean(c.as_slice()), p.covariance().clone()).expect("gaussian")
                };
                at(&old).kl(&at(&new))
            })
            .sum::<f64>()
            / ctx.len() as f64;
        assert_relative_eq!(
            mean_policy_kl(&old, &new, &samples),
            direct,
            max_relative = 1e-10
        );
    }

    #[test]
    fn plain_policy_fit_is_weighted_least_squares() {
        let (old, samples, w, _) = toy_problem();
        let p = fit_policy_eta(&old, &samples, &w, 0.0, 1e-12).expect("fit");
        // theta_1 = 2 c + U(0, 0.1) noise: slope ~2, intercept ~0.05; theta_2 = -c exactly.
        let a = p.mean_weights();
        assert_relative_eq!(a[(0, 1)], 2.0, epsilon = 0.02);
        assert_relative_eq!(a[(0, 0)], 0.05, epsilon = 0.01);
        assert_relative_eq!(a[(1, 1)], -1.0, epsilon = 1e-9);
        assert_relative_eq!(a[(1, 0)], 0.0, epsilon = 1e-9);
    }

    fn params(mode: RefitMode, epsilon: f64) -> RefitParams {
        RefitParams {
            mode,
            epsilon,
            ridge: 1e-12,
        }
    }

    #[test]
    fn kl_bounded_fits_respect_the_bound() {
        let (old, samples, w, ctx) = toy_problem();
        let (_, plain) =
            refit_policy(&old, &samples, &w, params(RefitMode::Plain, 0.1)).expect("plain");
        assert!(
            plain.kl > 0.1,
            "the toy problem must need the bound: {plain:?}"
        );
        for eps in [0.05, 0.1, 0.5] {
            let (_, out) =
                refit_policy(&old, &samples, &w, params(RefitMode::KlBounded, eps)).expect("fit");
            assert!(out.kl <= eps + 1e-12, "kl {} > {eps}", out.kl);
            assert!(out.eta > 0.0 && !out.capped);
            // the bisection returns (nearly) the smallest eta: slightly less violates it
            let below = fit_policy_eta(&old, &samples, &w, out.eta - 6e-3, 1e-12).expect("fit");
            assert!(mean_policy_kl(&old, &below, &samples) > eps);
        }
        let ref_ctx = Gaussian::new(
            DVector::from_column_slice(&[0.5]),
            DMatrix::from_row_slice(1, 1, &[0.01]),
        )
        .expect("ref");
        let joint = JointSamples {
            policy: &samples,
            contexts: &ctx,
            policy_weights: &w,
            context_weights: &w,
        };
        let JointRefit {
            context: g,
            outcome: out,
            ..
        } = refit_joint(&old, &ref_ctx, &joint, params(RefitMode::KlBounded, 0.2)).expect("joint");
        assert!(out.kl <= 0.2 + 1e-12);
        assert!(
            g.mean()[0] > 0.0,
            "pulled toward the old mean 0.5: {}",
            g.mean()[0]
        );
    }
    #[test]
    fn variance_floor_raises_only_small_diagonal_entries() {
        let g = Gaussian::new(
            DVector::from_column_slice(&[0.05, 0.02]),
            DMatrix::from_row_slice(2, 2, &[1e-6, 2e-7, 2e-7, 4e-5]),
        )
        .expect("gaussian");
        let (h, raised) = floor_variances(&g, &[3e-5]).expect("floor");
        assert!(raised);
        assert_eq!(h.mean(), g.mean());
        assert_eq!(h.covariance()[(0, 0)], 3e-5);
        assert_eq!(h.covariance()[(1, 1)], 4e-5);
        assert_eq!(h.covariance()[(0, 1)], 2e-7);
        assert_eq!(h.covariance()[(1, 0)], 2e-7);
        let (same, raised) = floor_variances(&h, &[3e-5, 3e-5]).expect("floor");
        assert!(!raised);
        assert_eq!(same, h);
        assert!(floor_variances(&g, &[1.0, 2.0, 3.0]).is_err());
    }
}

//! The dual of SPRL with a KL bound on the target instead of the penalty (thesis chapter 7;
//! derivation in docs/extensions.md, section 1).
//!
//! The problem is (4.11) with `alpha KL(mu~ || mu)` taken out of the objective and the
//! constraint `KL(mu~ || mu) <= kappa` added, with multiplier `eta_t >= 0`. Its Lagrangian
//! is (4.11)'s with `alpha` replaced by `eta_t` plus `eta_t kappa`, so for a fixed `eta_t`
//! everything of (4.14) and (4.15) holds with `alpha = eta_t`: the context weights are
//! `w^mu_i ∝ exp((eta_t (log mu(c_i) - log mu~_i(c_i)) + V(c_i)) / (eta_mu + eta_t))`, and
//! the sample-based dual (E1.4 of docs/extensions.md) is
//! `G(eta_p, eta_mu, eta_t, omega) = G_4.15(eta_p, eta_mu, omega; alpha = eta_t) + eta_t kappa`.
//!
//! Minimising over `(eta_p, eta_mu, omega)` first leaves `h(eta_t)`, convex (a partial
//! minimum of a jointly convex function) with `h'(eta_t) = kappa - KL^(eta_t)`, where
//! `KL^ = sum_i w^mu_i (log(N w^mu_i) - b_i)` (E1.6), `b_i = log mu(c_i) - log mu~_i(c_i)`,
//! is the sample estimate of `KL(mu~* || mu)` of the context weights. So: SPRL at
//! `alpha = 0` when its weights already keep the bound (`eta_t = 0`, the constraint is
//! slack); else the root of `h'` by bracketing decades and regula falsi in `ln eta_t`, each
//! point an SPRL solve ([`SprlDual::solve_from`], warm from the nearest point solved).

use nalgebra::{DMatrix, DVector};

use super::kernels::{FeatureRows, tr_dot};
use super::term::{lse_term, terms_hessian};
use super::{BOUND_TOLERANCE, DualSolution, ETA_MIN, SprlDual, check_inputs};
use crate::error::MathError;
use crate::lse::weights_kl;
use crate::optim::Evaluation;

/// The factor between two points of the bracketing search: a decade.
const DECADE: f64 = 10.0;

/// The most regula falsi steps on a bracket.
const MAX_ROOT_STEPS: usize = 100;

/// `|kappa - KL^|` relative to `kappa` at which the root search stops (well inside the
/// bound check's [`BOUND_TOLERANCE`]).
const ROOT_TOLERANCE: f64 = 1e-8;

/// The sample-based dual of the KL-bounded target (module docs), over
/// `x = (eta_p, eta_mu, eta_t, omega)`.
#[derive(Debug, Clone)]
pub struct TargetBoundDual<'a> {
    rewards: &'a [f64],
    phi: &'a DMatrix<f64>,
    /// `phi` row by row, for the Hessians.
    phi_rows: FeatureRows,
    /// `b_i = log mu(c_i) - log mu~_i(c_i)`.
    log_ratio: &'a [f64],
    threshold: f64,
    multiplier_cap: f64,
    epsilon: f64,
    regularizer: f64,
}

/// A solved [`TargetBoundDual`].
#[derive(Debug, Clone, PartialEq)]
pub struct TargetBoundSolution {
    /// The SPRL solution at `alpha = eta_t`, its `value` the dual (E1.4) with `eta_t kappa`.
    pub dual: DualSolution,
    /// The multiplier `eta_t` of the target bound (0: the bound is slack).
    pub multiplier: f64,
    /// `KL^` (E1.6) of the context weights.
    pub target_kl: f64,
    /// The threshold could not be reached within the step bound: the solution is the one
    /// at `eta_t` = the cap, the nearest to the target the update can get.
    pub relaxed: bool,
    /// SPRL solves spent (their iterations and evaluations are summed in `dual`).
    pub solves: usize,
}

/// What the solves so far spent.
#[derive(Default)]
struct Spent {
    solves: usize,
    iterations: usize,
    evaluations: usize,
}

impl<'a> TargetBoundDual<'a> {
    /// The dual for samples `(R_i, phi(c_i))`, log density ratios `b_i`, threshold
    /// `kappa > 0` (`inf`: no bound), the cap on `eta_t`, KL bound `epsilon` and regulariser.
    pub fn new(
        rewards: &'a [f64],
        phi: &'a DMatrix<f64>,
        log_ratio: &'a [f64],
        threshold: f64,
        multiplier_cap: f64,
        epsilon: f64,
        regularizer: f64,
    ) -> Result<Self, MathError> {
        check_inputs(rewards, phi, epsilon)?;
        if log_ratio.len() != rewards.len() {
            return Err(MathError::Shape("one log density ratio per sample".into()));
        }
        if !(threshold > 0.0) {
            return Err(MathError::InvalidData(format!(
                "target KL threshold {threshold} must be > 0"
            )));
        }
        if !(multiplier_cap > 0.0 && multiplier_cap.is_finite()) {
            return Err(MathError::InvalidData(format!(
                "multiplier cap {multiplier_cap} must be finite and > 0"
            )));
        }
        Ok(Self {
            rewards,
            phi,
            phi_rows: FeatureRows::new(phi),
            log_ratio,
            threshold,
            multiplier_cap,
            epsilon,
            regularizer,
        })
    }

    /// `G` (E1.4), gradient (E1.5) and optionally Hessian (E1.7) at
    /// `x = [eta_p, eta_mu, eta_t, omega...]` (a finite threshold, or `eta_t = 0`).
    ///
    /// With `t = eta_mu + eta_t`, `z_i = (eta_t b_i + omega^T phi_i) / t` and `q =
    /// softmax(z)`: `dG/d eta_mu = epsilon + LSE(z) - log N - E_q[z]`, `dG/d eta_t` the same
    /// with `kappa` for `epsilon` and `+ E_q[b]`, i.e. `kappa - KL^`. The context term is a
    /// perspective `t g((eta_t b + Phi omega) / t)`; over `(t, eta_t, omega)` its Hessian is
    /// `(1/t) Cov_q((-z, b, phi))`, and `t = eta_mu + eta_t` maps it linearly.
    pub fn evaluate(&self, x: &DVector<f64>, hess: bool) -> Evaluation {
        let (eta_p, eta_mu, eta_t) = (x[0], x[1], x[2]);
        let f = x.len() - 3;
        let w = x.rows(3, f).into_owned();
        let values = self.phi * &w;
        let t = eta_mu + eta_t;
        let offsets: Vec<f64> = self.log_ratio.iter().map(|b| eta_t * b).collect();
        let tp = lse_term(self.rewards, -1.0, &values, eta_p);
        let tm = lse_term(&offsets, 1.0, &values, t);
        let q = tm.weights.as_slice();
        let b_bar: f64 = q.iter().zip(self.log_ratio).map(|(qi, b)| qi * b).sum();
        let bound_term = if eta_t == 0.0 {
            0.0
        } else {
            eta_t * self.threshold
        };
        let value = (eta_p + eta_mu) * self.epsilon
            + bound_term
            + tp.value
            + tm.value
            + self.regularizer * w.dot(&w);
        let mut grad = DVector::zeros(x.len());
        grad[0] = self.epsilon + tp.d_t;
        grad[1] = self.epsilon + tm.d_t;
        grad[2] = self.threshold + tm.d_t + b_bar;
        let d_w = tr_dot(self.phi, &(&tm.weights - &tp.weights));
        grad.rows_mut(3, f)
            .copy_from(&(d_w + &w * (2.0 * self.regularizer)));
        let hess = hess.then(|| {
            // Over (eta_p, t, omega) from the two terms, then the b row, then t's map.
            let h2 = terms_hessian(&[&tp, &tm], self.phi, &self.phi_rows);
            let n = 3 + f;
            let mut h = DMatrix::zeros(n, n);
            let at = |k: usize| if k < 2 { k } else { k + 1 };
            for a in 0..2 + f {
                for c in 0..2 + f {
                    h[(at(a), at(c))] = h2[(a, c)];
                }
            }
            // (1/t) [Var_q(b), -Cov_q(b, z), Cov_q(b, phi)]
            let z: Vec<f64> = offsets
                .iter()
                .zip(values.iter())
                .map(|(o, v)| (o + v) / t)
                .collect();
            let z_bar: f64 = q.iter().zip(&z).map(|(qi, zi)| qi * zi).sum();
            let db: Vec<f64> = self.log_ratio.iter().map(|b| b - b_bar).collect();
            let var_b: f64 = q.iter().zip(&db).map(|(qi, d)| qi * d * d).sum();
            let cov_bz: f64 = q
                .iter()
                .zip(&db)
                .zip(&z)
                .map(|((qi, d), zi)| qi * d * (zi - z_bar))
                .sum();
            let qdb = DVector::from_iterator(q.len(), q.iter().zip(&db).map(|(qi, d)| qi * d));
            let cov_bphi = tr_dot(self.phi, &qdb);
            h[(2, 2)] = var_b / t;
            h[(2, 1)] = -cov_bz / t;
            h[(1, 2)] = -cov_bz / t;
            for a in 0..f {
                h[(2, 3 + a)] = cov_bphi[a] / t;
                h[(3 + a, 2)] = cov_bphi[a] / t;
            }
            // t = eta_mu + eta_t: H_x = L^T H L with L the identity but row t = e_mu + e_t.
            let mut l = DMatrix::identity(n, n);
            l[(1, 2)] = 1.0;
            let mut hx = l.transpose() * h * l;
            for j in 3..n {
                hx[(j, j)] += 2.0 * self.regularizer;
            }
            hx
        });
        Evaluation { value, grad, hess }
    }

    /// `KL^` (E1.6): the sample estimate of `KL(mu~* || mu)` of context weights `w`,
    /// `sum_i w_i (log(N w_i) - b_i)`.
    pub fn target_kl(&self, w: &[f64]) -> f64 {
        weights_kl(w)
            - w.iter()
                .zip(self.log_ratio)
                .map(|(wi, b)| wi * b)
                .sum::<f64>()
    }

    /// SPRL at `alpha = eta_t` (4.15), warm from `warm`, with `eta_t kappa` added.
    fn at(
        &self,
        eta_t: f64,
        warm: Option<&DualSolution>,
        spent: &mut Spent,
    ) -> Result<(DualSolution, f64), MathError> {
        let d = SprlDual::new(
            self.rewards,
            self.phi,
            self.log_ratio,
            eta_t,
            self.epsilon,
            self.regularizer,
        )?;
        let mut sol = d.solve_from(warm)?;
        spent.solves += 1;
        spent.iterations += sol.iterations;
        spent.evaluations += sol.evaluations;
        if eta_t > 0.0 {
            sol.value += eta_t * self.threshold;
        }
        let kl = self.target_kl(&sol.context_weights);
        Ok((sol, kl))
    }

    /// Minimises the dual (E1.4): the KKT cases of `eta_t` (module docs).
    ///
    /// `warm` is the previous update's SPRL solution and `warm_multiplier` its `eta_t`: the
    /// search starts there. When even `eta_t` = the cap leaves `KL^ > kappa`, the threshold
    /// cannot be met within the context step bound `epsilon`: the solution at the cap is
    /// returned with `relaxed` set (the nearest reachable target KL, as far as the cap
    /// lets the weights go); the caller reports it. The policy and context bounds are
    /// checked by each SPRL solve (`check_bound`), the target bound
    /// here: `KL^ <= kappa (1 + BOUND_TOLERANCE)` unless relaxed, else an error.
    pub fn solve_from(
        &self,
        warm: Option<&DualSolution>,
        warm_multiplier: Option<f64>,
    ) -> Result<TargetBoundSolution, MathError> {
        let kappa = self.threshold;
        let mut spent = Spent::default();
        let warm_zero = warm.filter(|_| warm_multiplier == Some(0.0));
        let (s0, kl0) = self.at(0.0, warm_zero, &mut spent)?;
        if kl0 <= kappa {
            return Ok(TargetBoundSolution {
                dual: s0,
                multiplier: 0.0,
                target_kl: kl0,
                relaxed: false,
                solves: spent.solves,
            });
        }
        let cap = self.multiplier_cap;
        let floor = ETA_MIN;
        let mut e = warm_multiplier
            .filter(|m| *m > 0.0)
            .unwrap_or(1.0)
            .clamp(floor, cap);
        let mut last = warm
            .filter(|_| warm_multiplier.is_some_and(|m| m > 0.0))
            .cloned();
        // (ln eta_t, h') on each side of the root; below: h' < 0 (KL over kappa)
        let mut below: Option<(f64, f64, DualSolution)> = None;
        let mut above: Option<(f64, f64, DualSolution)> = None;
        loop {
            let (sol, kl) = self.at(e, last.as_ref().or(Some(&s0)), &mut spent)?;
            let slope = kappa - kl;
            last = Some(sol.clone());
            if slope.abs() <= ROOT_TOLERANCE * kappa {
                return self.accept(sol, e, kl, false, &spent);
            }
            if slope < 0.0 {
                if e >= cap {
                    return self.accept(sol, e, kl, true, &spent);
                }
                below = Some((e.ln(), slope, sol));
                if above.is_some() {
                    break;
                }
                e = (e * DECADE).min(cap);
            } else {
                if e <= floor {
                    return self.accept(sol, e, kl, false, &spent);
                }
                above = Some((e.ln(), slope, sol));
                if below.is_some() {
                    break;
                }
                e = (e / DECADE).max(floor);
            }
        }
        // Regula falsi (Illinois) in ln eta_t on the bracket.
        let (mut lo, mut hi) = (below.expect("bracketed"), above.expect("bracketed"));
        let mut side = 0i8;
        for _ in 0..MAX_ROOT_STEPS {
            let s = lo.0 - lo.1 * (hi.0 - lo.0) / (hi.1 - lo.1);
            let (sol, kl) = self.at(s.exp(), Some(&hi.2), &mut spent)?;
            let slope = kappa - kl;
            if slope.abs() <= ROOT_TOLERANCE * kappa || (hi.0 - lo.0).abs() <= 1e-12 {
                if slope >= 0.0 || slope.abs() <= ROOT_TOLERANCE * kappa {
                    return self.accept(sol, s.exp(), kl, false, &spent);
                }
                let (s_hi, slope_hi, sol_hi) = hi;
                return self.accept(sol_hi, s_hi.exp(), kappa - slope_hi, false, &spent);
            }
            if slope > 0.0 {
                hi = (s, slope, sol);
                if side == 1 {
                    lo.1 *= 0.5;
                }
                side = 1;
            } else {
                lo = (s, slope, sol);
                if side == -1 {
                    hi.1 *= 0.5;
                }
                side = -1;
            }
        }
        Err(MathError::DualFailed {
            iterations: MAX_ROOT_STEPS,
            reason: format!(
                "the search for the target multiplier eta_t did not converge: KL^ {} against \
                 the threshold {kappa} between eta_t {} and {}",
                kappa - hi.1,
                lo.0.exp(),
                hi.0.exp()
            ),
            value: hi.2.value,
            grad_norm: hi.1.abs(),
            eta_p: hi.2.eta_p,
            eta_mu: hi.2.eta_mu,
        })
    }

    /// The solution at `eta_t`, its target bound checked unless `relaxed`.
    fn accept(
        &self,
        dual: DualSolution,
        multiplier: f64,
        target_kl: f64,
        relaxed: bool,
        spent: &Spent,
    ) -> Result<TargetBoundSolution, MathError> {
        let dual = DualSolution {
            iterations: spent.iterations,
            evaluations: spent.evaluations,
            ..dual
        };
        if !relaxed && target_kl > self.threshold * (1.0 + BOUND_TOLERANCE) {
            return Err(MathError::BoundViolated {
                term: "target",
                kl: target_kl,
                epsilon: self.threshold,
                temperature: multiplier,
                iterations: dual.iterations,
            });
        }
        Ok(TargetBoundSolution {
            dual,
            multiplier,
            target_kl,
            relaxed,
            solves: spent.solves,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::fd_check::finite_difference_check;
    use super::*;
    use crate::seed::{Stream, stream};
    use approx::assert_relative_eq;
    use rand::Rng;

    /// Rewards rising with the first feature, log density ratios favouring the other end:
    /// the target pulls the context weights away from where the rewards are.
    fn problem(n: usize, f: usize, seed: u64) -> (Vec<f64>, DMatrix<f64>, Vec<f64>) {
        let mut rng = stream(seed, Stream::Episode, 0, 0);
        let phi = DMatrix::from_fn(n, f, |_, j| if j == 0 { 1.0 } else { rng.random::<f64>() });
        let rewards: Vec<f64> = (0..n)
            .map(|i| 10.0 * rng.random::<f64>() + 5.0 * phi[(i, 1)])
            .collect();
        let ratio: Vec<f64> = (0..n)
            .map(|i| -4.0 * phi[(i, 1)] + rng.random_range(-1.0..0.0))
            .collect();
        (rewards, phi, ratio)
    }

    #[test]
    fn target_bound_gradient_and_hessian_match_finite_differences() {
        let (r, phi, ratio) = problem(60, 4, 3);
        let d = TargetBoundDual::new(&r, &phi, &ratio, 0.7, 1e6, 0.4, 1e-5).expect("dual");
        for x in [
            vec![2.0, 1.5, 0.8, 1.0, -0.5, 3.0, 0.2],
            vec![0.5, 0.1, 3.0, -2.0, 1.0, 0.5, -1.0],
        ] {
            finite_difference_check(|x, h| d.evaluate(x, h), DVector::from_vec(x));
        }
    }

    #[test]
    fn at_eta_t_the_dual_is_sprls_at_alpha_eta_t_plus_eta_t_kappa() {
        let (r, phi, ratio) = problem(60, 4, 4);
        let kappa = 0.7;
        let d = TargetBoundDual::new(&r, &phi, &ratio, kappa, 1e6, 0.4, 1e-5).expect("dual");
        let eta_t = 1.3;
        let s = SprlDual::new(&r, &phi, &ratio, eta_t, 0.4, 1e-5).expect("dual");
        let x = DVector::from_vec(vec![2.0, 1.5, eta_t, 1.0, -0.5, 3.0, 0.2]);
        let xs = DVector::from_vec(vec![2.0, 1.5, 1.0, -0.5, 3.0, 0.2]);
        let (a, b) = (d.evaluate(&x, false), s.evaluate(&xs, false));
        assert_relative_eq!(a.value, b.value + eta_t * kappa, epsilon = 1e-12);
        assert_relative_eq!(a.grad[1], b.grad[1], epsilon = 1e-12);
    }

    #[test]
    fn a_loose_bound_is_sprl_at_alpha_zero() {
        let (r, phi, ratio) = problem(300, 4, 5);
        let sprl = SprlDual::new(&r, &phi, &ratio, 0.0, 0.4, 1e-5)
            .expect("dual")
            .solve()
            .expect("solves");
        for kappa in [f64::INFINITY, 1e3] {
            let d = TargetBoundDual::new(&r, &phi, &ratio, kappa, 1e6, 0.4, 1e-5).expect("dual");
            let sol = d.solve_from(None, None).expect("solves");
            assert_eq!(sol.multiplier, 0.0);
            assert!(!sol.relaxed);
            assert_eq!(sol.dual, sprl, "kappa {kappa}: not SPRL's alpha = 0 limit");
            assert!(sol.target_kl <= kappa);
        }
    }

    #[test]
    fn a_tight_bound_is_met_with_equality_and_every_bound_holds() {
        let (r, phi, ratio) = problem(300, 4, 6);
        let eps = 0.4;
        let free = TargetBoundDual::new(&r, &phi, &ratio, f64::INFINITY, 1e6, eps, 1e-5)
            .expect("dual")
            .solve_from(None, None)
            .expect("solves");
        let mut last_value = free.dual.value;
        for share in [0.95, 0.9, 0.8] {
            let kappa = share * free.target_kl;
            let d = TargetBoundDual::new(&r, &phi, &ratio, kappa, 1e6, eps, 1e-5).expect("dual");
            let sol = d.solve_from(None, None).expect("solves");
            assert!(sol.multiplier > 0.0 && !sol.relaxed, "{sol:?}");
            assert!(sol.target_kl <= kappa * (1.0 + BOUND_TOLERANCE));
            assert_relative_eq!(sol.target_kl, kappa, max_relative = 1e-6);
            for w in [&sol.dual.policy_weights, &sol.dual.context_weights] {
                assert!(weights_kl(w) <= eps * (1.0 + BOUND_TOLERANCE));
            }
            // the whole dual (E1.4) is stationary there: a cross-check of the nested
            // solve against the direct formulas
            let mut x = DVector::zeros(3 + phi.ncols());
            x[0] = sol.dual.eta_p;
            x[1] = sol.dual.eta_mu.expect("eta_mu");
            x[2] = sol.multiplier;
            x.rows_mut(3, phi.ncols()).copy_from(&sol.dual.omega);
            let e = d.evaluate(&x, false);
            assert_relative_eq!(e.value, sol.dual.value, max_relative = 1e-12);
            assert!(e.grad[2].abs() <= 1e-6 * kappa, "dG/d eta_t {}", e.grad[2]);
            for j in 3..x.len() {
                assert!(
                    e.grad[j].abs() < 1e-6,
                    "dG/d omega_{} = {}",
                    j - 3,
                    e.grad[j]
                );
            }
            // a tighter bound can only lower the dual's minimum (the primal's maximum,
            // equal to it, falls): G(x; kappa) falls with kappa at every x
            assert!(sol.dual.value <= last_value + 1e-9);
            last_value = sol.dual.value;
        }
    }

    #[test]
    fn a_warm_start_from_the_previous_multiplier_finds_the_same_root() {
        let (r, phi, ratio) = problem(300, 4, 7);
        let (r1, phi1, ratio1) = problem(300, 4, 1007);
        let kappa = 2.0;
        let first = TargetBoundDual::new(&r, &phi, &ratio, kappa, 1e6, 0.4, 1e-5)
            .expect("dual")
            .solve_from(None, None)
            .expect("solves");
        let d = TargetBoundDual::new(&r1, &phi1, &ratio1, kappa, 1e6, 0.4, 1e-5).expect("dual");
        let cold = d.solve_from(None, None).expect("cold");
        let warm = d
            .solve_from(Some(&first.dual), Some(first.multiplier))
            .expect("warm");
        assert_relative_eq!(cold.multiplier, warm.multiplier, max_relative = 1e-5);
        assert_relative_eq!(cold.target_kl, warm.target_kl, max_relative = 1e-6);
    }

    #[test]
    fn an_unreachable_threshold_is_relaxed_at_the_cap_and_says_so() {
        let (r, phi, ratio) = problem(300, 4, 8);
        let cap = 1e4;
        let d = TargetBoundDual::new(&r, &phi, &ratio, 1e-6, cap, 0.4, 1e-5).expect("dual");
        let sol = d.solve_from(None, None).expect("relaxed, not failed");
        assert!(sol.relaxed);
        assert_eq!(sol.multiplier, cap);
        assert!(sol.target_kl > 1e-6);
        // nearest reachable: the step bound is what stops it
        assert_relative_eq!(
            weights_kl(&sol.dual.context_weights),
            0.4,
            max_relative = 1e-6
        );
        // and a larger cap gets (almost) no closer
        let further = TargetBoundDual::new(&r, &phi, &ratio, 1e-6, 1e6, 0.4, 1e-5)
            .expect("dual")
            .solve_from(None, None)
            .expect("relaxed");
        assert!(further.target_kl <= sol.target_kl + 1e-9);
        assert!(sol.target_kl - further.target_kl < 1e-2 * sol.target_kl);
    }

    #[test]
    fn bad_thresholds_are_refused_with_their_value() {
        let (r, phi, ratio) = problem(10, 2, 9);
        for kappa in [0.0, -1.0, f64::NAN] {
            let err = TargetBoundDual::new(&r, &phi, &ratio, kappa, 1e6, 0.4, 0.0).unwrap_err();
            assert!(err.to_string().contains("threshold"), "{err}");
        }
    }
}

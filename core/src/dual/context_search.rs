//! The minimisation of the stable SPRL dual (4.15) for `alpha > 0`, in the solver's
//! coordinates `y = (ln eta_p, ln eta_mu, nu)` with `omega = (alpha + eta_mu) nu`
//! ([`SprlDual::evaluate_scaled`]): Newton on the whole dual from a warm start, and where
//! that fails or the start is cold, a nested search over the context temperature.
//!
//! The nested search rests on the two cases of the KKT conditions in `eta_mu`: `eta_mu` on
//! its bound with the context KL at most epsilon, or `eta_mu` inside with the context KL on
//! epsilon. The dual minimised over `(eta_p, nu)` with `eta_mu` held is a convex function
//! `h(eta_mu)` (a partial minimum of a function jointly convex in `(eta, omega)`, and for a
//! fixed `eta_mu` the map to `omega` is linear), whose derivative is `dG/d eta_mu` at that
//! minimum, `epsilon - KL` of the context weights, rising with `eta_mu`. Each inner problem
//! is convex and smooth, solved by [`minimize_dual`]; the outer one is a monotone root
//! search in `ln eta_mu`: decades down towards the bound (a continuation: one decade from a
//! solved point the context weights do not collapse) or up, until the root is bracketed or
//! the bound is reached with `h' >= 0`, then regula falsi (Illinois) on the bracket.
//!
//! Why not Newton on everything: once `eta_mu` is far below alpha it no longer changes
//! `alpha + eta_mu`, its curvature vanishes and a joint step crawls towards the bound; at
//! a tiny temperature with the value weights far from their optimum the context weights
//! sit on a few samples and the joint model does not fit.

use nalgebra::DVector;

use super::minimize::{
    DualMinimum, WARM_NEWTON, from_log_temperatures, in_log_temperatures, minimize_dual,
};
use super::{ETA_MIN, SprlDual, temperature_start};
use crate::error::MathError;
use crate::optim::{self, Evaluation};

/// The step in `ln eta_mu` between two solves of the bracketing search: a decade.
const DECADE: f64 = std::f64::consts::LN_10;

/// The most decades the bracketing search walks.
const MAX_DECADES: usize = 40;

/// The most regula falsi steps on a bracket.
const MAX_ROOT_STEPS: usize = 100;

/// `|epsilon - KL|` of the context weights at which the search stops.
const SLOPE_TOLERANCE: f64 = 1e-9;

/// The coordinate of [`ContextSearch::joint`]'s Newton for the context temperature.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Axis {
    /// `ln eta_mu`.
    EtaMu,
    /// `ln (alpha + eta_mu)`.
    Temperature,
}

/// An SPRL dual in the solver's coordinates.
pub(super) struct ContextSearch<'s, 'a> {
    dual: &'s SprlDual<'a>,
    /// Number of value features.
    f: usize,
}

/// An inner solve and the slope `h'` there.
struct Held {
    m: DualMinimum,
    slope: f64,
}

impl<'s, 'a> ContextSearch<'s, 'a> {
    pub(super) fn new(dual: &'s SprlDual<'a>, f: usize) -> Self {
        Self { dual, f }
    }

    fn temperatures(y: &DVector<f64>) -> DVector<f64> {
        let mut x = y.clone();
        x[0] = y[0].exp();
        x[1] = y[1].exp();
        x
    }

    /// The dual, gradient and Hessian at `y`.
    fn evaluate(&self, y: &DVector<f64>, hess: bool) -> Evaluation {
        let x = Self::temperatures(y);
        in_log_temperatures(self.dual.evaluate_scaled(&x, hess), &[x[0], x[1]])
    }

    /// The gradient in `(eta_p, eta_mu, omega)` from the gradient `g` at `y`.
    fn natural(&self, y: &DVector<f64>, g: &DVector<f64>) -> DVector<f64> {
        self.dual
            .natural_gradient(&Self::temperatures(y), &from_log_temperatures(y, g, 2))
    }

    /// Newton on the whole dual from `y0`; where it does not converge within
    /// [`WARM_NEWTON`]'s steps, the steps and evaluations it spent.
    ///
    /// With [`Axis::Temperature`] Newton works in `z = (ln eta_p, ln t, nu)`, the context
    /// temperature `t = alpha + eta_mu` in place of `eta_mu` (bound `t >= alpha + ETA_MIN`),
    /// and maps `y0` and its result to and from `y`. The context term depends on `eta_mu`
    /// through `t` only, so where `eta_mu` falls below alpha, `ln eta_mu` loses its curvature
    /// and Newton walks it to its bound about one e-fold per step (twenty steps from `0.2` to
    /// `1e-10`), while in `ln t` the bound is near and one step reaches it. Where `eta_mu` is
    /// far above its bound the other way round: a step in `ln t` rescales all of
    /// `omega = t nu`, and the model can fit worse than in `ln eta_mu`
    /// ([`SprlDual::solve_from`] tries both).
    pub(super) fn joint(
        &self,
        y0: &DVector<f64>,
        axis: Axis,
    ) -> Result<DualMinimum, (usize, usize)> {
        let alpha = match axis {
            Axis::Temperature => self.dual.alpha(),
            Axis::EtaMu => 0.0,
        };
        let floor = (alpha + ETA_MIN).ln();
        let lower: Vec<f64> = [ETA_MIN.ln(), floor]
            .into_iter()
            .chain(std::iter::repeat_n(f64::NEG_INFINITY, self.f))
            .collect();
        // (eta_p, eta_mu, nu) at z: eta_mu = exp(z_1) - alpha, exactly its bound where z_1
        // is on its own (the difference loses the digits of eta_mu below alpha's rounding)
        let at = |z: &DVector<f64>| {
            let mut x = z.clone();
            x[0] = z[0].exp();
            x[1] = if z[1] <= floor {
                ETA_MIN
            } else {
                (z[1].exp() - alpha).max(ETA_MIN)
            };
            x
        };
        let mut z0 = y0.clone();
        z0[1] = (alpha + y0[1].exp()).ln();
        optim::minimize_natural(
            |z, h| {
                let x = at(z);
                in_log_temperatures(self.dual.evaluate_scaled(&x, h), &[x[0], z[1].exp()])
            },
            z0,
            &lower,
            WARM_NEWTON,
            |z, g| {
                self.dual
                    .natural_gradient(&at(z), &from_log_temperatures(z, g, 2))
            },
        )
        .map(|r| {
            let mut x = r.x;
            x[1] = at(&x)[1].ln();
            DualMinimum {
                x,
                value: r.value,
                iterations: r.iterations,
                evaluations: r.evaluations,
                lbfgs_iterations: 0,
            }
        })
        .map_err(|f| (f.last.iterations, f.last.evaluations))
    }

    /// The dual minimised over `(ln eta_p, nu)` with `ln eta_mu` held at `s`, from `y`.
    fn held(&self, y: &DVector<f64>, s: f64) -> Result<Held, MathError> {
        let f = self.f;
        let pin = |z: &DVector<f64>| {
            let mut y = DVector::zeros(f + 2);
            y[0] = z[0];
            y[1] = s;
            y.rows_mut(2, f).copy_from(&z.rows(1, f));
            y
        };
        let unpin = |v: &DVector<f64>| v.clone().remove_row(1);
        let m = minimize_dual(
            |z, h| {
                let e = self.evaluate(&pin(z), h);
                Evaluation {
                    value: e.value,
                    grad: unpin(&e.grad),
                    hess: e.hess.map(|h| h.remove_row(1).remove_column(1)),
                }
            },
            |z, g| {
                // the natural eta_p and omega components do not depend on d/d ln eta_mu
                let mut gy = pin(g);
                gy[1] = 0.0;
                unpin(&self.natural(&pin(z), &gy))
            },
            unpin(y),
            1,
            false,
        )?;
        let x = pin(&m.x);
        let slope = self.natural(&x, &self.evaluate(&x, false).grad)[1];
        Ok(Held {
            m: DualMinimum { x, ..m },
            slope,
        })
    }

    /// The nested search from `y` (module docs). It starts where the context weights of
    /// `y`'s value function have about the KL epsilon (the Gaussian approximation of
    /// [`temperature_start`]): above, they are close to uniform; below, they collapse.
    pub(super) fn nested(&self, y: &DVector<f64>) -> Result<DualMinimum, MathError> {
        let (dual, f) = (self.dual, self.f);
        let floor = ETA_MIN.ln();
        let t_y = dual.context_temperature(y[1].exp());
        let omega = y.rows(2, f) * t_y;
        let exponents: Vec<f64> = dual
            .context_terms()
            .iter()
            .zip((dual.phi() * &omega).iter())
            .map(|(b, v)| b + v)
            .collect();
        let t_c = temperature_start(&exponents, dual.epsilon());
        let mut s = (t_c - dual.alpha()).max(ETA_MIN).ln();
        let mut start = y.clone();
        start[1] = s;
        // keep omega: nu scales with 1 / t
        start
            .rows_mut(2, f)
            .copy_from(&(omega / dual.context_temperature(s.exp())));
        let mut spent = (0, 0, 0);
        let mut solve = |from: &DVector<f64>, s: f64| -> Result<Held, MathError> {
            let h = self.held(from, s)?;
            spent.0 += h.m.iterations;
            spent.1 += h.m.evaluations;
            spent.2 += h.m.lbfgs_iterations;
            Ok(h)
        };
        let failed = |reason: String, h: &Held, s: f64, steps: usize| MathError::DualFailed {
            iterations: steps,
            reason,
            value: h.m.value,
            grad_norm: h.slope.abs(),
            eta_p: h.m.x[0].exp(),
            eta_mu: Some(s.exp()),
        };
        let mut h = solve(&start, s)?;
        // Bracket the root of h' by decades, or reach the bound with h' >= 0 there.
        // (ln eta_mu, h') where h' < 0 and where h' > 0
        let mut below: Option<(f64, f64)> = None;
        let mut above: Option<(f64, f64)> = None;
        let mut decades = 0;
        let found = loop {
            if h.slope.abs() <= SLOPE_TOLERANCE || (s <= floor && h.slope >= 0.0) {
                break true;
            }
            if h.slope > 0.0 {
                above = Some((s, h.slope));
            } else {
                below = Some((s, h.slope));
            }
            if below.is_some() && above.is_some() {
                break false;
            }
            decades += 1;
            if decades > MAX_DECADES {
                return Err(failed(
                    format!("no eta_mu within {MAX_DECADES} decades keeps the context KL"),
                    &h,
                    s,
                    spent.0,
                ));
            }
            s = if h.slope > 0.0 {
                (s - DECADE).max(floor)
            } else {
                s + DECADE
            };
            h = solve(&h.m.x.clone(), s)?;
        };
        if !found {
            // Regula falsi with the Illinois modification on the bracket.
            let (mut lo, mut hi) = (below.expect("bracketed"), above.expect("bracketed"));
            let mut side = 0i8;
            let mut steps = 0;
            loop {
                s = lo.0 - lo.1 * (hi.0 - lo.0) / (hi.1 - lo.1);
                h = solve(&h.m.x.clone(), s)?;
                if h.slope.abs() <= SLOPE_TOLERANCE || (hi.0 - lo.0).abs() <= 1e-12 {
                    break;
                }
                steps += 1;
                if steps >= MAX_ROOT_STEPS {
                    return Err(failed(
                        format!("the search for eta_mu did not converge in {MAX_ROOT_STEPS} steps"),
                        &h,
                        s,
                        spent.0,
                    ));
                }
                if h.slope > 0.0 {
                    hi = (s, h.slope);
                    if side == 1 {
                        lo.1 *= 0.5;
                    }
                    side = 1;
                } else {
                    lo = (s, h.slope);
                    if side == -1 {
                        hi.1 *= 0.5;
                    }
                    side = -1;
                }
            }
        }
        let (iterations, evaluations, lbfgs_iterations) = spent;
        Ok(DualMinimum {
            iterations,
            evaluations,
            lbfgs_iterations,
            ..h.m
        })
    }
}

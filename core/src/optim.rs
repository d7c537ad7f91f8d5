//! A bounded Newton method for the few-dimensional, convex duals of C-REPS and SPRL.
//!
//! The duals are smooth and convex in `(eta, omega)` (a perspective of log-sum-exp plus
//! linear terms), with lower bounds on the temperatures only. Newton steps with an Armijo
//! backtracking line search, a step limit that keeps every bounded variable feasible, and
//! an active set for variables resting on their bound converge in a handful of steps.

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

/// Value, gradient and (optionally) Hessian of an objective at a point.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// Objective value.
    pub value: f64,
    /// Gradient.
    pub grad: DVector<f64>,
    /// Hessian, when requested.
    pub hess: Option<DMatrix<f64>>,
}

/// Stopping rules.
#[derive(Debug, Clone, Copy)]
pub struct NewtonOptions {
    /// Maximum number of Newton steps.
    pub max_iterations: usize,
    /// Converged when the projected gradient's max-norm is below this.
    pub grad_tolerance: f64,
    /// Also converged when the value no longer changes in machine precision (or no step
    /// lowers it) at a projected gradient below this.
    pub stall_tolerance: f64,
    /// How far one step may move a variable with a lower bound.
    pub bounded_step: BoundedStep,
    /// Chord steps: after a step that shrank the projected gradient to at most
    /// [`CHORD_CONTRACTION`] of its value, the next step reuses that step's Hessian instead
    /// of evaluating a new one. Near the optimum Newton's Hessian changes little from step
    /// to step, and for the duals it costs about as much as the number of features times a
    /// gradient; a chord step whose line search fails, or that does not contract, is taken
    /// again with a fresh Hessian.
    pub chord: bool,
}

/// The contraction of the projected gradient a step must reach for the next one to reuse
/// its Hessian ([`NewtonOptions::chord`]).
pub const CHORD_CONTRACTION: f64 = 0.25;

/// The step limit of the variables with a lower bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BoundedStep {
    /// The variables are positive scales: each may shrink by at most a factor of 10 per
    /// step, so that a far start does not jump onto the bound.
    Relative,
    /// The variables are logarithms of scales: each may move by at most this much per step
    /// (either way).
    Absolute(f64),
}

impl Default for NewtonOptions {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            grad_tolerance: 1e-8,
            stall_tolerance: 1e-6,
            bounded_step: BoundedStep::Relative,
            chord: false,
        }
    }
}

/// A converged minimisation.
#[derive(Debug, Clone)]
pub struct NewtonResult {
    /// The minimiser.
    pub x: DVector<f64>,
    /// The minimum.
    pub value: f64,
    /// Newton steps taken.
    pub iterations: usize,
    /// Objective evaluations (with or without Hessian).
    pub evaluations: usize,
    /// Projected gradient max-norm at the minimiser.
    pub grad_norm: f64,
}

/// A failed minimisation, with the last iterate.
#[derive(Debug, Clone)]
pub struct NewtonFailure {
    /// Why it stopped.
    pub reason: String,
    /// The last iterate and its numbers.
    pub last: NewtonResult,
}

pub(crate) fn projected_grad_norm(x: &DVector<f64>, g: &DVector<f64>, lower: &[f64]) -> f64 {
    x.iter()
        .zip(g.iter())
        .zip(lower)
        .map(|((xi, gi), lo)| {
            if *xi <= *lo && *gi > 0.0 {
                0.0
            } else {
                gi.abs()
            }
        })
        .fold(0.0, f64::max)
}

/// The Cholesky factor of a Hessian restricted to a set of free variables (regularised as
/// in [`newton_step`]), kept while chord steps reuse that Hessian.
struct Factor {
    free: Vec<usize>,
    chol: Cholesky<f64, Dyn>,
}

/// The Newton step `-H^-1 g` restricted to the variables `free` (zero elsewhere is up to the
/// caller), with the Hessian regularised by the smallest multiple of the identity that makes
/// it positive definite; `None` if even a large one does not. `factor` holds the last
/// factorisation of this `hess`: for the same free set it is used again (a chord step
/// solves with the factor of the Hessian it reuses), else it is replaced.
fn newton_step(
    hess: &DMatrix<f64>,
    grad: &DVector<f64>,
    free: &[usize],
    factor: &mut Option<Factor>,
) -> Option<DVector<f64>> {
    let g = DVector::from_fn(free.len(), |a, _| grad[free[a]]);
    if let Some(done) = factor.as_ref().filter(|done| done.free == free) {
        return Some(done.chol.solve(&(-&g)));
    }
    let h = DMatrix::from_fn(free.len(), free.len(), |a, b| hess[(free[a], free[b])]);
    let scale = h
        .diagonal()
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(1e-300);
    let mut damping = 0.0;
    loop {
        let mut hd = h.clone();
        for a in 0..free.len() {
            hd[(a, a)] += damping;
        }
        if let Some(chol) = hd.cholesky() {
            let step = chol.solve(&(-&g));
            *factor = Some(Factor {
                free: free.to_vec(),
                chol,
            });
            return Some(step);
        }
        damping = if damping == 0.0 {
            1e-12 * scale
        } else {
            damping * 10.0
        };
        if damping > 1e6 * scale {
            return None;
        }
    }
}

/// Puts each variable `x_i > lower_i` that `step` carries across its bound onto the bound
/// when the first-order change of `f`, `|g_i| (x_i - lower_i)`, is below `f`'s rounding
/// (`8 eps (1 + |f|)`). Returns whether any moved.
fn put_on_bounds(
    x: &mut DVector<f64>,
    step: &DVector<f64>,
    current: &Evaluation,
    lower: &[f64],
) -> bool {
    let rounding = 8.0 * f64::EPSILON * (1.0 + current.value.abs());
    let mut moved = false;
    for i in 0..x.len() {
        let room = x[i] - lower[i];
        if lower[i].is_finite()
            && room > 0.0
            && step[i] < -room
            && current.grad[i].abs() * room <= rounding
        {
            x[i] = lower[i];
            moved = true;
        }
    }
    moved
}

/// Minimises `f` subject to `x >= lower` (use `-inf` for free variables) from `x0`.
///
/// `f(x, true)` must return the Hessian as well; `f(x, false)` may omit it (line search).
pub fn minimize(
    f: impl FnMut(&DVector<f64>, bool) -> Evaluation,
    x0: DVector<f64>,
    lower: &[f64],
    options: NewtonOptions,
) -> Result<NewtonResult, NewtonFailure> {
    minimize_natural(f, x0, lower, options, |_, g| g.clone())
}

/// [`minimize`] for a reparametrised problem, with the convergence tests on the gradient
/// in the problem's natural coordinates: `natural(x, grad)` maps the gradient in `x` to
/// that one (the tolerances are meant there), and its projection is taken with `x`'s bounds
/// (each bounded variable of `x` is one of the natural coordinates).
///
/// Where a step's predicted decrease is within the value's rounding (a value of magnitude
/// `1e7` has about `1e-9` absolute precision, and a Newton step near the optimum lowers it
/// by less), the Armijo test cannot tell a good step from a bad one; there a trial point is
/// also accepted when it lowers the natural projected gradient, which Newton does
/// quadratically near the optimum.
pub fn minimize_natural(
    mut f: impl FnMut(&DVector<f64>, bool) -> Evaluation,
    x0: DVector<f64>,
    lower: &[f64],
    options: NewtonOptions,
    natural: impl Fn(&DVector<f64>, &DVector<f64>) -> DVector<f64>,
) -> Result<NewtonResult, NewtonFailure> {
    let projected_grad_norm = |x: &DVector<f64>, g: &DVector<f64>, lower: &[f64]| {
        projected_grad_norm(x, &natural(x, g), lower)
    };
    let n = x0.len();
    let mut x = x0;
    for (xi, lo) in x.iter_mut().zip(lower) {
        *xi = xi.max(*lo);
    }
    let mut evaluations = 1;
    // The Hessian is only computed where a step is taken, not at the converged point.
    let mut current = f(&x, false);
    // The Hessian of the last step, while chord steps may reuse it.
    let mut stale: Option<DMatrix<f64>> = None;
    // The factorisation of the Hessian in `current` (or in `stale`), for chord steps.
    let mut factor: Option<Factor> = None;
    let result = |x: &DVector<f64>, e: &Evaluation, it: usize, evals: usize| NewtonResult {
        x: x.clone(),
        value: e.value,
        iterations: it,
        evaluations: evals,
        grad_norm: projected_grad_norm(x, &e.grad, lower),
    };
    // Chord steps are cheap: the budget counts the steps with a fresh Hessian, and all
    // steps together may be four times as many.
    let steps = if options.chord {
        4 * options.max_iterations
    } else {
        options.max_iterations
    };
    let mut hessians = 0;
    let mut taken = steps;
    for iteration in 0..steps {
        if !current.value.is_finite() || current.grad.iter().any(|g| !g.is_finite()) {
            return Err(NewtonFailure {
                reason: "non-finite dual value or gradient".into(),
                last: result(&x, &current, iteration, evaluations),
            });
        }
        let pg = projected_grad_norm(&x, &current.grad, lower);
        if pg < options.grad_tolerance {
            return Ok(result(&x, &current, iteration, evaluations));
        }
        // Whether the Hessian of this step is a reused one.
        let mut chord_step = false;
        if current.hess.is_none() {
            match stale.take() {
                Some(h) => {
                    current.hess = Some(h);
                    chord_step = true;
                }
                None => {
                    if hessians == options.max_iterations {
                        taken = iteration;
                        break;
                    }
                    hessians += 1;
                    evaluations += 1;
                    current = f(&x, true);
                    factor = None;
                }
            }
        }
        // Free variables: not resting on their bound with the gradient pushing outward.
        let mut free: Vec<usize> = (0..n)
            .filter(|&i| !(x[i] <= lower[i] && current.grad[i] > 0.0))
            .collect();
        let hess = current.hess.as_ref().ok_or_else(|| NewtonFailure {
            reason: "objective returned no Hessian".into(),
            last: result(&x, &current, iteration, evaluations),
        })?;
        let step = loop {
            let step_free =
                newton_step(hess, &current.grad, &free, &mut factor).ok_or_else(|| {
                    NewtonFailure {
                        reason: "Hessian could not be regularised to positive definite".into(),
                        last: result(&x, &current, iteration, evaluations),
                    }
                })?;
            // A variable on its bound that the step would push further out is held there
            // (projected Newton): drop it from the free set and solve again.
            let held: Vec<usize> = free
                .iter()
                .zip(step_free.iter())
                .filter(|&(&i, &d)| x[i] <= lower[i] && d < 0.0)
                .map(|(&i, _)| i)
                .collect();
            if held.is_empty() || held.len() == free.len() {
                let mut step = DVector::zeros(n);
                if held.is_empty() {
                    for (a, &i) in free.iter().enumerate() {
                        step[i] = step_free[a];
                    }
                }
                break step;
            }
            free.retain(|i| !held.contains(i));
        };
        // A variable a hair above its bound (as L-BFGS over ln x leaves it, e.g. 2e-16 above
        // 1e-10) that the step carries across it: cutting the whole step to the room left
        // gives a move the line search cannot tell from none, and Newton crawls. Where the
        // move onto the bound changes f by less than its rounding, put the variable there
        // and step again from there (the active set then holds it or frees it).
        if put_on_bounds(&mut x, &step, &current, lower) {
            evaluations += 1;
            current = f(&x, false);
            continue;
        }
        let mut step = step;
        if let BoundedStep::Absolute(limit) = options.bounded_step {
            // Clip each bounded variable's move on its own: scaling the whole step down
            // for one variable whose Newton move is far (a temperature that no longer
            // matters, its curvature nearly zero) would stall all the others.
            for i in 0..n {
                if lower[i].is_finite() {
                    step[i] = step[i].clamp(-limit, limit);
                }
            }
        }
        let slope = current.grad.dot(&step);
        if slope >= 0.0 && chord_step {
            current.hess = None;
            continue;
        }
        if slope >= 0.0 {
            return Err(NewtonFailure {
                reason: format!("Newton direction is not a descent direction (slope {slope:e})"),
                last: result(&x, &current, iteration, evaluations),
            });
        }
        // Keep bounded variables feasible, and within their step limit.
        let mut t_max: f64 = 1.0;
        for i in 0..n {
            if !lower[i].is_finite() {
                continue;
            }
            match options.bounded_step {
                BoundedStep::Relative if step[i] < 0.0 => {
                    let room = (x[i] - lower[i]).max(0.0);
                    let limit = if x[i] > 0.0 {
                        room.min(0.9 * x[i])
                    } else {
                        room
                    };
                    t_max = t_max.min(limit / -step[i]);
                }
                // clipped above; the trial points are projected onto the bounds below
                BoundedStep::Relative | BoundedStep::Absolute(_) => {}
            }
        }
        let mut t = t_max;
        let mut accepted = None;
        for _ in 0..60 {
            let mut trial = &x + &step * t;
            for (xi, lo) in trial.iter_mut().zip(lower) {
                *xi = xi.max(*lo);
            }
            evaluations += 1;
            let e = f(&trial, false);
            let within_rounding = -t * slope <= 1e3 * f64::EPSILON * (1.0 + current.value.abs());
            let accept = if within_rounding {
                e.grad.iter().all(|g| g.is_finite())
                    && projected_grad_norm(&trial, &e.grad, lower) < pg
            } else {
                e.value <= current.value + 1e-4 * t * slope
            };
            if e.value.is_finite() && accept {
                accepted = Some((trial, e));
                break;
            }
            t *= 0.5;
        }
        match accepted {
            Some((trial, e)) => {
                x = trial;
                let previous = current.value;
                let hess = std::mem::replace(&mut current, e).hess;
                // Stalled at machine precision on a nearly stationary point, the gradient
                // no longer falling either: converged.
                let pg_new = projected_grad_norm(&x, &current.grad, lower);
                if (previous - current.value).abs() <= 1e-13 * (1.0 + previous.abs())
                    && pg_new < options.stall_tolerance
                    && pg_new > 0.5 * pg
                {
                    return Ok(result(&x, &current, iteration + 1, evaluations));
                }
                if options.chord && pg_new <= CHORD_CONTRACTION * pg {
                    stale = hess;
                }
            }
            None if chord_step => {
                // The reused Hessian misled the step: take it again with a fresh one.
                current.hess = None;
                continue;
            }
            None => {
                // No decrease within machine precision: accept a point that is already
                // nearly stationary, fail otherwise.
                if pg < options.stall_tolerance {
                    return Ok(result(&x, &current, iteration, evaluations));
                }
                return Err(NewtonFailure {
                    reason: "line search found no decrease".into(),
                    last: result(&x, &current, iteration, evaluations),
                });
            }
        }
    }
    Err(NewtonFailure {
        reason: format!("no convergence within {taken} steps ({hessians} with a fresh Hessian)"),
        last: result(&x, &current, taken, evaluations),
    })
}

/// Limited-memory BFGS (two-loop recursion, memory 10) with an Armijo backtracking line
/// search, for unconstrained smooth problems where Newton's quadratic model is poor far
/// from the optimum. Stops when the gradient's max-norm is below `grad_tolerance` or when
/// an iteration lowers the value by less than `1e-13 (1 + |f|)` (scipy's L-BFGS-B `factr`
/// criterion at a 10x tighter level).
///
/// `lower` bounds are handled by projection: trial points are clipped onto the box, and
/// the convergence tests use the projected gradient (zero for a variable on its bound whose
/// gradient pushes outward).
///
/// `converged(x, g)` is a further stopping test, checked before every iteration and after
/// the last: for a problem solved in rescaled coordinates, the tolerance in the natural
/// ones. (The duals' `omega / t` coordinates multiply the gradient by the temperature `t`,
/// so at `t = 1e6` a gradient of `1e-9` there asks the feature means to agree within
/// `1e-15`, below what the sums can resolve.)
pub fn lbfgs(
    mut f: impl FnMut(&DVector<f64>) -> (f64, DVector<f64>),
    x0: DVector<f64>,
    lower: &[f64],
    max_iterations: usize,
    grad_tolerance: f64,
    converged: impl Fn(&DVector<f64>, &DVector<f64>) -> bool,
) -> Result<NewtonResult, NewtonFailure> {
    const MEMORY: usize = 10;
    let project = |x: &mut DVector<f64>| {
        for (xi, lo) in x.iter_mut().zip(lower) {
            *xi = xi.max(*lo);
        }
    };
    let mut x = x0;
    project(&mut x);
    let (mut fx, mut g) = f(&x);
    let mut evaluations = 1;
    let mut s_hist: std::collections::VecDeque<DVector<f64>> = Default::default();
    let mut y_hist: std::collections::VecDeque<DVector<f64>> = Default::default();
    let norm = |g: &DVector<f64>| g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let pnorm = |x: &DVector<f64>, g: &DVector<f64>| projected_grad_norm(x, g, lower);
    let result = |x: &DVector<f64>, fx: f64, g: &DVector<f64>, it: usize, ev: usize| NewtonResult {
        x: x.clone(),
        value: fx,
        iterations: it,
        evaluations: ev,
        grad_norm: pnorm(x, g),
    };
    for iteration in 0..max_iterations {
        if !fx.is_finite() || g.iter().any(|v| !v.is_finite()) {
            return Err(NewtonFailure {
                reason: "non-finite value or gradient".into(),
                last: result(&x, fx, &g, iteration, evaluations),
            });
        }
        if pnorm(&x, &g) < grad_tolerance || converged(&x, &g) {
            return Ok(result(&x, fx, &g, iteration, evaluations));
        }
        // Two-loop recursion for d = -H g, on the free variables.
        let mut g_free = g.clone();
        for i in 0..g.len() {
            if x[i] <= lower[i] && g[i] > 0.0 {
                g_free[i] = 0.0;
            }
        }
        let mut q = g_free.clone();
        let mut alphas = Vec::with_capacity(s_hist.len());
        for (s, y) in s_hist.iter().zip(&y_hist).rev() {
            let rho = 1.0 / y.dot(s);
            let a = rho * s.dot(&q);
            q.axpy(-a, y, 1.0);
            alphas.push((a, rho));
        }
        if let (Some(s), Some(y)) = (s_hist.back(), y_hist.back()) {
            q *= s.dot(y) / y.dot(y);
        } else {
            q *= 1.0 / norm(&g).max(1.0);
        }
        for ((s, y), (a, rho)) in s_hist.iter().zip(&y_hist).zip(alphas.into_iter().rev()) {
            let b = rho * y.dot(&q);
            q.axpy(a - b, s, 1.0);
        }
        let mut d = -q;
        for i in 0..g.len() {
            if x[i] <= lower[i] && d[i] < 0.0 {
                d[i] = 0.0;
            }
        }
        let mut slope = g.dot(&d);
        if slope >= 0.0 {
            // Not a descent direction: restart from projected steepest descent.
            s_hist.clear();
            y_hist.clear();
            d = -&g_free / norm(&g_free).max(1.0);
            slope = g.dot(&d);
        }
        let mut step = 1.0;
        let mut accepted = None;
        for _ in 0..60 {
            let mut trial = &x + &d * step;
            project(&mut trial);
            evaluations += 1;
            let (ft, gt) = f(&trial);
            if ft.is_finite() && ft <= fx + 1e-4 * step * slope {
                accepted = Some((trial, ft, gt));
                break;
            }
            step *= 0.5;
        }
        let Some((xn, fnew, gn)) = accepted else {
            if pnorm(&x, &g) < 1e-5 {
                return Ok(result(&x, fx, &g, iteration, evaluations));
            }
            if !s_hist.is_empty() {
                // The curvature memory misled the direction: forget it and retry from
                // projected steepest descent before giving up.
                s_hist.clear();
                y_hist.clear();
                continue;
            }
            return Err(NewtonFailure {
                reason: "line search found no decrease".into(),
                last: result(&x, fx, &g, iteration, evaluations),
            });
        };
        let s = &xn - &x;
        let y = &gn - &g;
        if s.dot(&y) > 1e-12 * s.norm() * y.norm() {
            s_hist.push_back(s);
            y_hist.push_back(y);
            if s_hist.len() > MEMORY {
                s_hist.pop_front();
                y_hist.pop_front();
            }
        }
        let decrease = fx - fnew;
        x = xn;
        fx = fnew;
        g = gn;
        if decrease <= 1e-13 * (1.0 + fx.abs()) && pnorm(&x, &g) < 1e-5 {
            return Ok(result(&x, fx, &g, iteration + 1, evaluations));
        }
    }
    if converged(&x, &g) {
        return Ok(result(&x, fx, &g, max_iterations, evaluations));
    }
    Err(NewtonFailure {
        reason: format!("no convergence within {max_iterations} iterations"),
        last: result(&x, fx, &g, max_iterations, evaluations),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// `f = x^T H x / 2 - b^T x` with `H = [[1, 0.9], [0.9, 1]]`: the coupling makes a Newton
    /// step push a variable one way while its gradient points the other.
    fn coupled_quadratic(b: [f64; 2]) -> impl Fn(&DVector<f64>, bool) -> Evaluation {
        move |x: &DVector<f64>, _: bool| {
            let h = DMatrix::from_row_slice(2, 2, &[1.0, 0.9, 0.9, 1.0]);
            let hx = &h * x;
            Evaluation {
                value: 0.5 * x.dot(&hx) - DVector::from_row_slice(&b).dot(x),
                grad: hx - DVector::from_row_slice(&b),
                hess: Some(h),
            }
        }
    }

    #[test]
    fn holds_a_variable_on_its_bound_that_the_newton_step_pushes_out() {
        // f = x^T H x / 2 - b^T x with H = [[1, 0.9], [0.9, 1]], b = (1, 0.5), x1 >= 0. From
        // (-3, 0) the gradient (-4, -3.2) leaves x1 free, but the Newton step heads for the
        // unconstrained optimum (2.89, -2.11), out of the box. The constrained optimum is
        // (1, 0), where df/dx1 = 0.4 > 0 (KKT).
        let r = minimize(
            coupled_quadratic([1.0, 0.5]),
            DVector::from_vec(vec![-3.0, 0.0]),
            &[f64::NEG_INFINITY, 0.0],
            NewtonOptions::default(),
        )
        .expect("converges");
        assert_relative_eq!(r.x[0], 1.0, epsilon = 1e-12);
        assert_eq!(r.x[1], 0.0);
        assert!(r.iterations <= 3, "{} steps", r.iterations);
    }

    #[test]
    fn puts_a_variable_within_the_values_rounding_of_its_bound_onto_it() {
        // f = 1e3 + 0.06 x0 + x0^2 + (x1 - 1)^2 with x0 >= 1e-10, started 2.2e-16 above the
        // bound (as L-BFGS over ln x0 leaves it): the optimum is on the bound, but moving x0
        // there lowers f by 1.3e-17, below f's rounding. It is put on the bound, where the
        // active set holds it, and one Newton step solves the rest. Before, every step was
        // cut to the room left (2.2e-16); where the value's rounding noise (a sum over 500
        // samples) then refused or shortened those steps, Newton crawled towards the bound
        // for all its 100 steps: an SPRL dual of a reacher-obstacle run failed so.
        let f = |x: &DVector<f64>, h: bool| Evaluation {
            value: 1e3 + 0.06 * x[0] + x[0] * x[0] + (x[1] - 1.0).powi(2),
            grad: DVector::from_vec(vec![0.06 + 2.0 * x[0], 2.0 * (x[1] - 1.0)]),
            hess: h.then(|| DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 2.0])),
        };
        let lo = 1e-10;
        let r = minimize(
            f,
            DVector::from_vec(vec![lo * (1.0 + 2.2e-6), 3.0]),
            &[lo, f64::NEG_INFINITY],
            NewtonOptions::default(),
        )
        .expect("converges");
        assert_eq!(r.x[0], lo);
        assert_relative_eq!(r.x[1], 1.0, epsilon = 1e-12);
        assert!(r.iterations <= 2, "{} steps", r.iterations);
    }

    #[test]
    fn holds_a_variable_a_hair_above_its_bound_whose_step_pushes_out() {
        // f = x^T H x / 2 - b^T x, H = [[1, 0.9], [0.9, 1]], b = (0.5, 5), x0 >= 0, from
        // (1e-17, 0): df/dx0 = -0.5 < 0, yet the Newton step (-21, 24) pushes x0 out (the
        // coupling). The optimum is (0, 5) with df/dx0 = 4 > 0. Before, x0 was not on its
        // bound, so not held, and every step was cut to the 1e-17 left (an SPRL dual of a
        // reacher-obstacle run failed so, eta_mu 1.6e-19 above 1e-10, d/d eta_mu = -1.7).
        let r = minimize(
            coupled_quadratic([0.5, 5.0]),
            DVector::from_vec(vec![1e-17, 0.0]),
            &[0.0, f64::NEG_INFINITY],
            NewtonOptions::default(),
        )
        .expect("converges");
        assert_eq!(r.x[0], 0.0);
        assert_relative_eq!(r.x[1], 5.0, epsilon = 1e-12);
        assert!(r.iterations <= 3, "{} steps", r.iterations);
    }

    #[test]
    fn minimises_a_bounded_convex_function() {
        // f = (x0 - 2)^2 + exp(x1) - x1 + (x0 x1)^2 / 10 with x1 >= 0.5: the bound is active.
        let f = |x: &DVector<f64>, h: bool| {
            let (a, b) = (x[0], x[1]);
            Evaluation {
                value: (a - 2.0).powi(2) + b.exp() - b + 0.1 * (a * b).powi(2),
                grad: DVector::from_vec(vec![
                    2.0 * (a - 2.0) + 0.2 * a * b * b,
                    b.exp() - 1.0 + 0.2 * a * a * b,
                ]),
                hess: h.then(|| {
                    DMatrix::from_row_slice(
                        2,
                        2,
                        &[
                            2.0 + 0.2 * b * b,
                            0.4 * a * b,
                            0.4 * a * b,
                            b.exp() + 0.2 * a * a,
                        ],
                    )
                }),
            }
        };
        let r = minimize(
            f,
            DVector::from_vec(vec![10.0, 3.0]),
            &[f64::NEG_INFINITY, 0.5],
            NewtonOptions::default(),
        )
        .expect("converges");
        assert_relative_eq!(r.x[1], 0.5, epsilon = 1e-12);
        // with x1 fixed at 0.5: 2 (a - 2) + 0.05 a = 0 => a = 4 / 2.05
        assert_relative_eq!(r.x[0], 4.0 / 2.05, epsilon = 1e-9);
    }
}

//! The bisimulation metric (3.7) and the lax bisimulation metric (3.9) between the states of
//! two MDPs on the same action set, by fixed-point iteration.

use nalgebra::DMatrix;

use super::{FiniteMdp, MdpError, kantorovich};

/// The weights and stopping rule of the metric iterations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricOptions {
    /// The reward weight `c_R` (the thesis: `gamma`).
    pub c_r: f64,
    /// The transition weight `c_T < 1` (the thesis: `1 - gamma`); the operators are
    /// `c_T`-contractions.
    pub c_t: f64,
    /// Stop once the sup-norm change of `d` is at most this; typical 1e-10.
    pub tolerance: f64,
    /// Give up after this many iterations.
    pub max_iterations: usize,
}

impl MetricOptions {
    /// The thesis' weights `c_R = gamma`, `c_T = 1 - gamma` (section 3.2.1).
    ///
    /// The value bound (3.10) `c_R |V*(s1) - V*(s2)| <= d(s1, s2)` is proven (Ferns et al.
    /// 2004, thm. 4.5) for `c_T >= gamma`, i.e. here only for `gamma <= 1/2`.
    pub fn thesis(gamma: f64) -> Self {
        Self {
            c_r: gamma,
            c_t: 1.0 - gamma,
            tolerance: 1e-10,
            max_iterations: 10_000,
        }
    }
}

/// A distance between the states of `MDP_1` (rows) and `MDP_2` (columns).
#[derive(Debug, Clone, PartialEq)]
pub struct StateMetric {
    /// `d(s1, s2)`.
    pub values: DMatrix<f64>,
    /// Fixed-point iterations used.
    pub iterations: usize,
}

fn check_actions(m1: &FiniteMdp, m2: &FiniteMdp) -> Result<(), MdpError> {
    if m1.n_actions() != m2.n_actions() {
        return Err(MdpError::ActionMismatch(m1.n_actions(), m2.n_actions()));
    }
    Ok(())
}

/// `delta(d)([s1 a1], [s2 a2]) = c_R |r1(s1, a1) - r2(s2, a2)| + c_T T_K(d)(p1, p2)`, the
/// state-action distance of section 3.2.2.
fn delta(
    m1: &FiniteMdp,
    m2: &FiniteMdp,
    d: &DMatrix<f64>,
    o: &MetricOptions,
    (s1, a1): (usize, usize),
    (s2, a2): (usize, usize),
) -> Result<f64, MdpError> {
    let tk = kantorovich(m1.transition(s1, a1), m2.transition(s2, a2), |x, y| {
        d[(x, y)]
    })?;
    Ok(o.c_r * (m1.reward(s1, a1) - m2.reward(s2, a2)).abs() + o.c_t * tk)
}

fn iterate(
    n1: usize,
    n2: usize,
    options: &MetricOptions,
    mut operator: impl FnMut(&DMatrix<f64>, usize, usize) -> Result<f64, MdpError>,
) -> Result<StateMetric, MdpError> {
    let mut d = DMatrix::zeros(n1, n2);
    let mut change = f64::INFINITY;
    for iteration in 1..=options.max_iterations {
        let mut next = DMatrix::zeros(n1, n2);
        for s1 in 0..n1 {
            for s2 in 0..n2 {
                next[(s1, s2)] = operator(&d, s1, s2)?;
            }
        }
        change = (&next - &d).abs().max();
        d = next;
        if change <= options.tolerance {
            return Ok(StateMetric {
                values: d,
                iterations: iteration,
            });
        }
    }
    Err(MdpError::NoConvergence {
        iterations: options.max_iterations,
        change,
    })
}

/// The bisimulation metric `d_B` as the fixed point of (3.7),
/// `F_B(d)(s1, s2) = max_a (c_R |r1(s1, a) - r2(s2, a)| + c_T T_K(d)(p1(.|s1, a), p2(.|s2, a)))`,
/// iterated from `d = 0`. For `MDP_1 = MDP_2` this is the metric of Ferns et al. (2004);
/// for two MDPs it is the thesis' generalisation (a distance, not a metric).
pub fn bisimulation_metric(
    m1: &FiniteMdp,
    m2: &FiniteMdp,
    options: &MetricOptions,
) -> Result<StateMetric, MdpError> {
    check_actions(m1, m2)?;
    let na = m1.n_actions();
    iterate(m1.n_states(), m2.n_states(), options, |d, s1, s2| {
        let mut best: f64 = 0.0;
        for a in 0..na {
            best = best.max(delta(m1, m2, d, options, (s1, a), (s2, a))?);
        }
        Ok(best)
    })
}

/// The lax bisimulation metric `d_LB` as the fixed point of (3.9), the Hausdorff distance
/// under `delta(d)` between `X_s1 = {s1} x A` and `X_s2 = {s2} x A`:
/// `F_LB(d)(s1, s2) = max(max_a1 min_a2 delta, max_a2 min_a1 delta)`, iterated from `d = 0`
/// (Taylor et al. 2009).
pub fn lax_bisimulation_metric(
    m1: &FiniteMdp,
    m2: &FiniteMdp,
    options: &MetricOptions,
) -> Result<StateMetric, MdpError> {
    let (na1, na2) = (m1.n_actions(), m2.n_actions());
    iterate(m1.n_states(), m2.n_states(), options, |d, s1, s2| {
        let mut table = vec![vec![0.0; na2]; na1];
        for (a1, row) in table.iter_mut().enumerate() {
            for (a2, cell) in row.iter_mut().enumerate() {
                *cell = delta(m1, m2, d, options, (s1, a1), (s2, a2))?;
            }
        }
        let forward = table
            .iter()
            .map(|row| row.iter().copied().fold(f64::INFINITY, f64::min))
            .fold(0.0, f64::max);
        let backward = (0..na2)
            .map(|a2| {
                table
                    .iter()
                    .map(|row| row[a2])
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max);
        Ok(forward.max(backward))
    })
}

//! Finite MDPs `(S, A, p, r)` and value iteration.

use super::MdpError;

/// A sparse distribution over states: `(state, probability)` pairs.
pub type Distribution = Vec<(usize, f64)>;

/// A finite MDP `(S, A, p, r)` with `S = {0, .., n_s - 1}` and `A = {0, .., n_a - 1}`.
#[derive(Debug, Clone, PartialEq)]
pub struct FiniteMdp {
    transitions: Vec<Vec<Distribution>>,
    rewards: Vec<Vec<f64>>,
}

impl FiniteMdp {
    /// Builds an MDP from `transitions[s][a]` (sparse distributions over successors) and
    /// `rewards[s][a]`, checking that every distribution is one.
    pub fn new(
        transitions: Vec<Vec<Distribution>>,
        rewards: Vec<Vec<f64>>,
    ) -> Result<Self, MdpError> {
        let n = transitions.len();
        if rewards.len() != n || n == 0 {
            return Err(MdpError::Shape(format!(
                "{n} transition rows but {} reward rows",
                rewards.len()
            )));
        }
        let na = transitions[0].len();
        for (s, (row, rrow)) in transitions.iter().zip(&rewards).enumerate() {
            if row.len() != na || rrow.len() != na {
                return Err(MdpError::Shape(format!(
                    "state {s} does not have {na} actions"
                )));
            }
            for (a, dist) in row.iter().enumerate() {
                let sum: f64 = dist.iter().map(|&(_, p)| p).sum();
                if (sum - 1.0).abs() > 1e-9 || dist.iter().any(|&(_, p)| p < 0.0) {
                    return Err(MdpError::NotADistribution {
                        state: s,
                        action: a,
                        sum,
                    });
                }
                if let Some(&(t, _)) = dist.iter().find(|&&(t, _)| t >= n) {
                    return Err(MdpError::Shape(format!(
                        "successor {t} of state {s} out of range"
                    )));
                }
            }
        }
        Ok(Self {
            transitions,
            rewards,
        })
    }

    /// `|S|`.
    pub fn n_states(&self) -> usize {
        self.transitions.len()
    }

    /// `|A|`.
    pub fn n_actions(&self) -> usize {
        self.transitions[0].len()
    }

    /// `p(. | s, a)`.
    pub fn transition(&self, s: usize, a: usize) -> &Distribution {
        &self.transitions[s][a]
    }

    /// `r(s, a)`.
    pub fn reward(&self, s: usize, a: usize) -> f64 {
        self.rewards[s][a]
    }

    /// The same MDP with the reward `alpha r + beta` (appendix A.2).
    pub fn with_affine_reward(&self, alpha: f64, beta: f64) -> Self {
        Self {
            transitions: self.transitions.clone(),
            rewards: self
                .rewards
                .iter()
                .map(|row| row.iter().map(|r| alpha * r + beta).collect())
                .collect(),
        }
    }

    /// `Q(s, a) = r(s, a) + gamma E_p[V(s')]`, the bracket maximised by the value-iteration
    /// operator `F_V` of section 3.2.3.
    pub fn q_value(&self, v: &[f64], gamma: f64, s: usize, a: usize) -> f64 {
        self.rewards[s][a]
            + gamma
                * self.transitions[s][a]
                    .iter()
                    .map(|&(t, p)| p * v[t])
                    .sum::<f64>()
    }

    /// The optimal value function `V*` as the fixed point of the value-iteration operator
    /// `F_V(V)(s) = max_a (r(s, a) + gamma E_p[V(s')])` (section 3.2.3, appendix A.2), from
    /// `V = 0` until the sup-norm change is at most `tolerance (1 - gamma) / gamma`, which
    /// bounds the distance to `V*` by `tolerance`.
    pub fn optimal_values(&self, gamma: f64, tolerance: f64) -> Result<Vec<f64>, MdpError> {
        let mut v = vec![0.0; self.n_states()];
        let threshold = if gamma > 0.0 {
            tolerance * (1.0 - gamma) / gamma
        } else {
            f64::INFINITY
        };
        for iteration in 0..100_000 {
            let next: Vec<f64> = (0..self.n_states())
                .map(|s| {
                    (0..self.n_actions())
                        .map(|a| self.q_value(&v, gamma, s, a))
                        .fold(f64::NEG_INFINITY, f64::max)
                })
                .collect();
            let change = next
                .iter()
                .zip(&v)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            v = next;
            if change <= threshold {
                return Ok(v);
            }
            if iteration == 99_999 {
                return Err(MdpError::NoConvergence {
                    iterations: iteration + 1,
                    change,
                });
            }
        }
        unreachable!("the loop returns")
    }

    /// The greedy policy `argmax_a Q(s, a)` (the optimal policy `pi*` of section 3.2.3 for
    /// `V = V*`), ties broken towards the
    /// lowest action index among actions within `1e-9` of the maximum.
    pub fn greedy_policy(&self, v: &[f64], gamma: f64) -> Vec<usize> {
        (0..self.n_states())
            .map(|s| {
                let q: Vec<f64> = (0..self.n_actions())
                    .map(|a| self.q_value(v, gamma, s, a))
                    .collect();
                let best = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                q.iter()
                    .position(|&x| x >= best - 1e-9)
                    .expect("at least one action")
            })
            .collect()
    }
}

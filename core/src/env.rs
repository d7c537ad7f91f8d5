//! The environment seam: what an episode executes.
//!
//! An environment maps a context `c` and controller parameters `theta` to a reward
//! `r(theta, c)` (thesis 4.1, the "black box" reward) and a success flag (thesis ch. 5).
//! Implementations live in `sprl-envs`; the learning code only sees this trait.

use crate::scene::Trace;
use crate::seed::StreamRng;

/// A point of a trajectory, in the environment's own world frame (metres for the arm,
/// the gate's plane coordinates with `z = 0` for the point mass).
pub type Point = [f64; 3];

/// What one episode produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// The episode's return `r(theta, c)` (thesis ch. 5 reward, as configured).
    pub reward: f64,
    /// Whether the final state is within the success distance of the goal (thesis ch. 5).
    pub success: bool,
}

/// An error an environment reports for an episode it cannot execute.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnvError {
    /// `theta` or the context has the wrong length.
    #[error("{what} has length {actual}, the environment expects {expected}")]
    WrongLength {
        /// Which vector ("theta" or "context").
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Received length.
        actual: usize,
    },
    /// A value is not finite.
    #[error("{what}[{index}] is {value}, not a finite number")]
    NotFinite {
        /// Which vector.
        what: &'static str,
        /// Index of the offending entry.
        index: usize,
        /// The value.
        value: f64,
    },
    /// The simulation produced a non-finite reward or state.
    #[error("the simulation diverged: {0}")]
    Diverged(String),
}

/// A contextual episodic task: `r(theta, c)` plus success (thesis 4.1 and ch. 5).
///
/// Implementations must be deterministic functions of `(context, theta, rng)`: all
/// randomness (e.g. the gate's perturbation) is drawn from the stream handed in, which the
/// caller derives from `(seed, iteration, episode)`.
pub trait Environment: Send + Sync + std::fmt::Debug {
    /// Short name of the environment ("gate", "reacher", "reacher-obstacle").
    fn name(&self) -> &str;
    /// Dimension of the context `c`.
    fn context_dim(&self) -> usize;
    /// Dimension of the controller parameters `theta`.
    fn theta_dim(&self) -> usize;
    /// Executes one episode. If `trace` is given, the visited positions are appended to it
    /// (start and every step), for the trajectory figures.
    fn rollout(
        &self,
        context: &[f64],
        theta: &[f64],
        rng: &mut StreamRng,
        trace: Option<&mut Vec<Point>>,
    ) -> Result<Outcome, EnvError>;

    /// Executes one episode as [`Environment::rollout`] does (the same outcome) and reports
    /// what it went through. Only asked for a few evaluation episodes (the markers), never
    /// for training rollouts. The default records the path; an environment with links
    /// overrides it to add the final posture.
    fn rollout_traced(
        &self,
        context: &[f64],
        theta: &[f64],
        rng: &mut StreamRng,
    ) -> Result<(Outcome, Trace), EnvError> {
        let mut path = Vec::new();
        let outcome = self.rollout(context, theta, rng, Some(&mut path))?;
        Ok((
            outcome,
            Trace {
                path,
                links: Vec::new(),
            },
        ))
    }

    /// Checks the lengths and finiteness of an episode's inputs; implementations call this
    /// first in [`Environment::rollout`].
    fn check_inputs(&self, context: &[f64], theta: &[f64]) -> Result<(), EnvError> {
        check_vector("context", context, self.context_dim())?;
        check_vector("theta", theta, self.theta_dim())
    }
}

/// Checks that `v` has length `expected` and only finite entries.
pub fn check_vector(what: &'static str, v: &[f64], expected: usize) -> Result<(), EnvError> {
    if v.len() != expected {
        return Err(EnvError::WrongLength {
            what,
            expected,
            actual: v.len(),
        });
    }
    if let Some((index, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(EnvError::NotFinite { what, index, value });
    }
    Ok(())
}

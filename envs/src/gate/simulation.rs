//! One episode of the gate: the dynamics, the controller switch, the wall and the noise
//! (see the module documentation of [`crate::gate`]).

use rand::Rng;
use rand_distr::StandardNormal;
use sprl_core::env::{EnvError, Environment, Outcome, Point};
use sprl_core::seed::StreamRng;

use super::config::{AUTHORS_THETA_DIM, GateConfig, THESIS_THETA_DIM, invalid};
use super::controllers::ControllerPair;
use super::reward::Reward;
use super::wall::{
    BASE_HALF_THICKNESS, Crossing, GateWall, TileShapes, WALL_Y, analytic_crossing, crossing_x,
};
use crate::BuildError;

/// Start position `[x, y]` of the point mass (thesis 5.1).
pub const START: [f64; 2] = [0.0, 5.0];
/// The constant drift `[5, -1]` of the dynamics (thesis 2.3).
pub const DRIFT: [f64; 2] = [5.0, -1.0];
/// Controller 2 takes over once `y - 2.5 <` this margin (authors' code: 1e-2).
pub const SWITCH_MARGIN: f64 = 0.01;
/// An episode succeeds when `||s_T|| <` this distance (authors' code: 5e-2).
pub const SUCCESS_DISTANCE: f64 = 0.05;
/// Dimension of the context `[gate_x, half_width]`.
pub const CONTEXT_DIM: usize = 2;

/// Which implementation of the wall rule an episode uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum WallModel {
    /// Rapier ray casts against the wall's colliders ([`GateWall::check`]); the environment's.
    Rapier,
    /// The closed form [`analytic_crossing`], for cross-checks.
    Analytic,
}

/// How an episode ended, before the reward (thesis 2.3 and 5.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Episode {
    /// Final position `x_f`: after the last step, or the crash point `[x_cross, 2.5]`.
    pub final_state: [f64; 2],
    /// `sum_i a_i^T a_i` over the executed steps (including the crashing step).
    pub action_cost: f64,
    /// Number of executed steps (actions taken).
    pub steps: usize,
    /// The index of the first step acting with controller 2, if it took over.
    pub switch_step: Option<usize>,
    /// Whether the episode ended at the wall.
    pub crashed: bool,
    /// Whether the state or the action cost overflowed; the episode then stops with an infinite
    /// action cost (the reward is the clip floor) and is not a success.
    pub diverged: bool,
}

impl Episode {
    /// Distance of the final state to the origin, `||x_f||`.
    pub fn final_distance(&self) -> f64 {
        self.final_state[0].hypot(self.final_state[1])
    }

    /// Success of thesis ch. 5 and the authors' code: `||x_f|| < 0.05`.
    pub fn success(&self) -> bool {
        !self.diverged && self.final_distance() < SUCCESS_DISTANCE
    }
}

/// The gate environment (thesis 2.3 and 5.1) behind the [`Environment`] seam.
#[derive(Debug, Clone)]
pub struct Gate {
    config: GateConfig,
    reward: Reward,
    shapes: TileShapes,
}

impl Gate {
    /// Builds the gate from its configuration, validating every value.
    pub fn new(config: &GateConfig) -> Result<Gate, BuildError> {
        if !(config.dt.is_finite() && config.dt > 0.0) {
            return Err(invalid("dt", config.dt, "must be a finite number > 0"));
        }
        if config.steps == 0 {
            return Err(invalid("steps", config.steps, "must be at least 1"));
        }
        if !(config.noise_std.is_finite() && config.noise_std >= 0.0) {
            return Err(invalid(
                "noise_std",
                config.noise_std,
                "must be a finite number >= 0",
            ));
        }
        if config.theta_dim != THESIS_THETA_DIM && config.theta_dim != AUTHORS_THETA_DIM {
            return Err(invalid(
                "theta_dim",
                config.theta_dim,
                "must be 14 (thesis) or 16 (authors' layout, last two unused)",
            ));
        }
        for (name, value) in [("kappa", config.kappa), ("nu", config.nu)] {
            if let Some(v) = value
                && !(v.is_finite() && v >= 0.0)
            {
                return Err(invalid(name, v, "must be a finite number >= 0"));
            }
        }
        let reward = Reward {
            kind: config.reward,
            kappa: config.kappa.unwrap_or(config.reward.default_kappa()),
            nu: config.nu.unwrap_or(config.reward.default_nu()),
        };
        Ok(Gate {
            config: config.clone(),
            reward,
            shapes: TileShapes::new(BASE_HALF_THICKNESS),
        })
    }

    /// The validated configuration.
    pub fn config(&self) -> &GateConfig {
        &self.config
    }

    /// The reward in use.
    pub fn reward(&self) -> Reward {
        self.reward
    }

    /// The wall for a context `[gate_x, half_width]`, as [`Gate::simulate`] builds it.
    pub fn wall(&self, context: &[f64]) -> Result<GateWall, EnvError> {
        sprl_core::env::check_vector("context", context, CONTEXT_DIM)?;
        Ok(GateWall::with_shapes(context[0], context[1], &self.shapes))
    }

    /// Runs one episode of the dynamics of thesis 2.3 / 5.1 without computing the reward.
    ///
    /// Per step: pick the controller (switch once `y - 2.5 < 0.01`), act, add the action's
    /// squared norm to the cost, draw the x then the y perturbation, step, and on a downward
    /// crossing of `y = 2.5` cast against the wall (built once per episode, at the first such
    /// crossing). If `trace` is given, the start and every visited position (including a crash
    /// point) are appended as `[x, y, 0]`.
    pub fn simulate(
        &self,
        context: &[f64],
        theta: &[f64],
        rng: &mut StreamRng,
        trace: Option<&mut Vec<Point>>,
    ) -> Result<Episode, EnvError> {
        self.simulate_with(context, theta, rng, trace, WallModel::Rapier)
    }

    /// [`Gate::simulate`] with the wall rule in closed form ([`analytic_crossing`]) instead of the
    /// Rapier ray cast: the reference the colliders are checked against.
    pub fn simulate_analytic(
        &self,
        context: &[f64],
        theta: &[f64],
        rng: &mut StreamRng,
        trace: Option<&mut Vec<Point>>,
    ) -> Result<Episode, EnvError> {
        self.simulate_with(context, theta, rng, trace, WallModel::Analytic)
    }

    /// [`Gate::simulate`] with a choice of wall model (the analytic one for cross-checks).
    fn simulate_with(
        &self,
        context: &[f64],
        theta: &[f64],
        rng: &mut StreamRng,
        mut trace: Option<&mut Vec<Point>>,
        model: WallModel,
    ) -> Result<Episode, EnvError> {
        self.check_inputs(context, theta)?;
        let controllers = ControllerPair::from_theta(theta)?;
        let (dt, std) = (self.config.dt, self.config.noise_std);
        let mut wall: Option<GateWall> = None;
        let mut s = START;
        let mut episode = Episode {
            final_state: s,
            action_cost: 0.0,
            steps: 0,
            switch_step: None,
            crashed: false,
            diverged: false,
        };
        if let Some(t) = trace.as_deref_mut() {
            t.push([s[0], s[1], 0.0]);
        }
        for step in 0..self.config.steps {
            if episode.switch_step.is_none() && s[1] - WALL_Y < SWITCH_MARGIN {
                episode.switch_step = Some(step);
            }
            let controller = if episode.switch_step.is_some() {
                &controllers.second
            } else {
                &controllers.first
            };
            let a = controller.action(s);
            episode.action_cost += a[0] * a[0] + a[1] * a[1];
            episode.steps = step + 1;
            let noise = if std > 0.0 {
                let nx: f64 = rng.sample(StandardNormal);
                let ny: f64 = rng.sample(StandardNormal);
                [std * nx, std * ny]
            } else {
                [0.0, 0.0]
            };
            let next = [
                s[0] + dt * (a[0] + DRIFT[0] + noise[0]),
                s[1] + dt * (a[1] + DRIFT[1] + noise[1]),
            ];
            if !(next[0].is_finite() && next[1].is_finite() && episode.action_cost.is_finite()) {
                episode.diverged = true;
                episode.action_cost = f64::INFINITY;
                break;
            }
            if crossing_x(s, next).is_some() {
                let crossing = match model {
                    WallModel::Rapier => wall
                        .get_or_insert_with(|| {
                            GateWall::with_shapes(context[0], context[1], &self.shapes)
                        })
                        .check(s, next),
                    WallModel::Analytic => analytic_crossing(context[0], context[1], s, next),
                };
                if let Some(Crossing::Crash { x }) = crossing {
                    s = [x, WALL_Y];
                    episode.crashed = true;
                    if let Some(t) = trace.as_deref_mut() {
                        t.push([s[0], s[1], 0.0]);
                    }
                    break;
                }
            }
            s = next;
            if let Some(t) = trace.as_deref_mut() {
                t.push([s[0], s[1], 0.0]);
            }
        }
        episode.final_state = s;
        Ok(episode)
    }
}

impl Environment for Gate {
    fn name(&self) -> &str {
        "gate"
    }

    fn context_dim(&self) -> usize {
        CONTEXT_DIM
    }

    fn theta_dim(&self) -> usize {
        self.config.theta_dim
    }

    /// One episode and its reward (thesis 5.1): [`Gate::simulate`] then [`Reward::evaluate`].
    fn rollout(
        &self,
        context: &[f64],
        theta: &[f64],
        rng: &mut StreamRng,
        trace: Option<&mut Vec<Point>>,
    ) -> Result<Outcome, EnvError> {
        let episode = self.simulate(context, theta, rng, trace)?;
        let reward = self
            .reward
            .evaluate(episode.final_distance(), episode.action_cost);
        if !reward.is_finite() {
            return Err(EnvError::Diverged(format!(
                "gate reward {reward} (final state {:?}, action cost {})",
                episode.final_state, episode.action_cost
            )));
        }
        Ok(Outcome {
            reward,
            success: episode.success(),
        })
    }
}

//! MDP measures (thesis section 3.2): finite MDPs with value iteration, exact Kantorovich
//! distances (3.8), the bisimulation metric (3.7), the lax bisimulation metric (3.9), the
//! grid world with height levels, and the context measures of 3.2.4 and 3.2.6.

mod bisimulation;
mod context_path;
mod error;
mod finite_mdp;
mod grid_world;
mod kantorovich;

pub use bisimulation::{MetricOptions, StateMetric, bisimulation_metric, lax_bisimulation_metric};
pub use context_path::{ContextGraph, ContextPath, d_mdp, policy_distance, shortest_context_path};
pub use error::MdpError;
pub use finite_mdp::{Distribution, FiniteMdp};
pub use grid_world::{Action, GridWorld};
pub use kantorovich::{kantorovich, transport_cost};

//! # sprl-analysis
//!
//! The motivating studies of thesis chapters 2 and 3, on the same pure core as the rest of
//! `sprl` (no middleware):
//!
//! - [`continuation`]: the Newton method with the pseudo-inverse (2.1), the tangent of a root
//!   curve (2.3 to 2.5) and Algorithm 1, on the homotopy of section 2 and the predator-prey
//!   model (2.6);
//! - [`sensitivity`]: the sensitivity (3.2) of a parametric optimum from its KKT system,
//!   on the quartic of section 3.1 and on an LQR problem (3.5, 3.6);
//! - [`mdp`]: finite MDPs, exact Kantorovich distances (3.8), the bisimulation metric (3.7),
//!   the lax bisimulation metric (3.9), the value bound (3.10) and the MDP measures of 3.2.4
//!   and 3.2.6 on the 4 x 4 grid world with height levels;
//! - [`studies`]: the `sprl analyze` studies, writing figures ([`figures`]) and data.

pub mod continuation;
mod error;
pub mod figures;
pub mod mdp;
mod output;
pub mod sensitivity;
pub mod studies;

pub use error::AnalysisError;

//! # sprl-core
//!
//! The pure learning math of Self-Paced Contextual Reinforcement Learning (SPRL, thesis ch. 4)
//! and episodic C-REPS (thesis 4.1): Gaussian distributions, features, the linear-Gaussian
//! policy, the duals and their minimisation, weighted and KL-bounded refits (appendix A.6),
//! alpha schedules (appendix A.5, chapter 7), chapter 7's KL-bounded target and A.7's
//! Wasserstein penalty ([`threshold`], [`wasserstein`]), settings, the four roles of the node graph
//! (curriculum, policy, environment, update), the learner step both drivers share
//! ([`step`]), and the in-process driver ([`runner`]) with its bus and sinks.
//!
//! No network I/O, and file I/O in two modules only: [`config`] reads parameter files and
//! [`rundir`] writes the run directory (`config.yaml`, `metrics.csv`, `policy.json`,
//! `summary.json`); the rest is pure. The DDS nodes, the MCAP recorder and the Rapier
//! environments are thin shells around these types.

pub mod alpha;
pub mod bus;
pub mod config;
pub mod dual;
pub mod env;
pub mod error;
mod extension_step;
pub mod features;
pub mod gaussian;
pub mod helper;
pub mod lse;
pub mod markers;
pub mod optim;
pub mod policy;
pub mod refit;
pub mod roles;
pub mod rundir;
pub mod runner;
pub mod scene;
pub mod seed;
pub mod sink;
pub mod step;
pub mod threshold;
pub mod tr_mul;
pub mod wasserstein;

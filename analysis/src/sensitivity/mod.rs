//! Sensitivity analysis of parametric optima (thesis section 3.1): the KKT sensitivity (3.2)
//! with the LICQ and strict second-order checks of appendix A.1, a small unconstrained
//! minimiser for the corrector, the quartic of section 3.1 and the LQR problem of 3.1.2.

mod error;
mod kkt;
mod lqr;
mod minimize;
mod program;
mod quartic;

pub use error::SensitivityError;
pub use kkt::{KktPoint, Sensitivity, sensitivity};
pub use lqr::{Lqr, LqrSolution, MpcRun, simulate_mpc};
pub use minimize::{MinimizeOptions, MinimizeOutcome, minimize};
pub use program::ParametricProgram;
pub use quartic::{ContextTrace, Quartic, trace_quartic};

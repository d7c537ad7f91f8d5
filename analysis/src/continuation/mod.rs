//! Numerical continuation (thesis chapter 2): the Newton method with the Moore-Penrose
//! pseudo-inverse (2.1), the tangent of a root curve (2.3 to 2.5) and the homotopic
//! predictor-corrector of Algorithm 1, with the two systems the thesis traces.

mod error;
mod homotopy;
mod newton;
mod predator_prey;
mod tangent;
mod tracer;

pub use error::ContinuationError;
pub use homotopy::{Homotopy, ReversedParameter, ThesisHomotopy};
pub use newton::{NewtonOptions, NewtonOutcome, newton, newton_step};
pub use predator_prey::PredatorPrey;
pub use tangent::{orientation_determinant, tangent};
pub use tracer::{
    Bifurcation, NaiveTrace, Trace, TraceEnd, TraceOptions, naive_continuation, newton_in_x, trace,
};

//! Errors of the MDP measures.

/// An error of an MDP construction, a Kantorovich distance or a metric iteration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MdpError {
    /// A transition distribution does not sum to one or has a negative entry.
    #[error("p(. | s = {state}, a = {action}) sums to {sum} or has a negative entry")]
    NotADistribution {
        /// The state.
        state: usize,
        /// The action.
        action: usize,
        /// Its total mass.
        sum: f64,
    },
    /// A table has the wrong size, or a successor is out of range.
    #[error("inconsistent MDP: {0}")]
    Shape(String),
    /// Two MDPs compared by a metric have different action counts.
    #[error("the MDPs have {0} and {1} actions; (3.7) compares the same actions")]
    ActionMismatch(usize, usize),
    /// The two distributions of (3.8) carry different total mass.
    #[error("Kantorovich distance between masses {0} and {1}")]
    MassMismatch(f64, f64),
    /// A fixed-point iteration did not reach its tolerance.
    #[error("fixed-point iteration stopped after {iterations} iterations at change {change:e}")]
    NoConvergence {
        /// Iterations done.
        iterations: usize,
        /// The last change (sup norm).
        change: f64,
    },
    /// The graph of contexts has no path between the two contexts.
    #[error("no path from context {from} to context {to}")]
    NoPath {
        /// Start node.
        from: usize,
        /// End node.
        to: usize,
    },
}

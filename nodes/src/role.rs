//! The four roles of the graph, each a node binary and a section of the setting.

/// The four roles of the graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Samples the contexts of each iteration.
    Curriculum,
    /// Samples one theta per episode.
    Policy,
    /// Executes episodes.
    Environment,
    /// Collects an iteration and runs the SPRL / C-REPS update.
    Update,
}

impl Role {
    /// The node's default name, which is also its section of the setting.
    pub const fn section(self) -> &'static str {
        match self {
            Role::Curriculum => "curriculum",
            Role::Policy => "policy",
            Role::Environment => "environment",
            Role::Update => "update",
        }
    }
}

//! The messages of one run, each with the topic it travels on in the DDS graph: what the
//! in-process runner hands to its [`Sink`](crate::sink::Sink).

use crate::markers::Marker;
use crate::roles::{ContextBatch, EpisodeRequest, EpisodeResult, UpdateResult};

/// A message on the bus, with the topic it travels on in the DDS graph.
#[derive(Debug, Clone, Copy)]
pub enum BusMessage<'a> {
    /// `contexts`: curriculum -> policy.
    Contexts(&'a ContextBatch),
    /// `episode_requests`: policy -> environment, update; an iteration's, in episode order.
    Requests(&'a [EpisodeRequest]),
    /// `episode_results`: environment -> update; an iteration's, in episode order.
    Results(&'a [EpisodeResult]),
    /// `markers`: update -> tools (RViz, Foxglove), just before the update's other messages.
    Markers {
        /// The update they show.
        iteration: i64,
        /// The shapes ([`crate::markers`]).
        markers: &'a [Marker],
    },
    /// `policy`, `context_distribution`, `iteration_summary`: update -> curriculum, policy.
    Update(&'a UpdateResult),
}

impl BusMessage<'_> {
    /// Relative topic name of the message in the DDS graph.
    pub fn topic(&self) -> &'static str {
        match self {
            BusMessage::Contexts(_) => "contexts",
            BusMessage::Requests(_) => "episode_requests",
            BusMessage::Results(_) => "episode_results",
            BusMessage::Markers { .. } => "markers",
            BusMessage::Update(_) => "update",
        }
    }
}

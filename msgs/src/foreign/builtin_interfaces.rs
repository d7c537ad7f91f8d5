//! `builtin_interfaces`: time and duration.

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`: a point in time, seconds and nanoseconds since the epoch of
/// the clock (zero: "unset", which RViz reads as "the latest transform").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, below 1e9.
    pub nanosec: u32,
}

/// `builtin_interfaces/msg/Duration`: a span of time (zero as a marker lifetime: forever).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Duration {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, below 1e9.
    pub nanosec: u32,
}

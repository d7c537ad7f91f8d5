//! The rosbag2 tooling of the graph:
//!
//! - [`bus_recorder`]: a run of `sprl train` recorded from its in-process bus;
//! - [`recorder_node`]: the `recorder` node, the DDS graph recorded by discovery
//!   (`src/bin/recorder.rs`), started like every node ([`crate::shell::CommandLine`]);
//! - [`replay`]: a recorded run read back and recomputed (`sprl bag verify`), and [`resume`]:
//!   where a recorded run goes on (`sprl train --resume`, the update node's `resume`);
//! - [`play`]: a bag republished over DDS as its recorded bytes (`sprl bag play`), paced by
//!   [`ack_window`] so that no reader misses a sample;
//! - [`qos`]: QoS profiles as rosbag2 YAML and back, in one place.

pub mod ack_window;
pub mod bus_recorder;
pub mod play;
pub mod qos;
pub mod recorder_node;
pub mod replay;
pub mod resume;

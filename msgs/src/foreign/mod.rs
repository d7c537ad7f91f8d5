//! Message types of standard ROS 2 interface packages that the graph publishes besides its
//! own `sprl_msgs`: `visualization_msgs/msg/MarkerArray` and what it is made of
//! (`builtin_interfaces`, `std_msgs`, `geometry_msgs`, `sensor_msgs`), one module per package
//! as ROS 2 names them.
//!
//! The structs are written from the ROS 2 Kilted interface definitions (field names, types
//! and order, which CDR follows on the wire); [`definitions`] holds the same definitions as
//! `.msg` text (fields, constants and defaults, without the upstream comments), from which the
//! `ros2msg` schema a bag stores and the RIHS01 type hash are derived.

pub mod builtin_interfaces;
pub mod definitions;
pub mod geometry_msgs;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod visualization_msgs;

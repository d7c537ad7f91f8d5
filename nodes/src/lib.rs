//! # sprl-nodes
//!
//! The node graph of SPRL over DDS with `ros2-client`: a curriculum node publishes the contexts
//! of an iteration, a policy node one parameter vector per episode, environment nodes execute
//! them and publish rewards, and the update node closes the loop by publishing the next policy,
//! context distribution and an iteration summary. The learning itself lives in `sprl-core`'s
//! roles; this crate is the transport around them:
//!
//! - [`args`]: the ROS 2 command line (`--ros-args -p -r --params-file`);
//! - [`params`]: ROS 2 parameter files and parameter trees;
//! - [`names`]: name resolution and remapping;
//! - [`transport`]: the DDS context and node, topics and QoS, typed publishers and subscriptions;
//! - [`entities_info`]: raw endpoints listed under their node in the ROS graph information;
//! - [`rosout`]: the nodes' log records on `/rosout`;
//! - [`shell`]: what every node does at start-up (setting, overrides, run id, logging), and
//!   [`node_params`]: the typed tables of the nodes' own parameters;
//! - [`validate`]: the checks every received message passes before it reaches a role;
//! - [`convert`]: between the core's messages and the wire types; [`wire`]: an update as its
//!   four messages, and [`field_diff`]: the first field in which two messages differ;
//! - [`bag`]: the rosbag2 tooling: an in-process run recorded, the `recorder` node, replay
//!   (verify, resume), `sprl bag play`, and QoS as rosbag2 YAML;
//! - [`discovery`], [`settle`]: when discovery has settled enough for a node's first sample,
//!   and the wait for it; [`peers`]: which nodes a node waits for, and its `peer_timeout`;
//! - [`graph`]: the four nodes (`src/bin/{curriculum,policy,environment,update}.rs`), and
//!   [`hop`]: the points an iteration passes on its way round them, for timing each hop;
//! - [`local_graph`]: the whole graph inside one process over DDS (`sprl train --transport dds`).

pub mod args;
pub mod background;
pub mod bag;
pub mod convert;
pub mod discovery;
pub mod entities_info;
pub mod field_diff;
pub mod graph;
pub mod hop;
pub mod local_graph;
pub mod marker_msgs;
pub mod names;
pub mod node_params;
pub mod params;
pub mod peers;
pub mod role;
pub mod rosout;
pub mod settle;
pub mod shell;
pub mod transport;
pub mod validate;
pub mod wire;

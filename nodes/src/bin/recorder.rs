//! The `recorder` node (see `sprl_nodes::bag::recorder_node`): records every topic of the graph it finds
//! by DDS discovery to a rosbag2 bag, with the ROS 2 command line:
//! `recorder --ros-args -p bag:=DIR -r __ns:=/sprl`.

fn main() -> std::process::ExitCode {
    sprl_nodes::bag::recorder_node::main()
}

//! The `update` node of the sprl graph (see `sprl_nodes::graph`), with the ROS 2 command line:
//! `update --ros-args --params-file FILE -p name:=value -r __ns:=/sprl -r __node:=update`.

fn main() -> std::process::ExitCode {
    sprl_nodes::graph::main_for(sprl_nodes::role::Role::Update)
}

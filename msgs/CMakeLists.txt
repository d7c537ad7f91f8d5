cmake_minimum_required(VERSION 3.8)
project(sprl_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)

# Keep this list in step with msg/ (the Rust crate's tests check that it is).
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ContextBatch.msg"
  "msg/ContextDistribution.msg"
  "msg/EpisodeRequestBatch.msg"
  "msg/EpisodeResultBatch.msg"
  "msg/EpisodeRetry.msg"
  "msg/IterationSummary.msg"
  "msg/Policy.msg"
  "msg/Weights.msg"
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()

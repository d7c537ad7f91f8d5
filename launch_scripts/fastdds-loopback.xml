<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for ROS 2 tools (rclpy, rclcpp, ros2 CLI on rmw_fastrtps_cpp) on the same
  host as the sprl graph: UDP on loopback only, plus shared memory between Fast DDS processes.

      export FASTDDS_DEFAULT_PROFILES_FILE=/path/to/sprl/launch_scripts/fastdds-loopback.xml

  Why: RustDDS (rustdds 0.15.1, under ros2-client) fragments a sample larger than the datagram
  budget it derives from the MTU of the peer's announced addresses, and its fragments of a
  service reply are malformed (a stray byte before their inline QoS), so Fast DDS never
  accepts a parameter reply over about 1.3 kB (`ros2 param dump`, `describe` and `get` of many
  parameters hang). With this profile Fast DDS announces 127.0.0.1 only, whose MTU (65536)
  keeps every parameter reply in one unfragmented message.

  Do not combine it with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: rmw_fastrtps then adds the
  host's other addresses back. A tool on another host cannot use it; see the README
  ("Using it with ROS 2").
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>sprl_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>sprl_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="sprl_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>sprl_udp_loopback</transport_id>
          <transport_id>sprl_shm</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>

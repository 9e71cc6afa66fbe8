<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS defaults of the `ros2` command's own participant (glory_cli/rosnode.py sets
  FASTRTPS_DEFAULT_PROFILES_FILE to this file unless it is already set; GLORY_DDS_PROFILE=0
  disables). Inert for other RMWs.
  Why: `ros2 topic pub` with the once option publishes as soon as its writer has matched the subscription, but
  the subscriber's reader may match the writer a moment later and drop that first sample; it is
  then repaired only at the writer's next heartbeat, 3 s by default. Measured here (8 runs
  against a running subscriber): 5 of 8 goals acknowledged only ~3.0 s after publishing with the
  default period, every one within 0.11 s with a 0.1 s period (bench/bench_ros2_cli.py).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="glory_cli_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>

<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of every Glory process (glory_common.dds.apply_dds_profile points
  FASTRTPS_DEFAULT_PROFILES_FILE here before the process's first participant, in every node's
  main, bringup.py, mission.py, demo.py and our `ros2` front end, unless that variable is
  already set; GLORY_DDS_PROFILE=0 disables). A node started alone (`ros2 run`, a launch file,
  a test) so gets the same transports and discovery as under bringup.py.
  Why: an 800x600 bgr8 frame is 1.44 MB. With the default 512 KB shared-memory segment such a
  sample falls back to fragmented UDP, and with the default 208 KB socket buffers most frames
  are lost at 30 Hz (measured here: 34 of 150 frames delivered between two processes). An
  8 MB segment carries them through shared memory (145-150 of 150).
  Discovery: with a 3 s announcement period a node started just after another one was
  sometimes matched only ~2 s later, so its first messages were lost (a recorder missed the
  start of a mission). Announcing every 0.25 s (and 20 initial announcements 0.1 s apart)
  matched within ~50 ms in every run (bench/bench_bringup_dds.py). Inert for other RMWs.
  Shared-memory health check 250 ms (default 1000): a node killed with SIGKILL leaves its
  shared-memory ports behind with its listeners still registered; its respawned successor
  reuses the same port numbers, and opening such a port waits the whole health-check timeout
  before declaring it dead and making it anew. A respawned tracker got its first camera frame
  1.3-2.3 s after the kill with 1000 ms, 0.85-1.3 s with 250 ms (bench/bench_respawn.py,
  load average 7 on 2 cores). A live listener answers the check every 83 ms.
  The fast announcements matter on the participant that was there first: a process started
  next to a planner without this profile matched it 0-2.7 s later (the planner's 3 s
  announcement), next to one with it within 0.3 s.
  Writers' heartbeat 0.1 s (default 3 s): a reliable writer (`ros2 topic pub` once, a goal
  tool) may publish as soon as it matched a subscription whose reader matches it a moment later
  and drops that first sample; it is repaired at the writer's next heartbeat. Measured (8 runs
  against a running subscriber): 5 of 8 goals acknowledged only ~3.0 s after publishing with
  the default period, every one within 0.11 s with 0.1 s (bench/bench_ros2_cli.py).
  Where it listens (issue 29): on loopback only. The UDP transport binds 127.0.0.1 alone (its
  interface allowlist), discovery is unicast to 127.0.0.1 (no multicast listener: the unicast
  metatraffic locator below), and the initial peers cover 32 participants per host (the same
  range as rmw_fastrtps's LOCALHOST mode; a base station runs about 10). Measured with the
  stock settings: every participant bound 0.0.0.0 and a DDS participant on another host that
  knew the base station's address joined the graph, read poses and moved the ball.
  apply_dds_profile sets ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT next to this file: with
  LOCALHOST, rmw_fastrtps appends a UDP transport of its own that binds 0.0.0.0 (output sockets
  on every interface), which would undo the allowlist. Two hosts (GLORY_DDS_INTERFACES,
  ROS_STATIC_PEERS) get a copy of this file with the link's interface in the allowlist and the
  peers in the initial peers (glory_common.dds.render_profile); nothing else differs.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>glory_shm</transport_id>
      <type>SHM</type>
      <segment_size>8388608</segment_size>
      <healthy_check_timeout_ms>250</healthy_check_timeout_ms>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>glory_udp</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
      <maxInitialPeersRange>32</maxInitialPeersRange>
      <interfaces>
        <allowlist>
          <interface name="127.0.0.1"/>
        </allowlist>
      </interfaces>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="glory_default" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>glory_shm</transport_id>
        <transport_id>glory_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>10</sec></leaseDuration>
          <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
          <initialAnnouncements>
            <count>20</count>
            <period><sec>0</sec><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
        </discovery_config>
        <metatrafficUnicastLocatorList>
          <locator><udpv4><address>0.0.0.0</address></udpv4></locator>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="glory_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>

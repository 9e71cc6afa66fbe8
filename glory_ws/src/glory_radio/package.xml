<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>glory_radio</name>
  <version>0.1.0</version>
  <description>One-way radio bridge to the Glory microcontroller and an emulator of the microcontroller.</description>
  <maintainer email="dev@glory.invalid">Glory developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>glory_msgs</exec_depend>
  <exec_depend>glory_common</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- Also needs the PyPI package cobs (COBS byte stuffing; no rosdep key, installed with
       pip: requirements.txt, docker/Dockerfile). The CRCs come from binascii, the v2 MAC
       (keyed BLAKE2s) from hashlib (stdlib);
       the tests cross-check them with the PyPI package crc and use hypothesis. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>glory_bag</name>
  <version>0.1.0</version>
  <description>Mission bags (rosbag2, MCAP or sqlite3) with rosbags: record from the graph, play with timing and QoS, info in ros2bag's layout, reindex an unclosed recording, camera frames as JPEG/PNG. Below glory_bringup and glory_cli, above glory_common and glory_msgs.</description>
  <maintainer email="dev@glory.invalid">Glory developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>glory_common</exec_depend>
  <exec_depend>glory_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <!-- pip (requirements.txt): rosbags, mcap; no rosdep keys -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>geometry_msgs</test_depend>
  <test_depend>nav_msgs</test_depend>
  <test_depend>std_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

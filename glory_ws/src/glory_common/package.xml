<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>glory_common</name>
  <version>0.1.0</version>
  <description>The bottom of the Glory package graph: one rotations module, the node parameter tables (ranges, validation) and the rclpy glue every Glory node shares.</description>
  <maintainer email="dev@glory.invalid">Glory developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- Only glory_common.node imports these; rotations and params are ROS-free. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>glory_cli</name>
  <version>0.1.0</version>
  <description>A ros2cli-compatible `ros2` command (topic, interface, node, service, param, action, run, bag: glory_bag) for the pip-wheel install, where ros2cli does not exist. Never installs a `ros2` script: on a real ROS 2 install ros2cli owns it.</description>
  <maintainer email="dev@glory.invalid">Glory developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>glory_bag</exec_depend>
  <exec_depend>glory_common</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>std_msgs</test_depend>
  <test_depend>std_srvs</test_depend>
  <test_depend>geometry_msgs</test_depend>
  <test_depend>test_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

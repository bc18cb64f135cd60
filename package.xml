<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>inssim_ros</name>
  <version>0.1.0</version>
  <description>GNSS/INS simulator: exact strapdown truth, realistic IMU and GNSS errors, live ROS 2 topics and rosbag2 output.</description>
  <maintainer email="inssim-ros@example.com">inssim_ros developers</maintainer>
  <license>Apache-2.0</license>

  <!-- rosdep keys of ROS 2 Jazzy on Ubuntu noble (test/test_package.py checks each against the list it
       justifies). Test tools that only pip has (pymap3d, allantools, mcap) are in requirements/dev.txt. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-scipy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

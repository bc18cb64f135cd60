<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <!-- The message of tf2_msgs (ros2/geometry2, Jazzy) for machines without it: only TFMessage, the one
       /tf and /tf_static carry. Built by scripts/dev.py into .venv when no tf2_msgs is importable; an
       apt-installed Jazzy has the real package, and this one is never built there. -->
  <name>tf2_msgs</name>
  <version>0.36.4</version>
  <description>tf2_msgs/TFMessage, generated from its definition (interoperates: same type hash).</description>
  <maintainer email="inssim-ros@example.com">inssim_ros developers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>

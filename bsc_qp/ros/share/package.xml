<?xml version="1.0"?>
<!-- Lets rosrun / roslaunch find the pip-installed bsc_qp node: add this directory to ROS_PACKAGE_PATH
     (the package-path option of bsc-qp ros1 prints it). Nothing here is built by catkin. -->
<package format="2">
  <name>bsc_qp</name>
  <version>0.1.0</version>
  <description>Blended human-robot shared control as a per-tick QP: a drop-in replacement of jackal_bsc's bsc_node.</description>
  <maintainer email="maintainers@bsc-qp.invalid">bsc_qp maintainers</maintainer>
  <license>MIT</license>
  <buildtool_depend>catkin</buildtool_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
</package>

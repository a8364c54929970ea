<launch>
  <!-- bsc_qp shared control in place of jackal_bsc's bsc_node: same topics, same parameter namespace.
       Needs ROS_PACKAGE_PATH to include the directory that the package-path option of bsc-qp ros1 prints, and python3 on PATH = the
       interpreter with rospy and bsc_qp (e.g. the activated .venv-ros). -->
  <arg name="config" default="$(find bsc_qp)/config/jackal.yaml"/>
  <arg name="operator" default="/jackal_bsc/key_vel_stamped"/>
  <arg name="agent" default="/jackal_bsc/nav_vel_stamped"/>
  <arg name="odom" default="/odometry/filtered"/>
  <arg name="scan" default="/scan"/>
  <arg name="cmd" default="/jackal_bsc/bsc_vel"/>
  <node name="jackal_bsc" pkg="bsc_qp" type="bsc_qp_node" output="screen" required="true">
    <rosparam command="load" file="$(arg config)"/>
    <remap from="/jackal_bsc/key_vel_stamped" to="$(arg operator)"/>
    <remap from="/jackal_bsc/nav_vel_stamped" to="$(arg agent)"/>
    <remap from="/odometry/filtered" to="$(arg odom)"/>
    <remap from="/scan" to="$(arg scan)"/>
    <remap from="/jackal_bsc/bsc_vel" to="$(arg cmd)"/>
  </node>
</launch>

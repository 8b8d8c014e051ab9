<!-- A simulated hand and the internal-model planner:
     roslaunch modex reach.launch hand:=allegro setting:=quasi_static forward:=/tmp/f.modex inverse:=/tmp/i.modex
     rosservice call /planner/reach "{target: [...], method: modex}" -->
<launch>
  <arg name="hand" default="allegro"/>
  <arg name="setting" default="quasi_static"/>
  <arg name="method" default="modex"/>
  <arg name="forward" default=""/>
  <arg name="inverse" default=""/>
  <arg name="mode" default="lockstep"/>
  <arg name="rviz" default="false"/>
  <include file="$(find modex)/launch/sim.launch">
    <arg name="hand" value="$(arg hand)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="rviz" value="$(arg rviz)"/>
  </include>
  <node name="planner" pkg="modex" type="planner_node" output="screen">
    <param name="setting" value="$(arg setting)"/>
    <param name="method" value="$(arg method)"/>
    <param name="forward_model" value="$(arg forward)"/>
    <param name="inverse_model" value="$(arg inverse)"/>
  </node>
</launch>

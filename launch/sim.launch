<!-- A simulated hand behind the hand interface, with robot_state_publisher and rviz.
     roslaunch modex sim.launch hand:=<robotiq|allegro|shadow|myohand|xhand> rviz:=true|false
     mode:=lockstep serves the step service and publishes /clock (set use_sim_time for the rest). -->
<launch>
  <arg name="hand" default="allegro"/>
  <arg name="rviz" default="true"/>
  <arg name="mode" default="realtime"/>
  <!-- realtime: the control step the hand runs at (its skip frames) -->
  <arg name="setting" default="sequential"/>
  <arg name="real_time_factor" default="1.0"/>
  <arg name="seed" default="0"/>
  <group ns="hand">
    <param name="robot_description" textfile="$(find modex)/models/$(arg hand)/$(arg hand).urdf"/>
    <node name="sim_hand" pkg="modex" type="sim_hand_node" output="screen" required="true">
      <param name="hand" value="$(arg hand)"/>
      <param name="package_root" value="$(find modex)"/>
      <param name="mode" value="$(arg mode)"/>
      <param name="setting" value="$(arg setting)"/>
      <param name="real_time_factor" value="$(arg real_time_factor)"/>
      <param name="seed" value="$(arg seed)"/>
    </node>
    <node name="robot_state_publisher" pkg="robot_state_publisher" type="robot_state_publisher"/>
  </group>
  <node if="$(arg rviz)" name="rviz" pkg="rviz" type="rviz" args="-d $(find modex)/config/rviz/hand.rviz"/>
</launch>

<!-- A recorded data set in rviz: roslaunch modex replay.launch hand:=allegro bag:=/tmp/allegro.bag
     (the hand model and its explored fingertip positions; the hand itself is not simulated) -->
<launch>
  <arg name="hand" default="allegro"/>
  <arg name="bag"/>
  <arg name="rate" default="5"/>
  <arg name="rviz" default="true"/>
  <group ns="hand">
    <param name="robot_description" textfile="$(find modex)/models/$(arg hand)/$(arg hand).urdf"/>
    <node name="robot_state_publisher" pkg="robot_state_publisher" type="robot_state_publisher"/>
    <node name="transition_markers" pkg="modex" type="transition_markers_node">
      <param name="frame" value="world"/>
    </node>
  </group>
  <node name="play" pkg="rosbag" type="play" args="-r $(arg rate) $(arg bag)"/>
  <node if="$(arg rviz)" name="rviz" pkg="rviz" type="rviz" args="-d $(find modex)/config/rviz/hand.rviz"/>
</launch>

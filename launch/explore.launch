<!-- Random exploration through ROS, recorded to a bag:
     roslaunch modex explore.launch hand:=allegro setting:=sequential transitions:=5000 bag:=/tmp/allegro.bag
     The sim runs in lockstep; against a real hand, include its bridge instead of sim.launch. -->
<launch>
  <arg name="hand" default="allegro"/>
  <arg name="setting" default="sequential"/>
  <arg name="transitions" default="5000"/>
  <arg name="seed" default="0"/>
  <arg name="bag" default="$(env HOME)/modex_$(arg hand)_$(arg setting).bag"/>
  <arg name="rviz" default="false"/>
  <include file="$(find modex)/launch/sim.launch">
    <arg name="hand" value="$(arg hand)"/>
    <arg name="mode" value="lockstep"/>
    <arg name="rviz" value="$(arg rviz)"/>
  </include>
  <group ns="hand">
    <node name="explorer" pkg="modex" type="explorer_node" output="screen" required="true">
      <param name="setting" value="$(arg setting)"/>
      <param name="transitions" value="$(arg transitions)"/>
      <param name="seed" value="$(arg seed)"/>
      <!-- the recorder and the markers: waiting for one let the markers connect first and the bag miss the first transitions -->
      <param name="wait_for_subscribers" value="2"/>
    </node>
    <node name="transition_markers" pkg="modex" type="transition_markers_node"/>
  </group>
  <node name="record" pkg="rosbag" type="record" args="-O $(arg bag) /hand/transitions"/>
</launch>

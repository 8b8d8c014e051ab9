<!-- The README's main job: a simulated hand driven by random actions, headless.
     roslaunch modex demo.launch hand:=allegro duration:=5 -->
<launch>
  <arg name="hand" default="allegro"/>
  <arg name="duration" default="5"/>
  <include file="$(find modex)/launch/sim.launch">
    <arg name="hand" value="$(arg hand)"/>
    <arg name="rviz" value="false"/>
  </include>
  <group ns="hand">
    <node name="random_driver" pkg="modex" type="random_driver_node" output="screen" required="true">
      <param name="duration" value="$(arg duration)"/>
    </node>
  </group>
</launch>

<!-- The in-hand reorientation scene (issue 14) behind the hand interface, with robot_state_publisher and rviz.
     roslaunch modex inhand.launch task:=<target2|reorient8|reorient100> variant:=<name, empty: drawn from the seed>
       seed:=0 mode:=<realtime|lockstep> rviz:=true|false
     The MyoHand lies palm up with the object on its palm; /hand/object_state, the tf frames object and
     object_goal, and /hand/object_markers show the object and its goal. An episode ends on a drop or after
     50 steps (0.5 s of simulated time); /hand/reset starts the next (seed, variant, goal).
     mode:=lockstep serves /hand/step and publishes /clock, and sets /use_sim_time (use_sim_time:=false
     leaves it) so that robot_state_publisher and rviz run on the simulator's clock. -->
<launch>
  <arg name="task" default="reorient8"/>
  <arg name="variant" default=""/>
  <arg name="seed" default="0"/>
  <arg name="mode" default="realtime"/>
  <arg name="rviz" default="true"/>
  <arg name="real_time_factor" default="1.0"/>
  <arg name="randomise_object_pose" default="true"/>
  <!-- settled: the object at rest on the palm; authors: MyoSuite's tilted start, falling onto it -->
  <arg name="start" default="settled"/>
  <arg name="use_sim_time" default="$(eval mode == 'lockstep')"/>
  <param name="/use_sim_time" value="$(arg use_sim_time)"/>
  <group ns="hand">
    <!-- The scene's hand is the MyoHand of this URDF (the same joints; test_inhand_sim checks its
         fingertips against the scene's). The node places its root, forearm, in the world as the
         scene does (a static world -> forearm transform, palm up at the scene's pro_sup). -->
    <param name="robot_description" textfile="$(find modex)/models/myohand/myohand.urdf"/>
    <node name="sim_hand" pkg="modex" type="sim_hand_node" output="screen" required="true">
      <param name="scene" value="$(arg task)"/>
      <param name="variant" value="$(arg variant)"/>
      <param name="seed" value="$(arg seed)"/>
      <param name="package_root" value="$(find modex)"/>
      <param name="mode" value="$(arg mode)"/>
      <param name="real_time_factor" value="$(arg real_time_factor)"/>
      <param name="randomise_object_pose" value="$(arg randomise_object_pose)"/>
      <param name="start" value="$(arg start)"/>
    </node>
    <!-- every step (10 ms) and a reset (one frame, 2 ms, after the last step) reaches tf:
         robot_state_publisher drops joint states closer than 1 / publish_frequency (50 Hz) -->
    <node name="robot_state_publisher" pkg="robot_state_publisher" type="robot_state_publisher">
      <param name="publish_frequency" value="1000"/>
    </node>
  </group>
  <node if="$(arg rviz)" name="rviz" pkg="rviz" type="rviz" args="-d $(find modex)/config/rviz/inhand.rviz"/>
</launch>

<!-- The XHAND holding one of the paper's objects, seen by a simulated D415-like camera
     and tracked by its AprilTag, as the real setup would be (issue 15):
       roslaunch modex sim_camera.launch object:=cube|orange|cylinder rviz:=true
     sim_hand_node steps the scene (10 Hz) and publishes the object's ground truth on
     /hand/object_truth, for evaluation and the camera only; sim_camera_node renders it
     headless (MuJoCo 2.2 on EGL/Mesa) to /camera/image + /camera/camera_info; the tracker
     sees nothing but those: its poses are /tag_tracker/<object>/pose and .../state.
     emulated:=true: the XHAND bridge against the emulated hand (xhand_emulated.launch)
     holding the object instead of sim_hand_node; the ground truth then comes from the
     emulator (/hand/xhand_emulator/object_truth). -->
<launch>
  <arg name="object" default="cube"/>
  <arg name="emulated" default="false"/>
  <arg name="rviz" default="false"/>
  <arg name="mode" default="realtime"/>
  <arg name="rate" default="30"/>
  <arg name="encoding" default="mono8"/>
  <arg name="noise_sigma" default="0"/>
  <arg name="blur_sigma" default="0"/>
  <group ns="hand" unless="$(arg emulated)">
    <param name="robot_description" textfile="$(find modex)/models/xhand/xhand.urdf"/>
    <node name="sim_hand" pkg="modex" type="sim_hand_node" output="screen" required="true">
      <param name="scene" value="$(arg object)"/>
      <param name="package_root" value="$(find modex)"/>
      <param name="mode" value="$(arg mode)"/>
    </node>
    <node name="robot_state_publisher" pkg="robot_state_publisher" type="robot_state_publisher"/>
  </group>
  <include if="$(arg emulated)" file="$(find modex)/launch/xhand_emulated.launch">
    <arg name="rviz" value="false"/>
    <arg name="scene" value="$(arg object)"/>
  </include>
  <node ns="camera" name="sim_camera" pkg="modex" type="sim_camera_node" output="screen" required="true">
    <param name="scene" value="$(arg object)"/>
    <param name="package_root" value="$(find modex)"/>
    <param name="rate" value="$(arg rate)"/>
    <param name="encoding" value="$(arg encoding)"/>
    <param name="noise_sigma" value="$(arg noise_sigma)"/>
    <param name="blur_sigma" value="$(arg blur_sigma)"/>
    <remap from="joint_states" to="/hand/joint_states"/>
    <remap from="object_truth" to="/hand/object_truth" unless="$(arg emulated)"/>
    <remap from="object_truth" to="/hand/xhand_emulator/object_truth" if="$(arg emulated)"/>
  </node>
  <node name="tag_tracker" pkg="modex" type="tag_tracker_node" output="screen">
    <param name="config" value="$(find modex)/config/tags/objects.yaml"/>
    <remap from="image" to="/camera/image"/>
    <remap from="camera_info" to="/camera/camera_info"/>
  </node>
  <node if="$(arg rviz)" name="rviz" pkg="rviz" type="rviz" args="-d $(find modex)/config/rviz/hand.rviz"/>
</launch>

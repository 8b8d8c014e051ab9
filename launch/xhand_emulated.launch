<!-- The XHAND bridge against the emulated hand on a pseudo-terminal: the hand
     interface (hand/state, hand/joint_states, hand/command, hand/get_info,
     hand/estop) with no hardware. For a real hand use xhand.launch's
     parameters (transport, device) instead of the emulator.
     roslaunch modex xhand_emulated.launch rviz:=false
     scene:=cube|orange|cylinder: the emulated hand holds that object; its ground truth is
     /hand/xhand_emulator/object_truth (for sim_camera_node, remapped; never the tracker). -->
<launch>
  <arg name="rviz" default="true"/>
  <arg name="link" default="/tmp/modex_xhand_emulated"/>
  <arg name="rate" default="10"/>
  <arg name="scene" default=""/>
  <arg name="reply_timeout" default=""/>  <!-- s; unset: derived from the rate -->
  <group ns="hand">
    <param name="robot_description" textfile="$(find modex)/models/xhand/xhand.urdf"/>
    <node name="xhand_emulator" pkg="modex" type="xhand_emulator_node" output="screen" required="true">
      <param name="package_root" value="$(find modex)"/>
      <param name="link" value="$(arg link)"/>
      <param name="hand_id" value="0"/>
      <param name="scene" value="$(arg scene)"/>
    </node>
    <node name="xhand_bridge" pkg="modex" type="xhand_bridge_node" output="screen" required="true">
      <param name="package_root" value="$(find modex)"/>
      <param name="transport" value="serial"/>
      <param name="device" value="$(arg link)"/>
      <param name="hand_id" value="0"/>
      <param name="rate" value="$(arg rate)"/>
      <param if="$(eval arg('reply_timeout') != '')" name="reply_timeout" value="$(arg reply_timeout)"/>
    </node>
    <node name="robot_state_publisher" pkg="robot_state_publisher" type="robot_state_publisher"/>
  </group>
  <node if="$(arg rviz)" name="rviz" pkg="rviz" type="rviz" args="-d $(find modex)/config/rviz/hand.rviz"/>
</launch>

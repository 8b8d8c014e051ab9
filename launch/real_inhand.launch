<!-- The paper's real-world in-hand rotation on the XHAND (issue 15, docs/real_inhand.md):
     the hand, a camera, the tag tracker, planner_node (~rotate) and trainer_node, and with
     rehearse:=true the whole experiment (real_inhand_rehearsal_node: exploration, the hand
     model, online learning of the object model, 10 evaluated targets).
       roslaunch modex real_inhand.launch emulated:=true object:=cube rviz:=true
           the rehearsal: sim_hand_node serves the scene in lockstep (episodes reset the
           object), sim_camera_node renders it, the tracker sees only the images
       roslaunch modex real_inhand.launch emulated:=true wire:=true rehearse:=false
           the emulated XHAND behind the wire protocol and the bridge, at its own 10 Hz
           (no resets: call ~rotate by hand)
       roslaunch modex real_inhand.launch emulated:=false device:=/dev/ttyUSB0 image:=/camera/color/image_raw camera_info:=/camera/color/camera_info
           the real hand and a RealSense (rehearse:=false: a person puts the object back)
     camera_pose:=tilted renders from config/cameras/tilted.yaml (45 deg, the cube's side tags in
     view) and gives the tracker the world's axes as its yaw reference (yaw_reference_frame).
     Budgets (simulated hand time): explore_seconds (1200: the paper's 20 minutes),
     online_seconds (1800: its 30 minutes), eval_targets (10). run_dir keeps the run; it
     resumes where it stopped. -->
<launch>
  <arg name="object" default="cube"/>
  <arg name="emulated" default="true"/>
  <arg name="wire" default="false"/>
  <arg name="rehearse" default="$(arg emulated)"/>
  <arg name="rviz" default="false"/>
  <arg name="device" default="/dev/ttyUSB0"/>
  <arg name="image" default="/camera/image"/>
  <arg name="camera_info" default="/camera/camera_info"/>
  <arg name="run_dir" default="$(env HOME)/.ros/modex_real_inhand/$(arg object)"/>
  <arg name="csv" default="$(arg run_dir)/real_inhand.csv"/>
  <arg name="explore_seconds" default="1200"/>
  <arg name="online_seconds" default="1800"/>
  <arg name="eval_targets" default="10"/>
  <!-- a name: the run's model evaluated again under it (e.g. with other planner settings), its rows to csv -->
  <arg name="evaluation" default=""/>
  <!-- a run folder: a new run starts from its exploration (bags, hand model, counters), only the online phase runs -->
  <arg name="exploration_from" default=""/>
  <arg name="iteration_rollouts" default="10"/>
  <arg name="rollout_steps" default="50"/>
  <arg name="episode_steps" default="50"/>
  <arg name="hand_epochs" default="30"/>
  <arg name="object_epochs" default="30"/>
  <arg name="method" default="ours"/>
  <arg name="samples" default="300"/>
  <!-- true: CEM keeps its last plan, shifted (the default: mean 0, variance 1 every step, as the
       authors' in-hand CEM; docs/real_inhand.md compares the two) -->
  <arg name="warm_start" default="false"/>
  <!-- > 0: smooth plans, each step's joint targets at most this far (of [-1, 1]) from the last
       (~rotate_max_action_change; 0.25 matches explore_mode:=walk's steps); 0: unconstrained -->
  <arg name="max_action_change" default="0"/>
  <!-- the rotation cost's yaw term (~rotate_orientation_term): cosine, 1 - cos of the error (flat near
       the goal); angle, |error| in rad (steep to the last degree) -->
  <arg name="orientation_term" default="cosine"/>
  <!-- the call stops once the tracker reads the yaw within this many degrees of the target
       (~rotate_stop_deg, (0, 3]); success is within 3 either way: 2 leaves a margin for the
       tracker's own error, so that the tracker and the truth agree at the border -->
  <arg name="stop_deg" default="3"/>
  <!-- the exploration's random joint targets (~rotate_explore): uniform, new every step (the authors');
       hold, each draw kept 2-6 steps (longer strokes that turn the object); walk, a random walk -->
  <arg name="explore_mode" default="uniform"/>
  <arg name="threads" default="1"/>
  <arg name="seed" default="0"/>
  <arg name="noise_sigma" default="0"/>
  <arg name="blur_sigma" default="0"/>
  <arg name="rotate_model" default=""/>
  <arg name="link" default="/tmp/modex_xhand_emulated"/>  <!-- wire:=true: the emulator's pseudo-terminal -->
  <arg name="camera_pose" default=""/>  <!-- a file of config/cameras/ (tilted): the rendered camera's pose; default straight above the palm -->
  <!-- the tracker's yaw relative to this frame's axes (tf from it to the camera): a camera at a slant needs it
       (docs/vision.md); "" = relative to the camera-facing orientation. The rendered camera publishes world -> itself. -->
  <arg name="yaw_reference_frame" default="$(eval 'world' if camera_pose else '')"/>
  <arg name="camera_prefix" default=""/>  <!-- a launch-prefix for the rendered camera (the rehearsal test starts it late) -->

  <!-- the hand -->
  <group ns="hand" if="$(arg emulated)">
    <group unless="$(arg wire)">
      <param name="robot_description" textfile="$(find modex)/models/xhand/xhand.urdf"/>
      <node name="sim_hand" pkg="modex" type="sim_hand_node" output="screen" required="true">
        <param name="scene" value="$(arg object)"/>
        <param name="package_root" value="$(find modex)"/>
        <param name="mode" value="lockstep"/>
      </node>
      <!-- lockstep stamps are the scene's time (from 0), not the wall's: ignore_timestamp makes it publish
           every state however close their stamps; it still warns every 10 s that the JointState is
           "seconds old" against the wall clock, which is harmless here -->
      <node name="robot_state_publisher" pkg="robot_state_publisher" type="robot_state_publisher">
        <param name="ignore_timestamp" value="true"/>
      </node>
    </group>
  </group>
  <include if="$(eval arg('emulated') and arg('wire'))" file="$(find modex)/launch/xhand_emulated.launch">
    <arg name="rviz" value="false"/>
    <arg name="scene" value="$(arg object)"/>
    <arg name="link" value="$(arg link)"/>
  </include>
  <include unless="$(arg emulated)" file="$(find modex)/launch/xhand.launch">
    <arg name="rviz" value="false"/>
    <arg name="device" value="$(arg device)"/>
  </include>

  <!-- the camera: rendered from the scene when emulated, a real one's topics otherwise -->
  <node if="$(arg emulated)" ns="camera" name="sim_camera" pkg="modex" type="sim_camera_node" output="screen" required="true"
        launch-prefix="$(arg camera_prefix)">
    <param name="scene" value="$(arg object)"/>
    <param name="package_root" value="$(find modex)"/>
    <param name="noise_sigma" value="$(arg noise_sigma)"/>
    <param name="blur_sigma" value="$(arg blur_sigma)"/>
    <rosparam if="$(eval camera_pose != '')" command="load" file="$(find modex)/config/cameras/$(arg camera_pose).yaml"/>
    <remap from="joint_states" to="/hand/joint_states"/>
    <remap from="object_truth" to="/hand/object_truth" unless="$(arg wire)"/>
    <remap from="object_truth" to="/hand/xhand_emulator/object_truth" if="$(arg wire)"/>
  </node>
  <node name="tag_tracker" pkg="modex" type="tag_tracker_node" output="screen" required="true">
    <param name="config" value="$(find modex)/config/tags/objects.yaml"/>
    <param name="yaw_reference_frame" value="$(arg yaw_reference_frame)"/>
    <remap from="image" to="$(arg image)"/>
    <remap from="camera_info" to="$(arg camera_info)"/>
  </node>

  <!-- the internal model: planner and trainer -->
  <node name="planner" pkg="modex" type="planner_node" output="screen" required="true">
    <param name="setting" value="sequential"/>
    <param name="rotate_object" value="$(arg object)"/>
    <param name="rotate_samples" value="$(arg samples)"/>
    <param name="rotate_warm_start" value="$(arg warm_start)"/>
    <param name="rotate_max_action_change" value="$(arg max_action_change)"/>
    <param name="rotate_orientation_term" value="$(arg orientation_term)"/>
    <param name="rotate_stop_deg" value="$(arg stop_deg)"/>
    <param name="rotate_explore" value="$(arg explore_mode)"/>
    <param name="rotate_threads" value="$(arg threads)"/>
    <param name="rotate_model" value="$(arg rotate_model)"/>
  </node>
  <node name="trainer" pkg="modex" type="trainer_node" output="screen" required="true">
    <param name="threads" value="1"/>
  </node>

  <node if="$(arg rehearse)" name="rehearsal" pkg="modex" type="real_inhand_rehearsal_node" output="screen" required="true">
    <param name="object" value="$(arg object)"/>
    <param name="run_dir" value="$(arg run_dir)"/>
    <param name="csv" value="$(arg csv)"/>
    <param name="explore_seconds" value="$(arg explore_seconds)"/>
    <param name="online_seconds" value="$(arg online_seconds)"/>
    <param name="eval_targets" value="$(arg eval_targets)"/>
    <param name="evaluation" value="$(arg evaluation)"/>
    <param name="exploration_from" value="$(arg exploration_from)"/>
    <param name="iteration_rollouts" value="$(arg iteration_rollouts)"/>
    <param name="rollout_steps" value="$(arg rollout_steps)"/>
    <param name="episode_steps" value="$(arg episode_steps)"/>
    <param name="hand_epochs" value="$(arg hand_epochs)"/>
    <param name="object_epochs" value="$(arg object_epochs)"/>
    <param name="method" value="$(arg method)"/>
    <param name="seed" value="$(arg seed)"/>
  </node>
  <node if="$(arg rviz)" name="rviz" pkg="rviz" type="rviz" args="-d $(find modex)/config/rviz/hand.rviz"/>
</launch>

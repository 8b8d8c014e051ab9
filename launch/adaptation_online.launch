<!-- The online adaptation study through ROS (issue 16): a simulated hand in lockstep, the
     internal-model planner with or without ~adapt, and online_adaptation_study_node driving
     ~reach over a stream of targets with a fault injected by set_fault after fault_after of
     them. The driver is required: the launch ends when its rows are written.
       roslaunch modex adaptation_online.launch hand:=allegro scenario:="fatigue 0.4 (all)" adapt:=true \
         forward:=/path/f.modex inverse:=/path/i.modex output:=/tmp/adaptation_online_ros.csv
     `modex eval adaptation - -online - -through ros` runs it per scenario (models trained first).
     The ~adapt_* values are those of the in-process study (`eval adaptation - -online`). -->
<launch>
  <arg name="hand" default="allegro"/>
  <arg name="setting" default="quasi_static"/>
  <arg name="scenario" default="fatigue 0.4 (all)"/>
  <arg name="adapt" default="true"/>
  <arg name="forward"/>
  <arg name="inverse"/>
  <arg name="output"/>
  <arg name="targets" default="400"/>
  <arg name="fault_after" default="150"/>
  <arg name="block" default="25"/>
  <arg name="steps" default="$(eval 3 if arg('setting') == 'quasi_static' else 50)"/>
  <arg name="seed" default="0"/>
  <arg name="calibration_steps" default="100"/>
  <arg name="finetune_epochs" default="30"/>
  <arg name="finetune_learning_rate" default="0.001"/>
  <arg name="min_samples" default="100"/>
  <arg name="refit_every" default="100"/>
  <arg name="refine_until" default="1000"/>
  <arg name="adapted_models" default=""/>
  <group ns="hand">
    <node name="sim_hand" pkg="modex" type="sim_hand_node" required="true">
      <param name="hand" value="$(arg hand)"/>
      <param name="package_root" value="$(find modex)"/>
      <param name="mode" value="lockstep"/>
      <param name="setting" value="$(arg setting)"/>
      <param name="seed" value="$(arg seed)"/>
    </node>
  </group>
  <node name="planner" pkg="modex" type="planner_node" required="true">
    <param name="setting" value="$(arg setting)"/>
    <param name="mode" value="sync"/>
    <param name="method" value="modex"/>
    <param name="forward_model" value="$(arg forward)"/>
    <param name="inverse_model" value="$(arg inverse)"/>
    <!-- the other core fine-tunes -->
    <param name="threads" value="1"/>
    <param name="adapt" value="$(arg adapt)"/>
    <param name="adapt_calibration_steps" value="$(arg calibration_steps)"/>
    <param name="adapt_epochs" value="$(arg finetune_epochs)"/>
    <param name="adapt_learning_rate" value="$(arg finetune_learning_rate)"/>
    <param name="adapt_min_samples" value="$(arg min_samples)"/>
    <param name="adapt_refit_every" value="$(arg refit_every)"/>
    <param name="adapt_refine_until" value="$(arg refine_until)"/>
    <!-- empty: the node's default, ROS_HOME/modex_adapted -->
    <param name="adapt_output_dir" value="$(arg adapted_models)" unless="$(eval arg('adapted_models') == '')"/>
  </node>
  <node name="online_adaptation_study" pkg="modex" type="online_adaptation_study_node" output="screen"
        required="true">
    <param name="hand" value="$(arg hand)"/>
    <param name="setting" value="$(arg setting)"/>
    <param name="scenario" value="$(arg scenario)"/>
    <param name="targets" value="$(arg targets)"/>
    <param name="fault_after" value="$(arg fault_after)"/>
    <param name="block" value="$(arg block)"/>
    <param name="steps" value="$(arg steps)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="output" value="$(arg output)"/>
  </node>
</launch>

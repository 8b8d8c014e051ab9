<!-- A simulated hand and the internal-model planner:
     roslaunch modex reach.launch hand:=allegro setting:=quasi_static forward:=/tmp/f.modex inverse:=/tmp/i.modex
     rosservice call /planner/reach "{target: [...], method: modex}"
     Real time (the hand on its own clock, MPC as MuJoCo MPC runs it): mode:=realtime
       roslaunch modex reach.launch hand:=myohand setting:=sequential mode:=realtime forward:=... inverse:=...
       rostopic echo /planner/realtime      (deadline misses, plan age, replans per second)
     Gestures (quasi-static models): rosservice call /planner/gesture "{name: ok}"
     or, with an LLM:  roslaunch ... llm_url:=http://127.0.0.1:8080/v1 llm_model:=qwen2.5-coder
                       rosservice call /planner/gesture "{text: 'peace sign', save_as: peace}" -->
<launch>
  <arg name="hand" default="allegro"/>
  <arg name="setting" default="quasi_static"/>
  <arg name="method" default="modex"/>
  <arg name="forward" default=""/>
  <arg name="inverse" default=""/>
  <arg name="mode" default="lockstep"/>
  <!-- the planner: sync (plan, execute one step, plan again) or realtime (plan::reachRealtime);
       default: realtime for a realtime hand, sync in lockstep -->
  <arg name="planner_mode" default="$(eval 'realtime' if arg('mode') == 'realtime' else 'sync')"/>
  <arg name="rviz" default="false"/>
  <!-- the planner's threads (the sample batch split across them); empty: all cores -->
  <arg name="threads" default=""/>
  <!-- an OpenAI-compatible chat-completion server; the key is read from the named environment variable -->
  <arg name="llm_url" default="https://api.openai.com/v1"/>
  <arg name="llm_model" default="gpt-4"/>
  <arg name="llm_api_key_env" default="OPENAI_API_KEY"/>
  <include file="$(find modex)/launch/sim.launch">
    <arg name="hand" value="$(arg hand)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="setting" value="$(arg setting)"/>
    <arg name="rviz" value="$(arg rviz)"/>
  </include>
  <node name="planner" pkg="modex" type="planner_node" output="screen">
    <param name="setting" value="$(arg setting)"/>
    <param name="mode" value="$(arg planner_mode)"/>
    <param name="method" value="$(arg method)"/>
    <param name="forward_model" value="$(arg forward)"/>
    <param name="inverse_model" value="$(arg inverse)"/>
    <param name="threads" type="int" value="$(arg threads)" unless="$(eval arg('threads') == '')"/>
    <param name="llm_url" value="$(arg llm_url)"/>
    <param name="llm_model" value="$(arg llm_model)"/>
    <param name="llm_api_key_env" value="$(arg llm_api_key_env)"/>
  </node>
</launch>

<!-- The trainer: rosservice call /trainer/train "{kind: forward, bags: [/tmp/allegro.bag], output: /tmp/allegro_forward.modex}" -->
<launch>
  <arg name="threads" default="1"/>
  <node name="trainer" pkg="modex" type="trainer_node" output="screen">
    <param name="threads" value="$(arg threads)"/>
  </node>
</launch>

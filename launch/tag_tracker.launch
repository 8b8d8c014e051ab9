<!-- AprilTag tracker on a camera driver's topics (default: realsense2_camera's colour stream).
     roslaunch modex tag_tracker.launch image:=/my_cam/image_raw camera_info:=/my_cam/camera_info -->
<launch>
  <arg name="image" default="/camera/color/image_raw"/>
  <arg name="camera_info" default="/camera/color/camera_info"/>
  <arg name="config" default="$(find modex)/config/tags/objects.yaml"/>
  <arg name="camera_frame" default=""/>  <!-- empty: the image's frame_id -->
  <node name="tag_tracker" pkg="modex" type="tag_tracker_node" output="screen">
    <param name="config" value="$(arg config)"/>
    <param name="camera_frame" value="$(arg camera_frame)"/>
    <remap from="image" to="$(arg image)"/>
    <remap from="camera_info" to="$(arg camera_info)"/>
  </node>
</launch>

<!-- The selfview node beside a robot driver: the corrected gripper -> camera tf at frame rate.
     roslaunch selfview selfview.launch device:=/dev/video1 camera_file:=... gripper_file:=... hand_eye_file:=...
     source:=topic reads image:=/usb_cam/image_raw instead of opening the device itself. -->
<launch>
  <arg name="source" default="v4l2"/>              <!-- v4l2 | topic | sim -->
  <arg name="device" default="/dev/video0"/>
  <arg name="pixel_format" default="GREY"/>
  <arg name="image" default="image_raw"/>          <!-- source:=topic -->
  <arg name="config" default="$(find selfview)/config/selfview.yaml"/>
  <arg name="camera_file" default=""/>
  <arg name="gripper_file" default=""/>
  <arg name="hand_eye_file" default=""/>
  <arg name="gripper_frame" default="gripper"/>
  <arg name="camera_frame" default="camera_optical_frame"/>
  <arg name="nodelet_manager" default=""/>         <!-- non-empty: load into this manager (zero-copy with a camera nodelet) -->

  <group if="$(eval nodelet_manager == '')">
    <node pkg="selfview" type="selfview_node" name="selfview" output="screen" required="true">
      <rosparam command="load" file="$(arg config)"/>
      <param name="online_file" value="$(find selfview)/config/online.yaml"/>
      <param name="source" value="$(arg source)"/>
      <param name="v4l2/device" value="$(arg device)"/>
      <param name="v4l2/pixel_format" value="$(arg pixel_format)"/>
      <param name="topic/image" value="$(arg image)"/>
      <param name="camera_file" value="$(arg camera_file)"/>
      <param name="gripper_file" value="$(arg gripper_file)"/>
      <param name="hand_eye_file" value="$(arg hand_eye_file)"/>
      <param name="gripper_frame" value="$(arg gripper_frame)"/>
      <param name="camera_frame" value="$(arg camera_frame)"/>
    </node>
  </group>
  <group unless="$(eval nodelet_manager == '')">
    <node pkg="nodelet" type="nodelet" name="selfview" args="load selfview/SelfViewNodelet $(arg nodelet_manager)" output="screen">
      <rosparam command="load" file="$(arg config)"/>
      <param name="online_file" value="$(find selfview)/config/online.yaml"/>
      <param name="source" value="$(arg source)"/>
      <param name="v4l2/device" value="$(arg device)"/>
      <param name="v4l2/pixel_format" value="$(arg pixel_format)"/>
      <param name="topic/image" value="$(arg image)"/>
      <param name="camera_file" value="$(arg camera_file)"/>
      <param name="gripper_file" value="$(arg gripper_file)"/>
      <param name="hand_eye_file" value="$(arg hand_eye_file)"/>
      <param name="gripper_frame" value="$(arg gripper_frame)"/>
      <param name="camera_frame" value="$(arg camera_frame)"/>
    </node>
  </group>
</launch>

<!-- The selfview node beside a robot driver: the corrected gripper -> camera tf at frame rate.
     roslaunch selfview selfview.launch video_device:=/dev/video1 camera_file:=... gripper_file:=... hand_eye_file:=...
     source:=topic reads image:=/usb_cam/image_raw (and its camera_info) instead of opening the device itself.
     Every argument left empty keeps the value of the config file (config/selfview.yaml): a <param> is set
     only for an argument that is given. -->
<launch>
  <arg name="config" default="$(find selfview)/config/selfview.yaml" doc="the node's parameter file, loaded first"/>
  <arg name="online_file" default="$(find selfview)/config/online.yaml" doc="the on-line calibrator's settings"/>
  <arg name="source" default="" doc="v4l2 | topic | sim (empty: the config file's, v4l2)"/>
  <arg name="video_device" default="" doc="source v4l2: the device (empty: the config file's, /dev/video0)"/>
  <arg name="device" default="" doc="the older name of video_device"/>
  <arg name="pixel_format" default="" doc="source v4l2: YUYV | MJPG | GREY (empty: the config file's, YUYV)"/>
  <arg name="image_width" default="" doc="source v4l2: must be camera_file's width (empty: the config file's)"/>
  <arg name="image_height" default="" doc="source v4l2: must be camera_file's height (empty: the config file's)"/>
  <arg name="framerate" default="" doc="source v4l2: requested frame rate, Hz (empty: the config file's, 30)"/>
  <arg name="image" default="" doc="source topic: the image topic, e.g. /usb_cam/image_raw (empty: image_raw)"/>
  <arg name="camera_info" default="" doc="source topic: true | false | auto, subscribe to the image's camera_info"/>
  <arg name="camera_file" default="" doc="camera.yaml (required unless source sim or camera_info_url)"/>
  <arg name="camera_info_url" default="" doc="instead of camera_file: the camera's ROS calibration (ost.yaml; file:// or package://), fitted to selfview's model"/>
  <arg name="gripper_file" default="" doc="gripper.yaml (required unless source sim)"/>
  <arg name="hand_eye_file" default="" doc="hand_eye.yaml, the reference sent at start (required unless source sim)"/>
  <arg name="gripper_frame" default="" doc="tf parent (empty: gripper)"/>
  <arg name="camera_frame" default="" doc="tf child, the optical frame (empty: camera_optical_frame)"/>
  <arg name="camera_root_frame" default="" doc="set when the camera driver's URDF owns ROOT -> camera_frame: the node then sends gripper -> ROOT"/>
  <arg name="nodelet_manager" default="" doc="non-empty: load into this manager (zero-copy with a camera nodelet)"/>
  <arg name="respawn" default="true" doc="restart the node when it exits (a camera unplugged for good, a bad file)"/>
  <arg name="view" default="false" doc="start rviz with rviz/selfview.rviz (tf, the debug image, the pose with its covariance)"/>

  <group if="$(eval nodelet_manager == '')">
    <node pkg="selfview" type="selfview_node" name="selfview" output="screen" respawn="$(arg respawn)" respawn_delay="2">
      <rosparam command="load" file="$(arg config)"/>
      <param if="$(eval online_file != '')" name="online_file" value="$(arg online_file)"/>
      <param if="$(eval source != '')" name="source" value="$(arg source)"/>
      <param if="$(eval video_device != '')" name="video_device" value="$(arg video_device)"/>
      <param if="$(eval device != '' and video_device == '')" name="video_device" value="$(arg device)"/>
      <param if="$(eval pixel_format != '')" name="pixel_format" value="$(arg pixel_format)"/>
      <param if="$(eval image_width != '')" name="image_width" value="$(arg image_width)"/>
      <param if="$(eval image_height != '')" name="image_height" value="$(arg image_height)"/>
      <param if="$(eval framerate != '')" name="framerate" value="$(arg framerate)"/>
      <param if="$(eval image != '')" name="topic/image" value="$(arg image)"/>
      <param if="$(eval camera_info != '')" name="topic/camera_info" value="$(arg camera_info)"/>
      <param if="$(eval camera_file != '')" name="camera_file" value="$(arg camera_file)"/>
      <param if="$(eval camera_info_url != '')" name="camera_info_url" value="$(arg camera_info_url)"/>
      <param if="$(eval gripper_file != '')" name="gripper_file" value="$(arg gripper_file)"/>
      <param if="$(eval hand_eye_file != '')" name="hand_eye_file" value="$(arg hand_eye_file)"/>
      <param if="$(eval gripper_frame != '')" name="gripper_frame" value="$(arg gripper_frame)"/>
      <param if="$(eval camera_frame != '')" name="camera_frame" value="$(arg camera_frame)"/>
      <param if="$(eval camera_root_frame != '')" name="camera_root_frame" value="$(arg camera_root_frame)"/>
    </node>
  </group>
  <group unless="$(eval nodelet_manager == '')">
    <node pkg="nodelet" type="nodelet" name="selfview" args="load selfview/SelfViewNodelet $(arg nodelet_manager)"
          output="screen" respawn="$(arg respawn)" respawn_delay="2">
      <rosparam command="load" file="$(arg config)"/>
      <param if="$(eval online_file != '')" name="online_file" value="$(arg online_file)"/>
      <param if="$(eval source != '')" name="source" value="$(arg source)"/>
      <param if="$(eval video_device != '')" name="video_device" value="$(arg video_device)"/>
      <param if="$(eval device != '' and video_device == '')" name="video_device" value="$(arg device)"/>
      <param if="$(eval pixel_format != '')" name="pixel_format" value="$(arg pixel_format)"/>
      <param if="$(eval image_width != '')" name="image_width" value="$(arg image_width)"/>
      <param if="$(eval image_height != '')" name="image_height" value="$(arg image_height)"/>
      <param if="$(eval framerate != '')" name="framerate" value="$(arg framerate)"/>
      <param if="$(eval image != '')" name="topic/image" value="$(arg image)"/>
      <param if="$(eval camera_info != '')" name="topic/camera_info" value="$(arg camera_info)"/>
      <param if="$(eval camera_file != '')" name="camera_file" value="$(arg camera_file)"/>
      <param if="$(eval camera_info_url != '')" name="camera_info_url" value="$(arg camera_info_url)"/>
      <param if="$(eval gripper_file != '')" name="gripper_file" value="$(arg gripper_file)"/>
      <param if="$(eval hand_eye_file != '')" name="hand_eye_file" value="$(arg hand_eye_file)"/>
      <param if="$(eval gripper_frame != '')" name="gripper_frame" value="$(arg gripper_frame)"/>
      <param if="$(eval camera_frame != '')" name="camera_frame" value="$(arg camera_frame)"/>
      <param if="$(eval camera_root_frame != '')" name="camera_root_frame" value="$(arg camera_root_frame)"/>
    </node>
  </group>

  <include if="$(arg view)" file="$(find selfview)/launch/view.launch">
    <arg name="node" value="selfview"/>
  </include>
</launch>

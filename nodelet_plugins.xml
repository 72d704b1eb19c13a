<library path="lib/libselfview_nodelet">
  <class name="selfview/SelfViewNodelet" type="selfview::SelfViewNodelet" base_class_type="nodelet::Nodelet">
    <description>Self-viewing eye-on-hand calibration: the corrected gripper-to-camera tf at frame rate.</description>
  </class>
</library>

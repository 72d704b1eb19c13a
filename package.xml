<?xml version="1.0"?>
<package format="2">
  <name>selfview</name>
  <version>0.1.0</version>
  <description>
    Self-viewing eye-on-hand calibration (Meinicke and Zhang): off-line hand-eye
    calibration by the Plane Coincidence Constraint from one image, and on-line
    monitoring, update and recalibration of the gripper-to-camera transform.
  </description>
  <maintainer email="selfview@example.org">selfview developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>

  <depend>roscpp</depend>
  <depend>eigen</depend>
  <depend>yaml-cpp</depend>
  <depend>libopencv-dev</depend>
  <build_depend>nlohmann-json-dev</build_depend>
  <build_depend>cli11</build_depend>

  <test_depend>gtest</test_depend>
  <test_depend>rostest</test_depend>
</package>

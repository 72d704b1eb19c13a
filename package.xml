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

  <!-- the node -->
  <depend>tf2</depend>
  <depend>tf2_ros</depend>
  <depend>tf2_eigen</depend>
  <depend>tf2_geometry_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>std_srvs</depend>
  <depend>cv_bridge</depend>
  <depend>image_transport</depend>
  <depend>diagnostic_updater</depend>
  <depend>dynamic_reconfigure</depend>
  <depend>nodelet</depend>
  <depend>pluginlib</depend>
  <depend>libv4l-dev</depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>gtest</test_depend>
  <test_depend>rostest</test_depend>
  <export>
    <nodelet plugin="${prefix}/nodelet_plugins.xml"/>
  </export>
</package>

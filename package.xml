<?xml version="1.0"?>
<package format="3">
  <name>selfview</name>
  <version>0.1.0</version>
  <description>
    Self-viewing eye-on-hand calibration (Meinicke and Zhang): off-line hand-eye
    calibration by the Plane Coincidence Constraint from one image, and on-line
    monitoring, update and recalibration of the gripper-to-camera transform.
  </description>
  <maintainer email="selfview@example.org">selfview developers</maintainer>
  <license>BSD-3-Clause</license>

  <!-- Every dependency, each once, under its rosdep key. scripts/rosdep.yaml maps
       each key to its Debian bookworm package(s); scripts/lib.sh installs from that,
       and scripts/check-deps fails when the code uses a package not declared here. -->

  <!-- Build tools: the compiler, CMake and catkin; ccache when found. -->
  <buildtool_depend>catkin</buildtool_depend>
  <buildtool_depend>cmake</buildtool_depend>
  <buildtool_depend>build-essential</buildtool_depend>
  <buildtool_depend>ccache</buildtool_depend>

  <!-- The ROS-free core: headers of these are included by the installed headers. -->
  <depend>eigen</depend>
  <depend>yaml-cpp</depend>
  <depend>libopencv-dev</depend>
  <depend>libvisp-dev</depend>
  <depend>libceres-dev</depend>
  <depend>nlohmann-json-dev</depend>
  <depend>libv4l-dev</depend>
  <build_depend>cli11</build_depend>
  <!-- make-plate: cairo draws the PDF and SVG, in DejaVu Sans. -->
  <depend>libcairo2-dev</depend>
  <exec_depend>fonts-dejavu-core</exec_depend>

  <!-- The node (msg/Status.msg, srv/CalibrateOffline.srv: message_generation). -->
  <build_depend>message_generation</build_depend>
  <depend>roscpp</depend>
  <depend>boost</depend>
  <depend>tf2</depend>
  <depend>tf2_ros</depend>
  <depend>tf2_eigen</depend>
  <depend>tf2_geometry_msgs</depend>
  <depend>tf2_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>std_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>std_srvs</depend>
  <depend>cv_bridge</depend>
  <depend>image_transport</depend>
  <!-- camera_info_url: a ROS calibration read as usb_cam reads it. -->
  <depend>camera_info_manager</depend>
  <depend>diagnostic_updater</depend>
  <depend>dynamic_reconfigure</depend>
  <depend>nodelet</depend>
  <depend>pluginlib</depend>
  <!-- The CLI's bag input (catkin build). -->
  <depend>rosbag_storage</depend>

  <!-- What the launch files and scripts run. -->
  <exec_depend>python3</exec_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>roslaunch</exec_depend>
  <exec_depend>rosbash</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- view:=true (launch/view.launch) only: optional, so that a robot or CI does not install a desktop
       (scripts/lib.sh skips a conditional dependency; rosdep installs it with SELFVIEW_VIEW=1). -->
  <exec_depend condition="$SELFVIEW_VIEW == 1">rviz</exec_depend>

  <!-- Tests and benchmarks (opencv-doc: real chessboard photographs). -->
  <test_depend>gtest</test_depend>
  <test_depend>rostest</test_depend>
  <test_depend>python3-rospkg</test_depend>
  <test_depend>benchmark</test_depend>
  <test_depend>opencv-doc</test_depend>
  <!-- ost.yaml as ROS's own parser reads and writes it (test/ros/test_ros_files.cpp). -->
  <test_depend>camera_calibration_parsers</test_depend>
  <!-- pdftoppm: the printed plate rasterised at 300 dpi (test/test_make_plate.cpp). -->
  <test_depend>poppler-utils</test_depend>
  <test_depend>shfmt</test_depend>
  <!-- The sanitizer builds and the libFuzzer targets (scripts/test, options sanitize and tsan):
       clang, libFuzzer, the OpenMP that the imported targets compile with (-fopenmp), and LLVM's
       symbolizer for the function names and lines in the sanitizers' reports. -->
  <test_depend>clang</test_depend>

  <export>
    <nodelet plugin="${prefix}/nodelet_plugins.xml"/>
  </export>
</package>

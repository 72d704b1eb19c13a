# rosdep key -> Debian bookworm package(s), one key a line, for every key that
# package.xml declares. scripts/lib.sh installs from it; scripts/check-deps
# accepts a Debian package only when it stands here under a declared key. It is
# also a rosdep source (see README: "Build in your own catkin workspace").
# A key lists every package whose files selfview uses directly, not only the
# one that pulls the others in.
benchmark: {debian: [libbenchmark-dev]}
boost: {debian: [libboost-dev, libboost1.74-dev]}
build-essential: {debian: [build-essential, g++, make]}
camera_calibration_parsers: {debian: [libcamera-calibration-parsers-dev]}
camera_info_manager: {debian: [libcamera-info-manager-dev]}
catkin: {debian: [catkin, python3-catkin-pkg, python3-empy]}
ccache: {debian: [ccache]}
clang: {debian: [clang-14, libclang-rt-14-dev, libomp-14-dev, llvm-14]}
cli11: {debian: [libcli11-dev]}
cmake: {debian: [cmake]}
cv_bridge: {debian: [libcv-bridge-dev]}
diagnostic_msgs: {debian: [libdiagnostic-msgs-dev, python3-diagnostic-msgs]}
diagnostic_updater: {debian: [libdiagnostic-updater-dev]}
dynamic_reconfigure: {debian: [libdynamic-reconfigure-config-init-mutex-dev, python3-dynamic-reconfigure]}
eigen: {debian: [libeigen3-dev]}
fonts-dejavu-core: {debian: [fonts-dejavu-core]}
geometry_msgs: {debian: [libgeometry-msgs-dev, python3-geometry-msgs, ros-geometry-msgs]}
gtest: {debian: [libgtest-dev, googletest]}
image_transport: {debian: [libimage-transport-dev]}
libcairo2-dev: {debian: [libcairo2-dev]}
libceres-dev: {debian: [libceres-dev]}
libopencv-dev: {debian: [libopencv-dev, libopencv-core-dev, libopencv-imgproc-dev, libopencv-imgcodecs-dev, libopencv-calib3d-dev]}
libv4l-dev: {debian: [libv4l-dev]}
libvisp-dev: {debian: [libvisp-dev, libvisp-core-dev, libvisp-vision-dev]}
message_generation: {debian: [ros-message-generation]}
nlohmann-json-dev: {debian: [nlohmann-json3-dev]}
nodelet: {debian: [libnodelet-dev, libnodeletlib-dev, libnodeletlib-tools]}
opencv-doc: {debian: [opencv-doc]}
pluginlib: {debian: [pluginlib-dev]}
poppler-utils: {debian: [poppler-utils]}
python3: {debian: [python3, python3-minimal]}
python3-matplotlib: {debian: [python3-matplotlib]}
python3-numpy: {debian: [python3-numpy]}
python3-rospkg: {debian: [python3-rospkg]}
python3-yaml: {debian: [python3-yaml]}
rviz: {debian: [rviz]}
robot_state_publisher: {debian: [ros-robot-state-publisher]}
roscpp: {debian: [libroscpp-dev, libroscpp-core-dev]}
rosbag_storage: {debian: [librosbag-storage-dev]}
rosbash: {debian: [rosbash]}
roslaunch: {debian: [python3-roslaunch]}
rospy: {debian: [python3-rospy]}
rostest: {debian: [python3-rostest, librostest-dev]}
shfmt: {debian: [shfmt]}
sensor_msgs: {debian: [libsensor-msgs-dev, python3-sensor-msgs]}
std_msgs: {debian: [libstd-msgs-dev, python3-std-msgs, ros-std-msgs]}
std_srvs: {debian: [libstd-srvs-dev, python3-std-srvs]}
tf2: {debian: [libtf2-dev]}
tf2_eigen: {debian: [libtf2-eigen-dev]}
tf2_geometry_msgs: {debian: [libtf2-geometry-msgs-dev]}
tf2_msgs: {debian: [libtf2-msgs-dev, python3-tf2-msgs]}
tf2_ros: {debian: [libtf2-ros-dev, python3-tf2-ros]}
yaml-cpp: {debian: [libyaml-cpp-dev]}

# Layer 2 and 3 of issue 7: the V4L2 grabber and the node's ROS-free sources
# (always), the conversions, the node and nodelet, launch files and rostests
# (with catkin).
include(${CMAKE_CURRENT_LIST_DIR}/v4l2.cmake)

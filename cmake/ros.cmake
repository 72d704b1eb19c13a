# Layer 2 and 3 of issue 7: the V4L2 grabber and the node's ROS-free sources
# (always), the conversions, the node and nodelet, launch files and rostests
# (with catkin).
include(${CMAKE_CURRENT_LIST_DIR}/v4l2.cmake)

# The node's ROS-free parts: the simulated source, the debug drawing.
add_library(selfview_node_parts src/node/sim_source.cpp src/node/debug_draw.cpp)
target_link_libraries(selfview_node_parts PUBLIC selfview_detect)
target_compile_options(selfview_node_parts PRIVATE ${SELFVIEW_WARNINGS})
set_target_properties(selfview_node_parts PROPERTIES POSITION_INDEPENDENT_CODE ON)
if(SELFVIEW_BUILD_TESTS)
  selfview_add_gtest(test_node_parts test/test_node_parts.cpp)
  target_link_libraries(test_node_parts selfview_node_parts)
endif()

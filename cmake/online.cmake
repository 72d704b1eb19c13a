# On-line calibration from images (issue 6): the ROS-free library
# selfview_online (src/online/), its tests and benchmarks.
find_package(VISP REQUIRED COMPONENTS visp_core visp_vision)

# corner_models() from the gripper model alone (additive to the front-end).
target_sources(selfview_detect PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/detect/corner_models_gripper.cpp)

# selfview_ros: the ROS layer. Its ROS-free half, selfview_node_parts (the
# simulated image source, the debug drawing, the health/stamp/save policy;
# built and tested with plain CMake too), and with catkin the conversions (include/selfview/ros, header-only),
# the node library selfview_ros, the node and the nodelet, the rostests.
selfview_add_library(selfview_node_parts src/node/sim_source.cpp src/node/debug_draw.cpp src/node/policy.cpp
  src/node/camera_info.cpp)
target_link_libraries(selfview_node_parts PUBLIC selfview_detect selfview_online selfview_sim PRIVATE yaml-cpp)
if(SELFVIEW_BUILD_CORE_TESTS)
  selfview_add_gtest(test_node_parts test/test_node_parts.cpp)
  target_link_libraries(test_node_parts selfview_node_parts)
  selfview_add_gtest(test_io test/test_io.cpp)
  selfview_add_gtest(test_node_policy test/test_node_policy.cpp)
  target_link_libraries(test_node_policy selfview_node_parts)
  selfview_add_gtest(test_node_camera_info test/test_node_camera_info.cpp)
  target_link_libraries(test_node_camera_info selfview_node_parts)
endif()

# --- with catkin: conversions, the node and nodelet, rostests ------------------
if(SELFVIEW_ROS)
  # selfview_ros_target(TARGET [PUBLIC]): ROS's headers and definitions for TARGET (the
  # directory's were taken off in CMakeLists.txt, so that the layers below compile without them).
  function(selfview_ros_target t)
    set(scope PRIVATE)
    if(ARGN)
      set(scope ${ARGN})
    endif()
    target_include_directories(${t} SYSTEM ${scope} ${catkin_INCLUDE_DIRS} ${SELFVIEW_ROS_INCLUDE_DIRS})
    target_compile_definitions(${t} ${scope} ${SELFVIEW_ROS_DEFINITIONS})
  endfunction()
  # The node's code (one class for the node and the nodelet); what links it gets ROS's headers.
  add_library(selfview_ros nodes/selfview_node.cpp nodes/sources.cpp)
  selfview_ros_target(selfview_ros PUBLIC)
  target_include_directories(selfview_ros PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/nodes
                             ${CATKIN_DEVEL_PREFIX}/${CATKIN_GLOBAL_INCLUDE_DESTINATION})
  target_link_libraries(selfview_ros PUBLIC selfview_node_parts selfview_online selfview_calib selfview_v4l2
                        ${catkin_LIBRARIES})
  add_dependencies(selfview_ros ${PROJECT_NAME}_gencfg ${PROJECT_NAME}_generate_messages_cpp)
  target_compile_options(selfview_ros PRIVATE ${SELFVIEW_WARNINGS})
  set_target_properties(selfview_ros PROPERTIES POSITION_INDEPENDENT_CODE ON)

  add_executable(selfview_node nodes/main.cpp)
  target_link_libraries(selfview_node selfview_ros)
  add_library(selfview_nodelet nodes/nodelet.cpp)
  target_link_libraries(selfview_nodelet selfview_ros)

  install(TARGETS selfview_node selfview_nodelet selfview_ros selfview_node_parts selfview_sim
    ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
    LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
    RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
  install(FILES nodelet_plugins.xml DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
  install(DIRECTORY cfg urdf rviz DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
  catkin_install_python(PROGRAMS scripts/demo_evaluator.py scripts/fake_joint_states.py scripts/static_tf.py
    DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

  if(SELFVIEW_BUILD_TESTS)
    selfview_add_gtest(test_tf_direction test/ros/test_tf_direction.cpp)
    selfview_ros_target(test_tf_direction)
    target_include_directories(test_tf_direction PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/test)
    target_link_libraries(test_tf_direction ${catkin_LIBRARIES})
    # export-urdf through tf2, ost.yaml through camera_calibration_parsers (tests only: the
    # product reads and writes ost.yaml with yaml-cpp, calib/camera_info.h).
    find_package(camera_calibration_parsers REQUIRED)
    selfview_add_gtest(test_ros_files test/ros/test_ros_files.cpp)
    selfview_ros_target(test_ros_files)
    target_include_directories(test_ros_files PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/test)
    target_include_directories(test_ros_files SYSTEM PRIVATE ${camera_calibration_parsers_INCLUDE_DIRS})
    target_link_libraries(test_ros_files selfview_calib ${camera_calibration_parsers_LIBRARIES} ${catkin_LIBRARIES})
    add_dependencies(test_ros_files selfview)
    # calibrate-camera --bag and track --bag against the same frames as PNG files.
    find_package(rosbag_storage REQUIRED)
    selfview_add_gtest(test_bag_input test/ros/test_bag_input.cpp)
    selfview_ros_target(test_bag_input)
    target_include_directories(test_bag_input PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/test)
    target_include_directories(test_bag_input SYSTEM PRIVATE ${rosbag_storage_INCLUDE_DIRS})
    target_link_libraries(test_bag_input ${rosbag_storage_LIBRARIES} ${catkin_LIBRARIES} ${OpenCV_LIBS}
                          nlohmann_json::nlohmann_json)
    add_dependencies(test_bag_input selfview)
    # catkin_make install: `rosrun selfview selfview` from the install tree alone.
    selfview_add_gtest(test_install_tree test/ros/test_install_tree.cpp)
    target_include_directories(test_install_tree PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/test)
    target_compile_definitions(test_install_tree PRIVATE SELFVIEW_WS_BUILD_DIR="${CMAKE_BINARY_DIR}"
                               SELFVIEW_WS_INSTALL_DIR="${CMAKE_INSTALL_PREFIX}")
    add_dependencies(test_install_tree selfview selfview_node selfview_nodelet)

    find_package(rostest REQUIRED)
    # add_rostest_gtest, spelled out: it takes no ARGS, and the sanitizer builds need a lower tf-rate floor.
    add_executable(test_node_sim EXCLUDE_FROM_ALL test/rostest/test_node_sim.cpp)
    if(TARGET tests)
      add_dependencies(tests test_node_sim)
    endif()
    selfview_ros_target(test_node_sim)
    target_include_directories(test_node_sim PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/test)
    target_link_libraries(test_node_sim selfview_node_parts selfview_calib ${catkin_LIBRARIES} GTest::gtest)
    add_dependencies(test_node_sim selfview_node)
    if(SELFVIEW_SANITIZE)
      # An instrumented node renders and measures several times slower: the floor is the share of the
      # camera's frames it still turns into a tf on two busy cores.
      add_rostest(test/rostest/node_sim.test ARGS min_tf_fraction:=0.7 DEPENDENCIES test_node_sim)
    else()
      add_rostest(test/rostest/node_sim.test DEPENDENCIES test_node_sim)
    endif()
    add_rostest(test/rostest/node_bad_file.test)
    if(NOT SELFVIEW_SANITIZE)
      # Not in the sanitizer builds: the nodelet is a library loaded into ROS's own `nodelet`
      # manager, an uninstrumented executable without the sanitizer runtime, so it cannot load
      # the instrumented library. The node (selfview_node) runs the same class instrumented.
      add_rostest(test/rostest/nodelet_sim.test)
    endif()
    add_rostest(test/rostest/topic_source.test)
    add_rostest(test/rostest/camera_chain.test)
    add_rostest(test/rostest/launch_files.test)
    add_rostest(test/rostest/offline_service.test)
    # The node's v4l2 source (sources.cpp) on the fake device; it shuts ROS down, so a process of its own.
    add_rostest_gtest(test_v4l2_source test/rostest/v4l2_source.test test/rostest/test_v4l2_source.cpp nodes/sources.cpp)
    selfview_ros_target(test_v4l2_source)
    target_include_directories(test_v4l2_source PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/test ${CMAKE_CURRENT_SOURCE_DIR}/nodes)
    target_link_libraries(test_v4l2_source selfview_node_parts selfview_v4l2 ${catkin_LIBRARIES} GTest::gtest)
    add_rostest(test/rostest/node_data_safety.test)
    add_rostest(test/rostest/node_fuzz.test)
    # Its tf rate floor (20/s) holds in the sanitizer builds too: ASan+UBSan keep about 27 of the
    # camera's 30 frames a second (measured on two busy cores).
    add_rostest(test/rostest/node_step_drift.test)
    # The services and dynamic_reconfigure called at 50 Hz each while the camera runs (scripts/test --tsan
    # runs it under TSan). An instrumented node renders and measures several times slower: in the
    # sanitizer builds the tf rate floor is what it still keeps up, and the calls get longer to answer.
    if(SELFVIEW_SANITIZE)
      add_rostest(test/rostest/node_hammer.test ARGS min_tf_rate:=10 call_timeout_s:=20 min_tf_rate_all_four:=0)
    else()
      add_rostest(test/rostest/node_hammer.test)
    endif()
  endif()
endif()

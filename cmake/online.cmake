# selfview_online: the on-line calibrator (update, recalibration, filter,
# jaw opening) and exterior orientation, on selfview_calib.
selfview_add_library(selfview_online
  src/online/pose.cpp
  src/online/jaw.cpp
  src/online/calibrator.cpp
  src/online/points_file.cpp
  src/online/offline.cpp
  src/online/options_file.cpp)
target_link_libraries(selfview_online PUBLIC selfview_detect selfview_calib PRIVATE yaml-cpp ${VISP_LIBRARIES})
target_include_directories(selfview_online SYSTEM PRIVATE ${VISP_INCLUDE_DIRS})
list(APPEND SELFVIEW_PRODUCT_LIBRARIES selfview_online)
list(APPEND SELFVIEW_PRODUCT_HEADER_DIRS online)

if(SELFVIEW_BUILD_CORE_TESTS)
  selfview_add_gtest(test_online_pose test/test_online_pose.cpp)
  target_link_libraries(test_online_pose selfview_online)
  selfview_add_gtest(test_online_calibrator test/test_online_calibrator.cpp)
  target_link_libraries(test_online_calibrator selfview_online selfview_sim)
  selfview_add_gtest(test_online_cli test/test_online_cli.cpp)
  add_dependencies(test_online_cli selfview)
endif()

# Off-line calibration (issue #5): camera calibration from plate views and the
# PCC hand-eye solve, their YAML files, and the `selfview calibrate-*` commands.
find_package(Ceres REQUIRED)
find_package(VISP REQUIRED COMPONENTS visp_core visp_vision)

add_library(selfview_calib
  src/calib/files.cpp
  src/calib/camera_calib.cpp
  src/calib/hand_eye.cpp
  src/calib/evaluate_offline.cpp)
target_link_libraries(selfview_calib PUBLIC selfview_detect PRIVATE Ceres::ceres ${VISP_LIBRARIES})
target_include_directories(selfview_calib SYSTEM PRIVATE ${VISP_INCLUDE_DIRS})
target_compile_options(selfview_calib PRIVATE ${SELFVIEW_WARNINGS})
set_target_properties(selfview_calib PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_link_libraries(selfview PRIVATE selfview_calib)

if(SELFVIEW_BUILD_TESTS)
  selfview_add_gtest(test_calib_files test/test_calib_files.cpp)
  target_link_libraries(test_calib_files selfview_calib)
  add_dependencies(test_calib_files selfview)
  selfview_add_gtest(test_calib test/test_calib.cpp)
  target_link_libraries(test_calib selfview_calib Ceres::ceres ${VISP_LIBRARIES})
  target_include_directories(test_calib SYSTEM PRIVATE ${VISP_INCLUDE_DIRS})
  add_dependencies(test_calib selfview)
endif()

if(SELFVIEW_ROS)
  install(TARGETS selfview_calib
    ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
    LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
else()
  include(GNUInstallDirs)
  install(TARGETS selfview_calib
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
endif()

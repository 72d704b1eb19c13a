# On-line calibration from images (issue 6): the ROS-free library
# selfview_online (src/online/), its tests and benchmarks. Included from
# CMakeLists.txt after the tests section (selfview_detect and
# selfview_add_gtest exist by then).
find_package(VISP REQUIRED COMPONENTS visp_core visp_vision)

# corner_models() from the gripper model alone (additive to the front-end).
target_sources(selfview_detect PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/detect/corner_models_gripper.cpp)

add_library(selfview_online
  src/online/pose.cpp
  src/online/jaw.cpp
  src/online/calibrator.cpp
  src/online/offline.cpp
  src/online/evaluate_images.cpp
  src/online/options_file.cpp)
target_link_libraries(selfview_online PUBLIC selfview_detect selfview_calib yaml-cpp PRIVATE ${VISP_LIBRARIES})
target_include_directories(selfview_online SYSTEM PRIVATE ${VISP_INCLUDE_DIRS})
target_compile_options(selfview_online PRIVATE ${SELFVIEW_WARNINGS})
set_target_properties(selfview_online PROPERTIES POSITION_INDEPENDENT_CODE ON)
# The CLI's on-line commands (src/cli/cmd_online.cpp) need it.
target_link_libraries(selfview PRIVATE selfview_online)

if(SELFVIEW_BUILD_TESTS)
  selfview_add_gtest(test_online_pose test/test_online_pose.cpp)
  target_link_libraries(test_online_pose selfview_online)
  selfview_add_gtest(test_online_calibrator test/test_online_calibrator.cpp)
  target_link_libraries(test_online_calibrator selfview_online)
  selfview_add_gtest(test_online_cli test/test_online_cli.cpp)
  add_dependencies(test_online_cli selfview)
endif()

if(SELFVIEW_ROS)
  install(TARGETS selfview_online
    ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
    LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
else()
  include(GNUInstallDirs)
  install(TARGETS selfview_online
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
endif()

if(SELFVIEW_BUILD_BENCHMARKS)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_executable(bench_online bench/bench_online.cpp)
    target_link_libraries(bench_online PRIVATE selfview_online benchmark::benchmark)
    target_compile_options(bench_online PRIVATE ${SELFVIEW_WARNINGS})
    target_compile_definitions(bench_online PRIVATE SELFVIEW_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  endif()
endif()

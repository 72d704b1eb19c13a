cmake_minimum_required(VERSION 3.16)
project(selfview VERSION 0.1.0 LANGUAGES CXX)

# Three layers, one direction of dependency:
#   selfview_core (ROS-free: Eigen, OpenCV, ViSP, Ceres, yaml-cpp)  <-  conversions, grabber  <-  nodes
# The core builds and tests with plain CMake; with catkin present (and
# SELFVIEW_WITH_ROS on) the package is also an ordinary catkin package.
option(SELFVIEW_WITH_ROS "Build as a catkin package when catkin is found" ON)
option(SELFVIEW_BUILD_TESTS "Build the gtest suites" ON)
option(SELFVIEW_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# ccache, when installed, makes the second of the two builds (plain and catkin) cheap.
find_program(SELFVIEW_CCACHE ccache)
if(SELFVIEW_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${SELFVIEW_CCACHE})
endif()

set(SELFVIEW_ROS FALSE)
if(SELFVIEW_WITH_ROS)
  find_package(catkin QUIET COMPONENTS roscpp)
  if(catkin_FOUND)
    set(SELFVIEW_ROS TRUE)
  endif()
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d)

if(SELFVIEW_ROS)
  # The node's catkin components and dynamic_reconfigure (before catkin_package): issue 7.
  include(cmake/ros_package.cmake)
  catkin_package(
    INCLUDE_DIRS include
    LIBRARIES selfview_core selfview_detect selfview_calib selfview_online
    CATKIN_DEPENDS roscpp ${SELFVIEW_CATKIN_COMPONENTS}
    DEPENDS EIGEN3 YAML_CPP OpenCV)
  message(STATUS "selfview: building as a catkin package")
else()
  message(STATUS "selfview: building the ROS-free core only")
endif()

set(SELFVIEW_WARNINGS -Wall -Wextra -Wpedantic)

# --- layer 1: the ROS-free core --------------------------------------------
add_library(selfview_core
  src/scenario.cpp
  src/evaluate.cpp
  src/io.cpp
  src/sim/renderer.cpp
  src/sim/imaging.cpp
  src/sim/self_viewing.cpp)
target_include_directories(selfview_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(selfview_core PUBLIC Eigen3::Eigen yaml-cpp nlohmann_json::nlohmann_json ${OpenCV_LIBS})
target_include_directories(selfview_core SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_compile_options(selfview_core PRIVATE ${SELFVIEW_WARNINGS})
set_target_properties(selfview_core PROPERTIES POSITION_INDEPENDENT_CODE ON)

# The image front-end: plate detection and fingertip corners.
add_library(selfview_detect
  src/detect/plate.cpp
  src/detect/corners.cpp
  src/detect/evaluate_corners.cpp)
target_link_libraries(selfview_detect PUBLIC selfview_core)
target_compile_options(selfview_detect PRIVATE ${SELFVIEW_WARNINGS})
set_target_properties(selfview_detect PROPERTIES POSITION_INDEPENDENT_CODE ON)

# main.cpp plus one file per group of subcommands (src/cli/cmd_*.cpp, see commands.h).
file(GLOB SELFVIEW_CLI_COMMANDS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/cli/cmd_*.cpp)
add_executable(selfview src/cli/main.cpp ${SELFVIEW_CLI_COMMANDS})
target_link_libraries(selfview PRIVATE selfview_detect CLI11::CLI11)
target_compile_options(selfview PRIVATE ${SELFVIEW_WARNINGS})

# --- tests -------------------------------------------------------------------
if(SELFVIEW_BUILD_TESTS)
  if(NOT SELFVIEW_ROS)
    enable_testing()
    find_package(GTest REQUIRED)
    include(GoogleTest)
  endif()
  # selfview_add_gtest(NAME SOURCES...): a gtest linked to the core, run by
  # ctest (plain CMake) or by `catkin_make run_tests` (catkin).
  function(selfview_add_gtest name)
    if(SELFVIEW_ROS)
      catkin_add_gtest(${name} ${ARGN} WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
      if(NOT TARGET ${name})
        message(FATAL_ERROR "selfview: gtest not available to catkin (install libgtest-dev)")
      endif()
    else()
      add_executable(${name} ${ARGN})
      gtest_discover_tests(${name} WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
                           DISCOVERY_TIMEOUT 60)
    endif()
    target_link_libraries(${name} GTest::gtest_main selfview_core)
    target_compile_options(${name} PRIVATE ${SELFVIEW_WARNINGS})
    target_compile_definitions(${name} PRIVATE
      SELFVIEW_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
      SELFVIEW_CLI="$<TARGET_FILE:selfview>")
  endfunction()

  selfview_add_gtest(test_camera test/test_camera.cpp)
  selfview_add_gtest(test_lie test/test_lie.cpp)
  selfview_add_gtest(test_pcc test/test_pcc.cpp)
  selfview_add_gtest(test_differential test/test_differential.cpp)
  selfview_add_gtest(test_scenario test/test_scenario.cpp)
  selfview_add_gtest(test_evaluate test/test_evaluate.cpp)
  selfview_add_gtest(test_render test/test_render.cpp)
  add_dependencies(test_render selfview)
  selfview_add_gtest(test_plate_detect test/test_plate_detect.cpp)
  target_link_libraries(test_plate_detect selfview_detect)
  selfview_add_gtest(test_corners test/test_corners.cpp)
  target_link_libraries(test_corners selfview_detect)
  add_dependencies(test_corners selfview)
  add_dependencies(test_evaluate selfview)
endif()

# Off-line calibration (issue #5): library selfview_calib, its commands and tests.
include(cmake/calib.cmake)

# On-line calibration from images (issue 6): library, CLI commands, tests, benchmarks.
include(cmake/online.cmake)

# The V4L2 grabber, the node's sources and (with catkin) the ROS node: issue 7.
include(cmake/ros.cmake)

# --- benchmarks ----------------------------------------------------------------
if(SELFVIEW_BUILD_BENCHMARKS)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    foreach(b bench_geometry bench_render bench_detect bench_corners)
      add_executable(${b} bench/${b}.cpp)
      target_link_libraries(${b} PRIVATE selfview_detect benchmark::benchmark)
      target_compile_options(${b} PRIVATE ${SELFVIEW_WARNINGS})
      target_compile_definitions(${b} PRIVATE SELFVIEW_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
    endforeach()
  else()
    message(STATUS "selfview: Google Benchmark not found, benchmarks skipped")
  endif()
endif()

# --- install -------------------------------------------------------------------
if(SELFVIEW_ROS)
  install(TARGETS selfview_core selfview_detect selfview
    ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
    LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
    RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
  install(DIRECTORY include/selfview/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})
  install(DIRECTORY config launch DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
else()
  include(GNUInstallDirs)
  install(TARGETS selfview_core selfview_detect selfview
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(DIRECTORY include/selfview DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endif()

# Sanitizer and fuzzing builds (off unless asked for).
include(cmake/hardening.cmake)

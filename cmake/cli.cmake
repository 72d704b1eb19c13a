# The CLI `selfview`: main.cpp plus one file per group of subcommands
# (src/cli/cmd_*.cpp, see commands.h). It runs the evaluations, so it links
# the test bench as well as the product.
file(GLOB SELFVIEW_CLI_COMMANDS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/cli/cmd_*.cpp)
add_executable(selfview src/cli/main.cpp ${SELFVIEW_CLI_COMMANDS})
# --bag (calibrate-camera, track): the rosbag C++ API and cv_bridge, in the catkin build only;
# the plain build's stand-in refuses --bag, saying so.
if(SELFVIEW_ROS)
  find_package(rosbag_storage REQUIRED)
  target_sources(selfview PRIVATE src/cli/bag_input.cpp)
  target_include_directories(selfview SYSTEM PRIVATE ${rosbag_storage_INCLUDE_DIRS} ${catkin_INCLUDE_DIRS})
  target_link_libraries(selfview PRIVATE ${rosbag_storage_LIBRARIES} ${catkin_LIBRARIES})
else()
  target_sources(selfview PRIVATE src/cli/bag_input_none.cpp)
endif()
target_link_libraries(selfview PRIVATE selfview_eval selfview_online selfview_calib selfview_detect selfview_sim
                      nlohmann_json::nlohmann_json CLI11::CLI11)
target_compile_options(selfview PRIVATE ${SELFVIEW_WARNINGS})
# make-plate draws with cairo (PDF and SVG surfaces).
find_path(SELFVIEW_CAIRO_INCLUDE_DIR cairo.h PATH_SUFFIXES cairo)
find_library(SELFVIEW_CAIRO_LIBRARY cairo)
if(NOT SELFVIEW_CAIRO_INCLUDE_DIR OR NOT SELFVIEW_CAIRO_LIBRARY)
  message(FATAL_ERROR "selfview: cairo not found (install libcairo2-dev)")
endif()
target_include_directories(selfview SYSTEM PRIVATE ${SELFVIEW_CAIRO_INCLUDE_DIR})
target_link_libraries(selfview PRIVATE ${SELFVIEW_CAIRO_LIBRARY})

if(SELFVIEW_BUILD_CORE_TESTS)
  # The printed plate through poppler's rasteriser and the plate detector.
  selfview_add_gtest(test_make_plate test/test_make_plate.cpp)
  target_link_libraries(test_make_plate nlohmann_json::nlohmann_json)
  add_dependencies(test_make_plate selfview)
endif()

if(SELFVIEW_BUILD_TESTS AND NOT SELFVIEW_ROS)
  # Without ROS, --bag is refused (the catkin build's test_bag_input reads bags).
  selfview_add_gtest(test_cli_no_bag test/test_cli_no_bag.cpp)
  add_dependencies(test_cli_no_bag selfview)
endif()

# selfview_core: the camera model, the geometry (PCC, the differential
# update, Lie groups; header-only), scenario files and file I/O.
selfview_add_library(selfview_core
  src/scenario.cpp
  src/io.cpp)
target_link_libraries(selfview_core PUBLIC Eigen3::Eigen PRIVATE yaml-cpp)
set(SELFVIEW_PRODUCT_LIBRARIES selfview_core)
# Installed headers: the top-level include/selfview/*.h.
set(SELFVIEW_PRODUCT_HEADER_DIRS "")

if(SELFVIEW_BUILD_CORE_TESTS)
  selfview_add_gtest(test_camera test/test_camera.cpp)
  selfview_add_gtest(test_lie test/test_lie.cpp)
  selfview_add_gtest(test_pcc test/test_pcc.cpp)
  selfview_add_gtest(test_differential test/test_differential.cpp)
  selfview_add_gtest(test_scenario test/test_scenario.cpp)
endif()

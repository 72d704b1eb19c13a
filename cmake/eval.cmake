# selfview_eval (test bench): the evaluations of the paper's section 5 and
# of the front-end (points, corners, off-line, rendered images), the drift
# sweep, the paper's reference figures beside ours, and their JSON reports.
# Links the product layers and selfview_sim; no product layer links it.
selfview_add_library(selfview_eval
  src/eval/evaluate_points.cpp
  src/eval/evaluate_corners.cpp
  src/eval/evaluate_offline.cpp
  src/eval/evaluate_images.cpp
  src/eval/sweep.cpp
  src/eval/evaluate_axxb.cpp
  src/eval/crb.cpp)
target_link_libraries(selfview_eval PUBLIC selfview_online selfview_calib selfview_detect selfview_sim
                      nlohmann_json::nlohmann_json PRIVATE ${OpenCV_LIBS} ${VISP_LIBRARIES})
# The AX = XB peers: OpenCV's calibrateHandEye (calib3d) and ViSP's vpHandEyeCalibration.
target_include_directories(selfview_eval SYSTEM PRIVATE ${VISP_INCLUDE_DIRS})

if(SELFVIEW_BUILD_CORE_TESTS AND SELFVIEW_BUILD_BENCH_TESTS)
  selfview_add_gtest(test_evaluate test/test_evaluate.cpp)
  target_link_libraries(test_evaluate selfview_eval)
  add_dependencies(test_evaluate selfview)
  selfview_add_gtest(test_crb test/test_crb.cpp)
  target_link_libraries(test_crb selfview_eval)
  selfview_add_gtest(test_axxb test/test_axxb.cpp)
  target_link_libraries(test_axxb selfview_eval)
  add_dependencies(test_axxb selfview)
  if(NOT SELFVIEW_ROS)
    # The CI size of `selfview evaluate --mode axxb`. Its run-time target (a minute) is a figure of
    # docs/axxb.md, not of this test: the timeout only guards against a hang, with room for the
    # sanitizer builds (-O1 and instrumented, several times slower).
    add_test(NAME axxb_quick
      COMMAND $<TARGET_FILE:selfview> evaluate ${CMAKE_CURRENT_SOURCE_DIR}/config/scenarios/paper.yaml
              --mode axxb --quick --quiet --json ${CMAKE_CURRENT_BINARY_DIR}/axxb_quick.json
              --png ${CMAKE_CURRENT_BINARY_DIR}/axxb_quick.png)
    set_tests_properties(axxb_quick PROPERTIES TIMEOUT 600)
  endif()
endif()

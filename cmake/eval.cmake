# selfview_eval (test bench): the evaluations of the paper's section 5 and
# of the front-end (points, corners, off-line, rendered images), the drift
# sweep, the paper's reference figures beside ours, and their JSON reports.
# Links the product layers and selfview_sim; no product layer links it.
selfview_add_library(selfview_eval
  src/eval/evaluate_points.cpp
  src/eval/evaluate_corners.cpp
  src/eval/evaluate_offline.cpp
  src/eval/evaluate_images.cpp
  src/eval/sweep.cpp)
target_link_libraries(selfview_eval PUBLIC selfview_online selfview_calib selfview_detect selfview_sim
                      nlohmann_json::nlohmann_json)

if(SELFVIEW_BUILD_TESTS)
  selfview_add_gtest(test_evaluate test/test_evaluate.cpp)
  target_link_libraries(test_evaluate selfview_eval)
  add_dependencies(test_evaluate selfview)
endif()

# selfview_sim (test bench): the renderer, its imaging effects and the
# simulated self-viewing camera, on selfview_core. No product layer links it.
selfview_add_library(selfview_sim
  src/sim/renderer.cpp
  src/sim/imaging.cpp
  src/sim/self_viewing.cpp
  src/sim/arm.cpp)
target_link_libraries(selfview_sim PUBLIC selfview_core nlohmann_json::nlohmann_json ${OpenCV_LIBS})
target_include_directories(selfview_sim SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})

if(SELFVIEW_BUILD_CORE_TESTS AND SELFVIEW_BUILD_BENCH_TESTS)
  selfview_add_gtest(test_render test/test_render.cpp)
  target_link_libraries(test_render selfview_sim)
  add_dependencies(test_render selfview)
endif()

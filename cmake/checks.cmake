# Checks of the layering (docs/architecture.md).
#
# At configure time: no product library links the test bench, directly or
# through another library.
set(SELFVIEW_TEST_BENCH_LIBRARIES selfview_sim selfview_eval)
function(selfview_link_closure target out)
  set(seen ${${out}})
  get_target_property(libs ${target} LINK_LIBRARIES)
  if(NOT libs)
    set(libs "")
  endif()
  foreach(l ${libs})
    if(TARGET ${l} AND l MATCHES "^selfview_" AND NOT l IN_LIST seen)
      list(APPEND seen ${l})
      selfview_link_closure(${l} seen)
    endif()
  endforeach()
  set(${out} ${seen} PARENT_SCOPE)
endfunction()
foreach(lib ${SELFVIEW_PRODUCT_LIBRARIES})
  set(closure "")
  selfview_link_closure(${lib} closure)
  foreach(bench ${SELFVIEW_TEST_BENCH_LIBRARIES})
    if(bench IN_LIST closure)
      message(FATAL_ERROR "selfview: product library ${lib} links the test bench (${bench})")
    endif()
  endforeach()
endforeach()

if(SELFVIEW_BUILD_TESTS AND NOT SELFVIEW_ROS)
  # The product headers include only product headers, the standard library
  # and the product's dependencies: no nlohmann-json, no sim/eval/node/ros.
  string(REPLACE ";" "," SELFVIEW_HEADER_DIRS_ARG "${SELFVIEW_PRODUCT_HEADER_DIRS}")
  add_test(NAME product_headers
    COMMAND ${CMAKE_COMMAND} -DINCLUDE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/include
            -DDIRS=${SELFVIEW_HEADER_DIRS_ARG} -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_product_headers.cmake)
  # The same check on a header that includes nlohmann-json must fail.
  add_test(NAME product_headers_rejects_json
    COMMAND ${CMAKE_COMMAND} -DINCLUDE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/test/layout/include
            -DDIRS=online -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_product_headers.cmake)
  set_tests_properties(product_headers_rejects_json PROPERTIES
    PASS_REGULAR_EXPRESSION "leaks_json\\.h: includes[ \n]+nlohmann-json")

  # examples/: built against the installed package (product layers only) and
  # run on rendered frames.
  add_test(NAME example_installed
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test/example_installed.sh ${CMAKE_CURRENT_BINARY_DIR}
            $<TARGET_FILE:selfview> ${CMAKE_CURRENT_SOURCE_DIR})
  # The example is built with this build's compiler, and in a sanitizer or
  # fuzzing build with its instrumentation: the installed static libraries
  # need their runtimes at link time.
  set(example_flags "")
  if(SELFVIEW_SANITIZE)
    string(APPEND example_flags " -fsanitize=${SELFVIEW_SANITIZE}")
  endif()
  if(SELFVIEW_FUZZ)
    string(APPEND example_flags " -fsanitize=fuzzer-no-link")
  endif()
  set_tests_properties(example_installed PROPERTIES TIMEOUT 900
    ENVIRONMENT "CXX=${CMAKE_CXX_COMPILER};CXXFLAGS=${example_flags};LDFLAGS=${example_flags}")
endif()

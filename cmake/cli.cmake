# The CLI `selfview`: main.cpp plus one file per group of subcommands
# (src/cli/cmd_*.cpp, see commands.h). It runs the evaluations, so it links
# the test bench as well as the product.
file(GLOB SELFVIEW_CLI_COMMANDS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/cli/cmd_*.cpp)
add_executable(selfview src/cli/main.cpp ${SELFVIEW_CLI_COMMANDS})
target_link_libraries(selfview PRIVATE selfview_eval selfview_online selfview_calib selfview_detect selfview_sim
                      nlohmann_json::nlohmann_json CLI11::CLI11)
target_compile_options(selfview PRIVATE ${SELFVIEW_WARNINGS})

// libFuzzer targets for the file loaders, one per build (SELFVIEW_FUZZ_<NAME>,
// see cmake/hardening.cmake). Each loader documents one exception type for a
// bad file; anything else (another exception, which ends in std::terminate,
// or a sanitizer report) is a finding.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "selfview/calib/files.h"
#include "selfview/io.h"
#include "selfview/node/sim_source.h"
#include "selfview/online/options_file.h"
#include "selfview/online/points_file.h"
#include "selfview/scenario.h"

namespace {

// The loaders take a path: the input goes to one file per process under TMPDIR, removed when
// the fuzzer exits.
const std::string& input_path() {
  static const std::string p = [] {
    const char* dir = std::getenv("TMPDIR");
    return std::string(dir && *dir ? dir : "/tmp") + "/selfview-fuzz-" + std::to_string(getpid()) + ".input";
  }();
  static const bool removed_at_exit = [] { return std::atexit([] { std::remove(p.c_str()); }) == 0; }();
  (void)removed_at_exit;
  return p;
}

void write_input(const std::uint8_t* data, std::size_t size) {
  std::FILE* f = std::fopen(input_path().c_str(), "wb");
  if (!f || std::fwrite(data, 1, size, f) != size || std::fclose(f) != 0) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
#if defined(SELFVIEW_FUZZ_TIMELINE)
  try {
    selfview::node::parse_sim_timeline(std::string(reinterpret_cast<const char*>(data), size), "timeline.yaml");
  } catch (const selfview::FileError&) {
  }
#else
  write_input(data, size);
  const std::string& path = input_path();
#if defined(SELFVIEW_FUZZ_SCENARIO)
  try {
    selfview::load_scenario(path);
  } catch (const selfview::ScenarioError&) {
  }
#else
  try {
#if defined(SELFVIEW_FUZZ_CAMERA_FILE)
    selfview::load_camera_file(path);
#elif defined(SELFVIEW_FUZZ_GRIPPER_FILE)
    selfview::load_gripper_file(path);
#elif defined(SELFVIEW_FUZZ_HAND_EYE_FILE)
    selfview::load_hand_eye_file(path);
#elif defined(SELFVIEW_FUZZ_ONLINE_OPTIONS)
    selfview::online::load_online_options(path);
#elif defined(SELFVIEW_FUZZ_POINTS_CSV)
    std::vector<Eigen::Vector3d> model;
    std::vector<Eigen::Vector2d> px;
    selfview::online::read_points_csv(path, &model, &px);
#else
#error "define one SELFVIEW_FUZZ_<LOADER>"
#endif
  } catch (const selfview::FileError&) {
  }
#endif
#endif
  return 0;
}

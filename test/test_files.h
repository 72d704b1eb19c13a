// Test helpers for tests that write files: directories of each test's own, removed when the test
// process ends, and reading a file back whole.
#pragma once

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <system_error>
#include <vector>

#include <gtest/gtest.h>
#include <unistd.h>

namespace selfview::test {

namespace detail {
/// The directories the process's tests made. When the process ends they are removed if every
/// test passed; after a failure they are kept, and named on stderr, for a look at what was written.
/// (Destroyed before gtest's UnitTest, which is constructed before any test runs.)
struct ScratchDirs {
  std::vector<std::filesystem::path> dirs;
  ~ScratchDirs() {
    const bool passed = ::testing::UnitTest::GetInstance()->Passed();
    for (const auto& d : dirs) {
      std::error_code ec;
      if (passed)
        std::filesystem::remove_all(d, ec);
      else
        std::fprintf(stderr, "kept the failed test's files: %s\n", d.c_str());
    }
  }
};
inline ScratchDirs& scratch_dirs() {
  static ScratchDirs s;
  return s;
}
}  // namespace detail

/// A directory "<prefix>_<test>_<pid>" under gtest's TempDir (TEST_TMPDIR, else TMPDIR, else
/// /tmp), of the running test's own (ctest runs a file's tests in parallel, as separate
/// processes), created if missing, and removed when the process ends (detail::ScratchDirs).
inline std::filesystem::path test_dir(const std::string& prefix) {
  const std::filesystem::path d =
      std::filesystem::path(::testing::TempDir()) /
      (prefix + "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name() + "_" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  auto& dirs = detail::scratch_dirs().dirs;
  if (std::find(dirs.begin(), dirs.end(), d) == dirs.end()) dirs.push_back(d);
  return d;
}

/// test_dir(prefix), emptied.
inline std::filesystem::path fresh_test_dir(const std::string& prefix) {
  const std::filesystem::path d = test_dir(prefix);
  for (const auto& e : std::filesystem::directory_iterator(d)) std::filesystem::remove_all(e.path());
  return d;
}

/// `name` in test_dir(prefix).
inline std::string test_tmp_path(const std::string& prefix, const std::string& name) {
  return (test_dir(prefix) / name).string();
}

/// The whole file ("" when it cannot be read).
inline std::string read_file(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace selfview::test

// The CLI from a test: a quiet run, its JSON output.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace selfview::test {

/// `selfview ARGS` (SELFVIEW_CLI), its output discarded; std::system's status.
inline int run_cli_quietly(const std::string& args) {
  return std::system((std::string(SELFVIEW_CLI) + " " + args + " > /dev/null 2>&1").c_str());
}

inline nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

}  // namespace selfview::test

// The paper's scenario, loaded once, for tests and benchmarks.
#pragma once

#include <string>

#include "selfview/scenario.h"

namespace selfview::test {

inline const std::string& paper_scenario_path() {
  static const std::string p = std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/paper.yaml";
  return p;
}

inline const Scenario& paper_scenario() {
  static const Scenario s = load_scenario(paper_scenario_path());
  return s;
}

}  // namespace selfview::test

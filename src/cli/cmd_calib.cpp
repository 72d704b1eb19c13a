// Off-line calibration commands (issue #5):
//   selfview export-config SCENARIO --out DIR
//   (calibrate-camera and calibrate-hand-eye follow)
#include <iostream>
#include <string>

#include "commands.h"
#include "selfview/calib/files.h"
#include "selfview/scenario.h"

SELFVIEW_CLI_COMMAND(export_config) {
  struct Args {
    std::string scenario, out;
  };
  auto a = std::make_shared<Args>();
  CLI::App* c = app.add_subcommand(
      "export-config",
      "Write camera.yaml, gripper.yaml and hand_eye.yaml of a scenario's simulated camera (ground truth)");
  c->add_option("scenario", a->scenario, "scenario YAML file")->required()->check(CLI::ExistingFile);
  c->add_option("--out", a->out, "output directory (created)")->required();
  c->callback([a] {
    const selfview::Scenario s = selfview::load_scenario(a->scenario);
    const auto out = selfview::export_scenario_config(s, a->out);
    std::cout << out.camera << "\n" << out.gripper << "\n" << out.hand_eye << "\n";
  });
}

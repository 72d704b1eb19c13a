// catkin_make install: the install tree alone (its setup.bash in an empty environment) runs the
// CLI as `rosrun selfview selfview`, finds the installed config with rospack, and the installed
// CLI is the catkin build's (it reads bags). Runs the workspace's install step itself, the one
// `catkin_make install` runs after building; the workspace must have been built (`catkin_make`).
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <unistd.h>

#include "test_files.h"

namespace fs = std::filesystem;

namespace {

std::string read(const fs::path& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

/// Runs `script` in bash with nothing of this environment but HOME and a plain PATH.
int clean_bash(const std::string& script, const fs::path& log) {
  const fs::path f = log.string() + ".sh";
  std::ofstream(f) << "set -eu\n" << script << "\n";
  const std::string cmd = "env -i HOME=\"$HOME\" PATH=/usr/bin:/bin /bin/bash " + f.string() + " > " + log.string() + " 2>&1";
  return WEXITSTATUS(std::system(cmd.c_str()));
}

}  // namespace

TEST(InstallTree, RosrunSelfviewWorksFromTheInstallTreeAlone) {
  const fs::path build = SELFVIEW_WS_BUILD_DIR, install = SELFVIEW_WS_INSTALL_DIR;
  const fs::path d = selfview::test::fresh_test_dir("install_tree");
  ASSERT_EQ(clean_bash("/usr/bin/cmake --install " + build.string(), d / "install.log"), 0) << read(d / "install.log");
  ASSERT_TRUE(fs::exists(install / "setup.bash")) << install;
  ASSERT_TRUE(fs::exists(install / "lib/selfview/selfview"));

  const std::string env = "set +u; source " + (install / "setup.bash").string() + "; set -u\n";
  // The CLI through rosrun, from the install tree: every command is there.
  ASSERT_EQ(clean_bash(env + "test \"$(catkin_find --first-only --libexec selfview selfview)\" = " +
                           (install / "lib/selfview/selfview").string() + "\nrosrun selfview selfview --help",
                       d / "help.log"),
            0)
      << read(d / "help.log");
  const std::string help = read(d / "help.log");
  for (const char* c : {"calibrate-camera", "calibrate-hand-eye", "track", "import-camera-info", "export-camera-info",
                        "export-urdf", "make-plate"})
    EXPECT_NE(help.find(c), std::string::npos) << c << " missing from\n" << help;

  // The installed config, and a few commands end to end.
  const std::string out = (d / "out").string();
  ASSERT_EQ(clean_bash(env + "test \"$(rospack find selfview)\" = " + (install / "share/selfview").string() + "\n" +
                           "rosrun selfview selfview export-config \"$(rospack find selfview)/config/scenarios/paper.yaml\" "
                           "--out " + out + "\n" +
                           "rosrun selfview selfview export-urdf " + out + "/hand_eye.yaml\n" +
                           "rosrun selfview selfview export-camera-info " + out + "/camera.yaml --out " + out +
                           "/ost.yaml\n" +
                           "rosrun selfview selfview make-plate --pattern circles:8x8:0.010:0.005 --out " + out +
                           "/plate.pdf\n",
                       d / "run.log"),
            0)
      << read(d / "run.log");
  EXPECT_NE(read(d / "run.log").find("<origin xyz="), std::string::npos) << read(d / "run.log");
  EXPECT_TRUE(fs::exists(out + "/ost.yaml"));
  EXPECT_TRUE(fs::exists(out + "/plate.pdf"));

  // It is the catkin build's CLI: --bag reaches the bag reader (which names the missing topic).
  ASSERT_EQ(clean_bash(env + "rosrun selfview selfview calibrate-camera --pattern circles:8x8:0.010:0.005 --bag " +
                           out + "/ost.yaml --topic /t --out " + out + "/never.yaml || true",
                       d / "bag.log"),
            0);
  EXPECT_NE(read(d / "bag.log").find("cannot open the bag"), std::string::npos) << read(d / "bag.log");
}

// The plain CMake build's CLI has no ROS: --bag is refused with a message that says so and
// what to use instead, and nothing is written.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <unistd.h>

#include "test_files.h"

namespace fs = std::filesystem;

TEST(CliWithoutRos, BagIsRefusedSayingWhy) {
  const fs::path d = selfview::test::fresh_test_dir("cli_no_bag");
  const fs::path bag = d / "some.bag", log = d / "log", out = d / "camera.yaml";
  std::ofstream(bag) << "#ROSBAG V2.0\n";
  const std::string cmd = std::string(SELFVIEW_CLI) + " calibrate-camera --pattern circles:8x8:0.010:0.005 --bag " +
                          bag.string() + " --topic /cam/image_raw --out " + out.string() + " > " + log.string() +
                          " 2>&1";
  EXPECT_EQ(WEXITSTATUS(std::system(cmd.c_str())), 2);
  std::ifstream in(log);
  const std::string text((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(text.find("built without ROS, so it cannot read bags"), std::string::npos) << text;
  EXPECT_NE(text.find("rosrun selfview selfview"), std::string::npos) << text;
  EXPECT_FALSE(fs::exists(out));
}

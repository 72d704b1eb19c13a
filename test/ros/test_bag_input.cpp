// calibrate-camera --bag and track --bag give the results of the same frames as PNG files.
// The bag is written here with the rosbag C++ API from rendered frames: the plate views as
// sensor_msgs/Image (mono8) with a blank frame between each two (--every 2 leaves them out; without
// it they are skipped as frames without the plate)
// and a decoy topic beside; the on-line frames as sensor_msgs/CompressedImage (PNG), stamped.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <unistd.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <rosbag/bag.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>

#include "paper_scenario.h"
#include "test_files.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

/// The running test's own directory (selfview::test::test_dir).
fs::path dir() { return selfview::test::test_dir("bag_input"); }

std::string read(const fs::path& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

int cli(const std::string& args, const std::string& log_name) {
  const fs::path log = dir() / log_name;
  const int rc = WEXITSTATUS(std::system((std::string(SELFVIEW_CLI) + " " + args + " > " + log.string() + " 2>&1").c_str()));
  if (rc != 0) std::cerr << read(log);
  return rc;
}

std::vector<fs::path> pngs(const fs::path& d) {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(d))
    if (e.path().extension() == ".png") out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

sensor_msgs::Image mono8(const cv::Mat& img, const ros::Time& t) {
  sensor_msgs::Image m;
  m.header.stamp = t;
  m.header.frame_id = "camera_optical_frame";
  m.width = unsigned(img.cols);
  m.height = unsigned(img.rows);
  m.encoding = "mono8";
  m.step = unsigned(img.cols);
  m.data.assign(img.datastart, img.dataend);
  return m;
}

std::string joined(const std::vector<fs::path>& files) {
  std::string s;
  for (const auto& f : files) s += " " + f.string();
  return s;
}

}  // namespace

TEST(BagInput, CalibrateCameraFromABagEqualsFromPngFiles) {
  const std::string scenario = selfview::test::paper_scenario_path();
  ASSERT_EQ(cli("render " + scenario + " --kind plate --count 4 --seed 5 --out " + (dir() / "plate").string(), "r1"), 0);
  const std::vector<fs::path> views = pngs(dir() / "plate");
  ASSERT_EQ(views.size(), 4u);
  const fs::path bag_path = dir() / "plate.bag";
  {
    rosbag::Bag bag(bag_path.string(), rosbag::bagmode::Write);
    ros::Time t(1000.0);
    for (const auto& v : views) {
      const cv::Mat img = cv::imread(v.string(), cv::IMREAD_UNCHANGED);
      ASSERT_EQ(img.type(), CV_8UC1);
      bag.write("/cam/image_raw", t, mono8(img, t));
      bag.write("/decoy/image_raw", t, mono8(cv::Mat(img.size(), CV_8UC1, cv::Scalar(0)), t));
      t += ros::Duration(0.5);
      // Between two views a frame without the plate: --every 2 skips it.
      bag.write("/cam/image_raw", t, mono8(cv::Mat(img.size(), CV_8UC1, cv::Scalar(200)), t));
      t += ros::Duration(0.5);
    }
  }
  const std::string spec = "circles:8x8:0.010:0.005";
  const fs::path from_files = dir() / "camera_files.json", from_bag = dir() / "camera_bag.json";
  ASSERT_EQ(cli("calibrate-camera --pattern " + spec + joined(views) + " --out " + (dir() / "camera_files.yaml").string() +
                    " --json " + from_files.string(),
                "c1"),
            0);
  ASSERT_EQ(cli("calibrate-camera --pattern " + spec + " --bag " + bag_path.string() +
                    " --topic /cam/image_raw --every 2 --out " + (dir() / "camera_bag.yaml").string() + " --json " +
                    from_bag.string(),
                "c2"),
            0);
  const json a = json::parse(read(from_files)), b = json::parse(read(from_bag));
  for (const char* k : {"fx", "fy", "cx", "cy", "kdu", "rms_px"}) EXPECT_EQ(a[k].get<double>(), b[k].get<double>()) << k;
  EXPECT_EQ(b["views"], 4);
  ASSERT_EQ(b["per_view"].size(), 4u);
  EXPECT_EQ(b["per_view"][1]["image"], bag_path.string() + ":/cam/image_raw#2");
  for (size_t i = 0; i < 4; ++i) EXPECT_EQ(a["per_view"][i]["rms_px"], b["per_view"][i]["rms_px"]) << i;

  // Every frame (the blank ones too): those without the plate are skipped, named, and the
  // result is the same.
  const fs::path every1 = dir() / "camera_every1.json";
  ASSERT_EQ(cli("calibrate-camera --pattern " + spec + " --bag " + bag_path.string() + " --topic /cam/image_raw --out " +
                    (dir() / "camera_every1.yaml").string() + " --json " + every1.string(),
                "c3"),
            0);
  for (int k : {1, 3, 5, 7})
    EXPECT_NE(read(dir() / "c3").find("skipped " + bag_path.string() + ":/cam/image_raw#" + std::to_string(k) +
                                      ": the plate"),
              std::string::npos)
        << read(dir() / "c3");
  const json c = json::parse(read(every1));
  for (const char* k : {"fx", "fy", "cx", "cy", "kdu", "rms_px"}) EXPECT_EQ(a[k].get<double>(), c[k].get<double>()) << k;
  // A topic whose frames never show it: refused, nothing written.
  EXPECT_EQ(cli("calibrate-camera --pattern " + spec + " --bag " + bag_path.string() + " --topic /decoy/image_raw --out " +
                    (dir() / "never.yaml").string(),
                "c5"),
            2);
  EXPECT_NE(read(dir() / "c5").find("was found in none of the 4 images taken from /decoy/image_raw"), std::string::npos)
      << read(dir() / "c5");
  EXPECT_FALSE(fs::exists(dir() / "never.yaml"));
  // A topic that is not there: the bag's image topics are named.
  EXPECT_EQ(cli("calibrate-camera --pattern " + spec + " --bag " + bag_path.string() + " --topic /nope --out " +
                    (dir() / "never.yaml").string(),
                "c4"),
            2);
  EXPECT_NE(read(dir() / "c4").find("no messages on topic '/nope' (image topics in the bag: /cam/image_raw, "
                                    "/decoy/image_raw)"),
            std::string::npos)
      << read(dir() / "c4");
}

TEST(BagInput, TrackFromABagEqualsFromPngFiles) {
  const std::string scenario = selfview::test::paper_scenario_path();
  const fs::path cfg = dir() / "cfg";
  ASSERT_EQ(cli("export-config " + scenario + " --out " + cfg.string(), "e1"), 0);
  ASSERT_EQ(cli("render " + scenario + " --kind online --count 6 --case table1 --sequence --seed 9 --out " +
                    (dir() / "online").string(),
                "r2"),
            0);
  const std::vector<fs::path> frames = pngs(dir() / "online");
  ASSERT_EQ(frames.size(), 6u);
  const fs::path bag_path = dir() / "online.bag";
  {
    rosbag::Bag bag(bag_path.string(), rosbag::bagmode::Write);
    for (size_t i = 0; i < frames.size(); ++i) {
      sensor_msgs::CompressedImage m;
      // Stamped at 25 frames/s (track's default --fps for files); received a little later.
      m.header.stamp = ros::Time(2000.0 + double(i) / 25.0);
      m.format = "mono8; png compressed ";
      const std::string png = read(frames[i]);
      m.data.assign(png.begin(), png.end());
      bag.write("/cam/image_raw/compressed", m.header.stamp + ros::Duration(0.003), m);
    }
  }
  const std::string files = " --camera " + (cfg / "camera.yaml").string() + " --gripper " +
                            (cfg / "gripper.yaml").string() + " --hand-eye " + (cfg / "hand_eye.yaml").string();
  const fs::path from_files = dir() / "track_files.json", from_bag = dir() / "track_bag.json";
  ASSERT_EQ(cli("track" + files + joined(frames) + " --json " + from_files.string(), "t1"), 0);
  ASSERT_EQ(cli("track" + files + " --bag " + bag_path.string() + " --topic /cam/image_raw/compressed --json " +
                    from_bag.string(),
                "t2"),
            0);
  const json a = json::parse(read(from_files)), b = json::parse(read(from_bag));
  ASSERT_EQ(a["frames"].size(), 6u);
  ASSERT_EQ(b["frames"].size(), 6u);
  EXPECT_EQ(a["measured"], b["measured"]);
  EXPECT_GE(a["measured"].get<int>(), 5);
  for (size_t i = 0; i < 6; ++i) {
    const json &fa = a["frames"][i], &fb = b["frames"][i];
    EXPECT_EQ(fa["mode"], fb["mode"]) << i;
    EXPECT_EQ(fa["measured"], fb["measured"]) << i;
    EXPECT_EQ(fa["corners_used"], fb["corners_used"]) << i;
    EXPECT_NEAR(fa["time_s"].get<double>(), fb["time_s"].get<double>(), 1e-6) << i;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c)
        EXPECT_NEAR(fa["cam_from_gripper"][r][c].get<double>(), fb["cam_from_gripper"][r][c].get<double>(), 1e-12)
            << i << " (" << r << "," << c << ")";
    EXPECT_EQ(fb["image"], bag_path.string() + ":/cam/image_raw/compressed#" + std::to_string(i));
  }
}

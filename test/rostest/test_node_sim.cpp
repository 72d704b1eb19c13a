// rostest of the node on the simulated camera (test/rostest/node_sim.test,
// timeline test/rostest/rostest_timeline.yaml): the tf rate, the tf against
// the truth frame after each disturbance through a tf2_ros::Buffer, the
// direction by transforming a gripper point, the services, and a source that
// stops and comes back (no tf, diagnostics ERROR, then recovery).
#include <gtest/gtest.h>

#include <atomic>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <mutex>

#include <diagnostic_msgs/DiagnosticArray.h>
#include <geometry_msgs/PointStamped.h>
#include <ros/ros.h>
#include <dynamic_reconfigure/Reconfigure.h>
#include <std_srvs/Trigger.h>
#include <tf2_eigen/tf2_eigen.h>
#include <tf2_geometry_msgs/tf2_geometry_msgs.h>
#include <tf2_msgs/TFMessage.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include "selfview/calib/files.h"
#include "selfview/lie.h"
#include "selfview/node/sim_source.h"
#include "selfview/scenario.h"

namespace {

constexpr double kFps = 30.0;
// The share of the camera's frames that must get a tf (~min_tf_fraction; node_sim.test gives 0.95,
// and less in the sanitizer builds, whose instrumented node is several times slower).
double min_tf_fraction() {
  double f = 0.95;
  ros::param::get("~min_tf_fraction", f);
  return f;
}
constexpr double kTolMm = 0.05, kTolDeg = 0.01;
// The accuracy is checked this long after each change (the start, each scripted
// disturbance, the camera's return, ~reset, ~calibrate_offline), over ten frames
// that end before the timeline's next event. A disturbance resets the filter
// (jump detector), which then gathers information again: 2.5 s is 1.25 of the
// default time constant (2 s), 71% of its steady-state information.
constexpr double kSettleS = 2.5;
constexpr int kCheckFrames = 10;

struct Recorder {
  std::mutex m;
  std::vector<double> tf_stamps, truth_stamps;  // of gripper->camera / ->truth
  std::vector<std::pair<double, int>> diag;     // wall time, level
  void on_tf(const tf2_msgs::TFMessage& msg) {
    std::lock_guard<std::mutex> l(m);
    for (const auto& t : msg.transforms) {
      if (t.header.frame_id != "gripper") continue;
      if (t.child_frame_id == "camera_optical_frame") tf_stamps.push_back(t.header.stamp.toSec());
      if (t.child_frame_id == "camera_optical_frame_truth") truth_stamps.push_back(t.header.stamp.toSec());
    }
  }
  void on_diag(const diagnostic_msgs::DiagnosticArray& a) {
    std::lock_guard<std::mutex> l(m);
    for (const auto& s : a.status)
      if (s.name.find("selfview") != std::string::npos) diag.emplace_back(ros::Time::now().toSec(), s.level);
  }
  int count_tf(double a, double b) {
    std::lock_guard<std::mutex> l(m);
    return static_cast<int>(std::count_if(tf_stamps.begin(), tf_stamps.end(), [&](double s) { return s >= a && s < b; }));
  }
  int count_truth(double a, double b) {
    std::lock_guard<std::mutex> l(m);
    return static_cast<int>(std::count_if(truth_stamps.begin(), truth_stamps.end(), [&](double s) { return s >= a && s < b; }));
  }
  /// The tf stamps in [a, b) of no frame: no truth transform has that stamp (the simulated camera
  /// sends one for each frame, with the frame's stamp).
  std::vector<double> tf_without_frame(double a, double b) {
    std::lock_guard<std::mutex> l(m);
    std::vector<double> out;
    for (const double s : tf_stamps)
      if (s >= a && s < b && std::none_of(truth_stamps.begin(), truth_stamps.end(),
                                          [&](double t) { return std::abs(t - s) < 1e-6; }))
        out.push_back(s);
    return out;
  }
  int last_diag_level(double after) {
    std::lock_guard<std::mutex> l(m);
    int level = -1;
    for (const auto& d : diag)
      if (d.first >= after) level = d.second;
    return level;
  }
};

class NodeSim : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    nh_ = new ros::NodeHandle;
    buffer_ = new tf2_ros::Buffer(ros::Duration(60.0));
    listener_ = new tf2_ros::TransformListener(*buffer_);
    rec_ = new Recorder;
    tf_sub_ = new ros::Subscriber(nh_->subscribe("/tf", 1000, &Recorder::on_tf, rec_));
    diag_sub_ = new ros::Subscriber(nh_->subscribe("/diagnostics", 100, &Recorder::on_diag, rec_));
    spinner_ = new ros::AsyncSpinner(2);
    spinner_->start();
    // The sim writes its timeline origin when it starts.
    const ros::WallTime until = ros::WallTime::now() + ros::WallDuration(40.0);
    while (!nh_->getParam("/selfview/sim/start_time", t0_) && ros::WallTime::now() < until) ros::WallDuration(0.05).sleep();
    ASSERT_GT(t0_, 0.0) << "the node did not start its simulated camera";
    std::string timeline;
    ASSERT_TRUE(nh_->getParam("/selfview/sim/timeline", timeline));
    for (const auto& e : selfview::node::load_sim_timeline(timeline).events) events_.push_back(e.t_s);
  }
  // Every thread that calls into these objects (the spinner's two, the listener's own) stops
  // before they go, and before exit destroys the libraries' globals under them.
  static void TearDownTestSuite() {
    if (spinner_) spinner_->stop();
    delete tf_sub_;
    delete diag_sub_;
    delete listener_;
    delete buffer_;
    delete spinner_;
    delete rec_;
    delete nh_;
  }
  /// The time of the accuracy check after a change at t: the settle window, and
  /// the ten frames must end before the next event of the timeline.
  static double check_after(double t) {
    const double at = t + kSettleS, end = at + (kCheckFrames + 1) / kFps;
    for (double e : events_)
      if (e > t) EXPECT_LT(end, e) << "the check after t = " << t << " s would run into the event at " << e << " s";
    return at;
  }
  /// Sleep until simulation time t.
  static void wait_until(double t) {
    while (ros::Time::now().toSec() < t0_ + t && ros::ok()) ros::WallDuration(0.01).sleep();
  }
  /// The error of the published tf against the truth at the latest frame before now (mm, deg).
  static std::pair<double, double> error_now(ros::Time* stamp = nullptr) {
    const auto est = buffer_->lookupTransform("gripper", "camera_optical_frame", ros::Time(0));
    const auto tru = buffer_->lookupTransform("gripper", "camera_optical_frame_truth", est.header.stamp);
    if (stamp) *stamp = est.header.stamp;
    const Eigen::Isometry3d E = tf2::transformToEigen(est), T = tf2::transformToEigen(tru);
    const Eigen::Isometry3d D = T.inverse() * E;
    return {D.translation().norm() * 1e3, selfview::rotation_angle(D.linear()) * 180.0 / M_PI};
  }
  /// Records the worst error over ten frames; checked against the
  /// tolerance by the test WithinTolerance, and against a loose sanity bound here.
  static void expect_matches_truth(const char* when) {
    double worst_mm = 0, worst_deg = 0;
    for (int i = 0; i < kCheckFrames; ++i) {  // ten frames, each within the tolerance
      auto e = error_now();
      worst_mm = std::max(worst_mm, e.first);
      worst_deg = std::max(worst_deg, e.second);
      ros::WallDuration(1.0 / kFps).sleep();
    }
    EXPECT_LT(worst_mm, 0.5) << when << ": the tf does not follow the truth at all";
    EXPECT_LT(worst_deg, 0.2) << when << ": the tf does not follow the truth at all";
    accuracy_.push_back({when, worst_mm, worst_deg});
    std::printf("[node_sim] %s: worst of 10 frames %.4f mm %.5f deg\n", when, worst_mm, worst_deg);
  }
  struct Accuracy {
    std::string when;
    double mm, deg;
  };
  static std::vector<Accuracy> accuracy_;

  static ros::NodeHandle* nh_;
  static tf2_ros::Buffer* buffer_;
  static tf2_ros::TransformListener* listener_;
  static Recorder* rec_;
  static ros::Subscriber *tf_sub_, *diag_sub_;
  static ros::AsyncSpinner* spinner_;
  static double t0_;
  static std::vector<double> events_;  // the timeline's event times (s)
};
ros::NodeHandle* NodeSim::nh_;
tf2_ros::Buffer* NodeSim::buffer_;
tf2_ros::TransformListener* NodeSim::listener_;
Recorder* NodeSim::rec_;
ros::Subscriber *NodeSim::tf_sub_, *NodeSim::diag_sub_;
ros::AsyncSpinner* NodeSim::spinner_;
double NodeSim::t0_ = 0.0;
std::vector<double> NodeSim::events_;
std::vector<NodeSim::Accuracy> NodeSim::accuracy_;

// The tests walk the node's one timeline in order (gtest keeps declaration order).
TEST_F(NodeSim, RateDirectionAndDisturbances) {
  // --- before any disturbance: rate, direction, accuracy ----------------------
  wait_until(check_after(0.0));
  const int tf_n = rec_->count_tf(t0_ + 0.5, t0_ + 2.5), truth_n = rec_->count_truth(t0_ + 0.5, t0_ + 2.5);
  std::printf("[node_sim] 0.5-2.5 s: %d frames, %d tf (nominal %.0f)\n", truth_n, tf_n, 2.0 * kFps);
  std::printf("[node_sim] tf floor: %.0f%% of the frame rate\n", 100.0 * min_tf_fraction());
  EXPECT_GE(tf_n, static_cast<int>(std::ceil(min_tf_fraction() * 2.0 * kFps))) << "tf below the floor of the frame rate";
  EXPECT_LE(tf_n, truth_n) << "a tf without a frame";

  // Direction: the TCP (gripper origin) through the buffer into the camera frame is
  // where the mount puts it, in front of the camera.
  std::string scenario;
  ASSERT_TRUE(ros::param::get("~scenario", scenario));
  const selfview::Scenario sc = selfview::load_scenario(scenario);
  geometry_msgs::PointStamped tcp, tcp_cam;
  tcp.header.frame_id = "gripper";
  tcp.header.stamp = ros::Time(0);
  buffer_->transform(tcp, tcp_cam, "camera_optical_frame");
  const Eigen::Vector3d expect = sc.mount.cam_from_gripper().translation();
  EXPECT_NEAR(tcp_cam.point.x, expect.x(), 1e-4);
  EXPECT_NEAR(tcp_cam.point.y, expect.y(), 1e-4);
  EXPECT_NEAR(tcp_cam.point.z, expect.z(), 1e-4);
  EXPECT_GT(tcp_cam.point.z, 0.05);
  expect_matches_truth("before the disturbances");

  // --- cable pull at 3 s (update), loosened mount at 6.5 s (recalibration) ----
  ASSERT_GE(events_.size(), 3u);
  wait_until(check_after(events_[0]));
  expect_matches_truth("after the cable pull");
  wait_until(check_after(events_[1]));
  expect_matches_truth("after the loosened mount");
}

TEST_F(NodeSim, SourceStopsAndRecovers) {
  // --- the camera stops at 10 s for 2 s ---------------------------------------
  wait_until(11.5);
  // A frame's stamp is when its render ends. On a loaded machine the last frames before the
  // stop (timeline time under 10 s) end their render a little after it, and are measured and sent
  // with their stamp there. Every tf is of a frame, and only those few frames are in the stop.
  const std::vector<double> orphans = rec_->tf_without_frame(t0_ + 10.0, t0_ + 11.5);
  EXPECT_TRUE(orphans.empty()) << "tf sent without frames: " << orphans.size() << ", the first at "
                               << (orphans.empty() ? 0.0 : orphans[0] - t0_) << " s";
  EXPECT_LE(rec_->count_truth(t0_ + 10.05, t0_ + 11.5), 3) << "the camera did not stop";
  EXPECT_EQ(rec_->last_diag_level(ros::Time::now().toSec() - 0.6), diagnostic_msgs::DiagnosticStatus::ERROR);
  wait_until(13.5);
  EXPECT_GE(rec_->count_tf(t0_ + 12.5, t0_ + 13.5), static_cast<int>(min_tf_fraction() * kFps) - 1) << "no recovery";
  EXPECT_EQ(rec_->last_diag_level(ros::Time::now().toSec() - 0.6), diagnostic_msgs::DiagnosticStatus::OK);
  wait_until(check_after(12.0));  // the camera is back at 12 s
  expect_matches_truth("after the camera came back");
}

TEST_F(NodeSim, Services) {
  // --- services -----------------------------------------------------------------
  std_srvs::Trigger t;
  ASSERT_TRUE(ros::service::waitForService("/selfview/save", 5000));
  std::string save_file;
  ASSERT_TRUE(ros::param::get("~save_file", save_file));
  std::filesystem::remove(save_file);
  ASSERT_TRUE(ros::service::call("/selfview/save", t));
  EXPECT_TRUE(t.response.success) << t.response.message;
  const selfview::HandEyeFile saved = selfview::load_hand_eye_file(save_file);
  const auto truth_now = tf2::transformToEigen(buffer_->lookupTransform("gripper", "camera_optical_frame_truth", ros::Time(0)));
  EXPECT_LT((saved.cam_from_gripper.inverse().translation() - truth_now.translation()).norm(), 1e-4)
      << "the saved estimate is the current (disturbed) one";

  // ~reset: back to the off-line reference (the undisturbed mount) ...
  ASSERT_TRUE(ros::service::call("/selfview/reset", t));
  EXPECT_TRUE(t.response.success) << t.response.message;
  // ... and the on-line loop finds the disturbed pose again.
  ros::WallDuration(kSettleS).sleep();
  expect_matches_truth("after ~reset");

  // ~calibrate_offline: the simulated robot parks the gripper on the plate.
  ASSERT_TRUE(ros::service::call("/selfview/calibrate_offline", t));
  EXPECT_TRUE(t.response.success) << t.response.message;
  std::printf("[node_sim] calibrate_offline: %s\n", t.response.message.c_str());
  ros::WallDuration(kSettleS).sleep();
  const int after = rec_->count_tf(ros::Time::now().toSec() - 0.9, ros::Time::now().toSec());
  EXPECT_GT(after, 20) << "tf continues after the off-line calibration";
  expect_matches_truth("after ~calibrate_offline");
}

// dynamic_reconfigure: a valid change is taken, an inconsistent one refused (the reply shows what is in force).
TEST_F(NodeSim, Reconfigure) {
  // Sets one value; returns the reply's value of `name` and of `other`.
  auto set = [](const std::string& name, double value, const std::string& other) {
    dynamic_reconfigure::Reconfigure r;
    dynamic_reconfigure::DoubleParameter p;
    p.name = name;
    p.value = value;
    r.request.config.doubles.push_back(p);
    EXPECT_TRUE(ros::service::call("/selfview/set_parameters", r));
    std::pair<double, double> out{-1.0, -1.0};
    for (const auto& d : r.response.config.doubles) {
      if (d.name == name) out.first = d.value;
      if (d.name == other) out.second = d.value;
    }
    return out;
  };
  const auto a = set("filter_time_constant_s", 1.5, "recalibrate_limit_deg");
  EXPECT_DOUBLE_EQ(a.first, 1.5);
  ASSERT_GT(a.second, 0.0);
  // Below the update limit: refused, the reply shows the limit still in force.
  EXPECT_DOUBLE_EQ(set("recalibrate_limit_deg", 0.0, "recalibrate_limit_deg").first, a.second);
  const int before = rec_->count_tf(ros::Time::now().toSec() - 1.0, ros::Time::now().toSec());
  EXPECT_GT(before, 20) << "tf continues through reconfiguration";
}

// The tolerance: gripper -> camera within 0.05 mm and 0.01 deg of the truth after each
// scripted disturbance (worst of ten consecutive frames each time).
//
// The rotation part of it rests on the vertical finger edges (OnlineOptions::use_side_lines). The
// six fingertip corners are coplanar, so the camera's turn about them is weakly observed: from the
// corners alone, the extractor's fixed per-pose bias (0.01-0.05 px, which no filter over frames of a
// static pose removes) turns the estimate by about 0.016 deg, over the tolerance; with the side lines
// it is about 0.005 deg (scripts/dev/sim_static_bias.cpp: `... rostest_timeline.yaml 0 100 0 0` and
// `... 0 100 0 1`, filtered).
TEST_F(NodeSim, WithinTolerance) {
  ASSERT_GE(accuracy_.size(), 3u);
  for (const auto& a : accuracy_) {
    EXPECT_LT(a.mm, kTolMm) << a.when;
    EXPECT_LT(a.deg, kTolDeg) << a.when;
  }
}

}  // namespace

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_node_sim");
  const int failed = RUN_ALL_TESTS();
  ros::shutdown();  // roscpp's threads end here, not while exit destroys what they use
  return failed;
}

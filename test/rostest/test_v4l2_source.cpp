// The node's v4l2 source (nodes/sources.cpp) on the fake device, under ROS:
// frames reach the node with ros::Time stamps, a fault it recovers from
// leaves the node up, and one that reopening does not cure shuts the node
// down with exit code 1 (what main() returns). The last test shuts ROS down,
// so the order matters.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>

#include <ros/ros.h>

#include "fake_v4l2_device.h"
#include "sources.h"

namespace selfview {
namespace {

using v4l2::testing::FakeCall;
using v4l2::testing::FakeFormat;
using v4l2::testing::FakeV4l2Device;
using v4l2::testing::kH;
using v4l2::testing::kW;

class SourceRig {
 public:
  SourceRig() : dev(std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_GREY, kW, kH}})) {
    v4l2::GrabberOptions o = v4l2::testing::fake_options(v4l2::PixelFormat::kGrey, 200);
    o.max_faults_without_frame = 4;
    source = make_v4l2_source(o, dev, exit_node_on_source_failure);
    source->start([this](const SourceFrame& f) {
      std::lock_guard<std::mutex> l(m_);
      ++frames_;
      last_stamp_ = f.stamp;
      last_cols_ = f.grey.cols;
    });
    feeder_ = std::thread([this] {
      int k = 0;
      while (feeding_) {
        if (dev->pending() == 0) dev->push_frame(v4l2::testing::grey_frame(k++ % 200));
        std::this_thread::sleep_for(std::chrono::milliseconds(4));
      }
    });
  }
  ~SourceRig() {
    feeding_ = false;
    feeder_.join();
    source->stop();
  }
  int frames() const {
    std::lock_guard<std::mutex> l(m_);
    return frames_;
  }
  ros::Time last_stamp() const {
    std::lock_guard<std::mutex> l(m_);
    return last_stamp_;
  }
  int last_cols() const {
    std::lock_guard<std::mutex> l(m_);
    return last_cols_;
  }
  static bool wait_for(const std::function<bool()>& pred, double s) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<int>(1e3 * s));
    while (!pred()) {
      if (std::chrono::steady_clock::now() > end) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return true;
  }

  std::shared_ptr<FakeV4l2Device> dev;
  std::unique_ptr<FrameSource> source;

 private:
  mutable std::mutex m_;
  int frames_ = 0, last_cols_ = 0;
  ros::Time last_stamp_;
  std::atomic<bool> feeding_{true};
  std::thread feeder_;
};

TEST(V4l2Source, FramesReachTheNodeWithRosStamps) {
  SourceRig rig;
  ASSERT_TRUE(SourceRig::wait_for([&] { return rig.frames() >= 3; }, 3.0));
  EXPECT_NEAR((ros::Time::now() - rig.last_stamp()).toSec(), 0.0, 0.5);
  EXPECT_EQ(rig.last_cols(), static_cast<int>(kW));
  EXPECT_EQ(rig.source->describe(), "v4l2 /dev/fake0 GREY 64x48");
}

TEST(V4l2Source, AFaultReopeningCuresLeavesTheNodeUp) {
  SourceRig rig;
  ASSERT_TRUE(SourceRig::wait_for([&] { return rig.frames() >= 3; }, 3.0));
  rig.dev->inject(FakeCall::kDqbuf, EPIPE, 1);
  ASSERT_TRUE(SourceRig::wait_for([&] { return rig.dev->faults_fired() == 1; }, 3.0));
  const int n = rig.frames();
  ASSERT_TRUE(SourceRig::wait_for([&] { return rig.frames() >= n + 3; }, 3.0)) << "frames did not resume";
  EXPECT_EQ(rig.dev->opens(), 2);
  EXPECT_TRUE(ros::ok());
  EXPECT_EQ(source_exit_code(), 0);
}

TEST(V4l2Source, AFaultReopeningDoesNotCureShutsTheNodeDownWithExitCode1) {
  SourceRig rig;
  ASSERT_TRUE(SourceRig::wait_for([&] { return rig.frames() >= 3; }, 3.0));
  ASSERT_TRUE(ros::ok());
  rig.dev->inject(FakeCall::kQbuf, EINVAL, -1);
  ASSERT_TRUE(SourceRig::wait_for([] { return !ros::ok(); }, 5.0)) << "the node was not shut down";
  EXPECT_TRUE(ros::isShuttingDown());
  EXPECT_EQ(source_exit_code(), 1);
  EXPECT_EQ(rig.dev->opens(), 4);
  EXPECT_EQ(rig.dev->open_fds(), 0);
  EXPECT_EQ(rig.dev->requeue_attempts(), rig.dev->dequeues());
}

}  // namespace
}  // namespace selfview

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_v4l2_source");
  ros::NodeHandle nh;  // starts the node, so that ros::ok() means something
  return RUN_ALL_TESTS();
}

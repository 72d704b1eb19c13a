// The V4L2 fault matrix through the node's capture loop (v4l2::Capture, what
// nodes/sources.cpp's V4l2Source runs) on the fake device: every errno of
// {ENODEV, EIO, ENXIO, EPIPE, EINVAL, EBADF} on poll, DQBUF and QBUF, once and
// for good; a stall of 5 x timeout_ms and a hang only a reopen cures;
// bytesused beyond the buffer; a truncated MJPEG frame; another camera on
// replug. Each case ends with frames resuming within the reconnect back-off
// plus one timeout, or with one fatal report naming the device and the cause;
// and with every dequeued buffer queued back.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "fake_v4l2_device.h"
#include "selfview/v4l2/capture.h"

namespace selfview::v4l2 {
namespace {

using testing::FakeCall;
using testing::FakeFormat;
using testing::FakeFrame;
using testing::FakeV4l2Device;
using testing::kH;
using testing::kW;
using Clock = std::chrono::steady_clock;

constexpr int kTimeoutMs = 200;
constexpr double kBackoffS = 0.02, kBackoffMaxS = 0.08;  // fake_options()'s
constexpr int kMaxFaults = 4;

GrabberOptions options(PixelFormat pf) {
  GrabberOptions o = testing::fake_options(pf, kTimeoutMs);
  o.max_faults_without_frame = kMaxFaults;
  return o;
}

double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

/// What one delivered frame looked like.
struct Seen {
  Clock::time_point at;
  std::uint8_t top_left = 0, bottom_right = 0;
  bool uniform = false;
};

/// A Capture on the fake, fed by a camera thread that keeps one frame pending (about 250 Hz).
class Rig {
 public:
  Rig(PixelFormat pf, std::function<FakeFrame(int)> make_frame)
      : dev(std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{fourcc(pf), kW, kH}})),
        make_frame_(std::move(make_frame)) {
    dev->set_identity("Camera A", "usb-0000:00:14.0-1");
    capture = std::make_unique<Capture>(dev, options(pf));
  }
  ~Rig() { stop(); }

  void start() {
    CaptureCallbacks cb;
    cb.frame = [this](const GrabbedFrame& f) {
      if (frame_hook) frame_hook(f);
      Seen s;
      s.at = Clock::now();
      s.top_left = f.grey.at<std::uint8_t>(0, 0);
      s.bottom_right = f.grey.at<std::uint8_t>(f.grey.rows - 1, f.grey.cols - 1);
      double lo = 0, hi = 0;
      cv::minMaxLoc(f.grey, &lo, &hi);
      s.uniform = lo == hi;
      std::lock_guard<std::mutex> l(m_);
      seen_.push_back(s);
    };
    cb.trouble = [this](const std::string& m) {
      std::lock_guard<std::mutex> l(m_);
      troubles_.push_back(m);
    };
    cb.fatal = [this](const std::string& m) {
      std::lock_guard<std::mutex> l(m_);
      fatals_.push_back(m);
    };
    capture->start(std::move(cb));
    feeder_ = std::thread([this] {
      int k = 0;
      while (feeding_) {
        if (!paused_ && dev->pending() == 0) dev->push_frame(make_frame_(k++));
        std::this_thread::sleep_for(std::chrono::milliseconds(4));
      }
    });
  }
  void stop() {
    feeding_ = false;
    if (feeder_.joinable()) feeder_.join();
    capture->stop();
  }
  /// Holds the camera thread and waits until no frame is pending, so the next push is the only one.
  void pause_feeder() {
    paused_ = true;
    for (int i = 0; i < 1000 && dev->pending() > 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  void resume_feeder() { paused_ = false; }
  /// Pushes `bad` as the only pending frame and lets the camera go on: the next frame must come
  /// within one timeout, with no reopen, and the drop be reported with `reason`.
  void expect_dropped(FakeFrame bad, const std::string& reason) {
    const int opens = dev->opens();
    pause_feeder();
    const auto t = Clock::now();
    dev->push_frame(std::move(bad));
    wait_for([this] { return dev->pending() == 0; }, 2.0);
    resume_feeder();
    const double dt = resume_after(t, "a bad frame");
    EXPECT_LE(dt, 1e-3 * kTimeoutMs);
    EXPECT_TRUE(any_trouble_has(reason)) << "the drop was not reported: " << reason;
    EXPECT_EQ(dev->opens(), opens) << "a bad buffer needs no reopen";
  }
  std::size_t frames() const {
    std::lock_guard<std::mutex> l(m_);
    return seen_.size();
  }
  std::vector<Seen> seen() const {
    std::lock_guard<std::mutex> l(m_);
    return seen_;
  }
  std::vector<std::string> troubles() const {
    std::lock_guard<std::mutex> l(m_);
    return troubles_;
  }
  std::vector<std::string> fatals() const {
    std::lock_guard<std::mutex> l(m_);
    return fatals_;
  }
  bool any_trouble_has(const std::string& s) const {
    for (const auto& t : troubles())
      if (t.find(s) != std::string::npos) return true;
    return false;
  }
  /// Seconds from `t` to the first frame delivered after it, or < 0 if none within `wait_s`.
  double first_frame_after(Clock::time_point t, double wait_s) const {
    const auto end = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(wait_s));
    while (Clock::now() < end) {
      {
        std::lock_guard<std::mutex> l(m_);
        for (const auto& s : seen_)
          if (s.at > t) return seconds(s.at - t);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return -1.0;
  }
  bool wait_for(const std::function<bool()>& pred, double wait_s) const {
    const auto end = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(wait_s));
    while (!pred()) {
      if (Clock::now() > end) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return true;
  }
  void warm_up() { ASSERT_TRUE(wait_for([this] { return frames() >= 3; }, 2.0)) << "no frames before the fault"; }
  /// Seconds from `t` to the next frame, kept as the test's resume_ms; < 0, and a failure, when none comes in 3 s.
  double resume_after(Clock::time_point t, const std::string& what) const {
    const double dt = first_frame_after(t, 3.0);
    EXPECT_GE(dt, 0.0) << "frames did not resume after " << what;
    if (dt >= 0.0) ::testing::Test::RecordProperty("resume_ms", static_cast<int>(1e3 * dt));
    return dt;
  }
  /// The end of a case the source survives: no fatal report, and every buffer back.
  void finish_alive() {
    EXPECT_TRUE(fatals().empty()) << fatals().front();
    EXPECT_FALSE(capture->failed());
    stop();
    expect_every_buffer_requeued();
  }
  /// Every dequeued buffer was queued back (tried, at least, before a close).
  void expect_every_buffer_requeued() const {
    EXPECT_GT(dev->dequeues(), 0);
    EXPECT_EQ(dev->requeue_attempts(), dev->dequeues()) << "a dequeued buffer was never given back";
    EXPECT_EQ(dev->held(), 0);
  }

  std::shared_ptr<FakeV4l2Device> dev;
  std::unique_ptr<Capture> capture;
  std::function<void(const GrabbedFrame&)> frame_hook;

 private:
  std::function<FakeFrame(int)> make_frame_;
  mutable std::mutex m_;
  std::vector<Seen> seen_;
  std::vector<std::string> troubles_, fatals_;
  std::atomic<bool> feeding_{true}, paused_{false};
  std::thread feeder_;
};

FakeFrame grey(int k) { return testing::grey_frame(k % 200); }

// --- errno on poll, DQBUF, QBUF --------------------------------------------

struct ErrnoCase {
  FakeCall call;
  int err;
  bool persistent;
};

void PrintTo(const ErrnoCase& c, std::ostream* os) {
  *os << testing::to_string(c.call) << " errno " << c.err << (c.persistent ? " for good" : " once");
}

std::string case_name(const ::testing::TestParamInfo<ErrnoCase>& i) {
  const char* e = i.param.err == ENODEV  ? "ENODEV"
                  : i.param.err == EIO   ? "EIO"
                  : i.param.err == ENXIO ? "ENXIO"
                  : i.param.err == EPIPE ? "EPIPE"
                  : i.param.err == EINVAL ? "EINVAL"
                                          : "EBADF";
  return std::string(testing::to_string(i.param.call)) + "_" + e + (i.param.persistent ? "_ForGood" : "_Once");
}

std::vector<ErrnoCase> errno_cases() {
  std::vector<ErrnoCase> v;
  for (bool persistent : {false, true})
    for (FakeCall c : {FakeCall::kPoll, FakeCall::kDqbuf, FakeCall::kQbuf})
      for (int e : {ENODEV, EIO, ENXIO, EPIPE, EINVAL, EBADF}) v.push_back({c, e, persistent});
  return v;
}

class V4l2ErrnoFault : public ::testing::TestWithParam<ErrnoCase> {};

TEST_P(V4l2ErrnoFault, FramesResumeOrTheSourceFailsWithTheCause) {
  const ErrnoCase c = GetParam();
  Rig rig(PixelFormat::kGrey, grey);
  rig.start();
  rig.warm_up();
  const std::string cause = std::string(testing::to_string(c.call)) + ": " + std::strerror(c.err);
  const auto t_inject = Clock::now();
  rig.dev->inject(c.call, c.err, c.persistent ? -1 : 1);
  if (!c.persistent) {
    ASSERT_TRUE(rig.wait_for([&] { return rig.dev->faults_fired() >= 1; }, 2.0)) << "the fault never fired";
    const double dt = rig.resume_after(rig.dev->last_fault_time(), cause);
    ASSERT_GE(dt, 0.0);
    EXPECT_LE(dt, kBackoffS + 1e-3 * kTimeoutMs) << "frames resumed too late after " << cause;
    EXPECT_TRUE(rig.any_trouble_has(cause)) << "the reconnection was not reported with its cause: " << cause;
    EXPECT_EQ(rig.dev->opens(), 2);
    rig.finish_alive();
    return;
  }
  // Each reopen meets the fault again: after kMaxFaults the source gives up, once, with the cause.
  const double bound_s = kBackoffS + 2 * kBackoffS + 4 * kBackoffS + (kMaxFaults - 3) * kBackoffMaxS +
                         kMaxFaults * 1e-3 * kTimeoutMs;
  ASSERT_TRUE(rig.wait_for([&] { return !rig.fatals().empty(); }, 5.0)) << "no fatal report for " << cause;
  const double to_fatal_s = seconds(Clock::now() - t_inject);
  ::testing::Test::RecordProperty("fatal_ms", static_cast<int>(1e3 * to_fatal_s));
  EXPECT_LE(to_fatal_s, bound_s + 0.5);
  const std::size_t frames_then = rig.frames();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const auto fatals = rig.fatals();
  ASSERT_EQ(fatals.size(), 1u);
  const std::string& m = fatals[0];
  EXPECT_NE(m.find("/dev/fake0"), std::string::npos) << m;
  EXPECT_NE(m.find(cause), std::string::npos) << m;
  EXPECT_NE(m.find("giving up"), std::string::npos) << m;
  EXPECT_TRUE(rig.capture->failed());
  EXPECT_EQ(rig.capture->fatal_message(), m);
  EXPECT_EQ(rig.frames(), frames_then) << "frames after the fatal report";
  EXPECT_EQ(rig.dev->open_fds(), 0) << "the device must be closed after the fatal report";
  EXPECT_EQ(rig.dev->opens(), kMaxFaults);
  rig.stop();
  rig.expect_every_buffer_requeued();
}

INSTANTIATE_TEST_SUITE_P(Matrix, V4l2ErrnoFault, ::testing::ValuesIn(errno_cases()), case_name);

// --- stalls --------------------------------------------------------------------

TEST(V4l2Fault, StallOfFiveTimeoutsResumesWithinBackoffPlusATimeoutOfItsEnd) {
  Rig rig(PixelFormat::kGrey, grey);
  rig.start();
  rig.warm_up();
  const auto end = Clock::now() + std::chrono::milliseconds(5 * kTimeoutMs);
  rig.dev->stall(end, /*cured_by_reopen=*/false);
  const double dt = rig.resume_after(end, "the stall");
  ASSERT_GE(dt, 0.0);
  EXPECT_LE(dt, kBackoffS + 1e-3 * kTimeoutMs);
  EXPECT_TRUE(rig.any_trouble_has("no frame in 200 ms")) << "the stall was not reported";
  EXPECT_GE(rig.dev->opens(), 3) << "the stalled stream was not reopened";
  rig.finish_alive();
}

TEST(V4l2Fault, HangThatOnlyAReopenCuresIsReopened) {
  Rig rig(PixelFormat::kGrey, grey);
  rig.start();
  rig.warm_up();
  const auto t_hang = Clock::now();
  rig.dev->stall(t_hang + std::chrono::hours(1), /*cured_by_reopen=*/true);
  const double dt = rig.resume_after(t_hang, "a hang only a reopen cures");
  ASSERT_GE(dt, 0.0);
  // The hang is seen after one timeout, then the back-off; 0.1 s for the scheduling of a loaded machine.
  EXPECT_LE(dt, 1e-3 * kTimeoutMs + kBackoffS + 0.1);
  EXPECT_EQ(rig.dev->opens(), 2);
  rig.finish_alive();
}

// --- bad buffers ---------------------------------------------------------------

TEST(V4l2Fault, BytesusedBeyondTheBufferIsDroppedAndTheStreamGoesOn) {
  Rig rig(PixelFormat::kGrey, grey);
  rig.start();
  rig.warm_up();
  FakeFrame bad = testing::grey_frame(0);
  std::fill(bad.bytes.begin(), bad.bytes.end(), 0xFA);
  bad.bytesused = 2 * kW * kH;
  rig.expect_dropped(bad, "bytesused 6144 exceeds the mapped length 3072");
  for (const auto& s : rig.seen()) ASSERT_FALSE(s.uniform) << "the frame with bytesused beyond its buffer was delivered";
  rig.finish_alive();
}

std::vector<std::uint8_t> jpeg(const cv::Mat& img) {
  std::vector<std::uint8_t> jpg;
  EXPECT_TRUE(cv::imencode(".jpg", img, jpg, {cv::IMWRITE_JPEG_QUALITY, 95}));
  return jpg;
}

TEST(V4l2Fault, TruncatedMjpgIsDroppedAndTheStreamGoesOn) {
  cv::Mat img(kH, kW, CV_8UC1, cv::Scalar(40));
  img(cv::Rect(kW / 2, 0, kW / 2, kH)).setTo(200);
  const auto whole = jpeg(img);
  Rig rig(PixelFormat::kMjpg, [&whole](int) {
    FakeFrame f;
    f.bytes = whole;
    f.timestamp = testing::monotonic_now();
    return f;
  });
  rig.start();
  rig.warm_up();
  FakeFrame cut;
  cut.bytes.assign(whole.begin(), whole.begin() + static_cast<long>(whole.size() / 2));
  cut.timestamp = testing::monotonic_now();
  rig.expect_dropped(cut, "truncated MJPG frame");
  for (const auto& s : rig.seen()) ASSERT_NEAR(s.bottom_right, 200, 6) << "a truncated frame was delivered";
  rig.finish_alive();
}

// --- another camera on replug --------------------------------------------------

TEST(V4l2Fault, AnotherCameraOnReplugIsRefusedUntilTheFirstComesBack) {
  Rig rig(PixelFormat::kGrey, grey);
  rig.start();
  rig.warm_up();
  rig.dev->unplug();
  ASSERT_TRUE(rig.wait_for([&] { return rig.dev->open_fds() == 0; }, 2.0));
  rig.dev->set_identity("Camera B", "usb-0000:00:14.0-1");
  rig.dev->replug();
  const std::size_t frames_then = rig.frames();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  EXPECT_EQ(rig.frames(), frames_then) << "another camera's frames were delivered";
  EXPECT_TRUE(rig.any_trouble_has("another camera is there now: 'Camera B' at usb-0000:00:14.0-1, expected 'Camera A'"));
  EXPECT_TRUE(rig.fatals().empty()) << "the refusal waits for the first camera";
  const auto t_back = Clock::now();
  rig.dev->set_identity("Camera A", "usb-0000:00:14.0-1");
  const double dt = rig.resume_after(t_back, "the first camera came back");
  ASSERT_GE(dt, 0.0);
  EXPECT_LE(dt, kBackoffMaxS + 1e-3 * kTimeoutMs);
  rig.finish_alive();
}

// --- the node's frame callback ---------------------------------------------------

TEST(V4l2Fault, ThrowingFrameCallbackIsReportedAndCaptureGoesOn) {
  Rig rig(PixelFormat::kGrey, grey);
  std::atomic<int> calls{0};
  rig.frame_hook = [&calls](const GrabbedFrame&) {
    if (calls++ == 0) throw std::runtime_error("processing failed");
  };
  rig.start();
  ASSERT_TRUE(rig.wait_for([&] { return rig.frames() >= 3; }, 2.0));
  EXPECT_TRUE(rig.any_trouble_has("processing failed"));
  rig.finish_alive();
}

}  // namespace
}  // namespace selfview::v4l2

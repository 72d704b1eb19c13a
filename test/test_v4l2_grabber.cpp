// The V4L2 grabber against a fake device at the ioctl boundary: format
// negotiation (and its error), the buffer ring's order, EINTR retry, the poll
// timeout, pixel-format conversion, timestamps, unplug and reconnect.
#include <gtest/gtest.h>

#include <time.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <random>

#include <opencv2/imgcodecs.hpp>

#include "fake_v4l2_device.h"
#include "selfview/v4l2/grabber.h"

namespace selfview::v4l2 {
namespace {

using testing::FakeFormat;
using testing::FakeFrame;
using testing::FakeV4l2Device;

using testing::expected_pixel;
using testing::grey_frame;
using testing::kH;
using testing::kW;
using testing::monotonic_now;

GrabberOptions options(PixelFormat pf = PixelFormat::kGrey) { return testing::fake_options(pf, 100); }

/// Grabs until a frame comes, at most `tries` times.
GrabStatus grab_until_frame(Grabber& g, GrabbedFrame& f, int tries) {
  GrabStatus s = GrabStatus::kDisconnected;
  for (int i = 0; i < tries && s != GrabStatus::kFrame; ++i) s = g.grab(f);
  return s;
}

/// Pushes `bad` and then a good frame tagged 9: the good one must come out of one grab(), `bad` dropped.
void expect_dropped_then_next(const std::shared_ptr<FakeV4l2Device>& dev, Grabber& g, FakeFrame bad, GrabbedFrame& f) {
  const int dropped = g.dropped_frames();
  dev->push_frame(std::move(bad));
  dev->push_frame(grey_frame(9));
  ASSERT_EQ(g.grab(f), GrabStatus::kFrame);
  EXPECT_EQ(f.grey.at<std::uint8_t>(2, 2), expected_pixel(9, 2, 2)) << "the bad frame was delivered";
  EXPECT_EQ(g.dropped_frames(), dropped + 1);
  EXPECT_EQ(dev->requeue_attempts(), dev->dequeues());
  EXPECT_EQ(dev->held(), 0);
}

TEST(V4l2Grabber, NegotiatesTheAskedFormatAndStreams) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_YUYV, 320, 240}, {V4L2_PIX_FMT_GREY, kW, kH}});
  Grabber g(dev, options());
  g.open();
  EXPECT_TRUE(g.is_open());
  EXPECT_TRUE(dev->streaming());
  EXPECT_EQ(g.width(), static_cast<int>(kW));
  EXPECT_EQ(g.height(), static_cast<int>(kH));
  EXPECT_EQ(g.ring_size(), 4u);
  EXPECT_EQ(dev->mapped(), 4);
  EXPECT_EQ(dev->requested_timeperframe_den, 30000u);  // 30 fps as 1000/30000
}

TEST(V4l2Grabber, AdjustedFormatIsAClearErrorListingWhatTheDeviceOffers) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_YUYV, 640, 480}, {V4L2_PIX_FMT_YUYV, 320, 240}});
  Grabber g(dev, options(PixelFormat::kGrey));
  try {
    g.open();
    FAIL() << "open() accepted a format the device does not offer";
  } catch (const GrabberError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("/dev/fake0"), std::string::npos) << m;
    EXPECT_NE(m.find("asked for GREY 64x48"), std::string::npos) << m;
    EXPECT_NE(m.find("gave YUYV 640x480"), std::string::npos) << m;
    EXPECT_NE(m.find("offers: YUYV 640x480 320x240"), std::string::npos) << m;
  }
  EXPECT_FALSE(g.is_open());
  EXPECT_EQ(dev->open_fds(), 0) << "the device must be closed after a failed open";
}

TEST(V4l2Grabber, RefusedFormatIsAClearErrorToo) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_MJPEG, 1280, 720}});
  dev->refuse_unknown_formats(true);
  Grabber g(dev, options(PixelFormat::kYuyv));
  try {
    g.open();
    FAIL();
  } catch (const GrabberError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("VIDIOC_S_FMT YUYV 64x48 refused"), std::string::npos) << m;
    EXPECT_NE(m.find("offers: MJPG 1280x720"), std::string::npos) << m;
  }
  EXPECT_EQ(dev->open_fds(), 0);
}

TEST(V4l2Grabber, MissingDeviceNamesIt) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_GREY, kW, kH}});
  dev->unplug();
  Grabber g(dev, options());
  try {
    g.open();
    FAIL();
  } catch (const GrabberError& e) {
    EXPECT_NE(std::string(e.what()).find("/dev/fake0: cannot open"), std::string::npos) << e.what();
  }
}

TEST(V4l2Grabber, RingIsUsedInOrderAndEveryBufferGoesBack) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_GREY, kW, kH}});
  Grabber g(dev, options());
  g.open();
  for (int k = 0; k < 10; ++k) {
    dev->push_frame(grey_frame(k));
    GrabbedFrame f;
    ASSERT_EQ(g.grab(f), GrabStatus::kFrame) << k;
    EXPECT_EQ(f.buffer_index, k % 4);
    EXPECT_EQ(f.sequence, static_cast<std::uint32_t>(k));
    ASSERT_EQ(f.grey.type(), CV_8UC1);
    ASSERT_EQ(f.grey.cols, static_cast<int>(kW));
    // The frame owns its pixels: the ring buffer is reused later.
    EXPECT_EQ(f.grey.at<std::uint8_t>(0, 0), expected_pixel(k, 0, 0));
    EXPECT_EQ(f.grey.at<std::uint8_t>(kH - 1, kW - 1), expected_pixel(k, kW - 1, kH - 1));
  }
  // 4 initial QBUFs and one re-queue per frame, in order.
  const auto& q = dev->queued();
  ASSERT_EQ(q.size(), 14u);
  for (size_t i = 0; i < q.size(); ++i) EXPECT_EQ(q[i], static_cast<int>(i % 4));
}

TEST(V4l2Grabber, FramesQueuedFasterThanReadComeOutInOrder) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_GREY, kW, kH}});
  Grabber g(dev, options());
  g.open();
  for (int k = 0; k < 3; ++k) dev->push_frame(grey_frame(10 + k));
  std::vector<cv::Mat> got;
  for (int k = 0; k < 3; ++k) {
    GrabbedFrame f;
    ASSERT_EQ(g.grab(f), GrabStatus::kFrame);
    got.push_back(f.grey);
  }
  for (int k = 0; k < 3; ++k) EXPECT_EQ(got[k].at<std::uint8_t>(5, 5), expected_pixel(10 + k, 5, 5));
}

TEST(V4l2Grabber, StrideIsHonoured) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_GREY, kW, kH, kW + 16}});
  Grabber g(dev, options());
  g.open();
  EXPECT_EQ(g.bytes_per_line(), static_cast<int>(kW + 16));
  dev->push_frame(grey_frame(3, kW + 16));
  GrabbedFrame f;
  ASSERT_EQ(g.grab(f), GrabStatus::kFrame);
  for (int y = 0; y < static_cast<int>(kH); y += 7)
    for (int x = 0; x < static_cast<int>(kW); x += 5) ASSERT_EQ(f.grey.at<std::uint8_t>(y, x), expected_pixel(3, x, y));
}

TEST(V4l2Grabber, EintrIsRetried) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_GREY, kW, kH}});
  Grabber g(dev, options());
  dev->inject_eintr(1);  // hits QUERYCAP
  g.open();
  dev->push_frame(grey_frame(1));
  dev->inject_eintr(3);  // DQBUF, then again
  GrabbedFrame f;
  ASSERT_EQ(g.grab(f), GrabStatus::kFrame);
  EXPECT_EQ(dev->eintr_seen(), 4);
  EXPECT_EQ(f.grey.at<std::uint8_t>(1, 1), expected_pixel(1, 1, 1));
}

TEST(V4l2Grabber, TimeoutWithoutFrames) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_GREY, kW, kH}});
  auto o = options();
  o.fps = 0.0;  // the device's rate, so that a short timeout is allowed
  o.timeout_ms = 60;
  Grabber g(dev, o);
  g.open();
  GrabbedFrame f;
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(g.grab(f), GrabStatus::kTimeout);
  const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GE(dt, 0.055);
  EXPECT_LT(dt, 1.0);
  // No frame in timeout_ms: the stream is taken as hung and reopened by the next grab().
  EXPECT_EQ(g.stalls(), 1);
  dev->push_frame(grey_frame(2));
  EXPECT_EQ(g.grab(f), GrabStatus::kFrame);
  EXPECT_EQ(dev->opens(), 2);
}

TEST(V4l2Grabber, DamagedBufferAndBytesusedBeyondItAreDroppedAndRequeued) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_GREY, kW, kH}});
  Grabber g(dev, options());
  g.open();
  FakeFrame bad = grey_frame(8);
  bad.error = true;
  GrabbedFrame f;
  expect_dropped_then_next(dev, g, bad, f);
  EXPECT_EQ(f.buffer_index, 1);
  EXPECT_EQ(dev->queued().size(), 6u);  // 4 + both buffers back
  EXPECT_NE(g.last_drop().find("damaged"), std::string::npos) << g.last_drop();

  bad = grey_frame(8);
  bad.bytesused = kW * kH + 1;
  expect_dropped_then_next(dev, g, bad, f);
  EXPECT_NE(g.last_drop().find("bytesused 3073"), std::string::npos) << g.last_drop();
}

TEST(V4l2Grabber, YuyvGivesTheLumaPlane) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_YUYV, kW, kH}});
  Grabber g(dev, options(PixelFormat::kYuyv));
  g.open();
  FakeFrame fr;
  fr.timestamp = monotonic_now();
  fr.bytes.resize(2 * kW * kH);
  for (std::uint32_t y = 0; y < kH; ++y)
    for (std::uint32_t x = 0; x < kW; ++x) {
      fr.bytes[2 * (y * kW + x)] = expected_pixel(4, x, y);
      fr.bytes[2 * (y * kW + x) + 1] = 128;  // chroma
    }
  dev->push_frame(fr);
  GrabbedFrame f;
  ASSERT_EQ(g.grab(f), GrabStatus::kFrame);
  for (int y = 0; y < static_cast<int>(kH); y += 3)
    for (int x = 0; x < static_cast<int>(kW); x += 3) ASSERT_EQ(f.grey.at<std::uint8_t>(y, x), expected_pixel(4, x, y));
}

TEST(V4l2Grabber, MjpgIsDecodedToGrey) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_MJPEG, kW, kH}});
  Grabber g(dev, options(PixelFormat::kMjpg));
  g.open();
  cv::Mat img(kH, kW, CV_8UC1);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) img.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(x < 32 ? 40 : 200);
  std::vector<std::uint8_t> jpg;
  ASSERT_TRUE(cv::imencode(".jpg", img, jpg, {cv::IMWRITE_JPEG_QUALITY, 95}));
  FakeFrame fr;
  fr.bytes = jpg;
  fr.timestamp = monotonic_now();
  dev->push_frame(fr);
  GrabbedFrame f;
  ASSERT_EQ(g.grab(f), GrabStatus::kFrame);
  EXPECT_NEAR(f.grey.at<std::uint8_t>(20, 10), 40, 6);
  EXPECT_NEAR(f.grey.at<std::uint8_t>(20, 50), 200, 6);
}

TEST(V4l2Grabber, BufferTimestampBecomesEpochTime) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_GREY, kW, kH}});
  Grabber g(dev, options());
  g.open();
  FakeFrame fr = grey_frame(0);
  // Captured 250 ms ago on the monotonic clock.
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);
  const double mono = static_cast<double>(now.tv_sec) + 1e-9 * now.tv_nsec - 0.250;
  fr.timestamp.tv_sec = static_cast<time_t>(std::floor(mono));
  fr.timestamp.tv_usec = static_cast<suseconds_t>(std::lround((mono - std::floor(mono)) * 1e6));
  if (fr.timestamp.tv_usec >= 1000000) {
    fr.timestamp.tv_sec += 1;
    fr.timestamp.tv_usec -= 1000000;
  }
  dev->push_frame(fr);
  GrabbedFrame f;
  ASSERT_EQ(g.grab(f), GrabStatus::kFrame);
  EXPECT_NEAR(f.monotonic_s, mono, 2e-6);
  timespec real{};
  clock_gettime(CLOCK_REALTIME, &real);
  const double epoch_now = static_cast<double>(real.tv_sec) + 1e-9 * real.tv_nsec;
  EXPECT_NEAR(epoch_now - f.stamp_s, 0.250, 0.02);
}

TEST(V4l2Grabber, UnplugThenReconnectWithBackoff) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_GREY, kW, kH}});
  Grabber g(dev, options());
  g.open();
  dev->push_frame(grey_frame(0));
  GrabbedFrame f;
  ASSERT_EQ(g.grab(f), GrabStatus::kFrame);

  dev->unplug();
  EXPECT_EQ(g.grab(f), GrabStatus::kDisconnected);
  EXPECT_FALSE(g.is_open());
  EXPECT_EQ(dev->open_fds(), 0) << "a lost device must be closed (RAII)";
  EXPECT_EQ(dev->mapped(), 0);
  EXPECT_EQ(g.disconnects(), 1);

  // While it is gone, grab() keeps returning kDisconnected, retrying with a
  // doubling back-off capped at reconnect_max_s.
  const auto t0 = std::chrono::steady_clock::now();
  const int attempts0 = dev->open_attempts();
  while (std::chrono::steady_clock::now() - t0 < std::chrono::milliseconds(400))
    EXPECT_EQ(g.grab(f), GrabStatus::kDisconnected);
  const int attempts = dev->open_attempts() - attempts0;
  // 0.02 + 0.04 + 0.08 + 0.08 ... s: about 6 attempts in 0.4 s; without back-off it would be hundreds.
  EXPECT_GE(attempts, 3);
  EXPECT_LE(attempts, 8);
  EXPECT_NEAR(g.backoff_s(), 0.08, 1e-12);
  EXPECT_NE(g.last_error().find("cannot open"), std::string::npos) << g.last_error();
  const auto& times = dev->open_attempt_times;
  ASSERT_GE(times.size(), 4u);
  const double gap_last = std::chrono::duration<double>(times.back() - times[times.size() - 2]).count();
  EXPECT_GE(gap_last, 0.075);

  dev->replug();
  dev->push_frame(grey_frame(5));
  const GrabStatus s = grab_until_frame(g, f, 20);
  ASSERT_EQ(s, GrabStatus::kFrame);
  EXPECT_TRUE(g.is_open());
  EXPECT_EQ(g.reconnects(), 1);
  EXPECT_EQ(f.grey.at<std::uint8_t>(3, 3), expected_pixel(5, 3, 3));
  EXPECT_NEAR(g.backoff_s(), 0.02, 1e-12) << "back-off resets after a reconnect";
}

TEST(V4l2Grabber, ClosesOnDestruction) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_GREY, kW, kH}});
  {
    Grabber g(dev, options());
    g.open();
    EXPECT_EQ(dev->open_fds(), 1);
  }
  EXPECT_EQ(dev->open_fds(), 0);
  EXPECT_EQ(dev->mapped(), 0);
}

TEST(V4l2Grabber, OptionsAreChecked) {
  EXPECT_THROW(parse_pixel_format("RGB3"), std::invalid_argument);
  EXPECT_EQ(parse_pixel_format("yuyv"), PixelFormat::kYuyv);
  EXPECT_EQ(parse_pixel_format("MJPG"), PixelFormat::kMjpg);
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{});
  auto o = options();
  o.buffers = 1;
  EXPECT_THROW(Grabber(dev, o), std::invalid_argument);
  // A timeout shorter than two frame periods would take a healthy stream for a hung one.
  o = options();
  o.fps = 5.0;
  o.timeout_ms = 399;
  try {
    Grabber g(dev, o);
    ADD_FAILURE() << "timeout_ms 399 accepted at 5 fps";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("timeout_ms 399"), std::string::npos) << e.what();
  }
  o.timeout_ms = 400;
  EXPECT_NO_THROW(Grabber(dev, o));
  EXPECT_EQ(fourcc_string(V4L2_PIX_FMT_YUYV), "YUYV");
}

TEST(V4l2Grabber, StreamErrorOutsideTheLossSetReopens) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_GREY, kW, kH}});
  Grabber g(dev, options());
  g.open();
  dev->push_frame(grey_frame(1));
  dev->inject(testing::FakeCall::kDqbuf, EPIPE);
  GrabbedFrame f;
  EXPECT_EQ(g.grab(f), GrabStatus::kDisconnected);
  EXPECT_NE(g.last_error().find("VIDIOC_DQBUF"), std::string::npos) << g.last_error();
  EXPECT_NE(g.last_error().find(std::strerror(EPIPE)), std::string::npos) << g.last_error();
  const GrabStatus s = grab_until_frame(g, f, 20);
  ASSERT_EQ(s, GrabStatus::kFrame);
  EXPECT_EQ(f.grey.at<std::uint8_t>(2, 2), expected_pixel(1, 2, 2));
  EXPECT_EQ(g.reconnects(), 1);
}

TEST(V4l2Grabber, StreamErrorThatReopeningDoesNotCureIsFatalWithItsCause) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_GREY, kW, kH}});
  auto o = options();
  o.max_faults_without_frame = 3;
  Grabber g(dev, o);
  g.open();
  dev->push_frame(grey_frame(1));
  dev->inject(testing::FakeCall::kDqbuf, EINVAL, -1);
  GrabbedFrame f;
  std::string fatal;
  for (int i = 0; i < 50 && fatal.empty(); ++i) {
    try {
      EXPECT_NE(g.grab(f), GrabStatus::kFrame);
    } catch (const GrabberError& e) {
      fatal = e.what();
    }
  }
  ASSERT_FALSE(fatal.empty()) << "a stream that fails after every reopen must end in a fatal error";
  EXPECT_NE(fatal.find("/dev/fake0"), std::string::npos) << fatal;
  EXPECT_NE(fatal.find("3 stream faults"), std::string::npos) << fatal;
  EXPECT_NE(fatal.find("VIDIOC_DQBUF"), std::string::npos) << fatal;
  EXPECT_NE(fatal.find(std::strerror(EINVAL)), std::string::npos) << fatal;
  EXPECT_EQ(dev->opens(), 3);
  EXPECT_EQ(dev->open_fds(), 0);
  // Later calls repeat the cause, not "grab() before open()".
  try {
    g.grab(f);
    FAIL();
  } catch (const GrabberError& e) {
    EXPECT_EQ(std::string(e.what()), fatal);
  }
}

TEST(V4l2Grabber, HungStreamIsReopened) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_GREY, kW, kH}});
  Grabber g(dev, options());
  g.open();
  dev->stall(std::chrono::steady_clock::now() + std::chrono::hours(1), /*cured_by_reopen=*/true);
  dev->push_frame(grey_frame(6));
  GrabbedFrame f;
  EXPECT_EQ(g.grab(f), GrabStatus::kTimeout);
  EXPECT_EQ(g.stalls(), 1);
  EXPECT_NE(g.last_error().find("no frame in 100 ms"), std::string::npos) << g.last_error();
  const GrabStatus s = grab_until_frame(g, f, 5);
  ASSERT_EQ(s, GrabStatus::kFrame) << "a hung stream must be reopened";
  EXPECT_EQ(f.grey.at<std::uint8_t>(4, 4), expected_pixel(6, 4, 4));
  EXPECT_EQ(dev->opens(), 2);
}

cv::Mat two_tone() {
  cv::Mat img(kH, kW, CV_8UC1);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) img.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(x < 32 ? 40 : 200);
  return img;
}

std::vector<std::uint8_t> jpeg(const cv::Mat& img) {
  std::vector<std::uint8_t> jpg;
  EXPECT_TRUE(cv::imencode(".jpg", img, jpg, {cv::IMWRITE_JPEG_QUALITY, 95}));
  return jpg;
}

FakeFrame bytes_frame(std::vector<std::uint8_t> bytes) {
  FakeFrame fr;
  fr.bytes = std::move(bytes);
  fr.timestamp = monotonic_now();
  return fr;
}

TEST(V4l2Grabber, TruncatedMjpgIsDropped) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_MJPEG, kW, kH}});
  Grabber g(dev, options(PixelFormat::kMjpg));
  g.open();
  const auto whole = jpeg(two_tone());
  cv::Mat dark = two_tone();
  dark.setTo(10);
  const auto good = jpeg(dark);
  // Cut at 2/3, bare and zero-padded to the full size (UVC pads); libjpeg decodes a cut stream
  // with a warning, filling the missing rows.
  for (const bool padded : {false, true}) {
    auto cut = whole;
    cut.resize(cut.size() * 2 / 3);
    if (padded) cut.resize(whole.size(), 0);
    dev->push_frame(bytes_frame(cut));
    dev->push_frame(bytes_frame(good));
    GrabbedFrame f;
    ASSERT_EQ(g.grab(f), GrabStatus::kFrame);
    EXPECT_NEAR(f.grey.at<std::uint8_t>(kH - 1, kW - 1), 10, 6) << "the truncated frame was delivered, padded " << padded;
  }
  EXPECT_EQ(g.dropped_frames(), 2);
  EXPECT_NE(g.last_drop().find("truncated"), std::string::npos) << g.last_drop();
  EXPECT_EQ(dev->requeue_attempts(), dev->dequeues());
}

TEST(V4l2Grabber, ConversionExceptionStillRequeuesTheBuffer) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_MJPEG, kW, kH}});
  Grabber g(dev, options(PixelFormat::kMjpg));
  g.open();
  // A JPEG whose header claims 65000 x 65000: OpenCV's decoder throws cv::Exception on its size.
  auto huge = jpeg(two_tone());
  bool patched = false;
  for (size_t i = 0; i + 8 < huge.size(); ++i)
    if (huge[i] == 0xFF && huge[i + 1] == 0xC0) {  // SOF0: length(2) precision(1) height(2) width(2)
      huge[i + 5] = huge[i + 7] = 0xFD;
      huge[i + 6] = huge[i + 8] = 0xE8;
      patched = true;
      break;
    }
  ASSERT_TRUE(patched);
  dev->push_frame(bytes_frame(huge));
  cv::Mat dark = two_tone();
  dark.setTo(10);
  dev->push_frame(bytes_frame(jpeg(dark)));
  GrabbedFrame f;
  GrabStatus s{};
  ASSERT_NO_THROW(s = g.grab(f));
  ASSERT_EQ(s, GrabStatus::kFrame);
  EXPECT_NEAR(f.grey.at<std::uint8_t>(5, 5), 10, 6);
  EXPECT_EQ(g.dropped_frames(), 1);
  EXPECT_EQ(dev->requeue_attempts(), dev->dequeues()) << "the buffer of the failed conversion left the ring";
  EXPECT_EQ(dev->held(), 0);
}

TEST(V4l2Grabber, AnotherCameraOnReplugIsRefused) {
  auto dev = std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{V4L2_PIX_FMT_GREY, kW, kH}});
  dev->set_identity("Camera A", "usb-0000:00:14.0-1");
  Grabber g(dev, options());
  g.open();
  EXPECT_EQ(g.card(), "Camera A");
  EXPECT_EQ(g.bus_info(), "usb-0000:00:14.0-1");
  dev->unplug();
  GrabbedFrame f;
  EXPECT_EQ(g.grab(f), GrabStatus::kDisconnected);
  dev->set_identity("Camera B", "usb-0000:00:14.0-1");
  dev->replug();
  dev->push_frame(grey_frame(2));
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < std::chrono::milliseconds(300))
    ASSERT_EQ(g.grab(f), GrabStatus::kDisconnected) << "another camera's frames were delivered";
  const std::string& e = g.last_error();
  EXPECT_NE(e.find("'Camera B'"), std::string::npos) << e;
  EXPECT_NE(e.find("expected 'Camera A'"), std::string::npos) << e;
  EXPECT_EQ(dev->open_fds(), 0) << "the other camera must not stay open";

  // The same model on another port is another camera too.
  dev->set_identity("Camera A", "usb-0000:00:14.0-2");
  for (int i = 0; i < 10; ++i) ASSERT_NE(g.grab(f), GrabStatus::kFrame);
  EXPECT_NE(g.last_error().find("usb-0000:00:14.0-2"), std::string::npos) << g.last_error();

  dev->set_identity("Camera A", "usb-0000:00:14.0-1");
  const GrabStatus s = grab_until_frame(g, f, 20);
  ASSERT_EQ(s, GrabStatus::kFrame);
  EXPECT_EQ(f.grey.at<std::uint8_t>(1, 1), expected_pixel(2, 1, 1));
}

}  // namespace
}  // namespace selfview::v4l2

// libFuzzer target for the grabber's frame decode (GREY, YUYV, MJPG) on the
// fake device: byte 0 picks the format, byte 1 whether DQBUF reports more
// bytes than were written, the rest is the frame. A frame that does not
// convert must be dropped (the good frame after it is delivered), never
// throw, crash or leave a buffer out of the ring. The timeout is long: a
// loaded machine must not turn a slow decode into a stall.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "fake_v4l2_device.h"

using namespace selfview::v4l2;
using namespace selfview::v4l2::testing;

namespace {

struct Rig {
  std::shared_ptr<FakeV4l2Device> dev;
  FakeFrame good;  ///< a frame of the format that converts
  std::unique_ptr<Grabber> grabber;
  Rig(PixelFormat pf, std::uint32_t code)
      : dev(std::make_shared<FakeV4l2Device>(std::vector<FakeFormat>{{code, kW, kH}})),
        good(grey_frame(1)),
        grabber(std::make_unique<Grabber>(dev, fake_options(pf, 5000))) {
    if (pf == PixelFormat::kYuyv) good.bytes.resize(2u * kW * kH, 0x80);
    if (pf == PixelFormat::kMjpg) {
      const cv::Mat grey(static_cast<int>(kH), static_cast<int>(kW), CV_8UC1, good.bytes.data());
      std::vector<std::uint8_t> jpeg;
      if (!cv::imencode(".jpg", grey, jpeg)) std::abort();
      good.bytes = jpeg;
    }
    grabber->open();
  }
};

// A fresh grabber per input, so that a finding reproduces from its input alone.
std::unique_ptr<Rig> make_rig(int which) {
  if (which == 1) return std::make_unique<Rig>(PixelFormat::kYuyv, V4L2_PIX_FMT_YUYV);
  if (which == 2) return std::make_unique<Rig>(PixelFormat::kMjpg, V4L2_PIX_FMT_MJPEG);
  return std::make_unique<Rig>(PixelFormat::kGrey, V4L2_PIX_FMT_GREY);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return 0;
  const std::unique_ptr<Rig> rp = make_rig(data[0] % 3);
  Rig& r = *rp;
  FakeFrame f;
  f.bytes.assign(data + 2, data + size);
  f.timestamp = monotonic_now();
  if (data[1] & 1) f.bytesused = static_cast<std::uint32_t>(f.bytes.size()) + 1u + data[1] * 64u;
  r.dev->push_frame(f);
  FakeFrame good = r.good;
  good.timestamp = monotonic_now();
  r.dev->push_frame(good);
  GrabbedFrame out;
  for (int i = 0; i < 2 && r.dev->pending() > 0; ++i) {
    const GrabStatus s = r.grabber->grab(out);
    if (s != GrabStatus::kFrame) {
      std::fprintf(stderr, "grab() returned %d, not a frame; %d dropped, the last: %s\n", static_cast<int>(s),
                   r.grabber->dropped_frames(), r.grabber->last_drop().c_str());
      std::abort();
    }
    if (s == GrabStatus::kFrame && (out.grey.cols != static_cast<int>(kW) || out.grey.rows != static_cast<int>(kH))) std::abort();
  }
  if (r.dev->held() != 0) std::abort();  // every buffer back in the ring
  return 0;
}

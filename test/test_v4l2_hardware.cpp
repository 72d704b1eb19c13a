// A real camera (only with -DSELFVIEW_V4L2_HARDWARE_TEST=ON): grabs frames
// from $SELFVIEW_V4L2_DEVICE (default /dev/video0) in $SELFVIEW_V4L2_FORMAT
// (default GREY) at 640x480 or $SELFVIEW_V4L2_SIZE (WxH).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>

#include "selfview/v4l2/grabber.h"

namespace selfview::v4l2 {
namespace {

TEST(V4l2Hardware, GrabsThirtyFramesInOrder) {
  GrabberOptions o;
  if (const char* d = std::getenv("SELFVIEW_V4L2_DEVICE")) o.device = d;
  o.pixel_format = parse_pixel_format(std::getenv("SELFVIEW_V4L2_FORMAT") ? std::getenv("SELFVIEW_V4L2_FORMAT") : "GREY");
  o.width = 640;
  o.height = 480;
  if (const char* s = std::getenv("SELFVIEW_V4L2_SIZE")) ASSERT_EQ(std::sscanf(s, "%dx%d", &o.width, &o.height), 2);
  Grabber g(make_libv4l2_device(), o);
  g.open();
  double last = 0.0;
  for (int i = 0; i < 30; ++i) {
    GrabbedFrame f;
    ASSERT_EQ(g.grab(f), GrabStatus::kFrame) << i;
    EXPECT_EQ(f.grey.cols, o.width);
    EXPECT_EQ(f.grey.rows, o.height);
    EXPECT_GT(f.stamp_s, last);
    last = f.stamp_s;
  }
}

}  // namespace
}  // namespace selfview::v4l2

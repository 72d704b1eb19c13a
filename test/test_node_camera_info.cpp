// The node's camera_info (include/selfview/node/camera_info.h): what it publishes for camera.yaml,
// and the comparison of a camera's camera_info with it, in pixels over the image.
#include <gtest/gtest.h>

#include <cstdio>

#include <Eigen/Dense>

#include "selfview/node/camera_info.h"

namespace selfview::node {
namespace {

CameraModel paper_camera() { return CameraModel::paper(768, 576, 1400.0, 1.9e-7); }

// Published: K as the model's, and the plumb_bob fitted to kdu over the image, which the comparison
// (an independent 17 x 13 grid) finds within the fit's 0.05 px limit.
TEST(NodeCameraInfo, PublishedModelIsKAndTheFittedPlumbBob) {
  const CameraModel cam = paper_camera();
  const calib::CameraInfo c = camera_info_of(cam);
  EXPECT_EQ(c.width, 768);
  EXPECT_EQ(c.height, 576);
  EXPECT_EQ(c.K(0, 0), cam.fx);
  EXPECT_EQ(c.K(0, 2), cam.cx);
  EXPECT_EQ(c.K(1, 1), cam.fy);
  EXPECT_EQ(c.K(1, 2), cam.cy);
  EXPECT_EQ(c.K(2, 2), 1.0);
  EXPECT_EQ(c.P(0, 0), cam.fx);
  EXPECT_EQ(c.P(0, 3), 0.0);
  EXPECT_EQ(c.distortion_model, "plumb_bob");
  ASSERT_EQ(c.D.size(), 5u);
  const CameraInfoComparison same = compare_camera_info(c, cam);
  std::printf("[camera_info] published plumb_bob k1 %.6g k2 %.6g k3 %.6g: %.4f px worst\n", c.D(0), c.D(1), c.D(4),
              same.max_px);
  EXPECT_TRUE(same.compared);
  EXPECT_LT(same.max_px, 0.05);

  calib::CameraInfo ost = c;
  ost.D = Eigen::VectorXd::Zero(5);
  ost.D(0) = cam.kdu;  // kappa read as k1: the opposite direction
  const CameraInfoComparison wrong = compare_camera_info(ost, cam);
  std::printf("[camera_info] kdu as k1: %.3f px worst\n", wrong.max_px);
  EXPECT_GT(wrong.max_px, 1.0);
  ost.D = Eigen::VectorXd::Zero(5);  // undistorted
  EXPECT_GT(compare_camera_info(ost, cam).max_px, 0.5);
}

// A lens that no plumb_bob fits within 0.05 px goes out as selfview's own model, under its own name.
TEST(NodeCameraInfo, UnfittableLensGoesOutAsKdu) {
  const CameraModel cam = CameraModel::paper(768, 576, 300.0, 4e-6);  // wide and strongly distorted
  const calib::CameraInfo c = camera_info_of(cam);
  ASSERT_EQ(c.distortion_model, "selfview_kdu");
  ASSERT_EQ(c.D.size(), 1u);
  EXPECT_EQ(c.D(0), cam.kdu);
  const CameraInfoComparison same = compare_camera_info(c, cam);
  EXPECT_TRUE(same.compared);
  EXPECT_LT(same.max_px, 1e-9);
}

TEST(NodeCameraInfo, KDifferencesAndUnknownModels) {
  const CameraModel cam = paper_camera();
  calib::CameraInfo c = camera_info_of(cam);
  c.K(0, 2) += 1.0;  // cx one pixel off
  const CameraInfoComparison shifted = compare_camera_info(c, cam);
  EXPECT_NEAR(shifted.max_px, 1.0, 0.05);  // the shift, plus the plumb_bob fit's residual (<= 0.05 px)
  EXPECT_NE(shifted.message.find("cx"), std::string::npos);
  c = camera_info_of(cam);
  c.distortion_model = "equidistant";
  c.D = Eigen::Vector4d(0.1, 0.0, 0.0, 0.0);
  EXPECT_FALSE(compare_camera_info(c, cam).compared);
  c.K.setZero();  // an uncalibrated camera's camera_info
  const CameraInfoComparison none = compare_camera_info(c, cam);
  EXPECT_FALSE(none.compared);
  EXPECT_NE(none.message.find("K = 0"), std::string::npos);
}

TEST(NodeCameraInfo, SizeRefusalNamesBothSizes) {
  const CameraModel cam = paper_camera();
  calib::CameraInfo c = camera_info_of(cam);
  EXPECT_EQ(camera_info_size_refusal(c, cam), "");
  c.width = c.height = 0;  // not given
  EXPECT_EQ(camera_info_size_refusal(c, cam), "");
  c.width = 640;
  c.height = 480;
  const std::string why = camera_info_size_refusal(c, cam);
  EXPECT_NE(why.find("640x480"), std::string::npos);
  EXPECT_NE(why.find("768x576"), std::string::npos);
}

// camera_info_url: a ROS calibration becomes the node's model by the kappa fit. The published
// camera_info of a model comes back to that model (the two fits' residuals, each <= 0.05 px), and a
// file that is no calibration, or a lens the kappa model cannot hold, is refused naming where it came from.
TEST(NodeCameraInfo, CameraInfoUrlsCalibrationIsFittedOrRefused) {
  const std::string url = "file:///robot/ost.yaml";
  for (const CameraModel& cam : {paper_camera(), CameraModel::paper(640, 480, 600.0, 2.5e-7),
                               CameraModel::paper(1280, 720, 900.0, 8e-8)}) {
    const calib::CameraInfo info = camera_info_of(cam);
    ASSERT_EQ(info.distortion_model, "plumb_bob");
    const CameraFile f = camera_file_from_camera_info(info, url);
    EXPECT_EQ(f.camera.width, cam.width);
    EXPECT_EQ(f.camera.height, cam.height);
    const CameraInfoComparison back = compare_camera_info(camera_info_of(f.camera), cam);
    std::printf("[camera_info] %dx%d f %.0f through camera_info_url and back: %.4f px worst; %s\n", cam.width,
                cam.height, cam.fx, back.max_px, f.source.c_str());
    EXPECT_LT(back.max_px, 0.1);
    EXPECT_NEAR(f.camera.fx, cam.fx, 0.01 * cam.fx);
    EXPECT_EQ(f.source.rfind(url, 0), 0u);
  }
  // Refused, the message naming the URL and `why`.
  const auto refused = [&](const calib::CameraInfo& info, const std::string& why) {
    try {
      camera_file_from_camera_info(info, url);
      ADD_FAILURE() << "accepted; expected a refusal naming '" << why << "'";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(url), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
    }
  };
  calib::CameraInfo none = camera_info_of(paper_camera());
  none.K.setZero();  // what a driver publishes before any calibration
  refused(none, "focal");
  calib::CameraInfo tangential = camera_info_of(paper_camera());
  tangential.D(2) = 2e-3;  // p1: beyond a single radial term
  refused(tangential, "0.05");
}

}  // namespace
}  // namespace selfview::node

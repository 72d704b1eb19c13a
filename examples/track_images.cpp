// The on-line calibrator in a program of your own: load the three
// calibration files (camera.yaml, gripper.yaml, hand_eye.yaml), run the
// calibrator over images in time order and print the corrected
// gripper-to-camera transform.
//
//   track_images CAMERA.yaml GRIPPER.yaml HAND_EYE.yaml IMAGE... [--fps 25]
//
// Per frame one line: the image, the calibrator's mode, whether the frame was
// measured and the translation of cam_from_gripper (metres); then the last
// estimate as a 4x4 matrix.
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "selfview/calib/files.h"
#include "selfview/online/calibrator.h"

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  double fps = 25.0;
  for (size_t i = 0; i + 1 < args.size(); ++i)
    if (args[i] == "--fps") {
      fps = std::atof(args[i + 1].c_str());
      args.erase(args.begin() + long(i), args.begin() + long(i) + 2);
      break;
    }
  if (args.size() < 4 || !(fps > 0.0)) {
    std::fprintf(stderr, "usage: track_images CAMERA.yaml GRIPPER.yaml HAND_EYE.yaml IMAGE... [--fps 25]\n");
    return 2;
  }
  try {
    const selfview::CameraFile camera = selfview::load_camera_file(args[0]);
    const selfview::GripperFile gripper = selfview::load_gripper_file(args[1]);
    const selfview::HandEyeFile hand_eye = selfview::load_hand_eye_file(args[2]);
    // The hand-eye file may carry the camera and gripper points it was calibrated with.
    const selfview::CameraModel cam = hand_eye.camera.value_or(camera.camera);
    const std::vector<selfview::GripperPoint> points = hand_eye.gripper_points.empty()
                                                           ? selfview::nominal_gripper_points(gripper)
                                                           : hand_eye.gripper_points;
    selfview::online::OnlineCalibrator calibrator(cam, points, gripper.fingers, hand_eye.cam_from_gripper);
    for (size_t i = 3; i < args.size(); ++i) {
      const cv::Mat grey = cv::imread(args[i], cv::IMREAD_GRAYSCALE);
      if (grey.empty()) {
        std::fprintf(stderr, "%s: cannot read the image\n", args[i].c_str());
        return 1;
      }
      const selfview::online::OnlineResult r = calibrator.process(grey, double(i - 3) / fps);
      const Eigen::Vector3d t = r.cam_from_gripper.translation();
      std::printf("%s %s measured=%d t_m=%.9f %.9f %.9f%s%s\n", args[i].c_str(), selfview::online::to_string(r.mode),
                  int(r.measured), t.x(), t.y(), t.z(), r.reason.empty() ? "" : " # ", r.reason.c_str());
    }
    const Eigen::Matrix4d T = calibrator.estimate().matrix();
    std::printf("cam_from_gripper:\n");
    for (int row = 0; row < 4; ++row)
      std::printf("  %12.9f %12.9f %12.9f %12.9f\n", T(row, 0), T(row, 1), T(row, 2), T(row, 3));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "track_images: %s\n", e.what());
    return 1;
  }
  return 0;
}

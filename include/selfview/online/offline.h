// The off-line step the on-line evaluation starts from. calibrate_pcc_image
// composes it from the core pieces (paper section 3): in ONE image of the fingertips pressed flat
// on the disc plate, detect the plate (detect/plate.h), take its pose by
// exterior orientation of the discs (pose.h, iterated), extract the
// fingertip corners near a nominal prediction (detect/corners.h) and solve
// the Plane Coincidence Constraint (pcc.h, eqs 5-10) for cam_from_gripper.
// The camera model is taken as calibrated (camera calibration:
// calib/camera_calib.h).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "selfview/calib/hand_eye.h"
#include "selfview/camera.h"
#include "selfview/detect/corners.h"
#include "selfview/scenario.h"

namespace selfview::online {

struct PccImageCalibration {
  bool ok = false;
  std::string reason;  ///< why not ok
  Eigen::Isometry3d cam_from_plate = Eigen::Isometry3d::Identity();  ///< z away from the camera
  Eigen::Isometry3d cam_from_gripper = Eigen::Isometry3d::Identity();
  int discs = 0;           ///< plate points used for the plate pose
  double plate_rms_px = 0.0;
  int corners = 0;         ///< fingertip corners used by the PCC
  double pcc_residual_m = 0.0;
};

/// Off-line PCC calibration from one image; `nominal_cam_from_gripper` only
/// predicts where to look for the corners (the designed mount);
/// `corner_options` are the extractor's (the camera's gamma among them).
PccImageCalibration calibrate_pcc_image(const CameraModel& cam, const Plate& plate,
                                        const std::vector<GripperPoint>& points, const Fingers& fingers,
                                        const cv::Mat& pcc_image, const Eigen::Isometry3d& nominal_cam_from_gripper,
                                        const detect::CornerOptions& corner_options = {});

/// The same through the off-line calibration (calib/hand_eye.h,
/// calibrate_hand_eye: plate pose and PCC in one joint Ceres problem); its
/// joint estimate. What `selfview evaluate --mode images` uses.
PccImageCalibration calibrate_hand_eye_image(const CameraModel& cam, const Plate& plate,
                                             const std::vector<GripperPoint>& points, const Fingers& fingers,
                                             const cv::Mat& pcc_image,
                                             const Eigen::Isometry3d& nominal_cam_from_gripper,
                                             const calib::HandEyeOptions& options = {});

}  // namespace selfview::online

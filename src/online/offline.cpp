#include "selfview/online/offline.h"

#include "selfview/calib/files.h"
#include "selfview/calib/hand_eye.h"
#include "selfview/detect/corners.h"
#include "selfview/detect/plate.h"
#include "selfview/online/pose.h"
#include "selfview/pcc.h"

namespace selfview::online {

namespace {

detect::PlatePattern pattern_of(const Plate& plate) {
  detect::PlatePattern pattern;
  pattern.kind = detect::PlatePattern::Kind::kCircles;
  pattern.cols = plate.cols;
  pattern.rows = plate.rows;
  pattern.pitch_m = plate.pitch_m;
  pattern.disc_diameter_m = plate.disc_diameter_m;
  return pattern;
}

}  // namespace

PccImageCalibration calibrate_pcc_image(const CameraModel& cam, const Plate& plate,
                                        const std::vector<GripperPoint>& points, const Fingers& fingers,
                                        const cv::Mat& image, const Eigen::Isometry3d& nominal,
                                        const detect::CornerOptions& corner_options) {
  PccImageCalibration out;
  const detect::PlateDetection det = detect::detect_plate(image, pattern_of(plate), {}, &cam);
  if (!det.ok()) {
    out.reason = "plate: " + *det.rejected;
    return out;
  }
  std::vector<Eigen::Vector3d> model;
  std::vector<Eigen::Vector2d> px;
  for (const auto& p : det.points) {
    model.emplace_back(p.index.x() * plate.pitch_m, p.index.y() * plate.pitch_m, 0.0);
    px.push_back(p.px);
  }
  const PoseResult plate_pose = solve_pose(cam, model, px, RecalibrationMethod::kIterated);
  if (!plate_pose.ok) {
    out.reason = "plate pose: " + plate_pose.reason;
    return out;
  }
  out.discs = int(model.size());
  out.plate_rms_px = plate_pose.rms_px;
  out.cam_from_plate = plate_facing_away(plate_pose.cam_from_model);

  const auto models = detect::corner_models(points, fingers, nominal);
  // The fingertips stand on the plate (detect::ContactPlate): the lattice frame of the pose solve.
  const detect::ContactPlate contact{plate_pose.cam_from_model, plate.cols, plate.rows, plate.pitch_m,
                                     0.5 * plate.disc_diameter_m};
  const auto obs = detect::extract_corners(image, cam, models, nominal, corner_options, &contact);
  std::vector<Eigen::Vector3d> g;
  std::vector<Eigen::Vector2d> cpx;
  for (size_t i = 0; i < obs.size(); ++i)
    if (obs[i].visible) {
      g.push_back(points[i].in_gripper);
      cpx.push_back(obs[i].px);
    }
  if (g.size() < 2) {
    out.reason = "PCC: " + std::to_string(g.size()) + " fingertip corners found (need 2)";
    return out;
  }
  const PccResult pcc = solve_pcc(cam, out.cam_from_plate, g, cpx);
  if (!pcc.ok()) {
    out.reason = std::string("PCC: ") + to_string(pcc.status);
    return out;
  }
  out.corners = int(g.size());
  out.pcc_residual_m = pcc.residual_rms_m;
  out.cam_from_gripper = pcc.cam_from_gripper;
  out.ok = true;
  return out;
}

PccImageCalibration calibrate_hand_eye_image(const CameraModel& cam, const Plate& plate,
                                             const std::vector<GripperPoint>& points, const Fingers& fingers,
                                             const cv::Mat& image, const Eigen::Isometry3d& nominal,
                                             const calib::HandEyeOptions& options) {
  PccImageCalibration out;
  GripperFile gf;
  gf.points = points;
  gf.fingers = fingers;
  gf.nominal_cam_from_gripper = nominal;
  try {
    const calib::HandEyeResult r = calib::calibrate_hand_eye(image, cam, pattern_of(plate), gf, options);
    out.cam_from_plate = r.joint.cam_from_plate;
    out.cam_from_gripper = r.joint.cam_from_gripper;
    out.discs = int(r.plate.points.size());
    out.plate_rms_px = r.joint.disc_rms_px;
    out.corners = int(r.corner_names.size());
    out.ok = true;
  } catch (const calib::HandEyeError& e) {
    out.reason = e.what();
  }
  return out;
}

}  // namespace selfview::online

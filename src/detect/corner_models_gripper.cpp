// corner_models() from the gripper model alone, for callers without a
// Scenario (the on-line calibrator, the node). Kept apart from corners.cpp so
// the extractor's own file stays untouched by the on-line work.
#include "selfview/detect/corners.h"

namespace selfview::detect {

std::vector<CornerModel> corner_models(const std::vector<GripperPoint>& gripper_points, const Fingers& fingers,
                                       const Eigen::Isometry3d& cam_from_gripper) {
  Scenario s;
  s.gripper_points = gripper_points;
  s.fingers = fingers;
  return corner_models(s, cam_from_gripper);
}

}  // namespace selfview::detect

// Acquisition: the fingertip corners without a prediction, from corner
// candidates all over the image and the combination one pose explains
// (corners.h acquire_corners).
#include "corners_internal.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include <opencv2/imgproc.hpp>

#include "selfview/differential.h"
#include "selfview/pcc.h"

namespace selfview::detect {

using corner_detail::Attempt;
using corner_detail::attempt;
using corner_detail::check_inputs;
using corner_detail::predict;

std::vector<CornerObservation> acquire_corners(const cv::Mat& gray, const CameraModel& cam,
                                               const std::vector<CornerModel>& models,
                                               const Eigen::Isometry3d& nominal, const CornerOptions& options,
                                               const ContactPlate* plate) {
  check_inputs(gray, options);
  // Corner candidates all over the image; a low quality level, since the
  // crisp corners of an object can dwarf the fingertips' response.
  std::vector<cv::Point2f> raw;
  cv::goodFeaturesToTrack(gray, raw, 600, 0.002, 4.0, cv::noArray(), 5);
  // Each model corner: its best few candidates whose edges fit in the nominal directions.
  struct Pick {
    Eigen::Vector2d px;
    double score;
  };
  std::vector<std::vector<Pick>> picks(models.size());
  for (size_t mi = 0; mi < models.size(); ++mi) {
    Eigen::Vector2d c, rounding, dir[2];
    double len[2];
    std::optional<Eigen::Vector2d> side;
    if (!predict(cam, models[mi], nominal, &c, &rounding, dir, len, &side)) continue;
    for (const cv::Point2f& p : raw) {
      const Attempt a = attempt(gray, cam, Eigen::Vector2d(p.x, p.y), dir, len, side, 3.0, options, plate);
      if (a.ok)  // the sharp corner, by the rounding's offset in the nominal view
        picks[mi].push_back({a.px - rounding, (a.q.residual_px[0] + a.q.residual_px[1]) /
                                       std::sqrt(double(a.q.inliers[0] + a.q.inliers[1]))});
    }
    std::sort(picks[mi].begin(), picks[mi].end(), [](const Pick& x, const Pick& y) { return x.score < y.score; });
    // Candidates a few pixels apart that converged on the same corner count once.
    std::vector<Pick> distinct;
    for (const Pick& pk : picks[mi]) {
      bool dup = false;
      for (const Pick& q : distinct) dup |= (q.px - pk.px).norm() < 1.0;
      if (!dup && distinct.size() < 3) distinct.push_back(pk);
    }
    picks[mi] = distinct;
  }
  // The combination (one pick or none per corner) that one camera pose
  // explains best, within 1 px: at least 4 corners for the pose's six degrees
  // of freedom; on a plate (a PCC view) 3 for its three (eqs 8-10).
  std::vector<size_t> have;
  for (size_t mi = 0; mi < models.size(); ++mi)
    if (!picks[mi].empty()) have.push_back(mi);
  std::optional<Eigen::Isometry3d> pose;
  double best_rms = 1.0;
  size_t best_n = 0;
  const size_t min_n = plate ? 3 : 4;
  const Eigen::Isometry3d cam_from_plate = plate ? plate_facing_away(plate->cam_from_plate) : nominal;
  if (have.size() >= min_n) {
    std::vector<size_t> choice(have.size(), 0);  // 0 = unused, k = pick k-1
    for (;;) {
      std::vector<Eigen::Vector3d> ref;
      std::vector<Eigen::Vector2d> obs;
      for (size_t i = 0; i < have.size(); ++i) {
        if (choice[i] == 0) continue;
        ref.push_back(plate ? models[have[i]].in_gripper : nominal * models[have[i]].in_gripper);
        obs.push_back(picks[have[i]][choice[i] - 1].px);
      }
      if (ref.size() >= min_n && ref.size() >= best_n) {
        // cam_from_ref: the nominal pose corrected (eq 17 start), or the PCC's cam_from_gripper.
        std::optional<Eigen::Isometry3d> cam_from_ref;
        double fit_rms = 0.0;  // the solver's own rms where it has one (refine_motion)
        if (plate) {
          const PccResult r = solve_pcc(cam, cam_from_plate, ref, obs);
          if (r.ok()) cam_from_ref = r.cam_from_gripper;
        } else {
          const MotionEstimate e = refine_motion(cam, ref, obs);
          if (e.ok()) cam_from_ref = e.cam_new_from_cam, fit_rms = e.residual_rms_px;
        }
        if (cam_from_ref) {
          double worst = 0.0, ss = 0.0;
          for (size_t i = 0; i < ref.size(); ++i) {
            const auto px = project(cam, *cam_from_ref * ref[i]);
            const double err = px ? (*px - obs[i]).norm() : 1e9;
            worst = std::max(worst, err);
            ss += err * err;
          }
          const double rms = plate ? std::sqrt(ss / double(ref.size())) : fit_rms;
          if (worst <= 1.0 && (ref.size() > best_n || rms < best_rms)) {
            best_n = ref.size();
            best_rms = rms;
            pose = plate ? *cam_from_ref : *cam_from_ref * nominal;
          }
        }
      }
      size_t i = 0;  // next combination
      while (i < have.size() && ++choice[i] > picks[have[i]].size()) choice[i++] = 0;
      if (i == have.size()) break;
    }
  }
  if (!pose) {
    std::vector<CornerObservation> none;
    for (const CornerModel& m : models) {
      CornerObservation o;
      o.name = m.name;
      o.reason = "acquisition: no consistent set of at least " + std::to_string(min_n) + " fingertip corners";
      none.push_back(o);
    }
    return none;
  }
  // With the pose found, extract every corner as in tracking.
  return extract_corners(gray, cam, models, *pose, options, plate);
}

}  // namespace selfview::detect

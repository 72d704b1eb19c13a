// On-line calibration from images (paper sections 4 and 5), ROS-free: the
// component a node drives once per camera frame.
//
// The calibrator holds the off-line cam_from_gripper as its *reference* and
// a current estimate with its covariance. Per frame it
//   1. predicts the fingertip corners from the current estimate and extracts
//      them (detect/corners.h), or takes corner observations from the caller;
//   2. gates outliers: corners far from their prediction, or inconsistent
//      with the fingertip rectangle / the other corners (one pose must
//      explain them all);
//   3. measures the camera motion relative to its *base* (the reference, or
//      the pose of the last recalibration; eq 15 precalculates the base's
//      C_p_i) and
//        - updates (eq 17, then the paper's first-order eq 13, the exact
//          SE(3) update, or Gauss-Newton iteration; iterated by default)
//          while the motion relative to the base stays inside the update
//          limits (delta, d of eq 14);
//        - recalibrates by exterior orientation (ViSP vpPose, >= 4 coplanar
//          corners) when it exceeds the recalibration limits; the result
//          becomes the new base, so one sudden drift gives one recalibration
//          and then updates. Between the update and the recalibration limit
//          (hysteresis) the last mode is kept, so a drift near a limit does
//          not flap;
//        - holds the last estimate with fewer than 3 usable corners or a
//          degenerate set (mode kHold, measured = false), and reports it
//          stale after stale_after_s; after lost_after_s without a
//          measurement the mode is kLost. It never outputs a transform it
//          did not measure as measured;
//   4. optionally smooths the measured motion over frames (a recursive
//      information filter with a time constant, reset by a jump detector),
//      so that a static drift is estimated below the single-frame bound.
// The jaw opening moves the inner corners (x = +-opening/2): it is taken per
// frame from the caller or estimated jointly as a seventh unknown.
//
// Thread-safety: one calibrator per camera, called from one thread.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "selfview/camera.h"
#include "selfview/detect/corners.h"
#include "selfview/online/pose.h"
#include "selfview/scenario.h"

namespace selfview::online {

enum class UpdateMethod {
  kFirstOrder,  ///< the paper: eq 17 least squares, eq 13 first-order update (rotation not orthonormal)
  kExact,       ///< eq 17 least squares, exact SE(3) update (update_exact in differential.h)
  kIterated,    ///< Gauss-Newton on SE(3) from the eq-17 start: maximum likelihood, reaches the CRLB
};

// RecalibrationMethod (visp | ippe | sqpnp | iterated): see pose.h.

const char* to_string(UpdateMethod m);
/// "first_order" | "exact" | "iterated"; throws std::invalid_argument naming the value.
UpdateMethod parse_update_method(const std::string& s);

struct OnlineOptions {
  // --- update vs recalibration (eq 14, motion relative to the base) -------
  /// Update while delta <= update_limit_deg and d <= update_limit_mm.
  /// d is eq 14's: the translation of the camera motion (its optical
  /// centre's displacement), not the TCP's. Defaults: config/online.yaml as
  /// `selfview sweep config/scenarios/paper.yaml` derived it on that
  /// scenario (rounded): the paper's first-order update stops paying beyond
  /// about 2 mm at the TCP. Another camera or mount: derive its own with
  /// `selfview sweep SCENARIO --config-out FILE` and set the four limits in
  /// the on-line options file (keys update_limit_deg, update_limit_mm,
  /// recalibrate_limit_deg, recalibrate_limit_mm; config/README.md).
  double update_limit_deg = 0.83;
  double update_limit_mm = 0.39;
  /// Recalibrate when delta > recalibrate_limit_deg or d > recalibrate_limit_mm.
  /// Between the two limits the previous mode is kept (hysteresis). Must be
  /// >= the update limits.
  double recalibrate_limit_deg = 1.01;
  double recalibrate_limit_mm = 0.47;
  UpdateMethod update_method = UpdateMethod::kIterated;
  RecalibrationMethod recalibration_method = RecalibrationMethod::kVisp;
  /// Recalibration needs at least this many coplanar corners (>= 4).
  int min_recalibration_corners = 4;

  // --- gates ---------------------------------------------------------------
  /// A corner farther than this from its prediction is rejected (pixels):
  /// only gross outliers, since a sudden drift legitimately moves every
  /// corner (the extractor's own search ends at 64 px).
  double max_prediction_offset_px = 100.0;
  /// With 5 or more corners: each is compared with the pose the others give
  /// (leave one out); the worst is rejected while its error exceeds this
  /// (pixels), and the solve is repeated.
  double max_reprojection_px = 0.6;
  /// A frame whose final reprojection rms still exceeds this is held
  /// (pixels): the corners do not fit the rigid fingertip model.
  double max_residual_px = 0.5;
  /// Fewer usable corners than this: hold (>= 3; 3 points give 6 equations).
  int min_corners = 3;

  // --- filter over frames -------------------------------------------------
  bool filter = false;
  /// Fading-memory time constant: information older than this weighs 1/e.
  double filter_time_constant_s = 2.0;
  /// Reset the filter when the new measurement differs from the filtered
  /// motion by more than this Mahalanobis distance (6 dof; 22.5 = p 0.001).
  double jump_threshold = 22.5;

  // --- health -------------------------------------------------------------
  /// Without a measurement for this long the held estimate is stale.
  double stale_after_s = 0.5;
  /// Without a measurement for this long the mode is kLost.
  double lost_after_s = 5.0;

  // --- noise and model ----------------------------------------------------
  /// Corner noise standard deviation (pixels) for the covariance and the
  /// filter. <= 0: estimate from the residual where it has redundancy.
  double sigma_px = 0.05;
  /// With sigma_px > 0: a corner whose own predicted std
  /// (detect::CornerQuality::std_px) exceeds this many sigma_px is not used
  /// (the extractor is run with max_std_px at most that): the prediction of
  /// so noisy a corner is the least to be trusted, and without
  /// weigh_corners_by_covariance it would count as if it were as good as the
  /// others; 3 x 0.05 px = 0.15 px. The extractor's own limit
  /// (corners.max_std_px) stands where it is lower, and alone when sigma_px <= 0.
  double max_corner_std_sigmas = 3.0;
  /// With the iterated update: weigh each corner by the inverse of its own
  /// predicted covariance (detect::CornerQuality::covariance_px2), scaled so
  /// that the used corners' mean variance stands for sigma_px², in the update
  /// and in a recalibration's refinement by the side lines. A corner is known
  /// best across the edges that make it, and a back corner can be twice as
  /// noisy as a front one. False, or a corner without a covariance: every
  /// corner weighs the same in both axes. The first-order and exact updates
  /// stay the paper's, unweighted.
  bool weigh_corners_by_covariance = true;
  /// Estimate the jaw opening as a seventh unknown (when the caller gives
  /// none). Needs >= 4 corners.
  bool estimate_jaw_opening = false;

  /// Beyond the paper: use the vertical finger edges the extractor
  /// measures (detect::SideLine; corners.side_edges) in the motion solve
  /// (differential.h refine_motion_with_lines) after the corner gates: the
  /// coplanar corners leave the camera's turn about the fingertips weakly
  /// observed, the edges leaving the contact plane pin it. Used with the
  /// iterated update and to refine a recalibration (at the jaw opening the
  /// corner solve found); the first-order / exact updates stay the paper's.
  bool use_side_lines = true;
  /// Added in quadrature to a side line's offset std (px): the fit's scatter
  /// omits any bias of the edge. 0.01 trusted the lines too much on the
  /// paper's rendered images (the TCP depth error grew in `evaluate --mode
  /// images`, table 2's 4P-I beyond 1.3x its corner CRLB); 0.03 and 0.06
  /// both keep every table target and the bound, and 0.03 keeps the static
  /// rotation bias at 0.005 deg (0.0039 with 0.01, 0.016 without lines).
  double side_line_floor_px = 0.03;
  /// A side line whose end is farther than this from the joint pose (px)
  /// is dropped (and the solve repeated).
  double max_side_line_residual_px = 0.3;

  /// The corner extractor's settings.
  detect::CornerOptions corners;
  /// When the search around the prediction finds fewer corners than a
  /// recalibration needs, search the whole image (detect::acquire_corners,
  /// tens of milliseconds) before holding.
  bool acquire_when_lost = true;

  /// Throws std::invalid_argument naming the offending option.
  void validate() const;
};

enum class OnlineMode {
  kUpdate,       ///< measured by the differential update (eq 17 and its exact / iterated forms)
  kRecalibrate,  ///< measured by exterior orientation; the base moved
  kHold,         ///< not measured this frame: the last estimate is kept (see stale)
  kLost,         ///< not measured for longer than lost_after_s
};
const char* to_string(OnlineMode m);

struct OnlineResult {
  OnlineMode mode = OnlineMode::kHold;
  /// Measured from this frame's corners: safe to publish. False for kHold / kLost.
  bool measured = false;
  /// No measurement for longer than stale_after_s (the estimate is old).
  bool stale = false;
  /// The current estimate (measured this frame, or held).
  Eigen::Isometry3d cam_from_gripper = Eigen::Isometry3d::Identity();
  /// Covariance of the estimate as a left perturbation in the camera frame:
  /// cam_from_gripper_true = Exp([w; v]) * cam_from_gripper with the order
  /// [w_x w_y w_z v_x v_y v_z] (rad, m), i.e. the motion xi of eq 12.
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  /// Covariance of the TCP (gripper origin) in the camera frame, m^2.
  Eigen::Matrix3d tcp_covariance = Eigen::Matrix3d::Zero();
  /// Eq 14 of the estimate relative to the reference (off-line) pose.
  double delta_deg = 0.0;
  double d_mm = 0.0;
  /// Eq 14 of this frame's measured motion relative to the base (what the
  /// update / recalibration limits are compared with).
  double step_delta_deg = 0.0;
  double step_d_mm = 0.0;
  /// rms reprojection error of the used corners (distorted pixels).
  double residual_px = 0.0;
  int corners_used = 0;
  /// Side lines (vertical finger edges) in the measurement (use_side_lines).
  int side_lines_used = 0;
  /// The jaw opening used (given, estimated or the model's), metres.
  double jaw_opening_m = 0.0;
  /// Every modelled corner with its extraction / gating outcome (visible =
  /// used). Names as in the gripper model.
  std::vector<detect::CornerObservation> corners;
  bool filtered = false;  ///< the filter contributed (false on a reset / off)
  double stamp_s = 0.0;
  double time_ms = 0.0;   ///< wall time spent in process*()
  std::string reason;     ///< why held / lost / recalibrated, human readable
};

class OnlineCalibrator {
 public:
  /// `gripper_points` are fingertip corners of `fingers` (inner corners at
  /// x = +-opening/2, see Fingers); the reference is the off-line
  /// cam_from_gripper. Throws std::invalid_argument for an invalid camera,
  /// options, or a point that is not a fingertip corner.
  OnlineCalibrator(const CameraModel& cam, std::vector<GripperPoint> gripper_points, Fingers fingers,
                   const Eigen::Isometry3d& reference_cam_from_gripper, OnlineOptions opt = {});
  ~OnlineCalibrator();
  OnlineCalibrator(OnlineCalibrator&&) noexcept;
  OnlineCalibrator& operator=(OnlineCalibrator&&) noexcept;

  /// One camera frame (8-bit grey). `jaw_opening_m`: the gripper's current
  /// opening (metres), when known; else the estimate or the model's.
  /// Throws std::invalid_argument on an empty or non-8-bit image.
  OnlineResult process(const cv::Mat& grey, double stamp_s, std::optional<double> jaw_opening_m = {});
  /// The same from corner observations (distorted pixels), matched to the
  /// gripper points by name; corners not listed or not visible are missing.
  OnlineResult process_observations(const std::vector<detect::CornerObservation>& corners, double stamp_s,
                                    std::optional<double> jaw_opening_m = {});

  /// Back to the reference: estimate = base = reference, filter cleared.
  void reset();
  /// A new reference (e.g. after a new off-line calibration); also resets.
  void set_reference(const Eigen::Isometry3d& reference_cam_from_gripper);
  /// New options (dynamic_reconfigure); keeps the estimate, clears the filter
  /// if its settings changed. Throws std::invalid_argument like the constructor.
  void set_options(const OnlineOptions& opt);

  const OnlineOptions& options() const;
  const Eigen::Isometry3d& reference() const;
  const Eigen::Isometry3d& estimate() const;
  /// The last frame's result (default-constructed before the first frame).
  const OnlineResult& last_result() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The calibrator's corner search: extract_corners around the prediction,
/// then acquire_corners in the whole image when that finds fewer corners
/// than a recalibration needs and opt.acquire_when_lost is set; both with
/// max_std_px at most opt.max_corner_std_sigmas x opt.sigma_px.
std::vector<detect::CornerObservation> extract_or_acquire(const cv::Mat& grey, const CameraModel& cam,
                                                          const std::vector<detect::CornerModel>& models,
                                                          const Eigen::Isometry3d& predicted,
                                                          const OnlineOptions& opt);

}  // namespace selfview::online

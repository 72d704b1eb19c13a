// Camera calibration from views of a planar plate (paper section 3).
//
// The model is camera.h's: fx, fy, principal point, one radial kdu in the
// paper's direction (undistorted = distorted (1 + kdu r_d^2)). The paper
// calibrates f and kappa with the principal point at the image centre and a
// known aspect ratio from a single coplanar view (Tsai); with several views
// the principal point and fy/fx may be left free (each can be fixed).
//
// Method: a closed-form start (per-view plate homographies give 1/f^2 by
// least squares over the two orthogonality constraints of each, with the
// principal point at its start value and the aspect ratio known; poses by
// planar PnP), then Ceres on the reprojection error in the observed,
// distorted pixels (optional Huber loss) with analytic Jacobians. Standard
// deviations from ceres::Covariance scaled by the residual variance
// s^2 = sum |r|^2 / (2N - parameters).
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "selfview/camera.h"
#include "selfview/detect/plate.h"
#include "selfview/lie.h"

namespace selfview::calib {

/// One view: plate points (plate frame, metres; z = 0 for a plate) and
/// their observed distorted pixels.
struct PlateView {
  std::string name;
  std::vector<Eigen::Vector3d> plate_points;
  std::vector<Eigen::Vector2d> pixels;
};

/// A plate detection as a view: each point at (col, row) x pitch on the plate's z = 0.
PlateView plate_view(const detect::PlateDetection& d, const detect::PlatePattern& pattern, std::string name);

/// The camera's intrinsics as the vector (fx, fy, cx, cy, kdu) the solvers
/// work on, and back (with the image size).
Eigen::Matrix<double, 5, 1> camera_params(const CameraModel& c);
CameraModel camera_from_params(const Eigen::Matrix<double, 5, 1>& q, int width, int height);

struct CameraCalibOptions {
  bool fix_principal_point = false;  ///< hold cx, cy at the start (image centre unless `start` gives one)
  bool fix_aspect = false;           ///< hold fy / fx at the start's ratio (1 unless `start` gives one)
  bool fix_kdu = false;              ///< hold kdu at the start (0 unless `start` gives one)
  bool fix_focal = false;            ///< hold fx (and fy): for a pose-only solve with a known camera
  /// Start values; fx == 0 means: closed form from the homographies.
  CameraModel start;
  double huber_px = 0.0;  ///< > 0: Huber loss with this scale (pixels); 0: plain least squares
  /// A single view with f free: the observations' systematic error is known
  /// to scatter f by sqrt(1 + this) times what their white residual noise
  /// predicts (kDiscFocalExcessVariance for disc plates). The covariance gets
  /// the extra variance of f and, with it, everything f drags along:
  /// C += k C[:, f] C[f, :] / C[f, f] (the parameters' response to an error
  /// along the observations' f-direction is C's f column). 0: white noise only.
  double focal_excess_variance = 0.0;
  int max_iterations = 200;
};

/// The single-view focal excess of a disc plate, measured on the scenario
/// config/scenarios/paper.yaml (its camera, imaging effects and plate); a
/// scenario sets its own as `noise.disc_focal_excess_variance`
/// (Scenario::disc_focal_excess_variance, calib::hand_eye_options()). The
/// detected disc centres carry a smooth, pose-dependent systematic error
/// (about 0.003 px, pointing outwards on the plate's far side, a stretch
/// along the tilt) that is invisible in the residuals and that a single
/// tilted view turns into f: f scatters sqrt(1 + k) times what
/// the white residual noise predicts, while the truth centres plus white
/// noise of the same rms give the prediction (ratio 1.0). Measured by
/// `selfview evaluate config/scenarios/paper.yaml --mode offline --trials N
/// --seed S` ("single_view_focal": variance ratio - 1 of the PCC image's
/// disc-only fit): 0.52 (N 150, S 7) and 0.64 (150, 1995; the value taken),
/// each uncertain by about +-0.1 (2 / sqrt(2N) of the ratio).
constexpr double kDiscFocalExcessVariance = 0.64;

struct CameraCalibResult {
  CameraModel camera;
  std::vector<Eigen::Isometry3d> cam_from_plate;  ///< per view
  std::vector<double> per_view_rms_px;            ///< sqrt(mean |r|^2) over the view's points
  double rms_px = 0.0;                            ///< sqrt(mean |r|^2) over all points (OpenCV's definition)
  double sigma_px = 0.0;                          ///< residual standard deviation per coordinate
  int observations = 0;                           ///< points
  int free_parameters = 0;
  /// Covariance of (fx, fy, cx, cy, kdu), scaled by sigma_px^2; zero rows for fixed ones.
  Eigen::Matrix<double, 5, 5> intrinsics_covariance = Eigen::Matrix<double, 5, 5>::Zero();
  /// Per view: covariance of the pose's left tangent [rotation; translation] in the camera frame.
  std::vector<Matrix6d> pose_covariance;
  /// The first view's joint covariance of [fx fy cx cy kdu; pose left tangent]
  /// (11x11), for propagating a single-image calibration.
  Eigen::Matrix<double, 11, 11> first_view_covariance = Eigen::Matrix<double, 11, 11>::Zero();
  /// Standard deviations by name (fx, fy, cx, cy, kdu, kappa_px2) of the free parameters.
  std::map<std::string, double> std;
  std::vector<std::string> fixed;  ///< names of what was held ("cx", "cy", "aspect", "kdu", "f")
  std::vector<std::vector<Eigen::Vector2d>> residuals_px;  ///< observed minus predicted, per view
  int iterations = 0;
};

/// Calibrates from n >= 1 views. One view forces the paper's model (principal
/// point and aspect fixed). Throws std::invalid_argument for a view with
/// fewer than 4 points or mismatched sizes, a non-positive image size, and
/// std::runtime_error when the solve fails (named in the message).
CameraCalibResult calibrate_camera(const std::vector<PlateView>& views, int width, int height,
                                   const CameraCalibOptions& options = {});

/// The closed-form focal length (pixels) from the views' homographies, with
/// the principal point (cx, cy) and the aspect fy / fx known; nullopt when
/// the views are fronto-parallel (no focal information).
std::optional<double> focal_from_homographies(const std::vector<PlateView>& views, double cx, double cy,
                                              double aspect);

/// SO(3) right Jacobian: Exp(w + d) ~ Exp(w) Exp(J_r(w) d).
Eigen::Matrix3d so3_right_jacobian(const Eigen::Vector3d& w);

/// Reprojection of plate point p through pose [w, t] (p_cam = Exp(w) p + t)
/// and camera intrinsics q = (fx, fy, cx, cy, kdu), with the Jacobians the
/// Ceres cost uses (2x5 and 2x6, [w, t] order) and d px / d p (2x3). nullopt when not projectable.
std::optional<Eigen::Vector2d> reproject(const Eigen::Matrix<double, 5, 1>& q, int width, int height,
                                         const Vector6d& pose, const Eigen::Vector3d& p,
                                         Eigen::Matrix<double, 2, 5>* d_q = nullptr,
                                         Eigen::Matrix<double, 2, 6>* d_pose = nullptr,
                                         Matrix23d* d_p = nullptr);

}  // namespace selfview::calib

#include "selfview/online/calibrator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>

#include <Eigen/Cholesky>

#include "selfview/differential.h"
#include "selfview/lie.h"
#include "selfview/online/jaw.h"

namespace selfview::online {

const char* to_string(UpdateMethod m) {
  switch (m) {
    case UpdateMethod::kFirstOrder: return "first_order";
    case UpdateMethod::kExact: return "exact";
    case UpdateMethod::kIterated: return "iterated";
  }
  return "unknown";
}

UpdateMethod parse_update_method(const std::string& s) {
  if (s == "first_order") return UpdateMethod::kFirstOrder;
  if (s == "exact") return UpdateMethod::kExact;
  if (s == "iterated") return UpdateMethod::kIterated;
  throw std::invalid_argument("update method: expected first_order, exact or iterated, got '" + s + "'");
}

const char* to_string(OnlineMode m) {
  switch (m) {
    case OnlineMode::kUpdate: return "update";
    case OnlineMode::kRecalibrate: return "recalibrate";
    case OnlineMode::kHold: return "hold";
    case OnlineMode::kLost: return "lost";
  }
  return "unknown";
}

void OnlineOptions::validate() const {
  auto bad = [](const std::string& what) { throw std::invalid_argument("on-line options: " + what); };
  auto nonneg = [&](double v, const char* name) {
    if (!(std::isfinite(v) && v >= 0.0)) bad(std::string(name) + " must be finite and >= 0, got " + std::to_string(v));
  };
  nonneg(update_limit_deg, "update_limit_deg");
  nonneg(update_limit_mm, "update_limit_mm");
  nonneg(recalibrate_limit_deg, "recalibrate_limit_deg");
  nonneg(recalibrate_limit_mm, "recalibrate_limit_mm");
  if (recalibrate_limit_deg < update_limit_deg) bad("recalibrate_limit_deg must be >= update_limit_deg");
  if (recalibrate_limit_mm < update_limit_mm) bad("recalibrate_limit_mm must be >= update_limit_mm");
  if (min_recalibration_corners < 4) bad("min_recalibration_corners must be >= 4");
  nonneg(max_prediction_offset_px, "max_prediction_offset_px");
  nonneg(max_reprojection_px, "max_reprojection_px");
  nonneg(max_residual_px, "max_residual_px");
  if (min_corners < 3) bad("min_corners must be >= 3 (6 unknowns)");
  if (!(filter_time_constant_s > 0.0)) bad("filter_time_constant_s must be > 0");
  if (!(jump_threshold > 0.0)) bad("jump_threshold must be > 0");
  nonneg(stale_after_s, "stale_after_s");
  if (!(lost_after_s >= stale_after_s)) bad("lost_after_s must be >= stale_after_s");
  if (!std::isfinite(sigma_px)) bad("sigma_px must be finite");
  if (!(std::isfinite(max_corner_std_sigmas) && max_corner_std_sigmas > 0.0))
    bad("max_corner_std_sigmas must be finite and > 0, got " + std::to_string(max_corner_std_sigmas));
  nonneg(side_line_floor_px, "side_line_floor_px");
  if (!(max_side_line_residual_px > 0.0)) bad("max_side_line_residual_px must be > 0");
  if (!(std::isfinite(corners.gamma) && corners.gamma > 0.0))
    bad("corner_gamma must be finite and > 0, got " + std::to_string(corners.gamma));
}

namespace {

/// A motion and its pose: base -> measured, covariance in the motion's left perturbation.
struct Measurement {
  Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();  ///< cam_new_from_base
  Matrix6d covariance = Matrix6d::Constant(std::numeric_limits<double>::quiet_NaN());
  double residual_px = 0.0;
};

double deg(double rad) { return rad * 180.0 / M_PI; }

/// The measured side lines of the used corners `idx` as 3D lines in the frame
/// `frame_from_gripper` maps the gripper points `g` to.
std::vector<LineCorrespondence> side_lines(const std::vector<detect::CornerObservation>& corners,
                                           const std::vector<size_t>& idx, const std::vector<Eigen::Vector3d>& g,
                                           const Eigen::Isometry3d& frame_from_gripper) {
  std::vector<LineCorrespondence> out;
  for (size_t i : idx) {
    const detect::SideLine& s = corners[i].side;
    if (!s.visible) continue;
    LineCorrespondence l;
    l.point_in_cam = frame_from_gripper * g[i];
    l.dir_in_cam = frame_from_gripper.linear() * s.dir_in_gripper;
    l.image.point = s.point;
    l.image.dir = s.dir;
    l.image.offset_var_px2 = s.offset_var_px2;
    l.image.slope_var = s.slope_var;
    l.image.s_min_px = s.s_min_px;
    l.image.s_max_px = s.s_max_px;
    out.push_back(l);
  }
  return out;
}

/// refine_motion_with_lines from `start`, dropping the line with the worst
/// end residual while it exceeds max_px; nullopt when it fails (the caller
/// keeps its point-only solution). `used` receives the lines kept.
std::optional<MotionEstimate> refine_with_lines(const CameraModel& cam, const std::vector<Eigen::Vector3d>& pts,
                                                const std::vector<Eigen::Vector2d>& px,
                                                std::vector<LineCorrespondence> lines, const LineMotionOptions& lo,
                                                const Eigen::Isometry3d& start, double max_px, int* used) {
  *used = 0;
  while (!lines.empty()) {
    MotionEstimate e = refine_motion_with_lines(cam, pts, px, lines, lo, start);
    if (e.status == MotionStatus::kNotConverged) e.status = MotionStatus::kOk;
    if (!e.ok()) return std::nullopt;
    size_t worst = 0;
    double worst_r = -1.0;
    for (size_t k = 0; k < lines.size(); ++k) {
      Eigen::Vector3d anchors[2];
      Eigen::Vector2d r;
      double m = std::numeric_limits<double>::infinity();
      if (line_anchor_points(cam, e.cam_new_from_cam, lines[k], anchors) &&
          line_residuals(cam, e.cam_new_from_cam, lines[k].image, anchors, &r))
        m = r.cwiseAbs().maxCoeff();
      if (m > worst_r) worst_r = m, worst = k;
    }
    if (worst_r <= max_px) {
      *used = int(lines.size());
      return e;
    }
    lines.erase(lines.begin() + long(worst));
  }
  return std::nullopt;
}

/// The robust corner fit: the motion from the base and what it used.
struct CornerFit {
  MotionEstimate fit;
  std::vector<size_t> idx;         ///< the corners used
  double opening = 0.0;            ///< the jaw opening (estimated when joint)
  std::vector<Eigen::Vector3d> g;  ///< the gripper points at that opening
  std::vector<Eigen::Matrix2d> weights;  ///< the used corners' (IterationOptions::point_weights)
  std::string hold_reason;         ///< not empty: no fit, hold
};

/// The used corners: their points in the base camera frame and in the
/// gripper frame, and their pixels.
struct UsedCorners {
  std::vector<Eigen::Vector3d> in_base, in_gripper;
  std::vector<Eigen::Vector2d> px;
};

/// The weights of corners idx (IterationOptions::point_weights): each the inverse of its predicted
/// covariance, scaled by the corners' mean variance, so that a corner of that mean noise in both
/// axes weighs I and sigma_px keeps its meaning. Empty (every corner weighs I) when a covariance is
/// missing or not positive definite: an observation made without one.
std::vector<Eigen::Matrix2d> covariance_weights(const std::vector<detect::CornerObservation>& corners,
                                                const std::vector<size_t>& idx) {
  std::vector<Eigen::Matrix2d> w;
  w.reserve(idx.size());
  double mean_var = 0.0;
  for (size_t i : idx) {
    const Eigen::Matrix2d& C = corners[i].quality.covariance_px2;
    if (!C.allFinite() || !(C(0, 0) > 0.0) || !(C.determinant() > 1e-12 * C.trace() * C.trace())) return {};
    w.push_back(C.inverse());
    mean_var += 0.5 * C.trace() / double(idx.size());
  }
  for (Eigen::Matrix2d& W : w) {
    W *= mean_var;
    W(0, 1) = W(1, 0) = 0.5 * (W(0, 1) + W(1, 0));
  }
  return w;
}

}  // namespace

struct OnlineCalibrator::Impl {
  CameraModel cam;
  std::vector<GripperPoint> points;
  Fingers fingers;
  OnlineOptions opt;
  /// opt.corners with max_std_px capped at max_corner_std_sigmas x sigma_px (set with opt, not per frame).
  detect::CornerOptions corners;
  Eigen::Isometry3d reference = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d estimate = Eigen::Isometry3d::Identity();
  Matrix6d covariance = Matrix6d::Zero();
  std::optional<double> last_measured_s;
  std::optional<double> first_stamp_s;
  bool last_was_recalibration = false;
  std::optional<double> opening_estimate;
  // Fading-memory information filter on the motion base -> camera.
  bool filter_active = false;
  Vector6d filter_x = Vector6d::Zero();
  Matrix6d filter_info = Matrix6d::Zero();
  double filter_stamp_s = 0.0;
  OnlineResult last;

  void reset_state() {
    base = reference;
    estimate = reference;
    covariance.setZero();
    last_measured_s.reset();
    first_stamp_s.reset();
    last_was_recalibration = false;
    opening_estimate.reset();
    filter_active = false;
  }

  double opening_for(std::optional<double> given) const {
    if (given) return *given;
    if (opt.estimate_jaw_opening && opening_estimate) return *opening_estimate;
    return fingers.opening_m;
  }

  Fingers fingers_at(double opening) const {
    Fingers f = fingers;
    f.opening_m = opening;
    return f;
  }

  std::vector<GripperPoint> points_at(double opening) const {
    const auto p = points_for_opening(points, fingers.opening_m, opening);
    std::vector<GripperPoint> out = points;
    for (size_t i = 0; i < out.size(); ++i) out[i].in_gripper = p[i];
    return out;
  }

  /// One frame's corners to the published result: the steps below in order.
  OnlineResult solve(std::vector<detect::CornerObservation> corners, double stamp, std::optional<double> jaw_given);
  /// Gate 1: a corner farther than max_prediction_offset_px from its
  /// prediction by the current estimate is not used.
  void gate_by_prediction(const std::vector<Eigen::Vector3d>& g, std::vector<detect::CornerObservation>* corners) const;
  /// Gate 2 and the robust fit of the motion from the base (eq 17's
  /// unknowns, Gauss-Newton; with the jaw opening when `joint`).
  CornerFit fit_corners(std::vector<detect::CornerObservation>* corners, CornerFit f, bool joint,
                        const IterationOptions& io, OnlineResult* r) const;
  /// The mode from the fitted motion relative to the base, eq 14 against the
  /// update / recalibration limits (with hysteresis).
  bool choose_recalibration(const MotionEstimate& fit, size_t corners_used, OnlineResult* r) const;
  /// The corners weigh by their covariances: the iterated update with weigh_corners_by_covariance.
  bool weigh() const { return opt.weigh_corners_by_covariance && opt.update_method == UpdateMethod::kIterated; }
  /// Recalibration by exterior orientation (pose.h), refined with the side
  /// lines; moves the base. False (and `why`) when it fails.
  bool recalibrate(const UsedCorners& u, const std::vector<detect::CornerObservation>& corners,
                   const CornerFit& f, const LineMotionOptions& lo, OnlineResult* r, Eigen::Isometry3d* measured,
                   Matrix6d* cov, std::string* why);
  /// The differential update (eq 17 with eq 13, its exact form, or the
  /// iterated fit), through the filter when on. False (and `why`) when eq 17 fails.
  bool update(const UsedCorners& u, const CornerFit& f, const Matrix6d& points_only_cov, double stamp,
              OnlineResult* r, Eigen::Isometry3d* measured, Matrix6d* cov, std::string* why);
  /// The new estimate, its covariance and eq 14 relative to the reference.
  OnlineResult publish(OnlineResult r, const Eigen::Isometry3d& measured, const Matrix6d& cov, double stamp);
  OnlineResult hold(OnlineResult r, const std::string& why, double stamp);
  bool filter(const Measurement& m, double stamp, Measurement* out);
};

namespace {

/// The extractor's options for the calibrator's own: the update weighs every corner as sigma_px, so
/// none noisier than max_corner_std_sigmas x sigma_px.
detect::CornerOptions calibrator_corner_options(const OnlineOptions& opt) {
  detect::CornerOptions co = opt.corners;
  if (opt.sigma_px > 0.0) co.max_std_px = std::min(co.max_std_px, opt.max_corner_std_sigmas * opt.sigma_px);
  return co;
}

/// extract_or_acquire with the extractor's options already derived from opt.
std::vector<detect::CornerObservation> search_corners(const cv::Mat& grey, const CameraModel& cam,
                                                      const std::vector<detect::CornerModel>& models,
                                                      const Eigen::Isometry3d& predicted, const OnlineOptions& opt,
                                                      const detect::CornerOptions& co) {
  auto corners = detect::extract_corners(grey, cam, models, predicted, co);
  const auto count = [](const std::vector<detect::CornerObservation>& c) {
    return int(std::count_if(c.begin(), c.end(), [](const detect::CornerObservation& o) { return o.visible; }));
  };
  if (!opt.acquire_when_lost || count(corners) >= opt.min_recalibration_corners) return corners;
  auto acquired = detect::acquire_corners(grey, cam, models, predicted, co);
  if (count(acquired) > count(corners)) {
    for (auto& o : acquired)
      if (o.visible) o.reason = "acquired in the whole image";
    return acquired;
  }
  return corners;
}

}  // namespace

std::vector<detect::CornerObservation> extract_or_acquire(const cv::Mat& grey, const CameraModel& cam,
                                                          const std::vector<detect::CornerModel>& models,
                                                          const Eigen::Isometry3d& predicted,
                                                          const OnlineOptions& opt) {
  return search_corners(grey, cam, models, predicted, opt, calibrator_corner_options(opt));
}

OnlineCalibrator::OnlineCalibrator(const CameraModel& cam, std::vector<GripperPoint> gripper_points, Fingers fingers,
                                   const Eigen::Isometry3d& reference, OnlineOptions opt)
    : impl_(std::make_unique<Impl>()) {
  cam.validate();
  opt.validate();
  if (gripper_points.empty()) throw std::invalid_argument("on-line calibrator: no gripper points");
  if (!(fingers.opening_m > 0.0)) throw std::invalid_argument("on-line calibrator: the jaw opening must be > 0");
  // Throws for a point that is not a fingertip corner of `fingers`.
  (void)detect::corner_models(gripper_points, fingers, reference);
  impl_->cam = cam;
  impl_->points = std::move(gripper_points);
  impl_->fingers = fingers;
  impl_->opt = opt;
  impl_->corners = calibrator_corner_options(opt);
  impl_->reference = reference;
  impl_->reset_state();
}

OnlineCalibrator::~OnlineCalibrator() = default;
OnlineCalibrator::OnlineCalibrator(OnlineCalibrator&&) noexcept = default;
OnlineCalibrator& OnlineCalibrator::operator=(OnlineCalibrator&&) noexcept = default;

void OnlineCalibrator::reset() { impl_->reset_state(); }

void OnlineCalibrator::set_reference(const Eigen::Isometry3d& reference) {
  impl_->reference = reference;
  impl_->reset_state();
}

void OnlineCalibrator::set_options(const OnlineOptions& opt) {
  opt.validate();
  if (opt.filter != impl_->opt.filter || opt.filter_time_constant_s != impl_->opt.filter_time_constant_s ||
      opt.update_method != impl_->opt.update_method)
    impl_->filter_active = false;
  if (!opt.estimate_jaw_opening) impl_->opening_estimate.reset();
  impl_->opt = opt;
  impl_->corners = calibrator_corner_options(opt);
}

const OnlineOptions& OnlineCalibrator::options() const { return impl_->opt; }
const Eigen::Isometry3d& OnlineCalibrator::reference() const { return impl_->reference; }
const Eigen::Isometry3d& OnlineCalibrator::estimate() const { return impl_->estimate; }
const OnlineResult& OnlineCalibrator::last_result() const { return impl_->last; }

OnlineResult OnlineCalibrator::process(const cv::Mat& grey, double stamp_s, std::optional<double> jaw_opening_m) {
  const auto t0 = std::chrono::steady_clock::now();
  if (grey.empty()) throw std::invalid_argument("on-line calibrator: empty image");
  if (grey.type() != CV_8UC1) throw std::invalid_argument("on-line calibrator: expected an 8-bit grey image");
  const double opening = impl_->opening_for(jaw_opening_m);
  const auto models = detect::corner_models(impl_->points_at(opening), impl_->fingers_at(opening), impl_->estimate);
  auto corners = search_corners(grey, impl_->cam, models, impl_->estimate, impl_->opt, impl_->corners);
  OnlineResult r = impl_->solve(std::move(corners), stamp_s, jaw_opening_m);
  r.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  impl_->last.time_ms = r.time_ms;
  return r;
}

OnlineResult OnlineCalibrator::process_observations(const std::vector<detect::CornerObservation>& corners,
                                                    double stamp_s, std::optional<double> jaw_opening_m) {
  const auto t0 = std::chrono::steady_clock::now();
  // In gripper-point order, matched by name; unknown names are an error.
  std::map<std::string, const detect::CornerObservation*> by_name;
  for (const auto& c : corners) {
    bool known = false;
    for (const auto& p : impl_->points) known |= p.name == c.name;
    if (!known) throw std::invalid_argument("on-line calibrator: observation of unknown corner '" + c.name + "'");
    by_name[c.name] = &c;
  }
  std::vector<detect::CornerObservation> ordered;
  for (const auto& p : impl_->points) {
    const auto it = by_name.find(p.name);
    if (it != by_name.end()) {
      ordered.push_back(*it->second);
    } else {
      detect::CornerObservation o;
      o.name = p.name;
      o.reason = "not observed";
      ordered.push_back(o);
    }
  }
  OnlineResult r = impl_->solve(std::move(ordered), stamp_s, jaw_opening_m);
  r.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  impl_->last.time_ms = r.time_ms;
  return r;
}

OnlineResult OnlineCalibrator::Impl::hold(OnlineResult r, const std::string& why, double stamp) {
  r.measured = false;
  r.cam_from_gripper = estimate;
  r.covariance = covariance;
  r.tcp_covariance = point_covariance(covariance, estimate.translation());
  const double since = stamp - last_measured_s.value_or(first_stamp_s.value_or(stamp));
  r.stale = since > opt.stale_after_s;
  r.mode = since > opt.lost_after_s ? OnlineMode::kLost : OnlineMode::kHold;
  r.reason = why;
  const Eigen::Isometry3d drift = estimate * reference.inverse();
  r.delta_deg = deg(rotation_angle(drift.linear()));
  r.d_mm = drift.translation().norm() * 1e3;
  last = r;
  return r;
}

bool OnlineCalibrator::Impl::filter(const Measurement& m, double stamp, Measurement* out) {
  const Vector6d z = motion_log(m.motion);
  if (!m.covariance.allFinite()) return false;
  Eigen::LLT<Matrix6d> llt(m.covariance);
  if (llt.info() != Eigen::Success) return false;
  const Matrix6d Rinv = llt.solve(Matrix6d::Identity());
  bool reset = !filter_active;
  Matrix6d prior = Matrix6d::Zero();
  if (!reset) {
    const double dt = std::max(0.0, stamp - filter_stamp_s);
    prior = std::exp(-dt / opt.filter_time_constant_s) * filter_info;
    Eigen::LLT<Matrix6d> lp(prior);
    if (lp.info() != Eigen::Success) {
      reset = true;
    } else {
      const Matrix6d S = lp.solve(Matrix6d::Identity()) + m.covariance;
      const Vector6d nu = z - filter_x;
      const double m2 = nu.dot(S.ldlt().solve(nu));
      reset = !(m2 <= opt.jump_threshold);
    }
  }
  filter_stamp_s = stamp;
  if (reset) {
    filter_active = true;
    filter_x = z;
    filter_info = Rinv;
    *out = m;
    return false;
  }
  const Matrix6d info = prior + Rinv;
  const Matrix6d cov = info.ldlt().solve(Matrix6d::Identity());
  filter_x = cov * (prior * filter_x + Rinv * z);
  filter_info = info;
  out->motion = motion_exp(filter_x);
  out->covariance = cov;
  out->residual_px = m.residual_px;
  return true;
}

OnlineResult OnlineCalibrator::Impl::solve(std::vector<detect::CornerObservation> corners, double stamp,
                                           std::optional<double> jaw_given) {
  if (!first_stamp_s) first_stamp_s = stamp;
  OnlineResult r;
  r.stamp_s = stamp;
  if (jaw_given && !(std::isfinite(*jaw_given) && *jaw_given > 0.0))
    throw std::invalid_argument("on-line calibrator: the jaw opening must be finite and > 0, got " +
                                std::to_string(*jaw_given));
  CornerFit f;
  f.opening = opening_for(jaw_given);
  f.g = points_for_opening(points, fingers.opening_m, f.opening);
  gate_by_prediction(f.g, &corners);

  IterationOptions io;
  io.sigma_px = opt.sigma_px;
  const bool joint = opt.estimate_jaw_opening && !jaw_given;
  f = fit_corners(&corners, std::move(f), joint, io, &r);
  r.corners = corners;
  r.jaw_opening_m = f.opening;
  if (!f.hold_reason.empty()) return hold(r, f.hold_reason, stamp);
  if (joint) opening_estimate = f.opening;
  if (f.fit.residual_rms_px > opt.max_residual_px)
    return hold(r, "corners inconsistent with the gripper model (rms " + std::to_string(f.fit.residual_rms_px) + " px)",
                stamp);

  UsedCorners u;
  for (size_t i : f.idx) {
    u.in_base.push_back(base * f.g[i]);
    u.in_gripper.push_back(f.g[i]);
    u.px.push_back(corners[i].px);
  }
  // The side lines (non-coplanar evidence) in the motion, after the corner
  // gates and at the opening they found.
  LineMotionOptions lo;
  lo.iteration = io;
  lo.iteration.point_weights = f.weights;
  lo.line_floor_px = opt.side_line_floor_px;
  if (!(lo.iteration.sigma_px > 0.0)) {
    const double n2 = 2.0 * double(f.idx.size());
    lo.iteration.sigma_px = std::max(1e-3, f.fit.residual_rms_px * std::sqrt(n2 / std::max(1.0, n2 - 6.0)));
  }
  const Matrix6d points_only_cov = f.fit.covariance;
  if (opt.use_side_lines) {
    int used = 0;
    const auto with = refine_with_lines(cam, u.in_base, u.px, side_lines(corners, f.idx, f.g, base), lo,
                                        f.fit.cam_new_from_cam, opt.max_side_line_residual_px, &used);
    if (with) {
      f.fit = *with;
      r.side_lines_used = used;
    }
  }

  Eigen::Isometry3d measured;
  Matrix6d cov = f.fit.covariance;
  const bool recal = choose_recalibration(f.fit, f.idx.size(), &r);
  // sigma_px <= 0 takes the noise from the residual, which a solve without
  // redundancy (3 corners: 6 equations, 6 unknowns) cannot give: then there
  // is no covariance, and no measurement.
  const int unknowns = joint ? 7 : 6;
  if (!(opt.sigma_px > 0.0) && 2 * int(f.idx.size()) <= unknowns)
    return hold(r, "no covariance: sigma_px <= 0 estimates the noise from the residual, which " +
                       std::to_string(f.idx.size()) + " corners cannot give", stamp);
  if (!cov.allFinite()) return hold(r, "no finite covariance", stamp);
  std::string why;
  const bool ok = recal ? recalibrate(u, corners, f, lo, &r, &measured, &cov, &why)
                        : update(u, f, points_only_cov, stamp, &r, &measured, &cov, &why);
  if (!ok) return hold(r, why, stamp);
  if (!cov.allFinite()) return hold(r, "no finite covariance", stamp);
  return publish(r, measured, cov, stamp);
}

void OnlineCalibrator::Impl::gate_by_prediction(const std::vector<Eigen::Vector3d>& g,
                                                std::vector<detect::CornerObservation>* corners) const {
  for (size_t i = 0; i < corners->size(); ++i) {
    auto& c = (*corners)[i];
    if (!c.visible) continue;
    const auto p = project(cam, estimate * g[i]);
    const double off = p ? (*p - c.px).norm() : std::numeric_limits<double>::infinity();
    if (!c.px.allFinite() || off > opt.max_prediction_offset_px) {
      c.visible = false;
      c.reason = "gated: " + std::to_string(off) + " px from its prediction";
    }
  }
}

CornerFit OnlineCalibrator::Impl::fit_corners(std::vector<detect::CornerObservation>* corners, CornerFit f,
                                              bool joint, const IterationOptions& io, OnlineResult* r) const {
  auto usable = [&]() {
    std::vector<size_t> idx;
    for (size_t i = 0; i < corners->size(); ++i)
      if ((*corners)[i].visible) idx.push_back(i);
    return idx;
  };
  // Gauss-Newton from the current estimate; drop the worst corner while it
  // is off by more than max_reprojection_px and enough remain to judge (>= 5:
  // four points leave only 2 redundant equations).
  MotionEstimate& fit = f.fit;
  for (;;) {
    f.idx = usable();
    const std::vector<size_t>& idx = f.idx;
    r->corners_used = int(idx.size());
    if (int(idx.size()) < opt.min_corners) {
      f.hold_reason =
          std::to_string(idx.size()) + " usable corners (need " + std::to_string(opt.min_corners) + ")";
      return f;
    }
    std::vector<Eigen::Vector3d> in_base;
    std::vector<Eigen::Vector2d> px;
    std::vector<GripperPoint> sub;
    for (size_t i : idx) {
      in_base.push_back(base * f.g[i]);
      px.push_back((*corners)[i].px);
      sub.push_back(points[i]);
    }
    const Eigen::Isometry3d start = estimate * base.inverse();
    f.weights = weigh() ? covariance_weights(*corners, idx) : std::vector<Eigen::Matrix2d>{};
    IterationOptions wio = io;
    wio.point_weights = f.weights;
    if (joint && idx.size() >= 4) {
      const MotionOpeningEstimate mo =
          refine_motion_and_opening(cam, base, sub, fingers.opening_m, px, start, f.opening, wio);
      fit = mo.motion;
      if (fit.ok() && std::isfinite(mo.opening_m) && mo.opening_m > 0.0) {
        f.opening = mo.opening_m;
        f.g = points_for_opening(points, fingers.opening_m, f.opening);
        in_base.clear();
        for (size_t i : idx) in_base.push_back(base * f.g[i]);
      } else {
        // The opening is not observable from these corners (e.g. ill-conditioned
        // with the rectangle alone at this view): keep the last one.
        fit = refine_motion(cam, in_base, px, wio, start);
        if (fit.status == MotionStatus::kNotConverged) fit.status = MotionStatus::kOk;
      }
    } else {
      fit = refine_motion(cam, in_base, px, wio, start);
      if (fit.status == MotionStatus::kNotConverged) fit.status = MotionStatus::kOk;  // settled to rounding
    }
    if (!fit.ok()) {
      f.hold_reason = std::string("degenerate corners: ") + selfview::to_string(fit.status);
      return f;
    }
    if (idx.size() < 5) return f;
    // Leave one out: each corner against the pose the others give (a bad
    // corner pulls the joint fit towards itself and hides in its residual).
    size_t worst = 0;
    double worst_err = -1.0;
    for (size_t k = 0; k < idx.size(); ++k) {
      std::vector<Eigen::Vector3d> ib;
      std::vector<Eigen::Vector2d> pk;
      IterationOptions lio = io;
      for (size_t l = 0; l < idx.size(); ++l) {
        if (l == k) continue;
        ib.push_back(in_base[l]), pk.push_back(px[l]);
        if (!wio.point_weights.empty()) lio.point_weights.push_back(wio.point_weights[l]);
      }
      const MotionEstimate loo = refine_motion(cam, ib, pk, lio, fit.cam_new_from_cam);
      if (loo.status != MotionStatus::kOk && loo.status != MotionStatus::kNotConverged) continue;
      const auto p = project(cam, loo.cam_new_from_cam * in_base[k]);
      const double e = p ? (*p - px[k]).norm() : std::numeric_limits<double>::infinity();
      if (e > worst_err) worst_err = e, worst = k;
    }
    if (worst_err <= opt.max_reprojection_px) return f;
    auto& bad = (*corners)[idx[worst]];
    bad.visible = false;
    bad.reason = "gated: " + std::to_string(worst_err) + " px from the pose of the other corners";
  }
}

bool OnlineCalibrator::Impl::choose_recalibration(const MotionEstimate& fit, size_t corners_used,
                                                  OnlineResult* r) const {
  const double step_delta = deg(fit.delta()), step_d = fit.d() * 1e3;
  r->step_delta_deg = step_delta;
  r->step_d_mm = step_d;
  const bool beyond = step_delta > opt.recalibrate_limit_deg || step_d > opt.recalibrate_limit_mm;
  const bool within = step_delta <= opt.update_limit_deg && step_d <= opt.update_limit_mm;
  bool recal = beyond || (!within && last_was_recalibration);
  if (recal && int(corners_used) < opt.min_recalibration_corners) {
    recal = false;
    r->reason = "beyond the update limits but only " + std::to_string(corners_used) +
                " corners for a recalibration: updated";
  }
  return recal;
}

bool OnlineCalibrator::Impl::recalibrate(const UsedCorners& u, const std::vector<detect::CornerObservation>& corners,
                                         const CornerFit& f, const LineMotionOptions& lo, OnlineResult* r,
                                         Eigen::Isometry3d* measured, Matrix6d* cov, std::string* why) {
  PoseOptions po;
  po.sigma_px = opt.sigma_px;
  const PoseResult pr = solve_pose(cam, u.in_gripper, u.px, opt.recalibration_method, po);
  if (!pr.ok) {
    *why = "recalibration failed: " + pr.reason;
    return false;
  }
  *measured = pr.cam_from_model;
  if (pr.covariance.allFinite()) *cov = pr.covariance;
  if (opt.use_side_lines) {
    // Refine the exterior orientation with the side lines (in the gripper frame).
    int used = 0;
    const auto with = refine_with_lines(cam, u.in_gripper, u.px,
                                        side_lines(corners, f.idx, f.g, Eigen::Isometry3d::Identity()), lo, *measured,
                                        opt.max_side_line_residual_px, &used);
    if (with) {
      *measured = with->cam_new_from_cam;
      *cov = with->covariance;
      r->side_lines_used = used;
    }
  }
  base = *measured;
  filter_active = false;
  r->mode = OnlineMode::kRecalibrate;
  r->reason = "drift " + std::to_string(r->step_delta_deg) + " deg, " + std::to_string(r->step_d_mm) +
              " mm beyond the update limits: recalibrated";
  r->residual_px = pr.rms_px;
  last_was_recalibration = true;
  return true;
}

bool OnlineCalibrator::Impl::update(const UsedCorners& u, const CornerFit& f, const Matrix6d& points_only_cov,
                                    double stamp, OnlineResult* r, Eigen::Isometry3d* measured, Matrix6d* cov,
                                    std::string* why) {
  Measurement m;
  switch (opt.update_method) {
    case UpdateMethod::kIterated: m.motion = f.fit.cam_new_from_cam; break;
    case UpdateMethod::kFirstOrder:
    case UpdateMethod::kExact: {
      const MotionEstimate lin = solve_differential_motion(cam, u.in_base, u.px);
      if (!lin.ok()) {
        *why = std::string("eq 17: ") + selfview::to_string(lin.status);
        return false;
      }
      *cov = points_only_cov;  // the paper's updates use the corners only
      if (opt.update_method == UpdateMethod::kExact) {
        m.motion = update_exact(lin.xi, base) * base.inverse();
      } else {
        // Eq 13 as it stands: the rotation block is not orthonormal.
        m.motion.matrix() = update_first_order(lin.xi, base.matrix()) * base.inverse().matrix();
      }
      break;
    }
  }
  m.covariance = *cov;
  Measurement used = m;
  r->filtered = opt.filter && filter(m, stamp, &used);
  *measured = used.motion * base;
  *cov = used.covariance;
  r->mode = OnlineMode::kUpdate;
  double mx = 0.0;
  reprojection_error(cam, *measured, u.in_gripper, u.px, &r->residual_px, &mx);
  last_was_recalibration = false;
  return true;
}

OnlineResult OnlineCalibrator::Impl::publish(OnlineResult r, const Eigen::Isometry3d& measured, const Matrix6d& cov,
                                             double stamp) {
  estimate = measured;
  covariance = cov;
  last_measured_s = stamp;
  r.measured = true;
  r.stale = false;
  r.cam_from_gripper = estimate;
  r.covariance = covariance;
  r.tcp_covariance = point_covariance(covariance, estimate.translation());
  const Eigen::Isometry3d drift = estimate * reference.inverse();
  r.delta_deg = deg(rotation_angle(drift.linear()));
  r.d_mm = drift.translation().norm() * 1e3;
  last = r;
  return r;
}

}  // namespace selfview::online

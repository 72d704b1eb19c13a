#include "selfview/eval/evaluate_axxb.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <random>
#include <sstream>
#include <stdexcept>

#include <fcntl.h>
#include <unistd.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <visp3/core/vpHomogeneousMatrix.h>
#include <visp3/vision/vpHandEyeCalibration.h>

#include "selfview/calib/files.h"
#include "selfview/calib/hand_eye.h"
#include "selfview/detect/plate.h"
#include "selfview/lie.h"
#include "selfview/online/calibrator.h"
#include "selfview/online/pose.h"
#include "selfview/sim/self_viewing.h"

namespace selfview::calib {

std::vector<sim::KinematicErrorLevel> default_kinematic_levels() {
  // name, joint zero offset (deg), link length (mm), link twist (deg), encoder (deg): standard
  // deviations. Why these: docs/axxb.md.
  return {{"none", 0.0, 0.0, 0.0, 0.0},
          {"calibrated, best", 0.005, 0.02, 0.005, 0.0005},
          {"calibrated", 0.01, 0.05, 0.01, 0.001},
          {"typical", 0.03, 0.2, 0.02, 0.002},
          {"uncalibrated", 0.1, 0.5, 0.05, 0.005}};
}

ErrorStats error_stats(std::vector<double> v) {
  ErrorStats s;
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  s.n = int(v.size());
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  double sum = 0.0;
  for (double x : v) sum += x;
  s.mean = sum / double(v.size());
  // Linear interpolation between the order statistics (numpy's default).
  const double pos = 0.95 * double(v.size() - 1);
  const size_t lo = size_t(std::floor(pos));
  const size_t hi = std::min(v.size() - 1, lo + 1);
  s.p95 = v[lo] + (pos - double(lo)) * (v[hi] - v[lo]);
  s.max = v.back();
  return s;
}

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }
constexpr double kDeg = M_PI / 180.0;

const std::vector<std::pair<std::string, cv::HandEyeCalibrationMethod>>& opencv_methods() {
  static const std::vector<std::pair<std::string, cv::HandEyeCalibrationMethod>> m = {
      {"OpenCV Tsai", cv::CALIB_HAND_EYE_TSAI},
      {"OpenCV Park", cv::CALIB_HAND_EYE_PARK},
      {"OpenCV Horaud", cv::CALIB_HAND_EYE_HORAUD},
      {"OpenCV Andreff", cv::CALIB_HAND_EYE_ANDREFF},
      {"OpenCV Daniilidis", cv::CALIB_HAND_EYE_DANIILIDIS}};
  return m;
}
const char* const kVisp = "ViSP";
const char* const kPcc = "PCC (one image)";

/// The gripper's TCP beyond the flange (a parallel gripper with 0.12 m fingers).
Eigen::Isometry3d flange_from_gripper() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(0.0, 0.0, 0.17);
  return T;
}

/// The arm's home: the flange pointing forward and 25 deg down, the elbow
/// bent 90 deg and the wrist 86 deg, clear of their singularities and of
/// the URDF's joint limits (+-2.8 rad) for the views' turns.
sim::ArmJoints home_joints() {
  sim::ArmJoints q;
  q << 0.0, 0.5, 0.0, 0.0, 1.5, 0.0;
  return q;
}
constexpr double kJointLimitRad = 2.8;

/// One station: the robot's report, the truth, and the plate pose the camera measured.
struct Station {
  Eigen::Isometry3d reported = Eigen::Isometry3d::Identity();  ///< base_from_gripper, nominal model
  Eigen::Isometry3d truth = Eigen::Isometry3d::Identity();     ///< base_from_gripper, perturbed model
  std::optional<Eigen::Isometry3d> cam_from_plate;              ///< measured; empty: lost
  std::string lost;
};

struct Measurer {
  const sim::SelfViewSimulator& sim;
  detect::PlatePattern pattern;
  double render_ms = 0.0, measure_ms = 0.0;
  int renders = 0;

  /// Renders the plate from the true camera pose, finds it, takes its pose.
  /// Returns the measuring time (ms, rendering excluded).
  double measure(const Eigen::Isometry3d& cam_from_plate_true, std::uint64_t seed, Station* st) {
    const CameraModel& cam = sim.scenario().camera;
    auto t0 = Clock::now();
    const sim::Frame f = sim.render(sim.plate_shot(cam_from_plate_true, seed));
    render_ms += ms_since(t0);
    ++renders;
    t0 = Clock::now();
    const detect::PlateDetection d = detect::detect_plate(f.image, pattern, {}, &cam);
    std::vector<Eigen::Vector3d> model;
    std::vector<Eigen::Vector2d> px;
    if (d.ok()) {
      // Identify each disc by the nearest true centre (a coded target's job); position: the detector's.
      for (const detect::PlatePoint& p : d.points) {
        const sim::DiscTruth* best = nullptr;
        double bd = 1.5;
        for (const sim::DiscTruth& t : f.truth.discs)
          if ((t.px - p.px).norm() < bd) bd = (t.px - p.px).norm(), best = &t;
        if (!best) continue;
        model.emplace_back(best->col * pattern.pitch_m, best->row * pattern.pitch_m, 0.0);
        px.push_back(p.px);
      }
    }
    if (!d.ok()) {
      st->lost = "plate not found: " + *d.rejected;
    } else if (model.size() < 6) {
      st->lost = "fewer than 6 discs identified";
    } else {
      const online::PoseResult pr = online::solve_pose(cam, model, px, online::RecalibrationMethod::kIterated);
      if (pr.ok) st->cam_from_plate = pr.cam_from_model;
      else st->lost = "plate pose: " + pr.reason;
    }
    const double ms = ms_since(t0);
    measure_ms += ms;
    return ms;
  }
};

Eigen::Isometry3d from_rt(const cv::Mat& R, const cv::Mat& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = R.at<double>(r, c);
    T.translation()(r) = t.at<double>(r);
  }
  return T;
}

bool finite_rigid(const Eigen::Isometry3d& T) {
  if (!T.matrix().allFinite()) return false;
  const Eigen::Matrix3d R = T.linear();
  return (R.transpose() * R - Eigen::Matrix3d::Identity()).norm() < 1e-6 && R.determinant() > 0.0;
}

/// ViSP's vpHandEyeCalibration::calibrate prints its residuals to stdout
/// on every call; this keeps them out of the report (restored on scope exit).
class QuietStdout {
 public:
  QuietStdout() {
    std::fflush(stdout);
    saved_ = ::dup(STDOUT_FILENO);
    const int null = ::open("/dev/null", O_WRONLY);
    if (saved_ >= 0 && null >= 0) ::dup2(null, STDOUT_FILENO);
    if (null >= 0) ::close(null);
  }
  ~QuietStdout() {
    std::fflush(stdout);
    if (saved_ >= 0) {
      ::dup2(saved_, STDOUT_FILENO);
      ::close(saved_);
    }
  }
  QuietStdout(const QuietStdout&) = delete;
  QuietStdout& operator=(const QuietStdout&) = delete;

 private:
  int saved_ = -1;
};

/// AX = XB with every method, from the first n stations that were measured:
/// method -> cam_from_gripper (or the reason it failed), and each solve's time.
struct Solve {
  std::optional<Eigen::Isometry3d> cam_from_gripper;
  std::string why;
  double ms = 0.0;
};
std::map<std::string, Solve> solve_axxb(const std::vector<Station>& stations, size_t n) {
  std::vector<cv::Mat> Rg, tg, Rt, tt;
  std::vector<vpHomogeneousMatrix> cMo, rMe;
  for (size_t i = 0; i < std::min(n, stations.size()); ++i) {
    const Station& s = stations[i];
    if (!s.cam_from_plate) continue;
    // OpenCV: gripper2base = base_from_gripper, target2cam = cam_from_target.
    cv::Mat R(3, 3, CV_64F), t(3, 1, CV_64F), Rc(3, 3, CV_64F), tc(3, 1, CV_64F);
    vpHomogeneousMatrix M, C;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        R.at<double>(r, c) = s.reported.linear()(r, c);
        Rc.at<double>(r, c) = s.cam_from_plate->linear()(r, c);
      }
      t.at<double>(r) = s.reported.translation()(r);
      tc.at<double>(r) = s.cam_from_plate->translation()(r);
    }
    // ViSP: rMe = base_from_effector, cMo = cam_from_object.
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) {
        M[r][c] = s.reported.matrix()(r, c);
        C[r][c] = s.cam_from_plate->matrix()(r, c);
      }
    Rg.push_back(R), tg.push_back(t), Rt.push_back(Rc), tt.push_back(tc);
    rMe.push_back(M), cMo.push_back(C);
  }
  std::map<std::string, Solve> out;
  for (const auto& [name, method] : opencv_methods()) {
    Solve& s = out[name];
    if (Rg.size() < 3) {
      s.why = "fewer than 3 views measured";
      continue;
    }
    const auto t0 = Clock::now();
    try {
      cv::Mat R, t;
      cv::calibrateHandEye(Rg, tg, Rt, tt, R, t, method);
      s.ms = ms_since(t0);
      // The result is cam2gripper = gripper_from_cam.
      const Eigen::Isometry3d gripper_from_cam = from_rt(R, t);
      if (finite_rigid(gripper_from_cam)) s.cam_from_gripper = gripper_from_cam.inverse();
      else s.why = "not a rigid transform";
    } catch (const cv::Exception& e) {
      s.why = std::string("calibrateHandEye: ") + e.what();
    }
  }
  Solve& v = out[kVisp];
  if (cMo.size() < 3) {
    v.why = "fewer than 3 views measured";
  } else {
    const auto t0 = Clock::now();
    vpHomogeneousMatrix eMc;
    try {
      int ret = 0;
      {
        const QuietStdout quiet;
        ret = vpHandEyeCalibration::calibrate(cMo, rMe, eMc);
      }
      v.ms = ms_since(t0);
      Eigen::Isometry3d gripper_from_cam = Eigen::Isometry3d::Identity();
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) gripper_from_cam.matrix()(r, c) = eMc[r][c];
      if (ret != 0) v.why = "vpHandEyeCalibration::calibrate returned " + std::to_string(ret);
      else if (!finite_rigid(gripper_from_cam)) v.why = "not a rigid transform";
      else v.cam_from_gripper = gripper_from_cam.inverse();
    } catch (const std::exception& e) {
      v.why = std::string("vpHandEyeCalibration: ") + e.what();
    }
  }
  return out;
}

void add(MethodErrors& m, const std::optional<Eigen::Isometry3d>& est, const Eigen::Isometry3d& truth,
         const std::string& why) {
  if (!est) {
    ++m.failures;
    if (m.failure_reasons.size() < 5) m.failure_reasons.push_back(why);
    m.tcp_mm_per_trial.push_back(std::nan(""));
    m.rot_deg_per_trial.push_back(std::nan(""));
    return;
  }
  m.tcp_mm_per_trial.push_back((est->translation() - truth.translation()).norm() * 1e3);
  m.rot_deg_per_trial.push_back(rotation_angle(truth.linear() * est->linear().transpose()) / kDeg);
}

void finish(MethodErrors& m) {
  m.tcp_mm = error_stats(m.tcp_mm_per_trial);
  m.rot_deg = error_stats(m.rot_deg_per_trial);
}

struct RowAcc {
  std::map<std::string, MethodErrors> methods;
  std::vector<double> robot_tcp_mm, robot_rot_deg;
  int lost = 0;
};

AxxbRow make_row(RowAcc& acc, const std::vector<std::string>& order, const std::string& level, int views) {
  AxxbRow r;
  r.level = level;
  r.views = views;
  r.robot_tcp_mm = error_stats(acc.robot_tcp_mm);
  r.robot_rot_deg = error_stats(acc.robot_rot_deg);
  r.views_lost = acc.lost;
  for (const auto& name : order) {
    auto it = acc.methods.find(name);
    if (it == acc.methods.end()) continue;
    it->second.method = name;
    finish(it->second);
    r.methods.push_back(it->second);
  }
  return r;
}

/// The camera's pose on the plate for view i of a trial (the pose strategy, evaluate_axxb.h).
Eigen::Isometry3d plan_view(int i, double azimuth0, std::mt19937_64& rng, const Eigen::Vector3d& centre) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double golden = M_PI * (3.0 - std::sqrt(5.0));  // 137.5 deg
  const double tilt = (15.0 + 20.0 * u(rng)) * kDeg;
  const double azimuth = azimuth0 + i * golden + (u(rng) - 0.5) * 20.0 * kDeg;
  const double roll = (i % 2 ? 1.0 : -1.0) * (10.0 + 30.0 * u(rng)) * kDeg;
  const double dist = 0.12 + 0.04 * u(rng);
  const Eigen::Vector3d z(std::sin(tilt) * std::cos(azimuth), std::sin(tilt) * std::sin(azimuth), std::cos(tilt));
  Eigen::Vector3d x = Eigen::Vector3d::UnitX() - z * z.x();
  x = so3_exp(z * roll) * x.normalized();
  const Eigen::Vector3d y = z.cross(x);
  const Eigen::Vector3d aim = centre + Eigen::Vector3d(0.01 * (u(rng) - 0.5), 0.01 * (u(rng) - 0.5), 0.0);
  Eigen::Isometry3d plate_from_cam = Eigen::Isometry3d::Identity();
  plate_from_cam.linear() << x, y, z;
  plate_from_cam.translation() = aim - dist * z;
  return plate_from_cam;
}

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

}  // namespace

AxxbEvaluation evaluate_axxb(const Scenario& s, const AxxbEvaluationOptions& o) {
  if (o.trials < 1) throw std::invalid_argument("axxb: trials must be at least 1");
  if (o.views < 3) throw std::invalid_argument("axxb: views must be at least 3 (two motions)");
  if (o.levels.empty()) throw std::invalid_argument("axxb: no kinematic error levels");
  if (o.typical_level < 0 || o.typical_level >= int(o.levels.size()))
    throw std::invalid_argument("axxb: typical_level " + std::to_string(o.typical_level) + " is not a level");
  for (int n : o.view_counts)
    if (n < 3) throw std::invalid_argument("axxb: view count " + std::to_string(n) + " is below 3");
  const auto start = Clock::now();
  AxxbEvaluation ev;
  ev.options = o;
  ev.scenario = s.name;
  for (const auto& m : opencv_methods()) ev.method_order.push_back(m.first);
  ev.method_order.push_back(kVisp);
  ev.method_order.push_back(kPcc);

  const sim::SelfViewSimulator sim(s, sim::evaluation_render_options(o.supersamples));
  Measurer meas{sim, {}};
  meas.pattern.cols = s.plate.cols;
  meas.pattern.rows = s.plate.rows;
  meas.pattern.pitch_m = s.plate.pitch_m;
  meas.pattern.disc_diameter_m = s.plate.disc_diameter_m;
  const GripperFile gripper = gripper_file_from_scenario(s);
  const HandEyeOptions hand_eye = hand_eye_options(s);
  const sim::ArmModel nominal = sim::puma_like_arm();
  const Eigen::Isometry3d f_from_g = flange_from_gripper();
  const Eigen::Isometry3d mount = s.mount.cam_from_gripper();
  const sim::ArmJoints q_home = home_joints();
  // The plate 0.14 m in front of the camera at home, facing it (its z away from the camera).
  Eigen::Isometry3d plate_from_cam_home = Eigen::Isometry3d::Identity();
  plate_from_cam_home.translation() = sim.plate_centre() - 0.14 * Eigen::Vector3d::UnitZ();
  const Eigen::Isometry3d base_from_plate =
      nominal.flange(q_home) * f_from_g * mount.inverse() * plate_from_cam_home.inverse();

  int n_max = o.views;
  for (int n : o.view_counts) n_max = std::max(n_max, n);

  std::vector<RowAcc> level_acc(o.levels.size()), views_acc(o.view_counts.size());
  struct OnlineAcc {
    MethodErrors online;
    std::vector<double> online_ms, motion_s, compute_ms, displacement_mm;
    std::map<std::string, int> modes;
    std::map<std::string, MethodErrors> axxb;
  };
  std::vector<OnlineAcc> online_acc(o.online ? s.cases.size() : 0);

  std::mt19937_64 rng(o.seed);
  for (int t = 0; t < o.trials; ++t) {
    const std::uint64_t tseed = rng();
    // The pose plan and the joint readings that reach it (nominal model): the same at every level.
    std::mt19937_64 prng(tseed ^ 0x1);
    const double azimuth0 = 2.0 * M_PI * std::uniform_real_distribution<double>(0.0, 1.0)(prng);
    std::vector<sim::ArmJoints> q;
    std::vector<std::uint64_t> image_seed;
    sim::ArmJoints q_prev = q_home;
    for (int i = 0; i < n_max; ++i) {
      // A view the arm cannot reach within its joint limits is drawn again.
      std::optional<sim::ArmJoints> qi;
      for (int attempt = 0; attempt < 50 && !qi; ++attempt) {
        const Eigen::Isometry3d plate_from_cam = plan_view(i, azimuth0, prng, sim.plate_centre());
        const Eigen::Isometry3d base_from_flange = base_from_plate * plate_from_cam * mount * f_from_g.inverse();
        qi = sim::inverse_kinematics(nominal, base_from_flange, q_prev);
        if (qi && qi->cwiseAbs().maxCoeff() > kJointLimitRad) qi.reset();
        if (!qi) ++ev.views_redrawn;
      }
      if (!qi) throw std::runtime_error("axxb: the arm cannot reach view " + std::to_string(i) + " of trial " +
                                        std::to_string(t) + " in 50 draws");
      q.push_back(*qi);
      q_prev = *qi;
      image_seed.push_back(prng());
    }
    // Standard-normal encoder draws per view and joint, scaled by each level.
    std::mt19937_64 erng(tseed ^ 0x3);
    std::normal_distribution<double> gauss(0.0, 1.0);
    std::vector<sim::ArmJoints> enc(static_cast<size_t>(n_max));
    for (auto& e : enc)
      for (int k = 0; k < 6; ++k) e(k) = gauss(erng);

    auto stations_for = [&](const sim::ArmModel& arm_true, const sim::KinematicErrorLevel& level,
                            const Eigen::Isometry3d& cam_from_gripper, int n, std::uint64_t seed_salt,
                            double* measure_ms) {
      std::vector<Station> st(static_cast<size_t>(n));
      for (int i = 0; i < n; ++i) {
        const sim::ArmJoints q_true = q[size_t(i)] + level.encoder_deg * kDeg * enc[size_t(i)];
        st[size_t(i)].reported = nominal.flange(q[size_t(i)]) * f_from_g;
        st[size_t(i)].truth = arm_true.flange(q_true) * f_from_g;
        const Eigen::Isometry3d cam_from_plate = cam_from_gripper * st[size_t(i)].truth.inverse() * base_from_plate;
        const double ms = meas.measure(cam_from_plate, image_seed[size_t(i)] ^ seed_salt, &st[size_t(i)]);
        if (measure_ms) *measure_ms += ms;
      }
      return st;
    };
    auto add_solves = [&](RowAcc& acc, const std::vector<Station>& st, size_t n, const Eigen::Isometry3d& truth) {
      const auto solves = solve_axxb(st, n);
      for (const auto& [name, sv] : solves) add(acc.methods[name], sv.cam_from_gripper, truth, sv.why);
      for (size_t i = 0; i < n; ++i) {
        acc.robot_tcp_mm.push_back((st[i].truth.translation() - st[i].reported.translation()).norm() * 1e3);
        acc.robot_rot_deg.push_back(rotation_angle(st[i].truth.linear() * st[i].reported.linear().transpose()) / kDeg);
        if (!st[i].cam_from_plate) ++acc.lost;
      }
      return solves;
    };

    std::optional<Eigen::Isometry3d> pcc_reference;
    std::optional<Eigen::Isometry3d> pcc_typical;
    std::string pcc_typical_why;
    for (size_t l = 0; l < o.levels.size(); ++l) {
      const sim::KinematicErrorLevel& level = o.levels[l];
      std::mt19937_64 arng(tseed ^ 0x2);  // the same draws at every level
      const sim::ArmModel arm_true = sim::perturbed_arm(nominal, level, arng);
      const bool typical = int(l) == o.typical_level;
      const std::vector<Station> st = stations_for(arm_true, level, mount, typical ? n_max : o.views, 0, nullptr);
      add_solves(level_acc[l], st, size_t(o.views), mount);
      if (typical)
        for (size_t k = 0; k < o.view_counts.size(); ++k)
          add_solves(views_acc[k], st, size_t(o.view_counts[k]), mount);
      // PCC: one image of the fingertips on the plate; no robot pose enters.
      std::mt19937_64 crng(tseed ^ (0x100 + l));
      const sim::Frame pf = sim.render(sim.random_pcc_shot(crng));
      std::optional<Eigen::Isometry3d> est;
      std::string why;
      try {
        est = calibrate_hand_eye(pf.image, s.camera, meas.pattern, gripper, hand_eye).joint.cam_from_gripper;
      } catch (const std::exception& e) {
        why = e.what();
      }
      add(level_acc[l].methods[kPcc], est, pf.truth.shot.cam_from_gripper, why);
      if (l == 0) pcc_reference = est;
      if (typical) pcc_typical = est, pcc_typical_why = why;
    }
    // The N table's PCC column: the typical level's one image, whatever N.
    for (auto& acc : views_acc) add(acc.methods[kPcc], pcc_typical, mount, pcc_typical_why);

    // The on-line part: the mount drifts as each scenario case says.
    for (size_t c = 0; c < online_acc.size() && t < o.online_trials; ++c) {
      OnlineAcc& oa = online_acc[c];
      std::mt19937_64 drng(tseed ^ (0x1000 + c));
      const sim::Disturbance d = sim.draw_disturbance(c, drng);
      const Eigen::Isometry3d drifted = d.cam_new_from_cam * mount;
      oa.displacement_mm.push_back((drifted.translation() - mount.translation()).norm() * 1e3);
      // On-line: one frame, the calibrator started from this trial's PCC calibration.
      const sim::Frame f = sim.render(sim.online_shot(drng(), d));
      if (pcc_reference) {
        online::OnlineCalibrator cal(s.camera, s.gripper_points, s.fingers, *pcc_reference);
        const auto t0 = Clock::now();
        const online::OnlineResult r = cal.process(f.image, 0.0);
        oa.online_ms.push_back(ms_since(t0));
        oa.modes[online::to_string(r.mode)]++;
        add(oa.online, r.measured ? std::optional<Eigen::Isometry3d>(r.cam_from_gripper) : std::nullopt,
            f.truth.shot.cam_from_gripper, r.reason);
      } else {
        add(oa.online, std::nullopt, drifted, "no PCC reference");
      }
      // AX = XB: a full recalibration at the typical level, the plan's first N poses again.
      const sim::KinematicErrorLevel& level = o.levels[size_t(o.typical_level)];
      std::mt19937_64 arng(tseed ^ 0x2);
      const sim::ArmModel arm_true = sim::perturbed_arm(nominal, level, arng);
      double measure_ms = 0.0;
      const std::vector<Station> st = stations_for(arm_true, level, drifted, o.views, 0x5eed0000 + c, &measure_ms);
      RowAcc scratch;
      const auto solves = add_solves(scratch, st, size_t(o.views), drifted);
      double slowest = 0.0;
      for (const auto& [name, sv] : solves) slowest = std::max(slowest, sv.ms);
      for (auto& [name, m] : scratch.methods) {
        MethodErrors& dst = oa.axxb[name];
        dst.tcp_mm_per_trial.insert(dst.tcp_mm_per_trial.end(), m.tcp_mm_per_trial.begin(), m.tcp_mm_per_trial.end());
        dst.rot_deg_per_trial.insert(dst.rot_deg_per_trial.end(), m.rot_deg_per_trial.begin(), m.rot_deg_per_trial.end());
        dst.failures += m.failures;
        for (const auto& w : m.failure_reasons)
          if (dst.failure_reasons.size() < 5) dst.failure_reasons.push_back(w);
      }
      oa.compute_ms.push_back(measure_ms + slowest);
      // Robot motion: home, the N poses, each move as long as its largest joint turn, then settling.
      double motion = 0.0;
      sim::ArmJoints prev = q_home;
      for (int i = 0; i < o.views; ++i) {
        motion += (q[size_t(i)] - prev).cwiseAbs().maxCoeff() / o.joint_speed_rad_s + o.settle_s;
        prev = q[size_t(i)];
      }
      oa.motion_s.push_back(motion);
    }
  }

  for (size_t l = 0; l < o.levels.size(); ++l)
    ev.by_level.push_back(make_row(level_acc[l], ev.method_order, o.levels[l].name, o.views));
  for (size_t k = 0; k < o.view_counts.size(); ++k)
    ev.by_views.push_back(
        make_row(views_acc[k], ev.method_order, o.levels[size_t(o.typical_level)].name, o.view_counts[k]));
  for (size_t c = 0; c < online_acc.size(); ++c) {
    OnlineAcc& oa = online_acc[c];
    AxxbOnlineCase oc;
    oc.name = s.cases[c].name;
    double sum = 0.0;
    for (double x : oa.displacement_mm) sum += x;
    oc.tcp_displacement_mm = oa.displacement_mm.empty() ? 0.0 : sum / double(oa.displacement_mm.size());
    oc.online = oa.online;
    oc.online.method = "on-line, one frame";
    finish(oc.online);
    oc.online_ms_median = median(oa.online_ms);
    for (const auto& [mode, n] : oa.modes)
      oc.online_modes += (oc.online_modes.empty() ? "" : ", ") + mode + " " + std::to_string(n);
    for (const auto& name : ev.method_order) {
      auto it = oa.axxb.find(name);
      if (it == oa.axxb.end()) continue;
      it->second.method = name;
      finish(it->second);
      oc.axxb.push_back(it->second);
    }
    double ms = 0.0;
    for (double x : oa.motion_s) ms += x;
    oc.robot_motion_s_mean = oa.motion_s.empty() ? 0.0 : ms / double(oa.motion_s.size());
    oc.axxb_compute_ms_median = median(oa.compute_ms);
    ev.online.push_back(oc);
  }
  ev.render_ms_mean = meas.renders ? meas.render_ms / meas.renders : 0.0;
  ev.measure_ms_mean = meas.renders ? meas.measure_ms / meas.renders : 0.0;
  ev.seconds = ms_since(start) * 1e-3;
  return ev;
}

namespace {

nlohmann::json stats_json(const ErrorStats& s) {
  auto num = [](double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); };
  return {{"n", s.n}, {"mean", num(s.mean)}, {"p95", num(s.p95)}, {"max", num(s.max)}};
}

nlohmann::json method_json(const MethodErrors& m) {
  return {{"method", m.method},
          {"tcp_mm", stats_json(m.tcp_mm)},
          {"rot_deg", stats_json(m.rot_deg)},
          {"failures", m.failures},
          {"failure_reasons", m.failure_reasons}};
}

nlohmann::json row_json(const AxxbRow& r) {
  nlohmann::json m = nlohmann::json::array();
  for (const auto& x : r.methods) m.push_back(method_json(x));
  return {{"level", r.level},
          {"views", r.views},
          {"robot_tcp_mm", stats_json(r.robot_tcp_mm)},
          {"robot_rot_deg", stats_json(r.robot_rot_deg)},
          {"views_lost", r.views_lost},
          {"methods", m}};
}

}  // namespace

nlohmann::json to_json(const AxxbEvaluation& e) {
  const auto& o = e.options;
  nlohmann::json levels = nlohmann::json::array();
  for (const auto& l : o.levels)
    levels.push_back({{"name", l.name},
                      {"joint_offset_deg", l.joint_offset_deg},
                      {"link_length_mm", l.link_length_mm},
                      {"link_twist_deg", l.link_twist_deg},
                      {"encoder_deg", l.encoder_deg}});
  nlohmann::json by_level = nlohmann::json::array(), by_views = nlohmann::json::array(),
                 online = nlohmann::json::array();
  for (const auto& r : e.by_level) by_level.push_back(row_json(r));
  for (const auto& r : e.by_views) by_views.push_back(row_json(r));
  for (const auto& c : e.online) {
    nlohmann::json ax = nlohmann::json::array();
    for (const auto& m : c.axxb) ax.push_back(method_json(m));
    online.push_back({{"case", c.name},
                      {"tcp_displacement_mm", c.tcp_displacement_mm},
                      {"online", method_json(c.online)},
                      {"online_ms_median", c.online_ms_median},
                      {"online_modes", c.online_modes},
                      {"axxb", ax},
                      {"trials", std::min(o.trials, o.online_trials)},
                      {"axxb_views", o.views},
                      {"axxb_robot_motion_s_mean", c.robot_motion_s_mean},
                      {"axxb_compute_ms_median", c.axxb_compute_ms_median},
                      {"axxb_total_s", c.robot_motion_s_mean + 1e-3 * c.axxb_compute_ms_median}});
  }
  return {{"scenario", e.scenario},
          {"mode", "axxb"},
          {"trials", o.trials},
          {"seed", o.seed},
          {"views", o.views},
          {"supersamples", o.supersamples},
          {"view_counts", o.view_counts},
          {"typical_level", o.levels[size_t(o.typical_level)].name},
          {"levels", levels},
          {"settle_s", o.settle_s},
          {"joint_speed_rad_s", o.joint_speed_rad_s},
          {"methods", e.method_order},
          {"by_level", by_level},
          {"by_views", by_views},
          {"online", online},
          {"render_ms_per_view", e.render_ms_mean},
          {"views_redrawn_unreachable", e.views_redrawn},
          {"measure_ms_per_view", e.measure_ms_mean},
          {"seconds", e.seconds}};
}

std::string format_table(const AxxbEvaluation& e) {
  std::ostringstream o;
  char b[512];
  std::snprintf(b, sizeof b,
                "AX = XB against PCC, scenario %s: %d trials, seed %llu; per view %.1f ms rendering, %.1f ms "
                "detection + pose; %.0f s\n",
                e.scenario.c_str(), e.options.trials, (unsigned long long)e.options.seed, e.render_ms_mean,
                e.measure_ms_mean, e.seconds);
  o << b;
  auto rows = [&](const std::vector<AxxbRow>& rs, bool by_level) {
    o << (by_level ? "level            " : "views            ") << " robot TCP mm      |";
    for (const auto& m : e.method_order) {
      std::snprintf(b, sizeof b, " %-17.17s |", m.c_str());
      o << b;
    }
    o << "\n";
    for (const auto& r : rs) {
      if (by_level) std::snprintf(b, sizeof b, "%-17.17s", r.level.c_str());
      else std::snprintf(b, sizeof b, "%-17d", r.views);
      o << b;
      std::snprintf(b, sizeof b, " %7.3f / %7.3f |", r.robot_tcp_mm.mean, r.robot_tcp_mm.p95);
      o << b;
      for (const auto& m : r.methods) {
        std::snprintf(b, sizeof b, " %7.3f / %7.3f |", m.tcp_mm.mean, m.tcp_mm.p95);
        o << b;
      }
      o << "   (TCP mm, mean / p95)\n";
      o << "                                    |";
      for (const auto& m : r.methods) {
        std::snprintf(b, sizeof b, " %7.4f / %7.4f |", m.rot_deg.mean, m.rot_deg.p95);
        o << b;
      }
      o << "   (rotation deg)\n";
    }
  };
  std::snprintf(b, sizeof b, "\nagainst the kinematic error level, N = %d views:\n", e.options.views);
  o << b;
  rows(e.by_level, true);
  std::snprintf(b, sizeof b, "\nagainst N, level %s:\n", e.options.levels[size_t(e.options.typical_level)].name.c_str());
  o << b;
  rows(e.by_views, false);
  for (const auto& c : e.online) {
    std::snprintf(b, sizeof b,
                  "\ndrift %s (TCP moved %.2f mm, %d trials): on-line, one frame: TCP %.4f / %.4f mm, %.4f / %.4f "
                  "deg, %.1f ms (%s)\n  AX = XB, %d new poses: robot %.1f s + compute %.0f ms:",
                  c.name.c_str(), c.tcp_displacement_mm, c.online.tcp_mm.n + c.online.failures, c.online.tcp_mm.mean, c.online.tcp_mm.p95,
                  c.online.rot_deg.mean, c.online.rot_deg.p95, c.online_ms_median, c.online_modes.c_str(),
                  e.options.views, c.robot_motion_s_mean, c.axxb_compute_ms_median);
    o << b;
    for (const auto& m : c.axxb) {
      std::snprintf(b, sizeof b, " %s %.3f mm %.3f deg;", m.method.c_str(), m.tcp_mm.mean, m.rot_deg.mean);
      o << b;
    }
    o << "\n";
  }
  for (const auto* rs : {&e.by_level, &e.by_views})
    for (const auto& r : *rs)
      for (const auto& m : r.methods)
        for (const auto& w : m.failure_reasons) o << "failed: " << r.level << ", " << r.views << " views, " << m.method << ": " << w << "\n";
  return o.str();
}

namespace {

/// One panel: x positions 0..n-1 labelled, log y; mean solid, p95 dashed.
void panel(cv::Mat& img, cv::Rect area, const std::string& title, const std::string& xlabel,
           const std::vector<std::string>& xticks, const std::vector<std::string>& names,
           const std::vector<std::vector<double>>& mean, const std::vector<std::vector<double>>& p95,
           const std::vector<double>& robot) {
  const int L = 70, R = 15, T = 30, B = 50;
  double lo = 1e9, hi = 0.0;
  auto scan = [&](const std::vector<double>& v) {
    for (double x : v)
      if (std::isfinite(x) && x > 0.0) lo = std::min(lo, x), hi = std::max(hi, x);
  };
  for (const auto& v : mean) scan(v);
  for (const auto& v : p95) scan(v);
  scan(robot);
  if (!(hi > 0.0)) lo = 1e-3, hi = 1.0;
  lo = std::pow(10.0, std::floor(std::log10(lo)));
  hi = std::pow(10.0, std::ceil(std::log10(std::max(hi, lo * 10.0))));
  const int n = int(xticks.size());
  auto px = [&](double i, double y) {
    const double fx = n > 1 ? i / (n - 1) : 0.5;
    const double fy = (std::log10(std::max(y, lo)) - std::log10(lo)) / (std::log10(hi) - std::log10(lo));
    return cv::Point(area.x + L + int(fx * (area.width - L - R)), area.y + area.height - B - int(fy * (area.height - T - B)));
  };
  const cv::Scalar black(0, 0, 0), grey(205, 205, 205);
  for (double d = lo; d <= hi * 1.001; d *= 10.0) {
    cv::line(img, px(0, d), px(n - 1, d), grey, 1);
    char s[32];
    std::snprintf(s, sizeof s, "%g", d);
    cv::putText(img, s, px(0, d) + cv::Point(-60, 5), cv::FONT_HERSHEY_SIMPLEX, 0.42, black, 1, cv::LINE_AA);
  }
  for (int i = 0; i < n; ++i) {
    cv::line(img, px(i, lo), px(i, hi), grey, 1);
    int base = 0;
    const cv::Size sz = cv::getTextSize(xticks[size_t(i)], cv::FONT_HERSHEY_SIMPLEX, 0.4, 1, &base);
    cv::putText(img, xticks[size_t(i)], px(i, lo) + cv::Point(-sz.width / 2, 18), cv::FONT_HERSHEY_SIMPLEX, 0.4,
                black, 1, cv::LINE_AA);
  }
  cv::rectangle(img, px(0, hi), px(n - 1, lo), black, 1);
  cv::putText(img, title, cv::Point(area.x + L, area.y + T - 10), cv::FONT_HERSHEY_SIMPLEX, 0.5, black, 1, cv::LINE_AA);
  cv::putText(img, xlabel, cv::Point(area.x + L, area.y + area.height - 12), cv::FONT_HERSHEY_SIMPLEX, 0.45, black,
              1, cv::LINE_AA);
  const cv::Scalar colours[] = {{180, 30, 30}, {30, 30, 200}, {30, 150, 30}, {0, 140, 255},
                                {160, 0, 160}, {120, 120, 0}, {0, 0, 0}};
  auto curve = [&](const std::vector<double>& v, const cv::Scalar& c, bool dashed, int width) {
    for (int i = 0; i + 1 < n; ++i) {
      if (!std::isfinite(v[size_t(i)]) || !std::isfinite(v[size_t(i) + 1])) continue;
      const cv::Point a = px(i, v[size_t(i)]), b = px(i + 1, v[size_t(i) + 1]);
      if (!dashed) {
        cv::line(img, a, b, c, width, cv::LINE_AA);
        continue;
      }
      const double len = cv::norm(b - a);
      for (double s = 0.0; s < len; s += 10.0) {
        const double e = std::min(len, s + 5.0);
        cv::line(img, a + (b - a) * (s / len), a + (b - a) * (e / len), c, 1, cv::LINE_AA);
      }
    }
    for (int i = 0; i < n && !dashed; ++i)
      if (std::isfinite(v[size_t(i)])) cv::circle(img, px(i, v[size_t(i)]), 3, c, -1, cv::LINE_AA);
  };
  if (!robot.empty()) curve(robot, cv::Scalar(150, 150, 150), false, 4);
  for (size_t k = 0; k < names.size(); ++k) {
    curve(mean[k], colours[k % 7], false, 2);
    curve(p95[k], colours[k % 7], true, 1);
  }
}

}  // namespace

cv::Mat plot_axxb(const AxxbEvaluation& e, const std::string& command) {
  const int W = 1300, H = 900, PW = 520, PH = 420;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  const std::vector<std::string>& names = e.method_order;
  auto series = [&](const std::vector<AxxbRow>& rows, bool tcp, bool p95) {
    std::vector<std::vector<double>> out(names.size());
    for (size_t k = 0; k < names.size(); ++k)
      for (const auto& r : rows) {
        double v = std::nan("");
        for (const auto& m : r.methods)
          if (m.method == names[k]) {
            const ErrorStats& st = tcp ? m.tcp_mm : m.rot_deg;
            v = p95 ? st.p95 : st.mean;
          }
        out[k].push_back(v);
      }
    return out;
  };
  std::vector<std::string> level_ticks, view_ticks;
  for (const auto& r : e.by_level) level_ticks.push_back(r.level);
  for (const auto& r : e.by_views) view_ticks.push_back(std::to_string(r.views));
  std::vector<double> robot_level, robot_views;
  for (const auto& r : e.by_level) robot_level.push_back(r.robot_tcp_mm.mean);
  for (const auto& r : e.by_views) robot_views.push_back(r.robot_tcp_mm.mean);
  char t[256];
  std::snprintf(t, sizeof t, "TCP error (mm), N = %d views", e.options.views);
  panel(img, {0, 0, PW, PH}, t, "kinematic error level", level_ticks, names, series(e.by_level, true, false),
        series(e.by_level, true, true), robot_level);
  std::snprintf(t, sizeof t, "rotation error (deg), N = %d views", e.options.views);
  panel(img, {PW, 0, PW, PH}, t, "kinematic error level", level_ticks, names, series(e.by_level, false, false),
        series(e.by_level, false, true), {});
  const std::string lvl = e.options.levels[size_t(e.options.typical_level)].name;
  panel(img, {0, PH, PW, PH}, "TCP error (mm), level " + lvl, "N (robot poses)", view_ticks, names,
        series(e.by_views, true, false), series(e.by_views, true, true), robot_views);
  panel(img, {PW, PH, PW, PH}, "rotation error (deg), level " + lvl, "N (robot poses)", view_ticks, names,
        series(e.by_views, false, false), series(e.by_views, false, true), {});
  const cv::Scalar colours[] = {{180, 30, 30}, {30, 30, 200}, {30, 150, 30}, {0, 140, 255},
                                {160, 0, 160}, {120, 120, 0}, {0, 0, 0}};
  const cv::Scalar black(0, 0, 0);
  int y = 50;
  for (size_t k = 0; k < names.size(); ++k, y += 26) {
    cv::line(img, {2 * PW + 15, y}, {2 * PW + 45, y}, colours[k % 7], 2, cv::LINE_AA);
    cv::putText(img, names[k], {2 * PW + 52, y + 5}, cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1, cv::LINE_AA);
  }
  cv::line(img, {2 * PW + 15, y}, {2 * PW + 45, y}, cv::Scalar(150, 150, 150), 4, cv::LINE_AA);
  cv::putText(img, "robot's own TCP error", {2 * PW + 52, y + 5}, cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1, cv::LINE_AA);
  y += 36;
  for (const char* line : {"solid: mean over the trials", "dashed: 95th percentile"}) {
    cv::putText(img, line, {2 * PW + 15, y}, cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1, cv::LINE_AA);
    y += 22;
  }
  std::snprintf(t, sizeof t, "%d trials, seed %llu", e.options.trials, (unsigned long long)e.options.seed);
  cv::putText(img, t, {2 * PW + 15, y}, cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1, cv::LINE_AA);
  cv::putText(img, command, {15, H - 20}, cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1, cv::LINE_AA);
  return img;
}

}  // namespace selfview::calib

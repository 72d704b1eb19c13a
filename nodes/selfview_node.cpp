#include "selfview_node.h"

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include <cv_bridge/cv_bridge.h>
#include <sensor_msgs/image_encodings.h>

#include "selfview/node/debug_draw.h"
#include "selfview/online/offline.h"
#include "selfview/ros/conversions.h"

namespace selfview {

namespace {

[[noreturn]] void fatal(const std::string& msg) { throw std::runtime_error("selfview: " + msg); }

template <typename T>
T required(const ros::NodeHandle& pnh, const std::string& key) {
  T v;
  if (!pnh.getParam(key, v)) fatal("parameter " + pnh.resolveName(key) + " is required (see config/selfview.yaml)");
  return v;
}

double thread_cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

double quantile(std::deque<double> v, double q) {
  if (v.empty()) return 0.0;
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(i), v.end());
  return v[i];
}

void push(std::deque<double>& d, double v, size_t n = 300) {
  d.push_back(v);
  while (d.size() > n) d.pop_front();
}

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

}  // namespace

SelfViewNode::SelfViewNode(ros::NodeHandle nh, ros::NodeHandle pnh)
    : nh_(nh), pnh_(pnh), aux_pnh_(pnh), it_(pnh), updater_(nh, pnh, pnh.getNamespace()) {
  aux_pnh_.setCallbackQueue(&aux_queue_);

  gripper_frame_ = pnh_.param<std::string>("gripper_frame", "gripper");
  camera_frame_ = pnh_.param<std::string>("camera_frame", "camera_optical_frame");
  source_name_ = pnh_.param<std::string>("source", "sim");
  source_timeout_s_ = pnh_.param("source_timeout_s", 0.5);
  publish_pose_ = pnh_.param("publish_pose", true);
  const double jaw = pnh_.param("jaw_opening_m", 0.0);
  if (jaw > 0.0) jaw_opening_m_ = jaw;

  // --- the simulated camera exports its own calibration files ------------------
  std::optional<Scenario> scenario;
  std::string camera_path = pnh_.param<std::string>("camera_file", "");
  std::string gripper_path = pnh_.param<std::string>("gripper_file", "");
  std::string hand_eye_path = pnh_.param<std::string>("hand_eye_file", "");
  if (source_name_ == "sim") {
    const std::string sc = required<std::string>(pnh_, "sim/scenario");
    try {
      scenario = load_scenario(sc);
    } catch (const std::exception& e) {
      fatal(std::string("sim/scenario: ") + e.what());
    }
    if (camera_path.empty() && gripper_path.empty() && hand_eye_path.empty()) {
      const std::string dir = pnh_.param<std::string>("sim/config_dir", "/tmp/selfview_sim_config");
      const ExportedConfig ex = export_scenario_config(*scenario, dir);
      camera_path = ex.camera;
      gripper_path = ex.gripper;
      hand_eye_path = ex.hand_eye;
      ROS_INFO("selfview: sim: calibration files of scenario '%s' exported to %s", scenario->name.c_str(), dir.c_str());
    }
  }
  if (camera_path.empty()) fatal("parameter " + pnh_.resolveName("camera_file") + " is required");
  if (gripper_path.empty()) fatal("parameter " + pnh_.resolveName("gripper_file") + " is required");
  if (hand_eye_path.empty()) fatal("parameter " + pnh_.resolveName("hand_eye_file") + " is required");
  // The loaders name the file and key of any problem.
  camera_file_ = load_camera_file(camera_path);
  gripper_file_ = load_gripper_file(gripper_path);
  hand_eye_ = load_hand_eye_file(hand_eye_path);
  points_ = hand_eye_.gripper_points.empty() ? nominal_gripper_points(gripper_file_) : hand_eye_.gripper_points;
  save_file_ = pnh_.param<std::string>("save_file", hand_eye_path);

  plate_.rows = pnh_.param("plate/rows", scenario ? scenario->plate.rows : 8);
  plate_.cols = pnh_.param("plate/cols", scenario ? scenario->plate.cols : 8);
  plate_.pitch_m = pnh_.param("plate/pitch_m", scenario ? scenario->plate.pitch_m : 0.01);
  plate_.disc_diameter_m = pnh_.param("plate/disc_diameter_m", scenario ? scenario->plate.disc_diameter_m : 0.005);

  // --- the calibrator: options from the parameters (dynamic_reconfigure below) --
  try {
    options_.update_method = online::parse_update_method(pnh_.param<std::string>("update_method", "iterated"));
    options_.recalibration_method =
        online::parse_recalibration_method(pnh_.param<std::string>("recalibration_method", "visp"));
    options_.estimate_jaw_opening = pnh_.param("estimate_jaw_opening", false);
    options_.use_side_lines = pnh_.param("use_side_lines", options_.use_side_lines);
    options_.corners.side_edges = options_.use_side_lines;
    options_.validate();
    calibrator_ = std::make_unique<online::OnlineCalibrator>(camera_file_.camera, points_, gripper_file_.fingers,
                                                             hand_eye_.cam_from_gripper, options_);
  } catch (const std::invalid_argument& e) {
    fatal(std::string("calibrator: ") + e.what());
  }

  const std::string log = pnh_.param<std::string>("latency_log", "");
  if (!log.empty()) {
    latency_log_.open(log);
    if (!latency_log_) fatal("latency_log: cannot write " + log);
    latency_log_ << "stamp_s,latency_ms,process_ms,cpu_ms,mode,measured\n";
  }

  // --- the source ------------------------------------------------------------
  try {
    if (source_name_ == "sim") {
      SimSourceParams sp;
      sp.scenario = *scenario;
      sp.timeline = node::load_sim_timeline(required<std::string>(pnh_, "sim/timeline"));
      sp.fps = pnh_.param("sim/fps", 30.0);
      sp.options.supersamples = pnh_.param("sim/supersamples", 34);
      sp.options.seed = static_cast<std::uint64_t>(pnh_.param("sim/seed", 1));
      sp.gripper_frame = gripper_frame_;
      sp.truth_frame = pnh_.param<std::string>("sim/truth_frame", camera_frame_ + "_truth");
      if (!(sp.fps > 0.0 && sp.fps <= 1000.0)) fatal("sim/fps must be in (0, 1000]");
      source_ = make_sim_source(std::move(sp), pnh_);
    } else if (source_name_ == "v4l2") {
      v4l2::GrabberOptions g;
      g.device = pnh_.param<std::string>("v4l2/device", "/dev/video0");
      g.width = pnh_.param("v4l2/width", camera_file_.camera.width);
      g.height = pnh_.param("v4l2/height", camera_file_.camera.height);
      g.pixel_format = v4l2::parse_pixel_format(pnh_.param<std::string>("v4l2/pixel_format", "GREY"));
      g.fps = pnh_.param("v4l2/fps", 30.0);
      g.buffers = pnh_.param("v4l2/buffers", 4);
      g.timeout_ms = pnh_.param("v4l2/timeout_ms", 1000);
      source_ = make_v4l2_source(g);
    } else if (source_name_ == "topic") {
      source_ = make_topic_source(nh_, pnh_.param<std::string>("topic/image", "image_raw"),
                                  pnh_.param<std::string>("topic/transport", "raw"));
    } else {
      fatal("parameter " + pnh_.resolveName("source") + ": '" + source_name_ + "' is not one of sim, v4l2, topic");
    }
  } catch (const std::invalid_argument& e) {
    fatal(e.what());
  }
  // --- outputs ---------------------------------------------------------------
  pose_pub_ = pnh_.advertise<geometry_msgs::PoseWithCovarianceStamped>("pose", 10);
  debug_pub_ = it_.advertise("debug_image", 1);

  updater_.setHardwareID("selfview/" + source_name_);
  updater_.add("selfview", this, &SelfViewNode::diagnose);
  reconf_ = std::make_unique<dynamic_reconfigure::Server<SelfviewConfig>>(reconf_mutex_, aux_pnh_);
  reconf_->setCallback([this](SelfviewConfig& c, uint32_t level) { reconfigure(c, level); });
  srv_offline_ = aux_pnh_.advertiseService("calibrate_offline", &SelfViewNode::srv_calibrate_offline, this);
  srv_save_ = aux_pnh_.advertiseService("save", &SelfViewNode::srv_save, this);
  srv_reset_ = aux_pnh_.advertiseService("reset", &SelfViewNode::srv_reset, this);
  diag_timer_ = aux_pnh_.createWallTimer(ros::WallDuration(pnh_.param("diagnostic_interval_s", 0.5)),
                                         [this](const ros::WallTimerEvent&) { updater_.force_update(); });
  aux_spinner_ = std::make_unique<ros::AsyncSpinner>(1, &aux_queue_);
  aux_spinner_->start();

  ROS_INFO("selfview: %s -> tf %s -> %s", source_->describe().c_str(), gripper_frame_.c_str(), camera_frame_.c_str());
  source_->start([this](const SourceFrame& f) { on_frame(f); });
}

SelfViewNode::~SelfViewNode() {
  if (source_) source_->stop();
  if (aux_spinner_) aux_spinner_->stop();
}

void SelfViewNode::on_frame(const SourceFrame& f) {
  const double cpu0 = thread_cpu_s();
  const auto w0 = std::chrono::steady_clock::now();
  std::unique_lock<std::mutex> lock(mutex_);
  ++frames_;
  push(frame_times_, ros::WallTime::now().toSec());
  last_frame_wall_ = ros::WallTime::now();
  any_frame_ = true;

  if (offline_pending_ && (f.parked || !offline_wants_parked_)) {
    // ~calibrate_offline: this frame shows the gripper parked on the plate.
    offline_pending_ = false;
    const auto pcc = online::calibrate_pcc_image(camera_file_.camera, plate_, points_, gripper_file_.fingers, f.grey,
                                                 calibrator_->estimate());
    if (pcc.ok) {
      calibrator_->set_reference(pcc.cam_from_gripper);
      hand_eye_.cam_from_gripper = pcc.cam_from_gripper;
      hand_eye_.method = "pcc_image";
      offline_ok_ = true;
      offline_answer_ = "PCC from " + std::to_string(pcc.corners) + " corners, plate from " +
                        std::to_string(pcc.discs) + " discs (" + fmt("%.3f", pcc.plate_rms_px) + " px rms)";
    } else {
      offline_ok_ = false;
      offline_answer_ = "PCC solve failed: " + pcc.reason;
    }
    offline_cv_.notify_all();
    return;  // no on-line estimate from a parked frame
  }
  if (f.parked) return;

  online::OnlineResult r;
  try {
    r = calibrator_->process(f.grey, f.stamp.toSec(), jaw_opening_m_);
  } catch (const std::exception& e) {
    ROS_ERROR_THROTTLE(5.0, "selfview: frame rejected: %s", e.what());
    return;
  }
  last_ = r;
  have_result_ = true;
  if (r.measured) {
    // Only a transform measured from this frame is ever sent.
    tf_.sendTransform(
        ros_conv::to_transform_msg(r.cam_from_gripper.inverse(), f.stamp, gripper_frame_, camera_frame_));
    ++tfs_;
    push(tf_times_, ros::WallTime::now().toSec());
    const double latency_ms = (ros::Time::now() - f.stamp).toSec() * 1e3;
    push(latencies_ms_, latency_ms);
    if (publish_pose_ && pose_pub_.getNumSubscribers() > 0)
      pose_pub_.publish(ros_conv::to_pose_msg(r.cam_from_gripper, r.covariance, f.stamp, gripper_frame_));
  }
  if (debug_pub_.getNumSubscribers() > 0) publish_debug(f, r);
  const double process_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - w0).count();
  push(process_ms_, process_ms);
  const double cpu = thread_cpu_s() - cpu0;
  cpu_s_ += cpu;
  if (latency_log_.is_open())
    latency_log_ << fmt("%.6f", f.stamp.toSec()) << ","
                 << (r.measured ? fmt("%.4f", latencies_ms_.back()) : std::string("nan")) << ","
                 << fmt("%.4f", process_ms) << "," << fmt("%.4f", cpu * 1e3) << "," << online::to_string(r.mode)
                 << "," << (r.measured ? 1 : 0) << "\n";
}

void SelfViewNode::publish_debug(const SourceFrame& f, const online::OnlineResult& r) {
  std::vector<std::string> lines = {
      std::string("mode ") + online::to_string(r.mode) + (r.stale ? " (stale)" : ""),
      "delta " + fmt("%.3f deg", r.delta_deg) + "  d " + fmt("%.3f mm", r.d_mm),
      "corners " + std::to_string(r.corners_used) + "  residual " + fmt("%.3f px", r.residual_px),
  };
  if (!r.reason.empty()) lines.push_back(r.reason);
  const cv::Mat img =
      node::draw_debug_image(f.grey, camera_file_.camera, points_, r.cam_from_gripper, r.corners, lines);
  std_msgs::Header h;
  h.stamp = f.stamp;
  h.frame_id = camera_frame_;
  debug_pub_.publish(cv_bridge::CvImage(h, sensor_msgs::image_encodings::BGR8, img).toImageMsg());
}

void SelfViewNode::diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat) {
  std::lock_guard<std::mutex> lock(mutex_);
  const double now = ros::WallTime::now().toSec();
  auto rate = [now](const std::deque<double>& t) {
    int n = 0;
    for (double x : t) n += (now - x <= 2.0) ? 1 : 0;
    return n / 2.0;
  };
  const double age = any_frame_ ? (ros::WallTime::now() - last_frame_wall_).toSec() : -1.0;
  stat.add("source", source_->describe());
  stat.add("frame rate (Hz)", fmt("%.1f", rate(frame_times_)));
  stat.add("tf rate (Hz)", fmt("%.1f", rate(tf_times_)));
  stat.add("latency median (ms)", fmt("%.3f", quantile(latencies_ms_, 0.5)));
  stat.add("latency p99 (ms)", fmt("%.3f", quantile(latencies_ms_, 0.99)));
  stat.add("process median (ms)", fmt("%.3f", quantile(process_ms_, 0.5)));
  stat.add("frames", frames_);
  stat.add("tf sent", tfs_);
  stat.add("last frame age (s)", fmt("%.3f", age));
  if (have_result_) {
    stat.add("mode", online::to_string(last_.mode));
    stat.add("delta (deg)", fmt("%.4f", last_.delta_deg));
    stat.add("d (mm)", fmt("%.4f", last_.d_mm));
    stat.add("corners used", last_.corners_used);
    stat.add("residual (px)", fmt("%.4f", last_.residual_px));
    stat.add("stale", last_.stale ? "true" : "false");
    stat.add("reason", last_.reason);
  }
  if (!any_frame_) {
    stat.summary(diagnostic_msgs::DiagnosticStatus::ERROR, "no frame from the source yet");
  } else if (age > source_timeout_s_) {
    stat.summary(diagnostic_msgs::DiagnosticStatus::ERROR,
                 "source stopped: no frame for " + fmt("%.1f s", age) + "; no tf is sent");
  } else if (have_result_ && last_.mode == online::OnlineMode::kLost) {
    stat.summary(diagnostic_msgs::DiagnosticStatus::ERROR, "lost: " + last_.reason);
  } else if (have_result_ && (!last_.measured || last_.stale)) {
    stat.summary(diagnostic_msgs::DiagnosticStatus::WARN,
                 std::string(online::to_string(last_.mode)) + (last_.stale ? " (stale)" : "") + ": " + last_.reason);
  } else {
    stat.summary(diagnostic_msgs::DiagnosticStatus::OK,
                 std::string(have_result_ ? online::to_string(last_.mode) : "starting") + ", delta " +
                     fmt("%.3f deg", last_.delta_deg) + ", d " + fmt("%.3f mm", last_.d_mm));
  }
}

void SelfViewNode::reconfigure(SelfviewConfig& c, uint32_t) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!reconfigured_) {
    // First call (start-up): a setting not given as a parameter keeps the
    // calibrator's default (OnlineOptions is the one place defaults live),
    // not the .cfg file's copy of it.
    reconfigured_ = true;
    const online::OnlineOptions d = options_;
    auto keep = [&](const char* name, auto& field, auto value) {
      if (!pnh_.hasParam(name)) field = value;
    };
    keep("update_limit_deg", c.update_limit_deg, d.update_limit_deg);
    keep("update_limit_mm", c.update_limit_mm, d.update_limit_mm);
    keep("recalibrate_limit_deg", c.recalibrate_limit_deg, d.recalibrate_limit_deg);
    keep("recalibrate_limit_mm", c.recalibrate_limit_mm, d.recalibrate_limit_mm);
    keep("max_prediction_offset_px", c.max_prediction_offset_px, d.max_prediction_offset_px);
    keep("max_reprojection_px", c.max_reprojection_px, d.max_reprojection_px);
    keep("max_residual_px", c.max_residual_px, d.max_residual_px);
    keep("min_corners", c.min_corners, d.min_corners);
    keep("filter", c.filter, d.filter);
    keep("filter_time_constant_s", c.filter_time_constant_s, d.filter_time_constant_s);
    keep("jump_threshold", c.jump_threshold, d.jump_threshold);
    keep("stale_after_s", c.stale_after_s, d.stale_after_s);
    keep("lost_after_s", c.lost_after_s, d.lost_after_s);
    keep("sigma_px", c.sigma_px, d.sigma_px);
  }
  online::OnlineOptions o = options_;
  o.update_limit_deg = c.update_limit_deg;
  o.update_limit_mm = c.update_limit_mm;
  o.recalibrate_limit_deg = c.recalibrate_limit_deg;
  o.recalibrate_limit_mm = c.recalibrate_limit_mm;
  o.max_prediction_offset_px = c.max_prediction_offset_px;
  o.max_reprojection_px = c.max_reprojection_px;
  o.max_residual_px = c.max_residual_px;
  o.min_corners = c.min_corners;
  o.filter = c.filter;
  o.filter_time_constant_s = c.filter_time_constant_s;
  o.jump_threshold = c.jump_threshold;
  o.stale_after_s = c.stale_after_s;
  o.lost_after_s = c.lost_after_s;
  o.sigma_px = c.sigma_px;
  try {
    if (calibrator_) calibrator_->set_options(o);
    options_ = o;
  } catch (const std::invalid_argument& e) {
    ROS_ERROR("selfview: reconfigure refused: %s (keeping the previous settings)", e.what());
    // Report what is in force, not what was asked.
    c.update_limit_deg = options_.update_limit_deg;
    c.update_limit_mm = options_.update_limit_mm;
    c.recalibrate_limit_deg = options_.recalibrate_limit_deg;
    c.recalibrate_limit_mm = options_.recalibrate_limit_mm;
    c.max_prediction_offset_px = options_.max_prediction_offset_px;
    c.max_reprojection_px = options_.max_reprojection_px;
    c.max_residual_px = options_.max_residual_px;
    c.min_corners = options_.min_corners;
    c.filter = options_.filter;
    c.filter_time_constant_s = options_.filter_time_constant_s;
    c.jump_threshold = options_.jump_threshold;
    c.stale_after_s = options_.stale_after_s;
    c.lost_after_s = options_.lost_after_s;
    c.sigma_px = options_.sigma_px;
  }
}

bool SelfViewNode::srv_calibrate_offline(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
  std::unique_lock<std::mutex> lock(mutex_);
  offline_pending_ = true;
  offline_answer_.reset();
  // The simulated robot parks the gripper for one frame: wait for that frame.
  offline_wants_parked_ = source_->request_parked_frame();
  const double timeout = pnh_.param("offline_timeout_s", 5.0);
  if (!offline_cv_.wait_for(lock, std::chrono::duration<double>(timeout), [this] { return offline_answer_.has_value(); })) {
    offline_pending_ = false;
    res.success = false;
    res.message = "no frame within " + fmt("%.1f s", timeout);
    return true;
  }
  res.success = offline_ok_;
  res.message = *offline_answer_;
  ROS_INFO("selfview: calibrate_offline: %s", res.message.c_str());
  return true;
}

bool SelfViewNode::srv_save(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
  HandEyeFile f;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    f = hand_eye_;
    f.cam_from_gripper = calibrator_->estimate();
    if (have_result_) {
      f.covariance = last_.covariance;
      f.tcp_covariance_m2 = last_.tcp_covariance;
      f.rms_px = last_.residual_px;
    }
    f.method = "online";
    f.source = "selfview node (" + source_name_ + "), ~save";
    f.gripper_points = points_;
  }
  try {
    save_hand_eye_file(save_file_, f);  // atomic: a failed save leaves the old file
    res.success = true;
    res.message = "wrote " + save_file_;
  } catch (const std::exception& e) {
    res.success = false;
    res.message = e.what();
  }
  return true;
}

bool SelfViewNode::srv_reset(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
  std::lock_guard<std::mutex> lock(mutex_);
  calibrator_->reset();
  res.success = true;
  res.message = "back to the off-line calibration";
  return true;
}

}  // namespace selfview

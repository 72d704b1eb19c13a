#include "selfview_node.h"

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include <camera_info_manager/camera_info_manager.h>
#include <cv_bridge/cv_bridge.h>
#include <ros/master.h>
#include <sensor_msgs/image_encodings.h>

#include "selfview/node/camera_info.h"
#include "selfview/node/debug_draw.h"
#include "selfview/online/offline.h"
#include "selfview/online/options_file.h"
#include "selfview/ros/camera_info.h"
#include "selfview/ros/conversions.h"

namespace selfview {

static_assert(selfview::Status::STARTUP == static_cast<int>(node::TfState::kStartup) &&
                  selfview::Status::UPDATE == static_cast<int>(node::TfState::kUpdate) &&
                  selfview::Status::RECALIBRATE == static_cast<int>(node::TfState::kRecalibrate) &&
                  selfview::Status::HOLD == static_cast<int>(node::TfState::kHold) &&
                  selfview::Status::STALE == static_cast<int>(node::TfState::kStale) &&
                  selfview::Status::LOST == static_cast<int>(node::TfState::kLost),
              "msg/Status.msg's constants are node::TfState's values");

namespace {

[[noreturn]] void fatal(const std::string& msg) { throw std::runtime_error("selfview: " + msg); }

// The calibration a camera_info_url names, read by camera_info_manager (its messages name what failed)
// and fitted to the kappa model (node/camera_info.h). The manager is let go at once: its
// set_camera_info service is the camera driver's to offer, not the node's.
CameraFile camera_file_from_url(const ros::NodeHandle& pnh, const std::string& url) {
  const std::string where = "parameter " + pnh.resolveName("camera_info_url") + " '" + url + "'";
  sensor_msgs::CameraInfo msg;
  {
    camera_info_manager::CameraInfoManager manager(ros::NodeHandle(pnh, "camera_info_url"),
                                                   pnh.param<std::string>("camera_name", "camera"));
    if (!manager.validateURL(url)) fatal(where + ": not a URL camera_info_manager reads (file://, package://)");
    if (!manager.loadCameraInfo(url)) fatal(where + ": could not be read (camera_info_manager's warning above names why)");
    msg = manager.getCameraInfo();
  }
  calib::CameraInfo info;
  try {
    info = ros_conv::from_camera_info_msg(msg);
  } catch (const std::exception& e) {
    fatal(where + ": not a camera calibration: " + e.what());
  }
  try {
    return node::camera_file_from_camera_info(info, where);
  } catch (const std::invalid_argument& e) {
    fatal(e.what());
  }
}

template <typename T>
T required(const ros::NodeHandle& pnh, const std::string& key) {
  T v;
  if (!pnh.getParam(key, v)) fatal("parameter " + pnh.resolveName(key) + " is required (see config/selfview.yaml)");
  return v;
}

// A parameter under its usb_cam name (`name`) or its older selfview name (`old_name`, still read: a
// value set there was set on purpose, since config/selfview.yaml no longer sets it).
template <typename T>
T param_alias(const ros::NodeHandle& pnh, const std::string& name, const std::string& old_name, const T& def) {
  T v{}, o{};
  const bool has_new = pnh.getParam(name, v), has_old = pnh.getParam(old_name, o);
  if (has_old) {
    ROS_WARN("selfview: parameter %s is the older name of %s (usb_cam's); it is used", pnh.resolveName(old_name).c_str(),
             pnh.resolveName(name).c_str());
    return o;
  }
  return has_new ? v : def;
}

// topic/camera_info: true, false or auto (the camera_info topic beside `image` is advertised at start).
bool use_camera_info(const ros::NodeHandle& nh, const ros::NodeHandle& pnh, const std::string& image) {
  std::string mode = "auto";
  bool b = false;
  if (pnh.getParam("topic/camera_info", b)) return b;
  pnh.getParam("topic/camera_info", mode);
  if (mode == "true") return true;
  if (mode == "false") return false;
  if (mode != "auto")
    fatal("parameter " + pnh.resolveName("topic/camera_info") + ": '" + mode + "' is not one of true, false, auto");
  const std::string info = image_transport::getCameraInfoTopic(nh.resolveName(image));
  ros::master::V_TopicInfo topics;
  ros::master::getTopics(topics);
  for (const auto& t : topics)
    if (t.name == info) return true;
  return false;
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

double wall_now() { return ros::WallTime::now().toSec(); }

// The settings dynamic_reconfigure serves (cfg/Selfview.cfg): one name for
// the parameter, the .cfg entry and the OnlineOptions field.
struct DoubleSetting {
  const char* name;
  double online::OnlineOptions::*field;
  double SelfviewConfig::*config;
};
const DoubleSetting kDoubles[] = {
    {"update_limit_deg", &online::OnlineOptions::update_limit_deg, &SelfviewConfig::update_limit_deg},
    {"update_limit_mm", &online::OnlineOptions::update_limit_mm, &SelfviewConfig::update_limit_mm},
    {"recalibrate_limit_deg", &online::OnlineOptions::recalibrate_limit_deg, &SelfviewConfig::recalibrate_limit_deg},
    {"recalibrate_limit_mm", &online::OnlineOptions::recalibrate_limit_mm, &SelfviewConfig::recalibrate_limit_mm},
    {"max_prediction_offset_px", &online::OnlineOptions::max_prediction_offset_px,
     &SelfviewConfig::max_prediction_offset_px},
    {"max_reprojection_px", &online::OnlineOptions::max_reprojection_px, &SelfviewConfig::max_reprojection_px},
    {"max_residual_px", &online::OnlineOptions::max_residual_px, &SelfviewConfig::max_residual_px},
    {"filter_time_constant_s", &online::OnlineOptions::filter_time_constant_s, &SelfviewConfig::filter_time_constant_s},
    {"jump_threshold", &online::OnlineOptions::jump_threshold, &SelfviewConfig::jump_threshold},
    {"stale_after_s", &online::OnlineOptions::stale_after_s, &SelfviewConfig::stale_after_s},
    {"lost_after_s", &online::OnlineOptions::lost_after_s, &SelfviewConfig::lost_after_s},
    {"sigma_px", &online::OnlineOptions::sigma_px, &SelfviewConfig::sigma_px},
};

void to_config(const online::OnlineOptions& o, SelfviewConfig& c) {
  for (const auto& d : kDoubles) c.*d.config = o.*d.field;
  c.min_corners = o.min_corners;
  c.filter = o.filter;
}

void from_config(const SelfviewConfig& c, online::OnlineOptions& o) {
  for (const auto& d : kDoubles) o.*d.field = c.*d.config;
  o.min_corners = c.min_corners;
  o.filter = c.filter;
}

}  // namespace

// The options in force: online_file (config/online.yaml) or the calibrator's
// defaults, then every parameter given to the node. They are written back to
// the parameter server before the dynamic_reconfigure server starts, which
// reads them from there: the .cfg defaults never apply.
void SelfViewNode::read_online_options() {
  const std::string file = pnh_.param<std::string>("online_file", "");
  if (!file.empty()) {
    try {
      options_ = online::load_online_options(file);
    } catch (const std::exception& e) {
      fatal(std::string("online_file: ") + e.what());
    }
  }
  for (const auto& d : kDoubles) pnh_.getParam(d.name, options_.*d.field);
  pnh_.getParam("min_corners", options_.min_corners);
  pnh_.getParam("filter", options_.filter);
  options_.update_method =
      online::parse_update_method(pnh_.param<std::string>("update_method", online::to_string(options_.update_method)));
  options_.recalibration_method = online::parse_recalibration_method(
      pnh_.param<std::string>("recalibration_method", online::to_string(options_.recalibration_method)));
  pnh_.getParam("estimate_jaw_opening", options_.estimate_jaw_opening);
  pnh_.getParam("use_side_lines", options_.use_side_lines);
  pnh_.getParam("weigh_corners_by_covariance", options_.weigh_corners_by_covariance);
  options_.corners.side_edges = options_.use_side_lines;
  options_.validate();
  for (const auto& d : kDoubles) pnh_.setParam(d.name, options_.*d.field);
  pnh_.setParam("min_corners", options_.min_corners);
  pnh_.setParam("filter", options_.filter);
}

SelfViewNode::SelfViewNode(ros::NodeHandle nh, ros::NodeHandle pnh)
    : nh_(nh), pnh_(pnh), aux_pnh_(pnh), offline_pnh_(pnh), it_(pnh), updater_(nh, pnh, pnh.getNamespace()) {
  aux_pnh_.setCallbackQueue(&aux_queue_);
  offline_pnh_.setCallbackQueue(&offline_queue_);

  gripper_frame_ = pnh_.param<std::string>("gripper_frame", "gripper");
  camera_frame_ = pnh_.param<std::string>("camera_frame", "camera_optical_frame");
  source_name_ = pnh_.param<std::string>("source", "sim");
  source_timeout_s_ = pnh_.param("source_timeout_s", 0.5);
  publish_pose_ = pnh_.param("publish_pose", true);
  camera_root_frame_ = pnh_.param<std::string>("camera_root_frame", "");
  hold_tf_rate_hz_ = pnh_.param("hold_tf_rate_hz", 10.0);
  if (!(hold_tf_rate_hz_ >= 0.0 && hold_tf_rate_hz_ <= 1000.0))
    fatal("parameter " + pnh_.resolveName("hold_tf_rate_hz") + " must be in [0, 1000]");
  if (camera_root_frame_ == camera_frame_ || camera_root_frame_ == gripper_frame_)
    fatal("parameter " + pnh_.resolveName("camera_root_frame") + ": '" + camera_root_frame_ +
          "' must differ from camera_frame and gripper_frame");
  const double jaw = pnh_.param("jaw_opening_m", 0.0);
  if (jaw > 0.0) jaw_opening_m_ = jaw;

  // --- the simulated camera exports its own calibration files ------------------
  std::optional<Scenario> scenario;
  std::string camera_path = pnh_.param<std::string>("camera_file", "");
  // usb_cam's camera_info_url (file://, package://, as camera_info_manager resolves it): the camera's
  // ROS calibration, in place of camera_file.
  const std::string info_url = pnh_.param<std::string>("camera_info_url", "");
  if (!info_url.empty() && !camera_path.empty())
    fatal("parameters " + pnh_.resolveName("camera_file") + " and " + pnh_.resolveName("camera_info_url") +
          " are both set: give one");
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
  if (camera_path.empty() && info_url.empty())
    fatal("parameter " + pnh_.resolveName("camera_file") + " (or " + pnh_.resolveName("camera_info_url") +
          ") is required");
  if (gripper_path.empty()) fatal("parameter " + pnh_.resolveName("gripper_file") + " is required");
  if (hand_eye_path.empty()) fatal("parameter " + pnh_.resolveName("hand_eye_file") + " is required");
  // The loaders name the file and key of any problem.
  camera_file_ = info_url.empty() ? load_camera_file(camera_path) : camera_file_from_url(pnh_, info_url);
  camera_model_param_ = info_url.empty() ? "camera_file" : "camera_info_url";
  if (!info_url.empty()) ROS_INFO("selfview: camera model from %s", camera_file_.source.c_str());
  gripper_file_ = load_gripper_file(gripper_path);
  hand_eye_ = load_hand_eye_file(hand_eye_path);
  points_ = hand_eye_.gripper_points.empty() ? nominal_gripper_points(gripper_file_) : hand_eye_.gripper_points;
  // The hand-eye result belongs to its camera (the single-image calibration
  // takes f and kappa from the PCC image): as `selfview track`, use it.
  camera_ = hand_eye_.camera ? *hand_eye_.camera : camera_file_.camera;
  if (hand_eye_.camera) ROS_INFO("selfview: camera model from %s (its camera key)", hand_eye_path.c_str());
  try {
    save_file_ = node::save_target(hand_eye_path, pnh_.param<std::string>("save_file", ""));
  } catch (const std::invalid_argument& e) {
    fatal("parameter " + pnh_.resolveName("save_file") + ": " + e.what());
  }

  plate_.rows = pnh_.param("plate/rows", scenario ? scenario->plate.rows : 8);
  plate_.cols = pnh_.param("plate/cols", scenario ? scenario->plate.cols : 8);
  plate_.pitch_m = pnh_.param("plate/pitch_m", scenario ? scenario->plate.pitch_m : 0.01);
  plate_.disc_diameter_m = pnh_.param("plate/disc_diameter_m", scenario ? scenario->plate.disc_diameter_m : 0.005);
  plate_error_ = node::plate_refusal(plate_);
  if (!plate_error_.empty()) ROS_ERROR("selfview: %s: ~calibrate_offline will refuse", plate_error_.c_str());
  offline_timeout_s_ = pnh_.param("offline_timeout_s", 5.0);
  pcc_gate_.min_corners = pnh_.param("offline/min_corners", pcc_gate_.min_corners);
  pcc_gate_.max_plate_rms_px = pnh_.param("offline/max_plate_rms_px", pcc_gate_.max_plate_rms_px);
  pcc_gate_.max_change_deg = pnh_.param("offline/max_change_deg", pcc_gate_.max_change_deg);
  pcc_gate_.max_change_mm = pnh_.param("offline/max_change_mm", pcc_gate_.max_change_mm);
  stamps_ = node::StampGuard(pnh_.param("max_future_stamp_s", 0.5));

  // --- the calibrator: options from the parameters (dynamic_reconfigure below) --
  try {
    read_online_options();
    calibrator_ = std::make_unique<online::OnlineCalibrator>(camera_, points_, gripper_file_.fingers,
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
      // usb_cam's names; the older v4l2/* ones are still read.
      g.device = param_alias<std::string>(pnh_, "video_device", "v4l2/device", "/dev/video0");
      g.width = param_alias(pnh_, "image_width", "v4l2/width", camera_.width);
      g.height = param_alias(pnh_, "image_height", "v4l2/height", camera_.height);
      if (g.width != camera_.width || g.height != camera_.height)
        fatal("parameters " +
              (pnh_.hasParam("v4l2/width") ? pnh_.resolveName("v4l2/width") + ", " + pnh_.resolveName("v4l2/height")
                                           : pnh_.resolveName("image_width") + ", " + pnh_.resolveName("image_height")) +
              ": " + std::to_string(g.width) + "x" +
              std::to_string(g.height) + " is not the calibrated size " + std::to_string(camera_.width) + "x" +
              std::to_string(camera_.height) + " of " + camera_path);
      g.pixel_format =
          v4l2::parse_pixel_format(param_alias<std::string>(pnh_, "pixel_format", "v4l2/pixel_format", "YUYV"));
      g.fps = param_alias(pnh_, "framerate", "v4l2/fps", 30.0);
      g.buffers = pnh_.param("v4l2/buffers", 4);
      g.timeout_ms = pnh_.param("v4l2/timeout_ms", 1000);
      source_ = make_v4l2_source(g);
    } else if (source_name_ == "topic") {
      const std::string image = pnh_.param<std::string>("topic/image", "image_raw");
      source_ = make_topic_source(nh_, image, pnh_.param<std::string>("topic/transport", "raw"),
                                  use_camera_info(nh_, pnh_, image));
    } else {
      fatal("parameter " + pnh_.resolveName("source") + ": '" + source_name_ + "' is not one of sim, v4l2, topic");
    }
  } catch (const std::invalid_argument& e) {
    fatal(e.what());
  }
  // --- outputs ---------------------------------------------------------------
  pose_pub_ = pnh_.advertise<geometry_msgs::PoseWithCovarianceStamped>("pose", 10);
  status_pub_ = pnh_.advertise<selfview::Status>("status", 10);
  debug_pub_ = it_.advertise("debug_image", 1);
  // ~camera_info, the sibling of ~debug_image (image_transport's naming): latched, and again with
  // each debug image.
  camera_info_pub_ = pnh_.advertise<sensor_msgs::CameraInfo>("camera_info", 1, true);
  camera_info_msg_ = ros_conv::to_camera_info_msg(node::camera_info_of(camera_));
  camera_info_msg_.header.stamp = ros::Time::now();
  camera_info_msg_.header.frame_id = camera_frame_;
  camera_info_pub_.publish(camera_info_msg_);
  if (!camera_root_frame_.empty()) {
    tf_buffer_ = std::make_unique<tf2_ros::Buffer>();
    tf_listener_ = std::make_unique<tf2_ros::TransformListener>(*tf_buffer_, nh_, true);
  }

  updater_.setHardwareID("selfview/" + source_name_);
  updater_.add("selfview", this, &SelfViewNode::diagnose);
  // The server reads the parameters read_online_options() wrote: what is in force.
  reconf_ = std::make_unique<dynamic_reconfigure::Server<SelfviewConfig>>(reconf_mutex_, aux_pnh_);
  reconf_->setCallback([this](SelfviewConfig& c, uint32_t level) { reconfigure(c, level); });
  srv_offline_ = offline_pnh_.advertiseService("calibrate_offline", &SelfViewNode::srv_calibrate_offline, this);
  srv_offline_pcc_ =
      offline_pnh_.advertiseService("calibrate_offline_pcc", &SelfViewNode::srv_calibrate_offline_pcc, this);
  srv_save_ = aux_pnh_.advertiseService("save", &SelfViewNode::srv_save, this);
  srv_reset_ = aux_pnh_.advertiseService("reset", &SelfViewNode::srv_reset, this);
  diag_timer_ = aux_pnh_.createWallTimer(ros::WallDuration(pnh_.param("diagnostic_interval_s", 0.5)),
                                         [this](const ros::WallTimerEvent&) { updater_.force_update(); });
  // Health counts from here (as after ~reset). Set before the spinners start: from then on the
  // services and diagnostics read it on their threads, under mutex_.
  last_measured_wall_ = wall_now();
  // The reference, at once: a consumer has a transform before the first measured frame
  // (hold_tf_rate_hz 0: measured transforms only).
  held_gripper_from_cam_ = hand_eye_.cam_from_gripper.inverse();
  if (hold_tf_rate_hz_ > 0.0) {
    std::lock_guard<std::mutex> lock(mutex_);
    send_tf(held_gripper_from_cam_, ros::Time::now(), node::TfState::kStartup, false);
  }
  if (hold_tf_rate_hz_ > 0.0)
    hold_timer_ = aux_pnh_.createWallTimer(ros::WallDuration(0.5 / hold_tf_rate_hz_),
                                           [this](const ros::WallTimerEvent&) { resend_held(); });
  aux_spinner_ = std::make_unique<ros::AsyncSpinner>(1, &aux_queue_);
  aux_spinner_->start();
  offline_spinner_ = std::make_unique<ros::AsyncSpinner>(1, &offline_queue_);
  offline_spinner_->start();

  ROS_INFO("selfview: %s -> tf %s -> %s", source_->describe().c_str(), gripper_frame_.c_str(), camera_frame_.c_str());
  source_->start([this](const SourceFrame& f) { on_frame(f); });
}

SelfViewNode::~SelfViewNode() {
  if (source_) source_->stop();
  if (offline_spinner_) offline_spinner_->stop();
  if (aux_spinner_) aux_spinner_->stop();
}

void SelfViewNode::on_frame(const SourceFrame& f) {
  std::unique_lock<std::mutex> lock(mutex_);
  try {
    process_frame(f);
  } catch (const std::exception& e) {
    // Nothing a frame carries may end the source's thread (std::terminate).
    refuse(std::string("frame processing failed: ") + e.what());
  }
}

void SelfViewNode::refuse(const std::string& why) {
  ++refused_;
  last_frame_refused_ = true;
  last_refusal_ = why;
  ROS_WARN_THROTTLE(2.0, "selfview: frame refused: %s", why.c_str());
}

void SelfViewNode::process_frame(const SourceFrame& f) {
  const double cpu0 = thread_cpu_s();
  const auto w0 = std::chrono::steady_clock::now();
  ++frames_;
  push(frame_times_, wall_now());
  last_frame_wall_ = ros::WallTime::now();
  any_frame_ = true;

  if (!f.refused.empty()) return refuse(f.refused);
  const node::StampVerdict sv = stamps_.check(f.stamp.toSec(), ros::Time::now().toSec());
  if (sv != node::StampVerdict::kOk)
    return refuse(std::string(node::to_string(sv)) + " (" + fmt("%.6f", f.stamp.toSec()) + " s)");
  const std::string size = node::frame_refusal(f.grey.cols, f.grey.rows, f.grey.channels(),
                                               f.grey.depth() == CV_8U ? 8 : 16, camera_.width, camera_.height);
  if (!size.empty()) return refuse(size);
  if (f.info) {
    const std::string info_size = node::camera_info_size_refusal(*f.info, camera_);
    if (!info_size.empty()) return refuse(info_size);
    if (!camera_info_checked_) check_camera_info(*f.info);
  }
  last_frame_refused_ = false;

  if (offline_pending_ && (f.parked || !offline_wants_parked_)) return offline_frame(f);
  if (f.parked) return;

  const online::OnlineResult r = calibrator_->process(f.grey, f.stamp.toSec(), jaw_opening_m_);
  last_ = r;
  have_result_ = true;
  last_decision_ = node::decide_frame(r);
  last_published_ = last_decision_.publish;
  if (last_decision_.unverified) ++unverified_;
  if (last_decision_.publish) {
    // A transform measured and checked in this frame, with its stamp.
    last_measured_wall_ = wall_now();
    measured_since_start_ = true;
    held_gripper_from_cam_ = r.cam_from_gripper.inverse();
    send_tf(held_gripper_from_cam_, f.stamp, node::measured_state(r.mode), true);
    const double latency_ms = (ros::Time::now() - f.stamp).toSec() * 1e3;
    push(latencies_ms_, latency_ms);
    if (publish_pose_ && pose_pub_.getNumSubscribers() > 0)
      pose_pub_.publish(ros_conv::to_pose_msg(r.cam_from_gripper, r.covariance, f.stamp, gripper_frame_));
  }
  if (debug_pub_.getNumSubscribers() > 0 && wall_now() >= pcc_shown_until_) publish_debug(f, r);
  const double process_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - w0).count();
  push(process_ms_, process_ms);
  const double cpu = thread_cpu_s() - cpu0;
  cpu_s_ += cpu;
  if (latency_log_.is_open())
    latency_log_ << fmt("%.6f", f.stamp.toSec()) << ","
                 << (last_decision_.publish ? fmt("%.4f", latencies_ms_.back()) : std::string("nan")) << ","
                 << fmt("%.4f", process_ms) << "," << fmt("%.4f", cpu * 1e3) << "," << online::to_string(r.mode)
                 << "," << (last_decision_.publish ? 1 : 0) << "\n";
}

void SelfViewNode::send_tf(const Eigen::Isometry3d& gripper_from_cam, const ros::Time& stamp, node::TfState state,
                           bool measured) {
  geometry_msgs::TransformStamped m;
  bool sent = false;
  if (camera_root_frame_.empty()) {
    m = ros_conv::to_transform_msg(gripper_from_cam, stamp, gripper_frame_, camera_frame_);
    sent = true;
  } else {
    // The driver's root -> camera, the latest there is (it is static in a URDF). Without it
    // nothing is sent: a guess would put the camera in the wrong place.
    try {
      const Eigen::Isometry3d root_from_cam = ros_conv::from_transform_msg(
          tf_buffer_->lookupTransform(camera_root_frame_, camera_frame_, ros::Time(0)));
      m = ros_conv::to_transform_msg(ros_conv::gripper_from_root(gripper_from_cam, root_from_cam), stamp,
                                     gripper_frame_, camera_root_frame_);
      sent = true;
      root_missing_.clear();
    } catch (const tf2::TransformException& e) {
      root_missing_ = "no transform " + camera_root_frame_ + " -> " + camera_frame_ + " (camera_root_frame): " +
                      e.what() + "; nothing sent";
      ROS_WARN_THROTTLE(2.0, "selfview: %s", root_missing_.c_str());
    }
  }
  if (sent) {
    tf_.sendTransform(m);
    ++tfs_;
    push(tf_times_, wall_now());
  }
  last_tf_wall_ = wall_now();
  last_state_ = state;
  last_tf_sent_ = sent;
  selfview::Status st;
  st.header.stamp = stamp;
  st.header.frame_id = gripper_frame_;
  st.state = static_cast<uint8_t>(state);
  st.state_name = node::to_string(state);
  st.measured = measured;
  st.tf_sent = sent;
  st.child_frame = camera_root_frame_.empty() ? camera_frame_ : camera_root_frame_;
  st.since_measurement_s = wall_now() - last_measured_wall_;
  if (have_result_) {
    st.corners_used = last_.corners_used;
    st.residual_px = last_.residual_px;
    st.delta_rad = last_.delta_deg * M_PI / 180.0;
    st.d_m = last_.d_mm * 1e-3;
    st.reason = measured ? std::string() : (last_decision_.why.empty() ? last_.reason : last_decision_.why);
  } else if (!measured) {
    st.reason = "no frame measured yet: the reference of hand_eye_file";
  }
  if (!sent) st.reason = root_missing_;
  status_pub_.publish(st);
}

void SelfViewNode::resend_held() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!node::resend_due(wall_now(), last_tf_wall_, hold_tf_rate_hz_)) return;
  send_tf(held_gripper_from_cam_, ros::Time::now(), node::resent_state(measured_since_start_, health_locked()),
          false);
}

void SelfViewNode::check_camera_info(const calib::CameraInfo& info) {
  camera_info_checked_ = true;
  const node::CameraInfoComparison c = node::compare_camera_info(info, camera_);
  // A tenth of a pixel: well above a re-fit of the same calibration, well below what moves the tf.
  if (!c.compared || c.max_px > 0.1) {
    camera_info_check_ = "disagrees with " + camera_model_param_ + ": " + c.message;
    ROS_WARN("selfview: the camera's camera_info %s; the node uses %s's model", camera_info_check_.c_str(),
             camera_model_param_.c_str());
  } else {
    camera_info_check_ = "agrees with " + camera_model_param_ + " (" + fmt("%.3f px", c.max_px) + ")";
    ROS_INFO("selfview: the camera's camera_info %s", camera_info_check_.c_str());
  }
}

// ~calibrate_offline: a frame that should show the gripper parked on the
// plate. Its PCC result replaces the reference only when it passes the gate;
// otherwise the next frame is tried (the sim parks again) until the service
// times out with the last reason.
void SelfViewNode::offline_frame(const SourceFrame& f) {
  std::string why;
  online::PccImageCalibration pcc;
  try {
    pcc = online::calibrate_pcc_image(camera_, plate_, points_, gripper_file_.fingers, f.grey, calibrator_->estimate(),
                                      detect::offline_corner_options(calibrator_->options().corners));
    why = node::pcc_refusal(pcc, calibrator_->reference(), pcc_gate_);
  } catch (const std::exception& e) {
    why = std::string("PCC solve failed: ") + e.what();
  }
  offline_pcc_ = pcc;
  if (debug_pub_.getNumSubscribers() > 0) {
    std::vector<std::string> lines = {"off-line PCC: " + (why.empty() ? std::string("accepted") : why),
                                      "corners " + std::to_string(pcc.corners) + "  discs " + std::to_string(pcc.discs) +
                                          "  plate rms " + fmt("%.3f px", pcc.plate_rms_px)};
    std_msgs::Header h;
    h.stamp = f.stamp;
    h.frame_id = camera_frame_;
    debug_pub_.publish(cv_bridge::CvImage(h, sensor_msgs::image_encodings::BGR8,
                                          node::draw_pcc_debug_image(f.grey, camera_, plate_, points_, pcc, lines))
                           .toImageMsg());
    pcc_shown_until_ = wall_now() + 3.0;  // long enough to be seen (rviz keeps the last image)
  }
  if (!why.empty()) {
    offline_last_reason_ = why;
    if (offline_wants_parked_) source_->request_parked_frame();
    return;
  }
  offline_pending_ = false;
  calibrator_->set_reference(pcc.cam_from_gripper);
  held_gripper_from_cam_ = pcc.cam_from_gripper.inverse();
  hand_eye_.cam_from_gripper = pcc.cam_from_gripper;
  hand_eye_.method = "pcc_image";
  offline_ok_ = true;
  offline_answer_ = "PCC from " + std::to_string(pcc.corners) + " corners, plate from " + std::to_string(pcc.discs) +
                    " discs (" + fmt("%.3f", pcc.plate_rms_px) + " px rms)";
  offline_cv_.notify_all();
}

void SelfViewNode::publish_debug(const SourceFrame& f, const online::OnlineResult& r) {
  std::vector<std::string> lines = {
      std::string("mode ") + online::to_string(r.mode) + (r.stale ? " (stale)" : ""),
      "delta " + fmt("%.3f deg", r.delta_deg) + "  d " + fmt("%.3f mm", r.d_mm),
      "corners " + std::to_string(r.corners_used) + "  residual " + fmt("%.3f px", r.residual_px),
  };
  if (!r.reason.empty()) lines.push_back(r.reason);
  const cv::Mat img =
      node::draw_debug_image(f.grey, camera_, points_, r.cam_from_gripper, r.corners, lines);
  std_msgs::Header h;
  h.stamp = f.stamp;
  h.frame_id = camera_frame_;
  debug_pub_.publish(cv_bridge::CvImage(h, sensor_msgs::image_encodings::BGR8, img).toImageMsg());
  camera_info_msg_.header.stamp = f.stamp;
  camera_info_pub_.publish(camera_info_msg_);
}

node::Health SelfViewNode::health_locked() const {
  return node::health_at(wall_now(), last_measured_wall_, last_published_, last_.mode, options_.stale_after_s,
                         options_.lost_after_s);
}

void SelfViewNode::diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat) {
  std::lock_guard<std::mutex> lock(mutex_);
  const double now = wall_now();
  auto rate = [now](const std::deque<double>& t) {
    int n = 0;
    for (double x : t) n += (now - x <= 2.0) ? 1 : 0;
    return n / 2.0;
  };
  const double age = any_frame_ ? (ros::WallTime::now() - last_frame_wall_).toSec() : -1.0;
  const node::Health health = health_locked();
  stat.add("source", source_->describe());
  stat.add("health", node::to_string(health));
  stat.add("frame rate (Hz)", fmt("%.1f", rate(frame_times_)));
  stat.add("tf rate (Hz)", fmt("%.1f", rate(tf_times_)));
  stat.add("latency median (ms)", fmt("%.3f", quantile(latencies_ms_, 0.5)));
  stat.add("latency p99 (ms)", fmt("%.3f", quantile(latencies_ms_, 0.99)));
  stat.add("process median (ms)", fmt("%.3f", quantile(process_ms_, 0.5)));
  stat.add("frames", frames_);
  stat.add("frames refused", refused_);
  stat.add("frames unverified (too few corners)", unverified_);
  stat.add("tf sent", tfs_);
  stat.add("tf state", std::string(node::to_string(last_state_)) + (last_tf_sent_ ? "" : " (not sent)"));
  stat.add("tf child", camera_root_frame_.empty() ? camera_frame_ : camera_root_frame_);
  if (!root_missing_.empty()) stat.add("camera_root_frame", root_missing_);
  if (!camera_info_check_.empty()) stat.add("camera_info", camera_info_check_);
  stat.add("last frame age (s)", fmt("%.3f", age));
  stat.add("since last measurement (s)", fmt("%.3f", now - last_measured_wall_));
  if (!last_refusal_.empty()) stat.add("last refusal", last_refusal_);
  if (have_result_) {
    stat.add("mode", online::to_string(last_.mode));
    stat.add("delta (deg)", fmt("%.4f", last_.delta_deg));
    stat.add("d (mm)", fmt("%.4f", last_.d_mm));
    stat.add("corners used", last_.corners_used);
    stat.add("residual (px)", fmt("%.4f", last_.residual_px));
    stat.add("stale", last_.stale ? "true" : "false");
    stat.add("reason", last_decision_.why.empty() ? last_.reason : last_decision_.why);
  }
  using diagnostic_msgs::DiagnosticStatus;
  if (!any_frame_) {
    stat.summary(DiagnosticStatus::ERROR, std::string("no frame from the source yet (") + node::to_string(health) + ")");
  } else if (age > source_timeout_s_) {
    stat.summary(DiagnosticStatus::ERROR, "source stopped: no frame for " + fmt("%.1f s", age) + "; no tf is sent (" +
                                              node::to_string(health) + ")");
  } else if (last_frame_refused_) {
    stat.summary(DiagnosticStatus::ERROR, "frame refused: " + last_refusal_ + " (" + node::to_string(health) + ")");
  } else if (!root_missing_.empty()) {
    stat.summary(DiagnosticStatus::ERROR, root_missing_);
  } else if (health == node::Health::kLost) {
    stat.summary(DiagnosticStatus::ERROR, "lost: " + (last_decision_.why.empty() ? last_.reason : last_decision_.why));
  } else if (health == node::Health::kHold || health == node::Health::kStale) {
    stat.summary(DiagnosticStatus::WARN, std::string(node::to_string(health)) + ": " +
                                             (last_decision_.why.empty() ? last_.reason : last_decision_.why));
  } else {
    stat.summary(DiagnosticStatus::OK, std::string(node::to_string(health)) + ", delta " +
                                           fmt("%.3f deg", last_.delta_deg) + ", d " + fmt("%.3f mm", last_.d_mm));
  }
}

void SelfViewNode::reconfigure(SelfviewConfig& c, uint32_t) {
  // No parameter server call here: the frame thread waits on this mutex.
  std::lock_guard<std::mutex> lock(mutex_);
  online::OnlineOptions o = options_;
  from_config(c, o);
  try {
    if (calibrator_) calibrator_->set_options(o);
    options_ = o;
  } catch (const std::invalid_argument& e) {
    ROS_ERROR("selfview: reconfigure refused: %s (keeping the previous settings)", e.what());
    to_config(options_, c);  // report what is in force, not what was asked
  }
}

SelfViewNode::OfflineOutcome SelfViewNode::run_offline() {
  OfflineOutcome res;
  if (!plate_error_.empty()) {
    res.ok = false;
    res.message = "refused: " + plate_error_;
    return res;
  }
  std::unique_lock<std::mutex> lock(mutex_);
  offline_pending_ = true;
  offline_answer_.reset();
  offline_pcc_.reset();
  offline_ok_ = false;
  offline_last_reason_ = "no frame";
  // The simulated robot parks the gripper for one frame: wait for that frame.
  offline_wants_parked_ = source_->request_parked_frame();
  if (!offline_cv_.wait_for(lock, std::chrono::duration<double>(offline_timeout_s_),
                            [this] { return offline_answer_.has_value(); })) {
    offline_pending_ = false;
    res.ok = false;
    res.message = "no frame passed within " + fmt("%.1f s", offline_timeout_s_) + " (last: " + offline_last_reason_ +
                  "); the reference is unchanged";
  } else {
    res.ok = offline_ok_;
    res.message = *offline_answer_;
  }
  res.pcc = offline_pcc_;
  lock.unlock();
  ROS_INFO("selfview: calibrate_offline: %s", res.message.c_str());
  return res;
}

bool SelfViewNode::srv_calibrate_offline(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
  const OfflineOutcome o = run_offline();
  res.success = o.ok;
  res.message = o.message;
  return true;
}

bool SelfViewNode::srv_calibrate_offline_pcc(selfview::CalibrateOffline::Request&,
                                             selfview::CalibrateOffline::Response& res) {
  const OfflineOutcome o = run_offline();
  res.success = o.ok;
  res.message = o.message;
  if (o.pcc) {
    // The numbers of the accepted solve, or of the last one tried; the pose only when accepted.
    res.reprojection_rms_px = o.pcc->plate_rms_px;
    res.corners = o.pcc->corners;
    res.discs = o.pcc->discs;
    if (o.ok) {
      res.pose.header.stamp = ros::Time::now();
      res.pose.header.frame_id = gripper_frame_;
      res.pose.pose = tf2::toMsg(o.pcc->cam_from_gripper.inverse());
    }
  }
  return true;
}

bool SelfViewNode::srv_save(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
  HandEyeFile f;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const std::string why = node::save_refusal(health_locked(), last_.covariance);
    if (!why.empty()) {
      res.success = false;
      res.message = why + "; " + save_file_ + " unchanged";
      return true;
    }
    f = hand_eye_;
    f.cam_from_gripper = last_.cam_from_gripper;
    f.covariance = last_.covariance;
    f.tcp_covariance_m2 = last_.tcp_covariance;
    f.rms_px = last_.residual_px;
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
  last_published_ = false;
  measured_since_start_ = false;
  held_gripper_from_cam_ = calibrator_->reference().inverse();
  last_measured_wall_ = wall_now();  // the reference, as at the start
  res.success = true;
  res.message = "back to the off-line calibration";
  return true;
}

}  // namespace selfview

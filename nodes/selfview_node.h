// The selfview node (the same class runs as `selfview_node` and as nodelet
// `selfview/SelfViewNodelet`): parameters -> source -> OnlineCalibrator ->
// tf, ~status, ~pose, ~debug_image, ~camera_info, /diagnostics; services
// ~calibrate_offline, ~save, ~reset; limits and filter through dynamic_reconfigure. No math here, and
// the decisions are node/policy.h's (config/README.md, "The node's health
// policy").
#pragma once

#include <condition_variable>
#include <deque>
#include <fstream>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include <boost/thread/recursive_mutex.hpp>
#include <diagnostic_updater/diagnostic_updater.h>
#include <dynamic_reconfigure/server.h>
#include <geometry_msgs/PoseWithCovarianceStamped.h>
#include <image_transport/camera_common.h>
#include <image_transport/image_transport.h>
#include <ros/callback_queue.h>
#include <ros/ros.h>
#include <std_srvs/Trigger.h>
#include <sensor_msgs/CameraInfo.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_broadcaster.h>
#include <tf2_ros/transform_listener.h>

#include "selfview/calib/files.h"
#include "selfview/node/policy.h"
#include "selfview/online/calibrator.h"
#include "selfview/CalibrateOffline.h"
#include "selfview/SelfviewConfig.h"
#include "selfview/Status.h"
#include "selfview/node/camera_info.h"
#include "sources.h"

namespace selfview {

class SelfViewNode {
 public:
  /// Reads the parameters and the calibration files and starts the source.
  /// Throws std::runtime_error naming the file / key / parameter at fault.
  SelfViewNode(ros::NodeHandle nh, ros::NodeHandle pnh);
  ~SelfViewNode();

 private:
  void on_frame(const SourceFrame& f);
  void process_frame(const SourceFrame& f);  // with mutex_ held
  void offline_frame(const SourceFrame& f);
  void refuse(const std::string& why);
  /// Sends gripper_from_cam (to camera_frame, or to camera_root_frame through the driver's
  /// root -> camera transform) and the ~status that goes with it; with mutex_ held.
  void send_tf(const Eigen::Isometry3d& gripper_from_cam, const ros::Time& stamp, node::TfState state,
               bool measured);
  void resend_held();  // the re-send timer: the held transform when one is due
  void check_camera_info(const calib::CameraInfo& info);  // with mutex_ held
  node::Health health_locked() const;
  void read_online_options();
  void publish_debug(const SourceFrame& f, const online::OnlineResult& r);
  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat);
  void reconfigure(SelfviewConfig& config, uint32_t level);
  struct OfflineOutcome {
    bool ok = false;
    std::string message;
    std::optional<online::PccImageCalibration> pcc;  // the accepted solve, else the last one tried
  };
  OfflineOutcome run_offline();  // waits for the PCC frame (offline queue's thread)
  bool srv_calibrate_offline(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res);
  bool srv_calibrate_offline_pcc(selfview::CalibrateOffline::Request&, selfview::CalibrateOffline::Response& res);
  bool srv_save(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res);
  bool srv_reset(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res);

  ros::NodeHandle nh_, pnh_;
  // Services, diagnostics and reconfigure run on their own queue and thread,
  // so a long frame never delays them; ~calibrate_offline, which waits for
  // frames, has a queue and thread of its own so that it delays none of them.
  ros::CallbackQueue aux_queue_, offline_queue_;
  ros::NodeHandle aux_pnh_, offline_pnh_;
  std::unique_ptr<ros::AsyncSpinner> aux_spinner_, offline_spinner_;

  std::string gripper_frame_, camera_frame_, source_name_, save_file_;
  CameraFile camera_file_;
  CameraModel camera_;  // hand_eye.yaml's camera when it has one, else camera.yaml's
  GripperFile gripper_file_;
  HandEyeFile hand_eye_;
  std::vector<GripperPoint> points_;
  Plate plate_;
  std::string plate_error_;  // why ~calibrate_offline cannot detect this plate (plate/* parameters)
  node::PccGate pcc_gate_;
  double offline_timeout_s_ = 5.0;
  std::optional<double> jaw_opening_m_;
  double source_timeout_s_ = 1.0;
  bool publish_pose_ = true;
  std::string camera_root_frame_;   // non-empty: send gripper -> this (config/README.md, "What the tf carries")
  double hold_tf_rate_hz_ = 10.0;   // re-send the held transform at this rate; 0: only measured ones

  std::mutex mutex_;  // the calibrator, the statistics, the pending off-line request
  std::unique_ptr<online::OnlineCalibrator> calibrator_;
  online::OnlineOptions options_;
  online::OnlineResult last_;
  bool have_result_ = false;
  node::FrameDecision last_decision_;
  node::StampGuard stamps_;
  // Health by the wall clock: the last published measurement (or the start / ~reset).
  double last_measured_wall_ = 0.0;
  bool last_published_ = false;
  bool last_frame_refused_ = false;
  std::string last_refusal_;
  long refused_ = 0, unverified_ = 0;
  // What the tf carries: the transform held (the reference until the first measurement since the
  // start or ~reset, then the last measured one), when any transform was last sent.
  Eigen::Isometry3d held_gripper_from_cam_ = Eigen::Isometry3d::Identity();
  bool measured_since_start_ = false;
  double last_tf_wall_ = -1e300;
  node::TfState last_state_ = node::TfState::kStartup;
  bool last_tf_sent_ = false;
  std::string root_missing_;  // why the camera_root_frame transform could not be sent (empty: it was)
  // camera_info: the camera's, checked once against the node's model.
  bool camera_info_checked_ = false;
  std::string camera_info_check_;
  std::string camera_model_param_ = "camera_file";  // the parameter the model came from (or camera_info_url)
  sensor_msgs::CameraInfo camera_info_msg_;  // the node's model, published as ~camera_info

  // Statistics over the last frames (diagnostics, benchmark log).
  std::deque<double> frame_times_, latencies_ms_, process_ms_;
  std::deque<double> tf_times_;
  ros::WallTime last_frame_wall_;
  bool any_frame_ = false;
  long frames_ = 0, tfs_ = 0;
  std::ofstream latency_log_;
  double cpu_s_ = 0.0;  // thread CPU in on_frame

  // ~calibrate_offline: the next frame is the PCC image.
  bool offline_pending_ = false;
  bool offline_wants_parked_ = false;
  std::optional<std::string> offline_answer_;
  std::string offline_last_reason_;
  bool offline_ok_ = false;
  std::optional<online::PccImageCalibration> offline_pcc_;  // of the last PCC frame tried
  double pcc_shown_until_ = 0.0;  // wall time: ~debug_image shows the PCC image until then
  std::condition_variable offline_cv_;

  tf2_ros::TransformBroadcaster tf_;
  std::unique_ptr<tf2_ros::Buffer> tf_buffer_;  // camera_root_frame: the driver's root -> camera
  std::unique_ptr<tf2_ros::TransformListener> tf_listener_;
  ros::Publisher pose_pub_, status_pub_, camera_info_pub_;
  ros::WallTimer hold_timer_;
  image_transport::ImageTransport it_;
  image_transport::Publisher debug_pub_;
  diagnostic_updater::Updater updater_;
  ros::WallTimer diag_timer_;
  std::unique_ptr<dynamic_reconfigure::Server<SelfviewConfig>> reconf_;
  boost::recursive_mutex reconf_mutex_;
  ros::ServiceServer srv_offline_, srv_offline_pcc_, srv_save_, srv_reset_;

  std::unique_ptr<FrameSource> source_;
};

}  // namespace selfview

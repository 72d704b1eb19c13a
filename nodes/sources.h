// The node's frame sources (parameter `source`): each delivers 8-bit grey
// frames with their capture time to one callback, from its own thread
// (v4l2, sim) or from the node's callback queue (topic). No calibration here.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include <Eigen/Geometry>
#include <image_transport/image_transport.h>
#include <opencv2/core.hpp>
#include <ros/ros.h>
#include <tf2_ros/transform_broadcaster.h>

#include "selfview/node/sim_source.h"
#include "selfview/v4l2/grabber.h"

namespace selfview {

struct SourceFrame {
  SourceFrame() = default;
  SourceFrame(cv::Mat g, ros::Time t, bool p = false, std::string why = {})
      : grey(std::move(g)), stamp(t), parked(p), refused(std::move(why)) {}
  cv::Mat grey;
  ros::Time stamp;      ///< capture time
  bool parked = false;  ///< the sim's answer to request_parked_frame(): a PCC image
  std::string refused;  ///< non-empty: the source could not make a frame of what it got, and why
};

class FrameSource {
 public:
  using Callback = std::function<void(const SourceFrame&)>;
  virtual ~FrameSource() = default;
  virtual void start(Callback cb) = 0;
  virtual void stop() = 0;
  virtual std::string describe() const = 0;
  /// The simulated robot parks the gripper on the plate for the next frame
  /// (for ~calibrate_offline); real sources cannot and return false.
  virtual bool request_parked_frame() { return false; }
};

/// `v4l2`: the grabber on its own thread; reconnects on its own.
std::unique_ptr<FrameSource> make_v4l2_source(const v4l2::GrabberOptions& opt);
/// `topic`: image_transport subscription to `topic`: mono8, or a mono, colour
/// or bayer encoding cv_bridge converts to it. Anything else, a row step
/// shorter than the width or truncated data is passed on as a refused frame.
std::unique_ptr<FrameSource> make_topic_source(ros::NodeHandle nh, const std::string& topic,
                                               const std::string& transport);
/// `sim`: renders at `fps`, publishes the truth as tf gripper_frame -> truth_frame.
struct SimSourceParams {
  Scenario scenario;
  node::SimTimeline timeline;
  node::SimSourceOptions options;
  double fps = 30.0;
  std::string gripper_frame = "gripper", truth_frame = "camera_optical_frame_truth";
};
std::unique_ptr<FrameSource> make_sim_source(SimSourceParams p, ros::NodeHandle pnh);

}  // namespace selfview

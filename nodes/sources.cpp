#include "sources.h"

#include <chrono>

#include <cv_bridge/cv_bridge.h>
#include <sensor_msgs/image_encodings.h>

#include "selfview/node/policy.h"
#include "selfview/ros/conversions.h"

namespace selfview {

namespace {

class V4l2Source final : public FrameSource {
 public:
  explicit V4l2Source(v4l2::GrabberOptions opt) : grabber_(v4l2::make_libv4l2_device(), std::move(opt)) {
    grabber_.open();  // a missing device or format is fatal at start, with what the device offers
  }
  ~V4l2Source() override { stop(); }
  void start(Callback cb) override {
    running_ = true;
    thread_ = std::thread([this, cb] {
      while (running_ && ros::ok()) {
        v4l2::GrabbedFrame f;
        v4l2::GrabStatus s;
        try {
          s = grabber_.grab(f);
        } catch (const std::exception& e) {
          ROS_ERROR_THROTTLE(5.0, "selfview: v4l2: %s", e.what());
          std::this_thread::sleep_for(std::chrono::milliseconds(200));
          continue;
        }
        if (s == v4l2::GrabStatus::kFrame) {
          cb(SourceFrame{f.grey, ros::Time(f.stamp_s), false});
        } else if (s == v4l2::GrabStatus::kDisconnected) {
          ROS_WARN_THROTTLE(2.0, "selfview: v4l2 %s lost, reconnecting (back-off %.2f s): %s",
                            grabber_.options().device.c_str(), grabber_.backoff_s(), grabber_.last_error().c_str());
        }
      }
    });
  }
  void stop() override {
    running_ = false;
    if (thread_.joinable()) thread_.join();
  }
  std::string describe() const override {
    const auto& o = grabber_.options();
    return "v4l2 " + o.device + " " + v4l2::to_string(o.pixel_format) + " " + std::to_string(o.width) + "x" +
           std::to_string(o.height);
  }

 private:
  v4l2::Grabber grabber_;
  std::atomic<bool> running_{false};
  std::thread thread_;
};

/// Why an image message cannot be read as a camera image (empty: it can).
std::string layout_refusal(const sensor_msgs::Image& m) {
  namespace enc = sensor_msgs::image_encodings;
  if (!(enc::isMono(m.encoding) || enc::isColor(m.encoding) || enc::isBayer(m.encoding)))
    return "encoding '" + m.encoding + "' is not a camera image (mono, colour or bayer)";
  int bytes = 0;
  try {
    bytes = enc::numChannels(m.encoding) * enc::bitDepth(m.encoding) / 8;
  } catch (const std::exception& e) {
    return "encoding '" + m.encoding + "': " + e.what();
  }
  const std::string why = node::image_layout_refusal(m.width, m.height, m.step, static_cast<long>(m.data.size()), bytes);
  return why.empty() ? why : "image " + m.encoding + ": " + why;
}

class TopicSource final : public FrameSource {
 public:
  TopicSource(ros::NodeHandle nh, std::string topic, std::string transport)
      : nh_(nh), it_(nh), topic_(std::move(topic)), transport_(std::move(transport)) {}
  void start(Callback cb) override {
    sub_ = it_.subscribe(topic_, 2,
                         [cb](const sensor_msgs::ImageConstPtr& msg) {
                           std::string why = layout_refusal(*msg);
                           cv_bridge::CvImageConstPtr img;
                           if (why.empty()) {
                             try {
                               img = cv_bridge::toCvShare(msg, sensor_msgs::image_encodings::MONO8);
                             } catch (const std::exception& e) {
                               why = "encoding " + msg->encoding + ": " + e.what();
                             }
                           }
                           if (!why.empty()) return cb(SourceFrame{cv::Mat(), msg->header.stamp, false, why});
                           cb(SourceFrame{img->image, msg->header.stamp, false, {}});
                         },
                         ros::VoidPtr(), image_transport::TransportHints(transport_));
  }
  void stop() override { sub_.shutdown(); }
  std::string describe() const override { return "topic " + nh_.resolveName(topic_) + " (" + transport_ + ")"; }

 private:
  ros::NodeHandle nh_;
  image_transport::ImageTransport it_;
  std::string topic_, transport_;
  image_transport::Subscriber sub_;
};

class SimFrameSource final : public FrameSource {
 public:
  SimFrameSource(SimSourceParams p, ros::NodeHandle pnh)
      : p_(std::move(p)), sim_(p_.scenario, p_.timeline, p_.options), pnh_(pnh) {}
  ~SimFrameSource() override { stop(); }
  void start(Callback cb) override {
    running_ = true;
    thread_ = std::thread([this, cb] { run(cb); });
  }
  void stop() override {
    running_ = false;
    if (thread_.joinable()) thread_.join();
  }
  bool request_parked_frame() override {
    park_ = true;
    return true;
  }
  std::string describe() const override {
    return "sim " + p_.scenario.name + " at " + std::to_string(p_.fps) + " Hz, timeline " + p_.timeline.file;
  }

 private:
  void run(const Callback& cb) {
    using clock = std::chrono::steady_clock;
    const auto period = std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(1.0 / p_.fps));
    const ros::Time t0 = ros::Time::now();
    // Tests and the demo read the timeline's origin from here.
    pnh_.setParam("sim/start_time", t0.toSec());
    const auto c0 = clock::now();
    std::uint64_t k = 0, dropped = 0;
    while (running_ && ros::ok()) {
      const auto due = c0 + static_cast<long>(k) * period;
      std::this_thread::sleep_until(due);
      const double t = static_cast<double>(k) / p_.fps;
      ++k;
      // Behind by more than a frame (a slow render): skip ticks, as a camera drops frames.
      if (clock::now() - due > period) {
        const auto behind = (clock::now() - c0) / period;
        if (static_cast<std::uint64_t>(behind) > k) {
          dropped += static_cast<std::uint64_t>(behind) - k;
          k = static_cast<std::uint64_t>(behind);
        }
      }
      SourceFrame out;
      node::SimFrame f;
      if (park_.exchange(false)) {
        f = sim_.pcc_frame(t, k);
        out.parked = true;
      } else {
        auto o = sim_.frame(t, k);
        if (!o) continue;  // blackout: the camera gives nothing
        f = std::move(*o);
      }
      out.grey = f.grey;
      out.stamp = ros::Time::now();  // the frame exists now (end of "exposure")
      truth_.sendTransform(ros_conv::to_transform_msg(f.cam_from_gripper.inverse(), out.stamp, p_.gripper_frame,
                                                      p_.truth_frame));
      cb(out);
    }
    if (dropped) ROS_INFO("selfview: sim dropped %llu ticks", static_cast<unsigned long long>(dropped));
  }

  SimSourceParams p_;
  node::SimSource sim_;
  ros::NodeHandle pnh_;
  tf2_ros::TransformBroadcaster truth_;
  std::atomic<bool> running_{false}, park_{false};
  std::thread thread_;
};

}  // namespace

std::unique_ptr<FrameSource> make_v4l2_source(const v4l2::GrabberOptions& opt) {
  return std::make_unique<V4l2Source>(opt);
}
std::unique_ptr<FrameSource> make_topic_source(ros::NodeHandle nh, const std::string& topic,
                                               const std::string& transport) {
  return std::make_unique<TopicSource>(nh, topic, transport);
}
std::unique_ptr<FrameSource> make_sim_source(SimSourceParams p, ros::NodeHandle pnh) {
  return std::make_unique<SimFrameSource>(std::move(p), pnh);
}

}  // namespace selfview

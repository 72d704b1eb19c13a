// The capture loop of the node's `v4l2` source, without ROS: the grabber on
// its own thread, each frame to a callback, trouble (a lost or stalled
// device, a refused camera) reported while the grabber reconnects, and an
// error that reconnecting cannot cure reported once as fatal, after which the
// thread ends. nodes/sources.cpp adapts it to the node (ros::Time stamps,
// rosconsole, the process exit); tests run it on a fake Device.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "selfview/v4l2/grabber.h"

namespace selfview::v4l2 {

struct CaptureCallbacks {
  std::function<void(const GrabbedFrame&)> frame;
  /// A loss, a stall or a refusal the grabber is retrying; called on every grab() that reports one.
  std::function<void(const std::string&)> trouble;
  /// Called once, from the capture thread, when grabbing cannot go on; the thread then ends.
  std::function<void(const std::string&)> fatal;
};

class Capture {
 public:
  /// Opens the device (throws GrabberError: missing device, format it cannot give).
  Capture(std::shared_ptr<Device> device, GrabberOptions options);
  ~Capture();
  Capture(const Capture&) = delete;
  Capture& operator=(const Capture&) = delete;

  void start(CaptureCallbacks callbacks);
  /// Ends the thread (within one timeout_ms) and joins it; safe to call twice.
  void stop();

  const GrabberOptions& options() const { return grabber_.options(); }
  /// True once the fatal callback has been called.
  bool failed() const { return failed_; }
  std::string fatal_message() const;

 private:
  void run();

  Grabber grabber_;
  CaptureCallbacks cb_;
  std::atomic<bool> running_{false}, failed_{false};
  mutable std::mutex m_;
  std::string fatal_;
  std::thread thread_;
};

}  // namespace selfview::v4l2

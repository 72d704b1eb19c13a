#include "selfview/v4l2/capture.h"

#include <chrono>
#include <cstdio>

namespace selfview::v4l2 {

Capture::Capture(std::shared_ptr<Device> device, GrabberOptions options)
    : grabber_(std::move(device), std::move(options)) {
  grabber_.open();
}

Capture::~Capture() { stop(); }

void Capture::start(CaptureCallbacks callbacks) {
  stop();
  cb_ = std::move(callbacks);
  running_ = true;
  thread_ = std::thread([this] { run(); });
}

void Capture::stop() {
  running_ = false;
  if (thread_.joinable()) thread_.join();
}

std::string Capture::fatal_message() const {
  std::lock_guard<std::mutex> l(m_);
  return fatal_;
}

void Capture::run() {
  auto trouble = [this](const std::string& m) {
    if (cb_.trouble) cb_.trouble(m);
  };
  const std::string& device = grabber_.options().device;
  int dropped = grabber_.dropped_frames();
  while (running_) {
    GrabbedFrame f;
    GrabStatus s;
    try {
      s = grabber_.grab(f);
    } catch (const std::exception& e) {
      // The grabber throws only when reconnecting cannot cure it: report once and end.
      {
        std::lock_guard<std::mutex> l(m_);
        fatal_ = e.what();
      }
      failed_ = true;
      if (cb_.fatal) cb_.fatal(e.what());
      return;
    }
    if (grabber_.dropped_frames() != dropped) {
      dropped = grabber_.dropped_frames();
      trouble("v4l2 " + device + ": dropped a frame (" + std::to_string(dropped) + " so far): " + grabber_.last_drop());
    }
    if (s == GrabStatus::kFrame) {
      if (!cb_.frame) continue;
      try {
        cb_.frame(f);
      } catch (const std::exception& e) {  // the frame is lost, not the capture
        trouble("v4l2 " + device + ": processing a frame failed: " + e.what());
      }
    } else {
      char backoff[32];
      std::snprintf(backoff, sizeof backoff, "%.2f", grabber_.backoff_s());
      trouble("v4l2 " + device + (s == GrabStatus::kTimeout ? " stalled" : " lost") + ", reconnecting (back-off " +
              backoff + " s): " + grabber_.last_error());
    }
  }
}

}  // namespace selfview::v4l2

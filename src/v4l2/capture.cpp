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
  while (running_) {
    GrabbedFrame f;
    GrabStatus s;
    try {
      s = grabber_.grab(f);
    } catch (const std::exception& e) {
      trouble(e.what());
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      continue;
    }
    if (s == GrabStatus::kFrame) {
      if (cb_.frame) cb_.frame(f);
    } else if (s == GrabStatus::kDisconnected) {
      char backoff[32];
      std::snprintf(backoff, sizeof backoff, "%.2f", grabber_.backoff_s());
      trouble("v4l2 " + grabber_.options().device + " lost, reconnecting (back-off " + backoff +
              " s): " + grabber_.last_error());
    }
  }
}

}  // namespace selfview::v4l2

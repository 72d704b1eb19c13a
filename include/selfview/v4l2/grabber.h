// A V4L2 capture grabber (layer 2: no ROS, no calibration). mmap streaming
// with a small ring of buffers, format negotiation with a clear error listing
// what the device offers, ioctl retried on EINTR, poll with a timeout, the
// buffers' CLOCK_MONOTONIC timestamps converted to the epoch (ROS time), the
// device released by RAII, and reconnection with exponential back-off after
// any error on poll, DQBUF or QBUF (a vanished device, ENODEV / EIO / ENXIO or
// POLLERR / POLLHUP, and a broken stream, EPIPE / EINVAL / EBADF / ...) and
// after timeout_ms without a frame (a hung stream). Every dequeued buffer is
// queued back; a frame the driver flags, whose bytesused exceeds its buffer or
// that does not convert is dropped. A reopen must find the same camera
// (VIDIOC_QUERYCAP card and bus_info) and format.
//
// The grabber delivers 8-bit grey frames: GREY is copied, YUYV gives its Y
// plane, MJPG is decoded to grey.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "selfview/v4l2/device.h"

namespace selfview::v4l2 {

/// A device that cannot give what was asked; the message names the device,
/// what was asked and what it offers.
class GrabberError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class PixelFormat { kGrey, kYuyv, kMjpg };
/// "GREY" | "YUYV" | "MJPG" (case-insensitive); throws std::invalid_argument naming the value.
PixelFormat parse_pixel_format(const std::string& s);
const char* to_string(PixelFormat f);
std::uint32_t fourcc(PixelFormat f);
/// "GREY", "YUYV", ... of a V4L2 fourcc.
std::string fourcc_string(std::uint32_t code);

struct GrabberOptions {
  std::string device = "/dev/video0";
  int width = 768;
  int height = 576;
  PixelFormat pixel_format = PixelFormat::kGrey;
  double fps = 30.0;          ///< requested with VIDIOC_S_PARM; <= 0: leave the device's
  int buffers = 4;            ///< mmap ring size requested (the driver may give more, >= 2 needed)
  int timeout_ms = 1000;      ///< poll timeout of one grab(); no frame in it reopens the stream (>= 2 frame periods)
  double reconnect_initial_s = 0.1;  ///< first back-off after a loss
  double reconnect_max_s = 2.0;      ///< back-off cap (doubles per failed reopen or fault without a frame; a frame resets it)
  /// Stream faults (an error on poll, DQBUF or QBUF) in a row without a frame between them,
  /// each followed by a reopen, before grab() gives up with a GrabberError.
  int max_faults_without_frame = 5;
  void validate() const;             ///< throws std::invalid_argument naming the option
};

struct GrabbedFrame {
  cv::Mat grey;               ///< CV_8UC1, width x height, owns its pixels
  double stamp_s = 0.0;       ///< capture time, seconds since the epoch (ROS time)
  double monotonic_s = 0.0;   ///< capture time on CLOCK_MONOTONIC (the buffer's timestamp)
  std::uint32_t sequence = 0; ///< the driver's frame counter
  int buffer_index = -1;      ///< which ring buffer held it
};

enum class GrabStatus {
  kFrame,         ///< `out` holds a new frame
  kTimeout,       ///< no frame within timeout_ms; the stream is closed and the next grab() reopens it
  kDisconnected,  ///< the device is gone (or not back yet); reconnection is under way
};
const char* to_string(GrabStatus s);

/// The offset that turns CLOCK_MONOTONIC into the epoch, sampled now.
double monotonic_to_epoch_offset_s();

class Grabber {
 public:
  Grabber(std::shared_ptr<Device> device, GrabberOptions options);
  ~Grabber();
  Grabber(const Grabber&) = delete;
  Grabber& operator=(const Grabber&) = delete;

  /// Opens, negotiates the format, maps the ring and starts streaming.
  /// Throws GrabberError when the device is missing or cannot give the
  /// format (listing what it offers). Called again after close() it reopens.
  void open();
  /// Stops streaming, unmaps and closes; safe to call twice.
  void close();
  bool is_open() const { return fd_ >= 0; }

  /// Waits up to timeout_ms for the next frame. On a stream fault closes the
  /// device and returns kDisconnected; later calls try to reopen it with
  /// back-off (sleeping at most timeout_ms per call) and resume streaming. A
  /// reopen that finds another camera or format is refused (kDisconnected,
  /// last_error() says why) and retried. Throws GrabberError once
  /// max_faults_without_frame faults came in a row without a frame (and from
  /// then on), and before open().
  GrabStatus grab(GrabbedFrame& out);

  const GrabberOptions& options() const { return opt_; }
  /// What the device actually streams after negotiation.
  int width() const { return width_; }
  int height() const { return height_; }
  int bytes_per_line() const { return bytes_per_line_; }
  std::size_t ring_size() const { return buffers_.size(); }
  /// Number of times the device was lost / reopened since construction.
  int disconnects() const { return disconnects_; }
  int reconnects() const { return reconnects_; }
  /// Why the last reconnection attempt failed ("" when connected).
  const std::string& last_error() const { return last_error_; }
  /// Current back-off before the next reconnection attempt.
  double backoff_s() const { return backoff_s_; }
  /// Times the stream delivered nothing for timeout_ms and was reopened.
  int stalls() const { return stalls_; }
  /// Frames dequeued but not delivered (damaged, bytesused beyond the buffer, not decodable), and why the last was.
  int dropped_frames() const { return dropped_; }
  const std::string& last_drop() const { return last_drop_; }
  /// The camera's identity from VIDIOC_QUERYCAP at the first open; a reopen must find the same.
  const std::string& card() const { return card_; }
  const std::string& bus_info() const { return bus_info_; }

  /// "GREY 768x576, YUYV 640x480 ..." as the device reports it (ENUM_FMT, ENUM_FRAMESIZES).
  std::string describe_offered_formats();

 private:
  struct Buffer {
    void* start = nullptr;
    std::size_t length = 0;
  };
  int xioctl(unsigned long request, void* arg);
  void negotiate();
  void map_ring();
  void unmap_ring();
  void convert(const Buffer& b, std::size_t bytes_used, cv::Mat& grey) const;
  void lose(const std::string& why, bool vanished);
  /// An error on poll, DQBUF or QBUF (err: its errno, 0 for none): close, reopen later; throws after too many.
  GrabStatus stream_fault(const std::string& why, int err);
  /// timeout_ms without a frame: close, reopen later.
  GrabStatus stall();
  [[noreturn]] void fail(const std::string& what);

  std::shared_ptr<Device> dev_;
  GrabberOptions opt_;
  int fd_ = -1;
  bool streaming_ = false;
  bool lost_ = false;      ///< closed by a fault: grab() reopens
  bool vanished_ = false;  ///< the device went away (nothing to release on it)
  int faults_without_frame_ = 0;
  std::string fatal_;      ///< set once grab() gave up
  int width_ = 0, height_ = 0, bytes_per_line_ = 0;
  std::vector<Buffer> buffers_;
  int disconnects_ = 0, reconnects_ = 0, stalls_ = 0, dropped_ = 0;
  std::string last_drop_, card_, bus_info_;
  double backoff_s_ = 0.0;
  std::chrono::steady_clock::time_point next_attempt_{};
  std::string last_error_;
};

}  // namespace selfview::v4l2

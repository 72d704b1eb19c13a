#include "selfview/v4l2/grabber.h"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/mman.h>
#include <time.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <sstream>
#include <thread>

#include <opencv2/imgcodecs.hpp>

namespace selfview::v4l2 {

namespace {

bool is_loss(int err) { return err == ENODEV || err == EIO || err == ENXIO; }

std::string errno_text(int err) { return std::string(std::strerror(err)) + " (errno " + std::to_string(err) + ")"; }

double ts_seconds(const timespec& t) { return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec); }

std::string cap_string(const std::uint8_t* field, std::size_t size) {
  const auto* c = reinterpret_cast<const char*>(field);
  return std::string(c, strnlen(c, size));
}

/// A JPEG starts with SOI (FF D8) and ends with EOI (FF D9), after which UVC may pad with zeros.
bool is_whole_jpeg(const std::uint8_t* data, std::size_t n) {
  while (n > 0 && data[n - 1] == 0) --n;
  return n >= 4 && data[0] == 0xFF && data[1] == 0xD8 && data[n - 2] == 0xFF && data[n - 1] == 0xD9;
}

}  // namespace

PixelFormat parse_pixel_format(const std::string& s) {
  std::string u = s;
  std::transform(u.begin(), u.end(), u.begin(), [](unsigned char c) { return std::toupper(c); });
  if (u == "GREY" || u == "GRAY" || u == "Y8") return PixelFormat::kGrey;
  if (u == "YUYV") return PixelFormat::kYuyv;
  if (u == "MJPG" || u == "MJPEG") return PixelFormat::kMjpg;
  throw std::invalid_argument("pixel_format: '" + s + "' is not one of GREY, YUYV, MJPG");
}

const char* to_string(PixelFormat f) {
  switch (f) {
    case PixelFormat::kGrey: return "GREY";
    case PixelFormat::kYuyv: return "YUYV";
    case PixelFormat::kMjpg: return "MJPG";
  }
  return "?";
}

std::uint32_t fourcc(PixelFormat f) {
  switch (f) {
    case PixelFormat::kGrey: return V4L2_PIX_FMT_GREY;
    case PixelFormat::kYuyv: return V4L2_PIX_FMT_YUYV;
    case PixelFormat::kMjpg: return V4L2_PIX_FMT_MJPEG;
  }
  return 0;
}

std::string fourcc_string(std::uint32_t code) {
  std::string s;
  for (int i = 0; i < 4; ++i) {
    char c = static_cast<char>((code >> (8 * i)) & 0xff);
    s += std::isprint(static_cast<unsigned char>(c)) ? c : '?';
  }
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

const char* to_string(GrabStatus s) {
  switch (s) {
    case GrabStatus::kFrame: return "frame";
    case GrabStatus::kTimeout: return "timeout";
    case GrabStatus::kDisconnected: return "disconnected";
  }
  return "?";
}

void GrabberOptions::validate() const {
  auto bad = [](const std::string& m) { throw std::invalid_argument("v4l2 grabber: " + m); };
  if (device.empty()) bad("device must not be empty");
  if (width <= 0 || height <= 0)
    bad("width and height must be positive, got " + std::to_string(width) + "x" + std::to_string(height));
  if (!std::isfinite(fps)) bad("fps must be finite");
  if (buffers < 2 || buffers > 32) bad("buffers must be in [2, 32], got " + std::to_string(buffers));
  if (timeout_ms <= 0) bad("timeout_ms must be positive, got " + std::to_string(timeout_ms));
  // No frame in timeout_ms reopens the stream: a timeout within two frame periods would reopen a healthy one.
  if (fps > 0.0 && timeout_ms < 2000.0 / fps)
    bad("timeout_ms " + std::to_string(timeout_ms) + " is under two frame periods at " + std::to_string(fps) +
        " fps (" + std::to_string(static_cast<int>(std::ceil(2000.0 / fps))) + " ms)");
  if (!(reconnect_initial_s > 0.0) || !(reconnect_max_s >= reconnect_initial_s))
    bad("need 0 < reconnect_initial_s <= reconnect_max_s");
  if (max_faults_without_frame < 1)
    bad("max_faults_without_frame must be >= 1, got " + std::to_string(max_faults_without_frame));
}

double monotonic_to_epoch_offset_s() {
  // Sample the realtime clock around the monotonic one and take the middle.
  timespec r0{}, m{}, r1{};
  clock_gettime(CLOCK_REALTIME, &r0);
  clock_gettime(CLOCK_MONOTONIC, &m);
  clock_gettime(CLOCK_REALTIME, &r1);
  return 0.5 * (ts_seconds(r0) + ts_seconds(r1)) - ts_seconds(m);
}

Grabber::Grabber(std::shared_ptr<Device> device, GrabberOptions options)
    : dev_(std::move(device)), opt_(std::move(options)) {
  if (!dev_) throw std::invalid_argument("v4l2 grabber: no device");
  opt_.validate();
  backoff_s_ = opt_.reconnect_initial_s;
}

Grabber::~Grabber() { close(); }

int Grabber::xioctl(unsigned long request, void* arg) {
  int r;
  do {
    r = dev_->ioctl(fd_, request, arg);
  } while (r == -1 && errno == EINTR);
  return r;
}

void Grabber::fail(const std::string& what) {
  const int err = errno;
  std::string msg = "v4l2 device " + opt_.device + ": " + what + ": " + errno_text(err);
  close();
  errno = err;
  throw GrabberError(msg);
}

std::string Grabber::describe_offered_formats() {
  std::ostringstream os;
  bool first = true;
  for (std::uint32_t i = 0;; ++i) {
    v4l2_fmtdesc d{};
    d.index = i;
    d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(VIDIOC_ENUM_FMT, &d) == -1) break;
    std::ostringstream sizes;
    bool any = false;
    for (std::uint32_t j = 0; j < 64; ++j) {
      v4l2_frmsizeenum fs{};
      fs.index = j;
      fs.pixel_format = d.pixelformat;
      if (xioctl(VIDIOC_ENUM_FRAMESIZES, &fs) == -1) break;
      if (fs.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
        sizes << (any ? " " : "") << fs.discrete.width << "x" << fs.discrete.height;
      } else {
        sizes << (any ? " " : "") << fs.stepwise.min_width << "x" << fs.stepwise.min_height << "-"
              << fs.stepwise.max_width << "x" << fs.stepwise.max_height;
        any = true;
        break;
      }
      any = true;
    }
    os << (first ? "" : ", ") << fourcc_string(d.pixelformat);
    if (any) os << " " << sizes.str();
    first = false;
  }
  return first ? std::string("(nothing: VIDIOC_ENUM_FMT failed)") : os.str();
}

void Grabber::negotiate() {
  v4l2_capability cap{};
  if (xioctl(VIDIOC_QUERYCAP, &cap) == -1) fail("VIDIOC_QUERYCAP (not a V4L2 device?)");
  const std::uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
    errno = ENOTTY;
    fail("is not a video capture device");
  }
  if (!(caps & V4L2_CAP_STREAMING)) {
    errno = ENOTTY;
    fail("does not support streaming i/o (mmap)");
  }
  // The calibration belongs to one camera: a reopen must find the one first opened.
  const std::string card = cap_string(cap.card, sizeof cap.card), bus = cap_string(cap.bus_info, sizeof cap.bus_info);
  if (card_.empty() && bus_info_.empty()) {
    card_ = card;
    bus_info_ = bus;
  } else if (card != card_ || bus != bus_info_) {
    std::string msg = "v4l2 device " + opt_.device + ": another camera is there now: '" + card + "' at " + bus +
                      ", expected '" + card_ + "' at " + bus_info_ +
                      "; refused (the calibration belongs to the first); waiting for it";
    close();
    throw GrabberError(msg);
  }

  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  fmt.fmt.pix.width = static_cast<std::uint32_t>(opt_.width);
  fmt.fmt.pix.height = static_cast<std::uint32_t>(opt_.height);
  fmt.fmt.pix.pixelformat = fourcc(opt_.pixel_format);
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  if (xioctl(VIDIOC_S_FMT, &fmt) == -1) {
    const int err = errno;
    const std::string offered = describe_offered_formats();
    errno = err;
    fail(std::string("VIDIOC_S_FMT ") + to_string(opt_.pixel_format) + " " + std::to_string(opt_.width) + "x" +
         std::to_string(opt_.height) + " refused; the device offers: " + offered);
  }
  // Drivers adjust instead of refusing: anything but what was asked is an error,
  // because the camera calibration belongs to one image size.
  if (fmt.fmt.pix.pixelformat != fourcc(opt_.pixel_format) || static_cast<int>(fmt.fmt.pix.width) != opt_.width ||
      static_cast<int>(fmt.fmt.pix.height) != opt_.height) {
    const std::string got = fourcc_string(fmt.fmt.pix.pixelformat) + " " + std::to_string(fmt.fmt.pix.width) + "x" +
                            std::to_string(fmt.fmt.pix.height);
    const std::string offered = describe_offered_formats();
    std::string msg = "v4l2 device " + opt_.device + ": asked for " + to_string(opt_.pixel_format) + " " +
                      std::to_string(opt_.width) + "x" + std::to_string(opt_.height) + ", the device gave " + got +
                      "; the device offers: " + offered;
    close();
    throw GrabberError(msg);
  }
  width_ = static_cast<int>(fmt.fmt.pix.width);
  height_ = static_cast<int>(fmt.fmt.pix.height);
  const int min_bpl = opt_.pixel_format == PixelFormat::kYuyv ? 2 * width_ : width_;
  bytes_per_line_ = std::max<int>(static_cast<int>(fmt.fmt.pix.bytesperline), min_bpl);

  if (opt_.fps > 0.0) {
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    parm.parm.capture.timeperframe.numerator = 1000;
    parm.parm.capture.timeperframe.denominator = static_cast<std::uint32_t>(std::lround(opt_.fps * 1000.0));
    // Not every driver can set the rate; it is a wish, not a requirement.
    (void)xioctl(VIDIOC_S_PARM, &parm);
  }
}

void Grabber::map_ring() {
  v4l2_requestbuffers req{};
  req.count = static_cast<std::uint32_t>(opt_.buffers);
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  if (xioctl(VIDIOC_REQBUFS, &req) == -1) fail("VIDIOC_REQBUFS (mmap streaming)");
  if (req.count < 2) {
    errno = ENOMEM;
    fail("VIDIOC_REQBUFS gave " + std::to_string(req.count) + " buffers, need >= 2");
  }
  buffers_.assign(req.count, Buffer{});
  for (std::uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (xioctl(VIDIOC_QUERYBUF, &b) == -1) fail("VIDIOC_QUERYBUF " + std::to_string(i));
    void* p = dev_->mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, b.m.offset);
    if (p == MAP_FAILED) fail("mmap of buffer " + std::to_string(i));
    buffers_[i] = Buffer{p, b.length};
  }
  for (std::uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (xioctl(VIDIOC_QBUF, &b) == -1) fail("VIDIOC_QBUF " + std::to_string(i));
  }
}

void Grabber::unmap_ring() {
  for (auto& b : buffers_)
    if (b.start) dev_->munmap(b.start, b.length);
  buffers_.clear();
}

void Grabber::open() {
  if (fd_ >= 0) return;
  fd_ = dev_->open(opt_.device, O_RDWR | O_NONBLOCK);
  if (fd_ < 0) {
    const int err = errno;
    fd_ = -1;
    errno = err;
    throw GrabberError("v4l2 device " + opt_.device + ": cannot open: " + errno_text(err));
  }
  vanished_ = false;
  negotiate();
  map_ring();
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (xioctl(VIDIOC_STREAMON, &type) == -1) fail("VIDIOC_STREAMON");
  streaming_ = true;
  lost_ = false;
  last_error_.clear();
}

void Grabber::close() {
  if (fd_ < 0) return;
  if (streaming_) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    (void)dev_->ioctl(fd_, VIDIOC_STREAMOFF, &type);  // may fail on a vanished device: nothing to do
    streaming_ = false;
  }
  unmap_ring();
  if (!vanished_) {
    v4l2_requestbuffers req{};
    req.count = 0;
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    (void)dev_->ioctl(fd_, VIDIOC_REQBUFS, &req);
  }
  dev_->close(fd_);
  fd_ = -1;
}

void Grabber::lose(const std::string& why, bool vanished) {
  lost_ = true;
  vanished_ = vanished;
  ++disconnects_;
  last_error_ = why;
  close();
  next_attempt_ = std::chrono::steady_clock::now() +
                  std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(backoff_s_));
}

GrabStatus Grabber::stream_fault(const std::string& why, int err) {
  // Another fault before any frame: the reopen did not cure it, wait longer.
  if (faults_without_frame_ > 0) backoff_s_ = std::min(2.0 * backoff_s_, opt_.reconnect_max_s);
  ++faults_without_frame_;
  const std::string what = err ? why + ": " + errno_text(err) : why;
  lose(what, err == 0 || is_loss(err));
  if (faults_without_frame_ >= opt_.max_faults_without_frame) {
    fatal_ = "v4l2 device " + opt_.device + ": " + std::to_string(faults_without_frame_) +
             " stream faults in a row without a frame between them, each followed by a reopen; the last: " + what +
             "; giving up";
    throw GrabberError(fatal_);
  }
  return GrabStatus::kDisconnected;
}

GrabStatus Grabber::stall() {
  ++stalls_;
  lose("no frame in " + std::to_string(opt_.timeout_ms) + " ms while streaming: reopening the stream", false);
  return GrabStatus::kTimeout;
}

void Grabber::convert(const Buffer& b, std::size_t bytes_used, cv::Mat& grey) const {
  const auto* data = static_cast<const std::uint8_t*>(b.start);
  switch (opt_.pixel_format) {
    case PixelFormat::kGrey: {
      if (bytes_used < static_cast<std::size_t>(bytes_per_line_) * (height_ - 1) + width_)
        throw GrabberError("v4l2 device " + opt_.device + ": short GREY frame (" + std::to_string(bytes_used) + " bytes)");
      cv::Mat(height_, width_, CV_8UC1, const_cast<std::uint8_t*>(data), bytes_per_line_).copyTo(grey);
      return;
    }
    case PixelFormat::kYuyv: {
      if (bytes_used < static_cast<std::size_t>(bytes_per_line_) * (height_ - 1) + 2 * width_)
        throw GrabberError("v4l2 device " + opt_.device + ": short YUYV frame (" + std::to_string(bytes_used) + " bytes)");
      grey.create(height_, width_, CV_8UC1);
      for (int y = 0; y < height_; ++y) {
        const std::uint8_t* src = data + static_cast<std::size_t>(y) * bytes_per_line_;
        std::uint8_t* dst = grey.ptr<std::uint8_t>(y);
        for (int x = 0; x < width_; ++x) dst[x] = src[2 * x];
      }
      return;
    }
    case PixelFormat::kMjpg: {
      if (!is_whole_jpeg(data, bytes_used))
        throw GrabberError("v4l2 device " + opt_.device + ": truncated MJPG frame (" + std::to_string(bytes_used) +
                           " bytes, no JPEG start or end marker)");
      cv::Mat raw(1, static_cast<int>(bytes_used), CV_8UC1, const_cast<std::uint8_t*>(data));
      cv::Mat decoded = cv::imdecode(raw, cv::IMREAD_GRAYSCALE);
      if (decoded.empty() || decoded.cols != width_ || decoded.rows != height_)
        throw GrabberError("v4l2 device " + opt_.device + ": MJPG frame does not decode to " + std::to_string(width_) +
                           "x" + std::to_string(height_));
      grey = decoded;
      return;
    }
  }
}

GrabStatus Grabber::grab(GrabbedFrame& out) {
  using clock = std::chrono::steady_clock;
  if (!fatal_.empty()) throw GrabberError(fatal_);
  if (fd_ < 0) {
    if (!lost_) throw GrabberError("v4l2 device " + opt_.device + ": grab() before open()");
    const auto now = clock::now();
    if (now < next_attempt_) {
      const auto wait = std::min<clock::duration>(next_attempt_ - now, std::chrono::milliseconds(opt_.timeout_ms));
      std::this_thread::sleep_for(wait);
      if (clock::now() < next_attempt_) return GrabStatus::kDisconnected;
    }
    try {
      open();
      ++reconnects_;
    } catch (const GrabberError& e) {
      lost_ = true;  // open() failures leave fd_ closed; keep trying with a longer back-off
      last_error_ = e.what();
      backoff_s_ = std::min(2.0 * backoff_s_, opt_.reconnect_max_s);
      next_attempt_ = clock::now() +
                      std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(backoff_s_));
      return GrabStatus::kDisconnected;
    }
  }

  // Every error on poll, DQBUF or QBUF closes the device and reopens it: a
  // vanished device comes back on its own, a broken stream (EPIPE, EINVAL,
  // EBADF, ...) usually comes back after a reopen; one that does not ends in
  // a GrabberError after max_faults_without_frame tries.
  const auto deadline = clock::now() + std::chrono::milliseconds(opt_.timeout_ms);
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - clock::now()).count();
    if (left <= 0) return stall();
    short revents = 0;
    const int r = dev_->poll(fd_, static_cast<int>(left), &revents);
    if (r == -1) {
      if (errno == EINTR) continue;
      return stream_fault("poll", errno);
    }
    if (r == 0) return stall();
    if (revents & (POLLERR | POLLHUP | POLLNVAL))
      return stream_fault("poll reported the device gone (revents " + std::to_string(revents) + ")", 0);
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    if (xioctl(VIDIOC_DQBUF, &b) == -1) {
      if (errno == EAGAIN) continue;  // spurious wake-up
      return stream_fault("VIDIOC_DQBUF", errno);
    }
    if (b.index >= buffers_.size())
      return stream_fault("VIDIOC_DQBUF returned buffer index " + std::to_string(b.index) + " outside the ring", 0);
    const bool monotonic =
        (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC &&
        (b.timestamp.tv_sec != 0 || b.timestamp.tv_usec != 0);
    timespec mono_now{};
    clock_gettime(CLOCK_MONOTONIC, &mono_now);
    out.monotonic_s = monotonic ? static_cast<double>(b.timestamp.tv_sec) + 1e-6 * static_cast<double>(b.timestamp.tv_usec)
                                : ts_seconds(mono_now);
    out.stamp_s = out.monotonic_s + monotonic_to_epoch_offset_s();
    out.sequence = b.sequence;
    out.buffer_index = static_cast<int>(b.index);
    const Buffer& buf = buffers_[b.index];
    std::string problem;
    if (b.flags & V4L2_BUF_FLAG_ERROR) {
      problem = "the driver flagged buffer " + std::to_string(b.index) + " as damaged";
    } else if (b.bytesused > buf.length) {
      problem = "bytesused " + std::to_string(b.bytesused) + " exceeds the mapped length " + std::to_string(buf.length) +
                " of buffer " + std::to_string(b.index);
    } else {
      try {
        convert(buf, b.bytesused ? b.bytesused : buf.length, out.grey);
      } catch (const std::exception& e) {  // OpenCV's decoder throws cv::Exception, copies std::bad_alloc
        problem = e.what();
      }
    }
    // Every dequeued buffer goes back to the driver, whatever became of its frame.
    if (xioctl(VIDIOC_QBUF, &b) == -1) return stream_fault("VIDIOC_QBUF", errno);
    if (!problem.empty()) {  // a damaged frame is dropped, the next one awaited
      ++dropped_;
      last_drop_ = problem;
      continue;
    }
    faults_without_frame_ = 0;
    backoff_s_ = opt_.reconnect_initial_s;
    return GrabStatus::kFrame;
  }
}

}  // namespace selfview::v4l2

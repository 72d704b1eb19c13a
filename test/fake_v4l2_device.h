// A fake V4L2 capture device at the ioctl boundary (no kernel device): the
// formats it offers, an mmap ring of real memory, a queue of frames the test
// pushes, EINTR injection, unplug / replug (as another camera too), errno
// injection on poll, DQBUF and QBUF, a stalled stream, and the count of
// buffers dequeued and given back.
#pragma once

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/mman.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <deque>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <mutex>
#include <thread>
#include <vector>

#include "selfview/v4l2/device.h"
#include "selfview/v4l2/grabber.h"

namespace selfview::v4l2::testing {

constexpr std::uint32_t kW = 64, kH = 48;

/// Grabber options for the fake: kW x kH, a ring of 4, back-off 0.02 s doubling to 0.08 s.
inline GrabberOptions fake_options(PixelFormat pf, int timeout_ms) {
  GrabberOptions o;
  o.device = "/dev/fake0";
  o.width = kW;
  o.height = kH;
  o.pixel_format = pf;
  o.buffers = 4;
  o.timeout_ms = timeout_ms;
  o.reconnect_initial_s = 0.02;
  o.reconnect_max_s = 0.08;
  return o;
}

inline timeval monotonic_now() {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return timeval{t.tv_sec, t.tv_nsec / 1000};
}

struct FakeFormat {
  std::uint32_t fourcc = V4L2_PIX_FMT_GREY;
  std::uint32_t width = 0, height = 0;
  std::uint32_t bytes_per_line = 0;  ///< 0: packed
};

struct FakeFrame {
  std::vector<std::uint8_t> bytes;
  timeval timestamp{};  ///< monotonic
  bool error = false;   ///< V4L2_BUF_FLAG_ERROR
  std::optional<std::uint32_t> bytesused;  ///< what DQBUF reports instead of bytes.size()
};

/// A kW x kH GREY frame whose every pixel encodes `tag` plus its position (so content and stride errors show).
inline std::uint8_t expected_pixel(int tag, int x, int y) { return static_cast<std::uint8_t>((tag * 7 + x + 3 * y) & 0xff); }
inline FakeFrame grey_frame(int tag, std::uint32_t bpl = kW) {
  FakeFrame f;
  f.bytes.assign(static_cast<size_t>(bpl) * kH, 0xEE);
  for (std::uint32_t y = 0; y < kH; ++y)
    for (std::uint32_t x = 0; x < kW; ++x)
      f.bytes[y * bpl + x] = expected_pixel(tag, static_cast<int>(x), static_cast<int>(y));
  f.timestamp = monotonic_now();
  return f;
}

enum class FakeCall { kPoll, kDqbuf, kQbuf };
inline const char* to_string(FakeCall c) {
  switch (c) {
    case FakeCall::kPoll: return "poll";
    case FakeCall::kDqbuf: return "VIDIOC_DQBUF";
    case FakeCall::kQbuf: return "VIDIOC_QBUF";
  }
  return "?";
}

class FakeV4l2Device final : public Device {
 public:
  explicit FakeV4l2Device(std::vector<FakeFormat> formats) : formats_(std::move(formats)) {}

  // --- test controls -------------------------------------------------------
  void push_frame(FakeFrame f) {
    std::lock_guard<std::mutex> l(m_);
    pending_.push_back(std::move(f));
  }
  void unplug() {
    std::lock_guard<std::mutex> l(m_);
    present_ = false;
  }
  void replug() {
    std::lock_guard<std::mutex> l(m_);
    present_ = true;
  }
  /// What VIDIOC_QUERYCAP reports from now on (a replug of another camera).
  void set_identity(std::string card, std::string bus_info) {
    std::lock_guard<std::mutex> l(m_);
    card_ = std::move(card);
    bus_info_ = std::move(bus_info);
  }
  /// The next `times` calls of `call` fail with `err`; times < 0: every call until clear_faults().
  /// QBUF faults hit only the re-queue of a dequeued buffer, not the ring's first QBUFs.
  void inject(FakeCall call, int err, int times = 1) {
    std::lock_guard<std::mutex> l(m_);
    faults_[call] = Fault{err, times};
  }
  void clear_faults() {
    std::lock_guard<std::mutex> l(m_);
    faults_.clear();
  }
  /// Injected faults that have fired, and when the last one did.
  int faults_fired() const {
    std::lock_guard<std::mutex> l(m_);
    return faults_fired_;
  }
  std::chrono::steady_clock::time_point last_fault_time() const {
    std::lock_guard<std::mutex> l(m_);
    return last_fault_time_;
  }
  /// The stream delivers nothing until `until` (poll times out, DQBUF gives EAGAIN); with
  /// cured_by_reopen the next open() ends it, as it does for a hung UVC camera.
  void stall(std::chrono::steady_clock::time_point until, bool cured_by_reopen) {
    std::lock_guard<std::mutex> l(m_);
    stall_until_ = until;
    stall_cured_by_reopen_ = cured_by_reopen;
  }
  std::size_t pending() const {
    std::lock_guard<std::mutex> l(m_);
    return pending_.size();
  }
  /// Successful DQBUFs, and QBUFs of a dequeued buffer (tried, failed or not), since construction.
  int dequeues() const {
    std::lock_guard<std::mutex> l(m_);
    return dequeues_;
  }
  int requeue_attempts() const {
    std::lock_guard<std::mutex> l(m_);
    return requeue_attempts_;
  }
  /// Buffers of the open session that were dequeued and not queued back.
  int held() const {
    std::lock_guard<std::mutex> l(m_);
    return static_cast<int>(held_.size());
  }
  /// The next `n` ioctls fail with EINTR.
  void inject_eintr(int n) {
    std::lock_guard<std::mutex> l(m_);
    eintr_ = n;
  }
  /// Let S_FMT fail with EINVAL instead of adjusting (some drivers do).
  void refuse_unknown_formats(bool on) { refuse_ = on; }

  int opens() const { return locked(opens_); }
  int open_attempts() const { return locked(open_attempts_); }
  int open_fds() const { return locked(fd_) >= 0 ? 1 : 0; }
  int mapped() const { return locked(mapped_); }
  int eintr_seen() const { return locked(eintr_seen_); }
  bool streaming() const { return locked(streaming_); }
  /// Order in which buffers were dequeued / queued by index.
  const std::vector<int>& dequeued() const { return dequeued_; }
  const std::vector<int>& queued() const { return queued_; }
  std::vector<std::chrono::steady_clock::time_point> open_attempt_times;
  std::uint32_t requested_timeperframe_den = 0;

  // --- Device --------------------------------------------------------------
  int open(const std::string&, int) override {
    std::lock_guard<std::mutex> l(m_);
    ++open_attempts_;
    open_attempt_times.push_back(std::chrono::steady_clock::now());
    if (!present_) return set_errno(ENOENT);
    if (fd_ >= 0) return set_errno(EBUSY);
    fd_ = 7;
    ++opens_;
    if (stall_cured_by_reopen_) stall_until_ = {};
    current_ = formats_.empty() ? FakeFormat{} : formats_.front();
    return fd_;
  }
  int close(int fd) override {
    std::lock_guard<std::mutex> l(m_);
    if (fd != fd_) return set_errno(EBADF);
    fd_ = -1;
    streaming_ = false;
    queue_.clear();
    held_.clear();
    return 0;
  }
  int ioctl(int fd, unsigned long request, void* arg) override {
    std::lock_guard<std::mutex> l(m_);
    if (fd != fd_) return set_errno(EBADF);
    if (eintr_ > 0) {
      --eintr_;
      ++eintr_seen_;
      return set_errno(EINTR);
    }
    if (!present_) return set_errno(ENODEV);
    switch (request) {
      case VIDIOC_QUERYCAP: {
        auto* c = static_cast<v4l2_capability*>(arg);
        std::memset(c, 0, sizeof(*c));
        std::strncpy(reinterpret_cast<char*>(c->driver), "fake", sizeof(c->driver) - 1);
        std::strncpy(reinterpret_cast<char*>(c->card), card_.c_str(), sizeof(c->card) - 1);
        std::strncpy(reinterpret_cast<char*>(c->bus_info), bus_info_.c_str(), sizeof(c->bus_info) - 1);
        c->capabilities = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING | V4L2_CAP_DEVICE_CAPS;
        c->device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
        return 0;
      }
      case VIDIOC_ENUM_FMT: {
        auto* d = static_cast<v4l2_fmtdesc*>(arg);
        std::vector<std::uint32_t> codes;
        for (const auto& f : formats_)
          if (std::find(codes.begin(), codes.end(), f.fourcc) == codes.end()) codes.push_back(f.fourcc);
        if (d->index >= codes.size()) return set_errno(EINVAL);
        d->pixelformat = codes[d->index];
        return 0;
      }
      case VIDIOC_ENUM_FRAMESIZES: {
        auto* s = static_cast<v4l2_frmsizeenum*>(arg);
        std::uint32_t k = 0;
        for (const auto& f : formats_) {
          if (f.fourcc != s->pixel_format) continue;
          if (k++ == s->index) {
            s->type = V4L2_FRMSIZE_TYPE_DISCRETE;
            s->discrete.width = f.width;
            s->discrete.height = f.height;
            return 0;
          }
        }
        return set_errno(EINVAL);
      }
      case VIDIOC_S_FMT: {
        if (streaming_) return set_errno(EBUSY);
        auto* f = static_cast<v4l2_format*>(arg);
        const FakeFormat* best = nullptr;
        for (const auto& o : formats_)
          if (o.fourcc == f->fmt.pix.pixelformat && o.width == f->fmt.pix.width && o.height == f->fmt.pix.height)
            best = &o;
        if (!best) {
          if (refuse_ || formats_.empty()) return set_errno(EINVAL);
          best = &formats_.front();  // adjust like a real driver
        }
        current_ = *best;
        f->fmt.pix.pixelformat = current_.fourcc;
        f->fmt.pix.width = current_.width;
        f->fmt.pix.height = current_.height;
        f->fmt.pix.bytesperline = line_bytes();
        f->fmt.pix.sizeimage = image_bytes();
        return 0;
      }
      case VIDIOC_S_PARM: {
        auto* p = static_cast<v4l2_streamparm*>(arg);
        requested_timeperframe_den = p->parm.capture.timeperframe.denominator;
        return 0;
      }
      case VIDIOC_REQBUFS: {
        auto* r = static_cast<v4l2_requestbuffers*>(arg);
        if (r->memory != V4L2_MEMORY_MMAP) return set_errno(EINVAL);
        if (streaming_) return set_errno(EBUSY);
        buffers_.assign(r->count, std::vector<std::uint8_t>(image_bytes() ? image_bytes() : 1));
        queue_.clear();
        held_.clear();
        return 0;
      }
      case VIDIOC_QUERYBUF: {
        auto* b = static_cast<v4l2_buffer*>(arg);
        if (b->index >= buffers_.size()) return set_errno(EINVAL);
        b->length = static_cast<std::uint32_t>(buffers_[b->index].size());
        b->m.offset = b->index * 4096u;
        return 0;
      }
      case VIDIOC_QBUF: {
        auto* b = static_cast<v4l2_buffer*>(arg);
        const bool requeue = held_.count(static_cast<int>(b->index)) > 0;
        if (requeue) ++requeue_attempts_;
        if (requeue && fire(FakeCall::kQbuf)) return -1;
        if (b->index >= buffers_.size()) return set_errno(EINVAL);
        for (int q : queue_)
          if (q == static_cast<int>(b->index)) return set_errno(EINVAL);  // queued twice
        queue_.push_back(static_cast<int>(b->index));
        queued_.push_back(static_cast<int>(b->index));
        held_.erase(static_cast<int>(b->index));
        return 0;
      }
      case VIDIOC_DQBUF: {
        auto* b = static_cast<v4l2_buffer*>(arg);
        if (fire(FakeCall::kDqbuf)) return -1;
        if (!streaming_) return set_errno(EINVAL);
        if (queue_.empty() || pending_.empty() || stalled()) return set_errno(EAGAIN);
        const int i = queue_.front();
        queue_.pop_front();
        FakeFrame f = std::move(pending_.front());
        pending_.pop_front();
        auto& buf = buffers_[static_cast<size_t>(i)];
        const size_t n = std::min(buf.size(), f.bytes.size());
        if (n > 0) std::memcpy(buf.data(), f.bytes.data(), n);  // an empty frame has no data()
        b->index = static_cast<std::uint32_t>(i);
        b->bytesused = f.bytesused ? *f.bytesused : static_cast<std::uint32_t>(f.bytes.size());
        b->flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | (f.error ? V4L2_BUF_FLAG_ERROR : 0);
        b->timestamp = f.timestamp;
        b->sequence = sequence_++;
        dequeued_.push_back(i);
        held_.insert(i);
        ++dequeues_;
        return 0;
      }
      case VIDIOC_STREAMON:
        if (queue_.empty()) return set_errno(EINVAL);
        streaming_ = true;
        return 0;
      case VIDIOC_STREAMOFF:
        streaming_ = false;
        queue_.clear();
        return 0;
      default:
        return set_errno(ENOTTY);
    }
  }
  void* mmap(void*, std::size_t length, int, int, int fd, off_t offset) override {
    std::lock_guard<std::mutex> l(m_);
    const size_t i = static_cast<size_t>(offset / 4096);
    if (fd != fd_ || i >= buffers_.size() || length > buffers_[i].size()) {
      errno = EINVAL;
      return MAP_FAILED;
    }
    ++mapped_;
    return buffers_[i].data();
  }
  int munmap(void*, std::size_t) override {
    std::lock_guard<std::mutex> l(m_);
    --mapped_;
    return 0;
  }
  int poll(int fd, int timeout_ms, short* revents) override {
    const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    for (;;) {
      {
        std::lock_guard<std::mutex> l(m_);
        if (fire(FakeCall::kPoll)) return -1;
        if (fd != fd_) {
          *revents = POLLNVAL;
          return 1;
        }
        if (!present_) {
          *revents = POLLERR;
          return 1;
        }
        if (streaming_ && !queue_.empty() && !pending_.empty() && !stalled()) {
          *revents = POLLIN;
          return 1;
        }
      }
      if (std::chrono::steady_clock::now() >= end) {
        *revents = 0;
        return 0;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }

  std::uint32_t line_bytes() const {
    if (current_.bytes_per_line) return current_.bytes_per_line;
    return current_.fourcc == V4L2_PIX_FMT_YUYV ? 2 * current_.width : current_.width;
  }
  std::uint32_t image_bytes() const {
    if (current_.fourcc == V4L2_PIX_FMT_MJPEG) return current_.width * current_.height;  // ample for a JPEG
    return line_bytes() * current_.height;
  }

 private:
  static int set_errno(int e) {
    errno = e;
    return -1;
  }
  struct Fault {
    int err = 0;
    int times = 0;
  };
  /// Under m_: whether an injected fault on `call` fires now (errno is then set).
  bool fire(FakeCall call) {
    auto it = faults_.find(call);
    if (it == faults_.end() || it->second.times == 0) return false;
    if (it->second.times > 0) --it->second.times;
    ++faults_fired_;
    last_fault_time_ = std::chrono::steady_clock::now();
    errno = it->second.err;
    return true;
  }
  template <class T>
  T locked(const T& v) const {
    std::lock_guard<std::mutex> l(m_);
    return v;
  }
  bool stalled() const { return std::chrono::steady_clock::now() < stall_until_; }

  mutable std::mutex m_;
  std::vector<FakeFormat> formats_;
  FakeFormat current_;
  bool present_ = true, streaming_ = false, refuse_ = false;
  int fd_ = -1, opens_ = 0, open_attempts_ = 0, mapped_ = 0, eintr_ = 0, eintr_seen_ = 0;
  std::uint32_t sequence_ = 0;
  std::vector<std::vector<std::uint8_t>> buffers_;
  std::deque<int> queue_;
  std::deque<FakeFrame> pending_;
  std::vector<int> dequeued_, queued_;
  std::string card_ = "Fake Camera", bus_info_ = "usb-0000:00:14.0-1";
  std::map<FakeCall, Fault> faults_;
  int faults_fired_ = 0, dequeues_ = 0, requeue_attempts_ = 0;
  std::chrono::steady_clock::time_point last_fault_time_{}, stall_until_{};
  bool stall_cured_by_reopen_ = false;
  std::set<int> held_;
};

}  // namespace selfview::v4l2::testing

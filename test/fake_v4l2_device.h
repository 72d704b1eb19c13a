// A fake V4L2 capture device at the ioctl boundary (no kernel device): the
// formats it offers, an mmap ring of real memory, a queue of frames the test
// pushes, EINTR injection, and unplug / replug.
#pragma once

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <thread>
#include <vector>

#include "selfview/v4l2/device.h"

namespace selfview::v4l2::testing {

struct FakeFormat {
  std::uint32_t fourcc = V4L2_PIX_FMT_GREY;
  std::uint32_t width = 0, height = 0;
  std::uint32_t bytes_per_line = 0;  ///< 0: packed
};

struct FakeFrame {
  std::vector<std::uint8_t> bytes;
  timeval timestamp{};  ///< monotonic
  bool error = false;   ///< V4L2_BUF_FLAG_ERROR
};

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
  /// The next `n` ioctls fail with EINTR.
  void inject_eintr(int n) {
    std::lock_guard<std::mutex> l(m_);
    eintr_ = n;
  }
  /// Let S_FMT fail with EINVAL instead of adjusting (some drivers do).
  void refuse_unknown_formats(bool on) { refuse_ = on; }

  int opens() const { return opens_; }
  int open_attempts() const { return open_attempts_; }
  int open_fds() const { return fd_ >= 0 ? 1 : 0; }
  int mapped() const { return mapped_; }
  int eintr_seen() const { return eintr_seen_; }
  bool streaming() const { return streaming_; }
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
    current_ = formats_.empty() ? FakeFormat{} : formats_.front();
    return fd_;
  }
  int close(int fd) override {
    std::lock_guard<std::mutex> l(m_);
    if (fd != fd_) return set_errno(EBADF);
    fd_ = -1;
    streaming_ = false;
    queue_.clear();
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
        if (b->index >= buffers_.size()) return set_errno(EINVAL);
        for (int q : queue_)
          if (q == static_cast<int>(b->index)) return set_errno(EINVAL);  // queued twice
        queue_.push_back(static_cast<int>(b->index));
        queued_.push_back(static_cast<int>(b->index));
        return 0;
      }
      case VIDIOC_DQBUF: {
        auto* b = static_cast<v4l2_buffer*>(arg);
        if (!streaming_) return set_errno(EINVAL);
        if (queue_.empty() || pending_.empty()) return set_errno(EAGAIN);
        const int i = queue_.front();
        queue_.pop_front();
        FakeFrame f = std::move(pending_.front());
        pending_.pop_front();
        auto& buf = buffers_[static_cast<size_t>(i)];
        const size_t n = std::min(buf.size(), f.bytes.size());
        std::memcpy(buf.data(), f.bytes.data(), n);
        b->index = static_cast<std::uint32_t>(i);
        b->bytesused = static_cast<std::uint32_t>(f.bytes.size());
        b->flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | (f.error ? V4L2_BUF_FLAG_ERROR : 0);
        b->timestamp = f.timestamp;
        b->sequence = sequence_++;
        dequeued_.push_back(i);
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
        if (fd != fd_) {
          *revents = POLLNVAL;
          return 1;
        }
        if (!present_) {
          *revents = POLLERR;
          return 1;
        }
        if (streaming_ && !queue_.empty() && !pending_.empty()) {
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
  std::mutex m_;
  std::vector<FakeFormat> formats_;
  FakeFormat current_;
  bool present_ = true, streaming_ = false, refuse_ = false;
  int fd_ = -1, opens_ = 0, open_attempts_ = 0, mapped_ = 0, eintr_ = 0, eintr_seen_ = 0;
  std::uint32_t sequence_ = 0;
  std::vector<std::vector<std::uint8_t>> buffers_;
  std::deque<int> queue_;
  std::deque<FakeFrame> pending_;
  std::vector<int> dequeued_, queued_;
};

}  // namespace selfview::v4l2::testing

// The system calls a V4L2 grabber makes, behind an interface so that tests can
// put a fake device at the ioctl boundary (no kernel device needed) and the
// real one goes through libv4l2 (v4l2_open / v4l2_ioctl / v4l2_mmap, which also
// converts formats the driver does not offer natively).
//
// Every call follows the POSIX convention: -1 (or MAP_FAILED) and errno set.
#pragma once

#include <sys/types.h>

#include <cstddef>
#include <memory>
#include <string>

namespace selfview::v4l2 {

class Device {
 public:
  virtual ~Device() = default;
  virtual int open(const std::string& path, int flags) = 0;
  virtual int close(int fd) = 0;
  virtual int ioctl(int fd, unsigned long request, void* arg) = 0;
  virtual void* mmap(void* addr, std::size_t length, int prot, int flags, int fd, off_t offset) = 0;
  virtual int munmap(void* addr, std::size_t length) = 0;
  /// poll(2) on one descriptor for POLLIN; `revents` receives the events.
  virtual int poll(int fd, int timeout_ms, short* revents) = 0;
};

/// The real device through libv4l2.
std::shared_ptr<Device> make_libv4l2_device();

}  // namespace selfview::v4l2

// The real V4L2 device through libv4l2 (format conversion in user space when
// the driver lacks the asked format, e.g. GREY from a YUYV-only webcam).
#include <libv4l2.h>
#include <poll.h>

#include "selfview/v4l2/device.h"

namespace selfview::v4l2 {

namespace {

class Libv4l2Device final : public Device {
 public:
  int open(const std::string& path, int flags) override { return v4l2_open(path.c_str(), flags, 0); }
  int close(int fd) override { return v4l2_close(fd); }
  int ioctl(int fd, unsigned long request, void* arg) override { return v4l2_ioctl(fd, request, arg); }
  void* mmap(void* addr, std::size_t length, int prot, int flags, int fd, off_t offset) override {
    return v4l2_mmap(addr, length, prot, flags, fd, offset);
  }
  int munmap(void* addr, std::size_t length) override { return v4l2_munmap(addr, length); }
  int poll(int fd, int timeout_ms, short* revents) override {
    pollfd p{fd, POLLIN, 0};
    const int r = ::poll(&p, 1, timeout_ms);
    if (revents) *revents = p.revents;
    return r;
  }
};

}  // namespace

std::shared_ptr<Device> make_libv4l2_device() { return std::make_shared<Libv4l2Device>(); }

}  // namespace selfview::v4l2

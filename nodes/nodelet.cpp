// selfview/SelfViewNodelet: the SelfViewNode inside a nodelet manager, so it
// can share a process (and images, zero-copy) with a camera driver.
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>

#include "selfview_node.h"

namespace selfview {

class SelfViewNodelet : public nodelet::Nodelet {
 private:
  void onInit() override {
    try {
      node_ = std::make_unique<SelfViewNode>(getMTNodeHandle(), getMTPrivateNodeHandle());
    } catch (const std::exception& e) {
      NODELET_FATAL("%s", e.what());
      throw;
    }
  }
  std::unique_ptr<SelfViewNode> node_;
};

}  // namespace selfview

PLUGINLIB_EXPORT_CLASS(selfview::SelfViewNodelet, nodelet::Nodelet)

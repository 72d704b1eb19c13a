// selfview_node: the SelfViewNode in its own process (the nodelet
// selfview/SelfViewNodelet runs the same class inside a nodelet manager).
#include <iostream>

#include <ros/ros.h>

#include "selfview_node.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "selfview");
  try {
    selfview::SelfViewNode node(ros::NodeHandle(), ros::NodeHandle("~"));
    ros::spin();
  } catch (const std::exception& e) {
    // To the terminal as well: rosconsole may not reach it (e.g. under roslaunch without --screen).
    std::cerr << e.what() << std::endl;
    ROS_FATAL("%s", e.what());
    return 1;
  }
  return selfview::source_exit_code();  // non-zero when the source failed for good
}

# Included before catkin_package(): the catkin packages the node uses, its
# message and service (msg/, srv/) and the dynamic_reconfigure config (their
# generators must run first).
set(SELFVIEW_CATKIN_COMPONENTS
  tf2 tf2_ros tf2_eigen tf2_geometry_msgs geometry_msgs sensor_msgs std_msgs diagnostic_msgs std_srvs
  cv_bridge image_transport camera_info_manager diagnostic_updater dynamic_reconfigure nodelet pluginlib)
find_package(catkin REQUIRED COMPONENTS roscpp message_generation ${SELFVIEW_CATKIN_COMPONENTS})
add_message_files(DIRECTORY msg FILES Status.msg)
add_service_files(DIRECTORY srv FILES CalibrateOffline.srv)
generate_messages(DEPENDENCIES std_msgs geometry_msgs)
generate_dynamic_reconfigure_options(cfg/Selfview.cfg)

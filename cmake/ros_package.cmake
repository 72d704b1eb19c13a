# Included before catkin_package(): the catkin packages the node uses and the
# dynamic_reconfigure config (its generator must run first).
set(SELFVIEW_CATKIN_COMPONENTS
  tf2 tf2_ros tf2_eigen tf2_geometry_msgs geometry_msgs sensor_msgs diagnostic_msgs std_srvs
  cv_bridge image_transport diagnostic_updater dynamic_reconfigure nodelet pluginlib)
find_package(catkin REQUIRED COMPONENTS roscpp ${SELFVIEW_CATKIN_COMPONENTS})
generate_dynamic_reconfigure_options(cfg/Selfview.cfg)

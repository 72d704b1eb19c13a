# The step-drift rostest's timeline (test/rostest/node_step_drift.test): the mount slips at once by 2 deg
# about the camera's y axis, then at once by 1.5 deg back about its x axis (both beyond the recalibration
# limits of config/online.yaml).
version: 1
events:
  - {name: slip, t_s: 3.0, type: disturb, axis_in_cam: [0.0, 1.0, 0.0], pivot_in_cam_m: [0.0, 0.0, -0.02], angle_rad: 0.034907}
  - {name: slip_back, t_s: 8.0, type: disturb, axis_in_cam: [1.0, 0.0, 0.0], pivot_in_cam_m: [0.0, 0.03, -0.02], angle_rad: -0.026180}

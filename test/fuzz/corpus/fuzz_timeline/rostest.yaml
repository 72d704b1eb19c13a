# The rostest's timeline (test/rostest/node_sim.test): an update-sized step, a
# recalibration-sized step, then the camera stops for 2 s and comes back.
version: 1
events:
  - {name: cable_pull, t_s: 3.0, type: disturb, axis_in_cam: [0.0, 1.0, 0.0], pivot_in_cam_m: [0.0, 0.0, -0.02], angle_rad: 0.0035}
  - {name: loosened_mount, t_s: 6.5, type: disturb, axis_in_cam: [1.0, 0.0, 0.0], pivot_in_cam_m: [0.0, 0.03, -0.02], angle_rad: -0.0175}
  - {name: camera_stops, t_s: 10.0, type: blackout, duration_s: 2.0}

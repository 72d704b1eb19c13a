# The demo's scripted disturbances (format: config/README.md, "Simulation
# timeline"). SI units: seconds, radians, metres in the camera frame.
version: 1
duration_s: 0            # 0: run until stopped
events:
  - name: cable_pull      # the cable tugs the camera: a small turn about its y axis
    t_s: 3.0
    type: disturb
    axis_in_cam: [0.0, 1.0, 0.0]
    pivot_in_cam_m: [0.0, 0.0, -0.02]   # the mount's hinge, 2 cm behind the optical centre
    angle_rad: 0.0035                   # 0.2 deg: inside the update limits
  - name: loosened_mount  # a screw gives: a larger turn about x, over half a second
    t_s: 8.0
    type: disturb
    axis_in_cam: [1.0, 0.0, 0.0]
    pivot_in_cam_m: [0.0, 0.03, -0.02]
    angle_rad: -0.0175                  # 1 deg: beyond the recalibration limit
    ramp_s: 0.5
  - name: slow_creep      # the mount creeps: 0.1 deg over 4 s
    t_s: 13.0
    type: disturb
    axis_in_cam: [0.0, 0.0, 1.0]
    pivot_in_cam_m: [0.0, 0.0, 0.0]
    angle_rad: 0.00175
    ramp_s: 4.0

# The demo 0             #0: runimeline"). SI units: seconds, radians, metres in the camera frame.
version: 1
duration_s: 0            # 0: run until stopped
events:
  - name: cable_pull      # the cable tugs the camera: a small turn about its y axis
    t_s: 3.0
    type: [0.0, 0.0, 1.0]
    pivot_in_cam_m: [0.0, 0.0, 0.0]
    angle_rad: 0.00175
    ramp_s: 4.0

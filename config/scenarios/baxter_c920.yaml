# A Rethink Robotics electric parallel gripper with its extended narrow fingers and a Logitech C920
# webcam (a UVC device) strapped to the wrist (see config/scenarios/README.md). SI units throughout.
# Sources of the figures:
#   camera  Logitech's C920 specification: 1920 x 1080, diagonal field of view 78 deg. Its 640 x 480
#           mode keeps the vertical field of view of 1920 x 1080 and crops the sides (measured by
#           W. Wimsatt, "Logitech C920 Angle of View", 2013).
#   gripper rethink_ee_description, urdf/electric_gripper/fingers/extended_narrow.xacro: each finger
#           is a box 10 mm (across) x 13.5 mm (along the closing axis) x 112.7 mm long.
# Assumed, not in those sources: the lens distortion (the specification gives none), the strap's
# tilt and distance, the opening, the plate, the light and the sensor's noise.
version: 1
name: baxter_c920
seed: 920

camera:                     # 640 x 480
  width: 640
  height: 480
  f_px: 604.0               # 1920 x 1080: 1101.5 / tan(39 deg) = 1360 px on the diagonal; x 480 / 1080
  kappa_px2: 1.2e-7         # assumed: 2 % barrel at the image corner (r = 400 px)

gripper:
  # Inner faces at x = +-15 mm (a 30 mm opening), fingers 13.5 mm thick along x and 10 mm deep
  # along y. The camera is on the -y side.
  points:
    - {name: inner_left_front,  xyz_m: [-0.015,  -0.005, 0.0], inner: true}
    - {name: inner_right_front, xyz_m: [ 0.015,  -0.005, 0.0], inner: true}
    - {name: inner_right_back,  xyz_m: [ 0.015,   0.005, 0.0], inner: true}
    - {name: inner_left_back,   xyz_m: [-0.015,   0.005, 0.0], inner: true}
    - {name: outer_right_front, xyz_m: [ 0.0285, -0.005, 0.0]}
    - {name: outer_left_front,  xyz_m: [-0.0285, -0.005, 0.0]}

mount:
  tilt_rad: 0.4363323       # 25 deg
  pan_rad: 0.05             # the strap sits a little off the jaw's centre line (about 3 deg)
  distance_m: 0.090
  aim_in_gripper_m: [0.0, 0.0, 0.0]

plate:                      # a 7 x 7 print, 8 mm pitch
  rows: 7
  cols: 7
  pitch_m: 0.008
  disc_diameter_m: 0.004

fingers:
  opening_m: 0.030
  thickness_m: 0.0135
  depth_m: 0.010
  length_m: 0.1127

scene:
  plate_albedo: 0.85
  disc_albedo: 0.08
  plate_margin_m: 0.006
  finger_albedo: 0.55       # anodised aluminium
  finger_specular: 0.15
  finger_shininess: 30.0
  table_albedo: 0.70
  plate_table_gap_m: 0.025
  table_distance_m: 0.070
  to_light_in_cam: [-0.30, 0.45, -0.84]
  ambient: 0.45
  object: true
  object_size_m: [0.022, 0.010, 0.025]
  object_centre_in_gripper_m: [0.0, 0.001, 0.055]
  object_albedo: 0.30

imaging:                    # a webcam in office light
  psf_sigma_px: 0.8
  read_noise_grey: 2.5
  shot_noise: true
  electrons_per_grey: 25.0
  gain_grey: 210.0
  offset_grey: 8.0
  vignetting: 0.30
  motion_blur_px: 0.0
  bits: 8
  jpeg_quality: 90          # the webcam's MJPEG stream

noise:
  corner_sigma_px: 0.06
  # The off-line noise model measured on this set-up, pooled over three runs of `evaluate --mode
  # offline` at seeds other than the tables' (--seed 7 --trials 150, 11 and 13 at --trials 300):
  # the PCC corners' detector-covariance scale ("corner_noise" cov_scale 1.174, 1.216, 1.210) and
  # the single-view discs' excess f variance ("single_view_focal" 0.17, 0.23, 0.33; one run's is
  # uncertain by about +-0.1). The paper's scenario measures 0.98 and 0.64, the Franka's 1.03, 0.51.
  pcc_corner_cov_scale: 1.21
  disc_focal_excess_variance: 0.26

# 100 trials a case, not the paper's 20: these cases have no paper cells, and their targets are the
# bound (1.3x the CRLB). An rms over n trials is uncertain by about 1/sqrt(2n): 16 % over 20 trials,
# as much as the margin the target leaves; 7 % over 100.

cases:
  - name: strap_slip
    description: the strap slips round the wrist; TCP displaced about 2 mm mostly along camera x
    axis_in_cam: [0.0, -1.0, 0.0]
    pivot_in_cam_m: [0.0, -0.012, -0.020]
    tcp_displacement_m: 0.0020
    spread: 0.0004
    axis_jitter_rad: 0.035
    trials: 100
  - name: strap_tilt
    description: the strap loosens and the camera nods; TCP displaced about 3 mm mostly along camera y
    axis_in_cam: [1.0, 0.0, 0.0]
    pivot_in_cam_m: [0.0, -0.012, -0.020]
    tcp_displacement_m: 0.0030
    spread: 0.0003
    axis_jitter_rad: 0.035
    trials: 100

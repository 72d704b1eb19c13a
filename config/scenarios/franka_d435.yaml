# A Franka Hand with its standard fingertips and the colour camera of an Intel RealSense D435 (a
# UVC device) on a bracket at the hand (see config/scenarios/README.md). SI units throughout.
# Sources of the figures:
#   camera  Intel RealSense D400 series datasheet (337029), colour sensor of the D435: OmniVision
#           OV2740, 1920 x 1080, 1.88 mm, f/2.0, HFOV 69.4 deg, VFOV 42.5 deg, distortion <= 1.5 %,
#           fixed focus, rolling shutter.
#   gripper franka_ros, franka_description/robots/common/franka_hand.xacro: the rubber fingertip is a
#           box 17.5 mm (across) x 15.2 mm (along the closing axis) x 18.5 mm (along the approach)
#           whose inner face moves with the finger joint (0 to 40 mm each: up to 80 mm open), on a
#           finger 54.5 mm long from the carriage to the tip; the fingertips' visual colour is a dark
#           grey (0.262).
# Assumed, not in those sources: the bracket (tilt, distance), the plate, the light, the sensor's
# noise and the defocus of a lens focused far beyond 0.13 m.
version: 1
name: franka_d435
seed: 435

camera:                     # the D435's colour stream at 1280 x 720 (2/3 of the sensor's 1920 x 1080)
  width: 1280
  height: 720
  f_px: 925.0               # 640 / tan(69.4/2 deg) = 924; 360 / tan(42.5/2 deg) = 926
  kappa_px2: 2.8e-8         # 1.5 % barrel at the image corner (r = 734 px): 0.015 / 734^2

gripper:
  # Fingertip corners in the gripper frame (origin = TCP, x along the jaw, z along the approach):
  # inner faces at x = +-20 mm (a 40 mm opening), tips 15.2 mm thick along x and 17.5 mm deep
  # along y. The camera is on the -y side.
  points:
    - {name: inner_left_front,  xyz_m: [-0.020,  -0.00875, 0.0], inner: true}
    - {name: inner_right_front, xyz_m: [ 0.020,  -0.00875, 0.0], inner: true}
    - {name: inner_right_back,  xyz_m: [ 0.020,   0.00875, 0.0], inner: true}
    - {name: inner_left_back,   xyz_m: [-0.020,   0.00875, 0.0], inner: true}
    - {name: outer_right_front, xyz_m: [ 0.0352, -0.00875, 0.0]}
    - {name: outer_left_front,  xyz_m: [-0.0352, -0.00875, 0.0]}

mount:                      # a bracket on the hand's flange, beside the fingers
  tilt_rad: 0.6108652       # 35 deg
  distance_m: 0.130
  aim_in_gripper_m: [0.0, 0.0, 0.0]

plate:                      # a 9 x 7 print, 12 mm pitch
  rows: 7
  cols: 9
  pitch_m: 0.012
  disc_diameter_m: 0.006

fingers:
  opening_m: 0.040
  thickness_m: 0.0152
  depth_m: 0.0175
  length_m: 0.0545

scene:
  plate_albedo: 0.80
  disc_albedo: 0.06
  plate_margin_m: 0.008
  finger_albedo: 0.26       # the dark grey rubber tips
  table_albedo: 0.75
  plate_table_gap_m: 0.030
  table_distance_m: 0.080
  to_light_in_cam: [0.25, 0.50, -0.83]
  ambient: 0.40
  object: true
  object_size_m: [0.030, 0.014, 0.030]
  object_centre_in_gripper_m: [0.0, 0.002, 0.060]
  object_albedo: 0.45

imaging:                    # a 1.4 um pixel: fewer electrons per grey than the paper's CCD
  psf_sigma_px: 1.0
  read_noise_grey: 3.0
  shot_noise: true
  electrons_per_grey: 20.0
  gain_grey: 220.0
  offset_grey: 10.0
  vignetting: 0.25
  motion_blur_px: 0.0
  bits: 8

noise:
  corner_sigma_px: 0.07
  # The off-line noise model measured on this set-up, pooled over three runs of `evaluate --mode
  # offline` at seeds other than the tables' (--seed 7 --trials 150, 11 and 13 at --trials 300):
  # the PCC corners' detector-covariance scale ("corner_noise" cov_scale 1.057, 1.017, 1.020) and
  # the single-view discs' excess f variance ("single_view_focal" 0.60, 0.47, 0.49; one run's is
  # uncertain by about +-0.1). The paper's scenario measures 0.98 and 0.64, the Baxter's 1.21, 0.26.
  pcc_corner_cov_scale: 1.03
  disc_focal_excess_variance: 0.51

# 100 trials a case, not the paper's 20: these cases have no paper cells, and their targets are the
# bound (1.3x the CRLB). An rms over n trials is uncertain by about 1/sqrt(2n): 16 % over 20 trials,
# as much as the margin the target leaves; 7 % over 100.

cases:
  - name: cable_pull
    description: the camera's cable pulls the bracket sideways; TCP displaced about 1.5 mm mostly along camera x
    axis_in_cam: [0.0, -1.0, 0.0]
    pivot_in_cam_m: [0.0, -0.015, -0.030]
    tcp_displacement_m: 0.0015
    spread: 0.0003
    axis_jitter_rad: 0.035
    trials: 100
  - name: bracket_tilt
    description: the bracket's screw loosens and the tilt changes; TCP displaced about 4 mm mostly along camera y
    axis_in_cam: [1.0, 0.0, 0.0]
    pivot_in_cam_m: [0.0, -0.015, -0.030]
    tcp_displacement_m: 0.0040
    spread: 0.0002
    axis_jitter_rad: 0.035
    trials: 100

# The set-up of Meinicke & Zhang, section 5 (see config/scenarios/README.md).
# SI units throughout: metres, radians (degrees only in comments).
version: 1
name: paper
seed: 1995

camera:                     # Panasonic WV-KS152, 7.5 mm lens, CCIR frames
  width: 768
  height: 576
  f_px: 962.0               # "f ~ 962 pixel"
  kappa_px2: 1.9e-7         # undistorted = distorted * (1 + kappa r^2), r in pixels
  # principal_point_px: [383.5, 287.5]   # default: the image centre

gripper:
  # Fingertip corners in the gripper frame: origin = TCP, x along the jaw, z along the
  # approach (into the plate when pressed on it), x-y = the contact plane. Fingers with
  # inner faces at x = +-25 mm, 10 mm thick, fingertips 16 mm deep along y. The camera is
  # on the -y side, so "front" corners face it. The four inner corners form the rectangle
  # centred on the TCP; of the outer corners one per finger is visible.
  points:
    - {name: inner_left_front,  xyz_m: [-0.025, -0.008, 0.0], inner: true}
    - {name: inner_right_front, xyz_m: [ 0.025, -0.008, 0.0], inner: true}
    - {name: inner_right_back,  xyz_m: [ 0.025,  0.008, 0.0], inner: true}
    - {name: inner_left_back,   xyz_m: [-0.025,  0.008, 0.0], inner: true}
    - {name: outer_right_front, xyz_m: [ 0.035, -0.008, 0.0]}
    - {name: outer_left_front,  xyz_m: [-0.035, -0.008, 0.0]}

mount:
  tilt_rad: 0.5585054       # 32 deg: "the camera is tilted about 32 degrees"
  distance_m: 0.100         # optical centre to the TCP along the optical axis
  aim_in_gripper_m: [0.0, 0.0, 0.0]

plate:                      # laser print of an 8 x 8 array of discs
  rows: 8
  cols: 8
  pitch_m: 0.010
  disc_diameter_m: 0.005

fingers:                    # the parallel jaws as boxes (renderer); the points above are their tip corners
  opening_m: 0.050
  thickness_m: 0.010
  depth_m: 0.016
  length_m: 0.120

scene:                      # what the synthetic camera sees besides the gripper
  plate_albedo: 0.80
  disc_albedo: 0.06
  plate_margin_m: 0.008
  finger_albedo: 0.70
  table_albedo: 0.75
  table_texture: 1.0
  plate_table_gap_m: 0.030  # the foam block under the plate
  table_distance_m: 0.080   # table beyond the fingertips in on-line frames
  to_light_in_cam: [0.25, 0.50, -0.83]
  ambient: 0.40
  object: true              # a block on the table between the fingers (Fig. 1)
  object_size_m: [0.018, 0.014, 0.030]
  object_centre_in_gripper_m: [0.0, 0.002, 0.065]
  object_albedo: 0.25

imaging:                    # an ordinary industrial CCD, not a clean drawing
  psf_sigma_px: 0.7
  read_noise_grey: 2.0
  shot_noise: true
  electrons_per_grey: 60.0
  gain_grey: 220.0
  offset_grey: 12.0
  vignetting: 0.15
  motion_blur_px: 0.0
  bits: 8

noise:
  corner_sigma_px: 0.05     # sub-pixel corners from edge intersection (points mode)

cases:
  - name: table1
    description: cable drawn to the right; TCP displaced about 1.5 mm +- 0.3 mm mostly along camera x
    axis_in_cam: [0.0, -1.0, 0.0]      # the camera pans; TCP moves to +x in the image
    pivot_in_cam_m: [0.0, -0.010, -0.025]
    tcp_displacement_m: 0.0015
    spread: 0.0003
    axis_jitter_rad: 0.035             # 2 deg
    trials: 20
    paper:                              # Table 1 (mm), for printing beside our figures
      methods:
        3P-U: {mean_mm: [0.23, 0.08, 0.38], max_mm: [0.29, 0.09, 0.54]}
        4P-U: {mean_mm: [0.02, 0.00, 0.04], max_mm: [0.03, 0.01, 0.07]}
        5P-U: {mean_mm: [0.02, 0.01, 0.05], max_mm: [0.04, 0.02, 0.09]}
        4P-R: {mean_mm: [0.07, 0.01, 0.15], max_mm: [0.10, 0.01, 0.29]}
        5P-R: {mean_mm: [0.07, 0.01, 0.17], max_mm: [0.09, 0.02, 0.29]}
  - name: table2
    description: attachment loosened and tilt changed; TCP displaced about 4.5 mm +- 0.2 mm mostly along camera y
    axis_in_cam: [1.0, 0.0, 0.0]       # the tilt changes; TCP moves along camera y
    pivot_in_cam_m: [0.0, -0.010, -0.025]
    tcp_displacement_m: 0.0045
    spread: 0.0002
    axis_jitter_rad: 0.035
    trials: 20
    paper:                              # Table 2 (mm)
      methods:
        3P-U: {mean_mm: [0.22, 0.08, 0.54], max_mm: [0.26, 0.09, 0.64]}
        4P-U: {mean_mm: [0.02, 0.01, 0.21], max_mm: [0.03, 0.02, 0.27]}
        5P-U: {mean_mm: [0.02, 0.01, 0.24], max_mm: [0.04, 0.02, 0.31]}
        4P-R: {mean_mm: [0.09, 0.02, 0.07], max_mm: [0.13, 0.03, 0.13]}
        5P-R: {mean_mm: [0.09, 0.02, 0.09], max_mm: [0.10, 0.03, 0.17]}

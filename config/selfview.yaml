# Parameters of the selfview node / nodelet (loaded into its private
# namespace by launch/selfview.launch and launch/demo.launch). SI units:
# metres, radians, seconds; pixels for image quantities.

# --- where the frames come from -------------------------------------------------
source: v4l2                 # v4l2 | topic | sim
# source: v4l2, under usb_cam's names (the older v4l2/device, v4l2/width, v4l2/height,
# v4l2/pixel_format and v4l2/fps are still read, and win when set)
video_device: /dev/video0
image_width: 768             # must be the calibrated size (camera.yaml); anything else stops the node at start
image_height: 576
pixel_format: YUYV           # YUYV (luma used) | MJPG or mjpeg (decoded to grey) | GREY
framerate: 30.0              # requested frame rate (a wish: not every driver can set it)
v4l2:
  buffers: 4                 # mmap ring size
  timeout_ms: 1000           # no frame for this long reopens the stream (with back-off), as does an error; at least two frame periods at framerate
topic:
  image: image_raw           # sensor_msgs/Image (mono8 or convertible), resolved in the node's namespace
  transport: raw             # image_transport hint: raw | compressed | ...
  camera_info: auto          # true: image_transport::CameraSubscriber, the image with the camera_info of the
                             # same stamp (the sibling topic, e.g. /usb_cam/camera_info); false: the image
                             # alone; auto: true when that camera_info topic is advertised when the node starts
                             # (set true when the node may start before the camera)
sim:                         # the simulated camera (see config/README.md, "Simulation timeline")
  scenario: ""               # scenario YAML (config/scenarios/paper.yaml)
  timeline: ""               # disturbance timeline YAML (config/sim/demo_timeline.yaml)
  fps: 30.0
  supersamples: 34           # renderer supersampling (a Fibonacci number)
  seed: 1                    # imaging noise of frame k uses seed + k
  truth_frame: camera_optical_frame_truth   # tf child of gripper_frame carrying the true transform
  config_dir: /tmp/selfview_sim_config      # when no files are given, the scenario's camera.yaml,
                                            # gripper.yaml, hand_eye.yaml are exported here and read back

# --- calibration files (written by the off-line calibration; config/README.md) ---
camera_file: ""              # camera.yaml   (required unless source: sim or camera_info_url is given)
camera_info_url: ""          # or usb_cam's: the camera's ROS calibration (file:///.../ost.yaml, package://...),
                             # fitted to selfview's model; refused when the fit's worst error exceeds 0.05 px
gripper_file: ""             # gripper.yaml
hand_eye_file: ""            # hand_eye.yaml: the reference the on-line estimate starts from and ~reset returns to
save_file: ""                # where ~save writes (atomically); "": <hand_eye stem>.online.yaml beside
                             # hand_eye_file; never hand_eye_file itself (config/README.md, "~save")
plate:                       # the disc plate, for ~calibrate_offline (gripper parked flat on it)
  rows: 8
  cols: 8
  pitch_m: 0.010
  disc_diameter_m: 0.005
offline_timeout_s: 5.0       # ~calibrate_offline tries frames this long for one that passes its gate
offline:                     # the gate of ~calibrate_offline's PCC solve (config/README.md)
  min_corners: 4             # fingertip corners the solve must use
  max_plate_rms_px: 0.5      # the plate pose's disc reprojection rms
  max_change_deg: 5.0        # a result farther from the current reference is implausible ...
  max_change_mm: 20.0        # ... (eq 14's delta and d)

# --- outputs ---------------------------------------------------------------------
gripper_frame: gripper       # tf parent; the transform sent is gripper_from_cam
camera_frame: camera_optical_frame   # tf child (ROS optical frame: x right, y down, z forward)
camera_root_frame: ""        # non-empty (e.g. camera_link): the camera driver's URDF owns camera_root_frame ->
                             # camera_frame; the node sends gripper_frame -> camera_root_frame so that the chain
                             # equals gripper_from_cam, and nothing while that transform is missing
hold_tf_rate_hz: 10.0        # while no frame is measured (start, hold, stale, lost) the held transform is
                             # re-sent at this rate, stamped now; 0: measured frames only (no reference either)
                             # (config/README.md, "What the tf carries"; ~status tells them apart)
publish_pose: true           # ~pose (geometry_msgs/PoseWithCovarianceStamped, camera in the gripper frame)
source_timeout_s: 0.5        # diagnostics ERROR when no frame arrived for this long
max_future_stamp_s: 0.5      # a frame stamped further ahead of the clock is refused (as zero, repeated
                             # and backward stamps are)
diagnostic_interval_s: 0.5   # /diagnostics period
latency_log: ""              # CSV of per-frame latency and CPU (benchmark); "": none
jaw_opening_m: 0.0           # the gripper's opening when fixed and known; <= 0: the model's (or estimated)

# --- the on-line calibrator (eq 14 limits, gates, filter) -------------------------
online_file: ""              # the calibrator's settings (config/online.yaml, written by `selfview sweep`;
                             # the launch files give it); "": OnlineOptions' defaults (the same, rounded)
# A key below that is set overrides the file; unset keys keep the file's value.
# What is in force is written back to the parameter server before the
# dynamic_reconfigure server starts (config/README.md, "The node's health policy").
# All but the first five can also be changed at run time (dynamic_reconfigure,
# cfg/Selfview.cfg); a change that fails validation is refused and reported back.
update_method: iterated      # first_order (the paper's eq 13) | exact (SE(3)) | iterated (Gauss-Newton, ML)
recalibration_method: visp   # visp | ippe | sqpnp | iterated
estimate_jaw_opening: false  # the opening as a 7th unknown (needs >= 4 corners)
use_side_lines: true         # beyond the paper: the vertical finger edges in the motion solve (they pin
                             # the camera's turn about the coplanar fingertips; README, "How it works")
weigh_corners_by_covariance: true  # the iterated update weighs each corner by its predicted covariance
# update_limit_deg:          # update (eq 17) while the motion from the base stays within these ...
# update_limit_mm:           #   (d: the camera centre's displacement, eq 14)
# recalibrate_limit_deg:     # ... recalibrate (exterior orientation) beyond these; in between keep the mode
# recalibrate_limit_mm:
# max_prediction_offset_px:  # reject a corner this far from its prediction (gross outliers only)
# max_reprojection_px:       # leave-one-out gate on each corner's reprojection error
# max_residual_px:           # hold (no tf) a frame whose rms residual exceeds this
# min_corners:               # hold (no tf) with fewer usable corners (>= 3)
filter: true                 # smooth the measured motion over frames (fading memory, jump reset);
                             # the node turns it on (the calibrator's default is off)
# filter_time_constant_s:
# jump_threshold:            # Mahalanobis distance (6 dof) that resets the filter
# stale_after_s:             # held estimate reported stale after this long without a measurement
# lost_after_s:              # mode lost after this long without a measurement
# sigma_px:                  # corner noise for the covariance and the filter; <= 0: estimated

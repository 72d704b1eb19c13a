version: 1
source: "fuzz seed"
method: pcc
image: "plate.png"
cam_from_gripper: [[1, 0, 0, 0], [0, 1, 0, 0.03], [0, 0, 1, 0.2], [0, 0, 0, 1]]
rms_px: 0.1
tcp_covariance_m2: [[1e-8, 0, 0], [0, 1e-8, 0], [0, 0, 1e-8]]
covariance: [[1e-6, 0, 0, 0, 0, 0], [0, 1e-6, 0, 0, 0, 0], [0, 0, 1e-6, 0, 0, 0], [0, 0, 0, 1e-8, 0, 0], [0, 0, 0, 0, 1e-8, 0], [0, 0, 0, 0, 0, 1e-8]]
gripper_points:
  - {name: p1, xyz_m: [0.02, 0.005, 0.0]}
camera:
  width: 768
  height: 576
  fx: 962.5
  fy: 962.5
  cx: 383.5
  cy: 287.5
  kappa_px2: 1.9e-07
  kdu: 0.176

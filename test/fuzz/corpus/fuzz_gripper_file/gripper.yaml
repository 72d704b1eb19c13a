version: 1
fingers:
  opening_m: 0.04
  thickness_m: 0.01
  depth_m: 0.02
  length_m: 0.05
points:
  - {name: p1, xyz_m: [0.02, 0.005, 0.0]}
  - {name: p2, xyz_m: [-0.02, 0.005, 0.0], inner: true}
corners: [p1, p2]
nominal_cam_from_gripper: [[1, 0, 0, 0], [0, 1, 0, 0.03], [0, 0, 1, 0.2], [0, 0, 0, 1]]

version: 1
pattern: "circles:8x8:0.01:0.005"
views: 2
rms_px: 0.071
fixed: [aspect]
std:
  fx: 0.4
  kdu: 0.002
camera:
  width: 768
  height: 576
  fx: 962.5
  fy: 962.5
  cx: 380.25
  cy: 287.5
  kappa_px2: 1.9e-07
  kdu: 0.176
per_view_rms_px: [0.07, 0.072]
per_view:
  - image: "a.png"
    points: 60
    rms_px: 0.07
    cam_from_plate: [[1, 0, 0, 0.01], [0, 1, 0, -0.02], [0, 0, 1, 0.12], [0, 0, 0, 1]]

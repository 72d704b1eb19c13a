# On-line calibrator defaults (OnlineOptions, include/selfview/online/calibrator.h).
# Limits derived by `selfview sweep config/scenarios/paper.yaml --max-mm 10 --steps 11 --trials 6`:
# the paper's 4P update's TCP error stays above sqrt(2) x the 4P ViSP recalibration's from
# 2.01 mm of TCP displacement on (exact update: 2.01, iterated: -1.00; -1 = never within
# the sweep): its linearisation error then exceeds the corner noise's share;
# update below 0.9x, recalibrate beyond 1.1x of it, expressed as eq 14's delta and d.
version: 1
corner_gamma: 1
corner_pixel_fit: false
estimate_jaw_opening: false
filter: false
filter_time_constant_s: 2
jump_threshold: 22.5
lost_after_s: 5
max_corner_std_sigmas: 3
max_prediction_offset_px: 100
max_reprojection_px: 0.6
max_residual_px: 0.5
max_side_line_residual_px: 0.3
min_corners: 3
min_recalibration_corners: 4
recalibrate_limit_deg: 1.01375
recalibrate_limit_mm: 0.474887
recalibration_method: visp
side_line_floor_px: 0.03
sigma_px: 0.05
stale_after_s: 0.5
update_limit_deg: 0.829431
update_limit_mm: 0.388544
update_method: iterated
use_side_lines: true
weigh_corners_by_covariance: true

# On-line calibrator defaults (OnlineOptions, include/selfview/online/calibrator.h).
# Placeholder until `selfview sweep` derives the limits (see config/README.md).
version: 1
update_limit_deg: 0.5
update_limit_mm: 3.0
recalibrate_limit_deg: 0.7
recalibrate_limit_mm: 4.0
update_method: iterated
recalibration_method: visp

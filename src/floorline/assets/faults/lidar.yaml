# Lidar faults: bad beams and bursts of adjacent beams (dirt, glass, lost packets).
name: lidar
description: NaN, +inf and dropped beams; bursts of dropped adjacent beams
lidar:
  nan_prob: 0.01
  inf_prob: 0.02
  drop_prob: 0.02
  drop_value: 0.0           # what drivers report for an invalid point (below range_min)
  burst_prob: 0.1           # per scan
  burst_min_beams: 5
  burst_max_beams: 40       # 40 × 0.25° = 10°
  burst_kind: drop

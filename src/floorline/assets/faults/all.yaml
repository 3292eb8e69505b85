# Every fault family of the other presets at once.
name: all
description: camera, lidar, odometry, latency and actuation faults together
camera:
  drop_prob: 0.05           # 1 frame in 20 never arrives
  black_prob: 0.01
  overexposed_prob: 0.02
  overexposure_gain: 3.0
  blur_prob: 1.0
  blur_px: 0.0
  blur_px_per_rad_s: 8.0    # fx 381 px × 20 ms exposure: 7.6 px at 1 rad/s
  blur_px_per_m_s: 4.0      # the floor's image flow near the bottom rows at 0.5 m/s: ~2 px
  blur_max_px: 40.0
  jpeg_prob: 1.0            # a compressed video stream: every frame
  jpeg_quality: 40
lidar:
  nan_prob: 0.01
  inf_prob: 0.02
  drop_prob: 0.02
  drop_value: 0.0           # what drivers report for an invalid point (below range_min)
  burst_prob: 0.1           # per scan
  burst_min_beams: 5
  burst_max_beams: 40       # 40 × 0.25° = 10°
  burst_kind: drop
odometry:
  translation_std_m_per_sqrt_m: 0.015
  heading_std_deg_per_sqrt_m: 0.5
  heading_std_deg_per_turn: 1.0       # turning in place: σ 1° per full turn
  scale_bias_std: 0.0
  heading_bias_std_deg_per_m: 0.0
  correction_period_s: 10.0
  correction_residual_m: 0.05
  correction_residual_deg: 1.0
latency:
  latency_s: 0.1
  jitter_s: 0.1
command:
  v_noise_std_mps: 0.01
  w_noise_std_rps: 0.02
  v_noise_frac: 0.05        # σ 5 % of the commanded speed
  w_noise_frac: 0.05
  slip_rate_hz: 0.1         # a slip every 10 s on average
  slip_duration_s: 0.5
  slip_fraction_min: 0.3    # the robot moves 30–80 % of what was commanded while it slips
  slip_fraction_max: 0.8

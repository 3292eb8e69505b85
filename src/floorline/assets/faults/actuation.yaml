# Actuation: noisy motor commands and wheel slip.
name: actuation
description: Gaussian command noise and wheel slip
command:
  v_noise_std_mps: 0.01
  w_noise_std_rps: 0.02
  v_noise_frac: 0.05        # σ 5 % of the commanded speed
  w_noise_frac: 0.05
  slip_rate_hz: 0.1         # a slip every 10 s on average
  slip_duration_s: 0.5
  slip_fraction_min: 0.3    # the robot moves 30–80 % of what was commanded while it slips
  slip_fraction_max: 0.8

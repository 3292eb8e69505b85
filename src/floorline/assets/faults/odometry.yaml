# Odometry drift as a random walk in the distance travelled, with a localisation fix every 10 s.
# After 10 m straight without a fix: along-track σ 4.7 cm, cross-track σ 16 cm (1.7 % of the
# distance), heading σ 1.6°. The fix bounds it: just before each one (5 m at 0.5 m/s since the last)
# along-track σ ≈ 6 cm, cross-track σ ≈ 12 cm, however far the robot has driven.
name: odometry
description: 1.5 % and 0.5° per metre (random walk), localisation every 10 s
odometry:
  translation_std_m_per_sqrt_m: 0.015
  heading_std_deg_per_sqrt_m: 0.5
  heading_std_deg_per_turn: 1.0       # turning in place: σ 1° per full turn
  scale_bias_std: 0.0
  heading_bias_std_deg_per_m: 0.0
  correction_period_s: 10.0
  correction_residual_m: 0.05
  correction_residual_deg: 1.0

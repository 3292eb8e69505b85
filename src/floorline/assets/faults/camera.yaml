# Camera faults of a cheap USB camera on a moving robot.
name: camera
description: dropped, black and over-exposed frames, speed-scaled motion blur, JPEG artefacts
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

# Perception latency: the plan is built on a frame 100–200 ms old.
name: latency
description: frames 100–200 ms old
latency:
  latency_s: 0.1
  jitter_s: 0.1

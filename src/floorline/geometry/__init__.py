"""Frames, transforms and the camera model (DESIGN §3, §5.3)."""

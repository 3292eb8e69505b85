"""The closed loop: perception modes and the navigator (DESIGN §5.6)."""

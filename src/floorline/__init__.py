"""floorline: camera-only navigation for low-cost indoor robots."""

__version__ = "0.1.0"

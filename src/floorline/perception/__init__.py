"""Perception: from a drivable mask to obstacle points in the world (``perception.obstacle_points``).

Import-light: numpy only; the column scan lives in ``segmentation.boundary`` (torch-free).
"""

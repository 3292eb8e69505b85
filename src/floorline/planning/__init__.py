"""Planning: global reference path, Frenet frame, DP rough path, bounds and the piecewise-jerk QP.

Import-light on purpose: import the submodule you need (``floorline.planning.local_planner``).
"""

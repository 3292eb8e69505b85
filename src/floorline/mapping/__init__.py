"""Mapping: the camera-fed log-odds occupancy grid and the prior map (walls, map_server maps).

Import-light: import the submodule you need (``floorline.mapping.occupancy``, ``floorline.mapping.prior_map``).
"""

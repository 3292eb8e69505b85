"""Perception: from sensors to rays in the map frame, the same for every mode.

- ``modes``: the perception modes (``model``, ``classic``, ``oracle``, ``lidar``, ``blind``);
- ``column_scan``: the column scan of a drivable mask (key obstacle pixels), numpy only;
- ``obstacle_points``: back-projection of the key pixels onto the floor: the frame's rays.

Import-light: numpy only; a segmenter is loaded only by the ``model`` mode.
"""

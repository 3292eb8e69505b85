"""File formats shared with the ROS world: map_server maps (``map_server.py``) and more."""

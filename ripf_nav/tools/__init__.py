"""Orchestration over ROS 2: demo, offline and live replay, bag play, multi-robot runs."""

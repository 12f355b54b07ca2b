# noqa: A005
# A005 (module shadows a builtin module): the house layout names this layer ripf_nav.io;
# absolute imports never make it shadow the standard library's io.
"""Files and bytes: parameter and scenario YAML, rosbag2 bags, CDR; no rclpy, no messages."""

"""Files and bytes: parameter and scenario YAML, rosbag2 bags, CDR; no rclpy, no messages."""

"""Signals of a recorded loop read back from a rosbag2 bag with rosbags (no rclpy)."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Sequence

import numpy as np
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore


def read_topics(bag: Path, topics: Sequence[str]) -> Dict[str, List[tuple]]:
    """``{topic: [(log_time_ns, message), ...]}`` in log-time order for the given topics."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    out: Dict[str, List[tuple]] = {topic: [] for topic in topics}
    with Reader(bag) as reader:
        connections = [c for c in reader.connections if c.topic in out]
        for connection, log_time, raw in reader.messages(connections=connections):
            out[connection.topic].append(
                (log_time, typestore.deserialize_cdr(raw, connection.msgtype)))
    return out


def recorded_trajectory(bag: Path, topic: str = '/pose') -> np.ndarray:
    """``(K, 2)`` positions of the recorded poses, in log-time order."""
    poses = read_topics(Path(bag), [topic])[topic]
    return np.array([(m.pose.position.x, m.pose.position.y) for _, m in poses],
                    float).reshape(-1, 2)

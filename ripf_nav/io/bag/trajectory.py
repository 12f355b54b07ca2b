"""Signals of a recorded loop read back from a bag through :class:`BagReader` (no rclpy)."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Sequence

import numpy as np

from ripf_nav.io.bag.reader import BagReader


def read_topics(bag: Path, topics: Sequence[str]) -> Dict[str, List[tuple]]:
    """
    ``{topic: [(log_time_ns, message), ...]}`` in log-time order for the given topics.

    Parameters
    ----------
    bag : Path
        Bag directory or MCAP file (a damaged one reads as far as it can).
    topics : sequence of str
        Topic names; a topic the bag lacks maps to ``[]``.

    Returns
    -------
    dict
        Messages as rosbags objects (Jazzy type store, else the bag's own definitions).

    """
    reader = BagReader(bag)
    out: Dict[str, List[tuple]] = {topic: [] for topic in topics}
    for message in reader.messages(out):
        out[message.connection.topic].append((message.log_time, reader.deserialize(message)))
    return out


def recorded_trajectory(bag: Path, topic: str = '/pose') -> np.ndarray:
    """``(K, 2)`` positions [m] of the recorded poses, in log-time order."""
    poses = read_topics(Path(bag), [topic])[topic]
    return np.array([(m.pose.position.x, m.pose.position.y) for _, m in poses],
                    float).reshape(-1, 2)

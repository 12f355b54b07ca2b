"""
Signals of a recorded loop read back from a bag through :class:`BagReader` (no rclpy).

Poses as a path (:func:`recorded_trajectory`) or timed (:func:`recorded_poses`), and the
``obstacles`` lists as one timed track per obstacle and one chain per wall
(:func:`recorded_obstacles`), for the run's figures (:mod:`ripf_nav.report.run_plot`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Sequence, Tuple

import numpy as np

from ripf_nav.core.perception.obstacle_view import CHAIN_PREFIX
from ripf_nav.io.bag.reader import BagReader
from ripf_nav.io.cdr import decode_marker_tracks, decode_pose_stamped
from ripf_nav.io.messages import (time_to_seconds, tracked_obstacles_from_msg,
                                  tracked_obstacles_from_rows)

#: The message types the fast CDR readers (:mod:`ripf_nav.io.cdr`) know.
POSE_TYPE = 'geometry_msgs/msg/PoseStamped'
MARKER_ARRAY_TYPE = 'visualization_msgs/msg/MarkerArray'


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


def recorded_poses(bag: Path, topic: str = '/pose') -> Tuple[np.ndarray, np.ndarray]:
    """
    Header stamps and positions of the recorded poses, in log-time order.

    Read with :func:`ripf_nav.io.cdr.decode_pose_stamped` (the full deserialiser for another
    layout), as the offline replay reads them.

    Parameters
    ----------
    bag : Path
        Bag directory or MCAP file.
    topic : str
        A ``geometry_msgs/msg/PoseStamped`` topic.

    Returns
    -------
    times : numpy.ndarray
        ``(K,)`` header stamps [s].
    positions : numpy.ndarray
        ``(K, 2)`` positions [m].

    """
    reader = BagReader(Path(bag))
    rows = []
    for message in reader.messages([topic]):
        fields = (decode_pose_stamped(message.data)
                  if message.connection.msgtype == POSE_TYPE else None)
        if fields is None:            # another layout: the full deserialiser
            msg = reader.deserialize(message)
            rows.append((time_to_seconds(msg.header.stamp), msg.pose.position.x,
                         msg.pose.position.y))
        else:
            sec, nanosec, _, (x, y, *_) = fields
            rows.append((sec + nanosec * 1e-9, x, y))
    table = np.array(rows, float).reshape(-1, 3)
    return table[:, 0], table[:, 1:3]


@dataclass(frozen=True)
class ObstacleTrack:
    """One obstacle's recorded positions, keyed by its marker ``ns/id``."""

    key: str                 #: :func:`ripf_nav.io.messages.marker_key` of its markers
    times: np.ndarray        #: (M,) header stamps, increasing [s]
    centres: np.ndarray      #: (M, 2) positions [m]
    radius: float            #: radius in its last marker [m]

    def moving(self, tolerance: float = 0.01) -> bool:
        """Whether it ever moved more than ``tolerance`` [m] from its first position."""
        if len(self.centres) < 2:
            return False
        return bool(np.hypot(*(self.centres - self.centres[0]).T).max() > tolerance)


@dataclass(frozen=True)
class RecordedObstacles:
    """What an ``obstacles`` topic recorded: one track per obstacle, one chain per wall."""

    tracks: Dict[str, ObstacleTrack] = field(default_factory=dict)
    #: chain namespace (``wall_<k>``) -> ``((N, 2) centres, (N,) radii)`` as last published
    chains: Dict[str, Tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)


def recorded_obstacles(bag: Path, topic: str = '/obstacles') -> RecordedObstacles:
    """
    Read an ``obstacles`` MarkerArray topic back as tracks (moving people) and chains (walls).

    Each ADD CYLINDER/SPHERE marker's ``ns``/``id`` names its track and its header stamp
    times the point (the planner's reading: :func:`ripf_nav.io.cdr.decode_marker_tracks`
    straight from the CDR bytes, else the full deserialiser); a point whose stamp is not
    later than its track's last one (a latched list delivered again) is dropped.  Markers
    whose namespace starts with :data:`ripf_nav.core.perception.obstacle_view.CHAIN_PREFIX` are a
    wall's circles: not tracks, the chain as last published.

    Parameters
    ----------
    bag : Path
        Bag directory or MCAP file.
    topic : str
        A ``visualization_msgs/msg/MarkerArray`` topic.

    Returns
    -------
    RecordedObstacles
        Tracks and chains, each in the order first seen.

    """
    points: Dict[str, List[tuple]] = {}
    chains: Dict[str, Tuple[np.ndarray, np.ndarray]] = {}
    reader = BagReader(Path(bag))
    for message in reader.messages([topic]):
        rows = (decode_marker_tracks(message.data)
                if message.connection.msgtype == MARKER_ARRAY_TYPE else None)
        if rows is None:              # another layout: the full deserialiser
            centres, radii, _, keys, stamps = tracked_obstacles_from_msg(
                reader.deserialize(message))
        else:
            centres, radii, _, keys, stamps = tracked_obstacles_from_rows(rows)
        latest: Dict[str, Tuple[list, list]] = {}
        for centre, radius, key, stamp in zip(centres, radii, keys, stamps):
            namespace = key.rsplit('/', 1)[0]
            if namespace.startswith(CHAIN_PREFIX):
                chain = latest.setdefault(namespace, ([], []))
                chain[0].append(centre)
                chain[1].append(radius)
                continue
            track = points.setdefault(key, [])
            if not track or stamp > track[-1][0]:
                track.append((float(stamp), float(centre[0]), float(centre[1]), float(radius)))
        for namespace, (centres_k, radii_k) in latest.items():
            chains[namespace] = (np.array(centres_k, float).reshape(-1, 2),
                                 np.array(radii_k, float))
    tracks = {}
    for key, rows in points.items():
        table = np.array(rows, float).reshape(-1, 4)
        tracks[key] = ObstacleTrack(key, table[:, 0], table[:, 1:3], float(table[-1, 3]))
    return RecordedObstacles(tracks, chains)

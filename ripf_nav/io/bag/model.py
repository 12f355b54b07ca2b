"""
What a bag holds, as the readers hand it out: topics, messages, damage; QoS profiles.

No MCAP parsing here (:mod:`ripf_nav.io.bag.reader` for intact files, :mod:`ripf_nav.io.bag.scan`
for damaged ones), no rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, NamedTuple

import yaml

# rosbag2 before version 9 (and some tools) wrote QoS enums as numbers (rmw's values).
_QOS_ENUMS = {
    'history': {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'},
    'reliability': {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                    4: 'best_available'},
    'durability': {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
                   4: 'best_available'},
    'liveliness': {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
                   5: 'best_available'},
}


class BagReadError(ValueError):
    """The input holds no readable bag (missing, not MCAP, unsupported); one-line reason."""


@dataclass(frozen=True)
class Damage:
    """
    One problem found while reading, and what it cost.

    Attributes
    ----------
    kind : str
        ``missing_metadata``, ``bad_metadata``, ``missing_file``, ``metadata_mismatch``,
        ``missing_footer``, ``truncated``, ``corrupt``, ``crc_mismatch``, ``unknown_channel``.
    file : str
        The file concerned (relative to the bag directory where it is in one).
    detail : str
        One line for a human.

    """

    kind: str
    file: str
    detail: str

    def as_dict(self) -> dict:
        """``{kind, file, detail}``."""
        return {'kind': self.kind, 'file': self.file, 'detail': self.detail}


@dataclass(frozen=True)
class Connection:
    """
    One topic of the bag (one MCAP channel, merged across files by name and type).

    Attributes
    ----------
    id : int
        Index in :attr:`BagReader.connections`.
    topic : str
        Topic name, e.g. ``/pose``.
    msgtype : str
        ``pkg/msg/Name``.
    definition : str
        ``ros2msg`` definition text with dependencies ('' if the bag has none).
    serialization_format : str
        ``cdr``.
    type_hash : str
        ``RIHS01_...`` or ''.
    offered_qos : tuple of dict
        The recorded publishers' offered profiles, rosbag2 version-9 layout
        (:func:`ripf_nav.io.bag.writer.qos_to_dict`): ``history``, ``depth``, ``reliability``,
        ``durability``, ``deadline``, ``lifespan``, ``liveliness``, ...

    """

    id: int  # noqa: A003 (the name rosbags' Connection uses; callers read .id)
    topic: str
    msgtype: str
    definition: str = ''
    serialization_format: str = 'cdr'
    type_hash: str = ''
    offered_qos: tuple = field(default=())


class BagMessage(NamedTuple):
    """
    One recorded message (immutable).

    A named tuple: one is made per message read, and a frozen dataclass is dearer to build
    (see BENCHMARKS.md).

    Attributes
    ----------
    connection : Connection
        Its topic.
    log_time : int
        Receipt time on the recorder's clock [ns].
    publish_time : int
        Send time as recorded [ns].
    sequence : int
        Per-channel sequence number as recorded.
    data : bytes
        The serialised (CDR) message.

    """

    connection: Connection
    log_time: int
    publish_time: int
    sequence: int
    data: bytes

    def __repr__(self) -> str:
        return (f'BagMessage(topic={self.connection.topic!r}, log_time={self.log_time}, '
                f'{len(self.data)} bytes)')


# --- QoS and channel metadata --------------------------------------------------------------------
def normalise_qos(profile: dict) -> dict:
    """
    Return a QoS profile dict with policy names (not numbers) and int depth.

    Parameters
    ----------
    profile : dict
        As found in ``metadata.yaml`` or channel metadata (version 9 names or older numbers).

    Returns
    -------
    dict
        The same keys, enums as lower-case names.

    """
    out = dict(profile)
    for key, names in _QOS_ENUMS.items():
        value = out.get(key)
        if isinstance(value, int):
            out[key] = names.get(value, 'unknown')
        elif isinstance(value, str):
            out[key] = value.lower()
    if 'depth' in out:
        out['depth'] = int(out['depth'] or 0)
    return out


def parse_qos_profiles(value) -> tuple:
    """
    Offered QoS profiles from a YAML string (channel metadata, rosbag2 < 9) or a list.

    Returns
    -------
    tuple of dict
        :func:`normalise_qos` of each; empty for '' or an unparseable value.

    """
    if isinstance(value, str):
        if not value.strip():
            return ()
        try:
            value = load_yaml(value)
        except yaml.YAMLError:
            return ()
    if not isinstance(value, list):
        return ()
    return tuple(normalise_qos(p) for p in value if isinstance(p, dict))


def qos_summary(profiles: Iterable[dict]) -> str:
    """``reliable, transient_local, depth 1`` for each profile, joined by ``; ``."""
    return '; '.join(f"{p.get('reliability', '?')}, {p.get('durability', '?')}, "
                     f"depth {p.get('depth', '?')}" for p in profiles) or 'none recorded'


def load_yaml(text: str):
    """``yaml.safe_load`` through libyaml when PyYAML has it (faster; see BENCHMARKS.md)."""
    return yaml.load(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))

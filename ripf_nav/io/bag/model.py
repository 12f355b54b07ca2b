"""
What a bag holds, as the readers hand it out: topics, messages, damage; QoS profiles.

No MCAP parsing here (:mod:`ripf_nav.io.bag.reader` for intact files, :mod:`ripf_nav.io.bag.scan`
for damaged ones), no rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, NamedTuple

from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos
import yaml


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
        (:func:`offered_qos`): ``history``, ``depth``, ``reliability``, ``durability``, ...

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
def offered_qos(profiles) -> tuple:
    """
    Offered QoS profiles in the rosbag2 version-9 layout, from a bag's metadata.

    Parameters
    ----------
    profiles : str or list
        Channel metadata ``offered_qos_profiles`` (a YAML string) or ``metadata.yaml``'s list;
        version-9 names or older (rmw) numbers.

    Returns
    -------
    tuple of dict
        ``{history, depth, reliability, durability, deadline {sec, nsec}, lifespan, liveliness,
        liveliness_lease_duration, avoid_ros_namespace_conventions}``, enums as lower-case
        names (``unknown`` for a value rmw does not define); empty for '' or what does not
        parse.  rosbags' ``parse_qos`` and ``dump_qos_v9`` (not in its ``__all__``: the pinned
        version is checked by ``test/test_bag_qos.py``); YAML through :func:`load_yaml`.

    """
    try:
        if isinstance(profiles, str):
            profiles = load_yaml(profiles) if profiles.strip() else []
        return tuple(dump_qos_v9(parse_qos(profiles or [])))
    except (yaml.YAMLError, KeyError, TypeError, AttributeError):
        return ()


def qos_summary(profiles: Iterable[dict]) -> str:
    """``reliable, transient_local, depth 1`` for each profile, joined by ``; ``."""
    return '; '.join(f"{p.get('reliability', '?')}, {p.get('durability', '?')}, "
                     f"depth {p.get('depth', '?')}" for p in profiles) or 'none recorded'


def load_yaml(text: str):
    """``yaml.safe_load`` through libyaml when PyYAML has it (faster; see BENCHMARKS.md)."""
    return yaml.load(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))

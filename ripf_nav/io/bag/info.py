"""
``ripf-nav bag info BAG``: what ``ros2 bag info`` prints, and the damage a crash leaves.

Every MCAP file of the bag is read front to back with :class:`ripf_nav.io.bag.scan.McapScan`
(so the counts of a damaged bag are what a streaming reader recovers, and an intact bag is
verified rather than trusted), then compared with ``metadata.yaml`` and the MCAP statistics.

JSON document (``--json``)::

    {
      "path": str,                    # as given
      "storage": "mcap",
      "ros_distro": str | null,       # from metadata.yaml
      "metadata_yaml": bool,          # a readable metadata.yaml is there
      "files": [{"path": str, "size_bytes": int, "messages": int, "footer": bool,
                 "readable": bool,            # false: not MCAP at all (others may be)
                 "start_ns": int | null, "end_ns": int | null}],
      "size_bytes": int,              # all files
      "messages": int,                # recovered, all topics
      "start_s": float | null,        # earliest log time [s since the epoch / sim time]
      "end_s": float | null,          # latest log time [s]
      "start_ns", "end_ns": int | null,  # the same [ns], exact
      "duration_s": float,            # end_s - start_s (0 without messages)
      "topics": [{
        "name": str, "type": str, "serialization_format": "cdr", "type_hash": str,
        "count": int,                 # recovered messages
        "rate_hz": float | null,      # (count - 1) / (last - first log time) of this topic;
                                      # null with fewer than 2 messages or a zero span
        "offered_qos": [{"history", "depth", "reliability", "durability", "deadline",
                         "lifespan", "liveliness", "liveliness_lease_duration",
                         "avoid_ros_namespace_conventions"}]    # rosbag2 v9 layout
      }],
      "damage": [{"kind": str, "file": str, "detail": str}]   # [] for an intact bag
    }

``damage`` kinds are those of :mod:`ripf_nav.io.bag.reader` (``missing_metadata``,
``bad_metadata``, ``missing_file``, ``metadata_mismatch``) and :mod:`ripf_nav.io.bag.scan`
(``missing_footer``, ``truncated``, ``corrupt``, ``crc_mismatch``, ``unknown_channel``).
Input with nothing to read raises :class:`ripf_nav.io.bag.model.BagReadError` (the CLI exits 2
with its one-line reason).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import time

from mcap.records import Message
from ripf_nav.io.bag.model import BagReadError, Damage, qos_summary
from ripf_nav.io.bag.reader import BagReader


@dataclass
class _Tally:
    """Messages counted, and the earliest and latest of their log times [ns]."""

    count: int = 0
    first: int | None = None
    last: int | None = None

    def add(self, log_time: int) -> None:
        self.count += 1
        self.first = log_time if self.first is None else min(self.first, log_time)
        self.last = log_time if self.last is None else max(self.last, log_time)


def bag_info(path: str | Path) -> dict:
    """
    Scan a bag and describe it (the JSON document of the module docstring).

    Parameters
    ----------
    path : str or Path
        Bag directory or MCAP file.

    Returns
    -------
    dict
        See the module docstring.

    Raises
    ------
    BagReadError
        Nothing readable: missing path, no MCAP file, no MCAP magic in any file.

    """
    reader = BagReader(path)
    tallies: dict[int, _Tally] = {}               # connection id -> its messages
    files, damage, errors = [], list(reader.damage), []
    for index, file_path in enumerate(reader.files):
        scan, records = reader.scan(index)
        tally, readable = _Tally(), True
        try:
            for record, connection in records:
                if isinstance(record, Message):
                    tallies.setdefault(connection.id, _Tally()).add(record.log_time)
                    tally.add(record.log_time)
        except BagReadError as err:       # this file is not MCAP at all; others may be
            errors.append(str(err))
            readable = False
            damage.append(Damage('corrupt', scan.name, str(err)))
        damage.extend(scan.damage)
        stats = scan.statistics
        if stats is not None and not scan.damage and stats.message_count != tally.count:
            damage.append(Damage('metadata_mismatch', scan.name, f'the MCAP statistics count '
                                 f'{stats.message_count} messages, {tally.count} were read'))
        files.append({'path': scan.name, 'size_bytes': scan.size or _file_size(file_path),
                      'messages': tally.count, 'footer': scan.footer is not None,
                      'readable': readable, 'start_ns': tally.first, 'end_ns': tally.last})
    if len(errors) == len(reader.files):
        raise BagReadError('; '.join(errors))
    topics = []
    for connection in reader.known_connections:   # topics without a recovered message too
        tally = tallies.get(connection.id, _Tally())
        span = (tally.last - tally.first) if tally.count >= 2 else 0
        topics.append({
            'name': connection.topic,
            'type': connection.msgtype,
            'serialization_format': connection.serialization_format,
            'type_hash': connection.type_hash,
            'count': tally.count,
            'rate_hz': round((tally.count - 1) / (span * 1e-9), 6) if span > 0 else None,
            'offered_qos': [dict(q) for q in connection.offered_qos],
        })
    damage.extend(_metadata_mismatch(reader.metadata, topics))
    starts = [f['start_ns'] for f in files if f['start_ns'] is not None]
    start = min(starts) if starts else None
    end = max(f['end_ns'] for f in files if f['end_ns'] is not None) if starts else None
    return {
        'path': str(path),
        'storage': 'mcap',
        'ros_distro': (reader.metadata or {}).get('ros_distro'),
        'metadata_yaml': reader.metadata is not None,
        'files': files,
        'size_bytes': sum(f['size_bytes'] for f in files),
        'messages': sum(f['messages'] for f in files),
        'start_ns': start,
        'end_ns': end,
        'start_s': start * 1e-9 if start is not None else None,
        'end_s': end * 1e-9 if end is not None else None,
        'duration_s': (end - start) * 1e-9 if start is not None else 0.0,
        'topics': topics,
        'damage': [d.as_dict() for d in damage],
    }


def _file_size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return 0


def _metadata_mismatch(info: dict | None, topics: list) -> list:
    """metadata.yaml's counts against what was read (a bag edited or partly lost)."""
    if info is None:
        return []
    out = []
    read_total = sum(t['count'] for t in topics)
    said = info.get('message_count')
    if isinstance(said, int) and said != read_total:
        out.append(Damage('metadata_mismatch', 'metadata.yaml',
                          f'metadata.yaml counts {said} messages, {read_total} were read'))
    read = {}
    for topic in topics:
        read[topic['name']] = read.get(topic['name'], 0) + topic['count']
    for entry in info.get('topics_with_message_count') or []:
        name = ((entry or {}).get('topic_metadata') or {}).get('name')
        count = (entry or {}).get('message_count')
        if name is not None and isinstance(count, int) and count != read.get(name, 0):
            out.append(Damage('metadata_mismatch', 'metadata.yaml',
                              f'{name}: metadata.yaml counts {count}, {read.get(name, 0)} '
                              'were read'))
    return out


def format_info(report: dict) -> str:
    """Return the report as ``ros2 bag info`` lays it out, damage last."""
    def when(nanoseconds):
        if nanoseconds is None:
            return 'n/a'
        seconds, fraction = divmod(int(nanoseconds), 10**9)
        stamp = time.strftime('%b %d %Y %H:%M:%S', time.localtime(seconds))
        return f'{stamp}.{fraction // 10**6:03d} ({seconds}.{fraction:09d})'

    label = '{:<19}'.format
    lines = [
        label('Files:') + '\n'.ljust(20).join(
            f"{f['path']}{'' if f['footer'] else ' (no footer)'}" for f in report['files']),
        label('Bag size:') + _size(report['size_bytes']),
        label('Storage id:') + report['storage'],
        label('ROS Distro:') + str(report['ros_distro'] or 'unknown'),
        label('Duration:') + f"{report['duration_s']:.9f}s",
        label('Start:') + when(report['start_ns']),
        label('End:') + when(report['end_ns']),
        label('Messages:') + str(report['messages']),
    ]
    topics = report['topics']
    width = max([len(t['name']) for t in topics] + [0])
    for k, topic in enumerate(topics):
        rate = f"{topic['rate_hz']:.2f} Hz" if topic['rate_hz'] is not None else 'n/a'
        lines.append((label('Topic information:') if k == 0 else ' ' * 19)
                     + f"Topic: {topic['name']:<{width}} | Type: {topic['type']} | "
                     f"Count: {topic['count']} | Rate: {rate} | Serialization Format: "
                     f"{topic['serialization_format']} | QoS: "
                     f"{qos_summary(topic['offered_qos'])}")
    if not topics:
        lines.append(label('Topic information:') + 'none')
    if report['damage']:
        for k, damage in enumerate(report['damage']):
            lines.append((label('Damage:') if k == 0 else ' ' * 19)
                         + f"{damage['file']}: {damage['kind']}: {damage['detail']}")
    else:
        lines.append(label('Damage:') + 'none')
    return '\n'.join(lines)


def _size(size: int) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if size < 1024 or unit == 'GiB':
            return f'{size:.1f} {unit}' if unit != 'B' else f'{size} B'
        size /= 1024
    return f'{size} B'

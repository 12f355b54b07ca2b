"""
Direct CDR decoding of the two messages the planner node reads fastest or biggest.

mcap and rosbags are the readers; this module is the small exception STYLE.md allows, because
benchmarks on the node's path show it matters (``benchmarks/node_latency.py``,
``benchmarks/load_1khz.py``, ``benchmarks/many_obstacles.py``):

``geometry_msgs/msg/PoseStamped``
    has a fixed layout after its one string, so ``struct`` reads it far faster than rclpy
    deserialises it into message objects (see BENCHMARKS.md): at a 1 kHz pose stream that is
    the difference between a node that keeps up and one that does not.  Layout (little-endian CDR,
    offsets after the 4-byte encapsulation header, primitives aligned to their size)::

        Header   int32 sec, uint32 nanosec, uint32 n, n bytes of frame_id (NUL included)
        Pose     pad to 8, float64 position x y z, orientation x y z w

``visualization_msgs/msg/MarkerArray``
    is walked field by field (Jazzy's Marker, strings and sequences skipped over) for the few
    fields an obstacle list needs, much faster than rclpy turns a 1,000-marker array into
    Python objects (see BENCHMARKS.md).

Every function returns None for anything else (big-endian data, a string without its NUL, a
length that does not fit): the caller then falls back to a full deserialiser (rclpy in the node,
rosbags in the offline replay), which raises where the data is really damaged.
``test/test_cdr.py`` checks these decoders against rosbags on every message of the reference
bags, on generated ones, and on what rclpy serialises.
"""

from __future__ import annotations

import struct
from typing import List, Optional, Tuple

CDR_LE = b'\x00\x01'                 #: encapsulation id of little-endian plain CDR
_HEAD = struct.Struct('<iII')        # sec, nanosec, frame_id length
_SEVEN = struct.Struct('<7d')
_ENCAPSULATION = 4

PoseFields = Tuple[int, int, str, Tuple[float, ...]]   # sec, nanosec, frame_id, 7 values


def _header(raw: bytes) -> Optional[Tuple[int, int, str, int]]:
    """(sec, nanosec, frame_id, offset of the aligned body) or None."""
    if len(raw) < _ENCAPSULATION + _HEAD.size or raw[:2] != CDR_LE:
        return None
    sec, nanosec, length = _HEAD.unpack_from(raw, _ENCAPSULATION)
    start = _ENCAPSULATION + _HEAD.size
    end = start + length
    if length == 0 or end > len(raw) or raw[end - 1] != 0:
        return None
    try:
        frame_id = raw[start:end - 1].decode('utf-8')
    except UnicodeDecodeError:
        return None
    body = _ENCAPSULATION + ((end - _ENCAPSULATION + 7) & ~7)
    return sec, nanosec, frame_id, body


def decode_pose_stamped(raw: bytes) -> Optional[PoseFields]:
    """``(sec, nanosec, frame_id, (px, py, pz, qx, qy, qz, qw))`` of a PoseStamped, or None."""
    head = _header(raw)
    if head is None or head[3] + _SEVEN.size > len(raw):
        return None
    return head[0], head[1], head[2], _SEVEN.unpack_from(raw, head[3])


_U32 = struct.Struct('<I')
_TYPE_ACTION = struct.Struct('<2i')
_POSITION_XY = struct.Struct('<2d')
_SCALE_X = struct.Struct('<d')

#: One marker as an obstacle list needs it: (frame_id, type, action, x, y, scale.x).
MarkerRow = Tuple[str, int, int, float, float, float]

#: A :data:`MarkerRow` with the marker's track and time after it: (frame_id, type, action, x, y,
#: scale.x, ns, id, header.stamp.sec, header.stamp.nanosec).
MarkerTrackRow = Tuple[str, int, int, float, float, float, str, int, int, int]

_STAMP_ID = struct.Struct('<iI')


def decode_marker_array(raw: bytes) -> Optional[List[MarkerRow]]:
    """
    Return each marker's ``(frame_id, type, action, pose.position.x, .y, scale.x)``.

    None for data this walk does not take (big-endian, cut short, a bad ``frame_id``): use a
    full deserialiser then.  Strings it does not return (``ns``, ``text``, resources) are
    skipped by their length without checking their content, so it takes a few malformed arrays
    that a full deserialiser refuses; the fields it returns are the ones a full deserialiser
    reads.
    """
    return _walk_markers(raw, False)


def decode_marker_tracks(raw: bytes) -> Optional[List[MarkerTrackRow]]:
    """
    Return each marker's :data:`MarkerTrackRow`: the obstacle row, then ``ns``, ``id`` and stamp.

    As :func:`decode_marker_array` (the same walk), and ``ns`` must also carry its NUL and be
    UTF-8, else None.  ``f'{ns}/{id}'`` names the marker's track
    (:func:`ripf_nav.io.messages.tracked_obstacles_from_rows`).
    """
    return _walk_markers(raw, True)


def _walk_markers(raw: bytes, keyed: bool) -> Optional[list]:
    """
    Walk a MarkerArray's CDR for the fields of :data:`MarkerRow` (and more when ``keyed``).

    Offsets ``at`` are absolute; alignment is relative to the payload start (byte 4).  Every
    length read is checked against the buffer before it is used.
    """
    end = len(raw)
    if end < _ENCAPSULATION + 4 or raw[:2] != CDR_LE:
        return None
    u32 = _U32.unpack_from

    def after_string(at: int) -> int:          # at: aligned to 4; returns the end offset
        stop = at + 4 + u32(raw, at)[0]
        if stop > end:
            raise IndexError('string past the end')
        return stop

    def after_sequence(at: int, size: int, alignment: int) -> int:
        at = (at + 3) & -4
        count = u32(raw, at)[0]
        at += 4
        if count:
            at = _ENCAPSULATION + ((at - _ENCAPSULATION + alignment - 1) & -alignment)
            at += count * size
            if at > end:
                raise IndexError('sequence past the end')
        return at

    rows: list = []
    try:
        count = u32(raw, _ENCAPSULATION)[0]
        at = _ENCAPSULATION + 4
        for _ in range(count):
            at = (at + 3) & -4                  # offsets from 4 align like offsets from 0
            head = at
            start = at + 12                     # stamp 8, frame_id length 4
            at = after_string(at + 8)
            if at == start or raw[at - 1] != 0:
                return None                     # a string without its terminator
            frame_id = raw[start:at - 1].decode('utf-8')
            ns_at = (at + 3) & -4
            at = after_string(ns_at)            # ns
            if keyed:
                if at == ns_at + 4 or raw[at - 1] != 0:
                    return None
                ns = raw[ns_at + 4:at - 1].decode('utf-8')
            at = (at + 3) & -4
            if keyed:
                marker_id = _TYPE_ACTION.unpack_from(raw, at)[0]
            kind, action = _TYPE_ACTION.unpack_from(raw, at + 4)
            at = _ENCAPSULATION + ((at + 12 - _ENCAPSULATION + 7) & -8)
            if at + 80 > end:
                return None
            x, y = _POSITION_XY.unpack_from(raw, at)
            scale_x = _SCALE_X.unpack_from(raw, at + 56)[0]
            at += 80 + 16 + 8 + 1               # pose, scale, color, lifetime, frame_locked
            at = after_sequence(at, 24, 8)      # points (Point: 3 float64)
            at = after_sequence(at, 16, 4)      # colors (ColorRGBA: 4 float32)
            at = after_string((at + 3) & -4)    # texture_resource
            at = after_string(((at + 3) & -4) + 8)     # texture.header: stamp, frame_id
            at = after_string((at + 3) & -4)    # texture.format
            at = after_sequence(at, 1, 1)       # texture.data
            at = after_sequence(at, 8, 4)       # uv_coordinates (2 float32)
            at = after_string((at + 3) & -4)    # text
            at = after_string((at + 3) & -4)    # mesh_resource
            at = after_string((at + 3) & -4)    # mesh_file.filename
            at = after_sequence(at, 1, 1)       # mesh_file.data
            at += 1                             # mesh_use_embedded_materials
            if at > end:
                return None
            if keyed:
                sec, nanosec = _STAMP_ID.unpack_from(raw, head)
                rows.append((frame_id, kind, action, x, y, scale_x, ns, marker_id, sec,
                             nanosec))
            else:
                rows.append((frame_id, kind, action, x, y, scale_x))
    except (IndexError, UnicodeDecodeError, struct.error):
        return None
    return rows

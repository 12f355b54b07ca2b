"""
Marker tracks from the CDR walk (:func:`ripf_nav.io.cdr.decode_marker_tracks`).

Oracles: rosbags' typestore serialiser and deserialiser (random arrays, every field), and
rclpy's ``serialize_message`` of real ``visualization_msgs`` messages, read back through the
message objects (:func:`ripf_nav.io.messages.tracked_obstacles_from_msg`).
"""

import struct

from helpers import same
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
from ripf_nav.io import cdr, messages
from rosbags.typesys import get_typestore, Stores

STORE = get_typestore(Stores.ROS2_JAZZY)
MARKER = 'visualization_msgs/msg/MarkerArray'
T = STORE.types
TEXT = st.text(max_size=6)
FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)


def marker(v):
    """Return a rosbags Marker from a dict of the fields that vary."""
    time = T['builtin_interfaces/msg/Time']
    return T['visualization_msgs/msg/Marker'](
        header=T['std_msgs/msg/Header'](stamp=time(sec=v['sec'], nanosec=v['nanosec']),
                                        frame_id=v['frame']),
        ns=v['ns'], id=v['id'], type=v['type'], action=v['action'],
        pose=T['geometry_msgs/msg/Pose'](
            position=T['geometry_msgs/msg/Point'](x=v['x'], y=v['y'], z=1.0),
            orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)),
        scale=T['geometry_msgs/msg/Vector3'](x=v['scale'], y=2.0, z=3.0),
        color=T['std_msgs/msg/ColorRGBA'](r=1.0, g=0.5, b=0.25, a=1.0),
        lifetime=T['builtin_interfaces/msg/Duration'](sec=1, nanosec=2), frame_locked=False,
        points=[T['geometry_msgs/msg/Point'](x=float(k), y=2.0, z=3.0)
                for k in range(v['points'])],
        colors=[], texture_resource=v['text'],
        texture=T['sensor_msgs/msg/CompressedImage'](
            header=T['std_msgs/msg/Header'](stamp=time(sec=0, nanosec=0), frame_id=v['text']),
            format='', data=np.zeros(v['points'], np.uint8)),
        uv_coordinates=[], text=v['text'], mesh_resource='',
        mesh_file=T['visualization_msgs/msg/MeshFile'](filename='', data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False)


MARKERS = st.fixed_dictionaries({
    'sec': st.integers(-2**31, 2**31 - 1), 'nanosec': st.integers(0, 2**32 - 1),
    'frame': TEXT, 'ns': TEXT, 'id': st.integers(-2**31, 2**31 - 1),
    'type': st.integers(0, 11), 'action': st.integers(0, 3), 'x': FLOATS, 'y': FLOATS,
    'scale': FLOATS, 'points': st.integers(0, 3), 'text': TEXT})


def rosbags_rows(raw):
    return [(m.header.frame_id, m.type, m.action, m.pose.position.x, m.pose.position.y,
             m.scale.x, m.ns, m.id, m.header.stamp.sec, m.header.stamp.nanosec)
            for m in STORE.deserialize_cdr(raw, MARKER).markers]


@settings(max_examples=300, deadline=None)
@given(values=st.lists(MARKERS, max_size=4), cut=st.integers(1, 40))
def test_keyed_walk_equals_rosbags_and_the_plain_walk(values, cut):
    array = T[MARKER](markers=[marker(v) for v in values])
    raw = bytes(STORE.serialize_cdr(array, MARKER))
    rows = cdr.decode_marker_tracks(raw)
    expected = rosbags_rows(raw)
    assert len(rows) == len(expected) == len(values)
    for got, want in zip(rows, expected):
        assert got[:3] == want[:3] and same(got[3:6], want[3:6]) and got[6:] == want[6:]
    plain = cdr.decode_marker_array(raw)
    assert all(same(a, b[:6]) for a, b in zip(plain, rows, strict=True))
    if values:
        assert cdr.decode_marker_tracks(raw[:max(len(raw) - cut, 4)]) is None
    assert cdr.decode_marker_tracks(bytes(STORE.serialize_cdr(array, MARKER,
                                                              little_endian=False))) is None


def test_an_ns_without_its_terminator_is_left_to_the_full_deserialiser():
    values = {'sec': 1, 'nanosec': 2, 'frame': 'world', 'ns': 'people', 'id': 3, 'type': 3,
              'action': 0, 'x': 1.0, 'y': 2.0, 'scale': 0.5, 'points': 0, 'text': ''}
    raw = bytearray(STORE.serialize_cdr(T[MARKER](markers=[marker(values)]), MARKER))
    at = 4 + 4 + 8                                   # count, stamp
    at += 4 + struct.unpack_from('<I', raw, at)[0]   # frame_id
    at = (at + 3) & -4
    length = struct.unpack_from('<I', raw, at)[0]
    raw[at + 4 + length - 1] = ord('x')              # the NUL overwritten
    assert cdr.decode_marker_tracks(bytes(raw)) is None
    assert cdr.decode_marker_array(bytes(raw)) is not None      # the plain walk skips ns


def test_rclpy_serialised_obstacle_lists_give_the_keys_and_stamps_of_the_message_objects():
    """The planner node's path: real visualization_msgs, rclpy's serialisation."""
    from rclpy.serialization import deserialize_message, serialize_message
    from ripf_nav.ros import conversions
    from visualization_msgs.msg import Marker, MarkerArray
    rng = np.random.default_rng(8)
    centres, radii = rng.uniform(-20.0, 20.0, (300, 2)), rng.uniform(0.1, 1.0, 300)
    msg = conversions.obstacles_to_msg(centres, radii, 'world', 12.25)
    for k, m in enumerate(msg.markers):              # people with their own names and times
        m.ns = 'people' if k % 2 else 'beds'
        m.id = 1000 - k
        m.header.stamp.sec, m.header.stamp.nanosec = 12 + k % 3, 125_000_000 * (k % 8)
    msg.markers.append(Marker(ns='text', id=1, type=Marker.TEXT_VIEW_FACING,
                              action=Marker.ADD, text='not an obstacle'))
    msg.markers.append(Marker(ns='beds', id=5, type=Marker.CYLINDER, action=Marker.DELETE))
    raw = serialize_message(msg)
    got = messages.tracked_obstacles_from_rows(cdr.decode_marker_tracks(raw))
    want = messages.tracked_obstacles_from_msg(msg)
    again = messages.tracked_obstacles_from_msg(deserialize_message(raw, MarkerArray))
    rosbags = messages.tracked_obstacles_from_msg(STORE.deserialize_cdr(raw, MARKER))
    for other in (want, again, rosbags):
        assert np.array_equal(got[0], other[0]) and np.array_equal(got[1], other[1])
        assert got[2] == other[2] == 'world' and got[3] == other[3]
        assert np.array_equal(got[4], other[4])
    assert np.array_equal(got[0], centres) and len(got[3]) == 300
    assert got[3][:3] == ('beds/1000', 'people/999', 'beds/998')
    assert np.allclose(got[4][:3], [12.0, 13.125, 14.25])
    plain = messages.obstacles_from_rows(cdr.decode_marker_array(raw))
    assert np.array_equal(plain[0], got[0]) and np.array_equal(plain[1], got[1])

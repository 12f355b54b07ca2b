"""
CDR decoders and :class:`BagReader` against independent readers.

The node's CDR decoders (``ripf_nav.io.cdr``) against rosbags' deserialiser and rclpy's
serialisation; :class:`BagReader` (mcap's reader in file order, sorted once) against mcap's own
log-time-ordered iteration.
"""

from pathlib import Path
import struct

from helpers import same
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
import numpy as np
import pytest
from ripf_nav.io import cdr
from ripf_nav.io.bag.reader import BagReader
from rosbags.typesys import get_typestore, Stores

REPO = Path(__file__).resolve().parents[1]
REFERENCE_BAGS = sorted(p.parent for p in (REPO / 'bags').glob('*/metadata.yaml'))
STORE = get_typestore(Stores.ROS2_JAZZY)
POSE = 'geometry_msgs/msg/PoseStamped'


def rosbags_pose(raw):
    m = STORE.deserialize_cdr(raw, POSE)
    p, q = m.pose.position, m.pose.orientation
    return (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id,
            (p.x, p.y, p.z, q.x, q.y, q.z, q.w))


@pytest.mark.parametrize('bag', REFERENCE_BAGS, ids=lambda p: p.name)
def test_pose_decoder_equals_rosbags_on_every_pose_of_the_reference_bags(bag):
    poses = 0
    for message in BagReader(bag).messages(['/pose', '/goal_pose']):
        assert message.connection.msgtype == POSE
        assert cdr.decode_pose_stamped(message.data) == rosbags_pose(message.data)
        poses += 1
    assert poses > 1000


FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)


def pose_msg(sec, nanosec, frame, values):
    Header, Time = STORE.types['std_msgs/msg/Header'], STORE.types['builtin_interfaces/msg/Time']
    Pose, Point = STORE.types['geometry_msgs/msg/Pose'], STORE.types['geometry_msgs/msg/Point']
    Quaternion = STORE.types['geometry_msgs/msg/Quaternion']
    return STORE.types[POSE](
        header=Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame),
        pose=Pose(position=Point(x=values[0], y=values[1], z=values[2]),
                  orientation=Quaternion(x=values[3], y=values[4], z=values[5], w=values[6])))


@settings(max_examples=300, deadline=None)
@given(sec=st.integers(-2**31, 2**31 - 1), nanosec=st.integers(0, 2**32 - 1),
       frame=st.text(max_size=20), values=st.tuples(*[FLOATS] * 7), cut=st.integers(1, 80))
def test_pose_decoder_equals_rosbags_for_any_frame_and_values(sec, nanosec, frame, values, cut):
    raw = bytes(STORE.serialize_cdr(pose_msg(sec, nanosec, frame, values), POSE))
    decoded = cdr.decode_pose_stamped(raw)
    expected = rosbags_pose(raw)
    assert decoded[:3] == expected[:3] and same(decoded[3], expected[3])
    big_endian = bytes(STORE.serialize_cdr(pose_msg(sec, nanosec, frame, values), POSE,
                                           little_endian=False))
    assert cdr.decode_pose_stamped(big_endian) is None          # left to rosbags
    assert cdr.decode_pose_stamped(raw[:max(len(raw) - cut, 0)]) is None   # cut short


def test_pose_decoder_refuses_a_string_without_its_terminator():
    raw = bytearray(STORE.serialize_cdr(pose_msg(1, 2, 'world', (0.0,) * 6 + (1.0,)), POSE))
    length = struct.unpack_from('<I', raw, 12)[0]
    raw[12 + 4 + length - 1] = ord('x')                          # the NUL overwritten
    assert cdr.decode_pose_stamped(bytes(raw)) is None


@pytest.mark.parametrize('bag', REFERENCE_BAGS, ids=lambda p: p.name)
def test_reader_yields_what_mcaps_log_time_ordered_iteration_yields(bag):
    (mcap_file,) = bag.glob('*.mcap')
    with open(mcap_file, 'rb') as stream:
        theirs = [(c.topic, m.log_time, m.publish_time, m.sequence, m.data)
                  for _, c, m in make_reader(stream).iter_messages(log_time_order=True)]
    ours = [(m.connection.topic, m.log_time, m.publish_time, m.sequence, m.data)
            for m in BagReader(bag).messages()]
    assert ours == theirs and len(ours) > 10_000
    only = [m.log_time for m in BagReader(bag).messages(['/cmd_vel'])]
    assert only == [t for topic, t, *_ in theirs if topic == '/cmd_vel']


def test_reader_raises_on_a_chunk_that_fails_its_crc(tmp_path):
    import shutil
    bag = tmp_path / 'bag'
    shutil.copytree(REFERENCE_BAGS[0], bag)
    (mcap_file,) = bag.glob('*.mcap')
    with open(mcap_file, 'rb') as stream:
        chunks = sorted(make_reader(stream).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    data = bytearray(mcap_file.read_bytes())
    data[chunks[len(chunks) // 2].chunk_start_offset + 9 + 24] ^= 0xFF   # a chunk's CRC field
    mcap_file.write_bytes(bytes(data))
    with pytest.raises(ValueError, match='crc'):
        list(BagReader(bag).messages())


# --- MarkerArray: the planner node's obstacle lists -------------------------------------------
MARKER = 'visualization_msgs/msg/MarkerArray'
TEXT = st.text(max_size=6)


@st.composite
def marker_arrays(draw):
    T = STORE.types
    time = T['builtin_interfaces/msg/Time']
    markers = []
    for _ in range(draw(st.integers(0, 4))):
        count = draw(st.integers(0, 3))
        markers.append(T['visualization_msgs/msg/Marker'](
            header=T['std_msgs/msg/Header'](stamp=time(sec=draw(st.integers(0, 9)), nanosec=1),
                                            frame_id=draw(TEXT)),
            ns=draw(TEXT), id=draw(st.integers(-5, 5)), type=draw(st.integers(0, 11)),
            action=draw(st.integers(0, 3)),
            pose=T['geometry_msgs/msg/Pose'](
                position=T['geometry_msgs/msg/Point'](x=draw(FLOATS), y=draw(FLOATS), z=1.0),
                orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)),
            scale=T['geometry_msgs/msg/Vector3'](x=draw(FLOATS), y=2.0, z=3.0),
            color=T['std_msgs/msg/ColorRGBA'](r=1.0, g=0.5, b=0.25, a=1.0),
            lifetime=T['builtin_interfaces/msg/Duration'](sec=1, nanosec=2),
            frame_locked=draw(st.booleans()),
            points=[T['geometry_msgs/msg/Point'](x=float(k), y=2.0, z=3.0) for k in range(count)],
            colors=[T['std_msgs/msg/ColorRGBA'](r=0.0, g=0.0, b=0.0, a=1.0)] * draw(
                st.integers(0, 3)),
            texture_resource=draw(TEXT),
            texture=T['sensor_msgs/msg/CompressedImage'](
                header=T['std_msgs/msg/Header'](stamp=time(sec=0, nanosec=0),
                                                frame_id=draw(TEXT)),
                format=draw(TEXT), data=np.frombuffer(draw(st.binary(max_size=7)), np.uint8)),
            uv_coordinates=[T['visualization_msgs/msg/UVCoordinate'](u=0.5, v=0.5)] * draw(
                st.integers(0, 2)),
            text=draw(TEXT), mesh_resource=draw(TEXT),
            mesh_file=T['visualization_msgs/msg/MeshFile'](
                filename=draw(TEXT), data=np.frombuffer(draw(st.binary(max_size=5)), np.uint8)),
            mesh_use_embedded_materials=draw(st.booleans())))
    return T[MARKER](markers=markers)


def rosbags_rows(raw):
    return [(m.header.frame_id, m.type, m.action, m.pose.position.x, m.pose.position.y,
             m.scale.x) for m in STORE.deserialize_cdr(raw, MARKER).markers]


@settings(max_examples=300, deadline=None)
@given(array=marker_arrays(), cut=st.integers(1, 40))
def test_marker_array_walk_equals_rosbags_on_every_field_it_reads(array, cut):
    raw = bytes(STORE.serialize_cdr(array, MARKER))
    rows = cdr.decode_marker_array(raw)
    expected = rosbags_rows(raw)
    assert len(rows) == len(expected)
    for got, want in zip(rows, expected):
        assert got[:3] == want[:3] and same(got[3:], want[3:])
    if array.markers:
        assert cdr.decode_marker_array(raw[:max(len(raw) - cut, 4)]) is None
    assert cdr.decode_marker_array(bytes(STORE.serialize_cdr(array, MARKER,
                                                             little_endian=False))) is None


def test_marker_array_walk_reads_what_rclpy_serialises_for_a_thousand_obstacles():
    """The planner node's path: rclpy's own serialisation of conversions.obstacles_to_msg."""
    from rclpy.serialization import serialize_message
    from ripf_nav.ros import conversions
    rng = np.random.default_rng(7)
    centres, radii = rng.uniform(-50.0, 50.0, (1000, 2)), rng.uniform(0.1, 2.0, 1000)
    msg = conversions.obstacles_to_msg(centres, radii, 'world', 12.5)
    raw = serialize_message(msg)
    got = conversions.obstacles_from_rows(cdr.decode_marker_array(raw))
    want = conversions.obstacles_from_msg(msg)
    assert got[2] == want[2] == 'world'
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    assert np.array_equal(got[0], centres) and np.allclose(got[1], radii)


def test_a_compressed_chunk_that_does_not_decompress_raises_mcap_error(tmp_path):
    """
    Raise McapError for a compressed chunk that does not decompress.

    zstandard and lz4 raise their own exception types; the reader names them McapError, which
    bag play, replay and info handle.
    """
    from mcap.exceptions import McapError
    from mcap.writer import CompressionType, Writer
    path = tmp_path / 'zstd.mcap'
    with open(path, 'wb') as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start()
        schema = writer.register_schema('std_msgs/msg/String', 'ros2msg', b'string data')
        channel = writer.register_channel('/a', 'cdr', schema)
        for k in range(200):
            writer.add_message(channel, k, b'\x00\x01\x00\x00' + bytes(range(64)) * 4, k)
        writer.finish()
    data = bytearray(path.read_bytes())
    start = data.index(b'\x28\xb5\x2f\xfd')                     # the zstd frame's magic
    data[start + 4:start + 36] = b'\xff' * 32
    path.write_bytes(bytes(data))
    with pytest.raises(McapError, match='zstd chunk does not decompress'):
        list(BagReader(path).messages())

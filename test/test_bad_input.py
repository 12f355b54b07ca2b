"""
Bad input through the planner node's own path.

No crash, no NaN, no command over the limits, a specific rejection.  hypothesis drives it at
two levels: messages through the conversions and the session, and CDR bytes (whole, cut short,
corrupted) through ``PlannerNode.on_pose`` itself, i.e.
``ripf_nav.io.cdr.decode_pose_stamped`` and rclpy's deserialiser behind it.
"""

import math

from geometry_msgs.msg import PoseStamped
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
import rclpy
from rclpy.serialization import deserialize_message, serialize_message
from ripf_nav.core.params import PlannerParams
from ripf_nav.core.session import NavigationSession
from ripf_nav.io import cdr
from ripf_nav.ros import conversions
from ripf_nav.ros.planner_node import PlannerNode
from ros_helpers import cylinder_markers

anything = st.floats(allow_nan=True, allow_infinity=True, width=64)
sane = st.floats(-1e9, 1e9, allow_nan=False)


def pose_msg(x, y, qz, qw, stamp, frame='world'):
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.header.stamp = conversions.seconds_to_time(stamp)
    msg.pose.position.x, msg.pose.position.y = x, y
    msg.pose.orientation.z, msg.pose.orientation.w = qz, qw
    return msg


def feed(session, msg, now):
    """Do what PlannerNode.on_pose does, without ROS."""
    try:
        body, frame = conversions.pose_from_msg(msg)
    except conversions.ConversionError as error:
        return None, str(error)
    return session.on_pose(body, frame, now)


@settings(max_examples=300, deadline=None)
@given(st.one_of(anything, sane), st.one_of(anything, sane), anything, anything,
       st.lists(st.tuples(sane, sane, st.one_of(anything, st.floats(1e-3, 10.0))),
                max_size=8),
       st.tuples(st.one_of(anything, sane), st.one_of(anything, sane)))
def test_any_pose_goal_and_obstacles_give_a_safe_command_or_a_reason(x, y, qz, qw, obstacles,
                                                                     goal):
    params = PlannerParams()
    session = NavigationSession(params)
    centres, radii, _ = conversions.obstacles_from_msg(cylinder_markers(obstacles))
    reason = session.set_obstacles(centres, radii)
    assert reason is None or 'obstacles' in reason
    session.set_goal(goal[0], goal[1], 'world', 0.0)
    command, rejection = feed(session, pose_msg(x, y, qz, qw, 1.0), 1.0)
    if command is None:
        assert rejection or session.goal is None or session.state != 'NAVIGATING'
    else:
        v, omega = command
        assert math.isfinite(v) and math.isfinite(omega)
        assert 0.0 <= v <= params.v_max and abs(omega) <= params.omega_max


def test_quaternion_norm_rules():
    assert conversions.yaw_from_quaternion(0, 0, 0, 2.0) == 0.0          # normalised
    yaw = conversions.yaw_from_quaternion(0, 0, math.sin(0.4) * 1.5, math.cos(0.4) * 1.5)
    assert yaw == pytest_approx(0.8)
    for bad in ((0, 0, 0, 0), (0, 0, 0, 2.5), (0, 0, 0, 0.4), (0, 0, float('nan'), 1)):
        try:
            conversions.yaw_from_quaternion(*bad)
        except conversions.ConversionError as error:
            assert 'quaternion norm' in str(error)
        else:
            raise AssertionError(f'{bad} accepted')


def pytest_approx(value):
    import pytest
    return pytest.approx(value, abs=1e-12)


def test_ten_thousand_obstacles_and_far_coordinates():
    params = PlannerParams()
    session = NavigationSession(params)
    rng = np.random.default_rng(1)
    assert session.set_obstacles(rng.uniform(-50, 50, (10_000, 2)), np.full(10_000, 0.1)) is None
    session.set_goal(1e9, -1e9, 'world', 0.0)
    command, _ = session.on_pose(conversions.pose_from_msg(
        pose_msg(1e9 - 5, -1e9, 0.0, 1.0, 1.0))[0], 'world', 1.0)
    assert all(math.isfinite(c) for c in command) and 0 <= command[0] <= 0.22


class RecordingPlannerNode(PlannerNode):
    """
    The real planner node, keeping what it publishes and what it rejects.

    It keeps what it is about to publish and what it rejects, so that a test can call its
    pose callback with bytes and look at the outcome.
    """

    def __init__(self, **kwargs):
        self.commands, self.rejections = [], []
        super().__init__(**kwargs)

    def publish_command(self, command, now):
        self.commands.append(tuple(command))
        super().publish_command(command, now)

    def reject(self, text):
        self.rejections.append(text)
        super().reject(text)


@pytest.fixture(scope='module')
def planner():
    context = rclpy.Context()
    rclpy.init(context=context)
    node = RecordingPlannerNode(context=context)
    yield node
    node.destroy_node()
    rclpy.try_shutdown(context=context)


def corrupt(raw, how, where, value):
    """
    Return ``raw`` with one kind of damage to its CDR bytes.

    Cut short, one byte changed, the encapsulation made big-endian, or junk appended.
    """
    where = where % (len(raw) + 1)
    if how == 'truncate':
        return raw[:where]
    if how == 'byte':
        return raw[:where] + bytes([value]) + raw[where + 1:]
    if how == 'big_endian':
        return b'\x00\x00' + raw[2:]
    if how == 'append':
        return raw + bytes([value]) * (1 + where % 16)
    return raw


@pytest.mark.alone
@settings(max_examples=300, deadline=None)
@given(st.one_of(anything, sane), st.one_of(anything, sane), anything, anything,
       st.sampled_from(['world', 'world', 'map', '']),
       st.sampled_from(['none', 'none', 'truncate', 'byte', 'big_endian', 'append']),
       st.integers(0, 10_000), st.integers(0, 255))
def test_pose_bytes_through_the_node_give_a_safe_command_or_a_rejection(
        planner, x, y, qz, qw, frame, how, where, value):
    """
    Check that pose bytes through the node give a safe command or a rejection.

    Bytes as DDS hands them to the node (raw subscription): PlannerNode.on_pose must not
    raise, and must answer with a finite command within the limits or log a rejection (or
    stay silent only while it has no goal).  decode_pose_stamped on the same bytes never
    raises and, where it decodes, agrees with rclpy's deserialiser (the oracle).
    """
    planner.session = NavigationSession(planner.params)
    planner.session.set_goal(5.0, 2.0, 'world', 0.0)
    planner.commands.clear()
    planner.rejections.clear()
    whole = serialize_message(pose_msg(x, y, qz, qw, 1.0, frame))
    raw = corrupt(whole, how, where, value)

    fields = cdr.decode_pose_stamped(raw)
    if fields is not None:
        sec, nanosec, frame_id, values = fields
        assert len(values) == 7
        reference = deserialize_message(raw, PoseStamped)
        p, q = reference.pose.position, reference.pose.orientation
        # a frame_id with a NUL inside (a damaged string): rclpy stops at the NUL, the decoder
        # keeps the bytes; either way it is not the node's frame and the pose is rejected
        assert (sec, nanosec, frame_id.split('\x00', 1)[0]) == (
            reference.header.stamp.sec, reference.header.stamp.nanosec,
            reference.header.frame_id)
        np.testing.assert_array_equal(values, (p.x, p.y, p.z, q.x, q.y, q.z, q.w))
    if how == 'none':
        assert fields is not None                # the node's fast path takes what rclpy wrote

    planner.on_pose(raw)
    assert len(planner.commands) <= 1
    for v, omega in planner.commands:
        assert math.isfinite(v) and math.isfinite(omega), (v, omega)
        assert 0.0 <= v <= planner.params.v_max and abs(omega) <= planner.params.omega_max
    if not planner.commands:
        assert planner.rejections and all(r.startswith('pose rejected: ')
                                          for r in planner.rejections), planner.rejections
    try:
        conversions.yaw_from_quaternion(0.0, 0.0, qz, qw)
    except conversions.ConversionError:
        quaternion_ok = False
    else:
        quaternion_ok = True
    if how == 'none' and not quaternion_ok:      # the first check: the reason is specific
        assert planner.rejections == [planner.rejections[0]] and \
            'quaternion norm' in planner.rejections[0], planner.rejections
    elif how == 'none' and frame != 'world':
        assert planner.rejections == [f"pose rejected: pose frame {frame!r} is not 'world'"]
    elif how == 'none' and not all(map(math.isfinite, (x, y))):
        assert planner.rejections == ['pose rejected: pose has a non-finite value']


def test_poses_far_out_then_near_leave_the_node_answering(planner):
    """
    Poses at 1e200 m and beyond, then near, through the node's callback: no exception.

    The path spacing squared a coordinate difference with ``**``, which raises OverflowError
    for a float past 1e154 (hypothesis found it in CI: a far pose kept in ``~/path``, then
    another); the force arrows did the same with the forces of such a pose.
    """
    planner.session = NavigationSession(planner.params)
    planner.session.set_goal(5.0, 2.0, 'world', 0.0)
    planner.path.clear()
    planner.last_marker_time = -math.inf             # the markers (force arrows) are drawn
    for k, x in enumerate((1e200, 0.0, -1e300, 1.7e308, 1.0)):
        planner.commands.clear()
        planner.rejections.clear()
        planner.on_pose(serialize_message(pose_msg(x, 2.0, 0.0, 1.0, 1.0 + 0.01 * k)))
        for v, omega in planner.commands:
            assert math.isfinite(v) and math.isfinite(omega), (x, v, omega)
            assert 0.0 <= v <= planner.params.v_max and abs(omega) <= planner.params.omega_max
        assert planner.commands or planner.rejections, x
    assert planner.commands, 'the near pose after the far ones was not answered'


@pytest.mark.parametrize('raw', [
    b'', b'\x00', b'\x00\x01\x00\x00', b'\x00\x01\x00\x00garbage',
    b'\x00\x01\x00\x00' + b'\x00' * 8 + b'\xff\xff\xff\xff' + b'world\x00',
], ids=['empty', 'one_byte', 'header_only', 'garbage', 'frame_length_past_the_end'])
def test_undecodable_pose_bytes_are_rejected_by_the_node(planner, raw):
    planner.session = NavigationSession(planner.params)
    planner.session.set_goal(5.0, 2.0, 'world', 0.0)
    planner.commands.clear()
    planner.rejections.clear()
    assert cdr.decode_pose_stamped(raw) is None
    planner.on_pose(raw)
    assert planner.commands == []
    assert len(planner.rejections) == 1
    assert planner.rejections[0].startswith('pose rejected: the message does not deserialise')

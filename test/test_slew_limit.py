"""
The slew limit ``max_accel`` is continuous over everything the planner publishes.

Oracle: for every consecutive pair of published commands, ``|dv| <= a_v dt + 1e-9`` and
``|dw| <= a_w dt + 1e-9`` with ``dt`` the time between the two publications; a stop to zero
(watchdog, cancel, goal reached) is the only jump allowed.  Exercised through a goal change
while cruising, a parameter change, and pose gaps of 0.3 s and 2 s (issue 10, bug 2): first on
:class:`~ripf_nav.core.session.NavigationSession` with exact times, then over DDS with
``TwistStamped`` commands, whose stamps are the node's publication times.
"""

import dataclasses
import math

from geometry_msgs.msg import PoseStamped, TwistStamped
import pytest
from ripf_nav.core.params import PlannerParams
from ripf_nav.core.session import NavigationSession, Pose2D
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import COMMAND_QOS, GOAL_QOS, POSE_QOS
from ros_helpers import Peer, start_node, stop_node

ACCEL = (0.5, 2.0)          # a_v [m/s^2], a_w [rad/s^2]
POSE_TIMEOUT = 0.25         # [s], the node's default
RATE = 50.0                 # pose rate [Hz]


def slew_violations(commands, accel=ACCEL, tolerance=1e-9):
    """
    Return consecutive pairs ``(t, v, w)`` that change faster than ``accel`` allows.

    Stops to zero are excepted; each pair comes as ``(t1, c1, t2, c2)``.
    """
    bad = []
    for (t1, v1, w1), (t2, v2, w2) in zip(commands, commands[1:]):
        if v2 == 0.0 and w2 == 0.0:
            continue
        dt = t2 - t1
        if abs(v2 - v1) > accel[0] * dt + tolerance or abs(w2 - w1) > accel[1] * dt + tolerance:
            bad.append((round(t1, 9), (v1, w1), round(t2, 9), (v2, w2)))
    return bad


def first_after_zero(commands, after):
    """Return the first non-zero command after the last zero published before ``after``."""
    for (_, v1, w1), (t2, v2, w2) in zip(commands, commands[1:]):
        if t2 > after and v1 == 0.0 and w1 == 0.0 and (v2 or w2):
            return t2, v2, w2
    return None


class Robot:
    """A unicycle driven by the session's commands, sampled at RATE (exact times)."""

    def __init__(self, session):
        self.session = session
        self.x, self.y, self.yaw = 0.0, 2.0, 0.0
        self.t = 10.0
        self.command = (0.0, 0.0)
        self.published = []

    def publish(self, command, t):
        if command is not None:
            self.published.append((t, command[0], command[1]))
            self.command = command

    def run(self, seconds, poses=True):
        """Advance ``seconds``: a pose (when ``poses``) and a watchdog tick every cycle."""
        dt = 1.0 / RATE
        for _ in range(int(round(seconds * RATE))):
            v, omega = self.command
            self.x += v * dt * math.cos(self.yaw)
            self.y += v * dt * math.sin(self.yaw)
            self.yaw += omega * dt
            self.t = round(self.t + dt, 9)
            if poses:
                command, rejection = self.session.on_pose(
                    Pose2D(self.x, self.y, self.yaw, self.t), 'world', self.t)
                assert rejection is None, rejection
                self.publish(command, self.t)
            self.publish(self.session.on_watchdog(self.t + 0.005), self.t + 0.005)


def test_session_slew_limit_is_continuous_over_goals_parameters_and_pose_gaps():
    params = PlannerParams(max_accel=ACCEL, pose_timeout=POSE_TIMEOUT)
    session = NavigationSession(params)          # no obstacles: nothing but the slew limit
    robot = Robot(session)
    assert session.set_goal(8.0, 2.0, 'world', robot.t) is None
    robot.run(1.5)
    assert robot.command[0] == pytest.approx(0.22), 'not cruising'
    assert session.set_goal(6.0, 6.0, 'world', robot.t) is None          # while cruising
    robot.run(0.5)
    session.update_params(dataclasses.replace(session.params, k_v=0.01, k_omega=1.0))
    robot.run(0.5)
    robot.run(0.3, poses=False)                 # 0.3 s gap: the watchdog's zero, then resume
    robot.run(0.6)
    before_gap = robot.t
    robot.run(2.0, poses=False)                 # 2 s gap
    robot.run(0.6)
    bad = slew_violations(robot.published)
    assert bad == [], bad
    assert session.cancel(robot.t + 0.001) == (0.0, 0.0)
    robot.publish((0.0, 0.0), robot.t + 0.001)
    assert session.set_goal(8.0, 2.0, 'world', robot.t + 0.002) is None
    robot.run(0.5)
    published = robot.published
    assert len(published) > 150
    bad = slew_violations(published)
    assert bad == [], bad
    # after the 2 s gap the ramp restarts from the watchdog's zero with dt capped at pose_timeout
    restart = first_after_zero(published, before_gap)
    assert restart is not None
    assert restart[1] <= ACCEL[0] * POSE_TIMEOUT + 1e-9, restart


def test_session_first_command_after_a_long_stop_is_capped():
    """
    Cap the first command of a session, and the first after a long stop.

    Each moves at most ``max_accel * pose_timeout`` from zero.
    """
    session = NavigationSession(PlannerParams(max_accel=ACCEL, pose_timeout=POSE_TIMEOUT))
    assert session.set_goal(8.0, 2.0, 'world', 0.0) is None
    command, _ = session.on_pose(Pose2D(0.0, 2.0, 0.0, 100.0), 'world', 100.0)
    assert command[0] <= ACCEL[0] * POSE_TIMEOUT + 1e-12
    assert session.on_watchdog(100.3) == (0.0, 0.0)
    command, _ = session.on_pose(Pose2D(0.0, 2.0, 0.0, 160.0), 'world', 160.0)
    assert 0.0 < command[0] <= ACCEL[0] * POSE_TIMEOUT + 1e-12


def test_session_slew_holds_the_command_when_two_poses_share_a_time():
    """
    Hold the command when two poses share a clock time.

    Two poses at the same clock time (simulated time ticking slower than the poses): the
    second command equals the first, dt = 0 allows no change.
    """
    session = NavigationSession(PlannerParams(max_accel=ACCEL))
    assert session.set_goal(8.0, 2.0, 'world', 0.0) is None
    first, _ = session.on_pose(Pose2D(0.0, 2.0, 0.0, 1.0), 'world', 1.0)
    second, _ = session.on_pose(Pose2D(0.0, 2.0, 0.5, 1.01), 'world', 1.0)
    assert second == first


# ---------------------------------------------------------------------- over DDS


def stamp_ns(msg):
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


@pytest.mark.ros
def test_node_slew_limit_is_continuous_by_the_command_stamps():
    from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    process = start_node('planner_node', '-p', 'enable_stamped_cmd_vel:=true',
                         '-p', f'max_accel:=[{ACCEL[0]}, {ACCEL[1]}]')
    peer = Peer('slew_peer')
    try:
        received = []
        peer.node.create_subscription(TwistStamped, 'cmd_vel', received.append, COMMAND_QOS)
        pose_pub = peer.node.create_publisher(PoseStamped, 'pose', POSE_QOS)
        goal_pub = peer.node.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
        client = peer.node.create_client(SetParameters, '/ripf_planner/set_parameters')
        assert peer.wait_matched((pose_pub, goal_pub), publishers_on={'/cmd_vel': 1},
                                 also=client.service_is_ready), stop_node(process)[1]
        peer.spin_for(0.3)
        state = {'x': 0.0, 'y': 2.0, 'yaw': 0.0}

        def poses(seconds):
            """Poses of a unicycle driven by the last command received, at RATE."""
            end = peer.now() + seconds
            while peer.now() < end:
                if received:
                    twist = received[-1].twist
                    state['x'] += twist.linear.x / RATE * math.cos(state['yaw'])
                    state['y'] += twist.linear.x / RATE * math.sin(state['yaw'])
                    state['yaw'] += twist.angular.z / RATE
                pose_pub.publish(conversions.pose_to_msg(state['x'], state['y'], state['yaw'],
                                                         peer.now(), 'world'))
                peer.spin_for(1.0 / RATE)

        goal_pub.publish(conversions.pose_to_msg(8.0, 2.0, 0.0, peer.now(), 'world'))
        peer.spin_for(0.2)
        poses(1.5)
        cruising = received[-1].twist.linear.x
        goal_pub.publish(conversions.pose_to_msg(6.0, 6.0, 0.0, peer.now(), 'world'))
        poses(0.5)
        value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.01)
        future = client.call_async(SetParameters.Request(
            parameters=[ParameterMsg(name='k_v', value=value)]))
        poses(0.5)
        assert future.done() and future.result().results[0].successful
        peer.spin_for(0.3)                      # 0.3 s pose gap
        poses(0.6)
        before_gap = peer.now()
        peer.spin_for(2.0)                      # 2 s pose gap
        poses(0.6)
        peer.spin_for(0.5)
    finally:
        peer.close()
        code, output = stop_node(process)
    assert code == 0, output
    assert cruising == pytest.approx(0.22), cruising
    # dt from the stamps in integer nanoseconds (float seconds of the epoch hold ~0.2 us)
    t0 = stamp_ns(received[0])
    published = [((stamp_ns(m) - t0) * 1e-9, m.twist.linear.x, m.twist.angular.z)
                 for m in received]
    assert len(published) > 100, len(published)
    bad = slew_violations(published)
    assert bad == [], bad
    zeros = [t for t, v, w in published if v == 0.0 and w == 0.0]
    assert len(zeros) >= 2, 'no watchdog zero in the pose gaps'
    restart = first_after_zero(published, (before_gap * 1e9 - t0) * 1e-9)
    assert restart is not None
    assert restart[1] <= ACCEL[0] * POSE_TIMEOUT + 1e-9, restart

"""The simulated-robot node over real DDS: command timeout, mocap dropouts, obstacles, clock."""

import time

from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import CLOCK_QOS, COMMAND_QOS, LATCHED_QOS
from ros_helpers import OBSERVER_POSE_QOS, Peer, start_node, stop_node
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray

pytestmark = pytest.mark.ros


@pytest.fixture
def peer():
    peer = Peer()
    yield peer
    peer.close()


def dropout_passed(poses):
    """Whether the poses show a gap over 0.5 s and then 0.5 s of poses after it."""
    stamps = [conversions.time_to_seconds(p.header.stamp) for p in poses]
    ends = [b for a, b in zip(stamps, stamps[1:]) if b - a > 0.5]
    return bool(ends) and stamps[-1] - ends[0] > 0.5


def test_stops_after_command_timeout_and_publishes_like_mocap(peer):
    # the dropout comes late enough in simulated time for discovery on a loaded machine to have
    # matched the subscriptions first (at 3.0 s a just-booted CI machine once saw no gap at all)
    dropout_start = 8.0
    t_launch = time.time()     # the sim's clock starts after this, its stamps are epoch times
    sim = start_node('sim_robot_node', '-p', 'command_timeout:=0.3', '-p', 'publish_clock:=true',
                     '-p', f'dropout_start:={dropout_start}', '-p', 'dropout_duration:=1.0')
    poses, odom, obstacles, clock = [], [], [], []
    peer.node.create_subscription(PoseStamped, 'pose', poses.append, OBSERVER_POSE_QOS)
    peer.node.create_subscription(Odometry, 'odom', odom.append, OBSERVER_POSE_QOS)  # best effort
    peer.node.create_subscription(MarkerArray, 'obstacles', obstacles.append, LATCHED_QOS)
    peer.node.create_subscription(Clock, '/clock', clock.append, CLOCK_QOS)
    cmd = peer.node.create_publisher(Twist, 'cmd_vel', COMMAND_QOS)
    try:
        assert peer.wait_matched((cmd,), also=lambda: bool(poses and obstacles))
        twist = Twist()
        twist.linear.x = 0.1
        # commands at ~100 Hz for 2 s of simulated time (a loaded sim runs slower than the
        # wall: 1 s of wall time left it short of 0.1 m/s, 0.088), 10 s of wall at most; after
        # 1 s the speed still depends on the disturbance's phase (0.087-0.106 m/s in 10 runs)
        t_first = conversions.time_to_seconds(odom[-1].header.stamp) if odom else None
        for _ in range(1000):
            cmd.publish(twist)
            peer.spin_for(0.01)
            if odom and t_first is None:
                t_first = conversions.time_to_seconds(odom[-1].header.stamp)
            if (t_first is not None
                    and conversions.time_to_seconds(odom[-1].header.stamp) >= t_first + 2.0):
                break
        last_command = odom[-1].header.stamp
        t_command = conversions.time_to_seconds(last_command)
        # 4.5 s of simulated time after the last command (a loaded sim runs slower than the
        # wall), and past the dropout
        assert peer.spin_until(
            lambda: (conversions.time_to_seconds(odom[-1].header.stamp) >= t_command + 4.5
                     and dropout_passed(poses)),
            30.0), (t_command, odom[-1].header.stamp)
    finally:
        code, output = stop_node(sim)
    assert code == 0, output
    t_last = conversions.time_to_seconds(last_command)
    speeds = [(conversions.time_to_seconds(o.header.stamp) - t_last, o.twist.twist.linear.x)
              for o in odom]
    # it tracked the command: over the commands' last second the mean speed is 0.1 m/s to
    # within the disturbance's ripple (0.094-0.108 m/s over the last 0.5 s in 7 loaded runs)
    tracking = [v for t, v in speeds if -1.0 <= t <= 0.0]
    assert len(tracking) >= 50 and np.mean(tracking) == pytest.approx(0.1, abs=0.015), tracking
    # stopped within command_timeout + a short deceleration (plus scheduling slack)
    # the controller then tracks zero against the default sinusoidal disturbance (0.05 N):
    # the residual speed is the tracking error, about 0.01 m/s with SPEC's gains
    settled = [(t, v) for t, v in speeds if t > 0.3 + 1.2]
    # odometry goes on after the stop: the 4.5 s waited for leave 3 s of it past 1.5 s
    assert len(settled) >= 100 and settled[-1][0] - settled[0][0] > 2.0, settled[-3:]
    assert all(abs(v) < 0.02 for _, v in settled), max(settled, key=lambda s: abs(s[1]))
    # obstacles of the scenario, as cylinders of diameter 2 R
    centres, radii, frame = conversions.obstacles_from_msg(obstacles[-1])
    assert frame == 'world' and len(radii) == 5 and radii[0] == pytest.approx(0.2)
    # poses in frame world, with the configured dropout between 8 and 9 s of simulated time
    stamps = [conversions.time_to_seconds(p.header.stamp) for p in poses]
    assert all(p.header.frame_id == 'world' for p in poses)
    assert stamps[0] < t_launch + dropout_start - 0.5, (stamps[0] - t_launch, 'discovery slow')
    gaps = [(b - a, a) for a, b in zip(stamps, stamps[1:])]
    gap, gap_start = max(gaps)
    assert gap == pytest.approx(1.0 + 0.01, abs=0.011)     # the dropout, one period each side
    assert sorted(gaps)[-2][0] < 0.1                       # no other gap: 100 Hz otherwise
    odom_stamps = [conversions.time_to_seconds(o.header.stamp) for o in odom]
    assert [t for t in odom_stamps if gap_start < t < gap_start + gap]   # odom goes on
    assert clock and conversions.time_to_seconds(clock[-1].clock) >= stamps[-1] - 0.05


def test_on_the_wall_clock_a_late_tick_moves_the_robot_by_the_time_it_missed():
    # a real node in this process, its ticks called by hand at known wall times: a timer a
    # loaded machine fires late must not slow the simulated robot down (it once made
    # test_faults' stop deadline fail: the robot decelerated by tick count, not by the clock)
    import time
    import rclpy
    from rclpy.parameter import Parameter
    from ripf_nav.ros.sim_node import MAX_STEP, SimRobotNode
    context = rclpy.Context()
    rclpy.init(context=context, args=[])
    node = SimRobotNode(context=context, parameter_overrides=[
        Parameter('publish_scan', value=False), Parameter('command_timeout', value=5.0)])
    try:
        twist = Twist()
        twist.linear.x = 0.2
        node.on_command(twist)
        node.on_tick()                          # the first tick steps one period
        assert node.state.time == pytest.approx(node.period)
        for pause in (0.05, 0.03, 0.3):         # late ticks, the last past MAX_STEP
            before, last = node.state.time, node.last_tick
            time.sleep(pause)
            node.on_tick()
            elapsed = node.last_tick - last
            assert elapsed >= pause
            assert node.state.time - before == pytest.approx(min(elapsed, MAX_STEP), abs=1e-9)
        assert MAX_STEP < 0.3
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)

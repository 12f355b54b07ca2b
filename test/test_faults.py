"""
Test faults with real processes over loopback DDS.

A killed planner, a restarted sim, a goal changed and an obstacle added mid-run.  Deadlines
come from message timestamps.
"""

import math
import signal

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
import pytest
from ripf_nav.io.scenarios import load_scenario
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import COMMAND_QOS, GOAL_QOS, LATCHED_QOS, POSE_QOS
from ros_helpers import OBSERVER_POSE_QOS, Peer, start_node, stop_node
from visualization_msgs.msg import MarkerArray

pytestmark = pytest.mark.ros
COMMAND_TIMEOUT = 0.5      # sim_robot_node default
DECELERATION = 1.0         # filter + controller settle to the disturbance-limited residual [s]
SLACK = 0.5                # scheduling on a loaded 2-core machine [s]
# the sim loses a stall longer than MAX_STEP (its dynamics then lag its stamps): a deadline on
# the stamps after a kill gets this much more [s]; CI once saw 0.09 m/s 2.0 s after the command
STALL_SLACK = 2.0
TIMEOUT_TRAVEL = 0.3       # 0.22 m/s for the timeout and a receipt's lag, plus 0.07 m to stop [m]


class Loop:
    """A peer that watches the loop: poses, odometry, commands, planner states."""

    def __init__(self, peer):
        self.peer = peer
        self.poses, self.odom, self.commands, self.states = [], [], [], []
        node = peer.node
        node.create_subscription(PoseStamped, 'pose', self.poses.append, POSE_QOS)
        # odom is sensor data (best effort): a deep best-effort reader keeps every message
        node.create_subscription(Odometry, 'odom', self.odom.append, OBSERVER_POSE_QOS)
        node.create_subscription(Twist, 'cmd_vel',
                                 lambda m: self.commands.append((peer.now(), m)), COMMAND_QOS)
        node.create_subscription(DiagnosticArray, 'diagnostics', self.on_diagnostics,
                                 COMMAND_QOS)
        self.goal_pub = node.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
        self.obstacle_pub = node.create_publisher(MarkerArray, 'obstacles', LATCHED_QOS)

    def on_diagnostics(self, msg):
        for status in msg.status:
            if status.name == 'ripf_planner: navigation':
                if not self.states or self.states[-1] != status.message:
                    self.states.append(status.message)

    def wait_planner(self, timeout=30.0):
        return self.peer.wait_matched((self.goal_pub,), publishers_on={'cmd_vel': 1},
                                      timeout=timeout, also=lambda: bool(self.poses))

    def send_goal(self, x, y):
        self.goal_pub.publish(conversions.pose_to_msg(x, y, 0.0, self.peer.now(), 'world'))

    def position(self):
        p = self.poses[-1].pose.position
        return p.x, p.y

    def pose_at(self, t0):
        """Return the position of the last pose stamped at or before ``t0``."""
        before = [p for p in self.poses if conversions.time_to_seconds(p.header.stamp) <= t0]
        p = before[-1].pose.position
        return p.x, p.y

    def speeds_after(self, t0):
        return [(conversions.time_to_seconds(o.header.stamp) - t0, o.twist.twist.linear.x)
                for o in self.odom if conversions.time_to_seconds(o.header.stamp) > t0]


@pytest.fixture
def loop():
    peer = Peer()
    yield Loop(peer)
    peer.close()


def test_killed_planner_stops_the_robot_and_a_restarted_one_takes_the_resent_goal(loop):
    sim = start_node('sim_robot_node')
    planner = start_node('planner_node')
    try:
        assert loop.wait_planner()
        loop.peer.spin_for(0.5)
        loop.send_goal(5.0, 2.0)
        assert loop.peer.spin_until(lambda: loop.position()[0] > 0.3, 20.0)
        planner.send_signal(signal.SIGKILL)
        planner.wait(timeout=10)
        # the peer may lag behind its subscriptions on a loaded machine: take in the
        # commands still queued before reading the last one's arrival
        seen = {'count': len(loop.commands), 'since': loop.peer.now()}

        def drained():
            if len(loop.commands) != seen['count']:
                seen.update(count=len(loop.commands), since=loop.peer.now())
            return loop.peer.now() - seen['since'] > 1.0

        assert loop.peer.spin_until(drained, 30.0)
        last_command = loop.commands[-1][0]

        def late_speeds():
            # odometry stamped after the deadline; waited for by count, not by a fixed window,
            # since a loaded machine can deliver it seconds late (CI once saw none in 0.5 s)
            return [v for t, v in loop.speeds_after(last_command)
                    if t > COMMAND_TIMEOUT + DECELERATION + SLACK + STALL_SLACK]

        assert loop.peer.spin_until(lambda: len(late_speeds()) >= 10, 30.0), len(loop.odom)
        late = late_speeds()
        assert all(abs(v) < 0.02 for v in late), late[:5]
        # however late the sim ran, it stopped within the timeout's travel: the distance from
        # where it was at the last command, read from the stamped poses (a starved sim moves less)
        x0, y0 = loop.pose_at(last_command)
        travel = max(math.hypot(p.pose.position.x - x0, p.pose.position.y - y0)
                     for p in loop.poses
                     if conversions.time_to_seconds(p.header.stamp) > last_command)
        assert travel < TIMEOUT_TRAVEL, travel
        # restart: the new planner knows no goal until it is sent again (the demo re-sends)
        x_stopped = loop.position()[0]
        states_before = len(loop.states)
        planner = start_node('planner_node')
        # the killed planner's subscription lingers until its DDS lease expires, so matching
        # counts cannot tell when the new one is up: its first diagnostics (IDLE) can
        assert loop.peer.spin_until(lambda: 'IDLE' in loop.states[states_before:], 30.0)
        loop.peer.spin_for(1.0)
        assert abs(loop.position()[0] - x_stopped) < 0.05      # still stopped
        resend = loop.peer.now()
        loop.send_goal(5.0, 2.0)

        def moving_again():
            nonlocal resend
            if loop.peer.now() - resend > 2.0 and 'NAVIGATING' not in loop.states[states_before:]:
                loop.send_goal(5.0, 2.0)     # as the demo does: re-send until it is taken
                resend = loop.peer.now()
            return loop.position()[0] > x_stopped + 0.2

        assert loop.peer.spin_until(moving_again, 30.0)
    finally:
        for process in (planner, sim):
            stop_node(process)


def test_sim_restart_makes_the_planner_stale_then_resume(loop):
    sim = start_node('sim_robot_node')
    planner = start_node('planner_node')
    try:
        assert loop.wait_planner()
        loop.peer.spin_for(0.5)
        loop.send_goal(5.0, 2.0)
        assert loop.peer.spin_until(lambda: 'NAVIGATING' in loop.states, 10.0)
        code, _ = stop_node(sim)
        assert code == 0
        assert loop.peer.spin_until(lambda: loop.states[-1] == 'STALE_POSE', 5.0), loop.states
        # the zero and the diagnostics travel on different topics: either may arrive first
        assert loop.peer.spin_until(lambda: loop.commands[-1][1].linear.x == 0.0, 2.0), (
            loop.commands[-1])
        sim = start_node('sim_robot_node')
        assert loop.peer.spin_until(lambda: loop.states[-1] == 'NAVIGATING', 30.0), loop.states
        moving = len(loop.commands)
        assert loop.peer.spin_until(lambda: any(c.linear.x > 0 for _, c in loop.commands[moving:]),
                                    10.0)
    finally:
        for process in (planner, sim):
            stop_node(process)


def test_goal_change_and_new_obstacle_mid_run(loop):
    sim = start_node('sim_robot_node', '-p', 'scenario:=gnron', '-p', 'publish_clock:=true',
                     '-p', 'sim_speed:=2.0')
    planner = start_node('planner_node', '-p', 'use_sim_time:=true')
    try:
        assert loop.wait_planner()
        loop.peer.spin_for(0.5)
        loop.send_goal(2.0, 3.5)                # first goal: up and to the left
        assert loop.peer.spin_until(lambda: loop.position()[0] > 0.5, 30.0)
        loop.send_goal(4.0, 2.0)                # changed: straight ahead
        # an obstacle appears on the way to the new goal
        scenario = load_scenario('gnron')
        centres = [list(c) for c in scenario.centres] + [[2.8, 2.0]]
        radii = list(scenario.radii) + [0.2]
        loop.obstacle_pub.publish(conversions.obstacles_to_msg(centres, radii, 'world',
                                                               loop.peer.now()))
        reached = loop.peer.spin_until(lambda: 'GOAL_REACHED' in loop.states, 90.0)
        assert reached, loop.states
        x, y = loop.position()
        assert math.hypot(x - 4.0, y - 2.0) < 0.1
        clearance = min(math.hypot(p.pose.position.x - 2.8, p.pose.position.y - 2.0)
                        for p in loop.poses)
        assert clearance > 0.2 + 0.105          # never touched the new obstacle
    finally:
        for process in (planner, sim):
            stop_node(process)

"""
The planner sees the scan (issue 11, item 2): ``use_scan``.

Scans are simulated by :func:`ripf_nav.core.simulation.lidar.simulate_scan` from a known obstacle
that the planner is not told about (no ``obstacles``): the session and a real planner node must
steer away from it as they do from the same obstacle given as a known one, forget it
``scan_timeout`` after the scan's stamp, reject scans in another frame (counted, logged once
a second), never reject a goal for a scan circle, and let the clearance guard see it.
"""

import dataclasses
import json
import math

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
from helpers import messages_on_disk, REPO, run_cli
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.serialization import deserialize_message
from ripf_nav.core.params import PlannerParams, scan_params
from ripf_nav.core.perception.scan_circles import ScanParams
from ripf_nav.core.schema import field_map, ParameterError
from ripf_nav.core.session import (GOAL_REJECTED, NAVIGATING, NavigationSession, Pose2D,
                                   POSE_HISTORY_LENGTH)
from ripf_nav.core.simulation.lidar import LidarParams, simulate_scan
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import COMMAND_QOS, GOAL_QOS, POSE_QOS, SCAN_QOS
from ros_helpers import Peer, start_node, stop_node
from sensor_msgs.msg import LaserScan
from visualization_msgs.msg import MarkerArray
import yaml

MARGIN = 0.3          # scheduling slack on a loaded 2-core machine [s]
GOAL = (3.0, 0.0)
OBSTACLE = ((0.85, 0.4), 0.15)     # off the straight path, to the left, within d* = 1
NO_WALLS = np.zeros((0, 4))
POSE_RATE = 50.0


def make_scan(stamp, centres, radii, pose=(0.0, 0.0, 0.0), walls=NO_WALLS, seed=0):
    """Simulate one LDS-01 turn from ``pose`` (axle) beginning at ``stamp``."""
    return simulate_scan(stamp, np.asarray(pose, float), np.asarray(centres, float).reshape(-1, 2),
                         np.asarray(radii, float), walls, LidarParams(),
                         np.random.default_rng(seed))


def session_with(**params):
    return NavigationSession(PlannerParams(**params))


def feed_still(session, t0, t1, pose=(0.0, 0.0, 0.0)):
    """Poses at ``pose`` (stamp = receipt time) from t0 to t1; return the last command."""
    command = None
    for k in range(int(round((t1 - t0) * POSE_RATE)) + 1):
        t = t0 + k / POSE_RATE
        command, rejection = session.on_pose(Pose2D(*pose, t), 'world', t)
        assert rejection is None
    return command


def scanned_session(t_scan=10.0, centres=(OBSTACLE[0],), radii=(OBSTACLE[1],), **params):
    """Return a session that has a goal and took one scan of the obstacle, at ``t_scan``."""
    session = session_with(use_scan=True, **params)
    assert session.set_goal(*GOAL, 'world', t_scan - 1.0) is None
    feed_still(session, t_scan - 0.5, t_scan + 0.22)
    assert session.on_scan(make_scan(t_scan, centres, radii), 'base_scan', t_scan + 0.22) \
        is None
    return session


# ---------------------------------------------------------------------- parameters


def test_scan_parameters_are_in_the_schema_yaml_and_build_scan_params_once():
    params = PlannerParams()
    assert (params.use_scan, params.scan_offset, params.scan_frame_id, params.scan_timeout,
            params.progress_timeout, params.progress_distance, params.stuck_action) == \
        (False, (-0.032, 0.0, 0.0), 'base_scan', 1.0, 10.0, 0.1, 'report')
    listed = yaml.safe_load((REPO / 'config' / 'planner.yaml').read_text())
    listed = listed['ripf_planner']['ros__parameters']
    assert set(field_map(PlannerParams)) == set(listed)
    assert PlannerParams(**listed) == params
    # the thresholds and the values the planner owns go to ScanParams from one place
    built = scan_params(dataclasses.replace(params, pose_timeout=0.4, scan_offset=(0.1, 0, 0),
                                            robot_radius=0.2, scan_max_radius=0.3))
    assert (built.pose_timeout, built.scan_offset, built.footprint_radius,
            built.max_radius) == (0.4, (0.1, 0.0, 0.0), 0.2, 0.3)
    defaults = ScanParams()
    assert (params.scan_group_distance, params.scan_group_proportion, params.scan_max_radius,
            params.scan_max_range) == (defaults.group_distance, defaults.group_proportion,
                                       defaults.max_radius, defaults.max_range)
    for bad in ({'scan_timeout': 0.0}, {'scan_max_radius': 0.0}, {'scan_offset': (0.0,)}):
        with pytest.raises(ParameterError, match=next(iter(bad))):
            PlannerParams(**bad)


# ---------------------------------------------------------------------- the session


def test_a_scanned_obstacle_steers_like_the_same_obstacle_known():
    scanned = scanned_session()
    with_scan = feed_still(scanned, 10.24, 10.3)
    blind = session_with(use_scan=True)
    blind.set_goal(*GOAL, 'world', 9.0)
    without = feed_still(blind, 9.5, 10.3)
    known = session_with()
    known.set_obstacles(np.array([OBSTACLE[0]]), np.array([OBSTACLE[1]]))
    known.set_goal(*GOAL, 'world', 9.0)
    oracle = feed_still(known, 9.5, 10.3)
    assert without[1] == pytest.approx(0.0, abs=1e-12)           # goal straight ahead
    assert oracle[1] < -0.1                                       # turns right, away
    assert with_scan[1] < -0.1 and with_scan[1] == pytest.approx(oracle[1], rel=0.2)
    diagnostics = scanned.diagnostics(10.3)
    assert diagnostics['scan_obstacles'] >= 1
    assert diagnostics['scan_age_s'] == pytest.approx(0.3)
    assert diagnostics['tracked_obstacles'] == len(set(scanned.scan_cluster))   # one track each
    centres, radii, _ = scanned.scan_circles(10.3)
    nearest = np.argmin(np.hypot(*(centres - OBSTACLE[0]).T))
    assert np.hypot(*(centres[nearest] - OBSTACLE[0])) < 0.05   # the obstacle, in world


def test_scan_circles_expire_scan_timeout_after_the_scan_stamp():
    scanned = scanned_session(scan_timeout=0.5)
    blind = session_with(use_scan=True)
    blind.set_goal(*GOAL, 'world', 9.0)
    assert scanned.diagnostics(10.5)['scan_obstacles'] >= 1
    assert scanned.diagnostics(10.5 + 1e-6)['scan_obstacles'] == 0
    steered = scanned.on_pose(Pose2D(0.0, 0.0, 0.0, 10.5), 'world', 10.5)[0]
    assert steered[1] < -0.1
    after = scanned.on_pose(Pose2D(0.0, 0.0, 0.0, 10.52), 'world', 10.52)[0]
    assert after == blind.on_pose(Pose2D(0.0, 0.0, 0.0, 10.52), 'world', 10.52)[0]


def test_without_a_fresh_scan_the_robot_may_turn_but_not_drive():
    # scan_watchdog: no scan yet (the LiDAR not there), or none for scan_timeout (gone silent)
    blind = session_with(use_scan=True, scan_timeout=0.5)
    assert blind.set_goal(*GOAL, 'world', 9.0) is None
    assert feed_still(blind, 9.5, 10.0)[0] == 0.0
    assert blind.state == NAVIGATING and blind.safety_state == 'braking'
    assert blind.safety_limited_v == pytest.approx(blind.params.v_max)
    scanned = scanned_session(scan_timeout=0.5)               # the scan stamped 10.0
    for t in (10.24, 10.5):
        command = scanned.on_pose(Pose2D(0.0, 0.0, 0.0, t), 'world', t)[0]
        assert command[0] > 0.0 and command[1] < -0.1 and scanned.safety_state != 'braking'
    late = scanned.on_pose(Pose2D(0.0, 0.0, 0.0, 10.52), 'world', 10.52)[0]
    assert late[0] == 0.0 and scanned.safety_state == 'braking'
    assert scanned.on_scan(make_scan(10.4, [OBSTACLE[0]], [OBSTACLE[1]]), 'base_scan',
                           10.62) is None                     # the LiDAR is back
    assert scanned.on_pose(Pose2D(0.0, 0.0, 0.0, 10.62), 'world', 10.62)[0][0] > 0.0
    # off, or without the safety filter (the paper's layers): it drives blind, as before
    for params in ({'scan_watchdog': False}, {'safety_filter': False}):
        unwatched = session_with(use_scan=True, **params)
        assert unwatched.set_goal(*GOAL, 'world', 9.0) is None
        assert feed_still(unwatched, 9.5, 10.0)[0] > 0.0


def test_each_scan_replaces_the_previous_one():
    scanned = scanned_session()
    assert scanned.diagnostics(10.3)['scan_obstacles'] >= 1
    feed_still(scanned, 10.24, 10.42)
    empty = make_scan(10.2, np.zeros((0, 2)), np.zeros(0))       # nothing within range
    assert scanned.on_scan(empty, 'base_scan', 10.42) is None
    assert scanned.diagnostics(10.42)['scan_obstacles'] == 0
    assert scanned.diagnostics(10.42)['scan_age_s'] == pytest.approx(0.22)


def test_a_scan_circle_on_a_known_obstacle_is_dropped():
    session = session_with(use_scan=True)
    session.set_obstacles(np.array([OBSTACLE[0]]), np.array([OBSTACLE[1]]))
    session.set_goal(*GOAL, 'world', 9.0)
    feed_still(session, 9.5, 10.22)
    assert session.on_scan(make_scan(10.0, [OBSTACLE[0]], [OBSTACLE[1]]), 'base_scan',
                           10.22) is None
    assert session.diagnostics(10.3)['scan_obstacles'] == 0
    known = session_with()
    known.set_obstacles(np.array([OBSTACLE[0]]), np.array([OBSTACLE[1]]))
    known.set_goal(*GOAL, 'world', 9.0)
    assert feed_still(session, 10.24, 10.3) == feed_still(known, 9.5, 10.3)


def test_a_wall_repels_like_one_surface_whatever_its_length():
    def repulsion(half_length):
        wall = np.array([[-half_length, 0.45, half_length, 0.45]])
        session = session_with(use_scan=True)
        session.set_goal(*GOAL, 'world', 9.0)
        feed_still(session, 9.5, 10.22)
        scan = make_scan(10.0, np.zeros((0, 2)), np.zeros(0), walls=wall)
        assert session.on_scan(scan, 'base_scan', 10.22) is None
        centres, _, cluster = session.scan_circles(10.3)
        feed_still(session, 10.24, 10.3)
        return np.hypot(*session.last_cycle.repulsive), len(centres), len(set(cluster))
    short, short_circles, short_clusters = repulsion(0.5)
    long, long_circles, long_clusters = repulsion(1.5)
    assert long_circles > short_circles >= 2 and short_clusters == long_clusters == 1
    assert short > 0.0 and long == pytest.approx(short, rel=0.25)


def test_a_goal_on_a_scan_circle_is_not_rejected_but_on_a_known_one_is():
    scanned = scanned_session()
    assert scanned.set_goal(*OBSTACLE[0], 'world', 10.3) is None
    assert scanned.state == NAVIGATING
    known = session_with()
    known.set_obstacles(np.array([OBSTACLE[0]]), np.array([OBSTACLE[1]]))
    assert 'inside obstacle' in known.set_goal(*OBSTACLE[0], 'world', 10.3)
    assert known.state == GOAL_REJECTED


def test_the_clearance_guard_sees_scan_circles():
    close = ((0.28, 0.0), 0.15)          # body clearance 0.025 m < clearance_margin 0.05
    scanned = scanned_session(centres=(close[0],), radii=(close[1],))
    scanned.on_pose(Pose2D(0.0, 0.0, 0.0, 10.24), 'world', 10.24)
    assert scanned.guard_active is True
    blind = session_with(use_scan=True)
    blind.set_goal(*GOAL, 'world', 9.0)
    feed_still(blind, 9.5, 10.24)
    assert blind.guard_active is False


def test_rejected_scans_are_counted_per_kind_and_keep_the_previous_circles():
    scanned = scanned_session()
    before = scanned.diagnostics(10.3)['scan_obstacles']
    scan = make_scan(10.1, [OBSTACLE[0]], [OBSTACLE[1]])
    kind, reason = scanned.on_scan(scan, 'laser', 10.3)
    assert kind == 'frame' and "'laser'" in reason and 'base_scan' in reason
    kind, reason = scanned.on_scan(dataclasses.replace(scan, stamp=10.75), 'base_scan', 10.3)
    assert kind == 'pose' and 'pose_timeout' in reason and '0.530 s earlier' in reason
    kind, reason = scanned.on_scan(dataclasses.replace(scan, stamp=100.0), 'base_scan', 10.3)
    assert kind == 'stamp' and 'max_stamp_skew' in reason
    kind, reason = scanned.on_scan(dataclasses.replace(scan, angle_increment=math.nan),
                                   'base_scan', 10.3)
    assert kind == 'fields' and 'angle_increment' in reason
    values = scanned.diagnostics(10.3)
    assert (values['scan_rejected_frame'], values['scan_rejected_pose'],
            values['scan_rejected_stamp'], values['scan_rejected_fields']) == (1, 1, 1, 1)
    assert values['scan_obstacles'] == before > 0
    fresh = session_with(use_scan=True)
    assert fresh.on_scan(scan, 'base_scan', 10.3)[0] == 'pose'    # no pose received yet


def test_without_use_scan_scans_are_ignored_and_it_can_be_switched_at_run_time():
    session = session_with()
    session.set_goal(*GOAL, 'world', 9.0)
    feed_still(session, 9.5, 10.22)
    assert session.on_scan(make_scan(10.0, [OBSTACLE[0]], [OBSTACLE[1]]), 'laser',
                           10.22) is None
    assert session.diagnostics(10.22)['scan_obstacles'] == 0 and session.pose_times == ()
    session.update_params(dataclasses.replace(session.params, use_scan=True))
    feed_still(session, 10.24, 10.62)
    assert session.on_scan(make_scan(10.4, [OBSTACLE[0]], [OBSTACLE[1]]), 'base_scan',
                           10.62) is None
    assert feed_still(session, 10.64, 10.64)[1] < -0.1
    session.update_params(dataclasses.replace(session.params, use_scan=False))
    assert session.diagnostics(10.66)['scan_obstacles'] == 0
    assert feed_still(session, 10.66, 10.66)[1] == pytest.approx(0.0, abs=1e-12)


def test_the_pose_history_is_bounded_and_a_checkpoint_restores_the_scan_state():
    session = session_with(use_scan=True)
    for k in range(3 * POSE_HISTORY_LENGTH):                     # 1 kHz for 6 s
        session.on_pose(Pose2D(0.0, 0.0, 0.0, k * 1e-3), 'world', k * 1e-3)
    assert len(session.pose_times) == len(session.pose_history) <= POSE_HISTORY_LENGTH
    assert session.pose_times[-1] - session.pose_times[0] >= 1.0
    saved = session.checkpoint()
    assert session.on_scan(make_scan(5.7, [OBSTACLE[0]], [OBSTACLE[1]]), 'laser', 6.0)
    assert session.on_scan(make_scan(5.7, [OBSTACLE[0]], [OBSTACLE[1]]), 'base_scan',
                           6.0) is None
    assert session.diagnostics(6.0)['scan_obstacles'] >= 1
    session.restore(saved)
    values = session.diagnostics(6.0)
    assert values['scan_obstacles'] == 0 and values['scan_rejected_frame'] == 0


# ---------------------------------------------------------------------- over DDS


class Loop:
    """A test peer around a planner process: poses, goal, scans out; commands, diagnostics in."""

    def __init__(self, peer):
        self.peer = peer
        node = peer.node
        self.commands, self.diagnostics, self.markers = [], [], []
        self.scans_sent = []          # (time sent, stamp)
        node.create_subscription(TwistStamped, 'cmd_vel', self.commands.append, COMMAND_QOS)
        node.create_subscription(DiagnosticArray, 'diagnostics', self.on_diagnostics,
                                 COMMAND_QOS)
        node.create_subscription(MarkerArray, '/ripf_planner/markers', self.markers.append,
                                 COMMAND_QOS)
        self.pose_pub = node.create_publisher(PoseStamped, 'pose', POSE_QOS)
        self.goal_pub = node.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
        self.scan_pub = node.create_publisher(LaserScan, 'scan', SCAN_QOS)

    def on_diagnostics(self, msg):
        for status in msg.status:
            if status.name == 'ripf_planner: navigation':
                values = {kv.key: kv.value for kv in status.values}
                self.diagnostics.append((conversions.time_to_seconds(msg.header.stamp),
                                         status.message, values))

    def connected(self, process, scan=True):
        ok = self.peer.wait_matched((self.pose_pub, self.goal_pub)
                                    + ((self.scan_pub,) if scan else ()),
                                    publishers_on={'/cmd_vel': 1})
        assert ok, stop_node(process)[1]
        self.peer.spin_for(0.3)

    def tick(self):
        """Publish a pose of the robot standing at the origin and spin one pose period."""
        self.last_pose = conversions.pose_to_msg(0.0, 0.0, 0.0, self.peer.now(), 'world')
        self.pose_pub.publish(self.last_pose)
        self.peer.spin_for(1.0 / POSE_RATE)

    def ticks_until(self, condition, timeout, scan=None):
        """Tick until ``condition``; with ``scan`` (centres, radii), a scan every 0.2 s too."""
        count = {'ticks': 0}

        def step():
            if scan is not None and count['ticks'] % int(POSE_RATE / LidarParams().rate) == 0:
                self.publish_scan(*scan)
            count['ticks'] += 1
            self.tick()
            return condition()
        return self.peer.spin_until(step, timeout)

    def publish_scan(self, centres, radii, frame='base_scan'):
        """Publish the turn that ended now (stamp = its first beam, 0.2 s ago); return stamp."""
        stamp = self.peer.now() - 1.0 / LidarParams().rate
        self.last_scan = conversions.scan_to_msg(make_scan(stamp, centres, radii), frame)
        self.scan_pub.publish(self.last_scan)
        self.scans_sent.append((self.peer.now(), stamp))
        return stamp

    def last_value(self, key):
        return next((int(v[key]) for _, _, v in reversed(self.diagnostics) if key in v), None)


def stamp_of(command):
    return conversions.time_to_seconds(command.header.stamp)


@pytest.mark.ros
def test_node_steers_away_from_a_scanned_obstacle_and_stops_when_the_scans_stop():
    timeout = 1.2
    process = start_node('planner_node', '-p', 'enable_stamped_cmd_vel:=true',
                         '-p', 'use_scan:=true', '-p', f'scan_timeout:={timeout}')
    peer = Peer('scan_peer')
    try:
        loop = Loop(peer)
        loop.connected(process)
        loop.goal_pub.publish(conversions.pose_to_msg(*GOAL, 0.0, peer.now(), 'world'))
        assert loop.ticks_until(lambda: len(loop.commands) >= 15, 10.0)
        before = list(loop.commands)          # no scan yet: the LiDAR is not there
        seen = ([OBSTACLE[0]], [OBSTACLE[1]])
        # a LiDAR at 5 Hz until diagnostics have counted its circles, then silent
        assert loop.ticks_until(lambda: (loop.last_value('scan_obstacles') or 0) >= 1, 5.0,
                                scan=seen), loop.diagnostics[-1:]
        first_sent, last_sent, stamp = loop.scans_sent[0][0], *loop.scans_sent[-1]
        assert loop.ticks_until(lambda: loop.commands and stamp_of(loop.commands[-1])
                                > stamp + timeout + 0.3, 10.0)
        assert loop.ticks_until(lambda: any(t > stamp + timeout for t, _, _ in
                                            loop.diagnostics), 5.0)
    finally:
        peer.close()
        code, output = stop_node(process)
    assert code == 0, output
    assert before and all(abs(c.twist.angular.z) < 1e-9 for c in before)  # straight on
    # scan_watchdog: without a scan no forward motion (Nav2's collision monitor stops on a
    # source older than its source_timeout)
    assert all(c.twist.linear.x == 0.0 for c in before), before[:3]
    steered = [(stamp_of(c), c.twist.angular.z) for c in loop.commands
               if first_sent + MARGIN < stamp_of(c) <= stamp + timeout - 0.05]
    assert steered and all(w < -0.1 for _, w in steered), (steered, output)
    assert any(c.twist.linear.x > 0.0 for c in loop.commands
               if first_sent + MARGIN < stamp_of(c) <= stamp + timeout - 0.05)
    # ... until just before the last scan's circles expire
    assert steered[-1][0] >= max(last_sent, stamp + timeout - 0.3), (steered[-1], stamp)
    later = [c.twist for c in loop.commands if stamp_of(c) > stamp + timeout + 0.02]
    assert later and all(abs(t.angular.z) < 1e-9 for t in later), later   # forgotten ...
    assert all(t.linear.x == 0.0 for t in later), later[:3]               # ... and blind
    counted = [(t, int(v['scan_obstacles'])) for t, _, v in loop.diagnostics]
    assert all(n == 0 for t, n in counted if t > stamp + timeout), (stamp, counted)
    drawn = [m for array in loop.markers for m in array.markers if m.ns == 'scan'
             and m.action == m.ADD]
    assert drawn and all(m.header.frame_id == 'world' for m in drawn)
    nearest = min(drawn, key=lambda m: math.hypot(m.pose.position.x - OBSTACLE[0][0],
                                                  m.pose.position.y - OBSTACLE[0][1]))
    assert math.hypot(nearest.pose.position.x - OBSTACLE[0][0],
                      nearest.pose.position.y - OBSTACLE[0][1]) < 0.05
    assert 'Traceback' not in output


def set_parameter(peer, name, value):
    client = peer.node.create_client(SetParameters, '/ripf_planner/set_parameters')
    assert peer.spin_until(client.service_is_ready, 10.0)
    request = SetParameters.Request(parameters=[ParameterMsg(name=name, value=ParameterValue(
        type=ParameterType.PARAMETER_BOOL, bool_value=value))])
    future = client.call_async(request)
    assert peer.spin_until(future.done, 10.0)
    return future.result().results[0]


@pytest.mark.ros
def test_node_takes_use_scan_at_run_time_rejects_other_frames_and_keeps_goals_on_scan_circles():
    process = start_node('planner_node', '-p', 'enable_stamped_cmd_vel:=true')
    peer = Peer('scan_frame_peer')
    try:
        log = peer.watch_log('ripf_planner')
        loop = Loop(peer)
        loop.connected(process, scan=False)
        assert loop.scan_pub.get_subscription_count() == 0          # use_scan false
        assert set_parameter(peer, 'use_scan', True).successful
        assert loop.ticks_until(lambda: loop.scan_pub.get_subscription_count() > 0, 10.0)
        peer.spin_for(0.3)
        for _ in range(4):                                          # within 1 s: logged once
            loop.publish_scan([OBSTACLE[0]], [OBSTACLE[1]], frame='laser')
            loop.tick()
        assert loop.ticks_until(lambda: loop.last_value('scan_rejected_frame') == 4, 5.0), \
            loop.diagnostics[-1:]
        assert loop.last_value('scan_obstacles') == 0
        far = ([(1.2, 0.0)], [0.2])                                 # the goal's place
        assert loop.ticks_until(lambda: (loop.last_value('scan_obstacles') or 0) >= 1, 5.0,
                                scan=far), (loop.diagnostics[-1:], log)
        loop.goal_pub.publish(conversions.pose_to_msg(*far[0][0], 0.0, peer.now(), 'world'))
        assert loop.ticks_until(lambda: len(loop.commands) >= 5, 5.0, scan=far)
        assert loop.ticks_until(lambda: loop.diagnostics[-1][1] == 'NAVIGATING'
                                and int(loop.diagnostics[-1][2]['scan_obstacles']) >= 1, 5.0,
                                scan=far), loop.diagnostics[-1:]
    finally:
        peer.close()
        code, output = stop_node(process)
    assert code == 0, output
    assert 'goal accepted' in output and 'goal rejected' not in output, output
    assert all(c.twist.linear.x >= 0.0 for c in loop.commands)
    assert sum("scan frame 'laser'" in line for line in log) == 1, log


@pytest.mark.ros
def test_a_recorded_run_with_scans_replays_exactly(tmp_path):
    """
    Record planner inputs and commands with scans, then replay the bag offline.

    The robot stands still, so a scan's circles do not depend on which poses bracket its
    beams.  The goal and the first scan, which turns the commands, must reach the planner and
    the recorder between the same two poses (the replay moves no goal across a pose, and a scan
    only within 25 ms of one), so each goes out once both have the pose before it (the planner:
    a command answering it, or its diagnostics' pose age; the recorder: the pose in the bag on
    disk, flushed every 0.1 s), and the next pose once both have it (the planner: NAVIGATING, or
    a scan age in its diagnostics).  A 0.15 s SIGSTOP of either process at the goal and the scan
    made the former 50 ms sleeps fail (a pose unanswered, or 91 of 93 commands matched); waiting
    for the planner's 1 Hz diagnostics holds the poses up to 1 s, so ``pose_timeout`` and
    ``scan_timeout`` are 3 s: no watchdog zero in the run, and the first scan still steers.
    """
    bag = tmp_path / 'scan_run'
    mcap = bag / 'scan_run_0.mcap'
    topics = '[pose, goal_pose, scan, cmd_vel, diagnostics, ripf_planner/parameters]'
    planner = start_node('planner_node', '-p', 'enable_stamped_cmd_vel:=true',
                         '-p', 'use_scan:=true', '-p', 'pose_timeout:=3.0',
                         '-p', 'scan_timeout:=3.0')
    recorder = start_node('recorder_node', '-p', f'output:={bag}', '-p', f'topics:={topics}',
                          '-p', 'flush_period:=0.1')
    peer = Peer('scan_record_peer')

    def on_disk(topic, msg):
        """Whether the recorder's bag on disk holds ``msg`` on ``topic`` (its header)."""
        return any(name == topic and deserialize_message(data, type(msg)).header == msg.header
                   for name, _, data in messages_on_disk(mcap))

    def planner_has_pose(sent):
        """Whether a command or diagnostics show the planner received a pose sent at ``sent``."""
        return (any(stamp_of(c) >= sent for c in loop.commands)
                or any(t - float(v['pose_age_s']) >= sent for t, _, v in loop.diagnostics))

    def both_have_last_pose():
        sent = conversions.time_to_seconds(loop.last_pose.header.stamp)
        return planner_has_pose(sent) and on_disk('/pose', loop.last_pose)

    try:
        loop = Loop(peer)
        loop.connected(planner)
        assert peer.wait_matched(subscribers={'/pose': 2, '/scan': 2, '/goal_pose': 2,
                                              '/cmd_vel': 2, '/ripf_planner/parameters': 1,
                                              '/diagnostics': 1}, timeout=30.0), \
            stop_node(recorder)[1]
        for _ in range(15):              # poses right up to the goal
            loop.tick()
        assert peer.spin_until(both_have_last_pose, 10.0)
        goal = conversions.pose_to_msg(*GOAL, 0.0, peer.now(), 'world')
        loop.goal_pub.publish(goal)
        assert peer.spin_until(lambda: any(state == 'NAVIGATING' for _, state, _ in
                                           loop.diagnostics)
                               and on_disk('/goal_pose', goal), 10.0), loop.diagnostics[-1:]
        assert loop.ticks_until(lambda: len(loop.commands) >= 20, 10.0)
        assert peer.spin_until(both_have_last_pose, 10.0)
        loop.publish_scan([OBSTACLE[0]], [OBSTACLE[1]])
        assert peer.spin_until(lambda: any(math.isfinite(float(v['scan_age_s']))
                                           for _, _, v in loop.diagnostics)
                               and on_disk('/scan', loop.last_scan), 10.0), loop.diagnostics[-1:]
        sent = len(loop.scans_sent)
        assert loop.ticks_until(lambda: len(loop.scans_sent) >= sent + 8, 10.0,
                                scan=([OBSTACLE[0]], [OBSTACLE[1]]))
        assert peer.spin_until(both_have_last_pose, 10.0)   # every command in loop.commands
    finally:
        peer.close()
        planner_code, planner_output = stop_node(planner)
        recorder_code, recorder_output = stop_node(recorder)
    assert planner_code == 0 and recorder_code == 0, planner_output + recorder_output
    steered = [c for c in loop.commands if c.twist.angular.z < -0.1]
    assert len(steered) >= 20, planner_output
    result = run_cli('replay', bag, '--check', '--json')
    report = json.loads(result.stdout)
    assert result.returncode == 0 and report['ok'] is True, (report, result.stderr)
    assert report['inputs']['scan'] >= 9 and report['commands_matched'] >= 60, report
    # best effort: a planner loaded by the parallel suite may lose a pose the recorder has (CI:
    # 1, every command matched); the replay counts it and feeds the planner's inputs only
    assert report['poses_unanswered'] <= 2, report
    blind = run_cli('replay', bag, '--check', '--json', '--set', 'use_scan=false')
    assert blind.returncode == 1, (blind.returncode, blind.stdout, blind.stderr)
    assert json.loads(blind.stdout)['ok'] is False

"""
The simulated robot's moving obstacles and walls over DDS (issue 11, item 5).

A real ``sim_robot_node`` runs a scenario written here; the test drives it with ``cmd_vel``
and checks what it publishes on ``obstacles`` and ``scan`` against the scenario's closed form.
"""

import math

from geometry_msgs.msg import Twist
import numpy as np
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import COMMAND_QOS, LATCHED_QOS, SCAN_QOS
from ros_helpers import Peer, start_node, stop_node
from sensor_msgs.msg import LaserScan
from visualization_msgs.msg import MarkerArray

TIMEOUT = 30.0   # [s] for each wait on a loaded machine

SCENARIO = """
name: walker_and_wall
frame_id: world
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 3.0, y: 0.0}
obstacles:
  - {x: 1.0, y: 1.5, radius: 0.25, velocity: [0.5, 0.0]}
  - {x: -1.0, y: 0.0, radius: 0.2}
walls: [[2.0, -1.0, 2.0, 1.0]]
"""


def run_sim(tmp_path, moving_command):
    """Run the sim; return (obstacle messages, scans, sim time of the first command sent)."""
    path = tmp_path / 'walker.yaml'
    path.write_text(SCENARIO)
    peer = Peer('world_listener')
    arrays, scans = [], []
    peer.node.create_subscription(MarkerArray, 'obstacles', arrays.append, LATCHED_QOS)
    peer.node.create_subscription(LaserScan, 'scan', scans.append, SCAN_QOS)
    command = peer.node.create_publisher(Twist, 'cmd_vel', COMMAND_QOS)
    process = start_node('sim_robot_node', '-p', f'scenario:={path}')
    try:
        assert peer.spin_until(lambda: arrays and len(scans) >= 3, TIMEOUT), (
            len(arrays), len(scans))
        still = len(arrays)
        peer.spin_for(0.5)
        before = list(arrays)
        assert len(arrays) >= still + 2     # 10 Hz although nothing has moved yet
        twist = Twist()
        twist.angular.z = moving_command      # turn in place: the robot stays where it is
        sent_at = peer.now()
        command.publish(twist)
        assert peer.spin_until(lambda: len(arrays) >= len(before) + 20, TIMEOUT)
    finally:
        code, output = stop_node(process)
        peer.close()
    assert code == 0, output
    return before, arrays[len(before):], scans, sent_at


def walker(array):
    """Return (stamp, x, y, radius) of the marker obstacles/0 in an obstacles message."""
    for marker in array.markers:
        if marker.ns == 'obstacles' and marker.id == 0:
            return (conversions.time_to_seconds(marker.header.stamp), marker.pose.position.x,
                    marker.pose.position.y, marker.scale.x / 2.0)
    raise AssertionError('no obstacles/0 marker')


def test_moving_obstacles_walk_from_the_first_moving_command_at_10_hz(tmp_path):
    before, after, _, sent_at = run_sim(tmp_path, moving_command=0.5)
    # before the first moving command the walker stands at its start
    assert {walker(a)[1:] for a in before} == {(1.0, 1.5, 0.25)}
    rows = np.array([walker(a) for a in after])
    stamps, xs = rows[:, 0], rows[:, 1]
    assert np.all(np.diff(stamps) > 0.0)
    assert abs(np.median(np.diff(stamps)) - 0.1) < 0.02          # 10 Hz on the sim's clock
    moved = xs > 1.0
    slope = np.polyfit(stamps[moved], xs[moved], 1)[0]
    assert abs(slope - 0.5) < 0.01                               # velocity [0.5, 0] m/s
    assert np.all(rows[:, 2] == 1.5)
    # the clock started at the command (within the DDS delivery and a tick)
    start = stamps[moved][0] - (xs[moved][0] - 1.0) / 0.5
    assert sent_at - 0.05 < start < sent_at + 1.0
    # the static obstacle keeps its id and place; the wall is a chain in its own namespace
    last = after[-1]
    static = [m for m in last.markers if m.ns == 'obstacles' and m.id == 1]
    assert [(m.pose.position.x, m.pose.position.y) for m in static] == [(-1.0, 0.0)]
    wall = [m for m in last.markers if m.ns == 'wall_0']
    assert len(wall) >= 7 and all(m.scale.x / 2.0 <= 0.15 + 1e-9 for m in wall)
    ys = np.sort([m.pose.position.y for m in wall])
    radius = wall[0].scale.x / 2.0
    assert ys[0] - radius <= -1.0 + 1e-9 and ys[-1] + radius >= 1.0 - 1e-9
    assert np.all(np.diff(ys) <= 2.0 * radius + 1e-9)            # no gap along the wall
    assert all(m.pose.position.x == 2.0 for m in wall)


def test_the_lidar_sees_the_wall_and_the_static_obstacle(tmp_path):
    _, _, scans, _ = run_sim(tmp_path, moving_command=0.0)     # nothing moves: robot at 0, 0
    msg = scans[-1]
    ranges = np.array(msg.ranges, float)
    angles = msg.angle_min + np.arange(len(ranges)) * msg.angle_increment
    lidar_x = -0.032
    ahead = np.abs(np.angle(np.exp(1j * angles))) < math.radians(2)
    assert np.allclose(ranges[ahead], (2.0 - lidar_x) / np.cos(angles[ahead]), atol=0.05)
    behind = np.abs(np.angle(np.exp(1j * (angles - math.pi)))) < math.radians(1)
    assert np.allclose(ranges[behind], 1.0 + lidar_x - 0.2, atol=0.05)

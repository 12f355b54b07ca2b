"""
The simulated robot's LiDAR on ``scan`` (issue 11, item 5).

A real ``sim_robot_node`` process publishes LaserScan messages; the test reads them over DDS
and checks them against the geometry of the scenario, computed here ray by ray in plain Python
(an oracle independent of :func:`ripf_nav.core.simulation.lidar.cast_rays`).
"""

import bisect
import math

from geometry_msgs.msg import PoseStamped
import numpy as np
from ripf_nav.core.perception.scan_circles import Scan, scan_to_circles, ScanParams
from ripf_nav.core.simulation.lidar import LidarParams
from ripf_nav.io.scenarios import load_scenario
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import POSE_QOS, SCAN_QOS
from ros_helpers import OBSERVER_POSE_QOS, Peer, start_node, stop_node
from sensor_msgs.msg import LaserScan

SCANS = 6           # scans collected per run
TIMEOUT = 30.0      # [s] to collect them on a loaded machine
NOISE_BOUND = 0.05  # [m] 5 sigma of the LDS-01 range noise
GRAZE = 0.01        # [rad] beams whose range changes by NOISE_BOUND within this are not judged


def ray_distance(x, y, angle, circles):
    """Distance from (x, y) along ``angle`` to the nearest circle, or inf (plain Python)."""
    best = math.inf
    dx, dy = math.cos(angle), math.sin(angle)
    for cx, cy, radius in circles:
        fx, fy = x - cx, y - cy
        b = fx * dx + fy * dy
        c = fx * fx + fy * fy - radius * radius
        disc = b * b - c
        if disc >= 0.0:
            t = -b - math.sqrt(disc)
            if t >= 0.0:
                best = min(best, t)
    return best


def stamp_of(msg):
    """Return a message's header stamp [s]."""
    return conversions.time_to_seconds(msg.header.stamp)


def collect(*ros_args, scans=SCANS, until=None):
    """
    Start a sim with ``ros_args``; return its first ``scans`` scans and poses received.

    ``until(scans, poses)``, when given, must also hold before the sim is stopped.
    """
    peer = Peer('scan_listener')
    received, poses = [], []
    peer.node.create_subscription(LaserScan, 'scan', received.append, SCAN_QOS)
    peer.node.create_subscription(PoseStamped, 'pose', poses.append, OBSERVER_POSE_QOS)
    process = start_node('sim_robot_node', *ros_args)
    try:
        enough = (lambda: len(received) >= scans and (until is None or until(received, poses)))
        assert peer.spin_until(enough, TIMEOUT), (
            f'{len(received)} scans and {len(poses)} poses in {TIMEOUT} s')
        publishers = peer.node.count_publishers('/scan')
    finally:
        code, output = stop_node(process)
        peer.close()
    assert code == 0, output
    return (received[:scans] if until is None else received), poses, publishers


def test_lds01_scan_matches_the_scene_geometry_at_5_hz():
    scans, poses, _ = collect('-p', 'publish_clock:=true', '-p', 'seed:=3')
    scenario = load_scenario('fixed_local_minima')
    circles = [(cx, cy, r) for (cx, cy), r in zip(scenario.centres, scenario.radii)]
    lidar = LidarParams()
    stamps = [conversions.time_to_seconds(s.header.stamp) for s in scans]
    assert np.allclose(np.diff(stamps), 0.2, atol=1e-6)            # back to back turns, 5 Hz
    # the robot holds still up to the disturbance (about 1 cm and 0.01 rad): each beam is
    # judged from the pose nearest its time
    track = [conversions.pose_from_msg(p)[0] for p in poses]
    pose_times = [b.stamp for b in track]
    checked = 0
    for msg in scans:
        assert msg.header.frame_id == 'base_scan' and len(msg.ranges) == 360
        assert msg.angle_increment == np.float32(2 * math.pi / 360)
        assert msg.range_min == np.float32(0.12) and msg.range_max == np.float32(3.5)
        assert abs(msg.time_increment * 360 - 0.2) < 1e-6 and abs(msg.scan_time - 0.2) < 1e-6
        ranges = np.array(msg.ranges, float)
        assert not np.isnan(ranges).any()
        stamp = conversions.time_to_seconds(msg.header.stamp)
        for i, reading in enumerate(ranges):
            at = bisect.bisect_left(pose_times, stamp + i * msg.time_increment)
            body = min(track[max(at - 1, 0):at + 1],
                       key=lambda b: abs(b.stamp - stamp - i * msg.time_increment))
            ox = body.x + math.cos(body.yaw) * lidar.scan_offset[0]
            oy = body.y + math.sin(body.yaw) * lidar.scan_offset[0]
            angle = body.yaw + msg.angle_min + i * msg.angle_increment
            expected = ray_distance(ox, oy, angle, circles)
            nearby = [ray_distance(ox, oy, angle + d, circles) for d in (-GRAZE, GRAZE)]
            if any(not abs(e - expected) < NOISE_BOUND for e in nearby):
                continue                 # a grazing beam: a hair of yaw decides the hit
            if expected > msg.range_max + NOISE_BOUND:
                assert reading == math.inf, (i, reading, expected)
            elif expected < msg.range_max - NOISE_BOUND:
                assert abs(reading - expected) < NOISE_BOUND, (i, reading, expected)
                checked += 1
    assert checked >= 6 * 20        # O1, O2 and O3 are in reach: dozens of hits per scan


def test_the_simulated_scan_gives_the_planner_the_scene_obstacles():
    """
    Scan -> circles on the sim's own scans finds the three obstacles in LiDAR reach.

    The scan judged is the first whose sweep the received poses cover: the pose subscription
    can match the sim a little later than the scan subscription (CI saw a first pose 0.010 s
    after the second scan's stamp).
    """
    def covered(scans, poses):
        return [s for s in scans if poses and stamp_of(poses[0]) <= stamp_of(s)
                and stamp_of(s) + s.scan_time <= stamp_of(poses[-1])]

    scans, poses, _ = collect('-p', 'publish_clock:=true', scans=2,
                              until=lambda scans, poses: bool(covered(scans, poses)))
    pose_times = np.array([stamp_of(p) for p in poses])
    bodies = [conversions.pose_from_msg(p)[0] for p in poses]
    axle = np.array([(b.x, b.y, b.yaw) for b in bodies])
    msg = covered(scans, poses)[0]
    scan = Scan(angle_min=msg.angle_min, angle_increment=msg.angle_increment,
                time_increment=msg.time_increment, scan_time=msg.scan_time,
                range_min=msg.range_min, range_max=msg.range_max,
                ranges=np.array(msg.ranges, float), intensities=np.array(msg.intensities),
                stamp=conversions.time_to_seconds(msg.header.stamp))
    found = scan_to_circles(scan, pose_times, axle, ScanParams(), None)
    assert found.accepted, found.reason
    scenario = load_scenario('fixed_local_minima')
    for centre, radius in zip(scenario.centres[:3], scenario.radii[:3]):     # O1, O2, O3
        gap = np.hypot(*(found.centres - centre).T) + found.radii - radius
        assert gap.min() < 0.1, (centre, found.centres)


def test_lds02_mode_varies_the_beam_count_and_reports_nan_bins():
    scans, _, _ = collect('-p', 'lidar_model:=lds-02', '-p', 'publish_clock:=true')
    counts = {len(s.ranges) for s in scans}
    assert all(355 <= c <= 365 for c in counts) and len(counts) > 1
    assert all(s.range_max == 100.0 for s in scans)
    assert any(np.isnan(np.array(s.ranges, float)).any() for s in scans)


def test_publish_scan_false_publishes_no_scan():
    peer = Peer('no_scan_listener')
    poses = []
    peer.node.create_subscription(PoseStamped, 'pose', poses.append, POSE_QOS)
    process = start_node('sim_robot_node', '-p', 'publish_scan:=false')
    try:
        assert peer.spin_until(lambda: len(poses) >= 50, TIMEOUT)
        assert peer.node.count_publishers('/scan') == 0
        assert peer.node.count_publishers('/pose') == 1
    finally:
        code, output = stop_node(process)
        peer.close()
    assert code == 0, output


def test_in_a_multi_robot_process_each_lidar_sees_the_other_robots():
    """Two sims 1 m apart on fixed_local_minima: robot0's LiDAR sees robot1 straight ahead."""
    import os
    import subprocess
    import sys
    peer = Peer('multi_scan_listener')
    scans = []
    peer.node.create_subscription(LaserScan, '/robot0/scan', scans.append, SCAN_QOS)
    process = subprocess.Popen([sys.executable, '-m', 'ripf_nav.tools.multi_robot', 'sims',
                                '--count', '2', '--spacing', '1.0'], env=dict(os.environ),
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert peer.spin_until(lambda: len(scans) >= 2, TIMEOUT), len(scans)
    finally:
        code, output = stop_node(process)
        peer.close()
    assert code == 0, output
    ranges = np.array(scans[-1].ranges, float)
    # robot1's axle is 1 m ahead (+x); robot0's LiDAR sits 0.032 m behind its axle
    expected = 1.0 + 0.032 - 0.105
    assert abs(ranges[0] - expected) < NOISE_BOUND, ranges[:3]
    # without the other robot the beam ahead would see O3 (2.8 m further)
    assert ranges[0] < 1.5

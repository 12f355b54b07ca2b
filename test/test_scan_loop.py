"""
The loop over DDS with the planner seeing only the LiDAR (issue 11, Measure).

``ripf-nav demo --obstacles scan`` runs sim, planner (``use_scan``, its ``obstacles`` topic
unconnected) and recorder as processes; the robot must reach the goal on
``fixed_local_minima`` and on ``crossing`` (a person walks across its path) without touching
anything.  Collisions are judged from the bag, read with mcap-ros2-support: each recorded pose
against every obstacle where the sim's ``obstacles`` message (10 Hz, its header stamp) put it
then, interpolated in time, with the Burger's footprint radius.
"""

import json
from pathlib import Path

from helpers import run_cli
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest

ROBOT_RADIUS = 0.105    # [m] the planner's default robot_radius (the Burger's footprint)


def recorded(bag):
    """Return the poses ``(T, 3)`` (t, x, y) and obstacle lists [(t, {key: (x, y, r)})]."""
    (mcap_file,) = list(Path(bag).glob('*.mcap'))
    poses, lists = [], []
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(topics=['/pose', '/obstacles']):
            stamp = msg.header.stamp if channel.topic == '/pose' else None
            if channel.topic == '/pose':
                poses.append((stamp.sec + stamp.nanosec * 1e-9, msg.pose.position.x,
                              msg.pose.position.y))
            elif msg.markers:
                stamp = msg.markers[0].header.stamp
                lists.append((stamp.sec + stamp.nanosec * 1e-9,
                              {f'{m.ns}/{m.id}': (m.pose.position.x, m.pose.position.y,
                                                  m.scale.x / 2.0) for m in msg.markers}))
    return np.array(poses), lists


def min_clearance(poses, lists):
    """Smallest gap between the robot's footprint and any obstacle over the run [m]."""
    times = np.array([t for t, _ in lists])
    keys = sorted(set().union(*(obstacles for _, obstacles in lists)))
    worst = np.inf
    for key in keys:
        track = np.array([obstacles.get(key, (np.nan,) * 3) for _, obstacles in lists])
        known = ~np.isnan(track[:, 0])
        x = np.interp(poses[:, 0], times[known], track[known, 0])
        y = np.interp(poses[:, 0], times[known], track[known, 1])
        gap = np.hypot(poses[:, 1] - x, poses[:, 2] - y) - track[known, 2][0] - ROBOT_RADIUS
        worst = min(worst, float(gap.min()))
    return worst


@pytest.mark.parametrize('scenario', ['fixed_local_minima', 'crossing'])
def test_scan_only_planner_reaches_the_goal_without_collision(tmp_path, scenario):
    result = run_cli('demo', '--scenario', scenario, '--obstacles', 'scan', '--out',
                     tmp_path / 'demo', '--speed', '3', '--json', timeout=400)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads(result.stdout)
    assert report['outcome'] == 'success', report
    log = (tmp_path / 'demo' / 'planner_node.log').read_text()
    assert 'use_scan' in (tmp_path / 'demo' / 'planner_params.yaml').read_text()
    assert 'Traceback' not in log
    poses, lists = recorded(report['bag'])
    assert len(poses) > 1000 and lists
    if scenario == 'crossing':
        person = np.array([obstacles['obstacles/0'][:2] for _, obstacles in lists])
        assert np.ptp(person[:, 1]) > 2.0          # the person did walk across the room
    clearance = min_clearance(poses, lists)
    assert clearance > 0.0, clearance

"""
Test ``ripf-nav demo`` end to end: three node processes over loopback DDS, recorded to MCAP.

The bag is read back by rosbags and, independently, by mcap + mcap-ros2-support.
"""

import json

from helpers import by_topic, read_with_mcap, read_with_rosbags, run_cli
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
import yaml

pytestmark = pytest.mark.ros
LOOP_TOPICS = {'/pose', '/goal_pose', '/obstacles', '/scan', '/cmd_vel', '/odom',
               '/diagnostics', '/ripf_planner/markers', '/ripf_planner/path',
               '/ripf_planner/parameters', '/clock'}
MOCAP_RATE = 100.0
SPEED = 2.0    # demo's default


@pytest.fixture(scope='module')
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp('demo')
    result = run_cli('demo', '--scenario', 'fixed_local_minima', '--out', out, '--speed',
                     str(SPEED), '--json', timeout=400)
    assert result.returncode == 0, result.stderr + ''.join(
        p.read_text()[-2000:] for p in out.glob('*.log'))
    return json.loads(result.stdout), out


def test_demo_reaches_the_goal_and_reports(demo):
    report, out = demo
    assert {'outcome', 'sim_time_s', 'wall_time_s', 'path_length_m', 'bag'} <= set(report)
    assert report['outcome'] == 'success'
    # the sim's true-world contact check: no contact, the robot's body stayed clear
    assert report['collision_moving'] is False and report['collision_stationary'] is False
    assert 0.0 < report['min_clearance_m'] < 1.0
    assert report['exit_codes'] == {'planner_node': 0, 'sim_robot_node': 0, 'recorder_node': 0}
    assert 5.5 <= report['path_length_m'] <= 6.5
    assert 20.0 <= report['sim_time_s'] <= 60.0
    png = out / 'trajectory.png'
    assert png.read_bytes()[:4] == b'\x89PNG' and png.stat().st_size > 10_000


def test_demo_bag_read_by_rosbags(demo):
    report, _ = demo
    connections, read = read_with_rosbags(report['bag'], get_typestore(Stores.ROS2_JAZZY))
    assert LOOP_TOPICS <= set(connections), LOOP_TOPICS - set(connections)
    messages = by_topic(read)
    poses, commands = messages['/pose'], messages['/cmd_vel']
    duration = (poses[-1][0] - poses[0][0]) * 1e-9
    assert len(poses) >= 0.9 * MOCAP_RATE * duration
    goal_time = messages['/goal_pose'][0][0]
    reached = [t for t, m in messages['/diagnostics'] for s in m.status
               if s.name == 'ripf_planner: navigation' and s.message == 'GOAL_REACHED']
    assert reached
    navigating = [t for t, _ in poses if goal_time < t < reached[0]]
    moving = [t for t, m in commands if goal_time < t < reached[0]]
    print(f'demo at {SPEED:g}x: {len(moving)} motion commands for {len(navigating)} poses')
    assert len(moving) >= 0.9 * len(navigating), (len(moving), len(navigating))
    assert all(0.0 <= m.linear.x <= 0.22 and abs(m.angular.z) <= 2.84 for _, m in commands)
    assert commands[-1][1].linear.x == 0.0          # stopped at the end
    last = poses[-1][1].pose.position
    assert (last.x - 5.0) ** 2 + (last.y - 2.0) ** 2 < 0.1 ** 2
    params = yaml.safe_load(messages['/ripf_planner/parameters'][0][1].data)
    assert params['ripf_planner']['ros__parameters']['method'] == 'ri-apf'


def test_demo_bag_read_by_mcap_independently(demo):
    report, _ = demo
    (mcap_file,) = list(__import__('pathlib').Path(report['bag']).glob('*.mcap'))
    summary, read = read_with_mcap(mcap_file, decode=True)
    assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
    assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
    counts = {}
    for topic, _, _ in read:
        counts[topic] = counts.get(topic, 0) + 1
    first_pose = min((m.log_time, k, decoded) for k, (topic, m, decoded) in enumerate(read)
                     if topic == '/pose')[2]
    assert LOOP_TOPICS <= set(counts)
    assert first_pose.header.frame_id == 'world'
    assert abs(first_pose.pose.position.x) < 0.05 and abs(first_pose.pose.position.y - 2.0) < 0.05
    with Reader(report['bag']) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == counts

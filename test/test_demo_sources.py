"""
``ripf-nav demo --set pose_source=odometry`` over loopback DDS: the loop runs in frame ``odom``.

One short demo on a small scenario whose start pose is neither at the origin nor facing +x, so
that the odom frame (origin: the start pose) differs from the scenario's by a rotation and a
shift.  The oracles are closed forms written out here, not the code's transform: a world point
``p`` is ``R(-yaw0) (p - s0)`` in odom; the sim's wheel odometry with ``odom_drift`` 0 is the
true pose seen from the start, so ``s0 + R(yaw0) odom`` is the recorded ``/pose`` of the same
tick.
"""

import json
import math

from helpers import by_topic, read_with_rosbags, run_cli
import pytest
from rosbags.typesys import get_typestore, Stores
import yaml

pytestmark = pytest.mark.ros

START = (0.6, 1.0, 0.7)            # x, y [m], yaw [rad]
GOAL = (1.6, 2.0)
OBSTACLE = (1.6, 1.0, 0.15)        # x, y, radius [m]: beside the way, not on it
WALL = (0.0, 3.0, 2.5, 3.0)        # above the goal
GOAL_TOLERANCE = 0.05              # the planner's default


def odom_point(x, y):
    """Return the world point (x, y) in the odom frame: R(-yaw0) ((x, y) - s0), written out."""
    dx, dy = x - START[0], y - START[1]
    c, s = math.cos(START[2]), math.sin(START[2])
    return c * dx + s * dy, -s * dx + c * dy


def distance_to_segment(point, a, b):
    (px, py), (ax, ay), (bx, by) = point, a, b
    length2 = (bx - ax) ** 2 + (by - ay) ** 2
    t = min(max(((px - ax) * (bx - ax) + (py - ay) * (by - ay)) / length2, 0.0), 1.0)
    return math.hypot(px - ax - t * (bx - ax), py - ay - t * (by - ay))


@pytest.fixture(scope='module')
def odometry_demo(tmp_path_factory):
    folder = tmp_path_factory.mktemp('demo_odometry')
    scenario = folder / 'tilted.yaml'
    scenario.write_text(yaml.safe_dump({
        'name': 'tilted', 'description': 'a start pose off the origin, turned by 0.7 rad',
        'frame_id': 'world', 'start': dict(zip(('x', 'y', 'yaw'), START)),
        'goal': dict(zip(('x', 'y'), GOAL)),
        'obstacles': [dict(zip(('x', 'y', 'radius'), OBSTACLE))],
        'walls': [list(WALL)], 'bounds': [0.0, 3.0, 0.0, 3.5]}))
    out = folder / 'run'
    result = run_cli('demo', '--scenario', scenario, '--set', 'pose_source=odometry',
                     '--speed', '4', '--timeout', '60', '--out', out, '--json', timeout=300)
    assert result.returncode == 0, result.stderr + ''.join(
        p.read_text()[-2000:] for p in out.glob('*.log'))
    report = json.loads(result.stdout)
    _, messages = read_with_rosbags(report['bag'], get_typestore(Stores.ROS2_JAZZY))
    return report, by_topic(messages)


def test_odometry_demo_reaches_the_true_goal_with_the_goal_sent_in_odom(odometry_demo):
    report, messages = odometry_demo
    assert (report['outcome'], report['pose_source'], report['frame_id']) == (
        'success', 'odometry', 'odom')
    params = yaml.safe_load(messages['/ripf_planner/parameters'][0][1].data)
    planner = params['ripf_planner']['ros__parameters']
    assert (planner['pose_source'], planner['frame_id']) == ('odometry', 'odom')
    # the goal went out in odom, where the scenario's goal is seen from the start pose
    goals = [m for _, m in messages['/goal_pose']]
    assert goals and {g.header.frame_id for g in goals} == {'odom'}
    gx, gy = odom_point(*GOAL)
    for goal in goals:
        assert goal.pose.position.x == pytest.approx(gx, abs=1e-9)
        assert goal.pose.position.y == pytest.approx(gy, abs=1e-9)
    # the planner saw odometry reach it, and the truth (motion capture, world) is there too
    last_odom = messages['/odom'][-1][1].pose.pose.position
    assert math.hypot(last_odom.x - gx, last_odom.y - gy) <= GOAL_TOLERANCE + 0.01
    last = messages['/pose'][-1][1].pose.position
    assert math.hypot(last.x - GOAL[0], last.y - GOAL[1]) <= GOAL_TOLERANCE + 0.01
    assert report['goal_error_m'] == pytest.approx(math.hypot(last.x - GOAL[0],
                                                              last.y - GOAL[1]), abs=1e-4)
    assert report['path_length_m'] >= math.dist(START[:2], GOAL) - GOAL_TOLERANCE


def test_odometry_with_no_drift_is_the_true_pose_seen_from_the_start(odometry_demo):
    _, messages = odometry_demo
    truth = {(m.header.stamp.sec, m.header.stamp.nanosec): m.pose.position
             for _, m in messages['/pose']}
    c, s = math.cos(START[2]), math.sin(START[2])
    paired = 0
    for _, odom in messages['/odom']:
        assert (odom.header.frame_id, odom.child_frame_id) == ('odom', 'base_footprint')
        true = truth.get((odom.header.stamp.sec, odom.header.stamp.nanosec))
        if true is None:
            continue
        p = odom.pose.pose.position
        assert START[0] + c * p.x - s * p.y == pytest.approx(true.x, abs=1e-6)
        assert START[1] + s * p.x + c * p.y == pytest.approx(true.y, abs=1e-6)
        paired += 1
    assert paired >= 0.9 * len(messages['/odom'])


def test_known_obstacles_are_placed_in_odom_by_the_start_pose(odometry_demo):
    _, messages = odometry_demo
    arrays = [m for _, m in messages['/obstacles']]
    assert arrays
    markers = [marker for array in arrays for marker in array.markers]
    assert {marker.header.frame_id for marker in markers} == {'odom'}
    obstacles = [m for m in markers if m.ns == 'obstacles']
    walls = [m for m in markers if m.ns.startswith('wall_')]
    assert obstacles and walls
    ox, oy = odom_point(*OBSTACLE[:2])
    for marker in obstacles:
        assert marker.pose.position.x == pytest.approx(ox, abs=1e-9)
        assert marker.pose.position.y == pytest.approx(oy, abs=1e-9)
        assert marker.scale.x == pytest.approx(2.0 * OBSTACLE[2])
    # each wall circle lies on the wall seen from the start, and they span it end to end
    a, b = odom_point(*WALL[:2]), odom_point(*WALL[2:])
    centres = [(m.pose.position.x, m.pose.position.y) for m in walls]
    assert max(distance_to_segment(p, a, b) for p in centres) < 1e-9
    assert min(math.dist(p, a) for p in centres) < 0.15
    assert min(math.dist(p, b) for p in centres) < 0.15


def test_sim_demo_launch_gives_planner_and_sim_the_pose_source_and_its_frame():
    """
    Check sim_demo.launch.py's ``pose_source`` and ``frame_id`` reach the nodes that need them.

    Read with test_launch_files' syntax-tree reader; the choices are the planner schema's
    sources and the frames their messages are stamped in (the planner node's own table).
    """
    import ast

    from ripf_nav.core.params import POSE_SOURCES
    from ripf_nav.ros.planner_node import SOURCE_FRAMES
    from test_launch_files import LAUNCH, LaunchFile

    parsed = LaunchFile(LAUNCH / 'sim_demo.launch.py')
    assert parsed.arguments['pose_source']['default'] == 'pose'
    assert parsed.arguments['pose_source']['choices'] == list(POSE_SOURCES)
    assert parsed.arguments['frame_id']['default'] == 'world'
    assert set(parsed.arguments['frame_id']['choices']) == {'world', *SOURCE_FRAMES.values()}
    nodes = {n['executable']: n['parameters'] for n in parsed.nodes}

    def argument(value):
        (config,) = value.args       # ParameterValue(LaunchConfiguration(NAME)), or its alias
        config = parsed.aliases.get(getattr(config, 'id', None), config)
        return ast.literal_eval(config.args[0])
    assert argument(nodes['planner_node']['pose_source']) == 'pose_source'
    assert argument(nodes['planner_node']['frame_id']) == 'frame_id'
    # the sim publishes obstacles, goal and amcl_pose in the planner's frame, amcl_pose always
    assert argument(nodes['sim_robot_node']['scenario_frame']) == 'frame_id'
    assert ast.literal_eval(nodes['sim_robot_node']['publish_amcl_pose']) is True


def test_sim_set_sends_a_whole_number_to_a_float_parameter_as_a_float():
    """``--sim-set odom_drift=0`` reaches the sim as 0.0: ROS refuses an INTEGER for a double."""
    from ripf_nav.cli.demo import sim_settings
    values = sim_settings(['odom_drift=0', 'offset=[1, 2.5]', 'seed=3',
                           'publish_amcl_pose=true', 'scenario_frame=odom'])
    assert values == {'odom_drift': 0.0, 'offset': [1.0, 2.5], 'seed': 3,
                      'publish_amcl_pose': True, 'scenario_frame': 'odom'}
    assert type(values['odom_drift']) is float and type(values['offset'][0]) is float
    assert type(values['seed']) is int          # an integer parameter stays one

"""Bag replay regression: every reference bag in bags/ is reproduced by today's planner code;
a changed gain is caught and located.  Bags are read by rosbags and, independently, by mcap."""

import json
from pathlib import Path

import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

from helpers import REPO, run_cli

REFERENCE_BAGS = sorted(p.parent for p in (REPO / 'bags').glob('*/metadata.yaml'))


def test_reference_bags_present():
    names = {bag.name for bag in REFERENCE_BAGS}
    assert {'fixed_local_minima_ri_apf', 'gnron_ri_apf', 'dropout_fixed_ri_apf'} <= names
    for bag in REFERENCE_BAGS:
        size = sum(f.stat().st_size for f in bag.iterdir())
        assert size < 5 * 1024 * 1024, (bag.name, size)


@pytest.mark.parametrize('bag', REFERENCE_BAGS, ids=lambda p: p.name)
def test_reference_bag_replays_exactly(bag):
    result = run_cli('replay', bag, '--check', '--json')
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads(result.stdout)
    assert report['ok'] is True
    assert report['commands_matched'] == report['commands_recorded'] > 100
    assert report['max_abs_diff']['linear'] <= 1e-6 and report['max_abs_diff']['angular'] <= 1e-6


def test_changed_gain_fails_the_check_and_says_where(tmp_path):
    bag = REPO / 'bags' / 'fixed_local_minima_ri_apf'
    result = run_cli('replay', bag, '--check', '--json', '--set', 'k_rep=120.0')
    assert result.returncode == 1
    report = json.loads(result.stdout)
    assert report['ok'] is False
    assert report['commands_matched'] < report['commands_recorded']
    first = report['first_mismatches'][0]
    assert {'time_s', 'expected', 'got'} <= set(first)
    assert first['expected'] != first['got']
    assert 'MISMATCH' in result.stderr and 'expected' in result.stderr


def test_dropout_bag_holds_a_stale_episode():
    bag = REPO / 'bags' / 'dropout_fixed_ri_apf'
    result = run_cli('replay', bag, '--json')
    report = json.loads(result.stdout)
    assert report['ok'] is True
    from ripf_nav.io.bag.trajectory import read_topics
    diagnostics = read_topics(bag, ['/diagnostics'])['/diagnostics']
    states = [s.message for _, m in diagnostics for s in m.status
              if s.name == 'ripf_planner: navigation']
    assert 'STALE_POSE' in states
    stale = states.index('STALE_POSE')
    assert 'NAVIGATING' in states[stale:] and states[-1] == 'GOAL_REACHED'


@pytest.mark.parametrize('bag', REFERENCE_BAGS, ids=lambda p: p.name)
def test_reference_bags_read_by_rosbags_and_mcap_alike(bag):
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    (mcap_file,) = list(Path(bag).glob('*.mcap'))
    with open(mcap_file, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    mcap_counts = {summary.channels[cid].topic: n
                   for cid, n in summary.statistics.channel_message_counts.items()}
    assert counts == mcap_counts and counts['/pose'] > 1000


def test_replay_of_a_missing_bag_exits_2():
    result = run_cli('replay', '/no/such/bag', '--check')
    assert result.returncode == 2 and 'Traceback' not in result.stderr


class ForeignTraffic:
    """Another robot in the same ROS domain: poses, a goal, obstacles and a clock on the global
    names, 50 Hz, from a thread with its own rclpy context."""

    def __init__(self):
        import threading
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock
        from visualization_msgs.msg import Marker, MarkerArray
        from ripf_nav.ros.qos import CLOCK_QOS, GOAL_QOS, LATCHED_QOS, POSE_QOS
        self.context = rclpy.Context()
        rclpy.init(context=self.context, args=[])
        self.node = rclpy.create_node('foreign_robot', context=self.context)
        pose_pub = self.node.create_publisher(PoseStamped, '/pose', POSE_QOS)
        goal_pub = self.node.create_publisher(PoseStamped, '/goal_pose', GOAL_QOS)
        obstacle_pub = self.node.create_publisher(MarkerArray, '/obstacles', LATCHED_QOS)
        clock_pub = self.node.create_publisher(Clock, '/clock', CLOCK_QOS)
        self.ticks = 0

        def tick():
            self.ticks += 1
            stamp = self.node.get_clock().now().to_msg()     # wall time: far ahead of the bag
            pose = PoseStamped()
            pose.header.frame_id, pose.header.stamp = 'world', stamp
            pose.pose.position.x, pose.pose.orientation.w = -3.0, 1.0
            pose_pub.publish(pose)
            goal = PoseStamped()
            goal.header.frame_id, goal.header.stamp = 'world', stamp
            goal.pose.position.x, goal.pose.position.y = -4.0, 4.0
            goal_pub.publish(goal)
            marker = Marker()
            marker.header.frame_id, marker.type = 'world', Marker.CYLINDER
            marker.pose.position.x, marker.scale.x, marker.scale.y = 2.0, 1.0, 1.0
            obstacle_pub.publish(MarkerArray(markers=[marker]))
            clock = Clock()
            clock.clock.sec = 10**6 + self.ticks
            clock_pub.publish(clock)

        self.node.create_timer(0.02, tick)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.stopping = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self.stopping.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def stop(self):
        import rclpy
        self.stopping.set()
        self.thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.mark.ros
def test_bag_play_into_a_live_planner_reproduces_the_recorded_commands():
    """The bag's pose, goal and obstacles go through ``ripf-nav bag play`` (recorded timing,
    /clock) into a fresh ``planner_node`` over DDS, while another "robot" in the same domain
    publishes poses, goals, obstacles and a clock on the global names: the replay runs in a
    namespace of its own and must not hear them.  Tolerance: each reproduced command within
    1e-6 of the recorded one (the command is a function of the inputs and parameters only), and
    at least 90 % of the recorded motion commands reproduced, because best-effort poses may be
    lost between player and planner on a loaded machine and the watchdog's zeros depend on the
    live timing."""
    bag = REPO / 'bags' / 'gnron_ri_apf'
    foreign = ForeignTraffic()
    try:
        result = run_cli('replay', bag, '--live', '--rate', '1', '--check', '--json',
                         timeout=300)
    finally:
        foreign.stop()
    assert foreign.ticks > 100                  # the foreign robot was publishing throughout
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads(result.stdout)
    assert report['exit_codes'] == {'player': 0, 'planner_node': 0}
    assert report['namespace'].startswith('/ripf_replay_')
    assert report['coverage'] >= 0.9, report['first_unmatched']
    assert report['commands_matched'] == report['motion_matched']      # INTERFACES' fields
    assert max(report['max_abs_diff'].values()) <= 1e-6
    assert report['commands_live'] >= 0.9 * report['commands_recorded']


def test_live_alignment_skips_losses_but_not_into_a_distant_equal_value():
    from ripf_nav.tools.live_replay import align, first_unmatched, matched_differences
    recorded = [(0.01 * k, 0.22, 0.001 * k) for k in range(300)]
    recorded += [(3.0 + 0.01 * k, 0.22, 2.84) for k in range(50)]      # saturated, recurring
    live = [(t + 0.003, v, w) for t, v, w in recorded[:100]]             # exact answers
    live += [(1.0 + 0.01 * k, 0.22, 2.84) for k in range(20)]            # differs (saturated)
    live += [(t + 0.003, v, w) for t, v, w in recorded[150:]]            # 30 poses lost
    matches = align(recorded, live, 1e-6)
    matched = [m is not None for m in matches]
    assert matched[:100] == [True] * 100 and not any(matched[100:150])
    assert all(matched[150:])       # the saturated mismatch at t = 1 s did not jump to t = 3 s
    assert matched_differences(recorded, matches) == {'linear': 0.0, 'angular': 0.0}
    first = first_unmatched(recorded, matches, live)
    assert first['index'] == 100 and first['recorded'] == [0.22, 0.1]


def test_a_failing_replay_names_the_parameters_its_bag_lacks():
    """gnron_ri_apf was recorded before clearance_guard, goal_approach_limit and
    pose_restart_threshold existed: a replay that fails says today's defaults were used for
    them and how to replay the old behaviour."""
    result = run_cli('replay', REPO / 'bags' / 'gnron_ri_apf', '--check', '--json',
                     '--set', 'k_rep=120.0')
    assert result.returncode == 1
    assert json.loads(result.stdout)['parameters_defaulted'] == [
        'clearance_guard', 'goal_approach_limit', 'pose_restart_threshold']
    assert ("lack clearance_guard, goal_approach_limit, pose_restart_threshold: today's "
            'defaults') in result.stderr

"""
Bag replay regression.

Every reference bag in bags/ is reproduced by today's planner code; a changed gain is caught
and located.  Bags are read by rosbags and, independently, by mcap.
"""

import json
import math
from pathlib import Path

from helpers import REPO, run_cli
from mcap.reader import make_reader
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores

REFERENCE_BAGS = sorted(p.parent for p in (REPO / 'bags').glob('*/metadata.yaml'))
# [s] of gnron_ri_apf played live (~2 s before the goal, 12 s of driving); off the 10 ms grid
# of its log times, so that the player's float cut-off and the oracle's agree
LIVE_SECONDS = 14.005


def test_reference_bags_present():
    names = {bag.name for bag in REFERENCE_BAGS}
    assert {'fixed_local_minima_ri_apf', 'gnron_ri_apf', 'dropout_fixed_ri_apf',
            'guard_approach_ri_apf', 'crossing_scan_ri_apf', 'ward_scan_ri_apf'} <= names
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
    assert report['commands_matched'] < report['commands_recorded'] == recorded_commands(bag)
    assert max(report['max_abs_diff'].values()) > 1e-3       # over every pair, not the matched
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


@pytest.mark.parametrize('bag', REFERENCE_BAGS, ids=lambda p: p.name)
def test_reference_bags_have_no_message_logged_before_the_clock(bag):
    """
    Check that the played and compared topics' log times lie in the recorded run.

    A latched message that the recorder took before its first /clock carried log time 0, and
    ``bag play`` (so ``replay --live``) would then wait decades for the first pose. The goal
    must also come after the obstacles and the first poses: logged at one instant with them,
    a live replay's planner may take its first pose and goal before the obstacles (different
    topics, different QoS) and its first command then differs from the recorded one.
    """
    (mcap_file,) = list(Path(bag).glob('*.mcap'))
    first = {}
    with open(mcap_file, 'rb') as stream:
        times = []
        for _, channel, message in make_reader(stream).iter_messages(
                topics=['/pose', '/goal_pose', '/obstacles', '/cmd_vel']):
            times.append(message.log_time)
            first.setdefault(channel.topic, message.log_time)
    span = (max(times) - min(times)) * 1e-9
    assert 10.0 < span < 120.0, span
    lead = (first['/goal_pose'] - max(first.get('/obstacles', 0), first['/pose'])) * 1e-9
    assert lead > 0.5, f'goal logged {lead:.3f} s after the obstacles and the first pose'


def test_replay_of_a_missing_bag_exits_2():
    result = run_cli('replay', '/no/such/bag', '--check')
    assert result.returncode == 2 and 'Traceback' not in result.stderr


class ForeignTraffic:
    """
    Another robot in the same ROS domain.

    Poses, a goal, obstacles and a clock on the global names, 50 Hz, from a thread with its
    own rclpy context.
    """

    def __init__(self):
        import threading
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock
        from visualization_msgs.msg import MarkerArray
        from ripf_nav.ros.qos import CLOCK_QOS, GOAL_QOS, LATCHED_QOS, POSE_QOS
        from ros_helpers import cylinder_markers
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
            obstacle_pub.publish(cylinder_markers([(2.0, 0.0, 0.5)]))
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


def recorded_commands(bag, motion_only=False, within=None):
    """
    Count the bag's ``/cmd_vel`` messages (v > 0 only with ``motion_only``).

    With ``within`` [s], only those logged at most that long after the first pose, goal or
    obstacles message (where ``replay --duration`` counts from).  Decoded by mcap's reader and
    rosbags' deserialiser: an oracle independent of ripf_nav's bag code and CDR.
    """
    from rosbags.typesys import Stores, get_typestore
    typestore = get_typestore(Stores.ROS2_JAZZY)
    (mcap_file,) = list(Path(bag).glob('*.mcap'))
    first_input, commands = None, []
    with open(mcap_file, 'rb') as stream:
        for schema, channel, message in make_reader(stream).iter_messages(
                topics=['/cmd_vel', '/pose', '/goal_pose', '/obstacles']):
            if channel.topic != '/cmd_vel':
                first_input = min(message.log_time, first_input or message.log_time)
                continue
            twist = typestore.deserialize_cdr(message.data, schema.name)
            commands.append((message.log_time, (not motion_only) or twist.linear.x > 0.0))
    end = math.inf if within is None else first_input + within * 1e9
    return sum(counted for log_time, counted in commands if log_time <= end)


def live_json(result):
    assert result.returncode in (0, 1), result.stdout + result.stderr
    return json.loads(result.stdout)


@pytest.mark.ros
@pytest.mark.alone
def test_bag_play_into_a_live_planner_reproduces_the_recorded_commands():
    """
    Check that bag play into a live planner reproduces the recorded commands.

    The bag's pose, goal and obstacles go through ``ripf-nav bag play`` (recorded timing,
    /clock) into a fresh ``planner_node`` over DDS, while another "robot" in the same domain
    publishes poses, goals, obstacles and a clock on the global names: the replay runs in a
    namespace of its own and must not hear them.  Tolerance: each reproduced command within
    1e-6 of the recorded one (the command is a function of the inputs and parameters only), and
    at least 90 % of the recorded motion commands reproduced, because best-effort poses may be
    lost between player and planner on a loaded machine.  Commands are paired by order, so
    ``max_abs_diff`` covers every pair: a lost pose leaves a recorded command unpaired, it does
    not shift the pairs after it.  The first 14 s of the 32 s bag are played (1,175 motion
    commands): the transport is the same all along, and ``test_reference_bag_replays_exactly``
    checks the whole bag offline.
    """
    bag = REPO / 'bags' / 'gnron_ri_apf'
    foreign = ForeignTraffic()
    try:
        result = run_cli('replay', bag, '--live', '--rate', '1', '--check', '--json',
                         '--duration', str(LIVE_SECONDS), timeout=300)
    finally:
        foreign.stop()
    assert foreign.ticks > 100                  # the foreign robot was publishing throughout
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads(result.stdout)
    assert report['ok'] is True
    assert report['exit_codes'] == {'player': 0, 'planner_node': 0}
    assert report['namespace'].startswith('/ripf_replay_')
    # INTERFACES' counts are over the same set: the recorded motion commands
    assert report['duration_s'] == LIVE_SECONDS
    assert report['commands_recorded'] == report['motion_recorded'] == recorded_commands(
        bag, motion_only=True, within=LIVE_SECONDS) > 1000
    assert report['commands_matched'] == report['motion_matched']
    assert report['commands_matched'] <= report['commands_paired'] <= report['commands_recorded']
    assert report['commands_matched'] >= 0.9 * report['commands_recorded'], \
        report['first_unmatched']
    assert max(report['max_abs_diff'].values()) <= 1e-6, report['first_unmatched']
    assert report['commands_live'] >= 0.9 * recorded_commands(bag, within=LIVE_SECONDS)


@pytest.mark.ros
@pytest.mark.alone
def test_live_replay_with_a_changed_gain_reports_the_difference():
    """
    Check that a live replay with a changed gain reports the difference.

    ``--set`` works live as offline: a planner with a heading gain 3.5 instead of the
    recorded 3.0 answers every pose with another turn rate from the first one on, and the JSON
    shows it: pairs of differing commands, a large max_abs_diff, ``ok`` false, exit 1.  Only the
    first 8 s of the bag are played (``--duration``; the goal comes about 2 s in).
    """
    bag = REPO / 'bags' / 'gnron_ri_apf'
    result = run_cli('replay', bag, '--live', '--check', '--json', '--duration', '8',
                     '--set', 'k_omega=3.5', timeout=300)
    report = live_json(result)
    assert result.returncode == 1, result.stdout + result.stderr
    assert report['ok'] is False and report['exit_codes'] == {'player': 0, 'planner_node': 0}
    assert report['overrides'] == {'k_omega': 3.5}
    assert 400 < report['commands_recorded'] < 800          # 4-8 s of 100 Hz commands
    # losses under load cost pairs, not the verdict: the pairs that exist differ
    assert report['commands_paired'] >= 0.5 * report['commands_recorded']
    assert report['commands_matched'] < 0.1 * report['commands_paired']
    assert report['max_abs_diff']['angular'] > 1e-3
    assert report['first_unmatched']['index'] == 0
    assert 'MISMATCH' in result.stderr


def test_live_pairing_is_by_order_and_time_not_by_value():
    """
    Check that live pairing goes by order and time, and reproduces what it can.

    Pairs follow the order of the two streams within the time window; lost commands leave
    recorded ones unpaired without shifting the rest; a changed value is a pair that differs,
    counted in max_abs_diff, not a command skipped; a stream that repeats the recording later
    (within the window) reproduces it.
    """
    from ripf_nav.tools.live_replay import align, first_unmatched, pair_differences, reproduced
    recorded = [(0.01 * k, 0.22, 0.001 * k) for k in range(300)]
    recorded += [(3.0 + 0.01 * k, 0.22, 2.84) for k in range(50)]      # saturated, recurring
    live = [(t + 0.003, v, w) for t, v, w in recorded[:100]]             # exact answers
    live += [(t + 0.003, v, w + 0.0505) for t, v, w in recorded[100:120]]  # 20 differ
    live += [(t + 0.003, v, w) for t, v, w in recorded[150:]]            # 30 poses lost
    pairs = align(recorded, live, 1e-6)
    paired = [p is not None for p in pairs]
    assert paired[:120] == [True] * 120 and not any(paired[120:150]) and all(paired[150:])
    assert [p[0] - 0.003 for p in pairs[150:]] == pytest.approx([r[0] for r in recorded[150:]])
    assert pair_differences(recorded, pairs)['angular'] == pytest.approx(0.0505)
    first = first_unmatched(recorded, pairs, live, 1e-6)
    assert first['index'] == 100 and first['recorded'] == [0.22, 0.1]
    assert first['live'] == [pytest.approx(1.003), 0.22, pytest.approx(0.1505)]
    # every value changed (a gain): still paired one to one, none reproduced
    changed = [(t + 0.004, v, 1.5 * w + 0.0123) for t, v, w in recorded]
    pairs = align(recorded, changed, 1e-6)
    assert [p[0] - 0.004 for p in pairs] == pytest.approx([r[0] for r in recorded])
    assert not any(reproduced(recorded, pairs, 1e-6))
    assert pair_differences(recorded, pairs)['angular'] == pytest.approx(0.5 * 2.84 + 0.0123)
    # the recorded commands 0.1 s late (inside the window) reproduce all but the first ten
    late = [(t + 0.1, v, w) for t, v, w in recorded[10:]]
    assert sum(reproduced(recorded, align(recorded, late, 1e-6), 1e-6)) == len(late)
    # a stream shifted beyond the window pairs with nothing
    beyond = [(t + 5.0, v, w) for t, v, w in recorded[:50]]
    assert all(p is None for p in align(recorded[:50], beyond, 1e-6))


def test_live_pairing_leaves_an_extra_first_answer_unpaired():
    """
    Check that a live command the recording lacks does not shift every pair after it.

    CI saw it: the goal reached the live planner one pose earlier than the recorded one, so the
    live stream starts with one extra answer, and the recording ends one command later.  Both
    streams have the same length; pairing them first with first (the most pairs) reproduced
    45 % of the commands, pairing each with its own answer reproduces all but the last.
    """
    from ripf_nav.tools.live_replay import align, reproduced
    angular = np.random.default_rng(0).uniform(0.0, 0.1, 201)
    recorded = [(1.011 + 0.01 * k, 0.22, angular[k + 1]) for k in range(200)]
    live = [(1.001 + 0.01 * k, 0.22, angular[k]) for k in range(200)]
    pairs = align(recorded, live, 1e-9)
    assert reproduced(recorded, pairs, 1e-9) == [True] * 199 + [False]
    assert pairs[-1] is None and live[0] not in pairs


def without_parameters(bag, names, out):
    """
    Write a copy of ``bag`` whose ``~/parameters`` snapshots lack ``names``; return its path.

    As a bag recorded before those parameters existed.
    """
    def edit(block):
        for name in names:
            del block['ripf_planner']['ros__parameters'][name]
    return with_snapshot(bag, edit, out)


def with_snapshot(bag, edit, out):
    """
    Write a copy of ``bag`` with ``edit(block)`` applied to each ``~/parameters`` snapshot.

    Rewritten record by record with mcap's reader and writer and rosbags' CDR serialiser.
    """
    import yaml
    from rosbags.typesys import Stores, get_typestore
    typestore = get_typestore(Stores.ROS2_JAZZY)

    def edited(records):
        for schema, channel, log_time, data, message in records:
            if channel.topic == '/ripf_planner/parameters':
                block = yaml.safe_load(typestore.deserialize_cdr(data, schema.name).data)
                edit(block)
                msg = typestore.types['std_msgs/msg/String'](data=yaml.safe_dump(block))
                data = bytes(typestore.serialize_cdr(msg, schema.name))
            yield schema, channel, log_time, data, message
    return rewritten(bag, out, edited, log_time_order=False)


def rewritten(bag, out, edit, log_time_order=True):
    """
    Write a copy of ``bag`` to ``out`` whose records ``edit`` changed; return ``out``.

    ``edit`` takes and returns ``(schema, channel, log_time, data, message)`` records (in the
    file's order, or log-time order), written in the order it returns them.
    """
    import shutil
    from mcap.writer import Writer
    out.mkdir()
    shutil.copy(bag / 'metadata.yaml', out / 'metadata.yaml')
    (source,) = list(bag.glob('*.mcap'))
    with open(source, 'rb') as stream, open(out / source.name, 'wb') as sink:
        records = [(schema, channel, message.log_time, message.data, message)
                   for schema, channel, message in
                   make_reader(stream).iter_messages(log_time_order=log_time_order)]
        writer = Writer(sink)
        writer.start(profile='ros2', library='test_replay')
        schemas, channels = {}, {}
        for schema, channel, log_time, data, message in edit(records):
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding,
                                                            schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id],
                    channel.metadata)
            writer.add_message(channels[channel.id], log_time, data, message.publish_time,
                               message.sequence)
        writer.finish()
    return out


@pytest.mark.parametrize('obstacles, matches', [('/obstacles', True),
                                                ('/unconnected_obstacles', False)])
def test_replay_feeds_the_planner_the_topics_it_resolved(tmp_path, obstacles, matches):
    """
    Check that replay takes the planner's inputs from the topics its snapshot names.

    ``~/parameters`` carries ``ripf_planner_topics`` (each input as the node resolved it):
    a planner whose ``obstacles`` were remapped away (``demo --obstacles scan``) never saw the
    recorded ``/obstacles``, and its replay must not feed them.  The reference bag's planner
    did take them: named as they were it replays exactly; named elsewhere it plans without
    the obstacles and fails.
    """
    topics = {'pose': '/pose', 'goal_pose': '/goal_pose', 'obstacles': obstacles,
              'scan': '/scan', 'cmd_vel': '/cmd_vel', 'diagnostics': '/diagnostics'}

    def edit(block):
        block['ripf_planner_topics'] = topics
    bag = with_snapshot(REPO / 'bags' / 'fixed_local_minima_ri_apf', edit, tmp_path / 'bag')
    result = run_cli('replay', bag, '--check', '--json')
    assert (result.returncode == 0) == matches, result.stderr[-500:]
    assert json.loads(result.stdout)['inputs'].get('obstacles', 0) == (1 if matches else 0)


def test_a_failing_replay_names_the_parameters_its_bag_lacks(tmp_path):
    """
    Check that a failing replay names the parameters its bag lacks.

    A bag recorded before clearance_guard and goal_approach_limit existed: a replay that
    fails says today's defaults were used for them and how to replay the old behaviour.
    """
    bag = without_parameters(REPO / 'bags' / 'fixed_local_minima_ri_apf',
                             ['clearance_guard', 'goal_approach_limit'], tmp_path / 'old')
    result = run_cli('replay', bag, '--check', '--json', '--set', 'k_rep=120.0')
    assert result.returncode == 1
    # expected: every parameter config/planner.yaml lists (test_params: all of them) that the
    # bag's snapshot lacks; the reference bag also predates parameters added after it
    import yaml
    listed = yaml.safe_load((REPO / 'config' / 'planner.yaml').read_text())
    listed = set(listed['ripf_planner']['ros__parameters'])
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        (connection,) = [c for c in reader.connections
                         if c.topic == '/ripf_planner/parameters']
        _, _, raw = next(reader.messages(connections=[connection]))
    snapshot = yaml.safe_load(typestore.deserialize_cdr(raw, connection.msgtype).data)
    lacked = listed - set(snapshot['ripf_planner']['ros__parameters'])
    # safety_filter, scan_track_inherit, scan_surface_length, yield_pass_bias,
    # yield_keep_bias, predict_at_stamp, person_memory, scan_carry_unswept, yield_escape,
    # scan_watchdog, scan_tracker, scan_point_length (then off by default),
    # obstacle_tracker, scan_track_rejoin, scan_wall_sides, yield_leave_nominal (then off by
    # default), yield_min_spread and yield_turn_limit came after the bag: they replay as
    # recorded then (off, the finite-difference tracks, 0), not with today's defaults
    before = {'safety_filter', 'scan_track_inherit', 'scan_surface_length', 'yield_pass_bias',
              'yield_keep_bias', 'predict_at_stamp', 'person_memory', 'scan_carry_unswept',
              'yield_escape', 'scan_watchdog', 'scan_tracker', 'scan_point_length',
              'obstacle_tracker', 'scan_track_rejoin', 'scan_wall_sides', 'yield_leave_nominal',
              'yield_min_spread', 'yield_turn_limit'}
    expected = sorted(lacked - before)
    assert {'clearance_guard', 'goal_approach_limit'} <= set(expected)
    assert before <= lacked
    assert json.loads(result.stdout)['parameters_defaulted'] == expected
    assert json.loads(result.stdout)['parameters_as_before'] == sorted(before)
    assert f"lack {', '.join(expected)}: today's defaults" in result.stderr
    assert run_cli('replay', bag, '--check').returncode == 0     # same bag, same defaults


def test_the_crossing_bag_is_planned_from_the_scan():
    """
    Check that the scan-only crossing bag depends on its scans.

    The planner saw only the LiDAR (demo --obstacles scan: no obstacles topic): its
    diagnostics count scan circles, and a replay without the scans fails.
    """
    bag = REPO / 'bags' / 'crossing_scan_ri_apf'
    from ripf_nav.io.bag.trajectory import read_topics
    topics = read_topics(bag, ['/diagnostics', '/scan', '/obstacles'])
    counts = [int(kv.value) for _, m in topics['/diagnostics'] for s in m.status
              if s.name == 'ripf_planner: navigation' for kv in s.values
              if kv.key == 'scan_obstacles']
    assert max(counts) >= 1 and len(topics['/scan']) > 100 and not topics.get('/obstacles')
    result = run_cli('replay', bag, '--check', '--json', '--set', 'use_scan=false')
    assert result.returncode == 1
    report = json.loads(result.stdout)
    assert report['commands_matched'] < 0.5 * report['commands_recorded']


def test_every_reference_bag_records_both_safety_layers():
    """
    Check that every reference bag records both safety layers on.

    Each reference bag was recorded with the clearance guard and the goal-approach limit on
    (its ~/parameters say so), so a replay runs them as the recorded planner did.
    """
    import yaml
    from ripf_nav.io.bag.trajectory import read_topics
    for bag in REFERENCE_BAGS:
        (_, first), *_ = read_topics(bag, ['/ripf_planner/parameters'])[
            '/ripf_planner/parameters']
        values = yaml.safe_load(first.data)['ripf_planner']['ros__parameters']
        assert values['clearance_guard'] is True, bag.name
        assert values['goal_approach_limit'] is True, bag.name


@pytest.mark.parametrize('layer', ['clearance_guard', 'goal_approach_limit'])
def test_a_reference_bag_exercises_each_safety_layer(layer):
    """
    Check that a reference bag exercises each safety layer.

    In ``guard_approach_ri_apf`` both layers change commands: the planner's diagnostics show
    the clearance guard active, and a replay with either layer off fails (the recorded
    commands are those the layer produced).
    """
    bag = REPO / 'bags' / 'guard_approach_ri_apf'
    from ripf_nav.io.bag.trajectory import read_topics
    diagnostics = read_topics(bag, ['/diagnostics'])['/diagnostics']
    active = [kv.value for _, m in diagnostics for s in m.status
              if s.name == 'ripf_planner: navigation' for kv in s.values
              if kv.key == 'guard_active']
    assert active.count('True') >= 3, active
    result = run_cli('replay', bag, '--check', '--json', '--set', f'{layer}=false')
    assert result.returncode == 1, result.stdout + result.stderr
    report = json.loads(result.stdout)
    assert report['commands_matched'] < report['commands_recorded'] - 10
    assert max(report['max_abs_diff'].values()) > 1e-3


JAZZY = get_typestore(Stores.ROS2_JAZZY)


def jazzy_stamp(seconds):
    """Return builtin_interfaces/Time of ``seconds`` (rosbags' Jazzy type)."""
    sec = int(seconds)
    return JAZZY.types['builtin_interfaces/msg/Time'](
        sec=sec, nanosec=int(round((seconds - sec) * 1e9)))


def test_a_taken_scan_is_fed_right_after_the_pose_it_came_after():
    # the recorder may log a scan a few poses before or after the planner received it (a
    # whole scan can take 20 ms to arrive); ~/scan_taken says which pose it came after
    from ripf_nav.core.session import Pose2D
    from ripf_nav.tools.replay import _scans_as_taken
    types, stamp = JAZZY.types, jazzy_stamp
    header, reference = types['std_msgs/msg/Header'], types['sensor_msgs/msg/TimeReference']

    def Scan(seconds):            # noqa: N802 (a message type's constructor)
        return types['sensor_msgs/msg/LaserScan'](
            header=header(stamp=stamp(seconds), frame_id='base_scan'), angle_min=0.0,
            angle_max=6.27, angle_increment=0.0174, time_increment=0.000556, scan_time=0.2,
            range_min=0.12, range_max=3.5, ranges=np.zeros(0, np.float32),
            intensities=np.zeros(0, np.float32))

    def taken(scan, after, source='pose'):
        return reference(header=scan.header, time_ref=stamp(after), source=source)

    def pose(seconds):
        return ('pose', (Pose2D(0.0, 0.0, 0.0, 100.0 + seconds), 'world'))

    early, late, lost, old = Scan(99.8), Scan(99.9), Scan(99.95), Scan(99.97)
    before = Scan(99.7)     # older than the first taken: taken before scan_taken was recorded?
    events = [(0.0, 'scan', before), (0.0, *pose(0.0)), (0.001, 'scan', early),
              (0.01, *pose(0.01)), (0.02, *pose(0.02)),
              (0.021, 'scan_taken', taken(early, 100.02)),
              (0.03, 'scan', late), (0.031, 'scan', lost), (0.032, 'scan', old),
              (0.033, 'scan_taken', taken(late, 100.0)), (0.034, 'scan_taken', old.header),
              (0.04, *pose(0.03))]
    order = [(k, round(m[0].stamp - 100.0, 3) if k == 'pose' else m)
             for _, k, m in _scans_as_taken(events)]
    assert order == [('scan', before), ('pose', 0.0), ('scan', late), ('pose', 0.01),
                     ('pose', 0.02), ('scan', early), ('scan', old), ('pose', 0.03)]
    # a scan taken after a pose the bag lacks stays where it was logged
    alone = [(0.0, *pose(0.0)), (0.001, 'scan', early), (0.01, *pose(0.01)),
             (0.02, 'scan_taken', taken(early, 100.005))]
    assert [k for _, k, _ in _scans_as_taken(alone)] == ['pose', 'scan', 'pose']


def test_only_the_poses_the_planner_got_are_fed():
    # a burst of best-effort poses the loaded planner lost while turning at omega_max gave no
    # command that tells them apart (all (0.04, -2.84)): ~/pose_taken names the ones it got
    from ripf_nav.core.session import Pose2D
    from ripf_nav.tools.replay import _poses_as_taken
    types, stamp = JAZZY.types, jazzy_stamp
    header, reference = types['std_msgs/msg/Header'], types['sensor_msgs/msg/TimeReference']

    def pose(seconds):
        return ('pose', (Pose2D(0.0, 0.0, 0.0, seconds), 'world'))

    def named(seconds, source='pose'):
        return 'pose_taken', reference(header=header(stamp=stamp(seconds), frame_id='world'),
                                       time_ref=stamp(seconds), source=source)

    odom = types['nav_msgs/msg/Odometry']
    events = [(0.0, *pose(99.99)),                      # before the first named: kept
              (0.01, *pose(100.0)), (0.011, *named(100.0)),
              (0.02, *pose(100.01)),                    # lost by the planner
              (0.03, *pose(100.02)), (0.031, *named(100.02)),
              (0.035, 'odom', odom), (0.04, 'goal', None)]
    kept = [(k, m[0].stamp if k == 'pose' else m) for _, k, m in _poses_as_taken(events)]
    assert kept == [('pose', 99.99), ('pose', 100.0), ('pose', 100.02), ('odom', odom),
                    ('goal', None)]
    # without ~/pose_taken every pose stays (the unanswered-pose rule alone decides)
    bare = [e for e in events if e[1] != 'pose_taken']
    assert _poses_as_taken(bare) == bare


def test_a_goal_the_planner_had_a_pose_before_the_recorder_logged_it_still_replays(tmp_path):
    # the recorder logs on /clock ticks: a ward scan demo's goal was logged one pose after the
    # planner had taken it, so replay gave its first command to the next pose (0.9374 for
    # 0.9378) and matched none after; the replay now tries a goal logged just after a pose
    def goal_late(records):
        records = list(records)
        goal = next(i for i, r in enumerate(records) if r[1].topic == '/goal_pose')
        answered = next(i for i in range(goal, len(records)) if records[i][1].topic == '/pose')
        schema, channel, _, data, message = records[goal]      # logged just after that pose
        records[goal] = (schema, channel, records[answered][2] + 1, data, message)
        return sorted(records, key=lambda r: r[2])
    out = rewritten(REPO / 'bags' / 'fixed_local_minima_ri_apf', tmp_path / 'late_goal',
                    goal_late)
    result = run_cli('replay', out, '--check', '--json')
    report = json.loads(result.stdout)
    assert result.returncode == 0, result.stderr[-800:]
    assert report['inputs_reordered'] == 1 and report['poses_unanswered'] == 0


def test_the_ward_scan_bag_exercises_the_safety_filter():
    # issue 18's reference bag: recorded with the filter on, among people, LiDAR only; its
    # commands depend on the filter and on who counts as a person (by speed, and by when her
    # track last walked: person_memory)
    bag = REPO / 'bags' / 'ward_scan_ri_apf'
    for setting, first in (('safety_filter=false', 561), ('person_min_speed=0.1', 561),
                           ('person_memory=0.0', 2199)):
        result = run_cli('replay', bag, '--check', '--json', '--set', setting)
        assert result.returncode == 1, setting
        report = json.loads(result.stdout)
        # ~/pose_taken names every pose: each one's command is paired, none taken as lost,
        # so the changed planner is seen on every recorded input (open loop)
        assert report['poses_unanswered'] == 0, setting
        assert report['commands_produced'] == report['commands_recorded'], setting
        assert report['first_mismatches'][0]['index'] == first, setting
        assert report['commands_matched'] < report['commands_recorded'], setting
    # an override that changes nothing replays as recorded (the unanswered-pose rule kept)
    same = run_cli('replay', bag, '--check', '--json', '--set', 'safety_filter=true')
    assert same.returncode == 0, same.stdout[-500:]
    # the robot turned against the LiDAR's spin: a person in the unswept sector was carried
    carry = run_cli('replay', bag, '--check', '--json', '--set', 'scan_carry_unswept=false')
    assert carry.returncode == 1, carry.stdout[-500:]
    result = run_cli('replay', bag, '--json')
    assert json.loads(result.stdout)['inputs']['scan'] > 300

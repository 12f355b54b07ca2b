"""
Load over real DDS (issue 7).

Ten robots in ten namespaces, 1 kHz poses, 1,000 obstacles updated once a second, and a
short soak.  Short versions of the benchmarks in
``ripf_nav/benchmarks`` (``load_1khz``, ``many_obstacles``, ``soak``); RELIABILITY.md has the
long runs' numbers.  Deadlines come from message timestamps; margins hold on a loaded 2-core
machine.  A target met only on an idle machine (1 kHz: 90 % of the poses answered) belongs to
the benchmark; the test asserts the properties that hold under load.
"""

import math
import os
import subprocess
import sys
import time

from benchmarks import load_1khz, many_obstacles
from benchmarks.soak import cpu_seconds, run_soak
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import COMMAND_QOS, GOAL_QOS
from ros_helpers import BIN, Peer, stop_node
import yaml

pytestmark = [pytest.mark.ros, pytest.mark.alone]

ROBOTS = 10
SPACING = 10.0            # robot i starts at (10 i, 2) and goes to (GOAL_X + 10 i, 2)
# Through fixed_local_minima's O1-O2 gap (x = 1) and stopping 0.8 m before O3 (x = 3): 1.96 m
# offline (unicycle, 179 cycles), a third of the whole map's 5.78 m, which added nothing
# here but 25 s of simulated driving per robot.
GOAL_X = 2.0
GOAL_TOLERANCE = 0.05     # planner_node's goal_tolerance default
V_MAX = 0.22              # planner_node's v_max default [m/s]
MOCAP_RATE = 50.0         # half sim_robot_node's default: 10 x 100 Hz saturates 2 cores
# The sims' LiDAR is off: nothing here reads /scan (test_sim_scan checks that each LiDAR of
# a multi-robot process sees the others), and ten 5 Hz ray-casts were half the sims' CPU
# (2.0 CPU-s per simulated second with them, 0.9 without, measured at load 5).
GOAL_DEADLINE = 30.0      # [s] simulated, NAVIGATING to GOAL_REACHED (18-21 s at load 5)
WALL_LIMIT = 240.0        # [s] only if the sims stop advancing altogether
LOAD_SECONDS = 6          # measured seconds at 1 kHz (after 1 s warm-up)
ANSWERS_PER_CPU_SECOND = 200  # floor; measured ~1,150 alone, 400-470 at load 15
BACKLOG_SLOPE_US_PER_S = 50_000  # growth of the per-second median; unbounded queue: ~200,000
OBSTACLE_SECONDS = 6
POSE_TIMEOUT_US = 250_000  # planner_node's pose_timeout default
SOAK_SECONDS = 25
SOAK_WARMUP = 8
# RSS growth allowed in the 17 s after the warm-up.  Measured there: sim 0-4 KiB; planner
# 340-570 KiB (its ~/path fills, <= 1000 poses, ~1.3 KiB each); recorder 160-340 KiB (MCAP
# chunk indexes, buffers).  Keeping one message per pose or tick (a PoseStamped is ~0.5 KiB
# of Python objects, more in RSS) would add >= 0.8 MiB to the sim and, at ~1 KiB per
# message, >= 1.7 MiB to planner or recorder.  Not shorter: a planner keeping each pose's
# PoseStamped grew 1,484 KiB in this window (caught) but 1,012 KiB in a 20 s soak's 12 s.
SOAK_GROWTH_LIMIT_KIB = {'sim_robot_node': 256, 'planner_node': 1024, 'recorder_node': 1024}


def start(command, log_path):
    with open(log_path, 'w') as log:
        return subprocess.Popen(command, env=dict(os.environ), stdout=log,
                                stderr=subprocess.STDOUT, text=True)


def stop(process, timeout=20.0):
    code, _ = stop_node(process, timeout=timeout)
    return code


@pytest.mark.slow
def test_ten_robots_in_one_sim_process_reach_their_goals_recorded_by_one_recorder(tmp_path):
    names = [f'robot{i}' for i in range(ROBOTS)]
    topics = [f'/{n}/{t}' for n in names for t in ('pose', 'cmd_vel', 'diagnostics')]
    bag = tmp_path / 'bag'
    wall_start = time.monotonic()
    recorder = start([str(BIN / 'recorder_node'), '--ros-args', '-p', f'output:={bag}',
                      '-p', 'topics:=' + yaml.safe_dump(topics, default_flow_style=True,
                                                        width=10_000).strip()],
                     tmp_path / 'recorder.log')
    sims = start([sys.executable, '-m', 'ripf_nav.tools.multi_robot', 'sims', '--count',
                  str(ROBOTS), '--spacing', str(SPACING), '--set', f'mocap_rate={MOCAP_RATE}',
                  '--set', 'publish_scan=false'],
                 tmp_path / 'sims.log')
    # the default goal_tolerance, 0.05 m: before goal_approach_limit (RELIABILITY.md L3) a
    # robot could orbit its goal here (2 of 90 robot runs), so this ran with 0.1 m
    planners = start([sys.executable, '-m', 'ripf_nav.tools.multi_robot', 'planners',
                      '--count', str(ROBOTS)], tmp_path / 'planners.log')
    peer = Peer('ten_robots_driver')
    states = {n: [] for n in names}          # (stamp [s], planner state) per robot
    sim_times = {n: [] for n in names}       # (stamp [s], simulated time [s]) per robot
    distance = {n: math.nan for n in names}  # latest distance_to_goal_m
    node = peer.node
    goal_pubs = {}

    def on_diagnostics(msg, n):
        stamp = conversions.time_to_seconds(msg.header.stamp)
        for status in msg.status:
            if status.name == 'ripf_planner: navigation':
                states[n].append((stamp, status.message))
                values = {kv.key: kv.value for kv in status.values}
                distance[n] = float(values.get('distance_to_goal_m', 'nan'))
            elif status.name == 'ripf_sim_robot: controller':
                values = {kv.key: kv.value for kv in status.values}
                sim_times[n].append((stamp, float(values['sim_time_s'])))

    for n in names:
        node.create_subscription(DiagnosticArray, f'/{n}/diagnostics',
                                 lambda m, n=n: on_diagnostics(m, n), COMMAND_QOS)
        goal_pubs[n] = node.create_publisher(PoseStamped, f'/{n}/goal_pose', GOAL_QOS)
    processes = {'planners': planners, 'sims': sims, 'recorder': recorder}
    codes = {}
    try:
        subscribers = {}
        for n in names:
            subscribers.update({f'/{n}/pose': 2, f'/{n}/cmd_vel': 2})  # planner / sim, recorder
        assert peer.wait_matched(list(goal_pubs.values()), subscribers=subscribers,
                                 publishers_on={f'/{n}/pose': 1 for n in names},
                                 timeout=90.0), [p.poll() for p in processes.values()]
        peer.spin_for(1.0)
        cpu0 = {k: cpu_seconds(p.pid) for k, p in processes.items()}
        nav_start = time.monotonic()

        def navigating(n):
            return any(s == 'NAVIGATING' for _, s in states[n])

        def reached(n):
            return any(s == 'GOAL_REACHED' for _, s in states[n])

        def simulated_since_start(n):
            """Return simulated seconds since robot n's planner said NAVIGATING (0 before)."""
            starts = [t for t, s in states[n] if s == 'NAVIGATING']
            if not starts or len(sim_times[n]) < 2:
                return 0.0
            stamps, simulated = np.array(sim_times[n]).T
            return float(simulated[-1] - np.interp(starts[0], stamps, simulated))

        last_sent = -1e9
        while not all(reached(n) for n in names):
            assert all(p.poll() is None for p in processes.values()), \
                {k: p.poll() for k, p in processes.items()}
            late = {n: (states[n][-1][1], round(distance[n], 3)) for n in names
                    if not reached(n) and simulated_since_start(n) > GOAL_DEADLINE}
            # a robot NAVIGATING a few cm from its goal for long would be circling it (L3)
            assert not late, (f'no GOAL_REACHED after {GOAL_DEADLINE} s simulated: {late} '
                              '(state, distance to goal [m])')
            assert time.monotonic() - nav_start < WALL_LIMIT, \
                {n: states[n][-1:] for n in names}
            if time.monotonic() - last_sent > 2.0:
                for i, n in enumerate(names):
                    if not navigating(n):
                        goal_pubs[n].publish(conversions.pose_to_msg(
                            GOAL_X + SPACING * i, 2.0, 0.0, peer.now(), 'world'))
                last_sent = time.monotonic()
            peer.spin_for(0.1)
        nav_wall = time.monotonic() - nav_start
        cpu = {k: round(100.0 * (cpu_seconds(p.pid) - cpu0[k]) / nav_wall, 1)
               for k, p in processes.items()}
        peer.spin_for(1.5)                   # one more sim diagnostics after the goal
        durations, stamped = {}, {}
        for n in names:
            t_nav = min(t for t, s in states[n] if s == 'NAVIGATING')
            t_goal = min(t for t, s in states[n] if s == 'GOAL_REACHED')
            stamps, simulated = np.array(sim_times[n]).T
            # stamps are wall time (no /clock); the sim's own time advances one period per
            # tick, so a starved sim process slows it: the deadline is on simulated time
            durations[n] = float(np.interp(t_goal, stamps, simulated)
                                 - np.interp(t_nav, stamps, simulated))
            stamped[n] = t_goal - t_nav
        print(f'ten robots at {MOCAP_RATE:g} Hz: navigation {nav_wall:.1f} s wall; per robot '
              f'{min(durations.values()):.1f}-{max(durations.values()):.1f} s simulated, '
              f'{min(stamped.values()):.1f}-{max(stamped.values()):.1f} s by stamps; CPU % '
              f'{cpu}; total wall {time.monotonic() - wall_start:.1f} s')
        # no faster than v_max over the straight line to the tolerance disc: a robot that
        # took another's commands, or a GOAL_REACHED without driving, breaks the floor
        fastest = (GOAL_X - GOAL_TOLERANCE) / V_MAX
        assert all(fastest < d < GOAL_DEADLINE for d in durations.values()), durations
    finally:
        codes['planners'] = stop(planners)       # first: their last zeros reach the sims
        peer.close()
        for key in ('sims', 'recorder'):
            codes[key] = stop(processes[key])
    assert codes == {'planners': 0, 'sims': 0, 'recorder': 0}, codes

    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert set(topics) <= set(counts), sorted(set(topics) - set(counts))
        assert all(counts[f'/{n}/pose'] > 10 * MOCAP_RATE and counts[f'/{n}/cmd_vel'] > 100
                   for n in names), counts
        first, last, commands = {}, {}, []
        for connection, _, raw in reader.messages(
                connections=[c for c in reader.connections
                             if c.topic.endswith(('/pose', '/cmd_vel'))]):
            robot = connection.topic.split('/')[1]
            if connection.topic.endswith('/pose'):
                first.setdefault(robot, (connection, raw))
                last[robot] = (connection, raw)
            else:      # Twist CDR: 4-byte encapsulation header, then 6 float64
                commands.append(np.frombuffer(raw, '<f8', 6, 4))
        position = {key: {n: reader.deserialize(raw, c.msgtype).pose.position
                          for n, (c, raw) in ends.items()}
                    for key, ends in (('first', first), ('last', last))}
    commands = np.array(commands)
    assert np.all(np.isfinite(commands))
    assert np.all((commands[:, 0] >= 0.0) & (commands[:, 0] <= 0.22)), commands[:, 0].max()
    assert np.all(np.abs(commands[:, 5]) <= 2.84)
    for i, n in enumerate(names):
        p = position['first'][n]
        assert math.hypot(p.x - SPACING * i, p.y - 2.0) < 0.05, (n, p)
        p = position['last'][n]
        assert math.hypot(p.x - GOAL_X - SPACING * i, p.y - 2.0) < 0.1, (n, p)  # tolerance, stop
    print(f'ten robots: whole test {time.monotonic() - wall_start:.1f} s wall')


def test_planner_keeps_up_with_poses_at_1khz(tmp_path):
    """
    Check that the planner keeps up with poses at 1 kHz, without a growing backlog.

    Short version of ``python -m benchmarks.load_1khz`` (60 s there, where the target of
    90 % of the poses answered belongs: met alone on the machine, RELIABILITY.md row 31).

    Here the machine is shared, so the answered fraction depends on the CPU the planner gets
    (0.10-0.91 measured at CI length, load 2-16).  What holds whatever the load: every
    command finite and within limits; the planner's CPU goes into answers (answered poses
    per CPU-second of the planner: ~1,150 alone, 400-470 at load 15; a planner that spins,
    blocks or does per-pose work that grows fails the floor of 200); and no growing backlog
    (the per-second median latency does not climb: an unbounded queue at 80 % service adds
    ~200 ms per second, the keep-last-5 subscription measured -4.6 to +9.5 ms/s at load 15).
    """
    report = load_1khz.measure(rate=1000.0, seconds=LOAD_SECONDS, warmup=1.0, out=tmp_path)
    load_1khz.print_summary(report, sys.stdout)
    assert report['exit_codes'] == {'planner_node': 0}
    assert report['commands_ok'] and report['undecodable_answers'] == 0
    # the stimulus: the probe shares the machine too (891 Hz measured at load 15)
    assert report['achieved_rate_hz'] > 700.0, report['achieved_rate_hz']
    answered_per_second = report['answered_fraction'] * report['achieved_rate_hz']
    assert report['answered_fraction'] > 0.02, report['answered_fraction']   # 0.079 at load 13
    cpu = report['planner_cpu_percent'] / 100.0
    assert answered_per_second >= ANSWERS_PER_CPU_SECOND * cpu, (answered_per_second, cpu)
    medians = report['per_second_median_us']
    assert len(medians) >= LOAD_SECONDS - 1
    assert report['median_slope_us_per_s'] < BACKLOG_SLOPE_US_PER_S, medians


def test_thousand_obstacles_updated_each_second_with_poses_at_100hz(tmp_path):
    """Short version of ``python -m benchmarks.many_obstacles`` (60 s there)."""
    report = many_obstacles.run(count=1000, period=1.0, rate=100.0, seconds=OBSTACLE_SECONDS,
                                out=tmp_path)
    load_1khz.print_summary(report, sys.stdout)
    assert all(code == 0 for code in report['exit_codes'].values()), report['exit_codes']
    assert report['commands_ok'] and report['undecodable_answers'] == 0
    # every update reached the planner (one a second, plus the latched one at start-up)
    assert report['obstacle_updates'] >= OBSTACLE_SECONDS, report['obstacle_updates']
    # bounded latency: half the poses answered within 10 ms, every one within the planner's
    # own pose_timeout (a backlog or a stall would break that), no STALE_POSE zero.
    # The planner reads the MarkerArray's CDR bytes (~5 ms for 1,000 markers; rclpy's
    # conversion took ~0.1 s, up to 0.3 s loaded, and this was an XFAIL): measured max 22 ms
    # quiet, 29-39 ms beside two busy loops (RELIABILITY.md row 32)
    assert report['latency_us']['p50'] < 10_000, report['latency_us']
    assert report['latency_us']['max'] < POSE_TIMEOUT_US, report['latency_us']
    assert report['stale_zeros'] == 0, report['stale_zeros']
    assert report['answered_fraction'] >= 0.8, report['answered_fraction']


def test_short_soak_memory_flat_after_warmup():
    """
    Check that no process's memory grows past its limit after the warm-up.

    Short version of ``python -m benchmarks.soak --minutes 30``: it catches gross
    leaks only; the 30-minute run (RELIABILITY.md) bounds the slope.
    """
    report = run_soak(seconds=SOAK_SECONDS, sample_period=1.0, warmup=SOAK_WARMUP)
    print(report['processes'])
    assert report['alive'] and all(c == 0 for c in report['exit_codes'].values()), report
    assert set(report['processes']) == set(SOAK_GROWTH_LIMIT_KIB)
    for name, row in report['processes'].items():
        assert row['samples'] >= SOAK_SECONDS - SOAK_WARMUP - 2, (name, row)
        assert row['rss_growth_kib'] < SOAK_GROWTH_LIMIT_KIB[name], (name, row)


@pytest.mark.parametrize('args, reason', [
    (('planners', '--count', '2', '--set', 'bogus=1'), '--set bogus'),
    (('sims', '--count', '2', '--set', 'publish_clock=true'), 'publish_clock'),
], ids=['unknown_parameter', 'two_clocks'])
def test_multi_robot_refuses_bad_input_with_exit_2(args, reason):
    result = subprocess.run([sys.executable, '-m', 'ripf_nav.tools.multi_robot', *args],
                            env=dict(os.environ), capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert reason in result.stderr and 'Traceback' not in result.stderr, result.stderr

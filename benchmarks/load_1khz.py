"""
Poses at 1 kHz into ``planner_node`` for a minute: latency, answered fraction, CPU use.

``python -m benchmarks.load_1khz [--rate 1000] [--seconds 60] [--json]``

A probe process publishes PoseStamped on ``pose`` (sensor-data QoS) at ``--rate`` into a
``planner_node`` process (fixed_local_minima's obstacles, RI-APF) whose goal is 55 m away, and
receives every answer on ``cmd_vel``.  Each answer is paired with its pose through the command
itself: the robot stands at (-5, 2), out of every obstacle's range, facing the goal (50, 2) up
to a yaw that encodes the pose's sequence number (``yaw = -STEP * (seq mod CODES)``), so the
kinematic law (17) answers ``omega = k_omega * STEP * (seq mod CODES)``: decoding needs no
change to the planner, and dropped poses (the planner's pose subscription keeps the last 5)
cannot shift the pairing.  The sequence carried in ``position.x`` (x = -5 + 1e-9 seq) is for
bag inspection only.

Reported: latency (answer received - pose published, probe clock) median, p90, p99, max [us];
the per-second medians (a growing backlog would show as a rising series) and their
least-squares slope [us/s]; the fraction of poses answered; the achieved pose rate; CPU use of
the planner process (``utime + stime`` from ``/proc/<pid>/stat``) and of the probe; the
planner's RSS at start and end.  The first ``--warmup`` seconds are sent but not counted.
DDS stays on loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` is set here if unset).
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import sys
import tempfile
import time
from typing import Callable, Dict, List, Optional, Sequence

from benchmarks.soak import (cpu_seconds, executable, load_average, machine, rss_kib,
                             start_process, stop_process)
import numpy as np

# Read by the DDS middleware when a context is initialised, not at import (soak sets it too).
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

K_OMEGA = 3.0              #: heading gain given to the planner (its default)
STEP = 1e-3                #: yaw per code [rad]
CODES = 900                #: codes per cycle: |omega| <= K_OMEGA * STEP * CODES = 2.7 < 2.84
ROBOT = (-5.0, 2.0)        #: probe pose: > 6 m from every fixed_local_minima obstacle [m]
GOAL = (50.0, 2.0)         #: straight ahead, never reached [m]
V_MAX, OMEGA_MAX = 0.22, 2.84


def pose_yaw(seq: int) -> float:
    """Return the yaw [rad] that makes the planner's omega encode ``seq`` (mod CODES)."""
    return -STEP * (seq % CODES)


def decode(omega: float) -> Optional[int]:
    """Decode ``seq mod CODES`` from an answer's angular velocity; None if it is not a code."""
    code = omega / (K_OMEGA * STEP)
    nearest = round(code)
    if abs(code - nearest) > 1e-3 or not 0 <= nearest < CODES:
        return None
    return int(nearest)


def pair_answers(sent: Sequence[float], answers: Sequence[tuple]) -> Dict[int, float]:
    """
    Pair answers with poses; return ``{seq: latency [s]}``.

    Poses were sent at ``sent[seq]``; answers are ``(received, code, poses sent so far)``: each
    answer belongs to the latest pose sent before it was received that carries its code and
    follows the previous answer's pose.
    """
    paired: Dict[int, float] = {}
    previous = -1
    for received, code, sent_count in answers:
        last = sent_count - 1
        seq = last - ((last - code) % CODES)
        if seq <= previous or seq < 0:
            continue            # a duplicate, or an answer older than the previous one
        paired[seq] = received - sent[seq]
        previous = seq
    return paired


def per_second_medians(send_times: np.ndarray, latencies: np.ndarray, t0: float) -> List[float]:
    """Return the median latency of the poses sent in each whole second after ``t0``."""
    seconds = np.floor(send_times - t0).astype(int)
    return [float(np.median(latencies[seconds == s])) for s in range(seconds.max() + 1)
            if np.any(seconds == s)]


def unanswered_runs(answered: np.ndarray) -> List[int]:
    """Return the lengths of the runs of consecutive unanswered poses."""
    runs, current = [], 0
    for flag in answered:
        if flag:
            if current:
                runs.append(current)
            current = 0
        else:
            current += 1
    if current:
        runs.append(current)
    return runs


def measure(rate: float = 1000.0, seconds: float = 60.0, warmup: float = 1.0,
            planner_args: Sequence[str] = ('-p', 'scenario:=fixed_local_minima'),
            helpers: Sequence[Sequence[str]] = (), settle: float = 0.5,
            out: Optional[Path] = None, log: Callable[[str], None] = lambda text: None) -> dict:
    """
    Start ``planner_node`` (and ``helpers`` processes), publish poses, pair the answers.

    Parameters
    ----------
    rate : float
        Pose rate [Hz].
    seconds : float
        Measured duration [s] (after ``warmup``).
    warmup : float
        Poses sent before the measurement, not counted [s].
    planner_args : sequence of str
        ``--ros-args`` of the planner (``k_omega`` is set to :data:`K_OMEGA` after them).
    helpers : sequence of commands
        Other processes to run beside the planner (e.g. an obstacle publisher).
    settle : float
        Wait after the goal and the helpers' first messages [s].
    out : pathlib.Path, optional
        Directory for process logs (a temporary one when None; kept either way and returned
        as ``logs``).
    log : callable
        Progress messages.

    Returns
    -------
    dict
        See the module docstring; ``commands_ok`` is True when every command (answers and
        any zeros) was finite and within the Burger's limits.

    """
    import rclpy
    from geometry_msgs.msg import PoseStamped, Twist
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from ripf_nav.ros import conversions
    from ripf_nav.ros.qos import COMMAND_QOS, GOAL_QOS, POSE_QOS

    out = Path(tempfile.mkdtemp(prefix='ripf_load_')) if out is None else Path(out)
    out.mkdir(parents=True, exist_ok=True)
    planner = start_process([executable('planner_node'), '--ros-args', *planner_args,
                             '-p', f'k_omega:={K_OMEGA}'], out / 'planner_node.log')
    others = [start_process(list(command), out / f'helper{i}.log')
              for i, command in enumerate(helpers)]
    context = rclpy.Context()
    rclpy.init(context=context, args=[])
    node = Node('ripf_load_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    answers: List[tuple] = []          # (received [s], code, poses sent so far)
    sent: List[float] = []
    bad = {'count': 0, 'not_a_code': 0}
    zeros: List[float] = []            # receipt times of zero commands (watchdog)

    def on_command(msg: Twist) -> None:
        received = time.perf_counter()
        v, omega = msg.linear.x, msg.angular.z
        if not (math.isfinite(v) and math.isfinite(omega) and 0.0 <= v <= V_MAX
                and abs(omega) <= OMEGA_MAX):
            bad['count'] += 1
        if v == 0.0:
            zeros.append(received)     # a watchdog zero, not an answer
            return
        code = decode(omega)
        if code is None:
            bad['not_a_code'] += 1
            return
        answers.append((received, code, len(sent)))

    node.create_subscription(Twist, 'cmd_vel', on_command, COMMAND_QOS)
    pose_pub = node.create_publisher(PoseStamped, 'pose', POSE_QOS)
    goal_pub = node.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
    try:
        deadline = time.monotonic() + 60.0
        while not (pose_pub.get_subscription_count() > 0 and goal_pub.get_subscription_count() > 0
                   and node.count_publishers('cmd_vel') > 0):
            if time.monotonic() > deadline or planner.poll() is not None:
                raise RuntimeError(f'planner_node did not come up: see {out}')
            executor.spin_once(timeout_sec=0.05)
        goal_pub.publish(conversions.pose_to_msg(*GOAL, 0.0, time.time(), 'world'))
        end = time.monotonic() + settle
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        log(f'publishing {rate:g} Hz for {warmup:g} + {seconds:g} s')
        period = 1.0 / rate
        total = int(round((warmup + seconds) * rate))
        msg = conversions.pose_to_msg(*ROBOT, 0.0, 0.0, 'world')
        last_stamp = 0.0
        cpu0 = rss0 = None
        probe0 = wall0 = 0.0
        start = time.perf_counter()
        next_time = start
        for seq in range(total):
            if seq == int(round(warmup * rate)):
                cpu0, rss0 = cpu_seconds(planner.pid), rss_kib(planner.pid)
                probe0, wall0 = time.process_time(), time.perf_counter()
            yaw = pose_yaw(seq)
            msg.pose.position.x = ROBOT[0] + 1e-9 * seq
            orientation = msg.pose.orientation
            orientation.z, orientation.w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
            last_stamp = max(time.time(), last_stamp + 1e-6)   # strictly increasing stamps
            msg.header.stamp = conversions.seconds_to_time(last_stamp)
            sent.append(time.perf_counter())
            pose_pub.publish(msg)
            next_time += period
            now = time.perf_counter()
            if now > next_time + 0.1:
                next_time = now                  # the probe itself was starved: no burst
            while True:
                remaining = next_time - time.perf_counter()
                if remaining <= 0.0:
                    break
                executor.spin_once(timeout_sec=remaining)
            if planner.poll() is not None:
                raise RuntimeError(f'planner_node exited with {planner.returncode}: see {out}')
        wall1 = time.perf_counter()
        cpu1, rss1 = cpu_seconds(planner.pid), rss_kib(planner.pid)
        probe1 = time.process_time()
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        codes = {'planner_node': stop_process(planner)}
        codes.update({f'helper{i}': stop_process(p) for i, p in enumerate(others)})
    first = int(round(warmup * rate))
    paired = pair_answers(sent, answers)
    seqs = np.array(sorted(s for s in paired if s >= first), int)
    latency = np.array([paired[s] for s in seqs]) * 1e6
    send = np.array(sent)
    counted = len(sent) - first
    medians = per_second_medians(send[seqs], latency, send[first]) if len(seqs) else []
    slope = (float(np.polyfit(np.arange(len(medians)), medians, 1)[0])
             if len(medians) >= 2 else 0.0)
    answered = np.zeros(len(sent), bool)
    answered[seqs] = True
    runs = unanswered_runs(answered[first:])
    wall = wall1 - wall0
    report = {
        'rate_hz': rate, 'seconds': seconds, 'warmup_s': warmup,
        'poses_sent': counted, 'achieved_rate_hz': round(counted / (send[-1] - send[first]), 1)
        if counted > 1 else 0.0,
        'answered_fraction': round(len(seqs) / counted, 4) if counted else 0.0,
        'commands_ok': bad['count'] == 0, 'bad_commands': bad['count'],
        'undecodable_answers': bad['not_a_code'],
        # zero commands received while measured poses were being sent: STALE_POSE episodes
        'stale_zeros': sum(1 for t in zeros if send[first] <= t <= send[-1]) if counted else 0,
        'unanswered_runs': len(runs), 'longest_unanswered_run': max(runs, default=0),
        'latency_us': ({f'p{q}': round(float(np.percentile(latency, q)), 1)
                        for q in (50, 90, 99)} | {'max': round(float(latency.max()), 1)})
        if len(latency) else {},
        'per_second_median_us': [round(m, 1) for m in medians],
        'median_slope_us_per_s': round(slope, 2),
        'planner_cpu_percent': round(100.0 * (cpu1 - cpu0) / wall, 1),
        'probe_cpu_percent': round(100.0 * (probe1 - probe0) / wall, 1),
        'planner_rss_kib': {'start': rss0, 'end': rss1},
        'exit_codes': codes, 'load_average': load_average(), 'logs': str(out),
        'machine': machine(),
    }
    return report


def print_summary(report: dict, stream=sys.stderr) -> None:
    """Write one human-readable paragraph of a :func:`measure` report."""
    lat = report['latency_us']
    stream.write(
        f"{report['rate_hz']:g} Hz x {report['seconds']:g} s: answered "
        f"{report['answered_fraction']:.3f} (achieved {report['achieved_rate_hz']:g} Hz); "
        f"latency median {lat.get('p50', float('nan')):.0f} us, p90 "
        f"{lat.get('p90', float('nan')):.0f}, p99 {lat.get('p99', float('nan')):.0f}, max "
        f"{lat.get('max', float('nan')):.0f}; per-second median slope "
        f"{report['median_slope_us_per_s']:+.1f} us/s; unanswered runs "
        f"{report['unanswered_runs']} (longest {report['longest_unanswered_run']}); stale "
        f"zeros {report['stale_zeros']}; planner CPU "
        f"{report['planner_cpu_percent']:.1f} %, probe CPU {report['probe_cpu_percent']:.1f} %;"
        f" planner RSS {report['planner_rss_kib']['start']} -> "
        f"{report['planner_rss_kib']['end']} KiB; commands ok {report['commands_ok']}; "
        f"load {report['load_average']}\n")


def main(argv: Optional[List[str]] = None) -> int:
    """Run the measurement; a summary on stderr and, with --json, JSON on stdout."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--rate', type=float, default=1000.0, help='pose rate [Hz]')
    parser.add_argument('--seconds', type=float, default=60.0, help='measured duration [s]')
    parser.add_argument('--warmup', type=float, default=1.0, help='[s]')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    report = measure(args.rate, args.seconds, args.warmup,
                     log=lambda text: sys.stderr.write(text + '\n'))
    report['benchmark'] = 'load_1khz'
    print_summary(report)
    if args.json:
        print(json.dumps(report, indent=2))
    return 0 if report['exit_codes']['planner_node'] == 0 and report['commands_ok'] else 1


if __name__ == '__main__':
    raise SystemExit(main())

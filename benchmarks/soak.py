"""
Soak: the whole loop for a long time, resident memory of every process sampled.

``python -m benchmarks.soak [--minutes 30] [--sample-period 10] [--warmup 60]
[--no-recorder] [--out DIR] [--json]``

``sim_robot_node`` (fixed_local_minima, 100 Hz, wall time), ``planner_node`` (RI-APF, the
scenario's obstacles from the sim) and ``recorder_node`` (every loop topic) run as separate
processes, as a user would start them.  A driver node sends the goal (5, 2), waits for the
planner's GOAL_REACHED, sends the start (0, 2), and so on, back and forth, until the time is up;
a leg that takes longer than ``--leg-timeout`` is counted and the next goal goes out anyway.
``--namespace NS`` runs every node in ``/NS`` (a soak sharing a DDS domain then stays out of
other work's topics).
Every ``--sample-period`` the driver reads ``VmRSS`` from ``/proc/<pid>/status`` and
``utime + stime`` from ``/proc/<pid>/stat`` of each process.

Reported per process: RSS at the first sample after the warm-up, at the end, the maximum, and
the least-squares slope of RSS over the samples after the warm-up [KiB/min]; CPU use [%]; plus
legs completed, legs timed out, the bag's size and message count.  The warm-up excludes start-up
growth (imports, DDS discovery, allocator pools, the planner's ``~/path`` filling to its cap).
Exit code 0 when every process stayed alive and exited 0, 1 otherwise.  DDS stays on loopback
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` is set here if unset).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np
from ripf_nav.core.simulation.bench_runs import machine_info

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

GOALS = ((5.0, 2.0), (0.0, 2.0))   #: fixed_local_minima's goal and start [m]
GOAL_RESEND_PERIOD = 2.0           #: re-send a goal until the planner is NAVIGATING [s]
STOP_TIMEOUT = 15.0                #: per process [s]
CLOCK_TICKS = os.sysconf('SC_CLK_TCK')


# ---------------------------------------------------------------------- /proc readers

def rss_kib(pid: int) -> Optional[int]:
    """Return the RSS of ``pid`` [KiB] (``VmRSS`` in ``/proc/<pid>/status``); None if gone."""
    try:
        with open(f'/proc/{pid}/status') as status:
            for line in status:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1])
    except (FileNotFoundError, ProcessLookupError):
        return None
    return None


def cpu_seconds(pid: int) -> Optional[float]:
    """Return the user + system CPU time of ``pid`` [s] (``/proc/<pid>/stat`` fields 14, 15)."""
    try:
        with open(f'/proc/{pid}/stat') as stat:
            text = stat.read()
    except (FileNotFoundError, ProcessLookupError):
        return None
    fields = text[text.rindex(')') + 2:].split()   # the command name may contain spaces
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def load_average() -> List[float]:
    """Return the 1, 5 and 15 minute load averages of the machine."""
    with open('/proc/loadavg') as loadavg:
        return [float(v) for v in loadavg.read().split()[:3]]


def machine() -> dict:
    """Describe the machine a benchmark ran on."""
    return {**machine_info(), 'date': time.strftime('%Y-%m-%d')}


def rss_slope_kib_per_min(times: Sequence[float], rss: Sequence[float]) -> float:
    """Return the least-squares slope of RSS over time [KiB/min] (0 for < 2 samples)."""
    if len(times) < 2:
        return 0.0
    slope, _ = np.polyfit(np.asarray(times, float), np.asarray(rss, float), 1)
    return float(slope * 60.0)


def executable(name: str) -> str:
    """Return the console script beside this interpreter (pip/editable) or on PATH (colcon)."""
    candidate = Path(sys.executable).parent / name
    return str(candidate) if candidate.exists() else name


def start_process(command: List[str], log_path: Path) -> subprocess.Popen:
    """Start ``command`` with the whole environment; output to ``log_path``."""
    with open(log_path, 'w') as log_file:
        return subprocess.Popen(command, stdout=log_file, stderr=subprocess.STDOUT,
                                env=dict(os.environ))


def stop_process(process: subprocess.Popen, sig: int = signal.SIGINT) -> int:
    """Signal one process we started and wait for it; SIGKILL after STOP_TIMEOUT."""
    if process.poll() is None:
        process.send_signal(sig)
    try:
        return process.wait(timeout=STOP_TIMEOUT)
    except subprocess.TimeoutExpired:
        process.kill()
        return process.wait()


# ---------------------------------------------------------------------- the soak

class Sampler:
    """RSS and CPU samples of named processes: ``samples[name] = [(t, rss_kib, cpu_s)]``."""

    def __init__(self, pids: Dict[str, int]) -> None:
        self.pids = pids
        self.samples: Dict[str, List[tuple]] = {name: [] for name in pids}
        self.t0 = time.monotonic()

    def sample(self) -> None:
        t = time.monotonic() - self.t0
        for name, pid in self.pids.items():
            rss, cpu = rss_kib(pid), cpu_seconds(pid)
            if rss is not None and cpu is not None:
                self.samples[name].append((t, rss, cpu))

    def summary(self, warmup: float) -> Dict[str, dict]:
        """Summarise each process: RSS at start (from ``warmup``), end, max, slope, and CPU."""
        report = {}
        for name, rows in self.samples.items():
            after = [row for row in rows if row[0] >= warmup] or rows[-1:]
            if not after:
                report[name] = {'samples': 0}
                continue
            times, rss, cpu = zip(*after)
            span = times[-1] - times[0]
            report[name] = {
                'samples': len(after),
                'rss_first_kib': rows[0][1],
                'rss_start_kib': rss[0], 'rss_end_kib': rss[-1], 'rss_max_kib': max(rss),
                'rss_growth_kib': rss[-1] - rss[0],
                'rss_slope_kib_per_min': round(rss_slope_kib_per_min(times, rss), 2),
                'cpu_percent': round(100.0 * (cpu[-1] - cpu[0]) / span, 1) if span > 0
                else None,
            }
        return report


def run_soak(seconds: float, sample_period: float = 10.0, warmup: float = 60.0,
             record: bool = True, out: Optional[Path] = None, leg_timeout: float = 120.0,
             namespace: str = '', log: Callable[[str], None] = lambda text: None) -> dict:
    """
    Run the loop for ``seconds`` (after start-up), sampling every ``sample_period``.

    Parameters
    ----------
    seconds : float
        Soak duration from the first goal on [s] (wall).
    sample_period : float
        RSS/CPU sampling period [s].
    warmup : float
        Samples before this time [s since the first goal] are excluded from start and slope.
    record : bool
        Run ``recorder_node`` too (bag in ``out/bag``).
    out : pathlib.Path, optional
        Directory for node logs and the bag; a temporary one (deleted) when None.
    leg_timeout : float
        A leg not reaching GOAL_REACHED within this time [s] counts as timed out.
    namespace : str
        Run every node (and the driver) in this namespace ('' = the root), so that a soak
        sharing a DDS domain with other work stays out of its topics.
    log : callable
        Progress messages.

    Returns
    -------
    dict
        ``processes`` (see :meth:`Sampler.summary`), ``legs_completed``, ``legs_timed_out``,
        ``leg_seconds`` (median), ``exit_codes``, ``alive`` (all ran to the end), ``bag``.

    """
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from ripf_nav.ros import conversions
    from ripf_nav.ros.qos import COMMAND_QOS, GOAL_QOS

    temporary = out is None
    out = Path(tempfile.mkdtemp(prefix='ripf_soak_')) if temporary else Path(out)
    out.mkdir(parents=True, exist_ok=True)
    bag = out / 'bag'
    processes: Dict[str, subprocess.Popen] = {}
    ns_args = ['-r', f'__ns:=/{namespace.strip("/")}'] if namespace.strip('/') else []
    if record:
        if bag.exists():
            raise FileExistsError(f'{bag} exists')
        processes['recorder_node'] = start_process(
            [executable('recorder_node'), '--ros-args', *ns_args, '-p', f'output:={bag}'],
            out / 'recorder_node.log')
    processes['sim_robot_node'] = start_process(
        [executable('sim_robot_node'), '--ros-args', *ns_args,
         '-p', 'scenario:=fixed_local_minima'],
        out / 'sim_robot_node.log')
    processes['planner_node'] = start_process(
        [executable('planner_node'), '--ros-args', *ns_args], out / 'planner_node.log')
    context = rclpy.Context()
    rclpy.init(context=context, args=[])
    node = Node('ripf_soak_driver', context=context, namespace='/' + namespace.strip('/'))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    states: List[str] = []

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == 'ripf_planner: navigation':
                states.append(status.message)

    node.create_subscription(DiagnosticArray, 'diagnostics', on_diagnostics, COMMAND_QOS)
    goal_pub = node.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
    sampler = Sampler({name: p.pid for name, p in processes.items()})
    legs, timed_out, leg_times = 0, 0, []
    alive = True
    try:
        deadline = time.monotonic() + 60.0
        subscribers = 2 if record else 1
        while not (goal_pub.get_subscription_count() >= subscribers
                   and node.count_subscribers('pose') >= subscribers
                   and node.count_subscribers('cmd_vel') >= subscribers
                   and node.count_publishers('pose') >= 1):
            if time.monotonic() > deadline or any(p.poll() is not None
                                                  for p in processes.values()):
                raise RuntimeError(f'nodes did not come up: see the logs in {out}')
            executor.spin_once(timeout_sec=0.05)
        log('nodes matched; soaking')
        sampler.t0 = time.monotonic()
        end = sampler.t0 + seconds
        next_sample = sampler.t0
        target, leg_start, last_sent, navigating = 0, time.monotonic(), -1e9, False
        while True:
            now = time.monotonic()
            if now >= next_sample:
                sampler.sample()
                next_sample += sample_period
                rows = sampler.samples['planner_node']
                if rows:
                    log(f't {rows[-1][0]:7.1f} s  legs {legs}  RSS ' + '  '.join(
                        f'{name} {s[-1][1] / 1024:.1f} MiB'
                        for name, s in sampler.samples.items() if s))
            if now >= end:
                break
            if any(p.poll() is not None for p in processes.values()):
                alive = False
                log('a node process exited early')
                break
            seen, states[:] = list(states), []
            for state in seen:
                if state == 'NAVIGATING':
                    navigating = True
                elif state == 'GOAL_REACHED' and navigating:
                    legs += 1
                    leg_times.append(now - leg_start)
                    target, leg_start, last_sent, navigating = 1 - target, now, -1e9, False
                    break
            if now - leg_start > leg_timeout:
                timed_out += 1
                target, leg_start, last_sent, navigating = 1 - target, now, -1e9, False
            if not navigating and now - last_sent > GOAL_RESEND_PERIOD:
                x, y = GOALS[target]
                goal_pub.publish(conversions.pose_to_msg(x, y, 0.0, time.time(), 'world'))
                last_sent = now
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        codes = {name: stop_process(processes[name])
                 for name in ('planner_node', 'sim_robot_node', 'recorder_node')
                 if name in processes}
    report = {
        'benchmark': 'soak', 'seconds': seconds, 'sample_period_s': sample_period,
        'warmup_s': warmup, 'processes': sampler.summary(warmup),
        'legs_completed': legs, 'legs_timed_out': timed_out,
        'leg_seconds_median': round(float(np.median(leg_times)), 2) if leg_times else None,
        'exit_codes': codes, 'alive': alive, 'load_average': load_average(),
        'machine': machine(),
    }
    if record:
        report['bag'] = bag_summary(bag)
    if temporary:
        shutil.rmtree(out, ignore_errors=True)
    return report


def bag_summary(bag: Path) -> dict:
    """Return the size [bytes] and message count of a finished bag (its ``metadata.yaml``)."""
    import yaml
    size = sum(f.stat().st_size for f in bag.glob('*') if f.is_file()) if bag.exists() else 0
    try:
        meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
        count = meta['rosbag2_bagfile_information']['message_count']
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        count = None
    return {'bytes': size, 'message_count': count}


def main(argv: Optional[List[str]] = None) -> int:
    """Run the soak; a table on stderr and, with --json, JSON on stdout."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--minutes', type=float, default=30.0)
    parser.add_argument('--sample-period', type=float, default=10.0, help='[s]')
    parser.add_argument('--warmup', type=float, default=60.0, help='[s]')
    parser.add_argument('--leg-timeout', type=float, default=120.0, help='[s]')
    parser.add_argument('--no-recorder', action='store_true')
    parser.add_argument('--namespace', default='', help='run every node in this namespace')
    parser.add_argument('--out', type=Path, help='keep node logs and the bag here')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    report = run_soak(args.minutes * 60.0, args.sample_period, args.warmup,
                      record=not args.no_recorder, out=args.out, leg_timeout=args.leg_timeout,
                      namespace=args.namespace, log=lambda text: sys.stderr.write(text + '\n'))
    for name, row in report['processes'].items():
        if row.get('samples'):
            sys.stderr.write(
                f"{name:<15} RSS start {row['rss_start_kib'] / 1024:7.1f} MiB  end "
                f"{row['rss_end_kib'] / 1024:7.1f} MiB  max {row['rss_max_kib'] / 1024:7.1f} "
                f"MiB  slope {row['rss_slope_kib_per_min']:8.2f} KiB/min  CPU "
                f"{row['cpu_percent']} %\n")
    sys.stderr.write(f"legs completed {report['legs_completed']}, timed out "
                     f"{report['legs_timed_out']}, exit codes {report['exit_codes']}\n")
    if args.json:
        print(json.dumps(report, indent=2))
    ok = report['alive'] and all(code == 0 for code in report['exit_codes'].values())
    return 0 if ok else 1


if __name__ == '__main__':
    raise SystemExit(main())

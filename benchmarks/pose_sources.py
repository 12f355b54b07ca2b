"""
The loop over DDS with each pose source, with and without odometry drift, as ``ripf-nav demo``.

``python -m benchmarks.pose_sources [--scenario S ...] [--source P ...] [--drift D ...]
[--obstacles markers|scan ...] [--speed X] [--timeout S] [--out DIR] [--json]`` (16 demos by
default, about 40 min at load 10 on 2 cores: ward's take 2-5 min each)

Defaults: scenarios ``fixed_local_minima`` and ``ward``; sources ``pose``, ``odometry`` and
``amcl``; drifts 0 and 0.001 (the sim's documented ``odom_drift``, a guess at 1-2 % of the
distance); obstacles ``markers`` for every source, and ``scan`` too for ``odometry`` (its
recipe: under drift the known obstacles, placed in odom at the start, slide against the real
ones, and scan circles would not be matched with them).  Each run is
``ripf-nav demo --scenario S --set pose_source=P --sim-set odom_drift=D [--obstacles scan]
--speed X --timeout S --json`` (sim, planner and recorder as processes; with ``amcl`` the sim
publishes ``amcl_pose``), then ``ripf-nav replay BAG --check``.

Reported per run, from the bag read with mcap-ros2-support (not the package's reader) and the
sim's diagnostics: the outcome; the goal error, the true final position's (``/pose``, motion
capture, scenario frame) distance to the scenario's goal; the odometry error at the end, the
distance between the last ``/odom`` placed by the start pose (odom's origin) and the true pose
of the same stamp; the sim's smallest body clearance (every tick, the true world); the simulated
and wall times; whether the bag replays.  Prints a table on stderr and, with ``--json``, one
JSON document.  Not a test: exit 0 when every run on ``fixed_local_minima`` reached its goal
and replayed (``ward`` may time out; its rows are reported as they are).
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import sys
import tempfile

from benchmarks.scan_demos import demo_report, replay_check
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from ripf_nav.core.simulation.bench_runs import machine_info
from ripf_nav.io.scenarios import load_scenario

DEFAULT_SCENARIOS = ('fixed_local_minima', 'ward')
DEFAULT_SOURCES = ('pose', 'odometry', 'amcl')
DEFAULT_DRIFTS = (0.0, 0.001)
#: the scenario every source must reach (ward may time out)
REQUIRED_SCENARIO = 'fixed_local_minima'


def run_demo(scenario: str, source: str, drift: float, obstacles: str, out: Path,
             speed: float, timeout: float):
    """Run one demo; return its JSON report with the wall time and the exit code."""
    return demo_report(['--scenario', scenario, '--set', f'pose_source={source}',
                        '--sim-set', f'odom_drift={drift:g}', '--obstacles', obstacles,
                        '--out', str(out), '--speed', str(speed), '--timeout', str(timeout)],
                       timeout / speed * 4.0 + 600.0)


def end_of_run(bag, start):
    """
    Return the last true pose (x, y), and how far the odometry had drifted from it then.

    The drift: the last ``/odom`` with a ``/pose`` of the same stamp, placed by the start pose
    ``s0 + R(yaw0) p`` (odom's origin is the start pose), against that pose [m].
    """
    (mcap_file,) = list(Path(bag).glob('*.mcap'))
    truth, odometry = {}, []
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(topics=['/pose', '/odom']):
            stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            if channel.topic == '/pose':
                truth[stamp] = (msg.pose.position.x, msg.pose.position.y)
                last = truth[stamp]
            else:
                odometry.append((stamp, msg.pose.pose.position.x, msg.pose.pose.position.y))
    c, s = math.cos(start[2]), math.sin(start[2])
    drift = None
    for stamp, x, y in reversed(odometry):
        if stamp in truth:
            tx, ty = truth[stamp]
            drift = math.hypot(start[0] + c * x - s * y - tx, start[1] + s * x + c * y - ty)
            break
    return (last if truth else None), drift


def main(argv=None) -> int:
    """Run the demos, judge them from their bags, print a table and JSON."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--scenario', action='append', dest='scenarios')
    parser.add_argument('--source', action='append', dest='sources',
                        choices=DEFAULT_SOURCES)
    parser.add_argument('--drift', action='append', dest='drifts', type=float)
    parser.add_argument('--obstacles', action='append', choices=('markers', 'scan'),
                        help='obstacle sources for every source (default: markers, and scan '
                        'for odometry)')
    parser.add_argument('--speed', type=float, default=3.0)
    parser.add_argument('--timeout', type=float, default=240.0,
                        help='simulated seconds per demo (default: 240, as for the README '
                        'figure, whose ward demo took 150 s; the demo default, 120, times '
                        'ward out)')
    parser.add_argument('--out', type=Path, help='keep the runs here (default: a temp dir)')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    runs = []
    for scenario in args.scenarios or DEFAULT_SCENARIOS:
        for source in args.sources or DEFAULT_SOURCES:
            kinds = args.obstacles or (['markers', 'scan'] if source == 'odometry'
                                       else ['markers'])
            for obstacles in kinds:
                for drift in (args.drifts if args.drifts is not None else DEFAULT_DRIFTS):
                    runs.append((scenario, source, obstacles, drift))
    rows = []
    sys.stderr.write(f"{'scenario':18s} {'source':8s} {'obst':7s} {'drift':>6s} "
                     f"{'outcome':8s} {'goal_err':>8s} {'odom_err':>8s} {'clear':>6s} "
                     f"{'sim_s':>6s} {'wall_s':>6s} replays\n")
    with tempfile.TemporaryDirectory() as tmp:
        root = args.out or Path(tmp)
        for scenario, source, obstacles, drift in runs:
            name = f'{scenario}_{source}_{obstacles}_drift{drift:g}'
            report = run_demo(scenario, source, drift, obstacles, root / name, args.speed,
                              args.timeout)
            row = {'scenario': scenario, 'pose_source': source, 'obstacles': obstacles,
                   'odom_drift': drift, 'outcome': report.get('outcome'),
                   'exit_code': report['exit_code'], 'wall_s': round(report['wall_s'], 1),
                   'sim_time_s': report.get('sim_time_s'),
                   'min_clearance_m': report.get('min_clearance_m'),
                   'collision_moving': report.get('collision_moving'),
                   'goal_error_m': None, 'odom_error_m': None, 'replays': False,
                   'replay_summary': '', 'bag': report.get('bag')}
            if report.get('bag') and Path(report['bag']).exists():
                start = load_scenario(scenario).start
                final, drifted = end_of_run(report['bag'], start)
                goal = load_scenario(scenario).goal
                if final is not None:
                    row['goal_error_m'] = round(math.hypot(final[0] - goal[0],
                                                           final[1] - goal[1]), 4)
                row['odom_error_m'] = None if drifted is None else round(drifted, 4)
                row.update(replay_check(report['bag']))
            rows.append(row)

            def text(value, digits=3):
                return '-' if value is None else f'{value:.{digits}f}'
            sys.stderr.write(
                f'{scenario:18s} {source:8s} {obstacles:7s} {drift:6g} '
                f"{row['outcome']!s:8s} {text(row['goal_error_m']):>8s} "
                f"{text(row['odom_error_m']):>8s} {text(row['min_clearance_m']):>6s} "
                f"{text(row['sim_time_s'], 1):>6s} {row['wall_s']:6.1f} {row['replays']}\n")
            sys.stderr.flush()
    if args.json:
        print(json.dumps({'benchmark': 'pose_sources', 'speed': args.speed,
                          'timeout': args.timeout, 'rows': rows, 'machine': machine_info()},
                         indent=2))
    required = [row for row in rows if row['scenario'] == REQUIRED_SCENARIO]
    ok = all(row['outcome'] == 'success' and row['replays'] for row in required)
    return 0 if ok else 1


if __name__ == '__main__':
    raise SystemExit(main())

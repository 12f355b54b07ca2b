"""
The loop over DDS with the planner seeing only the LiDAR, run as ``ripf-nav demo`` runs it.

``python -m benchmarks.scan_demos [--scenario S ...] [--seeds K] [--speed X] [--timeout S]
[--sim-set NAME=VALUE ...] [--out DIR] [--json]`` (default scenarios: ``fixed_local_minima`` and
``crossing``; issue 18's check: ``--scenario ward --seeds 5``; ``--timeout`` is the demo's, in
simulated seconds, its own default when not given: the markers ward demo takes 150 s)

Each scenario runs ``ripf-nav demo --scenario S --obstacles scan --speed X --json``: sim,
planner (``use_scan``, its ``obstacles`` topic unconnected) and recorder as processes.  A run
passes when the demo says ``success`` and the bag, read with mcap-ros2-support (not the
package's reader), shows the Burger's footprint clear of every obstacle: each recorded pose
against every obstacle where the sim's ``obstacles`` message (10 Hz, its header stamp) put it
then, interpolated in time (:func:`min_clearance`), and the bag replays exactly
(``ripf-nav replay BAG --check``).  ``--seeds K`` runs each scenario with the sim's seeds
0 .. K-1 (its pose noise, disturbance and scan noise).  Prints one line per run and, with
``--json``, one JSON document; exit 0 when every run passed.

``test/test_scan_loop.py`` runs ``crossing`` in CI (a person walks across the route); the
``fixed_local_minima`` run (35 s simulated, 35-60 s of wall time at ``--speed 3``) moved here
(issue 17: long runs belong in benchmarks); ``plan --obstacles scan`` covers that map offline
(``test_scenarios_moving.py``).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time
from typing import Optional

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
from ripf_nav.core.simulation.bench_runs import machine_info

#: [m] the planner's default robot_radius (the Burger's footprint)
ROBOT_RADIUS = 0.105
DEFAULT_SCENARIOS = ('fixed_local_minima', 'crossing')


def recorded(bag):
    """Return the poses ``(T, 3)`` (t, x, y) and obstacle lists [(t, {key: (x, y, r)})]."""
    (mcap_file,) = list(Path(bag).glob('*.mcap'))
    poses, lists = [], []
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(topics=['/pose', '/obstacles']):
            if channel.topic == '/pose':
                stamp = msg.header.stamp
                poses.append((stamp.sec + stamp.nanosec * 1e-9, msg.pose.position.x,
                              msg.pose.position.y))
            elif msg.markers:
                stamp = msg.markers[0].header.stamp
                lists.append((stamp.sec + stamp.nanosec * 1e-9,
                              {f'{m.ns}/{m.id}': (m.pose.position.x, m.pose.position.y,
                                                  m.scale.x / 2.0) for m in msg.markers}))
    return np.array(poses), lists


def min_clearance(poses, lists, robot_radius: float = ROBOT_RADIUS) -> float:
    """Smallest gap between the robot's footprint and any obstacle over the run [m]."""
    times = np.array([t for t, _ in lists])
    keys = sorted(set().union(*(obstacles for _, obstacles in lists)))
    worst = np.inf
    for key in keys:
        track = np.array([obstacles.get(key, (np.nan,) * 3) for _, obstacles in lists])
        known = ~np.isnan(track[:, 0])
        x = np.interp(poses[:, 0], times[known], track[known, 0])
        y = np.interp(poses[:, 0], times[known], track[known, 1])
        gap = np.hypot(poses[:, 1] - x, poses[:, 2] - y) - track[known, 2][0] - robot_radius
        worst = min(worst, float(gap.min()))
    return worst


def cli() -> str:
    """Return the ``ripf-nav`` console script beside this interpreter."""
    return str(Path(sys.executable).parent / 'ripf-nav')


def demo_report(arguments, timeout: float) -> dict:
    """Run ``ripf-nav demo ARGUMENTS --json``; its JSON report, the exit code and the wall time."""
    started = time.perf_counter()
    # its own process group: on a timeout the demo's nodes stop with it (SIGINT, as Ctrl-C,
    # then SIGKILL), so the next run does not share the domain with them
    demo = subprocess.Popen([cli(), 'demo', *arguments, '--json'], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ),
                            start_new_session=True)
    try:
        stdout, stderr = demo.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:                 # a row of its own, the others kept
        for sig in (signal.SIGINT, signal.SIGKILL):
            try:
                os.killpg(demo.pid, sig)
                demo.communicate(timeout=15.0)
                break
            except ProcessLookupError:
                break
            except subprocess.TimeoutExpired:
                continue
        return {'outcome': 'wall timeout', 'exit_code': None,
                'wall_s': time.perf_counter() - started}
    result = subprocess.CompletedProcess(demo.args, demo.returncode, stdout, stderr)
    wall = time.perf_counter() - started
    try:
        report = json.loads(result.stdout)
    except json.JSONDecodeError:
        report = {'outcome': 'no report', 'stderr': result.stderr[-2000:]}
    return {**report, 'exit_code': result.returncode, 'wall_s': wall}


def run_demo(scenario: str, out: Path, speed: float, sim_set=(), timeout: float = 400.0,
             sim_timeout: Optional[float] = None):
    """
    Run one scan-only demo; return its JSON report with the wall time and the exit code.

    ``timeout`` bounds the wall time [s]; ``sim_timeout`` is the demo's ``--timeout`` (None:
    its default).
    """
    arguments = ['--scenario', scenario, '--obstacles', 'scan', '--out', str(out),
                 '--speed', str(speed)]
    if sim_timeout is not None:
        arguments += ['--timeout', str(sim_timeout)]
    for setting in sim_set:
        arguments += ['--sim-set', setting]
    return demo_report(arguments, timeout)


def replay_check(bag) -> dict:
    """Return ``ripf-nav replay BAG --check``'s verdict and its summary line."""
    result = subprocess.run([cli(), 'replay', str(bag), '--check'], capture_output=True,
                            text=True, env=dict(os.environ))
    lines = (result.stdout + result.stderr).strip().splitlines()
    summary = next((line for line in lines if 'recorded commands matched' in line),
                   lines[-1] if lines else '')
    return {'replays': result.returncode == 0, 'replay_summary': summary}


def main(argv=None) -> int:
    """Run each scenario's scan-only demo, judge it from its bag, print lines and JSON."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--scenario', action='append', dest='scenarios')
    parser.add_argument('--seeds', type=int, default=0,
                        help='run each scenario with sim seeds 0 .. K-1 (0: the default seed)')
    parser.add_argument('--speed', type=float, default=3.0)
    parser.add_argument('--timeout', type=float, help="the demo's --timeout [simulated s]")
    parser.add_argument('--sim-set', action='append', default=[], metavar='NAME=VALUE')
    parser.add_argument('--out', type=Path)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    scenarios = args.scenarios or list(DEFAULT_SCENARIOS)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        root = args.out or Path(tmp)
        runs = [(scenario, seed) for scenario in scenarios
                for seed in (range(args.seeds) if args.seeds else [None])]
        for scenario, seed in runs:
            settings = list(args.sim_set) + ([] if seed is None else [f'seed={seed}'])
            name = scenario if seed is None else f'{scenario}_seed{seed}'
            wall = 400.0 if args.timeout is None else 3.0 * args.timeout / args.speed + 120.0
            report = run_demo(scenario, root / name, args.speed, settings, wall, args.timeout)
            clearance, replayed = None, False
            if report.get('bag'):
                poses, lists = recorded(report['bag'])
                clearance = min_clearance(poses, lists) if lists and len(poses) else None
                replayed = replay_check(report['bag'])['replays']
            ok = (report['exit_code'] == 0 and report.get('outcome') == 'success'
                  and clearance is not None and clearance > 0.0 and replayed)
            rows.append({'scenario': scenario, 'seed': seed, 'outcome': report.get('outcome'),
                         'exit_code': report['exit_code'], 'wall_s': round(report['wall_s'], 2),
                         'min_clearance_m': clearance,
                         'sim_min_clearance_m': report.get('min_clearance_m'),
                         'replays': replayed, 'passed': ok})
            sys.stderr.write(f"{name:22s} {report.get('outcome')!s:10s} exit "
                             f"{report['exit_code']!s} wall {report['wall_s']:6.1f} s clearance "
                             f'{clearance if clearance is None else round(clearance, 3)} m '
                             f'replays {replayed} ' + ('PASS\n' if ok else 'FAIL\n'))
    if args.json:
        print(json.dumps({'benchmark': 'scan_demos', 'speed': args.speed, 'rows': rows,
                          'machine': machine_info()}, indent=2))
    return 0 if all(row['passed'] for row in rows) else 1


if __name__ == '__main__':
    raise SystemExit(main())

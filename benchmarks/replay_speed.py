"""
Replay speed against real time: recorded seconds replayed per wall second.

``python -m benchmarks.replay_speed [BAG] [--repeat N] [--json] [--beside REV [--rounds K]]``
(default bag: ``bags/fixed_local_minima_ri_apf``).  Reports the whole ``replay()`` (bag read
through mcap's reader, CDR decoding, NavigationSession, comparison) and its read-and-decode
part: the first call in the process (cold: rosbags compiles its deserialisers), the median of
the later ones in wall time and in this process's CPU time (the CPU figure moves less when other
work shares the machine; the load average is in ``machine``), and once the whole
``ripf-nav replay BAG --check`` command in a fresh process (interpreter and imports included).

``--beside REV``: the same benchmark of git revision REV (its code, its copy of the bag, from
``git archive``) and of this tree, each in a fresh process, in turn, ``--rounds`` times; prints
the median of the rounds for both and, with ``--json``, every round.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

import numpy as np
from ripf_nav.core.simulation.bench_runs import machine_info
from ripf_nav.tools.replay import read_events, replay

DEFAULT_BAG = Path(__file__).resolve().parents[1] / 'bags' / 'fixed_local_minima_ri_apf'


def _timed(function, *args):
    """Call ``function`` once and return (result, wall [s], CPU [s])."""
    wall, cpu = time.perf_counter(), time.process_time()
    result = function(*args)
    return result, time.perf_counter() - wall, time.process_time() - cpu


def beside(revision: str, bag: Path, repeat: int, rounds: int) -> dict:
    """Run this benchmark for ``revision`` and this tree in turn; per side, every round's JSON."""
    repo = Path(__file__).resolve().parents[1]
    relative = bag.resolve().relative_to(repo)
    sides = {'beside': None, 'this': repo}
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(f'git -C {repo} archive {revision} ripf_nav benchmarks {relative} '
                       f'| tar -x -C {tmp}', shell=True, check=True)
        sides['beside'] = Path(tmp)
        runs = {side: [] for side in sides}
        for _ in range(rounds):
            for side, root in sides.items():
                out = subprocess.run(
                    [sys.executable, '-m', 'benchmarks.replay_speed', str(root / relative),
                     '--repeat', str(repeat), '--json'], cwd=root, capture_output=True,
                    text=True, check=True, env=dict(os.environ, PYTHONPATH=str(root)))
                runs[side].append(json.loads(out.stdout))
                sys.stderr.write(f'{side:6s} {out.stderr}')
    return runs


def main(argv=None) -> int:
    """Time replay of one bag ``repeat`` times; print the median."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('bag', nargs='?', default=str(DEFAULT_BAG))
    parser.add_argument('--repeat', type=int, default=5)
    parser.add_argument('--json', action='store_true')
    parser.add_argument('--beside', metavar='REV', help='time git revision REV in turn too')
    parser.add_argument('--rounds', type=int, default=3)
    args = parser.parse_args(argv)
    if args.beside:
        runs = beside(args.beside, Path(args.bag), args.repeat, args.rounds)
        summary = {side: {key: float(np.median([r[key] for r in rounds])) for key in (
            'wall_s', 'cpu_s', 'read_and_decode_s', 'speed_vs_real_time', 'cli_wall_s')}
            for side, rounds in runs.items()}
        for side, values in summary.items():
            sys.stderr.write(f"{side} ({args.beside if side == 'beside' else 'this tree'}): "
                             f"median of {args.rounds} rounds: replay {values['wall_s']:.3f} s "
                             f"= {values['speed_vs_real_time']:.0f}x real time, read+decode "
                             f"{values['read_and_decode_s']:.3f} s, CPU {values['cpu_s']:.3f} s,"
                             f" ripf-nav replay --check {values['cli_wall_s']:.2f} s\n")
        if args.json:
            print(json.dumps({'benchmark': 'replay_speed', 'beside': args.beside,
                              'median_of_rounds': summary, 'rounds': runs}, indent=2))
        return 0
    load_before = os.getloadavg()[0] if hasattr(os, 'getloadavg') else None
    report, cold, _ = _timed(replay, args.bag)
    read_wall, read_cpu, total_wall, total_cpu = [], [], [], []
    for _ in range(args.repeat):
        _, wall, cpu = _timed(read_events, Path(args.bag))
        read_wall.append(wall)
        read_cpu.append(cpu)
        report, wall, cpu = _timed(replay, args.bag)
        total_wall.append(wall)
        total_cpu.append(cpu)
    wall, cpu = float(np.median(total_wall)), float(np.median(total_cpu))
    start = time.perf_counter()
    command = subprocess.run([str(Path(sys.executable).parent / 'ripf-nav'), 'replay', args.bag,
                              '--check'], env=dict(os.environ), capture_output=True, check=False)
    cli_wall = time.perf_counter() - start
    result = {
        'benchmark': 'replay_speed', 'bag': args.bag, 'recorded_s': report.duration_s,
        'poses': report.inputs.get('pose', 0), 'commands': report.commands_recorded,
        'ok': report.ok, 'wall_s': wall, 'cpu_s': cpu,
        'read_and_decode_s': float(np.median(read_wall)),
        'read_and_decode_cpu_s': float(np.median(read_cpu)),
        'speed_vs_real_time': report.duration_s / wall,
        'speed_vs_real_time_cpu': report.duration_s / cpu,
        'first_call_s': cold, 'cli_wall_s': cli_wall, 'cli_exit_code': command.returncode,
        'cli_speed_vs_real_time': report.duration_s / cli_wall,
        'load_average_1min_before': load_before, 'machine': machine_info()}
    sys.stderr.write(f"replay of {result['recorded_s']:.1f} s ({result['poses']} poses): "
                     f'{wall:.3f} s wall, {cpu:.3f} s CPU (read+decode '
                     f"{result['read_and_decode_s']:.3f} s wall, "
                     f"{result['read_and_decode_cpu_s']:.3f} s CPU) = "
                     f"{result['speed_vs_real_time']:.0f}x real time "
                     f"({result['speed_vs_real_time_cpu']:.0f}x by CPU time); first call "
                     f'{cold:.3f} s; ripf-nav replay --check in a new process {cli_wall:.2f} s '
                     f"(exit {command.returncode}) = {result['cli_speed_vs_real_time']:.0f}x; "
                     f'load {load_before}\n')
    if args.json:
        print(json.dumps(result, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

"""
The deployment configuration as one bench: scan + dynamics, batched, beside today's loop.

``python -m benchmarks.deployment_bench [--scenario ward] [--trials 200] [--workers 2]
[--loop-trials 10] [--seed 0] [--method ri-apf] [--max-cycles N] [--json]``

Two runs of the same seeded jittered variations, in this order, in one process tree:

* ``batched``: ``ripf-nav bench --model dynamics --obstacles scan`` as the CLI runs it
  (:func:`ripf_nav.core.simulation.bench_runs.run_world_methods`: every trial of a worker's
  chunk in one batch, the LiDAR, the tracker and the dynamics vectorised over the trials),
  ``--trials`` variations split over ``--workers`` processes;
* ``loop``: today's per-trial loop on the first ``--loop-trials`` variations, one trial at a
  time in this process (one ``ScanSensor`` and one ``DynamicsMotion`` per trial, as
  ``benchmarks/moving_scenarios.py`` runs scan and dynamics trials), with the same LiDAR
  streams, its wall time scaled to ``--trials``.

The loop's trials must equal the batched run's first trials in every field (the batched run is
the same computation); the script says whether they do.  Printed: wall times, the speed-up,
cycles run, the row of the batched run, and the machine with its load and an empty 10^6 Python
loop (``python_loop_1e6_ms``, the yardstick the other benchmarks print) before and after: this
VM's speed swings by a fifth within the hour, so compare runs by it, or interleave them.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from typing import Any, Dict, List, Optional

from benchmarks.planner_cycle import python_speed_ms
import numpy as np
from ripf_nav.core.simulation.bench_runs import (BenchSetup, concatenate_runs,
                                                 dynamics_motion_factory, lidar_seed,
                                                 machine_info, RUN_FIELDS, run_world_methods,
                                                 world_bench_report, world_variations)
from ripf_nav.core.simulation.offline_loop import simulate
from ripf_nav.core.simulation.scan_sensor import ScanSensor
from ripf_nav.core.simulation.world import WorldBatch
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario


def todays_loop(setup: BenchSetup, trials: int) -> Any:
    """Run the first ``trials`` variations one at a time, as before the batched bench."""
    scenario, (params,) = setup.scenario, setup.params
    start = np.asarray(scenario.start, float)
    goal = np.asarray(scenario.goal, float)
    parts = []
    for i, world in enumerate(world_variations(scenario, trials, setup.seed)):
        parts.append(simulate(start[None], goal[None], None, None, params, setup.sim,
                              motion=dynamics_motion_factory(start, params, setup.sim),
                              world=WorldBatch([world]),
                              sensor=ScanSensor(world, seed=lidar_seed(setup.seed, i))))
    return concatenate_runs(parts)


def same_trials(batched: Any, loop: Any) -> bool:
    """Whether the loop's trials equal the batched run's first trials in every field."""
    count = len(loop.outcome)
    return all(np.array_equal(getattr(batched, name)[:count], getattr(loop, name))
               for name in RUN_FIELDS if getattr(loop, name) is not None)


def main(argv: Optional[List[str]] = None) -> int:
    """Run both, print the comparison (stderr with ``--json``) and optionally JSON."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--scenario', default='ward')
    parser.add_argument('--trials', type=int, default=200)
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--loop-trials', type=int, default=10)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--method', default='ri-apf')
    parser.add_argument('--max-cycles', type=int, default=None,
                        help="cycle budget (default: the scenario's)")
    parser.add_argument('--json', action='store_true', help='print one JSON document')
    args = parser.parse_args(argv)
    if args.trials < 1 or args.workers < 1:
        parser.error('--trials and --workers must be at least 1')
    if not 1 <= args.loop_trials <= args.trials:
        parser.error(f'--loop-trials must be 1-{args.trials} (the loop checks the batched '
                     f'run: its trials are the first ones of it)')
    scenario = load_scenario(args.scenario)
    overrides: Dict[str, Any] = {'model': 'dynamics', 'method': args.method}
    if args.max_cycles is not None:
        overrides['max_cycles'] = args.max_cycles
    params, sim = effective_params(scenario, None, overrides)
    setup = BenchSetup(scenario, (args.method,), (params,), sim, args.trials, args.seed)
    human = sys.stderr if args.json else sys.stdout
    before = machine_info()
    loop_before = python_speed_ms()
    started = time.perf_counter()
    results, digest = run_world_methods(setup, obstacles='scan', workers=args.workers)
    batched_wall = time.perf_counter() - started
    batched = results[args.method]
    print(f'batched: {args.trials} trials, {args.workers} workers, {batched_wall:.1f} s '
          f'(load {os.getloadavg()[0]:.1f})', file=human, flush=True)
    loop_setup = dataclasses.replace(setup, trials=args.loop_trials)
    started = time.perf_counter()
    loop = todays_loop(loop_setup, args.loop_trials)
    loop_wall = time.perf_counter() - started
    scaled = loop_wall / args.loop_trials * args.trials
    equal = same_trials(batched, loop)
    row = world_bench_report(setup, results, digest, obstacles='scan')['results'][0]
    report = {
        'scenario': args.scenario, 'model': 'dynamics', 'obstacles': 'scan',
        'method': args.method, 'seed': args.seed, 'max_cycles': sim.max_cycles,
        'trials': args.trials, 'workers': args.workers,
        'batched_wall_s': round(batched_wall, 2),
        'cycles_run': int(batched.cycles.max()), 'cycles_mean': float(batched.cycles.mean()),
        'loop_trials': args.loop_trials, 'loop_wall_s': round(loop_wall, 2),
        'loop_s_per_trial': round(loop_wall / args.loop_trials, 3),
        'loop_scaled_wall_s': round(scaled, 1),
        'speedup_vs_loop_one_process': round(scaled / batched_wall, 1),
        'loop_trials_equal_batched': equal,
        'row': row, 'machine': before,
        'load_after_1_5_15min': [round(v, 2) for v in os.getloadavg()],
        'python_loop_1e6_ms': [loop_before, python_speed_ms()],
    }
    per_trial = report['loop_s_per_trial']
    print(f'loop: {args.loop_trials} trials one at a time, {loop_wall:.1f} s '
          f'({per_trial:.2f} s a trial; {scaled:.0f} s for {args.trials})', file=human)
    print(f"speed-up {report['speedup_vs_loop_one_process']}x; the loop's trials equal the "
          f"batched run's: {equal}; cycles run {report['cycles_run']} (mean "
          f"{report['cycles_mean']:.0f}); {row['success']} ok, {row['collision_moving']} "
          f"moving, {row['collision_stationary']} standing, {row['timeout']} timeouts",
          file=human)
    print('empty 10^6 loop {} / {} ms before / after'.format(*report['python_loop_1e6_ms']),
          file=human)
    if args.json:
        json.dump(report, sys.stdout, indent=2)
        sys.stdout.write('\n')
    return 0 if equal else 1


if __name__ == '__main__':
    sys.exit(main())

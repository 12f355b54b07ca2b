"""
How the batched Monte-Carlo kernel scales with trials and obstacles.

    python -m benchmarks.scaling [--trials 100,1000,10000] [--obstacles 30,300]
                                          [--method ri-apf] [--workers 1] [--json]

The random dense map of Table 1 (SPEC 8: 120 m x 120 m, R = 2 m, d* = 20 m, 3,000 cycles,
point model) with ``count`` obstacles, ``T`` maps from seed 0, one method, timed in this process
through :func:`ripf_nav.core.simulation.bench_runs.run_methods`.  A trial-step is one control cycle
of one running trial; finished trials leave the batch, so the cost follows the trial-steps.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import time
from typing import Dict, List, Optional

from benchmarks.planner_cycle import python_speed_ms
from ripf_nav.core.simulation.bench_runs import (bench_maps, BenchSetup, machine_info, run_methods,
                                                 with_random)
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario


def measure_one(trials: int, obstacles: int, method: str = 'ri-apf',
                workers: int = 1) -> Dict[str, object]:
    """Wall time and throughput of one (trials, obstacles) point."""
    scenario = with_random(load_scenario('random_dense'), count=obstacles)
    params, sim = effective_params(scenario, None, {'method': method})
    setup = BenchSetup(scenario, (method,), (params,), sim, trials, 0)
    t0 = time.perf_counter()
    maps = bench_maps(scenario, trials, 0)
    maps_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    results, _, _ = run_methods(setup, workers=workers, maps=maps)
    wall = time.perf_counter() - t0
    result = results[method]
    steps = int(result.cycles.sum())
    return {'trials': trials, 'obstacles': obstacles, 'method': method, 'workers': workers,
            'wall_s': round(wall, 3), 'map_generation_s': round(maps_s, 3),
            'trial_steps': steps, 'trial_steps_per_s': round(steps / wall),
            'us_per_trial_step': round(wall / steps * 1e6, 3),
            'cycles_run': int(result.cycles.max()),
            'ms_per_cycle': round(wall / max(int(result.cycles.max()), 1) * 1e3, 3),
            'success': int((result.outcome == 0).sum())}


def main(argv: Optional[List[str]] = None) -> int:
    """Command-line entry point; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--trials', default='100,1000,10000', help='comma-separated')
    parser.add_argument('--obstacles', default='30,300', help='comma-separated')
    parser.add_argument('--method', default='ri-apf',
                        choices=('tapf', 'rt-apf', 'ri-apf', 'i-apf'))
    parser.add_argument('--workers', type=int, default=1)
    parser.add_argument('--json', action='store_true', help='print one JSON document')
    args = parser.parse_args(argv)
    try:
        trials = [int(v) for v in args.trials.split(',')]
        obstacles = [int(v) for v in args.obstacles.split(',')]
    except ValueError:
        parser.error('--trials and --obstacles take comma-separated integers')
    if min(trials) < 1 or min(obstacles) < 0 or args.workers < 1:
        parser.error('--trials and --workers must be >= 1, --obstacles >= 0')
    rows = []
    for count in obstacles:
        for n in trials:
            row = measure_one(n, count, args.method, args.workers)
            rows.append(row)
            if not args.json:
                print(f"{row['trials']:>6} trials x {row['obstacles']:>4} obstacles: "
                      f"{row['wall_s']:8.2f} s, {row['trial_steps']:>10} trial-steps, "
                      f"{row['trial_steps_per_s']:>10,} per s ({row['us_per_trial_step']} us "
                      f"each, {row['ms_per_cycle']} ms per cycle), {row['success']} successes",
                      flush=True)
    if args.json:
        sys.stdout.write(json.dumps({'benchmark': 'scaling',
                                     'date': datetime.date.today().isoformat(),
                                     'results': rows,
                                     'python_loop_1e6_ms': python_speed_ms(),
                                     'machine': machine_info()},
                                    indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())

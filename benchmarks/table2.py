"""
Wall time of Table 2: TAPF, RT-APF and RI-APF on the 100 random dense maps (point model).

    python -m benchmarks.table2 [--repeats 5] [--workers 1,2] [--no-reference] [--json]

What ``ripf-nav bench`` computes, timed in this process: the three methods run as one batch of
300 trials in :func:`ripf_nav.core.simulation.bench_runs.run_methods` (maps drawn once with seed 0,
outside the timing; their cost is reported separately).  Throughput is trial-steps (one control
cycle of one running trial) per second.  The yardstick is the same table through
:func:`ripf_nav.core.simulation.offline_loop.simulate`, one method at a time: the same batched
kernel on every obstacle of every trial (plain numpy, no candidate list), timed in the same run;
``yardstick_ratio`` is bench / simulate wall time, so machine load cancels out.
``--no-reference`` skips it.
Target: under 1 s on the project's 2-core machine.
"""

from __future__ import annotations

import argparse
import datetime
import json
import statistics
import sys
import time
from typing import Dict, List, Optional

from benchmarks.planner_cycle import python_speed_ms
from ripf_nav.core.simulation.bench_runs import bench_maps, BenchSetup, machine_info, run_methods
from ripf_nav.core.simulation.offline_loop import simulate
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario

METHODS = ('tapf', 'rt-apf', 'ri-apf')
TARGET_S = 1.0


def measure(repeats: int = 5, workers=(1, 2), trials: int = 100, seed: int = 0,
            reference: bool = True) -> Dict[str, object]:
    """Time the Table 2 batch (and optionally simulate()); return the timings as a dict."""
    scenario = load_scenario('random_dense')
    params = tuple(effective_params(scenario, None, {'method': m})[0] for m in METHODS)
    sim = effective_params(scenario, None, {})[1]
    setup = BenchSetup(scenario, METHODS, params, sim, trials, seed)
    t0 = time.perf_counter()
    maps = bench_maps(scenario, trials, seed)
    maps_s = time.perf_counter() - t0
    rows = []
    counts = None
    for n in workers:
        walls = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            results, _, _ = run_methods(setup, workers=n, maps=maps)
            walls.append(time.perf_counter() - t0)
        steps = int(sum(r.cycles.sum() for r in results.values()))
        found = {m: int((r.outcome == 0).sum()) for m, r in results.items()}
        counts = counts or found
        assert found == counts, 'results must not depend on the worker count'
        rows.append({'workers': n, 'wall_s_min': round(min(walls), 4),
                     'wall_s_median': round(statistics.median(walls), 4),
                     'trial_steps': steps,
                     'trial_steps_per_s': round(steps / min(walls)),
                     'us_per_trial_step': round(min(walls) / steps * 1e6, 3)})
    out: Dict[str, object] = {
        'benchmark': 'table2', 'date': datetime.date.today().isoformat(),
        'trials': trials, 'methods': list(METHODS), 'repeats': repeats,
        'map_generation_s': round(maps_s, 4), 'successes': counts, 'results': rows,
        'target_s': TARGET_S,
        'target_met': any(r['wall_s_min'] < TARGET_S for r in rows),
        'python_loop_1e6_ms': python_speed_ms(), 'machine': machine_info()}
    if reference:
        start, goal, centres, radii = maps
        t0 = time.perf_counter()
        ref_counts = {}
        for p in params:
            result = simulate(start, goal, centres, radii, p, sim)
            ref_counts[p.method] = int((result.outcome == 0).sum())
        wall = time.perf_counter() - t0
        assert ref_counts == counts, 'simulate() and the bench kernel must agree'
        best = min(r['wall_s_min'] for r in rows)
        out['simulate_reference'] = {'wall_s': round(wall, 3),
                                     'speedup_of_bench': round(wall / best, 1),
                                     'yardstick_ratio': round(best / wall, 4)}
    return out


def main(argv: Optional[List[str]] = None) -> int:
    """Command-line entry point; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--repeats', type=int, default=5, help='timed runs per worker count')
    parser.add_argument('--workers', default='1,2',
                        help='comma-separated worker counts (default 1,2)')
    parser.add_argument('--no-reference', action='store_true',
                        help='skip the simulate() baseline (about 10 s)')
    parser.add_argument('--json', action='store_true', help='print one JSON document')
    args = parser.parse_args(argv)
    try:
        workers = tuple(int(w) for w in args.workers.split(','))
    except ValueError:
        parser.error(f'--workers {args.workers!r}: expected integers like 1,2')
    if args.repeats < 1 or min(workers) < 1:
        parser.error('--repeats and --workers must be >= 1')
    result = measure(args.repeats, workers, reference=not args.no_reference)
    if args.json:
        sys.stdout.write(json.dumps(result, indent=2) + '\n')
        return 0
    print(f"Table 2 (3 methods x {result['trials']} maps, point model), successes "
          f"{result['successes']}; maps drawn in {result['map_generation_s']:.3f} s")
    for row in result['results']:
        print(f"  workers {row['workers']}: {row['wall_s_min']:.3f} s min, "
              f"{row['wall_s_median']:.3f} s median of {args.repeats}; "
              f"{row['trial_steps']} trial-steps, {row['trial_steps_per_s']:,} per s "
              f"({row['us_per_trial_step']} us each)")
    if 'simulate_reference' in result:
        ref = result['simulate_reference']
        print(f"  simulate(), one method at a time: {ref['wall_s']:.2f} s "
              f"(bench is {ref['speedup_of_bench']}x faster)")
    print(f"target < {TARGET_S} s: {'met' if result['target_met'] else 'NOT met'}; empty 10^6 "
          f"Python loop {result['python_loop_1e6_ms']} ms (machine speed yardstick)")
    return 0


if __name__ == '__main__':
    sys.exit(main())

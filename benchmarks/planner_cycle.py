"""
One robot's planner cycle: the scalar kernel beside its plain-numpy yardstick.

    python -m benchmarks.planner_cycle [--calls 10000] [--method ri-apf] [--json]

For 1, 10, 30, 100 and 1,000 obstacles on a Table 1 map (120 m x 120 m, R = 2 m, d* = 20 m,
the robot at (50, 50) with one obstacle inside d* so the rotation runs, goal (100, 100)), each
kernel is called ``--calls`` times in this process and every call is timed with
``perf_counter_ns``; the medians are reported.  The project has two kernels:

* ``cycle``: the scalar kernel :class:`~ripf_nav.core.planning.scalar_kernel.FastCycle` (obstacles
prepared once);
* ``plan_cycle``: the batched numpy kernel
:func:`~ripf_nav.core.planning.batched_kernel.plan_cycle` at batch
  size one, the plain-numpy yardstick (everything recomputed on every call).

``ratio_vs_yardstick`` is cycle / plan_cycle from the same run, so machine load cancels out.
The calls rotate through 64 positions near (50, 50) so no call repeats the previous one.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import statistics
import sys
import time
from typing import Dict, List, Optional

import numpy as np

from ripf_nav.core.planning.batched_kernel import initial_state, plan_cycle
from ripf_nav.core.planning.scalar_kernel import FastCycle
from ripf_nav.core.simulation.bench_runs import machine_info
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario

OBSTACLE_COUNTS = (1, 10, 30, 100, 1000)
TARGET_US_AT_30 = 10.0


def python_speed_ms() -> float:
    """
    Time an empty 10^6-iteration Python loop, best of five [ms].

    A yardstick for how fast the (shared, virtual) machine ran during a benchmark; compare runs
    by it.
    """
    import timeit
    return round(min(timeit.repeat('for _ in range(1_000_000): pass', number=1, repeat=5))
                 * 1e3, 2)


def scene(count: int, seed: int = 0):
    """``count`` obstacles on the Table 1 map; the first one 9.4 m from the robot (inside d*)."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(0.0, 120.0, size=(count, 2))
    centres[0] = (58.0, 55.0)
    radii = np.full(count, 2.0)
    angles = np.linspace(0.0, 2 * math.pi, 64, endpoint=False)
    positions = [np.array([50.0 + 0.5 * math.cos(a), 50.0 + 0.5 * math.sin(a)]) for a in angles]
    return centres, radii, positions


def _time_calls(call, positions: List[np.ndarray], calls: int) -> List[int]:
    clock = time.perf_counter_ns
    for i in range(200):
        call(positions[i % len(positions)])
    samples = []
    for i in range(calls):
        position = positions[i % len(positions)]
        t0 = clock()
        call(position)
        samples.append(clock() - t0)
    return samples


def measure(calls: int = 10_000, method: str = 'ri-apf',
            counts=OBSTACLE_COUNTS) -> Dict[str, object]:
    """Median microseconds per call for each implementation and obstacle count."""
    scenario = load_scenario('random_dense')
    params, _ = effective_params(scenario, overrides={'method': method})
    goal = np.array(scenario.goal)
    heading = 0.3
    clock = time.perf_counter_ns
    overhead = statistics.median(
        [-(clock() - clock()) for _ in range(10_000)])  # one perf_counter_ns pair
    rows = []
    for count in counts:
        centres, radii, positions = scene(count)
        state = initial_state(params)
        fast = FastCycle()
        _, reference = plan_cycle(state, positions[0], heading, goal, centres, radii, params)
        _, quick = fast(state, positions[0], heading, goal, centres, radii, params)
        np.testing.assert_allclose(quick.command, reference.command, rtol=1e-12, atol=1e-12)
        implementations = {
            'cycle': lambda p: fast(state, p, heading, goal, centres, radii, params),
            'plan_cycle': lambda p: plan_cycle(state, p, heading, goal, centres, radii, params),
        }
        row: Dict[str, object] = {'obstacles': count,
                                  'in_range': int(reference.obstacles_in_range),
                                  'path': ('vector' if count > fast.vector_threshold
                                           else 'loop')}
        for name, call in implementations.items():
            samples = _time_calls(call, positions, calls)
            samples.sort()
            row[f'{name}_median_us'] = round(statistics.median(samples) / 1e3, 3)
            row[f'{name}_p90_us'] = round(samples[int(0.9 * len(samples))] / 1e3, 3)
        row['ratio_vs_yardstick'] = round(row['cycle_median_us']
                                          / row['plan_cycle_median_us'], 4)
        rows.append(row)
    at_30 = next((r for r in rows if r['obstacles'] == 30), None)
    return {'benchmark': 'planner_cycle', 'method': method,
            'yardstick': 'plan_cycle (batched numpy kernel) at batch size 1',
            'calls_per_point': calls,
            'timer_overhead_us': round(overhead / 1e3, 3),
            'date': datetime.date.today().isoformat(), 'results': rows,
            'target_us_at_30': TARGET_US_AT_30, 'python_loop_1e6_ms': python_speed_ms(),
            'target_met': bool(at_30 and at_30['cycle_median_us'] <= TARGET_US_AT_30),
            'machine': machine_info()}


def main(argv: Optional[List[str]] = None) -> int:
    """Command-line entry point; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--calls', type=int, default=10_000,
                        help='timed calls per implementation and obstacle count (default 10000)')
    parser.add_argument('--method', default='ri-apf', choices=('tapf', 'rt-apf', 'ri-apf',
                                                               'i-apf'))
    parser.add_argument('--json', action='store_true', help='print one JSON document')
    args = parser.parse_args(argv)
    if args.calls < 1:
        parser.error(f'--calls {args.calls}: must be >= 1')
    result = measure(args.calls, args.method)
    if args.json:
        sys.stdout.write(json.dumps(result, indent=2) + '\n')
        return 0
    print(f'planner cycle, {args.method}, median of {args.calls} calls [us] '
          f"(timer pair {result['timer_overhead_us']} us included)")
    print(f"{'obstacles':>9} {'in range':>8} {'cycle':>11} {'plan_cycle':>11} {'ratio':>8}")
    for row in result['results']:
        print(f"{row['obstacles']:>9} {row['in_range']:>8} {row['cycle_median_us']:>11.2f} "
              f"{row['plan_cycle_median_us']:>11.2f} {row['ratio_vs_yardstick']:>8.4f}")
    print(f'target <= {TARGET_US_AT_30} us at 30 obstacles: '
          f"{'met' if result['target_met'] else 'NOT met'}; empty 10^6 Python loop "
          f"{result['python_loop_1e6_ms']} ms (machine speed yardstick)")
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""
The passive-safety filter's cost beside the planner cycle it follows, in the same run.

    python -m benchmarks.safety_filter_cost [--calls 20000] [--json]

The scene is the ``ward`` room (8 m x 6 m): 30 static discs (r = 0.1 m, scan or wall-chain
circles) spaced evenly along its walls and bed outlines, and 10 tracked people (r = 0.25 m,
sigma 0.05 m) at seeded random places in the room, walking in random directions at 0.3-1.2
m/s.  The robot stands at seeded random poses in the aisle (x 0.8-7.2 m, y 2.4-3.6 m, yaw
+-0.6 rad), measured speed 0.18 m/s, command (0.22, omega in +-0.5 rad/s), latency 0.1 s,
period 0.05 s; 256 such scenes are cycled.  Timed, each call by ``perf_counter_ns``:

* ``filter``: :class:`~ripf_nav.core.safety.filter_scalar_kernel.SafetyFilter` with the
  obstacle set unchanged since the last call (poses come faster than scans and track
  updates);
* ``filter_new_set``: the same with a new obstacle set on every call (its preparation
  included: the worst case, a scan per pose);
* ``filter_3_tracks``: ``filter`` with only the first 3 of the 10 people (the shipped ward
  has three), for context;
* ``cycle_same_scene``: the scalar planner cycle
  :class:`~ripf_nav.core.planning.scalar_kernel.FastCycle` (ri-apf, the ward's parameters) on
  the same 40 discs and poses, goal (5.4, 4.6);
* ``cycle_planner_bench``: FastCycle on ``benchmarks/planner_cycle.py``'s 30-obstacle scene
  (the number BENCHMARKS.md quotes);
* ``batched_per_trial``: :func:`~ripf_nav.core.safety.filter_batched_kernel.safety_filter_batch` at
  B = 200 of these scenes, the call's time / 200.

The items are timed interleaved, call by call, so that they share the machine's load (it is
shared: compare runs by ``python_loop_1e6_ms``).  The goal (issue 18): ``filter`` <= 2x the
planner cycle.  Medians; the filter's also per state (free, slowed, braking, yielding).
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

from benchmarks.planner_cycle import python_speed_ms, scene as planner_scene
import numpy as np
from ripf_nav.core.planning.batched_kernel import initial_state
from ripf_nav.core.planning.scalar_kernel import FastCycle
from ripf_nav.core.safety.filter_batched_kernel import safety_filter_batch
from ripf_nav.core.safety.filter_scalar_kernel import SafetyFilter
from ripf_nav.core.safety.passive_filter import Obstacles, SAFETY_STATES, SafetyFilterParams
from ripf_nav.core.safety.stopping import StoppingParams
from ripf_nav.core.simulation.bench_runs import machine_info
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario

SCENES = 256
STATICS, TRACKS = 30, 10
ROBOT_RADIUS = 0.105
LIMITS = (0.22, 2.84)
GOAL_RATIO = 2.0


def wall_discs(walls, count: int) -> np.ndarray:
    """``count`` centres spaced evenly along the wall segments (x0, y0, x1, y1)."""
    walls = np.asarray(walls, float).reshape(-1, 4)
    lengths = np.hypot(walls[:, 2] - walls[:, 0], walls[:, 3] - walls[:, 1])
    along = (np.arange(count) + 0.5) * lengths.sum() / count
    ends = np.cumsum(lengths)
    index = np.searchsorted(ends, along)
    f = (along - (ends[index] - lengths[index])) / lengths[index]
    return walls[index, :2] + f[:, None] * (walls[index, 2:] - walls[index, :2])


def scenes(seed: int = 0, tracks: int = TRACKS):
    """Return (statics (30, 2), [(pose, command, Obstacles)] x SCENES) of the ward scene."""
    scenario = load_scenario('ward')
    statics = wall_discs(scenario.walls, STATICS)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(SCENES):
        pose = (float(rng.uniform(0.8, 7.2)), float(rng.uniform(2.4, 3.6)),
                float(rng.uniform(-0.6, 0.6)))
        people = np.column_stack([rng.uniform(0.5, 7.5, TRACKS), rng.uniform(0.5, 5.5, TRACKS)])
        clear = np.hypot(people[:, 0] - pose[0], people[:, 1] - pose[1]) > 0.6
        people = np.where(clear[:, None], people, people + [[0.0, 1.2]])
        heading = rng.uniform(-math.pi, math.pi, TRACKS)
        speed = rng.uniform(0.3, 1.2, TRACKS)
        velocities = np.column_stack([speed * np.cos(heading), speed * np.sin(heading)])
        people, velocities = people[:tracks], velocities[:tracks]
        obstacles = Obstacles(np.vstack([statics, people]),
                              np.r_[np.full(STATICS, 0.1), np.full(tracks, 0.25)],
                              np.vstack([np.zeros((STATICS, 2)), velocities]),
                              np.r_[np.zeros(STATICS), np.full(tracks, 0.05)],
                              np.r_[np.zeros(STATICS, bool), np.ones(tracks, bool)])
        out.append((pose, (0.22, float(rng.uniform(-0.5, 0.5))), obstacles))
    return statics, out


def _median_us(samples: List[int]) -> float:
    return round(statistics.median(samples) / 1e3, 3)


def measure(calls: int = 20_000, seed: int = 0) -> Dict[str, object]:
    """Median microseconds per call of each timed item (module doc), timed interleaved."""
    clock = time.perf_counter_ns
    params, stopping = SafetyFilterParams(), StoppingParams()
    _, items = scenes(seed)
    _, light = scenes(seed, tracks=3)
    args = (0.18, 0.1, 0.05)
    scenario = load_scenario('ward')
    planner, _ = effective_params(scenario, overrides={'method': 'ri-apf'})
    goal = np.array(scenario.goal)
    cycle, state = FastCycle(), initial_state(planner)
    centres, radii = items[0][2].centres, items[0][2].radii
    positions = [np.array(item[0][:2]) for item in items]
    bench_scenario = load_scenario('random_dense')
    bench_params, _ = effective_params(bench_scenario, overrides={'method': 'ri-apf'})
    bench_centres, bench_radii, bench_positions = planner_scene(30)
    bench_goal = np.array(bench_scenario.goal)
    bench_cycle, bench_state = FastCycle(), initial_state(bench_params)
    filters = [SafetyFilter() for _ in items]
    light_filters = [SafetyFilter() for _ in light]

    def timed(call):
        t0 = clock()
        result = call()
        return clock() - t0, result

    samples: Dict[str, List[int]] = {name: [] for name in (
        'filter', 'filter_new_set', 'filter_3_tracks', 'cycle_same_scene',
        'cycle_planner_bench')}
    states: Dict[str, List[int]] = {}
    for i in range(-len(items), calls):           # one round of warm-up (and preparation)
        k = i % len(items)
        pose, command, obstacles = items[k]
        row = {}
        row['filter'], result = timed(lambda: filters[k](
            command, pose, *args, obstacles, ROBOT_RADIUS, LIMITS, stopping, params))
        row['filter_new_set'], _ = timed(lambda: SafetyFilter()(
            command, pose, *args, obstacles, ROBOT_RADIUS, LIMITS, stopping, params))
        lpose, lcommand, lobstacles = light[k]
        row['filter_3_tracks'], _ = timed(lambda: light_filters[k](
            lcommand, lpose, *args, lobstacles, ROBOT_RADIUS, LIMITS, stopping, params))
        row['cycle_same_scene'], _ = timed(lambda: cycle(state, positions[k], pose[2], goal,
                                                         centres, radii, planner))
        row['cycle_planner_bench'], _ = timed(lambda: bench_cycle(
            bench_state, bench_positions[i % len(bench_positions)], 0.3, bench_goal,
            bench_centres, bench_radii, bench_params))
        if i >= 0:
            for name, elapsed in row.items():
                samples[name].append(elapsed)
            states.setdefault(result.state, []).append(row['filter'])

    batch = 200
    chosen = [items[i % SCENES] for i in range(batch)]
    stacked = Obstacles(*(np.stack([item[2][f] for item in chosen]) for f in range(5)))
    commands = np.array([item[1] for item in chosen])
    batch_poses = np.array([item[0] for item in chosen])
    batch_samples = []
    for _ in range(max(5, calls // 2000)):
        elapsed, result = timed(lambda: safety_filter_batch(
            commands, batch_poses, args[0], args[1], args[2], stacked, None, ROBOT_RADIUS,
            LIMITS, stopping, params))
        batch_samples.append(elapsed)
    scalar = SafetyFilter()
    agree = sum(scalar(item[1], item[0], *args, item[2], ROBOT_RADIUS, LIMITS, stopping,
                       params) == (result.v[b], result.omega[b],
                                   SAFETY_STATES[result.state[b]], result.limited_v[b],
                                   tuple(result.leaving[b]))
                for b, item in enumerate(chosen))

    row = {f'{name}_median_us': _median_us(values) for name, values in samples.items()}
    row['filter_p90_us'] = round(sorted(samples['filter'])[int(0.9 * calls)] / 1e3, 3)
    row['batched_per_trial_us'] = round(statistics.median(batch_samples) / 1e3 / batch, 3)
    row['batched_call_ms'] = round(statistics.median(batch_samples) / 1e6, 3)
    row['batched_equals_scalar'] = f'{agree}/{batch}'
    row['filter_by_state'] = {name: {'calls': len(values), 'median_us': _median_us(values)}
                              for name, values in sorted(states.items())}
    for name in ('cycle_same_scene', 'cycle_planner_bench'):
        row[f'ratio_vs_{name}'] = round(row['filter_median_us'] / row[f'{name}_median_us'], 3)
    return {'benchmark': 'safety_filter_cost', 'scene': f'ward, {STATICS} static discs + '
            f'{TRACKS} tracks, {SCENES} scenes', 'calls_per_item': calls, 'seed': seed,
            'date': datetime.date.today().isoformat(), 'results': row,
            'goal_ratio': GOAL_RATIO,
            'goal_met': bool(row['ratio_vs_cycle_same_scene'] <= GOAL_RATIO
                             and row['ratio_vs_cycle_planner_bench'] <= GOAL_RATIO),
            'python_loop_1e6_ms': python_speed_ms(), 'machine': machine_info()}


def main(argv: Optional[List[str]] = None) -> int:
    """Command-line entry point; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--calls', type=int, default=20_000,
                        help='timed calls per item (default 20000)')
    parser.add_argument('--seed', type=int, default=0, help='scene seed (default 0)')
    parser.add_argument('--json', action='store_true', help='print one JSON document')
    args = parser.parse_args(argv)
    if args.calls < 1:
        parser.error(f'--calls {args.calls}: must be >= 1')
    result = measure(args.calls, args.seed)
    if args.json:
        sys.stdout.write(json.dumps(result, indent=2) + '\n')
        return 0
    row = result['results']
    print(f"safety filter cost, {result['scene']}, median of {args.calls} calls [us]")
    for key in ('filter_median_us', 'filter_p90_us', 'filter_new_set_median_us',
                'filter_3_tracks_median_us',
                'cycle_same_scene_median_us', 'cycle_planner_bench_median_us',
                'batched_per_trial_us', 'batched_call_ms', 'batched_equals_scalar',
                'ratio_vs_cycle_same_scene', 'ratio_vs_cycle_planner_bench'):
        print(f'  {key:32} {row[key]}')
    for name, entry in row['filter_by_state'].items():
        print(f"  filter, {name:9} {entry['calls']:>6} calls  {entry['median_us']} us")
    print(f"goal <= {GOAL_RATIO}x the planner cycle: {'met' if result['goal_met'] else 'NOT met'}"
          f"; empty 10^6 Python loop {result['python_loop_1e6_ms']} ms")
    return 0


if __name__ == '__main__':
    sys.exit(main())

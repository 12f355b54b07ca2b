"""
ri-apf-plus: parameter choice on held-out seeds, the ablation and the cost, on Table 2's setup.

    python -m benchmarks.ri_apf_plus_tuning tune [--seeds 100-109] [--workers 2] [--json]
    python -m benchmarks.ri_apf_plus_tuning tune-escape [--seeds 100-109]
    python -m benchmarks.ri_apf_plus_tuning tune-dwell [--seeds 100-109]
    python -m benchmarks.ri_apf_plus_tuning ablation [--seeds 0-4] [--scenario random_dense]
    python -m benchmarks.ri_apf_plus_tuning cost [--repeats 3]

``tune`` runs a small grid of the remedies' parameters (goal-aware repulsion range and exponent,
rotation hysteresis margin, safe-step clearance) on seeds the reported tables never use
(100-109 by default, 100 maps each) and ranks the grid by mean successes, then collisions, then
mean path length; the winner is what ``PlannerParams`` ships.  ``tune-escape`` does the same
for the escape's progress time and duration (units of d* / v_max) with the rest at defaults,
``tune-dwell`` for the rotation dwell (units of d* / v_max) beside the hysteresis margin.
``ablation`` reports, on the reported seeds (0-4), ri-apf, each remedy added in turn, and the
full set with each remedy removed: successes (mean and 95 % t-interval over seeds),
collisions, timeouts, path length of the successes, and the maps where no path exists
(:func:`ripf_nav.core.planning.reachability.no_path_reasons`) counted apart.  ``cost`` times
Table 2 with and without ri-apf-plus in one batch and the scalar kernel's cycle of ri-apf-plus
and ri-apf at 30 obstacles, each beside its yardstick in the same run.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np

from ripf_nav.core.planning.reachability import no_path_reasons, PATH
from ripf_nav.core.simulation.bench_runs import bench_maps, BenchSetup, run_methods
from ripf_nav.core.simulation.offline_loop import COLLISION, SUCCESS, TIMEOUT
from ripf_nav.core.simulation.trial_stats import t_interval
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario

#: The remedies off: ri-apf-plus is then exactly ri-apf.
REMEDIES_OFF = {'goal_repulsion_range': 0.0, 'rotation_hysteresis': 0.0, 'safe_step': False,
                'escape': False, 'rotation_dwell': 0.0}
#: The grid that ``tune`` searches.
GRID = {'goal_repulsion_range': (0.5, 1.0, 2.0), 'goal_repulsion_exponent': (1.0, 2.0),
        'rotation_hysteresis': (0.1, 0.5, 1.0)}
#: The grid that ``tune-escape`` searches (the other remedies at their defaults).
ESCAPE_GRID = {'escape_progress_time': (0.5, 1.0, 2.0), 'escape_time': (0.5, 1.0, 2.0)}
#: The grid that ``tune-dwell`` searches (the other remedies at their defaults).
DWELL_GRID = {'rotation_dwell': (0.0, 0.25, 0.5, 1.0, 2.0, 4.0),
              'rotation_hysteresis': (0.0, 0.1)}
#: Grids by subcommand.
GRIDS = {'tune': GRID, 'tune-escape': ESCAPE_GRID, 'tune-dwell': DWELL_GRID}


def seed_list(text: str) -> List[int]:
    """'100-109' or '0,3,4' as a list of seeds."""
    if '-' in text:
        low, high = text.split('-')
        return list(range(int(low), int(high) + 1))
    return [int(v) for v in text.split(',')]


def run_variant(overrides: Dict[str, Any], seeds: Sequence[int], trials: int = 100,
                workers: int = 1, scenario_name: str = 'random_dense',
                method: str = 'ri-apf-plus') -> Dict[str, Any]:
    """One parameter set on ``trials`` maps per seed: per-seed counts and their summary."""
    scenario = load_scenario(scenario_name)
    params, sim = effective_params(scenario, None, {**overrides, 'method': method})
    rows = []
    for seed in seeds:
        setup = BenchSetup(scenario, (method,), (params,), sim, trials, seed)
        results, _, maps = run_methods(setup, workers=workers)
        result = results[method]
        start, goal, centres, radii = maps
        blocked = no_path_reasons(start, goal, centres, radii, params.robot_radius,
                                  params.goal_tolerance) != PATH
        success = result.outcome == SUCCESS
        rows.append({'seed': seed, 'success': int(success.sum()),
                     'collision': int((result.outcome == COLLISION).sum()),
                     'timeout': int((result.outcome == TIMEOUT).sum()),
                     'no_path': int(blocked.sum()),
                     'success_where_path': int((success & ~blocked).sum()),
                     'path_sum': float(result.path_length[success].sum())})
    successes = sum(r['success'] for r in rows)
    return {'overrides': overrides, 'seeds': list(seeds),
            'success': t_interval([r['success'] for r in rows]),
            'collision': sum(r['collision'] for r in rows),
            'timeout': sum(r['timeout'] for r in rows),
            'no_path': sum(r['no_path'] for r in rows),
            'success_where_path': sum(r['success_where_path'] for r in rows),
            'maps': trials * len(seeds),
            'path_mean_m': sum(r['path_sum'] for r in rows) / successes if successes else None,
            'per_seed': rows}


def _line(name: str, row: Dict[str, Any]) -> str:
    s = row['success']
    ci = s['ci95']
    interval = f'[{ci[0]:.1f}, {ci[1]:.1f}]' if ci else '-'
    path = f"{row['path_mean_m']:.2f}" if row['path_mean_m'] is not None else '-'
    where = row['maps'] - row['no_path']
    return (f"| {name} | {s['mean']:.1f} {interval} | {row['collision']} | {row['timeout']} | "
            f"{path} | {row['no_path']} | {row['success_where_path']}/{where} |")


HEADER = ('| variant | successes / 100 (mean, 95 % t) | collisions | timeouts | path [m] | '
          'maps without a path | successes where a path exists |\n|---|---|---|---|---|---|---|')


def tune(seeds: Sequence[int], workers: int, grid: Dict[str, Sequence[Any]] = GRID
         ) -> List[Tuple[Dict[str, Any], Dict[str, Any]]]:
    """Every grid point on ``seeds``, best first (successes, then collisions, then path)."""
    names = list(grid)
    ranked = []
    for values in itertools.product(*(grid[n] for n in names)):
        overrides = dict(zip(names, values))
        ranked.append((overrides, run_variant(overrides, seeds, workers=workers)))
    ranked.sort(key=lambda item: (-item[1]['success']['mean'], item[1]['collision'],
                                  item[1]['path_mean_m'] or np.inf))
    return ranked


def ablation(seeds: Sequence[int], workers: int, scenario: str) -> List[Tuple[str, Dict]]:
    """ri-apf, the remedies added in turn, and the full set with each removed."""
    no_dwell = {'rotation_dwell': 0.0}
    steps = [('ri-apf (all remedies off)', dict(REMEDIES_OFF)),
             ('+ goal-aware repulsion', {'rotation_hysteresis': 0.0, 'safe_step': False,
                                         'escape': False, **no_dwell}),
             ('+ rotation hysteresis', {'safe_step': False, 'escape': False, **no_dwell}),
             ('+ safe step', {'safe_step_goal_relief': False, 'escape': False, **no_dwell}),
             ('+ safe step goal relief', {'escape': False, **no_dwell}),
             ('+ escape', dict(no_dwell)),
             ('+ rotation dwell (= ri-apf-plus)', {}),
             ('ri-apf-plus - goal-aware repulsion', {'goal_repulsion_range': 0.0}),
             ('ri-apf-plus - rotation hysteresis', {'rotation_hysteresis': 0.0}),
             ('ri-apf-plus - safe step', {'safe_step': False}),
             ('ri-apf-plus - safe step goal relief', {'safe_step_goal_relief': False}),
             ('ri-apf-plus - escape', {'escape': False}),
             ('ri-apf-plus - rotation dwell', dict(no_dwell))]
    return [(name, run_variant(o, seeds, workers=workers, scenario_name=scenario))
            for name, o in steps]


def cost(repeats: int) -> Dict[str, float]:
    """
    Time Table 2 with and without ri-apf-plus, and the scalar cycles, each best of ``repeats``.

    Table 2 gets wall and process (CPU) times, the two batches alternating so that both see
    the same load; on a shared machine the CPU time is the steadier of the two.  The load
    average goes beside the numbers.
    """
    import os
    from ripf_nav.core.planning.batched_kernel import initial_state
    from ripf_nav.core.planning.scalar_kernel import FastCycle
    scenario = load_scenario('random_dense')
    out: Dict[str, float] = {}
    sim = effective_params(scenario, None, {})[1]
    maps = bench_maps(scenario, 100, 0)
    setups = {}
    for label, methods in (('table2_paper', ('tapf', 'rt-apf', 'ri-apf')),
                           ('table2_with_plus', ('tapf', 'rt-apf', 'ri-apf', 'ri-apf-plus'))):
        params = tuple(effective_params(scenario, None, {'method': m})[0] for m in methods)
        setups[label] = BenchSetup(scenario, methods, params, sim, 100, 0)
    for _ in range(repeats):
        for label, setup in setups.items():
            t0, c0 = time.perf_counter(), time.process_time()
            run_methods(setup, maps=maps)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            out[f'{label}_s'] = min(out.get(f'{label}_s', np.inf), wall)
            out[f'{label}_cpu_s'] = min(out.get(f'{label}_cpu_s', np.inf), cpu)
    centres, radii = scenario.obstacles(1, 0)
    centres, radii = centres[0], radii[0]
    rng = np.random.default_rng(1)
    points = rng.uniform(0.0, 120.0, size=(2000, 2))
    for method in ('ri-apf', 'ri-apf-plus'):
        params = effective_params(scenario, None, {'method': method})[0]
        cycle, state = FastCycle(), initial_state(params)
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            for k, p in enumerate(points):     # now: the escape's clock, 0.1 s a cycle
                state, _ = cycle(state, p, 0.0, (100.0, 100.0), centres, radii, params,
                                 now=0.1 * k)
            best = min(best, time.perf_counter() - t0)
        out[f'scalar_cycle_{method}_us'] = best / len(points) * 1e6
    out['table2_ratio'] = out['table2_with_plus_s'] / out['table2_paper_s']
    out['table2_cpu_ratio'] = out['table2_with_plus_cpu_s'] / out['table2_paper_cpu_s']
    out['scalar_ratio'] = out['scalar_cycle_ri-apf-plus_us'] / out['scalar_cycle_ri-apf_us']
    if hasattr(os, 'getloadavg'):
        out['load_average_1min'] = os.getloadavg()[0]
    return out


def main(argv=None) -> int:
    """Command line; tables go to stdout (Markdown), or one JSON document with ``--json``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('what', choices=tuple(GRIDS) + ('ablation', 'cost'))
    parser.add_argument('--seeds', default=None)
    parser.add_argument('--workers', type=int, default=1)
    parser.add_argument('--scenario', default='random_dense')
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--top', type=int, default=10)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    if args.what == 'cost':
        data: Any = cost(args.repeats)
        text = '\n'.join(f'{k}: {v:.4g}' for k, v in data.items())
    elif args.what in GRIDS:
        ranked = tune(seed_list(args.seeds or '100-109'), args.workers, GRIDS[args.what])
        data = [{'overrides': o, **{k: v for k, v in r.items() if k != 'per_seed'}}
                for o, r in ranked]
        text = HEADER + '\n' + '\n'.join(
            _line(', '.join(f'{k}={v}' for k, v in o.items()), r) for o, r in ranked[:args.top])
    else:
        rows = ablation(seed_list(args.seeds or '0-4'), args.workers, args.scenario)
        data = [{'variant': n, **r} for n, r in rows]
        text = HEADER + '\n' + '\n'.join(_line(n, r) for n, r in rows)
    sys.stdout.write((json.dumps(data, indent=2) if args.json else text) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())

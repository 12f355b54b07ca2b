"""
ri-apf-plus on harder map families beside Table 2's, with the maps where no path exists apart.

    python -m benchmarks.ri_apf_plus_families [--seeds 0-4] [--trials 100] [--workers 2]
        [--families random_dense,random_dense_60,...] [--methods tapf,rt-apf,ri-apf,ri-apf-plus]
        [--set NAME=VALUE] [--failures] [--json]

For each family (a scenario of ``config/scenarios/``: Table 2's ``random_dense`` and the four
harder ones, each changing one thing) and seed, every method runs on the same maps exactly as
``ripf-nav bench --scenario FAMILY --seed S --method M`` does (the scenario's parameters, one
batch).  Each map is classified by :func:`ripf_nav.core.planning.reachability.no_path_reasons` in
the plane (the simulator does not confine the robot to ``bounds``, and the start lies on their
corner): goal inside an obstacle deeper than the tolerance, or start and goal separated.  The
table gives per family and method the successes over all maps (mean and 95 % t-interval over
seeds), the successes where a path exists (sum over seeds, and the percentage), collisions,
timeouts and the mean path length of the successes.  ``--failures`` lists, per family, the
maps with a path where the last method did not succeed (seed, map, outcome).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from ripf_nav.core.planning.reachability import count_reasons, no_path_reasons, PATH
from ripf_nav.core.simulation.bench_runs import BenchSetup, run_methods
from ripf_nav.core.simulation.offline_loop import COLLISION, OUTCOME_NAMES, SUCCESS, TIMEOUT
from ripf_nav.core.simulation.trial_stats import t_interval
from ripf_nav.io.config import effective_params, parse_set_options
from ripf_nav.io.scenarios import load_scenario

FAMILIES = ('random_dense', 'random_dense_60', 'random_large_radii', 'random_near_goal',
            'random_small_region')
METHODS = ('tapf', 'rt-apf', 'ri-apf', 'ri-apf-plus')


def seed_list(text: str) -> List[int]:
    """Return the seeds of '0-4' or '0,3,4'."""
    if '-' in text:
        low, high = text.split('-')
        return list(range(int(low), int(high) + 1))
    return [int(v) for v in text.split(',')]


def run_family(family: str, seeds: Sequence[int], trials: int = 100,
               methods: Sequence[str] = METHODS, workers: int = 1,
               overrides: Optional[Dict[str, Any]] = None) -> Dict[str, Any]:
    """
    Run every method on ``trials`` maps per seed of one family and classify the maps.

    Parameters
    ----------
    family : str
        Scenario name or path.
    seeds : sequence of int
        Map seeds (each gives ``trials`` maps, as ``bench --seed``).
    trials : int
        Maps per seed.
    methods : sequence of str
        Methods, run in one batch per seed.
    workers : int
        Worker processes (results do not depend on it).
    overrides : dict, optional
        Parameter overrides for every method (as ``bench --set``).

    Returns
    -------
    dict
        ``family``, ``no_path`` (reason counts over all maps), ``maps``, ``methods`` (per method
        the summary and ``per_seed`` counts) and ``failures`` (maps with a path the last method
        did not succeed on).

    """
    scenario = load_scenario(family)
    params, sim = [], None
    for method in methods:
        planner, sim = effective_params(scenario, None, {**(overrides or {}), 'method': method})
        params.append(planner)
    per_seed: Dict[str, List[Dict[str, Any]]] = {m: [] for m in methods}
    reasons_all = []
    failures = []
    for seed in seeds:
        setup = BenchSetup(scenario, tuple(methods), tuple(params), sim, trials, seed)
        results, _, maps = run_methods(setup, workers=workers)
        start, goal, centres, radii = maps
        reasons = no_path_reasons(start, goal, centres, radii, params[0].robot_radius,
                                  params[0].goal_tolerance)
        reasons_all.append(reasons)
        has_path = reasons == PATH
        for method in methods:
            outcome = results[method].outcome
            success = outcome == SUCCESS
            per_seed[method].append({
                'seed': seed, 'success': int(success.sum()),
                'success_where_path': int((success & has_path).sum()),
                'maps_with_path': int(has_path.sum()),
                'collision': int((outcome == COLLISION).sum()),
                'timeout': int((outcome == TIMEOUT).sum()),
                'path_sum_m': float(results[method].path_length[success].sum())})
        last = results[methods[-1]]
        for i in np.flatnonzero(has_path & (last.outcome != SUCCESS)):
            final = last.final_position[i]
            failures.append({'seed': seed, 'map': int(i),
                             'outcome': OUTCOME_NAMES[int(last.outcome[i])],
                             'final_distance_to_goal_m': round(float(np.linalg.norm(
                                 final - goal[i])), 3)})
    reasons = np.concatenate(reasons_all)
    summary = {}
    for method in methods:
        rows = per_seed[method]
        successes = sum(r['success'] for r in rows)
        where = sum(r['success_where_path'] for r in rows)
        with_path = sum(r['maps_with_path'] for r in rows)
        summary[method] = {
            'success': t_interval([r['success'] for r in rows]),
            'success_where_path': where, 'maps_with_path': with_path,
            'success_where_path_pct': 100.0 * where / with_path if with_path else None,
            'collision': sum(r['collision'] for r in rows),
            'timeout': sum(r['timeout'] for r in rows),
            'path_mean_m': (sum(r['path_sum_m'] for r in rows) / successes
                            if successes else None),
            'per_seed': rows}
    return {'family': family, 'seeds': list(seeds), 'trials': trials,
            'maps': int(reasons.size), 'no_path': count_reasons(reasons), 'methods': summary,
            'failures': failures}


HEADER = ('| family | maps without a path (goal covered / separated) | method | '
          'successes / 100 (mean, 95 % t) | successes where a path exists | collisions | '
          'timeouts | path [m] |\n|---|---|---|---|---|---|---|---|')


def table(reports: Sequence[Dict[str, Any]]) -> str:
    """Return the Markdown table of :func:`run_family` reports."""
    lines = [HEADER]
    for report in reports:
        reasons = report['no_path']
        without = report['maps'] - reasons['path']
        first = True
        for method, row in report['methods'].items():
            s = row['success']
            ci = f" [{s['ci95'][0]:.1f}, {s['ci95'][1]:.1f}]" if s['ci95'] else ''
            pct = row['success_where_path_pct']
            where = (f"{row['success_where_path']}/{row['maps_with_path']}"
                     + (f' ({pct:.1f} %)' if pct is not None else ''))
            path = f"{row['path_mean_m']:.2f}" if row['path_mean_m'] is not None else '-'
            label = (f"{report['family']} | {without} ({reasons['goal_covered']} / "
                     f"{reasons['separated'] + reasons['start_covered']})") if first else ' | '
            lines.append(f"| {label} | {method} | {s['mean']:.1f}{ci} | {where} | "
                         f"{row['collision']} | {row['timeout']} | {path} |")
            first = False
    return '\n'.join(lines)


def main(argv=None) -> int:
    """Command line: the Markdown table on stdout, or one JSON document with ``--json``."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--seeds', default='0-4')
    parser.add_argument('--trials', type=int, default=100)
    parser.add_argument('--workers', type=int, default=1)
    parser.add_argument('--families', default=','.join(FAMILIES))
    parser.add_argument('--methods', default=','.join(METHODS))
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='parameter override for every method (as bench --set)')
    parser.add_argument('--failures', action='store_true')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    reports = []
    for family in args.families.split(','):
        started = time.perf_counter()
        reports.append(run_family(family, seed_list(args.seeds), args.trials,
                                  tuple(args.methods.split(',')), args.workers,
                                  parse_set_options(args.set)))
        reports[-1]['wall_time_s'] = round(time.perf_counter() - started, 2)
        sys.stderr.write(f"{family}: {reports[-1]['wall_time_s']} s\n")
    if args.json:
        sys.stdout.write(json.dumps(reports, indent=2) + '\n')
        return 0
    text = table(reports)
    if args.failures:
        for report in reports:
            text += f"\n\n{report['family']}: maps with a path not reached " + ', '.join(
                f"s{f['seed']}/m{f['map']} {f['outcome']} {f['final_distance_to_goal_m']} m"
                for f in report['failures'])
    sys.stdout.write(text + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())

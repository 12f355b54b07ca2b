"""
Issue 18's goals among people, cell by cell: the deployment configuration and its references.

``python -m benchmarks.people_goals [--trials 100] [--seeds 0,1] [--scenarios ...]
[--methods ri-apf,ri-apf-plus] [--workers 2] [--set NAME=VALUE] [--json]``

For each moving scenario and seed, on the same seeded jittered variations (the ``ripf-nav
bench`` rows, computed as the CLI computes them,
:func:`~ripf_nav.core.simulation.bench_runs.run_world_methods`), three configurations with the
shipped defaults:

* ``deployment``: ``--model dynamics --obstacles scan`` (LiDAR only, the paper's adaptive
  controller on the uncertain Burger), the safety filter on;
* ``markers_unicycle``: ``--model unicycle --obstacles markers``, the issue's reference for
  the time to goal (and its second configuration, on the first seed);
* ``markers_dynamics_off``: ``--model dynamics --obstacles markers --set
  safety_filter=false``: the motion model's own time to goal, with neither the LiDAR nor the
  filter.  The simulated Burger's wheels top out at 57 rpm x 0.033 m = 0.197 m/s
  (:class:`~ripf_nav.core.control.dynamics.RobotParams`) and turn at the expense of speed,
  where the unicycle drives 0.22 m/s whatever it turns; this row shows how much of the time
  ratio the motion model takes before the filter acts.

The goals (issue 18, "Goals"), each cell checked: 0 collisions while the robot moves; success
>= 95 %; people walking into the standing robot <= 1 %; median time to goal <= 1.25x the
markers + unicycle median (``time_ratio``).  ``time_ratio_motion`` is the deployment median
over the ``markers_dynamics_off`` median, printed beside it for the client's reading of the
time goal; it is not one of the issue's goals.  With markers + unicycle the first three
goals are checked too, on the first seed, as the issue asks.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from typing import Any, Dict, List, Optional, Sequence

from benchmarks.moving_scenarios import SCENARIOS
from benchmarks.planner_cycle import python_speed_ms
from ripf_nav.core.simulation.bench_runs import (BenchSetup, machine_info, run_world_methods,
                                                 world_bench_report)
from ripf_nav.io.config import effective_params, parse_set_options
from ripf_nav.io.scenarios import load_scenario

METHODS = ('ri-apf', 'ri-apf-plus')
SUCCESS_MIN = 0.95          #: success share, every scenario
STANDING_MAX = 0.01         #: people walking into the standing robot, share of the trials
RATIO_MAX = 1.25            #: deployment median time over the markers + unicycle median
#: name: (model, obstacles, overrides)
CONFIGURATIONS = {
    'deployment': ('dynamics', 'scan', {}),
    'markers_unicycle': ('unicycle', 'markers', {}),
    'markers_dynamics_off': ('dynamics', 'markers', {'safety_filter': False}),
}


def bench_rows(scenario_name: str, configuration: str, methods: Sequence[str], trials: int,
               seed: int, workers: int, overrides: Optional[Dict[str, Any]] = None
               ) -> List[Dict[str, Any]]:
    """
    Return the ``ripf-nav bench --json`` rows of one configuration, one per method.

    ``overrides``: parameters set in every configuration (``--set``), under the
    configuration's own.
    """
    model, obstacles, changes = CONFIGURATIONS[configuration]
    scenario = load_scenario(scenario_name)
    params, sim = [], None
    for method in methods:
        planner, sim = effective_params(scenario, None, {**(overrides or {}), **changes,
                                                         'model': model, 'method': method})
        params.append(planner)
    setup = BenchSetup(scenario=scenario, methods=tuple(methods), params=tuple(params),
                       sim=sim, trials=trials, seed=seed)
    results, digest = run_world_methods(setup, obstacles=obstacles, workers=workers)
    return world_bench_report(setup, results, digest, obstacles=obstacles)['results']


def _ratio(numerator: Optional[float], denominator: Optional[float]) -> Optional[float]:
    if numerator is None or not denominator:
        return None
    return round(numerator / denominator, 4)


def goal_checks(row: Dict[str, Any], trials: int, reference: Optional[Dict[str, Any]] = None
                ) -> Dict[str, bool]:
    """
    Return each goal's verdict for one bench row (``reference``: its markers + unicycle row).

    ``time_ratio`` is checked only with a reference, and fails where either side has no
    success (no median to compare).
    """
    checks = {'no_collision_moving': row['collision_moving'] == 0,
              'success': row['success'] >= SUCCESS_MIN * trials,
              'standing': row['collision_stationary'] <= STANDING_MAX * trials}
    if reference is not None:       # unrounded: 1.25004 is above the goal
        median, base = row['time_to_goal_median_s'], reference['time_to_goal_median_s']
        checks['time_ratio'] = median is not None and bool(base) and median <= RATIO_MAX * base
    return checks


def scenario_cells(scenario_name: str, methods: Sequence[str], trials: int,
                   seeds: Sequence[int], workers: int,
                   overrides: Optional[Dict[str, Any]] = None) -> List[Dict[str, Any]]:
    """Run one scenario's configurations and return its cells (one per row of the table)."""
    cells = []
    for index, seed in enumerate(seeds):
        rows = {name: bench_rows(scenario_name, name, methods, trials, seed, workers, overrides)
                for name in CONFIGURATIONS}
        for m, method in enumerate(methods):
            deployment, unicycle = rows['deployment'][m], rows['markers_unicycle'][m]
            motion = rows['markers_dynamics_off'][m]
            cells.append({
                'scenario': scenario_name, 'method': method, 'seed': seed,
                'configuration': 'deployment', 'trials': trials, 'row': deployment,
                'reference_median_s': unicycle['time_to_goal_median_s'],
                'motion_median_s': motion['time_to_goal_median_s'],
                'time_ratio': _ratio(deployment['time_to_goal_median_s'],
                                     unicycle['time_to_goal_median_s']),
                'time_ratio_motion': _ratio(deployment['time_to_goal_median_s'],
                                            motion['time_to_goal_median_s']),
                'goals': goal_checks(deployment, trials, unicycle)})
            if index == 0:
                cells.append({'scenario': scenario_name, 'method': method, 'seed': seed,
                              'configuration': 'markers_unicycle', 'trials': trials,
                              'row': unicycle, 'goals': goal_checks(unicycle, trials)})
    return cells


def summary(cells: Sequence[Dict[str, Any]]) -> Dict[str, Dict[str, Any]]:
    """Per configuration and goal: cells that meet it, cells checked, the cells that miss."""
    out: Dict[str, Dict[str, Any]] = {}
    for cell in cells:
        for goal, met in cell['goals'].items():
            entry = out.setdefault(cell['configuration'], {}).setdefault(
                goal, {'met': 0, 'checked': 0, 'missed': []})
            entry['checked'] += 1
            entry['met'] += int(met)
            if not met:
                entry['missed'].append(f"{cell['scenario']} {cell['method']} seed "
                                       f"{cell['seed']}")
    return out


def format_cells(cells: Sequence[Dict[str, Any]]) -> str:
    """One line per cell: outcomes, medians, both ratios and the goals missed."""
    lines = [f"{'scenario':<15}{'method':<12}{'seed':>4}  {'configuration':<18}"
             f"{'ok / moving / standing / timeout':>34}{'median [s]':>11}{'ref [s]':>9}"
             f"{'ratio':>7}{'motion [s]':>11}{'ratio':>7}  missed"]
    for cell in cells:
        row = cell['row']
        outcome = (f"{row['success']} / {row['collision_moving']} / "
                   f"{row['collision_stationary']} / {row['timeout']}")

        def number(value, width, digits=2):
            return f"{'-' if value is None else f'{value:.{digits}f}':>{width}}"
        missed = ', '.join(goal for goal, met in cell['goals'].items() if not met) or '-'
        lines.append(f"{cell['scenario']:<15}{cell['method']:<12}{cell['seed']:>4}  "
                     f"{cell['configuration']:<18}{outcome:>34}"
                     f"{number(row['time_to_goal_median_s'], 11)}"
                     f"{number(cell.get('reference_median_s'), 9)}"
                     f"{number(cell.get('time_ratio'), 7)}"
                     f"{number(cell.get('motion_median_s'), 11)}"
                     f"{number(cell.get('time_ratio_motion'), 7)}  {missed}")
    return '\n'.join(lines)


def main(argv: Optional[List[str]] = None) -> int:
    """Run the cells; print the table (stderr with ``--json``) and optionally one JSON."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--trials', type=int, default=100, help='variations per cell (100)')
    parser.add_argument('--seeds', default='0,1', help='comma-separated seeds (0,1)')
    parser.add_argument('--scenarios', default=','.join(SCENARIOS))
    parser.add_argument('--methods', default=','.join(METHODS))
    parser.add_argument('--workers', type=int, default=2, help='worker processes (2)')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='override one parameter in every configuration; repeatable')
    parser.add_argument('--json', action='store_true', help='print one JSON document')
    args = parser.parse_args(argv)
    try:
        overrides = parse_set_options(args.set)
    except ValueError as error:
        parser.error(str(error))
    try:
        seeds = [int(s) for s in args.seeds.split(',') if s]
    except ValueError:
        parser.error(f'--seeds {args.seeds}: comma-separated integers')
    scenarios = [s for s in args.scenarios.split(',') if s]
    unknown = sorted(set(scenarios) - set(SCENARIOS))
    if unknown:
        parser.error(f"--scenarios: {', '.join(unknown)}: not a moving scenario "
                     f"({', '.join(SCENARIOS)})")
    if args.trials < 1 or args.workers < 1 or not seeds or min(seeds) < 0:
        parser.error('--trials and --workers must be >= 1, --seeds non-negative integers')
    methods = [m for m in args.methods.split(',') if m]
    try:            # every configuration's parameters, before the first run
        for name in scenarios:
            scenario = load_scenario(name)
            for (model, _, changes), method in itertools.product(CONFIGURATIONS.values(),
                                                                 methods):
                effective_params(scenario, None, {**overrides, **changes, 'model': model,
                                                  'method': method})
    except ValueError as error:
        parser.error(str(error))
    human = sys.stderr if args.json else sys.stdout
    speed_before, started = python_speed_ms(), time.perf_counter()
    cells: List[Dict[str, Any]] = []
    for name in scenarios:
        new = scenario_cells(name, methods, args.trials, seeds, args.workers, overrides)
        print(format_cells(new).split('\n', 1)[1] if cells else format_cells(new), file=human,
              flush=True)
        cells += new
    wall = time.perf_counter() - started
    goals = summary(cells)
    for configuration, entries in goals.items():
        for goal, entry in entries.items():
            print(f"{configuration} {goal}: {entry['met']} of {entry['checked']} cells",
                  file=human)
    print(f'{wall:.1f} s wall, {args.workers} worker(s); empty 10^6 loop {speed_before} / '
          f'{python_speed_ms()} ms before / after', file=human)
    if args.json:
        json.dump({'trials': args.trials, 'seeds': seeds, 'methods': methods,
                   'overrides': list(args.set),
                   'thresholds': {'success_min': SUCCESS_MIN, 'standing_max': STANDING_MAX,
                                  'time_ratio_max': RATIO_MAX},
                   'cells': cells, 'goals': goals, 'wall_time_s': round(wall, 3),
                   'workers': args.workers, 'machine': machine_info()}, sys.stdout, indent=2)
        sys.stdout.write('\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())

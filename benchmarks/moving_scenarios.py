"""
Moving scenarios: ``moving_obstacles`` static vs predict, markers vs scan (issue 11).

``python -m benchmarks.moving_scenarios [--trials 200] [--scan-trials 30]
[--dynamics-trials 0] [--seed 0] [--horizons 1,2,3] [--scenarios crossing,...]
[--safety-filter on|off|both] [--json] [--beside DIR]``

Each scenario's ``trials`` seeded jittered variations (trial i is the i-th
``world.jittered(rng)`` of ``numpy.random.default_rng(seed)``, as ``ripf-nav bench``) run with
ri-apf on the unicycle model, in :func:`ripf_nav.core.simulation.offline_loop.simulate` with the
world: the planner sees the obstacles as the node would, through 10 Hz ``obstacles`` lists with
velocities estimated by :func:`ripf_nav.core.perception.obstacle_tracks.update_tracks` (markers),
or through the simulated LiDAR with scan tracks (scan, one trial at a time, so fewer trials); the
node's goal-approach limit and clearance guard act on the command, and then, unless
``--safety-filter off``, the passive-safety filter (``both``: every row with it on, then off).
Collisions are the world's own
check (swept robot disc against the true moving discs and the wall segments), counted apart when
the robot stood.  Per row: successes, collisions (moving / standing), timeouts, minimum clearance
median and 5th percentile, time to goal median of the successes.  The defaults are chosen from this
table: fewest collisions first, then most successes, then shortest time.

``--beside DIR``: the same rows with the code and the scenario files of another checkout too
(``git worktree add DIR REV``), scenario by scenario in turn in one run: DIR's rows come from
its own ``benchmarks/moving_scenarios.py`` in a subprocess (``PYTHONPATH=DIR``), tagged
``code: beside`` (this tree's ``this``); a scenario DIR does not ship runs here only.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import time
from typing import Any, Dict, List, Optional

import numpy as np

from ripf_nav.core.params import PlannerParams
from ripf_nav.core.safety.passive_filter import SAFETY_STATES
from ripf_nav.core.simulation.bench_runs import (BenchSetup, dynamics_motion_factory,
                                                 world_bench_report, world_variations)
from ripf_nav.core.simulation.offline_loop import simulate
from ripf_nav.core.simulation.scan_sensor import ScanSensor
from ripf_nav.core.simulation.world import WorldBatch
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario

SCENARIOS = ('crossing', 'head_on', 'stopped_person', 'overtake', 'ward', 'corridor', 'doorway',
             'pacing', 'stop_ahead')


def _concatenate(parts: List[Any]) -> Any:
    """Join single-trial :class:`RunResult` s along the trial axis."""
    return parts[0]._replace(**{
        name: np.concatenate([getattr(p, name) for p in parts])
        for name in ('outcome', 'path_length', 'cycles', 'final_position', 'min_clearance',
                     'stationary', 'person_clearance', 'discomfort_time', 'safety_states')
        if getattr(parts[0], name) is not None})


def run_row(scenario_name: str, mode: str, horizon: Optional[float], obstacles: str,
            model: str, trials: int, seed: int, safety_filter: Optional[bool] = None
            ) -> Dict[str, Any]:
    """
    Run one configuration on ``trials`` variations; return its row of the table.

    Parameters
    ----------
    scenario_name
        A shipped moving scenario.
    mode
        ``moving_obstacles``: static or predict.
    horizon
        ``prediction_horizon`` [s] (predict), None: the default.
    obstacles
        markers (10 Hz lists, all trials in one batch) or scan (simulated LiDAR, one by one).
    model
        unicycle or dynamics.
    trials, seed
        Variations and their seed.
    safety_filter
        The planner's ``safety_filter`` (None: its default).

    Returns
    -------
    dict
        The ``ripf-nav bench`` row fields plus the configuration and the wall time.

    """
    scenario = load_scenario(scenario_name)
    overrides: Dict[str, Any] = {'model': model, 'method': 'ri-apf', 'moving_obstacles': mode}
    if horizon is not None:
        overrides['prediction_horizon'] = horizon
    if safety_filter is not None:
        overrides['safety_filter'] = safety_filter
    params, sim = effective_params(scenario, None, overrides)
    worlds = world_variations(scenario, trials, seed)
    start = np.tile(np.asarray(scenario.start, float), (trials, 1))
    goal = np.tile(np.asarray(scenario.goal, float), (trials, 1))
    started = time.perf_counter()
    if obstacles == 'markers' and model != 'dynamics':
        run = simulate(start, goal, None, None, params, sim, world=WorldBatch(worlds))
    else:
        parts = []
        for i, world in enumerate(worlds):
            motion = dynamics_motion_factory(start[i], params, sim) if model == 'dynamics' \
                else None
            sensor = ScanSensor(world, seed=seed + i) if obstacles == 'scan' else None
            parts.append(simulate(start[i:i + 1], goal[i:i + 1], None, None, params, sim,
                                  motion=motion, world=WorldBatch([world]), sensor=sensor))
        run = _concatenate(parts)
    wall = time.perf_counter() - started
    setup = BenchSetup(scenario=scenario, methods=('ri-apf',), params=(params,), sim=sim,
                       trials=trials, seed=seed)
    row = world_bench_report(setup, {'ri-apf': run}, '')['results'][0]
    for name in ('method', 'paper', 'variations_sha256'):
        row.pop(name, None)
    if run.safety_states is not None:       # the share of running cycles in each state
        total = max(int(run.safety_states.sum()), 1)
        row['safety_states'] = {name: round(int(count) / total, 4) for name, count in zip(
            SAFETY_STATES, run.safety_states.sum(axis=0))}
    return {'scenario': scenario_name, 'obstacles': obstacles, 'model': model,
            'moving_obstacles': mode, 'prediction_horizon_s': params.prediction_horizon,
            'safety_filter': params.safety_filter, 'trials': trials, 'seed': seed,
            'wall_time_s': round(wall, 3), **row}


def beside_rows(directory: Path, name: str, args: argparse.Namespace) -> List[Dict[str, Any]]:
    """Run one scenario's rows with the checkout at ``directory`` (a subprocess); its rows."""
    command = [sys.executable, '-m', 'benchmarks.moving_scenarios', '--scenarios', name,
               '--trials', str(args.trials), '--scan-trials', str(args.scan_trials),
               '--dynamics-trials', str(args.dynamics_trials), '--seed', str(args.seed),
               '--horizons', args.horizons, '--json']
    if args.safety_filter != 'on':            # a checkout from before the filter has no flag
        command += ['--safety-filter', args.safety_filter]
    done = subprocess.run(command, cwd=directory, capture_output=True, text=True, check=True,
                          env=dict(os.environ, PYTHONPATH=str(directory)))
    return [dict(row, code='beside') for row in json.loads(done.stdout)['rows']]


def format_rows(rows: List[Dict[str, Any]]) -> str:
    """Format the rows as one table (a ``code`` column with ``--beside``)."""
    code = any('code' in row for row in rows)
    lines = [f"{'code   ' if code else ''}{'scenario':<15}{'obstacles':<10}{'model':<9}"
             f"{'mode':<13}{'filter':<7}{'trials':>6}"
             f"{'success':>8}{'coll.':>6}{'(stand)':>8}{'timeout':>8}"
             f"{'clear. med / p5 [m]':>21}{'t goal med [s]':>15}"]
    for row in rows:
        mode = row['moving_obstacles']
        if mode == 'predict':
            mode += f" {row['prediction_horizon_s']:g}s"
        clearance = f"{row['min_clearance_median_m']:.3f} / {row['min_clearance_p5_m']:.3f}"
        goal = row['time_to_goal_median_s']
        flag = {True: 'on', False: 'off'}.get(row.get('safety_filter'), '-')
        lines.append(f"{row.get('code', ''):<7}" * code
                     + f"{row['scenario']:<15}{row['obstacles']:<10}{row['model']:<9}{mode:<13}"
                     f"{flag:<7}{row['trials']:>6}{row['success']:>8}{row['collision_moving']:>6}"
                     f"{row['collision_stationary']:>8}{row['timeout']:>8}{clearance:>21}"
                     f"{'-' if goal is None else f'{goal:.2f}':>15}")
    return '\n'.join(lines)


def main(argv: Optional[List[str]] = None) -> int:
    """Run the table; print it (stderr with ``--json``) and optionally one JSON document."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--trials', type=int, default=200, help='markers, unicycle (200)')
    parser.add_argument('--scan-trials', type=int, default=30, help='scan, unicycle (30)')
    parser.add_argument('--dynamics-trials', type=int, default=0,
                        help='markers, dynamics model (0: skip)')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--horizons', default='1,2,3', help='prediction_horizon values [s]')
    parser.add_argument('--scenarios', default=','.join(SCENARIOS))
    parser.add_argument('--safety-filter', choices=('on', 'off', 'both'), default='on',
                        help="the planner's safety_filter; both: each row on, then off (on)")
    parser.add_argument('--json', action='store_true', help='print one JSON document')
    parser.add_argument('--beside', metavar='DIR', type=Path,
                        help="also run the rows with another checkout's code and scenarios")
    args = parser.parse_args(argv)
    horizons = [float(h) for h in args.horizons.split(',') if h]
    modes = [('static', None)] + [('predict', h) for h in horizons]
    plan = []
    flags = {'on': (True,), 'off': (False,), 'both': (True, False)}[args.safety_filter]
    for name in args.scenarios.split(','):
        plan += [(name, m, h, 'markers', 'unicycle', args.trials) for m, h in modes]
        if args.scan_trials:
            plan += [(name, 'static', None, 'scan', 'unicycle', args.scan_trials),
                     (name, 'predict', None, 'scan', 'unicycle', args.scan_trials)]
        if args.dynamics_trials:
            plan += [(name, 'static', None, 'markers', 'dynamics', args.dynamics_trials),
                     (name, 'predict', None, 'markers', 'dynamics', args.dynamics_trials)]
    human = sys.stderr if args.json else sys.stdout
    rows: List[Dict[str, Any]] = []
    for name, mode, horizon, obstacles, model, trials, flag in (
            row + (flag,) for row in plan for flag in flags):
        if args.beside and not any(r['scenario'] == name for r in rows) and (
                args.beside / 'config' / 'scenarios' / f'{name}.yaml').is_file():
            rows += beside_rows(args.beside, name, args)
            print(format_rows([r for r in rows if r['scenario'] == name]), file=human,
                  flush=True)
        row = run_row(name, mode, horizon, obstacles, model, trials, args.seed, flag)
        rows.append(dict(row, code='this') if args.beside else row)
        print(format_rows(rows[-1:]).splitlines()[1], file=human, flush=True)
    print(format_rows(rows), file=human)
    if args.json:
        defaults = PlannerParams()
        json.dump({'seed': args.seed, 'rows': rows,
                   **({'beside': str(args.beside)} if args.beside else {}),
                   'defaults': {'moving_obstacles': defaults.moving_obstacles,
                                'prediction_horizon': defaults.prediction_horizon}},
                  sys.stdout, indent=2)
        sys.stdout.write('\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""
Sweep tasks: one (method, grid point, seed) on exactly ``bench``'s maps, and its result row.

A task is that method alone on ``bench_maps(scenario, trials, seed)`` through
:func:`ripf_nav.core.simulation.bench_runs.run_batch` (one process); a trial's outcome does not
depend on the batch it runs in, so a row at the scenario's own parameters equals ``ripf-nav bench
--seed S --trials N --method M``.  A scenario with moving obstacles or walls runs ``bench``'s
jittered variations instead (:func:`ripf_nav.core.simulation.bench_runs.run_world_methods`, with
the task's ``obstacles``: markers or scan), and its row has ``bench``'s moving fields
(:data:`MOVING_ROW_FIELDS`).  Rows carry no wall-clock time, so every backend gives the same
rows.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np
from ripf_nav.core.params import PlannerParams, SimulationParams
from ripf_nav.core.simulation.bench_runs import (bench_maps, BenchSetup, run_batch,
                                                 run_world_methods, world_bench_report)
from ripf_nav.core.simulation.scenarios import Scenario
from ripf_nav.core.simulation.trial_stats import maps_digest, summarize

#: the result columns of a row, in CSV order (after method, the ``param.NAME`` columns, seed)
ROW_FIELDS = ('trials', 'success', 'collision', 'timeout', 'timeout_near_goal',
              'path_length_mean_m', 'path_length_std_m', 'maps_sha256')
#: the result columns of a moving scenario's row: ``bench``'s fields for it
MOVING_ROW_FIELDS = ('trials', 'obstacles', 'success', 'collision', 'collision_moving',
                     'collision_stationary', 'timeout', 'timeout_near_goal',
                     'path_length_mean_m', 'path_length_std_m', 'min_clearance_median_m',
                     'min_clearance_p5_m', 'time_to_goal_median_s', 'time_to_goal_mean_s',
                     'time_to_goal_p90_s', 'person_clearance_median_m', 'person_clearance_p5_m',
                     'discomfort_fraction', 'variations_sha256')


def row_fields(scenario: Scenario) -> Tuple[str, ...]:
    """Return the result columns of a sweep on ``scenario`` (moving or static)."""
    return MOVING_ROW_FIELDS if scenario.dynamic else ROW_FIELDS


@dataclasses.dataclass(frozen=True)
class SweepTask:
    """One unit of work: a method at one grid point on the ``trials`` maps of one seed."""

    index: int                              #: position in the fixed task order
    method: str
    point: Tuple[Tuple[str, Any], ...]      #: the grid point, (name, value) in spec order
    seed: int
    trials: int
    scenario: Scenario
    planner: PlannerParams                  #: effective parameters (validated up front)
    sim: SimulationParams
    obstacles: str = 'markers'              #: a moving scenario's obstacle source

    @property
    def key(self) -> str:
        """Return the identity of the task in a journal (method, grid point, seed)."""
        return task_key(self.method, dict(self.point), self.seed)


def task_key(method: str, params: Dict[str, Any], seed: int) -> str:
    """Return the JSON key of (method, grid point, seed) that a journal row is matched by."""
    return json.dumps([method, sorted(params.items()), seed], separators=(',', ':'))


def run_task(task: SweepTask) -> Dict[str, Any]:
    """
    Run one sweep task and return its row.

    Parameters
    ----------
    task
        The method, grid point, seed and effective parameters.

    Returns
    -------
    dict
        ``method``, ``params`` {name: value}, ``seed``, then :data:`ROW_FIELDS`: counts of
        successes, collisions and timeouts (and timeouts within d* of the goal), the path
        length of the successes [m] (mean, sample std; ``summarize``'s rounding, as ``bench``)
        and the maps' digest.

    """
    if task.scenario.dynamic:
        return _run_world_task(task)
    start, goal, centres, radii = bench_maps(task.scenario, task.trials, task.seed)
    index = np.zeros(task.trials, dtype=int)
    results = run_batch(start, goal, centres, radii, (task.planner,), index, task.sim)
    summary = summarize(results, np.asarray(task.scenario.goal, float), task.planner.d_safe)
    row: Dict[str, Any] = {'method': task.method, 'params': dict(task.point),
                           'seed': task.seed, 'trials': task.trials}
    for name in ROW_FIELDS[1:-1]:
        row[name] = summary[name]
    row['maps_sha256'] = maps_digest(centres, radii)
    return row


def _run_world_task(task: SweepTask) -> Dict[str, Any]:
    """Run one sweep task on a moving scenario: ``bench``'s row for that method, in one process."""
    setup = BenchSetup(task.scenario, (task.method,), (task.planner,), task.sim, task.trials,
                       task.seed)
    results, digest = run_world_methods(setup, obstacles=task.obstacles)
    (result,) = world_bench_report(setup, results, digest, obstacles=task.obstacles)['results']
    row: Dict[str, Any] = {'method': task.method, 'params': dict(task.point),
                           'seed': task.seed, 'trials': task.trials}
    for name in MOVING_ROW_FIELDS[1:]:
        row[name] = result[name]
    return row


def sort_rows(rows: Sequence[Dict[str, Any]], tasks: Sequence[SweepTask]
              ) -> List[Dict[str, Any]]:
    """Return ``rows`` in the tasks' order (method, grid point in spec order, seed)."""
    order = {task.key: task.index for task in tasks}
    return sorted(rows, key=lambda row: order[task_key(row['method'], row['params'],
                                                       row['seed'])])

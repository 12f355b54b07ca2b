"""
Reproduce the paper's simulations: Table 2, Fig. 3, Fig. 9, Fig. 10, sensitivity tables.

Entry point :func:`run_reproduction` (``ripf-nav reproduce``) writes into one folder:

* ``table2.png`` and the ``table2`` section of ``reproduction.json``: the random dense map
  (SPEC 8) with SPEC's defaults for every [OURS] choice, seeds ``0..S-1`` of ``T`` maps each;
  seed 0 is the headline, the spread over seeds gives 95 % intervals
  (:mod:`ripf_nav.report.table2`);
* ``fig3_fields.png``: attractive, repulsive and total fields of TAPF, improved attraction and
  rotated improved attraction for start (0, 0), goal (4, 4), obstacle (2, 2);
* ``fig9_trajectories.png``: the fixed local-minima map with the point, unicycle and dynamics
  models;
* ``fig10_forces.png``: attraction and per-obstacle repulsion along each Fig. 9 run
  (these three from :mod:`ripf_nav.report.figures`);
* ``beyond_the_paper`` in the JSON: ``ri-apf-plus`` (ours, not the paper's) on Table 2's maps
  and the fixed map, printed beside the paper's methods (:mod:`ripf_nav.report.beyond`);
* ``sensitivity.png`` and ``sensitivity`` in the JSON: one [OURS] choice varied at a time;
* ``scenarios/*.yaml``: the modified random maps, so every row can be rerun with
  ``ripf-nav bench --scenario FILE`` (:mod:`ripf_nav.report.sensitivity`).

Intervals: success counts get a Student-t interval over the seeds (each seed an independent
batch of maps) and a Wilson interval on the pooled trials; path lengths a t-interval over the
per-seed means.  The experiments' building blocks are re-exported here under the names
``ripf-nav bench`` and the tests import.
"""

from __future__ import annotations

import datetime
import json
from pathlib import Path
import time
from typing import Any, Dict, List

import numpy as np
from ripf_nav.core.simulation.bench_runs import machine_info
from ripf_nav.core.simulation.trial_stats import PAPER_TABLE2
from ripf_nav.io.scenarios import load_scenario
from ripf_nav.report.beyond import beyond_the_paper
from ripf_nav.report.figures import (encounter_times, fig3_fields, fig3_trajectories,
                                     fixed_map_runs, plot_fig10, plot_fig3, plot_fig9)
from ripf_nav.report.sensitivity import (Log, plot_sensitivity, run_sensitivity, scenario_variant,
                                         scenario_yaml, sensitivity_axes)
from ripf_nav.report.table2 import (failure_analysis, no_path_line, plot_bench_table, plot_table2,
                                    public_summary, seeds_run, TABLE2_METHODS)

#: public_summary and scenario_variant under the names test_bench.py imports.
_public = public_summary
_variant = scenario_variant

__all__ = ['_public', '_variant', 'failure_analysis', 'plot_bench_table', 'plot_table2',
           'run_reproduction', 'scenario_yaml', 'seeds_run', 'sensitivity_axes']


def _strip(value: Any) -> Any:
    """Return ``value`` as JSON types, without ``_``-prefixed keys (traces, parameters)."""
    if isinstance(value, dict):
        return {k: _strip(v) for k, v in value.items() if not str(k).startswith('_')}
    if isinstance(value, (list, tuple)):
        return [_strip(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def run_reproduction(out: Path, trials: int = 100, seeds: int = 5, workers: int = 1,
                     sensitivity: bool = True, log: Log = print,
                     progress_factory=None) -> Dict[str, Any]:
    """
    Regenerate every simulated table and figure into ``out``.

    Parameters
    ----------
    out : pathlib.Path
        Output folder (created).
    trials : int
        Maps per seed.
    seeds : int
        Independent map batches, seeds ``0..seeds-1``.
    workers : int
        Worker processes for the Monte-Carlo runs.
    sensitivity : bool
        Also run the sensitivity axes.
    log : callable
        Receives one line of progress text at a time.
    progress_factory : callable, optional
        ``progress_factory(total, description)`` returns a context manager yielding
        ``update(n)`` or None (see ``ripf_nav.cli.bench.progress_bar``).

    Returns
    -------
    dict
        The summary also written to ``out/reproduction.json``.

    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    command = f'ripf-nav reproduce --out {out} --trials {trials} --seeds {seeds}'
    base = load_scenario('random_dense')
    log(f'Table 2: random_dense, {trials} maps x {seeds} seeds, '
        f'{", ".join(TABLE2_METHODS)}')
    table2_run = seeds_run(base, TABLE2_METHODS, trials, seeds, {}, workers, progress_factory,
                           'table2')
    table2 = public_summary(table2_run)
    table2['failure_analysis'] = failure_analysis(table2_run, base)
    table2['paper'] = PAPER_TABLE2
    table2['command_seed0'] = f'ripf-nav bench --trials {trials} --seed 0 --method all --json'
    for method in TABLE2_METHODS:
        row = table2['per_seed'][0]['results'][method]
        agg = table2['aggregate'][method]
        log(f"  {method:<7} seed 0: {row['success']:>3} success, {row['collision']} collision, "
            f"{row['timeout']} timeout; length {row['path_length_mean_m']} +- "
            f"{row['path_length_std_m']}; {seeds} seeds: {agg['success_t95']['mean']:.1f} "
            f"{agg['success_t95']['ci95']}")
    log(f"  {no_path_line(table2['no_path_pooled'], trials * seeds)}; successes on the "
        f"{table2['no_path_pooled']['maps_with_path']} with a path: " + ', '.join(
            f"{m} {table2['aggregate'][m]['success_where_path_pooled']}"
            for m in TABLE2_METHODS))
    figures = {'table2': str(plot_table2(out / 'table2.png', table2))}
    beyond = beyond_the_paper(base, trials, seeds, workers, log, progress_factory)

    log('Fig. 3: fields for start (0, 0), goal (4, 4), obstacle (2, 2)')
    fig3_runs = fig3_trajectories()
    figures['fig3'] = str(plot_fig3(out / 'fig3_fields.png', fig3_fields(), fig3_runs))
    log('Fig. 9 / Fig. 10: fixed local-minima map, point, unicycle and dynamics models')
    fixed = fixed_map_runs()
    figures['fig9'] = str(plot_fig9(out / 'fig9_trajectories.png', fixed))
    figures['fig10'] = str(plot_fig10(out / 'fig10_forces.png', fixed, 'point'))
    figures['fig10_unicycle'] = str(plot_fig10(out / 'fig10_forces_unicycle.png', fixed,
                                               'unicycle'))
    timeline = {model: encounter_times(fixed['runs'][model]['ri-apf'], fixed['scenario'],
                                       fixed['centres'], fixed['radii'])
                for model in ('unicycle', 'dynamics')}
    for model, runs in fixed['runs'].items():
        log(f'  {model:<9} ' + ', '.join(f"{m} {r['outcome']} at ({r['final_position'][0]:.2f},"
                                         f" {r['final_position'][1]:.2f})"
                                         for m, r in runs.items()))

    tables: List[Dict[str, Any]] = []
    if sensitivity:
        log(f'Sensitivity: one SPEC choice at a time, {seeds} seeds x {trials} maps')
        tables = run_sensitivity(base, table2_run, trials, seeds, workers, out, log,
                                 progress_factory)
        figures['sensitivity'] = str(plot_sensitivity(out / 'sensitivity.png', tables, trials))
    summary = {
        'command': command, 'date': datetime.date.today().isoformat(),
        'wall_time_s': None, 'machine': machine_info(),
        'intervals': 'success: Student-t 95 % over seeds (success_t95) and Wilson 95 % on the '
                     'pooled trials (success_pooled.wilson95); path length: Student-t 95 % over '
                     'the per-seed means of the successes',
        'table2': table2,
        'beyond_the_paper': beyond,
        'fig3': {method: dict(run) for method, run in fig3_runs.items()},
        'fig9': dict(fixed['runs']),
        'fig12_timeline_s': timeline,
        'sensitivity': tables, 'figures': figures,
    }
    summary = _strip(summary)
    summary['wall_time_s'] = round(time.perf_counter() - started, 1)
    (out / 'reproduction.json').write_text(json.dumps(summary, indent=2) + '\n')
    log(f"wrote {out / 'reproduction.json'} and {len(figures)} figures in "
        f"{summary['wall_time_s']} s")
    return summary

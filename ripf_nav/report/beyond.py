"""
``ripf-nav reproduce``'s "beyond the paper" section: ``ri-apf-plus`` beside the paper's methods.

The paper's Table 2 and Fig. 9 stay exactly as :mod:`ripf_nav.report.table2` and
:mod:`ripf_nav.report.figures` make them; this section runs ``ri-apf-plus`` (RI-APF with the
remedies of issue 12) on the same maps (same scenario, trials and seeds, so the same map
digests) in a run of its own, and on the fixed map in the three motion models, and prints one
line each, marked "ours, beyond the paper".
"""

from __future__ import annotations

from typing import Any, Callable, Dict, Optional

import numpy as np

from ripf_nav.core.simulation.scenarios import Scenario
from ripf_nav.core.simulation.trial_stats import BEYOND_LABEL, BEYOND_METHODS
from ripf_nav.report.figures import fixed_map_runs
from ripf_nav.report.table2 import public_summary, seeds_run

__all__ = ['BEYOND_LABEL', 'BEYOND_METHODS', 'beyond_the_paper', 'rotation_sign_changes']


def rotation_sign_changes(alpha: np.ndarray) -> int:
    """Count the sign changes of the applied rotation alpha over a run (zeros skipped)."""
    values = np.asarray(alpha, float).ravel()
    signs = np.sign(values[values != 0.0])
    return int((np.diff(signs) != 0).sum())


def beyond_the_paper(scenario: Scenario, trials: int, seeds: int, workers: int = 1,
                     log: Callable[[str], None] = lambda line: None,
                     progress_factory=None, fixed: bool = True) -> Dict[str, Any]:
    """
    Run ``ri-apf-plus`` on Table 2's maps (and the fixed map) and log it beside the paper.

    Parameters
    ----------
    scenario
        Table 2's scenario (``random_dense``).
    trials, seeds
        As Table 2's run: ``trials`` maps on seeds ``0..seeds-1``.
    workers
        Worker processes.
    log
        Receives one line at a time.
    progress_factory
        As :func:`ripf_nav.report.table2.seeds_run`.
    fixed
        Also run the fixed local-minima map in the point, unicycle and dynamics models.

    Returns
    -------
    dict
        ``label``, ``table2`` (the :func:`seeds_run` summary of ``ri-apf-plus``) and ``fixed``
        (per model: outcome, path length, final position, rotation-sign changes).

    """
    run = seeds_run(scenario, BEYOND_METHODS, trials, seeds, {}, workers, progress_factory,
                    'beyond')
    table = public_summary(run)
    log(f'Beyond the paper ({BEYOND_LABEL}): the same maps, {trials} maps x {seeds} seeds')
    for method in BEYOND_METHODS:
        row = table['per_seed'][0]['results'][method]
        agg = table['aggregate'][method]
        log(f"  {method:<11} seed 0: {row['success']:>3} success, {row['collision']} "
            f"collision, {row['timeout']} timeout; length {row['path_length_mean_m']} +- "
            f"{row['path_length_std_m']}; {seeds} seeds: {agg['success_t95']['mean']:.1f} "
            f"{agg['success_t95']['ci95']}; {agg['success_where_path_pooled']} successes on "
            f"the {table['no_path_pooled']['maps_with_path']} of {trials * seeds} maps with a "
            f'path  [{BEYOND_LABEL}]')
    summary: Dict[str, Any] = {'label': BEYOND_LABEL, 'table2': table, 'fixed': None}
    if fixed:
        runs = fixed_map_runs(methods=BEYOND_METHODS)['runs']
        summary['fixed'] = {}
        for model, by_method in runs.items():
            entry = by_method[BEYOND_METHODS[0]]
            trace: Optional[Dict[str, np.ndarray]] = entry.get('_trace')
            changes = rotation_sign_changes(trace['alpha']) if trace else None
            summary['fixed'][model] = {
                'outcome': entry['outcome'], 'path_length_m': entry['path_length_m'],
                'final_position': entry['final_position'],
                'rotation_sign_changes': changes}
        log('  fixed map, ri-apf-plus: ' + ', '.join(
            f"{model} {v['outcome']} ({v['path_length_m']:.2f} m, "
            f"{v['rotation_sign_changes']} rotation-sign changes)"
            for model, v in summary['fixed'].items()) + f'  [{BEYOND_LABEL}]')
    return summary

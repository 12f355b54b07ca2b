"""
Vary SPEC 9's [OURS] choices one at a time on the random dense map and draw the result.

Each axis of :func:`sensitivity_axes` is run over the same seeds as Table 2
(:func:`~ripf_nav.report.table2.seeds_run`); a modified map is written as a scenario file so
every row can be rerun with ``ripf-nav bench --scenario FILE``.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
import time
from typing import Any, Callable, Dict, List, Mapping, Sequence, Tuple

from matplotlib.figure import Figure
import numpy as np
from ripf_nav.core.simulation.bench_runs import with_random
from ripf_nav.core.simulation.scenarios import Scenario
from ripf_nav.core.simulation.trial_stats import PAPER_TABLE2
from ripf_nav.report.plotting import METHOD_COLOURS, save_figure
from ripf_nav.report.table2 import PAPER_METHODS, seeds_run
import yaml

Log = Callable[[str], None]


def sensitivity_axes(base: Scenario) -> List[Dict[str, Any]]:
    """
    Return the one-at-a-time variations of SPEC 9's [OURS] choices (rotation sign excluded).

    Each axis has a label, a ``key``, the ``baseline`` value's label, optional ``methods`` (the
    paper's three otherwise) and ``values``: ``(label, change)`` pairs where ``change`` holds
    ``random`` (new map parameters for :func:`~ripf_nav.core.simulation.bench_runs.with_random`)
    and/or ``set`` (parameter overrides).
    """
    def radius(low, high=None):
        return {'random': {'radius': (float(low), float(high if high is not None else low))}}

    def region(lo, hi):
        return {'random': {'region': (float(lo), float(hi), float(lo), float(hi))}}
    return [
        {'axis': 'obstacle radius R [m]', 'key': 'radius', 'baseline': '2',
         'values': [('1', radius(1)), ('3', radius(3)), ('5', radius(5)),
                    ('U(2, 6)', radius(2, 6)), ('U(4, 8)', radius(4, 8))]},
        {'axis': 'centre placement region', 'key': 'region', 'baseline': 'U[0, 120]^2',
         'values': [('U[0, 100]^2', region(0, 100)), ('U[10, 90]^2', region(10, 90)),
                    ('U[-10, 110]^2', region(-10, 110))]},
        {'axis': 'goal tolerance [m]', 'key': 'goal_tolerance', 'baseline': '0.5',
         'values': [('1', {'set': {'goal_tolerance': 1.0}}),
                    ('2', {'set': {'goal_tolerance': 2.0}})]},
        {'axis': 'point-model step s [m]', 'key': 'step', 'baseline': '0.1',
         'values': [(str(s), {'set': {'step': s}}) for s in (0.05, 0.2, 0.5, 1.0)]},
        {'axis': 'sigma reading (SPEC 3.1)', 'key': 'sigma', 'baseline': 'random_map',
         'methods': ('ri-apf', 'i-apf'),
         'values': [('random_map_alt', {'set': {'sigma': 'random_map_alt'}})]},
        {'axis': 'obstacle distance rho', 'key': 'distance_mode', 'baseline': 'center',
         'values': [('surface', {'set': {'distance_mode': 'surface'}})]},
        {'axis': 'motion model', 'key': 'model', 'baseline': 'point',
         'values': [('unicycle', {'set': {'model': 'unicycle'}})]},
        {'axis': 'rotation trigger', 'key': 'rotation_trigger', 'baseline': 'in_range',
         'methods': ('rt-apf', 'ri-apf'),
         'values': [('stalled', {'set': {'rotation_trigger': 'stalled'}})]},
    ]


def scenario_yaml(scenario: Scenario) -> Dict[str, Any]:
    """Return ``scenario`` as the YAML mapping :func:`parse_scenario` reads back."""
    data: Dict[str, Any] = {
        'name': scenario.name, 'frame_id': scenario.frame_id,
        'start': {'x': scenario.start[0], 'y': scenario.start[1], 'yaw': scenario.start[2]},
        'goal': {'x': scenario.goal[0], 'y': scenario.goal[1]},
        'obstacles': [{'x': float(c[0]), 'y': float(c[1]), 'radius': float(r)}
                      for c, r in zip(scenario.centres, scenario.radii)],
    }
    if scenario.bounds:
        data['bounds'] = list(scenario.bounds)
    if scenario.limits:
        data['limits'] = dict(scenario.limits)
    if scenario.random is not None:
        spec = scenario.random
        data['random'] = {'count': spec.count, 'radius': list(spec.radius),
                          'region': list(spec.region), 'start_clearance': spec.start_clearance,
                          'seed': spec.seed}
        if spec.near_goal_count:
            data['random']['near_goal'] = {'count': spec.near_goal_count,
                                           'distance': spec.near_goal_distance}
    data['params'] = {k: (list(v) if isinstance(v, tuple) else v)
                      for k, v in scenario.params.items()}
    return data


def scenario_variant(base: Scenario, change: Mapping[str, Any], slug: str,
                     folder: Path) -> Tuple[Scenario, Dict[str, Any], str]:
    """
    Apply one sensitivity ``change`` to ``base``.

    A ``random`` change gives a new scenario named ``{base.name}_{slug}``, written to
    ``folder/NAME.yaml``; a ``set`` change gives parameter overrides.

    Returns
    -------
    tuple
        ``(scenario, overrides, command)``: the command reruns the variant with
        ``ripf-nav bench``.

    """
    scenario = base
    if 'random' in change:
        scenario = with_random(base, **change['random'])
        scenario = dataclasses.replace(scenario, name=f'{base.name}_{slug}')
    overrides = dict(change.get('set', {}))
    if 'random' in change:
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f'{scenario.name}.yaml'
        path.write_text(f'# {base.name} with random: {change["random"]} (ripf-nav reproduce)\n'
                        + yaml.safe_dump(scenario_yaml(scenario), sort_keys=False))
        command = f'ripf-nav bench --scenario {path}'
    else:
        command = 'ripf-nav bench ' + ' '.join(f'--set {k}={v}' for k, v in overrides.items())
    return scenario, overrides, command


def _slug(text: str) -> str:
    """Return ``text`` as a lower-case file-name fragment (non-alphanumerics as ``_``)."""
    return ''.join(ch if ch.isalnum() else '_' for ch in text).strip('_').lower()


def run_sensitivity(base: Scenario, baseline: Dict[str, Any], trials: int, seeds: int,
                    workers: int, out: Path, log: Log, progress_factory=None
                    ) -> List[Dict[str, Any]]:
    """
    Run every axis of :func:`sensitivity_axes` over the same seeds as ``baseline``.

    Returns one table per axis; each row holds one value's aggregates (95 % intervals) and the
    command that reruns it.
    """
    tables = []
    for axis in sensitivity_axes(base):
        methods = axis.get('methods', PAPER_METHODS)
        rows = [{'value': axis['baseline'], 'baseline': True,
                 'command': f'ripf-nav bench --trials {trials} --seed S (S = 0..{seeds - 1})',
                 'aggregate': {m: baseline['aggregate'][m] for m in methods}}]
        for value, change in axis['values']:
            scenario, overrides, command = scenario_variant(base, change,
                                                            f"{axis['key']}_{_slug(value)}",
                                                            out / 'scenarios')
            started = time.perf_counter()
            run = seeds_run(scenario, methods, trials, seeds, overrides, workers,
                            progress_factory, f"{axis['key']}={value}")
            log(f"  {axis['axis']} = {value}: " + ', '.join(
                f"{m} {run['aggregate'][m]['success_t95']['mean']:.1f}" for m in methods)
                + f' successes per {trials} ({time.perf_counter() - started:.1f} s)')
            if tuple(methods) != PAPER_METHODS:
                command += f" --method {','.join(methods)}"
            rows.append({'value': value, 'baseline': False,
                         'command': f'{command} --trials {trials} --seed S '
                                    f'(S = 0..{seeds - 1})',
                         'aggregate': run['aggregate'], 'wall_time_s': run['wall_time_s']})
        tables.append({'axis': axis['axis'], 'key': axis['key'], 'methods': list(methods),
                       'rows': rows})
    return tables


def plot_sensitivity(path: Path, tables: Sequence[Mapping[str, Any]], trials: int) -> Path:
    """Plot the successes (mean over seeds, t 95 %) for each value of each sensitivity axis."""
    fig = Figure(figsize=(18, 8))
    axes = fig.subplots(2, math.ceil(len(tables) / 2))
    for ax, table in zip(axes.flat, tables):
        values = [row['value'] for row in table['rows']]
        x = np.arange(len(values))
        width = 0.8 / len(table['methods'])
        for k, method in enumerate(table['methods']):
            means, low, high = [], [], []
            for row in table['rows']:
                t95 = row['aggregate'][method]['success_t95']
                mean = t95['mean']
                ci = t95['ci95'] or [mean, mean]
                means.append(mean)
                low.append(mean - ci[0])
                high.append(ci[1] - mean)
            ax.bar(x + (k - (len(table['methods']) - 1) / 2) * width, means, width,
                   yerr=[low, high], capsize=2, color=METHOD_COLOURS[method],
                   label=method.upper())
            if method in PAPER_TABLE2:
                ax.axhline(PAPER_TABLE2[method]['success'], color=METHOD_COLOURS[method],
                           ls=':', lw=1.0)
        ax.set_xticks(x, [f'{v}*' if row['baseline'] else v
                          for v, row in zip(values, table['rows'])], fontsize=7)
        ax.set_title(table['axis'], fontsize=9)
        ax.set_ylim(0, trials)
        ax.grid(alpha=0.3, axis='y')
        ax.legend(fontsize=6)
    for ax in list(axes.flat)[len(tables):]:
        ax.axis('off')
    fig.suptitle(f'Sensitivity: successes per {trials} maps, mean over seeds with t 95 % '
                 "intervals (* = SPEC default; dotted: the paper's Table 2)", fontsize=11)
    fig.tight_layout()
    return save_figure(fig, path)

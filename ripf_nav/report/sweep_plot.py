"""
The figure of a sweep: success rate over the swept parameters, one panel per method.

Success rate = successes / trials summed over the seeds of a grid point. Two swept parameters:
a heatmap per method; one: a line per method; three or more: heatmaps over the first two with
the others at their first value (named in the title); none: one bar per method. Like every
:mod:`ripf_nav.report` module, matplotlib through ``Figure`` only (no pyplot).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, Sequence, Tuple

from matplotlib.figure import Figure
import numpy as np
from ripf_nav.report.plotting import METHOD_COLOURS, save_figure


def success_rates(rows: Sequence[Dict[str, Any]]) -> Dict[Tuple[str, Tuple], float]:
    """Return success / trials per (method, grid point as sorted items), over the seeds."""
    totals: Dict[Tuple[str, Tuple], list] = {}
    for row in rows:
        key = (row['method'], tuple(sorted(row['params'].items())))
        total = totals.setdefault(key, [0, 0])
        total[0] += row['success']
        total[1] += row['trials']
    return {key: s / t for key, (s, t) in totals.items() if t}


def _label(value: Any) -> str:
    return f'{value:.4g}' if isinstance(value, float) else str(value)


def _colour(method: str, index: int) -> str:
    return METHOD_COLOURS.get(method, ('tab:green', 'tab:brown', 'tab:pink')[index % 3])


def plot_sweep(path, rows: Sequence[Dict[str, Any]], spec) -> Path:
    """
    Draw the success-rate figure of a sweep's rows to ``path`` (PNG).

    Parameters
    ----------
    path : str or pathlib.Path
        Output file.
    rows : list of dict
        Sweep rows (method, params, seed, trials, success, ...).
    spec : ripf_nav.io.sweep_spec.SweepSpec
        The spec (methods and grid order).

    Returns
    -------
    pathlib.Path
        ``path``.

    """
    rates = success_rates(rows)
    grid = list(spec.grid)
    methods = list(spec.methods)
    rest = {name: values[0] for name, values in grid[2:]}

    def rate(method: str, point: Dict[str, Any]) -> float:
        return rates.get((method, tuple(sorted({**point, **rest}.items()))), np.nan)

    if len(grid) >= 2:
        (xname, xs), (yname, ys) = grid[0], grid[1]
        fig = Figure(figsize=(3.3 * len(methods) + 1.0, 3.4), layout='constrained')
        axes = np.atleast_1d(fig.subplots(1, len(methods), squeeze=False)[0])
        image = None
        for ax, method in zip(axes, methods):
            values = np.array([[rate(method, {xname: x, yname: y}) for x in xs] for y in ys])
            image = ax.imshow(values, origin='lower', vmin=0.0, vmax=1.0, cmap='viridis',
                              aspect='auto')
            for (i, j), value in np.ndenumerate(values):
                if np.isfinite(value):
                    ax.text(j, i, f'{value:.2f}', ha='center', va='center', fontsize=7,
                            color='white' if value < 0.6 else 'black')
            ax.set_xticks(range(len(xs)), [_label(x) for x in xs], fontsize=7)
            ax.set_yticks(range(len(ys)), [_label(y) for y in ys], fontsize=7)
            ax.set_xlabel(xname)
            if ax is axes[0]:                # the panels share their y values
                ax.set_ylabel(yname)
            ax.set_title(method)
        fig.colorbar(image, ax=list(axes), label='success rate')
    elif len(grid) == 1:
        name, xs = grid[0]
        fig = Figure(figsize=(6, 4))
        ax = fig.subplots()
        for i, method in enumerate(methods):
            ax.plot(range(len(xs)), [rate(method, {name: x}) for x in xs], marker='o',
                    label=method, color=_colour(method, i))
        ax.set_xticks(range(len(xs)), [_label(x) for x in xs])
        ax.set_xlabel(name)
        ax.set_ylabel('success rate')
        ax.set_ylim(-0.02, 1.02)
        ax.legend()
    else:
        fig = Figure(figsize=(6, 4))
        ax = fig.subplots()
        ax.bar(methods, [rate(method, {}) for method in methods],
               color=[_colour(m, i) for i, m in enumerate(methods)])
        ax.set_ylabel('success rate')
        ax.set_ylim(0, 1)
    fixed = ', '.join(f'{k} = {_label(v)}' for k, v in rest.items())
    fig.suptitle(f'{spec.scenario_name}: {spec.trials} maps x {len(spec.seeds)} seeds, '
                 f'{spec.model} model' + (f' ({fixed})' if fixed else ''), fontsize=9)
    return save_figure(fig, path)

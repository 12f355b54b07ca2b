"""
Run the paper's Table 2 (random dense map) over several seeds and draw it.

Each seed is an independent batch of ``T`` maps (SPEC 8) run with SPEC's defaults for every
[OURS] choice; seed 0 is the headline and the spread over seeds gives 95 % intervals: success
counts get a Student-t interval over the seeds and a Wilson interval on the pooled trials,
path lengths a t-interval over the per-seed means.  :func:`failure_analysis` bins the
outcomes by the goal's nearest obstacle centre (SPEC 10.7).
"""

from __future__ import annotations

from contextlib import nullcontext
import math
from pathlib import Path
import time
from typing import Any, Dict, List, Mapping, Sequence

from matplotlib.figure import Figure
import numpy as np
from ripf_nav.core.simulation.bench_runs import (BenchSetup, maps_with_path, progress_total,
                                                 run_methods)
from ripf_nav.core.simulation.offline_loop import SUCCESS, TIMEOUT
from ripf_nav.core.simulation.scenarios import Scenario
from ripf_nav.core.simulation.trial_stats import (PAPER_TABLE2, summarize, t_interval,
                                                  wilson_interval)
from ripf_nav.io.config import effective_params
from ripf_nav.report.plotting import METHOD_COLOURS, save_figure

PAPER_METHODS = ('tapf', 'rt-apf', 'ri-apf')
#: Table 2's methods plus I-APF (improved attraction, no rotation) as a diagnostic row.
TABLE2_METHODS = PAPER_METHODS + ('i-apf',)
#: Bins of the goal's nearest obstacle centre [m].  SPEC 10.7: RI-APF's GNRON fix needs
#: |sum F_rep(goal)| below k_att sigma_min = 8.96, i.e. (one obstacle) no centre within 8.6 m.
GNRON_RADIUS_BINS = (0.0, 4.0, 8.6, 12.0, 20.0, math.inf)


def _setup(scenario: Scenario, methods: Sequence[str], trials: int, seed: int,
           overrides: Mapping[str, Any]) -> BenchSetup:
    """Return the bench setup of ``methods`` on ``scenario`` with ``overrides`` applied."""
    params, sim = [], None
    for method in methods:
        planner, sim = effective_params(scenario, None, {**overrides, 'method': method})
        params.append(planner)
    return BenchSetup(scenario, tuple(methods), tuple(params), sim, trials, seed)


def no_path_line(no_path: Dict[str, int], maps: int) -> str:
    """Return "maps without a path: K of N (goal covered a, start covered b, separated c)"."""
    return (f"maps without a path: {maps - no_path['maps_with_path']} of {maps} (goal covered "
            f"{no_path['goal_covered']}, start covered {no_path['start_covered']}, separated "
            f"{no_path['separated']})")


def nearest_obstacle_to_goal(scenario: Scenario, centres: np.ndarray) -> np.ndarray:
    """
    Return the distance from the goal to the nearest obstacle centre of each map.

    ``centres`` ``(T, N, 2)`` [m]; the result is ``(T,)`` [m], ``inf`` on maps without
    obstacles.
    """
    if not centres.shape[1]:
        return np.full(centres.shape[0], np.inf)
    return np.linalg.norm(centres - np.asarray(scenario.goal), axis=-1).min(-1)


def seeds_run(scenario: Scenario, methods: Sequence[str], trials: int, seeds: int,
              overrides: Mapping[str, Any], workers: int = 1,
              progress_factory=None, label: str = '') -> Dict[str, Any]:
    """
    Run every method on seeds ``0..seeds-1`` (``trials`` maps each).

    Returns the per-seed rows and the aggregates over the seeds (success t-interval, pooled
    Wilson interval, path-length t-interval); the maps without a path are counted apart
    (``no_path`` per seed and pooled, ``success_where_path_pooled`` per method); keys starting
    with ``_`` hold the per-map arrays that :func:`failure_analysis` reads and
    :func:`public_summary` drops.
    """
    per_seed: List[Dict[str, Any]] = []
    outcomes: Dict[str, List[np.ndarray]] = {m: [] for m in methods}
    lengths: Dict[str, List[np.ndarray]] = {m: [] for m in methods}
    nearest: List[np.ndarray] = []
    has_path: List[np.ndarray] = []
    finals: Dict[str, List[np.ndarray]] = {m: [] for m in methods}
    started = time.perf_counter()
    setup = None
    for seed in range(seeds):
        setup = _setup(scenario, methods, trials, seed, overrides)
        total = progress_total(setup.sim, trials * len(methods), workers)
        context = (progress_factory(total, f'{label} seed {seed}') if progress_factory
                   else nullcontext(None))
        with context as update:
            results, digests, maps = run_methods(setup, workers=workers, progress=update)
        goal = np.asarray(scenario.goal, float)
        rows = {}
        for method, params in zip(methods, setup.params):
            rows[method] = summarize(results[method], goal, params.d_safe)
            outcomes[method].append(results[method].outcome)
            lengths[method].append(results[method].path_length)
            finals[method].append(results[method].final_position)
        path, no_path = maps_with_path(maps, setup.params[0])
        has_path.append(path)
        per_seed.append({'seed': seed, 'maps_sha256': digests[methods[0]], 'no_path': no_path,
                         'results': rows})
        nearest.append(nearest_obstacle_to_goal(scenario, maps[2]))
    aggregate = {}
    path = np.concatenate(has_path)
    no_path_pooled = {key: sum(row['no_path'][key] for row in per_seed)
                      for key in per_seed[0]['no_path']}
    for method in methods:
        counts = [row['results'][method]['success'] for row in per_seed]
        means = [row['results'][method]['path_length_mean_m'] for row in per_seed]
        outcome = np.concatenate(outcomes[method])
        length = np.concatenate(lengths[method])
        success = outcome == SUCCESS
        k, n = int(success.sum()), int(outcome.size)
        aggregate[method] = {
            'success_per_seed': counts,
            'success_t95': t_interval(counts),
            'success_pooled': {'success': k, 'trials': n,
                               'wilson95': [round(v, 4) for v in wilson_interval(k, n)]},
            'collision_pooled': int((outcome == 1).sum()),
            'timeout_pooled': int((outcome == TIMEOUT).sum()),
            'success_where_path_pooled': int((success & path).sum()),
            'timeout_near_goal_pooled': sum(r['results'][method]['timeout_near_goal']
                                            for r in per_seed),
            'path_length_per_seed_mean_m': means,
            'path_length_t95_m': t_interval(means),
            'path_length_pooled_m': {
                'mean': float(length[success].mean()) if k else None,
                'std': float(length[success].std(ddof=1)) if k > 1 else None},
        }
    return {'scenario': scenario.name, 'trials': trials, 'seeds': list(range(seeds)),
            'model': setup.sim.model, 'overrides': dict(overrides), 'methods': list(methods),
            'per_seed': per_seed, 'no_path_pooled': no_path_pooled, 'aggregate': aggregate,
            'wall_time_s': round(time.perf_counter() - started, 2),
            '_nearest': np.concatenate(nearest), '_outcomes': {
                m: np.concatenate(outcomes[m]) for m in methods},
            '_finals': {m: np.concatenate(finals[m]) for m in methods}}


def failure_analysis(run: Dict[str, Any], scenario: Scenario) -> Dict[str, Any]:
    """
    Return each method's success rate against the goal's nearest obstacle centre (SPEC 10.7).

    The paper says RI-APF fails "when random obstacles are very close to or overlap with the
    target point"; SPEC 10.7 predicts failure whenever an obstacle centre is within ~8.6 m.
    """
    nearest = run['_nearest']
    bins = GNRON_RADIUS_BINS
    out: Dict[str, Any] = {'bins_m': [b if math.isfinite(b) else None for b in bins],
                           'maps_per_bin': [], 'success_rate': {}}
    index = np.digitize(nearest, bins[1:-1])
    out['maps_per_bin'] = [int((index == i).sum()) for i in range(len(bins) - 1)]
    for method, outcome in run['_outcomes'].items():
        rates = []
        for i in range(len(bins) - 1):
            chosen = index == i
            rates.append(round(float((outcome[chosen] == SUCCESS).mean()), 4)
                         if chosen.any() else None)
        failures = outcome != SUCCESS
        out['success_rate'][method] = rates
        out.setdefault('failures_with_obstacle_within_8_6_m', {})[method] = (
            f'{int((failures & (nearest <= 8.6)).sum())}/{int(failures.sum())}')
    return out


def public_summary(run: Dict[str, Any]) -> Dict[str, Any]:
    """Return ``run`` without its ``_``-prefixed per-map arrays (the JSON-ready part)."""
    return {k: v for k, v in run.items() if not k.startswith('_')}


def plot_bench_table(path: Path, report: Mapping[str, Any]) -> Path:
    """Plot one ``bench`` report: successes (ours vs the paper) and path lengths."""
    rows = report['results']
    methods = [r['method'] for r in rows]
    x = np.arange(len(rows))
    fig = Figure(figsize=(11, 4))
    ax1, ax2 = fig.subplots(1, 2)
    ours = [r['success'] for r in rows]
    low = [r['success'] - r['success_wilson95'][0] * report['trials'] for r in rows]
    high = [r['success_wilson95'][1] * report['trials'] - r['success'] for r in rows]
    ax1.bar(x - 0.2, ours, 0.4, yerr=[low, high], capsize=3, label='ours (Wilson 95 %)',
            color=[METHOD_COLOURS.get(m, '0.5') for m in methods])
    paper = [r['paper']['success'] if r['paper'] else np.nan for r in rows]
    ax1.bar(x + 0.2, paper, 0.4, color='0.75', hatch='//', label='paper, Table 2')
    ax1.set_xticks(x, [m.upper() for m in methods])
    ax1.set_ylabel(f"successes of {report['trials']}")
    ax1.set_title(f"{report['scenario']}, seed {report['seed']}, {report['model']} model")
    ax1.legend(fontsize=8)
    for i, r in enumerate(rows):
        if r['path_length_mean_m'] is not None:
            ax2.errorbar(i - 0.1, r['path_length_mean_m'], yerr=r['path_length_std_m'] or 0.0,
                         fmt='o', color=METHOD_COLOURS.get(r['method'], '0.5'), capsize=4)
        if r['paper']:
            ax2.errorbar(i + 0.1, r['paper']['path_length_mean_m'],
                         yerr=r['paper']['path_length_std_m'], fmt='s', color='0.5',
                         capsize=4)
    ax2.set_xticks(x, [m.upper() for m in methods])
    ax2.set_ylabel('path length of successes [m], mean +- std')
    ax2.set_title('circles: ours, squares: paper')
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3, axis='y')
    return save_figure(fig, path)


def plot_table2(path: Path, table2: Mapping[str, Any]) -> Path:
    """
    Plot Table 2: successes and path lengths, ours beside the paper's, and a table.

    Successes of seed 0, their mean over the seeds with a t 95 % interval, and the paper's.
    """
    aggregate = table2['aggregate']
    methods = list(aggregate)
    headline = table2['per_seed'][0]['results']
    x = np.arange(len(methods))
    fig = Figure(figsize=(17, 4.6))
    axes = fig.subplots(1, 3, gridspec_kw={'width_ratios': [1.0, 1.0, 1.6]})
    ax1, ax2, ax3 = axes
    seed0 = [headline[m]['success'] for m in methods]
    means = [aggregate[m]['success_t95']['mean'] for m in methods]
    ci = [aggregate[m]['success_t95']['ci95'] or [v, v] for m, v in zip(methods, means)]
    ax1.bar(x - 0.27, seed0, 0.27, color=[METHOD_COLOURS[m] for m in methods], label='seed 0')
    ax1.bar(x, means, 0.27, color=[METHOD_COLOURS[m] for m in methods], alpha=0.5,
            yerr=[[m - c[0] for m, c in zip(means, ci)], [c[1] - m for m, c in zip(means, ci)]],
            capsize=3, label=f"mean of {len(table2['seeds'])} seeds, t 95 %")
    paper = [PAPER_TABLE2[m]['success'] if m in PAPER_TABLE2 else np.nan for m in methods]
    ax1.bar(x + 0.27, paper, 0.27, color='0.75', hatch='//', label='paper')
    ax1.set_xticks(x, [m.upper() for m in methods])
    ax1.set_ylabel(f"successes of {table2['trials']}")
    ax1.set_title('Table 2: successes')
    ax1.legend(fontsize=7)
    for i, m in enumerate(methods):
        row = headline[m]
        if row['path_length_mean_m'] is not None:
            ax2.errorbar(i - 0.15, row['path_length_mean_m'], yerr=row['path_length_std_m'] or 0,
                         fmt='o', color=METHOD_COLOURS[m], capsize=4)
        t95 = aggregate[m]['path_length_t95_m']
        if t95['mean'] is not None and t95['ci95']:
            ax2.errorbar(i, t95['mean'], yerr=[[t95['mean'] - t95['ci95'][0]],
                                               [t95['ci95'][1] - t95['mean']]],
                         fmt='D', color=METHOD_COLOURS[m], alpha=0.5, capsize=4)
        if m in PAPER_TABLE2:
            ax2.errorbar(i + 0.15, PAPER_TABLE2[m]['path_length_mean_m'],
                         yerr=PAPER_TABLE2[m]['path_length_std_m'], fmt='s', color='0.5',
                         capsize=4)
    ax2.set_xticks(x, [m.upper() for m in methods])
    ax2.set_ylabel('path length of successes [m]')
    ax2.set_title('o seed 0 (+-std), D seed means (t 95 %), s paper', fontsize=9)
    ax3.axis('off')
    cells = []
    for m in methods:
        row = headline[m]
        agg = aggregate[m]
        ours_len = ('-' if row['path_length_mean_m'] is None else
                    f"{row['path_length_mean_m']:.2f} +- {row['path_length_std_m'] or 0:.2f}")
        t95 = agg['success_t95']
        ci_text = (f"{t95['mean']:.1f} [{t95['ci95'][0]:.1f}, {t95['ci95'][1]:.1f}]"
                   if t95['ci95'] else f"{t95['mean']:.1f}")
        paper_row = PAPER_TABLE2.get(m)
        cells.append([m.upper(), f"{row['success']}/{row['collision']}/{row['timeout']}",
                      ours_len, ci_text,
                      (f"{paper_row['success']}  {paper_row['path_length_mean_m']:.2f} +- "
                       f"{paper_row['path_length_std_m']:.2f}") if paper_row else '-'])
    table = ax3.table(cellText=cells, colLabels=['method', 'S/C/T, seed 0', 'L, seed 0 [m]',
                                                 f"S, {len(table2['seeds'])} seeds [t 95 %]",
                                                 'paper: S, L [m]'],
                      colWidths=[0.12, 0.16, 0.22, 0.24, 0.26], loc='center', cellLoc='center')
    table.auto_set_font_size(False)
    table.set_fontsize(7.5)
    table.scale(1.0, 1.7)
    ax3.set_title('S successes, C collisions, T timeouts; L path length of successes, '
                  'mean +- std', fontsize=8)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3, axis='y')
    fig.suptitle(f"random dense map, {table2['model']} model, SPEC defaults "
                 f"({table2['trials']} maps per seed)", fontsize=10)
    return save_figure(fig, path)

"""Reproduction of the paper's simulations: Table 2, Fig. 3, Fig. 9, Fig. 10, sensitivity tables.

Entry point :func:`run_reproduction` (``ripf-nav reproduce``) writes into one folder:

* ``table2.png`` and the ``table2`` section of ``reproduction.json``: the random dense map
  (SPEC 8) with SPEC's defaults for every [OURS] choice, seeds ``0..S-1`` of ``T`` maps each;
  seed 0 is the headline, the spread over seeds gives 95 % intervals;
* ``fig3_fields.png``: attractive, repulsive and total fields of TAPF, improved attraction and
  rotated improved attraction for start (0, 0), goal (4, 4), obstacle (2, 2);
* ``fig9_trajectories.png``: the fixed local-minima map with the point, unicycle and dynamics
  models;
* ``fig10_forces.png``: attraction and per-obstacle repulsion along each Fig. 9 run;
* ``sensitivity.png`` and ``sensitivity`` in the JSON: one [OURS] choice varied at a time;
* ``scenarios/*.yaml``: the modified random maps, so every row can be rerun with
  ``ripf-nav bench --scenario FILE``.

Intervals: success counts get a Student-t interval over the seeds (each seed an independent
batch of maps) and a Wilson interval on the pooled trials; path lengths a t-interval over the
per-seed means.  matplotlib (Agg) is imported here and in :mod:`ripf_nav.report.plotting` only.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import math
import time
from contextlib import nullcontext
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402

from ripf_nav.core import fields  # noqa: E402
from ripf_nav.core.montecarlo import (PAPER_TABLE2, BenchSetup, dynamics_motion_factory,  # noqa: E402
                                 machine_info, progress_total, run_methods, summarize,
                                 t_interval, wilson_interval, with_random)
from ripf_nav.io.config import effective_params  # noqa: E402
from ripf_nav.core.params import PlannerParams, SimulationParams  # noqa: E402
from ripf_nav.core.scenarios import Scenario  # noqa: E402
from ripf_nav.io.scenarios import load_scenario  # noqa: E402
from ripf_nav.core.simulate import OUTCOME_NAMES, SUCCESS, TIMEOUT, simulate  # noqa: E402

METHOD_COLOURS = {'tapf': 'tab:red', 'rt-apf': 'tab:orange', 'i-apf': 'tab:purple',
                  'ri-apf': 'tab:blue'}
PAPER_METHODS = ('tapf', 'rt-apf', 'ri-apf')
#: Table 2's methods plus I-APF (improved attraction, no rotation) as a diagnostic row.
TABLE2_METHODS = PAPER_METHODS + ('i-apf',)
#: Bins of the goal's nearest obstacle centre [m].  SPEC 10.7: RI-APF's GNRON fix needs
#: |sum F_rep(goal)| below k_att sigma_min = 8.96, i.e. (one obstacle) no centre within 8.6 m.
GNRON_RADIUS_BINS = (0.0, 4.0, 8.6, 12.0, 20.0, math.inf)

Log = Callable[[str], None]


# --------------------------------------------------------------------------- Monte Carlo


def _setup(scenario: Scenario, methods: Sequence[str], trials: int, seed: int,
           overrides: Mapping[str, Any]) -> BenchSetup:
    params, sim = [], None
    for method in methods:
        planner, sim = effective_params(scenario, None, {**overrides, 'method': method})
        params.append(planner)
    return BenchSetup(scenario, tuple(methods), tuple(params), sim, trials, seed)


def nearest_obstacle_to_goal(scenario: Scenario, centres: np.ndarray) -> np.ndarray:
    """Distance from the goal to the nearest obstacle centre of each map, ``(T,)`` [m]."""
    if not centres.shape[1]:
        return np.full(centres.shape[0], np.inf)
    return np.linalg.norm(centres - np.asarray(scenario.goal), axis=-1).min(-1)


def seeds_run(scenario: Scenario, methods: Sequence[str], trials: int, seeds: int,
              overrides: Mapping[str, Any], workers: int = 1,
              progress_factory=None, label: str = '') -> Dict[str, Any]:
    """Every method on seeds ``0..seeds-1`` (``trials`` maps each); per-seed and aggregates."""
    per_seed: List[Dict[str, Any]] = []
    outcomes: Dict[str, List[np.ndarray]] = {m: [] for m in methods}
    lengths: Dict[str, List[np.ndarray]] = {m: [] for m in methods}
    nearest: List[np.ndarray] = []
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
        per_seed.append({'seed': seed, 'maps_sha256': digests[methods[0]], 'results': rows})
        nearest.append(nearest_obstacle_to_goal(scenario, maps[2]))
    aggregate = {}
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
            'per_seed': per_seed, 'aggregate': aggregate,
            'wall_time_s': round(time.perf_counter() - started, 2),
            '_nearest': np.concatenate(nearest), '_outcomes': {
                m: np.concatenate(outcomes[m]) for m in methods},
            '_finals': {m: np.concatenate(finals[m]) for m in methods}}


def failure_analysis(run: Dict[str, Any], scenario: Scenario) -> Dict[str, Any]:
    """Success rate of each method against the goal's nearest obstacle centre (SPEC 10.7).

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


def _public(run: Dict[str, Any]) -> Dict[str, Any]:
    return {k: v for k, v in run.items() if not k.startswith('_')}


def sensitivity_axes(base: Scenario) -> List[Dict[str, Any]]:
    """The one-at-a-time variations of SPEC 9's [OURS] choices (rotation sign excluded)."""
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
    """A :class:`Scenario` as the YAML mapping :func:`parse_scenario` reads back."""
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
    data['params'] = {k: (list(v) if isinstance(v, tuple) else v)
                      for k, v in scenario.params.items()}
    return data


def _variant(base: Scenario, change: Mapping[str, Any], slug: str,
             folder: Path) -> Tuple[Scenario, Dict[str, Any], str]:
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
    return ''.join(ch if ch.isalnum() else '_' for ch in text).strip('_').lower()


def run_sensitivity(base: Scenario, baseline: Dict[str, Any], trials: int, seeds: int,
                    workers: int, out: Path, log: Log, progress_factory=None
                    ) -> List[Dict[str, Any]]:
    """Every axis of :func:`sensitivity_axes` over the same seeds; rows with 95 % intervals."""
    tables = []
    for axis in sensitivity_axes(base):
        methods = axis.get('methods', PAPER_METHODS)
        rows = [{'value': axis['baseline'], 'baseline': True,
                 'command': f'ripf-nav bench --trials {trials} --seed S (S = 0..{seeds - 1})',
                 'aggregate': {m: baseline['aggregate'][m] for m in methods}}]
        for value, change in axis['values']:
            scenario, overrides, command = _variant(base, change,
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


# --------------------------------------------------------------------------- fixed map runs


def fixed_map_runs(scenario_name: str = 'fixed_local_minima',
                   methods: Sequence[str] = TABLE2_METHODS) -> Dict[str, Any]:
    """Fig. 9 and Fig. 10: each method on the fixed map, point, unicycle and dynamics models."""
    scenario = load_scenario(scenario_name)
    centres, radii = scenario.obstacles(1)
    start = np.array([scenario.start])
    goal = np.array([scenario.goal])
    runs: Dict[str, Dict[str, Any]] = {}
    for model in ('point', 'unicycle', 'dynamics'):
        runs[model] = {}
        for method in methods:
            planner, sim = effective_params(scenario, None, {'method': method, 'model': model})
            motion = (dynamics_motion_factory(start[0], planner, sim) if model == 'dynamics'
                      else None)
            result = simulate(start, goal, centres, radii, planner, sim, record=True,
                              motion=motion)
            entry = {'outcome': OUTCOME_NAMES[int(result.outcome[0])],
                     'path_length_m': round(float(result.path_length[0]), 4),
                     'cycles': int(result.cycles[0]),
                     'final_position': [round(float(v), 4) for v in result.final_position[0]],
                     'distance_to_goal_m': round(float(np.linalg.norm(
                         result.final_position[0] - goal[0])), 4),
                     'min_clearance_m': round(float(result.min_clearance[0]), 4),
                     '_trace': result.trace, '_params': planner, '_sim': sim}
            if motion is not None:
                entry.update(motion.summary())
                entry['_time'] = motion.arrays()['t']
            runs[model][method] = entry
    return {'scenario': scenario, 'centres': centres[0], 'radii': radii[0], 'runs': runs}


def per_obstacle_forces(positions: np.ndarray, scenario: Scenario, centres: np.ndarray,
                        radii: np.ndarray, params: PlannerParams
                        ) -> Tuple[np.ndarray, np.ndarray]:
    """|F_att| ``(K,)`` before rotation and |F_rep,j| ``(K, N)`` along a trajectory ``(K, 2)``."""
    from ripf_nav.core.planner import attractive_force
    goal = np.asarray(scenario.goal, float)
    attraction = np.linalg.norm(attractive_force(positions, goal, params), axis=-1)
    rho, gradient = fields.obstacle_distances(positions, centres, radii, params.distance_mode)
    repulsion = np.linalg.norm(fields.repulsive_forces(rho, gradient, params.k_rep,
                                                       params.d_safe), axis=-1)
    return attraction, repulsion


def encounter_times(entry: Dict[str, Any], scenario: Scenario, centres: np.ndarray,
                    radii: np.ndarray) -> Dict[str, Optional[float]]:
    """First time [s] each obstacle group is within d* (Fig. 12's timeline: 2 s, 8 s, 18 s)."""
    params = entry['_params']
    positions = entry['_trace']['position'][1:, 0, :]
    times = entry.get('_time')
    if times is None:
        times = np.arange(1, len(positions) + 1) * entry['_sim'].dt
    _, repulsion = per_obstacle_forces(positions, scenario, centres, radii, params)
    groups = {'O1/O2 gap (paper t = 2 s)': [0, 1], 'O3 collinear (paper t = 8 s)': [2],
              'O4/O5 GNRON (paper t = 18 s)': [3, 4]}
    out: Dict[str, Optional[float]] = {}
    for name, columns in groups.items():
        hit = np.flatnonzero((repulsion[:, columns] > 0.0).any(-1))
        out[name] = round(float(times[hit[0]]), 2) if hit.size else None
    return out


# --------------------------------------------------------------------------- figures


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches='tight')
    plt.close(fig)
    return path


def plot_bench_table(path: Path, report: Mapping[str, Any]) -> Path:
    """One ``bench`` report: successes (ours vs the paper) and path lengths, with a table."""
    rows = report['results']
    methods = [r['method'] for r in rows]
    x = np.arange(len(rows))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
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
    return _save(fig, path)


def plot_table2(path: Path, table2: Mapping[str, Any]) -> Path:
    """Table 2: successes (seed 0, mean over seeds with t-95 %, paper) and path lengths."""
    aggregate = table2['aggregate']
    methods = list(aggregate)
    headline = table2['per_seed'][0]['results']
    x = np.arange(len(methods))
    fig, axes = plt.subplots(1, 3, figsize=(17, 4.6),
                             gridspec_kw={'width_ratios': [1.0, 1.0, 1.6]})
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
    return _save(fig, path)


def fig3_fields(resolution: int = 161) -> Dict[str, Any]:
    """Fig. 3's fields on a grid: start (0, 0), goal (4, 4), obstacle (2, 2), Table 3 gains."""
    params = PlannerParams()
    goal = np.array([4.0, 4.0])
    centres = np.array([[2.0, 2.0]])
    radii = np.array([0.2])
    axis = np.linspace(-0.5, 4.5, resolution)
    gx, gy = np.meshgrid(axis, axis)
    points = np.stack([gx, gy], -1)
    rho, gradient = fields.obstacle_distances(points, centres, radii)
    rep_u = fields.repulsive_potential(rho, params.k_rep, params.d_safe).sum(-1)
    rep_f = fields.repulsive_forces(rho, gradient, params.k_rep, params.d_safe).sum(-2)
    sigma = fields.SIGMA_FUNCTIONS[params.sigma]
    tapf_u = fields.traditional_attractive_potential(points, goal, params.k_att)
    tapf_f = fields.traditional_attractive_force(points, goal, params.k_att)
    imp_u = fields.improved_attractive_potential(points, goal, params.k_att, sigma,
                                                 params.sigma_lambda)
    imp_f = fields.improved_attractive_force(points, goal, params.k_att, sigma,
                                             params.sigma_lambda)
    in_range = (rho <= params.d_safe).any(-1)
    alpha = np.where(in_range, fields.rotation_angle(imp_f, rep_f, params.alpha_max), 0.0)
    rot_f = fields.rotate(imp_f, alpha)
    return {'params': params, 'goal': goal, 'centres': centres, 'radii': radii, 'x': gx,
            'y': gy, 'rep_u': rep_u, 'rep_f': rep_f, 'tapf_u': tapf_u, 'tapf_f': tapf_f,
            'imp_u': imp_u, 'imp_f': imp_f, 'rot_f': rot_f, 'alpha': alpha}


def fig3_trajectories() -> Dict[str, Dict[str, Any]]:
    """Point-model runs from (0, 0) to (4, 4) past the obstacle at (2, 2) (Table 3 gains)."""
    params = PlannerParams()
    sim = SimulationParams()
    out = {}
    for method in TABLE2_METHODS:
        planner = dataclasses.replace(params, method=method)
        result = simulate(np.array([[0.0, 0.0, math.pi / 4]]), np.array([[4.0, 4.0]]),
                          np.array([[[2.0, 2.0]]]), np.array([[0.2]]), planner, sim,
                          record=True)
        out[method] = {'outcome': OUTCOME_NAMES[int(result.outcome[0])],
                       'final_position': [round(float(v), 4) for v in result.final_position[0]],
                       'path_length_m': round(float(result.path_length[0]), 4),
                       '_positions': result.trace['position'][:, 0, :]}
    return out


def plot_fig3(path: Path, data: Mapping[str, Any], runs: Mapping[str, Mapping[str, Any]]
              ) -> Path:
    """3 x 3 panels: rows TAPF / improved attraction / rotated improved attraction (RI-APF);
    columns attractive, repulsive, total.  Potentials as filled contours (capped), forces as
    streamlines; the rotated field has no potential (curl != 0), so its colour is |F|."""
    x, y = data['x'], data['y']
    cap_rep = 50.0
    rows = [
        ('TAPF (4)-(7)', data['tapf_u'], data['tapf_f'], 'tapf'),
        ('improved attraction (8)-(9), I-APF', data['imp_u'], data['imp_f'], 'i-apf'),
        ('rotated improved attraction (11)-(16), RI-APF', None, data['rot_f'], 'ri-apf'),
    ]
    fig, axes = plt.subplots(3, 3, figsize=(14, 13.5))
    for r, (title, potential, attraction, method) in enumerate(rows):
        total = attraction + data['rep_f']
        panels = [
            ('attractive', potential, attraction),
            ('repulsive', np.minimum(data['rep_u'], cap_rep), data['rep_f']),
            ('total', None if potential is None else
             potential + np.minimum(data['rep_u'], cap_rep), total),
        ]
        for c, (name, scalar, force) in enumerate(panels):
            ax = axes[r, c]
            if scalar is None:
                magnitude = np.log10(np.linalg.norm(force, axis=-1) + 1e-9)
                low, high = np.percentile(magnitude, [2, 98])
                image = ax.contourf(x, y, np.clip(magnitude, low, high),
                                    np.linspace(low, high, 30), cmap='magma')
                label = 'log10 |F| (2-98 % range)'
            else:
                image = ax.contourf(x, y, scalar, 30, cmap='viridis')
                label = 'U (repulsion capped at 50)'
            fig.colorbar(image, ax=ax, fraction=0.046, pad=0.03, label=label)
            speed = np.linalg.norm(force, axis=-1)
            if np.any(speed > 0):
                ax.streamplot(x, y, force[..., 0], force[..., 1], color='w', density=0.9,
                              linewidth=0.6, arrowsize=0.7)
            ax.add_patch(plt.Circle(data['centres'][0], data['radii'][0], color='0.2'))
            ax.add_patch(plt.Circle(data['centres'][0], data['params'].d_safe, fill=False,
                                    ls='--', color='w', lw=0.8))
            ax.plot(0, 0, 'o', color='lime', ms=7)
            ax.plot(*data['goal'], '*', color='gold', mec='k', ms=13)
            if c == 2 and method in runs:
                run = runs[method]
                trail = run['_positions']
                ax.plot(trail[:, 0], trail[:, 1], color=METHOD_COLOURS[method], lw=2.0)
                ax.set_title(f"{name}: {method.upper()} from (0, 0): {run['outcome']}",
                             fontsize=9)
            else:
                ax.set_title(f'{name}', fontsize=9)
            ax.set_xlim(-0.5, 4.5)
            ax.set_ylim(-0.5, 4.5)
            ax.set_aspect('equal')
        axes[r, 0].set_ylabel(title, fontsize=9)
    fig.suptitle('Fig. 3: start (0, 0), goal (4, 4), obstacle (2, 2), R = 0.2 m; '
                 'Table 3 gains (k_att 3, k_rep 100, d* 1, sigma = 3d + 5/d)', fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    return _save(fig, path)


def plot_fig9(path: Path, fixed: Mapping[str, Any]) -> Path:
    """Fig. 9: trajectories on the fixed local-minima map for each motion model."""
    scenario = fixed['scenario']
    models = list(fixed['runs'])
    fig, axes = plt.subplots(1, len(models), figsize=(6 * len(models), 4.8))
    for ax, model in zip(np.atleast_1d(axes), models):
        params = next(iter(fixed['runs'][model].values()))['_params']
        for i, (centre, radius) in enumerate(zip(fixed['centres'], fixed['radii'])):
            ax.add_patch(plt.Circle(centre, radius, color='0.3', zorder=2))
            ax.add_patch(plt.Circle(centre, params.d_safe, fill=False, ls='--', color='0.6',
                                    lw=0.8, zorder=1))
            ax.annotate(f'O{i + 1}', centre, xytext=(4, 4), textcoords='offset points',
                        fontsize=8)
        for method, run in fixed['runs'][model].items():
            trail = run['_trace']['position'][:, 0, :]
            ax.plot(trail[:, 0], trail[:, 1], color=METHOD_COLOURS[method], lw=1.5,
                    ls='--' if method == 'i-apf' else '-',
                    label=f"{method.upper()}: {run['outcome']} "
                    f"({run['final_position'][0]:.2f}, {run['final_position'][1]:.2f})")
            ax.plot(*trail[-1], 'x', color=METHOD_COLOURS[method])
        ax.plot(*scenario.start[:2], 'o', color='tab:green', ms=8)
        ax.plot(*scenario.goal, '*', color='gold', mec='k', ms=14)
        ax.set_xlim(-0.3, 6.3)
        ax.set_ylim(0.0, 4.0)
        ax.set_aspect('equal')
        ax.grid(alpha=0.3)
        ax.set_title(f'{model} model', fontsize=10)
        ax.legend(fontsize=7, loc='lower left')
    fig.suptitle('Fig. 9: fixed obstacles and local minima (Table 3 parameters)', fontsize=11)
    return _save(fig, path)


def plot_fig10(path: Path, fixed: Mapping[str, Any], model: str = 'point') -> Path:
    """Fig. 10: |F_att| and the repulsion of each obstacle (stacked, blue) along each run."""
    scenario = fixed['scenario']
    runs = fixed['runs'][model]
    methods = list(runs)
    fig, axes = plt.subplots(len(methods), 1, figsize=(10, 2.6 * len(methods)), sharex=False)
    blues = plt.cm.Blues(np.linspace(0.35, 0.95, len(fixed['radii'])))
    for ax, method in zip(np.atleast_1d(axes), methods):
        run = runs[method]
        positions = run['_trace']['position'][:-1, 0, :]  # the position each cycle acted on
        attraction, repulsion = per_obstacle_forces(positions, scenario, fixed['centres'],
                                                    fixed['radii'], run['_params'])
        cycles = np.arange(1, len(positions) + 1)
        ax.stackplot(cycles, repulsion.T, colors=blues,
                     labels=[f'|F_rep| O{i + 1}' for i in range(repulsion.shape[1])])
        ax.plot(cycles, attraction, color=METHOD_COLOURS[method], lw=1.5, label='|F_att|')
        rotating = run['_trace']['alpha'][:, 0] != 0.0
        if rotating.any():
            ax.fill_between(cycles, 0, 1, where=rotating, color='tab:green', alpha=0.12,
                            transform=ax.get_xaxis_transform(), label='rotation active')
        top = max(float(np.percentile(attraction, 99)), 1.0) * 2.5
        ax.set_ylim(0, top)
        ax.set_ylabel('force')
        ax.set_title(f"{method.upper()}: {run['outcome']} after {run['cycles']} cycles",
                     fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc='upper right', ncol=4)
    np.atleast_1d(axes)[-1].set_xlabel(f'control cycle ({model} model)')
    fig.suptitle('Fig. 10: attractive and repulsive forces on the fixed map', fontsize=11)
    fig.tight_layout()
    return _save(fig, path)


def plot_sensitivity(path: Path, tables: Sequence[Mapping[str, Any]], trials: int) -> Path:
    """Successes (mean over seeds, t 95 %) for each value of each sensitivity axis."""
    fig, axes = plt.subplots(2, math.ceil(len(tables) / 2), figsize=(18, 8))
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
                 'intervals (* = SPEC default; dotted: the paper\'s Table 2)', fontsize=11)
    fig.tight_layout()
    return _save(fig, path)


# --------------------------------------------------------------------------- driver


def _strip(value: Any) -> Any:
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
    """Regenerate every simulated table and figure into ``out``; returns the JSON summary."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    command = f'ripf-nav reproduce --out {out} --trials {trials} --seeds {seeds}'
    base = load_scenario('random_dense')
    log(f'Table 2: random_dense, {trials} maps x {seeds} seeds, '
        f'{", ".join(TABLE2_METHODS)}')
    table2_run = seeds_run(base, TABLE2_METHODS, trials, seeds, {}, workers, progress_factory,
                           'table2')
    table2 = _public(table2_run)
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
    figures = {'table2': str(plot_table2(out / 'table2.png', table2))}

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
        'fig3': {k: {kk: vv for kk, vv in v.items()} for k, v in fig3_runs.items()},
        'fig9': {model: runs for model, runs in fixed['runs'].items()},
        'fig12_timeline_s': timeline,
        'sensitivity': tables, 'figures': figures,
    }
    summary = _strip(summary)
    summary['wall_time_s'] = round(time.perf_counter() - started, 1)
    (out / 'reproduction.json').write_text(json.dumps(summary, indent=2) + '\n')
    log(f"wrote {out / 'reproduction.json'} and {len(figures)} figures in "
        f"{summary['wall_time_s']} s")
    return summary

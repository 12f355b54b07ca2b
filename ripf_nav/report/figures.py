"""
Compute and draw the paper's Fig. 3 (fields), Fig. 9 (trajectories) and Fig. 10 (forces).

* Fig. 3: attractive, repulsive and total fields of TAPF, improved attraction and rotated
  improved attraction for start (0, 0), goal (4, 4), obstacle (2, 2) with Table 3's gains;
* Fig. 9: each method on the fixed local-minima map with the point, unicycle and dynamics
  models;
* Fig. 10: attraction and per-obstacle repulsion along each Fig. 9 run, and the first time
  each obstacle group is within d* (Fig. 12's timeline).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple

import matplotlib
from matplotlib.figure import Figure
from matplotlib.patches import Circle
import numpy as np
from ripf_nav.core.params import PlannerParams, SimulationParams
from ripf_nav.core.planning import fields
from ripf_nav.core.simulation.bench_runs import dynamics_motion_factory
from ripf_nav.core.simulation.offline_loop import OUTCOME_NAMES, simulate
from ripf_nav.core.simulation.scenarios import Scenario
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario
from ripf_nav.report.plotting import METHOD_COLOURS, save_figure
from ripf_nav.report.table2 import TABLE2_METHODS


def fixed_map_runs(scenario_name: str = 'fixed_local_minima',
                   methods: Sequence[str] = TABLE2_METHODS) -> Dict[str, Any]:
    """
    Run each method on the fixed map with the point, unicycle and dynamics models.

    The runs behind Fig. 9 and Fig. 10; ``runs[model][method]`` holds the outcome, path
    length, cycles, final position and clearance, and (``_``-prefixed) the recorded trace and
    the parameters used.
    """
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
    """
    Return the force magnitudes along a trajectory ``positions`` ``(K, 2)`` [m].

    Returns
    -------
    tuple of numpy.ndarray
        |F_att| ``(K,)`` before rotation and |F_rep,j| ``(K, N)``, one column per obstacle.

    """
    from ripf_nav.core.planning.batched_kernel import attractive_force
    goal = np.asarray(scenario.goal, float)
    attraction = np.linalg.norm(attractive_force(positions, goal, params), axis=-1)
    rho, gradient = fields.obstacle_distances(positions, centres, radii, params.distance_mode)
    repulsion = np.linalg.norm(fields.repulsive_forces(rho, gradient, params.k_rep,
                                                       params.d_safe), axis=-1)
    return attraction, repulsion


def encounter_times(entry: Dict[str, Any], scenario: Scenario, centres: np.ndarray,
                    radii: np.ndarray) -> Dict[str, Optional[float]]:
    """
    Return the first time [s] each obstacle group is within d* of the robot.

    Fig. 12's timeline: the paper's robot meets the groups at t = 2 s, 8 s and 18 s.
    """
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


def fig3_fields(resolution: int = 161) -> Dict[str, Any]:
    """
    Evaluate Fig. 3's fields on a ``resolution`` x ``resolution`` grid.

    Start (0, 0), goal (4, 4), obstacle (2, 2) of radius 0.2 m, Table 3 gains: potentials and
    forces of TAPF (4)-(7), improved attraction (8)-(9), repulsion, and the rotated improved
    attraction (11)-(16).
    """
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
    """Run the point model from (0, 0) to (4, 4) past the obstacle at (2, 2) (Table 3 gains)."""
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
    """
    Plot Fig. 3 as 3 x 3 panels.

    Rows TAPF / improved attraction / rotated improved attraction (RI-APF); columns
    attractive, repulsive, total.  Potentials as filled contours (capped), forces as
    streamlines; the rotated field has no potential (curl != 0), so its colour is |F|.
    """
    x, y = data['x'], data['y']
    cap_rep = 50.0
    rows = [
        ('TAPF (4)-(7)', data['tapf_u'], data['tapf_f'], 'tapf'),
        ('improved attraction (8)-(9), I-APF', data['imp_u'], data['imp_f'], 'i-apf'),
        ('rotated improved attraction (11)-(16), RI-APF', None, data['rot_f'], 'ri-apf'),
    ]
    fig = Figure(figsize=(14, 13.5))
    axes = fig.subplots(3, 3)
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
            ax.add_patch(Circle(data['centres'][0], data['radii'][0], color='0.2'))
            ax.add_patch(Circle(data['centres'][0], data['params'].d_safe, fill=False,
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
    return save_figure(fig, path)


def plot_fig9(path: Path, fixed: Mapping[str, Any]) -> Path:
    """Plot Fig. 9: trajectories on the fixed local-minima map for each motion model."""
    scenario = fixed['scenario']
    models = list(fixed['runs'])
    fig = Figure(figsize=(6 * len(models), 4.8))
    axes = fig.subplots(1, len(models))
    for ax, model in zip(np.atleast_1d(axes), models):
        params = next(iter(fixed['runs'][model].values()))['_params']
        for i, (centre, radius) in enumerate(zip(fixed['centres'], fixed['radii'])):
            ax.add_patch(Circle(centre, radius, color='0.3', zorder=2))
            ax.add_patch(Circle(centre, params.d_safe, fill=False, ls='--', color='0.6',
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
    return save_figure(fig, path)


def plot_fig10(path: Path, fixed: Mapping[str, Any], model: str = 'point') -> Path:
    """Plot Fig. 10: |F_att| and the repulsion of each obstacle (stacked, blue) along each run."""
    scenario = fixed['scenario']
    runs = fixed['runs'][model]
    methods = list(runs)
    fig = Figure(figsize=(10, 2.6 * len(methods)))
    axes = fig.subplots(len(methods), 1, sharex=False)
    blues = matplotlib.colormaps['Blues'](np.linspace(0.35, 0.95, len(fixed['radii'])))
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
    return save_figure(fig, path)

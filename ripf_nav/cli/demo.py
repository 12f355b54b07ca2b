"""``ripf-nav demo``: the ROS loop (sim, planner, recorder processes), recorded and plotted."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
import sys

import numpy as np
from ripf_nav.cli.common import human_stream, parse_methods, UsageError
from ripf_nav.core.params import PlannerParams
from ripf_nav.core.schema import field_map
from ripf_nav.core.simulation.sim_robot_params import SimParams
from ripf_nav.io.config import effective_params, parse_set_options
from ripf_nav.io.scenarios import load_scenario


def command_demo(args: argparse.Namespace) -> int:
    """Run the ROS loop (sim, planner, recorder processes) and plot the recorded path."""
    from ripf_nav.tools.demo import DemoError, DemoRunner
    scenario = load_scenario(args.scenario)
    methods = parse_methods(args.method)
    if not 0.01 <= args.speed <= 100.0:
        raise UsageError(f'--speed {args.speed}: must be within [0.01, 100]')
    out = human_stream(args)
    results = []
    for method in methods:
        folder = Path(args.out) / method if len(methods) > 1 else Path(args.out)
        sim_parameters = [(name, value if isinstance(value, str) else json.dumps(value))
                          for name, value in sim_settings(args.sim_set).items()]
        topics = [t.strip() for t in args.topics.split(',') if t.strip()] if args.topics else None
        overrides = dict(parse_set_options(args.set))
        unknown = sorted(set(overrides) - set(field_map(PlannerParams)))
        if unknown:
            raise UsageError(f'--set {unknown[0]}: not a planner parameter')
        if args.use_scan:
            overrides['use_scan'] = True
        try:
            runner = DemoRunner(scenario, args.scenario, method, folder, args.speed,
                                args.timeout,
                                log=lambda text: print(f'demo: {text}', file=sys.stderr),
                                sim_parameters=sim_parameters, topics=topics,
                                planner_overrides=overrides, obstacles=args.obstacles)
        except DemoError as error:
            raise UsageError(str(error)) from None
        try:
            result = runner.run()
        except DemoError as error:
            print(f'ripf-nav demo: error: {error}', file=sys.stderr)
            return 1
        png, gif = plot_run(scenario, method, folder, Path(result.bag), args.gif,
                            contact=result.contact,
                            obstacles_in_odom=runner.scenario_frame == 'odom')
        row = {'outcome': result.outcome, 'sim_time_s': result.sim_time_s,
               'wall_time_s': result.wall_time_s, 'path_length_m': result.path_length_m,
               'bag': result.bag, 'method': method, 'scenario': scenario.name,
               'plot': str(png), 'animation': gif, 'exit_codes': result.exit_codes,
               'states': result.states, 'min_clearance_m': result.min_clearance_m,
               'collision_moving': result.collision_moving,
               'collision_stationary': result.collision_stationary,
               'pose_source': result.pose_source, 'frame_id': result.frame_id,
               'final_position': result.final_position, 'goal_error_m': result.goal_error_m}
        results.append(row)
        clearance = ('' if result.min_clearance_m is None
                     else f'  clearance {result.min_clearance_m:.3f} m')
        if result.goal_error_m is not None:
            clearance += f'  goal error {result.goal_error_m:.3f} m'
        source = '' if result.pose_source == 'pose' else f' ({result.pose_source})'
        print(f"{scenario.name} {method}{source}: {row['outcome']}"
              f"  simulated {row['sim_time_s']:.1f} s"
              f"  wall {row['wall_time_s']:.1f} s  path {row['path_length_m']:.3f} m{clearance}\n"
              f"  bag  {row['bag']}\n  plot {row['plot']}"
              + (f'\n  gif  {gif}' if gif else ''), file=out)
    if args.json:
        json.dump(results[0] if len(results) == 1 else results, sys.stdout, indent=2)
        sys.stdout.write('\n')
    ok = all(r['outcome'] == 'success' and not any(r['exit_codes'].values()) for r in results)
    return 0 if ok else 1


def sim_settings(assignments) -> dict:
    """
    Return ``--sim-set NAME=VALUE`` as values, a whole number given to a float parameter a float.

    ROS refuses ``odom_drift:=0`` for a double parameter (an INTEGER), so ``odom_drift=0`` is
    sent as ``0.0``; the sim checks names and ranges itself.
    """
    floats = {f.name for f in dataclasses.fields(SimParams)
              if isinstance(f.default, float) or (isinstance(f.default, tuple) and f.default
                                                  and isinstance(f.default[0], float))}
    values = {}
    for name, value in parse_set_options(assignments).items():
        if name in floats and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        elif name in floats and isinstance(value, list):
            value = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                     for v in value]
        values[name] = value
    return values


def plot_run(scenario, method: str, folder: Path, bag: Path, gif: bool, contact=None,
             obstacles_in_odom: bool = False):
    """
    Draw the recorded run: ``trajectory.png`` and, with ``gif``, ``trajectory.gif``.

    Parameters
    ----------
    scenario : ripf_nav.core.simulation.scenarios.Scenario
        The scenario run (its walls, static obstacles, start and goal).
    method : str
        The planner's method.
    folder : pathlib.Path
        Output folder.
    bag : pathlib.Path
        The run's bag (``/pose`` and ``/obstacles`` are read back).
    gif : bool
        Also write the animation (skipped with a note when Pillow is missing).
    contact : tuple of float, optional
        ``(x, y)`` of the first contact the sim reported, marked with a red x.
    obstacles_in_odom : bool
        The bag's ``/obstacles`` are in the odometry's frame (pose_source odometry): drawn
        back in the scenario's frame by the start pose (:func:`from_start_frame`), with the
        true ``/pose``.

    Returns
    -------
    tuple
        The PNG's path and the GIF's path as str, or None.

    """
    from ripf_nav.io.bag.trajectory import recorded_obstacles, recorded_poses
    from ripf_nav.report.run_animation import animate_recorded_run, gif_available
    from ripf_nav.report.run_plot import plot_recorded_run
    centres, radii = scenario.obstacles(1)
    moves = [m is not None for m in scenario.motions]
    still = ~np.array(moves + [False] * (radii.shape[1] - len(moves)), bool)
    planner, _ = effective_params(scenario, overrides={'method': method})
    times, positions = recorded_poses(bag)
    obstacles = recorded_obstacles(bag)
    if obstacles_in_odom:
        obstacles = from_start_frame(obstacles, scenario.start)
    title = f'{scenario.name}: recorded /pose ({method}, ROS loop)'
    drawing = {'centres': centres[0][still], 'radii': radii[0][still], 'walls': scenario.walls,
               'method': method}
    png = plot_recorded_run(folder / 'trajectory.png', title, scenario.start, scenario.goal,
                            times, positions, obstacles, influence=planner.d_safe,
                            goal_tolerance=planner.goal_tolerance, contact=contact,
                            **drawing).path
    if not gif:
        return png, None
    if not gif_available():
        print('demo: --gif: Pillow is not importable; no animation written', file=sys.stderr)
        return png, None
    if len(times) == 0:
        print('demo: --gif: the bag has no /pose; no animation written', file=sys.stderr)
        return png, None
    animation = animate_recorded_run(folder / 'trajectory.gif', scenario.name, scenario.start,
                                     scenario.goal, times, positions, obstacles, **drawing)
    return png, str(animation.path)


def from_start_frame(obstacles, start):
    """
    Return recorded obstacles placed in the start pose's frame back in the scenario's frame.

    Parameters
    ----------
    obstacles : ripf_nav.io.bag.trajectory.RecordedObstacles
        Tracks and chains in the odometry's frame (origin: the start pose).
    start : (float, float, float)
        The scenario's start ``(x [m], y [m], yaw [rad])``.

    Returns
    -------
    ripf_nav.io.bag.trajectory.RecordedObstacles
        The same, every centre ``p`` moved to ``s0 + R(yaw0) p``.

    """
    from dataclasses import replace
    c, s = np.cos(start[2]), np.sin(start[2])
    rotation = np.array([[c, -s], [s, c]])

    def placed(centres):
        return np.asarray(centres, float).reshape(-1, 2) @ rotation.T + np.array(start[:2])

    tracks = {key: replace(track, centres=placed(track.centres))
              for key, track in obstacles.tracks.items()}
    chains = {key: (placed(centres), radii) for key, (centres, radii) in obstacles.chains.items()}
    return replace(obstacles, tracks=tracks, chains=chains)


def add_parser(sub) -> argparse.ArgumentParser:
    """Add ``demo`` to the ``ripf-nav`` subparsers."""
    demo = sub.add_parser('demo', help='run the ROS loop (sim robot, planner, recorder) and '
                          'record it to a bag')
    demo.add_argument('--scenario', default='fixed_local_minima',
                      help='shipped scenario name or path (default: fixed_local_minima)')
    demo.add_argument('--method', default='ri-apf', help='method, list or all (default: ri-apf)')
    demo.add_argument('--out', default='out/demo', help='output folder: bag/, trajectory.png '
                      '(and .gif), node logs (default: out/demo; an existing bag is never '
                      'overwritten)')
    demo.add_argument('--speed', type=float, default=2.0,
                      help='simulated seconds per wall second (default: 2)')
    demo.add_argument('--timeout', type=float, default=120.0,
                      help='simulated seconds before the run counts as failed (default: 120)')
    demo.add_argument('--sim-set', action='append', default=[], metavar='NAME=VALUE',
                      help='a sim_robot_node parameter, e.g. dropout_start=12.0; repeatable')
    demo.add_argument('--topics', help='comma-separated topics to record (default: every '
                      'topic of the loop)')
    demo.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                      help='planner parameter override (YAML value; repeatable); '
                      'pose_source=odometry runs the loop in frame odom (the goal and the '
                      'known obstacles placed by the start pose), pose_source=amcl in map '
                      '(the sim publishes amcl_pose)')
    demo.add_argument('--use-scan', action='store_true',
                      help='the planner also takes obstacles from the simulated LiDAR (scan)')
    demo.add_argument('--obstacles', choices=('markers', 'scan'), default='markers',
                      help='scan: the planner sees only the LiDAR (use_scan, its obstacles '
                      'topic unconnected); default markers')
    demo.add_argument('--gif', action='store_true',
                      help='also write trajectory.gif, the run animated (matplotlib + Pillow; '
                      'about 10-25 s more)')
    demo.add_argument('--json', action='store_true', help='print one JSON document')
    demo.set_defaults(handler=command_demo)
    return demo

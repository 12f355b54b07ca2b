"""``ripf-nav plan``: the planner offline on one scenario, each method, optionally plotted."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from ripf_nav.cli.common import add_common_options, human_stream, parse_methods, UsageError
from ripf_nav.core.control.closed_loop import DynamicsMotion
from ripf_nav.core.control.controller import CONTROLLER_MODES, ControllerParams
from ripf_nav.core.control.velocity_tracking import make_tracking_setup
from ripf_nav.core.simulation.offline_loop import OUTCOME_NAMES, simulate
from ripf_nav.core.simulation.scan_sensor import ScanSensor
from ripf_nav.core.simulation.world import WorldBatch
from ripf_nav.io.config import effective_params, parse_set_options
from ripf_nav.io.scenarios import load_scenario


def command_plan(args: argparse.Namespace) -> int:
    """Run the offline planner on one scenario for each method; report and optionally plot."""
    scenario = load_scenario(args.scenario)
    overrides = parse_set_options(args.set)
    if args.model:
        overrides['model'] = args.model
    centres, radii = scenario.obstacles(1)
    start = np.array([scenario.start])
    goal = np.array([scenario.goal])
    world = None
    if scenario.dynamic or args.obstacles == 'scan':
        world = WorldBatch([scenario.world])
    report, trajectories, signals = [], {}, {}
    planner = None
    for method in parse_methods(args.method):
        planner, sim = effective_params(scenario, args.params, {**overrides, 'method': method})
        motion = None
        if sim.model == 'dynamics':
            motion = dynamics_motion(scenario.start, planner, args.controller, sim)
        sensor = None
        if args.obstacles == 'scan':
            if sim.model == 'point':
                raise UsageError('--obstacles scan: needs --model unicycle or dynamics')
            sensor = ScanSensor(scenario.world, seed=0)
        result = simulate(start, goal, centres, radii, planner, sim, record=bool(args.plot),
                          motion=motion, world=world, sensor=sensor)
        row = {
            'method': method, 'model': sim.model,
            'outcome': OUTCOME_NAMES[int(result.outcome[0])],
            'path_length_m': round(float(result.path_length[0]), 6),
            'cycles': int(result.cycles[0]),
            'final_position': [round(float(v), 6) for v in result.final_position[0]],
            'min_clearance_m': (round(float(result.min_clearance[0]), 6)
                                if np.isfinite(result.min_clearance[0]) else None),
        }
        if world is not None:
            row['time_s'] = round(int(result.cycles[0]) * sim.dt, 6)
            row['obstacles'] = args.obstacles
        if sensor is not None:
            row.update(scans=sensor.scans, scans_rejected=sensor.rejected)
        if motion is not None:
            row.update(controller=args.controller, **motion.summary())
            signals[method] = (motion.arrays(), result.trace)
        report.append(row)
        if args.plot:
            trajectories[method] = result.trace['position'][:, 0, :]
    out = human_stream(args)
    for row in report:
        print(f"{scenario.name}: {row['method']:<7} {row['model']:<8} {row['outcome']:<9} "
              f"path {row['path_length_m']:8.3f} m  cycles {row['cycles']:5d}  final "
              f"({row['final_position'][0]:.3f}, {row['final_position'][1]:.3f})  "
              f"min clearance {row['min_clearance_m']} m", file=out)
    if args.plot:
        from ripf_nav.report.run_plot import plot_planned_runs
        labels = {row['method']: f"{row['method'].upper()}: {row['outcome']}" for row in report}
        path = plot_planned_runs(args.plot, f'{scenario.name} ({sim.model} model)', scenario,
                                 trajectories, sim.dt, centres=centres[0], radii=radii[0],
                                 labels=labels, influence=planner.d_safe,
                                 distance_mode=planner.distance_mode,
                                 goal_tolerance=planner.goal_tolerance).path
        print(f'plot written to {path}', file=out)
        if signals:
            from ripf_nav.report.plotting import plot_tracking_signals
            extra = plot_tracking_signals(path.with_name(path.stem + '-signals.png'), signals,
                                          sim.dt)
            print(f'tracking signals written to {extra}', file=out)
    if args.json:
        json.dump(report, sys.stdout, indent=2)
        sys.stdout.write('\n')
    return 0


def dynamics_motion(start, planner, controller_mode: str, sim) -> DynamicsMotion:
    """Build the dynamics motion model with the planner's speed limits and the controller."""
    controller = ControllerParams(mode=controller_mode, v_max=planner.v_max,
                                  omega_max=planner.omega_max)
    duration = sim.max_cycles * sim.dt
    return DynamicsMotion(np.asarray(start), make_tracking_setup(
        controller_params=controller, duration=duration))


def add_parser(sub) -> argparse.ArgumentParser:
    """Add ``plan`` to the ``ripf-nav`` subparsers."""
    plan = sub.add_parser('plan', help='run the planner offline on a scenario')
    add_common_options(plan, 'fixed_local_minima')
    plan.add_argument('--model', choices=('point', 'unicycle', 'dynamics'),
                      help="offline motion model (default: the scenario's, else point)")
    plan.add_argument('--controller', choices=CONTROLLER_MODES, default='adaptive',
                      help='--model dynamics: adaptive (the paper), fixed (adaptation off) or '
                      'oracle (computed torque with the true parameters)')
    plan.add_argument('--obstacles', choices=('markers', 'scan'), default='markers',
                      help="markers (default): the planner knows the scenario's obstacles; "
                      'scan: it sees only a simulated LDS-01 (5 Hz, 360 beams) turned into '
                      'circles (unicycle and dynamics models)')
    plan.add_argument('--plot', metavar='FILE.png', help='write the run in its world as the '
                      "demo's figure draws it: walls, obstacles, each moving one's track and "
                      'each path with time marks (with --model dynamics also '
                      'FILE-signals.png: e, estimates, torques, V, forces)')
    plan.set_defaults(handler=command_plan)
    return plan

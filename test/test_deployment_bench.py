"""
The deployment configuration as one bench: scan + dynamics over every trial in one batch.

Oracles: the scalar closed loop (``DynamicsMotion``, ``tracking_step`` in float math) for the
batched dynamics, and today's per-trial loop (one ``ScanSensor`` and one ``DynamicsMotion``
per trial) for the bench's rows.  A trial's result must not depend on the batch, nor on how
the trials are split over workers.
"""

import dataclasses
import json
import math

from helpers import run_cli
import numpy as np
import pytest
from ripf_nav.core.control.batched_tracking import BatchedDynamicsMotion
from ripf_nav.core.control.closed_loop import DynamicsMotion
from ripf_nav.core.control.controller import ControllerParams
from ripf_nav.core.control.dynamics import RobotParams
from ripf_nav.core.control.velocity_tracking import make_tracking_setup, UncertaintyParams
from ripf_nav.core.params import SimulationParams
from ripf_nav.core.planning.batched_kernel import CycleResult
from ripf_nav.core.simulation.bench_runs import (BenchSetup, concatenate_runs,
                                                 dynamics_motion_factory, lidar_seed,
                                                 run_world_chunk, run_world_methods,
                                                 world_bench_report, world_variations)
from ripf_nav.core.simulation.offline_loop import simulate
from ripf_nav.core.simulation.scan_sensor import ScanSensor
from ripf_nav.core.simulation.world import WorldBatch
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario


def commanded(commands):
    """Return a CycleResult carrying only commands (the motion models read nothing else)."""
    return CycleResult(*([np.asarray(commands, float)] + [None] * (len(CycleResult._fields) - 1)))


def same_math():
    """Whether numpy's sin and cos equal math's here (then the twins agree to the bit)."""
    x = np.random.default_rng(0).uniform(-10.0, 10.0, 2000)
    return (np.array_equal(np.cos(x), [math.cos(v) for v in x])
            and np.array_equal(np.sin(x), [math.sin(v) for v in x]))


SAME_MATH = same_math()


@pytest.mark.parametrize('mode, kind', [('adaptive', 'sinusoid'), ('adaptive', 'random'),
                                        ('fixed', 'step'), ('oracle', 'none')])
def test_batched_dynamics_equal_the_scalar_closed_loop(mode, kind):
    """Five robots, commands beyond the limits (saturation, wheel governor), 2 s."""
    setup = make_tracking_setup(
        RobotParams(command_quantisation=kind == 'random', linear_friction=0.02),
        UncertaintyParams(disturbance=kind, viscous_friction=True, disturbance_step_time=1.0),
        ControllerParams(mode=mode, bound_estimate_limit=(0.04, 0.0),
                         limit_to_wheel_speed=False), duration=10.0)
    sim = SimulationParams(model='dynamics', dt=0.05)
    rng = np.random.default_rng(2)
    starts = rng.uniform(-2.0, 2.0, (5, 3))
    scalar = [DynamicsMotion(start, setup) for start in starts]
    batch = BatchedDynamicsMotion(starts, setup)
    alone = BatchedDynamicsMotion(starts[3:4], setup)
    worst = wheel = 0.0
    for cycle in range(40):
        if cycle % 10 == 0:          # held long enough for the wheels to reach their limits
            commands = np.column_stack([rng.uniform(-0.3, 0.3, 5), rng.uniform(-4.0, 4.0, 5)])
        poses = batch(None, commanded(commands), sim)
        v, w = batch.state.robot[3:5]
        wheel = max(wheel, float(np.max(np.abs(v) + setup.true_robot.half_axle * np.abs(w))))
        np.testing.assert_array_equal(alone(None, commanded(commands[3:4]), sim)[0], poses[3])
        for i, robot in enumerate(scalar):
            robot(None, commanded(commands[i:i + 1]), sim)
            state = robot.state
            got = np.concatenate([batch.state.robot[:, i], batch.state.u_d[:, i],
                                  batch.state.g_hat[:, i], batch.state.b_hat[:, i]])
            want = np.concatenate([state.robot, state.controller.u_d, state.controller.g_hat,
                                   state.controller.b_hat])
            worst = max(worst, float(np.max(np.abs(got - want))))
            if SAME_MATH:
                np.testing.assert_array_equal(got, want)
        assert batch.state.time == scalar[0].state.time
        assert batch.state.rho_integral == scalar[0].state.controller.rho_integral
    assert worst <= 1e-12
    # the commands drove a wheel to its speed limit: the governor acted
    limit = setup.true_robot.max_wheel_speed * setup.true_robot.wheel_radius
    assert wheel == pytest.approx(limit, rel=1e-9)


def per_trial_loop(worlds, params, sim, seed, obstacles):
    """Today's loop: each trial alone, its own ScanSensor and DynamicsMotion."""
    start = np.asarray(load_scenario('ward').start, float)
    goal = np.asarray(load_scenario('ward').goal, float)
    parts = []
    for i, world in enumerate(worlds):
        sensor = ScanSensor(world, seed=lidar_seed(seed, i)) if obstacles == 'scan' else None
        parts.append(simulate(start[None], goal[None], None, None, params, sim,
                              motion=dynamics_motion_factory(start, params, sim),
                              world=WorldBatch([world]), sensor=sensor))
    return concatenate_runs(parts)


@pytest.fixture(scope='module')
def ward():
    scenario = load_scenario('ward')
    params, sim = effective_params(scenario, None, {'model': 'dynamics', 'method': 'ri-apf'})
    return scenario, params, dataclasses.replace(sim, max_cycles=140)


@pytest.mark.parametrize('obstacles, cycles', [('scan', 140), ('markers', 80)])
def test_one_batch_equals_todays_per_trial_loop(ward, obstacles, cycles):
    """Ward, dynamics, 7 s / 4 s: every field of every trial, batched as a bench runs it."""
    scenario, params, sim = ward
    sim = dataclasses.replace(sim, max_cycles=cycles)
    worlds = world_variations(scenario, 3, 1)
    start = np.tile(np.asarray(scenario.start, float), (3, 1))
    goal = np.tile(np.asarray(scenario.goal, float), (3, 1))
    batch = run_world_chunk(worlds, np.arange(3), start, goal, params, sim, obstacles, 1)
    want = per_trial_loop(worlds, params, sim, 1, obstacles)
    for name in ('outcome', 'path_length', 'cycles', 'final_position', 'min_clearance',
                 'stationary', 'person_clearance', 'discomfort_time', 'safety_states'):
        np.testing.assert_array_equal(getattr(batch, name), getattr(want, name), err_msg=name)
    assert np.all(batch.path_length > 0.3)           # the robots drove into the ward
    if obstacles == 'scan':
        assert batch.safety_states[:, 1:].sum() > 0  # and the safety filter acted


def test_rows_equal_whatever_the_worker_split(ward):
    """Three trials in one process and split over two: the same rows, the row says scan."""
    scenario, params, sim = ward
    setup = BenchSetup(scenario, ('ri-apf',), (params,), dataclasses.replace(sim, max_cycles=60),
                       trials=3, seed=2)
    reports = []
    for workers in (1, 2):
        results, digest = run_world_methods(setup, obstacles='scan', workers=workers)
        reports.append(world_bench_report(setup, results, digest, per_trial=True,
                                          obstacles='scan'))
    assert reports[0] == reports[1]
    (row,) = reports[0]['results']
    assert row['obstacles'] == 'scan' and reports[0]['obstacles'] == 'scan'
    assert len(row['per_trial']) == 3


def test_bench_cli_runs_the_deployment_configuration():
    result = run_cli('bench', '--scenario', 'crossing', '--model', 'dynamics', '--obstacles',
                     'scan', '--trials', '2', '--method', 'ri-apf', '--workers', '2',
                     '--set', 'max_cycles=40', '--json')
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report['obstacles'] == 'scan' and report['workers'] == 2
    assert report['model'] == 'dynamics' and report['trials'] == 2
    (row,) = report['results']
    assert row['obstacles'] == 'scan' and row['timeout'] == 2      # 2 s is too short to arrive


@pytest.mark.parametrize('flags', [('--loop-trials', '0'), ('--trials', '2', '--loop-trials', '3'),
                                   ('--workers', '0')])
def test_deployment_bench_refuses_a_loop_it_cannot_compare(flags, capsys):
    # the loop's trials are checked against the batched run's first ones: none, or more than
    # the batched run has, is refused before anything runs (it once crashed after the batch)
    from benchmarks.deployment_bench import main
    with pytest.raises(SystemExit) as refused:
        main(list(flags))
    assert refused.value.code == 2
    assert '--' + flags[-2].lstrip('-') in capsys.readouterr().err

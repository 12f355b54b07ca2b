"""``ripf-nav bench`` on moving scenarios: seeded jittered variations, the moving fields."""

import json

from helpers import run_cli
import numpy as np
import pytest
from ripf_nav.core.simulation.bench_runs import (BenchSetup, person_statistics,
                                                 world_bench_report, world_variations)
from ripf_nav.core.simulation.offline_loop import (COLLISION, OUTCOME_NAMES, RunResult,
                                                   simulate, SUCCESS, TIMEOUT)
from ripf_nav.core.simulation.world import WorldBatch
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario


def bench(*extra):
    result = run_cli('bench', '--scenario', 'crossing', '--model', 'unicycle', '--trials', '6',
                     '--method', 'ri-apf,tapf', '--set', 'max_cycles=500', '--json',
                     '--per-trial', *extra)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def test_bench_on_a_moving_scenario_runs_seeded_variations():
    first, again, other = bench('--seed', '4'), bench('--seed', '4'), bench('--seed', '5')
    assert first['trials'] == 6 and first['variations'] == 'jitter'
    assert first['results'] == again['results']
    assert first['results'][0]['variations_sha256'] != other['results'][0]['variations_sha256']
    for row in first['results']:
        assert row['success'] + row['collision'] + row['timeout'] == 6
        assert row['collision'] == row['collision_moving'] + row['collision_stationary']
        for key in ('min_clearance_median_m', 'min_clearance_p5_m'):
            assert row[key] is None or np.isfinite(row[key])
    # trial i is the i-th jittered variation run on its own (independent of the batch)
    scenario = load_scenario('crossing')
    planner, sim = effective_params(scenario, overrides={'model': 'unicycle',
                                                         'method': 'ri-apf',
                                                         'max_cycles': 500})
    worlds = world_variations(scenario, 6, 4)
    assert len({float(w.start_time[0]) for w in worlds}) == 6
    for i in (0, 5):
        alone = simulate(np.array([scenario.start]), np.array([scenario.goal]), None, None,
                         planner, sim, world=WorldBatch([worlds[i]]))
        record = first['results'][0]['per_trial'][i]
        assert record['outcome'] == OUTCOME_NAMES[int(alone.outcome[0])]
        assert record['cycles'] == int(alone.cycles[0])
        assert record['min_clearance_m'] == pytest.approx(float(alone.min_clearance[0]),
                                                          abs=1e-12)


def test_time_to_goal_statistics_are_over_the_successes():
    """Median, mean and 90th percentile (linear between ranks) of cycles x dt, successes only."""
    scenario = load_scenario('crossing')
    planner, sim = effective_params(scenario, overrides={'model': 'unicycle'})
    setup = BenchSetup(scenario, ('ri-apf',), (planner,), sim, trials=7, seed=0)
    # successes after 100, 200, ..., 500 cycles; a collision and a timeout that must not count
    outcome = np.array([SUCCESS] * 5 + [COLLISION, TIMEOUT])
    cycles = np.array([300, 100, 500, 200, 400, 50, 9000])
    run = RunResult(outcome, np.ones(7), cycles, np.tile(scenario.goal, (7, 1)), np.full(7, 0.3),
                    None, np.zeros(7, bool))
    (row,) = world_bench_report(setup, {'ri-apf': run}, 'digest')['results']
    dt = sim.dt
    assert row['time_to_goal_median_s'] == pytest.approx(300 * dt)
    assert row['time_to_goal_mean_s'] == pytest.approx(300 * dt)
    # rank 0.9 x 4 = 3.6: 400 + 0.6 x (500 - 400) cycles
    assert row['time_to_goal_p90_s'] == pytest.approx(460 * dt)
    none = RunResult(np.array([COLLISION, TIMEOUT]), np.ones(2), np.array([50, 9000]),
                     np.zeros((2, 2)), np.full(2, 0.3), None, np.zeros(2, bool))
    setup = BenchSetup(scenario, ('ri-apf',), (planner,), sim, trials=2, seed=0)
    (row,) = world_bench_report(setup, {'ri-apf': none}, 'digest')['results']
    assert row['time_to_goal_p90_s'] is None and row['time_to_goal_median_s'] is None


def test_bench_moving_refuses_zero_workers():
    # --workers N splits a moving scenario's trials (test_deployment_bench: rows equal)
    result = run_cli('bench', '--scenario', 'crossing', '--trials', '2', '--workers', '0')
    assert result.returncode == 2 and '--workers' in result.stderr


def test_plan_from_the_simulated_scan_only():
    """fixed_local_minima seen only through the LDS-01: reached, no collision, scans used."""
    result = run_cli('plan', '--scenario', 'fixed_local_minima', '--model', 'unicycle',
                     '--method', 'ri-apf', '--obstacles', 'scan', '--json')
    assert result.returncode == 0, result.stderr
    (row,) = json.loads(result.stdout)
    assert row['outcome'] == 'success' and row['obstacles'] == 'scan'
    assert row['min_clearance_m'] > 0.0
    # a 5 Hz turn ends every 4 cycles of 0.05 s: at cycles 4, 8, ... before the last one
    assert row['scans'] == (row['cycles'] - 1) // 4 and row['scans_rejected'] == 0
    point = run_cli('plan', '--scenario', 'crossing', '--model', 'point', '--obstacles', 'scan')
    assert point.returncode == 2 and '--obstacles scan' in point.stderr


def test_person_statistics_against_the_recorded_trace():
    """
    Person clearance and discomfort time equal what simulate's own trace shows.

    pacing, 800 cycles: every trial times out (each cycle ends at its full step, as the trace
    records it) after passing within 0.2 m of the pacing person.
    """
    scenario = load_scenario('pacing')
    planner, sim = effective_params(scenario, overrides={'model': 'unicycle',
                                                         'max_cycles': 800,
                                                         'safety_filter': False})
    batch = WorldBatch(world_variations(scenario, 4, 0))
    start = np.tile(scenario.start, (4, 1))
    goal = np.tile(scenario.goal, (4, 1))
    run = simulate(start, goal, None, None, planner, sim, world=batch, record=True)
    assert (run.outcome == TIMEOUT).all()
    positions, obstacles = run.trace['position'], run.trace['obstacles']   # (K + 1, T, ...)
    people = batch.moving
    for i in range(4):
        gap = (np.linalg.norm(positions[:, i, None, :] - obstacles[:, i][:, people[i]], axis=-1)
               - batch.radii[i][people[i]]).min(axis=1) - planner.robot_radius
        assert run.person_clearance[i] == pytest.approx(gap.min(), abs=1e-9)
        # the time counted is the cycles that end within 0.2 m (not the start)
        assert run.discomfort_time[i] == pytest.approx((gap[1:] < 0.2).sum() * sim.dt,
                                                       abs=1e-9)
    assert (run.discomfort_time > 0.0).all()
    stats = person_statistics(run, sim.dt)
    assert stats['person_clearance_median_m'] == pytest.approx(
        float(np.median(run.person_clearance)), abs=1e-6)
    assert stats['discomfort_fraction'] == pytest.approx(
        run.discomfort_time.sum() / (4 * 800 * sim.dt), abs=1e-6)


def test_pacing_admits_a_speed_in_her_lane_only_in_short_windows():
    # BENCHMARKS.md "Walls that walk": why no yielding rule crosses pacing's lane. The robot
    # stands on the route in her lane; over 30 s of her shipped motion the scalar filter admits
    # a speed only in windows far shorter than a crossing (0.71 m of body in her lane: 3.2 s at
    # 0.22 m/s): leaving her lane while she is still far (rule (b), her nominal motion), near
    # her far end while she walks away, the instant she turns. Away from her lane every speed
    # passes.
    from ripf_nav.core.safety.filter_scalar_kernel import safety_filter
    from ripf_nav.core.safety.passive_filter import SafetyFilterParams, tracked_obstacles
    from ripf_nav.core.safety.stopping import StoppingParams
    world = load_scenario('pacing').world
    params, stopping, dt = SafetyFilterParams(), StoppingParams(), 0.05
    times = np.arange(0.0, 30.0, dt)
    centres, velocities = world.centres_at(times)[:, 0], world.velocities_at(times)[:, 0]

    def admitted(x):
        return np.array([safety_filter(
            (0.22, 0.0), (x, 2.0, 0.0), 0.04, 0.2, dt,
            tracked_obstacles(c[None], [0.25], u[None], 0.0, params), 0.105, (0.22, 2.84),
            stopping, params).v > 0.0 for c, u in zip(centres, velocities)])

    lane = admitted(2.5)
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, lane, 0])))[::2] * dt
    assert 0.05 < lane.mean() < 0.3 and runs.max() <= 0.5, (lane.mean(), runs.max())
    assert len(runs) >= 20                                      # several a cycle, all short
    assert admitted(0.5).all()

"""moving_obstacles: predict, offline: placement, estimated velocities, the guard, the bench."""

import json
import math

from helpers import run_cli, scenario_variations
import numpy as np
import pytest
from ripf_nav.core.params import PlannerParams
from ripf_nav.core.perception.prediction import closest_approach, predicted_obstacles
from ripf_nav.core.safety.guard import (clearance_guard, clearance_guard_batch,
                                        goal_approach_limit, goal_approach_limit_batch)
from ripf_nav.core.schema import ParameterError
from ripf_nav.core.simulation.offline_loop import COLLISION, MarkerObserver, simulate, SUCCESS
from ripf_nav.core.simulation.scenarios import parse_scenario
from ripf_nav.core.simulation.world import ObstacleMotion, World, WorldBatch
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario

BASE = {'name': 't', 'frame_id': 'world', 'start': {'x': 0, 'y': 0, 'yaw': 0},
        'goal': {'x': 4, 'y': 0}, 'obstacles': []}


def brute_force_closest(p, vp, c, vc, horizon):
    """Oracle: the sampled time in [0, horizon] of the smallest separation, 1e-5 s apart."""
    t = np.linspace(0.0, horizon, int(horizon / 1e-5) + 1)
    separation = np.hypot(*((c - p)[:, None] + np.outer(vc - vp, t)))
    return float(t[np.argmin(separation)])


@pytest.mark.parametrize('case', [
    # head-on: robot +x at 0.2, person from x = 3 at -0.5: they meet at x = 3 * 0.2 / 0.7
    ((0.0, 0.0), (0.2, 0.0), (3.0, 0.0), (-0.5, 0.0), 10.0, 3.0 / 0.7, (0.6 / 0.7, 0.0)),
    # head-on beyond the horizon: the person where it is after 2 s
    ((0.0, 0.0), (0.2, 0.0), (3.0, 0.0), (-0.5, 0.0), 2.0, 2.0, (2.0, 0.0)),
    # crossing: r = (2, -1.5), w = (-0.2, 0.75), t* = 1.525 / 0.6025
    ((0.0, 0.0), (0.2, 0.0), (2.0, -1.5), (0.0, 0.75), 10.0, 1.525 / 0.6025,
     (2.0, -1.5 + 0.75 * 1.525 / 0.6025)),
])
def test_closest_approach_places_the_obstacle_at_the_closed_form_point(case):
    p, vp, c, vc, horizon, t_star, placed = (np.array(x, float) if isinstance(x, tuple)
                                             else x for x in case)
    got, t = closest_approach(p, vp, c[None], vc[None], horizon)
    assert t[0] == pytest.approx(t_star, abs=1e-12)
    np.testing.assert_allclose(got[0], placed, atol=1e-12)
    assert t[0] == pytest.approx(brute_force_closest(p, vp, c, vc, horizon), abs=2e-5)
    batched = predicted_obstacles(p[None], vp[None], c[None, None], vc[None, None], horizon)
    np.testing.assert_array_equal(batched[0, 0], got[0])


def test_predicted_obstacles_with_zero_velocities_is_bitwise_the_input():
    rng = np.random.default_rng(3)
    centres = rng.uniform(-5, 5, (7, 4, 2))
    placed = predicted_obstacles(rng.uniform(-5, 5, (7, 2)), rng.uniform(-1, 1, (7, 2)),
                                 centres, np.zeros((7, 4, 2)), 3.0)
    assert placed.tobytes() == centres.tobytes()


def test_predict_is_identical_to_static_on_a_static_map():
    """fixed_local_minima as a world: every recorded cycle is bitwise the same."""
    scenario = load_scenario('fixed_local_minima')
    start, goal = np.array([scenario.start]), np.array([scenario.goal])
    runs = {}
    for mode in ('static', 'predict'):
        planner, sim = effective_params(scenario, overrides={
            'model': 'unicycle', 'method': 'ri-apf', 'moving_obstacles': mode})
        runs[mode] = simulate(start, goal, None, None, planner, sim, record=True,
                              world=WorldBatch([scenario.world]))
    static, predict = runs['static'], runs['predict']
    assert static.outcome[0] == SUCCESS
    for name in ('outcome', 'cycles', 'path_length', 'final_position', 'min_clearance'):
        assert getattr(static, name).tobytes() == getattr(predict, name).tobytes(), name
    for name, values in static.trace.items():
        assert values.tobytes() == predict.trace[name].tobytes(), name


def test_the_planner_sees_10_hz_lists_and_estimated_velocities():
    """A disc at (0.6, 0) m/s: positions as of the last list; velocity from the lists."""
    world = WorldBatch([World.build([[0.0, 0.0]], [0.2],
                                    [ObstacleMotion(velocity=(0.6, 0.0))])])
    observer = MarkerObserver(world)
    dt = 0.05
    for k in range(41):
        seen, velocity = observer(k * dt, extrapolate=False)
        last_list = math.floor(k * dt / 0.1 + 1e-9) * 0.1
        assert seen[0, 0, 0] == pytest.approx(0.6 * last_list, abs=1e-12), k
    # update_tracks' filter (tau 0.3 s), first seen at 0 s: error 0.6 exp(-2.0 / 0.3) at 2 s
    assert velocity[0, 0, 0] == pytest.approx(0.6 * (1 - math.exp(-2.0 / 0.3)), abs=1e-9)
    assert velocity[0, 0, 1] == 0.0
    moved, _ = observer(2.05, extrapolate=True)
    assert moved[0, 0, 0] == pytest.approx(1.2 + 0.05 * velocity[0, 0, 0], abs=1e-12)


def test_the_offline_world_applies_the_nodes_clearance_guard():
    """
    No repulsion, an obstacle on the line to the goal: the guard stops the robot short.

    The guard alone (the safety filter off); the filter alone stops it too.
    """
    scenario = parse_scenario({**BASE, 'obstacles': [{'x': 2.0, 'y': 0.0, 'radius': 0.3}]})
    for guard, safety, expected in ((True, False, 'stops'), (False, False, 'hits'),
                                    (False, True, 'stops')):
        planner, sim = effective_params(scenario, overrides={
            'model': 'unicycle', 'method': 'ri-apf', 'k_rep': 0.0, 'max_cycles': 600,
            'clearance_guard': guard, 'safety_filter': safety})
        result = simulate(np.zeros((1, 3)), np.array([[4.0, 0.0]]), None, None, planner, sim,
                          world=WorldBatch([scenario.world]))
        if expected == 'hits':
            assert result.outcome[0] == COLLISION
        else:
            assert result.outcome[0] != COLLISION, 'the guard did not act offline'
            assert 0.0 < result.min_clearance[0]
            if guard:
                assert result.min_clearance[0] < planner.clearance_margin


def test_batched_guard_layers_match_the_nodes_scalar_ones():
    rng = np.random.default_rng(11)
    params = PlannerParams(clearance_margin=0.3)
    trials = 400
    command = np.column_stack([rng.uniform(-0.1, 0.22, trials), rng.uniform(-2, 2, trials)])
    position = rng.uniform(-1, 1, (trials, 2))
    heading = rng.uniform(-math.pi, math.pi, trials)
    goal = position + rng.normal(0, 0.1, (trials, 2))
    centres = rng.uniform(-1.5, 1.5, (trials, 5, 2))
    radii = rng.uniform(0.05, 0.4, (trials, 5))
    limited = goal_approach_limit_batch(command, position, heading, goal, params)
    guarded, active = clearance_guard_batch(limited, position, heading, centres, radii, params)
    for i in range(trials):
        one = goal_approach_limit(tuple(command[i]), tuple(position[i]), heading[i],
                                  tuple(goal[i]), params)
        np.testing.assert_allclose(limited[i], one, rtol=1e-12, atol=1e-15)
        two, on = clearance_guard(tuple(limited[i]), tuple(position[i]), heading[i],
                                  centres[i], radii[i], params)
        np.testing.assert_allclose(guarded[i], two, rtol=1e-12, atol=1e-15)
        assert active[i] == on
    assert 0 < active.sum() < trials and (guarded[:, 0] < limited[:, 0]).any()


def test_predict_collides_less_than_static_on_crossing_variations():
    """
    ri-apf, unicycle, 24 variations: static is hit most times, predict never (measured).

    The planner's own layers (the safety filter off); with the filter, static is never hit
    while the robot moves.
    """
    scenario, worlds, start, goal = scenario_variations('crossing', 24)
    collisions = {}
    for mode in ('static', 'predict'):
        planner, sim = effective_params(scenario, overrides={
            'model': 'unicycle', 'method': 'ri-apf', 'moving_obstacles': mode,
            'safety_filter': False})
        run = simulate(start, goal, None, None, planner, sim, world=WorldBatch(worlds))
        collisions[mode] = int((run.outcome == COLLISION).sum())
        if mode == 'predict':
            assert (run.outcome == SUCCESS).sum() >= 22, run.outcome
    assert collisions['static'] >= 8, collisions
    assert collisions['predict'] <= 1, collisions
    planner, sim = effective_params(scenario, overrides={
        'model': 'unicycle', 'method': 'ri-apf', 'moving_obstacles': 'static'})
    run = simulate(start, goal, None, None, planner, sim, world=WorldBatch(worlds))
    assert not ((run.outcome == COLLISION) & ~run.stationary).any(), run.outcome


def test_bad_mode_and_horizon_are_rejected_by_name():
    with pytest.raises(ParameterError, match='moving_obstacles'):
        PlannerParams(moving_obstacles='guess')
    with pytest.raises(ParameterError, match='prediction_horizon'):
        PlannerParams(prediction_horizon=-1.0)
    with pytest.raises(ParameterError, match='prediction_horizon'):
        PlannerParams(prediction_horizon=math.nan)


def test_bench_json_on_a_moving_scenario_with_predict():
    result = run_cli('bench', '--scenario', 'crossing', '--model', 'unicycle', '--trials', '6',
                     '--method', 'ri-apf', '--set', 'moving_obstacles=predict',
                     '--set', 'prediction_horizon=2.0', '--json')
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report['parameters']['moving_obstacles'] == 'predict'
    assert report['parameters']['prediction_horizon'] == 2.0
    (row,) = report['results']
    assert row['success'] + row['collision'] + row['timeout'] == 6
    assert row['collision'] == 0, row
    bad = run_cli('bench', '--scenario', 'crossing', '--model', 'unicycle', '--trials', '2',
                  '--method', 'ri-apf', '--set', 'moving_obstacles=maybe', '--json')
    assert bad.returncode == 2 and 'moving_obstacles' in bad.stderr

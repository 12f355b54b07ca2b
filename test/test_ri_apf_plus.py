"""
ri-apf-plus: its remedies one by one, against the simulator's independent collision judge.

The kernels' agreement on ri-apf-plus is in ``test_kernels.py``; here: the remedies' equations
against independent oracles, the remedies off give ri-apf bit for bit, the simulator's event
detection (not the safe-step code) catches a planner that steps blindly, and the fixed map.
"""

import math

import numpy as np
import pytest

from ripf_nav.core import fields
from ripf_nav.core import montecarlo as bench
from ripf_nav.core.params import PlannerParams, SimulationParams
from ripf_nav.core.simulate import COLLISION, simulate, SUCCESS
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario

OFF = {'goal_repulsion_range': 0.0, 'rotation_hysteresis': 0.0, 'safe_step': False,
       'escape': False, 'rotation_dwell': 0.0}


def test_goal_repulsion_factor_vanishes_at_the_goal_and_is_one_beyond_its_range():
    d = np.array([0.0, 0.5, 1.0, 2.0, 3.0])
    factor = fields.goal_repulsion_factor(d, 2.0, 2.0)
    assert factor.tolist() == [0.0, 0.0625, 0.25, 1.0, 1.0]


def test_hysteresis_keeps_the_last_sign_within_the_margin():
    cross = np.array([0.05, -0.05, -0.2, 0.05, 0.0])
    previous = np.array([-1.0, 1.0, 1.0, 0.0, 0.0])
    assert fields.hysteresis_direction(cross, previous, 0.1).tolist() == [-1, 1, -1, 1, -1]
    # margin 0: the paper's D of (15)
    assert fields.hysteresis_direction(cross, previous, 0.0).tolist() == [1, -1, -1, 1, -1]


@pytest.mark.parametrize('start, direction', [((-3.0, 0.3), (1.0, 0.0)), ((-3.0, 2.0), (1.0, 0.0)),
                                              ((0.5, 0.0), (1.0, 0.0)), ((0.5, 0.0), (-1.0, 0.0)),
                                              ((-2.0, -2.0), (0.6, 0.8))])
def test_free_run_against_marching_along_the_ray(start, direction):
    """Oracle: march 1e-4 m steps along u until |p - c| < reach (unit disc at the origin)."""
    away = np.array(start)
    u = np.array(direction)
    free = float(fields.free_run(away[0], away[1], u[0], u[1], 1.0))
    steps = np.arange(0.0, 10.0, 1e-4)
    path = away + steps[:, None] * u
    entering = np.flatnonzero(np.hypot(path[:, 0], path[:, 1]) < 1.0)
    inside_start = math.hypot(*away) <= 1.0
    if inside_start:
        # inside: blocked only when the next step goes deeper
        moves_in = math.hypot(*(away + 1e-4 * u)) < math.hypot(*away)
        assert free == (0.0 if moves_in else math.inf)
    elif entering.size:
        assert free == pytest.approx(steps[entering[0]], abs=2e-4)
    else:
        assert free == math.inf


def _straight_through(**changes):
    """Build a planner with no repulsion heading straight through a disc on the start-goal line."""
    params = PlannerParams(method='ri-apf-plus', k_rep=0.0, d_safe=3.0, robot_radius=0.1,
                           goal_tolerance=0.1, **changes)
    sim = SimulationParams(model='point', step=0.05, max_cycles=400)
    start = np.array([[0.0, 0.0, 0.0]])
    goal = np.array([[10.0, 0.0]])
    centres = np.array([[[5.0, 0.0]]])
    radii = np.array([[1.0]])
    return params, sim, (start, goal, centres, radii)


def test_simulator_judge_catches_a_planner_that_steps_blindly():
    """
    Judge a blind planner by the simulator's event detection, not by the safe-step code.

    Safe step off: the event detection reports the collision, in simulate and in the bench
    kernel; safe step on: the robot stops short of the disc plus its clearance.
    """
    params, sim, maps = _straight_through(safe_step=False)
    blind = simulate(*maps, params, sim)
    assert blind.outcome.tolist() == [COLLISION]
    assert blind.final_position[0, 0] == pytest.approx(5.0 - 1.1, abs=1e-9)  # at the disc
    fast = bench.run_trials(*maps, [params], np.zeros(1, int), sim)
    assert fast.outcome.tolist() == [COLLISION]

    params, sim, maps = _straight_through(safe_step=True)
    safe = simulate(*maps, params, sim)
    assert safe.outcome.tolist() != [COLLISION]
    clearance = params.safe_step_clearance * params.d_safe
    assert safe.min_clearance[0] == pytest.approx(clearance, abs=1e-9)
    assert bench.run_trials(*maps, [params], np.zeros(1, int), sim).outcome.tolist() == \
        safe.outcome.tolist()


def test_safe_step_caps_the_speed_of_law_17():
    """Cap v to free / safe_step_time, so the unicycle slows down before the disc, never in it."""
    params, _, maps = _straight_through(safe_step=True, v_max=2.0, k_v=10.0)
    sim = SimulationParams(model='unicycle', dt=0.05, max_cycles=600)
    result = simulate(*maps, params, sim, record=True)
    assert result.outcome.tolist() != [COLLISION]
    speed = result.trace['command'][:, 0, 0]
    assert speed[0] == params.v_max and speed[-1] < 0.05 * params.v_max


@pytest.mark.parametrize('scenario_name', ['fixed_local_minima', 'random_dense'])
def test_remedies_off_is_ri_apf_bit_for_bit(scenario_name):
    scenario = load_scenario(scenario_name)
    params = [effective_params(scenario, None, {'method': m, **OFF, 'max_cycles': 1500})[0]
              for m in ('ri-apf', 'ri-apf-plus')]
    sim = effective_params(scenario, None, {'max_cycles': 1500})[1]
    start, goal, centres, radii = bench.bench_maps(scenario, 4, seed=3)
    rows, index = bench.interleaved(4, 2)
    fast = bench.run_trials(start[rows], goal[rows], centres[rows], radii[rows], params, index,
                            sim)
    for name in bench.TrialResults._fields:
        value = getattr(fast, name)
        assert np.array_equal(value[index == 0], value[index == 1]), name


def _sign_changes(alpha: np.ndarray) -> int:
    signs = np.sign(alpha[alpha != 0.0])
    return int((np.diff(signs) != 0).sum())


@pytest.mark.parametrize('model', ['point', 'unicycle'])
def test_fixed_map_success_with_fewer_rotation_sign_changes(model):
    """
    Succeed on the fixed map with fewer than 5 sign changes of D (issue 12's target).

    In the O1-O2 gap only one of the two obstacles is within d* just off the symmetry line,
    so c of (15) changes sign by far more than any margin each time the robot crosses it;
    the dwell (rotation_dwell) keeps D through the crossing.
    """
    scenario = load_scenario('fixed_local_minima')
    changes = {}
    for method in ('rt-apf', 'ri-apf', 'ri-apf-plus'):
        params, sim = effective_params(scenario, None, {'method': method, 'model': model})
        centres, radii = scenario.obstacles(1)
        result = simulate(np.array([scenario.start]), np.array([scenario.goal]), centres,
                          radii, params, sim, record=True)
        if method != 'rt-apf':
            assert result.outcome.tolist() == [SUCCESS], method
        changes[method] = _sign_changes(result.trace['alpha'][:, 0])
    assert changes['ri-apf-plus'] < 5, changes
    assert changes['ri-apf-plus'] <= changes['ri-apf'] // 2, changes
    if model == 'point':
        assert changes['rt-apf'] >= 1000, changes      # the oscillation on the symmetry line

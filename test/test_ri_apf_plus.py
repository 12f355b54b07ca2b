"""
ri-apf-plus: its remedies one by one, against the simulator's independent collision judge.

The kernels' agreement on ri-apf-plus is in ``test_kernels.py``; here: the remedies' equations
against independent oracles, the remedies off give ri-apf bit for bit, the simulator's event
detection (not the safe-step code) catches a planner that steps blindly, and the fixed map.
"""

import math

import numpy as np
import pytest

from ripf_nav.core.params import PlannerParams, SimulationParams
from ripf_nav.core.planning import fields
from ripf_nav.core.planning.batched_kernel import batched_forces, dense_pairs
from ripf_nav.core.simulation import bench_runs, monte_carlo
from ripf_nav.core.simulation.offline_loop import COLLISION, simulate, SUCCESS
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
    fast = monte_carlo.run_trials(*maps, [params], np.zeros(1, int), sim)
    assert fast.outcome.tolist() == [COLLISION]

    params, sim, maps = _straight_through(safe_step=True)
    safe = simulate(*maps, params, sim)
    assert safe.outcome.tolist() != [COLLISION]
    clearance = params.safe_step_clearance * params.d_safe
    assert safe.min_clearance[0] == pytest.approx(clearance, abs=1e-9)
    assert monte_carlo.run_trials(*maps, [params], np.zeros(1, int), sim).outcome.tolist() == \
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
    start, goal, centres, radii = bench_runs.bench_maps(scenario, 4, seed=3)
    rows, index = bench_runs.interleaved(4, 2)
    fast = monte_carlo.run_trials(start[rows], goal[rows], centres[rows], radii[rows], params,
                                  index, sim)
    for name in monte_carlo.TrialResults._fields:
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


def _mixed_batch(first: int, size: int):
    """Robots near obstacle discs and near the goal of Table 2's map, and the kernel's inputs."""
    scenario = load_scenario('random_dense')
    params = effective_params(scenario, None, {'method': 'ri-apf-plus'})[0]
    centres, radii = scenario.obstacles(1, 4)
    rng = np.random.default_rng(11)
    angle = rng.uniform(-math.pi, math.pi, size)
    near = rng.integers(0, radii.shape[1], size)
    gap = rng.uniform(0.05, 3.0, size)          # within the safe step's reach and beyond it
    px = centres[0, near, 0] + (radii[0, near] + gap) * np.cos(angle)
    py = centres[0, near, 1] + (radii[0, near] + gap) * np.sin(angle)
    px[::3], py[::3] = rng.uniform(80.0, 110.0, (2, px[::3].size))   # goal-aware repulsion
    plus_rows = np.arange(size) >= first
    direction = np.where(plus_rows, rng.choice([-1.0, 0.0, 1.0], size), 0.0)
    sign = np.where(plus_rows, rng.choice([-1.0, 0.0, 1.0], size), 0.0)
    dwell = rng.random(size) < 0.5
    c = np.repeat(centres, size, 0)
    r = np.repeat(radii, size, 0)
    return params, (px, py, np.full(size, 100.0), np.full(size, 100.0)), c, r, \
        direction, sign, dwell


@pytest.mark.parametrize('horizon', [None, 30.0])
def test_plus_rows_as_a_slice_give_each_half_bit_for_bit(horizon):
    """plus=slice(first, None): rows before first get ri-apf's cycle, the rest ri-apf-plus's."""
    first, size = 7, 20
    params, (px, py, gx, gy), c, r, direction, sign, dwell = _mixed_batch(first, size)
    mixed = batched_forces(px, py, gx, gy, dense_pairs(c, r), params, plus=slice(first, None),
                           direction=direction, escape_sign=sign, dwell=dwell,
                           free_horizon=horizon)
    low, high = slice(None, first), slice(first, None)
    paper = batched_forces(px[low], py[low], gx[low], gy[low], dense_pairs(c[low], r[low]),
                           params, plus=False, free_horizon=horizon)
    plus = batched_forces(px[high], py[high], gx[high], gy[high],
                          dense_pairs(c[high], r[high]), params, plus=True,
                          direction=direction[high], escape_sign=sign[high], dwell=dwell[high],
                          free_horizon=horizon)
    assert np.isfinite(plus.free).any() and (plus.alpha != 0.0).any()   # the remedies acted
    assert not np.array_equal(plus.rep_x, batched_forces(
        px[high], py[high], gx[high], gy[high], dense_pairs(c[high], r[high]), params,
        plus=False).rep_x)
    for name in ('rep_x', 'rep_y', 'rot_x', 'rot_y', 'force_x', 'force_y', 'alpha'):
        expected = np.concatenate([getattr(paper, name), getattr(plus, name)])
        assert np.array_equal(getattr(mixed, name), expected), name
    assert np.array_equal(mixed.free, np.concatenate([np.full(first, np.inf), plus.free]))
    assert np.array_equal(mixed.direction, np.concatenate([np.zeros(first), plus.direction]))


def test_plus_slice_other_than_the_tail_is_refused():
    params, (px, py, gx, gy), c, r, *_ = _mixed_batch(2, 4)
    with pytest.raises(ValueError, match='slice'):
        batched_forces(px, py, gx, gy, dense_pairs(c, r), params, plus=slice(1, 3))

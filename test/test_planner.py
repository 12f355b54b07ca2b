"""One control cycle: invariants of the command (hypothesis), the goal stop, the stall trigger."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from ripf_nav.core.params import METHODS, PlannerParams
from ripf_nav.core.planning.batched_kernel import initial_state, plan_cycle, wrap_angle

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
points = st.tuples(finite, finite)


@st.composite
def scenes(draw):
    position = np.array(draw(points))
    goal = np.array(draw(st.one_of(st.just(tuple(position)), points)))  # includes d = 0
    count = draw(st.integers(0, 12))
    centres = [draw(st.one_of(st.just(tuple(position)), points)) for _ in range(count)]  # rho = 0
    radii = [draw(st.floats(1e-3, 20.0)) for _ in range(count)]
    return (position, draw(st.floats(-10.0, 10.0)), goal,
            np.array(centres, float).reshape(-1, 2), np.array(radii, float))


@settings(max_examples=400, deadline=None)
@given(scenes(), st.sampled_from(METHODS), st.sampled_from(('center', 'surface')),
       st.sampled_from(('fixed_map', 'random_map', 'random_map_alt')),
       st.sampled_from(('in_range', 'stalled')))
def test_command_is_finite_and_within_limits(scene, method, mode, sigma, trigger):
    position, heading, goal, centres, radii = scene
    params = PlannerParams(method=method, distance_mode=mode, sigma=sigma,
                           rotation_trigger=trigger)
    state, result = plan_cycle(initial_state(params), position, heading, goal, centres, radii,
                               params)
    v, omega = result.command
    assert np.all(np.isfinite(result.command))
    assert 0.0 <= v <= params.v_max
    assert abs(omega) <= params.omega_max
    assert abs(result.alpha) <= params.alpha_max
    if np.linalg.norm(goal - position) <= params.goal_tolerance:
        assert v == 0.0 and omega == 0.0


def test_zero_command_inside_goal_tolerance_and_on_the_goal():
    params = PlannerParams()
    for offset in (0.0, 0.049):
        _, result = plan_cycle(initial_state(params), np.array([5.0 - offset, 2.0]), 0.3,
                               np.array([5.0, 2.0]), np.zeros((0, 2)), np.zeros(0), params)
        assert result.command.tolist() == [0.0, 0.0]
        assert result.at_goal


def test_kinematic_law_matches_eq_17():
    params = PlannerParams(method='tapf', k_v=0.05, k_omega=3.0)
    position, goal, heading = np.array([0.0, 0.0]), np.array([0.5, 0.5]), 0.0
    _, result = plan_cycle(initial_state(params), position, heading, goal, np.zeros((0, 2)),
                           np.zeros(0), params)
    force_norm = 3.0 * math.hypot(0.5, 0.5)
    assert result.command[0] == pytest.approx(min(0.05 * force_norm, 0.22))
    assert result.command[1] == pytest.approx(min(3.0 * math.pi / 4, 2.84))


def test_wrap_angle_range():
    angles = np.linspace(-20, 20, 10001)
    wrapped = wrap_angle(angles)
    assert np.all(wrapped > -math.pi) and np.all(wrapped <= math.pi)
    np.testing.assert_allclose(np.sin(wrapped), np.sin(angles), atol=1e-9)


def test_stalled_trigger_rotates_only_after_a_stall():
    params = PlannerParams(method='rt-apf', rotation_trigger='stalled', stall_window=5,
                           stall_distance=0.05)
    centres, radii = np.array([[1.0, 2.0]]), np.array([0.2])
    state = initial_state(params)
    alphas = []
    for _ in range(7):   # the robot does not move: a stall
        state, result = plan_cycle(state, np.array([0.5, 2.01]), 0.0, np.array([5.0, 2.0]),
                                   centres, radii, params)
        alphas.append(float(result.alpha))
    assert alphas[:5] == [0.0] * 5
    assert abs(alphas[5]) == pytest.approx(params.alpha_max)


def test_slew_limit():
    params = PlannerParams(method='tapf', max_accel=(0.5, 1.0))
    _, result = plan_cycle(initial_state(params), np.array([0.0, 2.0]), 1.0,
                           np.array([5.0, 2.0]), np.zeros((0, 2)), np.zeros(0), params, dt=0.1)
    assert result.command[0] == pytest.approx(0.05)
    assert result.command[1] == pytest.approx(-0.1)


def test_batch_equals_single():
    params = PlannerParams()
    rng = np.random.default_rng(3)
    positions = rng.uniform(0, 6, (8, 2))
    centres = np.broadcast_to(np.array([[1.0, 2.8], [3.0, 2.0]]), (8, 2, 2))
    radii = np.full((8, 2), 0.2)
    _, batch = plan_cycle(initial_state(params, (8,)), positions, np.zeros(8),
                          np.tile([5.0, 2.0], (8, 1)), centres, radii, params)
    for i in range(8):
        _, single = plan_cycle(initial_state(params), positions[i], 0.0, np.array([5.0, 2.0]),
                               centres[i], radii[i], params)
        np.testing.assert_allclose(batch.command[i], single.command, rtol=1e-12)

"""
FastCycle (one robot, float math) gives plan_cycle's results.

Hypothesis scenes, all methods, sigma kinds and distance modes; the stalled trigger in float
math too; batched input is handed to plan_cycle.
"""

import dataclasses
import math

from hypothesis import assume, given, settings, strategies as st
import numpy as np
import pytest

from ripf_nav.core.params import DISTANCE_MODES, METHODS, PlannerParams, SIGMA_KINDS
from ripf_nav.core.planning.batched_kernel import initial_state, plan_cycle, wrap_angle
from ripf_nav.core.planning.scalar_kernel import FastCycle

RTOL = 1e-12

finite = {'allow_nan': False, 'allow_infinity': False}


@st.composite
def scenes(draw):
    """Draw a robot, a goal, 0-40 obstacles around them and a full parameter set."""
    method = draw(st.sampled_from(METHODS))
    sigma = draw(st.sampled_from(SIGMA_KINDS))
    params = PlannerParams(
        method=method, sigma=sigma,
        sigma_lambda=(draw(st.floats(0.1, 200.0)), draw(st.floats(0.2, 3.0)),
                      draw(st.floats(0.5, 6.0))),
        distance_mode=draw(st.sampled_from(DISTANCE_MODES)),
        k_att=draw(st.floats(0.01, 10.0)), k_rep=draw(st.floats(1.0, 1e5)),
        d_safe=draw(st.floats(0.5, 30.0)), alpha_max=draw(st.floats(0.0, math.pi)),
        k_v=draw(st.floats(0.0, 1.0)), k_omega=draw(st.floats(0.0, 10.0)),
        v_max=draw(st.floats(0.0, 2.0)), omega_max=draw(st.floats(0.0, 5.0)),
        goal_tolerance=draw(st.floats(0.01, 2.0)),
        max_accel=draw(st.sampled_from([(0.0, 0.0), (0.5, 0.0), (0.3, 2.0)])))
    position = np.array([draw(st.floats(-5.0, 125.0, **finite)),
                         draw(st.floats(-5.0, 125.0, **finite))])
    if draw(st.booleans()):
        goal = position + np.array([draw(st.floats(-3.0, 3.0)), draw(st.floats(-3.0, 3.0))])
    else:
        goal = np.array([draw(st.floats(-5.0, 125.0)), draw(st.floats(-5.0, 125.0))])
    count = draw(st.integers(0, 40))
    spread = draw(st.sampled_from([2.0, params.d_safe, 60.0]))
    centres = position + np.array(draw(st.lists(
        st.tuples(st.floats(-spread, spread), st.floats(-spread, spread)),
        min_size=count, max_size=count))).reshape(-1, 2)
    radii = np.array(draw(st.lists(st.floats(0.1, 5.0), min_size=count,
                                   max_size=count))).reshape(-1)
    heading = draw(st.floats(-10.0, 10.0))
    previous = np.array([draw(st.floats(0.0, 2.0)), draw(st.floats(-5.0, 5.0))])
    dt = draw(st.sampled_from([None, 0.05, 0.1]))
    return params, position, heading, goal, centres, radii, previous, dt


def _not_at_a_discontinuity(params, reference, heading):
    """Skip scenes on the paper's own discontinuities, where a 1-ulp input picks a side."""
    att, rep = reference.attractive, reference.repulsive
    na, nr = np.hypot(*att), np.hypot(*rep)
    if params.rotates and reference.obstacles_in_range and na > 0 and nr > 0:
        cross = (att[0] / na) * (rep[1] / nr) - (att[1] / na) * (rep[0] / nr)
        assume(abs(cross) > 1e-9)                      # D of (15) switches sign
    force = reference.force
    scale = max(np.hypot(*reference.rotated_attractive), nr, 1e-300)
    assume(np.hypot(*force) > 1e-8 * scale)           # heading of a cancelled force
    error = float(wrap_angle(heading - reference.heading))
    assume(abs(abs(error) - math.pi) > 1e-9)          # the wrap at +-pi in (17)


def _assert_same(reference, fast, state_ref, state_fast):
    scale = 1.0 + max(np.abs(reference.attractive).max(), np.abs(reference.repulsive).max(),
                      np.abs(reference.rotated_attractive).max())
    for name in ('force', 'attractive', 'rotated_attractive', 'repulsive'):
        np.testing.assert_allclose(getattr(fast, name), getattr(reference, name), rtol=RTOL,
                                   atol=RTOL * scale, err_msg=name)
    for name in ('alpha', 'heading', 'distance_to_goal', 'min_obstacle_distance'):
        np.testing.assert_allclose(float(getattr(fast, name)), float(getattr(reference, name)),
                                   rtol=RTOL, atol=RTOL, err_msg=name)
    np.testing.assert_allclose(fast.command, reference.command, rtol=RTOL, atol=1e-11,
                               err_msg='command')
    assert int(fast.obstacles_in_range) == int(reference.obstacles_in_range)
    assert bool(fast.at_goal) == bool(reference.at_goal)
    np.testing.assert_allclose(state_fast.previous_command, state_ref.previous_command,
                               rtol=RTOL, atol=1e-11)


@pytest.mark.parametrize('threshold', [10 ** 6, 0], ids=['float-loop', 'numpy-pass'])
@settings(max_examples=250, deadline=None)
@given(scene=scenes())
def test_fast_cycle_matches_plan_cycle(threshold, scene):
    params, position, heading, goal, centres, radii, previous, dt = scene
    state = initial_state(params)._replace(previous_command=previous)
    state_ref, reference = plan_cycle(state, position, heading, goal, centres, radii, params,
                                      dt)
    _not_at_a_discontinuity(params, reference, heading)
    state_fast, fast = FastCycle(vector_threshold=threshold)(
        state, position, heading, goal, centres, radii, params, dt)
    _assert_same(reference, fast, state_ref, state_fast)


@pytest.mark.parametrize('threshold', [10 ** 6, 0], ids=['float-loop', 'numpy-pass'])
@settings(max_examples=150, deadline=None)
@given(scene=scenes())
def test_repulsion_is_bit_identical(threshold, scene):
    """Repulsion (7) is summed in obstacle order like plan_cycle: equal to the last bit."""
    params, position, heading, goal, centres, radii, _, _ = scene
    state = initial_state(params)
    _, reference = plan_cycle(state, position, heading, goal, centres, radii, params)
    _, fast = FastCycle(vector_threshold=threshold)(state, position, heading, goal, centres,
                                                    radii, params)
    assert np.array_equal(fast.repulsive, reference.repulsive)
    assert int(fast.obstacles_in_range) == int(reference.obstacles_in_range)
    assert float(fast.min_obstacle_distance) == float(reference.min_obstacle_distance)
    assert float(fast.distance_to_goal) == float(reference.distance_to_goal)


def _drive(cycle_fn, params, cycles=60, dt=0.1):
    """Close a simple loop (unicycle-like) so state carries over between cycles."""
    centres = np.array([[6.0, 5.2], [9.0, 8.5], [3.0, 8.0]])
    radii = np.array([0.5, 0.7, 0.4])
    goal = np.array([12.0, 12.0])
    position, heading = np.array([0.0, 0.0]), 0.0
    state = initial_state(params)
    out = []
    for _ in range(cycles):
        state, result = cycle_fn(state, position, heading, goal, centres, radii, params, dt)
        v, w = result.command
        heading = heading + w * dt
        position = position + v * dt * np.array([math.cos(heading), math.sin(heading)])
        out.append((state, result))
    return out


BASE = PlannerParams(k_att=1.0, k_rep=20.0, d_safe=3.0, sigma='fixed_map', v_max=1.0,
                     goal_tolerance=0.2, robot_radius=0.0)


@pytest.mark.parametrize('method', METHODS)
def test_slew_limit_over_many_cycles(method):
    params = dataclasses.replace(BASE, method=method, max_accel=(0.5, 1.5))
    fast = FastCycle()
    reference = _drive(plan_cycle, params)
    ours = _drive(fast, params)
    for (s_ref, r_ref), (s_fast, r_fast) in zip(reference, ours):
        np.testing.assert_allclose(r_fast.command, r_ref.command, rtol=RTOL, atol=1e-11)
        np.testing.assert_allclose(s_fast.previous_command, s_ref.previous_command,
                                   rtol=RTOL, atol=1e-11)


@pytest.mark.parametrize('method', ['rt-apf', 'ri-apf'])
def test_stalled_trigger_matches_plan_cycle(method):
    params = dataclasses.replace(BASE, method=method, rotation_trigger='stalled',
                                 stall_window=5, stall_distance=0.2)
    reference = _drive(plan_cycle, params)
    ours = _drive(FastCycle(), params)
    for (s_ref, r_ref), (s_fast, r_fast) in zip(reference, ours):
        for name in ('alpha', 'obstacles_in_range', 'at_goal'):
            assert np.array_equal(getattr(r_fast, name), getattr(r_ref, name)), name
        for name in ('force', 'command'):
            np.testing.assert_allclose(getattr(r_fast, name), getattr(r_ref, name), rtol=RTOL,
                                       atol=1e-11, err_msg=name)
        for name in s_ref._fields:
            np.testing.assert_allclose(getattr(s_fast, name), getattr(s_ref, name), rtol=RTOL,
                                       atol=1e-11, err_msg=name)


def test_batched_input_falls_back_to_plan_cycle():
    params = dataclasses.replace(BASE, method='ri-apf')
    positions = np.array([[0.0, 0.0], [5.0, 4.0]])
    goal = np.array([[12.0, 12.0], [12.0, 12.0]])
    centres = np.array([[[6.0, 5.2]], [[6.0, 5.2]]])
    radii = np.array([[0.5], [0.5]])
    state = initial_state(params, (2,))
    _, reference = plan_cycle(state, positions, np.zeros(2), goal, centres, radii, params)
    _, fast = FastCycle()(state, positions, np.zeros(2), goal, centres, radii, params)
    for name in reference._fields:
        assert np.array_equal(getattr(fast, name), getattr(reference, name)), name


def test_changed_obstacles_and_params_are_noticed():
    """The prepared obstacle set follows the content of the arrays, even changed in place."""
    params = dataclasses.replace(BASE, method='ri-apf')
    fast = FastCycle()
    centres = np.array([[1.0, 1.2]])
    radii = np.array([0.3])
    state = initial_state(params)
    position, goal = np.array([0.0, 0.0]), np.array([5.0, 5.0])
    _, first = fast(state, position, 0.0, goal, centres, radii, params)
    centres[0] = (40.0, 40.0)                      # in place: now out of range
    _, second = fast(state, position, 0.0, goal, centres, radii, params)
    assert first.obstacles_in_range == 1 and second.obstacles_in_range == 0
    wider = dataclasses.replace(params, d_safe=100.0)
    _, third = fast(state, position, 0.0, goal, centres, radii, wider)
    assert third.obstacles_in_range == 1
    _, reference = plan_cycle(state, position, 0.0, goal, centres, radii, wider)
    np.testing.assert_allclose(third.force, reference.force, rtol=RTOL)


def test_lists_and_empty_obstacles():
    params = dataclasses.replace(BASE, method='ri-apf')
    state = initial_state(params)
    _, reference = plan_cycle(state, np.array([1.0, 2.0]), 0.5, np.array([4.0, 4.0]),
                              np.zeros((0, 2)), np.zeros(0), params)
    _, fast = FastCycle()(state, [1.0, 2.0], 0.5, [4.0, 4.0], [], [], params)
    np.testing.assert_allclose(fast.command, reference.command, rtol=RTOL)
    assert math.isinf(fast.min_obstacle_distance) and fast.obstacles_in_range == 0

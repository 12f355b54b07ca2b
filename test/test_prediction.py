"""
Closest approach (:mod:`ripf_nav.core.perception.prediction`) against worked cases and brute force.

Oracle: the separation ``|r + w t|`` sampled on a fine grid of ``[0, horizon]``; the closed form
must do at least as well as the best grid time, and agree with one obstacle at a time.
"""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from ripf_nav.core.perception.prediction import closest_approach, MIN_RELATIVE_SPEED


def test_a_person_crossing_in_front_is_placed_where_it_crosses():
    placed, t_star = closest_approach([0.0, 0.0], [0.0, 0.0], [[2.0, -1.0]], [[0.0, 1.0]], 5.0)
    assert np.allclose(placed, [[2.0, 0.0]]) and np.allclose(t_star, [1.0])


def test_head_on_with_a_moving_robot_and_the_horizon_clip():
    # robot 0.2 m/s towards +x, person 2 m ahead at -0.8 m/s: they would meet at t = 2 s
    placed, t_star = closest_approach([0.0, 0.0], [0.2, 0.0], [[2.0, 0.0]], [[-0.8, 0.0]], 1.5)
    assert np.allclose(t_star, [1.5]) and np.allclose(placed, [[2.0 - 0.8 * 1.5, 0.0]])
    placed, t_star = closest_approach([0.0, 0.0], [0.2, 0.0], [[2.0, 0.0]], [[-0.8, 0.0]], 3.0)
    assert np.allclose(t_star, [2.0]) and np.allclose(placed, [[0.4, 0.0]])


def test_no_relative_velocity_or_moving_away_keeps_the_current_position():
    centres = [[1.0, 1.0], [3.0, 0.0], [-2.0, 0.5]]
    velocities = [[0.3, 0.1], [0.3, 0.1], [-1.0, 0.0]]           # same as the robot; leaving
    placed, t_star = closest_approach([0.0, 0.0], [0.3, 0.1], centres, velocities, 4.0)
    assert np.array_equal(t_star, [0.0, 0.0, 0.0]) and np.array_equal(placed, centres)


FINITE = st.floats(-10.0, 10.0)
VEC = st.tuples(FINITE, FINITE)


@settings(max_examples=300, deadline=None)
@given(p=VEC, vr=VEC, c=VEC, vo=VEC, horizon=st.floats(0.0, 20.0))
def test_closest_approach_is_no_worse_than_a_fine_time_grid(p, vr, c, vo, horizon):
    p, vr, c, vo = (np.array(x) for x in (p, vr, c, vo))
    placed, t_star = closest_approach(p, vr, [c], [vo], horizon)
    assert 0.0 <= t_star[0] <= horizon
    assert np.allclose(placed[0], c + vo * t_star[0], atol=1e-12)
    grid = np.linspace(0.0, horizon, 20001)
    separation = np.hypot(*((c - p)[None, :] + grid[:, None] * (vo - vr)[None, :]).T)
    at_star = math.hypot(*((c - p) + t_star[0] * (vo - vr)))
    assert at_star <= separation.min() + 1e-9 + MIN_RELATIVE_SPEED * horizon


def test_vectorised_over_obstacles_equals_one_at_a_time_and_n_zero_works():
    rng = np.random.default_rng(4)
    centres, velocities = rng.uniform(-5, 5, (200, 2)), rng.uniform(-1.5, 1.5, (200, 2))
    placed, t_star = closest_approach([0.5, -0.5], [0.2, 0.1], centres, velocities, 3.0)
    for k in range(0, 200, 17):
        one, t_one = closest_approach([0.5, -0.5], [0.2, 0.1], centres[k:k + 1],
                                      velocities[k:k + 1], 3.0)
        assert np.array_equal(one[0], placed[k]) and t_one[0] == t_star[k]
    placed, t_star = closest_approach([0.0, 0.0], [0.0, 0.0], np.zeros((0, 2)),
                                      np.zeros((0, 2)), 3.0)
    assert placed.shape == (0, 2) and t_star.shape == (0,)


@pytest.mark.parametrize('args, match', [
    (([math.nan, 0.0], [0.0, 0.0], [[1.0, 0.0]], [[0.0, 0.0]], 1.0), 'robot_position'),
    (([0.0, 0.0], [0.0, math.inf], [[1.0, 0.0]], [[0.0, 0.0]], 1.0), 'robot_velocity'),
    (([0.0, 0.0], [0.0, 0.0], [[1.0, 0.0], [math.nan, 0.0]], [[0.0, 0.0]] * 2, 1.0),
     r'centres\[1\]'),
    (([0.0, 0.0], [0.0, 0.0], [[1.0, 0.0]], [[0.0, 0.0], [0.0, 0.0]], 1.0), 'velocities'),
    (([0.0, 0.0], [0.0, 0.0], [[1.0, 0.0]], [[0.0, 0.0]], -1.0), 'horizon'),
    (([0.0, 0.0], [0.0, 0.0], [[1.0, 0.0]], [[0.0, 0.0]], math.nan), 'horizon'),
])
def test_bad_input_raises_a_value_error_naming_the_field(args, match):
    with pytest.raises(ValueError, match=match):
        closest_approach(*args)

"""
Potential fields against independent oracles.

Finite differences, closed forms, the paper's stated properties of sigma (SPEC 3) and the
geometry of the rotation rule.
"""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from ripf_nav.core.planning import fields

FD_STEP = 1e-6
coords = st.floats(-50.0, 50.0, allow_nan=False)


def numerical_gradient(potential, position):
    """Central differences of a scalar potential at ``(2,)``."""
    grad = np.zeros(2)
    for axis in range(2):
        delta = np.zeros(2)
        delta[axis] = FD_STEP
        grad[axis] = (potential(position + delta) - potential(position - delta)) / (2 * FD_STEP)
    return grad


@pytest.mark.parametrize('position,goal', [((0.0, 2.0), (5.0, 2.0)), ((3.2, -1.0), (0.5, 0.7)),
                                           ((10.0, 20.0), (100.0, 100.0))])
def test_traditional_attraction_is_minus_gradient(position, goal):
    p, g = np.array(position), np.array(goal)
    force = fields.traditional_attractive_force(p, g, 3.0)
    grad = numerical_gradient(lambda q: fields.traditional_attractive_potential(q, g, 3.0), p)
    np.testing.assert_allclose(force, -grad, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize('sigma,lam', [('fixed_map', (3.0, 1.0, 5.0)),
                                       ('random_map', (100.0, 1.0, 5.0)),
                                       ('random_map_alt', (100.0, 1.0, 5.0))])
@pytest.mark.parametrize('position,goal', [((0.0, 2.0), (5.0, 2.0)), ((4.3, 1.6), (5.0, 2.0)),
                                           ((1.0, -2.0), (-1.5, 0.5))])
def test_improved_attraction_is_minus_gradient_of_quadrature_potential(sigma, lam, position,
                                                                       goal):
    fn = fields.SIGMA_FUNCTIONS[sigma]
    p, g = np.array(position), np.array(goal)
    force = fields.improved_attractive_force(p, g, 0.3, fn, lam)
    grad = numerical_gradient(
        lambda q: fields.improved_attractive_potential(q, g, 0.3, fn, lam, nodes=200), p)
    np.testing.assert_allclose(force, -grad, rtol=1e-5, atol=1e-6)
    # magnitude k_att sigma(d) along the goal direction, eq. (9)
    d = np.linalg.norm(g - p)
    assert np.linalg.norm(force) == pytest.approx(0.3 * fn(d, lam), rel=1e-12)


@pytest.mark.parametrize('mode', ['center', 'surface'])
@pytest.mark.parametrize('position', [(0.5, 2.0), (2.4, 2.3), (5.0, 2.0), (0.9, 2.05)])
def test_repulsion_is_minus_gradient(mode, position):
    centres = np.array([[1.0, 2.8], [1.0, 1.2], [3.0, 2.0], [5.5, 2.5], [5.5, 1.5]])
    radii = np.full(5, 0.2)

    def potential(q):
        rho, _ = fields.obstacle_distances(q, centres, radii, mode)
        return fields.repulsive_potential(rho, 100.0, 1.0).sum()

    p = np.array(position)
    rho, gradient = fields.obstacle_distances(p, centres, radii, mode)
    force = fields.repulsive_forces(rho, gradient, 100.0, 1.0).sum(axis=0)
    np.testing.assert_allclose(force, -numerical_gradient(potential, p), rtol=1e-5, atol=1e-5)


def test_repulsion_is_continuous_at_the_influence_boundary_and_zero_beyond():
    rho = np.array([1.0 - 1e-9, 1.0, 1.0 + 1e-9, 5.0])
    gradient = np.tile([1.0, 0.0], (4, 1))
    force = fields.repulsive_forces(rho, gradient, 100.0, 1.0)
    assert np.all(np.abs(force) < 1e-6)
    assert np.all(force[2:] == 0.0)


def test_random_map_sigma_meets_properties_i_to_iv():
    lam = (100.0, 1.0, 5.0)
    d = np.linspace(1e-3, 200.0, 400_001)
    sigma = fields.sigma_random_map(d, lam)
    assert np.all(sigma > 0)                                         # (i)
    i_min = int(np.argmin(sigma))
    assert d[i_min] == pytest.approx(0.682, abs=2e-3)                # SPEC 3.1
    assert sigma[i_min] == pytest.approx(29.86, abs=0.01)
    assert np.all(np.diff(sigma[:i_min + 1]) < 0)                   # (ii) decreasing ...
    assert np.all(np.diff(sigma[i_min:]) > 0)                       # ... then increasing
    assert 0.0 <= d[i_min] <= 20.0                                   # d_lambda in [0, d*]
    assert fields.sigma_random_map(np.array(1e-3), lam) > 1e14      # (iii)
    assert fields.sigma_random_map(np.array(1e6), lam) == pytest.approx(100.0, rel=1e-5)  # (iv)
    # SPEC 3.1's table of |F_att| = 0.3 sigma
    for dist, expected in [(0.3, 124.5), (1.0, 11.3), (2.0, 18.2), (10.0, 27.1), (141.4, 29.8)]:
        assert 0.3 * fields.sigma_random_map(np.array(dist), lam) == pytest.approx(
            expected, abs=0.06)


def test_fixed_map_sigma_documented_violations():
    lam = (3.0, 1.0, 5.0)
    d = np.linspace(1e-3, 50.0, 200_001)
    sigma = fields.sigma_fixed_map(d, lam)
    assert np.all(sigma > 0)                                         # (i) holds
    assert fields.sigma_fixed_map(np.array(1e-6), lam) > 1e6        # (iii) holds
    d_lambda = d[int(np.argmin(sigma))]
    assert d_lambda == pytest.approx(math.sqrt(5.0 / 3.0), abs=1e-3)
    assert d_lambda > 1.0                                            # (ii) fails: d_lambda > d*
    assert sigma[-1] > 100.0                                         # (iv) fails: unbounded
    assert 3.0 * sigma.min() == pytest.approx(23.24, abs=0.01)      # SPEC 3.2


def test_random_map_alt_violates_ii():
    d = np.linspace(0.05, 100.0, 10_000)
    sigma = fields.sigma_random_map_alt(d, (100.0, 1.0, 5.0))
    assert np.all(np.diff(sigma) < 0)   # decreasing everywhere: no interior minimum


def test_obstacle_above_a_plus_x_path_rotates_attraction_clockwise():
    position, goal = np.array([0.0, 0.0]), np.array([5.0, 0.0])
    centres, radii = np.array([[1.0, 0.5]]), np.array([0.2])
    rho, gradient = fields.obstacle_distances(position, centres, radii)
    repulsive = fields.repulsive_forces(rho, gradient, 100.0, 2.0).sum(axis=0)
    attraction = fields.traditional_attractive_force(position, goal, 3.0)
    alpha = fields.rotation_angle(attraction, repulsive, math.pi / 12)
    assert alpha < 0.0
    rotated = fields.rotate(attraction, alpha)
    assert rotated[1] < 0.0   # steers below the obstacle
    assert np.linalg.norm(rotated) == pytest.approx(np.linalg.norm(attraction))


def test_rotation_is_zero_without_repulsion():
    alpha = fields.rotation_angle(np.array([3.0, 1.0]), np.zeros(2), math.pi / 12)
    assert alpha == 0.0


@settings(max_examples=300, deadline=None)
@given(st.tuples(coords, coords), st.tuples(coords, coords),
       st.floats(0.0, math.pi, allow_nan=False))
def test_rotation_never_exceeds_alpha_max(attraction, repulsion, alpha_max):
    alpha = fields.rotation_angle(np.array(attraction), np.array(repulsion), alpha_max)
    assert abs(alpha) <= alpha_max + 1e-15


@settings(max_examples=200, deadline=None)
@given(st.tuples(coords, coords), st.tuples(coords, coords))
def test_attraction_points_at_the_goal(position, goal):
    p, g = np.array(position), np.array(goal)
    for force in (fields.traditional_attractive_force(p, g, 3.0),
                  fields.improved_attractive_force(p, g, 3.0, fields.sigma_fixed_map,
                                                   (3.0, 1.0, 5.0))):
        assert np.all(np.isfinite(force))
        if np.linalg.norm(g - p) > 1e-6:
            assert np.dot(force, g - p) > 0.0
            offset = g - p
            cross = force[0] * offset[1] - force[1] * offset[0]
            assert abs(cross) <= 1e-9 * np.linalg.norm(force) * np.linalg.norm(offset) + 1e-12


@settings(max_examples=200, deadline=None)
@given(st.tuples(coords, coords), st.floats(0.01, 10.0), st.floats(0.1, 10.0))
def test_repulsion_zero_beyond_range(position, radius, d_safe):
    centre = np.array([[0.0, 0.0]])
    p = np.array(position)
    rho, gradient = fields.obstacle_distances(p, centre, np.array([radius]))
    force = fields.repulsive_forces(rho, gradient, 100.0, d_safe)
    assert np.all(np.isfinite(force))
    if rho[0] > d_safe:
        assert np.all(force == 0.0)
    elif rho[0] > 0.0:
        assert np.dot(force[0], p) >= 0.0   # points away from the obstacle

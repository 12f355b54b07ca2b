"""
The paper's qualitative results with SPEC's defaults, point model (SPEC 8 and 9).

Properties, not our own numbers: a stall is at a zero of the total force (7a) computed here
from SPEC's equations; a success ends inside the goal disc with the body outside every
obstacle disc (checked on the recorded polyline).  The one number taken from our own output is
in a test named ``characterisation`` that says where it came from.
"""

import math

import numpy as np
import pytest
from ripf_nav.core.planning import fields
from ripf_nav.core.simulation.offline_loop import simulate, SUCCESS, TIMEOUT
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario


def run(scenario_name, method, **overrides):
    scenario = load_scenario(scenario_name)
    planner, sim = effective_params(scenario, overrides={'method': method, **overrides})
    centres, radii = scenario.obstacles(1)
    return simulate(np.array([scenario.start]), np.array([scenario.goal]), centres, radii,
                    planner, sim, record=True)


def spec_force(position, scenario, planner):
    """
    Return the total force (7a) of the fixed map at ``position``: an oracle.

    Written from SPEC (5), (7), (9) with the fixed-map sigma = l1 d^l2 + l3 / d (SPEC 3.2)
    and centre distances, without the code's fields module.  ``position`` (2,); returns (2,).
    """
    p = np.asarray(position, float)
    to_goal = np.asarray(scenario.goal) - p
    d = math.hypot(*to_goal)
    if planner.improved_attraction:
        l1, l2, l3 = planner.sigma_lambda
        force = planner.k_att * (l1 * d ** l2 + l3 / d) * to_goal / d        # (9)
    else:
        force = planner.k_att * to_goal                                       # (5)
    for centre in scenario.centres:
        away = p - centre
        rho = math.hypot(*away)
        if rho <= planner.d_safe:                                             # (7)
            force = force + planner.k_rep / rho ** 2 * (1 / rho - 1 / planner.d_safe) \
                * away / rho
    return force


def first_equilibrium_on_the_axis(scenario, planner, x_end):
    """
    Return the first x > start where F_x on the line y = start_y turns from + to -.

    Scanned in 1 cm steps, then bisected.  By the map's symmetry about y = 2, F_y = 0 on that
    line, so this is a zero of the whole force (7a), and stable along x.
    """
    y = scenario.start[1]

    def fx(x):
        return spec_force((x, y), scenario, planner)[0]

    xs = np.arange(scenario.start[0], x_end, 0.01)
    signs = np.array([fx(x) > 0.0 for x in xs])
    k = int(np.argmin(signs))
    assert signs[0] and not signs[k], 'no equilibrium on the axis'
    lo, hi = xs[k - 1], xs[k]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if fx(mid) > 0.0 else (lo, mid)
    return np.array([0.5 * (lo + hi), y])


def body_clearance(positions, centres, radii, robot_radius):
    """
    Return the body's clearance along a polyline: an oracle.

    The smallest distance from the polyline ``positions`` (K, 2) to any obstacle disc
    inflated by the robot radius (negative: the body entered a disc).
    """
    a, b = positions[:-1, None, :], positions[1:, None, :]
    seg = b - a
    length2 = np.maximum(np.sum(seg ** 2, axis=-1), 1e-300)
    t = np.clip(np.sum((centres - a) * seg, axis=-1) / length2, 0.0, 1.0)
    nearest = a + t[..., None] * seg
    return float(np.min(np.linalg.norm(nearest - centres, axis=-1) - radii - robot_radius))


@pytest.mark.parametrize('method,x_end,region', [
    ('tapf', 1.0, (0.0, 1.0)),        # before the O1-O2 gap (centres at x = 1)
    ('i-apf', 2.9, (2.0, 2.8)),       # after the gap, before the collinear O3 (x = 3)
], ids=['tapf_at_the_o1_o2_gap', 'i_apf_before_o3'])
def test_stalls_are_at_a_zero_of_the_total_force(method, x_end, region):
    """
    Check that a stall sits at a zero of the total force (7a): SPEC 8's intended minima.

    The robot times out oscillating, within a step or two, about the point where the force
    (7a) of SPEC's equations vanishes (found above without the code).  A stall for another
    reason (a wrong sign, a cap, an early stop) lands elsewhere or keeps drifting.
    """
    scenario = load_scenario('fixed_local_minima')
    planner, sim = effective_params(scenario, overrides={'method': method})
    result = run('fixed_local_minima', method)
    assert result.outcome[0] == TIMEOUT
    equilibrium = first_equilibrium_on_the_axis(scenario, planner, x_end)
    assert region[0] < equilibrium[0] < region[1], equilibrium
    late = result.trace['position'][-1000:, 0]             # the last third of the run
    distance = np.linalg.norm(late - equilibrium, axis=-1)
    assert distance.max() <= 2 * sim.step, (equilibrium, late[-1], distance.max())
    # a zero of the force, not a slow point: the force is restoring on both sides along x
    for dx, sign in ((-5 * sim.step, 1.0), (5 * sim.step, -1.0)):
        assert sign * spec_force(equilibrium + (dx, 0.0), scenario, planner)[0] > 0.0


def test_ri_apf_reaches_the_goal_on_the_fixed_map_without_touching_an_obstacle():
    scenario = load_scenario('fixed_local_minima')
    planner, sim = effective_params(scenario)
    result = run('fixed_local_minima', 'ri-apf')
    assert result.outcome[0] == SUCCESS
    positions = result.trace['position'][:, 0]
    goal = np.array(scenario.goal)
    assert np.linalg.norm(positions[-1] - goal) <= planner.goal_tolerance + 1e-9
    assert np.all(np.linalg.norm(positions[:-1] - goal, axis=-1) > planner.goal_tolerance)
    centres, radii = scenario.obstacles(1)
    assert body_clearance(positions, centres[0], radii[0], planner.robot_radius) > 0.0
    # the point model moves one step per cycle: the length is the polyline's, and at least
    # the straight line to the goal disc
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=-1)
    assert result.path_length[0] == pytest.approx(steps.sum(), rel=1e-9)
    assert np.all(steps <= sim.step + 1e-12)
    assert result.path_length[0] >= np.linalg.norm(goal - scenario.start[:2]) \
        - planner.goal_tolerance


def test_characterisation_ri_apf_path_length_on_the_fixed_map():
    """
    Check RI-APF's path length on the fixed map against a characterisation band.

    Characterisation, not a paper number: 5.78 m recorded from this run (point model,
    Table 3 parameters, step 0.01 m) at commit f942542 on 2026-12-16.  A change means the
    planner's behaviour changed: look at why before moving the band (REPRODUCTION.md).
    """
    result = run('fixed_local_minima', 'ri-apf')
    assert 5.5 <= result.path_length[0] <= 6.2, result.path_length[0]


@pytest.mark.parametrize('method', ['tapf', 'rt-apf'])
def test_gnron_traps_the_traditional_attraction(method):
    result = run('gnron', method)
    assert result.outcome[0] == TIMEOUT
    assert np.linalg.norm(result.final_position[0] - [5.0, 2.0]) > 0.2
    late = result.trace['position'][-1000:, 0]       # trapped: it stays, it does not crawl
    assert np.ptp(late, axis=0).max() < 0.05, np.ptp(late, axis=0)


def test_ri_apf_reaches_a_goal_among_obstacles():
    scenario = load_scenario('gnron')
    planner, _ = effective_params(scenario)
    result = run('gnron', 'ri-apf')
    assert result.outcome[0] == SUCCESS
    centres, radii = scenario.obstacles(1)
    assert body_clearance(result.trace['position'][:, 0], centres[0], radii[0],
                          planner.robot_radius) > 0.0


def test_long_range_attraction_bounded_while_traditional_grows():
    scenario = load_scenario('long_range')
    planner, _ = effective_params(scenario)
    goal = np.array(scenario.goal)
    distances = np.array([10.0, 50.0, 141.4, 1e3, 1e5])
    positions = goal - distances[:, None] * np.array([np.sqrt(0.5), np.sqrt(0.5)])
    improved = np.linalg.norm(fields.improved_attractive_force(
        positions, goal, planner.k_att, fields.sigma_random_map, planner.sigma_lambda), axis=-1)
    traditional = np.linalg.norm(
        fields.traditional_attractive_force(positions, goal, planner.k_att), axis=-1)
    bound = planner.k_att * planner.sigma_lambda[0]
    assert np.all(improved <= bound)
    assert improved[-1] == pytest.approx(bound, rel=1e-4)
    np.testing.assert_allclose(traditional, planner.k_att * distances, rtol=1e-9)
    assert traditional[-1] > 1000 * bound


def test_long_range_bounded_attraction_keeps_farther_from_the_obstacles_near_the_start():
    """
    Check that the bounded attraction keeps farther from the obstacles (Sec. 3.2, Fig. 6).

    Far from the goal the traditional attraction k_att d (42 at the start) drives the robot
    closer to the obstacles near the start than the bounded improved one (<= k_att l1 = 30).
    Every run stays out of the obstacles; RI-APF reaches the goal.
    """
    scenario = load_scenario('long_range')
    centres, radii = scenario.obstacles(1)
    clearance = {}
    for method in ('tapf', 'rt-apf', 'ri-apf'):
        planner, _ = effective_params(scenario, overrides={'method': method})
        result = run('long_range', method)
        clearance[method] = body_clearance(result.trace['position'][:, 0], centres[0],
                                           radii[0], planner.robot_radius)
        assert clearance[method] > 0.0, (method, clearance[method])
        trace = result.trace['attractive'][:, 0]
        if method == 'ri-apf':
            assert result.outcome[0] == SUCCESS
            assert trace.max() <= 0.3 * 100.0
        else:
            assert trace.max() == pytest.approx(0.3 * np.hypot(100, 100), rel=1e-3)
    assert clearance['ri-apf'] > clearance['tapf'], clearance


def test_unicycle_model_reaches_the_goal_on_the_fixed_map():
    result = run('fixed_local_minima', 'ri-apf', model='unicycle')
    assert result.outcome[0] == SUCCESS
    commands = result.trace['command'][:, 0]
    assert np.all(commands[:, 0] <= 0.22) and np.all(np.abs(commands[:, 1]) <= 2.84)

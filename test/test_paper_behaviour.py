"""The paper's qualitative results with SPEC's defaults, point model (SPEC 8 and 9)."""

import numpy as np
import pytest

from ripf_nav.core import fields
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario
from ripf_nav.core.simulate import COLLISION, SUCCESS, TIMEOUT, simulate


def run(scenario_name, method, **overrides):
    scenario = load_scenario(scenario_name)
    planner, sim = effective_params(scenario, overrides={'method': method, **overrides})
    centres, radii = scenario.obstacles(1)
    return simulate(np.array([scenario.start]), np.array([scenario.goal]), centres, radii,
                    planner, sim, record=True)


def test_tapf_stalls_in_the_o1_o2_gap():
    result = run('fixed_local_minima', 'tapf')
    assert result.outcome[0] == TIMEOUT
    assert result.final_position[0, 0] == pytest.approx(0.60, abs=0.1)
    assert result.final_position[0, 1] == pytest.approx(2.0, abs=0.05)


def test_i_apf_stalls_before_o3():
    result = run('fixed_local_minima', 'i-apf')
    assert result.outcome[0] == TIMEOUT
    assert result.final_position[0, 0] == pytest.approx(2.18, abs=0.1)


def test_ri_apf_reaches_the_goal_on_the_fixed_map():
    result = run('fixed_local_minima', 'ri-apf')
    assert result.outcome[0] == SUCCESS
    assert 5.5 <= result.path_length[0] <= 6.2
    assert result.min_clearance[0] > 0.0
    assert np.linalg.norm(result.final_position[0] - [5.0, 2.0]) <= 0.05 + 1e-9


@pytest.mark.parametrize('method', ['tapf', 'rt-apf'])
def test_gnron_traps_the_traditional_attraction(method):
    result = run('gnron', method)
    assert result.outcome[0] == TIMEOUT
    assert np.linalg.norm(result.final_position[0] - [5.0, 2.0]) > 0.2


def test_ri_apf_reaches_a_goal_among_obstacles():
    result = run('gnron', 'ri-apf')
    assert result.outcome[0] == SUCCESS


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


def test_long_range_runs_end_in_an_event():
    for method in ('tapf', 'rt-apf', 'ri-apf'):
        result = run('long_range', method)
        assert result.outcome[0] in (SUCCESS, COLLISION, TIMEOUT)
        trace = result.trace['attractive'][:, 0]
        if method == 'ri-apf':
            assert trace.max() <= 0.3 * 100.0
        else:
            assert trace.max() == pytest.approx(0.3 * np.hypot(100, 100), rel=1e-3)


def test_unicycle_model_reaches_the_goal_on_the_fixed_map():
    result = run('fixed_local_minima', 'ri-apf', model='unicycle')
    assert result.outcome[0] == SUCCESS
    commands = result.trace['command'][:, 0]
    assert np.all(commands[:, 0] <= 0.22) and np.all(np.abs(commands[:, 1]) <= 2.84)

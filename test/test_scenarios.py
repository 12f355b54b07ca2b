"""Scenario files: every shipped one loads; bad files are rejected naming field and value."""

from helpers import run_cli
import numpy as np
import pytest
from ripf_nav.core.simulation.scenarios import (parse_scenario, random_obstacles, RandomMapSpec,
                                                ScenarioError)
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario, shipped_scenarios

SHIPPED = ('fixed_local_minima', 'random_dense', 'gnron', 'long_range')


def test_shipped_scenarios_present_and_valid():
    assert set(SHIPPED) <= set(shipped_scenarios())
    for name in shipped_scenarios():
        scenario = load_scenario(name)
        assert scenario.name == name
        effective_params(scenario)   # every override passes the schema


def test_fixed_local_minima_matches_the_paper():
    scenario = load_scenario('fixed_local_minima')
    assert scenario.start[:2] == (0.0, 2.0) and scenario.goal == (5.0, 2.0)
    np.testing.assert_array_equal(scenario.centres, [[1, 2.8], [1, 1.2], [3, 2], [5.5, 2.5],
                                                     [5.5, 1.5]])
    planner, _ = effective_params(scenario)
    assert (planner.k_att, planner.k_rep, planner.d_safe) == (3.0, 100.0, 1.0)
    assert planner.sigma_lambda == (3.0, 1.0, 5.0)


def test_random_dense_has_table_1_parameters():
    scenario = load_scenario('random_dense')
    planner, sim = effective_params(scenario)
    assert (planner.k_att, planner.k_rep, planner.d_safe) == (0.3, 1e4, 20.0)
    assert planner.sigma == 'random_map' and planner.sigma_lambda == (100.0, 1.0, 5.0)
    assert sim.max_cycles == 3000 and planner.v_max == 1.0
    centres, radii = scenario.obstacles(5, seed=0)
    assert centres.shape == (5, 30, 2) and radii.shape == (5, 30)


def test_random_maps_are_seeded_and_keep_clear_of_the_start():
    spec = RandomMapSpec(count=30, radius=(2.0, 6.0), region=(0, 120, 0, 120),
                         start_clearance=1.0)
    a = random_obstacles(spec, np.zeros(2), 50, np.random.default_rng(7))
    b = random_obstacles(spec, np.zeros(2), 50, np.random.default_rng(7))
    np.testing.assert_array_equal(a[0], b[0])
    centres, radii = a
    assert np.all(np.linalg.norm(centres, axis=-1) > radii + 1.0)
    assert np.all((centres >= 0) & (centres <= 120))
    assert np.all((radii >= 2.0) & (radii <= 6.0))


BASE = {'name': 'x', 'start': {'x': 0, 'y': 0}, 'goal': {'x': 1, 'y': 1}}


@pytest.mark.parametrize('patch,message', [
    ({'obstacles': [{'x': 1, 'y': 1, 'radius': -0.5}]}, 'obstacles[0].radius = -0.5'),
    ({'obstacles': [{'x': 1, 'y': 1, 'radius': 0}]}, 'obstacles[0].radius = 0'),
    ({'obstacles': [{'x': 'a', 'y': 1, 'radius': 1}]}, "obstacles[0].x = 'a'"),
    ({'goal': {'x': 1}}, 'goal.y: missing'),
    ({'start': {'x': float('nan'), 'y': 0}}, 'start.x = nan'),
    ({'bounds': [5, 1, 0, 1]}, 'bounds = [5.0, 1.0, 0.0, 1.0]'),
    ({'random': {'count': -3, 'radius': 1, 'size': [10, 10]}}, 'random.count = -3'),
    ({'limits': {'v_max': -1}}, 'limits.v_max = -1'),
    ({'colour': 'red'}, 'colour: unknown field'),
])
def test_bad_scenarios_name_the_field_and_value(patch, message):
    with pytest.raises(ScenarioError, match=message.replace('[', r'\[').replace(']', r'\]')):
        parse_scenario({**BASE, **patch}, 'bad.yaml')


def test_bad_override_in_scenario_params_names_it():
    scenario = parse_scenario({**BASE, 'params': {'k_att': -1}}, 'bad.yaml')
    with pytest.raises(ValueError, match=r'k_att = -1.0'):
        effective_params(scenario)
    scenario = parse_scenario({**BASE, 'params': {'gain': 1}}, 'bad.yaml')
    with pytest.raises(ValueError, match="unknown parameter 'gain'"):
        effective_params(scenario)


@pytest.mark.parametrize('content,message', [
    ('name: x\nstart: {x: 0, y: 0}\ngoal: {x: 1, y: 1}\n'
     'obstacles:\n  - {x: 1, y: 1, radius: -2}\n',
     'obstacles[0].radius = -2.0: must be > 0'),
    ('name: x\nstart: [0, 0\n', 'not valid YAML'),
    ('- just\n- a list\n', 'expected a mapping at the top level'),
])
def test_cli_exits_2_on_a_bad_scenario_file(tmp_path, content, message):
    path = tmp_path / 'bad.yaml'
    path.write_text(content)
    result = run_cli('plan', '--scenario', path)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr
    assert 'Traceback' not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_cli_exits_2_on_unknown_scenario_name():
    result = run_cli('plan', '--scenario', 'no_such_map')
    assert result.returncode == 2
    assert "'no_such_map'" in result.stderr and 'fixed_local_minima' in result.stderr

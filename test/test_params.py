"""The parameter schema: shipped YAML equals the defaults; bad values are named."""

import dataclasses
import math

import pytest
import yaml

from ripf_nav.io.config import load_parameter_file, parse_set_options, effective_params
from ripf_nav.core.params import PlannerParams, SimulationParams
from ripf_nav.io.resources import config_path
from ripf_nav.core.schema import ParameterError, as_dict


def test_planner_yaml_is_table_3_and_the_schema_defaults():
    values = load_parameter_file(config_path('planner.yaml'))
    assert set(values) == {f.name for f in dataclasses.fields(PlannerParams)}
    assert PlannerParams(**values) == PlannerParams()
    assert values['alpha_max'] == pytest.approx(math.pi / 12)


def test_every_shipped_yaml_loads_through_the_schema():
    for path in config_path().rglob('*.yaml'):
        data = yaml.safe_load(path.read_text())
        if 'ros__parameters' in str(data):
            for node in data.values():
                PlannerParams(**node['ros__parameters'])


def test_every_field_has_a_description_and_bounds():
    for cls in (PlannerParams, SimulationParams):
        for fld in dataclasses.fields(cls):
            assert fld.metadata['description'], fld.name
            if isinstance(fld.default, (int, float, tuple)) and not isinstance(fld.default, bool):
                assert fld.metadata['low'] is not None and fld.metadata['high'] is not None


@pytest.mark.parametrize('name,value,message', [
    ('k_att', -1.0, 'k_att = -1.0: must be within'),
    ('method', 'apf', "method = 'apf': must be one of"),
    ('sigma_lambda', (1.0, 2.0), 'sigma_lambda = [1.0, 2.0]: expected 3 numbers'),
    ('d_safe', float('nan'), 'd_safe = nan: must be finite'),
    ('enable_stamped_cmd_vel', 'yes', "enable_stamped_cmd_vel = 'yes': expected true or false"),
    ('workspace_bounds', (1.0, 0.0, 0.0, 1.0), 'workspace_bounds = [1.0, 0.0, 0.0, 1.0]'),
    ('stall_window', 2.5, 'stall_window = 2.5: expected an integer'),
])
def test_bad_values_raise_naming_field_and_value(name, value, message):
    with pytest.raises(ParameterError, match=message.replace('[', r'\[').replace(']', r'\]')):
        PlannerParams(**{name: value})


def test_set_options_parse_yaml_and_take_precedence(tmp_path):
    assert parse_set_options(['k_att=2', 'max_accel=[1, 2]', 'method=tapf']) == {
        'k_att': 2, 'max_accel': [1, 2], 'method': 'tapf'}
    with pytest.raises(ParameterError, match='expected NAME=VALUE'):
        parse_set_options(['k_att'])
    params_file = tmp_path / 'p.yaml'
    params_file.write_text('/**:\n  ros__parameters:\n    k_att: 4.0\n    k_rep: 50.0\n')
    planner, sim = effective_params(None, str(params_file), {'k_att': 5.0, 'step': 0.02})
    assert (planner.k_att, planner.k_rep, sim.step) == (5.0, 50.0, 0.02)


def test_parameter_file_errors_are_specific(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('ripf_planner:\n  ros__parameters:\n    k_att: -3\n')
    with pytest.raises(ParameterError, match='k_att = -3.0'):
        effective_params(None, str(bad))
    bad.write_text('other_node:\n  ros__parameters:\n    k_att: 3\n')
    with pytest.raises(ParameterError, match='no "ripf_planner: ros__parameters:"'):
        effective_params(None, str(bad))


def test_as_dict_round_trips():
    params = PlannerParams(method='tapf', max_accel=(0.1, 0.2))
    assert PlannerParams(**as_dict(params)) == params

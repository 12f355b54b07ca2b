"""The parameter schema: shipped YAML equals the defaults; bad values are named."""

import dataclasses
import math
from pathlib import Path
import re

import pytest
from ripf_nav.core.params import PlannerParams, SimulationParams
from ripf_nav.core.schema import as_dict, ParameterError
from ripf_nav.io.config import effective_params, load_parameter_file, parse_set_options
from ripf_nav.io.resources import config_path
from ripf_nav.io.scenarios import load_scenario, shipped_scenarios
from ripf_nav.io.sweep_spec import load_sweep_spec
import yaml


def test_planner_yaml_is_table_3_and_the_schema_defaults():
    values = load_parameter_file(config_path('planner.yaml'))
    assert set(values) == {f.name for f in dataclasses.fields(PlannerParams)}
    assert PlannerParams(**values) == PlannerParams()
    assert values['alpha_max'] == pytest.approx(math.pi / 12)


def validate_sweep(path):
    """
    Validate a sweep spec (INTERFACES.md, Files) through the schema, without running it.

    :func:`ripf_nav.io.sweep_spec.load_sweep_spec` puts every method and grid point, with its
    ``set`` overrides, through the schema over its scenario's parameters.
    """
    spec = load_sweep_spec(str(path))
    assert spec.tasks(), path


def validate_shipped_yaml(path):
    """
    Load one file of ``config/`` through the schema, by what it is; return its kind.

    Raises ParameterError or ScenarioError (both ValueError) for an unknown name or a value out
    of range, and for a file of no known kind (so that a new file cannot skip validation).
    """
    kind = Path(path).parent.name
    if kind == 'scenarios':                     # limits and params over the defaults
        effective_params(load_scenario(str(path)))
    elif kind == 'sweeps':
        validate_sweep(path)
    elif kind == 'config':                      # a ros__parameters file (planner.yaml)
        values = load_parameter_file(str(path))
        effective_params(None, str(path))       # unknown names raise here
        PlannerParams(**values)
    else:
        raise ParameterError(f'{path}: a YAML file of no known kind')
    return kind


def shipped_yaml():
    return sorted(config_path().rglob('*.yaml'))


def test_every_shipped_yaml_loads_through_the_schema():
    files = shipped_yaml()
    kinds = {path.relative_to(config_path()).as_posix(): validate_shipped_yaml(path)
             for path in files}
    assert kinds['planner.yaml'] == 'config'
    assert {Path(name).stem for name, kind in kinds.items() if kind == 'scenarios'} == \
        set(shipped_scenarios()) and len(shipped_scenarios()) >= 4, kinds
    assert {name for name, kind in kinds.items() if kind == 'sweeps'} >= {
        'sweeps/table2_gains.yaml', 'sweeps/alpha_max_sensitivity.yaml'}, kinds


@pytest.mark.parametrize('edit,message', [
    ({'k_att': -3.0}, 'k_att = -3.0: must be within'),
    ({'k_atr': 3.0}, "unknown parameter 'k_atr'"),
    ({'max_cycles': 0}, 'max_cycles = 0: must be within'),
], ids=['out_of_range', 'unknown_name', 'simulation_out_of_range'])
def test_a_broken_copy_of_each_shipped_yaml_is_rejected(tmp_path, edit, message):
    """
    Check that the validator above can fail on every shipped file.

    Every shipped file, with one bad value added (in its ``params`` block for scenarios, its
    ``set`` for sweeps, its ``ros__parameters`` for parameter files), raises naming the value.
    """
    broken_count = 0
    for path in shipped_yaml():
        data = yaml.safe_load(path.read_text())
        kind = path.parent.name
        if kind == 'config' and 'max_cycles' in edit:
            continue                            # not a node parameter: no such file field
        if kind == 'scenarios':
            data['params'] = {**(data.get('params') or {}), **edit}
        elif kind == 'sweeps':
            data['set'] = {**(data.get('set') or {}), **edit}
        else:
            for block in data.values():
                block['ros__parameters'].update(edit)
        copy = tmp_path / kind / path.name
        copy.parent.mkdir(exist_ok=True)
        copy.write_text(yaml.safe_dump(data))
        with pytest.raises(ValueError, match=re.escape(message)):
            validate_shipped_yaml(copy)
        broken_count += 1
    assert broken_count >= 4


def test_a_broken_sweep_spec_is_rejected(tmp_path):
    """
    Check that the validator rejects synthetic broken sweep specs.

    Beside the shipped specs (config/sweeps/), synthetic ones: a grid value out of range, a
    grid name the schema does not know, an unknown method, an unknown field.
    """
    sweeps = tmp_path / 'sweeps'
    sweeps.mkdir()
    good = {'scenario': 'random_dense', 'model': 'point', 'methods': ['tapf', 'ri-apf'],
            'trials': 2, 'seeds': 2, 'grid': {'k_att': [0.3, 0.6], 'alpha_max': [0.1, 0.2]},
            'set': {'max_cycles': 100}}
    (sweeps / 'good.yaml').write_text(yaml.safe_dump(good))
    assert validate_shipped_yaml(sweeps / 'good.yaml') == 'sweeps'
    for edit, message in (({'grid': {'k_att': [0.3, -1.0]}}, 'k_att = -1.0: must be within'),
                          ({'grid': {'k_rpe': [1.0]}}, "unknown parameter 'k_rpe'"),
                          ({'methods': ['apf']}, "method = 'apf': must be one of"),
                          ({'grids': {}}, "unknown field 'grids'")):
        (sweeps / 'bad.yaml').write_text(yaml.safe_dump({**good, **edit}))
        with pytest.raises(ParameterError, match=re.escape(message)):
            validate_shipped_yaml(sweeps / 'bad.yaml')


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

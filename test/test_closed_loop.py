"""``ripf-nav plan --model dynamics``: planner -> adaptive controller -> uncertain dynamics."""

import json
import math

from helpers import run_cli
import pytest
from ripf_nav.io.resources import config_path
import yaml

DYNAMICS_FIELDS = {'rms_e1', 'rms_e2', 'max_abs_torque_nm', 'g_hat', 'b_hat',
                   'lyapunov_bound_held'}


def scenario_with_start_yaw(tmp_path, yaw):
    data = yaml.safe_load(config_path('scenarios', 'fixed_local_minima.yaml').read_text())
    data['start']['yaw'] = yaw
    path = tmp_path / 'fixed_yaw.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize('yaw', [0.0, math.pi], ids=['along-path', 'facing-away'])
def test_ri_apf_reaches_the_goal_through_the_dynamics(tmp_path, yaw):
    scenario = scenario_with_start_yaw(tmp_path, yaw)
    result = run_cli('plan', '--scenario', scenario, '--model', 'dynamics', '--json')
    assert result.returncode == 0, result.stderr
    (row,) = json.loads(result.stdout)
    assert DYNAMICS_FIELDS <= set(row)
    assert row['model'] == 'dynamics' and row['controller'] == 'adaptive'
    assert row['outcome'] == 'success'
    assert row['lyapunov_bound_held'] is True
    assert row['min_clearance_m'] > 0.0
    assert 0.0 < row['max_abs_torque_nm'] <= 1.4        # XL430 stall torque
    assert row['rms_e1'] < 0.05 and row['rms_e2'] < 0.2
    assert all(math.isfinite(v) for v in row['g_hat'] + row['b_hat'])


def test_controller_baselines_and_signal_plot(tmp_path):
    rows = {}
    for mode in ('adaptive', 'fixed', 'oracle'):
        # one signal plot shows the figure (the same code draws every mode's, ~3 s each)
        plot = ['--plot', tmp_path / f'{mode}.png'] if mode == 'adaptive' else []
        result = run_cli('plan', '--model', 'dynamics', '--controller', mode, '--json', *plot)
        assert result.returncode == 0, result.stderr
        rows[mode] = json.loads(result.stdout)[0]
    assert (tmp_path / 'adaptive-signals.png').stat().st_size > 20_000
    assert not list(tmp_path.glob('fixed*')) and not list(tmp_path.glob('oracle*'))
    assert rows['adaptive']['outcome'] == 'success'
    # adaptation off: the estimates stay where they started
    assert rows['fixed']['b_hat'] == [0.0, 0.0]
    assert rows['adaptive']['b_hat'][0] > 0.0

"""``ripf-nav plan`` as a user runs it: JSON shape, overrides, plots, exit codes."""

import json

from helpers import run_cli
import pytest

PLAN_FIELDS = {'method', 'model', 'outcome', 'path_length_m', 'cycles', 'final_position',
               'min_clearance_m'}
# Control cycles for a run: ri-apf and ri-apf-plus reach the fixed map's goal in 579 and 569;
# tapf, rt-apf and i-apf are trapped by cycle ~100 and sat out the default 3,000 (9,000 of the
# 10,150 cycles of '--method all', 16 CPU-s of its 18).
MAX_CYCLES = 'max_cycles=1000'


def test_plan_json_all_methods_on_the_fixed_map(tmp_path):
    plot = tmp_path / 'fig9.png'
    result = run_cli('plan', '--scenario', 'fixed_local_minima', '--method', 'all', '--json',
                     '--set', MAX_CYCLES, '--plot', plot)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert [row['method'] for row in report] == ['tapf', 'rt-apf', 'ri-apf', 'i-apf',
                                                 'ri-apf-plus']
    for row in report:
        assert PLAN_FIELDS <= set(row)
        assert row['outcome'] in ('success', 'collision', 'timeout')
        assert row['cycles'] <= 1000
    by_method = {row['method']: row for row in report}
    assert by_method['ri-apf']['outcome'] == 'success'
    assert by_method['tapf']['outcome'] == 'timeout'
    assert by_method['ri-apf-plus']['outcome'] == 'success'
    assert plot.stat().st_size > 10_000 and plot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'ri-apf' in result.stderr      # human text goes to stderr with --json


def test_plan_set_changes_the_outcome():
    result = run_cli('plan', '--method', 'ri-apf', '--set', MAX_CYCLES, '--json')
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)[0]['outcome'] == 'success'
    result = run_cli('plan', '--method', 'ri-apf', '--set', 'k_att=0.0', '--set', MAX_CYCLES,
                     '--json')
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)[0]['outcome'] == 'timeout'


def test_plan_params_file(tmp_path):
    params = tmp_path / 'p.yaml'
    params.write_text('ripf_planner:\n  ros__parameters:\n    method: tapf\n    k_att: 100.0\n')
    result = run_cli('plan', '--method', 'tapf', '--params', params, '--set', MAX_CYCLES,
                     '--json')
    assert result.returncode == 0, result.stderr
    # pushed through the gap (to x = 2.44 by cycle 1000 as by 3000); k_att = 3: x = 0.60
    assert json.loads(result.stdout)[0]['final_position'][0] > 0.7


@pytest.mark.parametrize('args,message', [
    (['--method', 'apf'], "--method 'apf'"),
    (['--set', 'k_rep=-5'], 'k_rep = -5.0'),
    (['--set', 'nonsense=1'], "unknown parameter 'nonsense'"),
    (['--params', '/no/such/file.yaml'], 'cannot read'),
])
def test_plan_bad_input_exits_2_with_one_line(args, message):
    result = run_cli('plan', *args)
    assert result.returncode == 2
    assert message in result.stderr
    assert 'Traceback' not in result.stderr


def test_version_matches_package_xml():
    import re
    from helpers import REPO
    import ripf_nav
    xml_version = re.search(r'<version>([^<]+)</version>',
                            (REPO / 'package.xml').read_text()).group(1)
    assert ripf_nav.__version__ == xml_version
    result = run_cli('--version')
    assert result.stdout.strip() == f'ripf-nav {xml_version}'


def test_importing_the_report_modules_keeps_the_users_backend():
    """Importing a figure module neither selects a backend nor loads pyplot."""
    import os
    import subprocess
    import sys
    code = ('import sys, matplotlib, ripf_nav.report.plotting, ripf_nav.report.reproduce; '
            'print(matplotlib.rcParams["backend"], "matplotlib.pyplot" in sys.modules)')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            env=dict(os.environ, MPLBACKEND='svg'), timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ['svg', 'False'], result.stdout

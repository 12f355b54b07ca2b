"""
The goals benchmark among people: its cells are ``ripf-nav bench`` rows, checked as issue 18 says.

The oracle for the rows is the CLI itself, run on the same configuration; the thresholds are
checked on rows built at and just past each one.  No timing is asserted.
"""

import json

from benchmarks.people_goals import goal_checks, main, scenario_cells, summary
from ripf_nav.cli.main import main as cli_main


def _row(success=100, moving=0, standing=0, median=40.0):
    return {'success': success, 'collision_moving': moving, 'collision_stationary': standing,
            'time_to_goal_median_s': median}


def test_each_goal_holds_at_its_threshold_and_fails_just_past_it():
    reference = _row(median=32.0)
    assert all(goal_checks(_row(95, 0, 1, 40.0), 100, reference).values())
    assert not goal_checks(_row(94), 100)['success']
    assert not goal_checks(_row(standing=2), 100)['standing']
    assert not goal_checks(_row(moving=1), 100)['no_collision_moving']
    assert not goal_checks(_row(median=40.01), 100, reference)['time_ratio']
    assert not goal_checks(_row(median=40.0013), 100, reference)['time_ratio']   # 1.25004
    # no success on either side: no median, the time goal cannot be shown
    assert not goal_checks(_row(0, median=None), 100, reference)['time_ratio']
    assert not goal_checks(_row(), 100, _row(median=None))['time_ratio']
    assert 'time_ratio' not in goal_checks(_row(), 100)


def test_the_cells_are_the_bench_rows_of_each_configuration(capsys):
    overrides = {'max_cycles': 100}
    cells = scenario_cells('crossing', ['ri-apf'], 1, [0], 1, overrides)
    deployment, unicycle = cells
    assert (deployment['configuration'], unicycle['configuration']) == (
        'deployment', 'markers_unicycle')
    for cell, model, obstacles in ((deployment, 'dynamics', 'scan'),
                                   (unicycle, 'unicycle', 'markers')):
        assert cli_main(['bench', '--scenario', 'crossing', '--model', model, '--obstacles',
                         obstacles, '--trials', '1', '--method', 'ri-apf', '--set',
                         'max_cycles=100', '--json']) == 0
        (row,) = json.loads(capsys.readouterr().out)['results']
        assert cell['row'] == row
    # 100 cycles (5 s) are too few for crossing: every trial a timeout, no median to compare
    assert deployment['row']['timeout'] == 1
    assert deployment['time_ratio'] is None and deployment['motion_median_s'] is None
    assert deployment['goals'] == {'no_collision_moving': True, 'success': False,
                                   'standing': True, 'time_ratio': False}
    totals = summary(cells)
    assert totals['deployment']['success'] == {'met': 0, 'checked': 1,
                                               'missed': ['crossing ri-apf seed 0']}
    assert totals['markers_unicycle']['no_collision_moving']['met'] == 1


def test_bad_arguments_are_refused_in_one_line(capsys):
    for argv in (['--scenarios', 'random_dense'], ['--seeds', 'a'], ['--trials', '0'],
                 ['--set', 'max_decel=0']):
        try:
            main(argv)
        except SystemExit as stop:
            assert stop.code == 2
        else:
            raise AssertionError(f'{argv} was accepted')
        message = capsys.readouterr().err.strip().splitlines()[-1]
        assert 'error:' in message, message

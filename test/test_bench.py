"""
Tests of ``ripf-nav bench`` and of reproduce's helpers.

``ripf-nav bench``: JSON shape and consistency, same maps for every method, the batched kernel
against ``simulate``, worker processes, statistics, bad input; and reproduce's helpers.
"""

import dataclasses
import json
import math
import os
import statistics
import subprocess
import sys

from helpers import REPO, run_cli
import numpy as np
import pytest
from ripf_nav.core.simulation import bench_runs, monte_carlo, trial_stats
from ripf_nav.core.simulation.offline_loop import COLLISION, simulate, SUCCESS, TIMEOUT
from ripf_nav.core.simulation.scenarios import parse_scenario
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario
import yaml

RESULT_FIELDS = {'method', 'success', 'collision', 'timeout', 'path_length_mean_m',
                 'path_length_std_m', 'paper'}
#: Shorter runs than Table 2's (step 0.3 m, 700 cycles) that still see every outcome kind.
QUICK = {'step': 0.3, 'max_cycles': 700}

# The paper's tables as /work/shared/paper/paper.txt (the article's text) has them, quoted
# verbatim: the extraction runs each row's cells together, so every quote is followed by its
# cells as read, and a test checks that the cells joined give the quote back.
#: Table 2, paper.txt lines 263-265 (header line 262: Method, Number of Successes, Number of
#: Collisions and Timeouts, Average and Standard Deviation of Path Lengths for Successful Cases
#: (Meters)); line 192: 100 comparative simulations.
PAPER_TABLE2_TEXT = {'tapf': 'TAPF3070149.424.91', 'rt-apf': 'RT-APF4456158.965.92',
                     'ri-apf': 'RI-APF919156.245.66'}
PAPER_TABLE2_CELLS = {'tapf': ('TAPF', '30', '70', '149.42', '4.91'),
                      'rt-apf': ('RT-APF', '44', '56', '158.96', '5.92'),
                      'ri-apf': ('RI-APF', '91', '9', '156.24', '5.66')}
#: Table 1, paper.txt lines 258-259 ("Parameter k att k rep d α max" / "Value0.310,00020 π 12"):
#: k_att, k_rep, d*, alpha_max = π / 12; line 190: λ1 = 100, λ2 = 1, λ3 = 5.
PAPER_TABLE1_TEXT = 'Value0.310,00020 π 12'
PAPER_TABLE1_CELLS = ('Value', '0.3', '10,000', '20', ' π 12')
#: Table 3, paper.txt lines 268-269 ("Parameter k att k rep d α max λ 1 λ 2 λ 3" /
#: "Value31001 π 12 315"): k_att, k_rep, d*, alpha_max = π / 12, λ1, λ2, λ3.
PAPER_TABLE3_TEXT = 'Value31001 π 12 315'
PAPER_TABLE3_CELLS = ('Value', '3', '100', '1', ' π 12 ', '3', '1', '5')


@pytest.fixture(scope='module')
def bench_json():
    result = run_cli('bench', '--trials', 10, '--seed', 3, '--method', 'all', '--per-trial',
                     '--json', *sum((['--set', f'{k}={v}'] for k, v in QUICK.items()), []))
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout), result.stderr


def test_bench_json_shape_and_paper_numbers(bench_json):
    report, stderr = bench_json
    assert {'scenario', 'trials', 'seed', 'model', 'results'} <= set(report)
    assert (report['scenario'], report['trials'], report['seed'], report['model']) == \
        ('random_dense', 10, 3, 'point')
    assert [row['method'] for row in report['results']] == ['tapf', 'rt-apf', 'ri-apf', 'i-apf',
                                                            'ri-apf-plus']
    for row in report['results']:
        assert RESULT_FIELDS <= set(row)
        if row['method'] in ('i-apf', 'ri-apf-plus'):
            assert row['paper'] is None          # Table 2 has no I-APF or RI-APF+ row
        else:                                    # the paper's numbers, not the constant
            _, successes, _, mean, std = PAPER_TABLE2_CELLS[row['method']]
            assert row['paper'] == {'success': int(successes), 'path_length_mean_m': float(mean),
                                    'path_length_std_m': float(std)}
    assert 'tapf' in stderr and 'paper' in stderr  # the human table went to stderr


def test_table_2_is_the_papers():
    """trial_stats' Table 2 (what bench and reproduce print beside their runs) = the text's."""
    for method, text in PAPER_TABLE2_TEXT.items():
        cells = PAPER_TABLE2_CELLS[method]
        assert ''.join(cells) == text
        _, successes, failures, mean, std = cells
        assert int(successes) + int(failures) == 100 == trial_stats.PAPER_TRIALS
        assert trial_stats.PAPER_TABLE2[method] == {
            'success': int(successes), 'path_length_mean_m': float(mean),
            'path_length_std_m': float(std)}
    assert set(trial_stats.PAPER_TABLE2) == set(PAPER_TABLE2_TEXT)
    assert trial_stats.PAPER_SCENARIO == 'random_dense'


def test_tables_1_and_3_are_the_shipped_parameters():
    """
    Table 3 = config/planner.yaml, the schema's defaults and fixed_local_minima's parameters.

    Table 1 (with Sec. 4.1's lambda and 3000 cycles, paper.txt lines 190 and 193) =
    random_dense's.
    """
    assert ''.join(PAPER_TABLE3_CELLS) == PAPER_TABLE3_TEXT
    assert ''.join(PAPER_TABLE1_CELLS) == PAPER_TABLE1_TEXT
    _, k_att, k_rep, d_safe, _, *lam = PAPER_TABLE3_CELLS
    table3 = {'k_att': float(k_att), 'k_rep': float(k_rep), 'd_safe': float(d_safe),
              'alpha_max': math.pi / 12, 'sigma_lambda': tuple(map(float, lam))}
    _, k_att, k_rep, d_safe, _ = PAPER_TABLE1_CELLS
    table1 = {'k_att': float(k_att), 'k_rep': float(k_rep.replace(',', '')),
              'd_safe': float(d_safe), 'alpha_max': math.pi / 12,
              'sigma_lambda': (100.0, 1.0, 5.0)}
    listed = yaml.safe_load((REPO / 'config' / 'planner.yaml').read_text())
    listed = listed['ripf_planner']['ros__parameters']
    from ripf_nav.core.params import PlannerParams
    defaults = PlannerParams()
    fixed = effective_params(load_scenario('fixed_local_minima'), None, {})[0]
    dense, dense_sim = effective_params(load_scenario('random_dense'), None, {})
    for name, value in table3.items():
        for where, got in (('planner.yaml', listed[name]), ('defaults', getattr(defaults, name)),
                           ('fixed_local_minima', getattr(fixed, name))):
            got = tuple(got) if name == 'sigma_lambda' else got
            assert got == pytest.approx(value, rel=1e-15), (where, name, got)
    for name, value in table1.items():
        got = getattr(dense, name)
        assert got == pytest.approx(value, rel=1e-15), ('random_dense', name, got)
    assert (fixed.sigma, dense.sigma, dense_sim.max_cycles) == ('fixed_map', 'random_map', 3000)


def test_counts_add_up_and_statistics_are_over_successes(bench_json):
    report, _ = bench_json
    for row in report['results']:
        assert row['success'] + row['collision'] + row['timeout'] == report['trials']
        trials = row['per_trial']
        assert [t['map'] for t in trials] == list(range(report['trials']))
        counts = {k: sum(t['outcome'] == k for t in trials)
                  for k in ('success', 'collision', 'timeout')}
        assert counts == {k: row[k] for k in counts}
        lengths = [t['path_length_m'] for t in trials if t['outcome'] == 'success']
        if lengths:
            assert row['path_length_mean_m'] == pytest.approx(statistics.mean(lengths),
                                                              abs=1e-6)
        else:
            assert row['path_length_mean_m'] is None
        if len(lengths) > 1:
            assert row['path_length_std_m'] == pytest.approx(statistics.stdev(lengths),
                                                             abs=1e-6)
        else:
            assert row['path_length_std_m'] is None
        for t in trials:
            if t['outcome'] == 'timeout':
                assert t['cycles'] == QUICK['max_cycles']
    # the run saw more than one kind of outcome, so the checks above mean something
    assert len({t['outcome'] for row in report['results'] for t in row['per_trial']}) >= 2


def test_every_method_ran_on_the_same_maps(bench_json):
    report, _ = bench_json
    digests = {row['maps_sha256'] for row in report['results']}
    assert len(digests) == 1
    scenario = load_scenario('random_dense')
    centres, radii = scenario.obstacles(report['trials'], report['seed'])
    assert digests == {trial_stats.maps_digest(centres, radii)}


def test_maps_without_a_path_are_counted_apart_and_nobody_succeeds_on_them():
    result = run_cli('bench', '--trials', 100, '--seed', 0, '--method', 'tapf,ri-apf-plus',
                     '--json', *sum((['--set', f'{k}={v}'] for k, v in QUICK.items()), []))
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    no_path = report['no_path']
    assert set(no_path) == {'maps_with_path', 'goal_covered', 'start_covered', 'separated'}
    assert sum(no_path.values()) == 100
    # oracle for the goal covered by one disc: the tolerance disc inside a grown obstacle
    scenario = load_scenario('random_dense')
    planner = effective_params(scenario, None, {})[0]
    centres, radii = scenario.obstacles(100, 0)
    depth = radii + planner.robot_radius - np.linalg.norm(centres - scenario.goal, axis=-1)
    covered = int((depth > planner.goal_tolerance).any(-1).sum())
    assert covered > 0                               # seed 0 has such maps: the test bites
    assert no_path['goal_covered'] >= covered
    for row in report['results']:
        # the simulator's collision check is independent of reachability: a success on a
        # map without a path would be a missed collision
        assert row['success_where_path'] == row['success'], row
    assert f"maps without a path: {100 - no_path['maps_with_path']} of 100" in result.stderr


def test_workers_give_identical_results():
    scenario = load_scenario('random_dense')
    methods = ('tapf', 'ri-apf')
    params = tuple(effective_params(scenario, None, {**QUICK, 'method': m})[0]
                   for m in methods)
    sim = effective_params(scenario, None, QUICK)[1]
    setup = bench_runs.BenchSetup(scenario, methods, params, sim, trials=9, seed=1)
    one, digests_one, _ = bench_runs.run_methods(setup, workers=1)
    two, digests_two, _ = bench_runs.run_methods(setup, workers=2)
    assert digests_one == digests_two
    for method in methods:
        for name in monte_carlo.TrialResults._fields:
            assert np.array_equal(getattr(one[method], name), getattr(two[method], name)), name


@pytest.mark.parametrize('radius, overrides, kinds', [
    ((2.0, 6.0), {}, {SUCCESS, TIMEOUT}),
    ((4.0, 8.0), {}, {SUCCESS, COLLISION, TIMEOUT}),
    ((4.0, 8.0), {'model': 'unicycle', 'dt': 0.3}, {SUCCESS, COLLISION, TIMEOUT}),
    ((2.0, 6.0), {'distance_mode': 'surface'}, {SUCCESS, TIMEOUT}),
    ((2.0, 6.0), {'sigma': 'random_map_alt'}, {SUCCESS, TIMEOUT}),
    ((4.0, 8.0), {'goal_tolerance': 2.0, 'robot_radius': 0.5, 'step': 1.0},
     {SUCCESS, COLLISION, TIMEOUT}),
    ((2.0, 6.0), {'rotation_trigger': 'stalled'}, {SUCCESS, TIMEOUT}),
    ((4.0, 8.0), {'rotation_trigger': 'stalled', 'model': 'unicycle', 'dt': 0.3,
                  'max_accel': [0.5, 2.0], 'stall_window': 7},
     {SUCCESS, COLLISION, TIMEOUT}),
], ids=['point', 'point-collisions', 'unicycle', 'surface', 'sigma-alt',
        'tolerance-radius-step', 'stalled', 'stalled-unicycle-slew'])
def test_batched_kernel_equals_simulate(radius, overrides, kinds):
    """run_trials (the bench hot path) gives simulate's per-trial results, bit for bit."""
    scenario = bench_runs.with_random(load_scenario('random_dense'), radius=radius)
    values = {**QUICK, **overrides}
    methods = ('tapf', 'rt-apf', 'ri-apf', 'i-apf', 'ri-apf-plus')
    params = [effective_params(scenario, None, {**values, 'method': m})[0] for m in methods]
    sim = effective_params(scenario, None, values)[1]
    start, goal, centres, radii = bench_runs.bench_maps(scenario, 6, seed=2)
    rows, index = bench_runs.interleaved(6, len(methods))
    fast = monte_carlo.run_trials(start[rows], goal[rows], centres[rows], radii[rows], params,
                                  index, sim)
    assert set(fast.outcome.tolist()) == kinds   # the comparison covers these outcomes
    for m, p in enumerate(params):
        reference = simulate(start, goal, centres, radii, p, sim)
        mine = index == m
        assert np.array_equal(fast.outcome[mine], reference.outcome)
        assert np.array_equal(fast.cycles[mine], reference.cycles)
        assert np.array_equal(fast.path_length[mine], reference.path_length)
        assert np.array_equal(fast.final_position[mine], reference.final_position)


def test_batched_kernel_on_the_fixed_map():
    scenario = load_scenario('fixed_local_minima')
    methods = ('tapf', 'rt-apf', 'ri-apf')
    params = [effective_params(scenario, None, {'method': m, 'max_cycles': 800})[0]
              for m in methods]
    sim = effective_params(scenario, None, {'max_cycles': 800})[1]
    start, goal, centres, radii = bench_runs.bench_maps(scenario, 1, seed=0)
    fast = monte_carlo.run_trials(np.repeat(start, 3, 0), np.repeat(goal, 3, 0),
                                  np.repeat(centres, 3, 0), np.repeat(radii, 3, 0), params,
                                  np.arange(3), sim)
    assert list(fast.outcome) == [TIMEOUT, TIMEOUT, SUCCESS]
    reference = simulate(start, goal, centres, radii, params[2], sim)
    assert fast.path_length[2] == reference.path_length[0]


def test_start_inside_an_obstacle_or_at_the_goal():
    scenario = load_scenario('random_dense')
    params, sim = effective_params(scenario, None, QUICK)
    start = np.array([[0.0, 0.0, 0.0], [99.9, 99.9, 0.0], [10.0, 10.0, 0.0]])
    goal = np.tile([100.0, 100.0], (3, 1))
    centres = np.array([[[50.0, 50.0]], [[50.0, 50.0]], [[10.5, 10.0]]])
    radii = np.full((3, 1), 2.0)
    result = monte_carlo.run_trials(start, goal, centres, radii, [params], np.zeros(3, int), sim)
    reference = simulate(start, goal, centres, radii, params, sim)
    assert list(result.outcome[1:]) == [SUCCESS, COLLISION]
    assert np.array_equal(result.outcome, reference.outcome)
    assert list(result.cycles[1:]) == [0, 0]


def test_summary_statistics_use_successes_only():
    outcome = np.array([SUCCESS, TIMEOUT, SUCCESS, COLLISION, SUCCESS])
    lengths = np.array([150.0, 999.0, 152.0, 3.0, 157.0])
    results = monte_carlo.TrialResults(outcome, lengths, np.array([10, 3000, 12, 5, 11]),
                                       np.array([[100.0, 100.0], [99.0, 99.0], [100.0, 100.0],
                                                 [3.0, 3.0], [100.0, 100.0]]))
    row = trial_stats.summarize(results, np.array([100.0, 100.0]), near_goal=20.0)
    assert (row['success'], row['collision'], row['timeout']) == (3, 1, 1)
    assert row['path_length_mean_m'] == pytest.approx(153.0)
    assert row['path_length_std_m'] == pytest.approx(statistics.stdev([150.0, 152.0, 157.0]))
    assert row['timeout_near_goal'] == 1
    one = trial_stats.summarize(results._replace(outcome=np.array([SUCCESS] + [TIMEOUT] * 4)),
                                np.array([100.0, 100.0]), 20.0)
    assert one['path_length_mean_m'] == 150.0 and one['path_length_std_m'] is None
    none = trial_stats.summarize(results._replace(outcome=np.full(5, TIMEOUT)),
                                 np.array([100.0, 100.0]), 20.0)
    assert none['path_length_mean_m'] is None and none['path_length_std_m'] is None


def test_intervals_against_known_values():
    low, high = trial_stats.wilson_interval(30, 100)
    assert (low, high) == pytest.approx((0.2189, 0.3958), abs=1e-4)
    assert trial_stats.t_quantile_975(4) == pytest.approx(2.7764, abs=1e-4)
    assert trial_stats.t_quantile_975(60) == pytest.approx(2.0003, abs=2e-4)
    interval = trial_stats.t_interval([10, 12, 14])
    assert interval['mean'] == 12.0
    assert interval['ci95'] == pytest.approx([12 - 4.3027 * 2 / math.sqrt(3),
                                              12 + 4.3027 * 2 / math.sqrt(3)], abs=1e-3)
    assert trial_stats.t_interval([5])['ci95'] is None


def test_bench_writes_files_and_workers_flag(tmp_path):
    result = run_cli('bench', '--trials', 4, '--method', 'ri-apf', '--workers', 2, '--out',
                     tmp_path / 'out', '--set', 'step=0.5', '--set', 'max_cycles=400')
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / 'out' / 'bench.json').read_text())
    assert report['workers'] == 2 and report['trials'] == 4
    assert report['parameters']['step'] == 0.5
    assert (tmp_path / 'out' / 'bench.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'ri-apf' in result.stdout


@pytest.mark.parametrize('args, names', [
    (['--trials', '0'], '--trials'),
    (['--workers', '0'], '--workers'),
    (['--method', 'apf'], "'apf'"),
    (['--set', 'bogus=1'], "'bogus'"),
    (['--set', 'k_att=-1'], 'k_att'),
    (['--scenario', 'nowhere'], 'nowhere'),
    (['--seed', '-1'], '--seed'),
    (['--obstacles', 'scan'], '--obstacles scan'),        # a static map: no scan bench
    (['--scenario', 'crossing', '--model', 'point', '--obstacles', 'scan'], '--obstacles scan'),
])
def test_bad_input_exits_2_with_one_line(args, names):
    result = run_cli('bench', *args)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert names in lines[0] and lines[0].startswith('ripf-nav bench: error:')
    assert result.stdout == ''


def test_reproduce_bad_input_exits_2():
    result = run_cli('reproduce', '--seeds', '0')
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == ['ripf-nav reproduce: error: --seeds 0: '
                                                  'must be >= 1']


def test_sensitivity_scenarios_round_trip(tmp_path):
    """Each modified map is written as a scenario file that parses back to the same maps."""
    from ripf_nav.report.reproduce import _variant, scenario_yaml, sensitivity_axes
    base = load_scenario('random_dense')
    for axis in sensitivity_axes(base):
        for value, change in axis['values']:
            scenario, overrides, command = _variant(base, change, f"{axis['key']}_x", tmp_path)
            if 'random' not in change:
                assert overrides and command.startswith('ripf-nav bench --set')
                continue
            path = tmp_path / f'{scenario.name}.yaml'
            again = parse_scenario(yaml.safe_load(path.read_text()), str(path))
            assert again.random == scenario.random and again.params == scenario.params
            a, b = scenario.obstacles(3, 4), again.obstacles(3, 4)
            assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
            assert str(path) in command
    assert scenario_yaml(base)['random']['region'] == [0.0, 120.0, 0.0, 120.0]


def test_table2_figure_and_summary_from_a_small_run(tmp_path):
    from ripf_nav.report.reproduce import _public, failure_analysis, plot_table2, seeds_run
    base = load_scenario('random_dense')
    run = seeds_run(base, ('tapf', 'ri-apf'), trials=4, seeds=2, overrides=QUICK)
    assert run['aggregate']['ri-apf']['success_pooled']['trials'] == 8
    assert len(run['aggregate']['tapf']['success_per_seed']) == 2
    assert sum(run['no_path_pooled'].values()) == 8
    for method in ('tapf', 'ri-apf'):
        aggregate = run['aggregate'][method]
        assert aggregate['success_where_path_pooled'] == aggregate['success_pooled']['success']
    analysis = failure_analysis(run, base)
    assert sum(analysis['maps_per_bin']) == 8
    public = _public(run)
    json.dumps(public)
    assert plot_table2(tmp_path / 't2.png', public).stat().st_size > 10_000


def test_fast_path_refuses_the_dynamics_model():
    scenario = load_scenario('random_dense')
    params, sim = effective_params(scenario, None, {'model': 'dynamics'})
    assert not monte_carlo.fast_path_supported(params, sim)
    assert monte_carlo.fast_path_supported(params, dataclasses.replace(sim, model='unicycle'))
    with pytest.raises(ValueError, match='dynamics'):
        monte_carlo.run_trials(np.zeros((1, 3)), np.ones((1, 2)), np.zeros((1, 0, 2)),
                               np.zeros((1, 0)), [params], np.zeros(1, int), sim)


def _run_on_a_terminal(args):
    """Run ripf-nav with stdout and stderr on a pseudo-terminal (80 columns); all its output."""
    import fcntl
    import pty
    import struct
    import termios
    from helpers import BIN
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack('HHHH', 24, 80, 0, 0))
    process = subprocess.Popen([str(BIN / 'ripf-nav'), *args], stdin=slave, stdout=slave,
                               stderr=slave, env=dict(os.environ))
    os.close(slave)
    output = b''
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:
            break
        if not chunk:
            break
        output += chunk
    os.close(master)
    assert process.wait(timeout=120) == 0, output.decode(errors='replace')
    return output.decode(errors='replace')


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='pty test needs Linux')
def test_progress_bar_only_on_a_terminal():
    args = ['bench', '--trials', '6', '--set', 'step=0.3', '--set', 'max_cycles=700']
    assert '%|' in _run_on_a_terminal(args)            # tqdm's bar
    piped = run_cli(*args)
    assert piped.returncode == 0 and '%|' not in piped.stderr + piped.stdout

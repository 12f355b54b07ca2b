"""
``ripf-nav sweep``: spec validation, task order, CSV, rows equal to bench, resume, backends.

Real processes throughout: the CLI in subprocesses stopped by SIGINT and SIGKILL, a process
pool, a Dask LocalCluster, and an external ``dask scheduler`` with two ``dask worker``
processes on 127.0.0.1 (no dashboard), one of which is killed while it runs a task.
"""

import csv
import json
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

from helpers import BIN, run_cli
import pytest
from ripf_nav.cli.main import main as cli_main
from ripf_nav.core.schema import ParameterError
from ripf_nav.io.sweep_spec import load_sweep_spec, parse_sweep_spec
from ripf_nav.tools.sweep import (JOURNAL, local_versions, RESULTS, results_csv, run_sweep,
                                  run_task_checked, version_mismatches)
import yaml

#: 2 methods x 2 grid points x 2 seeds = 8 tasks of about 0.3 s, with successes and timeouts
MIXED = {'scenario': 'random_dense', 'model': 'point', 'methods': ['tapf', 'ri-apf'],
         'trials': 3, 'seeds': 2, 'grid': {'k_att': [0.3, 0.6]},
         'set': {'step': 0.8, 'max_cycles': 250}}
#: The stop, kill and retry tests' spec: 32 tasks, so that a loaded machine's delay between the
#: first row and the signal (seconds at load 6) still leaves tasks to resume
LONG = {**MIXED, 'trials': 5, 'seeds': 8}
DEADLINE_S = 60.0


def write_spec(folder: Path, data, name='spec.yaml') -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def read_csv(path: Path):
    with open(path, newline='') as stream:
        return list(csv.DictReader(stream))


def run_reference(folder: Path, spec):
    """Run ``spec`` uninterrupted in this process (process backend, one worker)."""
    spec_path = write_spec(folder, spec)
    summary = run_sweep(load_sweep_spec(str(spec_path)), folder / 'out')
    outcomes = {(r['success'] > 0, r['timeout'] > 0) for r in summary['rows']}
    assert (True, True) in outcomes or {(True, False), (False, True)} <= outcomes, outcomes
    assert sum(r['success'] for r in summary['rows']) > 0
    assert sum(r['timeout'] for r in summary['rows']) > 0
    return {'spec': spec_path, 'rows': summary['rows'],
            'csv': (folder / 'out' / RESULTS).read_text()}


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    return run_reference(tmp_path_factory.mktemp('sweep_reference'), MIXED)


@pytest.fixture(scope='module')
def long_reference(tmp_path_factory):
    return run_reference(tmp_path_factory.mktemp('sweep_long_reference'), LONG)


# --------------------------------------------------------------------------- the spec


@pytest.mark.parametrize('edit,message', [
    ({'scenario': 'no_such_scenario'}, 'no_such_scenario'),
    ({'obstacles': 'scan'}, 'obstacles scan: needs a scenario with moving obstacles'),
    ({'obstacles': 'lidar'}, "obstacles 'lidar': must be one of markers, scan"),
    ({'scenario': 'crossing', 'model': 'point', 'obstacles': 'scan'}, 'the unicycle or dynamics'),
    ({'model': 'car'}, "model 'car': must be one of"),
    ({'methods': []}, 'methods []: expected a non-empty list'),
    ({'methods': ['apf']}, "method = 'apf': must be one of"),
    ({'methods': ['tapf', 'tapf']}, 'listed twice'),
    ({'trials': 0}, 'trials 0: expected an integer >= 1'),
    ({'trials': 2.5}, 'trials 2.5'),
    ({'seeds': 0}, 'seeds 0: a count must be >= 1'),
    ({'seeds': [1, -1]}, 'seeds [1, -1]'),
    ({'seeds': [1, 1]}, 'a seed is listed twice'),
    ({'grid': {'k_att': []}}, "grid 'k_att': []: expected a non-empty list"),
    ({'grid': {'k_att': 0.3}}, "grid 'k_att': 0.3"),
    ({'grid': {'k_rpe': [1.0]}}, "unknown parameter 'k_rpe'"),
    ({'grid': {'k_att': [0.3, -1.0]}}, 'k_att = -1.0: must be within'),
    ({'grid': {'method': ['tapf']}}, "grid 'method'"),
    ({'set': {'k_att': 0.5}}, "set 'k_att': also swept in grid"),
    ({'set': {'max_cycles': 0}}, 'max_cycles = 0: must be within'),
    ({'grids': {}}, "unknown field 'grids'"),
])
def test_each_bad_spec_field_is_named(edit, message):
    with pytest.raises(ParameterError, match=re.escape(message)):
        parse_sweep_spec({**MIXED, **edit}, 'bad.yaml')
    missing = dict(MIXED)
    del missing['trials']
    with pytest.raises(ParameterError, match="missing field 'trials'"):
        parse_sweep_spec(missing, 'bad.yaml')


def test_tasks_in_method_grid_point_seed_order():
    spec = parse_sweep_spec({**MIXED, 'seeds': [5, 2],
                             'grid': {'k_att': [0.6, 0.3], 'd_safe': [10.0, 20.0, 30.0]}})
    expected = []
    for method in ('tapf', 'ri-apf'):
        for k_att in (0.6, 0.3):                # the first name varies slowest
            for d_safe in (10.0, 20.0, 30.0):
                for seed in (5, 2):
                    expected.append((method, {'k_att': k_att, 'd_safe': d_safe}, seed))
    tasks = spec.tasks()
    assert [(t.method, dict(t.point), t.seed) for t in tasks] == expected
    assert [t.index for t in tasks] == list(range(len(expected)))
    assert tasks[3].planner.d_safe == 20.0 and tasks[3].planner.k_att == 0.6
    assert tasks[3].sim.max_cycles == 250 and tasks[3].sim.step == 0.8
    assert tasks[-1].planner.method == 'ri-apf'


def test_spec_hash_follows_the_spec_not_the_file_layout():
    a = parse_sweep_spec(MIXED)
    b = parse_sweep_spec(dict(reversed(list(MIXED.items()))))
    c = parse_sweep_spec({**MIXED, 'seeds': [0, 1]})       # a count is the same seeds
    d = parse_sweep_spec({**MIXED, 'trials': 5})
    assert a.sha256() == b.sha256() == c.sha256() != d.sha256()


def test_an_edited_scenario_file_changes_the_resume_key(tmp_path):
    from ripf_nav.io.scenarios import scenario_path
    original = yaml.safe_load(scenario_path('random_dense').read_text())
    scenario = tmp_path / 'scenario.yaml'       # one path, edited between the runs
    spec = {**MIXED, 'scenario': str(scenario)}
    keys = []
    for edit in ({}, {'goal': {'x': 90.0, 'y': 100.0}},
                 {'random': {**original['random'], 'count': 31}},
                 {'params': {**original['params'], 'k_rep': 9000.0}}, {}):
        scenario.write_text(yaml.safe_dump({**original, **edit}))
        keys.append(parse_sweep_spec(spec).sha256())
    assert len(set(keys[:4])) == 4, keys
    assert keys[4] == keys[0]                   # the file as it was: the same key


def test_csv_rows_sorted_and_floats_round_trip(tmp_path, reference):
    rows = [dict(r) for r in reversed(reference['rows'])]
    rows[0]['path_length_mean_m'] = 0.1 + 0.2                # 0.30000000000000004
    text = results_csv(rows, ['k_att'])
    parsed = list(csv.DictReader(text.splitlines()))
    assert float(parsed[0]['path_length_mean_m']) == 0.1 + 0.2
    lines = reference['csv'].splitlines()
    assert lines[0] == ('method,param.k_att,seed,trials,success,collision,timeout,'
                        'timeout_near_goal,path_length_mean_m,path_length_std_m,maps_sha256')
    keys = [(r['method'], r['param.k_att'], r['seed']) for r in csv.DictReader(lines)]
    assert keys == [(m, k, s) for m in ('tapf', 'ri-apf') for k in ('0.3', '0.6')
                    for s in ('0', '1')]
    for row, line in zip(reference['rows'], csv.DictReader(lines)):
        for name in ('path_length_mean_m', 'path_length_std_m'):
            value = row[name]
            assert (line[name] == '' if value is None else float(line[name]) == value)


def test_rows_equal_bench_json(tmp_path, reference, capsys):
    """A row at the scenario's parameters = ``bench --seed S --trials N --method M --json``."""
    for seed in (0, 1):
        assert cli_main(['bench', '--seed', str(seed), '--trials', '3', '--method',
                         'tapf,ri-apf', '--set', 'step=0.8', '--set', 'max_cycles=250',
                         '--json']) == 0
        bench = json.loads(capsys.readouterr().out)['results']
        for result in bench:
            row, = [r for r in reference['rows'] if r['method'] == result['method']
                    and r['seed'] == seed and r['params'] == {'k_att': 0.3}]
            for name in ('success', 'collision', 'timeout', 'timeout_near_goal',
                         'path_length_mean_m', 'path_length_std_m', 'maps_sha256'):
                assert row[name] == result[name], (name, row, result)


@pytest.mark.parametrize('obstacles, trials, cycles', [('markers', 2, 300), ('scan', 1, 200)])
def test_a_moving_scenario_sweeps_to_bench_rows(tmp_path, capsys, obstacles, trials, cycles):
    """A moving scenario's row at a grid point = ``bench --scenario S --set ... --json``'s."""
    from ripf_nav.core.simulation.sweep_tasks import MOVING_ROW_FIELDS
    spec = {'scenario': 'crossing', 'model': 'unicycle', 'obstacles': obstacles,
            'methods': ['ri-apf'], 'trials': trials, 'seeds': [0],
            'grid': {'clearance_margin': [0.05, 0.2]}, 'set': {'max_cycles': cycles}}
    summary = run_sweep(load_sweep_spec(str(write_spec(tmp_path, spec))), tmp_path / 'out')
    assert len(summary['rows']) == 2
    header = read_csv(tmp_path / 'out' / RESULTS)[0]
    assert list(header)[3:] == list(MOVING_ROW_FIELDS)
    for margin in (0.05, 0.2):
        assert cli_main(['bench', '--scenario', 'crossing', '--model', 'unicycle',
                         '--obstacles', obstacles, '--trials', str(trials), '--method',
                         'ri-apf', '--set', f'clearance_margin={margin}', '--set',
                         f'max_cycles={cycles}', '--json']) == 0
        (result,) = json.loads(capsys.readouterr().out)['results']
        (row,) = [r for r in summary['rows'] if r['params'] == {'clearance_margin': margin}]
        for name in MOVING_ROW_FIELDS[1:]:
            assert row[name] == result[name], (name, row, result)


# --------------------------------------------------------------------------- process backend


def test_process_pool_of_two_gives_the_same_rows(tmp_path, reference):
    summary = run_sweep(load_sweep_spec(str(reference['spec'])), tmp_path / 'out',
                        backend='process', workers=2)
    assert summary['rows'] == reference['rows']
    assert (tmp_path / 'out' / RESULTS).read_text() == reference['csv']
    assert (tmp_path / 'out' / 'sweep.png').stat().st_size > 1000


def _journal_rows(path: Path) -> int:
    try:
        return max(0, path.read_text().count('\n') - 1)
    except FileNotFoundError:
        return 0


@pytest.mark.parametrize('stop', [signal.SIGINT, signal.SIGKILL], ids=['sigint', 'sigkill'])
def test_stopped_sweep_resumes_to_the_same_table(tmp_path, long_reference, stop):
    out = tmp_path / 'out'
    process = subprocess.Popen([str(BIN / 'ripf-nav'), 'sweep', str(long_reference['spec']),
                                '--out', str(out)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    deadline = time.monotonic() + DEADLINE_S
    while _journal_rows(out / JOURNAL) < 1 and process.poll() is None:
        assert time.monotonic() < deadline, 'no row arrived'
        time.sleep(0.01)                        # polling the journal, not synchronising
    process.send_signal(stop)
    _, stderr = process.communicate(timeout=DEADLINE_S)
    finished = _journal_rows(out / JOURNAL)
    assert 1 <= finished < len(long_reference['rows']), (finished, stderr)
    if stop == signal.SIGINT:
        assert process.returncode == 130, stderr
        assert 'interrupted' in stderr and 'resume' in stderr
        partial = read_csv(out / RESULTS)           # the finished rows, already sorted
        assert len(partial) == finished
    else:
        assert process.returncode == -signal.SIGKILL
        with open(out / JOURNAL, 'a') as stream:    # a row cut short by the kill
            stream.write('{"method": "tapf", "par')
    summary = run_sweep(load_sweep_spec(str(long_reference['spec'])), out)
    assert summary['tasks_resumed'] == finished
    assert summary['tasks_run'] == len(long_reference['rows']) - finished
    assert (out / RESULTS).read_text() == long_reference['csv']
    assert summary['rows'] == long_reference['rows']


def test_a_killed_pool_worker_fails_the_run_in_one_line_and_keeps_the_rows(tmp_path,
                                                                           long_reference):
    import psutil
    out = tmp_path / 'out'
    process = subprocess.Popen([str(BIN / 'ripf-nav'), 'sweep', str(long_reference['spec']),
                                '--out', str(out), '--workers', '2'], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    deadline = time.monotonic() + DEADLINE_S
    children = []
    while process.poll() is None and not (children and _journal_rows(out / JOURNAL) >= 1):
        assert time.monotonic() < deadline, 'no row arrived'
        children = psutil.Process(process.pid).children()
        time.sleep(0.01)                        # polling the journal, not synchronising
    assert children, 'the sweep finished before a worker could be killed'
    children[0].kill()
    _, stderr = process.communicate(timeout=DEADLINE_S)
    assert process.returncode == 1, stderr
    assert 'worker process died' in stderr and 'Traceback' not in stderr, stderr
    assert len(stderr.strip().splitlines()) == 1, stderr
    finished = _journal_rows(out / JOURNAL)
    assert finished >= 1
    summary = run_sweep(load_sweep_spec(str(long_reference['spec'])), out)
    assert summary['tasks_resumed'] == finished
    assert (out / RESULTS).read_text() == long_reference['csv']


def test_another_spec_in_the_same_directory_is_refused(tmp_path, reference, capsys):
    out = tmp_path / 'out'
    run_sweep(load_sweep_spec(str(write_spec(tmp_path, {**MIXED, 'methods': ['tapf'],
                                                        'seeds': [0]}, 'a.yaml'))), out)
    other = write_spec(tmp_path, {**MIXED, 'methods': ['tapf'], 'seeds': [1]}, 'b.yaml')
    assert cli_main(['sweep', str(other), '--out', str(out)]) == 2
    error = capsys.readouterr().err
    assert 'holds a sweep of another spec (spec hash' in error, error
    assert len(error.strip().splitlines()) == 1


def test_dask_backend_without_dask_says_how_to_install(tmp_path, reference):
    blocker = tmp_path / 'block'
    blocker.mkdir()
    (blocker / 'sitecustomize.py').write_text(
        'import sys\n\n\n'
        'class Block:\n'
        '    def find_spec(self, name, path=None, target=None):\n'
        "        if name.split('.')[0] in ('dask', 'distributed'):\n"
        "            raise ImportError('blocked: ' + name)\n\n\n"
        'sys.meta_path.insert(0, Block())\n')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(blocker), os.environ['PYTHONPATH']]))
    result = run_cli('sweep', reference['spec'], '--backend', 'dask', '--out', tmp_path / 'o',
                     env=env, timeout=DEADLINE_S)
    assert result.returncode == 2, result.stderr
    assert "pip install 'ripf_nav[dask]'" in result.stderr
    check = subprocess.run([sys.executable, '-c', 'import distributed'], env=env,
                           capture_output=True, text=True, timeout=DEADLINE_S)
    assert check.returncode != 0 and 'blocked' in check.stderr


# --------------------------------------------------------------------------- dask backends


def require_distributed():
    """Return ``distributed``: a test dependency (requirements.txt), so missing it fails."""
    try:
        import distributed
    except ImportError as error:
        pytest.fail(f'dask[distributed] is a test dependency (requirements.txt; the extra '
                    f"'ripf_nav[dask]'), and it does not import: {error}", pytrace=False)
    return distributed


def test_dask_local_cluster_gives_the_same_rows(tmp_path, reference):
    require_distributed()
    summary = run_sweep(load_sweep_spec(str(reference['spec'])), tmp_path / 'out',
                        backend='dask', workers=2)
    assert summary['rows'] == reference['rows']
    assert (tmp_path / 'out' / RESULTS).read_text() == reference['csv']


@pytest.fixture(scope='module')
def external_cluster(tmp_path_factory):
    """Start a ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1, no dashboard."""
    distributed = require_distributed()
    folder = tmp_path_factory.mktemp('dask')
    scheduler_file = folder / 'scheduler.json'
    # no dashboard; the health/metrics HTTP server binds 127.0.0.1 too (else 0.0.0.0)
    common = ['--no-dashboard', '--dashboard-address', '127.0.0.1:0', '--host', '127.0.0.1']
    processes = [subprocess.Popen([str(BIN / 'dask'), 'scheduler', *common, '--port', '0',
                                   '--scheduler-file', str(scheduler_file)],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                  start_new_session=True)]
    try:
        deadline = time.monotonic() + DEADLINE_S
        while not scheduler_file.exists() or not scheduler_file.read_text().strip():
            assert processes[0].poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        address = json.loads(scheduler_file.read_text())['address']
        for name in ('w1', 'w2'):
            processes.append(subprocess.Popen(
                [str(BIN / 'dask'), 'worker', address, *common, '--nthreads', '1',
                 '--name', name], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                start_new_session=True))
        with distributed.Client(address, timeout='30s') as client:
            client.wait_for_workers(2, timeout=DEADLINE_S)
        assert address.startswith('tcp://127.0.0.1:')
        import psutil
        listening = [(p.pid, c.laddr) for process in processes
                     for p in [psutil.Process(process.pid),
                               *psutil.Process(process.pid).children(recursive=True)]
                     for c in p.net_connections('tcp') if c.status == psutil.CONN_LISTEN]
        assert len(listening) >= 5 and all(a.ip == '127.0.0.1' for _, a in listening), listening
        yield address
    finally:
        for process in reversed(processes):
            os.killpg(process.pid, signal.SIGTERM)
        for process in processes:
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait(timeout=10)


def test_external_scheduler_gives_the_same_rows(tmp_path, reference, external_cluster):
    summary = run_sweep(load_sweep_spec(str(reference['spec'])), tmp_path / 'out',
                        backend='dask', address=external_cluster)
    assert summary['rows'] == reference['rows']
    assert (tmp_path / 'out' / RESULTS).read_text() == reference['csv']


def test_a_worker_killed_mid_task_costs_a_retry(tmp_path, long_reference, external_cluster):
    """
    The scheduler's own records show the retry, not only a complete table.

    Its event log removes the killed worker, unexpectedly, with sweep tasks in processing;
    ``Client.story`` (the scheduler's transition log and every live worker's) shows each of them
    sent back by that removal, then run again from ``executing`` to ``memory`` on a live worker
    and finished by the scheduler.
    """
    distributed = require_distributed()
    process = subprocess.Popen([str(BIN / 'ripf-nav'), 'sweep', str(long_reference['spec']),
                                '--backend', 'dask', '--address', external_cluster,
                                '--workers', '3', '--out', str(tmp_path / 'out')],
                               stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    try:
        with distributed.Client(external_cluster, timeout='30s') as client:
            deadline = time.monotonic() + DEADLINE_S
            while True:
                busy = {w: keys for w, keys in client.processing().items()
                        if any('ripf-sweep' in str(k) for k in keys)}
                if busy:
                    break
                assert process.poll() is None and time.monotonic() < deadline, 'no task ran'
                time.sleep(0.01)
            worker = sorted(busy)[0]
            pid = client.run(os.getpid, workers=[worker])[worker]
            os.kill(pid, signal.SIGKILL)
            _, stderr = process.communicate(timeout=DEADLINE_S * 2)
            removals = [event for _, event in client.get_events('all')
                        if event.get('action') == 'remove-worker'
                        and event.get('worker') == worker]
            lost = {key for event in removals
                    for key in (*event['processing-tasks'], *event['lost-computed-tasks'])}
            story = client.story(*lost) if lost else []
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 0, stderr
    assert '--workers 3 ignored with --address' in stderr
    assert len(removals) == 1 and removals[0]['expected'] is False, removals
    assert lost and all(str(key).startswith('ripf-sweep-') for key in lost), removals
    removal = removals[0]['stimulus_id']
    for key in lost:
        # ('scheduler', key, start, finish, recommendations, stimulus_id, timestamp)
        transitions = [(e[2], e[3], e[5]) for e in story if e[0] == 'scheduler' and e[1] == key]
        sent_back = [i for i, (_, _, stimulus) in enumerate(transitions) if stimulus == removal]
        assert sent_back, (key, removal, transitions)
        later = [(start, finish) for start, finish, _ in transitions[sent_back[-1] + 1:]]
        assert ('processing', 'memory') in later, (key, transitions)
        ran_on = {e[0] for e in story if e[0] not in ('scheduler', worker) and len(e) > 3
                  and e[1] == key and (e[2], e[3]) == ('executing', 'memory')}
        assert len(ran_on) == 1, (key, worker, ran_on)
    assert _journal_rows(tmp_path / 'out' / JOURNAL) >= len(long_reference['rows'])
    assert (tmp_path / 'out' / RESULTS).read_text() == long_reference['csv']


def test_workers_of_another_version_are_refused(reference, external_cluster):
    mine = local_versions()
    assert version_mismatches(mine, {'tcp://a:1': dict(mine)}) == []
    problems = version_mismatches(mine, {'tcp://a:1': dict(mine),
                                         'tcp://b:2': {**mine, 'numpy': '1.0.0'}})
    assert problems == [f"worker tcp://b:2 has numpy 1.0.0, this client {mine['numpy']}"]
    task = load_sweep_spec(str(reference['spec'])).tasks()[0]
    import distributed
    with distributed.Client(external_cluster, timeout='30s') as client:
        future = client.submit(run_task_checked, task, {**mine, 'ripf_nav': '0.0.0-other'},
                               pure=False)
        with pytest.raises(RuntimeError, match='has ripf_nav .*, this client 0.0.0-other'):
            future.result(timeout=DEADLINE_S)

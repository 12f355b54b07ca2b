"""
``ripf-nav sweep``: run a sweep spec's tasks on a process pool or a Dask cluster, resumably.

Backends: ``process`` (``concurrent.futures.ProcessPoolExecutor`` with ``workers`` processes;
one worker runs the tasks in this process) and ``dask`` (``dask.distributed``: a
``LocalCluster`` on 127.0.0.1 without a dashboard, or the scheduler at ``address``). The client
refuses Dask workers whose ripf_nav or numpy version differs from its own (checked up front for
the workers present and again in every task, for workers that join later). A worker killed
while it runs a task costs a retry: the scheduler reschedules the task on another worker
(``distributed.scheduler.allowed-failures``), and ``retries`` covers errors raised in a task.
A task that outlives those (or a dead pool process) ends the run with :class:`WorkerLost`
(exit code 1, one line); the finished rows stay in the journal.

Output directory: ``journal.jsonl`` (a header with the spec's SHA-256, then one row per finished
task, flushed and fsynced as it arrives), ``results.csv`` (rewritten atomically from the
journal), ``summary.json`` and ``sweep.png``. Rerunning the same spec into the same directory
skips the finished tasks; a different spec there is refused.
"""

from __future__ import annotations

from concurrent.futures import as_completed, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
import csv
import io
import json
import os
from pathlib import Path
import signal
import time
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence

import numpy as np
from ripf_nav import __version__
from ripf_nav.core.simulation.sweep_tasks import (ROW_FIELDS, row_fields, run_task, sort_rows,
                                                  SweepTask, task_key)

JOURNAL = 'journal.jsonl'
RESULTS = 'results.csv'
SUMMARY = 'summary.json'
FIGURE = 'sweep.png'
BACKENDS = ('process', 'dask')
DASK_INSTALL = "pip install 'ripf_nav[dask]'"
#: retries of a task whose function raised (a killed worker is rescheduled without one)
DASK_RETRIES = 2

RowCallback = Callable[[Dict[str, Any]], None]


class SweepError(ValueError):
    """A sweep cannot run as asked (exit code 2); the message says why."""


class WorkerLost(RuntimeError):
    """A task's worker died more often than the backend retries (exit code 1); rows are kept."""


class VersionMismatch(RuntimeError):
    """A Dask worker's ripf_nav or numpy version differs from the client's."""


# --------------------------------------------------------------------------- journal


def open_journal(out: Path, spec_sha256: str, spec: Mapping[str, Any]) -> Dict[str, Dict]:
    """
    Open (or create) ``out/journal.jsonl`` for ``spec``; return the finished rows by task key.

    A journal written for another spec raises :class:`SweepError` naming both hashes. A last
    line cut short by a kill is dropped (the task runs again).
    """
    out.mkdir(parents=True, exist_ok=True)
    path = out / JOURNAL
    if not path.exists() or path.stat().st_size == 0:
        _append(path, {'spec_sha256': spec_sha256, 'spec': spec})
        return {}
    data = path.read_bytes()
    complete = data[:data.rfind(b'\n') + 1]
    if len(complete) < len(data):
        with open(path, 'r+b') as stream:
            stream.truncate(len(complete))
    lines = _complete_lines(complete.decode())
    try:
        header = json.loads(lines[0])
        found = header['spec_sha256']
    except (IndexError, ValueError, KeyError, TypeError):
        raise SweepError(f'{path}: not a sweep journal (remove it or use another --out)'
                         ) from None
    if found != spec_sha256:
        raise SweepError(f'{out}: holds a sweep of another spec (spec hash {found[:12]}, this '
                         f'spec {spec_sha256[:12]}): use another --out or remove {path}')
    return _rows_by_key(lines[1:])


def _complete_lines(text: str) -> List[str]:
    """Return the lines of ``text`` that end in a newline (a kill may cut the last one)."""
    return text[:text.rfind('\n') + 1].splitlines()


def _rows_by_key(lines: Sequence[str]) -> Dict[str, Dict]:
    rows: Dict[str, Dict] = {}
    for line in lines:
        row = json.loads(line)
        rows[task_key(row['method'], row['params'], row['seed'])] = row
    return rows


def journal_rows(out: Path) -> List[Dict[str, Any]]:
    """Return the rows of ``out/journal.jsonl`` (complete lines; one per task, the last wins)."""
    return list(_rows_by_key(_complete_lines((out / JOURNAL).read_text())[1:]).values())


def _append(path: Path, record: Mapping[str, Any]) -> None:
    with open(path, 'a') as stream:
        stream.write(json.dumps(record, separators=(',', ':')) + '\n')
        stream.flush()
        os.fsync(stream.fileno())


def _cell(value: Any) -> str:
    if value is None:
        return ''
    if isinstance(value, float):
        return repr(value)
    return str(value)


def results_csv(rows: Sequence[Dict[str, Any]], grid_names: Sequence[str],
                fields: Sequence[str] = ROW_FIELDS) -> str:
    """Return the CSV text of sorted rows: method, ``param.NAME`` per grid name, seed, results."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator='\n')
    writer.writerow(['method', *(f'param.{name}' for name in grid_names), 'seed', *fields])
    for row in rows:
        writer.writerow([row['method'], *(_cell(row['params'][n]) for n in grid_names),
                         row['seed'], *(_cell(row[name]) for name in fields)])
    return buffer.getvalue()


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and ``os.replace``."""
    tmp = path.with_name(path.name + '.tmp')
    with open(tmp, 'w') as stream:
        stream.write(text)
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(tmp, path)


# --------------------------------------------------------------------------- backends


def _ignore_sigint() -> None:
    """Process-pool initializer: Ctrl-C stops the parent, which cancels the pending tasks."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_process(tasks: Sequence[SweepTask], workers: int, on_row: RowCallback) -> None:
    """Run ``tasks`` in this process (1 worker) or a pool of ``workers`` processes."""
    if workers == 1 or len(tasks) <= 1:
        for task in tasks:
            on_row(run_task(task))
        return
    with ProcessPoolExecutor(min(workers, len(tasks)), initializer=_ignore_sigint) as pool:
        futures = [pool.submit(run_task, task) for task in tasks]
        try:
            for future in as_completed(futures):
                try:
                    row = future.result()
                except BrokenProcessPool:
                    raise WorkerLost('a worker process died (killed, or out of memory); the '
                                     'finished rows are kept: rerun the same command to '
                                     'resume') from None
                on_row(row)
        except BaseException:
            for future in futures:
                future.cancel()
            raise


def local_versions() -> Dict[str, str]:
    """Return the ripf_nav and numpy versions of this process (compared with every worker's)."""
    return {'ripf_nav': __version__, 'numpy': np.__version__}


def version_mismatches(client: Mapping[str, str], workers: Mapping[str, Mapping[str, str]]
                       ) -> List[str]:
    """Return one message per worker whose ripf_nav or numpy version differs from ``client``."""
    problems = []
    for address in sorted(workers):
        versions = workers[address]
        for name in sorted(client):
            if versions.get(name) != client[name]:
                problems.append(f'worker {address} has {name} {versions.get(name)}, this client '
                                f'{client[name]}')
    return problems


def run_task_checked(task: SweepTask, expected: Mapping[str, str]) -> Dict[str, Any]:
    """Run ``task`` on a Dask worker after checking its versions equal the client's."""
    problems = version_mismatches(expected, {'this worker': local_versions()})
    if problems:
        raise VersionMismatch('; '.join(problems))
    return run_task(task)


def import_distributed():
    """Return the ``distributed`` module, or raise :class:`SweepError` saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise SweepError(f'--backend dask needs dask.distributed, which is not installed: '
                         f'{DASK_INSTALL}') from None
    return distributed


def run_dask(tasks: Sequence[SweepTask], on_row: RowCallback, address: Optional[str] = None,
             workers: int = 1, key_prefix: str = 'ripf-sweep') -> None:
    """Run ``tasks`` on the Dask scheduler at ``address``, or on a local cluster of ``workers``."""
    distributed = import_distributed()
    cluster = None
    if address:
        try:
            client = distributed.Client(address, timeout='20s')
        except OSError as error:
            raise SweepError(f'--address {address}: cannot reach the scheduler: {error}'
                             ) from None
    else:
        import logging
        import warnings
        with warnings.catch_warnings():
            # no dashboard; the scheduler's health/metrics HTTP server binds 127.0.0.1 and
            # moves off 8787 when that is taken, which is not worth a warning
            warnings.filterwarnings('ignore', message='Port .* is already in use')
            cluster = distributed.LocalCluster(host='127.0.0.1', dashboard_address=None,
                                               n_workers=workers, threads_per_worker=1,
                                               processes=True, silence_logs=logging.ERROR)
        client = distributed.Client(cluster)
    futures: List[Any] = []
    try:
        client.wait_for_workers(1, timeout=60)
        expected = local_versions()
        problems = version_mismatches(expected, client.run(local_versions))
        if problems:
            raise SweepError('refusing Dask workers of other versions: ' + '; '.join(problems))
        futures = client.map(run_task_checked, list(tasks), expected=expected,
                             key=[f'{key_prefix}-{task.index}' for task in tasks],
                             retries=DASK_RETRIES, pure=False)
        for future in distributed.as_completed(futures):
            try:
                row = future.result()
            except VersionMismatch as error:        # a worker that joined after the check
                raise SweepError(f'refusing Dask workers of other versions: {error}') from None
            except distributed.KilledWorker as error:
                raise WorkerLost(f'{error.task!r} lost its worker more often than the '
                                 'scheduler allows (distributed.scheduler.allowed-failures); '
                                 'the finished rows are kept: rerun the same command to '
                                 'resume') from None
            on_row(row)
    except BaseException:
        if futures:
            client.cancel(futures)
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# --------------------------------------------------------------------------- the sweep


def run_sweep(spec, out: Path, backend: str = 'process', workers: int = 1,
              address: Optional[str] = None, progress: Optional[Callable[[int], None]] = None,
              spec_file: str = '') -> Dict[str, Any]:
    """
    Run the unfinished tasks of ``spec`` into ``out``; return the summary (INTERFACES.md).

    Parameters
    ----------
    spec
        A :class:`ripf_nav.io.sweep_spec.SweepSpec`.
    out
        Output directory (journal, results.csv, summary.json, sweep.png).
    backend
        ``process`` or ``dask``.
    workers
        Worker processes (``process``; ``dask`` without ``address``).
    address
        Dask scheduler address (``tcp://HOST:PORT``), or None for a local cluster.
    progress
        Called with 1 per finished task (also for the ones a resume skips).
    spec_file
        The spec's path, recorded in the summary.

    Returns
    -------
    dict
        ``{spec, backend, tasks, wall_time_s, rows, ...}``; ``rows`` sorted in task order.
        KeyboardInterrupt propagates after results.csv is written from the finished rows.

    """
    if backend not in BACKENDS:
        raise SweepError(f'--backend {backend!r}: must be one of {", ".join(BACKENDS)}')
    if workers < 1:
        raise SweepError(f'--workers {workers}: must be >= 1')
    if backend == 'dask':
        import_distributed()
    tasks = spec.tasks()
    sha = spec.sha256()
    done = open_journal(out, sha, spec.as_dict())
    pending = [task for task in tasks if task.key not in done]
    if progress is not None and len(done):
        progress(len(done))
    journal = out / JOURNAL
    grid_names = [name for name, _ in spec.grid]

    def on_row(row: Dict[str, Any]) -> None:
        _append(journal, row)
        if progress is not None:
            progress(1)

    started = time.perf_counter()
    try:
        if not pending:
            pass                                # a finished sweep: nothing to start
        elif backend == 'process':
            run_process(pending, workers, on_row)
        else:
            run_dask(pending, on_row, address, workers, key_prefix=f'ripf-sweep-{sha[:12]}')
    finally:                                    # from the journal: what is on disk counts
        rows = sort_rows(journal_rows(out), tasks)
        write_atomic(out / RESULTS, results_csv(rows, grid_names, row_fields(spec.scenario)))
    wall = time.perf_counter() - started
    from ripf_nav.core.simulation.bench_runs import machine_info
    summary = {'spec': spec.as_dict(), 'spec_sha256': sha, 'spec_file': spec_file,
               'backend': backend, 'workers': None if address else workers,
               'address': address, 'tasks': len(tasks), 'tasks_run': len(pending),
               'tasks_resumed': len(tasks) - len(pending), 'wall_time_s': round(wall, 3),
               'versions': local_versions(), 'machine': machine_info(), 'rows': rows}
    write_atomic(out / SUMMARY, json.dumps(summary, indent=2) + '\n')
    from ripf_nav.report.sweep_plot import plot_sweep
    plot_sweep(out / FIGURE, rows, spec)
    return summary

"""
One ``ripf-nav sweep`` of >= 20,000 trials on every backend: wall time, trials/s, Dask overhead.

    python -m benchmarks.sweep_backends [--trials-per-task 400] [--seeds 5] [--json]

The spec: random dense map, point model, ri-apf and ri-apf-plus, k_att over five values, seeds
0..S-1 of ``--trials-per-task`` maps (2 x 5 x 5 x 400 = 20,000 trials by default). Runs, in
order: process with 1 and 2 workers, Dask ``LocalCluster`` with 2 workers, and an external
``dask scheduler`` with two ``dask worker`` processes (127.0.0.1, no dashboard). Every backend's
rows must equal process-1's. Then the per-task scheduler overhead is measured with 500 empty
tasks on the external cluster, and the 2-million-trial grid (10 x 10 gains x 5 seeds x 4
methods, in tasks of the size measured) is projected on 1, 8 and 64 workers from the mean task
time of the 1-worker run plus that overhead per task (one worker per core, each as fast as this
one; the load average is in the output).

Task size: 400 maps. The batched kernel's cost per cycle is mostly fixed Python overhead, so a
task's time grows slowly with its maps (100 maps about 2.3 s, 400 about 3.5 s loaded); 400 maps
keeps a task >= 1 s (Dask's per-task overhead, milliseconds, is then < 1 %) while 50 tasks still
balance over two workers.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any, Dict, List, Optional

from ripf_nav.core.simulation.bench_runs import machine_info
from ripf_nav.io.sweep_spec import parse_sweep_spec
from ripf_nav.tools.sweep import run_sweep

GRID_TRIALS = 2_000_000


def _noop(i: int) -> int:
    return i


def benchmark_spec(trials: int, seeds: int) -> Dict[str, Any]:
    """Return the benchmark's sweep spec (a mapping, as loaded YAML)."""
    return {'scenario': 'random_dense', 'model': 'point', 'methods': ['ri-apf', 'ri-apf-plus'],
            'trials': trials, 'seeds': seeds,
            'grid': {'k_att': [0.15, 0.2, 0.3, 0.45, 0.6]}}


class ExternalCluster:
    """A ``dask scheduler`` and ``workers`` ``dask worker`` subprocesses on 127.0.0.1."""

    def __init__(self, folder: Path, workers: int = 2):
        self.folder = folder
        self.workers = workers
        self.processes: List[subprocess.Popen] = []
        self.address = ''

    def __enter__(self) -> 'ExternalCluster':
        """Start the scheduler and the workers; wait until all workers have joined."""
        import distributed
        bindir = Path(sys.executable).parent
        # no dashboard; the health/metrics HTTP server binds 127.0.0.1 too (else 0.0.0.0)
        common = ['--no-dashboard', '--dashboard-address', '127.0.0.1:0', '--host', '127.0.0.1']
        self.folder.mkdir(parents=True, exist_ok=True)
        scheduler_file = self.folder / 'scheduler.json'
        self.processes.append(subprocess.Popen(
            [str(bindir / 'dask'), 'scheduler', *common, '--port', '0', '--scheduler-file',
             str(scheduler_file)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            start_new_session=True))
        deadline = time.monotonic() + 60
        while not scheduler_file.exists() or not scheduler_file.read_text().strip():
            if time.monotonic() > deadline:
                raise RuntimeError('the dask scheduler did not start')
            time.sleep(0.05)
        self.address = json.loads(scheduler_file.read_text())['address']
        for i in range(self.workers):
            self.processes.append(subprocess.Popen(
                [str(bindir / 'dask'), 'worker', self.address, *common, '--nthreads', '1',
                 '--name', f'w{i}'], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                start_new_session=True))
        with distributed.Client(self.address, timeout='30s') as client:
            client.wait_for_workers(self.workers, timeout=60)
        return self

    def __exit__(self, *exc) -> None:
        """Stop the workers and the scheduler (their process groups)."""
        for process in reversed(self.processes):
            os.killpg(process.pid, signal.SIGTERM)
        for process in self.processes:
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait(timeout=10)


def scheduler_overhead(address: str, tasks: int = 500) -> float:
    """Return the wall time per empty task [s] through the scheduler at ``address``."""
    import distributed
    with distributed.Client(address, timeout='30s') as client:
        client.gather(client.map(_noop, range(20), pure=False))     # warm up
        started = time.perf_counter()
        client.gather(client.map(_noop, range(tasks), pure=False))
        return (time.perf_counter() - started) / tasks


def measure(trials: int, seeds: int, out: Path) -> Dict[str, Any]:
    """Run the sweep on every backend into ``out``; return the measurements."""
    spec = parse_sweep_spec(benchmark_spec(trials, seeds), 'benchmark spec')
    tasks = len(spec.tasks())
    total_trials = tasks * trials
    runs: List[Dict[str, Any]] = []
    reference: Optional[list] = None
    overhead = None
    with ExternalCluster(out / 'dask') as cluster:
        for name, backend, workers, address in (
                ('process, 1 worker', 'process', 1, None),
                ('process, 2 workers', 'process', 2, None),
                ('dask LocalCluster, 2 workers', 'dask', 2, None),
                ('dask external scheduler, 2 workers', 'dask', 2, cluster.address)):
            load = os.getloadavg()[0]
            summary = run_sweep(spec, out / name.replace(' ', '_').replace(',', ''),
                                backend=backend, workers=workers, address=address)
            if reference is None:
                reference = summary['rows']
            runs.append({'name': name, 'backend': backend, 'workers': workers,
                         'wall_time_s': summary['wall_time_s'],
                         'trials_per_s': round(total_trials / summary['wall_time_s'], 1),
                         'load_average_1min_before': round(load, 2),
                         'rows_equal_process_1': summary['rows'] == reference})
        overhead = scheduler_overhead(cluster.address)
    base = {r['name']: r['wall_time_s'] for r in runs}
    for run in runs:
        if run['backend'] == 'dask':
            run['overhead_vs_process_2_pct'] = round(
                100 * (run['wall_time_s'] / base['process, 2 workers'] - 1), 1)
    per_trial = base['process, 1 worker'] / total_trials
    grid_tasks = -(-GRID_TRIALS // trials)      # tasks of the size measured here
    task_s = base['process, 1 worker'] / tasks
    projection = {str(w): round(-(-grid_tasks // w) * (task_s + overhead), 1)
                  for w in (1, 8, 64)}
    return {'spec': spec.as_dict(), 'tasks': tasks, 'trials_per_task': trials,
            'trials': total_trials, 'runs': runs,
            'task_time_s_mean_process_1': round(base['process, 1 worker'] / tasks, 3),
            'per_trial_s_process_1': per_trial,
            'scheduler_overhead_per_task_s': round(overhead, 5),
            'projection_2M_trials': {'tasks': grid_tasks, 'trials_per_task': trials,
                                     'task_time_s': round(task_s, 2),
                                     'wall_time_s_by_workers': projection},
            'machine': machine_info()}


def format_table(result: Dict[str, Any]) -> str:
    """Return the human-readable table of :func:`measure`'s result."""
    lines = [f"sweep of {result['trials']} trials: {result['tasks']} tasks of "
             f"{result['trials_per_task']} maps",
             f"{'backend':<38}{'wall [s]':>10}{'trials/s':>10}{'vs process-2':>14}"
             f"{'load (1 min)':>14}{'rows = process-1':>18}"]
    for run in result['runs']:
        over = run.get('overhead_vs_process_2_pct')
        lines.append(f"{run['name']:<38}{run['wall_time_s']:>10.1f}{run['trials_per_s']:>10.1f}"
                     f"{'' if over is None else f'{over:+.1f} %':>14}"
                     f"{run['load_average_1min_before']:>14.2f}"
                     f"{str(run['rows_equal_process_1']):>18}")
    proj = result['projection_2M_trials']
    lines.append(f"scheduler overhead {1000 * result['scheduler_overhead_per_task_s']:.2f} ms "
                 f"a task; 2M-trial grid = {proj['tasks']} tasks of {proj['trials_per_task']} "
                 f"maps, {proj['task_time_s']:.1f} s a task: " + ', '.join(
                     f'{w} worker(s) {s / 60:.1f} min'
                     for w, s in proj['wall_time_s_by_workers'].items()))
    return '\n'.join(lines)


def main(argv=None) -> int:
    """Run the benchmark; print the table (stderr with --json) and optionally the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--trials-per-task', type=int, default=400)
    parser.add_argument('--seeds', type=int, default=5)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix='sweep_backends_') as folder:
        result = measure(args.trials_per_task, args.seeds, Path(folder))
    print(format_table(result), file=sys.stderr if args.json else sys.stdout)
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write('\n')
    return 0 if all(r['rows_equal_process_1'] for r in result['runs']) else 1


if __name__ == '__main__':
    sys.exit(main())

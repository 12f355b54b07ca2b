"""
``ripf-nav sweep SPEC.yaml``: a parameter study on a process pool or a Dask cluster.

``sweep SPEC.yaml --out DIR [--backend process|dask] [--address tcp://HOST:PORT] [--workers N]
[--json]``
    Expands the spec (:mod:`ripf_nav.io.sweep_spec`) into tasks (method, grid point, seed), each
    run on exactly ``bench``'s maps for that seed, and writes ``DIR/results.csv``,
    ``DIR/summary.json`` and ``DIR/sweep.png`` (:mod:`ripf_nav.tools.sweep`). Rerunning into the
    same DIR skips finished tasks. ``--workers`` defaults to 1, as ``bench``: the machine may be
    shared, and a sweep that should use every core says so.

Exit codes: 0 ok; 2 bad input with a one-line reason (a bad spec field, another spec's DIR,
Dask not installed, workers of another version); 130 interrupted (the finished rows are kept;
rerun to resume). A tqdm bar over tasks goes to stderr when it is a terminal.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys

from ripf_nav.cli.bench import progress_bar
from ripf_nav.cli.common import human_stream, UsageError


def command_sweep(args: argparse.Namespace) -> int:
    """Run ``ripf-nav sweep``; return the exit code."""
    from ripf_nav.io.sweep_spec import load_sweep_spec
    from ripf_nav.tools.sweep import run_sweep, SweepError, WorkerLost
    if args.workers is not None and args.workers < 1:
        raise UsageError(f'--workers {args.workers}: must be >= 1')
    if args.address and args.backend != 'dask':
        raise UsageError('--address: only with --backend dask')
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f'--out {args.out}: exists and is not a directory')
    human = human_stream(args)
    workers = args.workers or 1
    if args.address and args.workers is not None:
        print(f'ripf-nav sweep: note: --workers {args.workers} ignored with --address (the '
              "scheduler's workers run the tasks)", file=sys.stderr)
    spec = load_sweep_spec(args.spec)
    total = len(spec.methods) * len(spec.grid_points()) * len(spec.seeds)
    try:
        with progress_bar(total, 'sweep', unit='task') as update:
            summary = run_sweep(spec, out, backend=args.backend, workers=workers,
                                address=args.address, progress=update, spec_file=args.spec)
    except SweepError as error:
        print(f'ripf-nav sweep: error: {error}', file=sys.stderr)
        return 2
    except WorkerLost as error:
        print(f'ripf-nav sweep: failed: {error}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f'ripf-nav sweep: interrupted; finished rows are in {out}; rerun the same '
              'command to resume', file=sys.stderr)
        return 130
    print(f"sweep {spec.scenario_name}: {summary['tasks']} tasks ({summary['tasks_resumed']} "
          f"resumed), {summary['tasks'] * spec.trials} trials, {summary['wall_time_s']:.2f} s "
          f"wall on {args.backend}; wrote {out / 'results.csv'}, {out / 'summary.json'}, "
          f"{out / 'sweep.png'}", file=human)
    if args.json:
        json.dump(summary, sys.stdout, indent=2)
        sys.stdout.write('\n')
    return 0


def add_parser(subparsers) -> argparse.ArgumentParser:
    """
    Register ``sweep`` on the ``ripf-nav`` subparsers.

    Parameters
    ----------
    subparsers
        ``parser.add_subparsers(...)`` of the ``ripf-nav`` parser.

    Returns
    -------
    argparse.ArgumentParser
        The ``sweep`` parser; it sets ``handler`` (returns an exit code).

    """
    parser = subparsers.add_parser(
        'sweep', help='parameter grid x methods x seeds on a process pool or a Dask cluster',
        description='Run a sweep spec (scenario, model, methods, trials, seeds, grid, set): '
        "every (method, grid point, seed) on bench's maps; results.csv, summary.json and "
        'sweep.png in --out; resumable.')
    parser.add_argument('spec', metavar='SPEC.yaml', help='sweep spec (INTERFACES.md, Files)')
    parser.add_argument('--backend', choices=('process', 'dask'), default='process',
                        help='process: a local process pool (default); dask: dask.distributed '
                        "(pip install 'ripf_nav[dask]')")
    parser.add_argument('--address', metavar='ADDR',
                        help='Dask scheduler, e.g. tcp://HOST:8786 (default: a local cluster '
                        'on 127.0.0.1 with --workers workers, no dashboard)')
    parser.add_argument('--workers', type=int, default=None,
                        help='worker processes (default 1); ignored with --address')
    parser.add_argument('--out', required=True, metavar='DIR', help='output directory')
    parser.add_argument('--json', action='store_true', help='print the summary JSON')
    parser.set_defaults(handler=command_sweep)
    return parser

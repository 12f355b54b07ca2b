"""
``ripf-nav bench`` and ``ripf-nav reproduce``: the paper's Monte-Carlo table and figures.

``bench [--scenario random_dense] [--trials 100] [--seed S] [--method ...] [--model M]
[--obstacles markers|scan] [--workers N] [--params FILE] [--set NAME=VALUE] [--per-trial]
[--json] [--out DIR]``
    Every method on the same seeded maps (:mod:`ripf_nav.core.simulation.monte_carlo`); a table of
    successes, collisions, timeouts and the path length of the successes (mean, sample std), with
    the paper's Table 2 beside it on ``random_dense``.  On a moving scenario: seeded jittered
    variations, seen through obstacle lists or the simulated LiDAR (``--obstacles``), every model
    batched over the trials; ``--model dynamics --obstacles scan`` is the deployment
    configuration.
``reproduce [--out DIR] [--trials 100] [--seeds 5] [--workers N] [--skip-sensitivity]``
    Table 2, Fig. 3, Fig. 9, Fig. 10 and the sensitivity tables as PNGs and one JSON summary
    (:mod:`ripf_nav.report.reproduce`).

Exit codes: 0 ok; 2 bad input with a one-line reason naming it. With ``--json`` one JSON
document goes to stdout and human text to stderr.  A progress bar (tqdm) is drawn only when
stderr is a terminal.
"""

from __future__ import annotations

import argparse
from contextlib import contextmanager
import json
from pathlib import Path
import sys
import time
from typing import Any, Dict, Iterator, List

from ripf_nav.cli.common import human_stream, parse_methods, UsageError

PAPER_METHODS = 'tapf,rt-apf,ri-apf'


@contextmanager
def progress_bar(total: int, description: str, unit: str = 'cycle') -> Iterator[Any]:
    """Draw a tqdm bar on stderr when stderr is a terminal, else nothing; yield ``update(n)``."""
    if not sys.stderr.isatty():
        yield None
        return
    from tqdm import tqdm
    bar = tqdm(total=total, desc=description, unit=unit, file=sys.stderr, leave=False,
               dynamic_ncols=True, mininterval=0.2)
    try:
        yield bar.update
    finally:
        bar.close()


def _positive(name: str, value: int) -> int:
    if value < 1:
        raise UsageError(f'{name} {value}: must be >= 1')
    return value


def bench_setup(args: argparse.Namespace):
    """Return the :class:`~ripf_nav.core.simulation.bench_runs.BenchSetup` ``args`` describe."""
    from ripf_nav.core.simulation.bench_runs import BenchSetup
    from ripf_nav.io.config import effective_params, parse_set_options
    from ripf_nav.io.scenarios import load_scenario
    trials = _positive('--trials', args.trials)
    if args.seed is not None and args.seed < 0:
        raise UsageError(f'--seed {args.seed}: must be >= 0')
    scenario = load_scenario(args.scenario)
    methods = parse_methods(args.method)
    overrides = parse_set_options(args.set)
    if args.model:
        overrides['model'] = args.model
    params, sim = [], None
    for method in methods:
        planner, sim = effective_params(scenario, args.params, {**overrides, 'method': method})
        params.append(planner)
    seed = args.seed
    if seed is None:
        seed = scenario.random.seed if scenario.random is not None else 0
    return BenchSetup(scenario=scenario, methods=tuple(methods), params=tuple(params), sim=sim,
                      trials=trials, seed=seed)


def format_table(report: Dict[str, Any]) -> str:
    """Format one ``bench`` report as a table (ours beside the paper's where it has one)."""
    from ripf_nav.core.simulation.trial_stats import BEYOND_LABEL, BEYOND_METHODS
    from ripf_nav.report.table2 import no_path_line
    lines = [f"{report['scenario']}: {report['trials']} maps (seed {report['seed']}), "
             f"{report['model']} model, {report.get('wall_time_s', 0.0):.2f} s wall, "
             f"{report.get('workers', 1)} worker(s)",
             f"{'method':<12}{'success':>8}{'collision':>10}{'timeout':>8}"
             f"{'(near goal)':>12}   {'path length of successes [m]':<30}"
             f"{'paper: success':>15}  {'paper path length [m]':<22}"]
    for row in report['results']:
        if row['path_length_mean_m'] is None:
            ours = '-'
        elif row['path_length_std_m'] is None:
            ours = f"{row['path_length_mean_m']:.2f}"
        else:
            ours = f"{row['path_length_mean_m']:.2f} +- {row['path_length_std_m']:.2f}"
        paper = row['paper']
        if paper:
            theirs = (f"{paper['success']:>15}  {paper['path_length_mean_m']:.2f} +- "
                      f"{paper['path_length_std_m']:.2f}")
        elif row['method'] in BEYOND_METHODS:
            theirs = f"{'-':>15}  - ({BEYOND_LABEL})"
        else:
            theirs = f"{'-':>15}  -"
        lines.append(f"{row['method']:<12}{row['success']:>8}{row['collision']:>10}"
                     f"{row['timeout']:>8}{row['timeout_near_goal']:>12}   {ours:<30}{theirs}")
    lines.append('mean +- sample std (ddof = 1) over successful runs; "near goal": timeouts '
                 'ending within d* of the goal (GNRON)')
    no_path = report.get('no_path')
    if no_path is not None:
        where = ', '.join(f"{row['method']} {row['success_where_path']}"
                          for row in report['results'])
        lines.append(f"{no_path_line(no_path, report['trials'])}; successes on the "
                     f"{no_path['maps_with_path']} with a path: {where}")
    return '\n'.join(lines)


def command_bench(args: argparse.Namespace) -> int:
    """Run ``ripf-nav bench``: Monte-Carlo runs on seeded maps, every method on the same maps."""
    from ripf_nav.core.schema import as_dict
    from ripf_nav.core.simulation.bench_runs import (bench_report, machine_info,
                                                     obstacle_source_problem, progress_total,
                                                     run_methods)
    workers = _positive('--workers', args.workers)
    setup = bench_setup(args)
    if setup.scenario.dynamic:
        return command_bench_world(args, setup)
    problem = obstacle_source_problem(setup.scenario, setup.sim.model, args.obstacles)
    if problem:
        raise UsageError(f'--obstacles {args.obstacles}: {problem}')
    out = Path(args.out) if args.out else None
    if out is not None and out.exists() and not out.is_dir():
        raise UsageError(f'--out {args.out}: exists and is not a directory')
    total = progress_total(setup.sim, setup.trials * len(setup.methods), workers)
    started = time.perf_counter()
    with progress_bar(total, f'bench {setup.scenario.name}') as update:
        results, digests, maps = run_methods(setup, workers=workers, progress=update)
    wall = time.perf_counter() - started
    report = bench_report(setup, results, digests, per_trial=args.per_trial, maps=maps)
    parameters = as_dict(setup.params[0])
    parameters.pop('method')
    report.update(wall_time_s=round(wall, 3), workers=workers,
                  parameters={**parameters, **as_dict(setup.sim)},
                  overrides=list(args.set), machine=machine_info())
    text = format_table(report)
    print(text, file=human_stream(args))
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / 'bench.json').write_text(json.dumps(report, indent=2) + '\n')
        (out / 'bench.txt').write_text(text + '\n')
        from ripf_nav.report.reproduce import plot_bench_table
        figure = plot_bench_table(out / 'bench.png', report)
        print(f'wrote {out / "bench.json"}, {out / "bench.txt"}, {figure}',
              file=human_stream(args))
    if args.json:
        json.dump(report, sys.stdout, indent=2)
        sys.stdout.write('\n')
    return 0


def command_bench_world(args: argparse.Namespace, setup) -> int:
    """
    Run ``bench`` on a scenario with moving obstacles or walls: seeded jittered variations.

    Trial i runs on the i-th ``world.jittered(rng)`` of ``numpy.random.default_rng(seed)``;
    every method, obstacle source and worker count sees the same variations, and with
    ``--obstacles scan`` trial i's LiDAR noise is its own stream
    (:func:`ripf_nav.core.simulation.bench_runs.lidar_seed`), so the rows do not depend on
    ``--workers``.
    """
    from ripf_nav.core.schema import as_dict
    from ripf_nav.core.simulation.bench_runs import (machine_info, obstacle_source_problem,
                                                     run_world_methods, world_bench_report,
                                                     world_progress_total)
    if setup.scenario.random is not None:
        raise UsageError(f'--scenario {args.scenario}: moving obstacles with a random block are '
                         'not supported by bench')
    if args.out:
        raise UsageError('--out: not supported for moving scenarios (use --json)')
    problem = obstacle_source_problem(setup.scenario, setup.sim.model, args.obstacles)
    if problem:
        raise UsageError(f'--obstacles {args.obstacles}: {problem}')
    workers = args.workers
    started = time.perf_counter()
    with progress_bar(world_progress_total(setup, workers), f'bench {setup.scenario.name}'
                      ) as update:
        results, digest = run_world_methods(setup, progress=update, obstacles=args.obstacles,
                                            workers=workers)
    wall = time.perf_counter() - started
    report = world_bench_report(setup, results, digest, per_trial=args.per_trial,
                                obstacles=args.obstacles)
    parameters = as_dict(setup.params[0])
    parameters.pop('method')
    report.update(wall_time_s=round(wall, 3), workers=workers,
                  parameters={**parameters, **as_dict(setup.sim)},
                  overrides=list(args.set), machine=machine_info())
    out = human_stream(args)
    print(f"{report['scenario']}: {report['trials']} jittered variations (seed "
          f"{report['seed']}), {report['model']} model, {args.obstacles}, {wall:.2f} s wall, "
          f'{workers} worker(s)', file=out)
    print(f"{'method':<12}{'success':>8}{'collision':>10}{'(standing)':>11}{'timeout':>8}"
          f"{'clearance median / p5 [m]':>28}{'time to goal median [s]':>25}", file=out)
    for row in report['results']:
        clearance = ' / '.join('-' if value is None else str(value) for value in (
            row['min_clearance_median_m'], row['min_clearance_p5_m']))
        goal = row['time_to_goal_median_s']         # None: no success
        print(f"{row['method']:<12}{row['success']:>8}{row['collision']:>10}"
              f"{row['collision_stationary']:>11}{row['timeout']:>8}{clearance:>28}"
              f"{'-' if goal is None else goal:>25}", file=out)
    if args.json:
        json.dump(report, sys.stdout, indent=2)
        sys.stdout.write('\n')
    return 0


def command_reproduce(args: argparse.Namespace) -> int:
    """Run ``ripf-nav reproduce``: every table and figure a simulation can regenerate."""
    from ripf_nav.report.reproduce import run_reproduction
    trials = _positive('--trials', args.trials)
    seeds = _positive('--seeds', args.seeds)
    workers = _positive('--workers', args.workers)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f'--out {args.out}: exists and is not a directory')
    human = human_stream(args)

    def log(message: str) -> None:
        print(message, file=human, flush=True)

    summary = run_reproduction(out, trials=trials, seeds=seeds, workers=workers,
                               sensitivity=not args.skip_sensitivity, log=log,
                               progress_factory=progress_bar)
    if args.json:
        json.dump(summary, sys.stdout, indent=2)
        sys.stdout.write('\n')
    return 0


def add_bench_subcommands(subparsers) -> List[argparse.ArgumentParser]:
    """
    Register ``bench`` and ``reproduce`` on the ``ripf-nav`` subparsers.

    Parameters
    ----------
    subparsers
        ``parser.add_subparsers(...)`` of the ``ripf-nav`` parser.

    Returns
    -------
    list of argparse.ArgumentParser
        The ``bench`` and ``reproduce`` parsers; each sets ``handler`` (returns an exit code).

    """
    bench = subparsers.add_parser(
        'bench', help='Monte-Carlo runs on seeded random maps (Table 2)',
        description='Every method on the same seeded maps; successes, collisions, timeouts '
        "and the path length of the successes, beside the paper's Table 2 on random_dense.")
    bench.add_argument('--scenario', default='random_dense',
                       help='shipped scenario name or path (default: random_dense)')
    bench.add_argument('--method', default=PAPER_METHODS,
                       help=f'one method, a comma-separated list, or all (default: '
                       f"{PAPER_METHODS}, the paper's three)")
    bench.add_argument('--trials', type=int, default=100,
                       help='number of maps (default 100, as the paper)')
    bench.add_argument('--seed', type=int, default=None,
                       help="seed of numpy default_rng for the maps (default: the scenario's "
                       'random.seed, 0 for random_dense)')
    bench.add_argument('--model', choices=('point', 'unicycle', 'dynamics'),
                       help="motion model (default: the scenario's, else point); point and "
                       'unicycle run all trials as one batch; dynamics (the adaptive controller '
                       'and uncertain dynamics) loops over the trials of a static map, a few '
                       "seconds each, and runs a moving scenario's trials as one batch")
    bench.add_argument('--obstacles', choices=('markers', 'scan'), default='markers',
                       help='moving scenarios: what the planner sees, the 10 Hz obstacles lists '
                       '(markers, default) or the simulated LDS-01 only (scan); --model dynamics '
                       '--obstacles scan is the deployment configuration')
    bench.add_argument('--workers', type=int, default=1,
                       help='worker processes; the trials are split between them and the '
                       'results are identical to --workers 1 (default 1)')
    bench.add_argument('--params', metavar='FILE',
                       help='planner parameter file (ripf_planner: ros__parameters:)')
    bench.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                       help='override one parameter for every method (YAML value); repeatable')
    bench.add_argument('--per-trial', action='store_true',
                       help='add per_trial records (outcome, path length, cycles, final '
                       'position of every map) to each result')
    bench.add_argument('--out', metavar='DIR',
                       help='also write bench.json, bench.txt and bench.png to DIR '
                       '(static maps; a moving scenario: use --json)')
    bench.add_argument('--json', action='store_true', help='print one JSON document')
    bench.set_defaults(handler=command_bench)

    reproduce = subparsers.add_parser(
        'reproduce', help="regenerate the paper's simulated tables and figures",
        description='Table 2 (with seeds for 95 % intervals), Fig. 3, Fig. 9, Fig. 10 and '
        'sensitivity tables, as PNGs and reproduction.json in --out.')
    reproduce.add_argument('--out', default='out/reproduction',
                           help='output folder (default: out/reproduction)')
    reproduce.add_argument('--trials', type=int, default=100,
                           help='maps per seed (default 100, as the paper)')
    reproduce.add_argument('--seeds', type=int, default=5,
                           help='independent map batches, seeds 0..S-1 (default 5)')
    reproduce.add_argument('--workers', type=int, default=1,
                           help='worker processes for the Monte-Carlo runs (default 1)')
    reproduce.add_argument('--skip-sensitivity', action='store_true',
                           help='only Table 2 and the figures')
    reproduce.add_argument('--json', action='store_true', help='print the JSON summary')
    reproduce.set_defaults(handler=command_reproduce)
    return [bench, reproduce]

"""
Benchmark runs: every method on the same seeded maps or jittered worlds, and their reports.

``ripf-nav bench``, ``reproduce`` and the sweep tasks share this pipeline: the maps of a seed
(:func:`bench_maps`), a batch split over worker processes (:func:`run_batch`, results do not
depend on the split), and the ``bench`` JSON (:func:`bench_report`, :func:`world_bench_report`).
A moving scenario's variations (:func:`run_world_methods`) run in batches of trials too, every
model and obstacle source (the deployment configuration: the dynamics model seeing only the
simulated LiDAR) batched and split over workers the same way.

The module is over 400 lines because the static maps' and the moving worlds' benchmarks share
their setup, their split over workers and their report: each half is a few functions that the
other's callers (``bench``, the sweep, the benchmarks) use beside it.
"""

from __future__ import annotations

import dataclasses
import hashlib
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ripf_nav.core.params import PlannerParams, SimulationParams
from ripf_nav.core.planning.reachability import count_reasons, no_path_reasons, PATH
from ripf_nav.core.simulation.monte_carlo import (fast_path_supported, Progress, run_trials,
                                                  run_trials_reference, TrialResults)
from ripf_nav.core.simulation.offline_loop import COLLISION, OUTCOME_NAMES, simulate, SUCCESS
from ripf_nav.core.simulation.scenarios import Scenario
from ripf_nav.core.simulation.trial_stats import maps_digest, paper_numbers, summarize


@dataclasses.dataclass(frozen=True)
class BenchSetup:
    """Everything one benchmark run needs: maps, methods and their effective parameters."""

    scenario: Scenario
    methods: Tuple[str, ...]
    params: Tuple[PlannerParams, ...]  #: one per method
    sim: SimulationParams
    trials: int
    seed: int


def with_random(scenario: Scenario, **changes: Any) -> Scenario:
    """
    Return a copy of ``scenario`` whose random generator has ``changes``.

    ``changes`` are fields of the random generator (e.g. radius, region).
    """
    if scenario.random is None:
        raise ValueError(f'scenario {scenario.name!r} has no random generator')
    return dataclasses.replace(scenario, random=dataclasses.replace(scenario.random, **changes))


def bench_maps(scenario: Scenario, trials: int, seed: int
               ) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Start ``(T, 3)``, goal ``(T, 2)``, centres ``(T, N, 2)``, radii ``(T, N)`` of the maps."""
    centres, radii = scenario.obstacles(trials, seed)
    start = np.tile(np.asarray(scenario.start, float), (trials, 1))
    goal = np.tile(np.asarray(scenario.goal, float), (trials, 1))
    return start, goal, centres, radii


def dynamics_motion_factory(start_pose: np.ndarray, params: PlannerParams,
                            sim: SimulationParams):
    """
    Build the per-trial dynamics (3) with the adaptive controller (20)-(25).

    The same closed loop as ``plan --model dynamics``.
    """
    from ripf_nav.core.control.closed_loop import DynamicsMotion
    from ripf_nav.core.control.controller import ControllerParams
    from ripf_nav.core.control.velocity_tracking import make_tracking_setup
    controller = ControllerParams(mode='adaptive', v_max=params.v_max,
                                  omega_max=params.omega_max)
    return DynamicsMotion(np.asarray(start_pose), make_tracking_setup(
        controller_params=controller, duration=sim.max_cycles * sim.dt))


def _run_chunk(args: Tuple) -> TrialResults:
    """Worker entry point: one contiguous chunk of the interleaved batch."""
    start, goal, centres, radii, params, index, sim, progress = args
    if sim.model == 'dynamics':
        return run_trials_reference(start, goal, centres, radii, params, index, sim, progress,
                                    motion_factory=dynamics_motion_factory)
    if all(fast_path_supported(p, sim) for p in params):
        return run_trials(start, goal, centres, radii, params, index, sim, progress)
    return run_trials_reference(start, goal, centres, radii, params, index, sim, progress)


_WORKER_COUNTER = None


def _init_worker(counter) -> None:
    global _WORKER_COUNTER
    _WORKER_COUNTER = counter


def _worker_progress(cycles: int) -> None:
    with _WORKER_COUNTER.get_lock():
        _WORKER_COUNTER.value += cycles


def _run_chunk_in_worker(args: Tuple) -> TrialResults:
    return _run_chunk(args[:-1] + ((_worker_progress if _WORKER_COUNTER is not None
                                    else None),))


def run_batch(start: np.ndarray, goal: np.ndarray, centres: np.ndarray, radii: np.ndarray,
              params: Sequence[PlannerParams], method_index: np.ndarray,
              sim: SimulationParams, workers: int = 1, progress: Optional[Progress] = None,
              ) -> TrialResults:
    """
    Run a batch, optionally split into ``workers`` processes; results do not depend on it.

    ``progress`` receives cycles advanced, ``sim.max_cycles`` per chunk in total for the batched
    models and per trial for the dynamics model; :func:`progress_total` gives the total.
    """
    trials = start.shape[0]
    workers = max(1, min(int(workers), trials))
    if workers == 1:
        return _run_chunk((start, goal, centres, radii, tuple(params), method_index, sim,
                           progress))
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, wait, FIRST_COMPLETED
    bounds = np.linspace(0, trials, workers + 1).round().astype(int)
    chunks = [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
    context = multiprocessing.get_context()
    counter = context.Value('q', 0)
    with ProcessPoolExecutor(len(chunks), mp_context=context, initializer=_init_worker,
                             initargs=(counter,)) as pool:
        futures = [pool.submit(_run_chunk_in_worker,
                               (start[c], goal[c], centres[c], radii[c], tuple(params),
                                method_index[c], sim, None)) for c in chunks]
        reported = 0
        pending = set(futures)
        while pending:
            _, pending = wait(pending, timeout=0.1, return_when=FIRST_COMPLETED)
            if progress is not None:
                value = counter.value
                if value > reported:
                    progress(value - reported)
                    reported = value
        parts = [f.result() for f in futures]
    return TrialResults(*(np.concatenate([getattr(p, name) for p in parts])
                          for name in TrialResults._fields))


def progress_total(sim: SimulationParams, trials: int, workers: int) -> int:
    """Total that :func:`run_batch`'s progress callback counts up to."""
    if sim.model == 'dynamics':
        return sim.max_cycles * trials
    workers = max(1, min(int(workers), trials))
    return sim.max_cycles * workers


def interleaved(trials: int, methods: int) -> Tuple[np.ndarray, np.ndarray]:
    """
    Map-major order of a (map, method) batch: map index and method index per row.

    Map-major keeps the chunks of a split batch alike (each gets every method).
    """
    return np.repeat(np.arange(trials), methods), np.tile(np.arange(methods), trials)


def run_methods(setup: BenchSetup, workers: int = 1, progress: Optional[Progress] = None,
                maps: Optional[Tuple[np.ndarray, ...]] = None
                ) -> Tuple[Dict[str, TrialResults], Dict[str, str], Tuple[np.ndarray, ...]]:
    """
    Every method on the same ``setup.trials`` maps (drawn with ``setup.seed``).

    Returns per-method :class:`TrialResults` (trials in map order), per-method digests of the
    maps each method actually ran on, and the maps ``(start, goal, centres, radii)``.
    """
    if maps is None:
        maps = bench_maps(setup.scenario, setup.trials, setup.seed)
    start, goal, centres, radii = maps
    map_row, method_row = interleaved(setup.trials, len(setup.methods))
    batch = run_batch(start[map_row], goal[map_row], centres[map_row], radii[map_row],
                      setup.params, method_row, setup.sim, workers, progress)
    results: Dict[str, TrialResults] = {}
    digests: Dict[str, str] = {}
    for m, method in enumerate(setup.methods):
        rows = np.flatnonzero(method_row == m)
        results[method] = TrialResults(*(getattr(batch, name)[rows]
                                         for name in TrialResults._fields))
        digests[method] = maps_digest(centres[map_row[rows]], radii[map_row[rows]])
    return results, digests, maps


def maps_with_path(maps: Tuple[np.ndarray, ...], params: PlannerParams
                   ) -> Tuple[np.ndarray, Dict[str, int]]:
    """
    Return which maps have a collision-free path, and the count of each reason of the others.

    ``maps`` is ``(start, goal, centres, radii)`` (:func:`bench_maps`); the robot radius and
    goal tolerance are ``params``'s (:func:`ripf_nav.core.planning.reachability.no_path_reasons`).
    The counts are ``{maps_with_path, goal_covered, start_covered, separated}``.
    """
    start, goal, centres, radii = maps
    reasons = no_path_reasons(start, goal, centres, radii, params.robot_radius,
                              params.goal_tolerance)
    counts = count_reasons(reasons)
    return reasons == PATH, {'maps_with_path': counts.pop('path'), **counts}


def bench_report(setup: BenchSetup, results: Dict[str, TrialResults], digests: Dict[str, str],
                 per_trial: bool = False,
                 maps: Optional[Tuple[np.ndarray, ...]] = None) -> Dict[str, Any]:
    """
    Build the ``bench`` JSON document (INTERFACES.md), with extra fields.

    With ``maps`` (:func:`run_methods`'s third value) the maps without a path are counted
    apart (``no_path``, :func:`maps_with_path`) and every row gets ``success_where_path``.
    """
    goal = np.asarray(setup.scenario.goal, float)
    has_path = None
    rows: List[Dict[str, Any]] = []
    report: Dict[str, Any] = {'scenario': setup.scenario.name, 'trials': setup.trials,
                              'seed': setup.seed, 'model': setup.sim.model}
    if maps is not None:
        has_path, report['no_path'] = maps_with_path(maps, setup.params[0])
    for method, params in zip(setup.methods, setup.params):
        result = results[method]
        row: Dict[str, Any] = {'method': method}
        row.update(summarize(result, goal, params.d_safe))
        if has_path is not None:
            row['success_where_path'] = int((has_path & (result.outcome == SUCCESS)).sum())
        row['paper'] = paper_numbers(setup.scenario.name, method)
        row['maps_sha256'] = digests[method]
        if per_trial:
            row['per_trial'] = [
                {'map': i, 'outcome': OUTCOME_NAMES[int(o)], 'path_length_m': float(length),
                 'cycles': int(c), 'final_position': [float(v) for v in final]}
                for i, (o, length, c, final) in enumerate(zip(
                    result.outcome, result.path_length, result.cycles, result.final_position))]
        rows.append(row)
    report['results'] = rows
    return report


def machine_info() -> Dict[str, Any]:
    """Platform, Python, numpy, CPU count and load average (other work sharing the machine)."""
    import os
    import platform
    info = {'platform': platform.platform(), 'python': platform.python_version(),
            'implementation': platform.python_implementation(), 'numpy': np.__version__,
            'cpu_count': os.cpu_count(), 'processor': platform.processor() or platform.machine()}
    if hasattr(os, 'getloadavg'):
        info['load_average_1_5_15min'] = [round(v, 2) for v in os.getloadavg()]
    return info


# --------------------------------------------------------------------------- moving scenarios


def world_variations(scenario: Scenario, trials: int, seed: int) -> List[Any]:
    """Return the ``trials`` seeded variations (jitter) of a moving scenario's world."""
    rng = np.random.default_rng(seed)
    base = scenario.world
    return [base.jittered(rng) for _ in range(trials)]


#: Obstacle sources of a moving bench: 10 Hz ``obstacles`` lists, or the simulated LiDAR only.
OBSTACLE_SOURCES = ('markers', 'scan')


def obstacle_source_problem(scenario: Scenario, model: str, obstacles: str) -> Optional[str]:
    """
    Return why ``obstacles`` cannot be seen on ``scenario`` with ``model``, or None.

    The rule of ``bench --obstacles`` and of a sweep spec's ``obstacles``: the LiDAR only on a
    scenario with moving obstacles or walls, and only for a model with a heading.
    """
    if obstacles == 'markers':
        return None
    if not scenario.dynamic:
        return (f'needs a scenario with moving obstacles or walls ({scenario.name} is a static '
                'map: the planner knows every circle)')
    if model == 'point':
        return ('needs the unicycle or dynamics model (the LiDAR turns with the robot; the '
                'point model has no heading to scan from)')
    return None


#: Most trials in one batch of a moving bench (a worker runs its share in such batches).
WORLD_BATCH = 256

#: The RunResult fields of one trial each, joined along the trial axis.
RUN_FIELDS = ('outcome', 'path_length', 'cycles', 'final_position', 'min_clearance',
              'stationary', 'person_clearance', 'discomfort_time', 'safety_states')


def lidar_seed(seed: int, trial: int) -> Tuple[int, int]:
    """
    Return the seed of trial ``trial``'s LiDAR noise: ``numpy.random.default_rng([seed, trial])``.

    One stream per trial (never one shared by a batch), distinct from the variations'
    ``default_rng(seed)``: trial i's scans do not depend on how the trials are batched or split
    over workers, and no two trials or seeds share a stream.
    """
    return (int(seed), int(trial))


def concatenate_runs(parts: Sequence[Any]) -> Any:
    """Join :class:`RunResult` s of consecutive trials along the trial axis (no trace)."""
    return parts[0]._replace(trace=None, **{
        name: np.concatenate([getattr(p, name) for p in parts])
        for name in RUN_FIELDS if getattr(parts[0], name) is not None})


def run_world_chunk(worlds: Sequence[Any], trials: np.ndarray, start: np.ndarray,
                    goal: np.ndarray, params: PlannerParams, sim: SimulationParams,
                    obstacles: str, seed: int) -> Any:
    """
    Run trials ``trials`` (their ``worlds``) of a moving bench as one batch; a RunResult.

    The planner sees the world through 10 Hz ``obstacles`` lists (markers) or the simulated
    LiDAR only (scan: :class:`ripf_nav.core.simulation.scan_batch.BatchScanSensor`, trial i's
    noise from :func:`lidar_seed`); the unicycle and point models are
    :func:`ripf_nav.core.simulation.offline_loop.simulate`'s own, the dynamics model is
    :class:`ripf_nav.core.control.batched_tracking.BatchedDynamicsMotion` (the closed loop of
    ``plan --model dynamics`` for every trial at once).
    """
    from ripf_nav.core.simulation.world import WorldBatch
    motion = sensor = None
    if sim.model == 'dynamics':
        from ripf_nav.core.control.batched_tracking import BatchedDynamicsMotion
        one = dynamics_motion_factory(start[0], params, sim)
        motion = BatchedDynamicsMotion(start, one.setup, one.substep)
    if obstacles == 'scan':
        from ripf_nav.core.simulation.scan_batch import BatchScanSensor
        sensor = BatchScanSensor(worlds, [lidar_seed(seed, i) for i in trials])
    return simulate(start, goal, None, None, params, sim, motion=motion,
                    world=WorldBatch(worlds), sensor=sensor)


def _run_world_task(args: Tuple) -> Any:
    return run_world_chunk(*args)


def world_chunks(trials: int, workers: int) -> List[slice]:
    """
    Split ``trials`` into contiguous chunks: at least one per worker, none over WORLD_BATCH.

    Results do not depend on the split (every array of a moving run is per trial).
    """
    workers = max(1, min(int(workers), trials))
    count = max(workers, -(-trials // WORLD_BATCH))
    count = -(-count // workers) * workers          # a whole number of chunks per worker
    count = min(count, trials)
    bounds = np.linspace(0, trials, count + 1).round().astype(int)
    return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


def world_progress_total(setup: BenchSetup, workers: int = 1) -> int:
    """Total that :func:`run_world_methods`'s progress callback counts up to."""
    return setup.sim.max_cycles * len(setup.methods) * len(world_chunks(setup.trials, workers))


def run_world_methods(setup: BenchSetup, progress: Optional[Progress] = None,
                      obstacles: str = 'markers', workers: int = 1
                      ) -> Tuple[Dict[str, Any], str]:
    """
    Every method on the same jittered variations of a moving scenario (one per trial).

    Each method's trials run in batches (:func:`world_chunks`, :func:`run_world_chunk`), split
    over ``workers`` processes; every model and obstacle source is batched over the trials and
    a trial's result does not depend on the batch or the split.  ``progress`` receives
    ``sim.max_cycles`` per batch done.  Returns per-method
    :class:`ripf_nav.core.simulation.offline_loop.RunResult` (trials in order) and a digest of
    the variations (start times and speeds of every trial's obstacles).
    """
    if obstacles not in OBSTACLE_SOURCES:
        raise ValueError(f'obstacles = {obstacles!r}: must be one of {OBSTACLE_SOURCES}')
    worlds = world_variations(setup.scenario, setup.trials, setup.seed)
    start = np.tile(np.asarray(setup.scenario.start, float), (setup.trials, 1))
    goal = np.tile(np.asarray(setup.scenario.goal, float), (setup.trials, 1))
    chunks = world_chunks(setup.trials, workers)
    index = np.arange(setup.trials)
    tasks = [(worlds[c], index[c], start[c], goal[c], params, setup.sim, obstacles, setup.seed)
             for params in setup.params for c in chunks]
    if min(int(workers), setup.trials) <= 1:
        parts = []
        for task in tasks:
            parts.append(run_world_chunk(*task))
            if progress is not None:
                progress(setup.sim.max_cycles)
    else:
        from concurrent.futures import as_completed, ProcessPoolExecutor
        with ProcessPoolExecutor(min(int(workers), len(tasks))) as pool:
            futures = [pool.submit(_run_world_task, task) for task in tasks]
            for future in as_completed(futures):
                if progress is not None:
                    progress(setup.sim.max_cycles)
            parts = [future.result() for future in futures]
    results = {method: concatenate_runs(parts[m * len(chunks):(m + 1) * len(chunks)])
               for m, method in enumerate(setup.methods)}
    return results, variations_digest(worlds)


def variations_digest(worlds: Sequence[Any]) -> str:
    """Return the digest of jittered variations: start times and speeds of their obstacles."""
    digest = hashlib.sha256()
    for world in worlds:
        digest.update(np.ascontiguousarray(world.start_time).tobytes())
        digest.update(np.ascontiguousarray(world.speed).tobytes())
        digest.update(np.ascontiguousarray(world.velocity).tobytes())
    return digest.hexdigest()[:16]


def person_statistics(run, dt: float) -> Dict[str, Any]:
    """
    Return a moving run's statistics against people (moving obstacles) only.

    ``person_clearance_median_m`` / ``person_clearance_p5_m``: each trial's smallest robot body
    to person surface distance, over the trials that have people; ``discomfort_fraction``: the
    time within ``DISCOMFORT_DISTANCE`` (0.2 m, CrowdNav's) of a person's surface over the time
    run, all trials together (cycles x ``dt``, sampled at each cycle's end).  None without
    people (or without the per-person fields: a run from before them).
    """
    empty = {'person_clearance_median_m': None, 'person_clearance_p5_m': None,
             'discomfort_fraction': None}
    if run.person_clearance is None:
        return empty
    seen = run.person_clearance[np.isfinite(run.person_clearance)]
    if not seen.size:
        return empty
    total = float(run.cycles.sum()) * dt
    return {'person_clearance_median_m': round(float(np.median(seen)), 6) + 0.0,   # no -0.0
            'person_clearance_p5_m': round(float(np.percentile(seen, 5)), 6) + 0.0,
            'discomfort_fraction': (round(float(run.discomfort_time.sum()) / total, 6)
                                    if total > 0.0 else 0.0)}


def world_bench_report(setup: BenchSetup, results: Dict[str, Any], digest: str,
                       per_trial: bool = False, obstacles: str = 'markers') -> Dict[str, Any]:
    """
    Build the ``bench`` JSON of a moving scenario: the bench fields plus the moving ones.

    Extra per method: ``collision_moving`` / ``collision_stationary`` (the robot was hit
    standing, < 0.02 m/s), ``min_clearance_median_m`` / ``min_clearance_p5_m`` (robot body to
    the nearest true disc or wall, over the trials), ``time_to_goal_median_s`` /
    ``time_to_goal_mean_s`` / ``time_to_goal_p90_s`` (successes, cycles x dt; numpy's linear
    percentile), and against people only (:func:`person_statistics`); ``obstacles``: what the
    planner saw (markers or scan), in the report and in every row.
    """
    goal = np.asarray(setup.scenario.goal, float)
    rows: List[Dict[str, Any]] = []
    for method, params in zip(setup.methods, setup.params):
        run = results[method]
        row: Dict[str, Any] = {'method': method, 'obstacles': obstacles}
        row.update(summarize(TrialResults(run.outcome, run.path_length, run.cycles,
                                          run.final_position), goal, params.d_safe))
        collided = run.outcome == COLLISION
        row['collision_stationary'] = int((collided & run.stationary).sum())
        row['collision_moving'] = int((collided & ~run.stationary).sum())
        clearance = run.min_clearance[np.isfinite(run.min_clearance)]
        row['min_clearance_median_m'] = (round(float(np.median(clearance)), 6) + 0.0
                                         if clearance.size else None)
        row['min_clearance_p5_m'] = (round(float(np.percentile(clearance, 5)), 6) + 0.0
                                     if clearance.size else None)
        times = run.cycles[run.outcome == SUCCESS] * setup.sim.dt
        row['time_to_goal_median_s'] = round(float(np.median(times)), 6) if times.size else None
        row['time_to_goal_mean_s'] = round(float(times.mean()), 6) if times.size else None
        row['time_to_goal_p90_s'] = (round(float(np.percentile(times, 90)), 6)
                                     if times.size else None)
        row.update(person_statistics(run, setup.sim.dt))
        row['paper'] = None
        row['variations_sha256'] = digest
        if per_trial:
            row['per_trial'] = [
                {'variation': i, 'outcome': OUTCOME_NAMES[int(o)], 'path_length_m': float(n),
                 'cycles': int(c), 'min_clearance_m': float(m), 'stationary': bool(s)}
                for i, (o, n, c, m, s) in enumerate(zip(run.outcome, run.path_length,
                                                        run.cycles, run.min_clearance,
                                                        run.stationary))]
        rows.append(row)
    return {'scenario': setup.scenario.name, 'trials': setup.trials, 'seed': setup.seed,
            'model': setup.sim.model, 'obstacles': obstacles, 'variations': 'jitter',
            'results': rows}

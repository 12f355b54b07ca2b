"""
Monte-Carlo runs of the planner on seeded random maps (the paper's Table 2), batched.

The paper's benchmark (Sec. 4.1, SPEC 8) runs TAPF, RT-APF and RI-APF on the same 100 random
dense maps and counts successes, collisions and timeouts, with the mean and sample standard
deviation (ddof = 1) of the path length of the successful runs.

:func:`run_trials` is the hot path: a point or unicycle model run of ``T`` trials that gives the
same per-trial results as :func:`ripf_nav.core.simulate.simulate` (both call the batched kernel,
:func:`ripf_nav.core.planner.batched_forces`) but only computes what changes the outcome:

* a candidate list of the obstacles within reach (influence range d* or one step from the
  disc), rebuilt every few cycles (:func:`ripf_nav.core.planner.candidate_pairs`), is what the
  kernel and the segment collision test see; the kernel sums repulsion (7) per trial in
  obstacle order, the order of ``simulate``'s, so the floats are identical;
* finished trials leave the batch, so cost follows the trials still running;
* trials may use different methods (the methods of one benchmark differ only in ``method``),
  so TAPF, RT-APF and RI-APF run as one batch; the ri-apf-plus trials are kept last, so its
  remedies (goal-aware repulsion, hysteresis, escape, safe step) work on views of their rows
  instead of masks over the whole batch.

Trials are independent, so a batch may be split in any way (worker processes, chunks) and give
identical results.  Nothing here reads a clock or prints; progress goes to a callback.

The module is over 400 lines because it holds the benchmark's whole pipeline (fast path,
reference path, statistics, worker split, report) that ``ripf-nav bench`` and ``reproduce``
share; the planner's equations are not here but in :mod:`ripf_nav.core.planner`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from typing import Any, Callable, Dict, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from ripf_nav.core.escape import cycle_time, escape_columns, escape_scales, initial_escape
from ripf_nav.core.params import PlannerParams, SimulationParams
from ripf_nav.core.planner import (batched_forces, candidate_pairs, direction_chosen,
                                   dwelling, keep_pairs, keeps_direction, limit_slew,
                                   rotation_dwell_time, stall_trigger, velocity_command)
from ripf_nav.core.reachability import count_reasons, no_path_reasons, PATH
from ripf_nav.core.scenarios import Scenario
from ripf_nav.core.simulate import (COLLISION, OUTCOME_NAMES, RUNNING, segment_entry, simulate,
                                    SUCCESS, TIMEOUT, unicycle_motion)

#: Progress callback: called with the number of control cycles just advanced (per batch).
Progress = Callable[[int], None]

#: Methods that are ours, not the paper's, and the mark they carry beside its numbers.
BEYOND_METHODS = ('ri-apf-plus',)
BEYOND_LABEL = 'ours, beyond the paper'

#: Table 2 of the paper (random dense map, 100 trials): successes and path length of successes.
PAPER_TABLE2: Dict[str, Dict[str, float]] = {
    'tapf': {'success': 30, 'path_length_mean_m': 149.42, 'path_length_std_m': 4.91},
    'rt-apf': {'success': 44, 'path_length_mean_m': 158.96, 'path_length_std_m': 5.92},
    'ri-apf': {'success': 91, 'path_length_mean_m': 156.24, 'path_length_std_m': 5.66},
}
#: Scenario whose trials Table 2 reports.
PAPER_SCENARIO = 'random_dense'
PAPER_TRIALS = 100

#: Relative and absolute padding of the candidate radius (a superset is harmless).
_REACH_PAD_REL = 1e-6
_REACH_PAD_ABS = 1e-6


class TrialResults(NamedTuple):
    """Per-trial results of :func:`run_trials`, leading trial axis ``T``."""

    outcome: np.ndarray         #: (T,) SUCCESS, COLLISION or TIMEOUT
    path_length: np.ndarray     #: (T,) length travelled up to the event [m]
    cycles: np.ndarray          #: (T,) control cycles until the event (max_cycles on timeout)
    final_position: np.ndarray  #: (T, 2) position at the event or the timeout [m]


def fast_path_supported(params: PlannerParams, sim: SimulationParams) -> bool:
    """Tell whether :func:`run_trials` reproduces ``simulate`` (the point and unicycle models)."""
    return sim.model in ('point', 'unicycle')


def _check_same_except_method(params: Sequence[PlannerParams]) -> None:
    reference = dataclasses.replace(params[0], method='ri-apf')
    for other in params[1:]:
        if dataclasses.replace(other, method='ri-apf') != reference:
            raise ValueError('run_trials: planner parameters may differ only in method')


def _max_step(params: PlannerParams, sim: SimulationParams) -> float:
    """Longest segment one cycle can move [m] (chord <= arc = v dt for the unicycle)."""
    return sim.step if sim.model == 'point' else params.v_max * sim.dt


class _Motion(NamedTuple):
    force: np.ndarray
    command: np.ndarray


def _neighbour_interval(params: PlannerParams, max_step: float) -> int:
    """Cycles between rebuilds of the candidate list (its radius grows by that many steps)."""
    return int(min(50, max(1, 0.1 * params.d_safe / max(max_step, 1e-12))))


def run_trials(start: np.ndarray, goal: np.ndarray, centres: np.ndarray, radii: np.ndarray,
               params: Sequence[PlannerParams], method_index: np.ndarray,
               sim: SimulationParams, progress: Optional[Progress] = None) -> TrialResults:
    """
    Run ``T`` trials of Algorithm 1 (SPEC 7) with the point or unicycle model.

    Same results as :func:`ripf_nav.core.simulate.simulate` trial by trial, bit for bit
    (tested), for both rotation triggers.  The per-trial arithmetic is that of
    :mod:`ripf_nav.core.fields` and :mod:`ripf_nav.core.simulate` written on x and y arrays
    (fewer numpy calls); obstacles come from a candidate list rebuilt every few cycles with
    its radius padded by that many steps, so it always holds every obstacle within the
    influence range or one step of its disc.

    Parameters
    ----------
    start
        ``(T, 3)`` start poses [m, m, rad].
    goal
        ``(T, 2)`` goals [m].
    centres, radii
        ``(T, N, 2)`` and ``(T, N)`` obstacles [m].
    params
        One :class:`PlannerParams` per method; they may differ only in ``method``.
    method_index
        ``(T,)`` int, the entry of ``params`` each trial uses.
    sim
        :class:`SimulationParams`; ``model`` must be ``point`` or ``unicycle``.
    progress
        Called with the number of cycles advanced (``sim.max_cycles`` in all per call).

    Returns
    -------
    TrialResults

    """
    params = list(params)
    _check_same_except_method(params)
    base = params[0]
    for p in params:
        if not fast_path_supported(p, sim):
            raise ValueError(f'run_trials: model {sim.model!r} needs simulate()')
    method_index = np.asarray(method_index, dtype=np.int64)
    pose = np.array(start, dtype=float, copy=True)
    goal = np.array(goal, dtype=float, copy=True)
    centres = np.asarray(centres, float)
    radii = np.asarray(radii, float)
    trials, count = radii.shape
    inflated = radii + base.robot_radius
    tol = base.goal_tolerance
    max_step = _max_step(base, sim)
    surface = base.distance_mode == 'surface'
    point = sim.model == 'point'
    d_safe = base.d_safe
    improved = np.array([p.improved_attraction for p in params])[method_index]
    rotates = np.array([p.rotates for p in params])[method_index]
    plus = np.array([p.plus for p in params])[method_index]

    # results (global trial index)
    outcome = np.full(trials, RUNNING)
    length = np.zeros(trials)
    cycles = np.zeros(trials, dtype=np.int64)
    final = pose[:, :2].copy()
    if count:
        clearance = (np.linalg.norm(pose[:, None, :2] - centres, axis=-1) - inflated).min(-1)
        start_collides = clearance <= 0.0
    else:
        start_collides = np.zeros(trials, bool)
    start_at_goal = np.linalg.norm(goal - pose[:, :2], axis=-1) <= tol
    outcome[start_collides] = COLLISION
    outcome[start_at_goal & ~start_collides] = SUCCESS

    # candidate reach: influence range (in rho's sense) or one step from the disc, padded by
    # the distance travelled before the list is rebuilt
    interval = _neighbour_interval(base, max_step)
    influence = d_safe + (radii if surface else 0.0)
    reach = np.maximum(influence, inflated + max_step) + interval * max_step
    reach2 = (reach * (1.0 + _REACH_PAD_REL) + _REACH_PAD_ABS) ** 2
    goal_reach = (tol + max_step) * (1.0 + _REACH_PAD_REL) + _REACH_PAD_ABS

    # the running batch, compacted as trials finish; the ri-apf-plus trials last (in order),
    # rows first.., so that their remedies run on views of the batch's arrays
    order = np.argsort(plus, kind='stable')
    active = order[outcome[order] == RUNNING]
    px, py, heading = pose[active, 0], pose[active, 1], pose[active, 2]
    gx, gy = goal[active, 0], goal[active, 1]
    cx = np.ascontiguousarray(centres[active, :, 0])
    cy = np.ascontiguousarray(centres[active, :, 1])
    rad, infl, r2 = radii[active], inflated[active], reach2[active]
    imp, rot = improved[active], rotates[active]
    first = active.size - int(np.count_nonzero(plus[active]))
    hysteresis = bool(plus.any()) and keeps_direction(base)
    direction = np.zeros(active.size)
    since = np.full(active.size, np.nan)      # when D was chosen (the rotation dwell)
    dwell_time = rotation_dwell_time(base)
    # the safe step's free run matters only below the step (point) or v_max safe_step_time
    # (the speed cap of (17)); batched_forces skips the pairs farther than that
    horizon = sim.step if point else base.v_max * base.safe_step_time
    run_length = np.zeros(active.size)
    previous = np.zeros((active.size, 2))
    stall = base.rotation_trigger == 'stalled' and bool(rotates.any())
    window = base.stall_window
    ring_x = np.zeros((active.size, window)) if stall else None
    ring_y = np.zeros((active.size, window)) if stall else None
    remaining = np.zeros(active.size, dtype=np.int64)
    # ri-apf-plus escape and rotation dwell on the clock of simulate (cycle k at k tau, k
    # from 0)
    escaping = bool(plus.any()) and base.escape
    escape = tuple(initial_escape((active.size - first,)).T.copy())   # rows first..
    scales = escape_scales(base)
    tau = cycle_time(base, sim)
    slew_dt = None if point else sim.dt
    pairs = None
    built = 0
    cycle = 0
    for cycle in range(1, sim.max_cycles + 1):
        if not active.size:
            cycle -= 1
            break
        size = active.size
        if pairs is None or cycle - built >= interval:
            pairs, flat = candidate_pairs(px, py, cx, cy, rad, r2)
            pair_inflated = infl.ravel()[flat]
            pair_centres = np.stack([pairs.cx, pairs.cy], -1)[:, None, :]
            built = cycle
        ti = pairs.robot
        trigger = None
        if stall:
            # planner.plan_cycle's history as a ring of the last W positions; every trial
            # starts on cycle 1, so the ring slot and "window full" are shared
            slot = (cycle - 1) % window
            trigger, remaining = stall_trigger(px, py, ring_x[:, slot], ring_y[:, slot],
                                               cycle - 1 >= window, remaining, base)
            ring_x[:, slot] = px
            ring_y[:, slot] = py
        now = (cycle - 1) * tau
        sign = None
        if escaping:
            escape, sign = escape_columns(escape, px[first:], py[first:], now, scales)
            if sign is not None and first:
                plus_sign, sign = sign, np.zeros(size)
                sign[first:] = plus_sign
        dwell = dwelling(since, now, dwell_time) if hysteresis else None
        f = batched_forces(px, py, gx, gy, pairs, base, imp, rot, trigger, slice(first, None),
                           direction if hysteresis else None, sign, dwell, horizon)
        if hysteresis:
            new = f.direction if f.direction is not None else np.zeros(size)
            since = direction_chosen(since, direction, new, now)
            direction = new
        force_x, force_y, centre_distance = f.force_x, f.force_y, f.centre_distance
        # motion
        if point:
            # simulate.point_motion: p <- p + s F/|F|
            norm = np.sqrt(force_x * force_x + force_y * force_y)
            moving = (norm > 0.0) & np.isfinite(norm)
            step = sim.step if f.free is None else np.minimum(sim.step, f.free)
            if moving.all():
                new_x = px + step * (force_x / norm)
                new_y = py + step * (force_y / norm)
            else:
                safe = np.where(moving, norm, 1.0)
                new_x = px + step * np.where(moving, force_x / safe, 0.0)
                new_y = py + step * np.where(moving, force_y / safe, 0.0)
            new_heading = heading
        else:
            force = np.stack([force_x, force_y], -1)
            command = velocity_command(force, heading, f.distance <= tol, base, f.free)
            command = limit_slew(previous, command, slew_dt, base.max_accel)
            previous = command
            moved = unicycle_motion(np.column_stack([px, py, heading]),
                                    _Motion(force, command), sim)
            new_x, new_y, new_heading = moved[:, 0], moved[:, 1], moved[:, 2]
        step_x = new_x - px
        step_y = new_y - py
        # events on the segment: goal disc (success) or obstacle disc (collision)
        goal_t = None
        near_goal = np.flatnonzero(f.distance <= goal_reach)
        if near_goal.size:
            goal_t = np.full(size, np.inf)
            goal_t[near_goal] = segment_entry(
                np.stack([px[near_goal], py[near_goal]], -1),
                np.stack([step_x[near_goal], step_y[near_goal]], -1),
                np.stack([gx[near_goal], gy[near_goal]], -1)[:, None, :],
                np.full((near_goal.size, 1), tol))[:, 0]
        obstacle_t = None
        if ti.size:
            close = np.flatnonzero(centre_distance <= (pair_inflated + max_step)
                                   * (1.0 + _REACH_PAD_REL) + _REACH_PAD_ABS)
            if close.size:
                ci = ti[close]
                entry = segment_entry(np.stack([px[ci], py[ci]], -1),
                                      np.stack([step_x[ci], step_y[ci]], -1),
                                      pair_centres[close], pair_inflated[close, None])[:, 0]
                obstacle_t = np.full(size, np.inf)
                np.minimum.at(obstacle_t, ci, entry)
        step_length = np.sqrt(step_x * step_x + step_y * step_y)
        if progress is not None:
            progress(1)
        if goal_t is None and obstacle_t is None:
            run_length = run_length + step_length
            px, py, heading = new_x, new_y, new_heading
            continue
        goal_t = goal_t if goal_t is not None else np.full(size, np.inf)
        obstacle_t = obstacle_t if obstacle_t is not None else np.full(size, np.inf)
        event_t = np.minimum(goal_t, obstacle_t)
        travelled = np.minimum(event_t, 1.0)
        run_length = run_length + travelled * step_length
        hit = np.isfinite(event_t)
        if not hit.any():
            px, py, heading = new_x, new_y, new_heading
            continue
        finished = active[hit]
        outcome[finished] = np.where(obstacle_t[hit] <= goal_t[hit], COLLISION, SUCCESS)
        final[finished, 0] = px[hit] + travelled[hit] * step_x[hit]
        final[finished, 1] = py[hit] + travelled[hit] * step_y[hit]
        length[finished] = run_length[hit]
        cycles[finished] = cycle
        keep = ~hit
        active = active[keep]
        px, py, heading = new_x[keep], new_y[keep], new_heading[keep]
        gx, gy, cx, cy = gx[keep], gy[keep], cx[keep], cy[keep]
        rad, infl, r2, imp, rot = rad[keep], infl[keep], r2[keep], imp[keep], rot[keep]
        direction, since = direction[keep], since[keep]
        plus_keep = keep[first:]
        escape = tuple(column[plus_keep] for column in escape)
        first = active.size - int(np.count_nonzero(plus_keep))
        if (escaping or hysteresis) and first == active.size:
            escaping = hysteresis = False         # the ri-apf-plus trials have all finished
        run_length, previous, remaining = run_length[keep], previous[keep], remaining[keep]
        if stall:
            ring_x, ring_y = ring_x[keep], ring_y[keep]
        pairs, rows = keep_pairs(pairs, keep)
        pair_inflated, pair_centres = pair_inflated[rows], pair_centres[rows]
    final[active, 0] = px
    final[active, 1] = py
    length[active] = run_length
    cycles[active] = cycle
    outcome[active] = TIMEOUT
    if progress is not None and cycle < sim.max_cycles:
        progress(sim.max_cycles - cycle)
    return TrialResults(outcome=outcome, path_length=length, cycles=cycles,
                        final_position=final)


def run_trials_reference(start: np.ndarray, goal: np.ndarray, centres: np.ndarray,
                         radii: np.ndarray, params: Sequence[PlannerParams],
                         method_index: np.ndarray, sim: SimulationParams,
                         progress: Optional[Progress] = None, motion_factory=None
                         ) -> TrialResults:
    """
    Keep the contract of :func:`run_trials`, through :func:`simulate` (any trigger or model).

    Trials of one method run as one batch; ``motion_factory(start_pose, params, sim)`` builds a
    per-trial motion model (the dynamics model is single-robot, so trials then run one by one).
    """
    method_index = np.asarray(method_index, dtype=np.int64)
    start = np.asarray(start, float)
    goal = np.asarray(goal, float)
    trials = start.shape[0]
    outcome = np.full(trials, TIMEOUT)
    length = np.zeros(trials)
    cycles = np.zeros(trials, dtype=np.int64)
    final = np.zeros((trials, 2))
    for m, p in enumerate(params):
        rows = np.flatnonzero(method_index == m)
        if not rows.size:
            continue
        groups = [rows] if motion_factory is None else [rows[i:i + 1] for i in range(rows.size)]
        for group in groups:
            motion = None if motion_factory is None else motion_factory(start[group[0]], p, sim)
            result = simulate(start[group], goal[group], centres[group], radii[group], p, sim,
                              motion=motion)
            outcome[group] = result.outcome
            length[group] = result.path_length
            cycles[group] = result.cycles
            final[group] = result.final_position
            if progress is not None:
                progress(sim.max_cycles * group.size)
    return TrialResults(outcome, length, cycles, final)


# --------------------------------------------------------------------------- statistics


def wilson_interval(successes: int, trials: int, z: float = 1.959963984540054
                    ) -> Tuple[float, float]:
    """Wilson score interval for a binomial proportion (95 % by default)."""
    if trials <= 0:
        return (0.0, 1.0)
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


#: Two-sided 95 % Student-t quantiles t_{0.975, df} for df = 1..30.
_T975 = (12.7062, 4.3027, 3.1824, 2.7764, 2.5706, 2.4469, 2.3646, 2.3060, 2.2622, 2.2281,
         2.2010, 2.1788, 2.1604, 2.1448, 2.1314, 2.1199, 2.1098, 2.1009, 2.0930, 2.0860,
         2.0796, 2.0739, 2.0687, 2.0639, 2.0595, 2.0555, 2.0518, 2.0484, 2.0452, 2.0423)


def t_quantile_975(df: int) -> float:
    """t_{0.975, df}: table for df <= 30, then the Cornish-Fisher expansion (error < 1e-4)."""
    if df < 1:
        raise ValueError(f'df = {df}: must be >= 1')
    if df <= len(_T975):
        return _T975[df - 1]
    z = 1.959963984540054
    return (z + (z ** 3 + z) / (4 * df) + (5 * z ** 5 + 16 * z ** 3 + 3 * z) / (96 * df ** 2))


def t_interval(values: Sequence[float]) -> Dict[str, Optional[float]]:
    """Mean and 95 % Student-t interval over independent replicates (e.g. seeds)."""
    data = np.asarray([v for v in values if v is not None and np.isfinite(v)], float)
    if data.size == 0:
        return {'mean': None, 'ci95': None, 'n': 0}
    mean = float(data.mean())
    if data.size < 2:
        return {'mean': mean, 'ci95': None, 'n': int(data.size)}
    half = t_quantile_975(data.size - 1) * float(data.std(ddof=1)) / math.sqrt(data.size)
    return {'mean': mean, 'ci95': [mean - half, mean + half], 'n': int(data.size)}


def summarize(results: TrialResults, goal: np.ndarray, near_goal: float) -> Dict[str, Any]:
    """
    Return the counts and path-length statistics of one method's trials (successes only, ddof = 1).

    ``near_goal`` [m]: timeouts that end within this distance of the goal are counted in
    ``timeout_near_goal`` (the GNRON signature, SPEC 10.7); the rest stalled elsewhere.
    """
    outcome = results.outcome
    success = outcome == SUCCESS
    lengths = results.path_length[success]
    timeouts = outcome == TIMEOUT
    distance = np.linalg.norm(results.final_position - goal, axis=-1)
    n = int(outcome.size)
    k = int(success.sum())
    low, high = wilson_interval(k, n)
    return {
        'success': k,
        'collision': int((outcome == COLLISION).sum()),
        'timeout': int(timeouts.sum()),
        'path_length_mean_m': round(float(lengths.mean()), 6) if k else None,
        'path_length_std_m': round(float(lengths.std(ddof=1)), 6) if k > 1 else None,
        'success_rate': k / n if n else None,
        'success_wilson95': [round(low, 6), round(high, 6)],
        'cycles_mean_success': round(float(results.cycles[success].mean()), 3) if k else None,
        'timeout_near_goal': int((timeouts & (distance <= near_goal)).sum()),
    }


def paper_numbers(scenario_name: str, method: str) -> Optional[Dict[str, float]]:
    """Table 2's numbers for ``method`` on the paper's random dense map, else None."""
    if scenario_name != PAPER_SCENARIO:
        return None
    row = PAPER_TABLE2.get(method)
    return dict(row) if row is not None else None


def maps_digest(centres: np.ndarray, radii: np.ndarray) -> str:
    """SHA-256 (first 16 hex digits) of a batch of maps, to show two runs used the same maps."""
    digest = hashlib.sha256(np.ascontiguousarray(centres, float).tobytes())
    digest.update(np.ascontiguousarray(radii, float).tobytes())
    return digest.hexdigest()[:16]


# --------------------------------------------------------------------------- benchmarks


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
    from ripf_nav.core.closed_loop import DynamicsMotion
    from ripf_nav.core.controller import ControllerParams
    from ripf_nav.core.tracking import make_tracking_setup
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
    goal tolerance are ``params``'s (:func:`ripf_nav.core.reachability.no_path_reasons`).  The
    counts are ``{maps_with_path, goal_covered, start_covered, separated}``.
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


def run_world_methods(setup: BenchSetup, progress: Optional[Progress] = None
                      ) -> Tuple[Dict[str, Any], str]:
    """
    Every method on the same jittered variations of a moving scenario (one per trial).

    Point and unicycle models run each method's trials as one batch of
    :func:`ripf_nav.core.simulate.simulate` in a moving world; the dynamics model runs them one
    by one.  Returns per-method :class:`ripf_nav.core.simulate.RunResult` and a digest of the
    variations (start times and speeds of every trial's obstacles).
    """
    from ripf_nav.core.world import WorldBatch
    worlds = world_variations(setup.scenario, setup.trials, setup.seed)
    digest = hashlib.sha256()
    for world in worlds:
        digest.update(np.ascontiguousarray(world.start_time).tobytes())
        digest.update(np.ascontiguousarray(world.speed).tobytes())
        digest.update(np.ascontiguousarray(world.velocity).tobytes())
    start = np.tile(np.asarray(setup.scenario.start, float), (setup.trials, 1))
    goal = np.tile(np.asarray(setup.scenario.goal, float), (setup.trials, 1))
    results: Dict[str, Any] = {}
    for method, params in zip(setup.methods, setup.params):
        if setup.sim.model != 'dynamics':
            results[method] = simulate(start, goal, None, None, params, setup.sim,
                                       world=WorldBatch(worlds))
            if progress is not None:
                progress(setup.sim.max_cycles)
            continue
        parts = []
        for i, world in enumerate(worlds):
            motion = dynamics_motion_factory(start[i], params, setup.sim)
            parts.append(simulate(start[i:i + 1], goal[i:i + 1], None, None, params, setup.sim,
                                  motion=motion, world=WorldBatch([world])))
            if progress is not None:
                progress(setup.sim.max_cycles)
        results[method] = parts[0]._replace(**{
            name: np.concatenate([getattr(p, name) for p in parts])
            for name in ('outcome', 'path_length', 'cycles', 'final_position', 'min_clearance',
                         'stationary')})
    return results, digest.hexdigest()[:16]


def world_bench_report(setup: BenchSetup, results: Dict[str, Any], digest: str,
                       per_trial: bool = False) -> Dict[str, Any]:
    """
    Build the ``bench`` JSON of a moving scenario: the bench fields plus the moving ones.

    Extra per method: ``collision_moving`` / ``collision_stationary`` (the robot was hit
    standing, < 0.02 m/s), ``min_clearance_median_m`` / ``min_clearance_p5_m`` (robot body to
    the nearest true disc or wall, over the trials), ``time_to_goal_median_s`` /
    ``time_to_goal_mean_s`` (successes, cycles x dt).
    """
    goal = np.asarray(setup.scenario.goal, float)
    rows: List[Dict[str, Any]] = []
    for method, params in zip(setup.methods, setup.params):
        run = results[method]
        row: Dict[str, Any] = {'method': method}
        row.update(summarize(TrialResults(run.outcome, run.path_length, run.cycles,
                                          run.final_position), goal, params.d_safe))
        collided = run.outcome == COLLISION
        row['collision_stationary'] = int((collided & run.stationary).sum())
        row['collision_moving'] = int((collided & ~run.stationary).sum())
        clearance = run.min_clearance[np.isfinite(run.min_clearance)]
        row['min_clearance_median_m'] = (round(float(np.median(clearance)), 6)
                                         if clearance.size else None)
        row['min_clearance_p5_m'] = (round(float(np.percentile(clearance, 5)), 6)
                                     if clearance.size else None)
        times = run.cycles[run.outcome == SUCCESS] * setup.sim.dt
        row['time_to_goal_median_s'] = round(float(np.median(times)), 6) if times.size else None
        row['time_to_goal_mean_s'] = round(float(times.mean()), 6) if times.size else None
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
            'model': setup.sim.model, 'variations': 'jitter', 'results': rows}

"""
Monte-Carlo runs of the planner on seeded random maps (the paper's Table 2), batched.

The paper's benchmark (Sec. 4.1, SPEC 8) runs TAPF, RT-APF and RI-APF on the same 100 random
dense maps and counts successes, collisions and timeouts, with the mean and sample standard
deviation (ddof = 1) of the path length of the successful runs.

:func:`run_trials` is the hot path: a point or unicycle model run of ``T`` trials that gives the
same per-trial results as :func:`ripf_nav.core.simulation.offline_loop.simulate` (both call the
batched kernel, :func:`ripf_nav.core.planning.batched_kernel.batched_forces`) but only computes
what changes the outcome:

* a candidate list of the obstacles within reach (influence range d* or one step from the disc),
  rebuilt every few cycles (:func:`ripf_nav.core.planning.batched_kernel.candidate_pairs`), is what
  the kernel and the segment collision test see; the kernel sums repulsion (7) per trial in
  obstacle order, the order of ``simulate``'s, so the floats are identical;
* finished trials leave the batch, so cost follows the trials still running;
* trials may use different methods (the methods of one benchmark differ only in ``method``),
  so TAPF, RT-APF and RI-APF run as one batch; the ri-apf-plus trials are kept last, so its
  remedies (goal-aware repulsion, hysteresis, escape, safe step) work on views of their rows
  instead of masks over the whole batch.

Trials are independent, so a batch may be split in any way (worker processes, chunks) and give
identical results.  Nothing here reads a clock or prints; progress goes to a callback.

The statistics are in :mod:`ripf_nav.core.simulation.trial_stats`, the worker split and the
reports in :mod:`ripf_nav.core.simulation.bench_runs`; the planner's equations are in
:mod:`ripf_nav.core.planning.batched_kernel`.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, NamedTuple, Optional, Sequence

import numpy as np

from ripf_nav.core.params import PlannerParams, SimulationParams
from ripf_nav.core.planning.batched_kernel import (batched_forces, candidate_pairs,
                                                   direction_chosen, dwelling, keep_pairs,
                                                   keeps_direction, limit_slew,
                                                   rotation_dwell_time, stall_trigger,
                                                   velocity_command)
from ripf_nav.core.planning.escape import cycle_time, escape_columns, escape_scales, initial_escape
from ripf_nav.core.simulation.offline_loop import (COLLISION, RUNNING, segment_entry, simulate,
                                                   SUCCESS, TIMEOUT, unicycle_motion)

#: Progress callback: called with the number of control cycles just advanced (per batch).
Progress = Callable[[int], None]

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

    Same results as :func:`ripf_nav.core.simulation.offline_loop.simulate` trial by trial, bit for
    bit (tested), for both rotation triggers.  The per-trial arithmetic is that of
    :mod:`ripf_nav.core.planning.fields` and :mod:`ripf_nav.core.simulation.offline_loop` written
    on x and y arrays (fewer numpy calls); obstacles come from a candidate list rebuilt every few
    cycles with its radius padded by that many steps, so it always holds every obstacle within the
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

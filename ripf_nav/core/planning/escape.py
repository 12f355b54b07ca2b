"""
ri-apf-plus escape: a deterministic way out of a local minimum, driven by the progress measure.

The progress measure is :mod:`ripf_nav.core.planning.progress`'s (the node's STUCK state): stuck
once the robot moved less than ``distance`` within the last ``timeout``.  Here both are relative to
the map's scale, so one set of defaults serves Table 3 (d* = 1 m) and Table 1 (d* = 20 m):

    distance = escape_progress_distance d*,   timeout = escape_progress_time d* / v_max.

Once stuck (and not already escaping), escape number n starts and lasts
``escape_time n d* / v_max``: the force gains the rotated attraction turned by +-90 degrees,

    F <- F + s perp(F'_att),   perp(x, y) = (-y, x),   s = +1 for odd n, -1 for even n,

so the robot slides along the level set of the attraction (along the obstacle pair or the wall
that holds it) to one side, then, if it is caught again, to the other side for longer.  The
progress anchor restarts when an escape starts; at the end of the escape the cycle is the
paper's again.  Time is an argument (node: ROS time; offline: cycles x dt, or for the point
model cycles x step / v_max, see :func:`cycle_time`); nothing here reads a clock.

The state of one robot is five floats, ``(..., 5)``: the progress anchor x, y [m], the time it
was set [s] (NaN: not started), the end of the running escape [s] (-inf: none), and the signed
escape count n s.  :func:`escape_update` is the batched form; ``FastCycle`` has the float twin
(``test/test_kernels.py`` holds them together) and :func:`escape_update` agrees with
:func:`ripf_nav.core.planning.progress.update_progress` on the anchor (``test/test_escape.py``).
"""

from __future__ import annotations

import math
from typing import Optional, Tuple

import numpy as np

from ripf_nav.core.params import PlannerParams, SimulationParams

#: Width of the escape state (anchor x, anchor y, since, until, signed count).
ESCAPE_FIELDS = 5


def initial_escape(batch_shape: Tuple[int, ...] = ()) -> np.ndarray:
    """Return the state of robots that have not started: ``batch_shape + (5,)``."""
    state = np.zeros(batch_shape + (ESCAPE_FIELDS,))
    state[..., 2] = np.nan
    state[..., 3] = -np.inf
    return state


def escape_scales(params: PlannerParams) -> Tuple[float, float, float]:
    """
    Return the escape's absolute scales from the relative parameters.

    Parameters
    ----------
    params
        Planner parameters (``d_safe``, ``v_max`` and the ``escape_*`` fields).

    Returns
    -------
    (float, float, float)
        Progress distance [m], progress timeout [s] and the first escape's duration [s];
        with ``v_max`` = 0 the times are infinite (never stuck: the robot is told not to move).

    """
    unit = params.d_safe / params.v_max if params.v_max > 0.0 else math.inf
    return (params.escape_progress_distance * params.d_safe,
            params.escape_progress_time * unit, params.escape_time * unit)


def cycle_time(params: PlannerParams, sim: SimulationParams) -> float:
    """
    Return the offline duration of one control cycle [s] for the escape's clock.

    ``dt`` for the unicycle and dynamics models; for the point model, which moves ``step`` per
    cycle along F, the time the robot would take at ``v_max``: ``step / v_max``.
    """
    if sim.model != 'point':
        return sim.dt
    return sim.step / params.v_max if params.v_max > 0.0 else sim.dt


def escape_update(state: np.ndarray, px: np.ndarray, py: np.ndarray, now: float,
                  params: PlannerParams) -> Tuple[np.ndarray, np.ndarray]:
    """
    Advance the escape of ``(B,)`` robots at ``(px, py)`` to time ``now``.

    Parameters
    ----------
    state
        ``(B, 5)`` escape state (:func:`initial_escape` or the previous cycle's).
    px, py
        ``(B,)`` positions [m].
    now
        Time [s]; a time before the anchor's restarts the measure and ends the escape.
    params
        Planner parameters.

    Returns
    -------
    (np.ndarray, np.ndarray)
        The new ``(B, 5)`` state and ``(B,)`` the sign s of this cycle's tangent term (0: not
        escaping).

    """
    columns, sign = escape_columns(tuple(state[:, i] for i in range(ESCAPE_FIELDS)), px, py,
                                   now, escape_scales(params))
    return np.stack(columns, -1), (np.zeros(px.shape) if sign is None else sign)


def escape_columns(columns: Tuple[np.ndarray, ...], px: np.ndarray, py: np.ndarray,
                   now: float, scales: Tuple[float, float, float]
                   ) -> Tuple[Tuple[np.ndarray, ...], Optional[np.ndarray]]:
    """
    :func:`escape_update` on the state's five columns (the Monte-Carlo loop keeps them apart).

    ``scales`` is :func:`escape_scales`; returns the new columns and the sign, None when no
    robot escapes this cycle.  Progress is ``|p - anchor|^2 >= distance^2``, as in
    ``FastCycle``.
    """
    distance, timeout, duration = scales
    ax, ay, since, until, count = columns
    dx = px - ax
    dy = py - ay
    moved2 = dx * dx
    moved2 += dy * dy
    reset = moved2 >= distance * distance
    # np.count_nonzero is the cheapest any / all on the small per-cycle masks
    elapsed = now - since
    started = elapsed >= 0.0      # since <= now
    if np.count_nonzero(started) < started.size:
        back = ~started           # a new start (NaN) or the clock jumped back
        reset |= back
        until = np.where(back, -np.inf, until)
    if np.count_nonzero(reset):
        ax = np.where(reset, px, ax)
        ay = np.where(reset, py, ay)
        since = np.where(reset, now, since)
        elapsed = now - since
    stuck = elapsed >= timeout
    if np.count_nonzero(stuck):   # no progress for the timeout, and not escaping
        stuck &= until <= now
        if np.count_nonzero(stuck):
            number = np.abs(count) + 1.0
            count = np.where(stuck, np.where(np.mod(number, 2.0) == 1.0, number, -number),
                             count)
            until = np.where(stuck, now + duration * np.abs(count), until)
            ax = np.where(stuck, px, ax)
            ay = np.where(stuck, py, ay)
            since = np.where(stuck, now, since)
    escaping = until > now
    sign = np.where(escaping, np.sign(count), 0.0) if np.count_nonzero(escaping) else None
    return (ax, ay, since, until, count), sign

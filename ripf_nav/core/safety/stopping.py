"""
Stopping models: how far and how long the robot takes to come to rest from a speed.

Two models (``StoppingParams.model``):

``closed_loop`` (default)
    The closed-loop bound of the simulated Burger under the paper's adaptive controller
    (20)-(25) driving the uncertain dynamics (3): :data:`MEASURED_BOUND`, measured by
    ``python -m benchmarks.stopping_bound`` (990 stops: cruise commands 0.02-0.22 m/s at
    omega 0, 1.0 and 2.84 rad/s, stopped after 0.2-3.5 s, sinusoidal and random disturbances;
    BENCHMARKS.md "Stopping bound").  The controller settles rather than brakes: from
    0.19 m/s it peaks at about 0.8 m/s^2 and needs up to 0.068 m and 1.04 s, where a constant
    0.8 m/s^2 would predict 0.023 m and 0.24 s.
``decel``
    ``v^2 / (2 a)`` and ``v / a`` for a robot whose firmware tracks ``cmd_vel`` at a bounded
    deceleration ``a`` (a real Burger; Nav2's Turtlebot3 configuration uses 2.5 m/s^2, the
    largest accepted here).

Both are upper bounds looked up by the speed as measured; neither depends on the turn rate
(the grid's turning stops are inside the measured bound).
"""

from __future__ import annotations

import math
from typing import Tuple

import numpy as np

# the schema lives with the planner's (the node declares it as planner parameters)
from ripf_nav.core.params import (MAX_DECELERATION, STOPPING_MODELS,  # noqa: F401
                                  StoppingParams)


#: (speed <= [m/s], distance [m], settle time [s]): ``benchmarks/stopping_bound.py`` on
#: 2026-12-23; a row bounds every measured stop at or below its speed (cumulative maximum).
#: The benchmark's first bin (<= 0.02 m/s: settled at once, 0 m) is left out: a robot that
#: creeps just under 0.02 m/s would count as at rest while it drives on, so every speed up
#: to 0.04 m/s, rest included, gets the 0.04 row.
MEASURED_BOUND: Tuple[Tuple[float, float, float], ...] = (
    (0.04, 0.0186, 0.77), (0.06, 0.027, 0.92), (0.08, 0.0326, 0.98),
    (0.10, 0.0397, 1.03), (0.12, 0.0462, 1.04), (0.14, 0.0526, 1.04), (0.16, 0.0548, 1.04),
    (0.18, 0.06, 1.04), (0.20, 0.0681, 1.04), (0.22, 0.0681, 1.04), (0.24, 0.0681, 1.04))


_TABLE = np.asarray(MEASURED_BOUND)
_TABLE.flags.writeable = False


def _measured(speed: np.ndarray, column: int) -> np.ndarray:
    """Look ``|speed|`` up in :data:`MEASURED_BOUND` (next row up; beyond it, grown as v^2)."""
    edges, values = _TABLE[:, 0], _TABLE[:, column]
    index = np.searchsorted(edges, speed, side='left')
    inside = np.minimum(index, edges.size - 1)
    beyond = values[-1] * (speed / edges[-1]) ** 2
    return np.where(index < edges.size, values[inside], beyond)


def stopping_distance(speed, params: StoppingParams):
    """
    Return the distance [m] the robot may still travel from ``speed`` [m/s] to rest.

    ``speed`` is a float or an array (any shape); the sign is ignored.  Non-finite speeds give
    non-finite distances (the caller rejects them).
    """
    v = np.abs(np.asarray(speed, float))
    if params.model == 'decel':
        out = v * v / (2.0 * params.deceleration)
    else:
        out = _measured(v, 1)
    return float(out) if out.ndim == 0 else out


def stopping_time(speed, params: StoppingParams):
    """
    Return the time [s] from ``speed`` [m/s] until the robot is at rest (below 0.02 m/s).

    As :func:`stopping_distance`: a float or an array, the sign ignored.
    """
    v = np.abs(np.asarray(speed, float))
    if params.model == 'decel':
        out = v / params.deceleration
    else:
        out = _measured(v, 2)
        out = np.where(np.isfinite(v), out, math.nan)
    return float(out) if out.ndim == 0 else out

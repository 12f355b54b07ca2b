"""
How the uncertain robot under the adaptive controller stops: its response to a zero command.

The controller (20)-(25) does not brake at a constant deceleration: its filtered command u_d
and the adaptation settle, so the speed decays over most of a second.  This module measures
that response in the closed loop of :mod:`ripf_nav.core.control.velocity_tracking` (the
uncertain robot of (3) at 1 kHz): the robot cruises at a command (v, omega) for a while, then
the command goes to zero.  The response is the time until |v| falls below a settle speed for
good (0.02 m/s: the benchmarks' "stationary"), how far the robot got from where it was at the
zero command until then (the reach that must stay clear), and the peak deceleration.  After
the settle time the robot may still creep below the settle speed: the velocity controller does
not hold a position against the disturbance (a random disturbance at its bounds moves a robot
commanded to zero by about 1 cm/s).

``benchmarks/stopping_bound.py`` runs it over speeds, turn rates, disturbance phases and seeds
and gives the bound that :mod:`ripf_nav.core.safety.stopping` ships as its measured model.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Optional

import numpy as np

from ripf_nav.core.control.velocity_tracking import (initial_tracking_state, make_tracking_setup,
                                                     tracking_step, TrackingSetup)


class StoppingResponse(NamedTuple):
    """One measured stop (all at the instant the command goes to zero, unless noted)."""

    speed: float               #: measured v when the command goes to zero [m/s]
    distance: float            #: farthest from where it was then, until settled [m]
    settle_time: float         #: time until |v| < settle speed for good [s] (nan: never)
    peak_deceleration: float   #: largest -dv/dt after the zero command [m/s^2]


def stopping_response(cruise_command, cruise_time: float, setup: Optional[TrackingSetup] = None,
                      dt: float = 0.01, substep: float = 0.001, horizon: float = 3.0,
                      settle_speed: float = 0.02) -> StoppingResponse:
    """
    Cruise at ``cruise_command`` (v [m/s], omega [rad/s]) for ``cruise_time`` [s], then stop.

    Parameters
    ----------
    cruise_command
        The planner's command before the stop, held in steps of ``dt`` as a planner does.
    cruise_time
        When the command goes to zero [s]; it sets the disturbance's phase at the stop.
    setup
        The closed loop (:func:`make_tracking_setup`); default: the nominal Burger with SPEC 9
        gains and the default 20 % mismatch and sinusoidal disturbance.
    dt, substep
        Planner period [s] and controller/dynamics sub-step [s].
    horizon
        How long the zero command is held [s]; the robot must have settled by then.
    settle_speed
        The speed below which the robot counts as stopped [m/s] (the benchmarks' 0.02).

    Returns
    -------
    StoppingResponse
        The measured stop.

    """
    if setup is None:
        setup = make_tracking_setup(duration=cruise_time + horizon + 1.0)
    n_sub = max(1, int(round(dt / substep)))
    state = initial_tracking_state(setup)
    for _ in range(int(round(cruise_time / dt))):
        state, _ = tracking_step(state, tuple(cruise_command), dt, n_sub, setup)
    speed = state.robot[3]
    count = int(round(horizon / dt))
    xy = np.empty((count + 1, 2))
    v = np.empty(count + 1)
    xy[0], v[0] = state.robot[:2], speed
    for k in range(1, count + 1):
        state, _ = tracking_step(state, (0.0, 0.0), dt, n_sub, setup)
        xy[k], v[k] = state.robot[:2], state.robot[3]
    moving = np.flatnonzero(np.abs(v) >= settle_speed)
    if moving.size and moving[-1] == count:
        settle, last = math.nan, count
    else:
        last = moving[-1] + 1 if moving.size else 0
        settle = float(last * dt)
    distance = float(np.hypot(*(xy[:last + 1] - xy[0]).T).max())
    peak = float(max(0.0, -np.diff(v).min() / dt)) if count else 0.0
    return StoppingResponse(float(speed), distance, settle, peak)

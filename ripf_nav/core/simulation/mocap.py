"""
The motion-capture model of the simulated robot: noise, latency and dropouts.

A pure step function, :func:`mocap_step`, turns the true pose at one tick into the pose
messages a motion-capture system would deliver at that tick, testable without DDS.  Time and
randomness are injected: ``t`` is the simulated time since the start (it decides dropouts),
``stamp`` the time written into the measurement (ROS time of the tick), ``rng`` the noise
stream.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

import numpy as np

from ripf_nav.core.schema import parameter, validate_fields

#: Release tolerance [s]: a measurement due within this of the tick goes out at the tick.
RELEASE_EPS = 1e-9

#: One measurement: (x [m], y [m], yaw [rad], stamp [s]).
Measurement = Tuple[float, float, float, float]


@dataclass(frozen=True)
class MocapParams:
    """Motion-capture imperfections (SimParams' ``pose_noise``, ``pose_latency``, dropout)."""

    noise_xy: float = parameter(0.0, 'Std of the position noise, per axis', 'm', 0.0, 10.0)
    noise_yaw: float = parameter(0.0, 'Std of the yaw noise', 'rad', 0.0, 10.0)
    latency: float = parameter(0.0, 'Delay from the measured instant to delivery', 's',
                               0.0, 10.0)
    dropout_start: float = parameter(-1.0, 'Start of the dropout (negative: never)', 's',
                                     -1e9, 1e9)
    dropout_duration: float = parameter(0.0, 'Length of the dropout', 's', 0.0, 1e9)

    def __post_init__(self) -> None:
        validate_fields(self)

    def in_dropout(self, t: float) -> bool:
        """Return True when no measurement is taken at simulated time ``t`` [s]."""
        start = self.dropout_start
        return 0.0 <= start <= t < start + self.dropout_duration


@dataclass(frozen=True)
class MocapState:
    """Measurements taken but not yet delivered: ``((due [s], measurement), ...)``, in order."""

    pending: Tuple[Tuple[float, Measurement], ...] = ()


def mocap_step(state: MocapState, pose: Tuple[float, float, float], t: float, stamp: float,
               params: MocapParams, rng: np.random.Generator
               ) -> Tuple[MocapState, Tuple[Measurement, ...]]:
    """
    Measure the true pose at one tick and deliver what is due.

    Unless ``t`` is in the dropout, the measurement is the pose plus Gaussian noise,
    ``x + n_x, y + n_y`` with ``n ~ N(0, noise_xy^2)`` (two draws, only when ``noise_xy > 0``)
    and ``yaw + n_yaw``, ``n_yaw ~ N(0, noise_yaw^2)`` (one draw, only when ``noise_yaw > 0``),
    stamped ``stamp`` and due at ``stamp + latency``.  Every pending measurement due by
    ``stamp`` is delivered, oldest first.

    Parameters
    ----------
    state : MocapState
        Pending measurements (not modified).
    pose : (float, float, float)
        True ``(x [m], y [m], yaw [rad])`` of the tracked body.
    t : float
        Simulated time since the start [s] (dropouts).
    stamp : float
        Time of this tick [s]: the measurement's stamp.
    params : MocapParams
        Noise, latency and dropout.
    rng : numpy.random.Generator
        The noise stream (not drawn from when the noise is off or in a dropout).

    Returns
    -------
    (MocapState, tuple of (x, y, yaw, stamp))
        The new pending queue and the measurements delivered at this tick.

    """
    pending = state.pending
    if not params.in_dropout(t):
        x, y, yaw = (float(v) for v in pose)
        if params.noise_xy > 0.0:
            dx, dy = rng.normal(0.0, params.noise_xy, 2)
            x, y = x + float(dx), y + float(dy)
        if params.noise_yaw > 0.0:
            yaw += float(rng.normal(0.0, params.noise_yaw))
        pending = pending + ((stamp + params.latency, (x, y, yaw, stamp)),)
    due = 0
    while due < len(pending) and pending[due][0] <= stamp + RELEASE_EPS:
        due += 1
    return MocapState(pending[due:]), tuple(m for _, m in pending[:due])

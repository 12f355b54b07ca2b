"""
Velocity-aware obstacle placement: repel from the predicted point of closest approach.

In the spirit of Ge and Cui's potentials on relative position and velocity, ``moving_obstacles:
predict`` moves each obstacle to where it will be when it is closest to the robot within a
horizon, assuming both keep their velocities; the planner's repulsion (eq. (7)) then acts on
that point instead of the obstacle's last seen position.  ``static`` keeps the last seen
position (a zero velocity gives the same).
"""

from __future__ import annotations

import math
from typing import Tuple

import numpy as np

#: Relative speeds [m/s] below this count as zero (t* = 0): avoids 0 / 0, and the separation
#: at t* is then within ``MIN_RELATIVE_SPEED * horizon`` of the smallest.
MIN_RELATIVE_SPEED = 1e-9


def _finite(name: str, value, shape) -> np.ndarray:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'{name} is not an array of numbers') from None
    if shape[0] == 0 and array.size == 0:
        array = array.reshape(shape)
    if array.shape != tuple(shape):
        raise ValueError(f'{name} has shape {array.shape}, expected {tuple(shape)}')
    bad = ~np.isfinite(array)
    if bad.any():
        if array.ndim == 1:
            raise ValueError(f'{name} = {array.tolist()} is not finite')
        row = int(np.argwhere(bad)[0][0])
        raise ValueError(f'{name}[{row}] = {array[row].tolist()} is not finite')
    return array


def closest_approach(robot_position: np.ndarray, robot_velocity: np.ndarray,
                     centres: np.ndarray, velocities: np.ndarray,
                     horizon: float) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return each obstacle's position at its time of closest approach to the robot.

    With relative position ``r = c - p`` and relative velocity ``w = v_obstacle - v_robot``,
    the separation ``|r + w t|`` is smallest at ``t = -(r . w) / |w|^2``; clipped to the
    horizon::

        t* = clip(-(r . w) / |w|^2, 0, horizon),     placed = c + v_obstacle t*,

    and ``t* = 0`` (the current position) when ``|w| < MIN_RELATIVE_SPEED`` or the obstacle
    is moving away.  The robot at ``p + v_robot t*`` then sees the obstacle at its smallest
    separation ``r + w t*``; the relative point ``p + r + w t*`` is
    ``placed - v_robot t*``.

    Parameters
    ----------
    robot_position
        ``(2,)`` [m].
    robot_velocity
        ``(2,)`` [m/s] (e.g. ``v (cos theta, sin theta)`` of the last command).
    centres
        ``(N, 2)`` obstacle centres [m] at the same time as the robot position.
    velocities
        ``(N, 2)`` obstacle velocities [m/s]
        (:func:`ripf_nav.core.perception.obstacle_tracks.update_tracks`).
    horizon
        Largest look-ahead [s], finite and >= 0.

    Returns
    -------
    placed : numpy.ndarray
        ``(N, 2)`` obstacle positions at ``t*`` [m].
    t_star : numpy.ndarray
        ``(N,)`` times of closest approach [s] in ``[0, horizon]``.

    Raises
    ------
    ValueError
        An input is not finite or has the wrong shape (the message names it).

    """
    try:
        horizon = float(horizon)
    except (TypeError, ValueError):
        raise ValueError(f'horizon = {horizon!r} is not a number') from None
    if not math.isfinite(horizon) or horizon < 0.0:
        raise ValueError(f'horizon = {horizon!r} must be finite and >= 0')
    position = _finite('robot_position', robot_position, (2,))
    own = _finite('robot_velocity', robot_velocity, (2,))
    n = len(np.asarray(centres, dtype=float).reshape(-1, 2))
    centres = _finite('centres', centres, (n, 2))
    velocities = _finite('velocities', velocities, (n, 2))
    return _placed(position, own, centres, velocities, horizon)


def _placed(position: np.ndarray, own: np.ndarray, centres: np.ndarray,
            velocities: np.ndarray, horizon: float) -> Tuple[np.ndarray, np.ndarray]:
    """Return ``(placed, t_star)`` of :func:`closest_approach` over any leading axes."""
    r = centres - position[..., None, :]
    w = velocities - own[..., None, :]
    ww = np.einsum('...i,...i->...', w, w)
    rw = np.einsum('...i,...i->...', r, w)
    moving = ww >= MIN_RELATIVE_SPEED ** 2
    with np.errstate(invalid='ignore', over='ignore'):
        t_star = np.clip(-rw / np.where(moving, ww, 1.0), 0.0, horizon)
    t_star = np.where(moving & np.isfinite(t_star), t_star, 0.0)   # inf / inf past 1e154 m
    return centres + velocities * t_star[..., None], t_star


def predicted_obstacles(positions: np.ndarray, robot_velocities: np.ndarray,
                        centres: np.ndarray, velocities: np.ndarray,
                        horizon: float) -> np.ndarray:
    """
    Return the centres the planner repels from under ``moving_obstacles: predict``, batched.

    The obstacles of :func:`closest_approach` placed at ``t*`` for ``T`` robots at once (the
    offline models' trials); an obstacle with zero velocity stays exactly where it is
    (``c + 0 t* = c``), so on a static map the planner's input, and its output, are bitwise
    those of ``static``.

    Parameters
    ----------
    positions
        ``(T, 2)`` robot positions [m].
    robot_velocities
        ``(T, 2)`` [m/s]: ``v (cos yaw, sin yaw)`` of each robot's last command.
    centres
        ``(T, N, 2)`` obstacle centres at the robots' time [m].
    velocities
        ``(T, N, 2)`` estimated obstacle velocities [m/s].
    horizon
        ``prediction_horizon`` [s], finite and >= 0.

    Returns
    -------
    numpy.ndarray
        ``(T, N, 2)`` placed centres [m].

    """
    return _placed(np.asarray(positions, float), np.asarray(robot_velocities, float),
                   np.asarray(centres, float), np.asarray(velocities, float),
                   float(horizon))[0]

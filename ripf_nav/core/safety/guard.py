"""
Limit the planner's command near obstacles and near the goal (both layers on by default).

The two safety layers are the clearance guard and the goal-approach limit.

Goal-approach limit
    Near the goal the improved attraction keeps ``v = min(k_v |F|, v_max)`` at ``v_max`` while
    ``omega`` saturates, so the tightest circle the robot can drive has radius ``v_max /
    omega_max`` = 0.077 m for the Burger, more than ``goal_tolerance`` (0.05 m): a robot that
    reaches the goal region off its heading can orbit the goal for ever (RELIABILITY.md, L3).
    The circle through the robot, tangent to its heading, that passes through the goal has
    radius ``d / (2 |sin e|)`` (``d`` the distance, ``e`` the goal's bearing off the heading);
    capping ``v <= omega_max d / (2 |sin e|)`` keeps the robot's tightest turn inside it, so it
    spirals in instead.  The cap binds only within ``2 v_max / omega_max`` = 0.155 m of the
    goal and never stops the robot while ``d > 0``.

Clearance guard

When the robot body comes closer to an obstacle surface than ``clearance_margin``, i.e. the
distance from the axle midpoint to the nearest surface drops below ``robot_radius +
clearance_margin``, the forward speed is scaled down linearly, reaching zero at contact, while
the robot heads towards that obstacle; turning is never limited, and driving away is not
slowed.  The paper's planner has no such guard (offline reproductions do not use it); the
planner node and bag replay do, through :class:`ripf_nav.core.session.NavigationSession`.
"""

from __future__ import annotations

import math
from typing import Tuple

import numpy as np

from ripf_nav.core.params import PlannerParams

#: Up to this many obstacles a float loop is faster than numpy; both give the same bits
#: (sqrt(dx*dx + dy*dy) either way; ``test_guard`` checks it).
LOOP_MAX_OBSTACLES = 32


def goal_approach_limit(command: Tuple[float, float], position: Tuple[float, float],
                        heading: float, goal: Tuple[float, float],
                        params: PlannerParams) -> Tuple[float, float]:
    """Cap ``v <- min(v, omega_max d / (2 |sin e|))``; omega unchanged (see the module doc)."""
    v, omega = command
    if not params.goal_approach_limit or v <= 0.0:
        return command
    dx, dy = goal[0] - position[0], goal[1] - position[1]
    distance = math.sqrt(dx * dx + dy * dy)
    sin_error = abs(math.cos(heading) * dy - math.sin(heading) * dx) / distance \
        if distance > 0.0 else 0.0
    if 2.0 * sin_error * v > params.omega_max * distance:
        v = params.omega_max * distance / (2.0 * sin_error)
    return v, omega


def clearance_guard(command: Tuple[float, float], position: Tuple[float, float], heading: float,
                    centres: np.ndarray, radii: np.ndarray,
                    params: PlannerParams) -> Tuple[Tuple[float, float], bool]:
    """
    Scale v by ``clip((s - robot_radius) / clearance_margin, 0, 1)`` towards an obstacle.

    ``s`` is the distance to the nearest obstacle surface; the scaling applies while the robot
    heads towards it.

    Returns the (possibly) reduced command and whether the guard is active (the body within
    the margin of some obstacle, whatever the heading).
    """
    if not params.clearance_guard or len(radii) == 0:
        return command, False
    px, py = float(position[0]), float(position[1])
    if len(radii) <= LOOP_MAX_OBSTACLES:
        nearest_dx = nearest_dy = 0.0
        best = math.inf
        for (cx, cy), radius in zip(centres.tolist() if isinstance(centres, np.ndarray)
                                    else centres, radii.tolist() if isinstance(
                                        radii, np.ndarray) else radii):
            dx, dy = float(cx) - px, float(cy) - py
            surface = math.sqrt(dx * dx + dy * dy) - float(radius)
            if surface < best:          # first minimum, as np.argmin
                best, nearest_dx, nearest_dy = surface, dx, dy
    else:
        offsets = np.asarray(centres, float) - np.array((px, py))
        surfaces = np.sqrt(offsets[:, 0] * offsets[:, 0] + offsets[:, 1] * offsets[:, 1]) \
            - np.asarray(radii, float)
        nearest = int(np.argmin(surfaces))
        best = float(surfaces[nearest])
        nearest_dx, nearest_dy = float(offsets[nearest, 0]), float(offsets[nearest, 1])
    clearance = best - params.robot_radius
    if not clearance < params.clearance_margin:
        return command, False
    towards = (math.cos(heading) * nearest_dx + math.sin(heading) * nearest_dy) > 0.0
    v, omega = command
    if towards and v > 0.0:
        scale = min(max(clearance / params.clearance_margin, 0.0), 1.0) \
            if params.clearance_margin > 0.0 else 0.0
        v = v * scale
    return (v, omega), True


def goal_approach_limit_batch(command: np.ndarray, position: np.ndarray, heading: np.ndarray,
                              goal: np.ndarray, params: PlannerParams) -> np.ndarray:
    """
    Apply :func:`goal_approach_limit` to ``T`` robots at once (the offline models' trials).

    Parameters
    ----------
    command
        ``(T, 2)`` v [m/s], omega [rad/s].
    position, heading, goal
        ``(T, 2)`` [m], ``(T,)`` [rad], ``(T, 2)`` [m].
    params
        ``goal_approach_limit`` and ``omega_max``.

    Returns
    -------
    numpy.ndarray
        ``(T, 2)`` the limited commands (a new array).

    """
    command = np.array(command, float, copy=True)
    if not params.goal_approach_limit:
        return command
    v = command[:, 0]
    dx, dy = goal[:, 0] - position[:, 0], goal[:, 1] - position[:, 1]
    distance = np.sqrt(dx * dx + dy * dy)
    with np.errstate(invalid='ignore', divide='ignore'):
        sin_error = np.where(distance > 0.0, np.abs(np.cos(heading) * dy - np.sin(heading) * dx)
                             / distance, 0.0)
        capped = params.omega_max * distance / (2.0 * sin_error)
    bind = (v > 0.0) & (2.0 * sin_error * v > params.omega_max * distance)
    command[:, 0] = np.where(bind, capped, v)
    return command


def clearance_guard_batch(command: np.ndarray, position: np.ndarray, heading: np.ndarray,
                          centres: np.ndarray, radii: np.ndarray,
                          params: PlannerParams) -> Tuple[np.ndarray, np.ndarray]:
    """
    Apply :func:`clearance_guard` to ``T`` robots at once (the offline models' trials).

    Parameters
    ----------
    command
        ``(T, 2)`` v [m/s], omega [rad/s].
    position, heading
        ``(T, 2)`` [m] and ``(T,)`` [rad].
    centres, radii
        ``(T, N, 2)`` and ``(T, N)`` obstacles the guard sees [m].
    params
        ``clearance_guard``, ``clearance_margin`` and ``robot_radius``.

    Returns
    -------
    command : numpy.ndarray
        ``(T, 2)`` the guarded commands (a new array).
    active : numpy.ndarray
        ``(T,)`` bool: the body is within the margin of some obstacle.

    """
    command = np.array(command, float, copy=True)
    trials = len(command)
    if not params.clearance_guard or np.shape(radii)[-1] == 0:
        return command, np.zeros(trials, bool)
    offsets = np.asarray(centres, float) - position[:, None, :]
    surfaces = np.sqrt(offsets[..., 0] * offsets[..., 0] + offsets[..., 1] * offsets[..., 1]) \
        - np.asarray(radii, float)
    nearest = np.argmin(surfaces, axis=1)
    rows = np.arange(trials)
    clearance = surfaces[rows, nearest] - params.robot_radius
    active = clearance < params.clearance_margin
    towards = (np.cos(heading) * offsets[rows, nearest, 0]
               + np.sin(heading) * offsets[rows, nearest, 1]) > 0.0
    v = command[:, 0]
    if params.clearance_margin > 0.0:
        scale = np.clip(clearance / params.clearance_margin, 0.0, 1.0)
    else:
        scale = np.zeros(trials)
    command[:, 0] = np.where(active & towards & (v > 0.0), v * scale, v)
    return command, active

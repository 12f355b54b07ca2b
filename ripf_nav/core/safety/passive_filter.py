"""
Passive safety: the last layer on the command, so that if a contact happens the robot is at rest.

The rule (Fraichard's passive safety; Bouraine et al. for moving obstacles): a command is
admissible when, applied for the latency plus one control period and then followed by a stop
as the stopping model (:mod:`ripf_nav.core.safety.stopping`) says, the robot comes to rest
before touching any obstacle's predicted disc.  The filter returns the admissible command
closest to the incoming one.

The robot
    From the measured speed ``v_m`` and the command ``v``, its speed stays below
    ``s = max(v_m, v)`` [m/s] (the controller settles towards the command without overshoot
    worth the name; ``stopping_response`` measures it).  Over ``tau = latency + period`` [s] it
    drives at most ``s tau``, then stops within ``stopping_distance(s)``: its reach is
    ``D = s tau + stopping_distance(s)`` along the arc of curvature ``omega / v`` from its
    pose, and it is at rest by ``T = tau + stopping_time(s)``.  The arc is held as its chord (a
    segment from the axle midpoint) widened by the sagitta; an arc of more than half a turn is
    held as the disc of radius D.  The whole segment counts as occupied over all of [0, T].
The obstacles
    Each obstacle is a disc of centre ``c``, radius ``r``, velocity ``u`` (zero for known
    circles, wall chains and scan circles; a track's estimate otherwise) and position standard
    deviation ``sigma``.  At time ``t`` it may be anywhere within ``r + robot_radius +
    sigma_scale sigma + a t^2 / 2`` of ``c + u t``, with ``a = person_max_accel`` for tracks
    (what a walking person can change in that time) and 0 for static obstacles.  A track whose
    velocity is not finite or faster than ``max_track_speed`` is static at its position with the
    acceleration growth (the caller logs it once; :func:`sanitise_tracks`).
The check
    [0, T] is cut into ``intervals`` equal parts; over part k the obstacle's centre sweeps the
    segment from ``c + u t_k`` to ``c + u t_(k+1)`` and its radius is at most the radius at
    ``t_(k+1)``.  The command is admissible when every swept segment stays farther from the
    robot's segment than that radius plus the sagitta (conservative: no sampling gap).
The choice
    The incoming command if it is admissible (``free``); else the largest admissible speed
    below it with the same turn rate (``slowed``, bisection, at least ``v_m`` must be
    admissible); else speed zero with the same turn rate (``braking``): turning in place is
    always admissible, and a zero command is the fastest stop the model knows.  It never drives
    backwards, never raises |v| or |omega|, and a zero command stays zero.

Status (issue 18): this is the numpy reference of the rule, tested against closed forms and the
simulated closed loop; it is not yet wired into the session, the offline models or the sim.  It
costs about 0.1-0.3 ms a call at 40 obstacles (2026-12-23, measured at load 4 on 2 cores, an
obstacle-free bounding check first), above the node's budget of twice the planner cycle; the
node's float-math scalar kernel and the Monte-Carlo's batched one come with the wiring, tested
against this one.

``person_max_accel`` = 2.0 m/s^2: pedestrians' acceleration towards their desired speed in the
social-force model relaxes with tau = 0.5 s (Helbing and Molnar, Phys. Rev. E 51, 1995) at
walking speeds of about 1.0-1.3 m/s, i.e. 2.0-2.6 m/s^2 at the start of a step; walking people
do not sustain more.  A person who runs at the robot exceeds it (README, "Among people").
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import NamedTuple, Tuple

import numpy as np

from ripf_nav.core.safety.stopping import stopping_distance, stopping_time, StoppingParams
from ripf_nav.core.schema import parameter, validate_fields

SAFETY_STATES = ('free', 'slowed', 'braking')


@dataclass(frozen=True)
class SafetyFilterParams:
    """The passive-safety filter's assumptions about people and its search."""

    person_max_accel: float = parameter(2.0, 'Largest acceleration of a tracked person (the '
                                        'predicted disc grows by a t^2 / 2)', 'm/s^2', 0.0,
                                        20.0)
    sigma_scale: float = parameter(2.0, 'Predicted discs grow by this many position standard '
                                   'deviations of the track', '', 0.0, 10.0)
    max_track_speed: float = parameter(3.0, 'Track velocities above this (or not finite) are '
                                       'not believed: the track is static at its position',
                                       'm/s', 0.0, 20.0)
    intervals: int = parameter(4, 'Parts of [0, T] over which each obstacle sweeps',
                               'intervals', 1, 64, integer=True)
    bisection_steps: int = parameter(8, 'Bisection steps for the largest admissible speed',
                                     'steps', 1, 40, integer=True)

    def __post_init__(self) -> None:
        validate_fields(self)


class Obstacles(NamedTuple):
    """
    Every obstacle the filter checks, as arrays over N obstacles (known, walls, scan, tracks).

    ``centres`` (N, 2) [m], ``radii`` (N,) [m], ``velocities`` (N, 2) [m/s] (zero when
    static), ``position_std`` (N,) [m], ``moving`` (N,) bool: the acceleration growth applies
    (tracks of people).
    """

    centres: np.ndarray
    radii: np.ndarray
    velocities: np.ndarray
    position_std: np.ndarray
    moving: np.ndarray

    @staticmethod
    def static(centres, radii) -> 'Obstacles':
        """Return static discs (known circles, wall chains, scan circles)."""
        centres = np.asarray(centres, float).reshape(-1, 2)
        n = centres.shape[0]
        return Obstacles(centres, np.asarray(radii, float).reshape(n), np.zeros((n, 2)),
                         np.zeros(n), np.zeros(n, bool))


class FilterResult(NamedTuple):
    """The filtered command, the filter's state and the speed limit it set."""

    v: float
    omega: float
    state: str             #: one of :data:`SAFETY_STATES`
    limited_v: float       #: incoming v minus the output v [m/s] (0 when free)


def sanitise_tracks(obstacles: Obstacles, params: SafetyFilterParams
                    ) -> Tuple[Obstacles, np.ndarray]:
    """
    Return the obstacles with unbelievable track velocities zeroed, and which were zeroed.

    A velocity that is not finite or faster than ``max_track_speed`` is set to zero; the
    obstacle keeps its acceleration growth (``moving`` set).  The caller logs the mask once.
    """
    velocities = obstacles.velocities
    speed = np.hypot(velocities[:, 0], velocities[:, 1])
    bad = ~(speed <= params.max_track_speed)        # nan compares False: bad
    if not bad.any():
        return obstacles, bad
    return obstacles._replace(velocities=np.where(bad[:, None], 0.0, velocities),
                              moving=obstacles.moving | bad), bad


def _segment_distance(p0, p1, q0, q1):
    """
    Return the distances between segments ``p0 p1`` (2,) and ``q0 q1`` (M, 2) [m], (M,).

    The closest points by the clamped parametric solution (degenerate segments included).
    """
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    a = float(d1 @ d1)
    e = np.einsum('ij,ij->i', d2, d2)
    f = np.einsum('ij,ij->i', d2, r)
    line = e > 1e-18                                   # q segments that are not points
    safe_e = np.where(line, e, 1.0)
    if a <= 1e-18:                                     # p is a point
        s = np.zeros_like(e)
        t = np.where(line, np.clip(f / safe_e, 0.0, 1.0), 0.0)
    else:
        c = r @ d1
        b = d2 @ d1
        denom = a * e - b * b
        s = np.where(denom > 1e-18 * a * safe_e,
                     np.clip((b * f - c * e) / np.where(denom > 0.0, denom, 1.0), 0.0, 1.0),
                     0.0)
        s = np.where(line, s, np.clip(-c / a, 0.0, 1.0))
        t = np.where(line, (b * s + f) / safe_e, 0.0)
        s = np.where(t < 0.0, np.clip(-c / a, 0.0, 1.0), s)
        s = np.where(t > 1.0, np.clip((b - c) / a, 0.0, 1.0), s)
        t = np.clip(t, 0.0, 1.0)
    gap = r + s[:, None] * d1 - t[:, None] * d2
    return np.hypot(gap[:, 0], gap[:, 1])


def robot_reach(v: float, omega: float, measured_v: float, latency: float, period: float,
                stopping: StoppingParams) -> Tuple[float, float]:
    """Return (reach D [m], rest time T [s]) of command speed ``v`` (see the module doc)."""
    s = max(measured_v, v, 0.0)
    tau = latency + period
    return s * tau + stopping_distance(s, stopping), tau + stopping_time(s, stopping)


def admissible(v: float, omega: float, pose: Tuple[float, float, float], measured_v: float,
               latency: float, period: float, obstacles: Obstacles, robot_radius: float,
               stopping: StoppingParams, params: SafetyFilterParams) -> bool:
    """
    Whether command (``v``, ``omega``) leaves the robot at rest before any predicted contact.

    Parameters
    ----------
    v, omega
        The command [m/s, rad/s].
    pose
        Measured x, y [m], yaw [rad] of the axle midpoint.
    measured_v
        Forward speed estimated from the pose stream [m/s].
    latency, period
        Pose age plus scan age [s], and the control period [s].
    obstacles
        :class:`Obstacles` (after :func:`sanitise_tracks`).
    robot_radius
        The robot's disc [m].
    stopping, params
        The stopping model and the filter's parameters.

    Returns
    -------
    bool
        True when admissible.

    """
    if obstacles.radii.size == 0:
        return True
    reach, rest = robot_reach(v, omega, measured_v, latency, period, stopping)
    x, y, yaw = pose
    curvature = omega / v if v > 1e-9 else 0.0
    bend = curvature * reach
    start = np.array([x, y])
    if abs(bend) > math.pi:              # more than half a turn: the disc of radius D
        end, widen = start, reach
    else:
        chord = reach if abs(bend) < 1e-9 else 2.0 * math.sin(bend / 2.0) / curvature
        sagitta = 0.0 if abs(bend) < 1e-9 else (1.0 - math.cos(bend / 2.0)) / abs(curvature)
        direction = yaw + bend / 2.0
        end = start + chord * np.array([math.cos(direction), math.sin(direction)])
        widen = sagitta
    # obstacles that cannot come near the robot's segment within [0, rest] need no sweep
    middle = 0.5 * (start + end)
    half = 0.5 * math.hypot(end[0] - start[0], end[1] - start[1])
    speed = np.hypot(obstacles.velocities[:, 0], obstacles.velocities[:, 1])
    largest = (obstacles.radii + robot_radius + params.sigma_scale * obstacles.position_std
               + np.where(obstacles.moving, 0.5 * params.person_max_accel * rest * rest, 0.0)
               + widen + half + speed * rest)
    offset = obstacles.centres - middle
    near = np.hypot(offset[:, 0], offset[:, 1]) <= largest
    if not near.any():
        return True
    obstacles = Obstacles(*(field[near] for field in obstacles))
    times = np.linspace(0.0, rest, params.intervals + 1)
    growth = (params.sigma_scale * obstacles.position_std)[:, None] + np.where(
        obstacles.moving[:, None], 0.5 * params.person_max_accel * times[None, 1:] ** 2, 0.0)
    radius = (obstacles.radii + robot_radius)[:, None] + growth + widen          # (N, K)
    moved = obstacles.velocities[:, None, :] * times[None, :, None]               # (N, K+1, 2)
    path = obstacles.centres[:, None, :] + moved
    first, last = path[:, :-1], path[:, 1:]
    distance = _segment_distance(start, end, first.reshape(-1, 2), last.reshape(-1, 2))
    return bool(np.all(distance > radius.reshape(-1)))


def safety_filter(command: Tuple[float, float], pose: Tuple[float, float, float],
                  measured_v: float, latency: float, period: float, obstacles: Obstacles,
                  robot_radius: float, stopping: StoppingParams,
                  params: SafetyFilterParams) -> FilterResult:
    """
    Return the admissible command closest to ``command`` (see the module doc).

    ``command`` comes from the slew limit, the goal-approach limit, the clearance guard and the
    clamp; the output is within it: ``0 <= v <= max(command v, 0)``, omega unchanged.  Inputs
    that are not finite give the zero command (``braking``).
    """
    v_in, omega = float(command[0]), float(command[1])
    values = (v_in, omega, measured_v, latency, period, *pose)
    if not all(math.isfinite(value) for value in values):
        return FilterResult(0.0, 0.0, 'braking', max(v_in, 0.0) if math.isfinite(v_in) else 0.0)
    if v_in <= 0.0:
        return FilterResult(0.0, omega, 'free', 0.0)

    def ok(v):
        return admissible(v, omega, pose, measured_v, latency, period, obstacles,
                          robot_radius, stopping, params)

    if ok(v_in):
        return FilterResult(v_in, omega, 'free', 0.0)
    low = min(max(measured_v, 0.0), v_in)
    if low < v_in and ok(low):
        high = v_in
        for _ in range(params.bisection_steps):
            middle = 0.5 * (low + high)
            if ok(middle):
                low = middle
            else:
                high = middle
        if low > 0.0:
            return FilterResult(low, omega, 'slowed', v_in - low)
    return FilterResult(0.0, omega, 'braking', v_in)

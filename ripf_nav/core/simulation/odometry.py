"""
What a Turtlebot3 Burger's own localisation would tell the planner: wheel odometry and AMCL.

Two pure models the simulated robot runs on its true motion, testable without DDS; randomness
is injected (``rng``, a seeded :class:`numpy.random.Generator`), time by the caller.

Wheel odometry (:func:`wheel_odometry_step`)
    The Burger's bringup integrates its wheel encoders into ``odom`` (frame ``odom``, child
    ``base_footprint``, starting at (0, 0, 0)).  Here each wheel's travel over a tick is what
    the true motion rolled it: the true pose increment in the body frame,
    ``(dx_b, dy_b, dtheta)``, is the arc of length ``ds = dx_b dtheta / sin(dtheta)`` and turn
    ``dtheta`` (a unicycle's exact arc), so the wheels rolled
    ``d_r = ds + dtheta L / 2`` and ``d_l = ds - dtheta L / 2`` [m] (``L`` the wheel separation,
    0.160 m; the wheel speeds ``(v +- omega L / 2) / r`` [rad/s], r = 0.033 m, integrated exactly
    rather than sampled at the tick).  The encoders measure

        ``m_w = s_w d_w + drift sqrt(SLIP_LENGTH |d_w|) n_w``,   ``n_w ~ N(0, 1)`` per tick,

    with a scale error ``s_w = 1 + drift z_w``, ``z_w ~ N(0, 1)`` drawn once per run (a wheel's
    radius and the tyre's load), and slip, a random walk whose variance grows with the distance
    rolled (so it does not depend on the tick rate).  ``drift`` (the sim's ``odom_drift``) is
    thus the standard deviation of each wheel's relative travel error over 1 m, from the scale
    error and as much again from slip.  The measured arc ``ds' = (m_r + m_l) / 2``,
    ``dtheta' = (m_r - m_l) / L`` replaces the true one: the odometry increment is the true
    increment plus ``arc(ds', dtheta') - arc(ds, dtheta)`` (body frame), composed onto the
    odometry pose.  With ``drift = 0`` no number is drawn and the odometry pose is the true pose
    expressed in the start pose's frame, ``T_start^-1 T_now``, to rounding.

    An illustrative ``odom_drift`` is 0.001 (0.1 % per wheel).  It is a guess, not a
    measurement on a Burger: the value at which this model's position error is the 1-2 % of
    distance travelled commonly quoted for differential-drive odometry on a hard floor
    (measured with this model, straight runs, 100 seeds: RMS 0.021 m after 2 m, 1.1 %; 0.117 m
    after 5 m, 2.3 %).  The error is mostly cross-track: the two wheels' scale difference turns
    the heading by ``sqrt(2) drift / L`` (0.009 rad) per metre driven (std), so the
    cross-track error grows as ``sqrt(2) drift D^2 / (2 L)`` while the along-track one grows
    as ``drift D / sqrt(2)``; 0.01 gives 10-20 % (0.21 m after 2 m, 1.1 m after 5 m).

AMCL-like pose (:func:`amcl_step`)
    nav2_amcl publishes ``amcl_pose`` after a filter update, and updates only when odometry has
    moved more than ``update_min_d`` = 0.25 m in x or in y, or turned more than
    ``update_min_a`` = 0.2 rad, since the last update (its defaults; ``AmclNode::
    shouldUpdateFilter`` compares each odometry axis separately, so a diagonal drive goes up to
    0.35 m), checked at each laser scan; it also publishes once on its initial pose.  Never at
    rest otherwise.  The pose published is the true map pose plus Gaussian noise of
    ``noise_xy`` (per axis) and ``noise_yaw``, with that noise as its covariance (6 x 6,
    row-major, x y z roll pitch yaw).  The defaults, 0.05 m and 0.03 rad, are a guess at a
    converged AMCL on a small indoor map with an LDS-01 (particle-cloud spreads of a few
    centimetres and a couple of degrees); they are independent draws per pose, where a real
    filter's errors are correlated from one update to the next.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional, Tuple

import numpy as np

from ripf_nav.core.schema import parameter, validate_fields

#: ``(x [m], y [m], yaw [rad])``.
Pose2D = Tuple[float, float, float]
#: [m] distance over which a wheel's slip reaches ``drift`` standard deviations of its travel
SLIP_LENGTH = 1.0
#: [m] one encoder tick of the Burger's wheel: 2 pi r / 4096 (Dynamixel XL430-W250, 4096
#: pulses per revolution): the floor of the odometry's position standard deviation
ENCODER_TICK = 2.0 * math.pi * 0.033 / 4096
#: [m/s] the XL430's velocity unit, 0.229 rev/min at the rim: the floor of the speed std
VELOCITY_UNIT = 0.229 * 2.0 * math.pi / 60.0 * 0.033
#: Indices of x, y, yaw on the diagonal of a row-major 6 x 6 covariance, and of (x, y)/(y, x).
COV_X, COV_Y, COV_YAW, COV_XY, COV_YX = 0, 7, 35, 1, 6
#: Indices of (x, yaw) and (yaw, x) of a row-major 6 x 6 covariance (a twist's v, omega).
COV_X_YAW, COV_YAW_X = 5, 30


@dataclass(frozen=True)
class WheelOdometryParams:
    """The Burger's wheels and the size of their errors (SimParams' ``odom_drift``)."""

    drift: float = parameter(0.0, "Std of each wheel's relative travel error over 1 m (scale "
                             'error and slip)', '', 0.0, 0.5)
    wheel_separation: float = parameter(0.160, 'Distance between the wheels (Burger)', 'm',
                                        0.01, 10.0)
    wheel_radius: float = parameter(0.033, 'Wheel radius (Burger)', 'm', 0.001, 1.0)

    def __post_init__(self) -> None:
        validate_fields(self)


@dataclass(frozen=True)
class WheelOdometryState:
    """The odometry pose in frame ``odom``, the wheels' scale factors, the distance measured."""

    pose: Pose2D = (0.0, 0.0, 0.0)
    scale: Tuple[float, float] = (1.0, 1.0)     #: ``(s_r, s_l)``
    distance: float = 0.0                       #: [m] sum of ``|ds'|`` so far


def wrap(angle: float) -> float:
    """Return ``angle`` [rad] wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def relative_pose(origin: Pose2D, pose: Pose2D) -> Pose2D:
    """
    Return ``pose`` expressed in the frame of ``origin``: ``T_origin^-1 T_pose``.

    Parameters
    ----------
    origin, pose : (float, float, float)
        ``(x [m], y [m], yaw [rad])`` in one frame.

    Returns
    -------
    (float, float, float)
        ``(R(-yaw_o) (p - p_o), wrap(yaw - yaw_o))``.

    """
    dx, dy = pose[0] - origin[0], pose[1] - origin[1]
    c, s = math.cos(origin[2]), math.sin(origin[2])
    return c * dx + s * dy, -s * dx + c * dy, wrap(pose[2] - origin[2])


def compose(pose: Pose2D, increment: Pose2D) -> Pose2D:
    """Return ``T_pose T_increment`` (``increment`` in ``pose``'s body frame), yaw wrapped."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return (pose[0] + c * increment[0] - s * increment[1],
            pose[1] + s * increment[0] + c * increment[1], wrap(pose[2] + increment[2]))


def arc(length: float, turn: float) -> Pose2D:
    """
    Return the body-frame increment of an arc: ``(s sin(a) / a, s (1 - cos a) / a, a)``.

    Parameters
    ----------
    length : float
        ``s``, the arc length of the axle midpoint [m] (negative backwards).
    turn : float
        ``a``, the heading change [rad].

    """
    if abs(turn) < 1e-9:
        return length * (1.0 - turn * turn / 6.0), length * turn / 2.0, turn
    return length * math.sin(turn) / turn, length * (1.0 - math.cos(turn)) / turn, turn


def start_wheel_odometry(params: WheelOdometryParams,
                         rng: np.random.Generator) -> WheelOdometryState:
    """
    Return the odometry at start-up: pose (0, 0, 0), scale factors ``1 + drift z_w``.

    Parameters
    ----------
    params : WheelOdometryParams
        Wheels and drift.
    rng : numpy.random.Generator
        Two draws (right, left) when ``drift > 0``; none otherwise.

    """
    if params.drift <= 0.0:
        return WheelOdometryState()
    z_r, z_l = rng.normal(0.0, 1.0, 2)
    return WheelOdometryState(scale=(1.0 + params.drift * float(z_r),
                                     1.0 + params.drift * float(z_l)))


def wheel_odometry_step(state: WheelOdometryState, before: Pose2D, after: Pose2D,
                        params: WheelOdometryParams,
                        rng: np.random.Generator) -> WheelOdometryState:
    """
    Advance the odometry by one tick of true motion, from ``before`` to ``after``.

    See the module docstring for the equations.

    Parameters
    ----------
    state : WheelOdometryState
        The odometry so far (not modified).
    before, after : (float, float, float)
        True ``(x [m], y [m], yaw [rad])`` of the axle midpoint at the tick's start and end
        (any fixed frame; a tick turns less than pi).
    params : WheelOdometryParams
        Wheels and drift.
    rng : numpy.random.Generator
        Two slip draws (right, left) per tick when ``drift > 0``; none otherwise.

    Returns
    -------
    WheelOdometryState
        The odometry after the tick.

    """
    true_increment = relative_pose(before, after)
    dx_b, _, turn = true_increment
    length = dx_b if abs(turn) < 1e-9 else dx_b * turn / math.sin(turn)
    if params.drift <= 0.0:
        return WheelOdometryState(compose(state.pose, true_increment), state.scale,
                                  state.distance + abs(length))
    half = turn * params.wheel_separation / 2.0
    rolled = (length + half, length - half)
    slip = rng.normal(0.0, 1.0, 2)
    measured = [s * d + params.drift * math.sqrt(SLIP_LENGTH * abs(d)) * float(n)
                for s, d, n in zip(state.scale, rolled, slip)]
    measured_length = (measured[0] + measured[1]) / 2.0
    measured_turn = (measured[0] - measured[1]) / params.wheel_separation
    true_arc, measured_arc = arc(length, turn), arc(measured_length, measured_turn)
    increment = tuple(t + m - a for t, m, a in zip(true_increment, measured_arc, true_arc))
    return WheelOdometryState(compose(state.pose, increment), state.scale,
                              state.distance + abs(measured_length))


def wheel_speeds(v: float, omega: float, params: WheelOdometryParams) -> Tuple[float, float]:
    """
    Return the wheels' angular speeds ``((v + omega L / 2) / r, (v - omega L / 2) / r)`` [rad/s].

    Parameters
    ----------
    v, omega : float
        Body velocities [m/s, rad/s].
    params : WheelOdometryParams
        ``L`` = ``wheel_separation``, ``r`` = ``wheel_radius``.

    """
    half = omega * params.wheel_separation / 2.0
    return (v + half) / params.wheel_radius, (v - half) / params.wheel_radius


def measured_twist(state: WheelOdometryState, v: float, omega: float,
                   params: WheelOdometryParams) -> Tuple[float, float]:
    """
    Return the body velocity the encoders report: ``(v', omega')`` [m/s, rad/s].

    The wheels turn at :func:`wheel_speeds` of the true ``(v, omega)``; each reads its rim
    speed ``u_w = s_w r w_w`` through its scale error, and ``v' = (u_r + u_l) / 2``,
    ``omega' = (u_r - u_l) / L``.  Slip is left out: it is modelled as a random walk in
    position, and its white per-tick increments differentiated at the tick rate would be noise
    no encoder shows.
    """
    w_r, w_l = wheel_speeds(v, omega, params)
    u_r = state.scale[0] * params.wheel_radius * w_r
    u_l = state.scale[1] * params.wheel_radius * w_l
    return (u_r + u_l) / 2.0, (u_r - u_l) / params.wheel_separation


def odometry_covariance(state: WheelOdometryState, v: float, omega: float,
                        params: WheelOdometryParams) -> Tuple[Tuple[float, ...],
                                                              Tuple[float, ...]]:
    """
    Return the pose and twist covariances of an Odometry message (6 x 6, row-major).

    Pose: ``sigma_xy = ENCODER_TICK + drift D`` on x and y, ``sigma_yaw = sqrt(2) (ENCODER_TICK
    + drift D) / L`` on yaw, ``D`` the distance measured (a first-order size of the scale
    error's effect, not a filter's estimate).  Twist: the scale model propagated to
    ``(v', omega')``, with ``u_w = v +- omega L / 2``: ``var v = drift^2 (u_r^2 + u_l^2) / 4
    + VELOCITY_UNIT^2``, ``var omega = drift^2 (u_r^2 + u_l^2) / L^2 + (2 VELOCITY_UNIT /
    L)^2``, ``cov(v, omega) = drift^2 (u_r^2 - u_l^2) / (2 L)``.  z, roll and pitch are 0: a
    planar robot's are fixed, not estimated.

    Returns
    -------
    (tuple of 36 float, tuple of 36 float)
        Pose covariance, twist covariance.

    """
    sep = params.wheel_separation
    sigma = ENCODER_TICK + params.drift * state.distance
    pose = [0.0] * 36
    pose[COV_X] = pose[COV_Y] = sigma * sigma
    pose[COV_YAW] = 2.0 * sigma * sigma / (sep * sep)
    u_r, u_l = v + omega * sep / 2.0, v - omega * sep / 2.0
    d2 = params.drift * params.drift
    twist = [0.0] * 36
    twist[COV_X] = d2 * (u_r * u_r + u_l * u_l) / 4.0 + VELOCITY_UNIT ** 2
    twist[COV_YAW] = d2 * (u_r * u_r + u_l * u_l) / (sep * sep) + (2.0 * VELOCITY_UNIT / sep) ** 2
    twist[COV_X_YAW] = twist[COV_YAW_X] = d2 * (u_r * u_r - u_l * u_l) / (2.0 * sep)
    return tuple(pose), tuple(twist)


@dataclass(frozen=True)
class AmclParams:
    """When nav2_amcl publishes (its defaults) and how far off its poses are (SimParams)."""

    update_min_d: float = parameter(0.25, 'Odometry motion in x or in y before an update', 'm',
                                    0.0, 100.0)
    update_min_a: float = parameter(0.2, 'Odometry turn before an update', 'rad', 0.0, 10.0)
    noise_xy: float = parameter(0.05, 'Std of the position error, per axis', 'm', 0.0, 10.0)
    noise_yaw: float = parameter(0.03, 'Std of the yaw error', 'rad', 0.0, 10.0)

    def __post_init__(self) -> None:
        validate_fields(self)


@dataclass(frozen=True)
class AmclState:
    """The odometry pose at the last publication (None before the first)."""

    last_odometry: Optional[Pose2D] = None


def amcl_moved(last: Pose2D, odometry: Pose2D, params: AmclParams) -> bool:
    """
    Return whether odometry moved enough since ``last`` for nav2_amcl to update.

    The rule: ``|dx| > update_min_d or |dy| > update_min_d or |dyaw| > update_min_a``, the
    differences taken between odometry poses in frame ``odom``.
    """
    return (abs(odometry[0] - last[0]) > params.update_min_d
            or abs(odometry[1] - last[1]) > params.update_min_d
            or abs(wrap(odometry[2] - last[2])) > params.update_min_a)


def amcl_step(state: AmclState, odometry: Pose2D, true_pose: Pose2D, params: AmclParams,
              rng: np.random.Generator) -> Tuple[AmclState, Optional[Pose2D]]:
    """
    Decide whether AMCL publishes at this laser scan, and what.

    Parameters
    ----------
    state : AmclState
        The odometry pose at the last publication (not modified).
    odometry : (float, float, float)
        The odometry pose now, frame ``odom`` (what AMCL measures motion by).
    true_pose : (float, float, float)
        The true pose now, in the map frame.
    params : AmclParams
        Thresholds and noise.
    rng : numpy.random.Generator
        Three draws (x, y, yaw) per publication, none otherwise.

    Returns
    -------
    (AmclState, (float, float, float) or None)
        The new state and the pose published, ``true_pose + (n_x, n_y, n_yaw)`` with
        ``n ~ N(0, noise_xy^2)``, ``N(0, noise_xy^2)``, ``N(0, noise_yaw^2)`` (yaw wrapped): the
        first call publishes (AMCL's initial pose), later ones when :func:`amcl_moved`.

    """
    if state.last_odometry is not None and not amcl_moved(state.last_odometry, odometry,
                                                          params):
        return state, None
    n_x, n_y, n_yaw = rng.normal(0.0, 1.0, 3)
    pose = (true_pose[0] + params.noise_xy * float(n_x),
            true_pose[1] + params.noise_xy * float(n_y),
            wrap(true_pose[2] + params.noise_yaw * float(n_yaw)))
    return AmclState(tuple(float(v) for v in odometry)), pose


def amcl_covariance(params: AmclParams) -> Tuple[float, ...]:
    """
    Return the covariance of an AMCL pose (6 x 6, row-major, x y z roll pitch yaw).

    ``noise_xy^2`` at (x, x) and (y, y), ``noise_yaw^2`` at (yaw, yaw), 0 elsewhere, as
    nav2_amcl fills it (x-y block and yaw only).
    """
    cov = [0.0] * 36
    cov[COV_X] = cov[COV_Y] = params.noise_xy ** 2
    cov[COV_YAW] = params.noise_yaw ** 2
    return tuple(cov)

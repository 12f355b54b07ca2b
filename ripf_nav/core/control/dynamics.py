"""
Uncertain differential-drive dynamics: the paper's model (1)-(3) made concrete (SPEC 1.1).

The body velocity ``u = [v, omega]`` obeys (3), ``M u_dot + C(q_dot) u + tau_d = B tau``, with

    M = diag(m_bar, I_bar),  m_bar = m + 2 I_w / r**2,  I_bar = I_c + m d**2 + 2 b**2 I_w / r**2
    C = [[0, -m d omega], [m d omega, 0]]
    B = (1/r) [[1, 1], [b, -b]]

and the pose ``q = [x, y, theta]`` follows the unicycle kinematics (1).  ``d`` is the distance of
the centre of mass ahead of the axle midpoint.  Optional viscous wheel friction adds
``diag(f_v, f_omega) u`` to the left-hand side of (3).

Arrays: a state is ``(..., 5)`` ``[x, y, theta, v, omega]`` [m, m, rad, m/s, rad/s], torques are
``(..., 2)`` ``[tau_R, tau_L]`` [N m], a disturbance is ``(..., 2)`` ``[tau_d1, tau_d2]``
[N, N m].  Every function is pure.  :func:`plant_constants` and :func:`dynamics_step_floats`
are the allocation-free scalar path used in the 1 kHz tracking loop; the tests check that it
agrees with the numpy path.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import NamedTuple, Tuple

import numpy as np
from ripf_nav.core.schema import parameter, validate_fields

FloatTuple5 = Tuple[float, float, float, float, float]


@dataclass(frozen=True)
class RobotParams:
    """
    Physical parameters of a differential-drive robot; defaults are a Turtlebot3 Burger.

    Sources of the defaults:

    - base and wheel inertials: ROBOTIS ``turtlebot3_description/urdf/turtlebot3_burger.urdf``
      (``base_link`` 0.8257 kg, I_zz 2.006e-3 kg m^2, inertial origin at the axle midpoint, so
      d = 0; each wheel 0.0285 kg, spin inertia 2.07e-5 kg m^2).  ``mass`` is the total
      0.8257 + 2 * 0.0285 = 0.8827 kg; ``yaw_inertia`` is the base I_zz plus the two wheel
      masses at +-b: 2.006e-3 + 2 * 0.0285 * 0.08**2 = 2.3708e-3 kg m^2 (the wheels' own
      inertia about a vertical diameter, about 1.1e-5 kg m^2 each, is neglected as in SPEC 1.1).
    - wheel radius 0.033 m and separation 0.160 m: the URDF and
      ``turtlebot3_fake_node/param/burger.yaml``.
    - torque and speed limits: ROBOTIS e-Manual, DYNAMIXEL XL430-W250 (Burger's actuator) at
      the Burger's nominal 11.1 V LiPo: stall torque 1.4 N m, no-load speed 57 rpm =
      5.969 rad/s (1.5 N m and 61 rpm at 12 V).  Note that 57 rpm * r = 0.197 m/s, below the
      advertised v_max = 0.22 m/s, and a spin at omega_max = 2.84 rad/s needs 6.88 rad/s per
      wheel: a command at the Burger's limits saturates the wheels.
    """

    mass: float = parameter(0.8827, 'Total mass m (base and both wheels)', 'kg', 1e-6, 1e4)
    yaw_inertia: float = parameter(2.3708e-3, 'Yaw inertia I_c about the centre of mass',
                                   'kg m^2', 1e-9, 1e4)
    wheel_radius: float = parameter(0.033, 'Wheel radius r', 'm', 1e-4, 10.0)
    half_axle: float = parameter(0.080, 'Half of the wheel separation, b', 'm', 1e-4, 10.0)
    wheel_inertia: float = parameter(2.07e-5, 'Spin inertia I_w of one wheel', 'kg m^2',
                                     0.0, 1e3)
    com_offset: float = parameter(0.0, 'Centre of mass ahead of the axle midpoint, d', 'm',
                                  -10.0, 10.0)
    max_wheel_torque: float = parameter(1.4, 'Wheel torque limit (XL430-W250 stall, 11.1 V)',
                                        'N m', 1e-9, 1e4)
    max_wheel_speed: float = parameter(5.969, 'Wheel speed limit (XL430-W250 no-load 57 rpm, '
                                       '11.1 V)', 'rad/s', 1e-9, 1e5)
    linear_friction: float = parameter(0.0, 'Viscous friction f_v on v', 'N s/m', 0.0, 1e4)
    angular_friction: float = parameter(0.0, 'Viscous friction f_omega on omega', 'N m s/rad',
                                        0.0, 1e4)
    command_quantisation: bool = parameter(False, 'Round velocity commands to 0.01 m/s and '
                                           '0.01 rad/s like the Turtlebot3 firmware')
    command_resolution: Tuple[float, ...] = parameter(
        (0.01, 0.01), 'Resolution of (v, omega) commands when quantised', 'm/s, rad/s',
        1e-9, 10.0, length=(2,))

    def __post_init__(self) -> None:
        validate_fields(self)


def reflected_mass(robot: RobotParams) -> float:
    """Return m_bar = m + 2 I_w / r**2 [kg], the (1, 1) entry of M (SPEC 1.1)."""
    return robot.mass + 2.0 * robot.wheel_inertia / robot.wheel_radius ** 2


def reflected_inertia(robot: RobotParams) -> float:
    """Return I_bar = I_c + m d**2 + 2 b**2 I_w / r**2 [kg m^2], the (2, 2) entry of M."""
    return (robot.yaw_inertia + robot.mass * robot.com_offset ** 2
            + 2.0 * robot.half_axle ** 2 * robot.wheel_inertia / robot.wheel_radius ** 2)


def mass_matrix(robot: RobotParams) -> np.ndarray:
    """Return the inertia matrix M = diag(m_bar, I_bar) of (3), ``(2, 2)`` [kg, kg m^2]."""
    return np.diag([reflected_mass(robot), reflected_inertia(robot)])


def coriolis_matrix(robot: RobotParams, omega) -> np.ndarray:
    """
    Return the Coriolis matrix C(q_dot) = [[0, -m d omega], [m d omega, 0]] of (3).

    Parameters
    ----------
    robot
        Robot parameters.
    omega
        Yaw rate [rad/s], a scalar or ``(N,)``.

    Returns
    -------
    numpy.ndarray
        ``(2, 2)`` or ``(N, 2, 2)``; skew-symmetric, so M_dot - 2C is too (Property 1).

    """
    omega = np.asarray(omega, dtype=float)
    k = robot.mass * robot.com_offset * omega
    out = np.zeros(omega.shape + (2, 2))
    out[..., 0, 1] = -k
    out[..., 1, 0] = k
    return out


def input_matrix(robot: RobotParams) -> np.ndarray:
    """Return B = (1/r) [[1, 1], [b, -b]] of (3): wheel torques to (force, yaw torque)."""
    r, b = robot.wheel_radius, robot.half_axle
    return np.array([[1.0, 1.0], [b, -b]]) / r


def input_matrix_inverse(robot: RobotParams) -> np.ndarray:
    """Return B^-1 = (r/2) [[1, 1/b], [1, -1/b]] used in (22): tau = B^-1 tau_bar."""
    r, b = robot.wheel_radius, robot.half_axle
    return 0.5 * r * np.array([[1.0, 1.0 / b], [1.0, -1.0 / b]])


def parameter_vector(robot: RobotParams) -> np.ndarray:
    """Return the parameters g = [m_bar, I_bar, m d] of Property 2, ``(3,)`` [kg, kg m^2, kg m]."""
    return np.array([reflected_mass(robot), reflected_inertia(robot),
                     robot.mass * robot.com_offset])


def regressor(omega, xi, xi_dot) -> np.ndarray:
    """
    Return the regressor Y of Property 2: M xi_dot + C(omega) xi = Y g.

    Y = [[xi_dot_1, 0, -omega xi_2], [0, xi_dot_2, omega xi_1]].

    Parameters
    ----------
    omega
        Yaw rate of the robot [rad/s], scalar or ``(N,)``.
    xi, xi_dot
        Any differentiable velocity-like signal and its derivative, ``(2,)`` or ``(N, 2)``.

    Returns
    -------
    numpy.ndarray
        ``(2, 3)`` or ``(N, 2, 3)``.

    """
    omega = np.asarray(omega, dtype=float)
    xi = np.asarray(xi, dtype=float)
    xi_dot = np.asarray(xi_dot, dtype=float)
    shape = np.broadcast_shapes(omega.shape, xi.shape[:-1], xi_dot.shape[:-1])
    out = np.zeros(shape + (2, 3))
    out[..., 0, 0] = xi_dot[..., 0]
    out[..., 1, 1] = xi_dot[..., 1]
    out[..., 0, 2] = -omega * xi[..., 1]
    out[..., 1, 2] = omega * xi[..., 0]
    return out


def wheel_speeds(velocity, robot: RobotParams) -> np.ndarray:
    """Return wheel rates [phi_dot_R, phi_dot_L] = [(v + b omega)/r, (v - b omega)/r] [rad/s]."""
    velocity = np.asarray(velocity, dtype=float)
    v, w = velocity[..., 0], velocity[..., 1]
    b, r = robot.half_axle, robot.wheel_radius
    return np.stack([(v + b * w) / r, (v - b * w) / r], axis=-1)


def quantise_command(command: Tuple[float, float], robot: RobotParams) -> Tuple[float, float]:
    """Round a (v, omega) command to the firmware resolution when ``command_quantisation``."""
    if not robot.command_quantisation:
        return float(command[0]), float(command[1])
    qv, qw = robot.command_resolution
    return round(command[0] / qv) * qv, round(command[1] / qw) * qw


def dynamics_derivative(state, torques, tau_d, robot: RobotParams) -> np.ndarray:
    """
    Return the time derivative of the state under (1) and (3) (no limits applied here).

    m_bar v_dot = m d omega**2 + (tau_R + tau_L)/r - tau_d1 - f_v v
    I_bar omega_dot = -m d omega v + b (tau_R - tau_L)/r - tau_d2 - f_omega omega

    Parameters
    ----------
    state
        ``(..., 5)`` ``[x, y, theta, v, omega]``.
    torques
        ``(..., 2)`` wheel torques ``[tau_R, tau_L]`` [N m].
    tau_d
        ``(..., 2)`` disturbance ``[tau_d1, tau_d2]`` [N, N m].
    robot
        The (true) robot.

    Returns
    -------
    numpy.ndarray
        ``(..., 5)`` ``[x_dot, y_dot, theta_dot, v_dot, omega_dot]``.

    """
    state = np.asarray(state, dtype=float)
    torques = np.asarray(torques, dtype=float)
    tau_d = np.asarray(tau_d, dtype=float)
    theta, v, w = state[..., 2], state[..., 3], state[..., 4]
    r, b, md = robot.wheel_radius, robot.half_axle, robot.mass * robot.com_offset
    force = (torques[..., 0] + torques[..., 1]) / r
    moment = b * (torques[..., 0] - torques[..., 1]) / r
    v_dot = ((md * w * w + force - tau_d[..., 0] - robot.linear_friction * v)
             / reflected_mass(robot))
    w_dot = ((-md * w * v + moment - tau_d[..., 1] - robot.angular_friction * w)
             / reflected_inertia(robot))
    v_b = v * np.ones_like(v_dot)
    return np.stack([v_b * np.cos(theta), v_b * np.sin(theta), w * np.ones_like(v_dot),
                     v_dot, w_dot], axis=-1)


def limit_wheel_speeds(state, robot: RobotParams) -> np.ndarray:
    """Clip each wheel's spin rate to +-``max_wheel_speed`` and return the new state."""
    state = np.array(state, dtype=float)
    phi = np.clip(wheel_speeds(state[..., 3:5], robot), -robot.max_wheel_speed,
                  robot.max_wheel_speed)
    r, b = robot.wheel_radius, robot.half_axle
    state[..., 3] = 0.5 * r * (phi[..., 0] + phi[..., 1])
    state[..., 4] = 0.5 * r * (phi[..., 0] - phi[..., 1]) / b
    return state


def dynamics_step(state, torques, tau_d, dt: float, robot: RobotParams) -> np.ndarray:
    """
    Advance the state by ``dt`` [s] with wheel limits; classical RK4 (vectorised).

    The torques and the disturbance are held constant over the step (zero-order hold, as a
    digital controller does).  The torques are first clipped to +-``max_wheel_torque``; after
    the RK4 step each wheel's speed is clipped to +-``max_wheel_speed`` (a speed governor; the
    model is otherwise eq. (1), (3)).  RK4 rather than a cheaper scheme: with the torque held,
    the step is an ODE in (v, omega) coupled through m d omega**2 and in theta through cos and
    sin, with no closed form for d != 0 (and Fresnel integrals for x, y even at d = 0); the
    closed loop's fastest mode is k_d2 / I_bar ~ 20-30 1/s, so RK4's relative local error at
    1 kHz is ~(0.03)**5 / 120 ~ 1e-10 and the plant is effectively exact, leaving the
    controller's zero-order hold as the only discretisation error.  The scalar twin
    (:func:`dynamics_step_floats`) keeps an RK4 step cheap, so a cheaper scheme would buy
    little (BENCHMARKS.md, dynamics real-time factor).

    Parameters
    ----------
    state
        ``(..., 5)`` ``[x, y, theta, v, omega]``.
    torques
        ``(..., 2)`` commanded wheel torques [N m].
    tau_d
        ``(..., 2)`` disturbance [N, N m].
    dt
        Step [s].
    robot
        The (true) robot.

    Returns
    -------
    numpy.ndarray
        New ``(..., 5)`` state.

    """
    state = np.asarray(state, dtype=float)
    torques = np.clip(np.asarray(torques, dtype=float), -robot.max_wheel_torque,
                      robot.max_wheel_torque)
    k1 = dynamics_derivative(state, torques, tau_d, robot)
    k2 = dynamics_derivative(state + 0.5 * dt * k1, torques, tau_d, robot)
    k3 = dynamics_derivative(state + 0.5 * dt * k2, torques, tau_d, robot)
    k4 = dynamics_derivative(state + dt * k3, torques, tau_d, robot)
    new_state = state + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return limit_wheel_speeds(new_state, robot)


class PlantConstants(NamedTuple):
    """Derived constants of a robot for :func:`dynamics_step_floats` (plain floats)."""

    inv_mass: float            # 1 / m_bar [1/kg]
    inv_inertia: float         # 1 / I_bar [1/(kg m^2)]
    md: float                  # m d [kg m]
    inv_radius: float          # 1 / r [1/m]
    half_axle: float           # b [m]
    radius: float              # r [m]
    max_torque: float          # [N m]
    max_wheel_speed: float     # [rad/s]
    linear_friction: float     # [N s/m]
    angular_friction: float    # [N m s/rad]


def plant_constants(robot: RobotParams) -> PlantConstants:
    """Precompute the constants :func:`dynamics_step_floats` needs from ``robot``."""
    return PlantConstants(1.0 / reflected_mass(robot), 1.0 / reflected_inertia(robot),
                          robot.mass * robot.com_offset, 1.0 / robot.wheel_radius,
                          robot.half_axle, robot.wheel_radius, robot.max_wheel_torque,
                          robot.max_wheel_speed, robot.linear_friction, robot.angular_friction)


def dynamics_step_floats(state: FloatTuple5, tau_r: float, tau_l: float, tau_d1: float,
                         tau_d2: float, dt: float, plant: PlantConstants) -> FloatTuple5:
    """
    Advance one robot by ``dt`` [s]: the scalar, allocation-free twin of :func:`dynamics_step`.

    Same model, limits and RK4 scheme; ``state`` is a 5-tuple of floats and so is the result.
    It exists because at one robot's size numpy's per-call overhead dominates the arithmetic
    (BENCHMARKS.md compares the two); the tests check it against :func:`dynamics_step`.
    """
    cos, sin = math.cos, math.sin
    lim = plant.max_torque
    tau_r = lim if tau_r > lim else (-lim if tau_r < -lim else tau_r)
    tau_l = lim if tau_l > lim else (-lim if tau_l < -lim else tau_l)
    a_v = ((tau_r + tau_l) * plant.inv_radius - tau_d1) * plant.inv_mass
    a_w = (plant.half_axle * (tau_r - tau_l) * plant.inv_radius - tau_d2) * plant.inv_inertia
    cv, cw = plant.md * plant.inv_mass, -plant.md * plant.inv_inertia
    fv, fw = plant.linear_friction * plant.inv_mass, plant.angular_friction * plant.inv_inertia
    x, y, th, v, w = state
    h = 0.5 * dt
    # stage 1
    c1, s1 = cos(th), sin(th)
    dv1 = a_v + cv * w * w - fv * v
    dw1 = a_w + cw * w * v - fw * w
    # stage 2
    v2, w2, th2 = v + h * dv1, w + h * dw1, th + h * w
    c2, s2 = cos(th2), sin(th2)
    dv2 = a_v + cv * w2 * w2 - fv * v2
    dw2 = a_w + cw * w2 * v2 - fw * w2
    # stage 3
    v3, w3, th3 = v + h * dv2, w + h * dw2, th + h * w2
    c3, s3 = cos(th3), sin(th3)
    dv3 = a_v + cv * w3 * w3 - fv * v3
    dw3 = a_w + cw * w3 * v3 - fw * w3
    # stage 4
    v4, w4, th4 = v + dt * dv3, w + dt * dw3, th + dt * w3
    c4, s4 = cos(th4), sin(th4)
    dv4 = a_v + cv * w4 * w4 - fv * v4
    dw4 = a_w + cw * w4 * v4 - fw * w4
    k = dt / 6.0
    x = x + k * (v * c1 + 2.0 * (v2 * c2 + v3 * c3) + v4 * c4)
    y = y + k * (v * s1 + 2.0 * (v2 * s2 + v3 * s3) + v4 * s4)
    th = th + k * (w + 2.0 * (w2 + w3) + w4)
    v = v + k * (dv1 + 2.0 * (dv2 + dv3) + dv4)
    w = w + k * (dw1 + 2.0 * (dw2 + dw3) + dw4)
    # wheel speed governor
    r_inv, b = plant.inv_radius, plant.half_axle
    phi_r, phi_l = (v + b * w) * r_inv, (v - b * w) * r_inv
    lim = plant.max_wheel_speed
    if phi_r > lim or phi_r < -lim or phi_l > lim or phi_l < -lim:
        phi_r = lim if phi_r > lim else (-lim if phi_r < -lim else phi_r)
        phi_l = lim if phi_l > lim else (-lim if phi_l < -lim else phi_l)
        v = 0.5 * plant.radius * (phi_r + phi_l)
        w = 0.5 * plant.radius * (phi_r - phi_l) / b
    return (x, y, th, v, w)

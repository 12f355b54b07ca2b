"""
The paper's adaptive velocity-tracking controller (Sec. 3.4, eq. (20)-(25); SPEC 6).

With e = u - u_d (20) and the regressor Y = Y(omega, u_d, u_d_dot) of Property 2 (21),

    tau_bar = Y g_hat - u_e - K_d e                                   (23)
    u_e_i   = b_hat_i e_i / sqrt(e_i**2 + rho(t)**2)                    (24)
    g_hat_dot = -Lambda Y^T e,  b_hat_i_dot = kappa_i e_i**2 / sqrt(e_i**2 + rho**2)   (25)
    tau = B^-1 tau_bar                                                (22)

and the Lyapunov function (28)

    V = 1/2 e^T M e + 1/2 g_tilde^T Lambda^-1 g_tilde + sum_i (b_hat_i - b_i)**2 / (2 kappa_i)

satisfies V(t) <= V(0) + (b1 + b2) int_0^t rho (SPEC 6, (29)).  The command u_d is first
saturated to (v_max, omega_max), then low-pass filtered with time constant T_f; the filter state
is u_d and the filter's exact derivative (u_cmd - u_d) / T_f is u_d_dot (SPEC 6, gap 1).
[OURS] By default the saturated command is also scaled down, keeping omega_d / v_d, until no
wheel of the nominal robot would exceed its speed limit: the Burger's XL430 wheels top out at
0.197 m/s, below v_max = 0.22 m/s, and an unreachable u_d leaves a constant e that makes
b_hat grow without bound (25) and breaks the bound on V.
[OURS] rho(t) is kept above ``rho_floor`` (default 0.005): once rho0 e^(-c t) is far below
the per-step velocity change b_hat dt / I_bar, the sampled law (24) acts as b_hat sign(e),
chatters at the sample rate and, b_hat being non-decreasing, winds itself up (on long runs
the SPEC 9 gains chatter and faster gains diverge; RELIABILITY.md).  V then obeys
V(t) <= V(0) + (b1 + b2) int rho with int rho growing like rho_floor t.  ``rho_floor = 0``
gives the paper's law.

The state is explicit (:class:`ControllerState`, plain floats) and every function is pure.
:func:`prepare_controller` folds the parameters into plain floats once; the 1 kHz loop calls
:func:`controller_step_prepared` (or, on flat floats, :func:`controller_kernel`).
:func:`controller_step` is the one-call convenience form.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import NamedTuple, Tuple

from ripf_nav.core.control.dynamics import (parameter_vector, quantise_command, reflected_inertia,
                                            reflected_mass, RobotParams)
from ripf_nav.core.schema import parameter, validate_fields

CONTROLLER_MODES = ('adaptive', 'fixed', 'oracle')
FlatState = Tuple[float, float, float, float, float, float, float, float, float]
RHO_SCHEDULES = ('exponential', 'inverse_square')


@dataclass(frozen=True)
class ControllerParams:
    """Gains and options of the velocity-tracking controller; defaults are SPEC 9's."""

    mode: str = parameter('adaptive', 'adaptive: (22)-(25); fixed: the same law with '
                          'adaptation off (g_hat = g_hat(0), b_hat = 0); oracle: computed torque '
                          'with the true parameters', choices=CONTROLLER_MODES)
    damping_gains: Tuple[float, ...] = parameter((2.0, 0.05), 'K_d = diag(k_d1, k_d2) of (23)',
                                                 'N s/m, N m s/rad', 1e-9, 1e6, length=(2,))
    adaptation_gains: Tuple[float, ...] = parameter(
        (1.0, 0.01, 0.1), 'Lambda = diag(l1, l2, l3) of the update law (25)', '', 1e-12, 1e6,
        length=(3,))
    robust_gains: Tuple[float, ...] = parameter((1.0, 0.1), 'kappa_1, kappa_2 of (25)', '',
                                                1e-12, 1e6, length=(2,))
    rho_schedule: str = parameter('exponential', 'rho(t) of (24): exponential rho0 e^(-c t) '
                                  '(integral rho0/c) or inverse_square rho0/(1+t)^2 '
                                  '(integral rho0)', choices=RHO_SCHEDULES)
    rho_initial: float = parameter(0.05, 'rho0 = rho(0) of (24)', '', 1e-9, 1e3)
    rho_decay: float = parameter(0.1, 'Decay rate c of the exponential rho(t)', '1/s',
                                 1e-9, 1e3)
    rho_floor: float = parameter(0.005, 'Lower bound on rho(t) [OURS; 0 = the paper]: keeps '
                                 'the sampled robust term (24) from chattering once rho(t) is '
                                 'tiny, at the price of int rho growing like rho_floor * t',
                                 '', 0.0, 1e3)
    bound_estimate_limit: Tuple[float, ...] = parameter(
        (0.0, 0.0), 'Project b_hat_i onto [0, limit_i] (0 = no limit, the paper); a limit at '
        'or above the true b_i keeps (29)', 'N, N m', 0.0, 1e6, length=(2,))
    initial_estimate_scale: float = parameter(0.5, 'g_hat(0) = scale * g of the nominal robot',
                                              '', -10.0, 10.0)
    filter_time_constant: float = parameter(0.1, 'T_f of the low-pass filter giving u_d, '
                                            'u_d_dot', 's', 1e-4, 100.0)
    v_max: float = parameter(0.22, 'Saturation of the commanded forward speed', 'm/s',
                             0.0, 100.0)
    omega_max: float = parameter(2.84, 'Saturation of the commanded turn rate', 'rad/s',
                                 0.0, 100.0)
    limit_to_wheel_speed: bool = parameter(True, 'Then scale (v_d, omega_d) down together so '
                                           'that no wheel of the nominal robot exceeds its '
                                           'speed limit (else the error cannot vanish and '
                                           'b_hat winds up)')

    def __post_init__(self) -> None:
        validate_fields(self)


class ControllerState(NamedTuple):
    """Explicit controller state (immutable, plain floats)."""

    u_d: Tuple[float, float]                 # filtered command [m/s, rad/s]
    g_hat: Tuple[float, float, float]        # estimate of g = [m_bar, I_bar, m d]
    b_hat: Tuple[float, float]               # estimates of the disturbance bounds [N, N m]
    rho_integral: float                      # int_0^t rho(s) ds [s]
    time: float                              # t [s]


class ControllerInfo(NamedTuple):
    """Diagnostics of one controller step (all evaluated at the start of the step)."""

    e: Tuple[float, float]                   # velocity error u - u_d (20)
    tau: Tuple[float, float]                 # commanded wheel torques [tau_R, tau_L] [N m]
    tau_bar: Tuple[float, float]             # (23) [N, N m]
    V: float                                 # Lyapunov function (28) [J]
    rho_integral: float                      # int_0^t rho [s]
    u_d: Tuple[float, float]                 # filtered command
    u_d_dot: Tuple[float, float]             # its derivative


class ControllerConstants(NamedTuple):
    """Everything :func:`controller_step_prepared` needs, as plain floats."""

    mode: str
    kd: Tuple[float, float]
    lam: Tuple[float, float, float]
    kappa: Tuple[float, float]
    rho_exponential: bool
    rho0: float
    rho_decay: float
    rho_floor: float
    b_hat_limit: Tuple[float, float]          # projection of b_hat (inf: none)
    rho_floor_time: float                    # when rho(t) reaches the floor [s] (inf: never)
    rho_floor_integral: float                # int_0 rho up to that time [s]
    filter_time_constant: float
    v_max: float
    omega_max: float
    half_radius: float                       # r/2 of B^-1 [m]
    half_radius_over_b: float                # r/(2b) [1]
    half_axle: float                         # b of the nominal robot [m]
    max_rim_speed: float                     # r * max wheel speed [m/s]; inf when not limited
    g_true: Tuple[float, float, float]
    friction_true: Tuple[float, float]       # (f_v, f_omega) of the true robot (oracle only)
    bounds: Tuple[float, float]              # (b1, b2) for V (28)
    adaptation_sign: float                   # -1 is (25); +1 only to show that it fails
    nominal_robot: RobotParams


def _schedule_integral(t: float, exponential: bool, rho0: float, decay: float) -> float:
    if exponential:
        return rho0 / decay * (1.0 - math.exp(-decay * t))
    return rho0 * t / (1.0 + t)


def _floor_crossing(params: ControllerParams) -> Tuple[float, float]:
    """Return the time at which the schedule meets ``rho_floor``, and the integral up to then."""
    floor, rho0 = params.rho_floor, params.rho_initial
    if floor <= 0.0:
        return math.inf, math.inf
    if floor >= rho0:
        return 0.0, 0.0
    exponential = params.rho_schedule == 'exponential'
    t_cross = (math.log(rho0 / floor) / params.rho_decay if exponential
               else math.sqrt(rho0 / floor) - 1.0)
    return t_cross, _schedule_integral(t_cross, exponential, rho0, params.rho_decay)


def rho(t: float, params: ControllerParams) -> float:
    """
    Return the schedule value of (24) at time ``t`` [s], > 0.

    rho0 e^(-c t) (exponential) or rho0/(1+t)^2 (inverse_square) (SPEC 6 [OURS]), never below
    ``rho_floor``.
    """
    if params.rho_schedule == 'exponential':
        value = params.rho_initial * math.exp(-params.rho_decay * t)
    else:
        value = params.rho_initial / (1.0 + t) ** 2
    return max(value, params.rho_floor)


def rho_integral(t: float, params: ControllerParams) -> float:
    """
    Return int_0^t rho(s) ds [s] of the schedule (24).

    It tends to rho0/c (exponential) or rho0 (inverse_square) when ``rho_floor`` = 0, and grows
    like ``rho_floor * t`` otherwise.
    """
    t_cross, at_cross = _floor_crossing(params)
    if t <= t_cross:
        return _schedule_integral(t, params.rho_schedule == 'exponential', params.rho_initial,
                                  params.rho_decay)
    return at_cross + params.rho_floor * (t - t_cross)


def initial_controller_state(nominal_robot: RobotParams, params: ControllerParams,
                             initial_command: Tuple[float, float] = (0.0, 0.0)
                             ) -> ControllerState:
    """Return the state at t = 0: u_d = ``initial_command``, g_hat = scale g_nominal, b_hat = 0."""
    g0 = tuple(float(x) for x in params.initial_estimate_scale * parameter_vector(nominal_robot))
    return ControllerState((float(initial_command[0]), float(initial_command[1])), g0,
                           (0.0, 0.0), 0.0, 0.0)


def prepare_controller(nominal_robot: RobotParams, true_robot: RobotParams,
                       params: ControllerParams,
                       disturbance_bounds: Tuple[float, float] = (0.0, 0.0), *,
                       adaptation_sign: float = -1.0) -> ControllerConstants:
    """
    Fold the parameters into :class:`ControllerConstants` (do this once per run).

    Parameters
    ----------
    nominal_robot
        The model the controller knows: B^-1 (22) and g_hat(0).
    true_robot
        The simulated robot: its g and M enter V (28), and the ``oracle`` mode uses them.
    params
        Gains and options.
    disturbance_bounds
        True bounds (b1 [N], b2 [N m]) of |tau_d|, needed only for V (28).
    adaptation_sign
        -1 gives (25).  +1 flips the update law to g_hat_dot = +Lambda Y^T e; for tests that
        show the sign matters.  Not a ROS parameter on purpose.

    """
    g_true = tuple(float(x) for x in parameter_vector(true_robot))
    r, b = nominal_robot.wheel_radius, nominal_robot.half_axle
    return ControllerConstants(
        params.mode, tuple(params.damping_gains), tuple(params.adaptation_gains),
        tuple(params.robust_gains), params.rho_schedule == 'exponential', params.rho_initial,
        params.rho_decay, params.rho_floor,
        tuple(x if x > 0.0 else math.inf for x in params.bound_estimate_limit),
        *_floor_crossing(params),
        params.filter_time_constant, params.v_max, params.omega_max,
        0.5 * r, 0.5 * r / b, b,
        r * nominal_robot.max_wheel_speed if params.limit_to_wheel_speed else math.inf, g_true,
        (true_robot.linear_friction, true_robot.angular_friction),
        (float(disturbance_bounds[0]), float(disturbance_bounds[1])), float(adaptation_sign),
        nominal_robot)


def lyapunov_function(state: ControllerState, velocity: Tuple[float, float],
                      true_robot: RobotParams, params: ControllerParams,
                      disturbance_bounds: Tuple[float, float]) -> float:
    """Return V of (28) [J] for the error e = velocity - state.u_d, with the true M, g, bounds."""
    g = parameter_vector(true_robot)
    e1, e2 = velocity[0] - state.u_d[0], velocity[1] - state.u_d[1]
    kinetic = 0.5 * (reflected_mass(true_robot) * e1 ** 2
                     + reflected_inertia(true_robot) * e2 ** 2)
    estimate = 0.5 * sum((g[i] - state.g_hat[i]) ** 2 / params.adaptation_gains[i]
                         for i in range(3))
    bound = sum((state.b_hat[i] - disturbance_bounds[i]) ** 2 / (2.0 * params.robust_gains[i])
                for i in range(2))
    return float(kinetic + estimate + bound)


def controller_kernel(flat_state: FlatState, v: float, w: float, cmd_v: float, cmd_w: float,
                      dt: float, k: ControllerConstants) -> tuple:
    """
    Run the controller on plain floats (the body of :func:`controller_step_prepared`).

    ``flat_state`` is ``(v_d, omega_d, g1, g2, g3, b1, b2, rho_integral, t)`` (the fields of
    :class:`ControllerState` in order, flattened) and the command is already quantised.
    Returns ``(new_flat_state, tau_R, tau_L, e1, e2, tau_bar1, tau_bar2, V, v_d_dot,
    omega_d_dot)``.  Used directly by the 1 kHz tracking loop to avoid building tuples.
    """
    (mode, (kd1, kd2), (lam1, lam2, lam3), (kap1, kap2), rho_exponential, rho0, rho_decay,
     rho_floor, (b1_lim, b2_lim), floor_time, floor_integral, tf, v_max, omega_max, half_r,
     half_r_over_b, b, rim_max, (gt1, gt2, gt3), (fv, fw), (bb1, bb2), adaptation_sign, _) = k
    vd, wd, g1, g2, g3, b1h, b2h, _, t = flat_state
    cmd_v = v_max if cmd_v > v_max else (-v_max if cmd_v < -v_max else cmd_v)
    cmd_w = omega_max if cmd_w > omega_max else (-omega_max if cmd_w < -omega_max else cmd_w)
    rim = abs(cmd_v) + b * abs(cmd_w)                        # fastest wheel's rim speed
    if rim > rim_max:
        cmd_v, cmd_w = cmd_v * (rim_max / rim), cmd_w * (rim_max / rim)
    vd_dot, wd_dot = (cmd_v - vd) / tf, (cmd_w - wd) / tf    # exact filter derivative
    e1, e2 = v - vd, w - wd                                  # (20)
    t_next = t + dt
    if rho_exponential:
        rho_now = rho0 * math.exp(-rho_decay * t)
        rho_int_next = rho0 / rho_decay * (1.0 - math.exp(-rho_decay * t_next))
    else:
        rho_now = rho0 / ((1.0 + t) * (1.0 + t))
        rho_int_next = rho0 * t_next / (1.0 + t_next)
    if rho_now < rho_floor:
        rho_now = rho_floor
    if t_next > floor_time:
        rho_int_next = floor_integral + rho_floor * (t_next - floor_time)
    # regressor Y(omega, u_d, u_d_dot) = [[vd_dot, 0, y13], [0, wd_dot, y23]]  (21)
    y13, y23 = -w * wd, w * vd
    s1 = math.sqrt(e1 * e1 + rho_now * rho_now)
    s2 = math.sqrt(e2 * e2 + rho_now * rho_now)
    if mode == 'oracle':
        tau_bar1 = vd_dot * gt1 + y13 * gt3 + fv * v - kd1 * e1
        tau_bar2 = wd_dot * gt2 + y23 * gt3 + fw * w - kd2 * e2
    else:
        tau_bar1 = vd_dot * g1 + y13 * g3 - b1h * e1 / s1 - kd1 * e1      # (23), (24)
        tau_bar2 = wd_dot * g2 + y23 * g3 - b2h * e2 / s2 - kd2 * e2
    tau_r = half_r * tau_bar1 + half_r_over_b * tau_bar2               # (22)
    tau_l = half_r * tau_bar1 - half_r_over_b * tau_bar2
    d1, d2, d3, c1, c2 = gt1 - g1, gt2 - g2, gt3 - g3, b1h - bb1, b2h - bb2
    V = 0.5 * (gt1 * e1 * e1 + gt2 * e2 * e2                  # M = diag(g1, g2), true robot
               + d1 * d1 / lam1 + d2 * d2 / lam2 + d3 * d3 / lam3
               + c1 * c1 / kap1 + c2 * c2 / kap2)                      # (28)
    if mode == 'adaptive':
        sign_dt = adaptation_sign * dt
        g1, g2, g3 = (g1 + sign_dt * lam1 * vd_dot * e1, g2 + sign_dt * lam2 * wd_dot * e2,
                      g3 + sign_dt * lam3 * (y13 * e1 + y23 * e2))      # (25)
        b1h, b2h = b1h + dt * kap1 * e1 * e1 / s1, b2h + dt * kap2 * e2 * e2 / s2
        if b1h > b1_lim:
            b1h = b1_lim
        if b2h > b2_lim:
            b2h = b2_lim
    fade = math.exp(-dt / tf)
    new_flat = (cmd_v + (vd - cmd_v) * fade, cmd_w + (wd - cmd_w) * fade, g1, g2, g3, b1h, b2h,
                rho_int_next, t_next)
    return new_flat, tau_r, tau_l, e1, e2, tau_bar1, tau_bar2, V, vd_dot, wd_dot


def flatten_state(state: ControllerState) -> FlatState:
    """Return a :class:`ControllerState` as the 9 floats :func:`controller_kernel` takes."""
    return (*state.u_d, *state.g_hat, *state.b_hat, state.rho_integral, state.time)


def unflatten_state(flat: FlatState) -> ControllerState:
    """Rebuild the :class:`ControllerState` that :func:`flatten_state` flattened."""
    return ControllerState((flat[0], flat[1]), (flat[2], flat[3], flat[4]), (flat[5], flat[6]),
                           flat[7], flat[8])


def controller_step_prepared(state: ControllerState, velocity: Tuple[float, float],
                             u_d_command: Tuple[float, float], dt: float,
                             k: ControllerConstants):
    """
    Run one controller period of length ``dt`` [s]: (20)-(25), then the filter and the laws.

    Parameters
    ----------
    state
        Controller state at time ``state.time``.
    velocity
        Measured body velocity u = (v [m/s], omega [rad/s]).
    u_d_command
        Commanded (v_d, omega_d), held over the step.
    dt
        Controller period [s].
    k
        From :func:`prepare_controller`.

    Returns
    -------
    tuple
        ``(new_state, (tau_R, tau_L), info)``: the state at ``time + dt``, the wheel torques
        [N m] to hold over the step and a :class:`ControllerInfo`.  The estimates are advanced
        by an explicit Euler step of (25); the filter and int rho exactly.

    """
    cmd_v, cmd_w = quantise_command(u_d_command, k.nominal_robot)
    new_flat, tau_r, tau_l, e1, e2, tb1, tb2, V, vd_dot, wd_dot = controller_kernel(
        flatten_state(state), float(velocity[0]), float(velocity[1]), cmd_v, cmd_w, dt, k)
    info = ControllerInfo((e1, e2), (tau_r, tau_l), (tb1, tb2), V, state.rho_integral,
                          state.u_d, (vd_dot, wd_dot))
    return unflatten_state(new_flat), (tau_r, tau_l), info


def controller_step(ctrl_state: ControllerState, velocity: Tuple[float, float],
                    u_d_command: Tuple[float, float], dt: float, nominal_robot: RobotParams,
                    true_robot: RobotParams, params: ControllerParams,
                    disturbance_bounds: Tuple[float, float] = (0.0, 0.0)):
    """
    Run one controller period: :func:`prepare_controller` + :func:`controller_step_prepared`.

    ``true_robot`` and ``disturbance_bounds`` are used only by the ``oracle`` mode and by the
    diagnostic V (28); the adaptive and fixed laws see the nominal robot only.

    Returns
    -------
    tuple
        ``(new_ctrl_state, (tau_R, tau_L), info)``, see :func:`controller_step_prepared`.

    """
    constants = prepare_controller(nominal_robot, true_robot, params, disturbance_bounds)
    return controller_step_prepared(ctrl_state, velocity, u_d_command, dt, constants)

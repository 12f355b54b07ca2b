"""
Velocity tracking of the uncertain robot: the adaptive controller (22)-(25) driving (1)-(3).

How the planner side uses it (one call per planner cycle, command held over the call)::

    setup = make_tracking_setup(RobotParams(), UncertaintyParams(), ControllerParams(),
                                duration=600.0)
    state = initial_tracking_state(setup, pose=(x0, y0, theta0))
    state, diag = tracking_step(state, (v_d, omega_d), dt=0.05, n_substeps=50, setup=setup)
    x, y, theta, v, omega = state.robot

``tracking_step(sim_state, u_d_command, dt, n_substeps, setup) -> (TrackingState,
TrackingDiagnostics)`` advances ``dt`` [s] of simulated time in ``n_substeps`` equal sub-steps
of controller + RK4 dynamics (1 kHz is ``n_substeps = round(dt / 0.001)``).  It is pure: the
state is an immutable :class:`TrackingState` of floats, and the disturbance comes from the
setup's pre-drawn table, so a run is reproducible from ``UncertaintyParams.disturbance_seed``
or from the ``rng`` given to :func:`make_tracking_setup`.

Also here: the uncertainty model (:class:`UncertaintyParams`, :func:`true_robot`,
:func:`disturbance`) and :func:`simulate_tracking`, which records a whole run as arrays.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import math
from typing import Callable, NamedTuple, Optional, Tuple

import numpy as np
from ripf_nav.core.control.controller import (controller_kernel, ControllerConstants,
                                              ControllerParams, ControllerState, flatten_state,
                                              initial_controller_state, lyapunov_function,
                                              prepare_controller, unflatten_state)
from ripf_nav.core.control.dynamics import (dynamics_step_floats, plant_constants, PlantConstants,
                                            quantise_command, RobotParams)
from ripf_nav.core.schema import parameter, validate_fields

DISTURBANCE_KINDS = ('none', 'sinusoid', 'random', 'step')


@dataclass(frozen=True)
class UncertaintyParams:
    """How the true robot differs from the nominal one, and the disturbance tau_d of (3)."""

    mass_mismatch: float = parameter(0.2, 'Relative error of the nominal mass: m_true = '
                                     '(1 + this) m', '', -0.9, 10.0)
    inertia_mismatch: float = parameter(0.2, 'Relative error of the nominal yaw inertia: '
                                        'I_c,true = (1 + this) I_c', '', -0.9, 10.0)
    com_offset: float = parameter(-0.01, 'True d (the nominal model has d = 0; SPEC 1.1 '
                                  'puts a realistic d in [-0.03, 0])', 'm', -1.0, 1.0)
    disturbance: str = parameter('sinusoid', 'Disturbance tau_d: none, sinusoid, random '
                                 '(seeded, piecewise linear) or step', choices=DISTURBANCE_KINDS)
    disturbance_bounds: Tuple[float, ...] = parameter(
        (0.05, 0.002), 'b1, b2: |tau_d1| <= b1, |tau_d2| <= b2', 'N, N m', 0.0, 1e3,
        length=(2,))
    disturbance_frequency: float = parameter(0.5, 'Sinusoid frequency; random: knots per '
                                             'second', 'Hz', 1e-6, 1e3)
    disturbance_step_time: float = parameter(5.0, 'Onset of the step disturbance', 's',
                                             0.0, 1e6)
    disturbance_seed: int = parameter(0, 'Seed of the random disturbance table', '', 0,
                                      2 ** 31 - 1, integer=True)
    viscous_friction: bool = parameter(False, 'Give the true robot viscous wheel friction '
                                       '(unmodelled by the controller)')
    friction_coefficients: Tuple[float, ...] = parameter(
        (0.05, 5e-4), 'f_v, f_omega of the true robot when viscous_friction', 'N s/m, N m s/rad',
        0.0, 1e3, length=(2,))

    def __post_init__(self) -> None:
        validate_fields(self)


def true_robot(nominal: RobotParams, uncertainty: UncertaintyParams) -> RobotParams:
    """Return the simulated ("true") robot: scaled mass and yaw inertia, true d, friction."""
    friction = uncertainty.friction_coefficients if uncertainty.viscous_friction else (0.0, 0.0)
    return dataclasses.replace(
        nominal, mass=nominal.mass * (1.0 + uncertainty.mass_mismatch),
        yaw_inertia=nominal.yaw_inertia * (1.0 + uncertainty.inertia_mismatch),
        com_offset=uncertainty.com_offset,
        linear_friction=nominal.linear_friction + friction[0],
        angular_friction=nominal.angular_friction + friction[1])


class DisturbanceTable(NamedTuple):
    """Pre-drawn knots of the random disturbance, uniform in [-b_i, b_i]; periodic in time."""

    knot_interval: float                     # [s]
    values: Tuple[Tuple[float, float], ...]  # (K, 2) knot values [N, N m]


def disturbance_table(uncertainty: UncertaintyParams, duration: float,
                      rng: Optional[np.random.Generator] = None) -> DisturbanceTable:
    """
    Draw the knots of the random disturbance for ``duration`` [s] (it repeats after that).

    Parameters
    ----------
    uncertainty
        Bounds and knot rate (``disturbance_frequency``).
    duration
        Time covered before the table repeats [s].
    rng
        Source of randomness; default ``np.random.default_rng(uncertainty.disturbance_seed)``.

    """
    rng = rng if rng is not None else np.random.default_rng(uncertainty.disturbance_seed)
    interval = 1.0 / uncertainty.disturbance_frequency
    count = max(2, int(math.ceil(duration / interval)) + 1)
    bounds = np.asarray(uncertainty.disturbance_bounds)
    knots = rng.uniform(-1.0, 1.0, size=(count, 2)) * bounds
    return DisturbanceTable(interval, tuple((float(a), float(b)) for a, b in knots))


def disturbance(t: float, uncertainty: UncertaintyParams,
                table: Optional[DisturbanceTable] = None) -> Tuple[float, float]:
    """
    Return the disturbance tau_d(t) = (tau_d1 [N], tau_d2 [N m]) of (3), |tau_d_i| <= b_i.

    ``sinusoid``: (b1 sin(2 pi f t), b2 cos(2 pi f t)); ``step``: (b1, b2) from
    ``disturbance_step_time`` on; ``random``: linear interpolation between the knots of
    ``table`` (required), so it stays within the bounds.
    """
    kind = uncertainty.disturbance
    b1, b2 = uncertainty.disturbance_bounds
    if kind == 'none':
        return 0.0, 0.0
    if kind == 'sinusoid':
        phase = 2.0 * math.pi * uncertainty.disturbance_frequency * t
        return b1 * math.sin(phase), b2 * math.cos(phase)
    if kind == 'step':
        return (b1, b2) if t >= uncertainty.disturbance_step_time else (0.0, 0.0)
    if table is None:
        raise ValueError('disturbance = random needs a DisturbanceTable')
    position = t / table.knot_interval
    index = int(position)
    frac = position - index
    count = len(table.values)
    a, b = table.values[index % count], table.values[(index + 1) % count]
    return a[0] + frac * (b[0] - a[0]), a[1] + frac * (b[1] - a[1])


class TrackingSetup(NamedTuple):
    """Fixed inputs of a tracking run (from :func:`make_tracking_setup`)."""

    nominal_robot: RobotParams
    true_robot: RobotParams
    controller_params: ControllerParams
    uncertainty: UncertaintyParams
    plant: PlantConstants
    controller: ControllerConstants
    table: Optional[DisturbanceTable]


class TrackingState(NamedTuple):
    """Combined state: the true robot (x, y, theta, v, omega) and the controller."""

    robot: Tuple[float, float, float, float, float]
    controller: ControllerState

    @property
    def time(self) -> float:
        """Return the simulated time [s]."""
        return self.controller.time


class TrackingDiagnostics(NamedTuple):
    """What happened during one :func:`tracking_step` call."""

    e: Tuple[float, float]            # u - u_d at the start of the last sub-step
    e_abs_max: Tuple[float, float]    # max |e_i| over the sub-steps
    tau: Tuple[float, float]          # commanded wheel torques of the last sub-step [N m]
    tau_abs_max: float                # max |commanded wheel torque| over the sub-steps
    torque_saturated: bool            # some commanded torque exceeded the wheel limit
    V: float                          # (28) at the start of the last sub-step
    V_max: float                      # max of (28) over the sub-steps
    rho_integral: float               # int_0^t rho at the end of the call
    u_d: Tuple[float, float]          # filtered command at the end of the call
    tau_d: Tuple[float, float]        # disturbance of the last sub-step


def make_tracking_setup(nominal_robot: Optional[RobotParams] = None,
                        uncertainty: Optional[UncertaintyParams] = None,
                        controller_params: Optional[ControllerParams] = None,
                        duration: float = 600.0, rng: Optional[np.random.Generator] = None, *,
                        adaptation_sign: float = -1.0) -> TrackingSetup:
    """
    Build the :class:`TrackingSetup`; defaults: Burger, SPEC 9 gains, 20 % mismatch.

    ``duration`` [s] and ``rng`` only shape the random disturbance table; ``adaptation_sign``
    is passed to :func:`~ripf_nav.core.control.controller.prepare_controller` (tests only).
    """
    nominal_robot = nominal_robot if nominal_robot is not None else RobotParams()
    uncertainty = uncertainty if uncertainty is not None else UncertaintyParams()
    controller_params = controller_params if controller_params is not None else ControllerParams()
    robot = true_robot(nominal_robot, uncertainty)
    table = (disturbance_table(uncertainty, duration, rng)
             if uncertainty.disturbance == 'random' else None)
    constants = prepare_controller(nominal_robot, robot, controller_params,
                                   uncertainty.disturbance_bounds,
                                   adaptation_sign=adaptation_sign)
    return TrackingSetup(nominal_robot, robot, controller_params, uncertainty,
                         plant_constants(robot), constants, table)


def initial_tracking_state(setup: TrackingSetup, pose: Tuple[float, float, float] = (0, 0, 0),
                           velocity: Tuple[float, float] = (0.0, 0.0),
                           initial_command: Tuple[float, float] = (0.0, 0.0)) -> TrackingState:
    """Return the state at t = 0: robot at ``pose`` [m, m, rad], ``velocity``; controller reset."""
    robot = (float(pose[0]), float(pose[1]), float(pose[2]), float(velocity[0]),
             float(velocity[1]))
    return TrackingState(robot, initial_controller_state(setup.nominal_robot,
                                                         setup.controller_params,
                                                         initial_command))


def lyapunov_value(sim_state: TrackingState, setup: TrackingSetup) -> float:
    """Return V of (28) for ``sim_state`` [J]; V(t) <= V(0) + (b1 + b2) * rho_integral (SPEC 6)."""
    return lyapunov_function(sim_state.controller, sim_state.robot[3:5], setup.true_robot,
                             setup.controller_params, setup.uncertainty.disturbance_bounds)


def tracking_step(sim_state: TrackingState, u_d_command: Tuple[float, float], dt: float,
                  n_substeps: int, setup: TrackingSetup):
    """
    Advance ``dt`` [s] in ``n_substeps`` sub-steps of controller (22)-(25) + dynamics (3).

    Parameters
    ----------
    sim_state
        Current :class:`TrackingState`.
    u_d_command
        (v_d [m/s], omega_d [rad/s]) from the planner, held constant over ``dt``.
    dt
        Duration of the call [s], e.g. the planner period 0.01-0.05 s.
    n_substeps
        Number of controller/dynamics sub-steps of ``dt / n_substeps`` each (>= 1).
    setup
        From :func:`make_tracking_setup`.

    Returns
    -------
    tuple
        ``(new_state, diagnostics)``: a :class:`TrackingState` at ``time + dt`` and a
        :class:`TrackingDiagnostics`.

    """
    if n_substeps < 1:
        raise ValueError(f'n_substeps = {n_substeps!r}: must be >= 1')
    h = dt / n_substeps
    robot = sim_state.robot
    flat = flatten_state(sim_state.controller)
    plant, constants, unc, table = setup.plant, setup.controller, setup.uncertainty, setup.table
    step_robot, kernel = dynamics_step_floats, controller_kernel
    cmd_v, cmd_w = quantise_command(u_d_command, setup.nominal_robot)
    e1_max = e2_max = tau_max = 0.0
    v_max = -math.inf
    no_disturbance = unc.disturbance == 'none'
    tau_d1 = tau_d2 = 0.0
    for _ in range(n_substeps):
        if not no_disturbance:
            tau_d1, tau_d2 = disturbance(flat[8], unc, table)
        flat, tau_r, tau_l, e1, e2, _, _, V, _, _ = kernel(flat, robot[3], robot[4], cmd_v,
                                                           cmd_w, h, constants)
        robot = step_robot(robot, tau_r, tau_l, tau_d1, tau_d2, h, plant)
        if e1 > e1_max or -e1 > e1_max:
            e1_max = abs(e1)
        if e2 > e2_max or -e2 > e2_max:
            e2_max = abs(e2)
        if tau_r > tau_max or -tau_r > tau_max:
            tau_max = abs(tau_r)
        if tau_l > tau_max or -tau_l > tau_max:
            tau_max = abs(tau_l)
        if V > v_max:
            v_max = V
    ctrl = unflatten_state(flat)
    diagnostics = TrackingDiagnostics((e1, e2), (e1_max, e2_max), (tau_r, tau_l), tau_max,
                                      tau_max > plant.max_torque, V, v_max, ctrl.rho_integral,
                                      ctrl.u_d, (tau_d1, tau_d2))
    return TrackingState(robot, ctrl), diagnostics


def simulate_tracking(reference_fn: Callable[[float], Tuple[float, float]], duration: float,
                      dt: float = 0.01, setup: Optional[TrackingSetup] = None,
                      substep_dt: float = 0.001,
                      initial_state: Optional[TrackingState] = None) -> dict:
    """
    Track ``reference_fn(t) -> (v_d, omega_d)`` for ``duration`` [s]; record every ``dt``.

    The reference is sampled at the start of each ``dt`` and held (as a planner would); each
    ``dt`` is ``round(dt / substep_dt)`` controller/dynamics sub-steps.

    Returns
    -------
    dict
        Arrays over the K = round(duration / dt) calls, values at the end of each call unless
        noted: ``t`` (K,), ``state`` (K, 5), ``u`` (K, 2), ``command`` (K, 2) the reference
        sample, ``u_d`` (K, 2) filtered, ``e`` (K, 2) and ``tau`` (K, 2) commanded torques, both
        of the last sub-step, ``e_abs_max`` (K, 2) over the call, ``g_hat`` (K, 3), ``b_hat``
        (K, 2), ``V`` (K,) last sub-step, ``V_max`` (K,) over the call, ``V_bound`` (K,)
        V(0) + (b1 + b2) int_0^t rho, ``torque_saturated`` (K,) bool; and ``V0`` (float).

    """
    setup = setup if setup is not None else make_tracking_setup(duration=duration)
    state = initial_state if initial_state is not None else initial_tracking_state(setup)
    n_sub = max(1, int(round(dt / substep_dt)))
    count = int(round(duration / dt))
    b1, b2 = setup.uncertainty.disturbance_bounds
    v0 = lyapunov_value(state, setup)
    keys2 = ('u', 'command', 'u_d', 'e', 'tau', 'e_abs_max', 'b_hat')
    out = {k: np.zeros((count, 2)) for k in keys2}
    out.update(t=np.zeros(count), state=np.zeros((count, 5)), g_hat=np.zeros((count, 3)),
               V=np.zeros(count), V_max=np.zeros(count), V_bound=np.zeros(count),
               torque_saturated=np.zeros(count, dtype=bool))
    for k in range(count):
        command = reference_fn(state.time)
        state, diag = tracking_step(state, command, dt, n_sub, setup)
        out['t'][k] = state.time
        out['state'][k] = state.robot
        out['u'][k] = state.robot[3:5]
        out['command'][k] = command
        out['u_d'][k] = diag.u_d
        out['e'][k] = diag.e
        out['tau'][k] = diag.tau
        out['e_abs_max'][k] = diag.e_abs_max
        out['g_hat'][k] = state.controller.g_hat
        out['b_hat'][k] = state.controller.b_hat
        out['V'][k] = diag.V
        out['V_max'][k] = diag.V_max
        out['V_bound'][k] = v0 + (b1 + b2) * diag.rho_integral
        out['torque_saturated'][k] = diag.torque_saturated
    out['V0'] = v0
    return out

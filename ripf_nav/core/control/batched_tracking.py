"""
The adaptive controller (22)-(25) driving the uncertain dynamics (3) for ``T`` robots at once.

This is the batched twin of :func:`ripf_nav.core.control.velocity_tracking.tracking_step` (the
scalar kernel, one robot in float math): the same sub-steps of controller and RK4 dynamics, in
numpy over a trial axis, for the Monte-Carlo's dynamics model (``ripf-nav bench --model
dynamics``).  Every operation is elementwise over the trials, in the scalar kernel's order, so
trial i's state does not depend on which other trials share the batch, and equals the scalar
kernel's to the last bit where numpy's ``cos``, ``sin`` and ``sqrt`` equal ``math``'s (to 1e-12
elsewhere; ``test/test_deployment_bench.py``).

The clock is shared: the trials start together at t = 0 and advance together, so rho(t), its
integral, the disturbance tau_d(t) (a function of time: sinusoid, step, or the setup's random
table) and the filter's decay are plain floats, computed once per sub-step as the scalar kernel
computes them.  Only the command and the per-robot state (pose, velocity, filtered command,
estimates) are arrays.

How the offline loop uses it (one call per planner cycle)::

    motion = BatchedDynamicsMotion(start_poses, setup)    # (T, 3)
    new_poses = motion(poses, cycle, sim)                 # the cycle's (T, 2) commands
"""

from __future__ import annotations

import math
from typing import NamedTuple, Tuple

import numpy as np
from ripf_nav.core.control.controller import initial_controller_state
from ripf_nav.core.control.velocity_tracking import disturbance, TrackingSetup
from ripf_nav.core.params import SimulationParams
from ripf_nav.core.planning.batched_kernel import CycleResult


class BatchTrackingState(NamedTuple):
    """The state of ``T`` robots and their controllers; rows are quantities, columns trials."""

    robot: np.ndarray     #: (5, T) x, y, theta, v, omega [m, m, rad, m/s, rad/s]
    u_d: np.ndarray       #: (2, T) filtered command [m/s, rad/s]
    g_hat: np.ndarray     #: (3, T) estimate of g = [m_bar, I_bar, m d]
    b_hat: np.ndarray     #: (2, T) estimates of the disturbance bounds [N, N m]
    rho_integral: float   #: int_0^t rho [s], shared
    time: float           #: t [s], shared


def initial_batch_state(setup: TrackingSetup, poses: np.ndarray) -> BatchTrackingState:
    """Return the state at t = 0 of robots at rest at ``poses`` ``(T, 3)``; controllers reset."""
    poses = np.asarray(poses, float).reshape(-1, 3)
    trials = len(poses)
    robot = np.zeros((5, trials))
    robot[:3] = poses.T
    start = initial_controller_state(setup.nominal_robot, setup.controller_params)
    g_hat = np.repeat(np.asarray(start.g_hat, float)[:, None], trials, axis=1)
    return BatchTrackingState(robot, np.zeros((2, trials)), g_hat, np.zeros((2, trials)),
                              start.rho_integral, start.time)


def _commands(commands: np.ndarray, setup: TrackingSetup) -> np.ndarray:
    """
    Return the commands ``(2, T)`` the controller tracks: quantised, saturated, wheel-scaled.

    :func:`ripf_nav.core.control.dynamics.quantise_command` then the head of
    :func:`ripf_nav.core.control.controller.controller_kernel`, which the scalar kernel repeats
    every sub-step with the same result.
    """
    cmd = np.array(commands, float).reshape(-1, 2).T.copy()
    robot = setup.nominal_robot
    if robot.command_quantisation:
        resolution = np.asarray(robot.command_resolution, float)[:, None]
        cmd = np.round(cmd / resolution) * resolution
    k = setup.controller
    limit = np.array([[k.v_max], [k.omega_max]])
    cmd = np.where(cmd > limit, limit, np.where(cmd < -limit, -limit, cmd))
    rim = np.abs(cmd[0]) + k.half_axle * np.abs(cmd[1])
    over = rim > k.max_rim_speed
    if over.any():
        with np.errstate(divide='ignore', invalid='ignore'):
            cmd = np.where(over, cmd * (k.max_rim_speed / rim), cmd)
    return cmd


class _Constants(NamedTuple):
    """The setup's constants as ``(2, 1)`` columns and floats, for one sub-step length ``h``."""

    sign: np.ndarray          # [-1, 1]: y13 = -omega omega_d, y23 = omega v_d
    kd: np.ndarray            # K_d
    gain12: np.ndarray        # sign h lambda_1, sign h lambda_2 of (25)
    gain3: float              # sign h lambda_3
    kappa: np.ndarray         # h kappa_i of (25)
    b_limit: np.ndarray       # projection of b_hat (inf: none)
    g_true: np.ndarray        # oracle: g1, g2 of the true robot
    friction_true: np.ndarray  # oracle: f_v, f_omega
    coupling: np.ndarray      # m d / m_bar, -m d / I_bar
    friction: np.ndarray      # f_v / m_bar, f_omega / I_bar
    fade: float               # exp(-h / T_f)


def _constants(setup: TrackingSetup, h: float) -> _Constants:
    k, plant = setup.controller, setup.plant

    def column(values) -> np.ndarray:
        return np.array(values, float).reshape(2, 1)

    sign_h = k.adaptation_sign * h
    return _Constants(
        column((-1.0, 1.0)), column(k.kd), column((sign_h * k.lam[0], sign_h * k.lam[1])),
        sign_h * k.lam[2], column((h * k.kappa[0], h * k.kappa[1])), column(k.b_hat_limit),
        column(k.g_true[:2]), column(k.friction_true),
        column((plant.md * plant.inv_mass, -plant.md * plant.inv_inertia)),
        column((plant.linear_friction * plant.inv_mass,
                plant.angular_friction * plant.inv_inertia)),
        math.exp(-h / k.filter_time_constant))


def _rho(t: float, h: float, k) -> Tuple[float, float]:
    """Return rho(t) of (24) and int_0^(t + h) rho, as ``controller_kernel`` computes them."""
    t_next = t + h
    if k.rho_exponential:
        rho_now = k.rho0 * math.exp(-k.rho_decay * t)
        rho_int_next = k.rho0 / k.rho_decay * (1.0 - math.exp(-k.rho_decay * t_next))
    else:
        rho_now = k.rho0 / ((1.0 + t) * (1.0 + t))
        rho_int_next = k.rho0 * t_next / (1.0 + t_next)
    if rho_now < k.rho_floor:
        rho_now = k.rho_floor
    if t_next > k.rho_floor_time:
        rho_int_next = k.rho_floor_integral + k.rho_floor * (t_next - k.rho_floor_time)
    return rho_now, rho_int_next


def tracking_step_batch(state: BatchTrackingState, commands: np.ndarray, dt: float,
                        n_substeps: int, setup: TrackingSetup) -> BatchTrackingState:
    """
    Advance ``T`` robots ``dt`` [s] in ``n_substeps`` sub-steps of controller + dynamics.

    Each sub-step is ``controller_kernel`` (20)-(25) then ``dynamics_step_floats`` (RK4 of
    (1), (3) with the wheel limits) over the trials, term by term in their order: the angle,
    v and omega rows advance as one ``(3, T)`` array, the derivatives of v and omega as one
    ``(2, T)`` array, the controller's pairs (u_d, e, tau_bar, ...) as ``(2, T)`` arrays.

    Parameters
    ----------
    state
        From :func:`initial_batch_state` or the previous call.
    commands
        ``(T, 2)`` (v_d [m/s], omega_d [rad/s]) from the planner, held over ``dt``.
    dt
        Duration of the call [s].
    n_substeps
        Sub-steps of ``dt / n_substeps`` each (>= 1).
    setup
        From :func:`ripf_nav.core.control.velocity_tracking.make_tracking_setup`, shared by
        the trials.

    Returns
    -------
    BatchTrackingState
        The state at ``time + dt``.

    """
    if n_substeps < 1:
        raise ValueError(f'n_substeps = {n_substeps!r}: must be >= 1')
    h = dt / n_substeps
    cmd = _commands(commands, setup)
    k, plant, unc = setup.controller, setup.plant, setup.uncertainty
    c = _constants(setup, h)
    adaptive, oracle = k.mode == 'adaptive', k.mode == 'oracle'
    project = bool(np.isfinite(c.b_limit).any())
    robot = state.robot.copy()                  # x, y, theta, v, omega
    base = robot[2:5]                           # theta, v, omega: the RK4 stages' variables
    u_d, g12, b_hat = state.u_d.copy(), state.g_hat[:2].copy(), state.b_hat.copy()
    g3 = state.g_hat[2].copy()
    rho_int, t = state.rho_integral, state.time
    trials = robot.shape[1]
    ud_dot, e, y, s, tau_bar, scratch, tau, accel, phi, force, drag = (
        np.empty((2, trials)) for _ in range(11))
    one, other = np.empty(trials), np.empty(trials)
    stages = [base] + [np.empty((3, trials)) for _ in range(3)]
    # each stage's slope: x, y (v cos theta, v sin theta), theta (omega), v, omega
    slopes = [np.empty((5, trials)) for _ in range(4)]
    # the views the loop reads and writes, made once: (theta, v, omega, (v, omega), (omega, v))
    views = [(st[0], st[1], st[2], st[1:], st[2:0:-1]) for st in stages]
    heads = [(sl[0], sl[1], sl[:2], sl[2], sl[3:]) for sl in slopes]
    moves = [None] + [sl[2:] for sl in slopes[:3]]
    step3, total = np.empty((3, trials)), np.empty((5, trials))
    v_w, omega, u_d_swapped = base[1:], base[2], u_d[::-1]
    tau_r, tau_l, accel_v, accel_w = tau[0], tau[1], accel[0], accel[1]
    phi_r, phi_l, bar_v, bar_w = phi[0], phi[1], tau_bar[0], tau_bar[1]
    lim, half_step, sixth = plant.max_torque, 0.5 * h, h / 6.0
    tau_d1 = tau_d2 = 0.0
    for _ in range(n_substeps):
        if unc.disturbance != 'none':
            tau_d1, tau_d2 = disturbance(t, unc, setup.table)
        # controller (20)-(25)
        rho_now, rho_int_next = _rho(t, h, k)
        np.divide(np.subtract(cmd, u_d, out=ud_dot), k.filter_time_constant, out=ud_dot)
        np.subtract(v_w, u_d, out=e)                                   # (20)
        np.multiply(np.multiply(u_d_swapped, omega, out=y), c.sign, out=y)   # regressor (21)
        np.sqrt(np.add(np.multiply(e, e, out=s), rho_now * rho_now, out=s), out=s)
        if oracle:
            np.multiply(ud_dot, c.g_true, out=tau_bar)
            tau_bar += np.multiply(y, k.g_true[2], out=scratch)
            tau_bar += np.multiply(c.friction_true, v_w, out=scratch)
        else:                                                          # (23), (24)
            np.multiply(ud_dot, g12, out=tau_bar)
            tau_bar += np.multiply(y, g3, out=scratch)
            tau_bar -= np.divide(np.multiply(b_hat, e, out=scratch), s, out=scratch)
        tau_bar -= np.multiply(c.kd, e, out=scratch)
        np.multiply(bar_v, k.half_radius, out=one)
        np.multiply(bar_w, k.half_radius_over_b, out=other)
        np.add(one, other, out=tau_r)                                 # (22)
        np.subtract(one, other, out=tau_l)
        if adaptive:                                                   # (25)
            g12 += np.multiply(np.multiply(c.gain12, ud_dot, out=scratch), e, out=scratch)
            np.multiply(y, e, out=scratch)
            g3 += np.multiply(np.add(scratch[0], scratch[1], out=one), c.gain3, out=one)
            b_hat += np.divide(np.multiply(np.multiply(c.kappa, e, out=scratch), e,
                                           out=scratch), s, out=scratch)
            if project:
                np.copyto(b_hat, c.b_limit, where=b_hat > c.b_limit)
        np.add(cmd, np.multiply(np.subtract(u_d, cmd, out=scratch), c.fade, out=scratch),
               out=u_d)
        rho_int, t = rho_int_next, t + h
        # dynamics (1), (3): RK4 with the torque held, then the wheel speed governor
        np.minimum(np.maximum(tau, -lim, out=tau), lim, out=tau)
        np.multiply(np.add(tau_r, tau_l, out=accel_v), plant.inv_radius, out=accel_v)
        np.multiply(np.subtract(accel_v, tau_d1, out=accel_v), plant.inv_mass, out=accel_v)
        np.multiply(np.subtract(tau_r, tau_l, out=accel_w), plant.half_axle, out=accel_w)
        np.multiply(accel_w, plant.inv_radius, out=accel_w)
        np.multiply(np.subtract(accel_w, tau_d2, out=accel_w), plant.inv_inertia, out=accel_w)
        for i in range(4):
            theta, speed, turn, rates, swapped = views[i]
            cos, sin, ground, heading, derivative = heads[i]
            if i:
                np.multiply(moves[i], h if i == 3 else half_step, out=step3)
                np.add(base, step3, out=stages[i])
            np.cos(theta, out=cos)
            np.sin(theta, out=sin)
            ground *= speed
            heading[...] = turn
            # v_dot = a_v + cv w w - fv v, omega_dot = a_w + cw w v - fw w
            np.multiply(np.multiply(c.coupling, turn, out=force), swapped, out=force)
            np.multiply(c.friction, rates, out=drag)
            np.subtract(np.add(accel, force, out=force), drag, out=derivative)
        np.add(slopes[1], slopes[2], out=total)
        total *= 2.0
        np.add(slopes[0], total, out=total)
        total += slopes[3]
        total *= sixth
        robot += total
        np.multiply(omega, plant.half_axle, out=one)
        np.multiply(np.add(base[1], one, out=phi_r), plant.inv_radius, out=phi_r)
        np.multiply(np.subtract(base[1], one, out=phi_l), plant.inv_radius, out=phi_l)
        wheel = plant.max_wheel_speed
        if np.abs(phi).max(initial=0.0) > wheel:
            v, w = base[1].copy(), omega.copy()
            over = (np.abs(phi_r) > wheel) | (np.abs(phi_l) > wheel)
            clipped = np.minimum(np.maximum(phi, -wheel), wheel)
            base[1] = np.where(over, 0.5 * plant.radius * (clipped[0] + clipped[1]), v)
            base[2] = np.where(over, 0.5 * plant.radius * (clipped[0] - clipped[1])
                               / plant.half_axle, w)
    return BatchTrackingState(robot, u_d, np.vstack([g12, g3[None]]), b_hat, rho_int, t)


class BatchedDynamicsMotion:
    """
    Closed loop planner -> controller -> dynamics for ``T`` robots: a ``motion(pose, cycle, sim)``.

    The batched :class:`ripf_nav.core.control.closed_loop.DynamicsMotion` (without its
    per-cycle records): each cycle holds the planner's commands and runs
    ``round(sim.dt / substep)`` sub-steps of :func:`tracking_step_batch`.
    """

    def __init__(self, start: np.ndarray, setup: TrackingSetup, substep: float = 1e-3) -> None:
        self.setup = setup
        self.substep = substep
        self.state = initial_batch_state(setup, start)

    def __call__(self, pose: np.ndarray, cycle: CycleResult, sim: SimulationParams) -> np.ndarray:
        substeps = max(1, int(round(sim.dt / self.substep)))
        self.state = tracking_step_batch(self.state, cycle.command, sim.dt, substeps, self.setup)
        return self.state.robot[:3].T.copy()

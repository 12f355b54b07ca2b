"""
The batched numpy kernel of the RI-APF control cycle: many robots (trials) x obstacles.

This is one of the project's two kernels; the other,
:class:`ripf_nav.core.planning.scalar_kernel.FastCycle`, is the same cycle in float math for one
robot (node, replay), and ``test/test_kernels.py`` holds them to 1e-12 of each other.  This one
serves :func:`plan_cycle` (``ripf-nav plan``,
:func:`ripf_nav.core.simulation.offline_loop.simulate`) and the Monte-Carlo benchmark
(:func:`ripf_nav.core.simulation.monte_carlo.run_trials`) through one function,
:func:`batched_forces`:

* obstacles arrive as (robot, obstacle) pairs, :class:`ObstaclePairs`: every pair for
  :func:`plan_cycle` (:func:`dense_pairs`), or a candidate list of the pairs within reach
  for the next few cycles (:func:`candidate_pairs`, a Verlet list) for the benchmark;
* repulsion (7) is summed per robot in obstacle order, so both layouts give the same floats;
* x and y are separate arrays and the rotation (13)-(16) runs only for the robots it acts on,
  which keeps the numpy call count low.

State that persists between cycles (the stall detector of Algorithm 1, the previous command
for the optional slew limit, the ri-apf-plus hysteresis and escape) is explicit in
:class:`PlannerState`; nothing here reads a clock (the escape's time is the caller's ``now``).

The module is over 400 lines because it is the one batched kernel: every method's equations,
the pair layouts and the ri-apf-plus remedies live together so that no second copy exists.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Optional, Tuple

import numpy as np

from ripf_nav.core.params import PlannerParams
from ripf_nav.core.planning import fields
from ripf_nav.core.planning.escape import escape_update, initial_escape


class PlannerState(NamedTuple):
    """Explicit state between cycles; shapes carry the batch axes ``(...)``."""

    history: np.ndarray           #: (..., W, 2) recent positions, oldest first
    filled: np.ndarray            #: (...) number of valid history entries
    rotate_remaining: np.ndarray  #: (...) cycles of rotation left (stalled trigger)
    previous_command: np.ndarray  #: (..., 2) last [v, omega] (slew limit)
    direction: np.ndarray         #: (...) last D of (15) under rotation_hysteresis (0: none)
    escape: np.ndarray            #: (..., 5) ri-apf-plus escape state (core/planning/escape.py)
    direction_since: np.ndarray   #: (...) time [s] the kept D was chosen (NaN: none; dwell)


class CycleResult(NamedTuple):
    """Everything one cycle computed; the node publishes parts of it as diagnostics."""

    command: np.ndarray            #: (..., 2) [v, omega] within the limits [m/s, rad/s]
    force: np.ndarray              #: (..., 2) F = F'_att + sum F_rep, eq. (19)
    attractive: np.ndarray         #: (..., 2) attraction before rotation, (5) or (9)
    rotated_attractive: np.ndarray  #: (..., 2) R(alpha) F_att, eq. (11)
    repulsive: np.ndarray          #: (..., 2) sum of (7) over obstacles
    alpha: np.ndarray              #: (...) applied rotation angle [rad]
    heading: np.ndarray            #: (...) theta_d = atan2(F_y, F_x), eq. (18)
    distance_to_goal: np.ndarray   #: (...) d [m]
    obstacles_in_range: np.ndarray  #: (...) count of rho_j <= d*
    min_obstacle_distance: np.ndarray  #: (...) min rho_j (inf without obstacles) [m]
    at_goal: np.ndarray            #: (...) d <= goal_tolerance
    free_distance: np.ndarray      #: (...) ri-apf-plus safe step: free run along F [m] (inf: off)


def initial_state(params: PlannerParams, batch_shape: Tuple[int, ...] = ()) -> PlannerState:
    """Return a fresh :class:`PlannerState` for ``batch_shape`` robots."""
    return PlannerState(
        history=np.zeros(batch_shape + (params.stall_window, 2)),
        filled=np.zeros(batch_shape, dtype=np.int64),
        rotate_remaining=np.zeros(batch_shape, dtype=np.int64),
        previous_command=np.zeros(batch_shape + (2,)),
        direction=np.zeros(batch_shape), escape=initial_escape(batch_shape),
        direction_since=np.full(batch_shape, np.nan))


def rotation_dwell_time(params: PlannerParams) -> float:
    """
    Return the ri-apf-plus rotation dwell [s]: ``rotation_dwell`` d* / v_max.

    0 when the dwell is off; infinite with ``v_max`` = 0 (the robot is told not to move).
    """
    if params.rotation_dwell <= 0.0:
        return 0.0
    return params.rotation_dwell * params.d_safe / params.v_max if params.v_max > 0.0 \
        else math.inf


def keeps_direction(params: PlannerParams) -> bool:
    """Whether D of (15) is kept between cycles (ri-apf-plus hysteresis margin or dwell)."""
    return params.rotation_hysteresis > 0.0 or params.rotation_dwell > 0.0


def dwelling(since: np.ndarray, now: Optional[float], dwell: float) -> Optional[np.ndarray]:
    """
    Return where the kept D is within its dwell: ``since <= now < since + dwell``.

    ``since`` ``(B,)`` is when D was chosen (NaN: never); None without a clock or a dwell.
    A clock that jumped back before ``since`` ends the dwell.
    """
    if now is None or dwell <= 0.0:
        return None
    return (since <= now) & (now - since < dwell)


def direction_chosen(since: np.ndarray, previous: np.ndarray, direction: np.ndarray,
                     now: Optional[float]) -> np.ndarray:
    """Return ``since`` restarted at ``now`` where D changed this cycle (the dwell's clock)."""
    if now is None:
        return since
    return np.where(direction != previous, now, since)


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap to (-pi, pi]."""
    wrapped = np.mod(np.asarray(angle, float) + math.pi, 2.0 * math.pi) - math.pi
    return np.where(wrapped == -math.pi, math.pi, wrapped)


def attractive_force(position: np.ndarray, goal: np.ndarray, params: PlannerParams) -> np.ndarray:
    """Compute the method's attraction: traditional (5) for tapf/rt-apf, improved (9) otherwise."""
    if params.improved_attraction:
        return fields.improved_attractive_force(position, goal, params.k_att,
                                                fields.SIGMA_FUNCTIONS[params.sigma],
                                                params.sigma_lambda)
    return fields.traditional_attractive_force(position, goal, params.k_att)


def velocity_command(force: np.ndarray, heading: np.ndarray, at_goal: np.ndarray,
                     params: PlannerParams, free: Optional[np.ndarray] = None) -> np.ndarray:
    """
    u_d = [k_v |F|, -k_omega wrap(theta - theta_d)], eq. (17), saturated; zero at the goal.

    ``force`` is ``(..., 2)``, ``heading`` the robot's theta ``(...)``.  Non-finite input gives a
    zero command, so the result is always finite and within ``v_max`` / ``omega_max``.
    ``free`` ``(...)``: the safe step's free distance [m]; the speed is then at most
    ``free / safe_step_time`` (ri-apf-plus).
    """
    desired_heading = np.arctan2(force[..., 1], force[..., 0])
    with np.errstate(over='ignore', invalid='ignore'):
        speed = np.minimum(params.k_v * np.hypot(force[..., 0], force[..., 1]), params.v_max)
        if free is not None:
            speed = np.minimum(speed, free / params.safe_step_time)
    turn = np.clip(-params.k_omega * wrap_angle(heading - desired_heading),
                   -params.omega_max, params.omega_max)
    command = np.stack([speed, turn], -1)
    valid = np.isfinite(command).all(-1) & ~np.asarray(at_goal)
    return np.where(valid[..., None], command, 0.0)


def limit_slew(previous: np.ndarray, command: np.ndarray, dt: Optional[float],
               max_accel: Tuple[float, float]) -> np.ndarray:
    """Limit the change of [v, omega] to ``max_accel * dt`` per cycle (0 disables an axis)."""
    if dt is None or dt <= 0.0 or not any(max_accel):
        return command
    limit = np.array([a * dt if a > 0.0 else np.inf for a in max_accel])
    return previous + np.clip(command - previous, -limit, limit)


class ObstaclePairs(NamedTuple):
    """
    (robot, obstacle) pairs that :func:`batched_forces` evaluates, ``k`` of them.

    ``robot`` is ascending and, within a robot, the obstacles keep their order (the order of
    the repulsion sum (7)); pairs left out contribute no force.
    """

    robot: np.ndarray   #: (k,) int, index of the robot in the batch
    cx: np.ndarray      #: (k,) obstacle centre x [m]
    cy: np.ndarray      #: (k,) obstacle centre y [m]
    radius: np.ndarray  #: (k,) obstacle radius R_j [m] (surface distance)


def dense_pairs(centres: np.ndarray, radii: np.ndarray) -> ObstaclePairs:
    """Every pair of ``(B, N, 2)`` centres and ``(B, N)`` radii, robot-major."""
    batch, count = radii.shape
    return ObstaclePairs(np.repeat(np.arange(batch), count), centres[..., 0].ravel(),
                         centres[..., 1].ravel(), radii.ravel())


def candidate_pairs(px: np.ndarray, py: np.ndarray, cx: np.ndarray, cy: np.ndarray,
                    radius: np.ndarray, reach2: np.ndarray) -> Tuple[ObstaclePairs, np.ndarray]:
    """
    Select the pairs with centre distance^2 <= ``reach2`` (a Verlet list for the next cycles).

    ``px``, ``py`` ``(B,)``; ``cx``, ``cy``, ``radius``, ``reach2`` ``(B, N)``.  Returns the
    pairs and the ``(k,)`` flat index ``b * N + j`` of each, for per-pair extras of the caller.
    """
    dx = px[:, None] - cx
    dy = py[:, None] - cy
    d2 = dx * dx
    d2 += dy * dy
    ti, tj = np.nonzero(d2 <= reach2)
    return ObstaclePairs(ti, cx[ti, tj], cy[ti, tj], radius[ti, tj]), ti * cx.shape[1] + tj


def keep_pairs(pairs: ObstaclePairs, keep: np.ndarray) -> Tuple[ObstaclePairs, np.ndarray]:
    """Return the pairs of the robots with ``keep`` True, renumbered; and the pair mask used."""
    new_index = np.cumsum(keep) - 1
    rows = keep[pairs.robot]
    return ObstaclePairs(new_index[pairs.robot[rows]], *(a[rows] for a in pairs[1:])), rows


class Forces(NamedTuple):
    """What :func:`batched_forces` computes: x and y arrays over ``B`` robots, ``k`` pairs."""

    att_x: np.ndarray       #: (B,) attraction (5) or (9)
    att_y: np.ndarray
    rot_x: np.ndarray       #: (B,) R(alpha) F_att, eq. (11)
    rot_y: np.ndarray
    rep_x: np.ndarray       #: (B,) sum of (7)
    rep_y: np.ndarray
    force_x: np.ndarray     #: (B,) F = F'_att + sum F_rep, eq. (19)
    force_y: np.ndarray
    alpha: np.ndarray       #: (B,) applied rotation angle (14) [rad]
    distance: np.ndarray    #: (B,) d = |p_t - p| [m]
    in_range: np.ndarray    #: (B,) count of pairs with rho_j <= d*
    centre_distance: np.ndarray  #: (k,) |p - c_j| [m]
    rho: np.ndarray         #: (k,) rho_j, centre or surface distance [m]
    direction: Optional[np.ndarray]  #: (B,) D of (15) kept for hysteresis (None: not used)
    free: Optional[np.ndarray]  #: (B,) safe step's free distance along F [m] (None: off)


def stall_trigger(px: np.ndarray, py: np.ndarray, oldest_x: np.ndarray, oldest_y: np.ndarray,
                  full, remaining: np.ndarray, params: PlannerParams
                  ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Algorithm 1's trigger as a stall detector (SPEC 4): rotate W cycles once stalled.

    Stalled: the window of W positions is ``full``, the net displacement from the oldest one is
    below ``stall_distance``, and no rotation is running.  Returns ``(rotating, remaining)``,
    the countdown after this cycle.
    """
    back_x = px - oldest_x
    back_y = py - oldest_y
    stalled = full & (np.sqrt(back_x * back_x + back_y * back_y) < params.stall_distance) \
        & (remaining <= 0)
    remaining = np.where(stalled, params.stall_window, remaining)
    return remaining > 0, np.maximum(remaining - 1, 0)


def _rotated_attraction(ax: np.ndarray, ay: np.ndarray, rx: np.ndarray, ry: np.ndarray,
                        alpha_max: float, previous: Optional[np.ndarray] = None,
                        margin: float = 0.0, dwell: Optional[np.ndarray] = None
                        ) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """
    Compute alpha = sat(D r(beta) pi, alpha_max), eqs. (13)-(16), and R(alpha) F_att, (11)-(12).

    D = +1 if c > 0 else -1, c = (F_att x sum F_rep)_z of the normalised forces (15);
    r(beta) = (1 - cos beta) / 2, or 0 when either force is zero (16).  The arithmetic of
    :func:`fields.rotation_angle` and :func:`fields.rotate`, on x and y arrays.  With
    ``previous`` (last D, 0 for none) D keeps its last sign while ``|c| <= margin``
    (ri-apf-plus hysteresis, :func:`fields.hysteresis_direction`), and whatever c where
    ``dwell`` is True (ri-apf-plus rotation dwell).
    Returns ``(alpha, x, y, D)``, D = 0 where either force is zero.
    """
    na = np.hypot(ax, ay)
    nr = np.hypot(rx, ry)
    active = (na > 0.0) & (nr > 0.0)
    if active.all():
        ux, uy, vx, vy = ax / na, ay / na, rx / nr, ry / nr
    else:
        sa = np.where(active, na, 1.0)
        sr = np.where(active, nr, 1.0)
        ux, uy, vx, vy = ax / sa, ay / sa, rx / sr, ry / sr
    cross = ux * vy - uy * vx
    cos_beta = np.minimum(np.maximum(ux * vx + uy * vy, -1.0), 1.0)
    if previous is None:
        direction = np.where(cross > 0.0, 1.0, -1.0)
    else:
        direction = fields.hysteresis_direction(cross, previous, margin, dwell)
    smoothing = 0.5 * (1.0 - cos_beta)
    if not active.all():
        smoothing = np.where(active, smoothing, 0.0)
        direction = np.where(active, direction, 0.0)
    alpha = np.minimum(np.maximum(direction * smoothing * math.pi, -alpha_max), alpha_max)
    c, s = np.cos(alpha), np.sin(alpha)
    return alpha, c * ax - s * ay, s * ax + c * ay, direction


def batched_forces(px: np.ndarray, py: np.ndarray, gx: np.ndarray, gy: np.ndarray,
                   pairs: ObstaclePairs, params: PlannerParams, improved=None, rotates=None,
                   trigger: Optional[np.ndarray] = None, plus=None,
                   direction: Optional[np.ndarray] = None,
                   escape_sign: Optional[np.ndarray] = None,
                   dwell: Optional[np.ndarray] = None,
                   free_horizon: Optional[float] = None) -> Forces:
    """
    Compute the forces of one cycle of Algorithm 1 (SPEC 7) for ``B`` robots.

    Equations (5) or (9), (7), (11)-(19).

    Parameters
    ----------
    px, py, gx, gy
        ``(B,)`` positions and goals [m].
    pairs
        :class:`ObstaclePairs`; the influence range d* of every robot's obstacles must be
        among them (pairs beyond it add nothing).
    params
        :class:`PlannerParams`; ``method`` is overridden per robot by ``improved`` and
        ``rotates`` when given (the benchmark runs the methods as one batch).
    improved, rotates
        Bool or ``(B,)`` bool: improved attraction (9), rotation (11)-(16).
    trigger
        ``(B,)`` bool, where rotation acts (the stall detector, :func:`stall_trigger`); None is
        Sec. 3.3's trigger, some rho_j <= d*.
    plus
        Where the ri-apf-plus remedies act (goal-aware repulsion, rotation hysteresis, safe
        step): bool (every robot or none), or ``slice(first, None)``, the robots from
        ``first`` on (the benchmark keeps its ri-apf-plus trials last, so the remedies run
        on views of the arrays); default ``params.plus``.
    direction
        ``(B,)`` last D of (15) (0: none), for the hysteresis; None counts as all 0.  The
        robots outside ``plus`` must hold 0 (as the returned ``direction`` does).
    escape_sign
        ``(B,)`` ri-apf-plus escape's s (:func:`ripf_nav.core.planning.escape.escape_update`): F
        gains s perp(F'_att) where s != 0, before the safe step; None: no escape.
    dwell
        ``(B,)`` bool, where the last D is within the rotation dwell (:func:`dwelling`) and is
        kept whatever c; None: no dwell.
    free_horizon
        [m] The safe step evaluates only the pairs whose disc plus clearance lies within this
        of the robot (the free run is at least the gap); the others report inf.  For a caller
        that only uses ``min(free, horizon)`` (the Monte-Carlo's step or speed cap), the
        result is the same at a fraction of the cost.  None: every in-range pair.

    Returns
    -------
    Forces

    """
    size = px.shape[0]
    improved = params.improved_attraction if improved is None else improved
    rotates = params.rotates if rotates is None else rotates
    plus = params.plus if plus is None else plus
    # the remedies act on the robots first.. B-1 (every robot: 0, none: B)
    if isinstance(plus, slice):
        first, stop, stride = plus.indices(size)
        if stop != size or stride != 1:
            raise ValueError('batched_forces: plus must be a bool or slice(first, None)')
    else:
        first = 0 if plus else size
    any_plus = first < size
    d_safe = params.d_safe
    # repulsion (7) and the in-range count over the pairs (fields.obstacle_distances,
    # fields.repulsive_forces on x and y)
    robot = pairs.robot
    rep_x = rep_y = np.zeros(size)
    in_range = np.zeros(size, dtype=np.int64)
    centre_distance = rho = np.zeros(0)
    if robot.size:
        away_x = px[robot] - pairs.cx
        away_y = py[robot] - pairs.cy
        centre_distance = np.sqrt(away_x * away_x + away_y * away_y)
        if (centre_distance > 0.0).all():
            grad_x, grad_y = away_x / centre_distance, away_y / centre_distance
        else:
            with np.errstate(invalid='ignore', divide='ignore'):
                grad_x = np.where(centre_distance > 0.0, away_x / centre_distance, 0.0)
                grad_y = np.where(centre_distance > 0.0, away_y / centre_distance, 0.0)
        rho = centre_distance - pairs.radius if params.distance_mode == 'surface' \
            else centre_distance
        safe_rho = np.maximum(rho, fields.MIN_OBSTACLE_DISTANCE)
        inside = rho <= d_safe
        magnitude = np.where(inside, params.k_rep / safe_rho ** 2
                             * (1.0 / safe_rho - 1.0 / d_safe), 0.0)
        rep_x = np.bincount(robot, magnitude * grad_x, size)   # in pair order
        rep_y = np.bincount(robot, magnitude * grad_y, size)
        in_range = np.bincount(robot[inside], minlength=size)
    # attraction: traditional (5) or improved (9) (fields.*_attractive_force on x and y)
    off_x = gx - px
    off_y = gy - py
    distance = np.sqrt(off_x * off_x + off_y * off_y)
    k_att = params.k_att
    if np.any(improved):
        safe_d = np.maximum(distance, fields.MIN_GOAL_DISTANCE)
        with np.errstate(over='ignore', invalid='ignore'):
            scale = np.where(distance > 0.0, k_att * fields.SIGMA_FUNCTIONS[params.sigma](
                safe_d, params.sigma_lambda) / safe_d, 0.0)
        if not np.isfinite(scale).all():
            scale = np.nan_to_num(scale, nan=0.0, posinf=fields.MAX_ATTRACTION_SCALE)
        att_x, att_y = scale * off_x, scale * off_y
        if not np.all(improved):
            att_x = np.where(improved, att_x, k_att * off_x)
            att_y = np.where(improved, att_y, k_att * off_y)
    else:
        att_x, att_y = k_att * off_x, k_att * off_y
    # ri-apf-plus goal-aware repulsion: the sum (7) times the goal-distance factor
    goal_range = params.goal_repulsion_range * d_safe
    if any_plus and goal_range > 0.0 and robot.size:
        plus_distance = distance[first:]
        if not plus_distance.min() >= goal_range:    # the factor is 1 at d >= range
            factor = fields.goal_repulsion_factor(plus_distance, goal_range,
                                                  params.goal_repulsion_exponent)
            rep_x[first:] *= factor                  # bincount's own arrays
            rep_y[first:] *= factor
    # rotation (11)-(16) where it is triggered; R(0) v = v exactly elsewhere
    alpha = np.zeros(size)
    rot_x, rot_y = att_x, att_y
    force_x, force_y = att_x + rep_x, att_y + rep_y
    turning = np.asarray(rotates & ((in_range > 0) if trigger is None else trigger)
                         ).nonzero()[0]
    hysteresis = any_plus and keeps_direction(params)
    new_direction = np.zeros(size) if hysteresis else None
    if turning.size:
        rx, ry = rep_x[turning], rep_y[turning]
        previous = None
        if hysteresis:
            # 0 outside plus: no last D there, so the paper's D of (15)
            previous = np.zeros(turning.size) if direction is None else direction[turning]
        angle, tx, ty, used = _rotated_attraction(
            att_x[turning], att_y[turning], rx, ry, params.alpha_max, previous,
            params.rotation_hysteresis, None if dwell is None else dwell[turning])
        alpha[turning] = angle
        if hysteresis:
            new_direction[turning] = used
            new_direction[:first] = 0.0          # only the remedies' robots keep D
        rot_x, rot_y = att_x.copy(), att_y.copy()
        rot_x[turning] = tx
        rot_y[turning] = ty
        force_x[turning] = tx + rx
        force_y[turning] = ty + ry
    if escape_sign is not None:
        # ri-apf-plus escape: F += s perp(R(alpha) F_att), perp(x, y) = (-y, x)
        escaping = escape_sign.nonzero()[0]
        if escaping.size:
            s = escape_sign[escaping]
            force_x[escaping] -= s * rot_y[escaping]
            force_y[escaping] += s * rot_x[escaping]
    free = None
    if any_plus and params.safe_step:
        free = np.full(size, np.inf)
        if robot.size:
            # the pairs of the robots first.. are the last ones (robot is ascending)
            start = int(robot.searchsorted(first)) if first else 0
            near = inside[start:]
            if free_horizon is not None:
                # the free run is at least |p - c| - reach; 1 % and 1e-9 m pad the rounding
                near = near & (centre_distance[start:] <= pairs.radius[start:] + (
                    params.robot_radius + params.safe_step_clearance * d_safe
                    + 1.01 * free_horizon + 1e-9))
            sel = near.nonzero()[0]
            if sel.size:
                if start:
                    sel += start
                owner = robot[sel]
                fx, fy = force_x[owner], force_y[owner]
                norm = np.hypot(fx, fy)
                moving = norm > 0.0
                clearance = params.safe_step_clearance * d_safe
                if params.safe_step_goal_relief:
                    clearance = clearance * np.minimum(distance[owner] / d_safe, 1.0)
                with np.errstate(invalid='ignore', divide='ignore'):
                    t = fields.free_run(away_x[sel], away_y[sel], fx / norm, fy / norm,
                                        pairs.radius[sel] + (params.robot_radius
                                                             + clearance))
                if np.count_nonzero(moving) == moving.size:
                    np.minimum.at(free, owner, t)
                else:
                    np.minimum.at(free, owner[moving], t[moving])
    return Forces(att_x, att_y, rot_x, rot_y, rep_x, rep_y, force_x, force_y, alpha, distance,
                  in_range, centre_distance, rho, new_direction, free)


def plan_cycle(state: PlannerState, position: np.ndarray, heading: np.ndarray,
               goal: np.ndarray, centres: np.ndarray, radii: np.ndarray,
               params: PlannerParams, dt: Optional[float] = None,
               now: Optional[float] = None) -> Tuple[PlannerState, CycleResult]:
    """
    One control cycle of Algorithm 1 (SPEC 7) for ``(...)`` robots: eqs. (5)-(19).

    Parameters
    ----------
    state
        :class:`PlannerState` from :func:`initial_state` or the previous cycle.
    position, heading
        Axle midpoint ``(..., 2)`` [m] and yaw ``(...)`` [rad].
    goal
        ``(..., 2)`` [m].
    centres, radii
        Obstacles ``(..., N, 2)`` and ``(..., N)`` [m]; N may be 0.
    params
        :class:`PlannerParams`.
    dt
        Cycle period [s] for the optional slew limit ``max_accel``; None disables it.
    now
        Time [s] of the ri-apf-plus escape's progress measure
        (:mod:`ripf_nav.core.planning.escape`) and of the rotation dwell; None disables both.

    Returns
    -------
    (PlannerState, CycleResult)

    """
    position = np.asarray(position, float)
    goal = np.asarray(goal, float)
    heading = np.asarray(heading, float)
    shape = np.broadcast_shapes(position.shape[:-1], goal.shape[:-1], heading.shape,
                                np.shape(centres)[:-2], np.shape(radii)[:-1])
    batch = int(np.prod(shape, dtype=np.int64))
    count = np.shape(radii)[-1]
    flat = (batch,)
    position = np.broadcast_to(position, shape + (2,)).reshape(flat + (2,))
    goal = np.broadcast_to(goal, shape + (2,)).reshape(flat + (2,))
    centres = np.broadcast_to(np.asarray(centres, float), shape + (count, 2)).reshape(
        flat + (count, 2))
    radii = np.broadcast_to(np.asarray(radii, float), shape + (count,)).reshape(flat + (count,))
    px, py = position[:, 0], position[:, 1]

    trigger = None
    if params.rotates and params.rotation_trigger == 'stalled':
        history = np.broadcast_to(state.history, shape + state.history.shape[-2:]).reshape(
            flat + state.history.shape[-2:])
        filled = np.broadcast_to(state.filled, shape).reshape(flat)
        trigger, remaining = stall_trigger(
            px, py, history[:, 0, 0], history[:, 0, 1], filled >= params.stall_window,
            np.broadcast_to(state.rotate_remaining, shape).reshape(flat), params)
        history = np.concatenate([history[:, 1:, :], position[:, None, :]], axis=1)
        state = state._replace(history=history.reshape(shape + history.shape[-2:]),
                               filled=np.minimum(filled + 1, params.stall_window).reshape(shape),
                               rotate_remaining=remaining.reshape(shape))
    direction = since = dwell = None
    if params.plus and keeps_direction(params):
        direction = np.broadcast_to(state.direction, shape).reshape(flat)
        since = np.broadcast_to(state.direction_since, shape).reshape(flat)
        dwell = dwelling(since, now, rotation_dwell_time(params))
    sign = None
    if params.plus and params.escape and now is not None:
        escape = np.broadcast_to(state.escape, shape + (5,)).reshape(flat + (5,))
        escape, sign = escape_update(escape, px, py, float(now), params)
        state = state._replace(escape=escape.reshape(shape + (5,)))
    f = batched_forces(px, py, goal[:, 0], goal[:, 1], dense_pairs(centres, radii), params,
                       trigger=trigger, direction=direction, escape_sign=sign, dwell=dwell)

    force = np.stack([f.force_x, f.force_y], -1)
    at_goal = f.distance <= params.goal_tolerance
    command = velocity_command(force, np.broadcast_to(heading, shape).reshape(flat), at_goal,
                               params, f.free)
    command = limit_slew(np.broadcast_to(state.previous_command, shape + (2,)).reshape(
        flat + (2,)), command, dt, params.max_accel)
    min_rho = f.rho.reshape(batch, count).min(axis=1) if count else np.full(batch, np.inf)

    def out(values: np.ndarray) -> np.ndarray:
        return values.reshape(shape + values.shape[1:])

    command = out(command)
    state = state._replace(previous_command=command)
    if f.direction is not None:
        state = state._replace(direction=out(f.direction), direction_since=out(
            direction_chosen(since, direction, f.direction, now)))
    free = f.free if f.free is not None else np.full(batch, np.inf)
    return state, CycleResult(
        command=command, force=out(force),
        attractive=out(np.stack([f.att_x, f.att_y], -1)),
        rotated_attractive=out(np.stack([f.rot_x, f.rot_y], -1)),
        repulsive=out(np.stack([f.rep_x, f.rep_y], -1)), alpha=out(f.alpha),
        heading=out(np.arctan2(f.force_y, f.force_x)), distance_to_goal=out(f.distance),
        obstacles_in_range=out(f.in_range), min_obstacle_distance=out(min_rho),
        at_goal=out(at_goal), free_distance=out(free))

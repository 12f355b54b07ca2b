"""
The scalar kernel: one robot's control cycle in plain float math (node, replay).

One of the project's two kernels; the other is the batched numpy kernel of
:mod:`ripf_nav.core.planning.batched_kernel`, whose
:func:`~ripf_nav.core.planning.batched_kernel.plan_cycle` contract this one keeps at a fraction of
its cost for a single robot (at batch size one its numpy calls are almost all call overhead).
``test/test_kernels.py`` holds the two to 1e-12 of each other, discontinuities included.
:class:`FastCycle` computes the cycle (equations (5)-(19) and Algorithm 1's stall detector, SPEC 4,
5 and 7) with Python floats for the 2-vectors, from the constants of
:mod:`ripf_nav.core.planning.fields`, and prepares the obstacles once per obstacle set:

* up to :attr:`FastCycle.vector_threshold` obstacles, float loops: with centre distances a
  sweep over the obstacles sorted by x, outwards from the robot, that stops once the x offset
  alone rules out both a nearer obstacle (``min_obstacle_distance`` is exact) and the influence
  range d*; with surface distances a loop over all of them;
* above it, one numpy pass over the obstacle arrays (faster for hundreds of obstacles).

Only obstacles within d* get a square root and a force.

Repulsion (7) is summed in obstacle order, as ``plan_cycle`` does, so it matches to the last
bit; sigma, the rotation and the heading use :mod:`math` instead of numpy's vector routines and
agree to within a few ulps (relative 1e-12 is tested).  At the paper's discontinuities (the sign
switch of D in (15), the wrap at +-pi in (17)) a few-ulp difference may pick the other side,
exactly as two different machines could.

Batched inputs are handed to :func:`~ripf_nav.core.planning.batched_kernel.plan_cycle`, so every
call is answered.

The module is over 400 lines because it is the one scalar kernel, the float twin of every
equation of :mod:`ripf_nav.core.planning.batched_kernel` (ri-apf-plus remedies included), kept side
by side.
"""

from __future__ import annotations

from bisect import bisect_left
from itertools import islice
import math
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np

from ripf_nav.core.params import PlannerParams
from ripf_nav.core.planning import fields
from ripf_nav.core.planning.batched_kernel import (CycleResult, keeps_direction, plan_cycle,
                                                   PlannerState, rotation_dwell_time)
from ripf_nav.core.planning.escape import escape_scales

_TWO_PI = 2.0 * math.pi
_FLOAT64 = np.dtype(np.float64)
_new_tuple = tuple.__new__
#: Relative padding of the squared reach used to skip far obstacles (the exact test follows).
_REACH_PAD = 1e-9


def _power(base: float, exponent: float) -> float:
    try:
        return base ** exponent
    except OverflowError:
        return math.inf
    except ZeroDivisionError:
        return math.inf


def _sigma_fixed_map(d: float, lam: Tuple[float, float, float]) -> float:
    """:func:`fields.sigma_fixed_map` for a float (Sec. 4.1, SPEC 3.2)."""
    l1, l2, l3 = lam
    return l1 * _power(d, l2) + l3 / d


def _sigma_random_map(d: float, lam: Tuple[float, float, float]) -> float:
    """:func:`fields.sigma_random_map` for a float (Sec. 4.1, SPEC 3.1)."""
    l1, l2, l3 = lam
    return l1 * math.exp(-1.0 / d) + _power(l2 * d, -l3)


def _sigma_random_map_alt(d: float, lam: Tuple[float, float, float]) -> float:
    """:func:`fields.sigma_random_map_alt` for a float (SPEC 3.1's other reading)."""
    l1, l2, l3 = lam
    return l1 * math.exp(min(1.0 / d, 700.0)) + _power(l2 * d, -l3)


#: Scalar twins of :data:`ripf_nav.core.planning.fields.SIGMA_FUNCTIONS`.
SCALAR_SIGMA: Dict[str, Callable[[float, Tuple[float, float, float]], float]] = {
    'fixed_map': _sigma_fixed_map,
    'random_map': _sigma_random_map,
    'random_map_alt': _sigma_random_map_alt,
}


class FastCycle:
    """
    One robot's control cycle, called like the batched kernel's ``plan_cycle``.

    The signature is :func:`~ripf_nav.core.planning.batched_kernel.plan_cycle`'s.

    ``FastCycle()(state, position, heading, goal, centres, radii, params, dt)`` returns what
    ``plan_cycle`` returns.  The instance keeps the obstacles prepared for the last obstacle set
    (compared by content, so an array changed in place is noticed) and the constants of the
    last ``params``; that cache is its only state.

    Parameters
    ----------
    vector_threshold
        Obstacle count above which the numpy pass replaces the float loop (measured crossover,
        see ``python -m benchmarks.planner_cycle``).

    """

    def __init__(self, vector_threshold: int = 250) -> None:
        self.vector_threshold = int(vector_threshold)
        self._params: Optional[PlannerParams] = None
        self._key: Optional[Tuple[bytes, bytes]] = None
        self._loop: List[tuple] = []
        self._arrays: Optional[Tuple[np.ndarray, ...]] = None
        self._count = 0

    # ------------------------------------------------------------------ preparation

    def _prepare_params(self, params: PlannerParams) -> None:
        self._params = params
        self._key = None  # the reach depends on d_safe and the distance mode
        self._surface = params.distance_mode == 'surface'
        self._k_rep = params.k_rep
        self._d_safe = params.d_safe
        self._inv_d_safe = 1.0 / params.d_safe
        self._sigma = SCALAR_SIGMA.get(params.sigma)
        self._sigma_numpy = fields.SIGMA_FUNCTIONS[params.sigma]
        self._lam = tuple(params.sigma_lambda)
        self._improved = params.improved_attraction
        self._rotates = params.rotates
        self._stalled = params.rotates and params.rotation_trigger == 'stalled'
        self._slew = any(params.max_accel)
        self._window = params.stall_window
        self._stall_distance = params.stall_distance
        # ri-apf-plus remedies (fields.goal_repulsion_factor, hysteresis_direction, free_run)
        plus = params.plus
        self._goal_range = params.goal_repulsion_range * params.d_safe if plus else 0.0
        self._goal_exponent = params.goal_repulsion_exponent
        self._keep = plus and keeps_direction(params)
        self._hysteresis = params.rotation_hysteresis
        self._dwell = rotation_dwell_time(params)
        self._safe = plus and params.safe_step
        self._safe_clearance = params.safe_step_clearance * params.d_safe
        self._safe_relief = params.safe_step_goal_relief
        self._safe_time = params.safe_step_time
        self._escape = plus and params.escape
        self._escape_scales = escape_scales(params)
        self._constants = (params.k_att, params.alpha_max, params.goal_tolerance, params.k_v,
                           params.v_max, params.k_omega, params.omega_max)

    def _prepare_obstacles(self, centres: np.ndarray, radii: np.ndarray,
                           key: Tuple[bytes, bytes]) -> None:
        self._key = key
        count = radii.shape[0]
        self._count = count
        reach = self._d_safe + (radii if self._surface else np.zeros(count))
        reach2 = (reach * reach) * (1.0 + _REACH_PAD)
        if count > self.vector_threshold:
            self._arrays = (np.ascontiguousarray(centres[:, 0]),
                            np.ascontiguousarray(centres[:, 1]),
                            np.ascontiguousarray(radii), np.ascontiguousarray(reach2))
            self._loop = []
        else:
            self._arrays = None
            if self._surface:
                self._loop = [(float(c[0]), float(c[1]), float(r), float(q))
                              for c, r, q in zip(centres, radii, reach2)]
            else:
                # sorted by x for the sweep of _repulsion_loop; the index keeps the sum order
                order = np.argsort(centres[:, 0], kind='stable')
                self._loop = [(float(centres[i, 0]), float(centres[i, 1]), int(i))
                              for i in order]
                self._loop_reversed = self._loop[::-1]
                self._loop_x = [item[0] for item in self._loop]
                self._loop_radius = [float(r) for r in radii]
                self._reach2 = float(reach2[0]) if count else 0.0

    # ------------------------------------------------------------------ repulsion

    def _repulsion_loop(self, px: float, py: float, hits: Optional[list] = None
                        ) -> Tuple[float, float, int, float]:
        """Repulsion (7) summed in obstacle order; ``hits`` gets (ax, ay, R) of those in range."""
        k_rep, d_safe, inv = self._k_rep, self._d_safe, self._inv_d_safe
        floor = fields.MIN_OBSTACLE_DISTANCE
        rep_x = rep_y = 0.0
        in_range = 0
        best = math.inf
        if self._surface:
            for cx, cy, radius, reach2 in self._loop:
                ax = px - cx
                ay = py - cy
                d2 = ax * ax + ay * ay
                cd = math.sqrt(d2)
                rho = cd - radius
                if rho < best:
                    best = rho
                if rho <= d_safe:
                    in_range += 1
                    if hits is not None:
                        hits.append((ax, ay, radius))
                    if cd > 0.0:
                        safe = rho if rho > floor else floor
                        magnitude = k_rep / (safe * safe) * (1.0 / safe - inv)
                        rep_x += magnitude * (ax / cd)
                        rep_y += magnitude * (ay / cd)
            return rep_x, rep_y, in_range, best
        # centre mode: a sweep over the obstacles sorted by x, outwards from px, that stops
        # once |dx| alone rules out both a nearer obstacle and the influence range
        reach2 = self._reach2
        start = bisect_left(self._loop_x, px)
        near = []
        rightwards = islice(self._loop, start, None)
        leftwards = islice(self._loop_reversed, len(self._loop) - start, None)
        for side in (rightwards, leftwards):
            for cx, cy, index in side:
                ax = px - cx
                ax2 = ax * ax
                if ax2 > best and ax2 > reach2:
                    break
                ay = py - cy
                d2 = ax2 + ay * ay
                if d2 < best:
                    best = d2
                if d2 <= reach2:
                    near.append((index, ax, ay, d2))
        if len(near) > 1:
            near.sort()                    # obstacle order, as plan_cycle's sum
        for index, ax, ay, d2 in near:
            cd = math.sqrt(d2)
            if cd <= d_safe:
                in_range += 1
                if hits is not None:
                    hits.append((ax, ay, self._loop_radius[index]))
                if cd > 0.0:
                    safe = cd if cd > floor else floor
                    magnitude = k_rep / (safe * safe) * (1.0 / safe - inv)
                    rep_x += magnitude * (ax / cd)
                    rep_y += magnitude * (ay / cd)
        return rep_x, rep_y, in_range, math.sqrt(best)

    def _repulsion_vector(self, px: float, py: float, hits: Optional[list] = None
                          ) -> Tuple[float, float, int, float]:
        cx, cy, radii, reach2 = self._arrays
        ax = px - cx
        ay = py - cy
        d2 = ax * ax
        d2 += ay * ay
        if self._surface:
            best = float((np.sqrt(d2) - radii).min())
        else:
            best = math.sqrt(float(d2.min()))
        near = np.flatnonzero(d2 <= reach2)
        if not near.size:
            return 0.0, 0.0, 0, best
        cd = np.sqrt(d2[near])
        rho = cd - radii[near] if self._surface else cd
        inside = rho <= self._d_safe
        near, cd, rho = near[inside], cd[inside], rho[inside]
        if not near.size:
            return 0.0, 0.0, 0, best
        if hits is not None:
            hits.extend(zip(ax[near].tolist(), ay[near].tolist(), radii[near].tolist()))
        safe = np.maximum(rho, fields.MIN_OBSTACLE_DISTANCE)
        with np.errstate(invalid='ignore', divide='ignore'):
            magnitude = self._k_rep / safe ** 2 * (1.0 / safe - self._inv_d_safe)
            grad = np.where(cd[:, None] > 0.0,
                            np.stack([ax[near], ay[near]], -1) / cd[:, None], 0.0)
        total = (magnitude[:, None] * grad).sum(axis=0)  # row by row, as plan_cycle
        return float(total[0]), float(total[1]), int(near.size), best

    # ------------------------------------------------------------------ the cycle

    def __call__(self, state: PlannerState, position, heading, goal, centres, radii,
                 params: PlannerParams, dt: Optional[float] = None,
                 now: Optional[float] = None) -> Tuple[PlannerState, CycleResult]:
        """One control cycle; see :func:`ripf_nav.core.planning.batched_kernel.plan_cycle`."""
        if params is not self._params:
            if self._params is None or params != self._params:
                self._prepare_params(params)
            self._params = params
        if type(position) is tuple and len(position) == 2:
            px, py = float(position[0]), float(position[1])
        elif type(position) is np.ndarray and position.shape == (2,):
            px, py = position.tolist()
        elif np.shape(position) == (2,) and np.ndim(state.filled) == 0:
            px, py = float(position[0]), float(position[1])
        else:
            return plan_cycle(state, position, heading, goal, centres, radii, params, dt, now)
        if type(centres) is not np.ndarray or centres.dtype is not _FLOAT64:
            centres = np.asarray(centres, float)
        if type(radii) is not np.ndarray or radii.dtype is not _FLOAT64:
            radii = np.asarray(radii, float)
        key = (centres.tobytes(), radii.tobytes())
        if key != self._key:
            self._prepare_obstacles(centres.reshape(-1, 2), radii.reshape(-1), key)
        k_att, alpha_max, tolerance, k_v, v_max, k_omega, omega_max = self._constants
        if type(goal) is np.ndarray:
            gx, gy = goal.tolist()
        else:
            gx, gy = float(goal[0]), float(goal[1])
        hits = [] if self._safe else None
        if self._arrays is not None:
            rep_x, rep_y, in_range, min_rho = self._repulsion_vector(px, py, hits)
        else:
            rep_x, rep_y, in_range, min_rho = self._repulsion_loop(px, py, hits)

        # attraction: traditional (5) or improved (9)
        off_x = gx - px
        off_y = gy - py
        distance = math.sqrt(off_x * off_x + off_y * off_y)
        if self._improved:
            if distance > 0.0:
                safe_d = distance if distance > fields.MIN_GOAL_DISTANCE \
                    else fields.MIN_GOAL_DISTANCE
                if self._sigma is not None:
                    sigma = self._sigma(safe_d, self._lam)
                else:
                    sigma = float(self._sigma_numpy(np.float64(safe_d), self._lam))
                scale = k_att * sigma / safe_d
                if scale != scale:
                    scale = 0.0
                elif scale == math.inf:
                    scale = fields.MAX_ATTRACTION_SCALE
            else:
                scale = 0.0
            att_x = scale * off_x
            att_y = scale * off_y
        else:
            att_x = k_att * off_x
            att_y = k_att * off_y
        if self._goal_range > 0.0 and self._count:
            # ri-apf-plus goal-aware repulsion, fields.goal_repulsion_factor
            ratio = distance / self._goal_range
            if ratio < 1.0:
                factor = (ratio if ratio > 0.0 else 0.0) ** self._goal_exponent
                rep_x *= factor
                rep_y *= factor

        # rotation (11)-(16) where triggered: some rho_j <= d* (Sec. 3.3), or the stall
        # detector (planner.stall_trigger); R(0) v = v
        history, filled, remaining = state.history, state.filled, state.rotate_remaining
        triggered = in_range
        if self._stalled:
            history, filled, remaining, triggered = self._stall(history, filled, remaining,
                                                                px, py)
        alpha = 0.0
        rot_x, rot_y = att_x, att_y
        direction, since = state.direction, state.direction_since
        if self._keep:
            last, direction = float(direction), 0.0
            last_since = float(since)
            # planner.dwelling: the last D is kept whatever c within the dwell
            dwell = (now is not None and self._dwell > 0.0 and last_since <= now
                     and now - last_since < self._dwell)
        if triggered and self._rotates:
            na = math.hypot(att_x, att_y)
            nr = math.hypot(rep_x, rep_y)
            if na > 0.0 and nr > 0.0:
                ux, uy, vx, vy = att_x / na, att_y / na, rep_x / nr, rep_y / nr
                cross = ux * vy - uy * vx
                cos_beta = ux * vx + uy * vy
                cos_beta = -1.0 if cos_beta < -1.0 else (1.0 if cos_beta > 1.0 else cos_beta)
                sign = 1.0 if cross > 0.0 else -1.0
                if self._keep:
                    # fields.hysteresis_direction: keep the last D while |c| <= margin or
                    # within the dwell
                    if last != 0.0 and (abs(cross) <= self._hysteresis or dwell):
                        sign = last
                    direction = sign
                alpha = sign * (0.5 * (1.0 - cos_beta)) * math.pi
                alpha = -alpha_max if alpha < -alpha_max else (
                    alpha_max if alpha > alpha_max else alpha)
                c, s = math.cos(alpha), math.sin(alpha)
                rot_x, rot_y = c * att_x - s * att_y, s * att_x + c * att_y
        force_x = rot_x + rep_x
        force_y = rot_y + rep_y
        if self._keep and now is not None and direction != last:
            since = np.float64(now)             # planner.direction_chosen
        escape = state.escape
        if self._escape and now is not None:
            escape, sign = self._escape_update(escape, px, py, float(now))
            if sign != 0.0:
                # ri-apf-plus escape: F += s perp(R(alpha) F_att), as batched_forces
                force_x -= sign * rot_y
                force_y += sign * rot_x
        free = math.inf
        if self._safe:
            free = self._free_run(force_x, force_y, hits, distance)

        # kinematic law (17)-(18), saturated, zero at the goal
        desired = math.atan2(force_y, force_x)
        speed = k_v * math.hypot(force_x, force_y)
        if speed > v_max:
            speed = v_max
        if free < math.inf and free / self._safe_time < speed:
            speed = free / self._safe_time
        wrapped = (float(heading) - desired + math.pi) % _TWO_PI - math.pi
        turn = -k_omega * (math.pi if wrapped == -math.pi else wrapped)
        turn = -omega_max if turn < -omega_max else (omega_max if turn > omega_max else turn)
        if distance <= tolerance or not (math.isfinite(speed) and math.isfinite(turn)):
            speed = turn = 0.0
        if self._slew and dt is not None and dt > 0.0:
            speed, turn = _limit_slew(state.previous_command, speed, turn, dt,
                                      params.max_accel)
        vectors = np.array((speed, turn, force_x, force_y, att_x, att_y, rot_x, rot_y,
                            rep_x, rep_y))
        command = vectors[0:2]
        # tuple.__new__ skips the NamedTuples' Python-level __new__ (same objects)
        if type(direction) is float:
            direction = np.float64(direction)
        return (_new_tuple(PlannerState, (history, filled, remaining, command, direction,
                                          escape, since)),
                _new_tuple(CycleResult, (command, vectors[2:4], vectors[4:6], vectors[6:8],
                                         vectors[8:10], alpha, desired, distance, in_range,
                                         min_rho, distance <= tolerance, free)))

    def _free_run(self, force_x: float, force_y: float, hits: list, distance: float) -> float:
        """fields.free_run along F/|F| over the in-range obstacles, minimum (safe step)."""
        norm = math.hypot(force_x, force_y)
        free = math.inf
        if not norm > 0.0:
            return free
        ux = force_x / norm
        uy = force_y / norm
        clearance = self._safe_clearance
        if self._safe_relief:
            ratio = distance / self._d_safe
            clearance = clearance * (ratio if ratio < 1.0 else 1.0)
        extra = self._params.robot_radius + clearance
        for ax, ay, radius in hits:
            reach = radius + extra
            b = ax * ux + ay * uy
            q = ax * ax + ay * ay - reach * reach
            if q <= 0.0:
                t = 0.0 if b < 0.0 else math.inf
            else:
                disc = b * b - q
                t = q / (math.sqrt(disc) - b) if b < 0.0 and disc > 0.0 else math.inf
            if t < free:
                free = t
        return free

    def _escape_update(self, state: np.ndarray, px: float, py: float, now: float
                       ) -> Tuple[np.ndarray, float]:
        """escape.escape_update for one robot: the new (5,) state and the sign s."""
        distance, timeout, duration = self._escape_scales
        ax, ay, since, until, count = state.tolist()
        dx = px - ax
        dy = py - ay
        if not since <= now:          # a new start (NaN) or the clock jumped back
            ax, ay, since, until = px, py, now, -math.inf
        elif dx * dx + dy * dy >= distance * distance:
            ax, ay, since = px, py, now
        if now - since >= timeout and until <= now:
            number = abs(count) + 1.0
            count = number if number % 2.0 == 1.0 else -number
            until = now + duration * abs(count)
            ax, ay, since = px, py, now
        sign = (1.0 if count > 0.0 else -1.0) if now < until else 0.0
        return np.array((ax, ay, since, until, count)), sign

    def _stall(self, history: np.ndarray, filled, remaining, px: float, py: float):
        """planner.stall_trigger and plan_cycle's history shift for one robot (Algorithm 1)."""
        window = self._window
        filled, remaining = int(filled), int(remaining)
        if filled >= window and remaining <= 0:
            back_x = px - float(history[0, 0])
            back_y = py - float(history[0, 1])
            if math.sqrt(back_x * back_x + back_y * back_y) < self._stall_distance:
                remaining = window
        shifted = np.empty((window, 2))
        shifted[:-1] = history[1:]
        shifted[-1] = (px, py)
        return (shifted, np.int64(min(filled + 1, window)), np.int64(max(remaining - 1, 0)),
                remaining > 0)


def _limit_slew(previous, speed: float, turn: float, dt: float,
                max_accel: Tuple[float, ...]) -> Tuple[float, float]:
    """planner.limit_slew for floats: previous + clip(command - previous, -a dt, a dt)."""
    prev_v, prev_w = float(previous[0]), float(previous[1])
    lim_v = max_accel[0] * dt if max_accel[0] > 0.0 else math.inf
    lim_w = max_accel[1] * dt if max_accel[1] > 0.0 else math.inf
    return (prev_v + min(max(speed - prev_v, -lim_v), lim_v),
            prev_w + min(max(turn - prev_w, -lim_w), lim_w))

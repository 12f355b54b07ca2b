"""
The passive-safety filter for B trials at once in numpy: the Monte-Carlo's kernel.

The rule (passive check, lanes, leave, wait outside, the bisection) is the one stated in
:mod:`ripf_nav.core.safety.passive_filter`; the node's twin is
:func:`ripf_nav.core.safety.filter_scalar_kernel.safety_filter`, and
``test/test_passive_filter.py`` holds the two to each other, decision for decision and bit
for bit.  Both evaluate the same float64 expressions in the same order (``sqrt(x*x + y*y)``,
never ``hypot``; numpy's and :mod:`math`'s sin and cos agree to the bit, which the test checks
on the way; numpy's ``arctan2`` does not everywhere (its AVX-512 loop differs from libm by an
ulp in 7 % of arguments), so the leave rule takes :func:`_atan2`, libm's, element by element).

For speed it evaluates only what can decide (each skip by a bound padded by 1e-9, so no
decision changes):

* the (trial, obstacle) pairs the passive check may meet at any speed tried (within twice
  the reach at ``max(v_m, v_max)`` plus the disc's largest radius and travel), gathered once;
* each bisection step only for the trials still bisecting;
* the lanes' crossing test (rule (a)) only for the trials whose reach at the command touches
  a lane: elsewhere the speed stays whatever the lanes say.

The module is over 400 lines because it is the one batched kernel of the filter: every rule
(passive check, lanes, leave, wait, bisection) over trials and (trial, obstacle) pairs, with
its numpy geometry, kept side by side.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Optional, Tuple

import numpy as np

from ripf_nav.core.safety.passive_filter import (BatchFilterResult, BRAKING, FREE,
                                                 lane_half_width, leave_turn_rate, Obstacles,
                                                 SafetyFilterParams, SAME_LANE_COS, SLOWED,
                                                 YIELDING)
from ripf_nav.core.safety.stopping import stopping_distance, stopping_time, StoppingParams

_PAD = 1e-9

#: libm's atan2 (:func:`math.atan2`) element by element: the scalar kernel's, bit for bit
_LIBM_ATAN2 = np.frompyfunc(math.atan2, 2, 1)


def _atan2(y, x):
    """Return ``atan2(y, x)`` of float64 arrays as :func:`math.atan2` gives it."""
    return _LIBM_ATAN2(y, x).astype(np.float64)


def _unit_interval(value):
    """Return ``value`` limited to [0, 1] (``np.clip``'s bits, without its overhead)."""
    return np.minimum(np.maximum(value, 0.0), 1.0)


def segment_distance(p0x, p0y, p1x, p1y, q0x, q0y, q1x, q1y):
    """
    Return the distance [m] between segments p0 p1 and q0 q1 (arrays, broadcast together).

    The closest points by the clamped parametric solution (Ericson, Real-Time Collision
    Detection, 5.1.9), points (squared length <= 1e-18) included.
    """
    d1x = p1x - p0x
    d1y = p1y - p0y
    d2x = q1x - q0x
    d2y = q1y - q0y
    rx = p0x - q0x
    ry = p0y - q0y
    a = d1x * d1x + d1y * d1y
    e = d2x * d2x + d2y * d2y
    f = d2x * rx + d2y * ry
    c = d1x * rx + d1y * ry
    b = d1x * d2x + d1y * d2y
    p_point = a <= 1e-18
    q_point = e <= 1e-18
    safe_a = np.where(p_point, 1.0, a)
    safe_e = np.where(q_point, 1.0, e)
    denom = a * e - b * b
    general = denom > 1e-18 * a * e
    s = np.where(general, _unit_interval((b * f - c * e) / np.where(general, denom, 1.0)),
                 0.0)
    t = (b * s + f) / safe_e
    s = np.where(t < 0.0, _unit_interval(-c / safe_a),
                 np.where(t > 1.0, _unit_interval((b - c) / safe_a), s))
    t = _unit_interval(t)
    s = np.where(p_point, 0.0, np.where(q_point, _unit_interval(-c / safe_a), s))
    t = np.where(q_point, 0.0, np.where(p_point, _unit_interval(f / safe_e), t))
    gx = rx + s * d1x - t * d2x
    gy = ry + s * d1y - t * d2y
    return np.sqrt(gx * gx + gy * gy)


def _hull(length, curvature, heading, x, y):
    """Return the arc's chord end (x, y) and its widening (``A`` of the rule)."""
    bend = curvature * length
    disc = np.abs(bend) > math.pi
    straight = np.abs(bend) < 1e-9
    half = bend / 2.0
    k = np.where(disc | straight, 1.0, curvature)
    chord = np.where(disc, 0.0, np.where(straight, length, 2.0 * np.sin(half) / k))
    widen = np.where(disc, length, np.where(straight, 0.0, (1.0 - np.cos(half)) / np.abs(k)))
    direction = heading + half
    return x + chord * np.cos(direction), y + chord * np.sin(direction), widen


def _arc_point(length, curvature, heading, x, y):
    """Return the point at arc length ``length`` on the arc of ``curvature`` from (x, y)."""
    bend = curvature * length
    straight = np.abs(bend) < 1e-9
    half = bend / 2.0
    chord = np.where(straight, length, 2.0 * np.sin(half) / np.where(straight, 1.0, curvature))
    direction = heading + half
    return x + chord * np.cos(direction), y + chord * np.sin(direction)


def _curvature(v, omega):
    big = v > 1e-9
    return np.where(big, omega / np.where(big, v, 1.0), 0.0)


class _Batch(NamedTuple):
    """One call's inputs, cleaned: (B,) per trial, (B, N) per obstacle."""

    px: np.ndarray
    py: np.ndarray
    theta: np.ndarray
    vm: np.ndarray
    tau: np.ndarray
    cx: np.ndarray
    cy: np.ndarray
    ux: np.ndarray
    uy: np.ndarray
    speed: np.ndarray
    base: np.ndarray       #: r + R
    g0: np.ndarray         #: sigma_scale sigma
    moving: np.ndarray
    valid: np.ndarray


class _Pairs(NamedTuple):
    """(trial, obstacle) pairs, flattened: ``b`` the trial, the rest the obstacle's fields."""

    b: np.ndarray
    cx: np.ndarray
    cy: np.ndarray
    ux: np.ndarray
    uy: np.ndarray
    speed: np.ndarray
    base: np.ndarray
    g0: np.ndarray
    moving: np.ndarray


def _gather(z: _Batch, mask) -> Tuple[_Pairs, np.ndarray]:
    b, n = np.nonzero(mask)
    return _Pairs(b, z.cx[b, n], z.cy[b, n], z.ux[b, n], z.uy[b, n], z.speed[b, n], z.base[b, n],
                  z.g0[b, n], z.moving[b, n]), n


def _reach(v, w, z: _Batch, stopping):
    s = np.maximum(np.maximum(z.vm, v), 0.0)
    reach = s * z.tau + stopping_distance(s, stopping)
    rest = z.tau + stopping_time(s, stopping)
    ex, ey, widen = _hull(reach, _curvature(v, w), z.theta, z.px, z.py)
    return ex, ey, widen, rest


def _fails(hits, b, size):
    return np.bincount(b[hits], minlength=size) > 0


def _passive_fails(v, w, rows, z: _Batch, near: _Pairs, stopping, params: SafetyFilterParams):
    """Return where ``P(v)`` fails, for the trials ``rows`` (B,) bool (False elsewhere)."""
    ex, ey, widen, rest = _reach(v, w, z, stopping)
    pick = rows[near.b]
    b = near.b[pick]
    count = params.intervals
    t = rest[b][:, None] * np.arange(count + 1) / count                    # (P, K+1)
    ox = near.cx[pick][:, None] + near.ux[pick][:, None] * t
    oy = near.cy[pick][:, None] + near.uy[pick][:, None] * t
    later = t[:, 1:]
    ha = 0.5 * params.person_max_accel
    growth = near.g0[pick][:, None] + np.where(near.moving[pick][:, None], ha * later * later,
                                               0.0)
    radius = near.base[pick][:, None] + growth + widen[b][:, None]
    distance = segment_distance(z.px[b][:, None], z.py[b][:, None], ex[b][:, None],
                                ey[b][:, None], ox[:, :-1], oy[:, :-1], ox[:, 1:], oy[:, 1:])
    return _fails((distance <= radius).any(axis=1), b, v.size)


def _lanes_fail(v, w, rows, z: _Batch, lanes, stopping):
    """Return where ``Y(v)`` fails (the reach enters a waiting lane), for the trials ``rows``."""
    b, cx, cy, lx, ly, rho = lanes
    ex, ey, widen, _ = _reach(v, w, z, stopping)
    pick = rows[b]
    b = b[pick]
    distance = segment_distance(z.px[b], z.py[b], ex[b], ey[b], cx[pick], cy[pick], lx[pick],
                                ly[pick])
    return _fails(distance <= rho[pick] + widen[b], b, v.size)


def _stacked(z: _Batch, *pairs):
    """
    Return ``z`` and each pair list three times over: trial ``b`` is also ``b + B``, ``b + 2B``.

    A check of three speeds per trial is then one call (:func:`_largest`); every element is
    computed from the same values as for one speed, so each copy decides alike.
    """
    size = z.px.size
    out = [_Batch(*(np.concatenate([f, f, f]) for f in z))]
    for each in pairs:
        b = each[0]
        fields = [np.concatenate([b, b + size, b + 2 * size])]
        fields += [np.concatenate([f, f, f]) for f in each[1:]]
        out.append(each._make(fields) if isinstance(each, _Pairs) else tuple(fields))
    return out


def _largest(fails, top, vm, steps, threefold=None):
    """
    Return the largest admissible speed under a check (the rule) and its kind.

    ``threefold()`` (optional) gives the check of three stacked speeds per trial
    (:func:`_stacked`): two halvings are then one call, the middle and both middles that
    may follow it, with the halvings' own expressions (the same bits, fewer numpy calls).
    """
    moving = top > 0.0
    ok_top = moving & ~fails(top, moving)
    low = np.minimum(np.maximum(vm, 0.0), top)
    tried = moving & ~ok_top & (low < top)
    search = tried & ~fails(low, tried)
    lo, hi = low, top
    if search.any():
        done, size = 0, top.size
        check = threefold() if threefold is not None and steps >= 2 else None
        rows = np.concatenate([search, search, search]) if check is not None else None
        while check is not None and steps - done >= 2:
            middle = 0.5 * (lo + hi)
            below, above = 0.5 * (lo + middle), 0.5 * (middle + hi)
            bad = check(np.concatenate([middle, below, above]), rows)
            first = bad[:size]
            lo = np.where(search & ~first, middle, lo)
            hi = np.where(search & first, middle, hi)
            middle = np.where(first, below, above)      # the next halving's middle
            second = np.where(first, bad[size:2 * size], bad[2 * size:])
            lo = np.where(search & ~second, middle, lo)
            hi = np.where(search & second, middle, hi)
            done += 2
        for _ in range(steps - done):
            middle = 0.5 * (lo + hi)
            bad = fails(middle, search)
            lo = np.where(search & ~bad, middle, lo)
            hi = np.where(search & bad, middle, hi)
    slowed = search & (lo > 0.0)
    speed = np.where(ok_top, top, np.where(slowed, lo, 0.0))
    kind = np.where(~moving | ok_top, FREE, np.where(slowed, SLOWED, BRAKING))
    return speed, kind


def _leave(z: _Batch, inside, arrival, rho, v_max, w_max, gain, bias, kept):
    """Return each trial's leave command (b) from its earliest-arrival lane; whose; leaving."""
    first = np.argmin(np.where(inside, arrival, math.inf), axis=1)[:, None]

    def pick(a):
        return np.take_along_axis(a, first, axis=1)[:, 0]

    speed = pick(np.where(inside, z.speed, 1.0))
    ex, ey = pick(z.ux) / speed, pick(z.uy) / speed
    across = (z.px - pick(z.cx)) * -ey + (z.py - pick(z.cy)) * ex
    rho = pick(rho)
    left_off = _atan2(ex, -ey) - z.theta
    right_off = _atan2(-ex, ey) - z.theta
    left_turn = np.abs(_atan2(np.sin(left_off), np.cos(left_off)))
    right_turn = np.abs(_atan2(np.sin(right_off), np.cos(right_off)))
    along = np.abs(ex * np.cos(z.theta) + ey * np.sin(z.theta))
    if kept is not None:        # the bias's weight when it began to leave this lane
        along = np.where(ex * kept[:, 0] + ey * kept[:, 1] >= SAME_LANE_COS, kept[:, 2], along)
    left = (left_turn * v_max + (rho - across) * w_max
            <= right_turn * v_max + (rho + across) * w_max + bias * along * v_max * w_max)
    off = np.where(left, left_off, right_off)
    cos_off = np.cos(off)
    error = _atan2(np.sin(off), cos_off)
    leaving = np.c_[ex, ey, along]
    return (v_max * np.maximum(0.0, cos_off), np.clip(gain * error, -w_max, w_max), first[:, 0],
            leaving)


def _meets(v, w, z: _Batch, lane: _Pairs, rho, stopping, params: SafetyFilterParams):
    """Return whether each lane pair's trial, driving (v, w) for H, meets its person's zone."""
    horizon, count = params.yield_horizon, params.yield_intervals
    b = lane.b
    rest = (z.tau + stopping_time(np.maximum(np.maximum(z.vm, v), 0.0), stopping))[b]
    v, curvature = v[b], _curvature(v, w)[b]
    times = horizon * np.arange(count + 1) / count                           # (M+1,)
    qx, qy = _arc_point(v[:, None] * times, curvature[:, None], z.theta[b][:, None],
                        z.px[b][:, None], z.py[b][:, None])                  # (L, M+1)
    piece = v * horizon / count
    bend = curvature * piece
    disc = np.abs(bend) > math.pi
    straight = np.abs(bend) < 1e-9
    k = np.where(disc | straight, 1.0, curvature)
    widen = np.where(disc, piece, np.where(straight, 0.0, (1.0 - np.cos(bend / 2.0)) / np.abs(k)))
    endx = np.where(disc[:, None], qx[:, :-1], qx[:, 1:])
    endy = np.where(disc[:, None], qy[:, :-1], qy[:, 1:])
    early = times[:-1]
    late = times[1:] + rest[:, None]                                         # (L, M)
    distance = segment_distance(qx[:, :-1], qy[:, :-1], endx, endy,
                                lane.cx[:, None] + lane.ux[:, None] * early,
                                lane.cy[:, None] + lane.uy[:, None] * early,
                                lane.cx[:, None] + lane.ux[:, None] * late,
                                lane.cy[:, None] + lane.uy[:, None] * late)
    ha = 0.5 * params.person_max_accel
    limit = rho + ha * rest * rest + widen
    return (distance <= limit[:, None]).any(axis=1)


def _clean(poses, measured_v, latency, period, obstacles, valid, robot_radius, params, size):
    """Return (_Batch, finite (B,)): inputs as float arrays, bad entries made harmless."""
    def trial(a):
        return np.broadcast_to(np.asarray(a, float), (size,))
    poses = np.asarray(poses, float).reshape(size, 3)
    vm, latency, period = trial(measured_v), trial(latency), trial(period)
    centres = np.asarray(obstacles.centres, float).reshape(size, -1, 2)
    count = centres.shape[1]
    shape = (size, count)
    radii = np.asarray(obstacles.radii, float).reshape(shape)
    velocities = np.asarray(obstacles.velocities, float).reshape(size, count, 2)
    std = np.asarray(obstacles.position_std, float).reshape(shape)
    moving = np.asarray(obstacles.moving, bool).reshape(shape)
    valid = (np.ones(shape, bool) if valid is None
             else np.broadcast_to(np.asarray(valid, bool), shape))
    good = np.isfinite(centres).all(axis=2) & np.isfinite(radii) & np.isfinite(std)
    finite = (np.isfinite(poses).all(axis=1) & np.isfinite(vm) & np.isfinite(latency)
              & np.isfinite(period) & (good | ~valid).all(axis=1))
    valid = valid & good
    with np.errstate(invalid='ignore', over='ignore'):
        speed = np.sqrt(velocities[..., 0] * velocities[..., 0]
                        + velocities[..., 1] * velocities[..., 1])
    bad = ~(speed <= params.max_track_speed) | ~valid
    keep = ~bad

    def zero(a):
        return np.where(keep, a, 0.0)
    poses = np.where(finite[:, None], poses, 0.0)
    return _Batch(poses[:, 0], poses[:, 1], poses[:, 2], np.where(finite, vm, 0.0),
                  np.where(finite, latency + period, 0.0), np.where(valid, centres[..., 0], 0.0),
                  np.where(valid, centres[..., 1], 0.0), zero(velocities[..., 0]),
                  zero(velocities[..., 1]), zero(speed),
                  np.where(valid, radii, 0.0) + robot_radius,
                  params.sigma_scale * np.where(valid, std, 0.0),
                  (moving | bad) & valid, valid), finite


def _near(z: _Batch, v_max, stopping, params: SafetyFilterParams, left
          ) -> Tuple[_Pairs, np.ndarray]:
    """
    Return the pairs the passive check may meet at any speed tried (<= max(v_m, v_max)).

    ``left`` (B,) int: the obstacle whose lane the trial leaves (rule (b)), -1 for none; that
    pair is checked with her nominal prediction (``moving`` cleared: no acceleration growth)
    and marked in the mask returned with the pairs (rule (c) checks the others without her).
    """
    fastest = np.maximum(np.maximum(z.vm, v_max), 0.0)
    reach = 2.0 * (fastest * z.tau + stopping_distance(fastest, stopping))
    rest = z.tau + stopping_time(fastest, stopping)
    late = 0.5 * params.person_max_accel * rest * rest
    bound = ((reach[:, None] + z.base + z.g0 + np.where(z.moving, late[:, None], 0.0)
              + z.speed * rest[:, None]) * (1.0 + _PAD) + _PAD)
    dx, dy = z.px[:, None] - z.cx, z.py[:, None] - z.cy
    near, n = _gather(z, z.valid & (dx * dx + dy * dy <= bound * bound))
    her = n == left[near.b]
    return near._replace(moving=near.moving & ~her), her


def _escapes(z: _Batch, left, v_max, margin):
    """Return where the robot gets its body out of her nominal path in time: rule (c)."""
    rows = np.arange(left.size)
    who = np.maximum(left, 0)
    cx, cy, ux, uy = z.cx[rows, who], z.cy[rows, who], z.ux[rows, who], z.uy[rows, who]
    speed = np.sqrt(ux * ux + uy * uy)
    ok = (left >= 0) & (z.vm > 0.0) & (speed > 0.0)
    speed = np.where(ok, speed, 1.0)
    ex = ux / speed
    ey = uy / speed
    dx = z.px - cx
    dy = z.py - cy
    across = dx * -ey + dy * ex
    ahead = dx * ex + dy * ey
    hx = np.cos(z.theta)
    hy = np.sin(z.theta)
    rate = hx * -ey + hy * ex
    toward = hx * ex + hy * ey
    ok &= ~(rate * across < 0.0) & ~(np.abs(rate) < 0.5)
    reach = z.base[rows, who] + z.g0[rows, who]
    off = np.abs(across)
    gap = ahead - np.sqrt(np.maximum(reach * reach - across * across, 0.0))
    arrival = gap / (speed + np.maximum(z.vm, v_max) * np.maximum(0.0, -toward))
    exit_rate = np.where(ok, z.vm * np.abs(rate), 1.0)
    in_time = z.tau + (reach - off) / exit_rate + margin <= arrival
    return ok & ((off >= reach) | ((gap > 0.0) & in_time))


def _yield(vc, wc, run, z: _Batch, limits, stopping, params: SafetyFilterParams, kept):
    """
    Apply rules (b) and (a): the command after leaving and waiting, who yielded, whose lane.

    Whose lane: (B,) the index of the obstacle whose lane each trial leaves, -1 for none; and
    (B, 3) the lane it leaves and the bias weight (``FilterResult.leaving``).
    """
    horizon = params.yield_horizon
    size = vc.size
    sweep = (z.moving & (z.speed > 0.0) & (z.speed >= params.yield_min_speed) & run[:, None])
    lane, n = _gather(z, sweep)
    yielded = np.zeros(size, bool)
    left = np.full(size, -1)
    leaving = np.zeros((size, 3))
    if lane.b.size == 0:
        return vc, wc, yielded, left, leaving
    b = lane.b
    rho = lane_half_width(lane.base, lane.g0, params)
    lx, ly = lane.cx + lane.ux * horizon, lane.cy + lane.uy * horizon
    px, py = z.px[b], z.py[b]
    inside = segment_distance(px, py, px, py, lane.cx, lane.cy, lx, ly) <= rho
    if inside.any():
        dx, dy = px - lane.cx, py - lane.cy
        uu = lane.ux * lane.ux + lane.uy * lane.uy
        dd = dx * dx + dy * dy
        rr = rho * rho
        du = dx * lane.ux + dy * lane.uy
        root = np.sqrt(np.maximum(du * du - uu * (dd - rr), 0.0))
        arrival = np.where(dd <= rr, 0.0, (du - root) / uu)
        full_inside = np.zeros(sweep.shape, bool)
        full_inside[b, n] = inside
        full_arrival = np.full(sweep.shape, math.inf)
        full_arrival[b, n] = arrival
        full_rho = np.zeros(sweep.shape)
        full_rho[b, n] = rho
        inside_any = full_inside.any(axis=1)
        v_leave, w_leave, first, leaves = _leave(
            z, full_inside, full_arrival, full_rho, limits[0],
            leave_turn_rate(limits[1], params),
            params.yield_turn_gain, params.yield_pass_bias,
            kept if params.yield_keep_bias else None)
        left = np.where(inside_any, first, -1)
        leaving = np.where(inside_any[:, None], leaves, 0.0)
        vc = np.where(inside_any, v_leave, vc)
        wc = np.where(inside_any, w_leave, wc)
        yielded = inside_any
    # (a): only a trial whose reach at vc touches a lane it cannot cross waits
    outside = ~inside & (vc[b] > 0.0)
    ex, ey, widen, _ = _reach(vc, wc, z, stopping)
    touched = outside & (segment_distance(px, py, ex[b], ey[b], lane.cx, lane.cy, lx, ly)
                         <= rho + widen[b])
    candidate = _fails(touched, b, size)[b] & outside
    if not candidate.any():
        return vc, wc, yielded, left, leaving
    meets = np.zeros(b.size, bool)
    meets[candidate] = _meets(vc, wc, z, _Pairs(*(f[candidate] for f in lane)), rho[candidate],
                              stopping, params)
    waits = _fails(meets & touched, b, size)
    waiting = meets & waits[b]
    lanes = (b[waiting], lane.cx[waiting], lane.cy[waiting], lx[waiting], ly[waiting],
             rho[waiting])

    def fails(v, rows):
        return _lanes_fail(v, wc, rows, z, lanes, stopping)

    def threefold():
        z3, lanes3 = _stacked(z, lanes)
        wc3 = np.concatenate([wc, wc, wc])
        return lambda v, rows: _lanes_fail(v, wc3, rows, z3, lanes3, stopping)
    wait, _ = _largest(fails, vc, z.vm, params.bisection_steps, threefold)
    yielded = yielded | (waits & (wait < vc))
    return np.where(waits, wait, vc), wc, yielded, left, leaving


def safety_filter_batch(commands, poses, measured_v, latency, period, obstacles: Obstacles,
                        valid: Optional[np.ndarray], robot_radius: float,
                        limits: Tuple[float, float], stopping: StoppingParams,
                        params: SafetyFilterParams, hold=None, kept=None) -> BatchFilterResult:
    """
    Filter B trials' commands at once (the rule of :mod:`~ripf_nav.core.safety.passive_filter`).

    Parameters
    ----------
    commands
        (B, 2) incoming (v [m/s], omega [rad/s]).
    poses
        (B, 3) measured x, y [m], yaw [rad] of the axle midpoint.
    measured_v, latency, period
        (B,) or scalars: forward speed from the pose stream [m/s], pose age plus scan age
        [s], the control period [s].
    obstacles, valid
        :class:`~ripf_nav.core.safety.passive_filter.Obstacles` with fields (B, N, 2) and
        (B, N); ``valid`` (B, N) bool marks the real entries (None: all); invalid entries may
        hold anything, NaN included.
    robot_radius, limits
        The robot's disc [m]; (v_max [m/s], omega_max [rad/s]).
    stopping, params
        The stopping model and the filter's parameters.
    hold
        (B,) bool or None: the session holds zero (the output is zero).
    kept
        (B, 3) or None: the ``leaving`` of the result of the cycle before (``yield_keep_bias``).

    Returns
    -------
    BatchFilterResult
        (B,) arrays; equal to :func:`~ripf_nav.core.safety.filter_scalar_kernel.safety_filter`
        trial by trial.

    """
    commands = np.asarray(commands, float).reshape(-1, 2)
    size = commands.shape[0]
    v_max, w_max = float(limits[0]), float(limits[1])
    hold = (np.zeros(size, bool) if hold is None
            else np.broadcast_to(np.asarray(hold, bool), (size,)))
    z, finite = _clean(poses, measured_v, latency, period, obstacles, valid, robot_radius,
                       params, size)
    v_in, w_in = commands[:, 0], commands[:, 1]
    finite &= (np.isfinite(v_in) & np.isfinite(w_in)
               & (math.isfinite(v_max) and math.isfinite(w_max)))
    run = finite & ~hold
    v_in = np.where(np.isfinite(v_in), v_in, 0.0)
    vc = np.minimum(np.where(run, v_in, 0.0), v_max)
    wc = np.clip(np.where(run, w_in, 0.0), -w_max, w_max)
    yielded, left, leaving = np.zeros(size, bool), np.full(size, -1), np.zeros((size, 3))
    kept = None if kept is None else np.asarray(kept, float).reshape(size, 3)
    if params.yield_horizon > 0.0 and z.cx.shape[1]:
        vc, wc, yielded, left, leaving = _yield(vc, wc, run, z, (v_max, w_max), stopping,
                                                params, kept)
    near, her = _near(z, v_max, stopping, params, left)

    def passive(pairs):
        def fails(v, rows):
            return _passive_fails(v, wc, rows, z, pairs, stopping, params)

        def threefold():
            z3, pairs3 = _stacked(z, pairs)
            wc3 = np.concatenate([wc, wc, wc])
            return lambda v, rows: _passive_fails(v, wc3, rows, z3, pairs3, stopping, params)
        return fails, threefold
    fails, threefold = passive(near)
    v, kind = _largest(fails, vc, z.vm, params.bisection_steps, threefold)
    retry = (left >= 0) & (v <= 0.0) & (vc > 0.0) & run
    if params.yield_leave_nominal and retry.any():
        # every walking person's nominal motion (a track not believed keeps its growth)
        calm = near._replace(moving=near.moving & (near.ux == 0.0) & (near.uy == 0.0))
        nominal_fails, nominal_threefold = passive(calm)
        v = np.where(retry, _largest(nominal_fails, np.where(retry, vc, 0.0), z.vm,
                                     params.bisection_steps, nominal_threefold)[0], v)
    escape = retry & (v <= 0.0)          # still stopped after the retry
    if params.yield_escape > 0.0 and escape.any():
        # (c): out of her nominal path before she comes, the others passive-safe at vc
        escape &= _escapes(z, left, v_max, params.yield_escape)
        others = _Pairs(*(f[~her] for f in near))
        escape &= ~_passive_fails(vc, wc, escape, z, others, stopping, params)
        v = np.where(escape, vc, v)
    state = np.where(yielded, YIELDING, kind)
    state = np.where(run, state, np.where(hold, FREE, BRAKING))
    v = np.where(run, v, 0.0)
    limited = np.where(hold, 0.0, np.maximum(v_in, 0.0) - v)
    return BatchFilterResult(v, np.where(run, wc, 0.0), state.astype(np.int8), limited,
                             leaving)

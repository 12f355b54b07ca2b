"""
The passive-safety filter for one robot in float math: the node's kernel.

The rule (passive check, lanes, leave, wait outside, the bisection) is the one stated in
:mod:`ripf_nav.core.safety.passive_filter`, whose batched numpy kernel
:func:`~ripf_nav.core.safety.filter_batched_kernel.safety_filter_batch` this one twins for a
single robot at a fraction of its cost (at one trial the numpy calls are almost all call
overhead), as :mod:`ripf_nav.core.planning.scalar_kernel` twins the planner's batched kernel.
Every expression the decisions rest on is the batched kernel's, in the same order, so the two
decide alike and bisect to the same speeds (``test/test_passive_filter.py``).

:class:`SafetyFilter` prepares each obstacle set once (static discs sorted by x, tracks with
their lanes), and skips, per call, only checks that a bound padded by ``1e-9`` (relative and
absolute) shows cannot fail, so no skip changes a decision:

* a disc farther from the robot than twice the reach at the fastest speed tried (``v_max``
  when there are lanes, else the command) plus its largest radius and travel over the longest
  rest time is out of every passive check (static discs: a band search in x first, made
  only for a speed that the tracks and moving discs admit: the check is their conjunction);
* a disc with zero velocity is one point for every interval: only the last, largest radius is
  checked (inlined, the same bits); a moving one against all of ``[0, T]`` at its largest
  radius first, then part by part from the last; the disc that failed last is tried first;
* a lane farther than its radius from the robot (across its line, or beyond its ends) holds
  no robot; the crossing test runs only if the reach at the command touches a lane, and then
  first against a convex bound in time, then the drive's whole hull, then piece by piece
  (computed once, from the piece nearest the bound's critical time).

The module is over 400 lines because it is the one scalar kernel of the filter, the float twin
of every rule of the batched one with the skips that make it fast enough for the node, kept
side by side; its float geometry is in :mod:`ripf_nav.core.safety.filter_scalar_geometry`.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
import math
from operator import itemgetter
from typing import List, NamedTuple, Optional, Tuple, Union

from ripf_nav.core.safety.filter_scalar_geometry import (arc_hull as _hull,
                                                         arc_point as _arc_point, escapes,
                                                         lane_arrival, segment_distance,
                                                         stop_floats)
from ripf_nav.core.safety.passive_filter import (FilterResult, leave_turn_rate, NOT_LEAVING,
                                                 Obstacles, SAFETY_STATES, SafetyFilterParams,
                                                 SAME_LANE_COS)
from ripf_nav.core.safety.stopping import StoppingParams

_PAD = 1e-9
_PI = math.pi
_sin, _cos, _sqrt, _atan2 = math.sin, math.cos, math.sqrt, math.atan2
FREE, SLOWED, BRAKING, YIELDING = SAFETY_STATES
_FIRST = itemgetter(0)


def _reach(v, w, x, y, theta, vm, tau, stopping, memo=None):
    """(chord end x, y, widening, rest time) of speed ``v``; ``memo`` keeps them per call."""
    if memo is not None:
        found = memo.get((v, w))
        if found is not None:
            return found
    s = max(max(vm, v), 0.0)
    distance, time = stop_floats(s, stopping)
    curvature = w / v if v > 1e-9 else 0.0
    ex, ey, widen = _hull(s * tau + distance, curvature, theta, x, y)
    found = (ex, ey, widen, tau + time)
    if memo is not None:
        memo[(v, w)] = found
    return found


def _passive_ok(v, w, x, y, theta, vm, tau, near, count, ha, stopping, memo=None) -> bool:
    """
    Return ``P(v)`` over the obstacles that may come near.

    ``near`` holds ``(cx, cy, ux, uy, r + R, sigma_scale sigma, moving)``; the one that fails
    is moved to the front (the next speed tried meets it first; the order decides nothing).
    """
    found = memo.get((v, w)) if memo is not None else None      # a hit without a call
    ex, ey, widen, rest = found or _reach(v, w, x, y, theta, vm, tau, stopping, memo)
    last = rest * count / count
    late = ha * last * last
    d1x = ex - x
    d1y = ey - y
    a = d1x * d1x + d1y * d1y
    point = a <= 1e-18
    for item in near:
        cx, cy, ux, uy, base, g0, moving = item
        if ux == 0.0 and uy == 0.0:        # segment_distance to a point, inlined (same bits)
            rx = x - cx
            ry = y - cy
            if point:
                gx, gy = rx, ry
            else:
                t = -(d1x * rx + d1y * ry) / a
                t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
                gx = rx + t * d1x
                gy = ry + t * d1y
            if _sqrt(gx * gx + gy * gy) > base + (g0 + (late if moving else 0.0)) + widen:
                continue
        else:
            growth = g0 + (late if moving else 0.0)
            if (item is not near[0]            # the last failure: straight to the exact test
                    and segment_distance(x, y, ex, ey, cx, cy, cx + ux * last, cy + uy * last)
                    > base + growth + widen + _PAD):
                continue
            for k in range(count, 0, -1):      # the last part has the largest disc
                t0 = rest * (k - 1) / count
                t1 = rest * k / count
                growth = g0 + (ha * t1 * t1 if moving else 0.0)
                if segment_distance(x, y, ex, ey, cx + ux * t0, cy + uy * t0, cx + ux * t1,
                                    cy + uy * t1) <= base + growth + widen:
                    break
            else:
                continue
        if near[0] is not item:
            near.remove(item)
            near.insert(0, item)
        return False
    return True


def _static_band(prepared, x, y, band, reach_padded) -> List[tuple]:
    """Return the static discs that may come near (a band search in x, then the distance)."""
    xs, near = prepared.xs, []
    for cx, cy, extent, item in prepared.statics[bisect_left(xs, x - band):
                                                 bisect_right(xs, x + band)]:
        dx = x - cx
        dy = y - cy
        bound = reach_padded + extent
        if dx * dx + dy * dy <= bound * bound:
            near.append(item)
    return near


def _out_of_lanes(v, w, x, y, theta, vm, tau, lanes, stopping, memo) -> bool:
    ex, ey, widen, _ = _reach(v, w, x, y, theta, vm, tau, stopping, memo)
    for cx, cy, lx, ly, rho in lanes:
        if segment_distance(x, y, ex, ey, cx, cy, lx, ly) <= rho + widen:
            return False
    return True


def _largest(check, top: float, vm: float, steps: int) -> Tuple[float, str]:
    """Return the largest admissible speed under ``check`` (the rule) and its kind."""
    if top <= 0.0:
        return 0.0, FREE
    if check(top):
        return top, FREE
    low = min(max(vm, 0.0), top)
    if low < top and check(low):
        high = top
        for _ in range(steps):
            middle = 0.5 * (low + high)
            if check(middle):
                low = middle
            else:
                high = middle
        if low > 0.0:
            return low, SLOWED
    return 0.0, BRAKING


def _pieces_widen(v, w, horizon, count) -> Tuple[float, float, bool, float]:
    """(curvature, piece length, piece held as a disc, piece widening) of rule (a)."""
    curvature = w / v if v > 1e-9 else 0.0
    piece = v * horizon / count
    bend = curvature * piece
    disc = bend > _PI or bend < -_PI
    if disc:
        widen = piece
    elif -1e-9 < bend < 1e-9:
        widen = 0.0
    else:
        widen = (1.0 - _cos(bend / 2.0)) / abs(curvature)
    return curvature, piece, disc, widen


def _piece(i, v, x, y, theta, horizon, count, curvature, disc):
    """Piece ``i`` of the drive: (q_i, its end, t_i, t_i+1, bounding-circle centre, radius)."""
    t0 = horizon * i / count
    t1 = horizon * (i + 1) / count
    if i == 0:
        q0x, q0y = x, y
    else:
        q0x, q0y = _arc_point(v * t0, curvature, theta, x, y)
    ex, ey = (q0x, q0y) if disc else _arc_point(v * t1, curvature, theta, x, y)
    hx, hy = 0.5 * (ex - q0x), 0.5 * (ey - q0y)
    return q0x, q0y, ex, ey, t0, t1, q0x + hx, q0y + hy, _sqrt(hx * hx + hy * hy)


def _leave(x, y, theta, lane, v_max, w_max, gain, bias, kept
           ) -> Tuple[float, float, Tuple[float, float, float]]:
    cx, cy, ux, uy, speed, rho = lane[:6]
    ex, ey = ux / speed, uy / speed
    across = (x - cx) * -ey + (y - cy) * ex
    left_off = _atan2(ex, -ey) - theta
    right_off = _atan2(-ex, ey) - theta
    left_turn = abs(_atan2(_sin(left_off), _cos(left_off)))
    right_turn = abs(_atan2(_sin(right_off), _cos(right_off)))
    if kept is not None and ex * kept[0] + ey * kept[1] >= SAME_LANE_COS:
        along = kept[2]          # the bias's weight when it began to leave this lane
    else:
        along = abs(ex * _cos(theta) + ey * _sin(theta))
    left = (left_turn * v_max + (rho - across) * w_max
            <= right_turn * v_max + (rho + across) * w_max + bias * along * v_max * w_max)
    off = left_off if left else right_off
    cos_off = _cos(off)
    turn = gain * _atan2(_sin(off), cos_off)
    return v_max * max(0.0, cos_off), min(max(turn, -w_max), w_max), (ex, ey, along)


class _Prepared(NamedTuple):
    """One obstacle set, prepared: static discs sorted by x, the others in index order."""

    finite: bool
    xs: List[float]            #: the static discs' centre x, sorted
    statics: List[tuple]       #: (cx, cy, (r + R + sigma_scale sigma) padded, item), as xs;
    #:                            item: (cx, cy, 0, 0, r + R, sigma_scale sigma, False)
    extent: float              #: the largest r + R + sigma_scale sigma of a static disc
    others: List[tuple]        #: (cx, cy, ux, uy, (r + R + sigma_scale sigma) padded, speed,
    #:                            moving, lane, item) of the tracks and moving discs; item:
    #:                            (cx, cy, ux, uy, r + R, sigma_scale sigma, moving); lane:
    #:                            None or (cx, cy, ux, uy, speed, rho, lx, ly, speed^2 times
    #:                            the horizon padded); then rho speed padded, that bound,
    #:                            its square, the highest d.u inside (zeros: no lane)
    lanes: bool                #: some lane exists


def _prepare(obstacles: Obstacles, robot_radius: float, params: SafetyFilterParams
             ) -> _Prepared:
    radii = obstacles.radii.tolist()
    std = obstacles.position_std.tolist()
    flat = obstacles.centres.ravel().tolist()
    isfinite = math.isfinite
    if not (isfinite(sum(radii) + sum(std) + sum(flat))
            or all(map(isfinite, radii + std + flat))):
        return _Prepared(False, [], [], 0.0, [], False)
    velocities = obstacles.velocities.ravel().tolist()
    moving = obstacles.moving.tolist()
    scale, believed = params.sigma_scale, params.max_track_speed
    horizon, margin, slowest = params.yield_horizon, params.yield_margin, params.yield_min_speed
    spread = params.yield_min_spread
    statics, others, lanes, extent = [], [], False, -math.inf
    for cx, cy, ux, uy, r, sigma, m in zip(flat[0::2], flat[1::2], velocities[0::2],
                                           velocities[1::2], radii, std, moving):
        base = r + robot_radius
        g0 = scale * sigma
        reach_r = base + g0
        speed = 0.0 if ux == 0.0 and uy == 0.0 else _sqrt(ux * ux + uy * uy)
        if not speed <= believed:
            ux = uy = speed = 0.0
            m = True
        if ux == 0.0 and uy == 0.0 and not m:
            statics.append((cx, cy, reach_r * (1.0 + _PAD), (cx, cy, 0.0, 0.0, base, g0, False)))
            if reach_r > extent:
                extent = reach_r
            continue
        lane, bounds = None, (0.0, 0.0, 0.0, 0.0)
        if horizon > 0.0 and m and speed > 0.0 and speed >= slowest:
            rho = base + (g0 if g0 > spread else spread) + margin    # lane_half_width
            reach = rho * speed * (1.0 + _PAD) + _PAD
            end = speed * speed * (horizon * (1.0 + _PAD))
            lane = (cx, cy, ux, uy, speed, rho, cx + ux * horizon, cy + uy * horizon, end)
            lanes, bounds = True, (reach, end, reach * reach,
                                   speed * speed * horizon * (1.0 + _PAD) + reach)
        others.append((cx, cy, ux, uy, reach_r * (1.0 + _PAD), speed, m, lane,
                       (cx, cy, ux, uy, base, g0, m)) + bounds)
    statics.sort(key=_FIRST)
    return _Prepared(True, [row[0] for row in statics], statics,
                     extent if statics else 0.0, others, lanes)


class SafetyFilter:
    """
    One robot's safety filter: ``SafetyFilter()(...)`` is :func:`safety_filter`.

    The instance keeps the obstacles prepared for the last obstacle set (compared by
    content, so an array changed in place is noticed; with the robot radius and the
    parameters), and the obstacle that last failed the passive check, which is checked
    first next time (the order decides nothing).  The node keeps one per session: obstacle
    sets change with the scans and tracks, poses come faster.
    """

    def __init__(self) -> None:
        """Start with nothing prepared."""
        self._key: Optional[tuple] = None
        self._params: Optional[SafetyFilterParams] = None
        self._prepared: Optional[_Prepared] = None
        self._hint: Optional[tuple] = None

    def prepared(self, obstacles: Obstacles, robot_radius: float,
                 params: SafetyFilterParams) -> _Prepared:
        """Return the prepared obstacle set (from the cache when unchanged)."""
        key = (obstacles.centres.tobytes(), obstacles.radii.tobytes(),
               obstacles.velocities.tobytes(), obstacles.position_std.tobytes(),
               obstacles.moving.tobytes(), robot_radius)
        if key != self._key or (params is not self._params and params != self._params):
            self._prepared = _prepare(obstacles, float(robot_radius), params)
            self._key, self._params, self._hint = key, params, None
        return self._prepared

    def __call__(self, command: Tuple[float, float], pose: Tuple[float, float, float],
                 measured_v: float, latency: float, period: float, obstacles: Obstacles,
                 robot_radius: float, limits: Tuple[float, float], stopping: StoppingParams,
                 params: SafetyFilterParams, hold: bool = False,
                 kept: Tuple[float, float, float] = NOT_LEAVING) -> FilterResult:
        """Filter one command; the arguments are :func:`safety_filter`'s."""
        if hold:
            return FilterResult(0.0, 0.0, FREE, 0.0)
        v_in, w_in = float(command[0]), float(command[1])
        x, y, theta = float(pose[0]), float(pose[1]), float(pose[2])
        vm, tau = float(measured_v), float(latency) + float(period)
        v_max, w_max = float(limits[0]), float(limits[1])
        isfinite = math.isfinite
        prepared = self.prepared(obstacles, robot_radius, params)
        # a finite sum has finite terms (an overflowing one is looked at term by term)
        if not ((isfinite(v_in + w_in + x + y + theta + vm + tau + v_max + w_max)
                 or all(map(isfinite, (v_in, w_in, x, y, theta, vm, v_max, w_max))))
                and isfinite(float(latency)) and isfinite(float(period)) and prepared.finite):
            return FilterResult(0.0, 0.0, BRAKING, max(v_in, 0.0) if isfinite(v_in) else 0.0)
        vc = min(v_in, v_max)
        wc = min(max(w_in, -w_max), w_max)
        memo = {}
        # the obstacles the passive check may meet at any speed tried: <= v_max when there
        # are lanes, else <= vc (reach, chord + widening <= 2 D, and rest time grow with it)
        ha = 0.5 * params.person_max_accel
        fastest = max(max(vm, v_max if prepared.lanes else vc), 0.0)
        distance, time = stop_floats(fastest, stopping)
        reach = 2.0 * (fastest * tau + distance)
        rest = tau + time
        late = ha * rest * rest
        reach_band = (reach + prepared.extent) * (1.0 + _PAD) + _PAD
        near = []       # the tracks and moving discs near; the static band when first needed
        # the bounds below are padded by 1e-9 (relative and absolute): far above rounding
        reach_padded = reach * (1.0 + _PAD) + _PAD
        append = near.append
        lanes, seen, inside = [], [], []
        late_padded, rest_padded = late * (1.0 + _PAD), rest * (1.0 + _PAD)
        reach_late = reach_padded + late_padded
        for (cx, cy, ux, uy, extent, speed, m, lane, item, lane_reach, lane_end, reach_2,
             inside_end) in prepared.others:
            dx = x - cx
            dy = y - cy
            bound = (reach_late if m else reach_padded) + extent + speed * rest_padded
            if dx * dx + dy * dy <= bound * bound:
                append(item)
            if lane is None:
                continue
            cross = dx * uy - dy * ux
            du = dx * ux + dy * uy
            # a lane farther than rho + reach from p holds no reach at any speed tried (so
            # it never fails the wait, _out_of_lanes) and not p (so p is not inside it)
            bound = reach_padded * speed + lane_reach
            if cross * cross > bound * bound or du < -bound or du > lane_end + bound:
                continue
            if not (cross * cross > reach_2 or du < -lane_reach or du > inside_end):
                arrival = lane_arrival(lane, dx, dy, du)   # None: outside (not within rho)
                if arrival is not None:
                    inside.append((arrival, len(inside), lane, item))  # a tie: the lower index
                    continue
            lanes.append(lane)
            seen.append((dx, dy, du, cross))
        hint = self._hint
        if hint is not None and not (near and near[0] is hint):
            if hint in near:
                near.remove(hint)
                near.insert(0, hint)
            elif not (hint[2] or hint[3] or hint[6]):     # a static disc: first, as well
                near.insert(0, hint)
        band, failed = [], [near]       # the static discs near; the list that failed last

        def statics_pass(v):
            if not band:
                band.append(_static_band(prepared, x, y, reach_band, reach_padded))
            return _passive_ok(v, wc, x, y, theta, vm, tau, band[0], count, ha, stopping, memo)
        yielded, leaving, her = False, NOT_LEAVING, None
        steps = params.bisection_steps
        if prepared.lanes:
            horizon = params.yield_horizon
            if inside:          # (b): leave the lane of the earliest arrival
                _, _, lane, item = min(inside)
                vc, wc, leaving = _leave(x, y, theta, lane, v_max,
                                         leave_turn_rate(w_max, params),
                                         params.yield_turn_gain, params.yield_pass_bias,
                                         kept if params.yield_keep_bias else None)
                yielded, her = True, item[:6] + (False,)
                if item in near:    # her nominal prediction: no acceleration growth
                    near[near.index(item)] = her
            if vc > 0.0 and lanes:
                waiting = self._waiting(vc, wc, x, y, theta, vm, tau, lanes, seen, horizon,
                                        params.yield_intervals, ha, stopping, memo)
                if waiting:
                    def out(v):
                        return _out_of_lanes(v, wc, x, y, theta, vm, tau, waiting, stopping,
                                             memo)
                    wait, _ = _largest(out, vc, vm, steps)
                    if wait < vc:
                        vc, yielded = wait, True
        count = params.intervals

        def admissible(v):
            if not _passive_ok(v, wc, x, y, theta, vm, tau, near, count, ha, stopping, memo):
                failed[0] = near
                return False
            if statics_pass(v):
                return True
            failed[0] = band[0]
            return False
        v, state = _largest(admissible, vc, vm, steps)
        if inside and v <= 0.0 < vc and params.yield_leave_nominal:
            # every walking person's nominal motion (a track not believed keeps its growth)
            calm = [item[:6] + (False,) if item[2] or item[3] else item for item in near]

            def nominal(v):
                return (_passive_ok(v, wc, x, y, theta, vm, tau, calm, count, ha, stopping, memo)
                        and statics_pass(v))
            v, state = _largest(nominal, vc, vm, steps)
        if (inside and v <= 0.0 < vc and params.yield_escape > 0.0
                and escapes(x, y, theta, vm, tau, her, v_max, params.yield_escape)
                and _passive_ok(vc, wc, x, y, theta, vm, tau, [o for o in near if o is not her],
                                count, ha, stopping, memo) and statics_pass(vc)):
            v = vc          # (c): out of her nominal path before she comes, at the leave speed
        self._hint = failed[0][0] if failed[0] else None
        if yielded:
            state = YIELDING
        return FilterResult(v, wc, state, max(v_in, 0.0) - v, leaving)

    @staticmethod
    def _waiting(v, w, x, y, theta, vm, tau, lanes, seen, horizon, count, ha, stopping,
                 memo) -> List[tuple]:
        """
        Return the lanes (cx, cy, lx, ly, rho) the drive (v, w) cannot cross (rule (a)).

        Only when the reach at ``v`` touches a lane it cannot cross does any lane matter (the
        speed stays ``v`` otherwise), so those are looked for first; then every lane is
        tested, since the bisection tries lower speeds, whose arcs bend elsewhere.
        """
        ex, ey, widen, _ = _reach(v, w, x, y, theta, vm, tau, stopping, memo)
        dex, dey = ex - x, ey - y
        spread = _sqrt(dex * dex + dey * dey) + widen      # the reach is within this of p
        touched = []
        for i, (lane, (dx, dy, du, cross)) in enumerate(zip(lanes, seen)):
            speed, rho = lane[4], lane[5]
            bound = (rho + spread) * speed * (1.0 + _PAD) + _PAD      # scaled by |u|
            if (cross * cross > bound * bound or du < -bound
                    or du > lane[8] + bound):
                continue         # farther than rho + spread from the lane's line or its ends
            if (segment_distance(x, y, ex, ey, lane[0], lane[1], lane[6], lane[7])
                    <= rho + widen):
                touched.append(i)
        if not touched:
            return []
        meets = _Crossing(v, w, x, y, theta, vm, tau, horizon, count, ha, stopping)
        if not any(meets(lanes[i], seen[i]) for i in touched):
            return []
        return [lane[:2] + lane[6:8] + (lane[5],) for lane, where in zip(lanes, seen)
                if meets(lane, where)]


class _Crossing:
    """
    Whether the drive (v, w) for the horizon meets a lane's person (the crossing test).

    A bound first: every robot point of piece i is within ``v t_i+1`` of p, every point of
    the person's zone over it is ``c + u t`` with ``t_i <= t <= t_i+1 + T``, so no piece meets
    while ``|d - u t| - v t - v H / M`` (``d = p - c``) stays above the zone's radius plus
    ``widen``.  ``|d - u t| - v t`` is convex in t; its minimum is at the stationary point
    ``t*`` (from d along and across u), clamped to [0, H + T]; the bound is padded for the
    rounding of ``t*``.  Then the drive's whole hull, then its pieces (computed once, for the
    first lane that needs them).
    """

    def __init__(self, v, w, x, y, theta, vm, tau, horizon, count, ha, stopping) -> None:
        self.v, self.x, self.y, self.theta, self.horizon, self.count = (v, x, y, theta, horizon,
                                                                        count)
        self.curvature, self.piece, self.disc, self.widen = _pieces_widen(v, w, horizon, count)
        self.rest = tau + stop_floats(max(max(vm, v), 0.0), stopping)[1]
        self.growth = ha * self.rest * self.rest
        self.hull = None
        self.pieces = [None] * count
        self.cache = {}

    def __call__(self, lane, where) -> bool:
        key = id(lane)
        if key in self.cache:
            return self.cache[key]
        self.cache[key] = found = self._meets(lane, where)
        return found

    def _meets(self, lane, where) -> bool:
        v, horizon, rest, count = self.v, self.horizon, self.rest, self.count
        cx, cy, ux, uy, speed, rho = lane[:6]
        dx, dy, du, cross = where
        limit = rho + self.growth + self.widen
        span = horizon + rest
        if speed > v:
            t = (du + v * abs(cross) / _sqrt(speed * speed - v * v)) / (speed * speed)
            t = 0.0 if t < 0.0 else (span if t > span else t)
        else:
            t = span
        gx, gy = dx - ux * t, dy - uy * t
        if _sqrt(gx * gx + gy * gy) - v * t - self.piece > limit * (1.0 + _PAD) + _PAD:
            return False
        x, y = self.x, self.y
        if self.hull is None:
            self.hull = _hull(v * horizon, self.curvature, self.theta, x, y)
        hx, hy, whole = self.hull
        if (segment_distance(x, y, hx, hy, cx, cy, cx + ux * span, cy + uy * span)
                > limit + whole + _PAD):
            return False
        # the exact test, piece by piece from the one nearest t* outwards (any piece decides)
        pieces = self.pieces
        start = min(int(t * count / horizon), count - 1)
        for i in sorted(range(count), key=lambda i: abs(i - start)):
            piece = pieces[i]
            if piece is None:
                pieces[i] = piece = _piece(i, v, x, y, self.theta, horizon, count,
                                           self.curvature, self.disc)
            q0x, q0y, ex, ey, t0, t1, mx, my, half = piece
            t2 = t1 + rest
            # bounding circles of the two segments first (padded: never decides a meeting)
            tm = 0.5 * (t0 + t2)
            gx, gy = cx + ux * tm - mx, cy + uy * tm - my
            bound = (half + 0.5 * speed * (t2 - t0) + limit) * (1.0 + _PAD) + _PAD
            if gx * gx + gy * gy > bound * bound:
                continue
            if segment_distance(q0x, q0y, ex, ey, cx + ux * t0, cy + uy * t0, cx + ux * t2,
                                cy + uy * t2) <= limit:
                return True
        return False


def safety_filter(command: Tuple[float, float], pose: Tuple[float, float, float],
                  measured_v: float, latency: float, period: float, obstacles: Obstacles,
                  robot_radius: float, limits: Tuple[float, float], stopping: StoppingParams,
                  params: SafetyFilterParams, hold: bool = False,
                  kept: Tuple[float, float, float] = NOT_LEAVING) -> FilterResult:
    """
    Return the admissible command closest to ``command`` (the rule of the passive_filter doc).

    A fresh :class:`SafetyFilter` (no cache); the node keeps one instead.

    Parameters
    ----------
    command
        Incoming (v [m/s], omega [rad/s]) after the slew limit, the goal-approach limit, the
        clearance guard and the clamp.
    pose
        Measured x, y [m], yaw [rad] of the axle midpoint.
    measured_v
        Forward speed estimated from the pose stream [m/s].
    latency, period
        Pose age plus scan age [s], and the control period [s].
    obstacles
        :class:`~ripf_nav.core.safety.passive_filter.Obstacles` of one robot ((N, 2), (N,)).
    robot_radius, limits
        The robot's disc [m]; (v_max [m/s], omega_max [rad/s]).
    stopping, params
        The stopping model and the filter's parameters.
    hold
        The session holds zero (no goal, goal reached, stale pose, cancel): the output is zero.
    kept
        The ``leaving`` of the result of the cycle before (``yield_keep_bias``).

    Returns
    -------
    FilterResult
        (v, omega, state, limited_v, leaving); equal to
        :func:`~ripf_nav.core.safety.filter_batched_kernel.safety_filter_batch` at that trial.

    """
    return SafetyFilter()(command, pose, measured_v, latency, period, obstacles, robot_radius,
                          limits, stopping, params, hold, kept)


def passive_admissible(v: float, omega: float, pose: Tuple[float, float, float],
                       measured_v: float, latency: float, period: float, obstacles: Obstacles,
                       robot_radius: float, stopping: StoppingParams,
                       params: SafetyFilterParams,
                       nominal: Union[None, int, str] = None) -> bool:
    """
    ``P(v)`` of the rule for one robot: the command leaves it at rest before any contact.

    ``nominal``: the index of the obstacle whose lane the robot leaves (rule (b)), checked with
    her nominal prediction (no acceleration growth); ``'walking'``: every track with a
    (believed, non-zero) velocity so (``yield_leave_nominal``); None: every obstacle in full.
    """
    near = []
    for j, (c, u, r, s, m) in enumerate(zip(
            obstacles.centres.tolist(), obstacles.velocities.tolist(), obstacles.radii.tolist(),
            obstacles.position_std.tolist(), obstacles.moving.tolist())):
        if not math.sqrt(u[0] * u[0] + u[1] * u[1]) <= params.max_track_speed:
            u, m = (0.0, 0.0), True
        elif j == nominal or (nominal == 'walking' and (u[0] or u[1])):
            m = False
        near.append((c[0], c[1], u[0], u[1], r + robot_radius, params.sigma_scale * s, m))
    return _passive_ok(float(v), float(omega), float(pose[0]), float(pose[1]), float(pose[2]),
                       float(measured_v), float(latency) + float(period), near,
                       params.intervals, 0.5 * params.person_max_accel, stopping)

"""
Float geometry of the scalar safety filter: segment distances, arc hulls, stopping lookups.

The float twins of :mod:`ripf_nav.core.safety.filter_batched_kernel`'s numpy helpers and of
:mod:`ripf_nav.core.safety.stopping`'s models, equal to them to the bit (the same operations
in the same order; ``test/test_passive_filter.py`` checks it).
"""

from __future__ import annotations

from bisect import bisect_left
import math
from typing import Optional, Tuple

from ripf_nav.core.safety.stopping import MEASURED_BOUND, StoppingParams

_EDGES = [row[0] for row in MEASURED_BOUND]
_DISTANCES = [row[1] for row in MEASURED_BOUND]
_TIMES = [row[2] for row in MEASURED_BOUND]
_PI = math.pi
_sin, _cos, _sqrt = math.sin, math.cos, math.sqrt


def stop_floats(speed: float, stopping: StoppingParams) -> Tuple[float, float]:
    """
    Return (distance [m], time [s]) to rest from ``speed`` [m/s], as floats.

    The float twin of :func:`~ripf_nav.core.safety.stopping.stopping_distance` and
    :func:`~ripf_nav.core.safety.stopping.stopping_time` (equal to the bit).
    """
    v = abs(speed)
    if stopping.model == 'decel':
        return v * v / (2.0 * stopping.deceleration), v / stopping.deceleration
    i = bisect_left(_EDGES, v)
    if i < len(_EDGES):
        return _DISTANCES[i], _TIMES[i]
    q = v / _EDGES[-1]
    return _DISTANCES[-1] * (q * q), _TIMES[-1] * (q * q)


def segment_distance(p0x: float, p0y: float, p1x: float, p1y: float, q0x: float, q0y: float,
                     q1x: float, q1y: float) -> float:
    """:func:`~ripf_nav.core.safety.filter_batched_kernel.segment_distance` for floats."""
    d1x = p1x - p0x
    d1y = p1y - p0y
    d2x = q1x - q0x
    d2y = q1y - q0y
    rx = p0x - q0x
    ry = p0y - q0y
    a = d1x * d1x + d1y * d1y
    e = d2x * d2x + d2y * d2y
    if a <= 1e-18:
        s = 0.0
        if e <= 1e-18:
            t = 0.0
        else:
            t = (d2x * rx + d2y * ry) / e
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
    else:
        c = d1x * rx + d1y * ry
        if e <= 1e-18:
            t = 0.0
            s = -c / a
            s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
        else:
            f = d2x * rx + d2y * ry
            b = d1x * d2x + d1y * d2y
            denom = a * e - b * b
            if denom > 1e-18 * a * e:
                s = (b * f - c * e) / denom
                s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
            else:
                s = 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = -c / a
                s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
            elif t > 1.0:
                t = 1.0
                s = (b - c) / a
                s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
    gx = rx + s * d1x - t * d2x
    gy = ry + s * d1y - t * d2y
    return _sqrt(gx * gx + gy * gy)


def arc_hull(length: float, curvature: float, heading: float, x: float, y: float
             ) -> Tuple[float, float, float]:
    """Return the arc's chord end and its widening (``A`` of the rule)."""
    bend = curvature * length
    half = bend / 2.0
    direction = heading + half
    if bend > _PI or bend < -_PI:
        return x, y, length
    if -1e-9 < bend < 1e-9:
        chord, widen = length, 0.0
    else:
        chord = 2.0 * _sin(half) / curvature
        widen = (1.0 - _cos(half)) / abs(curvature)
    return x + chord * _cos(direction), y + chord * _sin(direction), widen


def arc_point(length: float, curvature: float, heading: float, x: float, y: float
              ) -> Tuple[float, float]:
    """Return the point at arc length ``length`` on the arc of ``curvature`` from (x, y)."""
    bend = curvature * length
    half = bend / 2.0
    chord = length if -1e-9 < bend < 1e-9 else 2.0 * _sin(half) / curvature
    direction = heading + half
    return x + chord * _cos(direction), y + chord * _sin(direction)


def escapes(x: float, y: float, theta: float, vm: float, tau: float, her: tuple,
            v_max: float, margin: float) -> bool:
    """
    Return whether the robot gets its body out of her nominal path in time: rule (c).

    ``her`` is ``(cx, cy, ux, uy, r + R, sigma_scale sigma, ...)``; the float twin of
    :func:`~ripf_nav.core.safety.filter_batched_kernel._escapes` (equal to the bit).
    """
    cx, cy, ux, uy, base, g0 = her[:6]
    speed = _sqrt(ux * ux + uy * uy)
    if not (vm > 0.0 and speed > 0.0):
        return False
    ex = ux / speed
    ey = uy / speed
    dx = x - cx
    dy = y - cy
    across = dx * -ey + dy * ex
    ahead = dx * ex + dy * ey
    hx = _cos(theta)
    hy = _sin(theta)
    rate = hx * -ey + hy * ex
    toward = hx * ex + hy * ey
    if rate * across < 0.0 or abs(rate) < 0.5:
        return False
    reach = base + g0
    off = abs(across)
    if off >= reach:
        return True
    gap = ahead - _sqrt(max(reach * reach - across * across, 0.0))
    if not gap > 0.0:
        return False
    arrival = gap / (speed + max(vm, v_max) * max(0.0, -toward))
    return tau + (reach - off) / (vm * abs(rate)) + margin <= arrival


def lane_arrival(lane, dx, dy, du) -> Optional[float]:
    """
    Return when the person of ``lane`` reaches the robot at ``p = c + d``, or None if never.

    ``lane`` is the scalar kernel's lane tuple (cx, cy, ux, uy, speed, rho, lx, ly, ...) and
    ``du`` is d . u.
    """
    cx, cy, ux, uy, speed, rho, lx, ly = lane[:8]
    # segment_distance(x, y, x, y, cx, cy, lx, ly), inlined (the same squared bits)
    d2x = lx - cx
    d2y = ly - cy
    e = d2x * d2x + d2y * d2y
    if e <= 1e-18:
        gx, gy = dx, dy
    else:
        t = (d2x * dx + d2y * dy) / e
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        gx = dx - t * d2x
        gy = dy - t * d2y
    if _sqrt(gx * gx + gy * gy) > rho:
        return None
    uu = ux * ux + uy * uy
    dd = dx * dx + dy * dy
    rr = rho * rho
    root = _sqrt(max(du * du - uu * (dd - rr), 0.0))
    return 0.0 if dd <= rr else (du - root) / uu

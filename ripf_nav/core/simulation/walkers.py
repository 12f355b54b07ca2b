"""
People's walks: a route walked within a bounded acceleration ``a`` = ``person_max_accel``.

A path obstacle walks the polyline from its ``x, y`` through its path points at ``speed`` v
[m/s] (:mod:`ripf_nav.core.simulation.world`).  A walking person neither turns on the spot at
speed nor stops dead: here every acceleration stays within a [m/s^2] (default 2.0, the bound
the passive-safety filter assumes: Helbing and Molnar 1995, see
:mod:`ripf_nav.core.safety.passive_filter`).

Corners
    Where the route turns by theta (0 < theta < pi) at a point, the walk leaves it
    t = rho tan(theta / 2) before the point and rejoins it t after, along the circular arc of
    radius rho tangent to both legs, crossed at the constant speed v_c = min(v, sqrt(a rho)):
    the centripetal acceleration v_c^2 / rho is at most a.  rho is the smallest of v^2 / a
    (a turn at full speed), 0.4 min(leg in, leg out) / tan(theta / 2) (the corners at both
    ends of a leg fit on it) and :data:`CORNER_DEVIATION` / (1 / cos(theta / 2) - 1) (the arc
    passes within that distance of the point; a sharp turn is a slow one).  A turn of pi (the
    route doubles back) is a stop: rho = 0, v_c = 0.
Stops
    The walk starts from rest at ``start_time``; ``stop`` ends at rest on the last point and
    ``reverse`` comes to rest at each end before it turns round.
Speed
    Between these, the largest speed with |dv/dt| <= a, at most v on the straights and v_c on
    each arc.  The node speeds (start, stops, arcs) are first made reachable from each other
    (v_k^2 <= v_j^2 + 2 a g over the straight g between neighbours: a forward and a backward
    pass), then each straight is an acceleration at a, a cruise at v and a deceleration at a
    (a triangle when it is short).  So the arc length walked is piecewise quadratic in the time
    tau since the start: knots (tau_j, s_j, v_j, a_j), s(tau) = s_j + v_j (tau - tau_j) +
    a_j (tau - tau_j)^2 / 2 on [tau_j, tau_j+1).
Modes
    ``stop``: the last knot is at rest.  ``reverse``: the walk back is the walk out played
    backwards, s(2 P - tau) on [P, 2 P] with P the walk's duration (the profile is symmetric:
    the same bound accelerates and decelerates); period 2 P.  ``loop``: the first lap starts
    from rest at x, y and goes straight on through the corner there; later laps round it.  The
    laps are unrolled until one equals the lap after it (the start's slower lap left behind);
    from there the walk repeats with that lap's period.

Geometry is a list of pieces (s0, p0, d, kappa): from p0 with unit tangent d and signed
curvature kappa (0: a straight), p(u) = p0 + sin(kappa u) / kappa d + (1 - cos(kappa u)) /
kappa n with n = d turned by +90 degrees, u = s - s0.  :func:`walk_table` builds one walker's
arrays; :class:`Walks` pads them for N walkers, and :func:`walk_state` evaluates them over
(B, N) times with one ``searchsorted`` per table (no Python loop, no (B, N, J) temporaries).
"""

from __future__ import annotations

import math
from typing import List, NamedTuple, Sequence, Tuple

import numpy as np

#: [m/s^2] default bound on a walking person's acceleration (Helbing and Molnar 1995; the
#: passive-safety filter's ``person_max_accel``)
PERSON_MAX_ACCEL = 2.0
#: [m] a rounded corner's arc passes within this distance of the route's corner point
CORNER_DEVIATION = 0.05
#: share of a leg one corner's arc may take from it (two corners leave a fifth straight)
CORNER_SHARE = 0.4
#: turns closer than this [rad] to 0 go straight on; closer to pi, they stop and turn round
_ANGLE_EPS = 1e-9
#: ``after`` codes (:data:`ripf_nav.core.simulation.world.AFTER_MODES` order)
STOP, LOOP, REVERSE = 0, 1, 2


class WalkTable(NamedTuple):
    """
    One walker's speed profile and geometry.

    ``knots`` (J, 4): tau_j [s], s_j [m], v_j [m/s], a_j [m/s^2]; ``pieces`` (M, 6): s0 [m],
    p0 x, y [m], d x, y, kappa [1/m]; ``cycle`` (t0, P) [s]: from t0 on, the table time repeats
    with period P (loop; reverse: t0 = 0 and P the one-way duration; stop: unused, 0);
    ``after``: :data:`STOP`, :data:`LOOP` or :data:`REVERSE`.
    """

    knots: np.ndarray
    pieces: np.ndarray
    cycle: Tuple[float, float]
    after: int


class _Corner(NamedTuple):
    trim: float      #: [m] cut from each leg
    radius: float    #: [m] 0: stop and turn round
    speed: float     #: [m/s] on the arc
    turn: float      #: theta [rad]
    sign: float      #: +1 left, -1 right


def _corner(d_in: np.ndarray, d_out: np.ndarray, leg_in: float, leg_out: float, speed: float,
            accel: float):
    """Return the :class:`_Corner` rounding a turn from ``d_in`` to ``d_out``, None: straight."""
    cross = float(d_in[0] * d_out[1] - d_in[1] * d_out[0])
    turn = math.atan2(abs(cross), float(d_in @ d_out))
    if turn < _ANGLE_EPS:
        return None
    sign = 1.0 if cross >= 0.0 else -1.0
    if turn > math.pi - _ANGLE_EPS:
        return _Corner(0.0, 0.0, 0.0, math.pi, sign)
    half = 0.5 * turn
    radius = min(speed * speed / accel, CORNER_SHARE * min(leg_in, leg_out) / math.tan(half),
                 CORNER_DEVIATION / (1.0 / math.cos(half) - 1.0))
    return _Corner(radius * math.tan(half), radius, min(speed, math.sqrt(accel * radius)), turn,
                   sign)


def _route_legs(points: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    edges = np.diff(points, axis=0)
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    return edges / lengths[:, None], lengths


class _Builder:
    """Pieces and nodes laid along the arc length, leg by leg."""

    def __init__(self) -> None:
        self.s = 0.0
        self.pieces: List[Tuple[float, ...]] = []
        self.nodes: List[List[float]] = []       # [s_in, s_out, speed]

    def straight(self, start: np.ndarray, direction: np.ndarray, length: float) -> None:
        self.pieces.append((self.s, start[0], start[1], direction[0], direction[1], 0.0))
        self.s += max(length, 0.0)

    def corner(self, point: np.ndarray, direction: np.ndarray, corner: _Corner) -> None:
        if corner.radius == 0.0:
            self.nodes.append([self.s, self.s, 0.0])
            return
        entry = point - corner.trim * direction
        self.pieces.append((self.s, entry[0], entry[1], direction[0], direction[1],
                            corner.sign / corner.radius))
        length = corner.radius * corner.turn
        self.nodes.append([self.s, self.s + length, corner.speed])
        self.s += length


def _reachable(nodes: List[List[float]], accel: float) -> None:
    """Lower node speeds until each is reachable from its neighbours within ``accel``."""
    for k in range(1, len(nodes)):
        gap = nodes[k][0] - nodes[k - 1][1]
        nodes[k][2] = min(nodes[k][2], math.sqrt(nodes[k - 1][2] ** 2 + 2.0 * accel * gap))
    for k in range(len(nodes) - 2, -1, -1):
        gap = nodes[k + 1][0] - nodes[k][1]
        nodes[k][2] = min(nodes[k][2], math.sqrt(nodes[k + 1][2] ** 2 + 2.0 * accel * gap))


def _knots(nodes: List[List[float]], cruise: float, accel: float
           ) -> Tuple[List[Tuple[float, float, float, float]], List[float]]:
    """Return the profile's knots and the time at which the walker leaves each node."""
    knots, leave = [], []
    t = 0.0
    for k, (s_in, s_out, speed) in enumerate(nodes):
        if s_out > s_in:
            knots.append((t, s_in, speed, 0.0))
            t += (s_out - s_in) / speed
        leave.append(t)
        if k + 1 == len(nodes):
            knots.append((t, s_out, speed, 0.0))
            break
        s_next, _, v_next = nodes[k + 1]
        gap = s_next - s_out
        peak = min(cruise, math.sqrt(max(accel * gap + 0.5 * (speed ** 2 + v_next ** 2), 0.0)))
        peak = max(peak, speed, v_next)
        rise = (peak ** 2 - speed ** 2) / (2.0 * accel)
        fall = (peak ** 2 - v_next ** 2) / (2.0 * accel)
        if peak > speed:
            knots.append((t, s_out, speed, accel))
            t += (peak - speed) / accel
        if gap - rise - fall > 0.0:
            knots.append((t, s_out + rise, peak, 0.0))
            t += (gap - rise - fall) / peak
        if peak > v_next:
            knots.append((t, s_next - fall, peak, -accel))
            t += (peak - v_next) / accel
    return knots, leave


def _open_walk(points: np.ndarray, speed: float, accel: float) -> _Builder:
    """Lay out a route walked from rest at its first point to rest at its last."""
    directions, lengths = _route_legs(points)
    legs = len(lengths)
    corners = [None] + [_corner(directions[i - 1], directions[i], lengths[i - 1], lengths[i],
                                speed, accel) for i in range(1, legs)] + [None]
    built = _Builder()
    built.nodes.append([0.0, 0.0, 0.0])
    for i in range(legs):
        trim_in = corners[i].trim if corners[i] is not None else 0.0
        trim_out = corners[i + 1].trim if corners[i + 1] is not None else 0.0
        built.straight(points[i] + trim_in * directions[i], directions[i],
                       lengths[i] - trim_in - trim_out)
        if corners[i + 1] is not None:
            built.corner(points[i + 1], directions[i], corners[i + 1])
    built.nodes.append([built.s, built.s, 0.0])
    return built


def _loop_walk(points: np.ndarray, speed: float, accel: float, laps: int
               ) -> Tuple[_Builder, int, float]:
    """Lay out ``laps`` laps of a closed route (last point = first); nodes per lap, lap length."""
    directions, lengths = _route_legs(points)
    legs = len(lengths)
    # corner k is at points[k], between leg k - 1 and leg k (corner 0 closes the loop)
    corners = [_corner(directions[k - 1], directions[k], lengths[k - 1], lengths[k], speed,
                       accel) for k in range(legs)]
    trims = [c.trim if c is not None else 0.0 for c in corners]
    built = _Builder()
    built.nodes.append([0.0, 0.0, 0.0])
    built.straight(points[0], directions[0], trims[0])           # the first lap's start
    lap_start = built.s
    for _ in range(laps):
        for i in range(legs):
            after = (i + 1) % legs
            built.straight(points[i] + trims[i] * directions[i], directions[i],
                           lengths[i] - trims[i] - trims[after])
            if corners[after] is not None:
                built.corner(points[after], directions[i], corners[after])
    per_lap = sum(c is not None for c in corners)
    return built, per_lap, (built.s - lap_start) / laps


def walk_table(points: np.ndarray, speed: float, after: int, accel: float) -> WalkTable:
    """
    Build one walker's :class:`WalkTable` (see the module docstring).

    Parameters
    ----------
    points
        ``(K, 2)`` route [m], K >= 2, consecutive points distinct (loop: last = first).
    speed
        Cruise speed v [m/s] (> 0).
    after
        :data:`STOP`, :data:`LOOP` or :data:`REVERSE`.
    accel
        Bound a [m/s^2] (> 0).

    Returns
    -------
    WalkTable

    """
    points = np.asarray(points, float).reshape(-1, 2)
    if not (speed > 0.0 and accel > 0.0 and len(points) >= 2):
        raise ValueError(f'walk_table: speed {speed!r}, accel {accel!r}, {len(points)} points')
    if after != LOOP:
        built = _open_walk(points, speed, accel)
        _reachable(built.nodes, accel)
        knots, leave = _knots(built.nodes, speed, accel)
        cycle = (0.0, 0.0) if after == STOP else (0.0, knots[-1][0])
        return WalkTable(np.array(knots), np.array(built.pieces), cycle, after)
    laps = 5
    while True:
        built, per_lap, lap_length = _loop_walk(points, speed, accel, laps)
        _reachable(built.nodes, accel)
        speeds = np.array([node[2] for node in built.nodes[1:]]).reshape(laps, per_lap)
        # lap j (from 0) repeats when it equals lap j + 1; j >= 1 (anchored on lap j - 1's last
        # corner), and two laps after it so that no truncation reaches back into it
        same = [j for j in range(1, laps - 3)
                if np.allclose(speeds[j - 1:j + 1].ravel()[per_lap - 1:],
                               speeds[j:j + 2].ravel()[per_lap - 1:], rtol=0.0, atol=1e-12)]
        if same:
            break
        if laps > 256:
            raise ValueError('walk_table: a loop whose speed never settles')
        laps *= 2
    knots, leave = _knots(built.nodes, speed, accel)
    j = same[0]
    anchor = j * per_lap                        # node index (after the start) of lap j-1's end
    start, period = leave[anchor], leave[anchor + per_lap] - leave[anchor]
    s_end = built.nodes[anchor][1] + lap_length
    table = np.array([k for k in knots if k[0] < start + period])
    pieces = np.array([p for p in built.pieces if p[0] <= s_end])
    return WalkTable(table, pieces, (start, period), LOOP)


class Walks(NamedTuple):
    """
    N walkers' tables, padded to equal widths, with the keys that look them up.

    ``knots`` (N, J, 4) and ``pieces`` (N, M, 6) as in :class:`WalkTable` (padded rows: time
    or s0 = +inf), ``cycle`` (N, 2), ``after`` (N,); ``knot_keys`` (N J,) and ``piece_keys``
    (N M,): column 0
    plus ``span`` times the row (padding at 0.75 span), one sorted array per table, so that one
    ``searchsorted`` finds every row's entry; ``spans`` (2,): each table's span.
    """

    knots: np.ndarray
    pieces: np.ndarray
    cycle: np.ndarray
    after: np.ndarray
    knot_keys: np.ndarray
    piece_keys: np.ndarray
    spans: Tuple[float, float]


def _keys(table: np.ndarray) -> Tuple[np.ndarray, float]:
    column = table[..., 0]
    finite = np.isfinite(column)
    span = 2.0 * max(1.0, float(column[finite].max(initial=0.0))) + 1.0
    keys = np.where(finite, column, 0.75 * span) + span * np.arange(len(column))[:, None]
    return keys.ravel(), span


def _padded(tables: Sequence[np.ndarray], width: int) -> np.ndarray:
    """Stack ``(J_i, width)`` tables into ``(N, max J, width)``, padded rows +inf in column 0."""
    rows = max([1] + [len(t) for t in tables])
    out = np.zeros((len(tables), rows, width))
    out[:, :, 0] = np.inf
    for i, table in enumerate(tables):
        out[i, :len(table)] = table
    return out


def make_walks(knots: Sequence[np.ndarray], pieces: Sequence[np.ndarray],
               cycle: np.ndarray, after: np.ndarray) -> Walks:
    """Pad per-walker ``(J_i, 4)`` knots and ``(M_i, 6)`` pieces into :class:`Walks`."""
    knot_table, piece_table = _padded(knots, 4), _padded(pieces, 6)
    knot_keys, knot_span = _keys(knot_table)
    piece_keys, piece_span = _keys(piece_table)
    return Walks(knot_table, piece_table, np.asarray(cycle, float).reshape(-1, 2),
                 np.asarray(after, np.int64).reshape(-1), knot_keys, piece_keys,
                 (knot_span, piece_span))


def walks_of(tables: Sequence[WalkTable]) -> Walks:
    """Return the :class:`Walks` of these walkers."""
    return make_walks([t.knots for t in tables], [t.pieces for t in tables],
                      np.array([t.cycle for t in tables], float), [t.after for t in tables])


def stack_walks(parts: Sequence[Walks]) -> Walks:
    """Concatenate :class:`Walks` (e.g. one per trial) along the walkers."""
    return make_walks([row for part in parts for row in part.knots],
                      [row for part in parts for row in part.pieces],
                      np.concatenate([part.cycle for part in parts]),
                      np.concatenate([part.after for part in parts]))


def walk_state(tau: np.ndarray, walks: Walks) -> Tuple[np.ndarray, np.ndarray]:
    """
    Evaluate walkers at times since their start: positions and velocities ``(B, N, 2)``.

    Parameters
    ----------
    tau
        ``(B, N)`` time since each walker's start [s] (>= 0).
    walks
        The N walkers' :class:`Walks`.

    Returns
    -------
    tuple of numpy.ndarray
        Positions [m] and velocities [m/s].

    """
    start, period, after = walks.cycle[:, 0], walks.cycle[:, 1], walks.after
    safe = np.where(period > 0.0, period, 1.0)
    turn = np.mod(tau, 2.0 * safe)
    back = (after == REVERSE) & (turn > safe)
    looped = np.where(tau > start, start + np.mod(tau - start, safe), tau)
    table_t = np.where(after == LOOP, looped,
                       np.where(after == REVERSE, np.where(back, 2.0 * safe - turn, turn), tau))
    rows = np.arange(walks.knots.shape[0])
    knot_span, piece_span = walks.spans
    flat = np.searchsorted(walks.knot_keys,
                           np.minimum(table_t, 0.5 * knot_span) + knot_span * rows, 'right') - 1
    knot = walks.knots.reshape(-1, 4)[flat]                    # (B, N, 4)
    dt = table_t - knot[..., 0]
    rate = knot[..., 3]
    s = np.maximum(knot[..., 1] + dt * (knot[..., 2] + 0.5 * rate * dt), 0.0)
    v = np.where(back, -1.0, 1.0) * (knot[..., 2] + rate * dt)
    flat = np.searchsorted(walks.piece_keys,
                           np.minimum(s, 0.5 * piece_span) + piece_span * rows, 'right') - 1
    piece = walks.pieces.reshape(-1, 6)[flat]                  # (B, N, 6)
    kappa = piece[..., 5]
    curved = kappa != 0.0
    safe_kappa = np.where(curved, kappa, 1.0)
    angle = kappa * (s - piece[..., 0])
    along = np.where(curved, np.sin(angle) / safe_kappa, s - piece[..., 0])
    side = np.where(curved, 2.0 * np.sin(0.5 * angle) ** 2 / safe_kappa, 0.0)
    dx, dy = piece[..., 3], piece[..., 4]
    cos, sin = np.cos(angle), np.sin(angle)
    position = np.stack([piece[..., 1] + along * dx - side * dy,
                         piece[..., 2] + along * dy + side * dx], axis=-1)
    velocity = np.stack([v * (cos * dx - sin * dy), v * (cos * dy + sin * dx)], axis=-1)
    return position, velocity

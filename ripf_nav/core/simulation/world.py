"""
The moving world of a scenario: circular obstacles that move, and wall segments.

An obstacle is static, moves at a constant ``velocity`` (v_x, v_y) [m/s], or walks a ``path``
at ``speed`` [m/s] (INTERFACES.md "Files: Scenario YAML").  Both kinds wait at their ``x, y``
until ``start_time`` [s].  A path obstacle walks from ``x, y`` through each path point in turn
and then, by ``after``:

* ``stop``: stays at the last point;
* ``loop``: walks back to ``x, y`` and repeats the route;
* ``reverse``: walks the route backwards to ``x, y``, then forwards again, and so on.

A path obstacle is a person: it starts from rest, rounds the route's corners and comes to rest
before it stops or turns round, every acceleration within ``person_max_accel`` (2.0 m/s^2 by
default; :mod:`ripf_nav.core.simulation.walkers` has the rule and its closed form), at
``speed`` between them.  A ``velocity`` obstacle moves at its velocity from ``start_time`` on,
as a closed-form test case (no acceleration bound).

Walls are segments ``(W, 4)`` x1, y1, x2, y2 [m].  The planner sees them as chains of circles
(:meth:`World.wall_circles`); collisions and clearances are judged here against the segments
and the true moving discs (:meth:`World.min_clearance`, :func:`moving_disc_entry`,
:func:`capsule_entry`), independently of the planner's own geometry.

Monte-Carlo variations (:meth:`World.jittered`): an obstacle's ``jitter: {start_time: a,
speed: r}`` draws start_time + U(-a, a) (clipped at 0) and speed x (1 + U(-r, r)) (a velocity
obstacle's vector is scaled by the same factor), from an injected generator.

The module is over 400 lines because it holds the world's motion and, beside it, the collision
judge the offline models use against that motion (swept disc and capsule contacts,
:class:`WorldBatch`): one place where the true geometry is defined.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
from typing import Optional, Sequence, Tuple

import numpy as np

from ripf_nav.core.simulation.walkers import (PERSON_MAX_ACCEL, stack_walks, walk_state,
                                              walk_table, Walks, walks_of)

#: ``after`` modes of a path obstacle, in the order of :attr:`World.after`'s codes.
AFTER_MODES = ('stop', 'loop', 'reverse')
STATIC, VELOCITY, PATH = 0, 1, 2


@dataclass(frozen=True)
class ObstacleMotion:
    """How one obstacle moves (validated by :mod:`ripf_nav.core.simulation.scenarios`)."""

    velocity: Optional[Tuple[float, float]] = None  #: [m/s], constant
    path: Tuple[Tuple[float, float], ...] = ()      #: points after the start [m]
    speed: float = 0.0                              #: path speed [m/s]
    after: str = 'stop'                             #: stop, loop or reverse
    start_time: float = 0.0                         #: [s]
    jitter_start_time: float = 0.0                  #: +- [s], uniform
    jitter_speed: float = 0.0                       #: relative +-, uniform


@dataclass(frozen=True, eq=False)
class World:
    """
    Obstacles (static or moving) and walls; arrays over obstacles ``N``, route points ``K``.

    Build it with :meth:`World.build`; every method is vectorised over times and obstacles.
    """

    centres: np.ndarray      #: (N, 2) initial centres [m]
    radii: np.ndarray        #: (N,) [m]
    kind: np.ndarray         #: (N,) STATIC, VELOCITY or PATH
    velocity: np.ndarray     #: (N, 2) [m/s] (VELOCITY)
    route: np.ndarray        #: (N, K, 2) route from the start, padded with its last point
    arc: np.ndarray          #: (N, K) arc length at each route point, padded with the total
    speed: np.ndarray        #: (N,) [m/s] (PATH)
    after: np.ndarray        #: (N,) index into AFTER_MODES
    start_time: np.ndarray   #: (N,) [s]
    jitter: np.ndarray       #: (N, 2) start-time amplitude [s], relative speed amplitude
    walls: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))  #: (W, 4) [m]
    accel: np.ndarray = field(default_factory=lambda: np.zeros(0))  #: (N,) [m/s^2] (PATH)
    #: the walkers (path obstacles with a route and a speed): indices (K,) and their tables
    walkers: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    walks: Optional[Walks] = None

    @classmethod
    def build(cls, centres: np.ndarray, radii: np.ndarray,
              motions: Optional[Sequence[Optional[ObstacleMotion]]] = None,
              walls: Optional[np.ndarray] = None,
              person_max_accel: float = PERSON_MAX_ACCEL) -> 'World':
        """
        Make a world from initial centres, radii, per-obstacle motions and walls.

        Parameters
        ----------
        centres
            ``(N, 2)`` initial centres [m].
        radii
            ``(N,)`` radii [m].
        motions
            One :class:`ObstacleMotion` or None (static) per obstacle; None: all static.
        walls
            ``(W, 4)`` segments x1, y1, x2, y2 [m].
        person_max_accel
            Bound on the path obstacles' acceleration [m/s^2] (> 0).

        Returns
        -------
        World

        """
        if not (person_max_accel > 0.0 and math.isfinite(person_max_accel)):
            raise ValueError(f'person_max_accel = {person_max_accel!r}: must be > 0 and finite')
        centres = np.asarray(centres, float).reshape(-1, 2)
        radii = np.asarray(radii, float).reshape(-1)
        count = len(radii)
        motions = list(motions) if motions is not None else [None] * count
        if len(motions) != count:
            raise ValueError(f'motions: {len(motions)} for {count} obstacles')
        routes = []
        for centre, motion in zip(centres, motions):
            points = [tuple(centre)]
            if motion is not None and motion.velocity is None:
                points += [tuple(map(float, p)) for p in motion.path]
                if motion.after == 'loop':
                    points.append(tuple(centre))
            # zero-length legs carry no motion; dropping them keeps directions defined
            kept = [points[0]]
            for p in points[1:]:
                if p != kept[-1]:
                    kept.append(p)
            routes.append(np.array(kept, float))
        width = max([2] + [len(r) for r in routes])
        route = np.zeros((count, width, 2))
        arc = np.zeros((count, width))
        for i, points in enumerate(routes):
            route[i, :len(points)] = points
            route[i, len(points):] = points[-1]
            legs = np.hypot(*np.diff(points, axis=0).T) if len(points) > 1 else np.zeros(0)
            arc[i, 1:len(points)] = np.cumsum(legs)
            arc[i, len(points):] = arc[i, len(points) - 1]

        def column(name, default):
            return np.array([getattr(m, name) if m is not None else default for m in motions],
                            float).reshape(count)
        kind = np.array([STATIC if m is None else (VELOCITY if m.velocity is not None else PATH)
                         for m in motions], dtype=np.int64).reshape(count)
        velocity = np.array([m.velocity if m is not None and m.velocity is not None
                             else (0.0, 0.0) for m in motions], float).reshape(count, 2)
        after = np.array([AFTER_MODES.index(m.after) if m is not None else 0 for m in motions],
                         dtype=np.int64).reshape(count)
        jitter = np.stack([column('jitter_start_time', 0.0), column('jitter_speed', 0.0)], -1)
        world = cls(centres=centres, radii=radii, kind=kind, velocity=velocity, route=route,
                    arc=arc, speed=np.where(kind == PATH, column('speed', 0.0), 0.0),
                    after=after, start_time=column('start_time', 0.0), jitter=jitter,
                    walls=np.asarray(walls if walls is not None else np.zeros((0, 4)),
                                     float).reshape(-1, 4),
                    accel=np.where(kind == PATH, float(person_max_accel), 0.0))
        return world._walked()

    def _walked(self) -> 'World':
        """Return the world with each walker's tables built for its speed (module walkers)."""
        walkers = np.flatnonzero((self.kind == PATH) & (self.speed > 0.0)
                                 & (self.arc[:, -1] > 0.0))
        tables = []
        for i in walkers:
            arc = self.arc[i]
            real = np.concatenate([[True], arc[1:] > arc[:-1]])
            tables.append(walk_table(self.route[i, real], float(self.speed[i]),
                                     int(self.after[i]), float(self.accel[i])))
        return replace(self, walkers=walkers, walks=walks_of(tables))

    # ------------------------------------------------------------------ motion

    @property
    def count(self) -> int:
        """Return the number of circular obstacles ``N``."""
        return int(self.radii.size)

    @property
    def moving(self) -> bool:
        """Whether any obstacle moves (a path of positive length or a non-zero velocity)."""
        velocity = (self.kind == VELOCITY) & np.any(self.velocity != 0.0, axis=-1)
        path = (self.kind == PATH) & (self.arc[:, -1] > 0.0) & (self.speed > 0.0)
        return bool(np.any(velocity | path))

    def _state(self, times) -> Tuple[np.ndarray, np.ndarray]:
        t = np.asarray(times, float).reshape(-1)
        tau = np.maximum(t[:, None] - self.start_time, 0.0)          # (B, N)
        started = t[:, None] >= self.start_time
        is_linear = (self.kind == VELOCITY)[:, None]
        position = np.where(is_linear, self.centres + tau[..., None] * self.velocity,
                            self.centres)
        velocity = np.where(is_linear & started[..., None], self.velocity, 0.0)
        if self.walkers.size:
            position[:, self.walkers], velocity[:, self.walkers] = walk_state(
                tau[:, self.walkers], self.walks)
        return position, velocity

    def centres_at(self, times) -> np.ndarray:
        """
        Return the obstacle centres at each time: ``(B, N, 2)`` [m] for ``(B,)`` times [s].

        Before its ``start_time`` an obstacle is at its ``x, y``.
        """
        return self._state(times)[0]

    def velocities_at(self, times) -> np.ndarray:
        """Return the obstacle velocities ``(B, N, 2)`` [m/s] at ``(B,)`` times [s]."""
        return self._state(times)[1]

    # ------------------------------------------------------------------ walls

    def wall_circles(self, max_radius: float = 0.15) -> Tuple[np.ndarray, np.ndarray]:
        """
        Cover each wall with a chain of equal circles centred on it, none above ``max_radius``.

        A wall of length L gets k = ceil(L / (2 max_radius)) circles of radius L / (2k) at
        the midpoints of k equal pieces, so every point of the segment is inside a circle.

        Parameters
        ----------
        max_radius
            Largest circle radius [m] (> 0).

        Returns
        -------
        tuple of numpy.ndarray
            ``(M, 2)`` centres and ``(M,)`` radii [m].

        """
        if not (max_radius > 0.0 and math.isfinite(max_radius)):
            raise ValueError(f'max_radius = {max_radius!r}: must be > 0 and finite')
        a, b = self.walls[:, :2], self.walls[:, 2:]
        length = np.hypot(*(b - a).T)
        pieces = np.maximum(1, np.ceil(length / (2.0 * max_radius) - 1e-9)).astype(np.int64)
        owner = np.repeat(np.arange(len(self.walls)), pieces)
        first = np.repeat(np.cumsum(pieces) - pieces, pieces)
        index = np.arange(owner.size) - first
        fraction = (index + 0.5) / pieces[owner]
        centres = a[owner] + fraction[:, None] * (b - a)[owner]
        return centres.reshape(-1, 2), (length / (2.0 * pieces))[owner].reshape(-1)

    # ------------------------------------------------------------------ Monte-Carlo

    def jittered(self, rng: np.random.Generator) -> 'World':
        """
        Return a variation: start_time + U(-a, a) (>= 0), speed x (1 + U(-r, r)) per obstacle.

        Draws ``(N, 2)`` uniforms in one call whatever the jitter, so one obstacle's jitter
        does not change another's draw.
        """
        u = rng.uniform(-1.0, 1.0, size=(self.count, 2))
        factor = 1.0 + u[:, 1] * self.jitter[:, 1]
        varied = replace(self, start_time=np.maximum(self.start_time
                                                     + u[:, 0] * self.jitter[:, 0], 0.0),
                         speed=self.speed * factor, velocity=self.velocity * factor[:, None])
        return varied._walked() if np.any(factor[self.kind == PATH] != 1.0) else varied

    # ------------------------------------------------------------------ clearance

    def min_clearance(self, positions: np.ndarray, times: np.ndarray,
                      robot_radius: float) -> np.ndarray:
        """
        Clearance of a disc robot at each sample: distance to the nearest surface [m].

        Against each obstacle where it was at that time (|p - c_i(t)| - r_i - R) and against
        each wall segment (point-to-segment distance - R); +inf with nothing in the world.

        Parameters
        ----------
        positions
            ``(T, 2)`` robot centres [m].
        times
            ``(T,)`` times of the samples [s].
        robot_radius
            Robot body radius R [m].

        Returns
        -------
        numpy.ndarray
            ``(T,)`` clearances [m] (negative: overlap).

        """
        positions = np.asarray(positions, float).reshape(-1, 2)
        best = np.full(len(positions), np.inf)
        if self.count:
            centres = self.centres_at(times)
            gap = np.hypot(*(positions[:, None, :] - centres).transpose(2, 0, 1)) - self.radii
            best = np.minimum(best, gap.min(axis=1) - robot_radius)
        if len(self.walls):
            best = np.minimum(best, point_segment_distance(positions, self.walls).min(axis=1)
                              - robot_radius)
        return best


def point_segment_distance(points: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """Return the distance ``(T, W)`` from each point ``(T, 2)`` to each segment ``(W, 4)``."""
    a, b = walls[:, :2], walls[:, 2:]
    edge = b - a
    square = np.einsum('wi,wi->w', edge, edge)
    rel = points[:, None, :] - a
    u = np.clip(np.einsum('twi,wi->tw', rel, edge) / np.where(square > 0, square, 1.0), 0, 1)
    return np.linalg.norm(rel - u[..., None] * edge, axis=-1)


def segment_entry(start: np.ndarray, step: np.ndarray, centres: np.ndarray,
                  radius: np.ndarray) -> np.ndarray:
    """
    Fraction t in [0, 1] at which ``start + t step`` first enters each disc, else inf.

    ``start``, ``step`` ``(T, 2)``; ``centres`` ``(T, N, 2)``; ``radius`` ``(T, N)``.
    A start already inside a disc enters at t = 0.  Returns ``(T, N)``.
    """
    rel = start[:, None, :] - centres
    a = np.einsum('ti,ti->t', step, step)[:, None]
    b = 2.0 * np.einsum('ti,tni->tn', step, rel)
    c = np.einsum('tni,tni->tn', rel, rel) - radius ** 2
    disc = b * b - 4.0 * a * c
    with np.errstate(invalid='ignore', divide='ignore'):
        t = (-b - np.sqrt(np.maximum(disc, 0.0))) / (2.0 * a)
    hit = (disc >= 0.0) & (a > 0.0) & (t >= 0.0) & (t <= 1.0)
    return np.where(c <= 0.0, 0.0, np.where(hit, t, np.inf))


def moving_disc_entry(start: np.ndarray, step: np.ndarray, centres0: np.ndarray,
                      centres1: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """
    Fraction s in [0, 1] of one cycle at which a moving robot first touches a moving disc.

    Robot p(s) = start + s step and centre c(s) = c0 + s (c1 - c0), both linear over the cycle;
    contact is the smaller root of |p(s) - c(s)| = radius (s = 0 when already touching).

    Parameters
    ----------
    start, step
        ``(T, 2)`` robot position and displacement over the cycle [m].
    centres0, centres1
        ``(T, N, 2)`` disc centres at the cycle's start and end [m].
    radius
        ``(T, N)`` disc radius plus robot radius [m].

    Returns
    -------
    numpy.ndarray
        ``(T, N)`` fractions, +inf where there is no contact within the cycle.

    """
    rel = start[:, None, :] - centres0
    move = step[:, None, :] - (centres1 - centres0)
    a = np.einsum('tni,tni->tn', move, move)
    b = 2.0 * np.einsum('tni,tni->tn', move, rel)
    c = np.einsum('tni,tni->tn', rel, rel) - radius ** 2
    disc = b * b - 4.0 * a * c
    with np.errstate(invalid='ignore', divide='ignore'):
        s = (-b - np.sqrt(np.maximum(disc, 0.0))) / (2.0 * a)
    hit = (disc >= 0.0) & (a > 0.0) & (s >= 0.0) & (s <= 1.0)
    return np.where(c <= 0.0, 0.0, np.where(hit, s, np.inf))


def capsule_entry(start: np.ndarray, step: np.ndarray, walls: np.ndarray,
                  radius: float) -> np.ndarray:
    """
    Fraction s in [0, 1] at which ``start + s step`` first comes within ``radius`` of a wall.

    The set within ``radius`` of a segment is a capsule: two end discs and a strip; the entry
    is the earliest of the discs' entries and the strip's (the signed distance to the wall's
    line is linear in s), 0 when the start is already inside.

    Parameters
    ----------
    start, step
        ``(T, 2)`` robot position and displacement [m].
    walls
        ``(W, 4)`` segments [m].
    radius
        Robot radius [m].

    Returns
    -------
    numpy.ndarray
        ``(T, W)`` fractions, +inf where the segment stays clear.

    """
    a, b = walls[:, :2], walls[:, 2:]
    edge = b - a
    length = np.hypot(*edge.T)
    unit = edge / np.where(length > 0, length, 1.0)[:, None]
    normal = np.stack([-unit[:, 1], unit[:, 0]], -1)
    rel = start[:, None, :] - a                                     # (T, W, 2)
    along0 = np.einsum('twi,wi->tw', rel, unit)
    along_rate = step @ unit.T
    side0 = np.einsum('twi,wi->tw', rel, normal)
    side_rate = step @ normal.T
    best = np.full(side0.shape, np.inf)
    with np.errstate(invalid='ignore', divide='ignore'):
        for offset in (radius, -radius):
            s = (offset - side0) / side_rate
            along = along0 + s * along_rate
            ok = (side_rate != 0) & (s >= 0) & (s <= 1) & (along >= 0) & (along <= length)
            best = np.minimum(best, np.where(ok, s, np.inf))
    trials = start.shape[0]
    end_radius = np.full((trials, len(walls)), float(radius))
    for end in (a, b):
        ends = np.broadcast_to(end, (trials,) + end.shape)
        best = np.minimum(best, segment_entry(start, step, ends, end_radius))
    inside = point_segment_distance(start.reshape(trials, 2), walls) <= radius
    return np.where(inside, 0.0, best)


def stack_worlds(worlds: Sequence[World]) -> World:
    """
    Concatenate worlds of the same shape (e.g. jittered trials) into one of ``T x N`` obstacles.

    ``centres_at(t).reshape(T, N, 2)`` then gives each trial's obstacles in one call; the walls
    are the first world's (jitter does not move walls).
    """
    width = max(w.route.shape[1] for w in worlds)

    def pad(array):
        extra = width - array.shape[1]
        if not extra:
            return array
        last = np.repeat(array[:, -1:], extra, axis=1)
        return np.concatenate([array, last], axis=1)

    return World(centres=np.concatenate([w.centres for w in worlds]),
                 radii=np.concatenate([w.radii for w in worlds]),
                 kind=np.concatenate([w.kind for w in worlds]),
                 velocity=np.concatenate([w.velocity for w in worlds]),
                 route=np.concatenate([pad(w.route) for w in worlds]),
                 arc=np.concatenate([pad(w.arc) for w in worlds]),
                 speed=np.concatenate([w.speed for w in worlds]),
                 after=np.concatenate([w.after for w in worlds]),
                 start_time=np.concatenate([w.start_time for w in worlds]),
                 jitter=np.concatenate([w.jitter for w in worlds]),
                 walls=worlds[0].walls,
                 accel=np.concatenate([w.accel for w in worlds]),
                 walkers=np.concatenate([w.walkers + first for w, first in zip(
                     worlds, np.cumsum([0] + [w.count for w in worlds[:-1]]))]),
                 walks=stack_walks([w.walks for w in worlds]))


class WorldBatch:
    """
    ``T`` worlds of the same shape (one per trial) for the offline models, stacked once.

    The planner sees the moving discs where they are at each cycle's time and each wall as
    the circle of its chain nearest to the robot (:meth:`planner_obstacles`: a chain repels
    like one surface, as :func:`ripf_nav.core.perception.scan_circles.nearest_in_cluster` makes
    scan chains do); collisions (:meth:`entry`) and clearances (:meth:`clearance`) are judged
    against the true discs and segments.
    """

    def __init__(self, worlds: Sequence[World], wall_radius: float = 0.15) -> None:
        self.trials = len(worlds)
        self.per_trial = worlds[0].count
        self.stacked = stack_worlds(worlds)
        self.radii = self.stacked.radii.reshape(self.trials, self.per_trial)
        #: (T, N) the obstacle moves (a person: VELOCITY or PATH), for person-only statistics
        self.moving = (self.stacked.kind != STATIC).reshape(self.trials, self.per_trial)
        self.walls = self.stacked.walls
        self.wall_centres, self.wall_radii = self.stacked.wall_circles(wall_radius)
        edge = self.walls[:, 2:] - self.walls[:, :2]
        length = np.hypot(*edge.T)
        self._pieces = np.maximum(1, np.ceil(length / (2.0 * wall_radius) - 1e-9)
                                  ).astype(np.int64)
        self._first = np.cumsum(self._pieces) - self._pieces

    def centres_at(self, time: float) -> np.ndarray:
        """Return each trial's disc centres at ``time`` [s]: ``(T, N, 2)``."""
        return self.stacked.centres_at([time]).reshape(self.trials, self.per_trial, 2)

    def planner_obstacles(self, centres: np.ndarray, positions: np.ndarray
                          ) -> Tuple[np.ndarray, np.ndarray]:
        """
        Return what the planner repels from: the discs, then one chain circle per wall.

        The chain's circles are equal and evenly spaced along the wall, so the one nearest to
        the robot is the one whose piece holds the robot's projection onto the segment.

        Parameters
        ----------
        centres
            ``(T, N, 2)`` disc centres now [m].
        positions
            ``(T, 2)`` robot positions [m].

        Returns
        -------
        tuple of numpy.ndarray
            ``(T, N + W, 2)`` centres and ``(T, N + W)`` radii [m].

        """
        if not len(self.walls):
            return centres, self.radii
        a = self.walls[:, :2]
        edge = self.walls[:, 2:] - a
        square = np.einsum('wi,wi->w', edge, edge)
        u = np.clip(np.einsum('twi,wi->tw', positions[:, None, :] - a, edge) / square, 0.0, 1.0)
        piece = np.minimum(np.floor(u * self._pieces), self._pieces - 1).astype(np.int64)
        index = self._first + piece
        return (np.concatenate([centres, self.wall_centres[index]], axis=1),
                np.concatenate([self.radii, self.wall_radii[index]], axis=1))

    def entry(self, start: np.ndarray, step: np.ndarray, centres0: np.ndarray,
              centres1: np.ndarray, robot_radius: float) -> np.ndarray:
        """Return the earliest contact fraction ``(T,)`` of one cycle (inf: none)."""
        best = np.full(len(start), np.inf)
        if self.per_trial:
            best = np.minimum(best, moving_disc_entry(start, step, centres0, centres1,
                                                      self.radii + robot_radius).min(axis=1))
        if len(self.walls):
            best = np.minimum(best, capsule_entry(start, step, self.walls,
                                                  robot_radius).min(axis=1))
        return best

    def clearance(self, positions: np.ndarray, centres: np.ndarray, robot_radius: float
                  ) -> Tuple[np.ndarray, np.ndarray]:
        """
        Return the robot-body clearances ``(T,)``: to the discs and the walls, and to people.

        People are the moving discs (:attr:`moving`); +inf where a trial has none.  One distance
        matrix serves both.
        """
        best = np.full(len(positions), np.inf)
        people = best
        if self.per_trial:
            gap = np.linalg.norm(positions[:, None, :] - centres, axis=-1) - self.radii
            best = np.minimum(best, gap.min(axis=1) - robot_radius)
            if self.moving.any():
                people = np.where(self.moving, gap, np.inf).min(axis=1) - robot_radius
        if len(self.walls):
            best = np.minimum(best, point_segment_distance(positions, self.walls).min(axis=1)
                              - robot_radius)
        return best, people

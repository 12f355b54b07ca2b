"""
Maps where no path exists: why a disc map has no collision-free path from start to goal.

The robot (a disc of radius ``robot_radius``) moves among circular obstacles, so its centre moves
in the free space: the plane (or the open rectangle ``bounds``) minus every obstacle disc grown
by the robot radius.  A run succeeds when the centre comes within ``goal_tolerance`` of the goal.
:func:`no_path_reasons` returns, per map, one of :data:`REASONS`:

* ``goal_covered``: the whole goal tolerance disc lies inside a grown disc (the goal is inside
  an obstacle deeper than the tolerance), or inside several together (no sample point of it,
  below, is free);
* ``start_covered``: the start lies in a grown disc;
* ``separated``: start and goal region are free but in different components of the free
  space: the start or the goal enclosed by a ring of overlapping discs, or (with ``bounds``) a
  chain of discs from one side of the rectangle to another cutting them apart.

The separation test is exact up to floating point, without a grid.  The obstacles (grown discs
and, with ``bounds``, the outside of the rectangle as four closed slabs, all convex) form a graph
whose edges join overlapping sets; each edge is drawn as a polyline inside the union (two
overlapping discs contain the segment between their centres).  By the nerve theorem the cycles
of this graph generate the loops of the union, and two free points lie in different free
components exactly when some loop winds round them a different number of times.  A spanning
tree gives the cycle basis (one cycle per non-tree edge) and the winding numbers follow from
the angles the edges subtend (:func:`_winding_numbers`).  Discs that only touch count as
overlapping: a gap of zero width is closed (conservative towards "no path").

The goal region is the tolerance disc minus the grown discs; when the goal point itself is
covered, points of the tolerance disc (two rings of :data:`GOAL_SAMPLES`) stand for it, so a
free sliver narrower than their spacing (2 pi tolerance / 72) can be missed and such a map is
reported ``separated`` (or ``goal_covered`` if no sample is free): again conservative towards
"no path".
"""

from __future__ import annotations

import math
from typing import List, Optional, Sequence, Tuple

import numpy as np

#: Reason codes, index = code: 0 a path exists.
REASONS = ('path', 'goal_covered', 'start_covered', 'separated')
PATH, GOAL_COVERED, START_COVERED, SEPARATED = range(4)
#: Points per ring standing for a covered goal point (rings at 0.5 and 0.999 tolerance).
GOAL_SAMPLES = 72


def no_path_reasons(start: np.ndarray, goal: np.ndarray, centres: np.ndarray,
                    radii: np.ndarray, robot_radius: float = 0.0, goal_tolerance: float = 0.0,
                    bounds: Optional[Sequence[float]] = None) -> np.ndarray:
    """
    Return why each map has no path (an index into :data:`REASONS`; 0 where a path exists).

    Parameters
    ----------
    start : numpy.ndarray
        ``(T, 2)`` (or ``(T, 3)`` poses; the yaw is ignored) start positions [m].
    goal : numpy.ndarray
        ``(T, 2)`` goals [m].
    centres : numpy.ndarray
        ``(T, N, 2)`` obstacle centres [m].
    radii : numpy.ndarray
        ``(T, N)`` obstacle radii [m].
    robot_radius : float
        Grows every obstacle [m].
    goal_tolerance : float
        Radius of the goal disc a run must reach [m].
    bounds : sequence of float, optional
        ``xmin, xmax, ymin, ymax``: the robot's centre stays inside this rectangle (start and
        goal must lie strictly inside); None: the plane.

    Returns
    -------
    numpy.ndarray
        ``(T,)`` int codes: goal_covered by one disc, then start_covered, then goal_covered by
        several discs or separated.

    """
    start = np.asarray(start, float)[..., :2]
    goal = np.asarray(goal, float)[..., :2]
    centres = np.asarray(centres, float)
    grown = np.asarray(radii, float) + robot_radius
    if bounds is not None:
        xmin, xmax, ymin, ymax = (float(b) for b in bounds)
        for name, points in (('start', start), ('goal', goal)):
            inside = ((points[:, 0] > xmin) & (points[:, 0] < xmax)
                      & (points[:, 1] > ymin) & (points[:, 1] < ymax))
            if not inside.all():
                raise ValueError(f'no_path_reasons: {name} {points[~inside][0].tolist()} is not '
                                 f'strictly inside bounds {list(bounds)}')
    goal_distance = np.linalg.norm(centres - goal[:, None, :], axis=-1)
    start_distance = np.linalg.norm(centres - start[:, None, :], axis=-1)
    codes = np.full(start.shape[0], PATH, int)
    codes[(goal_distance + goal_tolerance < grown).any(-1)] = GOAL_COVERED
    codes[(codes == PATH) & (start_distance <= grown).any(-1)] = START_COVERED
    for t in np.flatnonzero(codes == PATH):
        targets = _goal_points(goal[t], centres[t], grown[t], goal_tolerance)
        if targets.shape[0] == 0:
            codes[t] = GOAL_COVERED
        elif not _connected(start[t], targets, centres[t], grown[t], bounds):
            codes[t] = SEPARATED
    return codes


def count_reasons(codes: np.ndarray) -> dict:
    """Return ``{reason: count}`` for every reason of :data:`REASONS`."""
    return {name: int((np.asarray(codes) == i).sum()) for i, name in enumerate(REASONS)}


def _goal_points(goal: np.ndarray, centres: np.ndarray, grown: np.ndarray,
                 tolerance: float) -> np.ndarray:
    """Free points standing for the goal region: the goal, else samples of its disc."""
    if not (np.linalg.norm(centres - goal, axis=-1) <= grown).any():
        return goal[None, :]
    angle = np.linspace(0.0, 2.0 * math.pi, GOAL_SAMPLES, endpoint=False)
    ring = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    points = goal + np.concatenate([0.5 * tolerance * ring, 0.999 * tolerance * ring])
    free = ~(np.linalg.norm(points[:, None, :] - centres, axis=-1) <= grown).any(-1)
    return points[free]


def _connected(start: np.ndarray, targets: np.ndarray, centres: np.ndarray, grown: np.ndarray,
               bounds: Optional[Sequence[float]]) -> bool:
    """Whether the free point ``start`` shares a free component with any of ``targets``."""
    if targets.shape[0] == 0:
        return False
    vertices, edges = _obstacle_graph(centres, grown, bounds)
    if not edges:
        return True
    points = np.concatenate([start[None, :], targets])
    winding = _winding_numbers(points, len(vertices), edges)
    if winding.size == 0:
        return True
    return bool((winding[:, 1:] == winding[:, :1]).all(axis=0).any())


def _obstacle_graph(centres: np.ndarray, grown: np.ndarray, bounds: Optional[Sequence[float]]
                    ) -> Tuple[List[int], List[Tuple[int, int, np.ndarray]]]:
    """
    Return the vertices and the edges ``(u, v, polyline from u to v)`` of the obstacle graph.

    Vertices 0..N-1 are the grown discs (drawn at their centres); with ``bounds``, N..N+3 are
    the slabs left, right, bottom, top outside the rectangle, each drawn at a point outside its
    side; a disc meets a slab when it reaches the side's line (its polyline goes through the
    slab's point nearest the centre), adjacent slabs meet at the rectangle's corners.
    """
    n = centres.shape[0]
    gap = np.linalg.norm(centres[:, None, :] - centres[None, :, :], axis=-1)
    i, j = np.nonzero(np.triu(gap <= grown[:, None] + grown[None, :], k=1))
    edges = [(int(a), int(b), np.array([centres[a], centres[b]])) for a, b in zip(i, j)]
    vertices = list(range(n))
    if bounds is None:
        return vertices, edges
    xmin, xmax, ymin, ymax = (float(b) for b in bounds)
    span = max(xmax - xmin, ymax - ymin)
    xmid, ymid = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
    slab_points = np.array([[xmin - span, ymid], [xmax + span, ymid],
                            [xmid, ymin - span], [xmid, ymax + span]])
    vertices += [n, n + 1, n + 2, n + 3]
    x, y = centres[:, 0], centres[:, 1]
    reach = (x - grown <= xmin, x + grown >= xmax, y - grown <= ymin, y + grown >= ymax)
    for k in range(4):
        for d in np.flatnonzero(reach[k]):
            nearest = centres[d].copy()
            if k < 2:
                nearest[0] = xmin if k == 0 else xmax
                nearest[0] = min(nearest[0], x[d]) if k == 0 else max(nearest[0], x[d])
            else:
                nearest[1] = ymin if k == 2 else ymax
                nearest[1] = min(nearest[1], y[d]) if k == 2 else max(nearest[1], y[d])
            edges.append((int(d), n + k, np.array([centres[d], nearest, slab_points[k]])))
    for a, b, corner in ((0, 2, (xmin, ymin)), (2, 1, (xmax, ymin)), (1, 3, (xmax, ymax)),
                         (3, 0, (xmin, ymax))):
        edges.append((n + a, n + b, np.array([slab_points[a], corner, slab_points[b]])))
    return vertices, edges


def _winding_numbers(points: np.ndarray, vertex_count: int,
                     edges: List[Tuple[int, int, np.ndarray]]) -> np.ndarray:
    """
    Return ``(C, P)`` winding numbers of the basis cycles (one per non-tree edge) round points.

    Each vertex gets the angle accumulated along the spanning tree from its root; a non-tree
    edge closes a cycle whose angle is the tree angles' difference plus its own, a multiple of
    2 pi.  No point may lie on a polyline (free points never do).
    """
    angles = [_subtended(polyline, points) for _, _, polyline in edges]
    neighbours: List[List[Tuple[int, int, float]]] = [[] for _ in range(vertex_count)]
    for e, (u, v, _) in enumerate(edges):
        neighbours[u].append((v, e, 1.0))
        neighbours[v].append((u, e, -1.0))
    potential: List[Optional[np.ndarray]] = [None] * vertex_count
    tree = set()
    for root in range(vertex_count):
        if potential[root] is not None:
            continue
        potential[root] = np.zeros(points.shape[0])
        stack = [root]
        while stack:
            u = stack.pop()
            for v, e, sign in neighbours[u]:
                if potential[v] is None:
                    potential[v] = potential[u] + sign * angles[e]
                    tree.add(e)
                    stack.append(v)
    cycles = [np.rint((potential[u] + angles[e] - potential[v]) / (2.0 * math.pi))
              for e, (u, v, _) in enumerate(edges) if e not in tree]
    return np.array(cycles, int).reshape(-1, points.shape[0])


def _subtended(polyline: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Signed angle the polyline sweeps as seen from each point, ``(P,)`` [rad]."""
    rel = polyline[None, :, :] - points[:, None, :]
    a, b = rel[:, :-1, :], rel[:, 1:, :]
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = (a * b).sum(-1)
    return np.arctan2(cross, dot).sum(-1)

"""
Clustering and circle fit of scan points, over one scan or the scans of many trials at once.

Steps 4 and 5 of :mod:`ripf_nav.core.perception.scan_circles` (whose docstring states the
rules), written over the points of ``T`` scans laid end to end: trial ``t`` holds the points
``bounds[t]:bounds[t + 1]``, and no cluster, gap, chain or label crosses from one trial to the
next.  :func:`~ripf_nav.core.perception.scan_circles.scan_to_circles` calls them with one trial
and :func:`~ripf_nav.core.perception.scan_circles.scans_to_circles` with a batch; each trial
gets the bits it gets alone (every sum is per cluster or per trial, in the same order), so
the Monte-Carlo's scans and the node's are one computation (``test/test_scan_batch.py``).
"""

from __future__ import annotations

from typing import List, Tuple

import numpy as np

from ripf_nav.core.params import ScanParams


def changes(labels: np.ndarray) -> np.ndarray:
    """Return True where a label differs from the one before (and at the first)."""
    out = np.empty(len(labels), bool)
    out[:1] = True
    np.not_equal(labels[1:], labels[:-1], out=out[1:])
    return out


def _clip(value: np.ndarray, low: float, high: float) -> np.ndarray:
    """Return ``value`` limited to [low, high] (np.clip's result, without its overhead)."""
    return np.minimum(np.maximum(value, low), high)


def _breaks(z: np.ndarray, limit: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return the gap from each point to the next and whether it breaks a cluster.

    The gap from a trial's last point to the next trial's first is one too: it only ever
    marks the next trial's first point, which starts a cluster anyway.
    """
    gaps = np.abs(z[1:] - z[:-1])
    return gaps, gaps > limit[:-1]


def cluster_points(z: np.ndarray, r: np.ndarray, bounds: np.ndarray, params: ScanParams,
                   full_turn: bool):
    """
    Cluster consecutive points of each trial by the obstacle_detector rule (step 4).

    Parameters
    ----------
    z
        ``(M,)`` points as x + iy [m], in beam order within each trial.
    r
        ``(M,)`` their ranges [m].
    bounds
        ``(T + 1,)`` increasing int: trial t's points are ``bounds[t]:bounds[t + 1]`` (each
        at least one).
    params
        Thresholds (:class:`ScanParams`).
    full_turn
        True when the beams cover a whole turn (a trial's last point neighbours its first).

    Returns
    -------
    tuple
        ``order`` (the point order, each trial rolled on a full turn when its last and first
        clusters touch: it starts after its first break; None when no trial rolls), ``gaps``
        ``(M-1,)`` between consecutive points in that order [m] and ``starts`` ``(C,)`` the
        first point of each cluster (every trial's first point among them).

    """
    m = len(z)
    first, last = bounds[:-1], bounds[1:] - 1
    limit = params.group_distance + params.group_proportion * r
    gaps, breaks = _breaks(z, limit)
    order = None
    broken = np.flatnonzero(breaks)
    if full_turn and len(broken):
        size = last - first + 1
        at = np.searchsorted(broken, first)   # each trial's first break: before its last
        head = broken[np.minimum(at, len(broken) - 1)]
        roll = (size > 2) & (at < len(broken)) & (head < last)
        if np.count_nonzero(roll):
            roll &= np.abs(z[first] - z[last]) <= limit[last]      # the closing gap
        if np.count_nonzero(roll):
            # a rolled trial starts after its first break: the closing gap joins its last
            # and first points (an unrolled one keeps its order)
            shift = np.where(roll, head + 1 - first, 0)
            trial = np.repeat(np.arange(len(first)), size)
            order = np.arange(m)
            order -= first[trial]
            order += shift[trial]
            order %= size[trial]
            order += first[trial]
            gaps, breaks = _breaks(z[order], limit[order])
    mark = np.zeros(m, bool)
    mark[first] = True
    mark[1:] |= breaks
    return order, gaps, np.flatnonzero(mark)


def fit_circles(z, sensor, r, gaps, starts, bounds, inc, params: ScanParams
                ) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """
    Fit circles and chains to clustered points (step 5), each trial's labels from 0.

    Points are complex numbers x + iy: for two vectors a and b, conj(a) b has the dot
    product as its real part and the cross product as its imaginary part.

    Parameters
    ----------
    z
        ``(M,)`` points in ``world`` as x + iy [m], clusters contiguous.
    sensor
        ``(M,)`` the LiDAR's position when each point was measured [m].
    r
        ``(M,)`` ranges [m].
    gaps
        ``(M-1,)`` distances between consecutive points [m].
    starts
        ``(C,)`` first point of each cluster.
    bounds
        ``(T + 1,)``: trial t's points (as :func:`cluster_points`).
    inc
        Beam spacing [rad].
    params
        Thresholds (:class:`ScanParams`).

    Returns
    -------
    tuple
        ``(N, 2)`` centres, ``(N,)`` radii and ``(N,)`` cluster labels (from 0 in each
        trial), and ``(T + 1,)`` int: trial t's circles are ``[t]:[t + 1]``.

    """
    m = len(z)
    ends = np.empty_like(starts)
    ends[:-1] = starts[1:] - 1
    ends[-1] = m - 1
    counts = ends - starts + 1
    labels = np.repeat(np.arange(len(starts)), counts)
    first_z, last_z = z[starts], z[ends]
    # a chain: pieces of equal arc length, each at most 2 max_radius long; the arc runs
    # along each trial's points from its first (a sum per trial)
    arc = np.zeros(m)
    for low, high in zip(bounds[:-1].tolist(), bounds[1:].tolist()):
        gaps[low:high - 1].cumsum(out=arc[low + 1:high])
    arc -= arc[starts][labels]
    length = arc[ends]
    single = np.abs(last_z - first_z) <= 2.0 * params.max_radius
    if np.count_nonzero(single) == len(starts):
        p_starts, p_counts, owner = starts, counts, np.arange(len(starts))
        first_piece = owner
    else:
        # whole numbers as floats: piece counts, each point's piece, each cluster's first
        pieces = np.maximum(np.ceil(length / (2.0 * params.max_radius)), 1.0)
        pieces[single] = 1.0
        piece_len = length / pieces
        piece_len[single] = np.inf
        piece = np.minimum(np.floor(arc / piece_len[labels]), (pieces - 1.0)[labels])
        offsets = pieces.cumsum() - pieces
        p_starts = changes(offsets[labels] + piece).nonzero()[0]
        p_counts = np.empty_like(p_starts)
        np.subtract(p_starts[1:], p_starts[:-1], out=p_counts[:-1])
        p_counts[-1] = m - p_starts[-1]
        owner = labels[p_starts]
        first_piece = changes(owner).nonzero()[0]
    centres = np.add.reduceat(z, p_starts) / p_counts
    spread = np.abs(z - np.repeat(centres, p_counts))
    radii = _clip(np.maximum.reduceat(spread, p_starts), params.min_radius, params.max_radius)
    # single clusters: a circle behind the visible arc
    # the visible arc spans the tangent bearings +-theta less half a beam at each end, and
    # sin(theta) = R / (nearest range + R)
    origin = sensor[starts + counts // 2]
    ends_seen = (first_z - origin).conj() * (last_z - origin)
    seen = np.arctan2(np.abs(ends_seen.imag), ends_seen.real)
    sin_half = np.sin(np.minimum(0.5 * (seen + inc), 1.2))
    near = np.minimum.reduceat(r, starts)
    radius = _clip(near * sin_half / (1.0 - sin_half), params.min_radius, params.max_radius)
    middle = 0.5 * (first_z + last_z) - origin
    u = middle / np.maximum(np.abs(middle), 1e-12)
    # each point in its cluster's frame: real part along the middle bearing, imaginary across
    rel = (z - origin[labels]) * u.conj()[labels]
    radius_l = radius[labels]
    perp = np.minimum(np.abs(rel.imag), radius_l)
    depth = np.sqrt(radius_l ** 2 - perp ** 2)
    weight = depth / radius_l + 1e-3
    dist = np.add.reduceat(weight * (rel.real + depth), starts)
    dist /= np.add.reduceat(weight, starts)
    dist = np.where(np.isfinite(dist), dist, near + radius)
    first = first_piece[single]
    centres[first] = (origin + dist * u)[single]
    radii[first] = radius[single]
    centres = centres.view(np.float64).reshape(-1, 2)          # x + iy as (x, y) rows
    first_cluster = np.searchsorted(starts, bounds)     # each trial's first cluster
    if params.min_points > 1:
        keep = counts[owner] >= params.min_points
        owner, centres, radii = owner[keep], centres[keep], radii[keep]
        label = changes(owner).cumsum() - 1
    else:
        label = owner
    circle_bounds = np.searchsorted(owner, first_cluster)
    if len(bounds) > 2 and len(label):          # each trial's labels from 0
        base = label[np.minimum(circle_bounds[:-1], len(label) - 1)]
        label = label - np.repeat(base, np.diff(circle_bounds))
    return centres, radii, label, circle_bounds


def split(values: np.ndarray, bounds: np.ndarray) -> List[np.ndarray]:
    """Return ``values[bounds[t]:bounds[t + 1]]`` for each trial t."""
    edges = bounds.tolist()
    return [values[low:high] for low, high in zip(edges[:-1], edges[1:])]

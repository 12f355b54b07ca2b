"""
Scan to circles: a LaserScan's beams as obstacle circles in ``world``, without ROS.

How the node uses it (one call per received scan)::

    scan = Scan(angle_min=msg.angle_min, angle_increment=msg.angle_increment,
                time_increment=msg.time_increment, scan_time=msg.scan_time,
                range_min=msg.range_min, range_max=msg.range_max,
                ranges=np.asarray(msg.ranges), intensities=np.asarray(msg.intensities),
                stamp=stamp_seconds)
    result = scan_to_circles(scan, pose_times, poses, ScanParams(), now=clock_seconds)
    if not result.accepted:
        log(result.reason)            # keep the previous scan's circles until scan_timeout

``pose_times`` ``(K,)`` and ``poses`` ``(K, 3)`` are the axle poses (x, y, yaw) received so
far on the node's clock (a short history, e.g. the last second).  Steps:

1. Validation: every bad input gives ``accepted = False`` and a reason naming it, never an
   exception or a NaN.
2. Readings: NaN, +-inf and ranges outside [range_min, range_max] (REP 117) or beyond
   ``max_range`` are dropped; so are returns from inside the robot's own footprint.
3. De-skew: beam i is at angle ``angle_min + i angle_increment`` and time
   ``stamp + i time_increment``; each beam is placed with the axle pose at its own time (the
   two poses that bracket it, interpolated, else the nearest end extrapolated by at most
   ``pose_timeout``) and the LiDAR offset ``scan_offset``.
4. Clustering (the obstacle_detector rule): consecutive valid points belong together while
   their gap is at most ``group_distance + group_proportion * range``; on a full turn the last
   and first clusters merge when they touch.
5. Circles: a cluster whose end points are at most ``2 max_radius`` apart is one circle of
   radius ``half width + half beam spacing`` whose centre lies behind the visible arc (each
   point's distance along the bearing of the cluster's middle, corrected for the circle's
   depth, averaged with cosine weights); a longer cluster (a wall, a bed's side) becomes a
   chain of circles along its points, each at most ``max_radius``.

A chain must repel like one surface, not like N points.  ``ScanCircles.cluster`` names the
cluster of each circle; the planner sums eq. (7) over circles (``fields.repulsive_forces``)
after keeping only the nearest circle of each cluster to the robot
(:func:`nearest_in_cluster`), so a wall pushes like its nearest point.

The module is over 400 lines because validation, pose interpolation, clustering and the
circle fit are one pipeline over shared arrays; about half of it is docstrings and reasons.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional, Tuple

import numpy as np

from ripf_nav.core.schema import parameter, validate_fields

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, eq=False)
class Scan:
    """
    One LaserScan as numpy arrays and floats (units of sensor_msgs/LaserScan).

    ``stamp`` [s] is the time of the first beam on the node's clock; ``ranges`` [m] and
    ``intensities`` are ``(B,)`` (``intensities`` may be empty).  No validation here: a bad
    scan is representable, and :func:`scan_to_circles` rejects it with a reason.
    """

    angle_min: float
    angle_increment: float
    time_increment: float
    scan_time: float
    range_min: float
    range_max: float
    ranges: np.ndarray
    intensities: np.ndarray
    stamp: float


@dataclass(frozen=True)
class ScanParams:
    """Thresholds of scan to circles (measured choices, see the module docstring)."""

    max_beams: int = parameter(8192, 'Scans with more beams are rejected', 'beams', 1,
                               1_000_000, integer=True)
    max_range: float = parameter(3.5, 'Readings beyond this are dropped (LDS-02 reports '
                                 'range_max 100)', 'm', 0.0, 1e4)
    group_distance: float = parameter(0.1, 'Clustering: constant part of the largest gap '
                                      'between neighbouring points of one obstacle', 'm',
                                      0.0, 10.0)
    group_proportion: float = parameter(0.05, 'Clustering: part of the largest gap that '
                                        'grows with range (gap <= group_distance + this * '
                                        'range)', 'rad', 0.0, 1.0)
    max_radius: float = parameter(0.25, 'Largest circle; wider clusters become chains', 'm',
                                  0.01, 10.0)
    min_radius: float = parameter(0.03, 'Smallest circle', 'm', 0.0, 10.0)
    min_points: int = parameter(1, 'Clusters with fewer points are dropped', 'points', 1,
                                1000, integer=True)
    pose_timeout: float = parameter(0.25, 'Largest pose extrapolation; a scan with no pose '
                                    'within this of its stamp is rejected', 's', 1e-3, 60.0)
    scan_offset: Tuple[float, ...] = parameter((-0.032, 0.0, 0.0), 'x, y, yaw of the LiDAR '
                                               'frame in the axle frame (Burger base_scan)',
                                               'm, m, rad', -100.0, 100.0, length=(3,))
    footprint_radius: float = parameter(0.105, 'Returns closer than this to the axle '
                                        'midpoint are the robot itself and dropped', 'm',
                                        0.0, 10.0)
    deskew: bool = parameter(True, 'Place each beam with the pose at its own time '
                             '(time_increment); false: every beam at the stamp')
    max_sweep_time: float = parameter(1.0, 'Scans whose beams span more time are rejected',
                                      's', 0.0, 60.0)
    max_stamp_skew: float = parameter(5.0, 'Scans stamped further than this from now are '
                                      'rejected', 's', 0.0, 1e6)

    def __post_init__(self) -> None:
        validate_fields(self)


@dataclass(frozen=True, eq=False)
class ScanCircles:
    """
    Circles seen in one scan, in ``world``.

    ``centres`` ``(N, 2)`` [m], ``radii`` ``(N,)`` [m], ``cluster`` ``(N,)`` int: circles with
    the same value come from one surface (see :func:`nearest_in_cluster`).  ``reason`` says
    why a scan was rejected (``accepted`` False, no circles) or notes an empty scan.
    """

    accepted: bool
    reason: str
    centres: np.ndarray
    radii: np.ndarray
    cluster: np.ndarray
    stamp: float
    beams: int = 0
    valid_beams: int = 0


def _result(accepted: bool, reason: str, stamp: float = math.nan, beams: int = 0,
            valid: int = 0, centres=None, radii=None, cluster=None) -> ScanCircles:
    return ScanCircles(
        accepted, reason,
        np.zeros((0, 2)) if centres is None else centres,
        np.zeros(0) if radii is None else radii,
        np.zeros(0, np.int64) if cluster is None else cluster,
        stamp, beams, valid)


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """
    Wrap angles to [-pi, pi).

    Parameters
    ----------
    angle
        Angles [rad], any shape.

    Returns
    -------
    numpy.ndarray
        The same angles in [-pi, pi) [rad].

    """
    return (np.asarray(angle, float) + math.pi) % TWO_PI - math.pi


def poses_at(times: np.ndarray, pose_times: np.ndarray, poses: np.ndarray,
             pose_timeout: float) -> np.ndarray:
    """
    Interpolate or extrapolate the pose history at each time.

    A time bracketed by two poses gets their linear interpolation (yaw along the shorter
    arc); a time after the last pose (before the first) gets the last (first) pose moved on
    with the velocity of the last (first) two poses for at most ``pose_timeout``.

    Parameters
    ----------
    times
        ``(B,)`` query times [s].
    pose_times
        ``(K,)`` increasing pose times [s], K >= 1.
    poses
        ``(K, 3)`` poses x, y, yaw [m, m, rad].
    pose_timeout
        Largest extrapolation [s].

    Returns
    -------
    numpy.ndarray
        ``(B, 3)`` poses [m, m, rad].

    """
    k = len(pose_times)
    idx = np.searchsorted(pose_times, times, side='right')
    lo = np.clip(idx - 1, 0, k - 1)
    hi = np.clip(idx, 0, k - 1)
    gap = pose_times[hi] - pose_times[lo]
    inside = (idx > 0) & (idx < k) & (gap > 0.0)
    frac = np.where(inside, (times - pose_times[lo]) / np.where(gap > 0.0, gap, 1.0), 0.0)
    delta = poses[hi] - poses[lo]
    delta[:, 2] = wrap_angle(delta[:, 2])
    out = poses[lo] + frac[:, None] * delta
    if k >= 2:
        for end, sign in ((-1, 1.0), (0, -1.0)):
            a, b = (k - 2, k - 1) if end == -1 else (0, 1)
            span = pose_times[b] - pose_times[a]
            if span <= 0.0:
                continue
            rate = (poses[b] - poses[a]) / span
            rate[2] = wrap_angle(poses[b, 2] - poses[a, 2]) / span
            mask = (idx == k) if end == -1 else (idx == 0)
            ahead = np.minimum(sign * (times[mask] - pose_times[end]), pose_timeout)
            out[mask] = poses[end] + sign * np.maximum(ahead, 0.0)[:, None] * rate
    return out


def _finite_float(name: str, value) -> Tuple[Optional[float], str]:
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None, f'{name} = {value!r} is not a number'
    if not math.isfinite(number):
        return None, f'{name} = {number!r} is not finite'
    return number, ''


def _check_scan(scan: Scan, params: ScanParams, now: Optional[float]):
    """Return (ranges, scalars, '') or (None, None, reason) for a bad scan."""
    try:
        ranges = np.asarray(scan.ranges, dtype=float).ravel()
        intensities = np.asarray(scan.intensities, dtype=float).ravel()
    except (TypeError, ValueError) as error:
        return None, None, f'ranges or intensities are not numbers: {error}'
    n = ranges.size
    if n == 0:
        return None, None, 'empty scan: no beams'
    if n > params.max_beams:
        return None, None, f'{n} beams exceed max_beams = {params.max_beams}'
    if intensities.size not in (0, n):
        return None, None, (f'ranges has {n} values but intensities {intensities.size} '
                            '(must be equal or empty)')
    values = {}
    for name in ('stamp', 'angle_min', 'angle_increment', 'time_increment', 'scan_time',
                 'range_min', 'range_max'):
        values[name], reason = _finite_float(name, getattr(scan, name))
        if reason:
            return None, None, reason
    inc = values['angle_increment']
    if inc == 0.0:
        return None, None, 'angle_increment is 0: beams have no direction'
    if abs(inc) * (n - 1) > TWO_PI + abs(inc) * 1.001:
        return None, None, (f'{n} beams of {inc:.6g} rad span '
                            f'{abs(inc) * (n - 1):.3f} rad, more than one turn')
    if values['range_min'] < 0.0 or values['range_max'] <= values['range_min']:
        return None, None, (f'range_min = {values["range_min"]:g}, range_max = '
                            f'{values["range_max"]:g}: need 0 <= range_min < range_max')
    sweep = abs(values['time_increment']) * (n - 1)
    if sweep > params.max_sweep_time:
        return None, None, (f'beams span {sweep:.3g} s (time_increment '
                            f'{values["time_increment"]:.3g} s), more than max_sweep_time = '
                            f'{params.max_sweep_time:g} s')
    if now is not None and abs(values['stamp'] - now) > params.max_stamp_skew:
        return None, None, (f'stamp {values["stamp"]:.3f} s is {values["stamp"] - now:+.3f} s '
                            f'from now, beyond max_stamp_skew = {params.max_stamp_skew:g} s')
    return ranges, values, ''


def _check_poses(pose_times, poses, stamp: float, timeout: float):
    """Return (times, poses, '') with finite, sorted poses, or (None, None, reason)."""
    try:
        times = np.asarray(pose_times, dtype=float).ravel()
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    except (TypeError, ValueError) as error:
        return None, None, f'pose history is not numbers: {error}'
    if len(times) != len(poses):
        return None, None, f'{len(times)} pose times but {len(poses)} poses'
    finite = np.isfinite(times) & np.isfinite(poses).all(axis=1)
    times, poses = times[finite], poses[finite]
    if times.size == 0:
        return None, None, 'no pose received yet'
    if np.any(np.diff(times) < 0.0):
        order = np.argsort(times, kind='stable')
        times, poses = times[order], poses[order]
    offset = times - stamp
    nearest = offset[np.argmin(np.abs(offset))]
    if abs(nearest) > timeout:
        return None, None, (f'no pose within pose_timeout = {timeout:g} s of the scan stamp '
                            f'{stamp:.3f} s: the nearest pose is {abs(nearest):.3f} s '
                            f'{"later" if nearest > 0 else "earlier"} (are the mocap host '
                            'and robot clocks synchronised?)')
    return times, poses, ''


def _cluster_labels(points: np.ndarray, rng: np.ndarray, params: ScanParams,
                    full_turn: bool) -> Tuple[np.ndarray, np.ndarray]:
    """Return the point order (rolled on a full turn) and the cluster label of each point."""
    m = len(points)
    order = np.arange(m)

    def breaks_of(pts, r):
        gaps = np.hypot(*(pts[1:] - pts[:-1]).T)
        return gaps > params.group_distance + params.group_proportion * r[:-1]

    breaks = breaks_of(points, rng)
    if full_turn and m > 2 and breaks.any():
        closing = np.hypot(*(points[0] - points[-1]))
        if closing <= params.group_distance + params.group_proportion * rng[-1]:
            order = np.roll(order, -(int(np.argmax(breaks)) + 1))
            breaks = breaks_of(points[order], rng[order])
    return order, np.concatenate([[0], np.cumsum(breaks)])


def scan_to_circles(scan: Scan, pose_times: np.ndarray, poses: np.ndarray,
                    params: ScanParams, now: Optional[float] = None) -> ScanCircles:
    """
    Turn one scan into obstacle circles in ``world``.

    Parameters
    ----------
    scan
        The scan (:class:`Scan`); ``stamp`` on the same clock as ``pose_times``.
    pose_times
        ``(K,)`` times of the axle poses received so far [s].
    poses
        ``(K, 3)`` axle poses x, y, yaw in ``world`` [m, m, rad].
    params
        Thresholds (:class:`ScanParams`).
    now
        The node's current time [s]; when given, scans stamped more than ``max_stamp_skew``
        away are rejected.

    Returns
    -------
    ScanCircles
        Accepted circles with their cluster labels, or a rejection with its reason.

    """
    ranges, values, reason = _check_scan(scan, params, now)
    if reason:
        return _result(False, reason)
    n, stamp = ranges.size, values['stamp']
    times_ok, hist, reason = _check_poses(pose_times, poses, stamp, params.pose_timeout)
    if reason:
        return _result(False, reason, stamp, n)
    nan = np.isnan(ranges)
    in_range = ((ranges >= values['range_min']) & (ranges <= values['range_max'])
                & (ranges <= params.max_range))
    if not in_range.any():
        posinf = int(np.count_nonzero(ranges == np.inf))
        counts = (f'{int(nan.sum())} NaN, {posinf} +inf, {n - int(nan.sum()) - posinf} other '
                  f'outside [{values["range_min"]:g}, '
                  f'{min(values["range_max"], params.max_range):g}] m')
        if np.count_nonzero(ranges > min(values['range_max'], params.max_range)) == n:
            return _result(True, f'no return within range ({counts})', stamp, n)
        return _result(False, f'no valid reading in {n} beams ({counts})', stamp, n)
    index = np.flatnonzero(in_range)
    r = ranges[index]
    inc = values['angle_increment']
    angle = values['angle_min'] + index * inc
    ox, oy, oyaw = params.scan_offset
    # in the axle frame: drop the robot's own body
    lx = ox + r * np.cos(oyaw + angle)
    ly = oy + r * np.sin(oyaw + angle)
    outside = np.hypot(lx, ly) >= params.footprint_radius
    index, r, angle, lx, ly = (a[outside] for a in (index, r, angle, lx, ly))
    if index.size == 0:
        return _result(True, 'every return is inside the robot footprint', stamp, n)
    step = values['time_increment'] if params.deskew else 0.0
    pose = poses_at(stamp + index * step, times_ok, hist, params.pose_timeout)
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    points = np.stack([pose[:, 0] + c * lx - s * ly, pose[:, 1] + s * lx + c * ly], axis=1)
    sensor = np.stack([pose[:, 0] + c * ox - s * oy, pose[:, 1] + s * ox + c * oy], axis=1)
    full_turn = abs(inc) * n >= TWO_PI - 1.5 * abs(inc)
    order, labels = _cluster_labels(points, r, params, full_turn)
    points, sensor, r = points[order], sensor[order], r[order]
    centres, radii, cluster = _circles(points, sensor, r, labels, abs(inc), params)
    return _result(True, '', stamp, n, int(index.size), centres, radii, cluster)


def _changes(labels: np.ndarray) -> np.ndarray:
    """Return True where a label differs from the one before (and at the first)."""
    out = np.empty(len(labels), bool)
    out[:1] = True
    np.not_equal(labels[1:], labels[:-1], out=out[1:])
    return out


def _circles(points, sensor, r, labels, inc, params: ScanParams):
    """Fit circles and chains to labelled points; see the module docstring, step 5."""
    m = len(points)
    starts = np.flatnonzero(_changes(labels))
    counts = np.diff(np.append(starts, m))
    ends = starts + counts - 1
    width = np.hypot(*(points[ends] - points[starts]).T)
    seg = np.concatenate(([0.0], np.hypot(*(points[1:] - points[:-1]).T)))
    arc = np.cumsum(seg)
    arc -= arc[starts][labels]
    length = arc[ends]
    single = width <= 2.0 * params.max_radius
    pieces = np.where(single, 1, np.ceil(length / (2.0 * params.max_radius))).astype(np.int64)
    pieces = np.maximum(pieces, 1)
    piece_len = np.where(single, np.inf, length / pieces)
    piece = np.minimum(np.floor(arc / piece_len[labels]), pieces[labels] - 1).astype(np.int64)
    offsets = np.concatenate(([0], np.cumsum(pieces)))
    piece_label = offsets[labels] + piece
    p_starts = np.flatnonzero(_changes(piece_label))
    p_counts = np.diff(np.append(p_starts, m))
    owner = labels[p_starts]
    centroid = np.add.reduceat(points, p_starts, axis=0) / p_counts[:, None]
    spread = np.hypot(*(points - centroid[np.repeat(np.arange(len(p_starts)), p_counts)]).T)
    radii = np.clip(np.maximum.reduceat(spread, p_starts), params.min_radius,
                    params.max_radius)
    centres = centroid
    # single clusters: a circle behind the visible arc
    # the visible arc spans the tangent bearings +-theta less half a beam at each end, and
    # sin(theta) = R / (nearest range + R)
    origin = sensor[starts + counts // 2]
    to_a, to_b = points[starts] - origin, points[ends] - origin
    seen = np.arctan2(np.abs(to_a[:, 0] * to_b[:, 1] - to_a[:, 1] * to_b[:, 0]),
                      np.einsum('ij,ij->i', to_a, to_b))
    sin_half = np.sin(np.minimum(0.5 * (seen + inc), 1.2))
    near = np.minimum.reduceat(r, starts)
    radius = np.clip(near * sin_half / (1.0 - sin_half), params.min_radius, params.max_radius)
    middle = 0.5 * (points[starts] + points[ends]) - origin
    u = middle / np.maximum(np.hypot(*middle.T), 1e-12)[:, None]
    v = points - origin[labels]
    along = np.einsum('ij,ij->i', v, u[labels])
    perp = np.minimum(np.abs(v[:, 0] * u[labels, 1] - v[:, 1] * u[labels, 0]), radius[labels])
    depth = np.sqrt(radius[labels] ** 2 - perp ** 2)
    weight = depth / radius[labels] + 1e-3
    dist = np.add.reduceat(weight * (along + depth), starts) / np.add.reduceat(weight, starts)
    dist = np.where(np.isfinite(dist), dist, near + radius)
    circle = origin + dist[:, None] * u
    first_piece = offsets[:-1]
    centres[first_piece[single]] = circle[single]
    radii[first_piece[single]] = radius[single]
    keep = counts[owner] >= params.min_points
    _, cluster = np.unique(owner[keep], return_inverse=True)
    return centres[keep], radii[keep], cluster.astype(np.int64)


def nearest_in_cluster(position: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                       cluster: np.ndarray, distance_mode: str = 'center') -> np.ndarray:
    """
    Return the index of each cluster's circle nearest to the robot.

    The planner sums eq. (7) over ``centres[i], radii[i]`` for the returned ``i`` only, so a
    chain of circles along a wall repels like the wall's nearest point, not like N points.

    Parameters
    ----------
    position
        ``(2,)`` robot position [m].
    centres, radii, cluster
        ``(N, 2)``, ``(N,)`` and ``(N,)`` from :class:`ScanCircles`.
    distance_mode
        ``center`` or ``surface``, as ``PlannerParams.distance_mode``.

    Returns
    -------
    numpy.ndarray
        ``(C,)`` int indices, one per cluster, in cluster order.

    """
    centres = np.asarray(centres, float).reshape(-1, 2)
    if len(centres) == 0:
        return np.zeros(0, np.int64)
    rho = np.hypot(*(centres - np.asarray(position, float)).T)
    if distance_mode == 'surface':
        rho = rho - np.asarray(radii, float)
    cluster = np.asarray(cluster)
    order = np.lexsort((rho, cluster))
    first = _changes(cluster[order])
    return order[first]

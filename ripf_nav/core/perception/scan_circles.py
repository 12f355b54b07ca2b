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
after keeping only the nearest circle of each cluster (each side's, ``scan_wall_sides``:
:func:`nearest_in_cluster`), so a wall pushes like its nearest point.

Inside the pipeline points are complex numbers x + iy: a rotation is one product, and
conj(a) b holds the dot (real) and cross (imaginary) products of two vectors, so one scan costs
a fixed few dozen numpy calls whatever its beam count (``python -m benchmarks.scan_circles``).
Steps 4 and 5 are :mod:`ripf_nav.core.perception.scan_fit`'s, written over the points of many
scans laid end to end: :func:`scans_to_circles` places, clusters and fits the scans of a
Monte-Carlo's trials at once, each trial with the bits :func:`scan_to_circles` gives it.

The module is over 400 lines because validation and pose interpolation feed one pipeline,
for one scan and for a batch; about half of it is docstrings and reasons.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import List, Optional, Tuple

import numpy as np

from ripf_nav.core.params import ScanParams
from ripf_nav.core.perception.scan_fit import changes, cluster_points, fit_circles, split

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


@dataclass(frozen=True, eq=False)
class ScanCircles:
    """
    Circles seen in one scan, in ``world``.

    ``centres`` ``(N, 2)`` [m], ``radii`` ``(N,)`` [m], ``cluster`` ``(N,)`` int: circles with
    the same value come from one surface (see :func:`nearest_in_cluster`).  ``reason`` says
    why a scan was rejected (``accepted`` False, no circles) or notes an empty scan.
    ``unswept`` is the sector a full-turn sweep did not cover (:func:`unswept_sector`) or None.
    """

    accepted: bool
    reason: str
    centres: np.ndarray
    radii: np.ndarray
    cluster: np.ndarray
    stamp: float
    beams: int = 0
    valid_beams: int = 0
    unswept: Optional[Tuple[float, float, float, float]] = None


def _result(accepted: bool, reason: str, stamp: float = math.nan, beams: int = 0,
            valid: int = 0, centres=None, radii=None, cluster=None,
            unswept=None) -> ScanCircles:
    return ScanCircles(
        accepted, reason,
        np.zeros((0, 2)) if centres is None else centres,
        np.zeros(0) if radii is None else radii,
        np.zeros(0, np.int64) if cluster is None else cluster,
        stamp, beams, valid, unswept)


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
    with the velocity of the last (first) two poses for at most ``pose_timeout``.  The yaw
    is continuous: unwrapped along the shorter arc of each step, from the first pose of the
    window used, from the earliest time's bracketing pair to the latest's (the two end poses
    beyond the ends).  The result depends on those poses only, not on how far back the history
    goes: a bag replay whose history began before the planner's gives the planner's bits.

    Parameters
    ----------
    times
        ``(B,)`` query times [s].
    pose_times
        ``(K,)`` increasing pose times [s], K >= 1 (a repeated time: the later pose).
    poses
        ``(K, 3)`` poses x, y, yaw [m, m, rad].
    pose_timeout
        Largest extrapolation [s].

    Returns
    -------
    numpy.ndarray
        ``(B, 3)`` poses [m, m, rad].

    """
    times = np.asarray(times, float)
    return poses_of_trials(times, np.array([0, len(times)]), pose_times, poses[None],
                           pose_timeout)


def poses_of_trials(times: np.ndarray, bounds: np.ndarray, pose_times: np.ndarray,
                    poses: np.ndarray, pose_timeout: float) -> np.ndarray:
    """
    Return :func:`poses_at` of the times of ``T`` trials, whose poses share their times.

    Trial t's times are ``times[bounds[t]:bounds[t + 1]]`` and its poses ``poses[t]`` ``(K,
    3)`` at ``pose_times`` ``(K,)``; the window of bracketing poses is that of the earliest
    and latest of all the times, so trial t gets :func:`poses_at`'s bits when its own times
    have those extremes.  ``(len(times), 3)``.
    """
    k = len(pose_times)
    if k > 2 and len(times):            # the bracketing poses (two at least, for the ends)
        low = max(int(np.searchsorted(pose_times, np.min(times), 'right')) - 1, 0)
        high = min(int(np.searchsorted(pose_times, np.max(times), 'left')) + 1, k)
        low = min(low, k - 2)
        high = max(high, low + 2)
        pose_times, poses, k = pose_times[low:high], poses[:, low:high], high - low
    step = wrap_angle(poses[:, 1:, 2] - poses[:, :-1, 2])
    yaw = np.empty(step.shape[:1] + (k,))
    yaw[:, 0] = 0.0
    step.cumsum(axis=1, out=yaw[:, 1:])
    yaw += poses[:, :1, 2]
    first, last = pose_times[0], pose_times[-1]
    clamped = np.minimum(np.maximum(times, first - pose_timeout), last + pose_timeout)
    # one contiguous row per coordinate, returned as (B, 3) columns
    out = np.empty((3, len(clamped)))
    edges = bounds.tolist()
    for t, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        for row, values in enumerate((poses[t, :, 0], poses[t, :, 1], yaw[t])):
            out[row, a:b] = np.interp(clamped[a:b], pose_times, values)
    out = out.T
    # beyond the ends np.interp holds the end pose: move it on with the end velocity
    for end, (a, b) in ((last, (k - 2, k - 1)), (first, (0, 1))):
        away = clamped > last if end == last else clamped < first
        if k < 2 or pose_times[b] <= pose_times[a] or not np.count_nonzero(away):
            continue
        span = pose_times[b] - pose_times[a]
        rate = np.stack([poses[:, b, 0] - poses[:, a, 0], poses[:, b, 1] - poses[:, a, 1],
                         step[:, a]], axis=1) / span
        trial = np.searchsorted(bounds, np.flatnonzero(away), 'right') - 1
        out[away] += (clamped[away] - end)[:, None] * rate[trial]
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
        return None, None, (f'{n} beams exceed max_beams = {params.max_beams} (a Turtlebot3 '
                            'LDS-01 sends 360 a turn, an LDS-02 about 450: a longer scan is '
                            'not one of theirs, and clustering it would hold up the planner)')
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
    numbers = np.count_nonzero(np.isfinite(poses)) + np.count_nonzero(np.isfinite(times))
    if numbers < 4 * len(times):
        # drop the incomplete poses
        finite = np.isfinite(times) & np.isfinite(poses).all(axis=1)
        times, poses = times[finite], poses[finite]
    if times.size == 0:
        return None, None, 'no pose received yet'
    if np.count_nonzero(times[1:] < times[:-1]):
        order = np.argsort(times, kind='stable')
        times, poses = times[order], poses[order]
    if stamp < times[0]:
        # extrapolated back, the sweep would rest on poses this history never had (and a bag
        # replay, whose history may begin earlier, could not give the same circles)
        return None, None, (f'no pose before the scan stamp {stamp:.3f} s: the first pose '
                            f'is {times[0] - stamp:.3f} s later (a scan from before start-up)')
    offset = times - stamp
    nearest = offset[np.abs(offset).argmin()]
    if abs(nearest) > timeout:
        return None, None, (f'no pose within pose_timeout = {timeout:g} s of the scan stamp '
                            f'{stamp:.3f} s: the nearest pose is {abs(nearest):.3f} s '
                            f'{"later" if nearest > 0 else "earlier"} (are the mocap host '
                            'and robot clocks synchronised?)')
    return times, poses, ''


def _unit(angle: np.ndarray) -> np.ndarray:
    """Return cos(angle) + i sin(angle) (a unit complex number per angle)."""
    out = np.empty(np.shape(angle), complex)
    out.real = np.cos(angle)          # contiguous first: faster than strided out=
    out.imag = np.sin(angle)
    return out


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
    top = min(values['range_max'], params.max_range)
    in_range = (ranges >= values['range_min']) & (ranges <= top)
    if not np.count_nonzero(in_range):
        nan = int(np.count_nonzero(np.isnan(ranges)))
        posinf = int(np.count_nonzero(ranges == np.inf))
        counts = (f'{nan} NaN, {posinf} +inf, {n - nan - posinf} other '
                  f'outside [{values["range_min"]:g}, {top:g}] m')
        if np.count_nonzero(ranges > top) == n:
            return _result(True, f'no return within range ({counts})', stamp, n,
                           unswept=unswept_sector(values, n, times_ok, hist, params))
        return _result(False, f'no valid reading in {n} beams ({counts})', stamp, n)
    index = in_range.nonzero()[0]
    r = ranges[index]
    inc = values['angle_increment']
    ox, oy, oyaw = params.scan_offset
    lidar = complex(ox, oy)
    # in the axle frame: drop the robot's own body
    local = lidar + r * _unit(oyaw + (values['angle_min'] + index * inc))
    outside = np.abs(local) >= params.footprint_radius
    if np.count_nonzero(outside) < index.size:
        index, r, local = index[outside], r[outside], local[outside]
        if index.size == 0:
            return _result(True, 'every return is inside the robot footprint', stamp, n,
                           unswept=unswept_sector(values, n, times_ok, hist, params))
    step = values['time_increment'] if params.deskew else 0.0
    # each beam with the axle pose at its own time (one pose for all without de-skew)
    times = stamp + index * step if step != 0.0 else np.array([stamp])
    swept = _full_turn_deskewed(values, n, params)
    if swept:            # the first and last beams' poses too, in the same call
        times = np.concatenate((times, [stamp, stamp + (n - 1) * step]))
    pose = poses_at(times, times_ok, hist, params.pose_timeout)
    unswept = None
    if swept:
        unswept, pose = _sector(values, n, pose[-2:], params), pose[:-2]
    turn = _unit(pose[:, 2])
    axle = pose[:, 0] + 1j * pose[:, 1]
    z = axle + turn * local
    sensor = axle + turn * lidar
    if sensor.size < z.size:
        sensor = np.repeat(sensor, z.size)
    centres, radii, cluster, _ = _fit(z, sensor, r, np.array([0, z.size]), inc, n, params)
    return _result(True, '', stamp, n, int(index.size), centres, radii, cluster, unswept)


def scans_to_circles(scans, pose_times: np.ndarray, histories: np.ndarray,
                     params: ScanParams) -> List[ScanCircles]:
    """
    Return ``[scan_to_circles(scan, pose_times, history, params) ...]`` for ``T`` trials.

    The Monte-Carlo's scans (:class:`~ripf_nav.core.simulation.scan_batch.BatchScanSensor`):
    ``scans`` (T) share the LaserScan fields but their ranges, ``histories`` ``(T, K, 3)``
    are the trials' poses at the shared ``pose_times`` ``(K,)``.  A de-skewed full-turn
    sweep (the LDS-01's) of finite, sorted poses is placed, clustered and fitted for every
    trial at once (:mod:`~ripf_nav.core.perception.scan_fit`), each trial with the bits it
    gets alone (``test/test_scan_batch.py``); any other batch, and a trial whose scan holds no
    point to fit, goes through :func:`scan_to_circles` one by one.
    """
    histories = np.asarray(histories, float)

    def alone():
        return [scan_to_circles(scan, pose_times, history, params)
                for scan, history in zip(scans, histories)]
    if not len(scans):
        return []
    head = scans[0]
    fields = ('stamp', 'angle_min', 'angle_increment', 'time_increment', 'scan_time',
              'range_min', 'range_max')
    shared = tuple(getattr(head, name) for name in fields)
    ranges, values, reason = _check_scan(head, params, None)
    if reason or any(tuple(getattr(scan, name) for name in fields) != shared
                     or np.size(scan.intensities) not in (0, ranges.size)
                     or np.size(scan.ranges) != ranges.size for scan in scans[1:]):
        return alone()
    n, stamp = ranges.size, values['stamp']
    times_ok, _, reason = _check_poses(pose_times, histories[0], stamp, params.pose_timeout)
    step = values['time_increment']
    if (reason or not _full_turn_deskewed(values, n, params)
            or len(times_ok) != len(histories[0]) or not np.isfinite(histories).all()
            or np.count_nonzero(np.asarray(pose_times, float) != times_ok)):
        return alone()
    try:
        ranges = np.array([np.asarray(scan.ranges, float).ravel() for scan in scans])
    except (TypeError, ValueError):
        return alone()
    top = min(values['range_max'], params.max_range)
    inc = values['angle_increment']
    rows, index = ((ranges >= values['range_min']) & (ranges <= top)).nonzero()
    r = ranges[rows, index]
    ox, oy, oyaw = params.scan_offset
    lidar = complex(ox, oy)
    local = lidar + r * _unit(oyaw + (values['angle_min'] + index * inc))   # the axle frame
    outside = np.abs(local) >= params.footprint_radius
    rows, index, r, local = rows[outside], index[outside], r[outside], local[outside]
    valid = np.bincount(rows, minlength=len(scans))
    fitted = np.flatnonzero(valid)
    one: List[Optional[ScanCircles]] = [None] * len(scans)
    for trial in np.flatnonzero(valid == 0).tolist():     # nothing to fit: its own reason
        one[trial] = scan_to_circles(scans[trial], pose_times, histories[trial], params)
    if not len(fitted):
        return one
    counts = valid[fitted]
    bounds = np.concatenate(([0], counts.cumsum()))
    # each trial's beam times, then its first and last beams' (as scan_to_circles has them)
    with_ends = bounds + 2 * np.arange(len(bounds))
    beams = np.arange(len(index)) + np.repeat(2 * np.arange(len(fitted)), counts)
    times = np.empty(with_ends[-1])
    times[beams] = stamp + index * step
    times[with_ends[1:] - 2] = stamp
    times[with_ends[1:] - 1] = stamp + (n - 1) * step
    every = poses_of_trials(times, with_ends, times_ok, histories[fitted],
                            params.pose_timeout)
    pose = every[beams]
    turn = _unit(pose[:, 2])
    axle = pose[:, 0] + 1j * pose[:, 1]
    centres, radii, cluster, circles = _fit(axle + turn * local, axle + turn * lidar, r,
                                            bounds, inc, n, params)
    for k, (trial, c, rr, label) in enumerate(zip(
            fitted.tolist(), split(centres, circles), split(radii, circles),
            split(cluster, circles))):
        end = with_ends[k + 1]
        one[trial] = _result(True, '', stamp, n, int(valid[trial]), c, rr, label,
                             _sector(values, n, every[end - 2:end], params))
    return one


def _fit(z, sensor, r, bounds, inc, n, params):
    """Cluster and fit each trial's points (steps 4 and 5, :mod:`scan_fit`)."""
    full_turn = abs(inc) * n >= TWO_PI - 1.5 * abs(inc)
    order, gaps, starts = cluster_points(z, r, bounds, params, full_turn)
    if order is not None:
        z, sensor, r = z[order], sensor[order], r[order]
    return fit_circles(z, sensor, r, gaps, starts, bounds, abs(inc), params)


def unswept_sector(values: dict, n: int, pose_times: np.ndarray, poses: np.ndarray,
                   params: ScanParams) -> Optional[Tuple[float, float, float, float]]:
    """
    Return the sector a full-turn sweep left unseen: ``(x, y, start, width)``, or None.

    A robot turning at ``omega`` against the LiDAR's spin during a sweep of ``(n - 1) dt``
    turns the last beam back towards the first: beam ``i`` points at
    ``yaw(t_i) + angle_min + i inc`` in ``world``, so the beams (each ``|inc|`` wide) cover
    ``n |inc| + sign(inc) (yaw(t_n-1) - yaw(t_0))`` of the turn and the rest,
    ``width = 2 pi - n |inc| - sign(inc) (yaw(t_n-1) - yaw(t_0))`` [rad], is not swept at all
    (the LDS-01 at 5 Hz under a Burger turning at 2.84 rad/s: 0.57 rad).  The sector starts at
    bearing ``start`` [rad] (counter-clockwise, from the sensor's position ``x, y`` at the last
    beam) past the last beam's edge.  None without de-skew, for a scan short of a full turn
    (its gap is always there) and for a gap of at most two beams.
    """
    if not _full_turn_deskewed(values, n, params):
        return None
    stamp, step = values['stamp'], values['time_increment']
    return _sector(values, n, poses_at(np.array([stamp, stamp + (n - 1) * step]), pose_times,
                                       poses, params.pose_timeout), params)


def _full_turn_deskewed(values: dict, n: int, params: ScanParams) -> bool:
    inc = values['angle_increment']
    return (params.deskew and values['time_increment'] != 0.0
            and abs(inc) * n >= TWO_PI - 1.5 * abs(inc))


def _sector(values: dict, n: int, ends: np.ndarray, params: ScanParams):
    """Return :func:`unswept_sector` from the first and last beams' poses ``ends`` (2, 3)."""
    inc = values['angle_increment']
    turned = float(ends[1, 2] - ends[0, 2])
    width = TWO_PI - n * abs(inc) - (turned if inc > 0 else -turned)
    if width <= 2.0 * abs(inc):
        return None
    ox, oy, oyaw = params.scan_offset
    x, y, yaw = (float(value) for value in ends[1])
    last = yaw + oyaw + values['angle_min'] + (n - 1) * inc + 0.5 * inc
    start = last if inc > 0 else last - width
    return (x + ox * math.cos(yaw) - oy * math.sin(yaw),
            y + ox * math.sin(yaw) + oy * math.cos(yaw), float(wrap_angle(start)), width)


def chain_minima(rho: np.ndarray, group: np.ndarray) -> np.ndarray:
    """
    Return the mask of the circles nearer than their neighbours along their chain.

    Rows in chain order; a neighbour is the adjacent row of the same ``group``; on a tie the
    later one counts.  A straight wall has one, its nearest; a hall's walls joined by its end
    wall (one cluster) have one on each wall.
    """
    rho, group = np.asarray(rho, float), np.asarray(group)
    same = group[1:] == group[:-1]
    than_before, than_after = np.ones(len(rho), bool), np.ones(len(rho), bool)
    than_before[1:] = ~same | (rho[1:] <= rho[:-1])
    than_after[:-1] = ~same | (rho[:-1] < rho[1:])
    return than_before & than_after


def nearest_rows(rho: np.ndarray, group: np.ndarray, sides: bool = False) -> np.ndarray:
    """Return the rows that push: each group's nearest in group order, or its chain minima."""
    if sides:
        return np.flatnonzero(chain_minima(rho, group))
    order = np.lexsort((rho, group))
    return order[changes(group[order])]


def nearest_in_cluster(position: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                       cluster: np.ndarray, distance_mode: str = 'center',
                       sides: bool = False) -> np.ndarray:
    """
    Return the index of each cluster's circle nearest to ``position`` (2,) [m], one per cluster.

    ``centres``, ``radii``, ``cluster`` as :class:`ScanCircles`, ``distance_mode`` as the
    planner's.  The planner sums eq. (7) over these only, so a wall repels like its nearest
    point, not like N points.  With ``sides`` (``scan_wall_sides``) each of the cluster's
    :func:`chain_minima`, in row order: a hall's walls and end wall push from each side.
    """
    centres = np.asarray(centres, float).reshape(-1, 2)
    if len(centres) == 0:
        return np.zeros(0, np.int64)
    rho = np.hypot(*(centres - np.asarray(position, float)).T)
    if distance_mode == 'surface':
        rho = rho - np.asarray(radii, float)
    return nearest_rows(rho, np.asarray(cluster), sides)

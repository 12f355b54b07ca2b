"""
Simulated 2-D LiDAR: rays cast against circles and wall segments, LDS-01 or LDS-02 like.

How the sim uses it (one call per scan period, 5 Hz for the LDS-01)::

    scan = simulate_scan(stamp, pose_at, centres_at, radii, walls, LidarParams(), rng)

``pose_at(times) -> (B, 3)`` gives the axle pose and ``centres_at(times) -> (B, N, 2)`` the
obstacle centres at each beam's time (or pass a fixed ``(3,)`` pose and ``(N, 2)`` centres),
so a turning robot and moving obstacles are swept as a real scanner sweeps them.
:func:`simulate_scans` sweeps ``T`` trials' LiDARs in one ray cast, each trial with its own
generator (the Monte-Carlo's scan sensor, :mod:`ripf_nav.core.simulation.scan_batch`),
casting each ray only against the walls and discs it can meet.  Other
robots are simply more circles.  Beam i is at angle ``angle_min + i angle_increment`` in the
LiDAR frame and time ``stamp + i time_increment`` (the stamp is the first beam's time, as in
sensor_msgs/LaserScan).

Ranges follow REP 117: a beam that hits nothing within ``range_max`` reads +inf, one that hits
closer than ``range_min`` reads -inf; hits get Gaussian noise of ``noise_sigma`` from the
injected generator.  ``model = lds-02`` adds what the LDS-02 driver does: a beam count that
varies from scan to scan (``beam_jitter``), NaN bins (``nan_fraction``) and ``range_max``
reported as 100 m.

The module is over 400 lines because the one-trial sweep and the batched sweeps share the ray
kernels (:func:`cast_rays`'s circle and segment expressions): the batched sweeps' culling of
(ray, obstacle) pairs only decides where those kernels run, and sits beside them.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable, List, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np

from ripf_nav.core.perception.scan_circles import Scan
from ripf_nav.core.schema import parameter, validate_fields

LIDAR_MODELS = ('lds-01', 'lds-02')
PoseSource = Union[np.ndarray, Callable[[np.ndarray], np.ndarray]]


@dataclass(frozen=True)
class LidarParams:
    """A simulated LiDAR: beams, rate, range limits, noise (defaults: LDS-01)."""

    model: str = parameter('lds-01', 'lds-01 (fixed 360 beams, +inf beyond range) or lds-02 '
                           '(varying beam count, NaN bins, range_max field 100)',
                           choices=LIDAR_MODELS)
    beams: int = parameter(360, 'Beams per turn (lds-02: the mean)', 'beams', 1, 100_000,
                           integer=True)
    rate: float = parameter(5.0, 'Turns per second; scan_time = 1 / rate', 'Hz', 0.1, 100.0)
    angle_min: float = parameter(0.0, 'Angle of the first beam in the LiDAR frame', 'rad',
                                 -math.pi, math.pi)
    range_min: float = parameter(0.12, 'Closest reading', 'm', 0.0, 100.0)
    range_max: float = parameter(3.5, 'Farthest reading', 'm', 0.01, 1000.0)
    noise_sigma: float = parameter(0.01, 'Standard deviation of the range noise', 'm',
                                   0.0, 1.0)
    beam_jitter: int = parameter(5, 'lds-02: the beam count varies by up to this per scan',
                                 'beams', 0, 1000, integer=True)
    nan_fraction: float = parameter(0.03, 'lds-02: share of bins reported as NaN', '',
                                    0.0, 1.0)
    scan_offset: Tuple[float, ...] = parameter((-0.032, 0.0, 0.0), 'x, y, yaw of the LiDAR '
                                               'frame in the axle frame (Burger base_scan)',
                                               'm, m, rad', -100.0, 100.0, length=(3,))

    def __post_init__(self) -> None:
        validate_fields(self)
        if self.range_min >= self.range_max:
            raise ValueError(f'range_min = {self.range_min!r}: must be below range_max = '
                             f'{self.range_max!r}')
        if self.model == 'lds-02' and self.beam_jitter >= self.beams:
            raise ValueError(f'beam_jitter = {self.beam_jitter!r}: must be below beams = '
                             f'{self.beams!r}')


def cast_rays(origins: np.ndarray, angles: np.ndarray, centres: np.ndarray,
              radii: np.ndarray, walls: np.ndarray,
              max_range: Optional[float] = None) -> np.ndarray:
    """
    Return the distance along each ray to the first circle or wall it meets.

    A ray o + t (cos a, sin a), t >= 0, meets circle (c, R) at the smaller root of
    |o + t d - c| = R (t = 0 when o is inside) and segment p1 p2 where the 2-D cross products
    give t >= 0 and a segment parameter in [0, 1].  Vectorised over rays x obstacles.

    Parameters
    ----------
    origins
        ``(B, 2)`` ray origins [m].
    angles
        ``(B,)`` ray directions in ``world`` [rad].
    centres
        ``(N, 2)`` circle centres, or ``(B, N, 2)`` per ray (moving circles) [m].
    radii
        ``(N,)`` circle radii, or ``(B, N)`` per ray [m].
    walls
        ``(W, 4)`` segments x1, y1, x2, y2 [m].
    max_range
        When given, circles out of this reach of every origin are skipped first (hits beyond
        it may then read +inf).

    Returns
    -------
    numpy.ndarray
        ``(B,)`` distances [m]; +inf where a ray meets nothing.

    """
    origins = np.asarray(origins, float).reshape(-1, 2)
    angles = np.asarray(angles, float).reshape(-1)
    dx, dy = np.cos(angles), np.sin(angles)
    best = np.full(len(angles), np.inf)
    radii = np.asarray(radii, float)
    if radii.ndim != 2:
        radii = radii.reshape(-1)
    centres = np.asarray(centres, float)
    if radii.size and max_range is not None and centres.ndim == 2 and radii.ndim == 1:
        # circles out of reach of every origin cannot be hit within max_range
        middle = origins.mean(axis=0)
        reach = max_range + np.max(np.hypot(*(origins - middle).T)) + radii
        near = np.hypot(*(centres - middle).T) <= reach
        centres, radii = centres[near], radii[near]
    if radii.size:
        best = np.minimum(best, _circle_hits(origins[:, 0:1], origins[:, 1:2], dx[:, None],
                                             dy[:, None], centres[..., 0], centres[..., 1],
                                             radii).min(axis=1))
    walls = np.asarray(walls, float).reshape(-1, 4)
    if len(walls):
        ex, ey = walls[:, 2] - walls[:, 0], walls[:, 3] - walls[:, 1]
        best = np.minimum(best, _segment_hits(origins[:, 0:1], origins[:, 1:2], dx[:, None],
                                              dy[:, None], walls[:, 0], walls[:, 1], ex,
                                              ey).min(axis=1))
    return best


def _circle_hits(ox, oy, dx, dy, cx, cy, radius):
    """Return the distance along rays (o, d) to circles (c, R) (0 inside, inf: none)."""
    fx = ox - cx
    fy = oy - cy
    b = fx * dx + fy * dy
    cc = fx * fx + fy * fy - radius * radius
    disc = b * b - cc
    root = np.sqrt(np.maximum(disc, 0.0))
    t = np.where(cc <= 0.0, 0.0, -b - root)
    return np.where((disc >= 0.0) & (t >= 0.0), t, np.inf)


def _segment_hits(ox, oy, dx, dy, x1, y1, ex, ey):
    """Return the distance along rays (o, d) to segments p1 + u e, u in [0, 1] (inf: none)."""
    wx = x1 - ox
    wy = y1 - oy
    denom = dx * ey - dy * ex
    safe = np.where(denom != 0.0, denom, 1.0)
    t = (wx * ey - wy * ex) / safe
    u = (wx * dy - wy * dx) / safe
    hit = (denom != 0.0) & (t >= 0.0) & (u >= 0.0) & (u <= 1.0)
    return np.where(hit, t, np.inf)


class SweptDiscs(NamedTuple):
    """
    The moving circles of ``T`` sweeps, for :func:`simulate_scans` to evaluate sparingly.

    ``at(trial, disc, time)`` gives the centres ``(P, 2)`` [m] of discs ``disc`` of trials
    ``trial`` at ``time`` [s] (``(P,)`` each), exactly as the world places them; ``start``
    ``(T, N, 2)`` [m] are the centres at the sweeps' first beam and ``reach`` ``(T, N)`` [m]
    bounds how far each centre moves during a sweep.
    """

    start: np.ndarray
    reach: np.ndarray
    at: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def _window_pairs(angles: np.ndarray, low: np.ndarray, span: np.ndarray,
                  every: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return the (ray, item) pairs whose ray angle lies in the item's interval, modulo 2 pi.

    ``angles`` ``(T, C)`` increase along each sweep; item k of sweep t covers
    ``[low, low + span]`` ``(T, K)`` [rad] (every ray where ``every``, and for a sweep whose
    angles do not increase).  Returns flat ray indices ``t C + j`` and item indices ``(P,)``.
    """
    trials, count = angles.shape
    first = angles[:, :1]
    low = first + np.mod(low - first, 2.0 * math.pi)
    turns = np.array([-2.0 * math.pi, 0.0, 2.0 * math.pi])
    lows = low[..., None] + turns                                            # (T, K, 3)
    highs = lows + span[..., None]
    increasing = np.all(angles[:, 1:] > angles[:, :-1], axis=1)
    every = every | ~increasing[:, None]
    lows[every, 0], highs[every, 0] = -np.inf, np.inf
    lows[every, 1:], highs[every, 1:] = np.inf, -np.inf                     # one range only
    begin = np.empty(lows.shape, np.int64)
    stop = np.empty(lows.shape, np.int64)
    for t in range(trials):
        begin[t] = np.searchsorted(angles[t], lows[t], 'left')
        stop[t] = np.searchsorted(angles[t], highs[t], 'right')
    size = np.maximum(stop - begin, 0).ravel()
    first_ray = (begin + (np.arange(trials) * count)[:, None, None]).ravel()
    item = np.broadcast_to(np.arange(lows.shape[1])[None, :, None], lows.shape).ravel()
    pairs = np.repeat(np.arange(len(size)), size)
    ray = first_ray[pairs] + np.arange(len(pairs)) - np.repeat(np.cumsum(size) - size, size)
    return ray, item[pairs]


def _spread(origins: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Return each sweep's mean ray origin ``(T, 2)`` and the largest distance to it ``(T,)``."""
    centre = origins.mean(axis=1)
    offset = origins - centre[:, None, :]
    return centre, np.sqrt(offset[..., 0] ** 2 + offset[..., 1] ** 2).max(axis=1)


def ray_basis(origins: np.ndarray, angles: np.ndarray) -> Tuple[np.ndarray, ...]:
    """Return what both swept casts read of the rays: (:func:`_spread`, cos, sin of angles)."""
    flat = angles.reshape(-1)
    return _spread(origins) + (np.cos(flat), np.sin(flat))


def swept_wall_distances(origins: np.ndarray, angles: np.ndarray, walls: np.ndarray,
                         basis: Optional[Tuple[np.ndarray, ...]] = None) -> np.ndarray:
    """
    Return :func:`cast_rays`'s wall distances of ``T`` sweeps, each ray against its few walls.

    Every ray of a sweep starts within ``s`` (the largest distance to the sweep's mean origin
    ``c``) of ``c``, so a ray that meets a wall points into the wall's bearing interval seen
    from ``c`` widened by ``asin(s / d)`` (``d`` the wall's distance to ``c``; every ray when
    ``d <= s``) and 1e-9 rad.  A sweep's ray angles increase (the beams turn faster than the
    robot), so each interval is a range of rays found by ``searchsorted``; only those (ray,
    wall) pairs are evaluated, with the same expression as :func:`cast_rays`, so the distances
    are its own, bit for bit, from a tenth of the pairs (a sweep whose angles do not increase
    is cast against every wall).

    Parameters
    ----------
    origins
        ``(T, C, 2)`` ray origins [m].
    angles
        ``(T, C)`` ray directions [rad], increasing along each sweep.
    walls
        ``(W, 4)`` segments x1, y1, x2, y2 [m].
    basis
        :func:`ray_basis` of the rays, when the caller has it (None: computed here).

    Returns
    -------
    numpy.ndarray
        ``(T, C)`` distances [m]; +inf where a ray meets no wall.

    """
    trials, count = angles.shape
    best = np.full(trials * count, np.inf)
    walls = np.asarray(walls, float).reshape(-1, 4)
    if not len(walls) or not count:
        return best.reshape(trials, count)
    centre, spread, cos, sin = ray_basis(origins, angles) if basis is None else basis
    ends = walls.reshape(-1, 2, 2)[None] - centre[:, None, None, :]        # (T, W, 2, 2)
    bearing = np.arctan2(ends[..., 1], ends[..., 0])                      # (T, W, 2)
    width = np.mod(bearing[..., 1] - bearing[..., 0] + math.pi, 2.0 * math.pi) - math.pi
    start = np.where(width >= 0.0, bearing[..., 0], bearing[..., 1])
    edge = ends[..., 1, :] - ends[..., 0, :]
    along = np.clip(-(ends[..., 0, 0] * edge[..., 0] + ends[..., 0, 1] * edge[..., 1])
                    / np.maximum(edge[..., 0] ** 2 + edge[..., 1] ** 2, 1e-300), 0.0, 1.0)
    gap = np.hypot(ends[..., 0, 0] + along * edge[..., 0], ends[..., 0, 1] + along * edge[..., 1])
    widen = np.arcsin(np.minimum(spread[:, None] / np.maximum(gap, 1e-300), 1.0)) + 1e-9
    ray, wall = _window_pairs(angles, start - widen, np.abs(width) + 2.0 * widen,
                              gap <= spread[:, None] + 1e-6)
    ex, ey = walls[:, 2] - walls[:, 0], walls[:, 3] - walls[:, 1]
    hits = _segment_hits(origins[..., 0].reshape(-1)[ray], origins[..., 1].reshape(-1)[ray],
                         cos[ray], sin[ray], walls[wall, 0], walls[wall, 1], ex[wall],
                         ey[wall])
    np.minimum.at(best, ray, hits)
    return best.reshape(trials, count)


def swept_disc_distances(origins: np.ndarray, angles: np.ndarray, times: np.ndarray,
                         discs: SweptDiscs, radii: np.ndarray,
                         basis: Optional[Tuple[np.ndarray, ...]] = None) -> np.ndarray:
    """
    Return :func:`cast_rays`'s circle distances of ``T`` sweeps of moving discs, sparingly.

    A disc that starts a sweep at ``p`` and moves at most ``L`` during it is met only by rays
    within ``asin((R + L) / (d - s)) + asin(s / d)`` (+ 1e-9 rad) of its bearing from the
    sweep's mean origin (``d = |p - c|``, ``s`` the origins' spread; every ray when
    ``d - s <= R + L``).  Only those (ray, disc) pairs are evaluated: the disc where it is at
    that beam's time (``discs.at``) and the ray-circle expression of :func:`cast_rays`.

    Parameters
    ----------
    origins, angles, times
        ``(T, C, 2)`` ray origins [m], ``(T, C)`` directions [rad] (increasing along each
        sweep) and beam times [s].
    discs
        :class:`SweptDiscs` of the ``T`` sweeps, ``N`` discs each.
    radii
        ``(T, N)`` [m].
    basis
        :func:`ray_basis` of the rays, when the caller has it (None: computed here).

    Returns
    -------
    numpy.ndarray
        ``(T, C)`` distances [m]; +inf where a ray meets no disc.

    """
    trials, count = angles.shape
    best = np.full(trials * count, np.inf)
    radii = np.asarray(radii, float).reshape(trials, -1)
    if not radii.size or not count:
        return best.reshape(trials, count)
    centre, spread, cos, sin = ray_basis(origins, angles) if basis is None else basis
    offset = discs.start - centre[:, None, :]
    distance = np.hypot(offset[..., 0], offset[..., 1])                    # (T, N)
    motion = radii + discs.reach
    clear = distance - spread[:, None]
    half = (np.arcsin(np.minimum(motion / np.maximum(clear, 1e-300), 1.0))
            + np.arcsin(np.minimum(spread[:, None] / np.maximum(distance, 1e-300), 1.0)) + 1e-9)
    ray, disc = _window_pairs(angles, np.arctan2(offset[..., 1], offset[..., 0]) - half,
                              2.0 * half, clear <= motion + 1e-9)
    trial = ray // count
    where = np.asarray(discs.at(trial, disc, times.reshape(-1)[ray]), float).reshape(-1, 2)
    hits = _circle_hits(origins[..., 0].reshape(-1)[ray], origins[..., 1].reshape(-1)[ray],
                        cos[ray], sin[ray], where[:, 0], where[:, 1], radii[trial, disc])
    np.minimum.at(best, ray, hits)
    return best.reshape(trials, count)


def simulate_scan(stamp: float, pose: PoseSource, centres: PoseSource, radii: np.ndarray,
                  walls: np.ndarray, params: LidarParams, rng: np.random.Generator) -> Scan:
    """
    Simulate one LiDAR turn beginning at ``stamp``.

    Parameters
    ----------
    stamp
        Time of the first beam [s] (sim clock).
    pose
        Axle pose x, y, yaw ``(3,)``, or a function of ``(B,)`` beam times giving ``(B, 3)``.
    centres
        ``(N, 2)`` circle centres, or a function of ``(B,)`` beam times giving ``(B, N, 2)``.
    radii
        ``(N,)`` circle radii [m].
    walls
        ``(W, 4)`` wall segments x1, y1, x2, y2 [m].
    params
        The LiDAR (:class:`LidarParams`).
    rng
        Generator of the range noise, the lds-02 beam count and its NaN bins.

    Returns
    -------
    Scan
        Ranges with REP 117 out-of-range values and the LaserScan fields.

    """
    count, increment, time_increment = _beam_layout(params, rng)
    times = stamp + np.arange(count) * time_increment
    axle = np.asarray(pose(times) if callable(pose) else
                      np.broadcast_to(np.asarray(pose, float), (count, 3)), float)
    radii = np.asarray(radii, float).reshape(-1)
    circles = (np.asarray(centres(times), float) if callable(centres)
               else np.asarray(centres, float).reshape(-1, 2))
    beam = params.angle_min + np.arange(count) * increment
    distance = cast_rays(_lidar_positions(axle, params), axle[:, 2] + params.scan_offset[2] + beam,
                         circles, radii, walls, params.range_max)
    return _readings(stamp, distance, increment, time_increment, params, rng)


def simulate_scans(stamp: float, poses: Callable[[np.ndarray], np.ndarray],
                   centres: Union[Callable[[np.ndarray], np.ndarray], SweptDiscs],
                   radii: np.ndarray,
                   walls: np.ndarray, params: LidarParams,
                   rngs: Sequence[np.random.Generator]) -> List[Scan]:
    """
    Simulate one LiDAR turn of ``T`` robots (trials) at once, all beams in one ray cast.

    Trial i's scan is :func:`simulate_scan` of its own pose and centres with ``rngs[i]``, bit
    for bit: every trial draws its beam count, noise and NaN bins from its own generator in
    the same order, and the ray cast is elementwise: the trials' ``T x C`` beams are one ray
    axis, and :func:`swept_wall_distances` (and :func:`swept_disc_distances` for
    :class:`SweptDiscs`) evaluate :func:`cast_rays`'s expressions on the (ray, obstacle) pairs
    that can meet, which gives its distances.  On the lds-02 the beam counts differ; the beams
    of the shorter turns are cast on a ``C = max`` grid and dropped.

    Parameters
    ----------
    stamp
        Time of every trial's first beam [s].
    poses
        Function of ``(T, C)`` beam times giving the axle poses ``(T, C, 3)``.
    centres
        Function of ``(T, C)`` beam times giving the circle centres ``(T, C, N, 2)`` [m], or
        :class:`SweptDiscs`: then each disc is placed (and cast) only at the beams that may
        meet it (:func:`swept_disc_distances`), with the same distances.
    radii
        ``(T, N)`` circle radii [m].
    walls
        ``(W, 4)`` wall segments, shared by the trials [m].
    params
        The LiDAR.
    rngs
        ``T`` generators, one per trial.

    Returns
    -------
    list of Scan
        One per trial.

    """
    layouts = [_beam_layout(params, rng) for rng in rngs]
    trials = len(layouts)
    counts = [count for count, _, _ in layouts]
    index = np.arange(max(counts))
    increment = np.array([inc for _, inc, _ in layouts])
    time_increment = np.array([step for _, _, step in layouts])
    times = stamp + index * time_increment[:, None]
    axle = np.asarray(poses(times), float)
    radii = np.asarray(radii, float).reshape(trials, -1)
    beam = params.angle_min + index * increment[:, None]
    origins = _lidar_positions(axle, params)
    angles = axle[..., 2] + params.scan_offset[2] + beam
    basis = ray_basis(origins, angles)
    if isinstance(centres, SweptDiscs):
        circles = swept_disc_distances(origins, angles, times, centres, radii, basis)
    else:
        rays, discs = times.size, radii.shape[-1]
        circles = cast_rays(origins.reshape(rays, 2), angles.reshape(rays),
                            np.asarray(centres(times), float).reshape(rays, discs, 2),
                            np.broadcast_to(radii[:, None, :], times.shape + (discs,)
                                            ).reshape(rays, discs),
                            np.zeros((0, 4))).reshape(times.shape)
    distance = np.minimum(circles, swept_wall_distances(origins, angles, walls, basis))
    if params.model == 'lds-02' or len(set(counts)) > 1:
        return [_readings(stamp, distance[i, :count], inc, step, params, rng)
                for i, ((count, inc, step), rng) in enumerate(zip(layouts, rngs))]
    # one turn's count each: every trial's noise from its own stream, then the turns at once
    noise = np.array([rng.normal(0.0, params.noise_sigma, counts[0]) for rng in rngs])
    ranges, intensities = _ranges(distance, noise.reshape(distance.shape), params)
    return [_scan(stamp, row, shown, inc, step, params.range_max, params)
            for row, shown, (_, inc, step) in zip(ranges, intensities, layouts)]


def _beam_layout(params: LidarParams, rng: np.random.Generator) -> Tuple[int, float, float]:
    """Return a turn's beam count, angle increment [rad] and time increment [s] (lds-02: drawn)."""
    count = params.beams
    if params.model == 'lds-02' and params.beam_jitter:
        count += int(rng.integers(-params.beam_jitter, params.beam_jitter + 1))
    return count, 2.0 * math.pi / count, (1.0 / params.rate) / count


def _lidar_positions(axle: np.ndarray, params: LidarParams) -> np.ndarray:
    """Return the LiDAR's position ``(..., 2)`` for axle poses ``(..., 3)`` (``scan_offset``)."""
    ox, oy, _ = params.scan_offset
    c, s = np.cos(axle[..., 2]), np.sin(axle[..., 2])
    return np.stack([axle[..., 0] + c * ox - s * oy, axle[..., 1] + s * ox + c * oy], axis=-1)


def _readings(stamp: float, distance: np.ndarray, increment: float, time_increment: float,
              params: LidarParams, rng: np.random.Generator) -> Scan:
    """Turn one turn's true distances into a :class:`Scan`: noise, REP 117, lds-02 NaN bins."""
    count = len(distance)
    ranges, intensities = _ranges(distance, rng.normal(0.0, params.noise_sigma, count), params)
    range_max = params.range_max
    if params.model == 'lds-02':
        ranges = np.where(rng.random(count) < params.nan_fraction, np.nan, ranges)
        range_max = 100.0
    return _scan(stamp, ranges, intensities, increment, time_increment, range_max, params)


def _ranges(distance: np.ndarray, noise: np.ndarray, params: LidarParams
            ) -> Tuple[np.ndarray, np.ndarray]:
    """Return the noisy ranges (REP 117: +-inf out of range) and intensities, elementwise."""
    noisy = distance + np.where(np.isfinite(distance), noise, 0.0)
    ranges = np.where(noisy > params.range_max, np.inf, noisy)
    ranges = np.where(noisy < params.range_min, -np.inf, ranges)
    return ranges, np.where(np.isfinite(ranges), 100.0, 0.0)


def _scan(stamp, ranges, intensities, increment, time_increment, range_max,
          params: LidarParams) -> Scan:
    return Scan(angle_min=params.angle_min, angle_increment=float(increment),
                time_increment=float(time_increment), scan_time=1.0 / params.rate,
                range_min=params.range_min, range_max=range_max, ranges=ranges,
                intensities=intensities, stamp=float(stamp))

"""
Scan clusters on the Kalman tracks (``scan_tracker: kalman``): timing, rest and walkers, no ROS.

:mod:`ripf_nav.core.perception.kalman_tracks` is the filter; this module holds what scan
clusters need beside it, as :mod:`ripf_nav.core.perception.obstacle_tracks` has for the
finite-difference tracks:

* :func:`sweep_measurements`: each circle's time in the sweep and its measurement sigma
  (:func:`sweep_timing` from the pose history, as the de-skew has it);
* :func:`cluster_measurements`: a cluster measured at its circles' mean centre, mean time and
  largest sigma;
* :func:`kalman_at_rest`: a surface's or a point's track gets no velocity (its state's
  velocity set to zero at every scan, as ``obstacle_tracks.at_rest`` does);
* :func:`mark_kalman_walkers`: when each track last read as a walking person
  (``person_memory``), as ``obstacle_tracks.mark_walkers`` does.

:data:`SCAN_KALMAN` (:meth:`KalmanTrackParams.for_scans`, chosen by
``benchmarks/scan_tracks.py``) is the node's and the offline models' parameter set.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence, Tuple

import numpy as np
from ripf_nav.core.params import ScanParams
from ripf_nav.core.perception.kalman_tracks import KalmanTable, KalmanTrackParams, tracks_at
from ripf_nav.core.perception.scan_circles import poses_at

#: The Kalman tracks of scan clusters (5 Hz).
SCAN_KALMAN = KalmanTrackParams.for_scans()


def sweep_measurements(scan, centres, radii, pose, scan_offset, params: KalmanTrackParams
                       ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return each scan circle's time [s] and measurement standard deviation [m], ``(N,)`` each.

    A LiDAR turns while it scans: beam ``i`` is at ``angle_min + i angle_increment`` and time
    ``stamp + i time_increment`` (sensor_msgs/LaserScan), and the LDS-01's seam (``angle_min``
    0) is straight ahead.  A circle at bearing ``b`` from the LiDAR (``pose`` the axle's x, y,
    yaw mid-sweep, ``scan_offset`` the LiDAR's x, y, yaw on it) was seen at::

        t = stamp + ((b - angle_min) mod 2 pi) / angle_increment * time_increment,

    not at one time for the whole scan (a walker's centre would be up to a sweep, 0.2 s, late
    or early, and jump by 0.2 s where it crosses the seam).  A circle of radius ``r`` at
    distance ``d`` is near the seam when ``angle_min`` lies within ``asin((r + seam_margin) /
    d)`` of ``b``: its first and last beams may be a turn apart (a blend of two positions, or
    part of the person missing), so its sigma is ``seam_sigma``, else ``measurement_sigma``.
    ``scan`` has the LaserScan fields (:class:`ripf_nav.core.perception.scan_circles.Scan`);
    ``centres`` ``(N, 2)`` and ``radii`` ``(N,)`` [m] in ``world``.
    """
    centres = np.asarray(centres, float).reshape(-1, 2)
    return sweep_measurements_of_trials([scan], centres, radii, np.array([0, len(centres)]),
                                        np.asarray(pose, float).reshape(1, 3), scan_offset,
                                        params)


def sweep_measurements_of_trials(scans: Sequence, centres: np.ndarray, radii: np.ndarray,
                                 bounds: np.ndarray, poses: np.ndarray, scan_offset,
                                 params: KalmanTrackParams) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return :func:`sweep_measurements` of the circles of ``T`` trials' scans at once.

    Trial t's circles are ``centres[bounds[t]:bounds[t + 1]]`` (and ``radii``), seen in
    ``scans[t]`` from ``poses[t]`` ``(T, 3)``; each gets the bits of its trial alone.
    """
    ox, oy, oyaw = (float(v) for v in scan_offset)
    count = np.diff(bounds)
    sensor, yaws = [], []
    for x, y, yaw in np.asarray(poses, float).reshape(-1, 3).tolist():
        c, s = math.cos(yaw), math.sin(yaw)
        sensor.append((x + c * ox - s * oy, y + s * ox + c * oy))
        yaws.append(yaw)

    def each(values) -> np.ndarray:
        return np.repeat(np.asarray(values, float), count, axis=0)
    offset = np.asarray(centres, float).reshape(-1, 2) - each(sensor).reshape(-1, 2)
    bearing = np.arctan2(offset[:, 1], offset[:, 0]) - each(yaws) - oyaw
    swept = np.mod(bearing - each([scan.angle_min for scan in scans]), 2.0 * math.pi)
    times = (each([scan.stamp for scan in scans])
             + swept / each([scan.angle_increment for scan in scans])
             * each([scan.time_increment for scan in scans]))
    reach = np.arcsin(np.clip((np.asarray(radii, float).reshape(-1) + params.seam_margin)
                              / np.maximum(np.hypot(offset[:, 0], offset[:, 1]), 1e-9),
                              0.0, 1.0))
    seam = (swept <= reach) | (swept >= 2.0 * math.pi - reach)
    return times, np.where(seam, params.seam_sigma, params.measurement_sigma)


def sweep_timing(scan, centres: np.ndarray, radii: np.ndarray, pose_times: np.ndarray,
                 poses: np.ndarray, settings: ScanParams, seen_at: float
                 ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return :func:`sweep_measurements` of a scan's circles, the pose mid-sweep at ``seen_at``.

    The pose is the history's (``scan_circles.poses_at``, ``settings.pose_timeout``), the
    LiDAR's offset ``settings.scan_offset``; ``centres`` ``(N, 2)``, ``radii`` ``(N,)``.
    """
    pose = poses_at(np.array([float(seen_at)]), np.asarray(pose_times, float),
                    np.asarray(poses, float).reshape(-1, 3), settings.pose_timeout)[0]
    return sweep_measurements(scan, centres, radii, pose, settings.scan_offset, SCAN_KALMAN)


def cluster_measurements(centres: np.ndarray, cluster: np.ndarray, times: np.ndarray,
                         sigmas: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray,
                                                      np.ndarray, int]:
    """
    Return one measurement per cluster: ``(inverse, means, times, sigmas, groups)``.

    ``inverse`` ``(N,)`` maps each circle to its cluster (``np.unique`` of ``cluster``, so in
    label order), ``means`` ``(G, 2)`` [m] the clusters' mean centres, ``times`` ``(G,)`` [s]
    their circles' mean times and ``sigmas`` ``(G,)`` [m] the larger of their circles'
    largest sigma (a cluster near the seam is as uncertain as its worst circle) and the RMS
    distance of its circles' centres from their mean.  A cluster of several circles gains or
    loses one from scan to scan (a wall's end, a bed's corner), and its mean jumps by about
    that distance: measured at 1 cm, the jump is a walk (a wall's end read 1.2 m/s).
    """
    names, inverse = np.unique(np.asarray(cluster), return_inverse=True)
    groups = len(names)
    count = np.maximum(np.bincount(inverse, minlength=groups), 1)
    centres = np.asarray(centres, float).reshape(-1, 2)
    means = np.zeros((groups, 2))
    np.add.at(means, inverse, centres)
    means /= count[:, None]
    spread = np.zeros(groups)
    np.add.at(spread, inverse, np.sum((centres - means[inverse]) ** 2, axis=1))
    mean_times = np.zeros(groups)
    np.add.at(mean_times, inverse, np.asarray(times, float).reshape(-1))
    worst = np.zeros(groups)
    np.maximum.at(worst, inverse, np.asarray(sigmas, float).reshape(-1))
    return (inverse, means, mean_times / count, np.maximum(worst, np.sqrt(spread / count)),
            groups)


def kalman_at_rest(table: KalmanTable, keys: Sequence[str]) -> KalmanTable:
    """Return ``table`` with the velocity state of the tracks named ``keys`` set to zero."""
    wanted = set(keys)
    rest = np.array([key in wanted for key in table.keys], bool).reshape(-1)
    if not rest.any():
        return table
    states = table.states.copy()
    states[rest, 2:] = 0.0
    return dataclasses.replace(table, states=states)


def mark_kalman_walkers(table: KalmanTable, stamp: float, params: KalmanTrackParams,
                        walker_speed: float) -> KalmanTable:
    """
    Return ``table`` with ``walked_at`` = ``stamp`` where a track reads as a walking person.

    A track whose reported velocity at ``stamp`` (:func:`tracks_at`) is at least
    ``walker_speed`` [m/s]; the others keep the time they last walked.
    """
    if not len(table):
        return table
    velocity = tracks_at(table, stamp, params).velocities
    walking = np.hypot(velocity[:, 0], velocity[:, 1]) >= walker_speed
    if not walking.any():
        return table
    return dataclasses.replace(table, walked_at=np.where(walking, stamp, table.walked()))

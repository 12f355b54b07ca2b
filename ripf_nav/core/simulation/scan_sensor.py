"""
The LiDAR-only view of one robot: the planner's obstacles from a simulated LDS-01 scan.

:class:`ScanSensor` serves ``plan --obstacles scan`` and the per-trial oracle of the batched
sensor (:mod:`ripf_nav.core.simulation.scan_batch`): every sweep simulated
(:mod:`ripf_nav.core.simulation.lidar`), turned into circles
(:mod:`ripf_nav.core.perception.scan_circles`) and tracked
(:func:`ripf_nav.core.perception.obstacle_view.next_scan`), as the node's session does
with a real scan.
"""

from __future__ import annotations

from typing import List, Tuple

import numpy as np

from ripf_nav.core.params import PlannerParams, ScanParams
from ripf_nav.core.perception.kalman_scan import SCAN_KALMAN, sweep_measurements
from ripf_nav.core.perception.obstacle_tracks import walked_times
from ripf_nav.core.perception.obstacle_view import (empty_scan_tracks, next_scan,
                                                    scan_velocities, scan_view)
from ripf_nav.core.perception.scan_circles import nearest_in_cluster, scan_to_circles
from ripf_nav.core.simulation.lidar import LidarParams, simulate_scan
from ripf_nav.core.simulation.world import World


def sweep_history_start(pose_times: np.ndarray, stamp: float) -> int:
    """
    Return the index of the first pose a scan stamped ``stamp`` [s] needs from a history.

    :func:`~ripf_nav.core.perception.scan_circles.scan_to_circles` depends on the poses from
    the last one at or before the stamp on (it interpolates between the poses that bracket the
    beams, and checks that a pose precedes the stamp and how near the nearest is); one pose
    earlier is kept too.  The offline sensors pass that part of the run's history, as the node
    passes its last 2 s, not the whole run, whose checks and copies grew with it.  The same
    circles to the bit: ``test/test_scan_batch.py``.
    """
    return max(int(np.searchsorted(pose_times, stamp, 'right')) - 2, 0)


class ScanSensor:
    """
    The planner's obstacles from a simulated LiDAR only (``plan --obstacles scan``, one robot).

    Every ``1 / rate`` s the sweep that has just ended is simulated
    (:func:`ripf_nav.core.simulation.lidar.simulate_scan`, beams at their own times against the
    world's discs where they were then and its walls, the robot's pose interpolated from the poses
    of the cycles so far) and turned into circles
    (:func:`ripf_nav.core.perception.scan_circles.scan_to_circles` with those poses); until the
    next scan the planner repels from the nearest circle of each cluster
    (:func:`ripf_nav.core.perception.scan_circles.nearest_in_cluster`).  No scan before the first
    sweep has ended: no obstacles.
    """

    def __init__(self, world: World, seed: int = 0, lidar=None, scan_params=None) -> None:
        self.world = world
        self.lidar = lidar if lidar is not None else LidarParams()
        self.scan_params = scan_params if scan_params is not None else ScanParams()
        self.rng = np.random.default_rng(seed)
        self.period = 1.0 / self.lidar.rate
        self.times: List[float] = []
        self.poses: List[np.ndarray] = []
        self.next_scan = self.period
        self.circles = (np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64))
        self.keys: Tuple[str, ...] = ()         # the track of each circle's cluster
        self.seen_at = 0.0                      # the circles' time: mid-sweep [s]
        self.stamp = 0.0                        # the circles' scan's stamp: its start [s]
        self.tracks = empty_scan_tracks(PlannerParams())
        self.scans = 0
        self.rejected = 0
        self.follow(PlannerParams())

    def follow(self, params: PlannerParams) -> None:
        """Track as ``params`` say (``scan_track_inherit``, ``scan_carry_unswept``, ...)."""
        self.params = params

    def _pose_at(self, times: np.ndarray) -> np.ndarray:
        t = np.asarray(self.times)
        poses = np.asarray(self.poses)
        yaw = np.unwrap(poses[:, 2])
        return np.stack([np.interp(times, t, poses[:, 0]), np.interp(times, t, poses[:, 1]),
                         np.interp(times, t, yaw)], axis=1)

    def __call__(self, time: float, pose: np.ndarray, distance_mode: str = 'center'):
        """Record the pose at ``time`` [s]; return ``(1, M, 2)`` centres, ``(1, M)`` radii."""
        keep = self._nearest(time, pose, distance_mode)
        return self.circles[0][keep][None], self.circles[1][keep][None]

    def _nearest(self, time: float, pose: np.ndarray, distance_mode: str) -> np.ndarray:
        """Record the pose (and scan when one is due); return the circles the planner sees."""
        self.times.append(float(time))
        self.poses.append(np.asarray(pose, float)[:3].copy())
        if time >= self.next_scan - 1e-9:
            stamp = time - self.period
            scan = simulate_scan(stamp, self._pose_at, self.world.centres_at, self.world.radii,
                                 self.world.walls, self.lidar, self.rng)
            times = np.asarray(self.times)
            first = sweep_history_start(times, stamp)
            seen = scan_to_circles(scan, times[first:], np.asarray(self.poses[first:]),
                                   self.scan_params)
            self.scans += 1
            if seen.accepted:
                seen_at = stamp + 0.5 * self.period
                timing = (sweep_measurements(scan, seen.centres, seen.radii,
                                             self._pose_at(np.array([seen_at]))[0],
                                             self.scan_params.scan_offset, SCAN_KALMAN)
                          if self.params.scan_tracker == 'kalman' else None)
                self.circles, self.tracks, self.keys = next_scan(
                    (seen.centres, seen.radii, seen.cluster), seen.unswept, self.circles,
                    self.tracks, self.keys, self.seen_at, seen_at, self.params, timing)
                self.seen_at, self.stamp = seen_at, stamp
            else:
                self.rejected += 1
            self.next_scan += self.period
        return nearest_in_cluster(np.asarray(pose, float)[:2], *self.circles, distance_mode,
                                  self.params.scan_wall_sides)

    def observe(self, time: float, pose: np.ndarray, distance_mode: str = 'center',
                extrapolate: bool = False) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        Return what the planner knows at ``time``: the circles, radii and velocities.

        As :meth:`__call__`, with each circle's velocity that of its cluster's track at ``time``
        (:func:`ripf_nav.core.perception.obstacle_view.scan_velocities`, ``scan_tracker``'s
        kind); ``extrapolate`` moves the circles on
        from the scan's mid-sweep time to ``time`` with those velocities (``predict``).  Shapes
        ``(1, M, 2)``, ``(1, M)``, ``(1, M, 2)``.
        """
        keep = self._nearest(time, pose, distance_mode)
        centres, radii = self.circles[0][keep][None], self.circles[1][keep][None]
        keys = [self.keys[int(i)] for i in keep]
        velocities = scan_velocities(self.tracks, time, keys)[None]
        if extrapolate:
            centres = centres + velocities * max(time - self.seen_at, 0.0)
        return centres, radii, velocities

    def filter_view(self, time: float) -> tuple:
        """
        Return what the safety filter sees at ``time``: every circle of the last scan.

        Centres ``(1, M, 2)`` as scanned, radii ``(1, M)``, velocities ``(1, M, 2)`` of their
        clusters' tracks at ``time``, the scan's age ``time - stamp`` [s] (``time`` before the
        first scan), False: no walls but those scanned, None: every circle valid, the time
        since each circle's track last walked ``(1, M)`` [s] (inf: never) and each circle's
        track's position sigma ``(1, M)`` [m] (0 without the Kalman tracks;
        :class:`_SafetyLayer`'s arguments; T trials: ages ``(T,)``).
        """
        centres, radii, _ = self.circles
        velocities, sigmas = scan_view(self.tracks, time, list(self.keys))
        walked = walked_times(self.tracks, self.keys)
        return (centres[None], radii[None], velocities.reshape(1, -1, 2), time - self.stamp,
                False, None, time - walked[None], sigmas[None])

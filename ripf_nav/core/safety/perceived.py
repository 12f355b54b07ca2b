"""
What the node's safety filter checks: every obstacle the session perceives, and its age.

The session (:mod:`ripf_nav.core.session`) hands the passive-safety filter
(:mod:`ripf_nav.core.safety.passive_filter`) what it knows at a pose:

* the known obstacles of the last ``obstacles`` list (wall chains included), where that list
  saw them, with their tracks' velocities
  (:data:`~ripf_nav.core.perception.obstacle_view.MARKER_TRACKS`; zero without tracks);
* every circle of the scan in use, where the scan saw it, with its cluster's velocity and,
  with the Kalman tracks (``scan_tracker: kalman``), its position sigma at the pose's stamp
  (:func:`~ripf_nav.core.perception.obstacle_view.scan_view`).

People are told from posts by :func:`~ripf_nav.core.safety.passive_filter.tracked_obstacles`
(the rule the offline models use too): by speed and, with ``person_memory``, by when their
track last walked (:func:`~ripf_nav.core.perception.obstacle_tracks.walked_times`).  The
marker tracks and the scan's finite-difference tracks estimate no covariance (position standard
deviation 0); every disc grows with the acceleration bound from where it was seen, and a Kalman
track's by ``sigma_scale`` times its sigma besides.

The filter's time origin is where the obstacles were seen, so the latency it adds to the robot's
reach is ``pose_latency`` plus the age of the oldest sighting of a person at the pose's stamp
(:func:`perceived_obstacles`): over it the person may already have walked on, and the robot
has driven on its last command.  Static obstacles add no age: where they were seen is where
they are.
"""

from __future__ import annotations

from typing import Optional, Sequence, Tuple

import numpy as np
from ripf_nav.core.params import SafetyFilterParams
from ripf_nav.core.perception.obstacle_tracks import walked_times
from ripf_nav.core.perception.obstacle_view import (known_view, KnownObstacles, scan_view,
                                                    ScanTracks)
from ripf_nav.core.safety.passive_filter import (lane_half_width, Obstacles,
                                                 tracked_obstacles)


def _walked(tracks: ScanTracks, keys: Sequence[str], count: int) -> np.ndarray:
    """Return when each of ``count`` obstacles' tracks last walked (-inf without a key each)."""
    return walked_times(tracks, keys) if len(keys) == count else np.full(count, -np.inf)


def perceived_obstacles(known: KnownObstacles, scan_centres: np.ndarray, scan_radii: np.ndarray,
                        scan_keys: Sequence[str], scan_tracks: ScanTracks,
                        scan_stamp: Optional[float], now: float,
                        params: SafetyFilterParams) -> Tuple[Obstacles, float]:
    """
    Return the obstacles for the safety filter seen from ``now`` [s], and its people's age [s].

    Parameters
    ----------
    known
        The last ``obstacles`` list with its tracks.
    scan_centres, scan_radii, scan_keys, scan_tracks
        The circles of the scan in use (``(M, 2)``, ``(M,)``, a track key per circle) and
        the scan clusters' tracks; empty when no scan is in use.
    scan_stamp
        The scan's stamp (its first beam: its earliest sighting) [s]; None without a scan.
    now
        The time the filter looks from [s]: the session passes the pose's stamp (stamps
        only, so bag replay reproduces the filter).
    params
        The filter's parameters (``person_min_speed``: who is a person).

    Returns
    -------
    tuple
        ``(obstacles, age)``: :class:`~ripf_nav.core.safety.passive_filter.Obstacles` known
        first, then the scan's; ``age`` the largest ``now`` minus sighting time of a person
        (a marker's stamp, the scan's stamp), 0 when there is none, never negative.

    """
    known_velocities, known_sigmas = known_view(known, now)
    scan_radii = np.asarray(scan_radii, float).reshape(-1)
    velocities, sigmas = np.zeros((len(scan_radii), 2)), np.zeros(len(scan_radii))
    if len(scan_radii) and len(scan_keys) == len(scan_radii):
        velocities, sigmas = scan_view(scan_tracks, now, list(scan_keys))
    obstacles = tracked_obstacles(
        np.concatenate([known.centres.reshape(-1, 2),
                        np.asarray(scan_centres, float).reshape(-1, 2)]),
        np.concatenate([known.radii, scan_radii]),
        np.concatenate([known_velocities, velocities]),
        np.concatenate([known_sigmas, sigmas]), params,
        now - np.concatenate([_walked(known.tracks, known.keys, len(known.radii)),
                              _walked(scan_tracks, scan_keys, len(scan_radii))]))
    count = len(known.radii)
    ages = [0.0]
    if obstacles.moving[:count].any():
        stamps = known.stamps if len(known.stamps) == count else np.full(count, now)
        ages.append(float(np.max(now - stamps[obstacles.moving[:count]])))
    if scan_stamp is not None and obstacles.moving[count:].any():
        ages.append(now - scan_stamp)
    return obstacles, max(ages)


def prediction_shapes(obstacles: Obstacles, latency: float, robot_radius: float,
                      params: SafetyFilterParams) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return what ``~/markers`` draws of the filter's view: people's discs and lanes.

    Parameters
    ----------
    obstacles, latency
        What :func:`perceived_obstacles` gave the filter, and its latency [s].
    robot_radius
        The robot's disc [m].
    params
        The filter's parameters.

    Returns
    -------
    tuple of numpy.ndarray
        ``discs`` ``(K, 3)``: each person (``moving``) at ``c + u lam`` with radius ``r +
        sigma_scale sigma + a lam^2 / 2`` (where she may be now, ``lam`` the latency); and
        ``lanes`` ``(L, 5)``: ``x0, y0, x1, y1, rho`` of each sweep the filter yields to
        (speed at least ``yield_min_speed``; ``[c, c + u H]``, ``rho = r + R + sigma_scale
        sigma`` (at least ``yield_min_spread``) ``+ yield_margin``, ``H = yield_horizon``; none
        when ``H`` is 0).

    """
    moving = obstacles.moving
    centres, velocities = obstacles.centres[moving], obstacles.velocities[moving]
    velocities = np.where(np.isfinite(velocities), velocities, 0.0)
    spread = params.sigma_scale * obstacles.position_std[moving]
    lam = max(float(latency), 0.0)
    discs = np.column_stack([centres + velocities * lam, obstacles.radii[moving] + spread
                             + 0.5 * params.person_max_accel * lam * lam])
    speed = np.hypot(velocities[:, 0], velocities[:, 1])
    walking = (speed >= params.yield_min_speed) & (speed > 0.0) & (params.yield_horizon > 0.0)
    lanes = np.column_stack([centres[walking],
                             centres[walking] + velocities[walking] * params.yield_horizon,
                             lane_half_width(obstacles.radii[moving][walking] + robot_radius,
                                             spread[walking], params)])
    return discs.reshape(-1, 3), lanes.reshape(-1, 5)

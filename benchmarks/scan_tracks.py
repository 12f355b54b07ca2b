"""
Scan tracks: velocities of scan clusters tracked between scans, per tracker and parameters.

``python -m benchmarks.scan_tracks [--runs 40] [--json] [--json-out FILE]``

Crossing (the goals' scene): a robot drives along x at 0.2 m/s; a person (radius 0.25 m)
crosses 1.5-2.5 m ahead at a seeded speed of 0.5-1.0 m/s and heading; two posts (radius
0.1 m) stand still behind the robot, off the person's way.  A simulated LiDAR (LDS-01, or
LDS-02-like: NaN bins, varying beam count) scans at 5 Hz for 4 s; :func:`scan_to_circles`
gives circles (poses exact, 100 Hz), one centre per single-circle cluster, tracked by
:func:`track_circles` (the finite-difference filter) or :func:`track_kalman_circles` (the
Kalman tracks), given the scan's stamp or each circle's own time and sigma
(:func:`sweep_measurements`).  Reported per choice: the person's velocity error once its key
is 1.5 s old (median, 95th percentile), the posts' largest false speed per run after 1 s
(median and 95th percentile over runs), the time from the person's first sight to its first
non-zero velocity (median, 95th percentile) and that estimate's error (median), and how often
the person's key changed.

Reversal (the motion model's trade-off): the robot stands; a person 0.9-1.1 m to its left
walks along x at 1 m/s and from 1.5 s reverses at 2 m/s^2 (``person_max_accel``) to -1 m/s,
then walks back.  Reported: the largest velocity error from 1.5 s on (median over runs) and
the person's key changes.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from typing import Callable, List, Tuple

import numpy as np

from ripf_nav.core.perception.kalman_scan import sweep_measurements
from ripf_nav.core.perception.kalman_tracks import (KalmanTable, KalmanTrackParams,
                                                    track_kalman_circles)
from ripf_nav.core.perception.obstacle_tracks import track_circles, TrackParams, TrackTable
from ripf_nav.core.perception.scan_circles import scan_to_circles, ScanParams
from ripf_nav.core.simulation.lidar import LidarParams, simulate_scan

NO_WALLS = np.zeros((0, 4))
POSTS = np.array([[-0.8, 1.2], [-0.8, -1.2]])
RADII = np.array([0.25, 0.1, 0.1])
KALMAN = KalmanTrackParams.for_scans()
#: name -> (parameters, each circle timed by sweep_measurements)
CHOICES = {
    'default (still 5 mm, filter 0.3 s)': (TrackParams(), False),
    'still 2 cm': (TrackParams(still_distance=0.02), False),
    'still 3 cm, filter 0.5 s': (TrackParams(still_distance=0.03, velocity_filter=0.5), False),
    'for_scans(): still 5 cm, filter 0.5 s': (TrackParams.for_scans(), False),
    'Kalman for_scans(), scan stamp': (KALMAN, False),
    'Kalman, scan stamp, measurement_sigma 3 cm':
        (dataclasses.replace(KALMAN, measurement_sigma=0.03), False),
    'Kalman, one model (accel_psd 0.1, no maneuver step), timed':
        (dataclasses.replace(KALMAN, accel_psd=0.1, maneuver_psd=0.1), True),
    'Kalman for_scans(), timed (sweep_measurements)': (KALMAN, True),
}
Motion = Callable[[np.ndarray], np.ndarray]


def crossing(rng: np.random.Generator) -> Tuple[Motion, Motion, Motion]:
    """Return the robot's pose, the person's position and velocity as functions of time."""
    speed = rng.uniform(0.5, 1.0)
    heading = math.pi / 2 + rng.uniform(-0.5, 0.5)
    person_v = speed * np.array([math.cos(heading), math.sin(heading)])
    person_0 = np.array([rng.uniform(1.5, 2.5), 0.0]) - 2.0 * person_v

    def robot(t):
        t = np.asarray(t, float)
        return np.stack([0.2 * t, 0 * t, 0 * t], axis=-1)
    return (robot, lambda t: person_0 + np.asarray(t, float)[:, None] * person_v,
            lambda t: np.broadcast_to(person_v, (len(t), 2)))


def reversal(rng: np.random.Generator) -> Tuple[Motion, Motion, Motion]:
    """Return the same for a person who reverses at 2 m/s^2 beside a standing robot."""
    y = rng.uniform(0.9, 1.1)
    accel, start, turn = 2.0, 1.5, 1.0        # [m/s^2], [s], [s] from +1 to -1 m/s

    def speed(t):
        return np.clip(1.0 - accel * (t - start), -1.0, 1.0)

    def along(t):                               # the integral of speed from 0
        inside = np.clip(t - start, 0.0, turn)
        return (np.minimum(t, start) + inside - accel * inside ** 2 / 2
                - np.maximum(t - start - turn, 0.0))

    def robot(t):
        return np.zeros(np.shape(t) + (3,))
    return (robot, lambda t: np.stack([along(np.asarray(t, float)), 0 * np.asarray(t) + y], 1),
            lambda t: np.stack([speed(np.asarray(t, float)), 0 * np.asarray(t)], 1))


def run(seed: int, lidar: LidarParams, params, timed: bool = False, scene=crossing) -> dict:
    """
    Track one seeded scene; return the person's errors and the posts' false speeds.

    ``params``: :class:`TrackParams` (the finite-difference filter) or
    :class:`KalmanTrackParams`; ``timed``: the Kalman tracks get each circle's own time and
    sigma (:func:`sweep_measurements`) instead of the scan's stamp.
    """
    rng = np.random.default_rng(seed)
    robot, person, person_velocity = scene(rng)

    def centres(t):
        t = np.asarray(t, float)
        return np.concatenate([person(t)[:, None, :], np.broadcast_to(POSTS, (len(t), 2, 2))],
                              1)

    pose_times = np.arange(0.0, 5.0, 0.01)
    poses = robot(pose_times)
    kalman = isinstance(params, KalmanTrackParams)
    table = KalmanTable.empty() if kalman else TrackTable.empty()
    person_keys, person_err, all_err, post_speed, born = [], [], [], [], {}
    first_sight = first_velocity = first_error = None
    for k in range(20):
        stamp = 0.2 * k
        scan = simulate_scan(stamp, robot, centres, RADII, NO_WALLS, lidar, rng)
        seen = scan_to_circles(scan, pose_times, poses, ScanParams())
        single = np.flatnonzero(np.bincount(seen.cluster)[seen.cluster] == 1)
        circles, radii = seen.centres[single], seen.radii[single]
        when, sigmas = sweep_measurements(scan, circles, radii, robot(stamp + 0.1),
                                          lidar.scan_offset, params if kalman else KALMAN)
        if kalman:
            table, keys, v, _, _ = track_kalman_circles(
                table, when if timed else stamp, circles, params, sigmas=sigmas if timed else None)
        else:
            table, keys, v, _ = track_circles(table, stamp, circles, params)
        truth = centres(np.array([stamp + 0.1]))[0]
        for key, c, vel, t in zip(keys, circles, v, when):
            born.setdefault(key, stamp)
            nearest = int(np.argmin(np.hypot(*(truth - c).T)))
            if nearest == 0:
                error = float(np.hypot(*(vel - person_velocity(np.array([t]))[0])))
                person_keys.append(key)
                first_sight = stamp if first_sight is None else first_sight
                if first_velocity is None and np.any(vel):
                    first_velocity, first_error = stamp - first_sight, error
                if stamp - born[key] >= 1.5:
                    person_err.append(error)
                if stamp >= 1.5:
                    all_err.append(error)
            elif stamp >= 1.0:
                post_speed.append(float(np.hypot(*vel)))
    return {'person_err': person_err, 'post_speed': max(post_speed, default=0.0),
            'key_changes': sum(a != b for a, b in zip(person_keys, person_keys[1:])),
            'first_velocity_s': math.inf if first_velocity is None else first_velocity,
            'first_velocity_err': math.nan if first_error is None else first_error,
            'peak_err_after_1_5_s': max(all_err, default=math.nan)}


def _stat(values, q):
    values = np.asarray(values, float)
    return float(np.percentile(values, q)) if len(values) else math.nan


def measure(runs: int) -> List[dict]:
    """Return one row per LiDAR model and choice (both trackers, both scenes)."""
    rows = []
    for model in ('lds-01', 'lds-02'):
        lidar = LidarParams(model=model)
        for name, (params, timed) in CHOICES.items():
            results = [run(seed, lidar, params, timed) for seed in range(runs)]
            turns = [run(seed, lidar, params, timed, reversal) for seed in range(runs)]
            err = np.concatenate([r['person_err'] for r in results] + [np.zeros(0)])
            posts = [r['post_speed'] for r in results]
            first = [r['first_velocity_s'] for r in results]
            rows.append({
                'model': model, 'params': name,
                'tracker': 'kalman' if isinstance(params, KalmanTrackParams) else 'filter',
                'timed': timed,
                'person_speed_error_median': _stat(err, 50),
                'person_speed_error_p95': _stat(err, 95),
                'post_false_speed_median': _stat(posts, 50),
                'post_false_speed_p95': _stat(posts, 95),
                'first_velocity_after_sight_median_s': _stat(first, 50),
                'first_velocity_after_sight_p95_s': _stat(first, 95),
                'first_velocity_error_median': float(np.nanmedian(
                    [r['first_velocity_err'] for r in results])),
                'person_key_changes_per_run': float(np.mean([r['key_changes']
                                                             for r in results])),
                'reversal_peak_error_median': _stat([r['peak_err_after_1_5_s'] for r in turns],
                                                    50),
                'reversal_key_changes_per_run': float(np.mean([r['key_changes']
                                                               for r in turns])),
                'track_params': dataclasses.asdict(params)})
    return rows


def main(argv=None) -> int:
    """Print the table (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--runs', type=int, default=40)
    parser.add_argument('--json', action='store_true')
    parser.add_argument('--json-out', help='also write the rows as JSON to this file')
    args = parser.parse_args(argv)
    rows = measure(args.runs)
    if args.json_out:
        with open(args.json_out, 'w') as out:
            out.write(json.dumps(rows, indent=1) + '\n')
    if args.json:
        sys.stdout.write(json.dumps(rows, indent=1) + '\n')
        return 0
    sys.stdout.write('| LiDAR | tracker and parameters | person speed error median / p95 '
                     '[m/s] | posts false speed median / p95 [m/s] | first velocity after '
                     'first sight median / p95 [s] (its error [m/s]) | person key changes '
                     'per run | reversal: peak error [m/s], key changes |\n'
                     '|---|---|---|---|---|---|---|\n')
    for r in rows:
        sys.stdout.write(f"| {r['model']} | {r['params']} | "
                         f"{r['person_speed_error_median']:.3f} / "
                         f"{r['person_speed_error_p95']:.3f} | "
                         f"{r['post_false_speed_median']:.3f} / {r['post_false_speed_p95']:.3f}"
                         f" | {r['first_velocity_after_sight_median_s']:.2f} / "
                         f"{r['first_velocity_after_sight_p95_s']:.2f} "
                         f"({r['first_velocity_error_median']:.3f})"
                         f" | {r['person_key_changes_per_run']:.2f} | "
                         f"{r['reversal_peak_error_median']:.2f}, "
                         f"{r['reversal_key_changes_per_run']:.2f} |\n")
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""
Scan tracks: velocities of scan clusters tracked between scans, per choice of track parameters.

``python -m benchmarks.scan_tracks [--runs 40] [--json]``

Each run: a robot drives along x at 0.2 m/s; a person (radius 0.25 m) crosses 1.5-2.5 m ahead
at a seeded speed of 0.5-1.0 m/s and heading; two posts (radius 0.1 m) stand still behind the
robot, off the person's way.  A
simulated LiDAR (LDS-01, or LDS-02-like: NaN bins, varying beam count) scans at 5 Hz for 4 s;
:func:`scan_to_circles` gives circles (poses exact, 100 Hz), one centre per single-circle
cluster, and :func:`track_circles` tracks them.  Reported per parameter choice: the person's
velocity error once its key is 1.5 s old (median, 95th percentile), the posts' largest false speed
(median and 95th percentile over runs), and how often the person's key changed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from typing import List

import numpy as np

from ripf_nav.core.perception.obstacle_tracks import track_circles, TrackParams, TrackTable
from ripf_nav.core.perception.scan_circles import scan_to_circles, ScanParams
from ripf_nav.core.simulation.lidar import LidarParams, simulate_scan

NO_WALLS = np.zeros((0, 4))
CHOICES = {
    'default (still 5 mm, filter 0.3 s)': TrackParams(),
    'still 2 cm': TrackParams(still_distance=0.02),
    'still 3 cm, filter 0.5 s': TrackParams(still_distance=0.03, velocity_filter=0.5),
    'for_scans(): still 5 cm, filter 0.5 s': TrackParams.for_scans(),
}


def run(seed: int, lidar: LidarParams, params: TrackParams) -> dict:
    """Track one seeded crossing; return the person's errors and the posts' false speeds."""
    rng = np.random.default_rng(seed)
    speed = rng.uniform(0.5, 1.0)
    heading = math.pi / 2 + rng.uniform(-0.5, 0.5)
    person_v = speed * np.array([math.cos(heading), math.sin(heading)])
    person_0 = np.array([rng.uniform(1.5, 2.5), 0.0]) - 2.0 * person_v
    posts = np.array([[-0.8, 1.2], [-0.8, -1.2]])
    radii = np.array([0.25, 0.1, 0.1])

    def robot(t):
        t = np.asarray(t, float)
        return np.stack([0.2 * t, 0 * t, 0 * t], axis=-1)

    def centres(t):
        t = np.asarray(t, float)
        person = person_0 + t[:, None] * person_v
        return np.concatenate([person[:, None, :], np.broadcast_to(posts, (len(t), 2, 2))], 1)

    pose_times = np.arange(0.0, 5.0, 0.01)
    poses = robot(pose_times)
    table = TrackTable.empty()
    person_keys, person_err, post_speed, born = [], [], [], {}
    for k in range(20):
        stamp = 0.2 * k
        scan = simulate_scan(stamp, robot, centres, radii, NO_WALLS, lidar, rng)
        seen = scan_to_circles(scan, pose_times, poses, ScanParams())
        single = np.flatnonzero(np.bincount(seen.cluster)[seen.cluster] == 1)
        table, keys, v, _ = track_circles(table, stamp, seen.centres[single], params)
        truth = centres(np.array([stamp + 0.1]))[0]
        for key, c, vel in zip(keys, seen.centres[single], v):
            born.setdefault(key, stamp)
            nearest = int(np.argmin(np.hypot(*(truth - c).T)))
            if nearest == 0:
                person_keys.append(key)
                if stamp - born[key] >= 1.5:
                    person_err.append(float(np.hypot(*(vel - person_v))))
            elif stamp >= 1.0:
                post_speed.append(float(np.hypot(*vel)))
    changes = sum(a != b for a, b in zip(person_keys, person_keys[1:]))
    return {'person_err': person_err, 'post_speed': max(post_speed, default=0.0),
            'key_changes': changes}


def measure(runs: int) -> List[dict]:
    """Return one row per LiDAR model and parameter choice."""
    rows = []
    for model in ('lds-01', 'lds-02'):
        lidar = LidarParams(model=model)
        for name, params in CHOICES.items():
            results = [run(seed, lidar, params) for seed in range(runs)]
            err = np.concatenate([r['person_err'] for r in results] + [np.zeros(0)])
            posts = np.array([r['post_speed'] for r in results])
            rows.append({
                'model': model, 'params': name,
                'person_speed_error_median': float(np.median(err)) if len(err) else math.nan,
                'person_speed_error_p95': float(np.percentile(err, 95)) if len(err) else math.nan,
                'post_false_speed_median': float(np.median(posts)),
                'post_false_speed_p95': float(np.percentile(posts, 95)),
                'person_key_changes_per_run': float(np.mean([r['key_changes']
                                                             for r in results])),
                'track_params': dataclasses.asdict(params)})
    return rows


def main(argv=None) -> int:
    """Print the table (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--runs', type=int, default=40)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    rows = measure(args.runs)
    if args.json:
        sys.stdout.write(json.dumps(rows, indent=1) + '\n')
        return 0
    sys.stdout.write('| LiDAR | track parameters | person speed error median / p95 [m/s] | '
                     'posts false speed median / p95 [m/s] | person key changes per run |\n'
                     '|---|---|---|---|---|\n')
    for r in rows:
        sys.stdout.write(f"| {r['model']} | {r['params']} | "
                         f"{r['person_speed_error_median']:.3f} / "
                         f"{r['person_speed_error_p95']:.3f} | "
                         f"{r['post_false_speed_median']:.3f} / {r['post_false_speed_p95']:.3f}"
                         f" | {r['person_key_changes_per_run']:.2f} |\n")
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""
Scan -> circles: accuracy on simulated scans, cost per scan, ray-cast cost.

``python -m benchmarks.scan_circles [--accuracy | --timing] [--scenes 200] [--repeats 300]
[--set NAME=VALUE] [--json]`` (both parts without ``--accuracy`` or ``--timing``)

Accuracy: ``--scenes`` seeded scenes of k = 1..5 circles (radius 0.1-0.25 m, none hiding
another) in two sets: ``separated`` (centres 1-2 m from the robot, surfaces at least 0.5 m
apart) and ``close`` (1-3 m, surfaces at least 0.1 m apart: people side by side, a bed and a
cart), seen by a simulated LDS-01 and an LDS-02-like LiDAR (sigma 0.01 m; NaN bins and a
varying beam count), for the default thresholds and the alternatives in ``VARIANTS``.  For
each: scenes where the circle count was right, true -> found circles over all scenes, and the
centre and radius errors over the matched circles of the right-count scenes [cm].

Cost: :func:`scan_to_circles` on a 360-beam LDS-01 scan and a 2,000-beam scan of the same
scene in a walled room (median and p99 over ``--repeats`` calls), beside a plain-numpy
yardstick timed in turn with it (polar to Cartesian and a gap threshold of the same beams: the
least any scan -> points -> clusters pass does), and :func:`cast_rays` for 360 beams x 30 and
x 1,000 circles.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from typing import Callable, List, Optional

import numpy as np

from ripf_nav.core.perception.scan_circles import scan_to_circles, ScanParams
from ripf_nav.core.simulation.lidar import cast_rays, LidarParams, simulate_scan

NO_WALLS = np.zeros((0, 4))


# threshold alternatives measured beside the defaults (ScanParams field overrides)
VARIANTS = (('default', {}),
            ('tight', {'group_distance': 0.05, 'group_proportion': 0.02}),
            ('loose', {'group_distance': 0.2, 'group_proportion': 0.1}),
            ('small circles', {'max_radius': 0.15}))
SCENE_SETS = (('separated', {}), ('close', {'far': 3.0, 'min_gap': 0.1}))


def scene(rng: np.random.Generator, k: int, near: float = 1.0, far: float = 2.0,
          min_gap: float = 0.5):
    """Return k mutually unoccluded circles near-far m from the origin, min_gap apart."""
    while True:
        bearing = rng.uniform(-math.pi, math.pi, k)
        dist = rng.uniform(near, far, k)
        centres = np.stack([dist * np.cos(bearing), dist * np.sin(bearing)], 1)
        radii = rng.uniform(0.1, 0.25, k)
        gap = np.hypot(*(centres[:, None] - centres[None]).T) - radii - radii[:, None]
        half = np.arcsin(radii / dist)
        apart = np.abs((bearing[:, None] - bearing[None] + math.pi) % (2 * math.pi) - math.pi)
        clear = apart - half[:, None] - half[None] + np.eye(k) * 9
        if k == 1 or (np.min(gap + np.eye(k) * 9) > min_gap and np.min(clear) > 0.05):
            return centres, radii


def accuracy(model: str, scenes: int, params: ScanParams, **scene_set) -> dict:
    """Count and centre accuracy of scan -> circles on seeded scenes (``scene`` keywords)."""
    right, true_total, found_total = 0, 0, 0
    centre_err: List[float] = []
    radius_err: List[float] = []
    for seed in range(scenes):
        rng = np.random.default_rng(seed)
        k = 1 + seed % 5
        centres, radii = scene(rng, k, **scene_set)
        pose = np.array([0.0, 0.0, rng.uniform(-3, 3)])
        scan = simulate_scan(10.0, pose, centres, radii, NO_WALLS, LidarParams(model=model),
                             rng)
        result = scan_to_circles(scan, np.array([9.9, 10.3]), np.array([pose, pose]), params)
        true_total += k
        found_total += len(result.radii)
        if len(result.radii) != k:
            continue
        right += 1
        distance = np.linalg.norm(centres[:, None] - result.centres[None], axis=-1)
        match = np.argmin(distance, axis=1)
        centre_err.extend(distance[np.arange(k), match])
        radius_err.extend(result.radii[match] - radii)
    err = 100.0 * np.asarray(centre_err + [math.nan] * (not centre_err))
    rad = 100.0 * np.asarray(radius_err + [math.nan] * (not radius_err))
    return {'model': model, 'scenes': scenes, 'count_right': right,
            'true_circles': true_total, 'found_circles': found_total,
            'centre_err_median_cm': float(np.median(err)),
            'centre_err_p95_cm': float(np.percentile(err, 95)),
            'centre_err_max_cm': float(err.max()),
            'radius_err_mean_cm': float(rad.mean()), 'radius_err_sd_cm': float(rad.std())}


def timed(call: Callable[[], object], repeats: int) -> dict:
    """Median and p99 wall time of ``call`` [ms]."""
    return timed_together([call], repeats)[0]


def timed_together(calls: List[Callable[[], object]], repeats: int) -> List[dict]:
    """
    Median and p99 wall time of each call [ms], the calls taking turns.

    Taking turns, every call sees the same load of a shared machine, so their ratio holds
    even when the absolute times do not.
    """
    for call in calls:
        call()
    samples = np.zeros((repeats, len(calls)))
    for i in range(repeats):
        for j, call in enumerate(calls):
            start = time.perf_counter()
            call()
            samples[i, j] = time.perf_counter() - start
    ms = 1e3 * samples
    return [{'median_ms': float(np.median(column)), 'p99_ms': float(np.percentile(column, 99))}
            for column in ms.T]


def yardstick(ranges: np.ndarray, angle_min: float, increment: float) -> np.ndarray:
    """Plain numpy: valid beams to points and gap breaks (no poses, no circles)."""
    ok = np.isfinite(ranges)
    index = np.flatnonzero(ok)
    angle = angle_min + index * increment
    x, y = ranges[ok] * np.cos(angle), ranges[ok] * np.sin(angle)
    gaps = np.hypot(np.diff(x), np.diff(y))
    return np.cumsum(gaps > 0.1)


def costs(repeats: int, params: ScanParams) -> List[dict]:
    """Time scan -> circles, the yardstick and the ray-cast."""
    rows = []
    rng = np.random.default_rng(0)
    centres, radii = scene(rng, 5)
    walls = np.array([[-3, -3, 3, -3], [3, -3, 3, 3], [3, 3, -3, 3], [-3, 3, -3, -3]], float)
    history = (np.arange(9.8, 10.4, 0.01), None)
    poses = np.stack([0.1 * history[0], np.zeros_like(history[0]), 0.5 * history[0]], 1)
    for beams in (360, 2000):
        scan = simulate_scan(10.0, poses[20], centres, radii, walls,
                             LidarParams(beams=beams), rng)
        result = scan_to_circles(scan, history[0], poses, params)
        ours, plain = timed_together(
            [lambda s=scan: scan_to_circles(s, history[0], poses, params),
             lambda s=scan: yardstick(s.ranges, s.angle_min, s.angle_increment)], repeats)
        rows.append({'case': f'scan_to_circles {beams} beams', 'circles': len(result.radii),
                     'beams': beams, **ours,
                     'yardstick_ratio': ours['median_ms'] / plain['median_ms']})
        rows.append({'case': f'numpy yardstick {beams} beams', 'circles': None,
                     'beams': beams, **plain})
    for count in (30, 1000):
        c = rng.uniform(-10, 10, (count, 2))
        r = rng.uniform(0.1, 0.3, count)
        origins = np.zeros((360, 2))
        angles = np.arange(360) * (2 * math.pi / 360)
        rows.append({'case': f'cast_rays 360 beams x {count} circles', 'circles': count,
                     **timed(lambda c=c, r=r: cast_rays(origins, angles, c, r, walls, 3.5),
                             max(repeats // 5, 20))})
    return rows


def _override(params: ScanParams, item: str) -> ScanParams:
    """Apply one ``NAME=VALUE`` to ``params`` (numbers and true/false)."""
    name, _, value = item.partition('=')
    current = getattr(params, name)
    if isinstance(current, bool):
        parsed = value.strip().lower() in ('1', 'true', 'yes', 'on')
    else:
        parsed = type(current)(value)
    return dataclasses.replace(params, **{name: parsed})


def accuracy_table(scenes: int, base: ScanParams) -> List[dict]:
    """Accuracy rows for every scene set, LiDAR model and threshold variant."""
    rows = []
    for set_name, scene_set in SCENE_SETS:
        for variant, changes in VARIANTS:
            params = dataclasses.replace(base, **changes)
            for model in ('lds-01', 'lds-02'):
                rows.append({'scenes_set': set_name, 'variant': variant, 'changes': changes,
                             **accuracy(model, scenes, params, **scene_set)})
    return rows


def _write_tables(out, table: List[dict], timing: List[dict]) -> None:
    if table:
        out.write('| scenes | thresholds | LiDAR | scenes with right count | true -> found '
                  'circles | centre err median / p95 / max [cm] | radius err mean +- sd '
                  '[cm] |\n|---|---|---|---|---|---|---|\n')
    for row in table:
        changes = ', '.join(f'{k} {v:g}' for k, v in row['changes'].items())
        label = f'{row["variant"]} ({changes})' if changes else row['variant']
        out.write(f'| {row["scenes_set"]} | {label} | {row["model"]} | '
                  f'{row["count_right"]}/{row["scenes"]} | '
                  f'{row["true_circles"]} -> {row["found_circles"]} | '
                  f'{row["centre_err_median_cm"]:.2f} / {row["centre_err_p95_cm"]:.2f} / '
                  f'{row["centre_err_max_cm"]:.2f} | {row["radius_err_mean_cm"]:+.2f} +- '
                  f'{row["radius_err_sd_cm"]:.2f} |\n')
    if timing:
        out.write('\n| case | median [ms] | p99 [ms] | median / yardstick |\n'
                  '|---|---|---|---|\n')
    for row in timing:
        ratio = row.get('yardstick_ratio')
        out.write(f'| {row["case"]} | {row["median_ms"]:.3f} | {row["p99_ms"]:.3f} | '
                  f'{"" if ratio is None else f"{ratio:.1f}"} |\n')


def main(argv: Optional[List[str]] = None) -> int:
    """Print the accuracy and cost tables (or one JSON document)."""
    parser = argparse.ArgumentParser(prog='python -m benchmarks.scan_circles')
    part = parser.add_mutually_exclusive_group()
    part.add_argument('--accuracy', action='store_true', help='only the accuracy table')
    part.add_argument('--timing', action='store_true', help='only the cost table')
    parser.add_argument('--scenes', type=int, default=200)
    parser.add_argument('--repeats', type=int, default=300)
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='ScanParams override, e.g. group_distance=0.1')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    params = ScanParams()
    for item in args.set:
        params = _override(params, item)
    table = [] if args.timing else accuracy_table(args.scenes, params)
    timing = [] if args.accuracy else costs(args.repeats, params)
    if args.json:
        print(json.dumps({'params': dataclasses.asdict(params), 'accuracy': table,
                          'timing': timing}, indent=2))
        return 0
    _write_tables(sys.stdout, table, timing)
    return 0


if __name__ == '__main__':
    sys.exit(main())

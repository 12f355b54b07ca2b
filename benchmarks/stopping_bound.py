"""
The closed-loop stopping bound of the simulated Burger: distance and time against the speed.

    python -m benchmarks.stopping_bound [--json] [--quick]

Every stop of :func:`ripf_nav.core.control.stopping_response.stopping_response` over a grid:
cruise commands v = 0.02..0.22 m/s (step 0.02) and omega = 0, 1.0, 2.84 rad/s, the command
going to zero after 0.2..3.5 s of cruise (starting up, accelerating and cruising, at different
phases of the disturbance), with the default sinusoidal disturbance and with the random one
(seeds 0 and 1).  The stops are binned by the speed measured at the zero command (0.02 m/s
bins, upper edges 0.02..0.24 m/s); a bin's bound is the largest distance and settle time of any
stop at or below its edge (a cumulative maximum, so the bound grows with the speed).  The table
it prints is what :data:`ripf_nav.core.safety.stopping.MEASURED_BOUND` ships.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from typing import List, Optional

import numpy as np
from ripf_nav.core.control.stopping_response import stopping_response
from ripf_nav.core.control.velocity_tracking import make_tracking_setup, UncertaintyParams
from ripf_nav.core.simulation.bench_runs import machine_info

SPEEDS = tuple(round(0.02 * k, 2) for k in range(1, 12))
TURN_RATES = (0.0, 1.0, 2.84)
CRUISE_TIMES = (0.2, 0.4, 0.6, 0.8, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5)
EDGES = tuple(round(0.02 * k, 2) for k in range(1, 13))


def disturbances(quick: bool):
    """Yield (label, setup factory) of the disturbances the grid covers."""
    yield 'sinusoid', lambda duration: make_tracking_setup(duration=duration)
    for seed in ((0,) if quick else (0, 1)):
        yield f'random seed {seed}', lambda duration, seed=seed: make_tracking_setup(
            uncertainty=UncertaintyParams(disturbance='random'), duration=duration,
            rng=np.random.default_rng(seed))


def measure(quick: bool = False) -> dict:
    """Run the grid; return the stops and the bound table as a dict."""
    speeds = SPEEDS[::2] if quick else SPEEDS
    cruise = CRUISE_TIMES[::3] if quick else CRUISE_TIMES
    stops = []
    start = time.perf_counter()
    for (label, factory), v, omega, t in itertools.product(disturbances(quick), speeds,
                                                           TURN_RATES, cruise):
        response = stopping_response((v, omega), t, setup=factory(t + 4.0))
        stops.append({'disturbance': label, 'command': [v, omega], 'cruise_s': t,
                      **response._asdict()})
    wall = time.perf_counter() - start
    table = []
    distance = settle = 0.0
    for edge in EDGES:
        inside = [s for s in stops if abs(s['speed']) <= edge]
        distance = max([distance] + [s['distance'] for s in inside])
        settle = max([settle] + [s['settle_time'] for s in inside])
        table.append([edge, round(distance, 4), round(settle, 2)])
    above = [s for s in stops if abs(s['speed']) > EDGES[-1]]
    never = [s for s in stops if math.isnan(s['settle_time'])]
    return {'benchmark': 'stopping_bound', 'stops': len(stops), 'wall_s': round(wall, 2),
            'table_speed_distance_time': table, 'stops_above_last_edge': len(above),
            'stops_never_settled': len(never),
            'peak_deceleration_max': round(max(s['peak_deceleration'] for s in stops), 3),
            'machine': machine_info()}


def main(argv: Optional[List[str]] = None) -> int:
    """Run the command line; return the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='a smaller grid (a check)')
    parser.add_argument('--json', action='store_true', help='print one JSON document')
    args = parser.parse_args(argv)
    result = measure(args.quick)
    if args.json:
        sys.stdout.write(json.dumps(result, indent=2) + '\n')
        return 0
    sys.stdout.write(f'{result["stops"]} stops in {result["wall_s"]} s; peak deceleration '
                     f'{result["peak_deceleration_max"]} m/s^2; above the last edge '
                     f'{result["stops_above_last_edge"]}, never settled '
                     f'{result["stops_never_settled"]}\n')
    sys.stdout.write('speed <= [m/s]  distance [m]  settle time [s]\n')
    for edge, distance, settle in result['table_speed_distance_time']:
        sys.stdout.write(f'{edge:14.2f}  {distance:12.4f}  {settle:15.2f}\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())

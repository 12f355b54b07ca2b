"""
How close a person may stand for the passive-safety filter to let the robot move.

    python -m benchmarks.person_reach [--json]

The robot stands at the origin facing +x, at rest (measured speed 0), commanded (v_max, 0); one
person (r = 0.25 m, sigma 0.01 m, at rest, so no lane and no yielding) stands beside its path
at a centre distance d.  Each row is the largest speed
:class:`~ripf_nav.core.safety.filter_scalar_kernel.SafetyFilter` admits, for both stopping
models (the shipped ``closed_loop`` bound of the simulated Burger, ``decel`` at 2.5 m/s^2) and
the latency the filter is given (pose age + scan age: 0, 0.1 s, the mean age of a 5 Hz scan,
and 0.2 s) plus one 0.05 s control period, the shipped ``person_max_accel`` 2 m/s^2.

Why it matters (issue 18): a person's disc grows by ``person_max_accel T^2 / 2`` over the time
``T`` the robot needs to be at rest, 0.82-1.3 s with the closed-loop bound, so the robot may not
move at all within about 1.1-1.3 m of a standing person.  ``pacing``'s route crosses the middle
of a 2.2 m lane, so the walker is never more than 1.1 m from the crossing point, and no robot
under this rule can cross it there; ``ward``'s carer walks the 2 m aisle 0.5 m from its lower
edge, so a robot passing her is at most 1.4 m from her line.  Also printed: the shipped
distances of those two scenarios, for the reader.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Dict, List, Optional

import numpy as np
from ripf_nav.core.safety.filter_scalar_kernel import safety_filter
from ripf_nav.core.safety.passive_filter import Obstacles, SafetyFilterParams
from ripf_nav.core.safety.stopping import StoppingParams

DISTANCES = (0.8, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.8, 2.0, 2.2, 2.4)
LATENCIES = (0.0, 0.1, 0.2)
MODELS = {'closed_loop': StoppingParams(),
          'decel 2.5': StoppingParams(model='decel', deceleration=2.5)}
ROBOT_RADIUS, PERSON_RADIUS, LIMITS, PERIOD = 0.105, 0.25, (0.22, 2.84), 0.05
#: farthest the walker gets from the route's crossing point (``pacing``) and largest distance
#: of a robot in the aisle from the carer's line (``ward``) [m]
SHIPPED = {'pacing: walker to the crossing point, at most': 1.1,
           'ward: robot in the aisle to the carer, at most': 1.4}


def admissible_speed(distance: float, latency: float, stopping: StoppingParams,
                     params: SafetyFilterParams = SafetyFilterParams()) -> float:
    """Return the largest speed [m/s] admitted with the person ``distance`` m beside the path."""
    person = Obstacles(np.array([[0.0, distance]]), np.array([PERSON_RADIUS]),
                       np.zeros((1, 2)), np.array([0.01]), np.array([True]))
    result = safety_filter((LIMITS[0], 0.0), (0.0, 0.0, 0.0), 0.0, latency, PERIOD, person,
                           ROBOT_RADIUS, LIMITS, stopping, params)
    return round(float(result.v), 4)


def measure() -> Dict[str, object]:
    """Return the table: per model and latency, the admitted speed at each distance."""
    rows = {name: {f'{latency:.1f}': [admissible_speed(d, latency, stopping) for d in DISTANCES]
                   for latency in LATENCIES} for name, stopping in MODELS.items()}
    return {'benchmark': 'person_reach', 'distances_m': list(DISTANCES),
            'latencies_s': list(LATENCIES), 'period_s': PERIOD,
            'person_max_accel': SafetyFilterParams().person_max_accel,
            'admitted_speed_m_s': rows, 'shipped_m': SHIPPED}


def main(argv: Optional[List[str]] = None) -> int:
    """Command-line entry point; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--json', action='store_true', help='print one JSON document')
    args = parser.parse_args(argv)
    result = measure()
    if args.json:
        sys.stdout.write(json.dumps(result, indent=2) + '\n')
        return 0
    print('largest admitted speed [m/s] with a standing person d m beside the path')
    print(f"{'model, latency':22}" + ''.join(f'{d:>6.1f}' for d in DISTANCES))
    for name, by_latency in result['admitted_speed_m_s'].items():
        for latency, speeds in by_latency.items():
            print(f'{name + ", " + latency + " s":22}' + ''.join(f'{v:>6.2f}' for v in speeds))
    for what, value in SHIPPED.items():
        print(f'{what}: {value} m')
    return 0


if __name__ == '__main__':
    sys.exit(main())

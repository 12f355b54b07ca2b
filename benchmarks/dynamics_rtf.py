"""
Real-time factor of the 1 kHz tracking loop (adaptive controller + RK4 dynamics), one robot.

    python -m benchmarks.dynamics_rtf [--seconds S] [--json]

The loop is driven the way a node drives it: one
:func:`~ripf_nav.core.control.velocity_tracking.tracking_step` per 10 ms planner tick, ten 1 ms
sub-steps each, on a smooth reference, with the default uncertainty (20 % mismatch, sinusoidal
disturbance).  RTF = simulated seconds per wall second.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import List, Optional

from ripf_nav.core.control.controller import ControllerParams
from ripf_nav.core.control.velocity_tracking import (initial_tracking_state, make_tracking_setup,
                                                     tracking_step)
from ripf_nav.core.simulation.bench_runs import machine_info


def measure(seconds: float, tick: float = 0.01, substep: float = 0.001) -> dict:
    """Run ``seconds`` of simulated time and return the timing as a dict."""
    setup = make_tracking_setup(controller_params=ControllerParams(mode='adaptive'),
                                duration=seconds)
    state = initial_tracking_state(setup)
    n_sub = int(round(tick / substep))
    ticks = int(round(seconds / tick))
    start = time.perf_counter()
    for k in range(ticks):
        t = k * tick
        command = (0.1 + 0.05 * math.sin(0.5 * t), 0.5 * math.sin(0.3 * t))
        state, _ = tracking_step(state, command, tick, n_sub, setup)
    wall = time.perf_counter() - start
    simulated = ticks * tick
    return {'benchmark': 'dynamics_rtf', 'mode': 'adaptive', 'substep_s': substep,
            'tick_s': tick, 'simulated_s': simulated, 'wall_s': wall,
            'real_time_factor': simulated / wall,
            'us_per_substep': wall / (ticks * n_sub) * 1e6,
            'machine': machine_info()}


def main(argv: Optional[List[str]] = None) -> int:
    """Run the command line; return the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--seconds', type=float, default=60.0,
                        help='simulated seconds to run (default 60)')
    parser.add_argument('--json', action='store_true', help='print one JSON document')
    args = parser.parse_args(argv)
    if not args.seconds > 0:
        parser.error(f'--seconds {args.seconds}: must be positive')
    result = measure(args.seconds)
    if args.json:
        sys.stdout.write(json.dumps(result, indent=2) + '\n')
    else:
        sys.stdout.write(f"real-time factor {result['real_time_factor']:.0f}x at 1 kHz "
                         f"({result['us_per_substep']:.2f} us per sub-step, "
                         f"{result['simulated_s']:.0f} s simulated in "
                         f"{result['wall_s']:.2f} s)\n")
    return 0


if __name__ == '__main__':
    sys.exit(main())

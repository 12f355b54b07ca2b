"""
The safety filter's cost in the node's own session, beside its planner cycle: a bag replayed.

    python -m benchmarks.filter_in_session [--bag bags/ward_scan_ri_apf] [--rounds 3] [--json]

``benchmarks/safety_filter_cost.py`` times synthetic scenes whose obstacle set is unchanged
between calls.  In the node the set changes at almost every pose: between scans the tracks'
velocities decay (finite differences) or their sigmas grow (Kalman), so the filter prepares it
anew (:meth:`~ripf_nav.core.safety.filter_scalar_kernel.SafetyFilter.prepared`).  This replays
a reference bag through :class:`~ripf_nav.core.session.NavigationSession` as ``ripf-nav
replay`` does, and times every call of the session's safety filter and of its planner cycle
(``perf_counter_ns``), pose by pose, so both share the machine's load.  Printed: the medians,
their ratio (the issue's goal: the filter <= 2x the planner cycle), the share of calls that
prepared a new set, the obstacles a call saw, whether the replay matched, and the empty 10^6
Python loop (compare runs by it).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from typing import Dict, List, Optional

from benchmarks.planner_cycle import python_speed_ms
from ripf_nav.core.simulation.bench_runs import machine_info
from ripf_nav.tools.replay import replay

GOAL_RATIO = 2.0


def measure(bag: str) -> Dict[str, object]:
    """Replay ``bag`` once, timing the session's filter and planner cycle; the medians."""
    times: Dict[str, List[int]] = {'filter': [], 'cycle': []}
    seen = {'prepared': 0, 'obstacles': []}
    clock = time.perf_counter_ns

    def instrument(session) -> None:
        passive, cycle = session.passive_filter, session.cycle

        def timed_filter(*args, **kwargs):
            before = passive._prepared
            start = clock()
            result = passive(*args, **kwargs)
            times['filter'].append(clock() - start)
            seen['prepared'] += passive._prepared is not before
            seen['obstacles'].append(len(args[5].radii))
            return result

        def timed_cycle(*args, **kwargs):
            start = clock()
            result = cycle(*args, **kwargs)
            times['cycle'].append(clock() - start)
            return result
        session.passive_filter, session.cycle = timed_filter, timed_cycle

    report = replay(bag, on_session=instrument)
    filter_us = statistics.median(times['filter']) / 1e3
    cycle_us = statistics.median(times['cycle']) / 1e3
    calls = len(times['filter'])
    return {'filter_calls': calls, 'cycle_calls': len(times['cycle']),
            'filter_median_us': round(filter_us, 2), 'cycle_median_us': round(cycle_us, 2),
            'ratio': round(filter_us / cycle_us, 3),
            'prepared_fraction': round(seen['prepared'] / max(calls, 1), 3),
            'obstacles_median': statistics.median(seen['obstacles']) if calls else 0,
            'replay_ok': bool(report.ok)}


def main(argv: Optional[List[str]] = None) -> int:
    """Command-line entry point; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--bag', default='bags/ward_scan_ri_apf')
    parser.add_argument('--rounds', type=int, default=3, help='replays (default 3)')
    parser.add_argument('--json', action='store_true', help='print one JSON document')
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error(f'--rounds {args.rounds}: must be >= 1')
    rounds = []
    for _ in range(args.rounds):
        loop = python_speed_ms()
        rounds.append(dict(measure(args.bag), python_loop_1e6_ms=loop))
    out = {'benchmark': 'filter_in_session', 'bag': args.bag, 'goal_ratio': GOAL_RATIO,
           'rounds': rounds, 'machine': machine_info()}
    human = sys.stderr if args.json else sys.stdout
    for row in rounds:
        print(f"filter {row['filter_median_us']} us, planner cycle {row['cycle_median_us']} us: "
              f"{row['ratio']}x ({row['filter_calls']} calls, {row['prepared_fraction']:.0%} "
              f"prepared a new set, {row['obstacles_median']} obstacles; replay ok "
              f"{row['replay_ok']}; empty loop {row['python_loop_1e6_ms']} ms)", file=human)
    if args.json:
        json.dump(out, sys.stdout, indent=2)
        sys.stdout.write('\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""
1,000 obstacles re-published once a second, poses at 100 Hz, into ``planner_node``.

``python -m benchmarks.many_obstacles [--count 1000] [--period 1.0] [--rate 100]
[--seconds 60] [--json]``
``python -m benchmarks.many_obstacles publish [--count 1000] [--period 1.0]`` (the
obstacle publisher alone)

An obstacle publisher process (node ``ripf_obstacle_field``) publishes a MarkerArray of
``--count`` cylinders on ``obstacles`` (reliable, transient local, as the sim does) every
``--period`` seconds, each time with every obstacle moved a little (a bounded random walk,
at most :data:`JITTER` from its grid place).  The obstacles fill a 40 m x 25 m grid whose
nearest cell is more than 2 m from the probe's robot, so every obstacle stays out of the
planner's range d* and the command keeps encoding its pose's sequence number (see
:mod:`benchmarks.load_1khz`, whose probe measures the latency here): the planner
still converts the whole list and evaluates every obstacle on each cycle.

Reported as for ``load_1khz``, plus ``obstacle_updates``: how many obstacle lists the planner
accepted (its ``N obstacles`` log lines), which should be about one per ``--period``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import re
import sys
from typing import List, Optional

from benchmarks.load_1khz import measure, print_summary, ROBOT
import numpy as np

JITTER = 0.1          #: maximum distance of an obstacle from its grid place [m]
STEP = 0.02           #: random-walk step per update, per axis [m]
RADIUS = 0.2          #: [m]
SPACING = 1.0         #: grid spacing [m]
ORIGIN = (0.0, 4.0)   #: lower-left grid place; the robot at (-5, 2) is > 5 m away [m]


def grid(count: int) -> np.ndarray:
    """Return ``(count, 2)`` grid places, 40 columns wide, from :data:`ORIGIN`."""
    index = np.arange(count)
    return np.stack([ORIGIN[0] + SPACING * (index % 40),
                     ORIGIN[1] + SPACING * (index // 40)], axis=1).astype(float)


def step_obstacles(places: np.ndarray, centres: np.ndarray,
                   rng: np.random.Generator) -> np.ndarray:
    """Take one random-walk step of every centre, kept within :data:`JITTER` of its place."""
    moved = centres + rng.uniform(-STEP, STEP, centres.shape)
    offset = moved - places
    norm = np.maximum(np.linalg.norm(offset, axis=1, keepdims=True), 1e-12)
    return places + offset * np.minimum(1.0, JITTER / norm)


def publish_main(argv: Optional[List[str]] = None) -> int:
    """Run the ``publish`` mode: the obstacle publisher node, until SIGINT/SIGTERM."""
    parser = argparse.ArgumentParser(prog='many_obstacles publish')
    parser.add_argument('--count', type=int, default=1000)
    parser.add_argument('--period', type=float, default=1.0, help='[s]')
    parser.add_argument('--seed', type=int, default=0)
    args, ros_args = parser.parse_known_args(argv)

    from rclpy.node import Node
    from visualization_msgs.msg import MarkerArray

    from ripf_nav.ros import conversions
    from ripf_nav.ros.qos import LATCHED_QOS
    from ripf_nav.ros.runner import run_node

    class ObstacleField(Node):
        """``obstacles``: ``count`` slowly moving cylinders, re-published every ``period``."""

        def __init__(self, **kwargs) -> None:
            super().__init__('ripf_obstacle_field', **kwargs)
            self.rng = np.random.default_rng(args.seed)
            self.places = grid(args.count)
            self.centres = self.places.copy()
            self.radii = np.full(args.count, RADIUS)
            self.publisher = self.create_publisher(MarkerArray, 'obstacles', LATCHED_QOS)
            self.updates = 0
            self.create_timer(args.period, self.publish)
            self.publish()

        def publish(self) -> None:
            self.centres = step_obstacles(self.places, self.centres, self.rng)
            now = self.get_clock().now().nanoseconds * 1e-9
            self.publisher.publish(conversions.obstacles_to_msg(self.centres, self.radii,
                                                                'world', now))
            self.updates += 1

    return run_node(ObstacleField, [sys.argv[0], *ros_args])


def main(argv: Optional[List[str]] = None) -> int:
    """Run the measurement (or, with ``publish``, the publisher)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ['publish']:
        return publish_main(argv[1:])
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--count', type=int, default=1000, help='obstacles')
    parser.add_argument('--period', type=float, default=1.0, help='obstacle update period [s]')
    parser.add_argument('--rate', type=float, default=100.0, help='pose rate [Hz]')
    parser.add_argument('--seconds', type=float, default=60.0, help='measured duration [s]')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    report = run(args.count, args.period, args.rate, args.seconds,
                 log=lambda text: sys.stderr.write(text + '\n'))
    print_summary(report)
    sys.stderr.write(f"obstacle lists accepted by the planner: {report['obstacle_updates']}\n")
    if args.json:
        print(json.dumps(report, indent=2))
    codes_ok = all(code == 0 for code in report['exit_codes'].values())
    return 0 if codes_ok and report['commands_ok'] else 1


def run(count: int = 1000, period: float = 1.0, rate: float = 100.0, seconds: float = 60.0,
        warmup: float = 1.0, out: Optional[Path] = None, log=lambda text: None) -> dict:
    """
    Measure the planner with ``count`` moving obstacles and poses at ``rate``.

    Returns a :func:`measure` report plus ``obstacles``, ``obstacle_period_s`` and
    ``obstacle_updates``.
    """
    if np.linalg.norm(grid(count) - ROBOT, axis=1).min() <= 2.0 + JITTER:
        raise ValueError("the obstacle grid must stay out of the probe robot's range")
    publisher = [sys.executable, '-m', 'benchmarks.many_obstacles', 'publish',
                 '--count', str(count), '--period', str(period)]
    # no scenario: the planner's obstacles are the published ones only
    report = measure(rate, seconds, warmup, planner_args=(), helpers=[publisher],
                     settle=max(2.0, 2.0 * period), out=out, log=log)
    text = (Path(report['logs']) / 'planner_node.log').read_text()
    report.update(benchmark='many_obstacles', obstacles=count, obstacle_period_s=period,
                  obstacle_updates=len(re.findall(rf'\]: {count} obstacles$', text, re.M)))
    return report


if __name__ == '__main__':
    raise SystemExit(main())

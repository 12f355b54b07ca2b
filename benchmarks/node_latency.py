"""
Measure the pose-to-command latency of ``planner_node`` between processes.

A minimal rclpy ping-pong (:mod:`benchmarks.echo_node`) is measured in the same run beside it.

``python -m benchmarks.node_latency [--poses N] [--rate HZ] [--json]``

A peer process publishes PoseStamped on ``pose`` at ``rate`` (planner: with a goal, so every
pose is answered) and timestamps each answer on ``cmd_vel``; the pose's position x carries its
sequence number so each answer is paired with its pose.  Reported: median, p90, p99 and max of
(answer received - pose published) [us], and the fraction of poses answered.  DDS stays on
loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST is set here if unset).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time

from geometry_msgs.msg import PoseStamped, Twist
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from ripf_nav.core.simulation.bench_runs import machine_info
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import COMMAND_QOS, GOAL_QOS, POSE_QOS

# Read by the DDS middleware when rclpy.init() creates the context, not at import.
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def measure(command, poses: int, rate: float, send_goal: bool) -> dict:
    """Start ``command`` (a node process), ping it ``poses`` times, return statistics."""
    process = subprocess.Popen(command, env=dict(os.environ), stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node('ripf_latency_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    received = {}
    # commands carry no sequence number: answers are paired with poses in order
    answers = []
    # (watchdog zeros of the planner carry linear.x = 0 and are not answers to a pose)
    node.create_subscription(
        Twist, 'cmd_vel',
        lambda m: answers.append(time.perf_counter()) if m.linear.x > 0 else None, COMMAND_QOS)
    pose_pub = node.create_publisher(PoseStamped, 'pose', POSE_QOS)
    goal_pub = node.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
    try:
        deadline = time.monotonic() + 30.0
        while (pose_pub.get_subscription_count() == 0
               or not node.get_publishers_info_by_topic('/cmd_vel')):
            if time.monotonic() > deadline:
                raise RuntimeError(f'{command[0]} did not come up')
            executor.spin_once(timeout_sec=0.05)
        if send_goal:
            while goal_pub.get_subscription_count() == 0:
                executor.spin_once(timeout_sec=0.05)
            goal_pub.publish(conversions.pose_to_msg(50.0, 0.0, 0.0, 0.0, 'world'))
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        answers.clear()
        sent = []
        period = 1.0 / rate
        for i in range(poses):
            msg = conversions.pose_to_msg(1e-4 * i, 0.0, 0.0, time.time(), 'world')
            sent.append(time.perf_counter())
            pose_pub.publish(msg)
            next_time = sent[-1] + period
            while time.perf_counter() < next_time:
                executor.spin_once(timeout_sec=max(next_time - time.perf_counter(), 0.0))
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        process.send_signal(signal.SIGINT)
        process.wait(timeout=10)
    count = min(len(sent), len(answers))
    latency = (np.array(answers[:count]) - np.array(sent[:count])) * 1e6
    received['answered_fraction'] = len(answers) / len(sent)
    received.update({f'p{q}_us': float(np.percentile(latency, q)) for q in (50, 90, 99)})
    received['max_us'] = float(latency.max())
    return received


def main(argv=None) -> int:
    """Run both measurements and print a table and, with --json, JSON."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--poses', type=int, default=2000)
    parser.add_argument('--rate', type=float, default=100.0)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    binary = os.path.dirname(sys.executable)
    results = {
        'ping_pong': measure([sys.executable, '-m', 'benchmarks.echo_node'],
                             args.poses, args.rate, send_goal=False),
        'planner_node': measure([os.path.join(binary, 'planner_node')], args.poses, args.rate,
                                send_goal=True),
    }
    report = {'benchmark': 'node_latency', 'poses': args.poses, 'rate_hz': args.rate,
              'results': results,
              'machine': machine_info()}
    for name, row in results.items():
        sys.stderr.write(f"{name:<13} median {row['p50_us']:8.0f} us  p90 {row['p90_us']:8.0f}"
                         f"  p99 {row['p99_us']:8.0f}  max {row['max_us']:8.0f}  answered "
                         f"{row['answered_fraction']:.3f}\n")
    if args.json:
        print(json.dumps(report, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

"""A test-side ROS peer in its own rclpy Context, and node processes started as a user would."""

import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from rcl_interfaces.msg import Log
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import Marker, MarkerArray

BIN = Path(sys.executable).parent
#: A test that checks every pose a node publishes subscribes best effort (to match the
#: sensor-data publisher) but 2,000 deep: a peer that falls behind on a loaded machine keeps
#: the poses instead of dropping all but the last 5 (CI once lost 0.6 s of a 100 Hz stream).
OBSERVER_POSE_QOS = QoSProfile(depth=2000, reliability=ReliabilityPolicy.BEST_EFFORT)


class Peer:
    """An rclpy node in a private context, spun on demand by the test."""

    def __init__(self, name='test_peer'):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.01, max(end - time.monotonic(), 0.0)))

    def spin_until(self, condition, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return condition()

    def wait_matched(self, publishers=(), subscribers=None, publishers_on=None, timeout=20.0,
                     also=lambda: True):
        """
        Spin until the endpoints have matched; return whether they did within ``timeout`` [s].

        ``publishers``: this peer's publishers, each needing a subscriber (or ``{publisher:
        count}``); ``subscribers``: ``{topic: count}`` of subscribers the graph must show;
        ``publishers_on``: ``{topic: count}`` of publishers; ``also``: a further condition
        (poses seen, a process alive).
        """
        wanted = publishers if isinstance(publishers, dict) else dict.fromkeys(publishers, 1)

        def matched():
            return (all(p.get_subscription_count() >= n for p, n in wanted.items())
                    and all(self.node.count_subscribers(t) >= n
                            for t, n in (subscribers or {}).items())
                    and all(self.node.count_publishers(t) >= n
                            for t, n in (publishers_on or {}).items())
                    and also())
        return self.spin_until(matched, timeout)

    def now(self):
        return self.node.get_clock().now().nanoseconds * 1e-9

    def watch_log(self, node_name):
        """
        Return a list of the ``/rosout`` text of the node named ``node_name``.

        The list fills, while the peer spins, with the text of every ``/rosout`` message of
        that node (to wait on a log line, not on a sleep).
        """
        lines = []
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)   # as rcl's rosout
        self.node.create_subscription(
            Log, '/rosout', lambda msg: lines.append(msg.msg) if msg.name == node_name else None,
            qos)
        return lines

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def cylinder_markers(circles, frame_id='world', namespace='', stamp=None, first_id=0):
    """
    Return a MarkerArray of CYLINDER markers, one per ``(x, y, radius)`` of ``circles``.

    ``stamp`` [s] goes in every header (None: zero); the scale is the diameter in x and y; a
    non-finite radius goes in as it is (to test the rejection).  Ids count from ``first_id``.
    """
    if stamp is not None:
        sec = math.floor(stamp)
        nanosec = round((stamp - sec) * 1e9)
        sec, nanosec = sec + nanosec // 10**9, nanosec % 10**9      # 0.9999999999 s: (1, 0)
    array = MarkerArray()
    for k, (x, y, radius) in enumerate(circles):
        marker = Marker(type=Marker.CYLINDER, action=Marker.ADD, id=first_id + k, ns=namespace)
        marker.header.frame_id = frame_id
        if stamp is not None:
            marker.header.stamp.sec, marker.header.stamp.nanosec = sec, nanosec
        marker.pose.position.x, marker.pose.position.y = float(x), float(y)
        marker.pose.orientation.w = 1.0
        marker.scale.x = marker.scale.y = 2.0 * float(radius)
        marker.scale.z = 1.0
        array.markers.append(marker)
    return array


def start_node(executable, *ros_args, env=None):
    """Start ``lib``/``bin`` console script ``executable`` with ``--ros-args ros_args``."""
    command = [str(BIN / executable)]
    if ros_args:
        command += ['--ros-args', *ros_args]
    return subprocess.Popen(command, env=dict(os.environ, **(env or {})),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def stop_node(process, sig=signal.SIGINT, timeout=10.0):
    """Signal a node process and return (exit code, output)."""
    if process.poll() is None:
        process.send_signal(sig)
    try:
        output, _ = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        output, _ = process.communicate()
    return process.returncode, output

"""
Stopping nodes as ``ros2 launch``, scripts and CI do: every node exits 0, no traceback.

``timeout -s INT ros2 launch ...`` and a terminal's Ctrl-C deliver SIGINT to the whole process
group, and launch forwards another SIGINT to each node; CI runners and ``docker stop`` send
SIGTERM.  One group of real processes (sim, planner, recorder and a multi-robot host, as
``sim_demo.launch.py`` starts them, plus a multi-robot process in namespace ``mr0``) is started
in a process group of its own per signal pattern, driven until the planners command motion,
then signalled.  Every process must exit 0 with no ``Traceback``/``KeyboardInterrupt`` in its
log, each planner's last command must be zero (after non-zero ones), and the recorder's bag must
read back with rosbags.

The pauses between the signals of a pattern are the stimulus (the gap launch leaves between
the terminal's SIGINT and its own), not synchronisation: readiness is the planners' commands
seen and the recorder's messages on disk, and the exits are polled.  The whole of it must take
under 5 s (launch's SIGTERM escalation), so the file runs in the ``alone`` pass.
"""

import os
import signal
import subprocess
import sys
import time

from geometry_msgs.msg import PoseStamped, Twist
from helpers import messages_on_disk
import pytest
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import COMMAND_QOS, GOAL_QOS
from ros_helpers import BIN, Peer
from rosbags.highlevel import AnyReader

#: alone: the 5 s limit below is ros2 launch's SIGTERM escalation, a wall-clock limit on four
#: processes stopping; beside another xdist worker's nodes it measures that worker's load.
pytestmark = [pytest.mark.ros, pytest.mark.alone]

#: (first signal to the group, then (signal, delay [s]) to each process).
PATTERNS = {
    'int-int-1ms': (signal.SIGINT, (signal.SIGINT, 0.001)),
    'int-int-50ms': (signal.SIGINT, (signal.SIGINT, 0.05)),
    'int-int-300ms': (signal.SIGINT, (signal.SIGINT, 0.3)),
    'int-term-50ms': (signal.SIGINT, (signal.SIGTERM, 0.05)),
    'term': (signal.SIGTERM, None),
}
GOAL = (5.0, 2.0)            # fixed_local_minima's goal [m]
MOVING_COMMANDS = 20         # non-zero commands each planner must have sent before the signal
START_TIMEOUT = 60.0         # [s] for four processes to start on a loaded 2-core machine
EXIT_TIMEOUT = 15.0          # [s]; ros2 launch escalates to SIGTERM after 5 s, SIGKILL later


def start_group(tmp_path):
    """Start the four processes in one new process group; returns {name: (Popen, log path)}."""
    commands = {
        'sim': [str(BIN / 'sim_robot_node')],
        'planner': [str(BIN / 'planner_node')],
        'recorder': [str(BIN / 'recorder_node'), '--ros-args', '-p',
                     f'output:={tmp_path / "bag"}', '-p', 'flush_period:=0.1'],
        'multi': [sys.executable, '-m', 'ripf_nav.tools.multi_robot', 'both', '--count', '1',
                  '--prefix', 'mr'],
    }
    env = dict(os.environ, PYTHONUNBUFFERED='1', RCUTILS_LOGGING_BUFFERED_STREAM='0')
    group = None
    processes = {}
    for name, command in commands.items():
        log_path = tmp_path / f'{name}.log'
        with open(log_path, 'w') as log:
            process = subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT,
                                       process_group=0 if group is None else group)
        group = group if group is not None else process.pid
        processes[name] = (process, log_path)
    return group, processes


def topics_on_disk(bag):
    """Topics with at least one message in the recorder's MCAP file as flushed so far."""
    return {topic for topic, _, _ in messages_on_disk(bag / 'bag_0.mcap')}


def send(process, sig):
    """Signal one process if it is still running (it may have exited cleanly already)."""
    try:
        if process.poll() is None:
            process.send_signal(sig)
    except ProcessLookupError:
        pass


@pytest.mark.slow
@pytest.mark.parametrize('pattern', list(PATTERNS))
def test_every_node_exits_cleanly_under_launch_style_signals(pattern, tmp_path):
    first, second = PATTERNS[pattern]
    group, processes = start_group(tmp_path)
    peer = Peer('shutdown_probe')
    logs = {name: path for name, (_, path) in processes.items()}
    try:
        commands = {'/cmd_vel': [], '/mr0/cmd_vel': []}
        goal_pubs = []
        for topic, received in commands.items():
            peer.node.create_subscription(Twist, topic, received.append, COMMAND_QOS)
            goal_pubs.append(peer.node.create_publisher(
                PoseStamped, topic.replace('cmd_vel', 'goal_pose'), GOAL_QOS))
        goal = conversions.pose_to_msg(GOAL[0], GOAL[1], 0.0, 0.0, 'world')

        def moving(received):
            return sum(1 for c in received if c.linear.x != 0.0) >= MOVING_COMMANDS

        sent = [-1.0] * len(goal_pubs)

        def ready():
            for index, (pub, received) in enumerate(zip(goal_pubs, commands.values())):
                fresh = time.monotonic() - sent[index] < 1.0
                if pub.get_subscription_count() > 0 and not moving(received) and not fresh:
                    pub.publish(goal)    # volatile: resend until the planner acts on it
                    sent[index] = time.monotonic()
            return (all(moving(r) for r in commands.values())
                    and {'/cmd_vel', '/pose'} <= topics_on_disk(tmp_path / 'bag'))

        up = peer.spin_until(ready, START_TIMEOUT)
        assert up, ({t: len(r) for t, r in commands.items()},
                    {n: p.read_text()[-2000:] for n, p in logs.items()})
        before = {topic: len(received) for topic, received in commands.items()}
        started = time.monotonic()

        os.killpg(group, first)
        if second is not None:
            sig, delay = second
            time.sleep(delay)       # the stimulus: launch's forwarded signal comes this late
            for process, _ in processes.values():
                send(process, sig)
        exit_times = {}

        def all_exited():
            exit_times.update({name: round(time.monotonic() - started, 2)
                               for name, (p, _) in processes.items()
                               if name not in exit_times and p.poll() is not None})
            return len(exit_times) == len(processes)

        peer.spin_until(all_exited, EXIT_TIMEOUT)   # spinning: the planners' last words arrive
        stopped = time.monotonic() - started

        def stopped_at_zero():
            return all(r and (r[-1].linear.x, r[-1].angular.z) == (0.0, 0.0)
                       for r in commands.values())

        peer.spin_until(stopped_at_zero, 2.0)   # take what was acknowledged before the exits
        failures = []
        for name, (process, log_path) in processes.items():
            if process.poll() is None:
                process.kill()
                process.wait()
            text = log_path.read_text()
            if process.returncode != 0 or 'Traceback' in text or 'KeyboardInterrupt' in text:
                failures.append(f'{name}: exit {process.returncode}\n{text[-1500:]}')
        assert not failures, f'{pattern}:\n' + '\n'.join(failures)
        assert stopped < 5.0, f'{exit_times} s to stop: ros2 launch sends SIGTERM after 5 s'
        for topic, received in commands.items():
            last = received[-1]
            assert len(received) > before[topic], f'{topic}: nothing after the signal'
            assert (last.linear.x, last.angular.z) == (0.0, 0.0), (topic, last)
        with AnyReader([tmp_path / 'bag']) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
            read = sum(1 for _ in reader.messages())
        assert counts.get('/cmd_vel', 0) > 0 and counts.get('/pose', 0) > 0, counts
        assert read == sum(counts.values())
    finally:
        peer.close()
        for process, _ in processes.values():
            if process.poll() is None:
                process.kill()
                process.wait()

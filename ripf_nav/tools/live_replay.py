"""``ripf-nav replay BAG --live``: play a bag's inputs into a real ``planner_node`` over DDS.

Starts ``planner_node`` with the bag's recorded ``~/parameters`` (and ``use_sim_time``), plays
``pose``, ``goal_pose`` and ``obstacles`` with their recorded timing and ``/clock`` (``ripf-nav
bag play``, a separate process), records what the planner answers on ``cmd_vel`` and compares.

Isolation
    Everything runs in a private namespace, ``/ripf_replay_<pid>`` (``/clock`` remapped into
    it too), so a replay neither drives a robot running in the same ROS domain nor hears its
    poses, goals, obstacles or clock.

Comparison
    Unlike the offline replay this crosses DDS twice: best-effort poses may be lost on the way,
    and the watchdog's zero commands depend on the live timing.  Each live command carries its
    receipt time on the played ``/clock``; it is matched, in order, with the first recorded
    motion command (v > 0) equal within ``tolerance`` whose log time is within
    :data:`MATCH_WINDOW` of it.  Lost poses make the live stream a subsequence of the recorded
    one; the time window keeps a command that differs from falling onto an equal value far
    ahead (saturated commands such as (0.22, 2.84) recur).  The report gives the fraction of
    recorded motion commands reproduced and the first recorded one that was not.  Values that
    are reproduced are reproduced exactly: the planner's commands are a function of pose, goal,
    obstacles and parameters only.
"""

from __future__ import annotations

import os
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Tuple

import rclpy
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from ripf_nav.ros import conversions
from ripf_nav.tools.demo import executable
from ripf_nav.ros.qos import COMMAND_QOS

LIVE_MIN_COVERAGE = 0.9  #: --check in live mode: best-effort losses may cost up to 10 %
MATCH_WINDOW = 1.0       #: [s] largest |receipt time - recorded log time| of a matched command
PLAYED_TOPICS = ('/pose', '/goal_pose', '/obstacles')
#: [s] from the player seeing the planner's subscriptions to its first message: the planner's
#: side of DDS discovery may finish later, and best-effort poses sent before it are lost (seen:
#: the first 2 s of poses with bag play's default 0.5 s)
START_DELAY = 3.0

Timed = Tuple[float, float, float]   # (time [s], v, omega)


@dataclass
class LiveReport:
    """Outcome of a live replay."""

    bag: str
    namespace: str
    commands_recorded: int
    commands_live: int
    motion_recorded: int
    motion_matched: int
    first_unmatched: Optional[dict]
    exit_codes: dict
    max_abs_diff: Optional[dict] = None

    @property
    def coverage(self) -> float:
        """Fraction of recorded motion commands reproduced live."""
        return self.motion_matched / self.motion_recorded if self.motion_recorded else 0.0

    def as_json(self) -> dict:
        """JSON of ``replay --live``."""
        return {'bag': self.bag, 'mode': 'live', 'namespace': self.namespace,
                'commands_recorded': self.commands_recorded,
                'commands_matched': self.motion_matched,
                'max_abs_diff': self.max_abs_diff or {'linear': 0.0, 'angular': 0.0},
                'ok_rule': f'coverage >= {LIVE_MIN_COVERAGE} and every process exited 0',
                'commands_live': self.commands_live, 'motion_recorded': self.motion_recorded,
                'motion_matched': self.motion_matched, 'coverage': round(self.coverage, 6),
                'first_unmatched': self.first_unmatched, 'exit_codes': self.exit_codes}


def align(recorded: List[Timed], live: List[Timed], tolerance: float,
          window: float = MATCH_WINDOW) -> List[Optional[Timed]]:
    """For each recorded motion command, the live one that reproduced it, or None.

    ``recorded`` is time-ordered; each live motion command is matched with the first recorded
    command after the previous match that equals it within ``tolerance`` and whose time is
    within ``window`` of the live receipt time."""
    matches: List[Optional[Timed]] = [None] * len(recorded)
    cursor = 0
    for command in live:
        t_live, v, omega = command
        if v <= 0.0:
            continue
        while cursor < len(recorded) and recorded[cursor][0] < t_live - window:
            cursor += 1
        for index in range(cursor, len(recorded)):
            t_rec, rv, romega = recorded[index]
            if t_rec > t_live + window:
                break
            if abs(rv - v) <= tolerance and abs(romega - omega) <= tolerance:
                matches[index] = command
                cursor = index + 1
                break
    return matches


def matched_differences(recorded: List[Timed], matches: List[Optional[Timed]]) -> dict:
    """Largest |recorded - live| over the matched pairs (each within the tolerance)."""
    worst = {'linear': 0.0, 'angular': 0.0}
    for (_, v, omega), match in zip(recorded, matches):
        if match is not None:
            worst['linear'] = max(worst['linear'], abs(match[1] - v))
            worst['angular'] = max(worst['angular'], abs(match[2] - omega))
    return worst


def first_unmatched(recorded: List[Timed], matches: List[Optional[Timed]], live: List[Timed]
                    ) -> Optional[dict]:
    """The first recorded motion command not reproduced, with the live ones nearest in time."""
    for index, match in enumerate(matches):
        if match is None:
            t_rec, v, omega = recorded[index]
            near = sorted(live, key=lambda c: abs(c[0] - t_rec))[:3]
            return {'index': index, 'time_s': round(t_rec, 6), 'recorded': [v, omega],
                    'live_nearest': [[round(t, 6), lv, lw] for t, lv, lw in sorted(near)]}
    return None


def live_replay(bag: str, rate: float = 1.0, tolerance: float = 1e-6,
                log=lambda text: None) -> LiveReport:
    """Play ``bag`` into a fresh planner node; see the module docstring."""
    from ripf_nav.tools.replay import read_events
    events, recorded_msgs = read_events(Path(bag))
    snapshots = [e for e in events if e[1] == 'parameters']
    if not snapshots:
        raise ValueError(f'{bag}: no ~/parameters snapshot')
    namespace = f'/ripf_replay_{os.getpid()}'
    block = yaml.safe_load(snapshots[0][2].data)
    values = dict(block['ripf_planner']['ros__parameters'], use_sim_time=True)
    recorded = [(t, *command) for t, _, command in recorded_msgs]
    private = ['-r', f'__ns:={namespace}', '-r', f'/clock:={namespace}/clock']
    with tempfile.TemporaryDirectory() as folder:
        params = Path(folder) / 'planner.yaml'
        params.write_text(yaml.safe_dump(
            {f'{namespace}/ripf_planner': {'ros__parameters': values}}))
        planner = subprocess.Popen([executable('planner_node'), '--ros-args', *private,
                                    '--params-file', str(params)], env=dict(os.environ),
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        context = rclpy.Context()
        rclpy.init(context=context, args=[])
        node = Node('ripf_live_replay', context=context, cli_args=['--ros-args', *private],
                    parameter_overrides=[Parameter('use_sim_time', value=True)])
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        live: List[Timed] = []
        node.create_subscription(
            conversions.command_type(bool(values.get('enable_stamped_cmd_vel', False))),
            'cmd_vel', lambda m: live.append(
                (node.get_clock().now().nanoseconds * 1e-9, *conversions.command_from_msg(m))),
            COMMAND_QOS)
        codes = {}
        try:
            deadline = time.monotonic() + 30.0
            while not node.get_publishers_info_by_topic(f'{namespace}/cmd_vel'):
                if time.monotonic() > deadline or planner.poll() is not None:
                    raise RuntimeError('planner_node did not start')
                executor.spin_once(timeout_sec=0.05)
            log(f'planner up in {namespace}; playing the bag')
            player = subprocess.Popen(
                [executable('ripf-nav'), 'bag', 'play', str(bag), '--rate', str(rate),
                 '--clock', '--delay', str(START_DELAY), '--topics', *PLAYED_TOPICS,
                 '--wait-for-subscribers',
                 *PLAYED_TOPICS, '--ros-args', '-r', f'/clock:={namespace}/clock',
                 *[part for topic in PLAYED_TOPICS
                   for part in ('-r', f'{topic}:={namespace}{topic}')]],
                env=dict(os.environ), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            while player.poll() is None:
                executor.spin_once(timeout_sec=0.05)
            codes['player'] = player.returncode
            end = time.monotonic() + 1.0
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
        finally:
            if planner.poll() is None:
                planner.send_signal(signal.SIGINT)
            codes['planner_node'] = planner.wait(timeout=15)
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
    motion = [c for c in recorded if c[1] > 0.0]
    matches = align(motion, live, tolerance)
    return LiveReport(bag=str(bag), namespace=namespace, commands_recorded=len(recorded),
                      commands_live=len(live), motion_recorded=len(motion),
                      motion_matched=sum(m is not None for m in matches),
                      first_unmatched=first_unmatched(motion, matches, live),
                      exit_codes=codes, max_abs_diff=matched_differences(motion, matches))

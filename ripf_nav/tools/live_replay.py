"""
``ripf-nav replay BAG --live``: play a bag's inputs into a real ``planner_node`` over DDS.

Starts ``planner_node`` with the bag's recorded ``~/parameters`` (and ``use_sim_time``), plays
``pose``, ``goal_pose`` and ``obstacles`` with their recorded timing and ``/clock`` (``ripf-nav
bag play``, a separate process), records what the planner answers on ``cmd_vel`` and compares.

Isolation
    Everything runs in a private namespace, ``/ripf_replay_<pid>`` (``/clock`` remapped into
    it too), so a replay neither drives a robot running in the same ROS domain nor hears its
    poses, goals, obstacles or clock.

Comparison
    Unlike the offline replay this crosses DDS twice: best-effort poses may be lost on the way
    (the planner then answers fewer of them), and the watchdog's zero commands depend on the
    live timing, so the comparison covers the recorded *motion* commands (v > 0).  Each live
    command carries its receipt time on the played ``/clock``, which replays the bag's log
    times, so the two streams share a time base.  They are paired by order (:func:`align`): a
    monotone one-to-one pairing in which a recorded and a live command may pair only when their
    times are within :data:`MATCH_WINDOW`.  Among those it takes the one that reproduces the
    most commands, then the one that pairs the most, then the closest in time.  A lost pose
    leaves one recorded command unpaired, and a pose the live planner answered but the recorded
    one did not (a goal that won the race to the planner by one pose) leaves one live command
    unpaired; neither shifts the pairs after it.  Where no value is reproduced (a changed gain)
    the most pairs decide, and with no command lost or added that is the first with the first,
    the second with the second, and so on.  ``commands_recorded`` counts the recorded motion
    commands, ``commands_paired`` those with a live partner, ``commands_matched`` those whose
    partner is within ``tolerance``, and ``max_abs_diff`` is taken over every pair, so a changed
    gain shows as pairs that differ.  ``ok`` (:data:`LIVE_MIN_COVERAGE`): at least 90 % of the
    recorded motion commands matched, and every process exited 0.

Parameters and duration
    ``overrides`` (``--params``/``--set``) go over the recorded ``~/parameters``, as in the
    offline replay, so a replay can show what a changed parameter would have commanded.
    ``duration`` plays only the first seconds of the bag (the player is stopped with SIGINT)
    and compares the recorded commands logged in that span.

End of a run
    After the player is done the planner gets SIGINT; its last words are a zero command that it
    waits to have acknowledged, so once its process has exited every command it sent is in this
    node's queue, which is then drained.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import os
from pathlib import Path
import signal
import subprocess
import tempfile
import time
from typing import Any, List, Mapping, Optional, Tuple

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ripf_nav.core.schema import as_dict
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import COMMAND_QOS
from ripf_nav.tools.demo import executable
from ripf_nav.tools.replay import parameters_from_snapshot, read_events, ReplayError
import yaml

LIVE_MIN_COVERAGE = 0.9  #: --check in live mode: best-effort losses may cost up to 10 %
MATCH_WINDOW = 0.5       #: [s] largest |receipt time - recorded log time| of a pair
PLAYED_TOPICS = ('/pose', '/goal_pose', '/obstacles')
#: [s] from the player seeing the planner's subscriptions to its first message: the planner's
#: side of DDS discovery may finish later, and best-effort poses sent before it are lost (seen:
#: the first 2 s of poses with bag play's default 0.5 s)
START_DELAY = 3.0
#: [s] the longest wait for the planner to start and, at the end, to exit
PROCESS_TIMEOUT = 30.0
#: [s] after the planner exited: the queue counts as drained once this passes without a message
DRAIN_QUIET = 0.3

Timed = Tuple[float, float, float]   # (time [s], v, omega)

#: most motion commands a side align() compares: its two traceback tables take
#: 2 (n + 1)(m + 1) bytes, 200 MB at 10^4 (100 s of commands at 100 Hz)
ALIGN_LIMIT = 10 ** 4
# score of one pair in align(): reproducing first, then pairing, then closeness in time [ms,
# at most 500 a pair].  Lexicographic while each level's total stays below one unit of the
# level above, which holds up to 10^5 commands (10^5 * 500 < 10^8, 10^5 * 10^8 < 10^13, and
# the total 10^5 * (10^13 + 10^8) stays far below int64's 9.2e18).
_MATCH_SCORE = 10 ** 13
_PAIR_SCORE = 10 ** 8
_IMPOSSIBLE = -(4 * 10 ** 18)


@dataclass
class LiveReport:
    """Outcome of a live replay; the counts are over the recorded motion commands (v > 0)."""

    bag: str
    namespace: str
    commands_recorded: int
    commands_paired: int
    commands_matched: int
    max_abs_diff: dict
    commands_live: int
    recorded_total: int
    first_unmatched: Optional[dict]
    exit_codes: dict
    overrides: dict = field(default_factory=dict)
    duration_s: Optional[float] = None

    @property
    def coverage(self) -> float:
        """Fraction of recorded motion commands reproduced live within the tolerance."""
        return self.commands_matched / self.commands_recorded if self.commands_recorded else 0.0

    @property
    def ok(self) -> bool:
        """INTERFACES' live rule: >= 90 % reproduced and every process exited 0."""
        return (self.commands_recorded > 0 and self.coverage >= LIVE_MIN_COVERAGE
                and bool(self.exit_codes) and not any(self.exit_codes.values()))

    def as_json(self) -> dict:
        """JSON of ``replay --live``."""
        return {'bag': self.bag, 'mode': 'live', 'namespace': self.namespace,
                'commands_recorded': self.commands_recorded,
                'commands_matched': self.commands_matched,
                'max_abs_diff': self.max_abs_diff, 'ok': self.ok,
                'ok_rule': f'commands_matched >= {LIVE_MIN_COVERAGE} commands_recorded > 0 '
                           'and every process exited 0',
                'commands_paired': self.commands_paired,
                'motion_recorded': self.commands_recorded,
                'motion_matched': self.commands_matched, 'coverage': round(self.coverage, 6),
                'commands_live': self.commands_live, 'recorded_total': self.recorded_total,
                'overrides': self.overrides, 'duration_s': self.duration_s,
                'first_unmatched': self.first_unmatched, 'exit_codes': self.exit_codes}


def align(recorded: List[Timed], live: List[Timed], tolerance: float,
          window: float = MATCH_WINDOW) -> List[Optional[Timed]]:
    """
    Return for each recorded motion command the live motion command paired with it, or None.

    Both lists are time-ordered.  The pairing is monotone and one-to-one, pairs only commands
    within ``window`` of each other in time, and, lexicographically, reproduces as many as
    possible (``tolerance``), then pairs as many as possible, then minimises the time differences
    (see the module docstring).  Dynamic programming over the rows of recorded commands, each
    row one numpy pass (a running maximum for the skipped live commands).

    Raises
    ------
    ReplayError
        With more than :data:`ALIGN_LIMIT` commands on either side; replay the start of such a
        bag with ``--duration``.

    """
    moving = [c for c in live if c[1] > 0.0]
    n, m = len(recorded), len(moving)
    if max(n, m) > ALIGN_LIMIT:
        raise ReplayError(f'live replay compares at most {ALIGN_LIMIT} motion commands a side '
                          f'(got {n} recorded, {m} live): replay the start with --duration')
    pairs: List[Optional[Timed]] = [None] * n
    if not n or not m:
        return pairs
    times = np.array([c[0] for c in moving])
    values = np.array([(c[1], c[2]) for c in moving])
    score = np.zeros(m + 1, dtype=np.int64)
    diagonal = np.zeros((n + 1, m + 1), dtype=bool)    # dp[i][j] came from the pair (i-1, j-1)
    skipped = np.zeros((n + 1, m + 1), dtype=bool)     # dp[i][j] came from dp[i][j-1]
    for i, (t_rec, v, omega) in enumerate(recorded, start=1):
        gap = np.abs(times - t_rec)
        exact = ((np.abs(values[:, 0] - v) <= tolerance)
                 & (np.abs(values[:, 1] - omega) <= tolerance))
        gain = np.where(gap <= window, _PAIR_SCORE + _MATCH_SCORE * exact
                        - np.rint(gap * 1000.0).astype(np.int64), _IMPOSSIBLE)
        candidate = score.copy()                       # recorded command i-1 left unpaired
        through = score[:-1] + gain
        take = through > candidate[1:]
        candidate[1:] = np.where(take, through, candidate[1:])
        new = np.maximum.accumulate(candidate)
        diagonal[i, 1:] = take
        skipped[i, 1:] = new[1:] > candidate[1:]
        score = new
    i, j = n, m
    while i > 0 and j > 0:
        if skipped[i, j]:
            j -= 1
        elif diagonal[i, j]:
            pairs[i - 1] = moving[j - 1]
            i, j = i - 1, j - 1
        else:
            i -= 1
    return pairs


def pair_differences(recorded: List[Timed], pairs: List[Optional[Timed]]) -> dict:
    """Largest |recorded - live| over every pair, reproduced or not."""
    worst = {'linear': 0.0, 'angular': 0.0}
    for (_, v, omega), pair in zip(recorded, pairs):
        if pair is not None:
            worst['linear'] = max(worst['linear'], abs(pair[1] - v))
            worst['angular'] = max(worst['angular'], abs(pair[2] - omega))
    return worst


def reproduced(recorded: List[Timed], pairs: List[Optional[Timed]], tolerance: float
               ) -> List[bool]:
    """For each recorded command: paired with a live one within ``tolerance``."""
    return [pair is not None and abs(pair[1] - v) <= tolerance
            and abs(pair[2] - omega) <= tolerance
            for (_, v, omega), pair in zip(recorded, pairs)]


def first_unmatched(recorded: List[Timed], pairs: List[Optional[Timed]], live: List[Timed],
                    tolerance: float) -> Optional[dict]:
    """
    Return the first recorded motion command not reproduced.

    With its partner (``live``, None if unpaired) and the live commands nearest in time.
    """
    for index, ok in enumerate(reproduced(recorded, pairs, tolerance)):
        if not ok:
            t_rec, v, omega = recorded[index]
            near = sorted(live, key=lambda c: abs(c[0] - t_rec))[:3]
            pair = pairs[index]
            return {'index': index, 'time_s': round(t_rec, 6), 'recorded': [v, omega],
                    'live': None if pair is None else [round(pair[0], 6), pair[1], pair[2]],
                    'live_nearest': [[round(t, 6), lv, lw] for t, lv, lw in sorted(near)]}
    return None


def compare(bag: str, recorded_all: List[Timed], live: List[Timed], tolerance: float,
            start: float, duration: Optional[float]) -> dict:
    """Return the comparison fields of :class:`LiveReport` for the recorded commands in span."""
    end = math.inf if duration is None else start + duration
    motion = [c for c in recorded_all if c[1] > 0.0 and c[0] <= end]
    pairs = align(motion, live, tolerance)
    return {'commands_recorded': len(motion),
            'commands_paired': sum(p is not None for p in pairs),
            'commands_matched': sum(reproduced(motion, pairs, tolerance)),
            'max_abs_diff': pair_differences(motion, pairs), 'commands_live': len(live),
            'recorded_total': sum(c[0] <= end for c in recorded_all),
            'first_unmatched': first_unmatched(motion, pairs, live, tolerance)}


def planner_values(snapshot_text: str, overrides: Mapping[str, Any]) -> dict:
    """
    Return the live planner's parameters.

    The recorded snapshot with ``overrides`` on top, checked against the schema as the offline
    replay does (raises ParameterError).
    """
    return dict(as_dict(parameters_from_snapshot(snapshot_text, overrides)),
                use_sim_time=True)


def live_replay(bag: str, rate: float = 1.0, tolerance: float = 1e-6,
                overrides: Optional[Mapping[str, Any]] = None, duration: Optional[float] = None,
                log=lambda text: None) -> LiveReport:
    """
    Play ``bag`` into a fresh planner node; see the module docstring.

    Parameters
    ----------
    bag : str
        rosbag2 directory with ``pose``, ``goal_pose``, ``obstacles``, ``cmd_vel`` and the
        planner's ``~/parameters``.
    rate : float
        Playback speed factor.
    tolerance : float
        Largest |difference| of a reproduced command (v and omega).
    overrides : mapping, optional
        Planner parameters over the recorded ones (``--params``/``--set``).
    duration : float, optional
        Play only this many seconds of the bag [s, bag time].
    log : callable
        Progress lines.

    Returns
    -------
    LiveReport
        Counts over the recorded motion commands of the played span.

    """
    if duration is not None and not duration > 0.0:
        raise ValueError(f'duration must be > 0, not {duration}')
    overrides = dict(overrides or {})
    events, recorded_msgs = read_events(Path(bag))
    snapshots = [e for e in events if e[1] == 'parameters']
    if not snapshots:
        raise ValueError(f'{bag}: no ~/parameters snapshot')
    values = planner_values(snapshots[0][2].data, overrides)
    played = [e[0] for e in events if e[1] in ('pose', 'goal', 'obstacles')]
    if not played:
        raise ValueError(f'{bag}: no pose, goal_pose or obstacles to play')
    start = min(played)
    namespace = f'/ripf_replay_{os.getpid()}'
    recorded = [(t, *command) for t, _, command in recorded_msgs]
    end = math.inf if duration is None else start + duration
    motion = sum(c[1] > 0.0 and c[0] <= end for c in recorded)
    if motion > ALIGN_LIMIT:
        raise ReplayError(f'{bag}: {motion} recorded motion commands; live replay compares at '
                          f'most {ALIGN_LIMIT}: replay the start with --duration')
    live, codes = _run(bag, namespace, values, rate, start, duration, log)
    return LiveReport(bag=str(bag), namespace=namespace, exit_codes=codes, overrides=overrides,
                      duration_s=duration,
                      **compare(bag, recorded, live, tolerance, start, duration))


def _run(bag: str, namespace: str, values: dict, rate: float, start: float,
         duration: Optional[float], log) -> Tuple[List[Timed], dict]:
    """Start the planner, play the bag into it, collect its commands; (commands, exit codes)."""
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
        player = None
        try:
            deadline = time.monotonic() + PROCESS_TIMEOUT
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
            # the played clock passing the span's end (plus a window for the last answers)
            stop_at = None if duration is None else start + duration + MATCH_WINDOW
            while player.poll() is None:
                executor.spin_once(timeout_sec=0.05)
                if stop_at is not None and node.get_clock().now().nanoseconds * 1e-9 > stop_at:
                    player.send_signal(signal.SIGINT)
                    stop_at = None
            codes['player'] = player.returncode
        finally:
            if player is not None and player.poll() is None:
                player.send_signal(signal.SIGINT)
                codes['player'] = player.wait(timeout=PROCESS_TIMEOUT)
            if planner.poll() is None:
                planner.send_signal(signal.SIGINT)
            deadline = time.monotonic() + PROCESS_TIMEOUT
            while planner.poll() is None and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            if planner.poll() is None:
                planner.kill()
            codes['planner_node'] = planner.wait(timeout=PROCESS_TIMEOUT)
            _drain(executor, live)
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
    return live, codes


def _drain(executor: SingleThreadedExecutor, live: List[Timed]) -> None:
    """Take what is still queued: spin until :data:`DRAIN_QUIET` passes without a command."""
    deadline = time.monotonic() + PROCESS_TIMEOUT
    quiet_since, count = time.monotonic(), len(live)
    while time.monotonic() - quiet_since < DRAIN_QUIET and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        if len(live) != count:
            quiet_since, count = time.monotonic(), len(live)

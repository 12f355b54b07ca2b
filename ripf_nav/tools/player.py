"""
``ripf-nav bag play BAG``: publish a recorded bag again, with its timing and offered QoS.

A minimal ``ros2 bag play`` for machines without rosbag2 (node ``ripf_player``).

Messages
    Read with :class:`ripf_nav.io.bag.reader.BagReader` in log-time order (a damaged bag plays what
    a streaming reader recovers) and published as the recorded CDR bytes
    (``Publisher.publish(bytes)``: rclpy's raw publishing, no deserialisation). The publisher of
    each topic is created from the installed message class of the recorded type.

Timing
    Message ``k`` is due at ``T0 + (log_time_k - log_time_0) / rate`` on the steady clock, ``T0``
    being ``delay`` after the publishers were created (time for discovery to match the
    subscribers that already exist; volatile messages sent before that are lost). With
    ``wait_for`` (topic names; empty for every played topic), ``T0`` is ``delay`` after each of
    those topics has a matched subscriber (or :data:`WAIT_TIMEOUT` passed, with a warning):
    DDS discovery usually takes well under a second on one machine, but occasionally a few
    seconds, so scripted replays into a node under test should wait. One steady-clock
    timer drives playback: each call publishes every message that is due (late ones at once, in
    order), then re-arms itself for the next due time (``timer_period_ns`` + ``reset``), so
    nothing sleeps in a callback. ``loop`` starts over :data:`LOOP_GAP_NS` after the last message.

QoS
    Per topic, from the offered profiles recorded in the bag: reliable only if every recorded
    publisher was reliable, transient local only if every one was (so latched topics reach late
    subscribers while the player runs), keep-last with the largest recorded depth, or
    :data:`DEFAULT_DEPTH` where the recording reports none (DDS discovery gives remote depths as
    0, as rosbag2 records them); with no profile recorded, reliable volatile.

/clock
    With ``clock_hz > 0``, ``rosgraph_msgs/Clock`` at that rate on ``/clock`` (:data:`CLOCK_QOS`),
    holding the playback time ``log_time_0 + (now - T0) * rate`` (the first log time before
    playback starts; with ``loop`` it starts over with each pass; it stops with the last
    message); a recorded ``/clock`` topic is then not played.

End
    After the last message (without ``loop``) the player waits up to :data:`ACK_TIMEOUT` for
    reliable subscribers to acknowledge, stays up :data:`END_LINGER` longer (a timer) so the
    last best-effort samples leave too, then shuts its context down, which ends
    :func:`ripf_nav.ros.runner.run_node` with exit code 0; SIGINT and SIGTERM stop it early,
    also with 0.
"""

from __future__ import annotations

import os
import struct
import sys
from typing import Iterable, Optional

from mcap.exceptions import McapError
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from ripf_nav.io.bag.reader import BagReader
from ripf_nav.io.bag.writer import MessageDefinitions
from ripf_nav.ros.qos import CLOCK_QOS
from ripf_nav.ros.recorder import message_class
from rosgraph_msgs.msg import Clock as ClockMsg

NODE_NAME = 'ripf_player'
#: Publisher depth where the recorded profile has none (rosbag2's default).
DEFAULT_DEPTH = 10
#: How long the end of playback waits for reliable subscribers to acknowledge [s].
ACK_TIMEOUT = 2.0
#: How long the node stays up after the last message and the acknowledgements [s]: best-effort
#: samples are never acknowledged, and a participant destroyed right after its last write can
#: take that sample with it (CI: the last of 50 best-effort poses lost, twice).
END_LINGER = 0.25
#: Messages due within this much of now are published in the same timer call [ns].
SLACK_NS = 200_000
#: Pause between the last message of a pass and the first of the next with ``loop`` [ns].
LOOP_GAP_NS = 10_000_000
#: The longest ``wait_for`` waits for subscribers before playing anyway [s].
WAIT_TIMEOUT = 30.0
#: How often ``wait_for`` looks at the subscription counts [s].
WAIT_POLL = 0.02
#: Shortest timer period [ns].
MIN_PERIOD_NS = 50_000


def playback_qos(offered: Iterable[dict]) -> QoSProfile:
    """
    Return the publisher QoS replaying a topic recorded with ``offered`` profiles.

    Parameters
    ----------
    offered : iterable of dict
        Recorded offered profiles (:attr:`ripf_nav.io.bag.reader.Connection.offered_qos`).

    Returns
    -------
    rclpy.qos.QoSProfile
        Keep-last; reliable / transient local only if every profile is; depth the largest
        recorded one, else :data:`DEFAULT_DEPTH`.

    """
    offered = list(offered)
    reliable = all(p.get('reliability') == 'reliable' for p in offered)
    latched = bool(offered) and all(p.get('durability') == 'transient_local' for p in offered)
    depth = max([int(p.get('depth') or 0) for p in offered] + [0]) or DEFAULT_DEPTH
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                    else DurabilityPolicy.VOLATILE))


class Player(Node):
    """
    Node ``ripf_player``: publishes the messages of a bag with their recorded timing.

    Parameters
    ----------
    bag : str or Path
        Bag directory or MCAP file.
    rate : float
        Playback speed factor (> 0): 2.0 plays twice as fast.
    topics : iterable of str, optional
        Topics to play (absolute, or relative to ``/``); all when None.
    loop : bool
        Start over after the last message.
    clock_hz : float
        Publish ``/clock`` at this rate [Hz]; 0 for none.
    delay : float
        Wait between creating the publishers (or finding the subscribers) and the first
        message [s].
    wait_for : iterable of str, optional
        Before playing, wait until these topics (empty: every played topic) have a
        subscriber; None: do not wait.
    **kwargs
        Forwarded to :class:`rclpy.node.Node` (``context``, ...).

    Raises
    ------
    ValueError
        Bad ``rate``, ``clock_hz`` or ``delay``, a requested topic not in the bag, nothing
        playable, or the bag cannot be read (:class:`ripf_nav.io.bag.reader.BagReadError`).

    """

    def __init__(self, bag, *, rate: float = 1.0, topics: Optional[Iterable[str]] = None,
                 loop: bool = False, clock_hz: float = 0.0, delay: float = 0.5,
                 wait_for: Optional[Iterable[str]] = None, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        if not rate > 0:
            raise ValueError(f'rate: must be > 0, got {rate}')
        if clock_hz < 0 or delay < 0:
            raise ValueError('clock and delay must not be negative')
        self._reader = bag if isinstance(bag, BagReader) else BagReader(bag)
        for damage in self._reader.damage:
            self.get_logger().warning(f'{damage.file}: {damage.kind}: {damage.detail}')
        self._rate = float(rate)
        self._loop = bool(loop)
        self._playback = self._create_publishers(topics, clock_hz > 0)
        self._names = sorted({name for name, _ in self._playback.values()})
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._messages = None
        self._next = None
        self._bag_start = None
        self._delay_ns = int(delay * 1e9)
        self._wall_start = self._steady.now().nanoseconds + self._delay_ns
        self.played = 0
        self.passes = 0
        self._done = False
        self._started = wait_for is None
        self._start_pass()
        self._clock_pub = None
        if clock_hz > 0:
            self._clock_pub = self.create_publisher(ClockMsg, '/clock', CLOCK_QOS)
            self.create_timer(1.0 / clock_hz, self._publish_clock, clock=self._steady)
            self._publish_clock()
        self._timer = self.create_timer(max(delay, MIN_PERIOD_NS * 1e-9), self._tick,
                                        clock=self._steady, autostart=wait_for is None)
        self._waiting = None
        if wait_for is not None:
            self._waiting = self._wait_list(wait_for)
            self._wait_deadline = self._steady.now().nanoseconds + int(WAIT_TIMEOUT * 1e9)
            self._wait_timer = self.create_timer(WAIT_POLL, self._wait, clock=self._steady)
            self.get_logger().info(
                f'waiting for subscribers on {", ".join(sorted(self._waiting))}')
        self.get_logger().info(
            f'playing {self._reader.path} at rate {self._rate:g}: {", ".join(self._names)}'
            + (' (loop)' if self._loop else '')
            + (f', /clock at {clock_hz:g} Hz' if clock_hz > 0 else ''))

    # setup -----------------------------------------------------------------------------------
    def _create_publishers(self, topics, own_clock: bool) -> dict:
        connections = self._reader.connections
        in_bag = {c.topic for c in connections}
        wanted = None
        if topics is not None:
            wanted = {t if t.startswith('/') else '/' + t for t in topics}
            missing = sorted(wanted - in_bag)
            if missing:
                raise ValueError(f'topics: {", ".join(missing)} not in the bag (it has '
                                 f'{", ".join(sorted(in_bag)) or "no topics"})')
        definitions = MessageDefinitions(
            os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) + [sys.prefix])
        publishers = {}                      # connection id -> (topic, publisher)
        for connection in connections:
            name = connection.topic
            if wanted is not None and name not in wanted:
                continue
            if own_clock and name == '/clock':
                self.get_logger().info('not playing the recorded /clock: publishing our own')
                continue
            try:
                msg_class = message_class(connection.msgtype)
            except (ImportError, ValueError) as err:
                self.get_logger().error(f'cannot play {name} ({connection.msgtype}): {err}')
                continue
            self._check_hash(definitions, connection)
            qos = playback_qos(connection.offered_qos)
            publisher = self.create_publisher(msg_class, name, qos)
            publishers[connection.id] = (name, publisher)
            self.get_logger().info(
                f'{name} [{connection.msgtype}] ({qos.reliability.name.lower()}, '
                f'{qos.durability.name.lower()}, depth {qos.depth})')
        if not publishers:
            raise ValueError('nothing to play: no topic of the bag can be published here')
        return publishers

    def _check_hash(self, definitions: MessageDefinitions, connection) -> None:
        try:
            _, local = definitions.lookup(connection.msgtype)
        except (KeyError, ValueError):
            return
        if connection.type_hash.startswith('RIHS01_') and connection.type_hash != local:
            self.get_logger().warning(
                f'{connection.topic}: recorded type hash {connection.type_hash} differs from '
                f'the installed {connection.msgtype} ({local}); subscribers may not match')

    def _wait_list(self, wait_for) -> dict:
        publishers = dict(self._playback.values())
        if self._clock_pub is not None:
            publishers['/clock'] = self._clock_pub
        names = [t if t.startswith('/') else '/' + t for t in wait_for] or sorted(
            name for name, _ in self._playback.values())
        unknown = [n for n in names if n not in publishers]
        if unknown:
            raise ValueError(f'wait for subscribers: {", ".join(unknown)} is not played')
        return {name: publishers[name] for name in names}

    def _wait(self) -> None:
        now = self._steady.now().nanoseconds
        missing = sorted(n for n, p in self._waiting.items() if p.get_subscription_count() == 0)
        if missing and now < self._wait_deadline:
            return
        if missing:
            self.get_logger().warning(
                f'no subscriber on {", ".join(missing)} after {WAIT_TIMEOUT:g} s; playing')
        self._wait_timer.cancel()
        self._started = True
        self._wall_start = now + self._delay_ns
        self._timer.timer_period_ns = max(self._delay_ns, MIN_PERIOD_NS)
        self._timer.reset()

    # playback --------------------------------------------------------------------------------
    def _advance(self):
        """Return the next message, or None at the end (or where an intact-looking file fails)."""
        try:
            return next(self._messages, None)
        except (McapError, OSError, ValueError, struct.error) as err:
            self.get_logger().error(f'stopping: the bag cannot be read further ({err}); '
                                    'see ripf-nav bag info, and bag reindex to repair it')
            self._loop = False
            return None

    def _start_pass(self) -> None:
        self._messages = self._reader.messages(self._names)
        self._next = self._advance()
        if self._next is not None:
            self._bag_start = self._next.log_time
        self.passes += 1

    def _due(self, log_time: int) -> int:
        return self._wall_start + int((log_time - self._bag_start) / self._rate)

    def _tick(self) -> None:
        if self._done:
            return
        now = self._steady.now().nanoseconds
        while self._next is not None and self._due(self._next.log_time) <= now + SLACK_NS:
            message = self._next
            entry = self._playback.get(message.connection.id)
            if entry is not None:
                entry[1].publish(message.data)
                self.played += 1
            self._next = self._advance()
            if self._next is None and self._loop:
                last_due = self._due(message.log_time)
                self._start_pass()
                self._wall_start = max(last_due, now) + LOOP_GAP_NS
                break
        if self._next is None:
            self._finish()
            return
        wait = max(self._due(self._next.log_time) - self._steady.now().nanoseconds,
                   MIN_PERIOD_NS)
        self._timer.timer_period_ns = wait
        self._timer.reset()

    def _publish_clock(self) -> None:
        if self._bag_start is None or self._clock_pub is None or self._done:
            return
        now = self._steady.now().nanoseconds
        elapsed = max(now - self._wall_start, 0) if self._started else 0
        stamp = self._bag_start + int(elapsed * self._rate)
        msg = ClockMsg()
        msg.clock.sec, msg.clock.nanosec = divmod(stamp, 10**9)
        self._clock_pub.publish(msg)

    def _finish(self) -> None:
        self._done = True
        self._timer.cancel()
        deadline = self._steady.now().nanoseconds + int(ACK_TIMEOUT * 1e9)
        for _, publisher in self._playback.values():     # one deadline for all of them
            left = max(deadline - self._steady.now().nanoseconds, 0)
            publisher.wait_for_all_acked(Duration(nanoseconds=left))
        self.get_logger().info(f'played {self.played} messages; done')
        self._linger = self.create_timer(END_LINGER, self._shut_down, clock=self._steady)

    def _shut_down(self) -> None:
        self._linger.cancel()
        rclpy.try_shutdown(context=self.context)

    def on_shutdown(self) -> None:
        """Report how far playback got (the runner calls this after SIGINT/SIGTERM)."""
        if not self._done:
            self.get_logger().info(f'stopped after {self.played} messages')


def play(bag, *, rate: float = 1.0, topics=None, loop: bool = False, clock_hz: float = 0.0,
         delay: float = 0.5, wait_for=None, ros_args=None) -> int:
    """
    Run a :class:`Player` until the bag ends (or SIGINT/SIGTERM); the exit code.

    Parameters
    ----------
    bag : str, Path or BagReader
        The bag.
    rate, topics, loop, clock_hz, delay, wait_for
        As :class:`Player`.
    ros_args : list of str, optional
        Arguments after ``--ros-args`` (remapping, namespace, log level).

    Returns
    -------
    int
        0 at the end of the bag or after a signal; 2 when the player refused its input.

    """
    from ripf_nav.ros.runner import run_node

    argv = [sys.argv[0] if sys.argv else 'ripf-nav']
    if ros_args:
        argv += ['--ros-args', *ros_args]
    return run_node(lambda: Player(bag, rate=rate, topics=topics, loop=loop, clock_hz=clock_hz,
                                   delay=delay, wait_for=wait_for), argv)

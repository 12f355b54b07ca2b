"""
``recorder_node``: record the navigation loop's topics to a rosbag2 (MCAP) directory.

A minimal ``ros2 bag record`` for machines without rosbag2: raw (CDR) subscriptions, QoS
matched to the publishers, and a bag written by :class:`ripf_nav.io.bag.BagWriter`
(``metadata.yaml`` version 9, storage ``mcap``, ``ros2msg`` schemas, offered QoS per topic).

Topics
    Every name in ``topics`` (relative names resolve in the node's namespace and follow
    remapping) is subscribed once it is on the graph with a type and at least one publisher; a
    timer polls the graph every ``discovery_period`` [s], so topics may appear late. The
    subscription takes the weakest of what the publishers offer: reliable only if all are
    reliable, transient local only if all are (a late-joining recorder still receives the latched
    obstacle list and parameter snapshot), keep-last with depth ``max(100, publisher depths)``
    (no drops at 1 kHz; DDS discovery reports remote depths as 0, so in practice 100). If a
    weaker publisher appears later, the subscription is recreated. The offered QoS profiles
    written to the bag are those of the publishers present when the topic was first subscribed
    (rosbag2 does the same).

Times
    ``log_time`` is the receipt time on the node's clock (``self.get_clock().now()``, simulated
    time under ``use_sim_time``); ``publish_time`` is the publisher's source timestamp from the
    middleware (system clock), or the log time where the middleware gives none.

Durability
    Messages are buffered in the MCAP chunk in progress; a steady-clock timer writes that chunk,
    flushes and fsyncs the file every ``flush_period`` [s], so a SIGKILL loses at most the last
    ``flush_period`` of data and leaves a footer-less but readable MCAP file (see
    :mod:`ripf_nav.io.bag.writer`). The flush and discovery timers run on the steady clock: they
    concern wall-time data loss and graph changes, and must keep running when ``/clock`` stops.

Shutdown
    :func:`ripf_nav.ros.runner.run_node` installs its own SIGINT and SIGTERM handlers (not
    rclpy's, which would shut the context down): a signal ends the spin loop between callbacks,
    ``destroy_node`` finishes the bag (summary, footer, ``metadata.yaml``) and the process exits
    0. Further signals (launch forwards a second SIGINT; CI may add SIGTERM) are recorded by the
    same handler while the bag is finished, so they cannot interrupt the close. An existing
    ``output`` directory or an invalid parameter exits 2 with a one-line reason.

The module is just over 400 lines because the node, its QoS adaptation to late publishers and
its entry point are one file by the house rule (one node class per file).
"""

from __future__ import annotations

import importlib
import os
import sys
import time

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import NameValidationException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.validate_topic_name import validate_topic_name
from ripf_nav.io.bag import BagExistsError, BagWriter, MessageDefinitions, TopicDefinition
from ripf_nav.ros.runner import run_node
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

NODE_NAME = 'ripf_recorder'

#: Every topic of the navigation loop (relative names; ``/clock`` is global). Not ``/rosout``.
#: ``amcl_pose`` (a real AMCL, or the sim's with ``publish_amcl_pose``) is recorded when present,
#: and the planner's ``~/amcl_taken`` (the corrections it used: replay takes exactly these)
#: and ``~/odom_taken`` (with ``use_odom_velocity``, the twist each pose used), and
#: ``~/pose_taken`` (the stamp of every pose input the planner took).
LOOP_TOPICS = (
    'pose', 'goal_pose', 'obstacles', 'scan', 'cmd_vel', 'odom', 'amcl_pose', 'diagnostics',
    'ripf_planner/markers', 'ripf_planner/path', 'ripf_planner/parameters',
    'ripf_planner/scan_taken', 'ripf_planner/amcl_taken', 'ripf_planner/odom_taken',
    'ripf_planner/pose_taken', '/clock',
)

#: Subscription depth floor: 0.1 s of a 1 kHz topic with room to spare.
MIN_DEPTH = 100


#: Messages held while ROS time reads 0 (``use_sim_time`` before the first ``/clock``).
PENDING_LIMIT = 1000


def default_output() -> str:
    """
    ``bags/ripf_<YYYY_MM_DD-HH_MM_SS>`` (local time, rosbag2's naming), relative to the cwd.

    Returns
    -------
    str
        Bag directory path.

    """
    return os.path.join('bags', time.strftime('ripf_%Y_%m_%d-%H_%M_%S'))


def qos_from_endpoint(profile: QoSProfile) -> Qos:
    """
    Convert an rclpy QoS profile (as discovered on a publisher) to a rosbags ``Qos`` record.

    Parameters
    ----------
    profile : rclpy.qos.QoSProfile
        ``TopicEndpointInfo.qos_profile``; policy values are rmw's enums, shared by rosbags.

    Returns
    -------
    rosbags.interfaces.Qos
        The same profile; durations as ``(sec, nsec)``, infinite = ``(9223372036, 854775807)``.

    """
    def duration(value):
        sec, nsec = divmod(int(value.nanoseconds), 10**9)
        return QosTime(sec, nsec)

    return Qos(
        QosHistory(int(profile.history)),
        int(profile.depth),
        QosReliability(int(profile.reliability)),
        QosDurability(int(profile.durability)),
        duration(profile.deadline),
        duration(profile.lifespan),
        QosLiveliness(int(profile.liveliness)),
        duration(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


def subscription_qos(offered: list[QoSProfile]) -> QoSProfile:
    """
    Return the subscription QoS that matches every publisher and loses the least.

    Parameters
    ----------
    offered : list of rclpy.qos.QoSProfile
        The publishers' offered profiles (at least one).

    Returns
    -------
    rclpy.qos.QoSProfile
        Keep-last, depth ``max(MIN_DEPTH, publisher depths)``; reliable only if every publisher
        is reliable; transient local only if every publisher is.

    """
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max([MIN_DEPTH] + [int(p.depth) for p in offered]),
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                    else DurabilityPolicy.VOLATILE),
    )


def message_class(msgtype: str):
    """
    Return the Python message class for ``pkg/msg/Name``.

    Parameters
    ----------
    msgtype : str
        ROS 2 type name.

    Returns
    -------
    type
        The rosidl-generated class.

    Raises
    ------
    ImportError
        The interface package is not installed.

    """
    package, kind, name = msgtype.split('/')
    module = importlib.import_module(f'{package}.{kind}')
    try:
        return getattr(module, name)
    except AttributeError:
        raise ImportError(f'{msgtype} is not in {package}.{kind}') from None


class Recorder(Node):
    """
    Node ``ripf_recorder``: subscribes to ``topics`` as they appear and writes a bag.

    Parameters
    ----------
    **kwargs
        Forwarded to :class:`rclpy.node.Node` (``parameter_overrides``, ``context``, ...).

    Raises
    ------
    ValueError
        ``output`` exists already; ``topics`` is empty or holds an invalid name
        (the runner turns this into exit code 2).

    """

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        topics = self.declare_parameter(
            'topics', list(LOOP_TOPICS), ParameterDescriptor(
                type=ParameterType.PARAMETER_STRING_ARRAY, read_only=True,
                description='Topics to record; relative names resolve in the node namespace. '
                            'Default: every topic of the navigation loop (not /rosout).'),
        ).value
        output = self.declare_parameter(
            'output', '', ParameterDescriptor(
                type=ParameterType.PARAMETER_STRING, read_only=True,
                description='Bag directory to create (empty, the default: '
                            'bags/ripf_<timestamp>); an existing directory is never '
                            'overwritten.'),
        ).value or default_output()
        discovery_period = self.declare_parameter(
            'discovery_period', 0.1, ParameterDescriptor(
                type=ParameterType.PARAMETER_DOUBLE, read_only=True,
                description='Graph polling period for topics to appear [s] (steady clock).',
                floating_point_range=[FloatingPointRange(from_value=0.01, to_value=10.0)]),
        ).value
        flush_period = self.declare_parameter(
            'flush_period', 0.5, ParameterDescriptor(
                type=ParameterType.PARAMETER_DOUBLE, read_only=True,
                description='Write and fsync the bag at least this often [s] (steady clock): '
                            'at most this much data is lost if the recorder is killed.',
                floating_point_range=[FloatingPointRange(from_value=0.01, to_value=60.0)]),
        ).value
        if not topics:
            raise ValueError('topics: nothing to record')
        try:
            self._wanted = list(dict.fromkeys(self.resolve_topic_name(t) for t in topics
                                              if validate_topic_name(t)))
        except (NameValidationException, RuntimeError) as err:   # rcl's RCLError on resolve
            reason = str(err).splitlines()[0]
            raise ValueError(f'topics: {reason}') from None

        self._definitions = MessageDefinitions(
            os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) + [sys.prefix])
        try:
            self._writer = BagWriter(output).open()
        except BagExistsError as err:
            raise ValueError(f'output: bag directory {err}') from None
        self._topics = {}          # resolved name -> {'id', 'type', 'class', 'qos', 'sub'}
        self._skipped = set()      # names already warned about (unknown type etc.)
        self._pending = []         # (topic id, data, publish time) received before ROS time
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(discovery_period, self._discover, clock=steady)
        self.create_timer(flush_period, self._flush, clock=steady)
        self.get_logger().info(
            f'recording {", ".join(self._wanted)} to {output} '
            f'(flush every {flush_period:g} s)')
        self._discover()

    # graph -----------------------------------------------------------------------------------
    def _discover(self) -> None:
        """Subscribe to wanted topics that have publishers; weaken QoS where needed."""
        graph = dict(self.get_topic_names_and_types())
        for name in self._wanted:
            if name not in graph:
                continue
            entry = self._topics.get(name)
            msgtype = entry['type'] if entry else graph[name][0]
            publishers = [p for p in self.get_publishers_info_by_topic(name)
                          if p.topic_type == msgtype]
            if not publishers:
                continue
            if entry is None:
                self._start_topic(name, msgtype, publishers, graph[name])
            else:
                self._maybe_resubscribe(name, entry, publishers)

    def _start_topic(self, name, msgtype, publishers, types) -> None:
        if len(types) > 1 and name not in self._skipped:
            self.get_logger().warning(
                f'{name} has several types {types}; recording {msgtype} only')
        try:
            msg_class = message_class(msgtype)
            definition, type_hash = self._definitions.lookup(msgtype)
        except (ImportError, KeyError, ValueError) as err:
            if name not in self._skipped:
                self.get_logger().error(f'cannot record {name} ({msgtype}): {err}')
                self._skipped.add(name)
            return
        wire_hash = str(publishers[0].topic_type_hash)
        if wire_hash.startswith('RIHS01_') and wire_hash != type_hash:
            self.get_logger().warning(
                f'{name}: publisher type hash {wire_hash} differs from the local definition '
                f'{type_hash}; recording the publisher hash')
            type_hash = wire_hash
        offered = [p.qos_profile for p in publishers]
        topic_id = self._writer.add_topic(TopicDefinition(
            name=name, msgtype=msgtype, definition=definition, type_hash=type_hash,
            offered_qos=tuple(qos_from_endpoint(q) for q in offered)))
        entry = {'id': topic_id, 'type': msgtype, 'class': msg_class}
        self._topics[name] = entry
        self._subscribe(name, entry, subscription_qos(offered))

    def _maybe_resubscribe(self, name, entry, publishers) -> None:
        needed = subscription_qos([p.qos_profile for p in publishers])
        current = entry['qos']
        weaker = (
            (current.reliability == ReliabilityPolicy.RELIABLE
             and needed.reliability != ReliabilityPolicy.RELIABLE)
            or (current.durability == DurabilityPolicy.TRANSIENT_LOCAL
                and needed.durability != DurabilityPolicy.TRANSIENT_LOCAL)
            or needed.depth > current.depth)
        if weaker:
            self.get_logger().info(
                f'{name}: a publisher offers weaker QoS; resubscribing '
                f'({needed.reliability.name.lower()}, {needed.durability.name.lower()})')
            self.destroy_subscription(entry['sub'])
            self._subscribe(name, entry, needed)

    def _subscribe(self, name, entry, qos: QoSProfile) -> None:
        topic_id = entry['id']

        def on_message(data, info):
            self._record(topic_id, data, info.get('source_timestamp') or None)

        entry['qos'] = qos
        entry['sub'] = self.create_subscription(
            entry['class'], name, on_message, qos, raw=True)
        self.get_logger().info(
            f'recording {name} [{entry["type"]}] '
            f'({qos.reliability.name.lower()}, {qos.durability.name.lower()}, depth {qos.depth})')

    # bag -------------------------------------------------------------------------------------
    def _record(self, topic_id: int, data: bytes, publish_time) -> None:
        """
        Write one message at its receipt time; hold it while ROS time has not started.

        With ``use_sim_time`` the node's clock reads 0 until the first ``/clock`` arrives; a
        latched message (obstacles, parameters) often arrives earlier. Logged at 0 it would sort
        before the whole recording and stall a timed playback, so such messages wait and are
        written at the first valid time, in arrival order (at most ``PENDING_LIMIT``; beyond
        that, and on close without any clock, they are written at 0).
        """
        log_time = self.get_clock().now().nanoseconds
        if log_time == 0 and len(self._pending) < PENDING_LIMIT:
            self._pending.append((topic_id, data, publish_time))
            return
        if self._pending:
            self._write_pending(log_time)
        self._writer.write(topic_id, data, log_time, publish_time)

    def _write_pending(self, log_time: int) -> None:
        pending, self._pending = self._pending, []
        for topic_id, data, publish_time in pending:
            self._writer.write(topic_id, data, log_time, publish_time)

    def _flush(self) -> None:
        if self._writer.is_open:
            self._writer.flush()

    def message_counts(self) -> dict:
        """
        Messages recorded so far, by topic.

        Returns
        -------
        dict
            ``{topic name: count}``.

        """
        return self._writer.counts()

    def close(self) -> None:
        """Finish the bag (summary, footer, metadata.yaml); idempotent."""
        if self._writer.is_open:
            if self._pending:
                self._write_pending(self.get_clock().now().nanoseconds)
            self._writer.close()
            counts = self._writer.counts()
            detail = ', '.join(f'{name} {count}' for name, count in counts.items())
            self.get_logger().info(
                f'bag {self._writer.path} closed: {sum(counts.values())} messages'
                + (f' ({detail})' if detail else ''))

    def destroy_node(self):
        """Close the bag, then destroy the node."""
        try:
            self.close()
        finally:
            super().destroy_node()


def main(args=None) -> int:
    """
    ``ros2 run ripf_nav recorder_node [--ros-args ...]``: record until SIGINT or SIGTERM.

    Parameters
    ----------
    args : list of str, optional
        Command line (``--ros-args ...``); ``sys.argv`` when None.

    Returns
    -------
    int
        0 after a clean stop; 2 for bad input (existing ``output``, invalid parameter).

    """
    return run_node(Recorder, args)


if __name__ == '__main__':
    sys.exit(main())

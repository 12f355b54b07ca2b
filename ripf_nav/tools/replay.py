"""
``ripf-nav replay BAG``: feed a recorded loop's inputs through the planner node's own logic.

Inputs are read from the bag in log-time order (log time = receipt time on the recorder's
clock, which is the planner's clock under ``use_sim_time``): ``obstacles``, ``goal_pose``,
``pose``, ``odom``, ``amcl_pose``, ``scan`` (placed with the poses fed before it, as the node
places it with the poses it received before it), the planner's ``~/parameters`` snapshots
(the effective parameters, so a replay needs nothing else) and its ``diagnostics`` state
transitions into STALE_POSE, which mark the ticks of the watchdog timer that produced the
recorded zero commands.  Each goes through :class:`ripf_nav.core.session.NavigationSession`
with the same message conversions the node uses (:mod:`ripf_nav.io.messages`,
:mod:`ripf_nav.io.cdr`; no rclpy needed); commands logged after the last input are the node's
shutdown zero.  Produced and recorded ``cmd_vel`` are paired in order and compared within
``tolerance``.

The pose input is ``pose`` with ``pose_source: pose`` (``odom`` then only gives the measured
velocity, with ``use_odom_velocity``) and ``odom`` with ``odometry`` or ``amcl`` (the recorded
``pose`` is then not fed: the planner did not subscribe it).  Motion capture and odometry are
best effort: the recorder may have received a pose that the planner never
saw (its depth-5 queue overflowed under load).  Such a pose would make every later command
shift by one, so when the command a pose produces does not match the next recorded one, the
replay takes it as unanswered (the session state is left as it was) and counts it in
``poses_unanswered``; ``--check`` allows at most :data:`MAX_UNANSWERED_FRACTION` of the poses.
With overrides (``--set``, ``--params``) that change a parameter, a pose that ``~/pose_taken``
names was taken, so its command is paired whatever it is: the replay then shows the changed
planner on every recorded input (as recorded, the rule stays: a one-off difference where the
bag cannot settle the arrival order of a pose and a scan counts as unanswered).  A real change
of behaviour leaves recorded commands unmatched and fails the check.

The recorder logs on ``/clock`` ticks, so an ``obstacles`` list, a scan, an ``amcl_pose`` or
a goal logged within :data:`REORDER_WINDOW` of a pose may have reached the planner on the other
side of it (moving obstacles at 10 Hz make that order matter; a goal decides which pose gives
the first command).  Before a pose counts as unanswered the replay tries those inputs on its
other side, and a pose without a command tries a goal logged just after it first; a pose
answered that way counts in ``inputs_reordered`` (the decision then depended on arrival order
only, which the bag cannot settle closer than a tick).

The planner's ``~/parameters`` snapshot also names the topics it resolved
(``ripf_planner_topics``): each input is read from the topic the planner took it from.  Its
``~/scan_taken`` names the scans it took, and the pose each came after: the others (best
effort, lost) are not fed, and each taken one is fed right after its pose.  Its
``~/pose_taken`` names every pose and odometry it got: the others are not fed
(:func:`_poses_as_taken`).  Its ``~/amcl_taken`` gives the correction each amcl_pose it took
set: the replay takes those (its odometry may have begun before or after the bag's, and a
latched amcl_pose is paired with the odometry the planner had), and no other amcl_pose.  With
``use_odom_velocity`` its ``~/odom_taken`` gives the twist each pose took: the newest odometry
stamped before the pose that had arrived, which depends on the arrival order of two best-effort
streams (100 Hz poses, 100 Hz odometry, logged on the same 10 ms ticks), so the replay takes
those.

The module is over 400 lines because reading the inputs as the planner took them (topics,
taken scans, reordering within a tick, unanswered poses) and the report share one pass over
the bag; the decisions themselves are the session's.
"""

from __future__ import annotations

import bisect
import dataclasses
from dataclasses import dataclass, field
import math
from pathlib import Path
import struct
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple

from mcap.exceptions import McapError
from ripf_nav.core.params import PlannerParams
from ripf_nav.core.schema import field_map, ParameterError, split_by_schema
from ripf_nav.core.session import NavigationSession, STALE_POSE
from ripf_nav.io import cdr
from ripf_nav.io import messages as conversions
from ripf_nav.io.bag.reader import BagReader, load_yaml
from ripf_nav.io.config import ros_parameters_block
from rosbags.serde import SerdeError
import yaml

TOLERANCE = 1e-6
#: [s] inputs logged this close to a pose may have reached the planner on either side of it
#: (the recorder's log times move in /clock ticks of 10 ms; two and a half of them)
REORDER_WINDOW = 0.025
#: inputs whose order with respect to poses the replay may swap (see _reordered)
REORDERABLE = ('obstacles', 'scan', 'amcl', 'goal')
MAX_UNANSWERED_FRACTION = 0.05
NAVIGATION_STATUS = 'ripf_planner: navigation'


class ReplayError(ValueError):
    """The bag cannot be replayed (missing topics or parameters); the message says why."""


@dataclass
class Mismatch:
    """One pair of commands that differ (or a command missing on one side)."""

    index: int
    time_s: float
    expected: Optional[Tuple[float, float]]
    got: Optional[Tuple[float, float]]


@dataclass
class ReplayReport:
    """What ``replay`` reports (INTERFACES.md ``replay`` JSON plus the first mismatches)."""

    bag: str
    commands_recorded: int
    commands_produced: int
    commands_matched: int
    max_abs_diff: Dict[str, float]
    mismatches: List[Mismatch] = field(default_factory=list)
    inputs: Dict[str, int] = field(default_factory=dict)
    duration_s: float = 0.0
    poses_unanswered: int = 0
    parameters_defaulted: List[str] = field(default_factory=list)
    #: lacked by the bag and replayed as before they existed (:data:`AS_RECORDED_BEFORE`)
    parameters_as_before: List[str] = field(default_factory=list)
    inputs_reordered: int = 0
    #: the kind of input that drives the planner: pose, or odom (pose_source odometry, amcl)
    pose_input: str = 'pose'

    @property
    def ok(self) -> bool:
        """
        Check the replay reproduced the recording.

        Every recorded command matched, none extra, something to match, and few poses taken as
        lost on the way to the recorded planner.
        """
        poses = self.inputs.get(self.pose_input, 0)
        return (self.commands_matched == self.commands_recorded == self.commands_produced
                and self.commands_recorded > 0
                and self.poses_unanswered <= MAX_UNANSWERED_FRACTION * poses)

    def as_json(self) -> dict:
        """Return the JSON document of ``replay --json``."""
        return {'bag': self.bag, 'commands_recorded': self.commands_recorded,
                'commands_produced': self.commands_produced,
                'commands_matched': self.commands_matched, 'max_abs_diff': self.max_abs_diff,
                'ok': self.ok, 'duration_s': self.duration_s, 'inputs': self.inputs,
                'poses_unanswered': self.poses_unanswered, 'pose_input': self.pose_input,
                'inputs_reordered': self.inputs_reordered,
                'parameters_defaulted': self.parameters_defaulted,
                'parameters_as_before': self.parameters_as_before,
                'first_mismatches': [dataclasses.asdict(m) for m in self.mismatches]}


def _topic(namespace: str, name: str) -> str:
    return '/' + '/'.join(p for p in (namespace.strip('/'), name) if p)


def read_events(bag: Path, namespace: str = '', taken: Optional[Dict[str, List[float]]] = None
                ) -> Tuple[List[tuple], List[tuple]]:
    """
    Return (input events, recorded commands), each ``(log_time_s, kind, value)``, time-ordered.

    ``taken``, when given, gets the sorted stamps ``~/pose_taken`` names per pose input kind.

    Poses come converted, ``value = (Pose2D, frame_id)``, or a
    :class:`~ripf_nav.io.messages.ConversionError` the planner node would have raised;
    commands as ``(v, omega)``; other kinds as rosbags messages.  Poses are decoded as the
    node decodes them, by :mod:`ripf_nav.io.cdr` (rosbags for any other layout, as the node
    falls back to rclpy); everything else by rosbags.  No rclpy needed.
    """
    names = {_topic(namespace, name): kind
             for name, kind in conversions.PLANNER_TOPIC_KINDS.items()}
    names[_topic(namespace, 'ripf_planner/parameters')] = 'parameters'
    try:
        reader = BagReader(bag)
        names = _planner_topics(reader, names, _topic(namespace, 'ripf_planner/parameters'))
        names[_topic(namespace, 'ripf_planner/scan_taken')] = 'scan_taken'
        names[_topic(namespace, 'ripf_planner/amcl_taken')] = 'amcl_taken'
        names[_topic(namespace, 'ripf_planner/odom_taken')] = 'odom_taken'
        names[_topic(namespace, 'ripf_planner/pose_taken')] = 'pose_taken'
        # a latched ~/scan_taken (TAKEN_QOS) reaches a late recorder whole: every scan taken
        complete = any(c.topic == _topic(namespace, 'ripf_planner/scan_taken') and c.offered_qos
                       and all(p.get('durability') == 'transient_local' for p in c.offered_qos)
                       for c in reader.connections)
        messages = reader.messages(names)
        events, commands = [], []
        for message in messages:
            kind = names[message.connection.topic]
            entry = (message.log_time * 1e-9, kind, _decode(reader, message, kind))
            (commands if kind == 'command' else events).append(entry)
    except (McapError, OSError, SerdeError, struct.error, ValueError) as error:  # BagReadError
        raise ReplayError(f'{bag}: cannot read the bag: {error}') from None
    return _poses_as_taken(_scans_as_taken(events, complete), taken), commands


def _poses_as_taken(events: List[tuple], named: Optional[Dict[str, List[float]]] = None
                    ) -> List[tuple]:
    """
    Return the events without the pose inputs the planner did not take.

    The planner publishes on ``~/pose_taken`` the stamp of every pose input it handed to its
    session (``source``: ``pose`` or ``odom``).  A best-effort input the recorder got and the
    planner lost is dropped here, by stamp (within 1 us, a float round trip): the commands cannot
    always tell (a burst of poses lost while the robot turned at ``omega_max`` gave commands
    all alike).  Inputs of that kind stamped before the first one named are kept (the recorder
    may have matched ``~/pose_taken`` late); without ``~/pose_taken`` (older bags, or not
    recorded) every pose stays and the unanswered-pose rule alone decides.  ``named`` gets the
    stamps per kind.
    """
    taken: Dict[str, List[float]] = {} if named is None else named
    for _, kind, message in events:
        if kind == 'pose_taken':
            taken.setdefault(message.source, []).append(
                conversions.time_to_seconds(message.header.stamp))
    for stamps in taken.values():
        stamps.sort()
    out = []
    for event in events:
        kind = event[1]
        if kind == 'pose_taken':
            continue
        stamps = taken.get(kind)
        stamp = _stamp(event[2]) if stamps else None
        if stamp is not None and stamp > stamps[0] - 1e-6 and _matching(stamps, stamp) is None:
            continue                           # lost on the way to the planner
        out.append(event)
    return out


def _scans_as_taken(events: List[tuple], complete: bool = False) -> List[tuple]:
    """
    Return the events with only the scans the planner took, each where it took it.

    The planner publishes on ``~/scan_taken`` every scan it hands to its session (a
    sensor_msgs/TimeReference: the scan's header, and in ``time_ref`` the stamp of the last
    ``source`` input, pose or odom, it had taken).  In a bag that has those, a scan without
    one (by stamp and frame) is dropped: a best-effort scan the recorder got and the planner
    lost (a scan stamped before the first one taken in the bag is fed: the planner may have
    taken it before the recorder matched ``scan_taken``).  A scan taken goes right after the
    pose input it came after (the recorder may have logged it a few poses earlier or later
    than the planner received it: a whole scan can take 20 ms to arrive); with no such input
    in the bag, or from a bag whose ``scan_taken`` is a bare Header (before the pose was
    given), it stays where it was logged.  Bags without ``scan_taken`` (recorded before it
    existed) keep every scan.  ``complete``: the planner latched ``scan_taken``
    (:data:`ripf_nav.ros.qos.TAKEN_QOS`), so the bag has it from the planner's first scan, and
    a scan it does not name is never fed (one stamped before the planner started would begin
    its tracks earlier than the planner's, and their velocities differ ever after).
    """
    taken = {}
    for _, kind, message in events:
        if kind == 'scan_taken':
            header = getattr(message, 'header', message)
            ref = getattr(message, 'time_ref', None)
            after = (None if ref is None or not (ref.sec or ref.nanosec) else
                     (message.source, conversions.time_to_seconds(ref)))
            taken.setdefault((header.stamp.sec, header.stamp.nanosec, header.frame_id), after)
    if not taken:
        return [e for e in events if e[1] != 'scan_taken']
    # scans stamped before the first one taken in the bag: the planner may have taken them
    # before the recorder matched ~/scan_taken (volatile), so they are fed as logged
    first = min(key[:2] for key in taken)
    inputs = {}                 # pose input kind -> its stamps in the bag, sorted
    for _, kind, message in events:
        if kind in ('pose', 'odom') and _stamp(message) is not None:
            inputs.setdefault(kind, []).append(_stamp(message))
    for stamps in inputs.values():
        stamps.sort()
    kept, moved = [], {}
    for event in events:
        kind, message = event[1], event[2]
        if kind == 'scan_taken':
            continue
        if kind == 'scan':
            header = message.header
            key = (header.stamp.sec, header.stamp.nanosec, header.frame_id)
            if key not in taken and (complete or key[:2] > first):
                continue                       # lost on the way to the planner
            after = taken.get(key) and _matching(inputs.get(taken[key][0], []), taken[key][1])
            if after is not None:
                moved.setdefault((taken[key][0], after), []).append(event)
                continue
        kept.append(event)
    out = []
    for event in kept:
        out.append(event)
        if event[1] in ('pose', 'odom') and moved and _stamp(event[2]) is not None:
            out.extend(moved.pop((event[1], _stamp(event[2])), []))
    return out


def _matching(stamps: List[float], stamp: float) -> Optional[float]:
    """Return the stamp in sorted ``stamps`` within 1 us of ``stamp`` (a round trip), or None."""
    index = bisect.bisect_left(stamps, stamp - 1e-6)
    return stamps[index] if index < len(stamps) and stamps[index] <= stamp + 1e-6 else None


def _named(stamps: Optional[List[float]], value) -> bool:
    """Return whether ``~/pose_taken`` names this pose input (the planner took it)."""
    stamp = _stamp(value) if stamps else None
    return stamp is not None and _matching(stamps, stamp) is not None


def _stamp(value) -> Optional[float]:
    """Return the stamp [s] of a pose input's value (pose or odom event), or None."""
    if isinstance(value, tuple) and value and hasattr(value[0], 'stamp'):
        return value[0].stamp                 # (Pose2D, frame)
    return getattr(value, 'stamp', None)      # OdometryMessage; None: a ConversionError


def _planner_topics(reader: BagReader, names: Dict[str, str], snapshot: str) -> Dict[str, str]:
    """
    Return ``{topic: kind}`` as the recorded planner resolved its topics.

    Its first ``~/parameters`` snapshot names them (``ripf_planner_topics``); bags recorded
    before the node wrote that keep the default names.  A planner whose ``obstacles`` were
    remapped away (``demo --obstacles scan``) then gets none of the recorded ``obstacles``.
    """
    for message in reader.messages([snapshot]):
        try:
            data = load_yaml(reader.deserialize(message).data)
        except (yaml.YAMLError, SerdeError):
            return names          # replay() reports the snapshot itself
        topics = data.get('ripf_planner_topics') if isinstance(data, Mapping) else None
        if not isinstance(topics, Mapping):
            return names
        resolved = {snapshot: 'parameters'}
        for key, kind in conversions.PLANNER_TOPIC_KINDS.items():
            topic = topics.get(key)
            resolved[topic if isinstance(topic, str) else
                     next(t for t, k in names.items() if k == kind)] = kind
        return resolved
    return names


def _decode(reader: BagReader, message, kind: str):
    """Return the value of one event (see :func:`read_events`)."""
    msgtype = message.connection.msgtype
    if kind == 'pose' and msgtype == 'geometry_msgs/msg/PoseStamped':
        fields = cdr.decode_pose_stamped(message.data)
        try:
            if fields is None:                # another layout: rosbags, as the node uses rclpy
                return conversions.pose_from_msg(reader.deserialize(message))
            sec, nanosec, frame, (x, y, _, qx, qy, qz, qw) = fields
            return conversions.pose_from_fields(x, y, qx, qy, qz, qw, sec, nanosec, frame)
        except conversions.ConversionError as error:
            return error
        except SerdeError as error:       # the node rejects such a pose and goes on
            return conversions.ConversionError(f'pose does not deserialise: {error}')
    if kind == 'command':
        return conversions.command_from_msg(reader.deserialize(message))
    if kind in ('odom', 'amcl'):
        try:
            msg = reader.deserialize(message)
        except SerdeError as error:       # the node gets no such message: not fed
            return conversions.ConversionError(f'{kind} does not deserialise: {error}')
        return (conversions.odometry_from_msg if kind == 'odom' else
                conversions.amcl_pose_from_msg)(msg)
    return reader.deserialize(message)


def parameters_from_snapshot(text: str, overrides: Mapping[str, Any]) -> PlannerParams:
    """Build PlannerParams from a ``~/parameters`` YAML snapshot with ``overrides`` on top."""
    return _parameters(_snapshot_values(text), overrides)


def _snapshot_values(text: str) -> Dict[str, Any]:
    return ros_parameters_block(load_yaml(text), '~/parameters snapshot')


#: Layers a bag recorded before their parameter existed ran without: a snapshot that lacks
#: one replays with this value (so the reference bags of before issue 18 still pass).
AS_RECORDED_BEFORE = {'safety_filter': False, 'scan_track_inherit': False,
                      'scan_surface_length': 0.0, 'yield_pass_bias': 0.0,
                      'yield_keep_bias': False, 'predict_at_stamp': False,
                      'person_memory': 0.0, 'scan_carry_unswept': False,
                      'yield_escape': 0.0, 'scan_watchdog': False,
                      'scan_tracker': 'difference', 'scan_point_length': 0.0,
                      'obstacle_tracker': 'difference', 'scan_track_rejoin': False,
                      'scan_wall_sides': False, 'yield_leave_nominal': False,
                      'yield_min_spread': 0.0, 'yield_turn_limit': 0.0}


def _parameters(values: Mapping[str, Any], overrides: Mapping[str, Any]) -> PlannerParams:
    before = {name: value for name, value in AS_RECORDED_BEFORE.items() if name not in values}
    (planner_values,) = split_by_schema({**before, **values, **overrides}, (PlannerParams,),
                                        '--set')
    return PlannerParams(**planner_values)


def replay(bag: str, overrides: Optional[Mapping[str, Any]] = None, namespace: str = '',
           tolerance: float = TOLERANCE, max_mismatches: int = 5,
           on_session: Optional[Callable[[NavigationSession], None]] = None) -> ReplayReport:
    """
    Replay ``bag`` through :class:`NavigationSession` and compare the commands.

    ``on_session`` is called with the session before the first event (a benchmark times its
    parts: ``benchmarks/filter_in_session.py``).
    """
    overrides = dict(overrides or {})
    named: Dict[str, List[float]] = {}
    events, recorded = read_events(Path(bag), namespace, named)
    snapshots = [e for e in events if e[1] == 'parameters']
    if not snapshots:
        raise ReplayError(f'{bag}: no {_topic(namespace, "ripf_planner/parameters")} snapshot: '
                          'the planner parameters are unknown')
    first = _snapshot_values(snapshots[0][2].data)
    session = NavigationSession(_parameters(first, overrides))
    changed = session.params != _parameters(first, {})     # what --set / --params really change
    if on_session is not None:
        on_session(session)
    taken = tuple((conversions.time_to_seconds(m.header.stamp), (m.vector.x, m.vector.y,
                                                                 m.vector.z))
                  for _, kind, m in events if kind == 'amcl_taken')
    if taken:                   # the corrections the recorded planner took, bit for bit
        session.pose_inputs = dataclasses.replace(session.pose_inputs, taken=taken)
    twists = _twists_taken(events)
    if twists:                  # the twist each pose took (use_odom_velocity), bit for bit
        session.pose_inputs = dataclasses.replace(session.pose_inputs, twists_taken=twists)
    defaulted = sorted(set(field_map(PlannerParams)) - set(first) - set(overrides)
                       - set(AS_RECORDED_BEFORE))
    as_before = sorted(set(AS_RECORDED_BEFORE) - set(first) - set(overrides))
    produced: List[Tuple[float, Tuple[float, float]]] = []
    counts: Dict[str, int] = {}
    unanswered: List[Mismatch] = []
    expected = [command for _, _, command in recorded]
    consumed = set()            # inputs already fed out of log order
    before_input: Optional[Tuple[dict, int]] = None   # (state, event) before the last input
    reordered = 0
    driver = 'pose' if session.params.pose_source == 'pose' else 'odom'   # read-only
    for position, (time_s, kind, message) in enumerate(events):
        if position in consumed:
            continue
        counts[kind] = counts.get(kind, 0) + 1
        command = None
        if kind in REORDERABLE:
            before_input = (session.checkpoint(), position)
            _feed(session, kind, message, time_s)
        elif kind in ('parameters', 'goal') or kind in ('pose', 'odom') and kind != driver:
            _feed(session, kind, message, time_s, overrides)
        elif kind == driver:
            if isinstance(message, conversions.ConversionError):
                continue
            saved = session.checkpoint()
            command = _drive(session, kind, message, time_s)
            index, first = len(produced), command

            def answers(candidate) -> bool:
                return candidate is None or (index < len(expected) and _close(
                    candidate, expected[index], tolerance))

            goal_next = session.goal is None and _goal_next(events, position, time_s, consumed)
            if command is None and goal_next:
                # the planner may have had the goal logged just after this pose already
                early = _reordered(session, events, position, consumed, None, saved, kind,
                                   message, time_s, lambda c: c is not None and answers(c))
                if early is None:
                    session.restore(saved)
                    _drive(session, kind, message, time_s)
                else:
                    command, reordered = early, reordered + 1
            elif not answers(command):
                command = _reordered(session, events, position, consumed, before_input,
                                     saved, kind, message, time_s, answers)
                if command is not None:
                    reordered += 1
                elif changed and _named(named.get(kind), message):   # a change's effect
                    session.restore(saved)
                    command = _drive(session, kind, message, time_s)
                else:
                    unanswered.append(Mismatch(index, round(time_s, 6), expected[index]
                                               if index < len(expected) else None, first))
                    session.restore(saved)
                    continue
            before_input = None
        elif kind == 'diagnostics':
            status = next((s for s in message.status if s.name == NAVIGATION_STATUS), None)
            if status is None:
                continue
            if any(v.key == 'node' and v.value == 'shutdown' for v in status.values):
                produced.append((time_s, session.shutdown()))
                break                    # the recorded planner is gone
            if status.message == STALE_POSE:
                command = session.on_watchdog(conversions.time_to_seconds(message.header.stamp))
        if command is not None:
            produced.append((time_s, command))
    report = compare(bag, recorded, produced, tolerance, max_mismatches, counts,
                     (events[-1][0] - events[0][0]) if events else 0.0)
    report.poses_unanswered = len(unanswered)
    report.inputs_reordered = reordered
    report.parameters_defaulted = defaulted
    report.parameters_as_before = as_before
    report.pose_input = driver
    if not report.ok:   # a pose's command that matched nothing says where behaviour changed
        report.mismatches = (unanswered + report.mismatches)[:max_mismatches]
    return report


def _twists_taken(events: List[tuple]) -> tuple:
    """Return ``(pose stamp, (stamp, v, omega) or None)`` of each ``~/odom_taken``, sorted."""
    twists = []
    for _, kind, message in events:
        if kind == 'odom_taken':
            stamp, (v, omega, age) = (conversions.time_to_seconds(message.header.stamp),
                                      (message.vector.x, message.vector.y, message.vector.z))
            twists.append((stamp, None if math.isnan(v) else (stamp - age, v, omega)))
    return tuple(sorted(twists, key=lambda t: t[0]))


def _drive(session: NavigationSession, kind: str, message, time_s: float):
    """Feed one pose input (``pose`` or ``odom``) to the session; return its command or None."""
    if kind == 'pose':
        body, frame = message
        return session.on_pose(body, frame, time_s)[0]
    return session.on_odometry(message, time_s)[0]


def _feed(session: NavigationSession, kind: str, message, time_s: float,
          overrides: Optional[Mapping[str, Any]] = None) -> None:
    """
    Feed one recorded input that is not the pose input to the session, as the node does.

    A ``pose`` the planner did not subscribe (pose_source odometry, amcl) is not fed;
    ``odom`` with ``pose_source: pose`` gives the measured velocity (``use_odom_velocity``).
    """
    if isinstance(message, conversions.ConversionError):
        return
    if kind == 'odom':
        session.on_odometry(message, time_s)
    elif kind == 'amcl':
        session.on_amcl_pose(message, time_s)
    elif kind == 'parameters':
        params = parameters_from_snapshot(message.data, overrides or {})
        if params != session.params:
            session.update_params(params)
    elif kind == 'obstacles':
        centres, radii, frame, keys, stamps = conversions.tracked_obstacles_from_msg(message)
        if not len(radii) or frame == session.params.frame_id:
            session.set_obstacles(centres, radii, keys, stamps)
    elif kind == 'goal':
        x, y, frame = conversions.goal_from_msg(message)
        session.set_goal(x, y, frame, time_s)
    elif kind == 'scan':
        scan, frame = conversions.scan_from_msg(message)
        session.on_scan(scan, frame, time_s)


def _goal_next(events: List[tuple], position: int, time_s: float, consumed) -> bool:
    """Tell whether a goal is logged within :data:`REORDER_WINDOW` after ``position``."""
    for later in range(position + 1, len(events)):
        if events[later][0] > time_s + REORDER_WINDOW:
            return False
        if events[later][1] == 'goal' and later not in consumed:
            return True
    return False


def _reordered(session, events, position, consumed, before_input, saved, kind, message,
               time_s, answers):
    """
    Return the recorded command of a pose fed on the other side of a nearby input, or None.

    The recorder logs on the ticks of ``/clock``, so an ``obstacles`` list or a scan logged
    within :data:`REORDER_WINDOW` of a pose may have reached the planner on the other side of
    it.  Tried in turn: each such input logged after the pose fed first (it is then skipped
    where it was logged), and the input fed just before the pose (no pose between them) fed
    after it.  The session is left as the matching order leaves it.
    """
    for later in range(position + 1, len(events)):
        other_time, other_kind, other = events[later]
        if other_time > time_s + REORDER_WINDOW:
            break
        if other_kind not in REORDERABLE or later in consumed:
            continue
        session.restore(saved)
        _feed(session, other_kind, other, other_time)
        command = _drive(session, kind, message, time_s)
        if answers(command):
            consumed.add(later)
            return command
    if before_input is not None:
        state, earlier = before_input
        other_time, other_kind, other = events[earlier]
        if time_s - other_time <= REORDER_WINDOW:
            session.restore(state)
            command = _drive(session, kind, message, time_s)
            if answers(command):
                _feed(session, other_kind, other, other_time)
                return command
    return None


def _close(a: Tuple[float, float], b: Tuple[float, float], tolerance: float) -> bool:
    return abs(a[0] - b[0]) <= tolerance and abs(a[1] - b[1]) <= tolerance


def compare(bag: str, recorded: List[tuple], produced: List[tuple], tolerance: float,
            max_mismatches: int, counts: Dict[str, int], duration: float) -> ReplayReport:
    """Pair recorded and produced commands in order."""
    matched = 0
    max_diff = {'linear': 0.0, 'angular': 0.0}
    mismatches: List[Mismatch] = []
    for index in range(max(len(recorded), len(produced))):
        expected = recorded[index][2] if index < len(recorded) else None
        got = produced[index][1] if index < len(produced) else None
        time_s = recorded[index][0] if index < len(recorded) else produced[index][0]
        if expected is not None and got is not None:
            max_diff['linear'] = max(max_diff['linear'], abs(expected[0] - got[0]))
            max_diff['angular'] = max(max_diff['angular'], abs(expected[1] - got[1]))
            if _close(expected, got, tolerance):
                matched += 1
                continue
        if len(mismatches) < max_mismatches:
            mismatches.append(Mismatch(index, round(time_s, 6),
                                       None if expected is None else tuple(expected),
                                       None if got is None else tuple(got)))
    return ReplayReport(bag=str(bag), commands_recorded=len(recorded),
                        commands_produced=len(produced), commands_matched=matched,
                        max_abs_diff=max_diff, mismatches=mismatches, inputs=counts,
                        duration_s=round(duration, 6))


__all__ = ['replay', 'ReplayReport', 'ReplayError', 'ParameterError']

"""
``planner_node``: the RI-APF planner as a ROS 2 node (node name ``ripf_planner``).

Thin adapter: convert the message, call :class:`ripf_nav.core.session.NavigationSession`,
publish.  A command is computed on every new pose (the motion-capture rate drives the loop);
a watchdog timer publishes zero when the pose is older than ``pose_timeout`` (receipt time).
Topics, QoS and diagnostics follow INTERFACES.md.

The node's clock may jump back (``use_sim_time`` with ``bag play --loop --clock`` starting a
pass again, a simulator reset): a jump handler then restarts the pose age, the slew limit's
timer, the stamp check and the marker throttle from the new time, so the watchdog keeps its
``pose_timeout`` and markers keep coming.  Timers follow the jump themselves (rcl resets them).

With ``use_scan`` (settable at run time: the subscription is created or destroyed) the node
subscribes ``scan`` (sensor data QoS) and hands each LaserScan to the session; rejected scans
are logged at most once a second per kind (frame, pose, fields) and counted in diagnostics,
and ``~/markers`` draws the scan circles in ``world`` (namespace ``scan``).

``pose_source`` (read-only, as ``frame_id``, whose frame it must match) picks the pose input:
``pose`` (PoseStamped, motion capture), ``odometry`` (``odom``, nav_msgs/Odometry, sensor
data QoS; a command on each) or ``amcl`` (``odom`` corrected by ``amcl_pose``, reliable and
transient local as AMCL publishes it; state POOR_LOCALIZATION until a usable one).  With
``pose`` the node subscribes ``odom`` while ``use_odom_velocity`` is true (settable at run
time) for the safety filter's measured velocity.  Rejected odometry and amcl_pose are counted
per kind in diagnostics (``odom_rejected_<kind>``, ``amcl_rejected_<kind>``) and logged at
most once a second per kind; an odometry jump (``max_pose_jump``) is logged once.

The module is over 400 lines because one node owns seven inputs (pose, odom, amcl_pose, goal,
obstacles, scan, parameters), the watchdog, the clock-jump handling and the visuals; each
callback stays short.
"""

from __future__ import annotations

from collections import deque
import dataclasses
import math
import re
import time
from typing import List, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped, PoseWithCovarianceStamped, Vector3Stamped
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.clock import ClockChange, JumpThreshold
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription
from ripf_nav.core.params import PlannerParams
from ripf_nav.core.safety.perceived import prediction_shapes
from ripf_nav.core.schema import as_dict, field_map, ParameterError
from ripf_nav.core.session import (GOAL_REJECTED, INVALID_INPUT, NavigationSession,
                                   POOR_LOCALIZATION, STALE_POSE, STUCK)
from ripf_nav.io import cdr
from ripf_nav.io.scenarios import load_scenario
from ripf_nav.ros import conversions
from ripf_nav.ros.parameters import declare_from_schema, to_schema_value
from ripf_nav.ros.qos import (AMCL_POSE_QOS, COMMAND_QOS, GOAL_QOS, LATCHED_QOS, ODOM_QOS,
                              POSE_QOS, POSE_TAKEN_QOS, SCAN_QOS, TAKEN_QOS)
from ripf_nav.ros.runner import run_node
from sensor_msgs.msg import LaserScan, TimeReference
from std_msgs.msg import Header, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray
import yaml

#: The Burger's limits: the node refuses v_max / omega_max above these.
BURGER_LIMITS = {'v_max': 0.22, 'omega_max': 2.84}
WATCHDOG_PERIOD = 0.05     #: [s]
DIAGNOSTICS_PERIOD = 1.0   #: [s]
GRAPH_CHECK_PERIOD = 2.0   #: [s]
MARKER_PERIOD = 0.5        #: minimum interval between marker / path messages [s]
PATH_LENGTH = 1000         #: poses kept in ~/path (the oldest are dropped)
PATH_SPACING = 0.01        #: a pose joins ~/path after the robot moved this far [m]
REJECTION_LOG_PERIOD = 1.0  #: each kind of rejected input is logged at most this often [s]
#: [s] an obstacles list of unchanged length is logged at most this often (moving obstacles
#: arrive at 10 Hz; a static list once, a benchmark's once a second, each logged)
OBSTACLES_LOG_PERIOD = 0.5
REJECTION_KINDS_KEPT = 64   #: kinds remembered for that; a new one forgets the oldest
TRACK_EVENTS_LOGGED = 5     #: of one list's or scan's track events, each its own kind; the rest
#:                            are counted in one line (a list of 100 repeated keys: 6 lines)
LEVELS = {STALE_POSE: DiagnosticStatus.WARN, GOAL_REJECTED: DiagnosticStatus.WARN,
          STUCK: DiagnosticStatus.WARN, POOR_LOCALIZATION: DiagnosticStatus.WARN,
          INVALID_INPUT: DiagnosticStatus.ERROR}
#: The frame each pose_source's poses are in, as the Turtlebot3 bringup and AMCL stamp them
SOURCE_FRAMES = {'odometry': 'odom', 'amcl': 'map'}
SCAN_MARKER_NAMESPACE = 'scan'   #: ~/markers namespace of the scan circles
SCAN_MARKER_HEIGHT = 0.2         #: [m]
PREDICTION_NAMESPACE = 'prediction'  #: ~/markers namespace of the filter's discs and lanes


class PlannerNode(Node):
    """RI-APF planner: pose, goal_pose, obstacles -> cmd_vel (Twist or TwistStamped)."""

    def __init__(self, **kwargs) -> None:
        super().__init__('ripf_planner', **kwargs)
        values = declare_from_schema(self, PlannerParams, caps=BURGER_LIMITS)
        self.params = PlannerParams(**values)   # ValueError: refused by run_node (exit 2)
        self.session = NavigationSession(self.params)
        scenario = self.declare_parameter('scenario', '', ParameterDescriptor(
            description='Optional scenario (shipped name or YAML path) whose obstacles are used '
            'until an obstacles message arrives', read_only=True)).value
        if scenario:
            centres, radii = load_scenario(scenario).obstacles(1)  # ScenarioError: exit 2
            self.session.set_obstacles(centres[0], radii[0])
            self.get_logger().info(f'{len(radii[0])} obstacles from scenario {scenario}')
        stamped = self.params.enable_stamped_cmd_vel
        self.cmd_type = conversions.command_type(stamped)
        self.cmd_pub = self.create_publisher(self.cmd_type, 'cmd_vel', COMMAND_QOS)
        self.marker_pub = self.create_publisher(MarkerArray, '~/markers', COMMAND_QOS)
        self.path_pub = self.create_publisher(Path, '~/path', COMMAND_QOS)
        self.params_pub = self.create_publisher(String, '~/parameters', LATCHED_QOS)
        # with use_scan, the header of every scan the session took (not rejected): bag replay
        # feeds exactly those scans (best-effort scans may be lost on the way)
        self.scan_taken_pub = None
        # the stamp of every pose input handed to the session: bag replay feeds exactly those
        # (the commands of a burst of lost poses can be alike: turning at omega_max)
        self.pose_taken_pub = self.create_publisher(TimeReference, '~/pose_taken',
                                                    POSE_TAKEN_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', COMMAND_QOS)
        # raw: CDR bytes decoded by ripf_nav.io.cdr, faster than rclpy's message objects
        # (see BENCHMARKS.md)
        if self.params.pose_source == 'pose':
            self.create_subscription(PoseStamped, 'pose', self.on_pose, POSE_QOS, raw=True)
        else:
            self.warn_source_frame()
        # amcl: the correction each amcl_pose it took set (bag replay takes exactly these)
        self.amcl_taken_pub = None
        if self.params.pose_source == 'amcl':
            self.amcl_taken_pub = self.create_publisher(Vector3Stamped, '~/amcl_taken',
                                                        LATCHED_QOS)
            self.create_subscription(PoseWithCovarianceStamped, 'amcl_pose', self.on_amcl_pose,
                                     AMCL_POSE_QOS)
        self.odom_sub: Optional[Subscription] = None
        # use_odom_velocity: the twist each pose took (bag replay takes exactly these)
        self.odom_taken_pub = None
        self.update_odom_subscription()
        self.create_subscription(PoseStamped, 'goal_pose', self.on_goal, GOAL_QOS)
        # raw: the CDR bytes, walked by ripf_nav.io.cdr (rclpy's conversion of a 1,000-marker
        # array is slow and poses wait during it; see BENCHMARKS.md and RELIABILITY.md L2)
        self.create_subscription(MarkerArray, 'obstacles', self.on_obstacles, LATCHED_QOS,
                                 raw=True)
        self.scan_sub: Optional[Subscription] = None
        self.update_scan_subscription()
        self.create_service(Trigger, '~/cancel', self.on_cancel)
        self.create_timer(WATCHDOG_PERIOD, self.on_watchdog)
        self.create_timer(DIAGNOSTICS_PERIOD, self.publish_diagnostics)
        self.create_timer(GRAPH_CHECK_PERIOD, self.check_cmd_vel_type)
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.path: deque = deque(maxlen=PATH_LENGTH)
        self.last_marker_time = -1e9
        self.warned_type_mismatch = False
        self.rejections_logged: dict = {}     # kind of rejection -> monotonic time logged
        self.obstacles_logged = -math.inf      # monotonic time the last list was logged
        self.last_state = self.session.state
        # any backward jump (1 ns) and ROS time switching on or off; forward jumps only age
        # the pose, which the watchdog handles
        self.jump_handle = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=None, min_backward=Duration(nanoseconds=-1),
                          on_clock_change=True), post_callback=self.on_time_jump)
        self.publish_parameters()
        self.get_logger().info(f'RI-APF planner ready: method {self.params.method}, cmd_vel '
                               f'{self.cmd_type.__name__}, frame {self.params.frame_id}, '
                               f'pose_source {self.params.pose_source}')

    # ------------------------------------------------------------------ callbacks

    def now(self) -> float:
        """Return the node's clock (ROS time; simulated with use_sim_time) in seconds."""
        return self.get_clock().now().nanoseconds * 1e-9

    def on_pose(self, raw: bytes) -> None:
        """Compute and publish a command for each new pose (CDR bytes, see __init__)."""
        now = self.now()
        fields = cdr.decode_pose_stamped(raw)
        try:
            if fields is not None:
                sec, nanosec, frame_id, (x, y, _, qx, qy, qz, qw) = fields
                body, frame = conversions.pose_from_fields(x, y, qx, qy, qz, qw, sec, nanosec,
                                                           frame_id)
            else:                            # a layout the decoder does not take: rclpy's way
                body, frame = conversions.pose_from_msg(deserialize_message(raw, PoseStamped))
        except conversions.ConversionError as error:
            self.reject(f'pose rejected: {error}')
            return
        except Exception as error:          # rclpy raises several types for bad CDR
            self.reject(f'pose rejected: the message does not deserialise ({error})')
            return
        restarts = self.session.pose_restarts
        command, rejection = self.session.on_pose(body, frame, now)
        self.note_pose_taken('pose', body.stamp, frame, now)
        if self.session.pose_restarts != restarts:
            self.get_logger().warning(f'pose source restarted: {self.session.pose_restart_note};'
                                      ' the stamp order check starts over')
        if rejection is not None:
            self.reject(f'pose rejected: {rejection}')
        if self.session.twist_taken is not None and self.odom_taken_pub is not None:
            self.publish_twist_taken(*self.session.twist_taken)
        if command is not None:
            self.publish_command(command, now)
            self.publish_visuals(now)
        self.note_state_change(now)

    def publish_twist_taken(self, stamp: float, twist) -> None:
        """
        Publish ``~/odom_taken``: the odometry twist the pose stamped ``stamp`` took.

        geometry_msgs/Vector3Stamped, stamped with the pose's stamp, frame ``frame_id``: x = v
        [m/s], y = omega [rad/s], z = how much older than the pose the twist is [s], exact
        floats; all NaN when the pose took none (the speed then came from the poses).
        """
        msg = Vector3Stamped()
        msg.header.stamp = conversions.seconds_to_time(stamp)
        msg.header.frame_id = self.params.frame_id
        if twist is None:
            msg.vector.x = msg.vector.y = msg.vector.z = math.nan
        else:
            msg.vector.x, msg.vector.y = float(twist[1]), float(twist[2])
            msg.vector.z = float(stamp - twist[0])
        self.odom_taken_pub.publish(msg)

    def on_odom(self, msg: Odometry) -> None:
        """Hand an odometry to the session: a command with pose_source odometry or amcl."""
        now = self.now()
        inputs, restarts = self.session.pose_inputs, self.session.pose_restarts
        odometry = conversions.odometry_from_msg(msg)
        command, rejection = self.session.on_odometry(odometry, now)
        self.note_pose_taken('odom', odometry.stamp, msg.header.frame_id, now)
        if self.session.pose_restarts != restarts:
            self.get_logger().warning(f'odometry restarted: {self.session.pose_restart_note}; '
                                      'the stamp order check starts over')
        after = self.session.pose_inputs
        if after.jumps != inputs.jumps:
            self.get_logger().warning(after.jump_note)
        self.note_relocalisation(inputs.relocalisations)
        if after.amcl_rejected != inputs.amcl_rejected:     # a waiting amcl_pose, settled
            self.reject(f'amcl_pose rejected: {after.amcl_note}', kind='amcl settled')
        self.note_correction(inputs)
        if rejection is not None:
            self.reject(f'odometry rejected: {rejection[1]}', kind=f'odom {rejection[0]}')
        if command is not None:
            self.publish_command(command, now)
            self.publish_visuals(now)
        self.note_state_change(now)

    def note_pose_taken(self, source: str, stamp: float, frame: str, now: float) -> None:
        """Publish ``~/pose_taken``: a pose input the session got (its stamp; receipt time)."""
        if math.isfinite(stamp):
            self.pose_taken_pub.publish(TimeReference(
                header=Header(stamp=conversions.seconds_to_time(stamp), frame_id=frame),
                source=source, time_ref=conversions.seconds_to_time(now)))

    def on_amcl_pose(self, msg: PoseWithCovarianceStamped) -> None:
        """Hand an amcl_pose to the session (it sets the correction of the odometry after it)."""
        now = self.now()
        inputs = self.session.pose_inputs
        rejection = self.session.on_amcl_pose(conversions.amcl_pose_from_msg(msg), now)
        self.note_relocalisation(inputs.relocalisations)
        self.note_correction(inputs)
        if rejection is not None:
            self.reject(f'amcl_pose rejected: {rejection[1]}', kind=f'amcl {rejection[0]}')
        self.note_state_change(now)

    def note_correction(self, before) -> None:
        """
        Publish ``~/amcl_taken`` when a new correction is in use (``before``: the inputs then).

        geometry_msgs/Vector3Stamped, stamped with its amcl_pose's stamp, frame ``frame_id``:
        x, y [m] and z = yaw [rad] of the correction (map -> odom), exact floats.
        """
        source = self.session.pose_inputs.source
        if source.correction is None or source.correction_stamp == \
                before.source.correction_stamp:
            return
        msg = Vector3Stamped()
        msg.header.stamp = conversions.seconds_to_time(source.correction_stamp)
        msg.header.frame_id = self.params.frame_id
        msg.vector.x, msg.vector.y, msg.vector.z = (float(c) for c in source.correction)
        self.amcl_taken_pub.publish(msg)

    def note_relocalisation(self, before: int) -> None:
        """Log a relocalisation (the goal kept) counted since ``before``."""
        if self.session.pose_inputs.relocalisations != before:
            self.get_logger().info(self.session.pose_inputs.relocalisation_note)

    def update_odom_subscription(self) -> None:
        """Subscribe ``odom`` with pose_source odometry or amcl, or while use_odom_velocity."""
        wanted = self.params.pose_source != 'pose' or self.params.use_odom_velocity
        if self.params.pose_source == 'pose' and self.params.use_odom_velocity \
                and self.odom_taken_pub is None:
            self.odom_taken_pub = self.create_publisher(Vector3Stamped, '~/odom_taken',
                                                        COMMAND_QOS)
        if wanted and self.odom_sub is None:
            self.odom_sub = self.create_subscription(Odometry, 'odom', self.on_odom, ODOM_QOS)
            self.get_logger().info(f'{self.odom_sub.topic_name}: ' + (
                'the pose' if self.params.pose_source != 'pose' else
                "the safety filter's measured velocity (use_odom_velocity)"))
        elif not wanted and self.odom_sub is not None:
            self.destroy_subscription(self.odom_sub)
            self.odom_sub = None
            self.get_logger().info('use_odom_velocity off: odom unsubscribed')

    def warn_source_frame(self) -> None:
        """Warn when frame_id is not the frame the pose_source's messages usually carry."""
        usual = SOURCE_FRAMES[self.params.pose_source]
        if not self.params.frame_id.endswith(usual):
            self.get_logger().warning(
                f'pose_source {self.params.pose_source}: frame_id is '
                f'{self.params.frame_id!r}, but its poses are usually in {usual!r}; inputs in '
                'another frame than frame_id are rejected (set frame_id)')

    def on_goal(self, msg: PoseStamped) -> None:
        """Accept or reject a goal."""
        x, y, frame = conversions.goal_from_msg(msg)
        now = self.now()
        reason = self.session.set_goal(x, y, frame, now)
        if reason is None:
            self.get_logger().info(f'goal accepted: ({x:.3f}, {y:.3f})')
            self.path.clear()
        else:
            self.get_logger().warning(f'goal rejected: {reason}')
        self.note_state_change(now)

    def on_obstacles(self, raw: bytes) -> None:
        """Replace the obstacle list (transient local: the latest list)."""
        rows = cdr.decode_marker_tracks(raw)
        if rows is None:                     # a layout the walk does not take: rclpy's way
            try:
                centres, radii, frame, keys, stamps = conversions.tracked_obstacles_from_msg(
                    deserialize_message(raw, MarkerArray))
            except Exception as error:      # rclpy raises several types for bad CDR
                self.reject(f'obstacles rejected: the message does not deserialise ({error})')
                return
        else:
            centres, radii, frame, keys, stamps = conversions.tracked_obstacles_from_rows(rows)
        if len(radii) and frame != self.params.frame_id:
            self.reject(f'obstacles rejected: frame {frame!r} is not {self.params.frame_id!r}')
            return
        count = len(self.session.radii)
        reason = self.session.set_obstacles(centres, radii, keys, stamps)
        if reason is not None:
            self.reject(f'obstacles rejected: {reason}')
            return
        self.log_track_events('obstacles')
        now = time.monotonic()
        if len(radii) != count or now - self.obstacles_logged >= OBSTACLES_LOG_PERIOD:
            self.obstacles_logged = now              # 10 Hz moving obstacles: not each list
            self.get_logger().info(f'{len(radii)} obstacles')

    def on_scan(self, msg: LaserScan) -> None:
        """Hand a scan to the session; log (throttled per kind) why one is rejected."""
        now = self.now()
        scan, frame = conversions.scan_from_msg(msg)
        rejection = self.session.on_scan(scan, frame, now)
        if self.scan_taken_pub is not None and rejection is None:   # and the pose before it
            after = self.session.last_stamp
            self.scan_taken_pub.publish(TimeReference(
                header=msg.header, source='pose' if self.params.pose_source == 'pose' else 'odom',
                time_ref=conversions.seconds_to_time(0.0 if after is None else after)))
        if rejection is not None:
            kind, reason = rejection
            self.reject(f'scan rejected: {reason}', kind=f'scan {kind}')
            return
        self.log_track_events('scan')

    def update_scan_subscription(self) -> None:
        """Subscribe ``scan`` while ``use_scan`` is true, unsubscribe otherwise."""
        if self.params.use_scan and self.scan_sub is None:
            if self.scan_taken_pub is None:
                self.scan_taken_pub = self.create_publisher(TimeReference, '~/scan_taken',
                                                            TAKEN_QOS)
            self.scan_sub = self.create_subscription(LaserScan, 'scan', self.on_scan, SCAN_QOS)
            self.get_logger().info(f'use_scan: obstacles also from {self.scan_sub.topic_name} '
                                   f'(frame {self.params.scan_frame_id})')
        elif not self.params.use_scan and self.scan_sub is not None:
            self.destroy_subscription(self.scan_sub)
            self.scan_sub = None
            self.get_logger().info('use_scan off: scan unsubscribed')

    def on_cancel(self, _request, response):
        """~/cancel: drop the goal and publish zero."""
        had_goal = self.session.goal is not None
        now = self.now()
        self.publish_command(self.session.cancel(now), now)
        self.note_state_change(now)
        response.success = True
        response.message = 'goal cancelled' if had_goal else 'no goal'
        return response

    def on_watchdog(self) -> None:
        """Zero command while the pose is stale."""
        now = self.now()
        command = self.session.on_watchdog(now)
        if command is not None:
            self.publish_command(command, now)
        self.note_state_change(now)

    def on_time_jump(self, jump) -> None:
        """Restart what is measured on the clock, which jumped back or changed source."""
        change = ClockChange(int(jump.clock_change))   # rclpy passes its C enum
        if change in (ClockChange.ROS_TIME_NO_CHANGE, ClockChange.SYSTEM_TIME_NO_CHANGE) \
                and jump.delta.nanoseconds >= 0:
            return
        now = self.now()
        self.session.on_time_jump(now)
        self.last_marker_time = -math.inf
        self.get_logger().info(f'clock jumped by {jump.delta.nanoseconds * 1e-9:.3f} s '
                               f'({change.name}): pose age, slew timer, stamp check and marker '
                               'throttle restart')

    def on_set_parameters(self, parameters) -> SetParametersResult:
        """Accept safe run-time changes; reject read-only ones and invalid values with a reason."""
        fields = field_map(PlannerParams)
        changes = {}
        for param in parameters:
            if param.name not in fields:
                continue
            if not fields[param.name].metadata['runtime']:
                return SetParametersResult(successful=False,
                                           reason=f'{param.name} cannot change at run time; '
                                           'restart the node')
            changes[param.name] = to_schema_value(param.value, fields[param.name])
        try:
            params = dataclasses.replace(self.params, **changes)
        except ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error))
        self.params = params
        self.session.update_params(params)
        self.update_scan_subscription()
        self.update_odom_subscription()
        self.publish_parameters()
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ publishing

    def publish_command(self, command, now: float) -> None:
        """Publish (v, omega), clamped to the limits once more."""
        v = min(max(command[0], -self.params.v_max), self.params.v_max)
        omega = min(max(command[1], -self.params.omega_max), self.params.omega_max)
        self.cmd_pub.publish(conversions.command_to_msg(
            v, omega, self.params.enable_stamped_cmd_vel, now))

    def publish_parameters(self) -> None:
        """
        ~/parameters: YAML of the effective parameters (transient local), and the topics.

        ``ripf_planner_topics`` beside the parameters block: each input's and output's topic as
        this node resolves it (namespace and remapping), so bag replay feeds the planner what
        it took (``demo --obstacles scan`` records ``obstacles`` that the planner, remapped
        to another topic, never saw).
        """
        topics = {name: self.resolve_topic_name(name)
                  for name in conversions.PLANNER_TOPIC_KINDS}
        block = {'ripf_planner': {'ros__parameters': as_dict(self.params)},
                 'ripf_planner_topics': topics}
        self.params_pub.publish(String(data=yaml.safe_dump(block, sort_keys=False)))

    def publish_diagnostics(self, shutting_down: bool = False) -> None:
        """
        Publish diagnostics: one ``ripf_planner: navigation`` status.

        With ``node: shutdown`` in the last one, which tells a bag replay where the node's final
        zero comes from.
        """
        now = self.now()
        values = self.session.diagnostics(now)
        if shutting_down:
            values['node'] = 'shutdown'
        status = DiagnosticStatus(name='ripf_planner: navigation', hardware_id='ripf_planner',
                                  level=LEVELS.get(self.session.state, DiagnosticStatus.OK),
                                  message=self.session.state)
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        if self.session.reason:
            status.values.append(KeyValue(key='reason', value=self.session.reason))
        array = DiagnosticArray(status=[status])
        array.header.stamp = conversions.seconds_to_time(now)
        self.diag_pub.publish(array)

    def publish_visuals(self, now: float) -> None:
        """~/path and ~/markers (forces at the robot), at most every MARKER_PERIOD."""
        cycle = self.session.last_cycle
        pose = self.session.last_pose
        if cycle is None or pose is None:
            return
        last = self.path[-1].pose.position if self.path else None
        # hypot, not ** 2: a float's ** raises OverflowError past 1e154 (a pose far out)
        if last is None or math.hypot(last.x - pose.x, last.y - pose.y) >= PATH_SPACING:
            self.path.append(conversions.pose_to_msg(pose.x, pose.y, pose.yaw, pose.stamp,
                                                     self.params.frame_id))
        if now - self.last_marker_time < MARKER_PERIOD:
            return
        self.last_marker_time = now
        path = Path(poses=list(self.path))
        path.header.frame_id = self.params.frame_id
        path.header.stamp = conversions.seconds_to_time(now)
        self.path_pub.publish(path)
        markers = MarkerArray()
        for index, (name, vector, colour) in enumerate((
                ('attraction', cycle.attractive, (1.0, 0.3, 0.3)),
                ('rotated_attraction', cycle.rotated_attractive, (1.0, 0.0, 0.0)),
                ('repulsion', cycle.repulsive, (0.0, 0.8, 0.0)),
                ('total', cycle.force, (0.0, 0.3, 1.0)))):
            markers.markers.append(self.arrow(index, name, pose, vector, colour, now))
        if self.params.use_scan or self.params.safety_filter:
            # RViz's DELETEALL clears every namespace: first, so the arrows stay
            clear = Marker(ns=SCAN_MARKER_NAMESPACE, id=0, action=Marker.DELETEALL)
            clear.header.frame_id = self.params.frame_id
            clear.header.stamp = conversions.seconds_to_time(now)
            markers.markers.insert(0, clear)
        if self.params.use_scan:
            markers.markers.extend(self.scan_markers(now))
        if self.params.safety_filter and self.session.safety_view is not None:
            markers.markers.extend(self.prediction_markers(now))
        self.marker_pub.publish(markers)

    def prediction_markers(self, now: float) -> List[Marker]:
        """
        Return the safety filter's people (namespace ``prediction``).

        Each person's predicted disc (a cylinder where she may be now, grown by the
        acceleration bound over the latency) and each lane the filter yields to (a flat box
        along her velocity over ``yield_horizon``, ``2 rho`` wide).
        """
        obstacles, latency = self.session.safety_view
        safety, _ = self.session.safety_settings
        discs, lanes = prediction_shapes(obstacles, latency, self.params.robot_radius, safety)
        array = conversions.obstacles_to_msg(discs[:, :2], discs[:, 2], self.params.frame_id,
                                             now, PREDICTION_NAMESPACE, SCAN_MARKER_HEIGHT)
        out = list(array.markers)
        for marker in out:
            marker.color.r, marker.color.g, marker.color.b, marker.color.a = 1.0, 0.5, 0.0, 0.5
        for index, (x0, y0, x1, y1, rho) in enumerate(lanes, start=len(out)):
            marker = Marker(ns=PREDICTION_NAMESPACE, id=index, type=Marker.CUBE,
                            action=Marker.ADD)
            marker.header.frame_id = self.params.frame_id
            marker.header.stamp = conversions.seconds_to_time(now)
            marker.pose.position.x, marker.pose.position.y = (x0 + x1) / 2.0, (y0 + y1) / 2.0
            (marker.pose.orientation.x, marker.pose.orientation.y, marker.pose.orientation.z,
             marker.pose.orientation.w) = conversions.quaternion_from_yaw(
                math.atan2(y1 - y0, x1 - x0))
            marker.scale.x = math.hypot(x1 - x0, y1 - y0) + 2.0 * rho
            marker.scale.y, marker.scale.z = 2.0 * rho, 0.01
            marker.color.r, marker.color.g, marker.color.b, marker.color.a = 1.0, 0.8, 0.0, 0.25
            out.append(marker)
        return out

    def scan_markers(self, now: float) -> List[Marker]:
        """Return the scan circles in use as cylinders in ``frame_id`` (namespace ``scan``)."""
        centres, radii, _ = self.session.scan_circles(now)
        markers = conversions.obstacles_to_msg(centres, radii, self.params.frame_id, now,
                                               SCAN_MARKER_NAMESPACE, SCAN_MARKER_HEIGHT)
        return markers.markers

    def arrow(self, index: int, name: str, pose, vector, colour, now: float) -> Marker:
        """Return an arrow from the robot along ``vector``, 0.5 m for the largest force shown."""
        marker = Marker(ns=name, id=index, type=Marker.ARROW, action=Marker.ADD)
        marker.header.frame_id = self.params.frame_id
        marker.header.stamp = conversions.seconds_to_time(now)
        norm = math.hypot(float(vector[0]), float(vector[1]))
        scale = 0.5 / max(norm, 1e-9) * min(norm, 1.0) if 0.0 < norm < math.inf else 0.0
        marker.points = [Point(x=pose.x, y=pose.y),
                         Point(x=pose.x + float(vector[0]) * scale,
                               y=pose.y + float(vector[1]) * scale)]
        marker.scale.x, marker.scale.y, marker.scale.z = 0.02, 0.05, 0.05
        marker.color.r, marker.color.g, marker.color.b = colour
        marker.color.a = 1.0
        return marker

    # ------------------------------------------------------------------ helpers

    def reject(self, text: str, kind: Optional[str] = None) -> None:
        """
        Log a rejected input, at most once per :data:`REJECTION_LOG_PERIOD` per kind of reason.

        A kind of reason is ``kind``, or the text without its numbers: a stream of bad poses
        does not flood the log, and one kind of rejection does not hide another.
        """
        kind = kind if kind is not None else re.sub(r'[-+]?\d[\d.eE+-]*', '#', text)
        now = time.monotonic()
        if now - self.rejections_logged.get(kind, -math.inf) >= REJECTION_LOG_PERIOD:
            self.rejections_logged.pop(kind, None)                 # the newest last
            if len(self.rejections_logged) >= REJECTION_KINDS_KEPT:   # e.g. ever-new frame ids
                del self.rejections_logged[next(iter(self.rejections_logged))]
            self.rejections_logged[kind] = now
            self.get_logger().warning(text)

    def log_track_events(self, source: str) -> None:
        """Log the tracks' events of the last list or scan, each track's throttled on its own."""
        events = self.session.track_events
        for event in events[:TRACK_EVENTS_LOGGED]:    # one track's does not hide another's
            self.reject(f'{source}: {event}', kind=' '.join(event.split(' ')[:2]))
        if len(events) > TRACK_EVENTS_LOGGED:
            self.reject(f'{source}: {len(events) - TRACK_EVENTS_LOGGED} more track events',
                        kind=f'{source} track events')

    def note_state_change(self, now: float) -> None:
        """Log and publish diagnostics when the navigation state changes."""
        state = self.session.state
        if state != self.last_state:
            self.last_state = state
            text = f'state {state}' + (f': {self.session.reason}' if self.session.reason else '')
            if state in LEVELS:
                self.get_logger().warning(text)
            else:
                self.get_logger().info(text)
            self.publish_diagnostics()

    def check_cmd_vel_type(self) -> None:
        """Warn when a cmd_vel subscriber expects the other message type."""
        expected = 'geometry_msgs/msg/' + self.cmd_type.__name__
        others: List[str] = []
        for info in self.get_subscriptions_info_by_topic(self.cmd_pub.topic_name):
            if info.topic_type != expected:
                others.append(f'{info.node_namespace.rstrip("/")}/{info.node_name} '
                              f'({info.topic_type})')
        if others and not self.warned_type_mismatch:
            self.get_logger().warning(
                f'{self.cmd_pub.topic_name}: subscribers expect another type than '
                f'{expected}: {", ".join(others)}; set enable_stamped_cmd_vel:='
                f'{str(not self.params.enable_stamped_cmd_vel).lower()}')
        self.warned_type_mismatch = bool(others)

    def on_shutdown(self) -> None:
        """Last words: a zero command that reaches the subscribers."""
        self.publish_diagnostics(shutting_down=True)
        now = self.now()
        self.publish_command(self.session.shutdown(now), now)
        self.diag_pub.wait_for_all_acked(timeout=Duration(seconds=0.5))
        self.cmd_pub.wait_for_all_acked(timeout=Duration(seconds=0.5))


def main(args: Optional[List[str]] = None) -> int:
    """``ros2 run ripf_nav planner_node [--ros-args ...]``."""
    return run_node(PlannerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

"""
``sim_robot_node``: the simulated Turtlebot3 Burger (node name ``ripf_sim_robot``).

Each timer tick (at ``mocap_rate``) holds the latest ``cmd_vel`` (zero after
``command_timeout``) and advances the uncertain dynamics (3) under the adaptive controller
(20)-(25) in 1 ms sub-steps (:func:`ripf_nav.core.control.velocity_tracking.tracking_step`), then
publishes the pose as a motion-capture system would (frame ``world``, optional noise, latency and
dropouts:
:func:`ripf_nav.core.simulation.mocap.mocap_step`), ``odom``, and the controller state on
``diagnostics``.  Each tick also checks the robot's body (:data:`ROBOT_RADIUS`) against the
true obstacles and walls (:meth:`World.min_clearance`); ``diagnostics`` carry ``contact``
(latched), ``min_clearance_m`` (smallest so far), ``contact_moving`` and the first contact's
``contact_x``/``contact_y``, and go out at once on a first contact of each kind.

Odometry and AMCL
    ``odom`` is the Burger's wheel odometry, not the truth: the true motion of each tick rolls
    the wheels, whose encoders read it with ``odom_drift``'s seeded scale error and slip
    (:func:`ripf_nav.core.simulation.odometry.wheel_odometry_step`), integrated from (0, 0, 0)
    in frame ``odom``, child ``base_footprint``, the twist the measured body velocity (sensor
    data QoS, as the planner subscribes it).  ``pose`` stays the truth (motion capture).  With
    ``publish_amcl_pose`` the node also publishes ``amcl_pose`` as nav2_amcl would
    (:func:`ripf_nav.core.simulation.odometry.amcl_step`): checked at each LiDAR turn (whether
    or not the scan is published), once at start-up, then only after 0.25 m in x or y or
    0.2 rad of odometry motion, the true pose in the published frame (below; the map) with
    seeded noise of ``amcl_noise`` and that covariance; reliable, transient local, depth 1.

Frames
    ``pose`` is in ``frame_id`` (the truth, ``world``).  Obstacles, the goal and ``amcl_pose``
    are in ``scenario_frame`` (default: ``frame_id``).  ``scenario_frame: odom`` places them in
    the odometry's frame, seen once from the true start pose (:func:`seen_from`), as an
    odometry-only robot knows a map of its room: with ``odom_drift`` 0 they are where the
    odometry sees the true ones, with drift the odometry slides away from them, as on a real
    floor.  ``scenario_frame: map`` stamps them ``map`` (the true world, as AMCL's map).

World
    The scenario's obstacles and walls (each wall a chain of circles in its own marker namespace)
    go out on ``obstacles`` (transient local): once for a static scenario, at 10 Hz while an
    obstacle moves.  The scenario's clock (:class:`ripf_nav.core.simulation.world.World`) starts at
    the first moving command, so a person timed to meet the robot meets it however long the planner
    took to start; before it the obstacles stand at their start.  With ``publish_goal`` the goal
    goes out on ``goal_pose`` whenever a new subscriber matches.

LiDAR
    With ``publish_scan`` (default) a simulated LiDAR
    (:func:`ripf_nav.core.simulation.lidar.simulate_scan`, LDS-01 or LDS-02 like) turns at its rate
    on the node's time: once a turn has ended, its scan is ray-cast from the true poses of the
    ticks the turn spanned (interpolated at each beam's time, so a turning robot smears the scan as
    a real one does) against the obstacles where they were at each beam's time, the walls, and the
    other robots of this process (:attr:`SimRobotNode.peers`, circles of
    :data:`~ripf_nav.core.simulation.sim_robot_params.ROBOT_RADIUS` where they are at that tick),
    and published on ``scan`` in ``scan_frame_id``, stamped with its first beam's time.

Parameters come from :class:`ripf_nav.core.simulation.sim_robot_params.SimParams` (descriptions,
units, ranges; all read-only); the pose noise, the random disturbance and the scan noise draw from
three streams spawned from ``seed``, the odometry and the AMCL noise from two more.  With
``publish_clock`` the node owns simulated time: each tick advances it by 1 / mocap_rate and
publishes ``/clock``, and ``sim_speed`` sets how many simulated seconds pass per wall second.
Without it the robot lives in the node's (wall) time: each tick advances the dynamics by the time
since the last tick (at most :data:`MAX_STEP`), so a tick that a loaded machine runs late moves
the robot as far as a real one would have gone, and a robot told to stop stops by the clock, not
by the tick count.

The module is over 400 lines because one node class holds the whole simulated world's
outputs (mocap, odometry, AMCL, LiDAR, obstacles, clock, goal, contact and diagnostics) on one
tick; the models they call (dynamics, mocap, odometry, LiDAR, walkers, world) live in core/.
"""

from __future__ import annotations

from collections import deque
import dataclasses
import math
import time
from typing import Deque, List, Optional, Tuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.node import Node
from ripf_nav.core.control.controller import ControllerParams
from ripf_nav.core.control.velocity_tracking import (initial_tracking_state, make_tracking_setup,
                                                     tracking_step)
from ripf_nav.core.perception.scan_circles import poses_at
from ripf_nav.core.simulation.lidar import simulate_scan
from ripf_nav.core.simulation.mocap import mocap_step, MocapState
from ripf_nav.core.simulation.odometry import (amcl_covariance, amcl_step, AmclState,
                                               measured_twist, odometry_covariance,
                                               relative_pose, start_wheel_odometry,
                                               wheel_odometry_step)
from ripf_nav.core.simulation.offline_loop import STATIONARY_SPEED
from ripf_nav.core.simulation.sim_robot_params import (odometry_streams, ROBOT_RADIUS, sim_streams,
                                                       SimParams)
from ripf_nav.core.simulation.world import point_segment_distance, World
from ripf_nav.io.scenarios import load_scenario
from ripf_nav.ros import conversions
from ripf_nav.ros.parameters import declare_from_schema
from ripf_nav.ros.qos import (AMCL_POSE_QOS, CLOCK_QOS, COMMAND_QOS, GOAL_QOS, LATCHED_QOS,
                              ODOM_QOS, POSE_QOS, SCAN_QOS)
from ripf_nav.ros.runner import run_node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from visualization_msgs.msg import MarkerArray

SUBSTEP = 1e-3  #: controller/dynamics sub-step [s]
HISTORY = 2.0   #: [s] of true poses kept for the LiDAR's beams (a turn lasts 1 / rate)
OBSTACLE_PERIOD = 0.1     #: [s] between obstacles messages while an obstacle moves (10 Hz)
WALL_CIRCLE_RADIUS = 0.15  #: [m] largest circle of a wall's chain on obstacles
MAX_STEP = 0.1  #: [s] longest catch-up of one late tick on the node clock (a longer stall is lost)
ODOM_FRAME, BASE_FRAME = 'odom', 'base_footprint'   #: odom's frames, as the Burger's bringup

#: ``(name, default, description)`` of every parameter, from :class:`SimParams` (tuples as
#: lists, as ROS holds them).
PARAMETERS = tuple(
    (f.name, list(f.default) if isinstance(f.default, tuple) else f.default,
     f.metadata['description']) for f in dataclasses.fields(SimParams))


class SimRobotNode(Node):
    """
    Uncertain Burger dynamics + adaptive controller, published like motion capture.

    Parameters
    ----------
    **kwargs
        Forwarded to :class:`rclpy.node.Node` (``parameter_overrides``, ``context``, ...).

    Raises
    ------
    ValueError
        A parameter is out of its range or the scenario cannot be loaded (the runner turns
        this into exit code 2).

    """

    def __init__(self, **kwargs) -> None:
        super().__init__('ripf_sim_robot', **kwargs)
        self.params = params = SimParams(**declare_from_schema(self, SimParams))
        self.rate = params.mocap_rate
        self.period = 1.0 / self.rate
        self.speed = params.sim_speed
        self.command_timeout = params.command_timeout
        self.mocap_params = params.mocap
        self.frame_id = params.frame_id
        #: frame of obstacles, goal_pose and amcl_pose (scenario_frame, else frame_id)
        self.published_frame = params.published_frame
        self.publish_clock = params.publish_clock
        self.stamped = params.enable_stamped_cmd_vel
        self.scenario = load_scenario(params.scenario)   # ScenarioError is a ValueError
        self.rng, disturbance_rng, self.scan_rng = sim_streams(params.seed)
        self.setup = make_tracking_setup(
            controller_params=ControllerParams(mode=params.controller_mode),
            duration=3600.0, rng=disturbance_rng)
        self.offset = np.array(params.offset)
        start = self.scenario.start
        self.state = initial_tracking_state(
            self.setup, pose=(start[0] + self.offset[0], start[1] + self.offset[1], start[2]))
        #: scenario_frame odom: the true start pose, the odom frame's origin in the world
        self.odom_origin = (tuple(float(q) for q in self.state.robot[:3])
                            if self.published_frame == ODOM_FRAME else None)
        self.sim_time0 = time.time()
        self.command = (0.0, 0.0)
        self.command_time: Optional[float] = None
        self.mocap = MocapState()
        self.odometry_params, self.amcl_params = params.wheel_odometry, params.amcl
        self.odometry_rng, self.amcl_rng = odometry_streams(params.seed)
        self.odometry = start_wheel_odometry(self.odometry_params, self.odometry_rng)
        self.amcl = AmclState()
        #: node time of the next AMCL check (one per LiDAR turn); None: at the first tick
        self.next_amcl: Optional[float] = None

        self.pose_pub = self.create_publisher(PoseStamped, 'pose', POSE_QOS)
        self.odom_pub = self.create_publisher(Odometry, 'odom', ODOM_QOS)
        self.amcl_pub = (self.create_publisher(PoseWithCovarianceStamped, 'amcl_pose',
                                               AMCL_POSE_QOS)
                         if params.publish_amcl_pose else None)
        self.obstacle_pub = self.create_publisher(MarkerArray, 'obstacles', LATCHED_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', COMMAND_QOS)
        self.clock_pub = (self.create_publisher(Clock, '/clock', CLOCK_QOS)
                          if self.publish_clock else None)
        self.goal_pub = (self.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
                         if params.publish_goal else None)
        self.goal_subscribers = 0
        self.create_subscription(conversions.command_type(self.stamped), 'cmd_vel',
                                 self.on_command, COMMAND_QOS)
        centres, radii = self.scenario.obstacles(1)
        self.centres, self.radii = centres[0] + self.offset, radii[0]
        self.world = self.scenario.world
        self.walls = self.world.walls + np.tile(self.offset, 2)
        wall_centres, self.wall_radii = self.world.wall_circles(WALL_CIRCLE_RADIUS)
        self.wall_centres = wall_centres + self.offset
        #: the wall each circle covers (its marker namespace is ``wall_<index>``)
        self.wall_owner = (point_segment_distance(self.wall_centres, self.walls).argmin(axis=1)
                           if len(self.walls) else np.zeros(0, int))
        # every obstacle (the random ones as standing ones) and the walls, in the scenario's
        # frame: the true world the robot's body may touch (World.min_clearance)
        extra = len(self.radii) - len(self.scenario.radii)
        self.contact_world = World.build(
            centres[0], radii[0],
            (list(self.scenario.motions) + [None] * extra) if self.scenario.motions else None,
            self.scenario.walls, self.scenario.person_max_accel)
        #: smallest robot-body clearance to an obstacle or a wall over every tick [m]
        self.min_clearance = math.inf
        #: (x, y) of the first contact (clearance <= 0), None before one
        self.contact: Optional[Tuple[float, float]] = None
        #: a contact happened while the robot moved (>= STATIONARY_SPEED over the last tick)
        self.contact_moving = False
        self.last_position = tuple(self.state.robot[:2])
        self.last_clearance = math.inf      #: at the last tick (a contact begins when it was > 0)
        #: sim time at which the scenario's clock started: the first moving command
        self.world_start: Optional[float] = None
        #: other simulated robots this one's LiDAR sees (set by the multi-robot launcher)
        self.peers: List['SimRobotNode'] = []
        self.publish_obstacles(self.sim_now())
        self.lidar = params.lidar if params.publish_scan else None
        self.scan_pub = (self.create_publisher(LaserScan, 'scan', SCAN_QOS)
                         if self.lidar is not None else None)
        self.scan_start: Optional[float] = None
        #: (node time, x, y, yaw) of the true pose at each tick, for the LiDAR's beams
        self.history: Deque[Tuple[float, float, float, float]] = deque(
            maxlen=max(2, int(HISTORY * self.rate) + 1))
        self.ticks = 0
        #: node time of the last tick (wall-clock mode: each tick steps by the time since it)
        self.last_tick: Optional[float] = None
        wall_period = self.period / self.speed if self.publish_clock else self.period
        self.create_timer(wall_period, self.on_tick)
        self.get_logger().info(
            f'simulating {self.scenario.name} at {self.rate:g} Hz'
            + (f', /clock at {self.speed:g}x' if self.publish_clock else '')
            + (', publishing its goal on goal_pose' if self.goal_pub is not None else ''))

    def sim_now(self) -> float:
        """Return simulated time [s]: this node's own with publish_clock, else the node's clock."""
        if self.publish_clock:
            return self.sim_time0 + self.state.time
        return self.get_clock().now().nanoseconds * 1e-9

    def on_command(self, msg) -> None:
        """Hold the latest velocity command; the first moving one starts the scenario clock."""
        v, omega = conversions.command_from_msg(msg)
        if math.isfinite(v) and math.isfinite(omega):
            self.command = (v, omega)
            self.command_time = self.sim_now()
            if self.world_start is None and (v, omega) != (0.0, 0.0):
                self.world_start = self.command_time
                self.get_logger().info('first moving command: the scenario clock starts')

    def world_time(self, times: np.ndarray) -> np.ndarray:
        """Return the scenario's time at node times: 0 until the first moving command."""
        if self.world_start is None:
            return np.zeros_like(np.asarray(times, float))
        return np.maximum(np.asarray(times, float) - self.world_start, 0.0)

    def centres_at(self, times: np.ndarray) -> np.ndarray:
        """
        Return every circle a LiDAR sees at node times ``(B,)``: ``(B, N + P, 2)``.

        The scenario's obstacles where they are then (random ones stand still), then the
        other robots of this process where they are now.
        """
        times = np.asarray(times, float).reshape(-1)
        fixed = len(self.scenario.radii)
        moving = self.world.centres_at(self.world_time(times)) + self.offset
        others = np.broadcast_to(self.centres[fixed:], (len(times),) + self.centres[fixed:].shape)
        peers = np.array([peer.position for peer in self.peers], float).reshape(-1, 2)
        return np.concatenate(
            [moving, others, np.broadcast_to(peers, (len(times),) + peers.shape)], axis=1)

    def publish_obstacles(self, now: float) -> None:
        """
        obstacles: every obstacle where it is now (ns ``obstacles``) and the walls' chains.

        An obstacle keeps its marker ``id`` in every message (its track); wall ``k``'s circles
        go in namespace ``wall_<k>``, one chain per namespace.  In ``scenario_frame``
        (:meth:`published`).
        """
        centres = self.published(self.centres_at(np.array([now]))[0, :len(self.radii)])
        array = conversions.obstacles_to_msg(centres, self.radii, self.published_frame, now)
        for wall in range(len(self.walls)):
            mine = self.wall_owner == wall
            array.markers.extend(conversions.obstacles_to_msg(
                self.published(self.wall_centres[mine]), self.wall_radii[mine],
                self.published_frame, now, namespace=f'wall_{wall}').markers)
        self.obstacle_pub.publish(array)
        self.next_obstacles = now + OBSTACLE_PERIOD if self.world.moving else math.inf

    def published(self, points: np.ndarray) -> np.ndarray:
        """
        Return world points ``(N, 2)`` in the published frame (:attr:`published_frame`).

        With ``scenario_frame`` odom they are seen from the true start pose, where the odometry
        starts (:func:`seen_from`); otherwise they are the world's, unchanged.
        """
        if self.odom_origin is None:
            return points
        return seen_from(self.odom_origin, points)

    def on_tick(self) -> None:
        """Advance one mocap period and publish."""
        now = self.sim_now()
        fresh = self.command_time is not None and now - self.command_time <= self.command_timeout
        command = self.command if fresh else (0.0, 0.0)
        step = self.tick_step(now)
        before = tuple(float(q) for q in self.state.robot[:3])
        self.state, diag = tracking_step(self.state, command, step,
                                         max(1, round(step / SUBSTEP)), self.setup)
        now = self.sim_now()
        if self.clock_pub is not None:
            self.clock_pub.publish(Clock(clock=conversions.seconds_to_time(now)))
        x, y, theta, v, omega = self.state.robot
        report = self.check_contact(x, y, now, step)
        self.publish_mocap(x, y, theta, now)
        self.odometry = wheel_odometry_step(self.odometry, before, (x, y, theta),
                                            self.odometry_params, self.odometry_rng)
        self.publish_odom(v, omega, now)
        if self.amcl_pub is not None:
            self.publish_amcl(x, y, theta, now)
        if now >= self.next_obstacles:
            self.publish_obstacles(now)
        if self.scan_pub is not None:
            self.history.append((now, x, y, theta))
            self.publish_scan(now)
        if self.goal_pub is not None:
            self.publish_goal(now)
        self.ticks += 1
        if report or self.ticks % max(1, int(self.rate)) == 0:
            self.publish_diagnostics(diag, fresh, now)

    def tick_step(self, now: float) -> float:
        """
        Return how far this tick advances the dynamics [s].

        With ``publish_clock`` one period (the node owns time).  On the node's clock the time
        since the last tick, between one sub-step and :data:`MAX_STEP`: the first tick, and one
        whose timer fired early, step a period or less.
        """
        if self.publish_clock:
            return self.period
        last, self.last_tick = self.last_tick, now
        if last is None:
            return self.period
        return min(max(now - last, SUBSTEP), MAX_STEP)

    def check_contact(self, x: float, y: float, now: float, step: float) -> bool:
        """
        Update the body clearance at this tick's true pose; True on a new kind of contact.

        Contact: the robot's disc (:data:`ROBOT_RADIUS`) touches or overlaps an obstacle or a
        wall (clearance <= 0).  It counts as moving when the robot drove into it: at the tick
        the contact begins, it covered at least :data:`STATIONARY_SPEED` times the tick's
        ``step`` [s] (the offline rule, judged where the offline models end a trial); while it
        lasts (a person who walked into the robot at rest may stand in its disc), its own
        motion of at least that much brought it deeper (the clearance at this pose below the
        one at the last pose, the world at this time).  Driving out of a person who stands
        in the robot's disc is not a collision while moving.
        """
        world_time = self.world_time(np.array([now]))
        position = np.array([[x, y]]) - self.offset
        clearance = float(self.contact_world.min_clearance(position, world_time,
                                                           ROBOT_RADIUS)[0])
        self.min_clearance = min(self.min_clearance, clearance)
        last = self.last_position
        moved = math.hypot(x - last[0], y - last[1])
        self.last_position = (x, y)
        was_clear, self.last_clearance = self.last_clearance > 0.0, clearance
        if clearance > 0.0:
            return False
        new = self.contact is None
        if new:
            self.contact = (float(x), float(y))
            self.get_logger().warning(f'contact at ({x:.3f}, {y:.3f}): clearance '
                                      f'{clearance:.3f} m')
        if self.contact_moving or moved < STATIONARY_SPEED * step:
            return new
        if not was_clear:       # in contact already: did the robot's own motion go deeper?
            before = float(self.contact_world.min_clearance(
                np.array([last]) - self.offset, world_time, ROBOT_RADIUS)[0])
            if clearance >= before:
                return new
        self.contact_moving = True
        self.get_logger().warning(f'contact while moving at ({x:.3f}, {y:.3f})')
        return True

    def publish_mocap(self, x: float, y: float, theta: float, now: float) -> None:
        """pose: the measurements the mocap model (noise, latency, dropouts) delivers now."""
        self.mocap, delivered = mocap_step(self.mocap, (x, y, theta), self.state.time, now,
                                           self.mocap_params, self.rng)
        for mx, my, myaw, stamp in delivered:
            self.pose_pub.publish(conversions.pose_to_msg(mx, my, myaw, stamp, self.frame_id))

    @property
    def position(self) -> Tuple[float, float]:
        """Return the true axle x, y: what another robot's LiDAR sees."""
        return float(self.state.robot[0]), float(self.state.robot[1])

    def publish_scan(self, now: float) -> None:
        """
        scan: the LiDAR turn that began at ``scan_start``, once it has ended.

        Turns follow each other without gaps; after a stall longer than the pose history the
        next turn starts now.
        """
        turn = 1.0 / self.lidar.rate
        if self.scan_start is None or now - self.scan_start > HISTORY - turn:
            self.scan_start = now
        if now < self.scan_start + turn:
            return
        track = np.array(self.history)
        # a static world needs no per-beam positions (and lets the ray cast cull by range)
        centres = (self.centres_at if self.world.moving
                   else self.centres_at(np.array([self.scan_start]))[0])
        scan = simulate_scan(
            self.scan_start, lambda times: poses_at(times, track[:, 0], track[:, 1:], turn),
            centres, np.concatenate([self.radii, np.full(len(self.peers), ROBOT_RADIUS)]),
            self.walls, self.lidar, self.scan_rng)
        self.scan_pub.publish(conversions.scan_to_msg(scan, self.params.scan_frame_id))
        self.scan_start += turn

    def publish_goal(self, now: float) -> None:
        """
        goal_pose: the scenario's goal (shifted by ``offset``) when a new subscriber matches.

        In ``scenario_frame``.  Volatile, so a subscriber only sees goals published after it
        matched; the count is checked every tick and the goal sent again whenever it rises (a
        planner started late or restarted, RViz, a recorder).
        """
        count = self.goal_pub.get_subscription_count()
        if count > self.goal_subscribers:
            gx, gy = self.scenario.goal
            ((gx, gy),) = self.published(np.array([[gx + self.offset[0], gy + self.offset[1]]]))
            self.goal_pub.publish(conversions.pose_to_msg(gx, gy, 0.0, now,
                                                          self.published_frame))
            self.get_logger().info(f'goal ({gx:.3f}, {gy:.3f}) in {self.published_frame} sent '
                                   'on goal_pose')
        self.goal_subscribers = count

    def publish_odom(self, v: float, omega: float, now: float) -> None:
        """odom: the wheel odometry (odom -> base_footprint), the twist the measured velocity."""
        msg = Odometry()
        msg.header.stamp = conversions.seconds_to_time(now)
        msg.header.frame_id = ODOM_FRAME
        msg.child_frame_id = BASE_FRAME
        msg.pose.pose = conversions.pose_to_msg(*self.odometry.pose, now, ODOM_FRAME).pose
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = measured_twist(
            self.odometry, float(v), float(omega), self.odometry_params)
        msg.pose.covariance, msg.twist.covariance = odometry_covariance(
            self.odometry, float(v), float(omega), self.odometry_params)
        self.odom_pub.publish(msg)

    def publish_amcl(self, x: float, y: float, theta: float, now: float) -> None:
        """
        Publish amcl_pose at each LiDAR turn as nav2_amcl would (often nothing).

        The true pose with AMCL's noise, in the published frame (``scenario_frame``).
        """
        if self.next_amcl is not None and now < self.next_amcl:
            return
        period = 1.0 / self.params.lidar.rate
        self.next_amcl = now + period if self.next_amcl is None else self.next_amcl + period
        if self.next_amcl <= now:             # a stall: the next turn starts from now
            self.next_amcl = now + period
        truth = (x, y, theta) if self.odom_origin is None else relative_pose(
            self.odom_origin, (x, y, theta))
        self.amcl, pose = amcl_step(self.amcl, self.odometry.pose, truth, self.amcl_params,
                                    self.amcl_rng)
        if pose is None:
            return
        stamped = conversions.pose_to_msg(*pose, now, self.published_frame)
        msg = PoseWithCovarianceStamped(header=stamped.header)
        msg.pose.pose = stamped.pose
        msg.pose.covariance = amcl_covariance(self.amcl_params)
        self.amcl_pub.publish(msg)

    def publish_diagnostics(self, diag, fresh: bool, now: float) -> None:
        """diagnostics: controller state once a second."""
        ctrl = self.state.controller
        values = {'sim_time_s': self.state.time, 'command_fresh': fresh,
                  'e1': diag.e[0], 'e2': diag.e[1], 'tau_r_nm': diag.tau[0],
                  'tau_l_nm': diag.tau[1], 'lyapunov_V': diag.V,
                  'g_hat': list(ctrl.g_hat), 'b_hat': list(ctrl.b_hat),
                  'contact': self.contact is not None, 'min_clearance_m': self.min_clearance,
                  'contact_moving': self.contact_moving}
        if self.contact is not None:
            values.update(contact_x=self.contact[0], contact_y=self.contact[1])
        status = DiagnosticStatus(name='ripf_sim_robot: controller', hardware_id='ripf_sim_robot',
                                  level=DiagnosticStatus.OK if fresh else DiagnosticStatus.WARN,
                                  message='tracking' if fresh else 'command timeout: stopped')
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = conversions.seconds_to_time(now)
        self.diag_pub.publish(array)


def seen_from(origin: Tuple[float, float, float], points: np.ndarray) -> np.ndarray:
    """
    Return world points in the frame of the pose ``origin``: ``R(-yaw) (p - (x, y))``.

    Parameters
    ----------
    origin : (float, float, float)
        ``(x [m], y [m], yaw [rad])`` of the frame's origin in the world.
    points : numpy.ndarray
        ``(N, 2) float64`` world positions [m].

    Returns
    -------
    numpy.ndarray
        ``(N, 2) float64`` positions in that frame [m].

    """
    c, s = math.cos(origin[2]), math.sin(origin[2])
    d = np.asarray(points, float).reshape(-1, 2) - np.array(origin[:2], float)
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])


def main(args: Optional[List[str]] = None) -> int:
    """``ros2 run ripf_nav sim_robot_node [--ros-args ...]``."""
    return run_node(SimRobotNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

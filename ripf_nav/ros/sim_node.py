"""``sim_robot_node``: the simulated Turtlebot3 Burger (node name ``ripf_sim_robot``).

Each timer tick (at ``mocap_rate``) holds the latest ``cmd_vel`` (zero after
``command_timeout``) and advances the uncertain dynamics (3) under the adaptive controller
(20)-(25) in 1 ms sub-steps (:func:`ripf_nav.core.tracking.tracking_step`), then publishes the
pose as a motion-capture system would (frame ``world``, optional noise, latency and dropouts),
``odom``, and the controller state on ``diagnostics``.  The scenario's obstacles go out once on
``obstacles`` (transient local).  With ``publish_clock`` the node owns simulated time: each tick
advances it by 1 / mocap_rate and publishes ``/clock``, and ``sim_speed`` sets how many
simulated seconds pass per wall second.
"""

from __future__ import annotations

import math
import time
from collections import deque
from typing import List, Optional

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray

from ripf_nav.core.controller import ControllerParams
from ripf_nav.io.scenarios import load_scenario
from ripf_nav.core.tracking import initial_tracking_state, make_tracking_setup, tracking_step
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import CLOCK_QOS, COMMAND_QOS, LATCHED_QOS, POSE_QOS
from ripf_nav.ros.runner import run_node

SUBSTEP = 1e-3  #: controller/dynamics sub-step [s]

PARAMETERS = (
    # name, default, description
    ('scenario', 'fixed_local_minima', 'Shipped scenario name or path: start pose and obstacles'),
    ('mocap_rate', 100.0, 'Motion-capture rate = simulation tick rate [Hz]'),
    ('command_timeout', 0.5, 'Stop (zero command) when no cmd_vel for this long [s]'),
    ('pose_noise', [0.0, 0.0], 'Std of position [m] and yaw [rad] noise on pose'),
    ('pose_latency', 0.0, 'Delay between the simulated instant and the pose message [s]'),
    ('dropout_start', -1.0, 'Simulated time at which poses stop (negative: never) [s]'),
    ('dropout_duration', 0.0, 'Length of the pose dropout [s]'),
    ('publish_clock', False, 'Publish /clock and run on simulated time'),
    ('sim_speed', 1.0, 'Simulated seconds per wall second with publish_clock'),
    ('seed', 0, 'Seed of the pose noise and the random disturbance'),
    ('frame_id', 'world', 'Frame of pose, odom and obstacles'),
    ('enable_stamped_cmd_vel', False, 'Subscribe TwistStamped instead of Twist on cmd_vel'),
    ('controller_mode', 'adaptive', 'adaptive, fixed or oracle'),
    ('offset', [0.0, 0.0], 'Shift of the scenario (start and obstacles) in the world frame, '
     'e.g. to run several robots side by side [m]'),
)


class SimRobotNode(Node):
    """Uncertain Burger dynamics + adaptive controller, published like motion capture."""

    def __init__(self, **kwargs) -> None:
        super().__init__('ripf_sim_robot', **kwargs)
        for name, default, text in PARAMETERS:
            self.declare_parameter(name, default, ParameterDescriptor(description=text,
                                                                      read_only=True))
        get = lambda name: self.get_parameter(name).value  # noqa: E731
        self.rate = float(get('mocap_rate'))
        if not 1.0 <= self.rate <= 2000.0:
            raise ValueError(f'mocap_rate = {self.rate}: must be within [1, 2000] Hz')
        self.period = 1.0 / self.rate
        self.speed = float(get('sim_speed'))
        if not 0.01 <= self.speed <= 1000.0:
            raise ValueError(f'sim_speed = {self.speed}: must be within [0.01, 1000]')
        self.command_timeout = float(get('command_timeout'))
        self.noise = [float(v) for v in get('pose_noise')]
        self.latency = float(get('pose_latency'))
        self.dropout = (float(get('dropout_start')), float(get('dropout_duration')))
        self.frame_id = get('frame_id')
        self.publish_clock = bool(get('publish_clock'))
        self.stamped = bool(get('enable_stamped_cmd_vel'))
        self.scenario = load_scenario(get('scenario'))   # ScenarioError is a ValueError
        self.rng = np.random.default_rng(int(get('seed')))
        self.setup = make_tracking_setup(
            controller_params=ControllerParams(mode=get('controller_mode')),
            duration=3600.0, rng=np.random.default_rng(int(get('seed'))))
        offset = [float(v) for v in get('offset')]
        if len(offset) != 2 or not all(math.isfinite(v) for v in offset):
            raise ValueError(f'offset = {offset}: expected [dx, dy]')
        self.offset = np.array(offset)
        start = self.scenario.start
        self.state = initial_tracking_state(
            self.setup, pose=(start[0] + offset[0], start[1] + offset[1], start[2]))
        self.sim_time0 = time.time()
        self.command = (0.0, 0.0)
        self.command_time: Optional[float] = None
        self.pending: deque = deque()

        self.pose_pub = self.create_publisher(PoseStamped, 'pose', POSE_QOS)
        self.odom_pub = self.create_publisher(Odometry, 'odom', COMMAND_QOS)
        self.obstacle_pub = self.create_publisher(MarkerArray, 'obstacles', LATCHED_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', COMMAND_QOS)
        self.clock_pub = (self.create_publisher(Clock, '/clock', CLOCK_QOS)
                          if self.publish_clock else None)
        self.create_subscription(conversions.command_type(self.stamped), 'cmd_vel',
                                 self.on_command, COMMAND_QOS)
        centres, radii = self.scenario.obstacles(1)
        self.obstacle_pub.publish(conversions.obstacles_to_msg(
            centres[0] + self.offset, radii[0], self.frame_id, self.sim_now()))
        self.ticks = 0
        wall_period = self.period / self.speed if self.publish_clock else self.period
        self.create_timer(wall_period, self.on_tick)
        self.get_logger().info(
            f'simulating {self.scenario.name} at {self.rate:g} Hz'
            + (f', /clock at {self.speed:g}x' if self.publish_clock else ''))

    def sim_now(self) -> float:
        """Simulated time [s]: owned by this node with publish_clock, else the node's clock."""
        if self.publish_clock:
            return self.sim_time0 + self.state.time
        return self.get_clock().now().nanoseconds * 1e-9

    def on_command(self, msg) -> None:
        """Hold the latest velocity command."""
        v, omega = conversions.command_from_msg(msg)
        if math.isfinite(v) and math.isfinite(omega):
            self.command = (v, omega)
            self.command_time = self.sim_now()

    def on_tick(self) -> None:
        """Advance one mocap period and publish."""
        now = self.sim_now()
        fresh = self.command_time is not None and now - self.command_time <= self.command_timeout
        command = self.command if fresh else (0.0, 0.0)
        self.state, diag = tracking_step(self.state, command, self.period,
                                         max(1, round(self.period / SUBSTEP)), self.setup)
        now = self.sim_now()
        if self.clock_pub is not None:
            self.clock_pub.publish(Clock(clock=conversions.seconds_to_time(now)))
        x, y, theta, v, omega = self.state.robot
        self.publish_mocap(x, y, theta, now)
        self.publish_odom(x, y, theta, v, omega, now)
        self.ticks += 1
        if self.ticks % max(1, int(self.rate)) == 0:
            self.publish_diagnostics(diag, fresh, now)

    def publish_mocap(self, x: float, y: float, theta: float, now: float) -> None:
        """pose: noise, latency and dropouts as a motion-capture system would add them."""
        start, length = self.dropout
        if start >= 0.0 and start <= self.state.time < start + length:
            return
        noise_xy, noise_yaw = self.noise
        if noise_xy > 0.0 or noise_yaw > 0.0:
            dx, dy = self.rng.normal(0.0, noise_xy, 2) if noise_xy > 0 else (0.0, 0.0)
            theta += self.rng.normal(0.0, noise_yaw) if noise_yaw > 0 else 0.0
            x, y = x + dx, y + dy
        self.pending.append((now + self.latency, conversions.pose_to_msg(x, y, theta, now,
                                                                         self.frame_id)))
        while self.pending and self.pending[0][0] <= now + 1e-9:
            self.pose_pub.publish(self.pending.popleft()[1])

    def publish_odom(self, x, y, theta, v, omega, now: float) -> None:
        """odom: the true pose and body velocities (frame_id -> base_link)."""
        msg = Odometry()
        msg.header.stamp = conversions.seconds_to_time(now)
        msg.header.frame_id = self.frame_id
        msg.child_frame_id = 'base_link'
        msg.pose.pose = conversions.pose_to_msg(x, y, theta, now, self.frame_id).pose
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = float(v), float(omega)
        self.odom_pub.publish(msg)

    def publish_diagnostics(self, diag, fresh: bool, now: float) -> None:
        """diagnostics: controller state once a second."""
        ctrl = self.state.controller
        values = {'sim_time_s': self.state.time, 'command_fresh': fresh,
                  'e1': diag.e[0], 'e2': diag.e[1], 'tau_r_nm': diag.tau[0],
                  'tau_l_nm': diag.tau[1], 'lyapunov_V': diag.V,
                  'g_hat': list(ctrl.g_hat), 'b_hat': list(ctrl.b_hat)}
        status = DiagnosticStatus(name='ripf_sim_robot: controller', hardware_id='ripf_sim_robot',
                                  level=DiagnosticStatus.OK if fresh else DiagnosticStatus.WARN,
                                  message='tracking' if fresh else 'command timeout: stopped')
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = conversions.seconds_to_time(now)
        self.diag_pub.publish(array)


def main(args: Optional[List[str]] = None) -> int:
    """``ros2 run ripf_nav sim_robot_node [--ros-args ...]``."""
    return run_node(SimRobotNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

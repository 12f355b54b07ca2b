"""
``ripf-nav demo``: the whole loop as a user would run it, recorded to a rosbag2 MCAP bag.

Starts ``recorder_node`` and ``sim_robot_node`` (publishing ``/clock``), then, once the recorder
has subscribed to the planner's inputs (:meth:`DemoRunner.wait_for_recorder`), ``planner_node``,
as separate processes with ``--ros-args`` (``use_sim_time:=true`` for planner and recorder),
waits until their subscriptions have matched, sends the scenario's goal (re-sent until the planner
reports NAVIGATING), waits for GOAL_REACHED or the timeout, stops the nodes with SIGINT
(planner first, so its last zero command is recorded; recorder last) and reads the bag back.

The planner's ``pose_source`` (``--set pose_source=...``) sets the loop's frame
(:data:`SOURCE_FRAMES`): ``pose`` runs in the scenario's frame on motion capture; ``odometry``
in ``odom``, where the sim publishes the scenario's obstacles and goal seen from the start pose
(``scenario_frame: odom``), the goal sent there too (:func:`goal_in_frame`); ``amcl`` in
``map``, the sim publishing ``amcl_pose`` (``publish_amcl_pose``) and the obstacles in ``map``.
The planner's ``frame_id`` is set to that frame.  ``/pose`` (the truth, in the scenario's frame)
is recorded whatever the source: the goal error is the true final position's distance to the
scenario's goal.

The module is over 400 lines because the order of start-up (recorder, sim, then planner), the
waits for matching, the goal's sending and the report share one runner and its logs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import Dict, List, Optional, Tuple

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ripf_nav.core.params import PlannerParams, POSE_SOURCES
from ripf_nav.core.schema import field_map
from ripf_nav.core.simulation.odometry import relative_pose
from ripf_nav.core.simulation.scenarios import Scenario
from ripf_nav.io.bag.trajectory import recorded_trajectory
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import COMMAND_QOS, GOAL_QOS
from ripf_nav.ros.recorder import LOOP_TOPICS
import yaml

#: Where planner and recorder must be subscribed before the goal goes out.
REQUIRED_SUBSCRIPTIONS = {'/pose': ('ripf_planner', 'ripf_recorder'),
                          '/goal_pose': ('ripf_planner', 'ripf_recorder'),
                          '/obstacles': ('ripf_planner', 'ripf_recorder'),
                          '/cmd_vel': ('ripf_sim_robot', 'ripf_recorder')}
#: ``markers``: the planner subscribes ``obstacles``; ``scan``: it sees only the LiDAR
#: (``use_scan`` and its ``obstacles`` remapped to :data:`UNCONNECTED_OBSTACLES`).
OBSTACLE_SOURCES = ('markers', 'scan')
UNCONNECTED_OBSTACLES = 'unconnected_obstacles'
GOAL_RESEND_PERIOD = 2.0  #: [s] wall
#: [s] wall to wait after the run for the sim's diagnostics of its end (they go out once a
#: second of simulated time, and at once on a contact)
SIM_REPORT_WAIT = 10.0
SIM_STATUS = 'ripf_sim_robot: controller'
#: [s] simulated, from matching to the first goal: the recorder's queues drain first, so the
#: bag logs every input in the order the planner saw it (replayable)
GOAL_DELAY = 2.0
STOP_TIMEOUT = 15.0       #: [s] wall per process
#: The loop's frame for each non-default pose_source: the planner's frame_id and the sim's
#: scenario_frame (obstacles, goal, amcl_pose), as the Turtlebot3 bringup and AMCL stamp them
SOURCE_FRAMES = {'odometry': 'odom', 'amcl': 'map'}
#: sim_robot_node parameters each pose_source needs (``--sim-set`` goes on top)
SOURCE_SIM_PARAMETERS = {'pose': (), 'odometry': (('scenario_frame', 'odom'),),
                         'amcl': (('scenario_frame', 'map'), ('publish_amcl_pose', 'true'))}


class DemoError(RuntimeError):
    """The demo could not run (a node failed to start or to match)."""


@dataclass
class DemoResult:
    """What ``ripf-nav demo`` reports (INTERFACES.md ``demo`` JSON, plus extras)."""

    outcome: str
    sim_time_s: float
    wall_time_s: float
    path_length_m: float
    bag: str
    exit_codes: Dict[str, int] = field(default_factory=dict)
    states: List[str] = field(default_factory=list)
    #: the sim's smallest robot-body clearance to an obstacle or a wall [m] (None: no report)
    min_clearance_m: Optional[float] = None
    #: the robot touched an obstacle or a wall while moving (outcome ``collision``)
    collision_moving: bool = False
    #: it was touched only while standing (< 0.02 m/s)
    collision_stationary: bool = False
    #: (x, y) of the first contact [m], None without one
    contact: Optional[Tuple[float, float]] = None
    pose_source: str = 'pose'
    #: the frame of the planner (frame_id) and of the sim's obstacles and goal
    frame_id: str = 'world'
    #: the last recorded true /pose (x, y) [m], None without poses
    final_position: Optional[Tuple[float, float]] = None
    #: its distance to the scenario's goal [m] (the truth, whatever frame the planner ran in)
    goal_error_m: Optional[float] = None


def planner_parameter_file(scenario: Scenario, method: str, path: Path,
                           overrides: Optional[Dict[str, object]] = None) -> Path:
    """
    Return the planner's ros__parameters for ``scenario``: its planner overrides and ``method``.

    The scenario's ``limits`` are for offline models only; the node keeps the Burger's.
    ``overrides`` (``demo --set``) go on top.
    """
    planner_fields = field_map(PlannerParams)
    values = {k: (list(v) if isinstance(v, tuple) else v) for k, v in scenario.params.items()
              if k in planner_fields and k not in ('v_max', 'omega_max')}
    values.update(method=method, frame_id=scenario.frame_id, use_sim_time=True)
    values.update({k: (list(v) if isinstance(v, tuple) else v)
                   for k, v in (overrides or {}).items()})
    PlannerParams(**{k: v for k, v in values.items() if k != 'use_sim_time'})  # validate now
    path.write_text(yaml.safe_dump({'ripf_planner': {'ros__parameters': values}}))
    return path


def goal_in_frame(scenario: Scenario, pose_source: str) -> Tuple[float, float]:
    """
    Return the scenario's goal (x, y) [m] in the frame ``pose_source`` runs in.

    ``odometry``: the odometry's frame, whose origin is the start pose, so the goal seen from
    there, ``R(-yaw0) (g - s0)``; ``pose`` and ``amcl``: the scenario's own coordinates.
    """
    gx, gy = scenario.goal
    if pose_source != 'odometry':
        return float(gx), float(gy)
    x, y, _ = relative_pose(tuple(scenario.start), (gx, gy, 0.0))
    return x, y


def executable(name: str) -> str:
    """Return the console script beside this interpreter (pip/editable) or on PATH (colcon)."""
    candidate = Path(sys.executable).parent / name
    return str(candidate) if candidate.exists() else name


class DemoRunner:
    """Run one demo; the orchestrating node lives in its own rclpy Context."""

    def __init__(self, scenario: Scenario, scenario_arg: str, method: str, out: Path,
                 speed: float, timeout: float, log=None, sim_parameters=(),
                 topics=None, planner_overrides=None, obstacles: str = 'markers') -> None:
        if obstacles not in OBSTACLE_SOURCES:
            raise DemoError(f'obstacles {obstacles!r}: must be one of '
                            f'{", ".join(OBSTACLE_SOURCES)}')
        self.planner_overrides = dict(planner_overrides or {})
        if obstacles == 'scan':
            self.planner_overrides['use_scan'] = True
        self.obstacles = obstacles
        self.pose_source = str(self.planner_overrides.get('pose_source', 'pose'))
        if self.pose_source not in POSE_SOURCES:
            raise DemoError(f'pose_source {self.pose_source!r}: must be one of '
                            f'{", ".join(POSE_SOURCES)}')
        self.frame_id = str(self.planner_overrides.get('frame_id', scenario.frame_id))
        if self.pose_source in SOURCE_FRAMES:
            frame = SOURCE_FRAMES[self.pose_source]
            if self.frame_id not in (frame, scenario.frame_id):
                raise DemoError(f'frame_id {self.frame_id!r}: pose_source {self.pose_source} '
                                f'runs in frame {frame!r} (the demo sets it)')
            self.frame_id = self.planner_overrides['frame_id'] = frame
        self.scenario, self.scenario_arg = scenario, scenario_arg
        self.method, self.out, self.speed, self.timeout = method, out, speed, timeout
        sim_parameters = list(SOURCE_SIM_PARAMETERS[self.pose_source]) + list(sim_parameters)
        #: the frame the sim publishes the obstacles and the goal in (its last scenario_frame)
        self.scenario_frame = next((str(value) for name, value in reversed(sim_parameters)
                                    if name == 'scenario_frame'), '') or scenario.frame_id
        self.sim_parameters = [f'{name}:={value}' for name, value in sim_parameters]
        self.topics = topics
        self.log = log or (lambda text: None)
        self.processes: Dict[str, subprocess.Popen] = {}
        self.states: List[str] = []
        #: the sim's latest diagnostics key/values and their stamp [s] (sim time)
        self.sim_report: Dict[str, str] = {}
        self.sim_report_stamp = -math.inf

    def start(self, name: str, *ros_args: str) -> None:
        """Start one node process with ``--ros-args``; its output goes to ``out/NAME.log``."""
        log_file = open(self.out / f'{name}.log', 'w')
        self.processes[name] = subprocess.Popen(
            [executable(name), '--ros-args', *ros_args], stdout=log_file,
            stderr=subprocess.STDOUT, env=dict(os.environ))
        log_file.close()

    def run(self) -> DemoResult:
        """Start, navigate, stop, and report."""
        self.out.mkdir(parents=True, exist_ok=True)
        bag = self.out / 'bag'
        if bag.exists():
            raise DemoError(f'{bag} exists: choose another --out (bags are never overwritten)')
        params = planner_parameter_file(self.scenario, self.method,
                                        self.out / 'planner_params.yaml', self.planner_overrides)
        wall_start = time.monotonic()
        recorder_args = ['-p', 'use_sim_time:=true', '-p', f'output:={bag}']
        if self.topics:
            topics = yaml.safe_dump(list(self.topics), default_flow_style=True).strip()
            recorder_args += ['-p', f'topics:={topics}']
        self.start('recorder_node', *recorder_args)
        sim_args = ['-p', f'scenario:={self.scenario_arg}', '-p', 'publish_clock:=true',
                    '-p', f'sim_speed:={self.speed}']
        for assignment in self.sim_parameters:
            sim_args += ['-p', assignment]
        self.start('sim_robot_node', *sim_args)
        planner_args = ['--params-file', str(params)]
        if self.obstacles == 'scan':      # the planner sees the LiDAR only
            planner_args += ['-r', f'obstacles:={UNCONNECTED_OBSTACLES}']
        context = rclpy.Context()
        rclpy.init(context=context, args=[])
        node = Node('ripf_demo', context=context,
                    parameter_overrides=[Parameter('use_sim_time', value=True)])
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        try:
            self.wait_for_recorder(node, executor)
            self.start('planner_node', *planner_args)
            outcome, sim_start, sim_end = self.navigate(node, executor)
        finally:
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
            codes = self.stop_all()
        path_length, final = recorded_path(bag)
        error = (math.hypot(final[0] - self.scenario.goal[0], final[1] - self.scenario.goal[1])
                 if final is not None else None)
        report = self.sim_report
        moving = report.get('contact_moving') == 'True'
        touched = report.get('contact') == 'True'
        clearance = float(report['min_clearance_m']) if 'min_clearance_m' in report else None
        contact = ((float(report['contact_x']), float(report['contact_y']))
                   if 'contact_x' in report else None)
        return DemoResult(outcome='collision' if moving else outcome,
                          sim_time_s=round(max(sim_end - sim_start, 0.0), 3),
                          wall_time_s=round(time.monotonic() - wall_start, 3),
                          path_length_m=round(path_length, 4), bag=str(bag),
                          exit_codes=codes, states=self.states,
                          min_clearance_m=(round(clearance, 4) if clearance is not None
                                           and math.isfinite(clearance) else None),
                          collision_moving=moving, collision_stationary=touched and not moving,
                          contact=contact, pose_source=self.pose_source,
                          frame_id=self.frame_id,
                          final_position=(None if final is None
                                          else (round(final[0], 4), round(final[1], 4))),
                          goal_error_m=None if error is None else round(error, 4))

    def navigate(self, node: Node, executor: SingleThreadedExecutor):
        """Wait for matching, send the goal, wait for GOAL_REACHED; returns (outcome, t0, t1)."""
        node.create_subscription(DiagnosticArray, 'diagnostics', self.on_diagnostics,
                                 COMMAND_QOS)
        goal_pub = node.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
        deadline = time.monotonic() + 60.0
        while not self.matched(node):
            self.check_alive()
            if time.monotonic() > deadline:
                raise DemoError('nodes did not match within 60 s: see the logs in '
                                f'{self.out}')
            executor.spin_once(timeout_sec=0.05)
        self.log(f'nodes matched; sending the goal in {GOAL_DELAY:g} s (simulated)')
        matched_at = sim_now(node)
        while sim_now(node) <= 0.0 or sim_now(node) - matched_at < GOAL_DELAY:
            self.check_alive()
            if time.monotonic() > deadline + GOAL_DELAY / self.speed * 3.0 + 30.0:
                raise DemoError('no /clock from the sim: see the logs in ' f'{self.out}')
            executor.spin_once(timeout_sec=0.05)
            matched_at = matched_at if matched_at > 0.0 else sim_now(node)
        goal = conversions.pose_to_msg(*goal_in_frame(self.scenario, self.pose_source), 0.0,
                                       0.0, self.frame_id)
        sim_start = 0.0
        last_sent = -1e9
        outcome = 'timeout'
        wall_deadline = time.monotonic() + self.timeout / self.speed * 3.0 + 60.0
        while True:
            if sim_start <= 0.0:
                sim_start = sim_now(node)
            self.check_alive()
            now = time.monotonic()
            if 'NAVIGATING' not in self.states and now - last_sent > GOAL_RESEND_PERIOD:
                goal.header.stamp = node.get_clock().now().to_msg()
                goal_pub.publish(goal)
                last_sent = now
            if 'GOAL_REACHED' in self.states:
                outcome = 'success'
                break
            if 'GOAL_REJECTED' in self.states:
                outcome = 'rejected'
                break
            if self.sim_report.get('contact_moving') == 'True':
                outcome = 'collision'
                break
            if sim_start > 0.0 and sim_now(node) - sim_start > self.timeout:
                break
            if now > wall_deadline:
                break
            executor.spin_once(timeout_sec=0.02)
        sim_end = sim_now(node)
        # the sim's clearance and contacts up to the end: its first report stamped after it
        report_deadline = time.monotonic() + SIM_REPORT_WAIT
        while self.sim_report_stamp < sim_end and time.monotonic() < report_deadline:
            executor.spin_once(timeout_sec=0.02)
        return outcome, sim_start, sim_end

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        """Collect the planner's state changes and keep the sim's latest report."""
        for status in msg.status:
            if status.name == SIM_STATUS:
                self.sim_report = {kv.key: kv.value for kv in status.values}
                self.sim_report_stamp = conversions.time_to_seconds(msg.header.stamp)
            if status.name == 'ripf_planner: navigation':
                if not self.states or self.states[-1] != status.message:
                    self.states.append(status.message)
                    self.log(f'planner: {status.message}')

    def recorded_topics(self) -> set:
        """Return the absolute names of the topics the recorder records."""
        return {'/' + t.lstrip('/') for t in (self.topics or LOOP_TOPICS)}

    def recorded_inputs(self) -> Tuple[str, ...]:
        """Return the sim's topics that are the planner's inputs and are recorded."""
        inputs = {'/pose', '/obstacles', '/clock'}
        if self.planner_overrides.get('use_scan'):
            inputs.add('/scan')
        if self.pose_source != 'pose':
            inputs.add('/odom')
        if self.pose_source == 'amcl':
            inputs.add('/amcl_pose')
        return tuple(sorted(inputs & self.recorded_topics()))

    def wait_for_recorder(self, node: Node, executor: SingleThreadedExecutor) -> None:
        """
        Wait until the recorder subscribes to every recorded input of the planner's.

        The planner starts only then: the recorder subscribes to a topic once it has discovered
        its publisher, and a planner started beside it took scans that the recorder, matched
        later, never got (12 in a ward recording, issue 18); a replay cannot feed them.
        """
        deadline = time.monotonic() + 60.0
        topics = self.recorded_inputs()
        while not all('ripf_recorder' in {info.node_name for info in
                                          node.get_subscriptions_info_by_topic(topic)}
                      for topic in topics):
            self.check_alive()
            if time.monotonic() > deadline:
                raise DemoError(f'the recorder did not subscribe to {", ".join(topics)} '
                                f'within 60 s: see the logs in {self.out}')
            executor.spin_once(timeout_sec=0.05)
        self.log(f'recorder subscribed to {", ".join(topics)}; starting the planner')

    def matched(self, node: Node) -> bool:
        """
        Tell whether the nodes are connected.

        True once planner, sim and recorder have subscribed where REQUIRED_SUBSCRIPTIONS say (the
        planner on ``odom``, and ``amcl_pose``, instead of ``pose`` with another pose_source)
        and the simulated robot's pose is on the graph.
        """
        required = dict(REQUIRED_SUBSCRIPTIONS)
        if self.pose_source != 'pose':      # the planner's pose from odom (and amcl_pose)
            required['/pose'] = ('ripf_recorder',)
            required['/odom'] = ('ripf_planner', 'ripf_recorder')
        if self.pose_source == 'amcl':
            required['/amcl_pose'] = ('ripf_planner', 'ripf_recorder')
        if self.planner_overrides.get('use_scan'):
            required['/scan'] = ('ripf_planner', 'ripf_recorder')
        if self.obstacles == 'scan':
            required['/obstacles'] = ('ripf_recorder',)
        recorded = self.recorded_topics()
        for topic, nodes in required.items():
            if topic not in recorded:
                nodes = tuple(n for n in nodes if n != 'ripf_recorder')
            names = {info.node_name for info in node.get_subscriptions_info_by_topic(topic)}
            if not set(nodes) <= names:
                return False
        return bool(node.get_publishers_info_by_topic('/pose'))

    def check_alive(self) -> None:
        """Raise when a node process has died."""
        for name, process in self.processes.items():
            if process.poll() is not None:
                raise DemoError(f'{name} exited with code {process.returncode}: see '
                                f'{self.out / (name + ".log")}')

    def stop_all(self) -> Dict[str, int]:
        """Stop the planner, then the sim, then the recorder with SIGINT; wait for each."""
        codes = {}
        for name in ('planner_node', 'sim_robot_node', 'recorder_node'):
            process = self.processes.get(name)
            if process is None:
                continue
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
            try:
                codes[name] = process.wait(timeout=STOP_TIMEOUT)
            except subprocess.TimeoutExpired:
                process.kill()
                codes[name] = process.wait()
        return codes


def sim_now(node: Node) -> float:
    """Return the demo node's ROS time [s]: the latest /clock (0 before the first one)."""
    return node.get_clock().now().nanoseconds * 1e-9


def recorded_path(bag: Path) -> Tuple[float, Optional[Tuple[float, float]]]:
    """Return the recorded ``/pose`` trajectory's length [m] and its last (x, y) [m] (0, None)."""
    points = recorded_trajectory(bag)
    if len(points) == 0:
        return 0.0, None
    length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
    return length, (float(points[-1][0]), float(points[-1][1]))

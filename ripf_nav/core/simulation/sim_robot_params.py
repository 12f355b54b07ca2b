"""
Parameter schema of the simulated robot (node ``ripf_sim_robot``).

One frozen dataclass, :class:`SimParams`, with the description, unit and range of every
parameter (see :mod:`ripf_nav.core.schema`); the node declares its ROS parameters from it
with descriptors and ranges, and ``__post_init__`` refuses bad values with a
:class:`~ripf_nav.core.schema.ParameterError` naming the parameter.  Names and defaults are
those ``sim_robot_node`` has always had.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

import numpy as np

from ripf_nav.core.control.controller import CONTROLLER_MODES
from ripf_nav.core.schema import parameter, validate_fields
from ripf_nav.core.simulation.lidar import LIDAR_MODELS, LidarParams
from ripf_nav.core.simulation.mocap import MocapParams
from ripf_nav.core.simulation.odometry import AmclParams, WheelOdometryParams

#: Seeds are stored in ROS integer parameters and fed to numpy's SeedSequence.
MAX_SEED = 2**63 - 1
#: [m] radius of the circle another simulated robot presents to a LiDAR (the Burger's
#: footprint, the planner's default ``robot_radius``)
ROBOT_RADIUS = 0.105


@dataclass(frozen=True)
class SimParams:
    """The simulated Burger: tick rate, mocap model, clock, scenario and frames."""

    scenario: str = parameter('fixed_local_minima', 'Shipped scenario name or path: start pose, '
                              'goal and obstacles', runtime=False)
    mocap_rate: float = parameter(100.0, 'Motion-capture rate = simulation tick rate', 'Hz',
                                  1.0, 2000.0, runtime=False)
    command_timeout: float = parameter(0.5, 'Stop (zero command) when no cmd_vel for this long',
                                       's', 0.0, 3600.0, runtime=False)
    pose_noise: Tuple[float, ...] = parameter((0.0, 0.0), 'Std of the position and yaw noise on '
                                              'pose (Gaussian, per axis)', 'm, rad', 0.0, 10.0,
                                              length=(2,), runtime=False)
    pose_latency: float = parameter(0.0, 'Delay between the simulated instant and the pose '
                                    'message', 's', 0.0, 10.0, runtime=False)
    dropout_start: float = parameter(-1.0, 'Simulated time at which poses stop (negative: '
                                     'never)', 's', -1e9, 1e9, runtime=False)
    dropout_duration: float = parameter(0.0, 'Length of the pose dropout', 's', 0.0, 1e9,
                                        runtime=False)
    publish_clock: bool = parameter(False, 'Publish /clock and run on simulated time',
                                    runtime=False)
    sim_speed: float = parameter(1.0, 'Simulated seconds per wall second with publish_clock',
                                 '', 0.01, 1000.0, runtime=False)
    seed: int = parameter(0, 'Seed of the pose noise and of the random disturbance (two '
                          'independent streams spawned from it)', '', 0, MAX_SEED,
                          integer=True, runtime=False)
    frame_id: str = parameter('world', 'Frame of pose (the truth) and, unless scenario_frame '
                              'says otherwise, of amcl_pose, obstacles and goal (odom is in '
                              'frame odom)', runtime=False)
    enable_stamped_cmd_vel: bool = parameter(False, 'Subscribe TwistStamped instead of Twist on '
                                             'cmd_vel', runtime=False)
    controller_mode: str = parameter('adaptive', 'Tracking controller: adaptive (22)-(25), fixed '
                                     'or oracle', choices=CONTROLLER_MODES, runtime=False)
    offset: Tuple[float, ...] = parameter((0.0, 0.0), 'Shift of the scenario (start, goal and '
                                          'obstacles) in the world frame, e.g. to run several '
                                          'robots side by side', 'm', -1e6, 1e6, length=(2,),
                                          runtime=False)
    publish_goal: bool = parameter(False, "Publish the scenario's goal on goal_pose (reliable, "
                                   'volatile) each time a new subscriber matches',
                                   runtime=False)

    publish_scan: bool = parameter(True, 'Publish a simulated LiDAR scan on scan (360 degrees, '
                                   'ray-cast against the obstacles, walls and other robots at '
                                   "each beam's time)", runtime=False)
    lidar_model: str = parameter('lds-01', 'Simulated LiDAR: lds-01 (5 Hz, 360 beams, '
                                 '0.12-3.5 m, +inf beyond range) or lds-02 (varying beam count, '
                                 'NaN bins, range_max field 100)', choices=LIDAR_MODELS,
                                 runtime=False)
    scan_frame_id: str = parameter('base_scan', 'Frame of the scan (tb3_0/base_scan for a '
                                   'namespaced robot)', runtime=False)
    scan_offset: Tuple[float, ...] = parameter((-0.032, 0.0, 0.0), 'x, y, yaw of the LiDAR '
                                               'frame in the axle frame (Burger base_scan)',
                                               'm, m, rad', -100.0, 100.0, length=(3,),
                                               runtime=False)

    odom_drift: float = parameter(0.0, "Wheel odometry on odom: std of each wheel's relative "
                                  'travel error over 1 m, a seeded scale error plus as much '
                                  'slip (0: exact; 0.001, a guess, gives the 1-2 % of distance '
                                  'often quoted for a hard floor over 2-5 m)', '', 0.0, 0.5,
                                  runtime=False)
    publish_amcl_pose: bool = parameter(False, 'Publish amcl_pose as nav2_amcl does: at start-up, '
                                        'then at a LiDAR turn after 0.25 m (in x or y) or '
                                        '0.2 rad of odometry motion; reliable, transient local',
                                        runtime=False)
    amcl_noise: Tuple[float, ...] = parameter((0.05, 0.03), 'Std of the position (per axis) and '
                                              'yaw error of amcl_pose, also its covariance',
                                              'm, rad', 0.0, 10.0, length=(2,), runtime=False)
    scenario_frame: str = parameter('', "Frame of the scenario's obstacles and goal "
                                    '(obstacles, goal_pose) and of amcl_pose. Empty: frame_id. '
                                    "odom: the wheel odometry's frame, the scenario placed once "
                                    'by the start pose (where odometry sees it at the start; '
                                    'odom_drift then slides it against the true one, as known '
                                    'obstacles on a real floor). Another name: the true world '
                                    'under that name (map, as AMCL stamps it)', runtime=False)

    def __post_init__(self) -> None:
        validate_fields(self)

    @property
    def published_frame(self) -> str:
        """Return the frame of obstacles, goal_pose and amcl_pose: scenario_frame or frame_id."""
        return self.scenario_frame or self.frame_id

    @property
    def wheel_odometry(self) -> WheelOdometryParams:
        """Return the wheel odometry's part of the parameters (the Burger's wheels)."""
        return WheelOdometryParams(drift=self.odom_drift)

    @property
    def amcl(self) -> AmclParams:
        """Return the AMCL-like publisher's part of the parameters (nav2_amcl's thresholds)."""
        return AmclParams(noise_xy=self.amcl_noise[0], noise_yaw=self.amcl_noise[1])

    @property
    def lidar(self) -> LidarParams:
        """Return the simulated LiDAR's part of the parameters."""
        return LidarParams(model=self.lidar_model, scan_offset=self.scan_offset)

    @property
    def mocap(self) -> MocapParams:
        """Return the motion-capture model's part of the parameters."""
        return MocapParams(noise_xy=self.pose_noise[0], noise_yaw=self.pose_noise[1],
                           latency=self.pose_latency, dropout_start=self.dropout_start,
                           dropout_duration=self.dropout_duration)


def sim_streams(seed: int) -> Tuple[np.random.Generator, ...]:
    """
    Independent random streams for the pose noise, the disturbance and the scan, from one seed.

    Parameters
    ----------
    seed : int
        ``SimParams.seed``.

    Returns
    -------
    (numpy.random.Generator, numpy.random.Generator, numpy.random.Generator)
        ``(noise, disturbance, scan)``: children 0, 1 and 2 of ``SeedSequence(seed)``, so no
        stream repeats another's draws and adding draws to one leaves the others unchanged
        (children 0 and 1 are those ``spawn(2)`` gave before the scan existed).

    """
    noise, disturbance, scan = np.random.SeedSequence(seed).spawn(3)
    return (np.random.default_rng(noise), np.random.default_rng(disturbance),
            np.random.default_rng(scan))


def odometry_streams(seed: int) -> Tuple[np.random.Generator, np.random.Generator]:
    """
    Random streams of the wheel odometry and of the AMCL-like poses, from the sim's seed.

    Parameters
    ----------
    seed : int
        ``SimParams.seed``.

    Returns
    -------
    (numpy.random.Generator, numpy.random.Generator)
        ``(odometry, amcl)``: children 3 and 4 of ``SeedSequence(seed)``, independent of
        :func:`sim_streams`' three (children 0-2), which they leave as they were.

    """
    odometry, amcl = np.random.SeedSequence(seed).spawn(5)[3:]
    return np.random.default_rng(odometry), np.random.default_rng(amcl)

"""
Parameter schemas of the planner and of the offline simulations.

Names, defaults and meanings follow ``INTERFACES.md``; defaults are ``config/planner.yaml``
(the paper's Table 3, fixed local-minima map) and SPEC.md sections 5 and 9 where the paper is
silent ([OURS] choices).

The module is over 400 lines because the planner's schema is one flat dataclass (the node
declares every field as a ROS parameter) and the safety filter's, the stopping model's and the
scan thresholds' schemas it declares from live here too, so params imports no room.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import math
from typing import Any, Optional, Tuple

from ripf_nav.core.schema import field_map, parameter, ParameterError, validate_fields

METHODS = ('tapf', 'rt-apf', 'ri-apf', 'i-apf', 'ri-apf-plus')
SIGMA_KINDS = ('fixed_map', 'random_map', 'random_map_alt')
DISTANCE_MODES = ('center', 'surface')
ROTATION_TRIGGERS = ('in_range', 'stalled')
MOTION_MODELS = ('point', 'unicycle', 'dynamics')
MOVING_OBSTACLE_MODES = ('static', 'predict')
SCAN_TRACKERS = ('difference', 'kalman')
STUCK_ACTIONS = ('report', 'stop')
POSE_SOURCES = ('pose', 'odometry', 'amcl')


@dataclass(frozen=True)
class ScanParams:
    """Thresholds of scan to circles (measured: :mod:`ripf_nav.core.perception.scan_circles`)."""

    max_beams: int = parameter(8192, 'Scans with more beams are rejected', 'beams', 1,
                               1_000_000, integer=True)
    max_range: float = parameter(3.5, 'Readings beyond this are dropped (LDS-02 reports '
                                 'range_max 100)', 'm', 0.0, 1e4)
    group_distance: float = parameter(0.1, 'Clustering: constant part of the largest gap '
                                      'between neighbouring points of one obstacle', 'm',
                                      0.0, 10.0)
    group_proportion: float = parameter(0.05, 'Clustering: part of the largest gap that '
                                        'grows with range (gap <= group_distance + this * '
                                        'range)', 'rad', 0.0, 1.0)
    max_radius: float = parameter(0.25, 'Largest circle; wider clusters become chains', 'm',
                                  0.01, 10.0)
    min_radius: float = parameter(0.03, 'Smallest circle', 'm', 0.0, 10.0)
    min_points: int = parameter(1, 'Clusters with fewer points are dropped', 'points', 1,
                                1000, integer=True)
    pose_timeout: float = parameter(0.25, 'Largest pose extrapolation; a scan with no pose '
                                    'within this of its stamp is rejected', 's', 1e-3, 60.0)
    scan_offset: Tuple[float, ...] = parameter((-0.032, 0.0, 0.0), 'x, y, yaw of the LiDAR '
                                               'frame in the axle frame (Burger base_scan)',
                                               'm, m, rad', -100.0, 100.0, length=(3,))
    footprint_radius: float = parameter(0.105, 'Returns closer than this to the axle '
                                        'midpoint are the robot itself and dropped', 'm',
                                        0.0, 10.0)
    deskew: bool = parameter(True, 'Place each beam with the pose at its own time '
                             '(time_increment); false: every beam at the stamp')
    max_sweep_time: float = parameter(1.0, 'Scans whose beams span more time are rejected',
                                      's', 0.0, 60.0)
    max_stamp_skew: float = parameter(5.0, 'Scans stamped further than this from now are '
                                      'rejected', 's', 0.0, 1e6)

    def __post_init__(self) -> None:
        validate_fields(self)


STOPPING_MODELS = ('closed_loop', 'decel')
#: Nav2's Turtlebot3 configuration (velocity smoother and controller): the largest deceleration.
MAX_DECELERATION = 2.5


@dataclass(frozen=True)
class StoppingParams:
    """Which stopping model the safety filter assumes, and its deceleration."""

    model: str = parameter('closed_loop', 'Stopping model: closed_loop (the measured bound of '
                           'the simulated closed loop) or decel (a constant deceleration: a robot '
                           'that tracks cmd_vel)',
                           choices=STOPPING_MODELS)
    deceleration: float = parameter(MAX_DECELERATION, 'decel: the braking '
                                    'deceleration, > 0 and at most 2.5 (the Turtlebot3 value '
                                    'of Nav2)', 'm/s^2', 0.0, MAX_DECELERATION)

    def __post_init__(self) -> None:
        validate_fields(self)
        if not self.deceleration > 0.0:
            raise ParameterError(f'deceleration = {self.deceleration!r}: must be > 0 (a robot '
                                 f'that cannot brake never stops)')


@dataclass(frozen=True)
class SafetyFilterParams:
    """The passive-safety filter's assumptions about people, its yielding and its search."""

    person_max_accel: float = parameter(2.0, 'Largest acceleration of a tracked person (the '
                                        'predicted disc grows by a t^2 / 2)', 'm/s^2', 0.0,
                                        20.0)
    sigma_scale: float = parameter(2.0, 'Predicted discs grow by this many position standard '
                                   'deviations of the track', '', 0.0, 10.0)
    person_min_speed: float = parameter(0.05, 'A track at least this fast is a person: its '
                                        'disc grows with person_max_accel (slower ones are '
                                        'static, as posts and walls)', 'm/s', 0.0, 3.0)
    person_memory: float = parameter(3.0, 'A track that read as a walking person (at least '
                                     'walker_speed, 0.2 m/s) stays a person this long after, '
                                     'at any speed: one who slows to turn round, stops or '
                                     "merges with a wall's cluster may walk on; 0: speed "
                                     'alone decides', 's', 0.0, 60.0)
    max_track_speed: float = parameter(3.0, 'Track velocities above this (or not finite) are '
                                       'not believed: the track is static at its position',
                                       'm/s', 0.0, 20.0)
    intervals: int = parameter(4, 'Parts of [0, T] over which each obstacle sweeps',
                               'intervals', 1, 64, integer=True)
    bisection_steps: int = parameter(8, 'Bisection steps for the largest admissible speed',
                                     'steps', 1, 40, integer=True)
    yield_horizon: float = parameter(6.0, "Time over which a walking person's lane (sweep) is "
                                     'predicted; the robot waits outside a lane it cannot '
                                     'cross before she arrives and leaves one it stands in; '
                                     '0 = no yielding', 's', 0.0, 30.0)
    yield_margin: float = parameter(0.1, "Added to the person's and the robot's radii (and "
                                    'the track uncertainty) across the lane', 'm', 0.0, 2.0)
    yield_min_spread: float = parameter(0.1, 'A lane counts at least this much track '
                                        'uncertainty across it, whatever the track reports '
                                        '(sigma_scale sigma; the difference tracks of obstacle '
                                        'lists report none); 0: only what it reports', 'm',
                                        0.0, 2.0)
    yield_min_speed: float = parameter(0.2, 'Tracks slower than this have no lane (a person '
                                       'standing, a post with a noisy velocity)', 'm/s',
                                       0.0, 3.0)
    yield_intervals: int = parameter(12, 'Parts of [0, yield_horizon] over which a crossing '
                                     'is checked against the person', 'intervals', 1, 64,
                                     integer=True)
    yield_turn_gain: float = parameter(3.0, 'Turn rate per radian of heading error towards '
                                       "the lane's exit while leaving it", '1/s', 0.0, 100.0)
    yield_turn_limit: float = parameter(1.5, 'Leaving a lane, with people seen by the LiDAR '
                                        '(use_scan): the largest turn rate (and the rate its '
                                        'exit is timed by); a robot spinning at omega_max '
                                        'blurs her, her heading and so the exit side; 0: '
                                        'omega_max, as always with obstacle lists',
                                        'rad/s', 0.0, 100.0)
    yield_pass_bias: float = parameter(2.0, "Leaving a lane: the exit on the person's left "
                                       '(keep right when she comes head-on, overtake on her '
                                       'left) unless it takes this much longer, times |cos| '
                                       "of the angle between her motion and the robot's "
                                       'heading; 0: the quicker exit; < 0: the other side '
                                       '(left-hand traffic)', 's', -10.0, 10.0)
    yield_keep_bias: bool = parameter(True, "Leaving a lane: yield_pass_bias's weight (|cos| "
                                      'of her motion against the heading) stays the one of '
                                      'the cycle the robot began to leave it (a lane within '
                                      '60 deg of the one left in the cycle before), so the '
                                      'side cannot flip while it turns in place')
    yield_leave_nominal: bool = parameter(True, 'Leaving a lane where no speed is passive-'
                                          'safe: every person is checked with her nominal '
                                          'prediction (at rest in the lane, she is sure to '
                                          'walk into it; moving, only if someone swerves at '
                                          'it); static obstacles keep the full check')
    yield_escape: float = parameter(0.1, 'Leaving a lane where no speed is passive-safe even '
                                    'against her nominal motion: drive out of her path if '
                                    'its body gets out this long before she would reach it '
                                    '(moving away from her line, the other obstacles '
                                    'passive-safe); 0: stop there', 's', 0.0, 10.0)

    def __post_init__(self) -> None:
        validate_fields(self)


def _field_of(schema: Any, name: str, prefix: str = '') -> Any:
    """Declare a planner field for ``schema``'s ``name``: its default, unit, range, once."""
    meta = field_map(schema)[name].metadata
    return parameter(field_map(schema)[name].default, prefix + meta['description'],
                     meta['unit'], meta['low'], meta['high'], meta['choices'],
                     meta['length'], meta['runtime'], meta['integer'])


#: PlannerParams field -> the SafetyFilterParams field it sets (see :func:`safety_params`).
SAFETY_FIELDS = {'person_max_accel': 'person_max_accel', 'person_min_speed': 'person_min_speed',
                 'person_memory': 'person_memory',
                 'track_sigma_scale': 'sigma_scale', 'max_track_speed': 'max_track_speed',
                 'safety_intervals': 'intervals', 'safety_bisection_steps': 'bisection_steps',
                 'yield_horizon': 'yield_horizon', 'yield_margin': 'yield_margin',
                 'yield_min_spread': 'yield_min_spread',
                 'yield_min_speed': 'yield_min_speed', 'yield_intervals': 'yield_intervals',
                 'yield_turn_gain': 'yield_turn_gain', 'yield_turn_limit': 'yield_turn_limit',
                 'yield_pass_bias': 'yield_pass_bias',
                 'yield_keep_bias': 'yield_keep_bias',
                 'yield_leave_nominal': 'yield_leave_nominal', 'yield_escape': 'yield_escape'}
#: PlannerParams field -> the StoppingParams field it sets.
STOPPING_FIELDS = {'stopping_model': 'model', 'max_decel': 'deceleration'}

#: PlannerParams field -> the ScanParams field it sets (see :func:`scan_params`).
SCAN_THRESHOLDS = {'scan_group_distance': 'group_distance',
                   'scan_group_proportion': 'group_proportion',
                   'scan_max_radius': 'max_radius', 'scan_max_range': 'max_range'}


def _scan_threshold(name: str) -> Any:
    """Declare a planner field for ScanParams' ``name``: its default, unit and range, once."""
    source = field_map(ScanParams)[name]
    meta = source.metadata
    return parameter(source.default, f'use_scan: {meta["description"]}', meta['unit'],
                     meta['low'], meta['high'])


@dataclass(frozen=True)
class PlannerParams:
    """Everything one RI-APF control cycle needs; one schema for node, CLI and YAML."""

    method: str = parameter('ri-apf', 'Planner: tapf, rt-apf, ri-apf (paper), i-apf '
                            '(improved attraction without rotation, diagnostic) or ri-apf-plus '
                            '(ri-apf with the remedies below)', choices=METHODS)
    k_att: float = parameter(3.0, 'Attractive gain k_att, eq. (4)-(9)', '', 0.0, 1e6)
    k_rep: float = parameter(100.0, 'Repulsive gain k_rep, eq. (6)-(7)', '', 0.0, 1e9)
    d_safe: float = parameter(1.0, 'Influence range d* of an obstacle, eq. (6)', 'm', 1e-3, 1e4)
    alpha_max: float = parameter(math.pi / 12, 'Rotation saturation alpha_max, eq. (13)', 'rad',
                                 0.0, math.pi)
    sigma: str = parameter('fixed_map', 'Improved-attraction sigma(d), eq. (8)-(9): fixed_map '
                           '(l1 d^l2 + l3/d), random_map (l1 e^(-1/d) + (l2 d)^(-l3)), '
                           'random_map_alt (l1 e^(+1/d) + (l2 d)^(-l3), SPEC 3.1)',
                           choices=SIGMA_KINDS)
    sigma_lambda: Tuple[float, ...] = parameter((3.0, 1.0, 5.0), 'sigma coefficients l1, l2, l3',
                                                '', 1e-9, 1e6, length=(3,))
    distance_mode: str = parameter('center', 'Obstacle distance rho: to the centre or to the '
                                   'surface (rho = |p - c| - R)', choices=DISTANCE_MODES)
    rotation_trigger: str = parameter('in_range', 'When rotation (14)-(16) acts: in_range '
                                      '(Sec. 3.3, some rho <= d*) or stalled (Algorithm 1)',
                                      choices=ROTATION_TRIGGERS)
    stall_window: int = parameter(20, 'Stall detector window W for rotation_trigger=stalled; '
                                  'rotation then acts for W cycles', 'cycles', 2, 10000,
                                  integer=True)
    stall_distance: float = parameter(0.05, 'Stall detector: net displacement over W cycles '
                                      'below this means stalled (SPEC 4: 0.25 W step)', 'm',
                                      0.0, 1e4)
    goal_repulsion_range: float = parameter(2.0, 'ri-apf-plus goal-aware repulsion: the sum '
                                            'of (7) is scaled by min(1, d / (this d*))^n, d the '
                                            'goal distance, so it vanishes at the goal and is '
                                            "the paper's beyond this many d*; 0 = off",
                                            'd*', 0.0, 100.0)
    goal_repulsion_exponent: float = parameter(1.0, 'ri-apf-plus goal-aware repulsion: the '
                                               'exponent n of the goal-distance factor', '',
                                               0.1, 10.0)
    rotation_hysteresis: float = parameter(0.1, 'ri-apf-plus: D of (15) keeps its last sign '
                                           'while |c| (normalised cross product) is at most '
                                           "this; 0 = off (the paper's D every cycle)", '',
                                           0.0, 1.0)
    safe_step: bool = parameter(True, 'ri-apf-plus safe step: the point model steps at most, '
                                'and law (17) drives at most safe_step_time times, the free '
                                'distance along F before the robot body enters an in-range '
                                'obstacle disc plus safe_step_clearance')
    safe_step_clearance: float = parameter(0.025, 'ri-apf-plus safe step: clearance beyond '
                                           'robot_radius, as a fraction of d*', 'd*', 0.0, 1.0)
    safe_step_time: float = parameter(1.0, 'ri-apf-plus safe step: speed of (17) capped to '
                                      'free distance / this (stop within this time)', 's',
                                      1e-3, 1e3)
    k_v: float = parameter(0.05, 'Speed gain k_v of the kinematic law (17)', 's/kg', 0.0, 1e3)
    k_omega: float = parameter(3.0, 'Heading gain k_omega of the kinematic law (17)', '1/s',
                               0.0, 1e3)
    v_max: float = parameter(0.22, 'Forward speed limit (Burger: 0.22)', 'm/s', 0.0, 100.0)
    omega_max: float = parameter(2.84, 'Turn rate limit (Burger: 2.84)', 'rad/s', 0.0, 100.0)
    max_accel: Tuple[float, ...] = parameter((0.0, 0.0), 'Command slew limit (linear, angular); '
                                             '0 = off (the paper)', 'm/s^2, rad/s^2', 0.0, 1e3,
                                             length=(2,))
    goal_tolerance: float = parameter(0.05, 'Goal reached within this distance', 'm', 1e-6, 1e3)
    pose_timeout: float = parameter(0.25, 'Zero command when the pose is older than this '
                                    '(receipt time)', 's', 1e-3, 60.0)
    pose_restart_threshold: float = parameter(1.0, 'A pose stamp more than this before the '
                                              'last one is a restart of the pose source '
                                              '(mocap driver restart, simulator reset): '
                                              'logged, accepted, and the stamp order check '
                                              'starts over; smaller backward steps are '
                                              'dropped as out of order', 's', 1e-3, 1e9)
    robot_radius: float = parameter(0.105, 'Robot radius for collision checks and the '
                                    'clearance guard', 'm', 0.0, 10.0)
    clearance_margin: float = parameter(0.05, 'Extra margin of the clearance guard', 'm',
                                        0.0, 10.0)
    clearance_guard: bool = parameter(True, 'Scale forward speed to zero as the robot body '
                                      'closes within clearance_margin of an obstacle while '
                                      'heading towards it (turning stays allowed)')
    goal_approach_limit: bool = parameter(True, 'Near the goal, cap forward speed so that the '
                                          'tightest turn (v / omega_max) still reaches the '
                                          'goal: v <= omega_max d / (2 |sin e|), e the bearing '
                                          'of the goal off the heading (no orbiting)')
    workspace_bounds: Tuple[float, ...] = parameter((), 'xmin, xmax, ymin, ymax; goals outside '
                                                    'are rejected (empty: none)', 'm',
                                                    -1e6, 1e6, length=(0, 4))
    mocap_offset: Tuple[float, ...] = parameter((0.0, 0.0, 0.0), 'x, y, yaw of the axle '
                                                'midpoint in the tracked body frame', 'm, m, rad',
                                                -100.0, 100.0, length=(3,))
    frame_id: str = parameter('world', 'Frame of poses, goals and obstacles; others rejected',
                              runtime=False)
    # pose from odometry or AMCL (issue 19): ripf_nav.core.perception.pose_sources
    pose_source: str = parameter('pose', 'Where the pose comes from: pose (PoseStamped on pose, '
                                 'motion capture), odometry (nav_msgs/Odometry on odom; its '
                                 'frame is frame_id, e.g. odom; mocap_offset does not apply) '
                                 'or amcl (odometry corrected by amcl_pose, frame_id map)',
                                 choices=POSE_SOURCES, runtime=False)
    use_odom_velocity: bool = parameter(False, 'pose_source pose: the safety filter takes the '
                                        'measured velocity from the twist on odom (a twist '
                                        'older than pose_timeout: from the poses); odometry and '
                                        'amcl always do')
    # 0.105 m, the Burger's radius: a 1-sigma error of a body's radius puts obstacles a body
    # off; RViz's 2D Pose Estimate (std 0.5 m) is not used until AMCL has converged
    pose_max_std: float = parameter(0.1, 'amcl: an amcl_pose whose position standard deviation '
                                    '(square root of the largest eigenvalue of its x-y '
                                    'covariance) is larger is not used', 'm', 0.0, 100.0)
    # one 100 Hz step at 0.22 m/s is 2.2 mm, pose_timeout (0.25 s) at v_max 0.055 m; a
    # bringup restart jumps back to (0, 0, 0) from wherever the robot drove
    max_pose_jump: float = parameter(0.2, 'odometry and amcl: an odometry pose more than this '
                                     'from the one before has moved its origin (a bringup '
                                     'restart): odometry drops the goal, amcl the correction',
                                     'm', 1e-3, 1e3)
    enable_stamped_cmd_vel: bool = parameter(False, 'Publish TwistStamped (real Jazzy Turtlebot3 '
                                             'bringup) instead of Twist', runtime=False)
    use_scan: bool = parameter(False, 'Obstacles also from scan (sensor_msgs/LaserScan), fused '
                               'with the obstacles topic; never used to reject a goal')
    scan_offset: Tuple[float, ...] = parameter((-0.032, 0.0, 0.0), 'x, y, yaw of the LiDAR '
                                               'frame in the axle frame (Burger base_scan)',
                                               'm, m, rad', -100.0, 100.0, length=(3,))
    scan_frame_id: str = parameter('base_scan', 'Frame of the scans; others are rejected '
                                   '(tb3_0/base_scan for a namespaced robot)')
    scan_timeout: float = parameter(1.0, "A scan's obstacles are dropped this long after its "
                                    'stamp', 's', 1e-3, 60.0)
    scan_known_margin: float = parameter(0.1, 'A scan circle whose centre lies within a known '
                                         'obstacle (obstacles topic) radius plus this is that '
                                         'obstacle, already known, and dropped', 'm',
                                         0.0, 10.0)
    scan_group_distance: float = _scan_threshold('group_distance')
    scan_group_proportion: float = _scan_threshold('group_proportion')
    scan_max_radius: float = _scan_threshold('max_radius')
    scan_max_range: float = _scan_threshold('max_range')
    obstacle_tracker: str = parameter('difference', 'How the obstacles lists (named markers, '
                                      '10 Hz) are tracked: difference (filtered finite '
                                      'differences) or kalman (a constant-velocity Kalman '
                                      "filter per key; its position sigma grows a person's "
                                      'safety disc)', choices=SCAN_TRACKERS)
    scan_tracker: str = parameter('kalman', 'How scan clusters are tracked: kalman (a '
                                  'constant-velocity Kalman filter per cluster, gated '
                                  'association, each cluster timed in the sweep; its position '
                                  'sigma grows the safety discs) or difference (filtered '
                                  'finite differences of the scan-to-scan association)',
                                  choices=SCAN_TRACKERS)
    scan_track_rejoin: bool = parameter(True, 'A scan cluster near two or more confirmed '
                                        'Kalman tracks and no other cluster near them goes '
                                        'on in the nearest, the others coast (a person split '
                                        'into two tracks, seen whole again; else she '
                                        'restarts at 0 m/s every scan until they are '
                                        'deleted; scan_tracker kalman only)')
    scan_track_inherit: bool = parameter(True, 'A scan track an ambiguous association starts '
                                         "takes its nearest moving predecessor's velocity "
                                         '(else a person reads 0 m/s for two scans; '
                                         'scan_tracker difference only)')
    scan_surface_length: float = parameter(1.0, 'A scan cluster longer than this (its '
                                           "bounding box's larger side) is a surface, a wall, "
                                           'whose track has no velocity (its part in view '
                                           'slides with the robot); 0: none', 'm', 0.0, 100.0)
    scan_wall_sides: bool = parameter(True, 'Each side of a scan cluster repels: every circle '
                                      'nearer than its neighbours along the chain, not only '
                                      "the cluster's nearest (a hall's two walls and its end "
                                      'wall are one cluster: the far wall did not push and '
                                      'the rotating field flipped across the hall)')
    scan_point_length: float = parameter(0.1, 'A scan cluster shorter than this (one or two '
                                         'beams: where a wall seen at a grazing angle is '
                                         'hit, the hits slide along it as the robot moves) '
                                         'has no velocity; 0: none', 'm', 0.0, 10.0)
    scan_carry_unswept: bool = parameter(True, "Keep the previous scan's circles, moved on by "
                                         'their tracks, in the sector a sweep did not cover '
                                         '(the robot turned against the spin): a person '
                                         'there does not vanish for a scan')
    scan_watchdog: bool = parameter(True, 'With use_scan and safety_filter: no forward motion '
                                    'while the scan in use is older than scan_timeout (none '
                                    'yet, or the LiDAR gone silent); turning stays allowed')
    progress_timeout: float = parameter(10.0, 'Navigating, moved less than progress_distance '
                                        'in this long: state STUCK', 's', 1e-3, 1e6)
    progress_distance: float = parameter(0.1, 'Progress: the least distance moved in '
                                         'progress_timeout', 'm', 0.0, 1e3)
    stuck_action: str = parameter('report', 'On STUCK: report (keep driving, WARN) or stop '
                                  '(zero command, goal dropped)', choices=STUCK_ACTIONS)
    # moving obstacles (issue 11)
    moving_obstacles: str = parameter('predict', 'How moving obstacles repel: static (where '
                                      'each was last seen) or predict (from its predicted '
                                      'point of closest approach to the robot within '
                                      'prediction_horizon, both keeping their velocities; '
                                      'the same as static for obstacles that stand still)',
                                      choices=MOVING_OBSTACLE_MODES)
    prediction_horizon: float = parameter(2.0, 'moving_obstacles=predict: largest look-ahead '
                                          'of the closest approach', 's', 0.0, 60.0)
    predict_at_stamp: bool = parameter(True, 'Place moving obstacles and expire scan circles '
                                       "at the pose's stamp (false: at its receipt time, which "
                                       'differs by milliseconds between the planner and a '
                                       'recorder, so a bag cannot reproduce it)')
    # ri-apf-plus escape (issue 12)
    escape: bool = parameter(True, 'ri-apf-plus escape: once stuck (moved less than '
                             'escape_progress_distance in escape_progress_time), add the '
                             'rotated attraction turned by +-90 deg for escape_time n (n-th '
                             "escape, sides alternate); needs the caller's clock")
    escape_progress_distance: float = parameter(0.25, 'ri-apf-plus escape: progress means '
                                                'moving this many d*', 'd*', 1e-6, 100.0)
    escape_progress_time: float = parameter(0.5, 'ri-apf-plus escape: stuck after this long '
                                            'without progress, in units of d* / v_max',
                                            'd*/v_max', 1e-6, 1e4)
    escape_time: float = parameter(0.5, 'ri-apf-plus escape: the first escape lasts this '
                                   'long (the n-th n times as long), in units of d* / v_max',
                                   'd*/v_max', 1e-6, 1e4)
    safe_step_goal_relief: bool = parameter(True, 'ri-apf-plus safe step: within d* of the '
                                            'goal the clearance shrinks as d / d* (d the '
                                            'goal distance), so a goal near an obstacle '
                                            'stays reachable; the disc itself stays closed')
    # passive safety among people (issue 18): the last layer on the command
    safety_filter: bool = parameter(True, 'After the clamp, keep only commands after which the '
                                    'robot, stopping as stopping_model says, is at rest before '
                                    "touching any obstacle's predicted disc; wait outside a "
                                    "walking person's lane, leave one it stands in")
    pose_latency: float = parameter(0.02, "safety_filter: bound on a pose's age when it "
                                    'arrives (mocap pipeline and transport); assumed, not '
                                    'measured, so bag replay reproduces the filter; poses '
                                    'that arrive older are counted (diagnostics poses_late)',
                                    's', 0.0, 1.0)
    stopping_model: str = _field_of(StoppingParams, 'model', 'safety_filter: ')
    max_decel: float = _field_of(StoppingParams, 'deceleration', 'safety_filter: ')
    person_max_accel: float = _field_of(SafetyFilterParams, 'person_max_accel',
                                        'safety_filter: ')
    person_min_speed: float = _field_of(SafetyFilterParams, 'person_min_speed',
                                        'safety_filter: ')
    person_memory: float = _field_of(SafetyFilterParams, 'person_memory', 'safety_filter: ')
    track_sigma_scale: float = _field_of(SafetyFilterParams, 'sigma_scale', 'safety_filter: ')
    max_track_speed: float = _field_of(SafetyFilterParams, 'max_track_speed', 'safety_filter: ')
    safety_intervals: int = _field_of(SafetyFilterParams, 'intervals', 'safety_filter: ')
    safety_bisection_steps: int = _field_of(SafetyFilterParams, 'bisection_steps',
                                            'safety_filter: ')
    yield_horizon: float = _field_of(SafetyFilterParams, 'yield_horizon', 'safety_filter: ')
    yield_margin: float = _field_of(SafetyFilterParams, 'yield_margin', 'safety_filter: ')
    yield_min_spread: float = _field_of(SafetyFilterParams, 'yield_min_spread',
                                        'safety_filter: ')
    yield_min_speed: float = _field_of(SafetyFilterParams, 'yield_min_speed', 'safety_filter: ')
    yield_intervals: int = _field_of(SafetyFilterParams, 'yield_intervals', 'safety_filter: ')
    yield_turn_gain: float = _field_of(SafetyFilterParams, 'yield_turn_gain', 'safety_filter: ')
    yield_turn_limit: float = _field_of(SafetyFilterParams, 'yield_turn_limit',
                                        'safety_filter: ')
    yield_pass_bias: float = _field_of(SafetyFilterParams, 'yield_pass_bias', 'safety_filter: ')
    yield_keep_bias: bool = _field_of(SafetyFilterParams, 'yield_keep_bias', 'safety_filter: ')
    yield_leave_nominal: bool = _field_of(SafetyFilterParams, 'yield_leave_nominal',
                                          'safety_filter: ')
    yield_escape: float = _field_of(SafetyFilterParams, 'yield_escape', 'safety_filter: ')
    rotation_dwell: float = parameter(4.0, 'ri-apf-plus rotation dwell: D of (15), once '
                                      'chosen, is kept this long whatever the cross product '
                                      '(then rotation_hysteresis decides), in units of d* / '
                                      "v_max; 0 = off; needs the caller's clock", 'd*/v_max',
                                      0.0, 1e4)

    def __post_init__(self) -> None:
        validate_fields(self)
        if not self.max_decel > 0.0:
            raise ParameterError(f'max_decel = {self.max_decel!r}: '
                                 'must be > 0 (a robot that cannot brake never stops)')
        bounds = self.workspace_bounds
        if bounds and (bounds[0] >= bounds[1] or bounds[2] >= bounds[3]):
            raise ParameterError(f'workspace_bounds = {list(bounds)!r}: need xmin < xmax and '
                                 'ymin < ymax')

    @property
    def improved_attraction(self) -> bool:
        """Whether the method is one that uses the improved attraction (8)-(9)."""
        return self.method in ('ri-apf', 'i-apf', 'ri-apf-plus')

    @property
    def rotates(self) -> bool:
        """Whether the method is one that rotates the attraction (11)-(16)."""
        return self.method in ('rt-apf', 'ri-apf', 'ri-apf-plus')

    @property
    def plus(self) -> bool:
        """Whether the ri-apf-plus remedies act (goal repulsion, hysteresis, safe step, escape)."""
        return self.method == 'ri-apf-plus'


def scan_params(params: PlannerParams) -> ScanParams:
    """
    Return the scan-to-circles thresholds the planner's parameters define.

    The one place ScanParams is built for the planner: ``pose_timeout``, ``scan_offset`` and
    the footprint (``robot_radius``) are the planner's own, so no value has two defaults.

    Parameters
    ----------
    params
        The planner's parameters.

    Returns
    -------
    ScanParams
        Thresholds for :func:`ripf_nav.core.perception.scan_circles.scan_to_circles`.

    """
    values = {target: getattr(params, name) for name, target in SCAN_THRESHOLDS.items()}
    return dataclasses.replace(ScanParams(), pose_timeout=params.pose_timeout,
                               scan_offset=params.scan_offset,
                               footprint_radius=params.robot_radius, **values)


@dataclass(frozen=True)
class SimulationParams:
    """Offline motion models (SPEC 7 and 9): step, time step and cycle budget."""

    model: str = parameter('point', 'Offline motion model: point (fixed step along the force), '
                           'unicycle ((1) driven by (17)) or dynamics ((3) with the adaptive '
                           'controller)', choices=MOTION_MODELS)
    step: float = parameter(0.01, 'Point model: distance moved per control cycle along F/|F|',
                            'm', 1e-6, 1e3)
    dt: float = parameter(0.05, 'Unicycle and dynamics models: control period', 's', 1e-4, 10.0)
    max_cycles: int = parameter(3000, 'Control cycles before a run is a timeout', 'cycles', 1,
                                10_000_000, integer=True)

    def __post_init__(self) -> None:
        validate_fields(self)


def safety_params(params: PlannerParams, lidar: Optional[bool] = None
                  ) -> Tuple[SafetyFilterParams, StoppingParams]:
    """
    Return the safety filter's and the stopping model's parameters the planner's define.

    ``lidar``: whether people are seen by the robot's LiDAR (None: ``use_scan``).  Without it
    ``yield_turn_limit`` is 0: the limit is for the blur of a spinning LiDAR, and the
    obstacle lists' people (motion capture) have none (markers + unicycle, seed 0: walked
    into 9 -> 62 of 1800 with the limit).
    """
    values = {target: getattr(params, name) for name, target in SAFETY_FIELDS.items()}
    if not (params.use_scan if lidar is None else lidar):
        values['yield_turn_limit'] = 0.0
    return (SafetyFilterParams(**values),
            StoppingParams(**{target: getattr(params, name)
                              for name, target in STOPPING_FIELDS.items()}))

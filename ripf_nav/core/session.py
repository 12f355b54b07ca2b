"""
The planner node's logic without ROS: goal handling, pose validation, watchdog, states.

The node converts messages to numbers and calls a :class:`NavigationSession`; bag replay feeds
the recorded inputs, with their receipt times, through it: the same commands (watchdog zeros
included).  Times are seconds on the node's clock (ROS time).

Pose stamps must increase; a stamp more than ``pose_restart_threshold`` before the last one is
a restart of the pose source (counted in :attr:`NavigationSession.pose_restarts`, for the node to
log) and the order check starts over from it, as it does on a new goal, on cancel and when the
node's clock jumps (:meth:`NavigationSession.on_time_jump`).

The slew limit ``max_accel`` is applied here, not in the cycle: it starts from the command last
*returned for publication* (zeros of the watchdog, of cancel and at the goal included), with
``dt`` the time since that publication, capped at ``pose_timeout`` (a robot that was stopped
for longer starts again as if from ``pose_timeout`` ago).  The safety caps that follow it (goal
approach, clearance guard) and ``v_max`` / ``omega_max`` may brake harder than ``max_accel``;
those and stops to zero are the only faster changes.

With ``use_scan`` the session also takes scans (:meth:`NavigationSession.on_scan`): each is
turned into circles with the axle poses received so far (their header stamps, a bounded
history), circles within ``scan_known_margin`` of a known obstacle are dropped, and the rest
(with the previous scan's in a sector the sweep missed: ``scan_carry_unswept``) replace the
previous scan's until ``scan_timeout`` after the scan's stamp; then, with ``scan_watchdog``, the
safety filter allows no forward motion (state ``braking``) until a scan comes.  The cycle repels
from the nearest circle of each cluster; the clearance guard sees every circle; goals are only
checked against the known obstacles.  Progress
(:mod:`ripf_nav.core.planning.progress`) is measured on every pose while navigating: state STUCK,
and with ``stuck_action: stop`` a zero command and the goal dropped.

``pose_source`` (:mod:`ripf_nav.core.perception.pose_sources`): ``pose`` takes PoseStamped,
``odometry`` Odometry, ``amcl`` odometry corrected by ``amcl_pose`` (state POOR_LOCALIZATION,
zero once, until a correction is usable).  An odometry jump above ``max_pose_jump`` drops the
goal (``odometry``) or the correction (``amcl``).

With ``safety_filter`` (default) the clamped command passes the passive-safety filter last
(:mod:`ripf_nav.core.safety.passive_filter`), so no later step softens its braking: the robot's
speed is odometry's twist (``odometry``, ``amcl``; ``use_odom_velocity``: the newest stamped
before the pose, unless older than ``pose_timeout``, kept in :attr:`twist_taken` for the node's
``~/odom_taken``) or the pose stream's (the axle's
displacement over the last :data:`SPEED_WINDOW`, projected on the heading; ``v_max`` until the
poses span :data:`MIN_SPEED_SPAN`), the latency is ``pose_latency`` (the pose's age when it
arrives, a bound: poses that arrive older are counted in diagnostics, ``poses_late``) plus the
age of the oldest sighting of a person at the pose's stamp (:mod:`ripf_nav.core.safety.perceived`),
the control period the stamp difference to the pose before (``pose_timeout`` at most, and for
the first pose).  Only stamps enter it, so bag replay reproduces it bit for bit.  Every path
that holds zero (no goal, goal reached, stale pose, cancel, stuck stop) returns before it.

The module is over 400 lines because the states, the safety layers, the pose and scan inputs
and the progress monitor share one set of attributes, which :meth:`NavigationSession.checkpoint`
copies whole for bag replay; the math they call lives in guard, perception and progress.
"""

from __future__ import annotations

import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from ripf_nav.core.params import PlannerParams, safety_params, scan_params
from ripf_nav.core.perception.kalman_scan import sweep_timing
from ripf_nav.core.perception.obstacle_view import (empty_scan_tracks, KnownObstacles, next_scan,
                                                    obstacle_view, predict_scan_circles,
                                                    update_known)
from ripf_nav.core.perception.pose_checks import (AmclPoseMessage, axle_pose, check_pose,
                                                  OdometryMessage, OdometrySample, Pose2D)
from ripf_nav.core.perception.pose_sources import (
    amcl_message, odometry_message, odometry_step, pose_stream_speed, pose_twist, PoseInputs,
    reexpress, remember_pose, remember_speed_pose, stamp_order)
from ripf_nav.core.perception.scan_circles import nearest_in_cluster, Scan, scan_to_circles
from ripf_nav.core.planning.batched_kernel import CycleResult, initial_state
from ripf_nav.core.planning.progress import Progress, start_progress, update_progress
from ripf_nav.core.planning.scalar_kernel import _limit_slew as limit_slew_floats, FastCycle
from ripf_nav.core.safety.filter_scalar_kernel import SafetyFilter
from ripf_nav.core.safety.guard import clearance_guard, goal_approach_limit
from ripf_nav.core.safety.passive_filter import NOT_LEAVING, SAFETY_STATES
from ripf_nav.core.safety.perceived import perceived_obstacles

IDLE, NAVIGATING, GOAL_REACHED = 'IDLE', 'NAVIGATING', 'GOAL_REACHED'
STALE_POSE, INVALID_INPUT, GOAL_REJECTED = 'STALE_POSE', 'INVALID_INPUT', 'GOAL_REJECTED'
STUCK, POOR_LOCALIZATION = 'STUCK', 'POOR_LOCALIZATION'
#: Kinds of rejected scan, each counted in diagnostics as ``scan_rejected_<kind>``.
SCAN_REJECTION_KINDS = ('frame', 'pose', 'stamp', 'fields')
#: Pose history kept for placing scans: poses this much older than the newest are dropped [s]
POSE_HISTORY_SECONDS = 2.0
#: ... and at most this many (a 1 kHz source for 2 s)
POSE_HISTORY_LENGTH = 2048
ZERO = (0.0, 0.0)
#: Command stamps hold whole nanoseconds of a float time: two stamps may be up to this much
#: closer than the two times they round [s]; the slew limit leaves it out of its dt.
STAMP_RESOLUTION = 1e-9
#: The safety filter's speed: the axle's displacement over the poses of this long [s] ...
SPEED_WINDOW = 0.2
#: ... once they span at least this long [s] (before: v_max, as fast as the robot may go)
MIN_SPEED_SPAN = 0.05


class NavigationSession:
    """
    State machine of one planner, its states as INTERFACES.md defines them.

    IDLE -> NAVIGATING -> GOAL_REACHED, with STALE_POSE, INVALID_INPUT, GOAL_REJECTED, STUCK.
    Methods return the command to publish, ``(v, omega)``, or None when nothing is due.
    """

    def __init__(self, params: PlannerParams) -> None:
        self.params = params
        self.state = POOR_LOCALIZATION if params.pose_source == 'amcl' else IDLE
        self.reason = 'no amcl_pose yet' if params.pose_source == 'amcl' else ''
        self.goal: Optional[Tuple[float, float]] = None
        self.centres, self.radii = np.zeros((0, 2)), np.zeros(0)
        self.known = KnownObstacles()             # the same, with tracks and chains
        self.track_events: Tuple[str, ...] = ()    # of the last obstacles list or scan
        self.last_pose: Optional[Pose2D] = None
        self.last_pose_receipt: Optional[float] = None
        self.last_stamp: Optional[float] = None   # the next pose must be later; None: any
        self.pose_restarts, self.pose_restart_note = 0, ''   # restarts seen; the last, for logs
        self.last_cycle: Optional[CycleResult] = None
        self.last_command: Tuple[float, float] = ZERO   # last returned for publication
        self.last_command_time: Optional[float] = None
        self.planner_state = initial_state(params)
        self.guard_active = False
        self.cycle = FastCycle()   # plan_cycle's results for one robot, cheaper (BENCHMARKS.md)
        self.progress: Optional[Progress] = None   # None: starts at the next pose
        self.scan_settings, self.safety_settings = scan_params(params), safety_params(params)
        self.pose_times: Tuple[float, ...] = ()    # axle poses by header stamp, for scans
        self.pose_history: Tuple[Tuple[float, float, float], ...] = ()
        self.scan_centres, self.scan_radii = np.zeros((0, 2)), np.zeros(0)
        self.scan_cluster = np.zeros(0, np.int64)
        self.scan_stamp: Optional[float] = None    # of the scan whose circles are kept
        self.scan_seen_at = 0.0                    # its mid-sweep time: the clusters' tracks
        self.scan_tracks = empty_scan_tracks(params)
        self.scan_keys: Tuple[str, ...] = ()       # the track of each kept scan circle
        self.scan_rejections: Dict[str, int] = dict.fromkeys(SCAN_REJECTION_KINDS, 0)
        self.passive_filter = SafetyFilter()       # keeps the obstacles prepared (no results)
        self.safety_state, self.safety_limited_v = SAFETY_STATES[0], 0.0   # the last command's
        self.leaving_lane = NOT_LEAVING  # the lane the filter leaves, its bias weight (or none)
        self.safety_view = None   # (Obstacles, latency) the filter last checked, for ~/markers
        self.poses_late = 0       # poses received more than pose_latency after their stamp
        self.speed_poses: Tuple[tuple, ...] = ()   # (stamp, x, y) of the axle, SPEED_WINDOW
        self.pose_inputs = PoseInputs()            # odometry and amcl_pose (pose_sources)
        self.measured_from = ''                    # the filter's last measured speed: odom, poses
        self.twist_taken: Optional[tuple] = None   # (pose stamp, its twist or None)

    # ------------------------------------------------------------------ inputs

    def update_params(self, params: PlannerParams) -> None:
        """Use new parameters from the next cycle on (the planner state restarts)."""
        self.params = params
        self.planner_state = initial_state(params)
        self.scan_settings, self.safety_settings = scan_params(params), safety_params(params)

    def set_obstacles(self, centres: np.ndarray, radii: np.ndarray,
                      keys: Optional[Sequence[str]] = None,
                      stamps: Optional[np.ndarray] = None) -> Optional[str]:
        """
        Replace the obstacle list; returns a rejection reason or None.

        ``keys`` (marker ``ns/id``) and ``stamps`` (header stamps) track the obstacles
        (:mod:`ripf_nav.core.perception.obstacle_view`); the tracks' events are left in
        :attr:`track_events` for the node to log.
        """
        centres = np.asarray(centres, float).reshape(-1, 2)
        radii = np.asarray(radii, float).reshape(-1)
        if not (np.all(np.isfinite(centres)) and np.all(np.isfinite(radii))):
            return 'obstacles: non-finite centre or radius'
        if np.any(radii <= 0.0):
            return f'obstacles: radius {float(radii[radii <= 0.0][0])!r} must be > 0'
        try:
            self.known, self.track_events = update_known(self.known, centres, radii, keys,
                                                         stamps, self.params)
        except ValueError as error:
            return f'obstacles: {error}'
        self.centres, self.radii = centres, radii
        return None

    def set_goal(self, x: float, y: float, frame_id: str, now: float) -> Optional[str]:
        """Accept a goal or return why it is rejected (state GOAL_REJECTED)."""
        params = self.params
        reason = None
        if frame_id != params.frame_id:
            reason = f'goal frame {frame_id!r} is not {params.frame_id!r}' + (
                '' if params.pose_source == 'pose' else
                f' (frame_id, the frame of pose_source {params.pose_source})')
        elif not (math.isfinite(x) and math.isfinite(y)):
            reason = f'goal ({x}, {y}) is not finite'
        elif params.workspace_bounds and not (
                params.workspace_bounds[0] <= x <= params.workspace_bounds[1]
                and params.workspace_bounds[2] <= y <= params.workspace_bounds[3]):
            reason = f'goal ({x:.3f}, {y:.3f}) is outside workspace_bounds ' \
                     f'{list(params.workspace_bounds)}'
        elif len(self.radii):
            inside = np.linalg.norm(self.centres - [x, y], axis=-1) <= self.radii
            if inside.any():
                index = int(np.argmax(inside))
                reason = (f'goal ({x:.3f}, {y:.3f}) is inside obstacle {index} at '
                          f'({self.centres[index, 0]:.3f}, {self.centres[index, 1]:.3f})')
        if reason is not None:
            self._enter(GOAL_REJECTED, reason)
            return reason
        self.goal = (float(x), float(y))
        self.planner_state = initial_state(params)
        self.last_stamp = None
        self.progress = None
        poor = params.pose_source == 'amcl' and self.pose_inputs.source.correction is None
        self._enter(*((POOR_LOCALIZATION, 'goal kept; no usable amcl_pose') if poor else
                      (NAVIGATING, '')))
        return None

    def cancel(self, now: Optional[float] = None) -> Tuple[float, float]:
        """Drop the goal; return the zero to publish at ``now`` [s] (None: slew dt capped)."""
        self.goal = None
        self.last_stamp = None
        self._enter(IDLE, 'cancelled')
        return self._publish(ZERO, now)

    def on_time_jump(self, now: float) -> None:
        """
        Restart the pose age, the slew limit's ``dt`` and the stamp check from ``now`` [s].

        Called when the node's clock jumped (backwards, or ROS time switched on or off).
        """
        if self.last_pose_receipt is not None:
            self.last_pose_receipt = now
        if self.last_command_time is not None:
            self.last_command_time = now
        self.last_stamp = None
        self.progress = None

    def on_pose(self, body: Pose2D, frame_id: str, now: float
                ) -> Tuple[Optional[Tuple[float, float]], Optional[str]]:
        """Handle a pose received at ``now``: ``(command, rejection)``; only with ``pose``."""
        params = self.params
        self.twist_taken = None
        if params.pose_source != 'pose':
            return None, None
        rejection = check_pose(body, frame_id, params.frame_id)
        if rejection is not None:
            if self.goal is None:
                self._enter(INVALID_INPUT, rejection)
            return None, rejection
        rejection = self._check_order(body.stamp)
        if rejection is not None:
            return None, rejection
        twist = (pose_twist(self.pose_inputs, body.stamp, params.pose_timeout)
                 if params.use_odom_velocity else None)
        self.twist_taken = (body.stamp, twist) if params.use_odom_velocity else None
        return self._take_pose(body, axle_pose(body, params.mocap_offset), now,
                               None if twist is None else twist[1]), None

    def on_odometry(self, msg: OdometryMessage, now: float
                    ) -> Tuple[Optional[Tuple[float, float]], Optional[Tuple[str, str]]]:
        """
        Handle an odometry received at ``now``: ``(command, (kind, reason) of a rejection)``.

        With ``pose_source`` odometry or amcl it is the pose, its twist the measured speed;
        with ``pose`` and ``use_odom_velocity`` its twist is kept; else ignored.
        """
        params = self.params
        driving = params.pose_source != 'pose'
        if not (driving or params.use_odom_velocity):
            return None, None
        self.pose_inputs, sample, rejection = odometry_message(self.pose_inputs, msg, params)
        if rejection is None and driving:
            order = self._check_order(sample.stamp)
            if order is not None:
                self.pose_inputs = self.pose_inputs.counted('odom', 'stamp')
                return None, ('stamp', order)
        if rejection is not None:
            if driving and self.goal is None:
                self._enter(INVALID_INPUT, rejection[1])
            return None, rejection
        return (self._take_odometry(sample, now) if driving else None), None

    def on_amcl_pose(self, msg: AmclPoseMessage, now: float) -> Optional[Tuple[str, str]]:
        """Take one amcl_pose (judged by its stamp): None, or ``(kind, reason)`` (counted)."""
        if self.params.pose_source != 'amcl':
            return None
        before = self.pose_inputs.relocalisations
        self.pose_inputs, rejection, change = amcl_message(self.pose_inputs, msg, self.params)
        self._relocalised(change, before)
        return rejection

    def _take_odometry(self, sample: OdometrySample, now: float
                       ) -> Optional[Tuple[float, float]]:
        """Run the cycle on one checked odometry in order (pose_source odometry or amcl)."""
        before = self.pose_inputs.relocalisations
        self.pose_inputs, step = odometry_step(self.pose_inputs, sample, self.params,
                                               self.goal is not None)
        self._relocalised(step.correction_change, before)
        dropped = (step.jump is not None and self.params.pose_source == 'odometry'
                   and self.goal is not None)
        if step.jump is not None:                  # poses kept in the old origin go
            self.speed_poses, self.pose_times, self.pose_history, self.progress = (), (), (), None
        if dropped:                                # the goal names another place now
            self.goal = None
            self._enter(IDLE, 'goal dropped: the odometry origin moved (max_pose_jump)')
        if step.pose is None:                      # amcl without a usable correction
            self.last_pose_receipt, self.last_stamp = now, sample.stamp   # alive: not stale
            if self.state == POOR_LOCALIZATION:
                return None
            held = self.goal is not None and self.state != STALE_POSE
            self._enter(POOR_LOCALIZATION, 'no usable amcl_pose' if step.jump is None else
                        'correction dropped: the odometry origin moved (max_pose_jump)')
            return self._publish(ZERO, now) if held else None
        if self.state == POOR_LOCALIZATION:
            self._enter(NAVIGATING if self.goal is not None else IDLE, 'localised')
            self.progress = None
        command = self._take_pose(Pose2D(*step.pose, sample.stamp), step.pose, now, sample.v)
        return self._publish(ZERO, now) if dropped else command

    def _check_order(self, stamp: float) -> Optional[str]:
        """Return why a pose stamped ``stamp`` is out of order, or None (a restart: noted)."""
        problem, restart = stamp_order(self.last_stamp, stamp, self.params.pose_restart_threshold)
        if restart is not None:
            self.pose_restarts, self.pose_restart_note = self.pose_restarts + 1, restart
        return problem

    def _take_pose(self, body: Pose2D, pose: Tuple[float, float, float], now: float,
                   measured: Optional[float]) -> Optional[Tuple[float, float]]:
        """Run the cycle on a pose in order (``pose``: the axle's; ``measured`` None: poses')."""
        params = self.params
        previous_stamp = self.last_stamp
        self.last_pose, self.last_stamp, self.last_pose_receipt = body, body.stamp, now
        x, y, yaw = pose
        if params.use_scan:
            self.pose_times, self.pose_history = remember_pose(
                self.pose_times, self.pose_history, body.stamp, pose, POSE_HISTORY_SECONDS,
                POSE_HISTORY_LENGTH)
        if params.safety_filter:
            self.speed_poses = remember_speed_pose(self.speed_poses, body.stamp, x, y,
                                                   SPEED_WINDOW)
        if self.goal is None:
            return None
        if self.state == STALE_POSE:
            self._enter(NAVIGATING, 'pose resumed')
            self.progress = None                  # no command while stale: measure anew
        at = body.stamp if params.predict_at_stamp else now   # where moving obstacles are
        centres, radii, guard_centres, guard_radii = self._obstacles((x, y), yaw, at)
        # dt None: the cycle does not slew; the session does, from what was published; now
        # is the ri-apf-plus escape's clock (receipt time, as the progress measure's)
        self.planner_state, cycle = self.cycle(
            self.planner_state, (x, y), yaw, self.goal, centres, radii, params, now=now)
        self.last_cycle = cycle
        if bool(cycle.at_goal):
            self.goal = None
            self._enter(GOAL_REACHED, '')
            return self._publish(ZERO, now)
        if self._check_progress((x, y), now):
            self.goal = None                      # stuck_action stop
            return self._publish(ZERO, now)
        command = (float(cycle.command[0]), float(cycle.command[1]))
        if any(params.max_accel):
            command = limit_slew_floats(self.last_command, command[0], command[1],
                                        self.slew_dt(now), params.max_accel)
        command = goal_approach_limit(command, (x, y), yaw, self.goal, params)
        command, self.guard_active = clearance_guard(command, (x, y), yaw, guard_centres,
                                                     guard_radii, params)
        # the node clamps to the limits once more; clamped here, what is kept is what it sends
        command = (min(max(command[0], -params.v_max), params.v_max),
                   min(max(command[1], -params.omega_max), params.omega_max))
        if params.safety_filter:
            period = (params.pose_timeout if previous_stamp is None else
                      min(max(body.stamp - previous_stamp, 0.0), params.pose_timeout))
            if now - body.stamp > params.pose_latency:
                self.poses_late += 1
            self.measured_from = 'poses' if measured is None else 'odom'
            command = self._safety_filtered(command, (x, y, yaw), body.stamp, period, at,
                                            self.measured_speed(yaw) if measured is None
                                            else measured)
        return self._publish(command, now)

    def on_scan(self, scan: Scan, frame_id: str, now: float) -> Optional[Tuple[str, str]]:
        """
        Take one scan received at ``now`` [s]; return None or ``(kind, reason)`` of a rejection.

        ``kind`` is one of :data:`SCAN_REJECTION_KINDS` (counted in diagnostics).  A rejected
        scan leaves the previous scan's circles in use until they expire.  Ignored (None)
        without ``use_scan``.
        """
        params = self.params
        if not params.use_scan:
            return None
        if frame_id != params.scan_frame_id:
            return self._reject_scan('frame', f'scan frame {frame_id!r} is not '
                                     f'{params.scan_frame_id!r} (scan_frame_id)')
        seen = scan_to_circles(scan, np.asarray(self.pose_times, float),
                               np.asarray(self.pose_history, float).reshape(-1, 3),
                               self.scan_settings, now)
        if not seen.accepted:
            kind = ('pose' if seen.reason.startswith('no pose') else
                    'stamp' if seen.reason.startswith('stamp') else 'fields')
            return self._reject_scan(kind, seen.reason)
        centres, radii, cluster = seen.centres, seen.radii, seen.cluster
        if len(radii) and len(self.radii):
            gap = np.linalg.norm(centres[:, None, :] - self.centres[None, :, :], axis=-1)
            new = ~np.any(gap <= self.radii[None, :] + params.scan_known_margin, axis=1)
            centres, radii, cluster = centres[new], radii[new], cluster[new]
        sweep = scan.scan_time if math.isfinite(scan.scan_time) and scan.scan_time > 0 else 0.0
        seen_at = seen.stamp + 0.5 * sweep
        timing = (sweep_timing(scan, centres, radii, self.pose_times, self.pose_history,
                               self.scan_settings, seen_at)
                  if params.scan_tracker == 'kalman' else None)
        events: List[str] = []
        kept, self.scan_tracks, self.scan_keys = next_scan(
            (centres, radii, cluster), seen.unswept, self.scan_circles(now), self.scan_tracks,
            self.scan_keys, self.scan_seen_at, seen_at, params, timing, events)
        self.track_events = tuple(events)
        self.scan_centres, self.scan_radii, self.scan_cluster = kept
        self.scan_stamp, self.scan_seen_at = seen.stamp, seen_at
        return None

    def scan_circles(self, now: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        Return the scan circles in use at ``now`` [s]: centres, radii, cluster labels.

        Empty without ``use_scan`` and from ``scan_timeout`` after the scan's stamp on.
        """
        stamp = self.scan_stamp
        if (not self.params.use_scan or stamp is None
                or now - stamp > self.params.scan_timeout):
            return np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64)
        return self.scan_centres, self.scan_radii, self.scan_cluster

    def slew_dt(self, now: float) -> float:
        """
        Return the slew limit's time step at ``now`` [s].

        Seconds since the last command returned for publication less
        :data:`STAMP_RESOLUTION`, within ``[0, pose_timeout]`` (``pose_timeout`` before the
        first one), so ``max_accel`` holds between the stamps.
        """
        cap = self.params.pose_timeout
        if self.last_command_time is None:
            return cap
        return min(max(now - self.last_command_time - STAMP_RESOLUTION, 0.0), cap)

    def on_watchdog(self, now: float) -> Optional[Tuple[float, float]]:
        """
        Return a zero command when, navigating, the pose becomes older than ``pose_timeout``.

        The zero goes out once, on entering STALE_POSE (reliable QoS delivers it), so the
        command stream is a function of the inputs and of the transition times, which the
        node's diagnostics record: bag replay reproduces it exactly.
        """
        if self.goal is None or self.state == STALE_POSE:
            return None
        age = self.pose_age(now)
        if age is None or age > self.params.pose_timeout:
            self._enter(STALE_POSE, 'no pose' if age is None else f'pose age {age:.3f} s')
            return self._publish(ZERO, now)
        return None

    def shutdown(self, now: Optional[float] = None) -> Tuple[float, float]:
        """Return the last command of a node going down: zero."""
        return self._publish(ZERO, now)

    # ------------------------------------------------------------------ outputs

    def pose_age(self, now: float) -> Optional[float]:
        """Seconds since the last accepted pose was received, or None."""
        return None if self.last_pose_receipt is None else now - self.last_pose_receipt

    def diagnostics(self, now: float) -> Dict[str, object]:
        """Values of the ``ripf_planner: navigation`` status (INTERFACES.md)."""
        cycle = self.last_cycle
        age = self.pose_age(now)
        return {
            'state': self.state,
            'distance_to_goal_m': float(cycle.distance_to_goal) if cycle is not None else
            float('nan'),
            'rotation_angle_rad': float(cycle.alpha) if cycle is not None else 0.0,
            'obstacles_in_range': int(cycle.obstacles_in_range) if cycle is not None else 0,
            'pose_age_s': float('inf') if age is None else float(age),
            'guard_active': self.guard_active,
            'scan_obstacles': len(self.scan_circles(now)[1]),
            'scan_age_s': float('inf') if self.scan_stamp is None else
            float(now - self.scan_stamp),
            'tracked_obstacles': len(self.known.tracks) + len(set(self.scan_keys)),
            'safety': self.safety_state if self.params.safety_filter else 'off',
            'safety_limited_v': float(self.safety_limited_v),
            'poses_late': self.poses_late,
            **{f'scan_rejected_{kind}': n for kind, n in self.scan_rejections.items()},
            'pose_source': self.params.pose_source,
            'measured_v_from': self.measured_from,
            **self.pose_inputs.diagnostics(),
        }

    def checkpoint(self) -> dict:
        """Return the state for :meth:`restore`: bag replay tries a pose, may take it back."""
        return dict(self.__dict__)     # cheap: methods replace attributes, never mutate them

    def restore(self, checkpoint: dict) -> None:
        """Go back to a :meth:`checkpoint`."""
        self.__dict__.update(checkpoint)

    def measured_speed(self, yaw: float) -> float:
        """Return the forward speed [m/s] the pose stream shows along ``yaw`` (pose_sources)."""
        return pose_stream_speed(self.speed_poses, yaw, self.params.v_max, MIN_SPEED_SPAN)

    def _safety_filtered(self, command: Tuple[float, float], pose: Tuple[float, float, float],
                         stamp: float, period: float, at: float,
                         measured: float) -> Tuple[float, float]:
        """
        Pass the clamped command through the passive-safety filter; keep its state.

        Its times are the stamps' (the pose's, the markers', the scan's) and ``pose_latency``,
        never a receipt time, so bag replay reproduces every decision (a receipt time differs
        by milliseconds between the planner and the recorder, and the filter's decisions are
        not continuous in it): the people's ages are taken at the pose's stamp, the scan circles
        expire at ``at`` (the pose's stamp with ``predict_at_stamp``, else its receipt time).
        """
        params = self.params
        safety, stopping = self.safety_settings
        if params.scan_watchdog and params.use_scan and (   # blind: as Nav2's source_timeout
                self.scan_stamp is None or at - self.scan_stamp > params.scan_timeout):
            self.leaving_lane, self.safety_view = NOT_LEAVING, None
            self.safety_state, self.safety_limited_v = SAFETY_STATES[2], max(command[0], 0.0)
            return 0.0, float(command[1])
        centres, radii, _ = self.scan_circles(at)
        scanned = bool(len(radii))
        obstacles, age = perceived_obstacles(
            self.known, centres, radii, self.scan_keys if scanned else (), self.scan_tracks,
            self.scan_stamp if scanned else None, stamp, safety)
        latency = params.pose_latency + age
        self.safety_view = (obstacles, latency)
        result = self.passive_filter(command, pose, measured, latency, period, obstacles,
                                     params.robot_radius, (params.v_max, params.omega_max),
                                     stopping, safety, kept=self.leaving_lane)
        self.leaving_lane = result.leaving
        self.safety_state = result.state
        self.safety_limited_v = result.limited_v
        return float(result.v), float(result.omega)

    def _reject_scan(self, kind: str, reason: str) -> Tuple[str, str]:
        self.scan_rejections = {**self.scan_rejections, kind: self.scan_rejections[kind] + 1}
        return kind, reason

    def _obstacles(self, position: Tuple[float, float], yaw: float, now: float):
        """
        Return the cycle's obstacles and the clearance guard's: known plus scan circles.

        The known ones as :func:`ripf_nav.core.perception.obstacle_view.obstacle_view` places them
        (``moving_obstacles``, wall chains); the cycle takes the nearest circle of each scan
        cluster (a chain repels like one surface); the guard takes every circle.
        """
        speed = self.last_command[0]
        velocity = (speed * math.cos(yaw), speed * math.sin(yaw))
        known = obstacle_view(self.known, position, velocity, now, self.params)
        if self.scan_stamp is None or not self.params.use_scan:     # the paper's path
            return known
        centres, radii, cluster = self.scan_circles(now)
        if not len(radii):
            return known
        nearest = nearest_in_cluster(np.asarray(position, float), centres, radii, cluster,
                                     self.params.distance_mode, self.params.scan_wall_sides)
        placed, seen = predict_scan_circles(
            self.scan_tracks, [self.scan_keys[i] for i in nearest], self.scan_seen_at,
            centres[nearest], position, velocity, now, self.params)
        guard_centres, guard_radii = centres, radii
        if placed is not seen:                  # predict: the guard sees both, as offline
            guard_centres = np.concatenate([centres, seen, placed])
            guard_radii = np.concatenate([radii, radii[nearest], radii[nearest]])
        return (np.concatenate([known[0], placed]), np.concatenate([known[1], radii[nearest]]),
                np.concatenate([known[2], guard_centres]),
                np.concatenate([known[3], guard_radii]))

    def _relocalised(self, change, relocalisations: int) -> None:
        """Re-express the kept poses in a new correction; restart progress on a relocalisation."""
        if change is not None:
            self.pose_history, self.speed_poses = reexpress(change, self.pose_history,
                                                            self.speed_poses)
        if self.pose_inputs.relocalisations != relocalisations:
            self.progress = None

    def _check_progress(self, position: Tuple[float, float], now: float) -> bool:
        """Update the progress monitor; enter or leave STUCK; True when the goal must go."""
        params = self.params
        if self.progress is None:
            self.progress = start_progress(position, now)
            return False
        self.progress = update_progress(self.progress, position, now,
                                        params.progress_distance, params.progress_timeout)
        if not self.progress.stuck:
            if self.state == STUCK:
                self._enter(NAVIGATING, 'progress resumed')
            return False
        if self.state != STUCK:
            self._enter(STUCK, f'moved less than progress_distance {params.progress_distance:g}'
                        f' m in progress_timeout {params.progress_timeout:g} s')
        return params.stuck_action == 'stop'

    def _enter(self, state: str, reason: str) -> None:
        self.state, self.reason = state, reason

    def _publish(self, command: Tuple[float, float], now: Optional[float]
                 ) -> Tuple[float, float]:
        """Remember ``command`` as published at ``now`` (the slew limit's start); return it."""
        self.last_command, self.last_command_time = command, now
        return command

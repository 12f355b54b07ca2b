"""The planner node's logic without ROS: goal handling, pose validation, watchdog, states.

The planner node converts messages to numbers and calls a :class:`NavigationSession`; bag replay
feeds the recorded inputs, with their receipt times, through the same class, so both produce the
same commands (watchdog zeros included).  Times are seconds on the node's clock (ROS time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Optional, Tuple

import numpy as np

from ripf_nav.core.guard import clearance_guard, goal_approach_limit
from ripf_nav.core.params import PlannerParams
from ripf_nav.core.cycle import FastCycle
from ripf_nav.core.planner import CycleResult, initial_state

IDLE, NAVIGATING, GOAL_REACHED = 'IDLE', 'NAVIGATING', 'GOAL_REACHED'
STALE_POSE, INVALID_INPUT, GOAL_REJECTED = 'STALE_POSE', 'INVALID_INPUT', 'GOAL_REJECTED'
ZERO = (0.0, 0.0)


@dataclass(frozen=True)
class Pose2D:
    """A planar pose of the tracked body: x, y [m], yaw [rad], stamp [s] (header time)."""

    x: float
    y: float
    yaw: float
    stamp: float


def axle_pose(body: Pose2D, mocap_offset: Tuple[float, float, float]) -> Tuple[float, float,
                                                                                float]:
    """Axle midpoint from the tracked body pose: p = p_body + R(yaw) [ox, oy], yaw + oyaw."""
    ox, oy, oyaw = mocap_offset
    c, s = math.cos(body.yaw), math.sin(body.yaw)
    return body.x + c * ox - s * oy, body.y + s * ox + c * oy, body.yaw + oyaw


class NavigationSession:
    """State machine of one planner: IDLE -> NAVIGATING -> GOAL_REACHED, with STALE_POSE,
    INVALID_INPUT and GOAL_REJECTED as INTERFACES.md defines them.

    Methods return the command to publish, ``(v, omega)``, or None when nothing is due.
    """

    def __init__(self, params: PlannerParams) -> None:
        self.params = params
        self.state = IDLE
        self.reason = ''
        self.goal: Optional[Tuple[float, float]] = None
        self.centres = np.zeros((0, 2))
        self.radii = np.zeros(0)
        self.last_pose: Optional[Pose2D] = None
        self.last_pose_receipt: Optional[float] = None
        self.last_cycle: Optional[CycleResult] = None
        self.last_cycle_time: Optional[float] = None
        self.planner_state = initial_state(params)
        self.guard_active = False
        self.cycle = FastCycle()   # plan_cycle's results for one robot, ~20x cheaper

    # ------------------------------------------------------------------ inputs

    def update_params(self, params: PlannerParams) -> None:
        """Use new parameters from the next cycle on (the planner state restarts)."""
        self.params = params
        self.planner_state = initial_state(params)

    def set_obstacles(self, centres: np.ndarray, radii: np.ndarray) -> Optional[str]:
        """Replace the obstacle list; returns a rejection reason or None."""
        centres = np.asarray(centres, float).reshape(-1, 2)
        radii = np.asarray(radii, float).reshape(-1)
        if not (np.all(np.isfinite(centres)) and np.all(np.isfinite(radii))):
            return 'obstacles: non-finite centre or radius'
        if np.any(radii <= 0.0):
            return f'obstacles: radius {float(radii[radii <= 0.0][0])!r} must be > 0'
        self.centres, self.radii = centres, radii
        return None

    def set_goal(self, x: float, y: float, frame_id: str, now: float) -> Optional[str]:
        """Accept a goal or return why it is rejected (state GOAL_REJECTED)."""
        params = self.params
        reason = None
        if frame_id != params.frame_id:
            reason = f'goal frame {frame_id!r} is not {params.frame_id!r}'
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
        self._enter(NAVIGATING, '')
        return None

    def cancel(self) -> Tuple[float, float]:
        """Drop the goal; the caller publishes the returned zero command."""
        self.goal = None
        self._enter(IDLE, 'cancelled')
        return ZERO

    def on_pose(self, body: Pose2D, frame_id: str, now: float
                ) -> Tuple[Optional[Tuple[float, float]], Optional[str]]:
        """Handle one pose received at ``now``: ``(command or None, rejection or None)``."""
        params = self.params
        rejection = None
        if frame_id != params.frame_id:
            rejection = f'pose frame {frame_id!r} is not {params.frame_id!r}'
        elif not (math.isfinite(body.x) and math.isfinite(body.y) and math.isfinite(body.yaw)
                  and math.isfinite(body.stamp)):
            rejection = 'pose has a non-finite value'
        if rejection is not None:
            if self.goal is None:
                self._enter(INVALID_INPUT, rejection)
            return None, rejection
        if self.last_pose is not None and body.stamp <= self.last_pose.stamp:
            return None, (f'pose stamp {body.stamp:.6f} is not after {self.last_pose.stamp:.6f}'
                          ' (out of order, dropped)')
        self.last_pose = body
        self.last_pose_receipt = now
        if self.goal is None:
            return None, None
        if self.state == STALE_POSE:
            self._enter(NAVIGATING, 'pose resumed')
        x, y, yaw = axle_pose(body, params.mocap_offset)
        dt = None if self.last_cycle_time is None else max(now - self.last_cycle_time, 0.0)
        self.planner_state, cycle = self.cycle(
            self.planner_state, (x, y), yaw, self.goal, self.centres, self.radii, params, dt=dt)
        self.last_cycle, self.last_cycle_time = cycle, now
        if bool(cycle.at_goal):
            self.goal = None
            self._enter(GOAL_REACHED, '')
            return ZERO, None
        command = goal_approach_limit((float(cycle.command[0]), float(cycle.command[1])),
                                      (x, y), yaw, self.goal, params)
        command, self.guard_active = clearance_guard(command, (x, y), yaw, self.centres,
                                                     self.radii, params)
        if any(params.max_accel):            # the slew limit starts from what was published
            self.planner_state = self.planner_state._replace(
                previous_command=np.array(command, float))
        return command, None

    def on_watchdog(self, now: float) -> Optional[Tuple[float, float]]:
        """A zero command when, navigating, the pose becomes older than ``pose_timeout``.

        The zero goes out once, on entering STALE_POSE (reliable QoS delivers it), so the
        command stream is a function of the inputs and of the transition times, which the
        node's diagnostics record: bag replay reproduces it exactly.
        """
        if self.goal is None or self.state == STALE_POSE:
            return None
        age = self.pose_age(now)
        if age is None or age > self.params.pose_timeout:
            self._enter(STALE_POSE, 'no pose' if age is None else f'pose age {age:.3f} s')
            self.planner_state = replace_previous(self.planner_state)
            return ZERO
        return None

    def shutdown(self) -> Tuple[float, float]:
        """The last command of a node going down: zero."""
        return ZERO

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
        }

    def checkpoint(self) -> dict:
        """The session's state, for :meth:`restore` (bag replay tries a pose, then may take
        it back); cheap because every method replaces attributes instead of mutating them."""
        return dict(self.__dict__)

    def restore(self, checkpoint: dict) -> None:
        """Go back to a :meth:`checkpoint`."""
        self.__dict__.update(checkpoint)

    def _enter(self, state: str, reason: str) -> None:
        self.state, self.reason = state, reason


def replace_previous(state):
    """Planner state with a zero previous command (the robot was stopped)."""
    return state._replace(previous_command=np.zeros_like(state.previous_command))



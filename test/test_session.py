"""The planner node's logic without ROS (NavigationSession): goals, poses, watchdog, states."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from ripf_nav.core.params import PlannerParams
from ripf_nav.core.session import (axle_pose, GOAL_REACHED, GOAL_REJECTED, IDLE, INVALID_INPUT,
                                   NAVIGATING, NavigationSession, Pose2D, STALE_POSE)

OBSTACLES = (np.array([[1.0, 2.8], [1.0, 1.2], [3.0, 2.0]]), np.full(3, 0.2))


def session(**params):
    s = NavigationSession(PlannerParams(**params))
    assert s.set_obstacles(*OBSTACLES) is None
    return s


def test_goal_rejections_name_the_reason():
    s = session(workspace_bounds=(0.0, 6.0, 0.0, 4.0))
    assert 'inside obstacle 2' in s.set_goal(3.05, 2.0, 'world', 0.0)
    assert s.state == GOAL_REJECTED
    assert 'outside workspace_bounds' in s.set_goal(7.0, 2.0, 'world', 0.0)
    assert "frame 'map'" in s.set_goal(5.0, 2.0, 'map', 0.0)
    assert 'not finite' in s.set_goal(float('nan'), 2.0, 'world', 0.0)
    assert s.set_goal(5.0, 2.0, 'world', 0.0) is None and s.state == NAVIGATING


def test_bad_obstacles_are_rejected_and_the_old_list_kept():
    s = session()
    assert 'radius' in s.set_obstacles(np.array([[1.0, 1.0]]), np.array([-0.1]))
    assert 'non-finite' in s.set_obstacles(np.array([[np.inf, 1.0]]), np.array([0.1]))
    assert len(s.radii) == 3


def test_poses_drive_commands_out_of_order_dropped_and_goal_reached():
    s = session()
    s.set_goal(5.0, 2.0, 'world', 0.0)
    command, rejection = s.on_pose(Pose2D(0.0, 2.0, 0.0, 1.0), 'world', 1.0)
    assert rejection is None and command[0] == pytest.approx(0.22)
    command, rejection = s.on_pose(Pose2D(0.1, 2.0, 0.0, 0.9), 'world', 1.01)
    assert command is None and 'out of order' in rejection
    command, rejection = s.on_pose(Pose2D(0.0, 2.0, float('nan'), 1.1), 'world', 1.02)
    assert command is None and 'non-finite' in rejection
    command, _ = s.on_pose(Pose2D(4.99, 2.0, 0.0, 1.2), 'world', 1.03)
    assert command == (0.0, 0.0) and s.state == GOAL_REACHED and s.goal is None
    assert s.on_pose(Pose2D(4.0, 2.0, 0.0, 1.3), 'world', 1.04) == (None, None)


def test_watchdog_goes_stale_and_resumes():
    s = session(pose_timeout=0.25)
    s.set_goal(5.0, 2.0, 'world', 0.0)
    s.on_pose(Pose2D(0.0, 2.0, 0.0, 1.0), 'world', 1.0)
    assert s.on_watchdog(1.2) is None and s.state == NAVIGATING
    assert s.on_watchdog(1.26) == (0.0, 0.0) and s.state == STALE_POSE
    assert s.on_watchdog(1.31) is None      # one zero per stale episode
    assert s.diagnostics(1.26)['pose_age_s'] == pytest.approx(0.26)
    command, _ = s.on_pose(Pose2D(0.01, 2.0, 0.0, 1.3), 'world', 1.3)
    assert command[0] > 0.0 and s.state == NAVIGATING


def test_cancel_and_idle():
    s = session()
    assert s.on_watchdog(0.0) is None and s.state == IDLE
    s.set_goal(5.0, 2.0, 'world', 0.0)
    assert s.cancel() == (0.0, 0.0) and s.state == IDLE
    assert s.on_pose(Pose2D(0.0, 2.0, 0.0, 1.0), 'world', 1.0) == (None, None)
    assert s.on_pose(Pose2D(0.0, 2.0, 0.0, 2.0), 'map', 2.0)[1] is not None
    assert s.state == INVALID_INPUT


def test_mocap_offset_moves_the_reference_point_to_the_axle():
    x, y, yaw = axle_pose(Pose2D(1.0, 2.0, math.pi / 2, 0.0), (0.1, 0.0, 0.0))
    assert (x, y, yaw) == pytest.approx((1.0, 2.1, math.pi / 2))
    x, y, yaw = axle_pose(Pose2D(1.0, 2.0, 0.0, 0.0), (0.0, -0.05, 0.1))
    assert (x, y, yaw) == pytest.approx((1.0, 1.95, 0.1))


def test_clearance_guard_slows_towards_an_obstacle_but_not_away_or_turning():
    from ripf_nav.core.safety.guard import clearance_guard
    params = PlannerParams()        # robot_radius 0.105, clearance_margin 0.05
    centres, radii = np.array([[1.0, 0.0]]), np.array([0.2])
    # body 0.025 m inside the margin (axle 0.33 m from the centre), facing the obstacle
    (v, omega), active = clearance_guard((0.2, 0.5), (0.67, 0.0), 0.0, centres, radii, params)
    assert active and v == pytest.approx(0.2 * 0.025 / 0.05) and omega == 0.5
    (v, _), active = clearance_guard((0.2, 0.5), (0.67, 0.0), math.pi, centres, radii, params)
    assert active and v == 0.2                       # driving away: not slowed
    (v, _), active = clearance_guard((0.2, 0.0), (0.70, 0.0), 0.0, centres, radii, params)
    assert active and v == 0.0                       # body touching the surface: stop
    (v, _), active = clearance_guard((0.2, 0.0), (0.5, 0.0), 0.0, centres, radii, params)
    assert not active and v == 0.2                   # outside the margin
    off = PlannerParams(clearance_guard=False)
    assert clearance_guard((0.2, 0.0), (0.69, 0.0), 0.0, centres, radii, off) == (
        (0.2, 0.0), False)


@settings(max_examples=200, deadline=None)
@given(count=st.integers(1, 40), seed=st.integers(0, 2**32 - 1),
       heading=st.floats(-math.pi, math.pi), v=st.floats(0.0, 0.22))
def test_clearance_guard_float_loop_and_numpy_give_the_same_bits(count, seed, heading, v):
    """Few obstacles take a float loop, many take numpy; ties and all, the results are equal."""
    from ripf_nav.core.safety import guard
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-1.0, 1.0, (count, 2))
    radii = rng.uniform(0.05, 0.4, count)
    position = tuple(rng.uniform(-1.0, 1.0, 2))
    params = PlannerParams(clearance_margin=float(rng.uniform(0.0, 0.5)))
    loop_limit = guard.LOOP_MAX_OBSTACLES
    try:
        guard.LOOP_MAX_OBSTACLES = 10**6
        by_loop = guard.clearance_guard((v, 0.3), position, heading, centres, radii, params)
        guard.LOOP_MAX_OBSTACLES = 0
        by_numpy = guard.clearance_guard((v, 0.3), position, heading, centres, radii, params)
    finally:
        guard.LOOP_MAX_OBSTACLES = loop_limit
    assert by_loop == by_numpy


def test_guard_in_the_session_and_its_diagnostics():
    s = NavigationSession(PlannerParams(method='tapf', k_rep=0.0))  # nothing pushes back
    s.set_obstacles(np.array([[1.0, 2.0]]), np.array([0.2]))
    s.set_goal(5.0, 2.0, 'world', 0.0)
    command, _ = s.on_pose(Pose2D(0.67, 2.0, 0.0, 1.0), 'world', 1.0)
    assert command[0] < 0.22 * 0.6 and s.diagnostics(1.0)['guard_active'] is True
    command, _ = s.on_pose(Pose2D(0.2, 2.0, 0.0, 1.1), 'world', 1.1)
    assert command[0] == pytest.approx(0.22) and s.diagnostics(1.1)['guard_active'] is False


def drive_unicycle(session, x, y, yaw, seconds, dt=0.01):
    """Exact unicycle steps under the session's commands; returns (state, distance to goal)."""
    goal = session.goal
    for k in range(int(seconds / dt)):
        command, _ = session.on_pose(Pose2D(x, y, yaw, k * dt), 'world', k * dt)
        if session.state == GOAL_REACHED:
            break
        v, omega = command
        assert 0.0 <= v <= 0.22 and abs(omega) <= 2.84
        if omega:
            x += v / omega * (math.sin(yaw + omega * dt) - math.sin(yaw))
            y -= v / omega * (math.cos(yaw + omega * dt) - math.cos(yaw))
        else:
            x, y = x + v * dt * math.cos(yaw), y + v * dt * math.sin(yaw)
        yaw += omega * dt
    return session.state, math.hypot(goal[0] - x, goal[1] - y)


@pytest.mark.parametrize('limit', [True, False])
def test_goal_approach_limit_ends_the_orbit_around_the_goal(limit):
    """
    Check that the goal-approach limit ends the orbit of a robot next to the goal.

    A robot 0.07 m from the goal, heading across it: with v held at v_max its tightest
    circle (v_max / omega_max = 0.077 m) cannot reach the 0.05 m goal disc and it orbits for a
    minute of simulated time; with the limit it spirals in (RELIABILITY.md L3).
    """
    s = NavigationSession(PlannerParams(goal_approach_limit=limit))
    assert s.set_goal(5.0, 2.0, 'world', 0.0) is None
    state, distance = drive_unicycle(s, 5.0, 2.0 - 0.07, 0.0, seconds=60.0)
    if limit:
        assert state == GOAL_REACHED and distance <= 0.05
    else:
        assert state == NAVIGATING and distance > 0.05


@settings(max_examples=300, deadline=None)
@given(d=st.floats(0.0, 3.0), bearing=st.floats(-math.pi, math.pi),
       heading=st.floats(-math.pi, math.pi), v=st.floats(0.0, 0.22), omega=st.floats(-2.84, 2.84))
def test_goal_approach_limit_binds_only_near_the_goal_and_never_raises_speed(d, bearing, heading,
                                                                             v, omega):
    from ripf_nav.core.safety.guard import goal_approach_limit
    params = PlannerParams()
    goal = (1.0 + d * math.cos(bearing), -2.0 + d * math.sin(bearing))
    limited_v, limited_omega = goal_approach_limit((v, omega), (1.0, -2.0), heading, goal, params)
    assert limited_omega == omega and 0.0 <= limited_v <= v
    dx, dy = goal[0] - 1.0, goal[1] + 2.0               # the offset as floats hold it
    d = math.hypot(dx, dy)
    if d >= 2.0 * params.v_max / params.omega_max * (1 + 1e-12):
        assert limited_v == v                     # the paper's law (17) untouched
    if d > 0.0 and v > 0.0:
        sin_error = abs(math.cos(heading) * dy - math.sin(heading) * dx) / d
        # the cap: the tightest turn reaches the goal, and it never stops the robot short of it
        assert limited_v * 2.0 * sin_error <= params.omega_max * d * (1 + 1e-9)
        assert limited_v > 0.0 or params.omega_max * d == 0.0


def test_slew_limit_starts_from_the_published_command_after_a_safety_cap():
    """
    Ramp the command released from the goal-approach cap up from what was published.

    With max_accel, the command released from the goal-approach cap ramps up from what was
    published, not from the uncapped command the planner computed.
    """
    accel, dt = 0.5, 0.01
    s = NavigationSession(PlannerParams(max_accel=(accel, 0.0)))
    assert s.set_goal(5.0, 2.0, 'world', 0.0) is None
    command, _ = s.on_pose(Pose2D(4.0, 2.0, 0.0, 0.0), 'world', 0.0)     # far: v builds up
    for k in range(1, 60):
        command, _ = s.on_pose(Pose2D(4.0, 2.0, 0.0, k * dt), 'world', k * dt)
    assert command[0] == pytest.approx(0.22)
    capped, _ = s.on_pose(Pose2D(5.0, 1.94, 0.0, 0.6), 'world', 0.6)      # goal abeam, 6 cm
    assert capped[0] < 0.22 * 0.8
    released, _ = s.on_pose(Pose2D(4.8, 2.0, 0.0, 0.61), 'world', 0.61)   # lined up again
    assert released[0] <= capped[0] + accel * dt + 1e-12


@pytest.mark.parametrize('dwell', [0.0, 4.0])
def test_rotation_dwell_runs_on_the_session_clock(dwell):
    """
    Keep D of (15) across the O1-O2 symmetry line for rotation_dwell d* / v_max of receipt time.

    At x = 0.4 m only the nearer of O1 and O2 is within d* = 1 m just off y = 2, so c changes
    sign by far more than the margin whenever the robot crosses the line; a dwell of 4 d* /
    v_max (18.2 s) keeps the first D until it ends, and without it D follows c every pose.
    """
    s = session(method='ri-apf-plus', rotation_dwell=dwell, escape=False)
    assert s.set_goal(5.0, 2.0, 'world', 0.0) is None
    end = 1.0 + 4.0 * 1.0 / 0.22
    signs = []
    for y, now in [(2.01, 1.0), (1.99, 2.0), (2.01, 3.0), (1.99, end - 0.01), (1.99, end + 0.01)]:
        s.on_pose(Pose2D(0.4, y, 0.0, now), 'world', now)
        signs.append(math.copysign(1.0, float(s.last_cycle.alpha)))
    first = signs[0]
    if dwell:
        assert signs == [first] * 4 + [-first], signs
    else:
        assert signs == [first, -first, first, -first, -first], signs

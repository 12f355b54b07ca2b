"""
Yielding (state ``yielding``): the safety filter does not leave the robot where a person walks.

Oracles: the closed loop of the uncertain robot under the adaptive controller, the filter as
its last layer seeing the person's true position and velocity (a perfect track, sigma 0.05 m);
contact and clearance measured in the simulation (body to surface), and the person's lane from
her true path, not from the filter's sweep.  Each scenario runs twice: with yielding and with
``yield_horizon = 0`` (the passive rule alone), which must fail the same assertion, so the test
tells the two apart.  Both kernels are checked equal on every filtered command of one run.
"""

import dataclasses
import math

import numpy as np
import pytest
from ripf_nav.core.control.velocity_tracking import (initial_tracking_state, make_tracking_setup,
                                                     tracking_step)
from ripf_nav.core.params import PlannerParams, safety_params
from ripf_nav.core.safety.filter_batched_kernel import safety_filter_batch
from ripf_nav.core.safety.filter_scalar_kernel import (passive_admissible, safety_filter,
                                                       SafetyFilter)
from ripf_nav.core.safety.passive_filter import (NOT_LEAVING, Obstacles, SAFETY_STATES,
                                                 SafetyFilterParams)
from ripf_nav.core.safety.stopping import StoppingParams
from ripf_nav.core.session import NavigationSession, Pose2D

PARAMS = SafetyFilterParams()
OFF = dataclasses.replace(PARAMS, yield_horizon=0.0)
STOPPING = StoppingParams()
ROBOT, PERSON = 0.105, 0.25
LIMITS = (0.22, 2.84)
PERIOD = 0.05


def person(centre, velocity, radius=PERSON):
    return Obstacles(np.array([centre], float), np.array([radius]), np.array([velocity], float),
                     np.array([0.05]), np.array([True]))


def walker(start, velocity):
    def at(t):
        return (start[0] + velocity[0] * t, start[1] + velocity[1] * t), velocity
    return at


def towards(goal):
    """Return the planner's stand-in: full speed, turning towards ``goal`` (clipped turn rate)."""
    def command(x, y, yaw):
        error = math.atan2(goal[1] - y, goal[0] - x) - yaw
        error = math.atan2(math.sin(error), math.cos(error))
        return 0.22, max(-2.84, min(2.84, 2.0 * error))
    return command


class Unicycle:
    """The ideal robot: the command is its velocity (as test_session_safety closes the loop)."""

    def __init__(self, pose):
        self.robot = (float(pose[0]), float(pose[1]), float(pose[2]), 0.0, 0.0)

    def step(self, command, dt):
        x, y, yaw, _, _ = self.robot
        v, omega = command
        self.robot = (x + v * math.cos(yaw) * dt, y + v * math.sin(yaw) * dt, yaw + omega * dt,
                      v, omega)


def run(pose, command, walk, seconds, params, check_batched=False, ideal=False, radius=PERSON,
        log=None):
    """
    Return per 10 ms tick (t, x, y, speed, body-to-surface gap) and the filter's states.

    The uncertain robot under the adaptive controller, or with ``ideal`` the unicycle; ``log``
    (a list) receives each cycle's (filter inputs, result).
    """
    setup = make_tracking_setup(duration=seconds + 1.0)
    state = Unicycle(pose) if ideal else initial_tracking_state(setup, pose=pose)
    shield = SafetyFilter()
    samples, states, kept = [], [], NOT_LEAVING
    for k in range(int(round(seconds / PERIOD))):
        t = k * PERIOD
        x, y, yaw, v, _ = state.robot
        centre, velocity = walk(t)
        seen = person(centre, velocity, radius)
        incoming = command(x, y, yaw)
        result = shield(incoming, (x, y, yaw), v, 0.0, PERIOD, seen, ROBOT, LIMITS, STOPPING,
                        params, kept=kept)
        if check_batched:
            batch = safety_filter_batch([incoming], [(x, y, yaw)], v, 0.0, PERIOD,
                                        Obstacles(*(f[None] for f in seen)), None, ROBOT, LIMITS,
                                        STOPPING, params, kept=[kept])
            assert (result.v, result.omega, result.state, result.leaving) == (
                batch.v[0], batch.omega[0], SAFETY_STATES[batch.state[0]], tuple(batch.leaving[0]))
        kept = result.leaving
        if log is not None:
            log.append(((x, y, yaw), v, seen, result))
        assert result.v >= 0.0                     # never backwards
        states.append(result.state)
        for _ in range(5):
            if ideal:
                state.step((result.v, result.omega), PERIOD / 5)
            else:
                state, _ = tracking_step(state, (result.v, result.omega), PERIOD / 5, 10, setup)
            t += PERIOD / 5
            x, y, _, v, _ = state.robot
            centre, _ = walk(t)
            samples.append((t, x, y, v, math.hypot(x - centre[0], y - centre[1]) - radius
                            - ROBOT))
    return np.array(samples), states


@pytest.mark.parametrize('heading, speed', [(-math.pi / 2, 1.0), (0.0, 1.3)])
def test_a_robot_standing_in_a_persons_lane_leaves_it_before_she_arrives(heading, speed):
    """She walks +y along x = 0 through the robot's spot; it faces her, or across her lane."""
    start = (0.0, -7.0) if speed == 1.0 else (0.0, -8.5)
    walk = walker(start, (0.0, speed))
    arrival = -start[1] / speed                        # when she reaches the robot's start
    samples, states = run((0.0, 0.0, heading), lambda x, y, yaw: (0.0, 0.0), walk, arrival + 3.0,
                          PARAMS, check_batched=heading == 0.0)
    assert 'yielding' in states                        # the zero command became motion
    assert samples[:, 4].min() > 0.1                   # no contact, a clear margin
    # out of her path (not merely missed) by the time she comes level with it
    level = np.flatnonzero(samples[:, 0] >= arrival)[0]
    assert abs(samples[level, 1]) > PERSON + ROBOT + 0.1
    assert np.all(samples[:, 3] > -0.02)               # forward only
    # the passive rule alone leaves it standing there: she walks into it at rest
    alone, _ = run((0.0, 0.0, heading), lambda x, y, yaw: (0.0, 0.0), walk, arrival + 3.0, OFF)
    contact = np.flatnonzero(alone[:, 4] <= 0.0)
    assert contact.size and abs(alone[contact[0], 3]) < 0.02


def test_the_exit_is_the_quicker_side_straight_ahead_when_the_robot_faces_across():
    lane = person((0.0, -5.0), (0.0, 1.0))
    ahead = safety_filter((0.0, 0.0), (0.05, 0.0, 0.0), 0.0, 0.0, PERIOD, lane, ROBOT, LIMITS,
                          STOPPING, PARAMS)
    assert ahead.state == 'yielding' and ahead.v == pytest.approx(LIMITS[0])
    assert ahead.omega == pytest.approx(0.0, abs=1e-12)
    # facing along the lane, a little left of its axis: it turns left (the nearer side)
    along = safety_filter((0.0, 0.0), (-0.1, 0.0, math.pi / 2), 0.0, 0.0, PERIOD, lane, ROBOT,
                          LIMITS, STOPPING, PARAMS)
    assert along.state == 'yielding' and along.v == pytest.approx(0.0, abs=1e-12)
    assert along.omega == PARAMS.yield_turn_limit      # turning in place, towards -x
    # held by the session: nothing moves, even in a lane
    held = safety_filter((0.1, 1.0), (0.05, 0.0, 0.0), 0.0, 0.0, PERIOD, lane, ROBOT, LIMITS,
                         STOPPING, PARAMS, hold=True)
    assert held == (0.0, 0.0, 'free', 0.0, NOT_LEAVING)
    # a person standing (slower than yield_min_speed) has no lane
    standing = person((0.0, -0.5), (0.0, 0.1))
    assert safety_filter((0.0, 0.0), (0.05, 0.0, 0.0), 0.0, 0.0, PERIOD, standing, ROBOT,
                         LIMITS, STOPPING, PARAMS) == (0.0, 0.0, 'free', 0.0, NOT_LEAVING)


@pytest.mark.parametrize('limit, rate', [(1.5, 1.5), (0.5, 0.5), (0.0, 2.84), (5.0, 2.84)])
def test_leaving_a_lane_turns_no_faster_than_yield_turn_limit(limit, rate):
    # facing along her lane, turning in place towards the exit: at the limit (0: omega_max,
    # and never above it), in both kernels
    lane = person((0.0, -5.0), (0.0, 1.0))
    params = dataclasses.replace(PARAMS, yield_turn_limit=limit)
    pose = (-0.1, 0.0, math.pi / 2)
    one = safety_filter((0.0, 0.0), pose, 0.0, 0.0, PERIOD, lane, ROBOT, LIMITS, STOPPING,
                        params)
    batch = safety_filter_batch(np.zeros((1, 2)), np.array([pose]), np.zeros(1), 0.0, PERIOD,
                                Obstacles(*(a[None] for a in lane)), None, ROBOT, LIMITS,
                                STOPPING, params)
    assert one.state == 'yielding' and one.v == pytest.approx(0.0, abs=1e-12)
    assert one.omega == rate and batch.omega[0] == one.omega and batch.v[0] == one.v
    assert PARAMS.yield_turn_limit == 1.5                               # the default


def test_the_turn_limit_holds_for_people_the_lidar_sees_not_for_obstacle_lists():
    # the limit is for a spinning LiDAR's blur: with use_scan (the node) or a scan sensor
    # (offline) it applies, with obstacle lists (motion capture) the leave turns at omega_max
    assert PlannerParams().use_scan is False
    assert safety_params(PlannerParams())[0].yield_turn_limit == 0.0
    assert safety_params(PlannerParams(use_scan=True))[0].yield_turn_limit == 1.5
    assert safety_params(PlannerParams(), lidar=True)[0].yield_turn_limit == 1.5
    assert safety_params(PlannerParams(use_scan=True), lidar=False)[0].yield_turn_limit == 0.0
    assert safety_params(PlannerParams(use_scan=True, yield_turn_limit=0.7))[0] == (
        dataclasses.replace(safety_params(PlannerParams(use_scan=True))[0],
                            yield_turn_limit=0.7))


def _leave_turn(offset, bias):
    """Return the leave's turn rate for a robot heading east ``offset`` m left of her line."""
    head_on = person((3.0, 0.0), (-1.0, 0.0))        # walking west, at the robot
    params = dataclasses.replace(PARAMS, yield_pass_bias=bias)
    one = safety_filter((0.0, 0.0), (0.0, offset, 0.0), 0.0, 0.0, PERIOD, head_on, ROBOT,
                        LIMITS, STOPPING, params)
    batch = safety_filter_batch(np.zeros((1, 2)), np.array([[0.0, offset, 0.0]]), np.zeros(1),
                                0.0, PERIOD, Obstacles(*(a[None] for a in head_on)), None,
                                ROBOT, LIMITS, STOPPING, params)
    assert one.state == 'yielding' and SAFETY_STATES[int(batch.state[0])] == 'yielding'
    assert batch.omega[0] == one.omega and batch.v[0] == one.v
    return one.omega


def test_a_robot_in_the_lane_of_a_person_coming_head_on_keeps_right():
    # 0.05 m on her right (north of her line): the quicker exit is north, the robot's left
    assert _leave_turn(0.05, 0.0) > 0.0
    assert PARAMS.yield_pass_bias == 2.0 and PARAMS.yield_keep_bias   # the defaults
    # a bias of 2 s: it crosses her line to her left, the robot's right (keep right), so a
    # person who keeps right too (or turns to her right) does not walk where it went
    assert _leave_turn(0.05, 2.0) < 0.0
    # ... unless that takes longer than the bias: 0.3 m on her right costs 2 x 0.3 / 0.22 s
    assert _leave_turn(0.3, 2.0) > 0.0
    # left-hand traffic: a negative bias keeps left
    assert _leave_turn(-0.05, -2.0) > 0.0 and _leave_turn(-0.05, 0.0) < 0.0


def test_leaving_a_lane_the_pass_bias_keeps_its_weight_so_the_exit_does_not_flip():
    """
    She comes head-on (west along y = 0); the robot stands 0.18 m north of her line facing south.

    Facing across her motion the bias weighs nothing and the nearer exit, north, wins (0.36 m
    less travel outweighs its half turn).  Turning towards it, it faces more along her motion,
    the bias (2 s) grows and, recomputed each cycle, sends it south (her left): it turns back,
    flips again, and at last crosses her line to the south, 0.02 m from her.  With the weight
    kept from the cycle it began to leave (``yield_keep_bias``) it leaves north, clear.  Both
    without ``yield_escape`` (which gets the flipping robot across her line 0.22 m from her),
    and turning at up to ``omega_max``, as the case was traced (``yield_turn_limit`` 1.5
    rad/s times the half turn north at 2.1 s: south, across her line, is then the quicker).
    """
    biased = dataclasses.replace(PARAMS, yield_pass_bias=2.0, yield_escape=0.0,
                                 yield_turn_limit=0.0)
    walk = walker((5.0, 0.0), (-1.0, 0.0))
    rows = {}
    for keep in (True, False):
        params = dataclasses.replace(biased, yield_keep_bias=keep)
        samples, states = run((0.0, 0.18, -math.pi / 2), lambda x, y, yaw: (0.0, 0.0), walk, 7.0,
                              params, check_batched=keep)
        assert 'yielding' in states
        rows[keep] = samples
    kept, recomputed = rows[True], rows[False]
    assert kept[:, 2].min() > 0.0 and kept[-1, 2] > PERSON + ROBOT   # north, never across
    assert kept[:, 4].min() > 0.2
    assert recomputed[-1, 2] < -(PERSON + ROBOT) and recomputed[:, 4].min() < 0.1


@pytest.mark.parametrize('start, speed', [((0.0, -6.0), 1.0), ((0.0, -7.0), 1.3)])
def test_a_robot_approaching_a_lane_a_person_will_sweep_waits_outside(start, speed):
    """The robot heads for (2, 0) across her lane (x = 0); she walks +y through it."""
    walk = walker(start, (0.0, speed))
    passes = (-start[1] + PERSON + ROBOT) / speed       # she is past the robot's line
    samples, states = run((-0.9, 0.0, 0.0), towards((2.0, 0.0)), walk, passes + 8.0, PARAMS)
    assert 'yielding' in states
    assert samples[:, 4].min() > 0.1                    # she passes without contact
    before = samples[:, 0] < passes
    # it waited outside her lane: the sweep's half-width is the two radii, two sigma of the
    # track and the margin (rule (a) stops it short; entering and being sent back out by (b)
    # is not waiting outside)
    lane = PERSON + ROBOT + PARAMS.sigma_scale * 0.05 + PARAMS.yield_margin
    assert samples[before, 1].max() < -lane
    assert samples[-1, 1] > PERSON + ROBOT + 0.1        # and crossed her path after her
    # the passive rule alone lets it drive into her lane, where she walks into it at rest
    alone, _ = run((-0.9, 0.0, 0.0), towards((2.0, 0.0)), walk, passes + 8.0, OFF)
    contact = np.flatnonzero(alone[:, 4] <= 0.0)
    assert contact.size and abs(alone[contact[0], 3]) < 0.02


# ------------------------------------------- leaving a lane: her nominal prediction (rule (b))

def test_a_person_walking_straight_at_the_robot_from_3_m_finds_it_out_of_her_lane():
    """
    The node's session on the unicycle; she walks from 3 m at 0.8 m/s straight at it.

    She is a 10 Hz ``obstacles`` marker (r 0.2 m); it heads for a goal behind her (issue 18,
    item 3).  Checked against her worst case in (b), the leave slowed to 0 from 1.8 s (she 1.2
    m away) and she walked into the robot at rest in her lane at 3.3 s.
    """
    radius = 0.2
    session = NavigationSession(PlannerParams(method='ri-apf'))
    assert session.set_goal(4.0, 0.0, 'world', 0.0) is None
    robot = Unicycle((0.0, 0.0, 0.0))
    start, velocity = np.array([3.0, 0.0]), np.array([-0.8, 0.0])
    rows, states = [], set()
    for k in range(600):                              # 6 s of poses at 100 Hz
        t = k * 0.01
        if k % 10 == 0:
            assert session.set_obstacles((start + velocity * t)[None], [radius], ['people/0'],
                                         np.array([t])) is None
        x, y, yaw, _, _ = robot.robot
        command, rejection = session.on_pose(Pose2D(x, y, yaw, t), 'world', t)
        assert rejection is None and command is not None
        assert command[0] >= 0.0                      # forward only
        states.add(session.safety_state)
        her = start + velocity * t
        rows.append((t, x, y, command[0], math.hypot(x - her[0], y - her[1]) - radius - ROBOT))
        robot.step(command, 0.01)
    rows = np.array(rows)
    assert 'yielding' in states
    assert rows[:, 4].min() > 0.05                    # no contact, at rest or moving
    # out of her path when she comes level with it (not merely missed)
    level = np.flatnonzero(start[0] + velocity[0] * rows[:, 0] <= rows[:, 1])[0]
    assert abs(rows[level, 2]) > radius + ROBOT


def test_leaving_her_lane_the_passive_check_takes_her_nominal_motion_not_her_worst_case():
    """
    The same meeting, filter only, on the unicycle with her true track.

    It leaves her lane at speeds her worst case (``person_max_accel``) forbids and her
    nominal motion allows, and is out of her path before she arrives.  The batched kernel
    agrees on every command.
    """
    walk = walker((3.0, 0.0), (-0.8, 0.0))
    log = []
    samples, states = run((0.0, 0.0, 0.0), towards((4.0, 0.0)), walk, 6.0, PARAMS,
                          check_batched=True, ideal=True, radius=0.2, log=log)
    assert samples[:, 4].min() > 0.05                 # no contact
    level = np.flatnonzero(walk(samples[:, 0])[0][0] <= samples[:, 1])[0]
    assert abs(samples[level, 2]) > 0.2 + ROBOT      # out of her path when she is level
    worst, nominal = 0, 0
    for pose, v_m, seen, result in log:
        if result.state != 'yielding' or result.v <= 0.0:
            continue
        args = (pose, v_m, 0.0, PERIOD, seen, ROBOT, STOPPING, PARAMS)
        nominal += passive_admissible(result.v, result.omega, *args, nominal=0)
        worst += not passive_admissible(result.v, result.omega, *args)
    assert nominal == sum(r.state == 'yielding' and r.v > 0.0 for *_, r in log)
    assert worst >= 10                                # cycles her worst case would have stopped

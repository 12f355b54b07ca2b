"""
The passive-safety filter: its rule (ripf_nav.core.safety.passive_filter) and both kernels.

Oracles: the closed form of the largest admissible speed for a constant deceleration (a static
disc straight ahead); the closed loop of the uncertain robot under the adaptive controller with
the filter as its last layer, against a wall and against a person walking at it: any contact
happens with the robot at rest (passive safety), measured in the simulation, not in the filter's
own model; hypothesis for the invariants (finite, within the command and the limits, zero stays
zero).  The kernels against each other: the batched one (filter_batched_kernel) equals the
scalar one (filter_scalar_kernel) trial by trial, to the bit, on hypothesis-drawn inputs.
Yielding (state ``yielding``) is in test_yielding.py.
"""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from ripf_nav.core.control.velocity_tracking import (initial_tracking_state, make_tracking_setup,
                                                     tracking_step)
from ripf_nav.core.safety.filter_batched_kernel import safety_filter_batch, segment_distance
from ripf_nav.core.safety.filter_scalar_geometry import (segment_distance as float_distance,
                                                         stop_floats)
from ripf_nav.core.safety.filter_scalar_kernel import (passive_admissible, safety_filter,
                                                       SafetyFilter)
from ripf_nav.core.safety.passive_filter import (NOT_LEAVING, Obstacles, SAFETY_STATES,
                                                 SafetyFilterParams, sanitise_tracks)
from ripf_nav.core.safety.stopping import stopping_distance, stopping_time, StoppingParams
from ripf_nav.core.schema import ParameterError

PARAMS = SafetyFilterParams()
PASSIVE = SafetyFilterParams(yield_horizon=0.0)      # the passive rule alone
MEASURED = StoppingParams()
CONSTANT = StoppingParams(model='decel')
ROBOT = 0.105
LIMITS = (0.22, 2.84)


def person(x, y, vx, vy, radius=0.25, std=0.05):
    return Obstacles(np.array([[x, y]]), np.array([radius]), np.array([[vx, vy]]),
                     np.array([std]), np.array([True]))


def both(command, pose, measured, latency, period, obstacles, stopping=MEASURED, params=PARAMS,
         hold=False):
    """Return the scalar kernel's result, after checking that the batched kernel's equals it."""
    result = safety_filter(command, pose, measured, latency, period, obstacles, ROBOT, LIMITS,
                           stopping, params, hold)
    batch = safety_filter_batch([command], [pose], measured, latency, period,
                                Obstacles(*(np.asarray(f)[None] for f in obstacles)), None, ROBOT,
                                LIMITS, stopping, params, [hold])
    assert (result.v, result.omega, result.state, result.limited_v, result.leaving) == (
        batch.v[0], batch.omega[0], SAFETY_STATES[batch.state[0]], batch.limited_v[0],
        tuple(batch.leaving[0]))
    return result


@pytest.mark.parametrize('gap, latency, decel',
                         [(0.3, 0.1, 2.5), (0.05, 0.0, 2.5), (0.12, 0.2, 1.0), (0.02, 0.05, 0.5)])
def test_largest_admissible_speed_is_the_closed_form(gap, latency, decel):
    stopping = StoppingParams(model='decel', deceleration=decel)
    period = 0.05
    tau = latency + period
    wall = Obstacles.static([[ROBOT + gap + 0.2, 0.0]], [0.2])
    result = both((0.22, 0.0), (0.0, 0.0, 0.0), 0.0, latency, period, wall, stopping)
    # v tau + v^2 / (2 a) = gap
    expected = -decel * tau + math.sqrt((decel * tau) ** 2 + 2.0 * decel * gap)
    if expected >= 0.22:
        assert result.state == 'free' and result.v == 0.22
    else:
        assert result.state == 'slowed'
        assert expected - 0.22 / 2 ** PARAMS.bisection_steps <= result.v <= expected
        assert result.limited_v == pytest.approx(0.22 - result.v)


def test_obstacles_behind_or_beside_the_reach_do_not_slow_it():
    behind = Obstacles.static([[-0.35, 0.0], [0.0, 0.5], [0.3, -0.45]], [0.2, 0.2, 0.2])
    result = both((0.22, 0.0), (0.0, 0.0, 0.0), 0.2, 0.05, 0.05, behind)
    assert result == (0.22, 0.0, 'free', 0.0, NOT_LEAVING)
    # the same obstacles ahead of a robot turned round stop it
    turned = both((0.22, 0.0), (0.0, 0.0, math.pi), 0.2, 0.05, 0.05, behind)
    assert turned.state == 'braking' and turned.v == 0.0


def test_a_person_who_could_reach_the_stop_region_before_rest_slows_the_robot():
    far = person(4.0, -4.0, 0.0, -1.0)                  # walking away, far
    assert both((0.22, 0.3), (0.0, 0.0, 0.0), 0.2, 0.05, 0.05, far).state == 'free'
    crossing = person(0.6, -0.8, 0.0, 1.2)                 # crosses just ahead within the stop
    result = both((0.22, 0.0), (0.0, 0.0, 0.0), 0.2, 0.05, 0.05, crossing, params=PASSIVE)
    assert result.state == 'braking' and result.v == 0.0 and result.omega == 0.0


def test_unbelievable_track_velocities_become_static_with_growth():
    tracks = Obstacles(np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]), np.full(3, 0.2),
                       np.array([[math.nan, 0.0], [3.5, 0.0], [1.0, 0.0]]), np.zeros(3),
                       np.array([True, False, True]))
    clean, bad = sanitise_tracks(tracks, PARAMS)
    assert bad.tolist() == [True, True, False]
    assert np.array_equal(clean.velocities, [[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    assert clean.moving.tolist() == [True, True, True]
    # both kernels apply the rule themselves: raw and sanitised inputs give the same command
    for pose in ((0.0, 0.0, 0.0), (0.3, 0.1, 0.2), (-1.0, 0.0, 0.0)):
        assert both((0.22, 0.0), pose, 0.1, 0.05, 0.05, tracks) == both(
            (0.22, 0.0), pose, 0.1, 0.05, 0.05, clean)


def closed_loop(obstacle_at, period=0.05, seconds=6.0, command=(0.22, 0.0), stopping=MEASURED,
                params=PASSIVE):
    """
    Drive the uncertain robot through the filter; return (t, gap, speed) samples.

    ``obstacle_at(t) -> (Obstacles as the filter sees them, true centre, true radius)``;
    ``gap`` is the body-to-surface distance in the simulation.
    """
    setup = make_tracking_setup(duration=seconds + 1.0)
    state = initial_tracking_state(setup)
    shield = SafetyFilter()
    out = []
    for k in range(int(round(seconds / period))):
        t = k * period
        x, y, yaw, v, _ = state.robot
        seen, centre, radius = obstacle_at(t)
        result = shield(command, (x, y, yaw), v, 0.0, period, seen, ROBOT, LIMITS, stopping,
                        params)
        for _ in range(5):       # five 10 ms ticks of 10 sub-steps each: gaps measured often
            state, _ = tracking_step(state, (result.v, result.omega), period / 5, 10, setup)
            x, y, _, v, _ = state.robot
            t += period / 5
            _, centre, radius = obstacle_at(t)
            out.append((t, math.hypot(x - centre[0], y - centre[1]) - radius - ROBOT, v))
    return np.array(out)


def test_in_the_closed_loop_the_robot_stops_short_of_a_wall():
    wall = Obstacles.static([[1.2, 0.0]], [0.3])
    run = closed_loop(lambda t: (wall, (1.2, 0.0), 0.3))
    assert run[:, 2].max() > 0.15                       # it drove
    assert run[:, 1].min() > 0.0                        # and never touched
    assert abs(run[-1, 2]) < 0.02 and run[-1, 1] < 0.6  # it stopped, near the wall


@pytest.mark.parametrize('speed', [1.0, 2.0])
def test_in_the_closed_loop_a_person_walking_at_the_robot_meets_it_at_rest(speed):
    """The passive guarantee alone (no yielding: the robot does not step aside)."""
    def walker(t):
        centre = (4.0 - speed * t, 0.0)
        return person(*centre, -speed, 0.0), centre, 0.25
    run = closed_loop(walker, seconds=4.0)
    assert run[:, 2].max() > 0.1                        # it drove towards her first
    contact = np.flatnonzero(run[:, 1] <= 0.0)
    assert contact.size                                 # she walks on into it
    assert abs(run[contact[0], 2]) < 0.02               # passive safety: at rest by then


def test_a_robot_that_assumes_a_constant_deceleration_it_lacks_hits_the_wall():
    """Why the measured bound is the default: the simulated Burger does not brake at 2.5."""
    wall = Obstacles.static([[1.2, 0.0]], [0.3])
    run = closed_loop(lambda t: (wall, (1.2, 0.0), 0.3),
                      stopping=StoppingParams(model='decel', deceleration=2.5))
    assert run[:, 1].min() < -0.02


disc = st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(0.01, 1.0), st.floats(-4, 4),
                 st.floats(-4, 4), st.floats(0.0, 0.2), st.booleans())


def obstacles_of(discs):
    return Obstacles(np.array([d[:2] for d in discs], float).reshape(-1, 2),
                     np.array([d[2] for d in discs], float),
                     np.array([d[3:5] for d in discs], float).reshape(-1, 2),
                     np.array([d[5] for d in discs], float), np.array([d[6] for d in discs], bool))


@settings(max_examples=200, deadline=None)
@given(st.floats(-1.0, 1.0), st.floats(-4.0, 4.0), st.floats(-0.3, 0.3), st.floats(0.0, 1.0),
       st.lists(disc, max_size=6), st.sampled_from([MEASURED, CONSTANT]),
       st.sampled_from([PARAMS, PASSIVE]), st.booleans())
def test_output_is_finite_within_the_limits_and_zero_stays_zero(v, omega, measured, latency,
                                                                discs, stopping, params, hold):
    obstacles = obstacles_of(discs)
    pose = (0.0, 0.0, 0.3)
    result = safety_filter((v, omega), pose, measured, latency, 0.05, obstacles, ROBOT, LIMITS,
                           stopping, params, hold)
    assert math.isfinite(result.v) and math.isfinite(result.omega)
    assert 0.0 <= result.v <= LIMITS[0] and abs(result.omega) <= LIMITS[1]
    assert result.state in SAFETY_STATES
    if hold:
        assert result == (0.0, 0.0, 'free', 0.0, NOT_LEAVING)
        return
    if result.state != 'yielding' or params is PASSIVE:
        # outside yielding never above the command: zero stays zero
        assert result.state != 'yielding'
        assert result.v <= max(v, 0.0) and abs(result.omega) <= abs(omega)
        if v <= 0.0:
            assert result.v == 0.0
    # whatever the state, the command that leaves is admissible or a stop; leaving a lane
    # (rule (b)), admissible with the nominal motion of the person it leaves, or with every
    # walker's (yield_leave_nominal; a stored example once found the oracle without it)
    if result.v > 0.0:
        args = (result.v, result.omega, pose, measured, latency, 0.05, obstacles, ROBOT,
                stopping, params)
        nominal = list(np.flatnonzero(obstacles.moving))
        if params.yield_leave_nominal:
            nominal.append('walking')
        assert passive_admissible(*args) or (result.leaving != NOT_LEAVING and any(
            passive_admissible(*args, nominal=j) for j in nominal))


def test_non_finite_inputs_give_the_zero_command():
    wall = Obstacles.static([[1.0, 0.0]], [0.2])
    for pose, v, latency in (((math.nan, 0.0, 0.0), 0.1, 0.0), ((0.0, 0.0, 0.0), math.inf, 0.0),
                             ((0.0, 0.0, math.inf), 0.1, 0.0), ((0.0, 0.0, 0.0), 0.1, math.nan)):
        result = both((v, 1.0), pose, 0.0, latency, 0.05, wall)
        assert (result.v, result.omega, result.state) == (0.0, 0.0, 'braking')
    for field, value in (('centres', [[math.nan, 0.0]]), ('radii', [math.inf]),
                         ('position_std', [math.nan])):
        bad = wall._replace(**{field: np.asarray(value, float)})
        result = both((0.1, 1.0), (0.0, 0.0, 0.0), 0.0, 0.0, 0.05, bad)
        assert tuple(result) == (0.0, 0.0, 'braking', 0.1, NOT_LEAVING)
    # and hold wins over everything: the session's zero, not a braking state
    assert both((math.nan, 1.0), (0.0, 0.0, 0.0), 0.0, 0.0, 0.05, wall, hold=True) == (
        0.0, 0.0, 'free', 0.0, NOT_LEAVING)


def test_yield_horizon_is_a_described_bounded_parameter():
    from dataclasses import fields
    meta = {f.name: f.metadata for f in fields(SafetyFilterParams)}['yield_horizon']
    assert meta['unit'] == 's' and (meta['low'], meta['high']) == (0.0, 30.0)
    assert 'lane' in meta['description']
    with pytest.raises(ParameterError, match='yield_horizon'):
        SafetyFilterParams(yield_horizon=-1.0)


# --------------------------------------------------------------------------- kernels vs kernels

trial = st.tuples(st.floats(-0.5, 0.4), st.floats(-4.0, 4.0),                    # command
                  st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-4, 4)),  # pose
                  st.floats(-0.1, 0.3), st.floats(0.0, 0.4), st.booleans(),           # v_m, lag
                  st.lists(disc, max_size=7))
# a person whose lane holds the robot: (time to it [s], across [m], speed, heading, r, sigma)
lane = st.tuples(st.floats(0.0, 5.0), st.floats(-0.6, 0.6), st.floats(0.2, 1.6),
                 st.floats(-math.pi, math.pi), st.floats(0.05, 0.4), st.floats(0.0, 0.1))


def in_lane(pose, ahead, across, speed, heading, radius, std):
    """Return the disc (as ``disc`` draws) of a person ``ahead`` s from the pose, off by across."""
    ux, uy = speed * math.cos(heading), speed * math.sin(heading)
    return (pose[0] - ux * ahead - across * uy / speed, pose[1] - uy * ahead + across * ux / speed,
            radius, ux, uy, std, True)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(trial, st.lists(lane, max_size=2), st.booleans(),
                          st.tuples(st.floats(-math.pi, math.pi), st.floats(0.0, 1.0),
                                    st.booleans())), min_size=1,
                max_size=6),
       st.sampled_from([MEASURED, CONSTANT]),
       st.sampled_from([PARAMS, PASSIVE, SafetyFilterParams(intervals=1, yield_intervals=3,
                                                            yield_min_speed=0.0)]))
def test_the_batched_kernel_equals_the_scalar_kernel_trial_by_trial(drawn, stopping, params):
    """
    Same decisions and the same bits: both bisect identically in float64.

    Each trial may hold up to two people whose lanes hold the robot (rule (b): it leaves the
    one she reaches first, checking her with her nominal prediction), before or after the rest,
    and a lane left in the cycle before with its bias weight (``yield_keep_bias``), or none.
    """
    trials, kept = [], []
    for (*head, discs), lanes, first, (direction, weight, leaving) in drawn:
        people = [in_lane(head[2], *person) for person in lanes]
        trials.append((*head, people + discs if first else discs + people))
        kept.append((math.cos(direction), math.sin(direction), weight) if leaving
                    else NOT_LEAVING)
    width = max(len(t[6]) for t in trials) + 1          # padding, garbage in it
    size = len(trials)
    centres = np.full((size, width, 2), np.nan)
    radii = np.full((size, width), np.nan)
    velocities = np.full((size, width, 2), np.inf)
    std = np.full((size, width), -1.0)
    moving = np.ones((size, width), bool)
    valid = np.zeros((size, width), bool)
    expected = []
    shield = SafetyFilter()                              # one instance: its cache is exercised
    for b, (command, omega, pose, measured, lag, hold, discs) in enumerate(trials):
        own = obstacles_of(discs)
        n = len(discs)
        centres[b, :n], radii[b, :n], velocities[b, :n] = own.centres, own.radii, own.velocities
        std[b, :n], moving[b, :n], valid[b, :n] = own.position_std, own.moving, True
        expected.append(shield((command, omega), pose, measured, lag, 0.05, own, ROBOT, LIMITS,
                               stopping, params, hold, kept[b]))
    got = safety_filter_batch([(t[0], t[1]) for t in trials], [t[2] for t in trials],
                              [t[3] for t in trials], [t[4] for t in trials], 0.05,
                              Obstacles(centres, radii, velocities, std, moving), valid, ROBOT,
                              LIMITS, stopping, params, [t[5] for t in trials], kept)
    for b, want in enumerate(expected):
        assert (SAFETY_STATES[got.state[b]], got.v[b], got.omega[b], got.limited_v[b],
                tuple(got.leaving[b])) == (want.state, want.v, want.omega, want.limited_v,
                                           want.leaving), b


def _escapes_her(pose, measured, latency, person, v_max):
    """
    Return whether a robot driving straight on from ``pose`` misses her nominal disc.

    The robot stands for the latency, then drives along its heading at its measured speed,
    or at ``max(measured, v_max)``; she walks on at her velocity.  ``person``: centre x, y,
    velocity x, y, her radius plus the robot's plus ``sigma_scale`` sigma.
    """
    times = np.linspace(0.0, 10.0, 20001)
    heading = np.array([math.cos(pose[2]), math.sin(pose[2])])
    for speed in (measured, max(measured, v_max)):
        robot = pose[:2] + np.maximum(times - latency, 0.0)[:, None] * speed * heading
        her = person[:2] + times[:, None] * person[2:4]
        if np.min(np.hypot(*(robot - her).T)) <= person[4] - 1e-6:
            return False
    return True


@pytest.mark.parametrize('option', ['shipped', 'no_leave_nominal', 'no_escape'])
def test_the_kernels_agree_on_many_random_crowded_scenes(option):
    """
    Dense scenes reach every state and branch (the hypothesis test keeps to small ones).

    In 400 more, one or two people's lanes hold the robot (in obstacle slots 0 and 1): the
    kernels must agree on whom it leaves and check her, and only her, with her nominal
    prediction.  Oracle of that rule: :func:`passive_admissible` with ``nominal``.  With
    ``yield_leave_nominal`` (shipped on), where that leaves no speed, every walker's nominal
    prediction (``nominal='walking'``).  With ``yield_escape`` (rule (c), shipped on), where
    even that leaves no speed, the robot drives out of her path if it is out before she comes:
    the other obstacles admit the speed, and driving straight on it misses her nominal disc.
    """
    params = {'shipped': SafetyFilterParams(),
              'no_leave_nominal': SafetyFilterParams(yield_leave_nominal=False),
              'no_escape': SafetyFilterParams(yield_escape=0.0)}[option]
    leave_nominal = params.yield_leave_nominal
    rng = np.random.default_rng(1)
    parts, count = [], 8
    for size in (600, 400):
        commands = np.c_[rng.uniform(-0.1, 0.3, size), rng.uniform(-3, 3, size)]
        poses = np.c_[rng.uniform(-1, 1, (size, 2)), rng.uniform(-4, 4, size)]
        measured, latency = rng.uniform(-0.05, 0.25, size), rng.uniform(0, 0.3, size)
        obstacles = Obstacles(rng.uniform(-4, 4, (size, count, 2)),
                              rng.uniform(0.05, 0.5, (size, count)),
                              rng.uniform(-1.5, 1.5, (size, count, 2)),
                              rng.uniform(0, 0.1, (size, count)), rng.random((size, count)) < 0.5)
        valid = rng.random((size, count)) < 0.8
        parts.append((commands, poses, measured, latency, *obstacles, valid))
    commands, poses, measured, latency, *fields, valid = (np.concatenate(f) for f in zip(*parts))
    obstacles = Obstacles(*fields)
    size = len(commands)
    lanes = np.where(np.arange(size) < 600, 0, 1 + np.arange(size) % 2)
    for b in range(size):
        for j in range(lanes[b]):
            c = in_lane(poses[b], rng.uniform(0.0, 4.0), rng.uniform(-0.6, 0.6),
                        rng.uniform(0.3, 1.5), rng.uniform(-math.pi, math.pi),
                        rng.uniform(0.1, 0.3), rng.uniform(0.0, 0.1))
            obstacles.centres[b, j], obstacles.radii[b, j] = c[:2], c[2]
            obstacles.velocities[b, j], obstacles.position_std[b, j] = c[3:5], c[5]
            obstacles.moving[b, j], valid[b, j] = True, True
    # the lane left in the cycle before: none, or one along a random direction, its weight
    direction = rng.uniform(-math.pi, math.pi, size)
    kept = np.c_[np.cos(direction), np.sin(direction), rng.uniform(0.0, 1.0, size)]
    kept[rng.random(size) < 0.3] = NOT_LEAVING
    got = safety_filter_batch(commands, poses, measured, latency, 0.05, obstacles, valid, ROBOT,
                              LIMITS, MEASURED, params, kept=kept)
    states, decisive, chosen, everyone, weights, escaped = [], 0, 0, 0, [], 0
    for b in range(size):
        own = Obstacles(*(f[b][valid[b]] for f in obstacles))
        want = safety_filter(commands[b], poses[b], measured[b], latency[b], 0.05, own, ROBOT,
                             LIMITS, MEASURED, params, kept=tuple(kept[b]))
        assert (SAFETY_STATES[got.state[b]], got.v[b], got.omega[b], got.limited_v[b],
                tuple(got.leaving[b])) == (want.state, want.v, want.omega, want.limited_v,
                                           want.leaving), b
        if want.leaving != NOT_LEAVING:       # the weight kept (same lane) or its own
            weights.append(want.leaving[2] == kept[b, 2])
        states.append(want.state)
        if lanes[b] and want.state == 'yielding' and want.v > 0.0:
            args = (poses[b], measured[b], latency[b], 0.05, own, ROBOT, MEASURED, params)
            full = passive_admissible(want.v, want.omega, *args)
            ok = [passive_admissible(want.v, want.omega, *args, nominal=j)
                  for j in np.flatnonzero(own.moving)]
            walking = passive_admissible(want.v, want.omega, *args, nominal='walking')
            if not (full or any(ok) or (leave_nominal and walking)):   # rule (c) alone
                assert option != 'no_escape', b

                def left_behind(k):         # she is missed; without her, passive-safe
                    rest = np.arange(len(own.radii)) != k
                    return _escapes_her(poses[b], measured[b], latency[b] + 0.05, np.r_[
                        own.centres[k], own.velocities[k], own.radii[k] + ROBOT
                        + params.sigma_scale * own.position_std[k]], LIMITS[0]) and \
                        passive_admissible(want.v, want.omega, poses[b], measured[b],
                                           latency[b], 0.05, Obstacles(*(f[rest] for f in own)),
                                           ROBOT, MEASURED, params)
                assert any(left_behind(k) for k in np.flatnonzero(own.moving)), b
                escaped += 1
                continue
            decisive += not full
            chosen += not full and not all(ok)          # and only with the one it leaves
            everyone += not full and not any(ok)        # only with every walker nominal
    assert set(states) == set(SAFETY_STATES)
    assert min(states.count(s) for s in SAFETY_STATES) >= 15
    assert decisive >= 20 and chosen >= 20, (decisive, chosen)
    assert (everyone >= 5) if leave_nominal else (everyone == 0), everyone
    assert (escaped >= 1) if option != 'no_escape' else (escaped == 0), escaped
    assert min(weights.count(True), weights.count(False)) >= 20, weights.count(True)


def test_rule_c_drives_out_of_her_path_only_when_it_is_out_before_she_comes():
    """
    A robot in a walker's lane, heading out of it, where even her nominal check stops it.

    With ``yield_escape`` (shipped 0.1 s) it drives on at the leave speed exactly where it would
    stop (``yield_escape`` 0), and only
    where driving straight on (at its measured speed, or faster) misses her nominal disc and
    the other obstacle admits the speed; the kernels agree bit for bit.
    """
    rng = np.random.default_rng(7)
    size = 800
    poses = np.c_[rng.uniform(-1, 1, (size, 2)), np.zeros(size)]
    centres, radii = np.zeros((size, 2, 2)), np.zeros((size, 2))
    velocities, std = np.zeros((size, 2, 2)), np.zeros((size, 2))
    for b in range(size):
        # on her left (n = -across > 0: yield_pass_bias sends it out on that side), its body
        # 0.01-0.2 m into her nominal path (her radius, the robot's, two sigma)
        heading, radius, sigma = rng.uniform(-math.pi, math.pi), rng.uniform(0.15, 0.3), \
            rng.uniform(0.0, 0.05)
        across = -(radius + ROBOT + 2.0 * sigma - rng.uniform(0.01, 0.2))
        her = in_lane(poses[b], rng.uniform(0.8, 4.0), across, rng.uniform(0.5, 1.2), heading,
                      radius, sigma)
        centres[b, 0], radii[b, 0], velocities[b, 0], std[b, 0] = her[:2], her[2], her[3:5], her[5]
        # heading within 50 deg of the way out, away from her line (n = -across)
        normal = heading + math.copysign(math.pi / 2, -across)
        poses[b, 2] = normal + rng.uniform(-0.9, 0.9)
        distance, bearing = rng.uniform(0.6, 3.0), rng.uniform(-math.pi, math.pi)
        centres[b, 1] = poses[b, :2] + distance * np.array([math.cos(bearing), math.sin(bearing)])
        radii[b, 1] = rng.uniform(0.05, 0.3)
    moving = np.tile([True, False], (size, 1))
    obstacles = Obstacles(centres, radii, velocities, std, moving)
    commands = np.c_[rng.uniform(0.0, 0.22, size), rng.uniform(-1.0, 1.0, size)]
    measured, latency = rng.uniform(0.05, 0.22, size), rng.uniform(0.0, 0.3, size)
    escape = SafetyFilterParams()
    assert escape.yield_escape > 0.0
    got = safety_filter_batch(commands, poses, measured, latency, 0.05, obstacles, None, ROBOT,
                              LIMITS, MEASURED, escape)
    stops = safety_filter_batch(commands, poses, measured, latency, 0.05, obstacles, None, ROBOT,
                                LIMITS, MEASURED, SafetyFilterParams(yield_escape=0.0))
    escaped = held = 0
    for b in range(size):
        own = Obstacles(*(f[b] for f in obstacles))
        want = safety_filter(commands[b], poses[b], measured[b], latency[b], 0.05, own, ROBOT,
                             LIMITS, MEASURED, escape)
        assert (SAFETY_STATES[got.state[b]], got.v[b], got.omega[b], got.limited_v[b]) == (
            want.state, want.v, want.omega, want.limited_v), b
        if stops.v[b] > 0.0 or want.state != 'yielding':      # rule (c) only where it stops
            assert (got.v[b], got.omega[b]) == (stops.v[b], stops.omega[b]), b
            continue
        if got.v[b] == 0.0:
            held += 1
            continue
        escaped += 1
        assert got.omega[b] == stops.omega[b]                 # the leave's turn, unchanged
        assert _escapes_her(poses[b], measured[b], latency[b] + 0.05, np.r_[
            centres[b, 0], velocities[b, 0], radii[b, 0] + ROBOT + 2.0 * std[b, 0]], LIMITS[0])
        post = Obstacles(*(f[b][1:] for f in obstacles))
        assert passive_admissible(got.v[b], got.omega[b], poses[b], measured[b], latency[b],
                                  0.05, post, ROBOT, MEASURED, escape)
    assert escaped >= 20 and held >= 50, (escaped, held)


def test_the_scalar_filter_notices_an_obstacle_set_changed_in_place():
    shield = SafetyFilter()
    obstacles = Obstacles.static([[3.0, 0.0]], [0.2])
    assert shield((0.22, 0.0), (0.0, 0.0, 0.0), 0.2, 0.05, 0.05, obstacles, ROBOT, LIMITS,
                  MEASURED, PARAMS).state == 'free'
    obstacles.centres[0, 0] = 0.35                      # the same array, now just ahead
    moved = shield((0.22, 0.0), (0.0, 0.0, 0.0), 0.2, 0.05, 0.05, obstacles, ROBOT, LIMITS,
                   MEASURED, PARAMS)
    assert moved.state == 'braking'
    assert moved == safety_filter((0.22, 0.0), (0.0, 0.0, 0.0), 0.2, 0.05, 0.05, obstacles,
                                  ROBOT, LIMITS, MEASURED, PARAMS)


@settings(max_examples=150, deadline=None)
@given(st.floats(-1.0, 1.0), st.sampled_from([MEASURED, CONSTANT,
                                              StoppingParams(model='decel',
                                                             deceleration=0.7)]))
def test_the_float_stopping_lookups_are_the_models_to_the_bit(speed, stopping):
    assert stop_floats(speed, stopping) == (stopping_distance(speed, stopping),
                                            stopping_time(speed, stopping))


point = st.tuples(st.floats(-2, 2), st.floats(-2, 2))


@settings(max_examples=100, deadline=None)
@given(point, point, point, point, st.booleans(), st.booleans())
def test_segment_distance_is_the_brute_force_minimum_in_both_kernels(p0, p1, q0, q1, p_point,
                                                                     q_point):
    p1 = p0 if p_point else p1
    q1 = q0 if q_point else q1
    s = np.linspace(0.0, 1.0, 301)
    ps = np.asarray(p0) + s[:, None] * (np.asarray(p1) - np.asarray(p0))
    qs = np.asarray(q0) + s[:, None] * (np.asarray(q1) - np.asarray(q0))
    brute = np.min(np.hypot(*(ps[:, None, :] - qs[None, :, :]).transpose(2, 0, 1)))
    batched = float(segment_distance(*(np.float64(c) for c in (*p0, *p1, *q0, *q1))))
    assert batched == float_distance(*p0, *p1, *q0, *q1)
    step = 4.0 * math.hypot(2, 2) / 300                 # the sampling's worst gap, both ways
    assert brute - step <= batched <= brute + 1e-12


def test_the_batched_kernels_trigonometry_is_libms_to_the_bit():
    """Numpy's sin and cos are libm's here; its arctan2 is not everywhere, the kernel's is."""
    from ripf_nav.core.safety.filter_batched_kernel import _atan2
    rng = np.random.default_rng(5)
    angles = rng.uniform(-8.0, 8.0, 20000)
    assert np.array_equal(np.sin(angles), [math.sin(a) for a in angles])
    assert np.array_equal(np.cos(angles), [math.cos(a) for a in angles])
    y, x = rng.uniform(-2.0, 2.0, (2, 20000))
    assert np.array_equal(_atan2(y, x), [math.atan2(a, b) for a, b in zip(y, x)])


@pytest.mark.parametrize('std', [0.0, 0.1])
def test_a_lane_counts_at_least_yield_min_spread_of_track_uncertainty(std):
    """
    Her lane's half-width is ``r + R + max(sigma_scale sigma, yield_min_spread) + margin``.

    She walks +x at 0.8 m/s from (0, 0); the robot stands 2 m ahead of her, ``d`` off her
    line, facing across it.  A difference track reports sigma 0: its lane is then 0.1 m wider
    than its radii and margin (0.555 m), so at d = 0.5 m the robot is in it and leaves; with
    ``yield_min_spread`` 0 it is outside.  A track that reports 2 sigma = 0.2 m is as wide
    either way (0.655 m).  Both kernels (``both``).
    """
    walker = person(0.0, 0.0, 0.8, 0.0, std=std)
    pose = (2.0, 0.5, math.pi / 2)
    widths = {}
    for spread in (0.0, 0.1):
        params = SafetyFilterParams(yield_min_spread=spread)
        result = both((0.22, 0.0), pose, 0.0, 0.1, 0.05, walker, params=params)
        widths[spread] = result.leaving != NOT_LEAVING
        if widths[spread]:
            assert result.state == 'yielding'
    assert PARAMS.yield_min_spread == 0.1
    if std == 0.0:
        assert widths == {0.0: False, 0.1: True}
    else:
        assert widths == {0.0: True, 0.1: True}

"""
The passive-safety filter (ripf_nav.core.safety.passive_filter).

Oracles: the closed form of the largest admissible speed for a constant deceleration (a static
disc straight ahead); the closed loop of the uncertain robot under the adaptive controller with
the filter as its last layer, against a wall and against a person walking at it: any contact
happens with the robot at rest (passive safety), measured in the simulation, not in the filter's
own model; hypothesis for the invariants (finite, within the command, zero stays zero).
"""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from ripf_nav.core.control.velocity_tracking import (initial_tracking_state, make_tracking_setup,
                                                     tracking_step)
from ripf_nav.core.safety.passive_filter import (admissible, Obstacles, safety_filter,
                                                 SafetyFilterParams, sanitise_tracks)
from ripf_nav.core.safety.stopping import StoppingParams

PARAMS = SafetyFilterParams()
MEASURED = StoppingParams()
ROBOT = 0.105


def person(x, y, vx, vy, radius=0.25, std=0.05):
    return Obstacles(np.array([[x, y]]), np.array([radius]), np.array([[vx, vy]]),
                     np.array([std]), np.array([True]))


@pytest.mark.parametrize('gap, latency, decel',
                         [(0.3, 0.1, 2.5), (0.05, 0.0, 2.5), (0.12, 0.2, 1.0), (0.02, 0.05, 0.5)])
def test_largest_admissible_speed_is_the_closed_form(gap, latency, decel):
    stopping = StoppingParams(model='constant_deceleration', deceleration=decel)
    period = 0.05
    tau = latency + period
    wall = Obstacles.static([[ROBOT + gap + 0.2, 0.0]], [0.2])
    result = safety_filter((0.22, 0.0), (0.0, 0.0, 0.0), 0.0, latency, period, wall, ROBOT,
                           stopping, PARAMS)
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
    result = safety_filter((0.22, 0.0), (0.0, 0.0, 0.0), 0.2, 0.05, 0.05, behind, ROBOT,
                           MEASURED, PARAMS)
    assert result == (0.22, 0.0, 'free', 0.0)
    # the same obstacles ahead of a robot turned round stop it
    turned = safety_filter((0.22, 0.0), (0.0, 0.0, math.pi), 0.2, 0.05, 0.05, behind, ROBOT,
                           MEASURED, PARAMS)
    assert turned.state == 'braking' and turned.v == 0.0


def test_a_person_who_could_reach_the_stop_region_before_rest_slows_the_robot():
    far = person(4.0, -4.0, 0.0, -1.0)                  # walking away, far
    assert safety_filter((0.22, 0.3), (0.0, 0.0, 0.0), 0.2, 0.05, 0.05, far, ROBOT, MEASURED,
                         PARAMS).state == 'free'
    crossing = person(0.6, -0.8, 0.0, 1.2)                 # crosses just ahead within the stop
    result = safety_filter((0.22, 0.0), (0.0, 0.0, 0.0), 0.2, 0.05, 0.05, crossing, ROBOT,
                           MEASURED, PARAMS)
    assert result.state == 'braking' and result.v == 0.0 and result.omega == 0.0


def test_unbelievable_track_velocities_become_static_with_growth():
    tracks = Obstacles(np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]), np.full(3, 0.2),
                       np.array([[math.nan, 0.0], [3.5, 0.0], [1.0, 0.0]]), np.zeros(3),
                       np.array([True, False, True]))
    clean, bad = sanitise_tracks(tracks, PARAMS)
    assert bad.tolist() == [True, True, False]
    assert np.array_equal(clean.velocities, [[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    assert clean.moving.tolist() == [True, True, True]


def closed_loop(obstacle_at, period=0.05, seconds=6.0, command=(0.22, 0.0), stopping=MEASURED):
    """
    Drive the uncertain robot through the filter; return (t, gap, speed) samples.

    ``obstacle_at(t) -> (Obstacles as the filter sees them, true centre, true radius)``;
    ``gap`` is the body-to-surface distance in the simulation.
    """
    setup = make_tracking_setup(duration=seconds + 1.0)
    state = initial_tracking_state(setup)
    out = []
    for k in range(int(round(seconds / period))):
        t = k * period
        x, y, yaw, v, _ = state.robot
        seen, centre, radius = obstacle_at(t)
        result = safety_filter(command, (x, y, yaw), v, 0.0, period, seen, ROBOT, stopping,
                               PARAMS)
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
                      stopping=StoppingParams(model='constant_deceleration', deceleration=2.5))
    assert run[:, 1].min() < -0.02


@settings(max_examples=300)
@given(st.floats(-1.0, 1.0), st.floats(-3.0, 3.0), st.floats(-0.3, 0.3),
       st.floats(0.0, 1.0), st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3),
                                               st.floats(0.01, 1.0), st.floats(-4, 4),
                                               st.floats(-4, 4), st.booleans()), max_size=6),
       st.sampled_from([MEASURED, StoppingParams(model='constant_deceleration')]))
def test_output_is_finite_within_the_command_and_zero_stays_zero(v, omega, measured, latency,
                                                                 discs, stopping):
    obstacles = Obstacles(np.array([d[:2] for d in discs], float).reshape(-1, 2),
                          np.array([d[2] for d in discs], float),
                          np.array([d[3:5] for d in discs], float).reshape(-1, 2),
                          np.full(len(discs), 0.05), np.array([d[5] for d in discs], bool))
    obstacles, _ = sanitise_tracks(obstacles, PARAMS)
    result = safety_filter((v, omega), (0.0, 0.0, 0.3), measured, latency, 0.05, obstacles,
                           ROBOT, stopping, PARAMS)
    assert math.isfinite(result.v) and math.isfinite(result.omega)
    assert 0.0 <= result.v <= max(v, 0.0)
    assert abs(result.omega) <= abs(omega)
    assert result.state in ('free', 'slowed', 'braking')
    if v <= 0.0:
        assert result.v == 0.0
    if result.v > 0.0:
        assert admissible(result.v, omega, (0.0, 0.0, 0.3), measured, latency, 0.05, obstacles,
                          ROBOT, stopping, PARAMS)


def test_non_finite_inputs_give_the_zero_command():
    wall = Obstacles.static([[1.0, 0.0]], [0.2])
    for pose, v in (((math.nan, 0.0, 0.0), 0.1), ((0.0, 0.0, 0.0), math.inf)):
        result = safety_filter((v, 1.0), pose, 0.0, 0.0, 0.05, wall, ROBOT, MEASURED, PARAMS)
        assert (result.v, result.omega, result.state) == (0.0, 0.0, 'braking')

"""
The two kernels against each other: ``plan_cycle`` and ``FastCycle`` agree to 1e-12.

The batched numpy kernel (``plan_cycle``) at batch size N and the scalar kernel
(``FastCycle``) called once per robot give the same cycle, to 1e-12.

Hypothesis draws scenes (every method, sigma, distance mode, both rotation triggers, slew limit
on and off) that are biased towards the paper's discontinuities; hand-built cases pin them
exactly: a rotation-sign tie (the cross product c of (15) is exactly 0), a point exactly at d*
from an obstacle (6)-(7), a robot exactly at the goal tolerance, the wrap at +-pi in (17) and
the stall detector of Algorithm 1 over many cycles.

At a discontinuity the two kernels must pick the same side, with one exception the test names:
where the deciding quantity is itself within 1e-12 of the switch (a generic near-tie, where
math's and numpy's sigma or hypot may differ by an ulp), either side is a valid answer and the
test checks that the other side was taken consistently (D flipped, or the wrap flipped).
"""

import dataclasses
import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from ripf_nav.core.params import DISTANCE_MODES, METHODS, PlannerParams, SIGMA_KINDS
from ripf_nav.core.planning.batched_kernel import initial_state, plan_cycle, wrap_angle
from ripf_nav.core.planning.escape import escape_scales
from ripf_nav.core.planning.scalar_kernel import FastCycle

RTOL = 1e-12
#: Within this of a switch (c of (15), |e| = pi in (17)) either side is a correct answer.
NEAR_SWITCH = 1e-12

# dyadic values, so that p + offset - p == offset and distances hit boundaries exactly
dyadic = st.integers(-64, 64).map(lambda k: k / 8.0)


@st.composite
def planner_params(draw, trigger=None):
    return PlannerParams(
        method=draw(st.sampled_from(METHODS)), sigma=draw(st.sampled_from(SIGMA_KINDS)),
        sigma_lambda=(draw(st.floats(0.1, 200.0)), draw(st.floats(0.2, 3.0)),
                      draw(st.floats(0.5, 6.0))),
        distance_mode=draw(st.sampled_from(DISTANCE_MODES)),
        rotation_trigger=trigger or draw(st.sampled_from(('in_range', 'stalled'))),
        stall_window=draw(st.integers(2, 6)), stall_distance=draw(st.sampled_from([0.0, 0.5])),
        k_att=draw(st.floats(0.01, 10.0)), k_rep=draw(st.floats(1.0, 1e5)),
        d_safe=draw(st.sampled_from([0.5, 1.0, 2.5, 4.0])),
        alpha_max=draw(st.floats(0.0, math.pi)),
        k_v=draw(st.floats(0.0, 1.0)), k_omega=draw(st.floats(0.0, 10.0)),
        v_max=draw(st.floats(0.0, 2.0)), omega_max=draw(st.floats(0.0, 5.0)),
        goal_tolerance=draw(st.sampled_from([0.125, 0.5, 1.0])),
        max_accel=draw(st.sampled_from([(0.0, 0.0), (0.5, 0.0), (0.3, 2.0)])),
        robot_radius=draw(st.sampled_from([0.0, 0.125])),
        **draw(remedies()))


@st.composite
def remedies(draw):
    """Draw the ri-apf-plus remedies, each on or off (used only by ri-apf-plus)."""
    return {'goal_repulsion_range': draw(st.sampled_from([0.0, 0.5, 1.0, 4.0])),
            'goal_repulsion_exponent': draw(st.sampled_from([0.5, 1.0, 2.0])),
            'rotation_hysteresis': draw(st.sampled_from([0.0, 0.125, 0.5, 1.0])),
            'safe_step': draw(st.booleans()),
            'safe_step_clearance': draw(st.sampled_from([0.0, 0.125, 0.5])),
            'safe_step_time': draw(st.sampled_from([0.25, 1.0])),
            'safe_step_goal_relief': draw(st.booleans()),
            'escape': draw(st.booleans()),
            'escape_progress_distance': draw(st.sampled_from([0.0625, 0.25, 1.0])),
            'escape_progress_time': draw(st.sampled_from([0.25, 1.0])),
            'escape_time': draw(st.sampled_from([0.25, 1.0, 2.0])),
            'rotation_dwell': draw(st.sampled_from([0.0, 0.25, 1.0]))}


@st.composite
def robot(draw, params, centres):
    """One robot: position, heading, goal, previous command; often on a discontinuity."""
    position = np.array([draw(dyadic) + 20.0, draw(dyadic) + 20.0])
    kind = draw(st.sampled_from(['free', 'at_tolerance', 'on_axis', 'at_d_safe', 'on_goal']))
    if kind == 'at_tolerance':          # exactly goal_tolerance away (d <= tol holds)
        goal = position + np.array([params.goal_tolerance, 0.0])
    elif kind == 'on_goal':
        goal = position.copy()
    elif kind == 'on_axis':             # goal and obstacles on one axis: c of (15) is 0
        goal = position + np.array([draw(dyadic), 0.0])
    else:
        goal = position + np.array([draw(dyadic), draw(dyadic)])
    if kind == 'at_d_safe' and len(centres):
        centres = centres.copy()
        # first obstacle exactly d* away (surface mode: d* from its surface)
        centres[0] = position + np.array([0.0, params.d_safe])
    heading = draw(st.one_of(st.floats(-10.0, 10.0), st.sampled_from([math.pi, -math.pi, 0.0])))
    previous = np.array([draw(st.floats(0.0, 2.0)), draw(st.floats(-5.0, 5.0))])
    return position, heading, goal, centres, previous


@st.composite
def batches(draw, trigger=None):
    """N robots with one parameter set; each robot has its own copy of an obstacle set."""
    params = draw(planner_params(trigger))
    count = draw(st.integers(0, 12))
    on_axis = draw(st.booleans())
    offsets = draw(st.lists(st.tuples(dyadic, dyadic if not on_axis else st.just(0.0)),
                            min_size=count, max_size=count))
    centres = np.array(offsets, float).reshape(-1, 2) + 20.0
    radii = np.array(draw(st.lists(st.sampled_from([0.25, 0.5, 1.0]), min_size=count,
                                   max_size=count)), float).reshape(-1)
    n = draw(st.integers(1, 6))
    robots = [draw(robot(params, centres)) for _ in range(n)]
    if params.distance_mode == 'surface':
        # keep "exactly d* away" exact: at_d_safe robots measured from the surface
        for r in robots:
            if len(r[3]) and r[3][0, 1] - r[0][1] == params.d_safe:
                r[3][0, 1] += radii[0]
    dt = draw(st.sampled_from([None, 0.125]))
    return params, robots, radii, dt


def _batched(params, robots, radii, dt, states=None, now=None):
    n = len(robots)
    position = np.array([r[0] for r in robots])
    heading = np.array([r[1] for r in robots])
    goal = np.array([r[2] for r in robots])
    centres = np.array([r[3] for r in robots]).reshape(n, len(radii), 2)
    if states is None:
        states = initial_state(params, (n,))._replace(
            previous_command=np.array([r[4] for r in robots]))
    return plan_cycle(states, position, heading, goal, centres,
                      np.broadcast_to(radii, (n, len(radii))), params, dt, now)


def _row(tree, i):
    return type(tree)(*(np.asarray(v)[i] for v in tree))


def _cross(att, rep):
    na, nr = np.hypot(*att), np.hypot(*rep)
    if na == 0.0 or nr == 0.0:
        return math.inf
    return (att[0] / na) * (rep[1] / nr) - (att[1] / na) * (rep[0] / nr)


def assert_same_cycle(batched, scalar, state_b, state_s, params, heading, licence=True):
    """
    Assert that every field of the two kernels' results agrees.

    A flip is allowed only within NEAR_SWITCH (and only with ``licence``: hand-built ties must
    land on the same side).
    """
    scale = 1.0 + max(np.abs(batched.attractive).max(), np.abs(batched.repulsive).max())
    for name in ('attractive', 'repulsive'):
        np.testing.assert_allclose(getattr(scalar, name), getattr(batched, name), rtol=RTOL,
                                   atol=RTOL * scale, err_msg=name)
    for name in ('distance_to_goal', 'min_obstacle_distance'):
        np.testing.assert_allclose(float(getattr(scalar, name)), float(getattr(batched, name)),
                                   rtol=RTOL, atol=RTOL, err_msg=name)
    assert int(scalar.obstacles_in_range) == int(batched.obstacles_in_range)
    assert bool(scalar.at_goal) == bool(batched.at_goal)
    assert np.array_equal(state_s.rotate_remaining, state_b.rotate_remaining)
    assert np.array_equal(state_s.filled, state_b.filled)
    np.testing.assert_array_equal(state_s.escape, state_b.escape, err_msg='escape state')
    if not math.isclose(float(scalar.alpha), float(batched.alpha), rel_tol=RTOL, abs_tol=RTOL):
        # the only licence: D of (15) flipped on a near-tie of c
        assert licence, f'alpha {float(scalar.alpha)!r} vs {float(batched.alpha)!r} on a tie'
        assert abs(_cross(batched.attractive, batched.repulsive)) <= NEAR_SWITCH, \
            f'alpha {float(scalar.alpha)!r} vs {float(batched.alpha)!r} off a tie'
        assert float(scalar.alpha) == pytest.approx(-float(batched.alpha), rel=RTOL, abs=RTOL)
        return
    assert float(state_s.direction) == float(state_b.direction), 'hysteresis D'
    np.testing.assert_array_equal(state_s.direction_since, state_b.direction_since,
                                  err_msg='time D was chosen (rotation dwell)')
    force_scale = scale + np.abs(batched.rotated_attractive).max()
    for name in ('force', 'rotated_attractive'):
        np.testing.assert_allclose(getattr(scalar, name), getattr(batched, name), rtol=RTOL,
                                   atol=RTOL * force_scale, err_msg=name)
    np.testing.assert_allclose(float(scalar.free_distance), float(batched.free_distance),
                               rtol=1e-9, atol=1e-9, err_msg='free_distance')
    if np.hypot(*batched.force) <= 1e-8 * force_scale:
        return                                  # heading of a cancelled force: undefined
    error = float(wrap_angle(heading - batched.heading))
    if licence and abs(abs(error) - math.pi) <= NEAR_SWITCH and not math.isclose(
            float(scalar.command[1]), float(batched.command[1]), rel_tol=RTOL, abs_tol=1e-11):
        assert float(scalar.command[1]) == pytest.approx(-float(batched.command[1]), rel=1e-9)
        return
    np.testing.assert_allclose(float(scalar.heading), float(batched.heading), rtol=RTOL,
                               atol=RTOL, err_msg='heading')
    np.testing.assert_allclose(scalar.command, batched.command, rtol=RTOL, atol=1e-11,
                               err_msg='command')
    np.testing.assert_allclose(state_s.previous_command, state_b.previous_command, rtol=RTOL,
                               atol=1e-11)


@settings(max_examples=150, deadline=None)
@given(batch=batches())
def test_batched_at_batch_size_n_equals_scalar_per_robot(batch):
    params, robots, radii, dt = batch
    state_b, batched = _batched(params, robots, radii, dt)
    for i, (position, heading, goal, centres, previous) in enumerate(robots):
        state = initial_state(params)._replace(previous_command=previous)
        state_s, scalar = FastCycle()(state, position, heading, goal, centres, radii, params, dt)
        assert_same_cycle(_row(batched, i), scalar, _row(state_b, i), state_s, params, heading)


@settings(max_examples=30, deadline=None)
@given(batch=batches(trigger='stalled'), moves=st.lists(st.sampled_from([0.0, 0.125, 1.0]),
                                                        min_size=12, max_size=12))
def test_stalled_trigger_over_many_cycles(batch, moves):
    """Algorithm 1's stall detector: window, trigger and countdown agree cycle by cycle."""
    params, robots, radii, dt = batch
    params = dataclasses.replace(params, method='ri-apf')
    n = len(robots)
    state_b = initial_state(params, (n,))
    states_s = [initial_state(params) for _ in robots]
    scalars = [FastCycle() for _ in robots]
    for cycle, move in enumerate(moves):
        # robot i steps by move * i along x: robot 0 never moves (stalls), others may
        moved = [(r[0] + np.array([move * i * cycle, 0.0]),) + r[1:] for i, r in
                 enumerate(robots)]
        state_b, batched = _batched(params, moved, radii, dt, state_b)
        for i, (position, heading, goal, centres, _) in enumerate(moved):
            states_s[i], scalar = scalars[i](states_s[i], position, heading, goal, centres,
                                             radii, params, dt)
            assert_same_cycle(_row(batched, i), scalar, _row(state_b, i), states_s[i], params,
                              heading)
    assert int(state_b.filled[0]) == min(len(moves), params.stall_window)


@settings(max_examples=40, deadline=None)
@given(batch=batches(), moves=st.lists(st.sampled_from([0.0, 0.125, 0.5]), min_size=8,
                                       max_size=8))
def test_ri_apf_plus_over_many_cycles(batch, moves):
    """
    Run ri-apf-plus with its remedies (each drawn on or off) over many cycles.

    The hysteresis state D and the time it was chosen (rotation dwell), the goal-aware
    repulsion, the safe step's free distance and the escape (progress anchor, trigger, sides;
    a clock of a third of the progress timeout per cycle, so robots that stall escape within
    the run) agree cycle by cycle.
    """
    params, robots, radii, dt = batch
    params = dataclasses.replace(params, method='ri-apf-plus')
    timeout = escape_scales(params)[1]
    tick = timeout / 3.0 if math.isfinite(timeout) else 1.0
    n = len(robots)
    state_b = initial_state(params, (n,))
    states_s = [initial_state(params) for _ in robots]
    scalars = [FastCycle() for _ in robots]
    for cycle, move in enumerate(moves):
        moved = [(r[0] + np.array([move * i * cycle, move * cycle]),) + r[1:] for i, r in
                 enumerate(robots)]
        now = cycle * tick
        state_b, batched = _batched(params, moved, radii, dt, state_b, now)
        for i, (position, heading, goal, centres, _) in enumerate(moved):
            states_s[i], scalar = scalars[i](states_s[i], position, heading, goal, centres,
                                             radii, params, dt, now)
            assert_same_cycle(_row(batched, i), scalar, _row(state_b, i), states_s[i], params,
                              heading)


# --------------------------------------------------------------------------- hand-built


def _both(params, positions, headings, goals, centres, radii, dt=None):
    """Batched over all robots and scalar per robot; asserts they agree; returns both."""
    n = len(positions)
    state_b, batched = plan_cycle(initial_state(params, (n,)), np.array(positions, float),
                                  np.array(headings, float), np.array(goals, float),
                                  np.broadcast_to(np.asarray(centres, float),
                                                  (n,) + np.shape(centres)),
                                  np.broadcast_to(np.asarray(radii, float),
                                                  (n,) + np.shape(radii)), params, dt)
    scalars = []
    for i in range(n):
        state_s, scalar = FastCycle()(initial_state(params), np.array(positions[i], float),
                                      float(headings[i]), np.array(goals[i], float),
                                      np.asarray(centres, float), np.asarray(radii, float),
                                      params, dt)
        assert_same_cycle(_row(batched, i), scalar, _row(state_b, i), state_s, params,
                          float(headings[i]), licence=False)
        assert float(scalar.alpha) == float(batched.alpha[i])   # the same side, exactly
        assert int(scalar.obstacles_in_range) == int(batched.obstacles_in_range[i])
        assert bool(scalar.at_goal) == bool(batched.at_goal[i])
        scalars.append(scalar)
    return batched, scalars


@pytest.mark.parametrize('method', ['rt-apf', 'ri-apf'])
def test_rotation_sign_tie_cross_product_zero(method):
    """
    Pin the rotation sign where the cross product c of (15) is exactly 0.

    Obstacle on the segment robot-goal: c = 0 exactly, so D = -1 (15), alpha = -alpha_max;
    obstacle behind the robot: c = 0 and cos beta = 1, so r(beta) = 0 and alpha = 0.
    """
    params = PlannerParams(method=method, d_safe=4.0, alpha_max=math.pi / 12)
    batched, _ = _both(params, [(0.0, 0.0), (6.0, 0.0), (0.0, 1.0)], [0.0, 0.0, 0.0],
                       [(8.0, 0.0), (8.0, 0.0), (8.0, 1.0)], [(3.0, 0.0)], [0.5])
    assert batched.repulsive[0, 1] == 0.0 and batched.attractive[0, 1] == 0.0   # c = 0
    assert batched.alpha[0] == -params.alpha_max
    assert batched.alpha[1] == 0.0                 # behind: cos beta = +1
    assert batched.alpha[2] != 0.0                 # off the axis, a generic rotation


@pytest.mark.parametrize('mode, centre', [('center', (0.0, 2.5)), ('surface', (0.0, 3.0))])
def test_point_exactly_at_d_safe(mode, centre):
    """
    Pin the influence boundary: a point at rho = d* exactly is in range.

    rho = d* exactly: in range (6) with zero force (7), so no rotation (16); 1e-12 m further
    out the obstacle is out of range.
    """
    params = PlannerParams(method='ri-apf', d_safe=2.5, distance_mode=mode)
    beyond = (0.0, -1e-12)
    batched, _ = _both(params, [(0.0, 0.0), beyond], [0.0, 0.0], [(5.0, 0.0), (5.0, 0.0)],
                       [centre], [0.5])
    assert batched.obstacles_in_range.tolist() == [1, 0]
    assert batched.repulsive[0].tolist() == [0.0, 0.0] and batched.alpha[0] == 0.0


@pytest.mark.parametrize('dwell', [0.0, 0.25])
def test_rotation_dwell_keeps_d_until_it_ends(dwell):
    """
    Pin the rotation dwell: D kept whatever c while now - since < dwell, released at the end.

    One obstacle on the x axis, the goal straight ahead: above the axis c > 0 (D = +1), below
    it c < 0 (D = -1).  d* = 4 m and v_max = 0.5 m/s make the dwell 0.25 d* / v_max = 2 s; the
    robot is above at t = 0 and below at t = 1 (within the dwell) and t = 2 (its end).  With
    the dwell off the paper's D acts at t = 1 already.
    """
    params = PlannerParams(method='ri-apf-plus', d_safe=4.0, v_max=0.5, rotation_dwell=dwell,
                           rotation_hysteresis=0.0, goal_repulsion_range=0.0, escape=False)
    steps = [((0.0, 0.25), 0.0), ((0.0, -0.25), 1.0), ((0.0, -0.25), 2.0)]
    state_b = initial_state(params, (1,))
    state_s = initial_state(params)
    cycle = FastCycle()
    signs = []
    for (x, y), now in steps:
        state_b, batched = plan_cycle(state_b, np.array([[x, y]]), np.zeros(1),
                                      np.array([[8.0, y]]), np.array([[[3.0, 0.0]]]),
                                      np.array([[0.5]]), params, now=now)
        state_s, scalar = cycle(state_s, np.array([x, y]), 0.0, np.array([8.0, y]),
                                np.array([[3.0, 0.0]]), np.array([0.5]), params, now=now)
        assert float(scalar.alpha) == float(batched.alpha[0])
        np.testing.assert_array_equal(state_s.direction_since, state_b.direction_since[0])
        signs.append(math.copysign(1.0, float(batched.alpha[0])))
    assert signs == ([1.0, 1.0, -1.0] if dwell else [1.0, -1.0, -1.0])
    if dwell:
        assert float(state_s.direction_since) == 2.0
    else:                                       # nothing kept: the paper's D every cycle
        assert math.isnan(float(state_s.direction_since))


def test_exactly_at_goal_tolerance():
    """Check that d = goal_tolerance is at the goal (zero command); 1e-12 m further is not."""
    params = PlannerParams(method='ri-apf', goal_tolerance=0.125)
    tol = params.goal_tolerance
    batched, _ = _both(params, [(1.0, 1.0), (1.0, 1.0)], [0.3, 0.3],
                       [(1.0 + tol, 1.0), (1.0 + tol + 1e-12, 1.0)],
                       np.zeros((0, 2)), np.zeros(0))
    assert batched.at_goal.tolist() == [True, False]
    assert batched.command[0].tolist() == [0.0, 0.0] and batched.command[1, 0] > 0.0


def test_heading_exactly_opposite_the_force():
    """Wrap theta - theta_d = pi to +pi (17), so omega = -k_omega pi, saturated."""
    params = PlannerParams(method='tapf', k_omega=0.5, omega_max=2.84)
    batched, _ = _both(params, [(0.0, 0.0), (0.0, 0.0)], [math.pi, -math.pi],
                       [(3.0, 0.0), (3.0, 0.0)], np.zeros((0, 2)), np.zeros(0))
    assert batched.command[:, 1].tolist() == [-0.5 * math.pi] * 2


def test_stall_detector_triggers_after_the_window():
    """A robot that does not move rotates after W cycles, for W cycles; both kernels agree."""
    params = PlannerParams(method='rt-apf', rotation_trigger='stalled', stall_window=4,
                           stall_distance=0.05)
    centres, radii = np.array([[1.0, 2.0]]), np.array([0.2])
    positions = np.array([[0.5, 2.01], [0.5, 2.01]])
    state_b = initial_state(params, (2,))
    state_s, fast = initial_state(params), FastCycle()
    alphas = []
    for cycle in range(10):
        # robot 1 moves 0.1 m a cycle: never stalled
        here = positions + np.array([[0.0, 0.0], [0.1 * cycle, 0.0]])
        state_b, batched = plan_cycle(state_b, here, np.zeros(2), np.tile([5.0, 2.0], (2, 1)),
                                      np.broadcast_to(centres, (2, 1, 2)),
                                      np.broadcast_to(radii, (2, 1)), params)
        state_s, scalar = fast(state_s, here[0], 0.0, np.array([5.0, 2.0]), centres, radii,
                               params)
        assert float(scalar.alpha) == float(batched.alpha[0])
        assert np.array_equal(scalar.command, batched.command[0])
        assert int(state_s.rotate_remaining) == int(state_b.rotate_remaining[0])
        alphas.append(float(batched.alpha[0]))
        assert batched.alpha[1] == 0.0
    # W cycles to fill the window, then rotation; still stalled after W more: again
    assert alphas[:4] == [0.0] * 4 and all(a != 0.0 for a in alphas[4:])

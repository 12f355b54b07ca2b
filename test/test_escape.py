"""
ri-apf-plus's escape (issue 12): the progress measure, the trigger, the sides, and a trapped map.

The progress anchor is checked against :func:`ripf_nav.core.planning.progress.update_progress` (the
node's STUCK measure) as the oracle; the trapped map is a Table 2 map of held-out seed 100
(never a reported seed) on which ri-apf-plus without the escape times out, run through
:func:`ripf_nav.core.simulation.offline_loop.simulate` (``plan_cycle``) and the Monte-Carlo loop,
with collisions judged by the simulator's event detection.
"""

import dataclasses

import numpy as np
import pytest

from ripf_nav.core.params import PlannerParams
from ripf_nav.core.planning.batched_kernel import initial_state, plan_cycle
from ripf_nav.core.planning.escape import cycle_time, escape_scales, escape_update, initial_escape
from ripf_nav.core.planning.progress import start_progress, update_progress
from ripf_nav.core.planning.scalar_kernel import FastCycle
from ripf_nav.core.simulation import bench_runs, monte_carlo
from ripf_nav.core.simulation.offline_loop import COLLISION, simulate, SUCCESS, TIMEOUT
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario


def test_scales_follow_d_safe_and_v_max():
    """One set of relative defaults: Table 3 (d* = 1 m) and Table 1 (d* = 20 m)."""
    node = PlannerParams(method='ri-apf-plus')
    table1 = effective_params(load_scenario('random_dense'), None,
                              {'method': 'ri-apf-plus'})[0]
    assert escape_scales(node) == pytest.approx((0.25, 0.5 / 0.22, 0.5 / 0.22))
    assert escape_scales(table1) == pytest.approx((5.0, 10.0, 10.0))
    assert escape_scales(dataclasses.replace(node, v_max=0.0))[1] == np.inf


def test_anchor_matches_the_progress_monitor_and_sides_alternate():
    """
    Walk a robot that stalls twice; compare the anchor with progress.update_progress.

    Stuck after 2 s without moving 0.25 m: escape 1 (s = +1) lasts 1 s, escape 2 (s = -1)
    2 s; a clock jump back restarts the measure.
    """
    params = PlannerParams(method='ri-apf-plus', d_safe=1.0, v_max=1.0,
                           escape_progress_time=2.0, escape_time=1.0)
    distance, timeout, _ = escape_scales(params)
    state = initial_escape((1,))
    oracle = None
    signs = []
    # (time, x): moves, then stays, then moves 0.1 at a time (no progress), then jumps back
    path = [(0.0, 0.0), (0.5, 0.5), (1.0, 0.6), (2.0, 0.6), (3.0, 0.6), (3.5, 0.6),
            (4.0, 0.7), (5.0, 0.7), (6.0, 0.75), (7.0, 0.75), (7.5, 0.8), (8.0, 0.8),
            (9.5, 0.8), (4.0, 0.8)]
    for t, x in path:
        state, sign = escape_update(state, np.array([x]), np.array([0.0]), t, params)
        oracle = start_progress((x, 0.0), t) if oracle is None else update_progress(
            oracle, (x, 0.0), t, distance, timeout)
        signs.append(float(sign[0]))
        if oracle.stuck and state[0, 2] == t:
            # a new escape restarts the anchor here (the monitor would stay stuck)
            oracle = start_progress((x, 0.0), t)
        if not oracle.stuck:
            assert (state[0, 0], state[0, 2]) == (oracle.anchor[0], oracle.since), (t, x)
    # no progress from t = 0.5 (x = 0.5): stuck at 3, escape 1 (+1) for [3, 4); stuck at 5
    # (anchor reset at 3): escape 2 (-1) for [5, 7); at 7: escape 3 (+1) for [7, 10); the
    # clock jumps back at the end: the measure and the escape restart
    assert signs == [0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, -1.0, -1.0, 1.0, 1.0, 1.0, 1.0,
                     0.0], signs
    assert state[0, 2] == 4.0 and state[0, 3] == -np.inf and state[0, 4] == 3.0


def test_escape_adds_the_turned_attraction_in_both_kernels():
    """A robot held between two obstacles: the escape cycle's F gains s perp(F'_att)."""
    params = PlannerParams(method='ri-apf-plus', d_safe=2.0, v_max=1.0, safe_step=False,
                           escape_progress_time=0.25, escape_time=2.0)
    centres = np.array([[2.0, 1.0], [2.0, -1.0]])
    radii = np.array([0.5, 0.5])
    goal = np.array([6.0, 0.0])
    position = np.array([0.0, 0.0])
    state_b, state_s, fast = initial_state(params, (1,)), initial_state(params), FastCycle()
    forces = []
    for now in (0.0, 0.5, 1.0):
        state_b, batched = plan_cycle(state_b, position[None], np.zeros(1), goal[None],
                                      centres[None], radii[None], params, now=now)
        state_s, scalar = fast(state_s, position, 0.0, goal, centres, radii, params, now=now)
        np.testing.assert_allclose(scalar.force, batched.force[0], rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(state_s.escape, state_b.escape[0])
        forces.append(batched)
    plain = forces[0]
    assert forces[0].force[0, 1] == 0.0           # on the symmetry line: no side force
    for escaping in forces[1:]:                    # stuck from t = 0.5: s = +1
        turned = np.array([-plain.rotated_attractive[0, 1], plain.rotated_attractive[0, 0]])
        np.testing.assert_allclose(escaping.force[0], plain.force[0] + turned, rtol=1e-12)
    # without the clock (now None) or with escape off, the cycle is the plain one
    _, off = plan_cycle(state_b, position[None], np.zeros(1), goal[None], centres[None],
                        radii[None], dataclasses.replace(params, escape=False), now=1.5)
    np.testing.assert_array_equal(off.force, plain.force)


def _trapped_map():
    scenario = load_scenario('random_dense')
    start, goal, centres, radii = bench_runs.bench_maps(scenario, 100, seed=100)
    trial = 13     # held-out seed 100: ri-apf-plus without the escape stalls 102 m out
    return scenario, start[[trial]], goal[[trial]], centres[[trial]], radii[[trial]]


@pytest.mark.parametrize('escape', [False, True])
def test_trapped_map_escapes_only_with_the_escape(escape):
    """Seed 100, map 13: timeout without the escape, success with it; no collision."""
    scenario, start, goal, centres, radii = _trapped_map()
    params, sim = effective_params(scenario, None, {'method': 'ri-apf-plus', 'escape': escape})
    run = simulate(start, goal, centres, radii, params, sim)
    fast = monte_carlo.run_trials(start, goal, centres, radii, (params,), np.zeros(1, int), sim)
    assert run.outcome[0] != COLLISION and run.min_clearance[0] > 0.0
    assert run.outcome[0] == (SUCCESS if escape else TIMEOUT), run.final_position
    assert fast.outcome[0] == run.outcome[0]
    assert fast.cycles[0] == run.cycles[0]
    np.testing.assert_allclose(fast.path_length, run.path_length, rtol=1e-9)
    assert cycle_time(params, sim) == pytest.approx(sim.step / params.v_max)


def test_paper_methods_ignore_the_escape():
    """ri-apf with a stalled robot and a clock: the escape state never moves."""
    params = PlannerParams(method='ri-apf', escape_progress_time=1e-3)
    state = initial_state(params)
    for now in (0.0, 1.0, 2.0):
        state, _ = FastCycle()(state, np.zeros(2), 0.0, np.array([3.0, 0.0]),
                               np.array([[1.5, 0.0]]), np.array([0.2]), params, now=now)
    np.testing.assert_array_equal(state.escape, initial_escape())


def test_the_node_session_escapes_on_its_clock():
    """
    The node's session (FastCycle on receipt time): a robot held still between two discs.

    Symmetric scene, so F has no side component until the escape starts, one progress timeout
    (0.5 d* / v_max = 0.5 / 0.22 s) after the goal; then F gains perp(F'_att) (s = +1).
    """
    from ripf_nav.core.session import NavigationSession, Pose2D
    params = PlannerParams(method='ri-apf-plus', d_safe=1.0, progress_timeout=100.0)
    session = NavigationSession(params)
    assert session.set_obstacles(np.array([[1.0, 0.6], [1.0, -0.6]]), np.array([0.2, 0.2])) \
        is None
    assert session.set_goal(4.0, 0.0, 'world', 0.0) is None
    _, timeout, duration = escape_scales(params)
    side = []
    for k in range(int((timeout + duration) / 0.1)):    # up to the end of the first escape
        t = 0.1 * k
        session.on_pose(Pose2D(0.0, 0.0, 0.0, t), 'world', t)
        side.append((t, float(session.last_cycle.force[1])))
    before = [f for t, f in side if t < timeout - 1e-9]
    after = [f for t, f in side if timeout + 1e-9 < t]
    assert before and all(f == 0.0 for f in before), before
    assert after and all(f > 0.0 for f in after), after
    assert session.planner_state.escape[4] == 1.0

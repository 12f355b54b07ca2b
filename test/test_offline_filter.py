"""
The passive-safety filter in the offline moving-world loop (issue 18, item 2).

What stays as it was (Table 2, the static loop, the point model, the filter switched off), that
the loop hands the filter what the node would (rebuilt from the trace and the world, through
the node's scalar kernel), and what the filter buys: no contact while moving.
"""

import math

from helpers import scenario_variations
import numpy as np
import pytest
from ripf_nav.core.params import PlannerParams, safety_params, SimulationParams
from ripf_nav.core.perception.obstacle_tracks import (TrackParams, TrackTable, update_tracks,
                                                      velocities_at)
from ripf_nav.core.safety.filter_scalar_kernel import safety_filter
from ripf_nav.core.safety.passive_filter import (BRAKING, NOT_LEAVING, Obstacles, SAFETY_STATES,
                                                 SLOWED, tracked_obstacles, YIELDING)
from ripf_nav.core.simulation.bench_runs import (bench_maps, BenchSetup, run_methods,
                                                 world_variations)
from ripf_nav.core.simulation.offline_loop import COLLISION, OBSTACLE_RATE, simulate
from ripf_nav.core.simulation.scan_sensor import ScanSensor
from ripf_nav.core.simulation.scenarios import parse_scenario
from ripf_nav.core.simulation.world import WorldBatch
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario

START = {'x': 0.0, 'y': 0.0, 'yaw': 0.0}
GOAL = {'x': 4.0, 'y': 0.0}


def scenario(obstacles, walls=None):
    """Return a 4 m run along y = 0 among ``obstacles`` (scenario YAML entries), ``walls``."""
    spec = {'name': 't', 'frame_id': 'world', 'start': START, 'goal': GOAL,
            'obstacles': obstacles}
    if walls is not None:
        spec['walls'] = walls
    return parse_scenario(spec)


def run(scene, record=False, trials=1, **overrides):
    """Unicycle trials of ri-apf in ``scene``'s world; ``overrides`` planner/sim fields."""
    params, sim = effective_params(scene, overrides={'model': 'unicycle', 'method': 'ri-apf',
                                                     **overrides})
    return simulate(np.tile([START['x'], START['y'], START['yaw']], (trials, 1)),
                    np.tile([GOAL['x'], GOAL['y']], (trials, 1)), None, None, params, sim,
                    record=record, world=WorldBatch([scene.world] * trials)), params, sim


def test_table2_seed0_and_the_static_loop_do_not_see_the_filter():
    """Table 2 seed 0 is 10 / 9 / 63; simulate without a world is bitwise the same either way."""
    scene = load_scenario('random_dense')
    methods = ('tapf', 'rt-apf', 'ri-apf')
    params = tuple(effective_params(scene, overrides={'method': m})[0] for m in methods)
    sim = effective_params(scene)[1]
    results, _, _ = run_methods(BenchSetup(scenario=scene, methods=methods, params=params,
                                           sim=sim, trials=100, seed=0))
    assert [int((results[m].outcome == 0).sum()) for m in methods] == [10, 9, 63]
    start, goal, centres, radii = bench_maps(scene, 3, 0)
    runs = []
    for flag in (True, False):
        planner = PlannerParams(method='ri-apf', safety_filter=flag)
        runs.append(simulate(start, goal, centres, radii, planner,
                             SimulationParams(model='unicycle', max_cycles=300), record=True))
    for name in ('outcome', 'path_length', 'cycles', 'final_position', 'min_clearance'):
        assert getattr(runs[0], name).tobytes() == getattr(runs[1], name).tobytes(), name
    assert runs[0].trace.keys() == runs[1].trace.keys()
    for key in runs[0].trace:
        assert runs[0].trace[key].tobytes() == runs[1].trace[key].tobytes(), key
    assert runs[0].safety_states is None and runs[1].safety_states is None


def test_the_point_model_in_a_moving_world_does_not_see_the_filter():
    """head_on: the person walks at the robot and turns off (400 cycles, 4 m at 1 cm)."""
    scene, worlds, start, goal = scenario_variations('head_on', 2)
    runs = []
    for flag in (True, False):
        params, sim = effective_params(scene, overrides={'model': 'point', 'method': 'ri-apf',
                                                         'safety_filter': flag,
                                                         'max_cycles': 400})
        runs.append(simulate(start, goal, None, None, params, sim, record=True,
                             world=WorldBatch(worlds)))
    assert (runs[0].person_clearance < 1.0).all()        # she came near: the filter would act
    assert runs[0].trace.keys() == runs[1].trace.keys()
    for key in runs[0].trace:
        assert runs[0].trace[key].tobytes() == runs[1].trace[key].tobytes(), key
    for name in ('outcome', 'cycles', 'path_length', 'min_clearance', 'person_clearance'):
        assert getattr(runs[0], name).tobytes() == getattr(runs[1], name).tobytes(), name
    assert runs[0].safety_states is None


#: crossing, seed 0, variations 0-5, unicycle, ri-apf, markers: simulate at 09623dd (before
#: the filter was wired in; the lists' finite-difference tracks then: obstacle_tracker difference)
BEFORE_CROSSING = {
    'cycles': [605, 547, 570, 581, 570, 631],
    'path_length': [6.653012632556832, 6.006804989342302, 6.268640738400173,
                    6.386041720705219, 6.265728211947523, 6.937576824968645],
    'min_clearance': [0.46647189172551173, 0.35722585967869414, 0.28733551081296893,
                      0.464938613664061, 0.4739103515556118, 0.21019242516021563],
    'final_position': [[4.950349718131001, 1.99409665261661],
                       [4.950032700645885, 1.9981919637016188],
                       [4.950019025945791, 1.998620785516152],
                       [4.950123468259648, 1.9964883648319185],
                       [4.950096869392807, 1.996889123017312],
                       [4.950662014389542, 1.9918905502096436]]}
#: head_on, seed 0, variation 0, unicycle, scan (sensor seed 0), 300 cycles, at 09623dd (the
#: finite-difference scan tracks then: scan_tracker difference)
BEFORE_HEAD_ON_SCAN = {'cycles': [300], 'path_length': [3.2998074801080937],
                       'min_clearance': [0.3939093362956745],
                       'final_position': [[2.3344628252255326, 1.378970609147071]]}


def _assert_as_before(result, before):
    assert result.cycles.tolist() == before['cycles']
    for name in ('path_length', 'min_clearance', 'final_position'):
        np.testing.assert_allclose(getattr(result, name), before[name], rtol=0, atol=1e-9,
                                   err_msg=name)


def test_switched_off_the_moving_loop_is_as_before():
    scene, worlds, start, goal = scenario_variations('crossing', 6)
    params, sim = effective_params(scene, overrides={'model': 'unicycle', 'method': 'ri-apf',
                                                     'safety_filter': False,
                                                     'obstacle_tracker': 'difference'})
    off = simulate(start, goal, None, None, params, sim, world=WorldBatch(worlds))
    _assert_as_before(off, BEFORE_CROSSING)
    assert (off.outcome == 0).all() and off.safety_states is None
    scene = load_scenario('head_on')
    world = world_variations(scene, 1, 0)[0]
    params, sim = effective_params(scene, overrides={'model': 'unicycle', 'method': 'ri-apf',
                                                     'safety_filter': False, 'max_cycles': 300,
                                                     'scan_tracker': 'difference'})
    result = simulate(np.asarray(scene.start, float)[None], np.asarray(scene.goal, float)[None],
                      None, None, params, sim, world=WorldBatch([world]),
                      sensor=ScanSensor(world, seed=0))
    _assert_as_before(result, BEFORE_HEAD_ON_SCAN)


def _marker_view(world, times):
    """Oracle: the 10 Hz lists' true positions, their ages and update_tracks' velocities."""
    batch = WorldBatch([world])
    keys = tuple(f'0/{i}' for i in range(world.count))
    tracks, listed, stamp = TrackTable.empty(), None, None
    period = 1.0 / OBSTACLE_RATE
    for time in times:
        if stamp is None or time >= stamp + period - 1e-9:
            stamp = time
            listed = batch.centres_at(time)[0]
            tracks, _, _ = update_tracks(tracks, time, keys, listed, TrackParams())
        yield listed, velocities_at(tracks, time, TrackParams(), keys=keys), time - stamp


def test_the_loop_hands_the_filter_what_the_node_would():
    """
    Each cycle's command is the node's scalar filter of the guarded command, inputs rebuilt.

    From the trace and the world: the pose as recorded, v from the last two poses projected on
    the heading, the 10 Hz list's positions with its age as latency, and every wall circle.
    A person crosses in front of the robot, then a wall stands across its way (no repulsion,
    no clearance guard: only the filter stops it there).  One trial goes through the scalar
    kernel, a batch through the batched one: the same trace, bit for bit.
    """
    scene = scenario([{'x': 1.5, 'y': 2.5, 'radius': 0.25, 'velocity': [0.0, -0.5]}],
                     walls=[[3.0, -1.0, 3.0, 1.0]])
    bare = {'k_rep': 0.0, 'clearance_guard': False, 'max_cycles': 360}
    result, params, sim = run(scene, record=True, **bare)
    batch, _, _ = run(scene, record=True, trials=2, **bare)
    for key, value in result.trace.items():
        assert value.tobytes() == np.ascontiguousarray(batch.trace[key][:, :1]).tobytes(), key
    trace = result.trace
    cycles = len(trace['command'])
    times = [k * sim.dt for k in range(cycles)]
    safety, stopping = safety_params(params)
    walls = scene.world.wall_circles(0.15)
    yaw = np.concatenate([[START['yaw']], trace['yaw'][:, 0]])
    position = trace['position'][:, 0]
    states, kept = [], NOT_LEAVING
    for k, (listed, velocity, age) in enumerate(_marker_view(scene.world, times)):
        step = position[k] - position[k - 1] if k else np.zeros(2)
        measured = (step[0] * math.cos(yaw[k]) + step[1] * math.sin(yaw[k])) / sim.dt
        assert trace['measured_v'][k, 0] == pytest.approx(measured, abs=1e-12)
        people = tracked_obstacles(listed, scene.world.radii, velocity, 0.0, safety)
        obstacles = Obstacles(*(np.concatenate([a, b]) for a, b in zip(
            people, Obstacles.static(*walls))))
        expected = safety_filter(tuple(trace['safety_in'][k, 0]),
                                 (position[k, 0], position[k, 1], yaw[k]), measured, age,
                                 sim.dt, obstacles, params.robot_radius,
                                 (params.v_max, params.omega_max), stopping, safety,
                                 kept=kept)
        kept = expected.leaving
        assert tuple(trace['command'][k, 0]) == pytest.approx((expected.v, expected.omega),
                                                              abs=1e-12), k
        assert SAFETY_STATES[trace['safety'][k, 0]] == expected.state, k
        states.append(trace['safety'][k, 0])
    # the inputs decided something: the filter slowed or stopped the robot, not only passed
    assert {SLOWED, BRAKING, YIELDING} & set(states)


def test_every_filtered_command_is_within_the_limits():
    """In ward (people, walls), and with a person walking at a robot only the filter guards."""
    scene = load_scenario('ward')
    params, sim = effective_params(scene, overrides={'model': 'unicycle', 'method': 'ri-apf',
                                                     'max_cycles': 300})
    worlds = world_variations(scene, 2, 0)
    ward = simulate(np.tile(np.asarray(scene.start, float), (2, 1)),
                    np.tile(np.asarray(scene.goal, float), (2, 1)), None, None, params, sim,
                    record=True, world=WorldBatch(worlds))
    walker = scenario([{'x': 3.5, 'y': 0.0, 'radius': 0.25, 'velocity': [-0.5, 0.0]}])
    alone, _, _ = run(walker, record=True, k_rep=0.0, clearance_guard=False, max_cycles=200)
    # every running cycle counted once, in one state
    for result in (ward, alone):
        assert (result.safety_states.sum(axis=1) == result.cycles).all()
    for result in (ward, alone):
        command, incoming, state = (result.trace[k] for k in ('command', 'safety_in',
                                                              'safety'))
        assert np.isfinite(command).all()
        v, omega = command[..., 0], command[..., 1]
        assert (v >= 0.0).all() and (v <= params.v_max).all()
        assert (np.abs(omega) <= params.omega_max).all()
        others = state != YIELDING            # only yielding may exceed the incoming command
        assert (v[others] <= np.maximum(incoming[..., 0][others], 0.0)).all()
        assert (np.abs(omega[others]) <= np.abs(incoming[..., 1][others])).all()
        assert (v < incoming[..., 0]).any()           # the filter limited the command
    # leaving her lane it drove at v_max, turning against the incoming command
    assert (alone.trace['safety'] == YIELDING).any()
    command, incoming = alone.trace['command'][:, 0], alone.trace['safety_in'][:, 0]
    assert command[:, 0].max() == params.v_max
    assert (np.sign(command[:, 1]) * np.sign(incoming[:, 1]) < 0).any()


@pytest.mark.parametrize('obstacle', ['disc', 'wall'])
def test_a_static_obstacle_stops_the_robot_that_nothing_else_stops(obstacle):
    """No repulsion, no clearance guard: the robot drives into it unless the filter acts."""
    if obstacle == 'disc':
        scene = scenario([{'x': 2.0, 'y': 0.0, 'radius': 0.3}])
    else:
        scene = scenario([], walls=[[2.0, -1.0, 2.0, 1.0]])
    for flag in (False, True):
        result, params, _ = run(scene, safety_filter=flag, k_rep=0.0, clearance_guard=False,
                                max_cycles=250)
        if not flag:
            assert result.outcome[0] == COLLISION and not result.stationary[0]
        else:
            assert result.outcome[0] != COLLISION
            assert 0.0 < result.min_clearance[0] < 0.2
            assert result.safety_states[0, BRAKING] > 0


def test_a_person_walking_at_the_robot_never_meets_it_moving():
    """
    A person walks down the robot's line towards it; no repulsion, no clearance guard.

    Without the filter the robot drives into her; with it, a contact (if any) finds it at rest.
    With a robot that stops at 2.5 m/s^2 (``decel``) the filter gets it out of her lane in
    time.
    """
    scene = scenario([{'x': 3.5, 'y': 0.0, 'radius': 0.25, 'velocity': [-0.5, 0.0]}])
    bare = {'k_rep': 0.0, 'clearance_guard': False, 'max_cycles': 250}
    off, _, _ = run(scene, safety_filter=False, **bare)
    assert off.outcome[0] == COLLISION and not off.stationary[0]
    on, _, _ = run(scene, **bare)
    assert not (on.outcome[0] == COLLISION and not on.stationary[0])
    assert on.safety_states[0, YIELDING] + on.safety_states[0, BRAKING] > 0
    quick, _, _ = run(scene, stopping_model='decel', **bare)
    assert quick.outcome[0] != COLLISION and quick.min_clearance[0] > 0.0


def test_kalman_list_tracks_hand_the_filter_their_sigmas_and_keep_head_on_safe():
    # obstacle_tracker kalman in the offline loop: the MarkerObserver's Kalman tracks feed the
    # filter each person's position sigma; head_on's walkers are passed without a contact
    # while moving, as with the finite differences
    scene, worlds, start, goal = scenario_variations('head_on', 4)
    runs = {}
    for tracker in ('difference', 'kalman'):
        params, sim = effective_params(scene, overrides={'model': 'unicycle',
                                                         'method': 'ri-apf',
                                                         'obstacle_tracker': tracker})
        runs[tracker] = simulate(start, goal, None, None, params, sim, world=WorldBatch(worlds))
    for run in runs.values():
        assert not np.any((run.outcome == COLLISION) & ~run.stationary)
        assert (run.person_clearance > 0.0).all()
    # the trackers differ: the Kalman tracks are not the finite differences under a new name
    assert runs['kalman'].path_length.tobytes() != runs['difference'].path_length.tobytes()

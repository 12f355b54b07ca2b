"""
A person stays a person for ``person_memory`` after her track last read as walking.

A person who slows to turn round, stops beside the robot, or whose scan cluster merges with a
wall's (put at rest) may walk on at ``person_max_accel``: read by her speed alone she was a post
for the filter, without growth, in the moments it needed it (issue 18: the ward's nurse turning
at her lane's end; BENCHMARKS.md "Walls that walk").  Oracles: the track's own times (a closed
form of when it last walked), the filter's ``moving`` flag from the rule, and the one-trial and
batched scan sensors agreeing bit for bit on the simulated LiDAR.
"""

import math

import numpy as np
import pytest

from ripf_nav.core.params import PlannerParams, SafetyFilterParams
from ripf_nav.core.perception.obstacle_tracks import (at_rest, inherit_velocities,
                                                      mark_walkers, TrackParams, TrackTable,
                                                      update_tracks, walked_times)
from ripf_nav.core.perception.obstacle_view import KnownObstacles, SCAN_TRACKS
from ripf_nav.core.safety.passive_filter import tracked_obstacles
from ripf_nav.core.safety.perceived import perceived_obstacles
from ripf_nav.core.simulation.scenarios import parse_scenario
from test_scan_surfaces import Batch, OneTrial            # the sensors, cycle by cycle

PARAMS = TrackParams()


def _walk_then_stop():
    """Return the tables of a track that walks +x at 0.5 m/s for 1 s (10 Hz), then stands."""
    table, tables = TrackTable.empty(), []
    for k in range(40):
        t = 0.1 * k
        x = 0.5 * min(t, 1.0)
        table, _, _ = update_tracks(table, t, ['p', 'post'], np.array([[x, 0.0], [3.0, 0.0]]),
                                    PARAMS)
        table = mark_walkers(table, t, PARAMS)
        tables.append((round(t, 1), table))
    return tables


def test_a_track_remembers_when_it_last_walked():
    tables = _walk_then_stop()
    walked = {t: table.walked().tolist() for t, table in tables}
    # the post never walks; the walker's filtered speed passes 0.2 m/s within a few lists and
    # falls below it after she stops (hold 0.2 s, then a decay of 0.3 s)
    assert all(w[1] == -math.inf for w in walked.values())
    last = walked[3.9][0]
    assert 1.0 <= last <= 1.5, last
    assert all(w[0] == last for t, w in walked.items() if t >= last)
    first = min(t for t, w in walked.items() if w[0] > -math.inf)
    assert first <= 0.5


def test_the_filter_keeps_her_a_person_for_person_memory():
    tables = dict(_walk_then_stop())
    table = tables[3.9]
    last = table.walked()[0]
    centres, radii = table.positions, np.array([0.25, 0.1])
    standing = np.zeros((2, 2))                                # both read still now
    for memory, now, person in ((3.0, last + 2.9, True), (3.0, last + 3.1, False),
                                (0.0, last + 0.1, False)):
        params = SafetyFilterParams(person_memory=memory)
        moving = tracked_obstacles(centres, radii, standing, 0.0, params,
                                   now - table.walked()).moving
        assert moving.tolist() == [person, False], (memory, now)
    # without the times: speed alone, as before
    assert not tracked_obstacles(centres, radii, standing, 0.0, SafetyFilterParams()).moving.any()


def test_at_rest_and_inheritance_keep_the_time_a_restart_starts_it_again():
    tables = dict(_walk_then_stop())
    table = tables[2.0]
    last = table.walked()[0]
    rested = at_rest(table, ['p'])                    # her cluster merged with a wall's
    assert rested.walked()[0] == last and not rested.velocities[0].any()
    # a new track started where she was takes her time with her velocity
    fresh, _, _ = update_tracks(TrackTable.empty(), 2.1, ['q'], np.array([[0.55, 0.0]]), PARAMS)
    moving = table.velocities[:1] * 0 + [[0.4, 0.0]]
    fresh = inherit_velocities(fresh, np.array([True]), fresh.positions, table.positions[:1],
                               moving, np.zeros(1, np.int64), np.zeros(1, np.int64), 2.1,
                               SCAN_TRACKS, table.walked()[:1])
    assert fresh.walked()[0] == last
    # her id reused 5 m away: the track starts over, walked now (a jump too fast to believe
    # is a person standing where measured, issue 18's bad input), not at her old time
    jumped, _, events = update_tracks(table, 2.1, ['p', 'post'],
                                      np.array([[5.5, 0.0], [3.0, 0.0]]), PARAMS)
    assert events and jumped.walked()[0] == 2.1 != last
    assert jumped.walked()[1] == table.walked()[1]      # the post keeps its own


def test_the_nodes_view_keeps_a_marker_person_who_stopped():
    tables = dict(_walk_then_stop())
    table = tables[3.0]
    known = KnownObstacles(table.positions.copy(), np.array([0.25, 0.1]), ('p', 'post'),
                           np.full(2, 3.0), None, table)
    obstacles, age = perceived_obstacles(known, np.zeros((0, 2)), np.zeros(0), (),
                                         TrackTable.empty(), None, 3.0,
                                         SafetyFilterParams(person_memory=3.0))
    assert obstacles.moving.tolist() == [True, False] and age == 0.0
    obstacles, _ = perceived_obstacles(known, np.zeros((0, 2)), np.zeros(0), (),
                                       TrackTable.empty(), None, 3.0,
                                       SafetyFilterParams(person_memory=0.0))
    assert obstacles.moving.tolist() == [False, False]


def _stopping_person_view(sensor_factory):
    """Return since-walked and speed of a person who walks 2 s, then stands, 1.5 m away."""
    scene = parse_scenario({
        'name': 'stop', 'frame_id': 'world', 'start': {'x': 0.0, 'y': 0.0, 'yaw': 0.0},
        'goal': {'x': 4.0, 'y': 0.0},
        'obstacles': [{'x': 1.5, 'y': -1.0, 'radius': 0.25, 'path': [[1.5, 0.0]],
                       'speed': 0.5, 'after': 'stop'}],
        'bounds': [-1.0, 5.0, -3.0, 3.0], 'limits': {'v_max': 0.22, 'omega_max': 2.84},
        'params': {}})
    sensor = sensor_factory(scene.world)
    sensor.follow(PlannerParams())
    since, speed = [], []
    for k in range(80):
        time = 0.1 * k
        view = sensor.filter_view_at(time, np.array([0.0, 0.0, 0.0]))
        on_her = np.linalg.norm(view[0] - scene.world.centres_at(time)[0], axis=1) < 0.35
        since.append(float(view[3][on_her].min()) if on_her.any() else math.inf)
        speed.append(float(np.hypot(*view[2][on_her].T).max()) if on_her.any() else 0.0)
    return np.array(since), np.array(speed)


@pytest.mark.parametrize('sensor', [OneTrial, Batch], ids=['one_trial', 'batch'])
def test_scan_tracks_remember_a_person_who_stopped(sensor):
    since, speed = _stopping_person_view(sensor)
    walking, standing = slice(10, 20), slice(45, 80)             # 1-2 s; 4.5-8 s
    assert since[walking].max() <= 0.25                          # walking: marked each scan
    assert speed[standing].max() < 0.05                          # standing: a post by speed
    last = 0.1 * np.arange(80)[standing] - since[standing]       # she stopped at 2 s; her
    assert np.all((last >= 2.0) & (last <= 3.0)), last           # track slowed after it
    assert since[45] < 3.0 < since[-1]                            # a person 3 s longer, then not
    other, _ = _stopping_person_view(Batch if sensor is OneTrial else OneTrial)
    np.testing.assert_array_equal(since, other)                  # the two sensors agree


def test_the_offline_marker_observer_remembers_her_too():
    # the markers + unicycle/dynamics models: 10 Hz lists of the true positions; the fast
    # path (one track row per disc, in order) gives what the lookup by key gives
    from ripf_nav.core.simulation.offline_loop import MarkerObserver
    from ripf_nav.core.simulation.world import WorldBatch
    scene = parse_scenario({
        'name': 'stop', 'frame_id': 'world', 'start': {'x': 0.0, 'y': 0.0, 'yaw': 0.0},
        'goal': {'x': 4.0, 'y': 0.0},
        'obstacles': [{'x': 1.5, 'y': -1.0, 'radius': 0.25, 'path': [[1.5, 0.0]],
                       'speed': 0.5, 'after': 'stop'}, {'x': 3.0, 'y': 1.0, 'radius': 0.2}],
        'bounds': [-1.0, 5.0, -3.0, 3.0], 'limits': {'v_max': 0.22, 'omega_max': 2.84},
        'params': {}})
    observer = MarkerObserver(WorldBatch([scene.world, scene.world]))
    since = []
    for k in range(80):
        time = 0.1 * k
        observer(time, False)
        fast = observer.walked_since(time)
        keys = observer.keys[::-1]                               # not the table's order
        np.testing.assert_array_equal(
            time - walked_times(observer.tracks, keys)[::-1].reshape(fast.shape), fast)
        since.append(fast[0])
    since = np.array(since)
    assert np.all(since[:, 1] == math.inf)                        # the post never walked
    assert since[15, 0] <= 0.1 and 2.0 < since[50, 0] < 3.0 < since[-1, 0]   # stopped at 2 s

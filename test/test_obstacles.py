"""
Known obstacles as the planner uses them: tracks from marker ns/id, wall chains, ``predict``.

Oracles: closed forms of a constant-velocity walker and of the closest approach, and the
``static`` path itself (``predict`` with zero velocities must equal it bit for bit).
"""

import math

import numpy as np
import pytest
from ripf_nav.core.params import PlannerParams
from ripf_nav.core.perception.obstacle_view import (chain_labels, KnownObstacles, obstacle_view,
                                                    update_known)
from ripf_nav.core.session import NavigationSession, Pose2D


def walker_lists(velocity=(0.0, -0.7), start=(2.5, 4.5), count=30, period=0.1):
    """Return a person at 10 Hz as the sim publishes it, a still post and a 3-circle wall."""
    keys = ('obstacles/0', 'obstacles/1', 'wall_0/0', 'wall_0/1', 'wall_0/2')
    lists = []
    for k in range(count):
        t = 100.0 + k * period
        person = np.add(start, np.multiply(velocity, k * period))
        centres = np.array([person, (4.0, 1.0), (1.0, -1.0), (1.3, -1.0), (1.6, -1.0)])
        lists.append((t, centres, np.array([0.25, 0.2, 0.15, 0.15, 0.15]), keys))
    return lists


def known_after(lists):
    known = KnownObstacles()
    for t, centres, radii, keys in lists:
        known, events = update_known(known, centres, radii, keys, np.full(len(keys), t))
        assert events == ()
    return known


def test_wall_namespaces_are_chains_and_other_markers_stand_alone():
    assert chain_labels(['obstacles/0', 'obstacles/1']) is None
    assert chain_labels(['wall_0/0']) is None                   # one circle: no chain
    labels = chain_labels(['obstacles/0', 'wall_0/0', 'wall_0/1', 'wall_1/0', 'wall_1/1',
                           'obstacles/1'])
    assert list(labels) == [0, 1, 1, 3, 3, 5]


def test_a_wall_chain_repels_like_its_nearest_circle():
    known = known_after(walker_lists(count=1))
    params = PlannerParams()
    centres, radii, guard_centres, guard_radii = obstacle_view(known, (1.35, -0.5), (0.0, 0.0),
                                                               100.0, params)
    assert len(radii) == 3                                        # person, post, wall
    assert [tuple(c) for c in centres] == [(2.5, 4.5), (4.0, 1.0), (1.3, -1.0)]
    assert len(guard_radii) == 5                                  # the guard sees every circle


def test_predict_with_still_obstacles_is_static_bit_for_bit():
    lists = walker_lists(velocity=(0.0, 0.0))
    known = known_after(lists)
    static = obstacle_view(known, (0.5, 2.0), (0.22, 0.0), 103.05, PlannerParams())
    predict = obstacle_view(known, (0.5, 2.0), (0.22, 0.0), 103.05,
                            PlannerParams(moving_obstacles='predict'))
    for a, b in zip(static, predict):
        assert np.array_equal(a, b)


def test_predict_places_a_crossing_person_at_its_closest_approach():
    lists = walker_lists()
    known = known_after(lists)
    now = lists[-1][0] + 0.05
    robot, robot_velocity = np.array([1.0, 2.0]), np.array([0.22, 0.0])
    horizon = 4.0
    params = PlannerParams(moving_obstacles='predict', prediction_horizon=horizon)
    centres, radii, guard_centres, _ = obstacle_view(known, robot, robot_velocity, now, params)
    velocity = known.tracks.velocities[0]
    assert velocity == pytest.approx((0.0, -0.7), abs=0.01)      # settled after 3 s of lists
    # the guard: where the person is now (last list + 0.05 s of walking)
    last = lists[-1][1][0]
    assert guard_centres[0] == pytest.approx(last + velocity * 0.05, abs=1e-12)
    # closed form: relative position r, relative velocity w, t* = -(r.w)/|w|^2 in [0, horizon]
    r = guard_centres[0] - robot
    w = velocity - robot_velocity
    t_star = min(max(-np.dot(r, w) / np.dot(w, w), 0.0), horizon)
    assert 0.0 < t_star < horizon
    assert centres[0] == pytest.approx(guard_centres[0] + velocity * t_star, abs=1e-12)
    # the post stands where it is, the wall is its nearest circle
    assert tuple(centres[1]) == (4.0, 1.0)


def test_bad_stamps_reject_the_list_with_a_reason():
    session = NavigationSession(PlannerParams())
    centres, radii = np.array([[1.0, 1.0]]), np.array([0.2])
    reason = session.set_obstacles(centres, radii, ('obstacles/0',), np.array([math.nan]))
    assert reason is not None and 'stamp' in reason
    reason = session.set_obstacles(centres, radii, ('obstacles/0', 'obstacles/1'),
                                   np.array([1.0, 2.0]))
    assert reason is not None and '2 keys' in reason
    assert len(session.radii) == 0                               # the list was not taken


def test_the_session_tracks_markers_and_steers_by_the_prediction():
    lists = walker_lists()
    runs = {}
    for mode in ('static', 'predict'):
        session = NavigationSession(PlannerParams(moving_obstacles=mode))
        assert session.set_goal(5.0, 2.0, 'world', 99.0) is None
        for t, centres, radii, keys in lists[:25]:
            assert session.set_obstacles(centres, radii, keys, np.full(len(keys), t)) is None
        command, rejection = session.on_pose(Pose2D(1.8, 2.0, 0.0, 102.45), 'world', 102.45)
        assert rejection is None
        runs[mode] = command
        assert session.diagnostics(102.45)['tracked_obstacles'] == 5
    # static: the person (1.08 m away) is outside d* = 1 m; predict: it will cross 0.7 m ahead
    assert runs['static'] == (0.22, 0.0) or abs(runs['static'][1]) < 1e-9
    assert abs(runs['predict'][1]) > 0.1


def test_scan_clusters_are_tracked_and_predict_moves_them():
    """A person seen only by the LiDAR: its cluster's track gives predict a velocity."""
    from ripf_nav.core.simulation.lidar import LidarParams, simulate_scan
    rng = np.random.default_rng(4)
    lidar = LidarParams()

    def person(times):                      # walks down across the robot's path at 0.7 m/s
        times = np.asarray(times, float)
        return np.stack([np.full_like(times, 2.0), 3.5 - 0.7 * (times - 100.0)], axis=1)[:, None]

    runs = {}
    for mode in ('static', 'predict'):
        session = NavigationSession(PlannerParams(use_scan=True, moving_obstacles=mode))
        assert session.set_goal(5.0, 2.0, 'world', 99.0) is None
        t = 99.0
        while t < 101.45:                   # poses at 100 Hz, scans at 5 Hz once swept
            session.on_pose(Pose2D(1.0, 2.0, 0.0, t), 'world', t)
            if t >= 100.2 and abs((t - 100.0) / 0.2 - round((t - 100.0) / 0.2)) < 1e-6:
                scan = simulate_scan(t - 0.2, np.array([1.0, 2.0, 0.0]), person,
                                     np.array([0.25]), np.zeros((0, 4)), lidar, rng)
                assert session.on_scan(scan, 'base_scan', t) is None
            t = round(t + 0.01, 6)
        assert session.diagnostics(t)['tracked_obstacles'] >= 1
        runs[mode] = session._obstacles((1.0, 2.0), 0.0, t)
    static_centre, predict_centre = runs['static'][0][0], runs['predict'][0][0]
    # the scan circle sits at the person's side (the robot's left); predict moves it down
    assert static_centre[1] > 2.3
    assert predict_centre[1] < static_centre[1] - 0.1
    assert len(runs['predict'][2]) > len(runs['static'][2])    # the guard sees both

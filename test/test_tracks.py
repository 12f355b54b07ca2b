"""
Obstacle tracks (:mod:`ripf_nav.core.perception.obstacle_tracks`): stamps, stops, reuse.

Oracles: the first-order filter's closed form for a constant-velocity obstacle (error
``|u| exp(-(t - t0) / tau)`` whatever the stamps' jitter), stated bounds for stopping and noisy
obstacles, and a loop-by-loop reading of :func:`associate`'s definition.
"""

import math

from benchmarks.scan_tracks import run
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from ripf_nav.core.perception.obstacle_tracks import (associate, track_circles, TrackParams,
                                                      TrackTable, update_tracks, velocities_at)
from ripf_nav.core.schema import ParameterError
from ripf_nav.core.simulation.lidar import LidarParams

PARAMS = TrackParams()


def feed(times, positions, key='obstacles/3', params=PARAMS, table=None):
    """Run one obstacle through update_tracks; return the table, velocities and events."""
    table = TrackTable.empty() if table is None else table
    velocities, events = [], []
    for t, p in zip(times, positions):
        table, v, e = update_tracks(table, t, [key], [p], params)
        velocities.append(v[0])
        events.extend(e)
    return table, np.array(velocities), events


def jittered(count, rng, period=0.1, jitter=0.03):
    return period * np.arange(count) + rng.uniform(-jitter, jitter, count)


@pytest.mark.parametrize('seed', range(5))
def test_constant_velocity_at_10_hz_with_jittered_stamps_follows_the_closed_form(seed):
    rng = np.random.default_rng(seed)
    speed, heading = rng.uniform(0.5, 1.5), rng.uniform(-math.pi, math.pi)
    u = speed * np.array([math.cos(heading), math.sin(heading)])
    times = jittered(30, rng)
    start = rng.uniform(-5.0, 5.0, 2)
    _, v, events = feed(times, start + times[:, None] * u)
    assert events == []
    assert np.array_equal(v[0], [0.0, 0.0])                     # a new key starts at zero
    expected = u * (1.0 - np.exp(-(times - times[0]) / PARAMS.velocity_filter))[:, None]
    assert np.allclose(v, expected, rtol=0.0, atol=1e-9), np.abs(v - expected).max()
    # stated: within 5 % of the speed after 10 lists (0.94 s at least; exp(-0.94/0.3) < 0.05)
    assert np.all(np.hypot(*(v[10:] - u).T) <= 0.05 * speed)


def test_noisy_positions_give_a_velocity_within_6_cm_per_s_after_20_lists():
    rng = np.random.default_rng(11)
    u = np.array([0.8, -0.6])
    errors = []
    for _ in range(20):
        times = jittered(40, rng)
        positions = times[:, None] * u + rng.normal(0.0, 0.002, (40, 2))   # mocap: 2 mm
        _, v, _ = feed(times, positions)
        errors.append(np.hypot(*(v[20:] - u).T).max())
    assert max(errors) < 0.06, max(errors)


def test_a_stopping_obstacle_is_below_5_cm_per_s_within_1_2_s_and_never_speeds_up():
    rng = np.random.default_rng(3)
    times = jittered(60, rng)
    stop = 2.0
    x = np.minimum(times, stop) * 1.0                            # 1 m/s, then still
    _, v, _ = feed(times, np.stack([x, np.zeros_like(x)], axis=1))
    speed = np.hypot(*v.T)
    assert speed[times < stop].max() > 0.95
    after = times > stop + 0.1
    assert np.all(np.diff(speed[after]) <= 1e-12)                # decays monotonically
    assert np.all(speed[times >= stop + 1.2] < 0.05), speed[times >= stop + 1.2]
    assert np.all(speed[times >= stop + 3.0] < 1e-4)


def test_a_list_that_stops_coming_decays_only_after_the_hold():
    times = 0.1 * np.arange(20)
    table, v, _ = feed(times, np.stack([times, 0 * times], axis=1))
    last = times[-1]
    held = velocities_at(table, last + PARAMS.track_hold, PARAMS)
    assert np.array_equal(held, table.velocities) and held[0, 0] > 0.99
    assert np.hypot(*velocities_at(table, last + 1.1, PARAMS)[0]) < 0.05
    with pytest.raises(ValueError, match='now'):
        velocities_at(table, math.nan, PARAMS)
    other, _, _ = update_tracks(table, last, ['b/1'], [[5.0, 5.0]], PARAMS)
    ordered = velocities_at(other, last + 0.1, PARAMS, keys=['b/1', 'gone/0', 'obstacles/3'])
    assert np.array_equal(ordered, [[0.0, 0.0], [0.0, 0.0], table.velocities[0]])


def test_a_slow_obstacle_is_not_mistaken_for_a_stopped_one():
    """3 mm per list is under still_distance; the displacement accumulates from the anchor."""
    times = 0.1 * np.arange(60)
    _, v, _ = feed(times, np.stack([0.03 * times, 0 * times], axis=1))
    assert np.all(np.abs(v[40:, 0] - 0.03) < 1e-3), v[40:, 0]


def test_an_id_reused_far_away_restarts_the_track_at_zero_with_an_event():
    times = 0.1 * np.arange(20)
    table, v, _ = feed(times, np.stack([times, 0 * times], axis=1))
    assert v[-1, 0] > 0.95
    table, v2, events = update_tracks(table, 2.0, ['obstacles/3'], [[6.9, 0.0]], PARAMS)
    assert events == ('track obstacles/3 restarted: implied speed 50.0 m/s > 3.0',)
    assert np.array_equal(v2, [[0.0, 0.0]])
    table, v3, events = update_tracks(table, 2.1, ['obstacles/3'], [[6.9, 0.1]], PARAMS)
    assert events == () and np.allclose(v3, [[0.0, 1.0 - math.exp(-0.1 / 0.3)]])


def test_out_of_order_and_repeated_stamps_change_nothing_and_a_clock_jump_back_restarts():
    times = 0.1 * np.arange(10)
    table, v, _ = feed(times, np.stack([times, 0 * times], axis=1))
    for stamp, x in ((0.9, 5.0), (0.85, -3.0), (0.2, 0.0)):     # repeated, older, much older
        again, v_again, events = update_tracks(table, stamp, ['obstacles/3'], [[x, 0.0]],
                                               PARAMS)
        assert events == ()
        assert np.array_equal(v_again[0], v[-1])
        for name in ('positions', 'stamps', 'anchors', 'last_change', 'velocities'):
            assert np.array_equal(getattr(again, name), getattr(table, name)), name
    _, v_back, events = update_tracks(table, -5.0, ['obstacles/3'], [[0.0, 0.0]], PARAMS)
    assert events == ('track obstacles/3 restarted: stamp 5.900 s older than its last',)
    assert np.array_equal(v_back, [[0.0, 0.0]])


@pytest.mark.parametrize('centres, stamp, match', [
    ([[0.0, 0.0], [math.nan, 1.0]], 1.0, r'centres\[1\] = \[nan, 1.0\] is not finite'),
    ([[0.0, 0.0], [math.inf, 1.0]], 1.0, r'centres\[1\]'),
    ([[0.0, 0.0], [1.0, 1.0]], math.nan, r'stamp = nan is not finite'),
    ([[0.0, 0.0], [1.0, 1.0]], [1.0, math.inf], r'stamp\[1\] = inf is not finite'),
    ([[0.0, 0.0]], 1.0, r'centres has shape \(1, 2\), expected \(2, 2\)'),
    ([[0.0, 0.0], [1.0, 1.0]], 'soon', r"stamp = 'soon' is not a number"),
])
def test_bad_input_raises_a_value_error_naming_the_field(centres, stamp, match):
    with pytest.raises(ValueError, match=match):
        update_tracks(TrackTable.empty(), stamp, ['a/0', 'a/1'], centres, PARAMS)


def test_parameters_are_validated_by_the_schema():
    with pytest.raises(ParameterError, match='track_decay'):
        TrackParams(track_decay=0.0)
    with pytest.raises(ParameterError, match='max_track_speed'):
        TrackParams(max_track_speed=math.nan)


def test_a_track_absent_longer_than_the_timeout_is_forgotten():
    times = 0.1 * np.arange(10)
    table, _, _ = feed(times, np.stack([times, 0 * times], axis=1))
    other = [[9.0, 9.0]]
    short, _, _ = update_tracks(table, 1.5, ['x/1'], other, PARAMS)
    assert set(short.keys) == {'x/1', 'obstacles/3'}            # 0.6 s absent: kept
    _, v, _ = update_tracks(short, 1.6, ['obstacles/3'], [[1.6, 0.0]], PARAMS)
    assert v[0, 0] > 0.9                                         # and it continues
    gone, _, _ = update_tracks(table, 2.5, ['x/1'], other, PARAMS)
    assert gone.keys == ('x/1',)
    _, v, _ = update_tracks(gone, 2.6, ['obstacles/3'], [[2.6, 0.0]], PARAMS)
    assert np.array_equal(v, [[0.0, 0.0]])


def test_empty_lists_and_repeated_keys():
    table, v, events = update_tracks(TrackTable.empty(), 1.0, [], np.zeros((0, 2)), PARAMS)
    assert len(table) == 0 and v.shape == (0, 2) and events == ()
    table, v, events = update_tracks(table, 1.0, ['a/1', 'a/1', 'b/1'],
                                     [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], PARAMS)
    assert events == ('track a/1 not tracked: the key appears 2 times in one list',)
    assert table.keys == ('b/1',) and np.array_equal(v, np.zeros((3, 2)))
    kept, v, _ = update_tracks(table, 1.1, [], [], PARAMS)
    assert kept.keys == ('b/1',) and v.shape == (0, 2)


def test_many_obstacles_with_their_own_stamps_are_updated_together():
    rng = np.random.default_rng(5)
    n = 500
    u = rng.uniform(-1.0, 1.0, (n, 2))
    start = rng.uniform(-20.0, 20.0, (n, 2))
    keys = [f'people/{k}' for k in range(n)]
    table = TrackTable.empty()
    t0 = rng.uniform(0.0, 0.05, n)
    for k in range(30):
        stamps = t0 + 0.1 * k + rng.uniform(-0.02, 0.02, n)
        order = rng.permutation(n)                                # any order in the list
        table, v, _ = update_tracks(table, stamps[order], [keys[i] for i in order],
                                    start[order] + stamps[order, None] * u[order], PARAMS)
        if k == 0:
            first = stamps
    expected = u * (1.0 - np.exp(-(stamps - first) / PARAMS.velocity_filter))[:, None]
    slow = np.hypot(*u.T) * 0.07 < PARAMS.still_distance          # under 5 mm in a short step
    assert np.allclose(v[~slow[order]], expected[order][~slow[order]], atol=1e-9)
    assert np.all(np.hypot(*(v - u[order]).T) < 0.03)


KEYS = st.sampled_from(['a/1', 'a/2', 'b/1'])


@settings(max_examples=200, deadline=None)
@given(steps=st.lists(st.tuples(st.floats(-3.0, 3.0), st.lists(
    st.tuples(KEYS, st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)), max_size=4)), max_size=12))
def test_any_sequence_gives_finite_velocities_within_the_speed_limit(steps):
    table = TrackTable.empty()
    for stamp, rows in steps:
        keys = [r[0] for r in rows]
        table, v, _ = update_tracks(table, stamp, keys, [r[1:] for r in rows], PARAMS)
        assert v.shape == (len(rows), 2) and np.isfinite(v).all()
        assert np.all(np.hypot(*v.T) <= PARAMS.max_track_speed * (1 + 1e-12))
        assert len(set(table.keys)) == len(table.keys)
        assert np.isfinite(table.velocities).all()


def associate_by_definition(previous, current, gate):
    """Loop over the docstring's definition: the only candidate within the gate, both ways."""
    out = []
    for i, c in enumerate(current):
        within = [j for j, p in enumerate(previous) if math.dist(c, p) <= gate]
        if len(within) == 1:
            j = within[0]
            back = [k for k, d in enumerate(current) if math.dist(d, previous[j]) <= gate]
            out.append(j if back == [i] else -1)
        else:
            out.append(-1)
    return out


def test_associate_matches_only_unambiguous_pairs():
    gate = 0.4
    assert associate([[0, 0], [1, 0]], [[0.1, 0], [1.2, 0], [3, 3]], gate).tolist() == [0, 1, -1]
    # two previous within the gate of one cluster: ambiguous
    assert associate([[0, 0], [0.5, 0]], [[0.25, 0]], gate).tolist() == [-1]
    # one previous, two clusters within the gate: both new
    assert associate([[0, 0]], [[0.2, 0], [-0.2, 0]], gate).tolist() == [-1, -1]
    # a nearest neighbour beyond the gate; empty sides
    assert associate([[0, 0]], [[0.41, 0]], gate).tolist() == [-1]
    assert associate(np.zeros((0, 2)), [[0, 0]], gate).tolist() == [-1]
    assert associate([[0, 0]], np.zeros((0, 2)), gate).shape == (0,)
    with pytest.raises(ValueError, match=r'previous_centres\[0\]'):
        associate([[math.nan, 0]], [[0, 0]], gate)
    with pytest.raises(ValueError, match=r'centres has shape \(3,\), expected \(-1, 2\)'):
        associate([[0, 0]], [1.0, 2.0, 3.0], gate)
    with pytest.raises(ValueError, match='gate'):
        associate([[0, 0]], [[0, 0]], -1.0)


POINTS = st.lists(st.tuples(st.floats(-2, 2), st.floats(-2, 2)), max_size=8)


@settings(max_examples=300, deadline=None)
@given(previous=POINTS, current=POINTS, gate=st.floats(0.0, 1.5))
def test_associate_equals_its_definition(previous, current, gate):
    got = associate(np.array(previous).reshape(-1, 2), np.array(current).reshape(-1, 2), gate)
    assert got.tolist() == associate_by_definition(previous, current, gate)


def test_scan_clusters_keep_their_keys_between_scans_and_get_velocities():
    params = TrackParams(still_distance=0.03)
    rng = np.random.default_rng(2)
    table = TrackTable.empty()
    names = []
    for k in range(15):                                          # 5 Hz scans
        t = 0.2 * k
        person = np.array([-1.0 + 1.2 * t, 0.5])
        centres = np.array([person, [2.0, 2.0], [2.0, -2.0]]) + rng.normal(0, 0.01, (3, 2))
        table, keys, v, events = track_circles(table, t, centres[rng.permutation(3)], params)
        names.append(dict(zip(keys, v)))
        assert events == ()
    assert len(set().union(*names)) == 3                         # the same three keys all along
    person_key = min(names[-1], key=lambda key: -abs(names[-1][key][0]))
    assert abs(names[-1][person_key][0] - 1.2) < 0.1
    assert table.serial == 3


def test_scan_clusters_that_come_too_close_start_new_tracks():
    table = TrackTable.empty()
    table, keys0, _, _ = track_circles(table, 0.0, [[0.0, 0.0], [0.6, 0.0]], PARAMS)
    table, keys1, _, _ = track_circles(table, 0.2, [[0.0, 0.0], [0.6, 0.0]], PARAMS)
    assert keys1 == keys0
    # each is within the 0.4 m gate of both previous clusters
    table, keys2, v, _ = track_circles(table, 0.4, [[0.25, 0.0], [0.35, 0.0]], PARAMS)
    assert set(keys2).isdisjoint(keys0) and np.array_equal(v, np.zeros((2, 2)))
    assert set(table.keys) == set(keys2)                         # the unmatched ones dropped


@pytest.mark.parametrize('model', ['lds-01', 'lds-02'])
def test_simulated_scans_give_still_posts_no_speed_and_the_person_its_velocity(model):
    """End to end: simulated LiDAR, scan_to_circles, track_circles with for_scans()."""
    results = [run(seed, LidarParams(model=model), TrackParams.for_scans()) for seed in range(3)]
    assert all(r['post_speed'] == 0.0 for r in results), [r['post_speed'] for r in results]
    errors = np.concatenate([r['person_err'] for r in results])
    assert len(errors) > 20 and np.median(errors) < 0.1 and errors.max() < 0.35, errors


@pytest.mark.parametrize('inherit', [True, False])
def test_a_person_whose_cluster_splits_keeps_her_velocity(inherit):
    # her cluster walks -x at 0.5 m/s for five 5 Hz scans, then splits in two (both within the
    # gate of her track: an ambiguous association starts two new tracks) as a post comes into
    # view far away; the new tracks near her take her track's velocity at the new scan's time,
    # the post keeps zero
    from ripf_nav.core.perception.obstacle_view import SCAN_TRACKS
    table = TrackTable.empty()
    for k in range(5):
        t = 0.2 * k
        table, keys, _, _ = track_circles(table, t, np.array([[2.0 - 0.5 * t, 0.0]]),
                                          SCAN_TRACKS, inherit=inherit)
    (person,) = keys
    hers = velocities_at(table, 1.0, SCAN_TRACKS, [person])[0]
    assert hers[0] < -0.3
    split = np.array([[1.5, 0.08], [1.5, -0.08], [3.0, 3.0]])
    table, keys, velocities, _ = track_circles(table, 1.0, split, SCAN_TRACKS, inherit=inherit)
    assert person not in keys                     # ambiguous: new tracks
    np.testing.assert_array_equal(velocities_at(table, 1.0, SCAN_TRACKS, keys), velocities)
    if inherit:
        np.testing.assert_array_equal(velocities[:2], [hers, hers])
    else:
        assert not velocities[:2].any()           # as before: she reads 0 m/s
    assert not velocities[2].any()                # the post: zero either way

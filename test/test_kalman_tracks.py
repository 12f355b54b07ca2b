"""
Kalman tracks (:mod:`ripf_nav.core.perception.kalman_tracks`): the filter, association, life.

Oracles: the true state of a noise-free constant-velocity target; the discrete Riccati fixed
point of the 1-D filter iterated here in plain floats (the textbook form, not the module's
Joseph form); the process noise as the integral it discretises, by quadrature; the largest
eigenvalue by numpy; the beam times of a simulated LiDAR; the loop-by-loop reading of the
association rule; and who each measurement truly came from (never two people on one track).
"""

import dataclasses
import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from ripf_nav.core.perception.kalman_association import associate_pairs
from ripf_nav.core.perception.kalman_scan import mark_kalman_walkers, sweep_measurements
from ripf_nav.core.perception.kalman_tracks import (KalmanTable, KalmanTrackParams,
                                                    position_sigma, predict,
                                                    track_kalman_circles, tracks_at,
                                                    update_kalman_tracks)
from ripf_nav.core.schema import ParameterError
from ripf_nav.core.simulation.lidar import LidarParams, simulate_scan

MARKERS = KalmanTrackParams()
SCANS = KalmanTrackParams.for_scans()


def feed(times, positions, key='obstacles/3', params=MARKERS, table=None):
    """Run one obstacle through update_kalman_tracks; return table, velocities, sigmas."""
    table = KalmanTable.empty() if table is None else table
    velocities, sigmas = [], []
    for t, p in zip(times, positions):
        table, v, s, events = update_kalman_tracks(table, t, [key], [p], params)
        assert events == ()
        velocities.append(v[0])
        sigmas.append(s[0])
    return table, np.array(velocities), np.array(sigmas)


def test_a_noise_free_constant_velocity_target_converges_to_its_true_state():
    u = np.array([0.8, -0.3])
    times = 0.1 * np.arange(60) + 0.013 * np.sin(np.arange(60))          # jittered 10 Hz
    table, v, _ = feed(times, [2.0, 1.0] + times[:, None] * u)
    error = np.hypot(*(v - u).T)
    assert np.all(v[:2] == 0.0) and error[2] < 0.1              # confirmed at the third list
    assert error[20] < 1e-2 and error[-1] < 1e-4, error[[20, -1]]
    assert np.allclose(table.states[0, :2], [2.0, 1.0] + times[-1] * u, atol=1e-6)


def riccati_fixed_point(q, r, dt, steps=5000):
    """Return the 1-D CV filter's updated covariance, iterated in plain floats."""
    a, b, c = r * r, 0.0, 1.0                                     # P = [[a, b], [b, c]]
    for _ in range(steps):
        # predict: F P F^T + Q with F = [[1, dt], [0, 1]]
        a, b, c = (a + 2 * dt * b + dt * dt * c + q * dt ** 3 / 3,
                   b + dt * c + q * dt * dt / 2, c + q * dt)
        # update, textbook form: P - P H^T (H P H^T + r^2)^-1 H P
        s = a + r * r
        a, b, c = a - a * a / s, b - a * b / s, c - b * b / s
    return np.array([[a, b], [b, c]])


@pytest.mark.parametrize('q, r', [(0.02, 0.01), (1.0, 0.005), (0.1, 0.03)])
def test_the_steady_state_covariance_is_the_discrete_riccati_fixed_point(q, r):
    params = KalmanTrackParams(accel_psd=q, measurement_sigma=r)
    times = 0.2 * np.arange(150)
    table, _, sigmas = feed(times, np.stack([0.5 * times, 0 * times], axis=1), params=params)
    expected = riccati_fixed_point(q, r, 0.2)
    covariance = table.covariances[0]
    assert np.allclose(covariance[np.ix_([0, 2], [0, 2])], expected, rtol=1e-9, atol=0.0)
    assert np.allclose(covariance[np.ix_([1, 3], [1, 3])], expected, rtol=1e-9, atol=0.0)
    assert np.all(covariance[np.ix_([0, 2], [1, 3])] == 0.0)    # the axes do not mix
    assert sigmas[-1] == pytest.approx(math.sqrt(expected[0, 0]), rel=1e-9)


def test_the_process_noise_is_the_integral_of_white_acceleration():
    q, dt = 0.7, 0.23
    s = (np.arange(20000) + 0.5) * dt / 20000                      # midpoint rule
    # Q = int_0^dt F(s) G q G^T F(s)^T ds, G = [0, 1]^T per axis, F(s) G = [s, 1]^T
    expected = q * dt / 20000 * np.array([[np.sum(s * s), np.sum(s)], [np.sum(s), len(s)]])
    _, noise = predict(np.zeros((1, 4)), np.zeros((1, 4, 4)), dt, q)
    assert np.allclose(noise[0][np.ix_([0, 2], [0, 2])], expected, rtol=1e-8)
    assert np.allclose(noise[0][np.ix_([1, 3], [1, 3])], expected, rtol=1e-8)


def crossing(seed, offset):
    """Two people whose paths cross at the origin, ``offset`` [s] apart; noisy 5 Hz centres."""
    rng = np.random.default_rng(seed)
    times = 0.2 * np.arange(25)
    a = np.stack([-2.4 + 1.0 * times, 0 * times], axis=1)
    b = np.stack([0 * times, -2.4 + 1.0 * (times - offset)], axis=1)
    return times, np.stack([a, b], axis=1) + rng.normal(0.0, 0.01, (25, 2, 2))


@pytest.mark.parametrize('seed, offset', [(0, 0.0), (1, 0.1), (2, 0.2), (3, 0.3)])
def test_two_people_crossing_are_never_merged_nor_swapped(seed, offset):
    times, people = crossing(seed, offset)
    rng = np.random.default_rng(seed + 100)
    table, owner, last = KalmanTable.empty(), {}, None
    for t, centres in zip(times, people):
        order = rng.permutation(2)
        table, keys, v, _, _ = track_kalman_circles(table, t, centres[order], SCANS)
        assert len(set(keys)) == 2                           # a track takes one measurement
        for key, person in zip(keys, order):
            assert owner.setdefault(key, person) == person, (t, key)    # one person per key
        last = v[np.argsort(order)]
    # both are tracked again once apart (0.8 m/s at least, the right way)
    assert last[0, 0] > 0.8 and last[1, 1] > 0.8, last


def associate_gated(near, confirmed, split=False, nis=None):
    """associate_pairs of a dense ``near`` matrix (measurements x tracks), ``nis`` dense too."""
    rows, cols = np.nonzero(near)
    return associate_pairs(rows, cols, np.asarray(confirmed, bool)[cols], near.shape[0], split,
                           None if nis is None else np.asarray(nis, float)[rows, cols])


def test_association_pairs_only_each_others_only_candidate_confirmed_first():
    near = np.array([[1, 0, 0],     # only track 0 -> matched
                     [0, 1, 1],     # two confirmed candidates: new track
                     [0, 0, 0],     # nothing near: new track
                     [0, 0, 0]], bool)
    assert associate_gated(near, np.ones(3, bool)).tolist() == [0, -1, -1, -1]
    # track 1 confirmed, track 2 tentative: the confirmed one wins
    assert associate_gated(near, np.array([True, True, False])).tolist() == [0, 1, -1, -1]
    # a measurement near a confirmed track it cannot have does not fall back to a tentative one
    near = np.array([[1, 0], [1, 1]], bool)
    assert associate_gated(near, np.array([True, False])).tolist() == [-1, -1]
    assert associate_gated(np.zeros((0, 2), bool), np.ones(2, bool)).shape == (0,)
    # a split: two measurements near confirmed track 0 alone both go on from it
    near = np.array([[1, 0], [1, 0], [1, 1]], bool)
    assert associate_gated(near, np.array([True, True])).tolist() == [-1, -1, -1]
    assert associate_gated(near, np.array([True, True]), split=True).tolist() == [0, 0, -1]
    assert associate_gated(near, np.array([False, True]), split=True).tolist() == [0, 0, 1]
    assert associate_gated(near, np.array([False, False]), split=True).tolist() == [0, 0, -1]
    # rejoin: one measurement near two confirmed tracks near it alone goes to the nearer
    near = np.array([[0, 1, 1], [1, 0, 0]], bool)
    nis = np.array([[0, 5.0, 2.0], [1.0, 0, 0]])
    assert associate_gated(near, np.ones(3, bool)).tolist() == [-1, 0]
    assert associate_gated(near, np.ones(3, bool), nis=nis).tolist() == [2, 0]
    assert associate_gated(near, np.ones(3, bool), nis=nis[:, [0, 2, 1]]).tolist() == [1, 0]
    # ... not when one of them is near another measurement too (two people, one cluster)
    near = np.array([[0, 1, 1], [0, 0, 1]], bool)
    assert associate_gated(near, np.ones(3, bool), nis=np.ones((2, 3))).tolist() == [-1, -1]


def associate_by_definition(near, confirmed, split=False, nis=None):
    """Return the docstring's two stages, read as loops."""
    n, m = near.shape
    out = [-1] * n
    if nis is not None:             # rejoin: every confirmed candidate near this one alone
        for j in range(n):
            tracks = [i for i in range(m) if near[j, i] and confirmed[i]]
            if len(tracks) > 1 and all(sum(near[k, i] for k in range(n)) == 1 for i in tracks):
                out[j] = min(tracks, key=lambda i: (nis[j][i], i))
    claimed = [any(near[j, i] and confirmed[i] for i in range(m)) for j in range(n)]
    for tentative in (False, True):
        def candidate(j, i):
            return (near[j, i] and bool(confirmed[i]) != tentative
                    and not (tentative and claimed[j]))
        for j in range(n):
            tracks = [i for i in range(m) if candidate(j, i)]
            if len(tracks) == 1 and (split or [k for k in range(n)
                                               if candidate(k, tracks[0])] == [j]):
                out[j] = tracks[0]
    return out


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 5).flatmap(lambda n: st.integers(0, 5).flatmap(lambda m: st.tuples(
    st.lists(st.lists(st.booleans(), min_size=m, max_size=m), min_size=n, max_size=n),
    st.lists(st.booleans(), min_size=m, max_size=m)))))
def test_association_equals_its_definition_and_never_reuses_a_track(case):
    near, confirmed = case
    near = np.array(near, bool).reshape(len(near), len(confirmed))
    got = associate_gated(near, np.array(confirmed, bool)).tolist()
    assert got == associate_by_definition(near, confirmed)
    matched = [i for i in got if i >= 0]
    assert len(matched) == len(set(matched))
    parts = associate_gated(near, np.array(confirmed, bool), split=True).tolist()
    assert parts == associate_by_definition(near, confirmed, split=True)
    nis = np.arange(near.size, dtype=float).reshape(near.shape) % 3      # ties included
    rejoined = associate_gated(near, np.array(confirmed, bool), True, nis).tolist()
    assert rejoined == associate_by_definition(near, confirmed, True, nis)
    assert [i for i in rejoined if i not in parts] == [i for i in rejoined
                                                       if i >= 0 and i not in parts]
    # a track reused only by a split: each part near it, and near no other of its kind
    for i in {i for i in parts if i >= 0 and parts.count(i) > 1}:
        assert all(near[j][i] and sum(near[j][k] for k in range(len(confirmed))
                                      if confirmed[k] == confirmed[i]) == 1
                   for j in range(len(parts)) if parts[j] == i)


def test_a_walker_seen_as_two_clusters_goes_on_in_both_and_the_nearer_keeps_her_key():
    table = KalmanTable.empty()
    for k in range(6):                               # a confirmed walker at 1 m/s along x
        t = 0.2 * k
        table, keys, v, _, _ = track_kalman_circles(table, t, [[t, 0.0]], SCANS)
    assert np.hypot(*v[0]) > 0.8
    t = 1.2                                          # she splits: 2 cm and 15 cm off
    table, split, v, _, _ = track_kalman_circles(table, t, [[t + 0.15, 0.05], [t, 0.02]],
                                                 SCANS)
    assert split[1] == keys[0] and split[0] not in keys       # the nearer keeps her key
    assert (np.hypot(v[:, 0], v[:, 1]) > 0.5).all()            # both still walk
    assert len(set(split)) == 2


@pytest.mark.parametrize('rejoin', [True, False])
def test_a_walker_split_in_two_tracks_and_seen_whole_again_goes_on_walking(rejoin):
    """
    Keep a split walker seen whole again walking (``rejoin``), restart her without it.

    After a split each part has a track (the nearer one keeps her key); seen whole again she
    is near both and near no other cluster: with ``rejoin`` she goes on in the nearer, walking
    at once, and the other coasts; without, she starts a track at 0 m/s every scan while both
    coast (head_on, deployment configuration: 1.5 s at 0 m/s, walking at the robot).
    """
    table = KalmanTable.empty()
    for k in range(6):                               # a confirmed walker at 1 m/s along x
        t = 0.2 * k
        table, keys, v, _, _ = track_kalman_circles(table, t, [[t, 0.0]], SCANS, rejoin=rejoin)
    t = 1.2                                          # seen as two clusters 0.12 m apart
    table, split, v, _, _ = track_kalman_circles(table, t, [[t + 0.06, 0.0], [t - 0.06, 0.0]],
                                                 SCANS, rejoin=rejoin)
    assert len(set(split)) == 2 and keys[0] in split
    for k in range(7, 12):                           # whole again
        t = 0.2 * k
        table, whole, v, _, _ = track_kalman_circles(table, t, [[t, 0.0]], SCANS, rejoin=rejoin)
        if rejoin:
            assert whole[0] in split and v[0, 0] > 0.8, (t, whole, v)
        else:
            assert whole[0] not in split and v[0, 0] == 0.0, (t, whole, v)


@pytest.mark.parametrize('params, period, noise, slow', [(MARKERS, 0.1, 0.001, 0.1),
                                                         (SCANS, 0.2, 0.01, 0.5)],
                         ids=['markers', 'scans'])
def test_a_post_reads_exactly_zero_speed_and_a_walker_above_still_speed_is_believed(
        params, period, noise, slow):
    """Marker lists: 10 Hz, 1 mm of noise; scans: 5 Hz, 1 cm (the docstrings' cases)."""
    rng = np.random.default_rng(4)
    times = period * np.arange(150)
    noisy = [1.0, -2.0] + rng.normal(0.0, noise, (150, 2))
    table, v, _ = feed(times, noisy, params=params)
    assert np.all(v == 0.0)
    assert np.hypot(*table.states[0, 2:]) < params.still_speed      # the estimate is small
    _, v, _ = feed(times, noisy + slow * times[:, None] * [1.0, 0.0], params=params)
    assert np.all(v[:2] == 0.0) and np.all(v[3:, 0] > 0.0)         # never zeroed once believed
    assert np.abs(v[50:].mean(axis=0) - [slow, 0.0]).max() < 0.02, v[50:].mean(axis=0)


def test_confirmation_after_three_hits_and_deletion_after_max_coast():
    far = [[9.0, 9.0]]                                       # a post far away keeps scans coming
    table = KalmanTable.empty()
    seen = []
    for k in range(4):                                        # a 1 m/s walker, 5 Hz
        t = 0.2 * k
        table, keys, v, _, _ = track_kalman_circles(table, t, [[t, 0.0]] + far, SCANS)
        seen.append((keys[0], v[0, 0]))
    assert len({key for key, _ in seen}) == 1
    assert [vx for _, vx in seen][:2] == [0.0, 0.0] and seen[2][1] > 0.8   # first at 0.4 s
    walker = seen[0][0]
    for t in (0.8, 1.0):                                       # unseen since 0.6 s: it coasts
        table, _, _, _, _ = track_kalman_circles(table, t, far, SCANS)
        assert walker in table.keys
    # seen again where its prediction says: the same key, still moving
    _, keys, v, _, _ = track_kalman_circles(table, 1.4, [[1.4, 0.0]] + far, SCANS)
    assert keys[0] == walker and v[0, 0] > 0.8
    kept, _, _, _, _ = track_kalman_circles(table, 1.6, far, SCANS)
    assert walker in kept.keys and tracks_at(kept, 1.6, SCANS, [walker]).velocities[0, 0] > 0.8
    gone, _, _, _, _ = track_kalman_circles(kept, 1.61, far, SCANS)     # max_coast after 0.6 s
    assert walker not in gone.keys
    assert np.all(tracks_at(kept, 1.61, SCANS, [walker]).velocities == 0.0)
    # a tentative track missed once is gone
    table, keys, _, _, _ = track_kalman_circles(KalmanTable.empty(), 0.0, [[0.0, 0.0]], SCANS)
    table, _, _, _, _ = track_kalman_circles(table, 0.2, far, SCANS)
    assert keys[0] not in table.keys


def reversal_errors(params, seed):
    """Track a walker reversing from +1 to -1 m/s at 2 m/s^2 from 2 s (5 Hz, 1 cm noise)."""
    rng = np.random.default_rng(seed)
    times = 0.2 * np.arange(30)
    speed = np.clip(1.0 - 2.0 * (times - 2.0), -1.0, 1.0)
    x = np.concatenate([[0.0], np.cumsum(0.1 * (speed[1:] + speed[:-1]))])   # exact integral
    centres = np.stack([x, 0 * x + 1.5], axis=1) + rng.normal(0.0, 0.01, (30, 2))
    table, keys, errors = KalmanTable.empty(), set(), []
    for t, c, u in zip(times, centres, speed):
        table, k, v, _, _ = track_kalman_circles(table, t, [c], params)
        keys.add(k[0])
        errors.append(abs(v[0, 0] - u))
    return len(keys), np.array(errors)


def test_a_reversal_at_two_m_per_s2_keeps_its_track_and_is_followed_by_the_maneuver_step():
    """
    Keep the key by the gate with maneuver_psd, and follow the turn by the maneuver step.

    One model (q = accel_psd) loses the key in every run; without the maneuver step the mean
    error in the turn is 0.27 m/s.
    """
    results = [reversal_errors(SCANS, seed) for seed in range(10)]
    assert all(keys == 1 for keys, _ in results)
    errors = np.array([e for _, e in results])
    assert errors[:, 11:18].mean() < 0.22, errors[:, 11:18].mean()    # 2.2-3.4 s: 0.17
    assert errors[:, 18:].max() < 0.15                                  # after the turn
    one_model = dataclasses.replace(SCANS, maneuver_psd=SCANS.accel_psd)
    assert all(reversal_errors(one_model, seed)[0] > 1 for seed in range(10))


def test_the_named_and_the_scan_paths_are_one_filter():
    rng = np.random.default_rng(6)
    times = 0.2 * np.arange(20)
    centres = [0.3, 0.2] + times[:, None] * [0.5, 0.4] + rng.normal(0.0, 0.01, (20, 2))
    _, named_v, named_s = feed(times, centres, params=SCANS)
    table = KalmanTable.empty()
    for k, (t, c) in enumerate(zip(times, centres)):
        table, _, v, s, _ = track_kalman_circles(table, t, [c], SCANS)
        assert np.array_equal(v[0], named_v[k]) and s[0] == named_s[k]


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(1e-6, 1e3), min_size=3, max_size=3))
def test_position_sigma_is_the_root_of_the_largest_eigenvalue(values):
    a, c, share = values
    b = (share / (1.0 + share)) * math.sqrt(a * c)                 # |b| < sqrt(ac): SPD
    matrix = np.array([[a, b], [b, c]])
    assert position_sigma(matrix) == pytest.approx(math.sqrt(np.linalg.eigvalsh(matrix)[-1]),
                                                   rel=1e-9)


def test_sweep_times_are_the_simulated_beams_times_and_the_seam_is_straight_ahead():
    lidar = LidarParams(noise_sigma=0.0)
    pose = np.array([0.3, -0.2, 0.7])
    bearings = np.array([0.05, 1.0, 2.5, 4.0, 6.2])       # from the LiDAR's x axis [rad]
    ox, oy, _ = lidar.scan_offset
    origin = pose[:2] + [math.cos(pose[2]) * ox - math.sin(pose[2]) * oy,
                         math.sin(pose[2]) * ox + math.cos(pose[2]) * oy]
    centres = origin + 2.0 * np.stack([np.cos(pose[2] + bearings),
                                       np.sin(pose[2] + bearings)], axis=1)
    radii = np.full(5, 0.05)
    times, sigmas = sweep_measurements(
        simulate_scan(3.0, pose, centres, radii, np.zeros((0, 4)), lidar,
                      np.random.default_rng(0)), centres, radii, pose, lidar.scan_offset, SCANS)
    for centre, t in zip(centres, times):
        alone = simulate_scan(3.0, pose, [centre], [0.05], np.zeros((0, 4)), lidar,
                              np.random.default_rng(0))
        beams = np.flatnonzero(np.isfinite(alone.ranges))
        hit_times = 3.0 + beams * alone.time_increment
        assert hit_times.min() <= t <= hit_times.max(), (t, hit_times)
    assert sigmas.tolist() == [SCANS.seam_sigma, SCANS.measurement_sigma,
                               SCANS.measurement_sigma, SCANS.measurement_sigma,
                               SCANS.seam_sigma]


def test_bad_input_is_rejected_with_a_reason_not_a_crash():
    table, _, _ = feed(0.1 * np.arange(5), [[0.1 * k, 0.0] for k in range(5)])
    before = table.states.copy()
    table2, v, s, events = update_kalman_tracks(table, 0.5, ['obstacles/3', 'b/1'],
                                                [[math.nan, 0.0], [1.0, 1.0]], MARKERS)
    assert events == ('measurement 0 rejected: centre [nan, 0.0] is not finite',)
    assert np.array_equal(v[0], [0.0, 0.0]) and s[0] == 0.0 and s[1] > 0.0
    assert set(table2.keys) == {'obstacles/3', 'b/1'}
    assert np.array_equal(table2.states[table2.keys.index('obstacles/3')], before[0])
    _, keys, v, _, events = track_kalman_circles(table, 0.5, [[math.inf, 1.0], [2.0, 2.0]],
                                                 SCANS)
    assert keys[0] == '' and events == ('cluster 0 rejected: centre [inf, 1.0] is not finite',)
    for stamp, centres, match in ((math.nan, [[0.0, 0.0]], 'stamp = nan'),
                                  ([0.0, math.inf], [[0.0, 0.0]] * 2, r'stamp\[1\] = inf'),
                                  (0.0, [[0.0, 0.0, 0.0]], 'centres has shape'),
                                  ([0.0], [[0.0, 0.0]] * 2, 'stamp has shape')):
        with pytest.raises(ValueError, match=match):
            update_kalman_tracks(table, stamp, ['a/1'] * len(centres), centres, MARKERS)
    with pytest.raises(ValueError, match='sigmas'):
        track_kalman_circles(table, 0.5, [[0.0, 0.0]], SCANS, sigmas=[0.0])
    with pytest.raises(ValueError, match='now'):
        tracks_at(table, math.nan, MARKERS)
    with pytest.raises(ParameterError, match='accel_psd'):
        KalmanTrackParams(accel_psd=-1.0)
    _, v, _, events = update_kalman_tracks(table, 0.5, ['a/1', 'a/1'], [[0, 0], [1, 1]],
                                           MARKERS)
    assert events == ('track a/1 not tracked: the key appears 2 times in one list',)
    assert np.all(v == 0.0)


def test_an_id_reused_far_away_or_a_clock_gone_back_restarts_and_a_repeat_changes_nothing():
    times = 0.1 * np.arange(10)
    table, v, _ = feed(times, np.stack([times, 0 * times], axis=1))
    again, v2, _, events = update_kalman_tracks(table, 0.9, ['obstacles/3'], [[5.0, 0.0]],
                                                MARKERS)
    assert events == () and np.array_equal(v2[0], v[-1])
    assert np.array_equal(again.states, table.states)
    _, v3, _, events = update_kalman_tracks(table, 1.0, ['obstacles/3'], [[6.0, 0.0]], MARKERS)
    assert events == ('track obstacles/3 restarted: implied speed 50.0 m/s > 3.0',)
    assert np.array_equal(v3, [[0.0, 0.0]])
    _, _, _, events = update_kalman_tracks(table, -5.0, ['obstacles/3'], [[0.0, 0.0]], MARKERS)
    assert events == ('track obstacles/3 restarted: stamp 5.900 s older than its last',)


KEYS = st.sampled_from(['a/1', 'a/2', 'b/1'])
COORD = st.one_of(st.floats(-1e3, 1e3), st.just(math.nan))


@settings(max_examples=60, deadline=None)
@given(steps=st.lists(st.tuples(st.floats(0.0, 0.5), st.lists(
    st.tuples(KEYS, COORD, COORD), max_size=4)), max_size=10))
def test_any_sequence_gives_finite_outputs_within_the_speed_limit(steps):
    named, scans, now = KalmanTable.empty(), KalmanTable.empty(), 0.0
    for dt, rows in steps:
        now += dt
        centres = np.array([r[1:] for r in rows], float).reshape(-1, 2)
        named, v, s, _ = update_kalman_tracks(named, now, [r[0] for r in rows], centres,
                                              MARKERS)
        scans, _, v2, s2, _ = track_kalman_circles(scans, now, centres, SCANS)
        for table, velocity, sigma in ((named, v, s), (scans, v2, s2)):
            assert np.isfinite(velocity).all() and np.isfinite(sigma).all()
            assert np.all(sigma >= 0.0)
            assert np.all(np.hypot(*velocity.T) <= 3.0 * (1 + 1e-12))
            assert len(set(table.keys)) == len(table.keys)
            assert np.isfinite(table.states).all() and np.isfinite(table.covariances).all()
            assert np.all(np.linalg.eigvalsh(table.covariances) > -1e-9)
            estimate = tracks_at(table, now + 0.3, SCANS)
            assert np.isfinite(estimate.velocities).all() and np.isfinite(estimate.sigmas).all()


def test_a_walker_who_turns_round_out_of_her_gate_keeps_the_time_she_last_walked():
    table = KalmanTable.empty()
    for k in range(6):                               # a confirmed walker at 1 m/s along x
        t = 0.2 * k
        table, keys, _, _, _ = track_kalman_circles(table, t, [[t, 0.0]], SCANS)
        table = mark_kalman_walkers(table, t, SCANS, 0.2)
    assert table.walked()[table.keys.index(keys[0])] == pytest.approx(1.0)
    # she turned round: 0.7 m behind her prediction (beyond max_gate 0.5, within 2 max_gate)
    table, turned, v, _, _ = track_kalman_circles(table, 1.2, [[0.5, 0.0], [4.0, 4.0]], SCANS)
    assert turned[0] != keys[0] and v.tolist() == [[0.0, 0.0], [0.0, 0.0]]   # a new track
    walked = table.walked()
    assert walked[table.keys.index(turned[0])] == pytest.approx(1.0)     # still a person
    assert walked[table.keys.index(turned[1])] == -math.inf               # far away: a post

"""
The batched scan sensor: trial i sees what the one-trial ScanSensor shows it, bit for bit.

The oracle is the one-trial pipeline (``simulate_scan``, ``ScanSensor``, ``associate``): the
batched ray cast, tracker and per-cycle view must reproduce it for every trial whatever the
other trials of the batch, including trials that have finished.
"""

from dataclasses import replace
import math

import numpy as np
import pytest
from ripf_nav.core.params import PlannerParams, ScanParams
from ripf_nav.core.perception.kalman_scan import (SCAN_KALMAN, sweep_measurements,
                                                  sweep_measurements_of_trials)
from ripf_nav.core.perception.obstacle_tracks import associate
from ripf_nav.core.perception.scan_circles import (poses_at, poses_of_trials, Scan,
                                                   scan_to_circles, scans_to_circles)
from ripf_nav.core.simulation.bench_runs import world_variations
from ripf_nav.core.simulation.lidar import LidarParams, simulate_scan, simulate_scans
from ripf_nav.core.simulation.scan_batch import associate_batch, BatchScanSensor, PAD_CENTRE
from ripf_nav.core.simulation.scan_sensor import ScanSensor, sweep_history_start
from ripf_nav.io.scenarios import load_scenario

TRIALS = 4


@pytest.fixture(scope='module')
def worlds():
    """Four jittered ward variations: three walking people, a cart, 23 wall segments."""
    return world_variations(load_scenario('ward'), TRIALS, 0)


def drive(trial, time, turn=0.9):
    """Return a pose per trial that moves and turns (through +-pi: the yaw unwraps)."""
    t = np.asarray(time, float)
    return np.stack([1.0 + 0.15 * t + 0.2 * trial, 3.0 + 0.3 * np.sin(0.7 * t + trial),
                     math.pi - 0.4 + turn * t - 0.3 * trial], axis=-1)


@pytest.mark.parametrize('model', ['lds-01', 'lds-02'])
def test_batched_sweeps_equal_one_trial_sweeps(worlds, model):
    params = LidarParams(model=model)
    stamp = 4.3
    radii = np.stack([w.radii for w in worlds])

    def sweep(trials):
        def poses(times):
            return np.stack([drive(i, t) for i, t in zip(trials, times)])

        def centres(times):
            return np.stack([worlds[i].centres_at(t) for i, t in zip(trials, times)])

        return simulate_scans(stamp, poses, centres, radii[trials], worlds[0].walls, params,
                              [np.random.default_rng([7, i]) for i in trials])

    batch, alone = sweep(list(range(TRIALS))), sweep([2])
    hits = 0
    for i, world in enumerate(worlds):
        one = simulate_scan(stamp, lambda t, i=i: drive(i, t), world.centres_at, world.radii,
                            world.walls, params, np.random.default_rng([7, i]))
        np.testing.assert_array_equal(batch[i].ranges, one.ranges)
        assert (batch[i].angle_increment, batch[i].time_increment, batch[i].range_max) == (
            one.angle_increment, one.time_increment, one.range_max)
        hits += np.count_nonzero(np.isfinite(one.ranges))
    np.testing.assert_array_equal(alone[0].ranges, batch[2].ranges)
    assert hits > 150 * TRIALS                       # the room's walls and people were seen
    if model == 'lds-02':
        assert len({len(s.ranges) for s in batch}) > 1   # the counts differ between trials


def test_association_of_many_trials_is_each_trials_own(worlds):
    rng = np.random.default_rng(3)
    owner = np.sort(rng.integers(0, 5, 40))
    previous_owner = np.sort(rng.integers(0, 5, 30))
    centres = rng.uniform(0.0, 4.0, (40, 2))
    previous = centres[rng.integers(0, 40, 30)] + rng.normal(0.0, 0.15, (30, 2))
    got = associate_batch(owner, centres, previous_owner, previous, 0.4)
    matched = 0
    for trial in range(5):
        mine, theirs = np.flatnonzero(owner == trial), np.flatnonzero(previous_owner == trial)
        expected = associate(previous[theirs], centres[mine], 0.4)
        want = np.where(expected >= 0, theirs[np.maximum(expected, 0)], -1)
        np.testing.assert_array_equal(got[mine], want)
        matched += np.count_nonzero(expected >= 0)
    # the rule leaves some ambiguous clusters unmatched and matches others
    assert 5 < matched < 40


def unpadded(array, trial, count):
    return array[trial, :count]


@pytest.mark.parametrize('tracker', ['kalman', 'difference'])
@pytest.mark.parametrize('turn', [0.9, -2.8])
def test_batch_sensor_equals_the_one_trial_sensor(worlds, turn, tracker):
    """
    Every cycle's view and filter view of each trial, alone, in a batch, and once finished.

    Turning at 2.8 rad/s against the LiDAR's spin, each sweep misses a sector and the last
    scan's circles in it are carried (``scan_carry_unswept``): more circles than without.
    """
    seeds = [(5, i) for i in range(TRIALS)]
    batch = BatchScanSensor(worlds, seeds)
    alone = BatchScanSensor(worlds[1:2], seeds[1:2])
    single = [ScanSensor(w, seed=s) for w, s in zip(worlds, seeds)]
    uncarried = ScanSensor(worlds[0], seed=seeds[0])
    for sensor in [batch, alone] + single:
        sensor.follow(PlannerParams(scan_tracker=tracker))
    uncarried.follow(PlannerParams(scan_carry_unswept=False, scan_tracker=tracker))
    stop = 30                     # trial 3 finishes after this cycle: no scans, no view
    moving_seen = carried = 0
    for k in range(64):
        time = 0.05 * k
        poses = np.stack([drive(i, time, turn) for i in range(TRIALS)])
        uncarried(time, poses[0])
        carried += len(single[0].circles[1]) - len(uncarried.circles[1]) if k % 4 == 3 else 0
        running = np.array([True, True, True, k <= stop])
        mode = 'surface' if k % 2 else 'center'
        got = batch.observe_batch(time, poses, running, mode, extrapolate=True)
        one = alone.observe_batch(time, poses[1:2], None, mode, extrapolate=True)
        view = batch.filter_view(time)
        for i in range(TRIALS):
            if not running[i]:
                assert got[1].shape[1] == 0 or np.all(got[0][i] == PAD_CENTRE)
                continue
            want = single[i].observe(time, poses[i], mode, extrapolate=True)
            count = want[1].shape[1]
            for a, b in zip(got, want):
                np.testing.assert_array_equal(unpadded(a, i, count), b[0])
            assert np.all(got[0][i, count:] == PAD_CENTRE) and np.all(got[1][i, count:] == 0.0)
            if i == 1:
                for a, b in zip(one, want):
                    np.testing.assert_array_equal(a[0], b[0])
                assert alone.filter_view(time)[3] == single[1].filter_view(time)[3]
            every = single[i].filter_view(time)
            count = every[1].shape[1]
            for a, b in zip(view[:3], every[:3]):
                np.testing.assert_array_equal(unpadded(a, i, count), b[0])
            assert view[3][i] == every[3] and view[4] is every[4] is False
            np.testing.assert_array_equal(unpadded(view[6], i, count), every[6][0])  # walked
            moving_seen += np.count_nonzero(np.hypot(*want[2][0].T) > 0.1)
    assert list(batch.scans) == [s.scans for s in single[:3]] + [stop // 4]
    assert single[0].scans == 15 and list(batch.rejected) == [0] * TRIALS
    # tracks with a walking speed were compared (a Kalman track reports one once confirmed)
    assert moving_seen > (10 if tracker == 'kalman' else 20)
    assert (carried > 10) == (turn < 0) and carried >= 0


def test_padding_circles_change_no_layer_of_the_loop():
    """Planner, prediction, guard and safety filter of a padded batch = each trial alone."""
    from ripf_nav.core.params import PlannerParams, safety_params
    from ripf_nav.core.perception.prediction import predicted_obstacles
    from ripf_nav.core.planning.batched_kernel import initial_state, plan_cycle
    from ripf_nav.core.safety.filter_batched_kernel import safety_filter_batch
    from ripf_nav.core.safety.guard import clearance_guard_batch
    from ripf_nav.core.safety.passive_filter import tracked_obstacles
    params = PlannerParams(distance_mode='surface', d_safe=0.8)
    filter_params, stopping = safety_params(params)
    position = np.array([[1.3, 1.0], [0.6, 1.2]])
    heading = np.array([0.3, -0.2])
    goal = np.array([[4.0, 1.0], [3.0, 3.0]])
    # trial 0: a person walking at it and two posts; trial 1: one post, padded to three
    centres = np.array([[[1.9, 1.2], [1.3, 1.6], [2.5, 0.4]],
                        [[1.1, 1.8], [PAD_CENTRE, PAD_CENTRE], [PAD_CENTRE, PAD_CENTRE]]])
    radii = np.array([[0.25, 0.1, 0.2], [0.15, 0.0, 0.0]])
    velocity = np.zeros((2, 3, 2))
    velocity[0, 0] = (-0.8, 0.1)
    counts = (3, 1)

    def layers(c, r, v, p, h, g):
        own = 0.15 * np.column_stack([np.cos(h), np.sin(h)])
        placed = predicted_obstacles(p, own, c, v, params.prediction_horizon)
        _, cycle = plan_cycle(initial_state(params, (len(p),)), p, h, g, placed, r, params,
                              dt=0.05, now=0.0)
        guarded, _ = clearance_guard_batch(cycle.command, p, h, np.concatenate([placed, c], 1),
                                           np.concatenate([r, r], 1), params)
        poses = np.column_stack([p, h])
        safe = safety_filter_batch(guarded, poses, np.full(len(p), 0.15), 0.2, 0.05,
                                   tracked_obstacles(c, r, v, 0.0, filter_params), None,
                                   params.robot_radius, (params.v_max, params.omega_max),
                                   stopping, filter_params)
        return (placed, cycle.command, cycle.force, cycle.free_distance, guarded,
                np.column_stack([safe.v, safe.omega, safe.state]))

    batch = layers(centres, radii, velocity, position, heading, goal)
    for i, count in enumerate(counts):
        alone = layers(centres[i:i + 1, :count], radii[i:i + 1, :count],
                       velocity[i:i + 1, :count], position[i:i + 1], heading[i:i + 1],
                       goal[i:i + 1])
        np.testing.assert_array_equal(batch[0][i, :count], alone[0][0])
        for a, b in zip(batch[1:], alone[1:]):
            np.testing.assert_array_equal(a[i], b[0])
    assert batch[-1][0, 2] != 0          # the person near trial 0 made the filter act


def test_culled_sweeps_cast_what_every_pair_casts():
    """Walls and moving discs against every ray (cast_rays) or only where they may meet."""
    from ripf_nav.core.simulation.lidar import (cast_rays, swept_disc_distances,
                                                swept_wall_distances, SweptDiscs)
    rng = np.random.default_rng(8)
    walls = np.array([[0, 0, 8, 0], [8, 0, 8, 6], [8, 6, 0, 6], [0, 6, 0, 0],
                      [1.5, 2.0, 2.4, 2.0], [2.4, 0.0, 2.4, 2.0], [4.0, 4.0, 4.9, 4.0]], float)
    trials, count = 60, 360
    start = np.column_stack([rng.uniform(0.1, 7.9, trials), rng.uniform(0.1, 5.9, trials)])
    start[:8, 0], start[:8, 1] = 2.4 + rng.uniform(-0.01, 0.01, 8), 1.0   # touching a wall
    speed, turn = rng.uniform(-0.25, 0.25, trials), rng.uniform(-3.0, 3.0, trials)
    times = 3.0 + np.arange(count) * (0.2 / count) + np.zeros((trials, 1))
    yaw = rng.uniform(-4.0, 4.0, trials)[:, None] + turn[:, None] * (times - 3.0)
    origins = np.stack([start[:, :1] + speed[:, None] * (times - 3.0) * np.cos(yaw),
                        start[:, 1:] + speed[:, None] * (times - 3.0) * np.sin(yaw)], -1)
    angles = yaw + np.arange(count) * (2 * math.pi / count)
    angles[-1] = angles[-1, ::-1]                      # one sweep whose angles decrease
    # discs: a post, a walker at 1 m/s, and around the first eight robots one more
    inside = np.where(np.arange(trials)[:, None] < 8, start + (0.05, 0.0), 100.0)
    base = np.stack([start + (0.9, 0.4), start + (-1.5, 0.2), inside], axis=1)   # (T, 3, 2)
    velocity = np.array([(0.0, 0.0), (1.0, 0.0), (0.3, -0.3)])
    radii = np.tile([0.3, 0.25, 0.2], (trials, 1))

    def at(trial, disc, time):
        return base[trial, disc] + (time - 3.0)[:, None] * velocity[disc]

    discs = SweptDiscs(base, np.tile(np.hypot(*velocity.T) * 0.2 + 1e-9, (trials, 1)), at)
    dense_walls = cast_rays(origins.reshape(-1, 2), angles.reshape(-1), np.zeros((0, 2)),
                            np.zeros(0), walls).reshape(trials, count)
    moving = base[:, None] + (times - 3.0)[..., None, None] * velocity
    dense_discs = cast_rays(origins.reshape(-1, 2), angles.reshape(-1),
                            moving.reshape(-1, 3, 2), np.repeat(radii, count, 0),
                            np.zeros((0, 4))).reshape(trials, count)
    np.testing.assert_array_equal(swept_wall_distances(origins, angles, walls), dense_walls)
    np.testing.assert_array_equal(swept_disc_distances(origins, angles, times, discs, radii),
                                  dense_discs)
    assert np.isfinite(dense_discs[8:]).sum() > trials * 30 and np.all(dense_discs[:8] == 0.0)


def same_circles(a, b) -> bool:
    return (a.accepted == b.accepted and a.reason == b.reason
            and all(np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True)
                    for f in ('centres', 'radii', 'cluster', 'stamp'))
            and (a.beams, a.valid_beams, a.unswept) == (b.beams, b.valid_beams, b.unswept))


@pytest.mark.parametrize('turn', [0.9, -2.8])
def test_scan_circles_need_the_history_from_the_pose_before_the_sweep_only(worlds, turn):
    """
    The sensors pass ``sweep_history_start``'s part of the history: the same circles.

    Poses at 20 Hz for 6 s (the yaw through +-pi), stamps between poses, on a pose, before
    the first pose, and past the last within pose_timeout; one pose fewer is not enough.
    """
    params, lidar, world = ScanParams(), LidarParams(), worlds[0]
    times = 0.05 * np.arange(121)
    poses = drive(0, times, turn)

    def pose_at(t):
        return np.stack([np.interp(t, times, poses[:, k]) for k in range(3)], axis=1)

    stamps = np.r_[-0.02, 0.0, 0.01, np.arange(0.07, 5.8, 0.2), 2.5, 5.9, 6.0, 6.1]
    rng = np.random.default_rng(3)
    accepted = tighter = 0
    for stamp in stamps:
        scan = simulate_scan(float(stamp), pose_at, world.centres_at, world.radii, world.walls,
                             lidar, rng)
        full = scan_to_circles(scan, times, poses, params)
        first = sweep_history_start(times, float(stamp))
        assert first <= max(np.searchsorted(times, stamp, 'right') - 1, 0)
        assert same_circles(scan_to_circles(scan, times[first:], poses[first:], params), full)
        accepted += full.accepted
        less = scan_to_circles(scan, times[first + 2:], poses[first + 2:], params)
        tighter += not same_circles(less, full)
    assert accepted == len(stamps) - 1           # the stamp before the first pose: rejected
    assert tighter >= len(stamps) - 4            # without the pose before the stamp: rejected


@pytest.mark.parametrize('variant', [{}, {'min_points': 3}, {'max_radius': 0.12},
                                     {'footprint_radius': 0.6}, {'deskew': False}])
def test_the_scans_of_many_trials_give_each_trial_its_circles_alone(worlds, variant):
    """
    ``scans_to_circles`` of a batch equals ``scan_to_circles`` of each scan, to the bit.

    Eight trials at ten stamps: the ward's sweeps of four robots driving through +-pi, and
    random ranges (chains, single circles, first and last clusters apart or touching), one
    with no return in range, one with every return inside the footprint, one with NaN and
    inf; then batches it cannot take at once (other LaserScan fields, a NaN pose).
    """
    params = replace(ScanParams(), **variant)
    lidar, rng = LidarParams(), np.random.default_rng(11)
    times = 0.05 * np.arange(121)
    trials = 8
    history = np.stack([drive(i % TRIALS, times, 0.9 if i < 4 else -2.8) for i in range(trials)])
    batched = fitted = 0
    for stamp in np.arange(0.3, 5.6, 0.53):
        scans = []
        for i in range(trials):
            world = worlds[i % TRIALS]

            def pose_at(t, i=i):
                return np.stack([np.interp(t, times, history[i][:, k]) for k in range(3)], 1)
            scans.append(simulate_scan(float(stamp), pose_at, world.centres_at, world.radii,
                                       world.walls, lidar, rng))
        for i, ranges in ((4, rng.uniform(0.15, 3.0, 360)), (5, np.full(360, 9.0)),
                          (6, np.full(360, 0.05)),
                          (7, np.where(rng.random(360) < 0.2, np.nan, rng.uniform(0.1, 1, 360)))):
            if i == 7:
                ranges[:5] = np.inf
            scans[i] = replace(scans[i], ranges=ranges)
        alone = [scan_to_circles(scan, times, history[i], params)
                 for i, scan in enumerate(scans)]
        got = scans_to_circles(scans, times, history, params)
        assert len(got) == trials and all(map(same_circles, got, alone))
        batched += got[0].centres.base is not None and got[0].centres.base is got[1].centres.base
        fitted += sum(len(c.radii) > 0 for c in got)
        other = [replace(scans[0], angle_min=0.01)] + scans[1:]
        assert all(map(same_circles, scans_to_circles(other, times, history, params),
                       [scan_to_circles(other[0], times, history[0], params)] + alone[1:]))
        broken = history.copy()
        broken[2, 60, 1] = np.nan
        assert all(map(same_circles, scans_to_circles(scans, times, broken, params),
                       [scan_to_circles(s, times, h, params) for s, h in zip(scans, broken)]))
    assert fitted >= 50
    assert batched == (0 if variant.get('deskew') is False else 10)   # the batch, at once


def test_the_poses_of_many_trials_are_each_trials_poses():
    """``poses_of_trials`` gives each trial ``poses_at``'s bits when the windows agree."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        k, trials = int(rng.integers(1, 9)), int(rng.integers(1, 5))
        pose_times = np.sort(rng.uniform(0.0, 2.0, k))
        poses = np.stack([np.column_stack([rng.normal(size=k), rng.normal(size=k),
                                           rng.uniform(-4, 4, k)]) for _ in range(trials)])
        span = np.sort(rng.uniform(-0.8, 2.8, 2))      # every trial has both extremes
        parts = [np.r_[span, rng.uniform(*span, int(rng.integers(0, 6)))] for _ in range(trials)]
        bounds = np.cumsum([0] + [len(p) for p in parts])
        got = poses_of_trials(np.concatenate(parts), bounds, pose_times, poses, 0.5)
        for t, part in enumerate(parts):
            np.testing.assert_array_equal(got[bounds[t]:bounds[t + 1]],
                                          poses_at(part, pose_times, poses[t], 0.5))


def test_the_sweep_times_of_many_trials_are_each_trials_alone():
    """``sweep_measurements_of_trials`` gives each trial ``sweep_measurements``' bits."""
    rng = np.random.default_rng(9)
    offset = ScanParams().scan_offset
    for _ in range(50):
        trials = int(rng.integers(1, 6))
        scans = [Scan(float(rng.uniform(-3, 3)), float(rng.choice([-1, 1]) * math.radians(1)),
                      float(rng.uniform(1e-4, 6e-4)), 0.2, 0.12, 3.5, np.zeros(360),
                      np.zeros(0), float(rng.uniform(0, 9))) for _ in range(trials)]
        count = rng.integers(0, 7, trials)
        bounds = np.concatenate(([0], count.cumsum()))
        centres = rng.uniform(-4, 4, (bounds[-1], 2))
        radii = rng.uniform(0.02, 0.4, bounds[-1])
        poses = np.column_stack([rng.uniform(-4, 4, (trials, 2)), rng.uniform(-4, 4, trials)])
        times, sigma = sweep_measurements_of_trials(scans, centres, radii, bounds, poses,
                                                    offset, SCAN_KALMAN)
        for t, scan in enumerate(scans):
            mine = slice(bounds[t], bounds[t + 1])
            alone = sweep_measurements(scan, centres[mine], radii[mine], poses[t], offset,
                                       SCAN_KALMAN)
            np.testing.assert_array_equal(times[mine], alone[0])
            np.testing.assert_array_equal(sigma[mine], alone[1])

"""Scan -> circles: clustering accuracy, angle conventions, de-skew, poses, bad input."""

import dataclasses
import math

from benchmarks.scan_circles import scene
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from ripf_nav.core.lidar import LidarParams, simulate_scan
from ripf_nav.core.perception import (nearest_in_cluster, poses_at, Scan, scan_to_circles,
                                      ScanParams)

NO_WALLS = np.zeros((0, 4))
PARAMS = ScanParams()


def _static_history(pose, stamp):
    pose = np.asarray(pose, float)
    return np.array([stamp - 0.1, stamp + 0.3]), np.array([pose, pose])


def _match_errors(found, truth):
    """Nearest found centre for every true centre [m]."""
    return np.min(np.linalg.norm(truth[:, None] - found[None], axis=-1), axis=1)


@pytest.mark.parametrize('model', ['lds-01', 'lds-02'])
@pytest.mark.parametrize('seed', range(6))
def test_k_separated_circles_become_k_circles_within_3_cm(model, seed):
    rng = np.random.default_rng(seed)
    k = 1 + seed % 5
    centres, radii = scene(rng, k)
    pose = np.array([0.0, 0.0, rng.uniform(-3, 3)])
    scan = simulate_scan(10.0, pose, centres, radii, NO_WALLS, LidarParams(model=model), rng)
    result = scan_to_circles(scan, *_static_history(pose, 10.0), PARAMS, now=10.2)
    assert result.accepted, result.reason
    assert len(result.radii) == k, (result.centres, centres)
    assert np.max(_match_errors(result.centres, centres)) < 0.03
    np.testing.assert_allclose(np.sort(result.radii), np.sort(radii), atol=0.03)
    assert len(np.unique(result.cluster)) == k


def _reverse(scan):
    n = len(scan.ranges)
    return dataclasses.replace(
        scan, angle_min=scan.angle_min + (n - 1) * scan.angle_increment,
        angle_increment=-scan.angle_increment, ranges=scan.ranges[::-1].copy(),
        intensities=scan.intensities[::-1].copy())


def test_negative_increment_gives_the_same_world_circles_as_the_reversed_scan():
    rng = np.random.default_rng(4)
    centres, radii = scene(rng, 4)
    centres = np.vstack([centres, [[1.7, 0.0]]])     # one straddles beam 0 / beam 359
    radii = np.r_[radii, 0.15]
    pose = np.array([0.3, -0.2, 0.7])
    scan = dataclasses.replace(
        simulate_scan(5.0, pose, centres, radii, NO_WALLS, LidarParams(), rng),
        time_increment=0.0)
    history = _static_history(pose, 5.0)
    forward = scan_to_circles(scan, *history, PARAMS)
    backward = scan_to_circles(_reverse(scan), *history, PARAMS)
    assert forward.accepted and backward.accepted
    assert len(forward.radii) == len(backward.radii) == 5
    key_f, key_b = np.lexsort(forward.centres.T), np.lexsort(backward.centres.T)
    np.testing.assert_allclose(forward.centres[key_f], backward.centres[key_b], atol=1e-9)
    np.testing.assert_allclose(forward.radii[key_f], backward.radii[key_b], atol=1e-9)


def test_an_obstacle_across_the_scan_seam_is_one_circle():
    rng = np.random.default_rng(2)
    pose = np.zeros(3)
    scan = simulate_scan(0.0, pose, np.array([[1.5, 0.0]]), np.array([0.2]), NO_WALLS,
                         LidarParams(), rng)
    assert np.isfinite(scan.ranges[0]) and np.isfinite(scan.ranges[-1])
    result = scan_to_circles(scan, *_static_history(pose, 0.0), PARAMS)
    assert len(result.radii) == 1
    assert np.hypot(*(result.centres[0] - [1.5, 0.0])) < 0.03


def _spinning(omega):
    def pose_at(times):
        times = np.asarray(times, float)
        return np.stack([np.zeros_like(times), np.zeros_like(times), omega * times], -1)
    return pose_at


def test_deskew_places_a_static_obstacle_seen_while_turning_at_full_rate():
    # Burger turning at 2.84 rad/s: one 0.2 s sweep turns 0.57 rad
    omega = 2.84
    pose_at = _spinning(omega)
    stamp = 3.0
    # on the bearing of beam 300 (t = 0.167 s into the sweep, the robot has turned 0.47 rad)
    late = 300 * 0.2 / 360
    bearing = omega * (stamp + late) + 300 * 2 * math.pi / 360
    truth = np.array([[1.5 * math.cos(bearing), 1.5 * math.sin(bearing)]])
    rng = np.random.default_rng(1)
    scan = simulate_scan(stamp, pose_at, truth, np.array([0.2]), NO_WALLS, LidarParams(), rng)
    pose_times = np.arange(2.8, 3.25, 0.01)           # 100 Hz mocap, all arrived
    history = (pose_times, pose_at(pose_times))
    fixed = scan_to_circles(scan, *history, PARAMS)
    skewed = scan_to_circles(scan, *history, dataclasses.replace(PARAMS, deskew=False))
    error = np.hypot(*(fixed.centres[0] - truth[0]))
    error_skewed = np.hypot(*(skewed.centres[0] - truth[0]))
    assert error < 0.03, error
    assert error_skewed > 0.4, error_skewed


def test_pose_bracketing_interpolates_and_extrapolates_within_the_timeout():
    times = np.array([0.0, 1.0])
    poses = np.array([[0.0, 0.0, 3.0], [1.0, 2.0, -3.0]])  # yaw crosses +-pi
    got = poses_at(np.array([0.25, 1.1, 2.0, -0.1]), times, poses, 0.25)
    np.testing.assert_allclose(got[0, :2], [0.25, 0.5])
    yaw_step = (2 * math.pi - 6.0)                          # the short way round
    assert math.isclose(got[0, 2], 3.0 + 0.25 * yaw_step)
    np.testing.assert_allclose(got[1, :2], [1.1, 2.2])      # extrapolated 0.1 s
    np.testing.assert_allclose(got[2, :2], [1.25, 2.5])     # capped at pose_timeout
    np.testing.assert_allclose(got[3, :2], [-0.1, -0.2])    # before the first pose


def test_scan_is_placed_with_the_interpolated_pose():
    rng = np.random.default_rng(8)
    truth = np.array([[2.0, 1.0]])
    # robot drives along x at 1 m/s; at the stamp (t = 0.5) it is at x = 0.5
    scan = dataclasses.replace(
        simulate_scan(0.5, np.array([0.5, 0.0, 0.0]), truth, np.array([0.2]), NO_WALLS,
                      LidarParams(), rng), time_increment=0.0)
    history = (np.array([0.0, 1.0]), np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    result = scan_to_circles(scan, *history, dataclasses.replace(PARAMS, pose_timeout=1.0))
    assert np.hypot(*(result.centres[0] - truth[0])) < 0.03
    late = scan_to_circles(scan, np.array([0.0, 0.1]),
                           np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]]), PARAMS)
    assert not late.accepted
    assert 'pose_timeout = 0.25 s' in late.reason and '0.400 s earlier' in late.reason
    assert 'clocks' in late.reason


def test_a_wall_becomes_one_cluster_of_small_circles_on_the_wall():
    rng = np.random.default_rng(6)
    walls = np.array([[1.0, -1.5, 1.0, 1.5]])
    pose = np.zeros(3)
    scan = simulate_scan(0.0, pose, np.zeros((0, 2)), np.zeros(0), walls, LidarParams(), rng)
    result = scan_to_circles(scan, *_static_history(pose, 0.0), PARAMS)
    assert len(result.radii) >= 6
    assert np.all(result.radii <= PARAMS.max_radius)
    assert np.all(result.cluster == 0)
    assert np.all(np.abs(result.centres[:, 0] - 1.0) < 0.05)
    covered = np.sort(result.centres[:, 1])
    assert covered[0] < -1.2 and covered[-1] > 1.2
    chosen = nearest_in_cluster(np.array([0.0, 0.5]), result.centres, result.radii,
                                result.cluster)
    assert len(chosen) == 1
    assert abs(result.centres[chosen[0], 1] - 0.5) <= PARAMS.max_radius


def test_returns_inside_the_footprint_are_dropped():
    ranges = np.full(360, np.inf)
    ranges[0] = 0.13                   # 9.8 cm ahead of the axle: the robot's own body
    ranges[180] = 0.5
    scan = Scan(0.0, 2 * math.pi / 360, 0.0, 0.2, 0.12, 3.5, ranges, np.zeros(0), 1.0)
    result = scan_to_circles(scan, *_static_history(np.zeros(3), 1.0), PARAMS)
    assert result.valid_beams == 1 and len(result.radii) == 1
    assert result.centres[0, 0] < -0.5


def _scan(ranges, **changes):
    base = Scan(0.0, 2 * math.pi / max(len(ranges), 1), 0.0, 0.2, 0.12, 3.5,
                np.asarray(ranges, float), np.zeros(0), 1.0)
    return dataclasses.replace(base, **changes)


HISTORY = _static_history(np.zeros(3), 1.0)


@pytest.mark.parametrize('scan, words', [
    (_scan(np.ones(360), intensities=np.ones(359)), 'ranges has 360 values but intensities 359'),
    (_scan(np.ones(360), angle_increment=0.0), 'angle_increment is 0'),
    (_scan(np.ones(360), angle_increment=float('nan')), 'angle_increment = nan'),
    (_scan(np.ones(100_000)), '100000 beams exceed max_beams'),
    (_scan(np.full(360, np.nan)), 'no valid reading in 360 beams (360 NaN'),
    (_scan(np.full(360, -np.inf)), 'no valid reading'),
    (_scan(np.ones(360), stamp=1e6), 'from now'),
    (_scan(np.ones(360), stamp=-1e6), 'from now'),
    (_scan(np.ones(360), stamp=float('inf')), 'stamp = inf'),
    (_scan(np.ones(360), time_increment=1.0), 'max_sweep_time'),
    (_scan(np.ones(360), range_min=4.0), 'range_min < range_max'),
    (_scan(np.ones(720), angle_increment=2 * math.pi / 360), 'more than one turn'),
    (_scan([]), 'empty scan'),
])
def test_bad_scans_are_rejected_with_a_specific_reason(scan, words):
    result = scan_to_circles(scan, *HISTORY, PARAMS, now=1.0)
    assert not result.accepted
    assert words in result.reason, result.reason
    assert result.centres.shape == (0, 2)


def test_all_inf_is_free_space_not_a_failure():
    result = scan_to_circles(_scan(np.full(360, np.inf)), *HISTORY, PARAMS, now=1.0)
    assert result.accepted and len(result.radii) == 0
    assert 'no return within range (0 NaN, 360 +inf' in result.reason


def test_no_pose_is_a_rejection():
    result = scan_to_circles(_scan(np.ones(360)), np.zeros(0), np.zeros((0, 3)), PARAMS)
    assert not result.accepted and 'no pose' in result.reason


@pytest.mark.parametrize('field, value', [('group_distance', -0.1), ('max_beams', 0.5),
                                          ('scan_offset', (0.0, 0.0)),
                                          ('pose_timeout', float('nan'))])
def test_bad_scan_params_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        ScanParams(**{field: value})


floats = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=150, deadline=None)
@given(ranges=st.lists(floats, min_size=0, max_size=400),
       angle_min=floats, angle_increment=floats, time_increment=floats,
       range_min=floats, range_max=floats, stamp=floats,
       intensities=st.integers(0, 2))
def test_garbage_scans_never_raise_and_never_give_nan(ranges, angle_min, angle_increment,
                                                      time_increment, range_min, range_max,
                                                      stamp, intensities):
    n = len(ranges)
    scan = Scan(angle_min, angle_increment, time_increment, 0.2, range_min, range_max,
                np.asarray(ranges, float), np.ones(n + intensities - 1 if intensities else 0),
                stamp)
    pose_times = np.array([-1.0, 0.0, 1.0]) + (stamp if math.isfinite(stamp) else 0.0)
    result = scan_to_circles(scan, pose_times, np.zeros((3, 3)), PARAMS)
    assert isinstance(result.reason, str)
    assert np.all(np.isfinite(result.centres)) and np.all(np.isfinite(result.radii))
    assert np.all(result.radii > 0) and np.all(result.radii <= PARAMS.max_radius)
    assert len(result.centres) == len(result.radii) == len(result.cluster)
    if not result.accepted:
        assert result.reason

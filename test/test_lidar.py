"""Simulated LiDAR: ray-casting against closed forms, REP 117 values, the LDS-02 mode."""

import math

import numpy as np
import pytest

from ripf_nav.core.simulation.lidar import cast_rays, LidarParams, simulate_scan

NO_WALLS = np.zeros((0, 4))
NO_CIRCLES = (np.zeros((0, 2)), np.zeros(0))


def test_ray_against_one_circle_matches_the_chord_distance():
    # circle of radius R at distance D on the x axis; a ray at angle a from the origin meets
    # it at D cos a - sqrt(R^2 - (D sin a)^2) (the near end of the chord), or not at all
    d, radius = 2.0, 0.3
    angles = np.linspace(-0.2, 0.2, 81)
    got = cast_rays(np.zeros((81, 2)), angles, np.array([[d, 0.0]]), np.array([radius]),
                    NO_WALLS)
    offset = d * np.sin(angles)
    hits = np.abs(offset) < radius
    expected = d * np.cos(angles[hits]) - np.sqrt(radius ** 2 - offset[hits] ** 2)
    np.testing.assert_allclose(got[hits], expected, rtol=0, atol=1e-12)
    assert np.all(np.isinf(got[~hits]))
    assert hits.sum() > 40 and (~hits).sum() >= 20


def test_ray_against_a_wall_at_known_distance():
    wall = np.array([[2.0, -5.0, 2.0, 5.0]])
    angles = np.linspace(-1.0, 1.0, 41)
    got = cast_rays(np.zeros((41, 2)), angles, *NO_CIRCLES, wall)
    np.testing.assert_allclose(got, 2.0 / np.cos(angles), rtol=1e-12)
    behind = cast_rays(np.zeros((1, 2)), np.array([math.pi]), *NO_CIRCLES, wall)
    past_end = cast_rays(np.zeros((1, 2)), np.array([1.3]), *NO_CIRCLES, wall)  # y > 5
    assert np.isinf(behind[0]) and np.isinf(past_end[0])


def test_nearest_of_a_circle_and_a_wall_wins():
    got = cast_rays(np.zeros((1, 2)), np.zeros(1), np.array([[3.0, 0.0]]), np.array([0.5]),
                    np.array([[1.5, -1.0, 1.5, 1.0]]))
    assert got[0] == pytest.approx(1.5)


def test_lds01_scan_fields_noise_and_rep117_values():
    params = LidarParams()
    rng = np.random.default_rng(3)
    walls = np.array([[1.0, -10.0, 1.0, 10.0]])   # a wall 1 m ahead of the axle
    scan = simulate_scan(7.0, np.zeros(3), *NO_CIRCLES, walls, params, rng)
    assert scan.ranges.shape == (360,) and scan.intensities.shape == (360,)
    assert scan.angle_increment == pytest.approx(2 * math.pi / 360)
    assert scan.scan_time == pytest.approx(0.2) and scan.stamp == 7.0
    assert scan.time_increment == pytest.approx(0.2 / 360)
    angle = scan.angle_min + np.arange(360) * scan.angle_increment
    truth = 1.032 / np.cos(angle)                   # the LiDAR sits 3.2 cm behind the axle
    seen = (np.cos(angle) > 0) & (truth <= 3.5)
    residual = scan.ranges[seen] - truth[seen]
    assert 0.007 < residual.std() < 0.013 and abs(residual.mean()) < 0.004
    assert np.all(scan.ranges[~seen] == np.inf)     # REP 117: no return is +inf
    close = simulate_scan(0.0, np.zeros(3), np.array([[0.0, 0.0]]), np.array([0.05]),
                          NO_WALLS, params, rng)
    assert np.all(close.ranges == -np.inf)          # inside range_min: -inf


def test_same_seed_same_scan():
    params = LidarParams()
    a = simulate_scan(0.0, np.zeros(3), np.array([[1.0, 0.0]]), np.array([0.2]), NO_WALLS,
                      params, np.random.default_rng(5))
    b = simulate_scan(0.0, np.zeros(3), np.array([[1.0, 0.0]]), np.array([0.2]), NO_WALLS,
                      params, np.random.default_rng(5))
    np.testing.assert_array_equal(a.ranges, b.ranges)


def test_moving_circle_is_seen_where_it_is_at_each_beam_time():
    # a circle orbiting the robot at the LiDAR's own turn rate stays on every beam: each beam
    # sees it at 1 m only because the centres are evaluated at that beam's time
    params = LidarParams(noise_sigma=0.0, scan_offset=(0.0, 0.0, 0.0))
    omega = 2 * math.pi * params.rate

    def centres_at(times):
        phase = omega * (times - 0.0)
        return np.stack([1.2 * np.cos(phase), 1.2 * np.sin(phase)], -1)[:, None, :]

    scan = simulate_scan(0.0, np.zeros(3), centres_at, np.array([0.2]), NO_WALLS, params,
                         np.random.default_rng(0))
    np.testing.assert_allclose(scan.ranges, 1.0, atol=1e-9)


def test_lds02_mode_varies_beam_count_and_reports_nan_bins():
    params = LidarParams(model='lds-02', nan_fraction=0.05)
    rng = np.random.default_rng(11)
    walls = np.array([[-2, -2, 2, -2], [2, -2, 2, 2], [2, 2, -2, 2], [-2, 2, -2, -2]], float)
    scans = [simulate_scan(0.2 * k, np.zeros(3), *NO_CIRCLES, walls, params, rng)
             for k in range(10)]
    counts = {len(s.ranges) for s in scans}
    assert len(counts) > 1 and all(355 <= c <= 365 for c in counts)
    assert all(s.range_max == 100.0 for s in scans)
    nan_share = np.mean([np.isnan(s.ranges).mean() for s in scans])
    assert 0.02 < nan_share < 0.09
    for s in scans:
        assert s.angle_increment * len(s.ranges) == pytest.approx(2 * math.pi)


@pytest.mark.parametrize('field, value', [('beams', 0), ('range_min', -1.0),
                                          ('noise_sigma', float('nan')), ('model', 'lds-03')])
def test_bad_lidar_params_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        LidarParams(**{field: value})

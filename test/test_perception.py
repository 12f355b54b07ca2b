"""Scan -> circles: clustering accuracy, angle conventions, de-skew, poses, bad input."""

import dataclasses
import math

from benchmarks.scan_circles import scene
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from ripf_nav.core.perception.scan_circles import (chain_minima, nearest_in_cluster, poses_at,
                                                   Scan, scan_to_circles, ScanParams)
from ripf_nav.core.simulation.lidar import LidarParams, simulate_scan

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
    # a straight wall has one side: the same circle with scan_wall_sides
    sides = nearest_in_cluster(np.array([0.0, 0.5]), result.centres, result.radii,
                               result.cluster, sides=True)
    assert sides.tolist() == chosen.tolist()


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 3), st.integers(0, 4)), max_size=12))
def test_chain_minima_are_the_rows_no_farther_than_the_one_before_nearer_than_the_next(rows):
    group = np.array([g for g, _ in rows], np.int64)
    rho = np.array([float(r) for _, r in rows])         # small integers: ties included
    want = [(i == 0 or group[i - 1] != group[i] or rho[i] <= rho[i - 1])
            and (i == len(rows) - 1 or group[i + 1] != group[i] or rho[i] < rho[i + 1])
            for i in range(len(rows))]
    assert chain_minima(rho, group).tolist() == want
    # every run of a group along the rows keeps at least one circle, its nearest among them
    for start in [i for i in range(len(rows)) if i == 0 or group[i - 1] != group[i]]:
        end = start
        while end + 1 < len(rows) and group[end + 1] == group[start]:
            end += 1
        kept = [i for i in range(start, end + 1) if want[i]]
        assert kept and min(rho[kept]) == min(rho[start:end + 1])


def test_each_wall_of_a_hall_seen_as_one_cluster_pushes_with_scan_wall_sides():
    """
    Keep the nearest circle of each side of a cluster that turns corners (``sides``).

    A hall 1.5 m wide closed at its end (x = 0): its two walls and the end wall are one
    cluster.  The robot 0.1 m off its middle: the nearest circle alone is on the nearer wall,
    and the far wall does not push (the rotating field then flipped across the hall: doorway,
    deployment configuration, twice as slow as with the walls known).  With ``sides``: one circle
    on each long wall, each the wall's nearest (within a circle's spacing), and the end wall's
    nearest, 1.4 m away.
    """
    rng = np.random.default_rng(3)
    walls = np.array([[0.0, 0.25, 3.0, 0.25], [0.0, 1.75, 3.0, 1.75], [0.0, 0.25, 0.0, 1.75]])
    pose = np.array([1.4, 0.9, 0.0])
    scan = simulate_scan(0.0, pose, np.zeros((0, 2)), np.zeros(0), walls, LidarParams(), rng)
    result = scan_to_circles(scan, *_static_history(pose, 0.0), PARAMS)
    assert len(set(result.cluster.tolist())) == 1           # one U-shaped chain
    one = nearest_in_cluster(pose[:2], result.centres, result.radii, result.cluster)
    assert len(one) == 1 and abs(result.centres[one[0], 1] - 0.25) < 0.05   # the nearer wall
    sides = nearest_in_cluster(pose[:2], result.centres, result.radii, result.cluster,
                               sides=True)
    found = result.centres[sides]
    for wall_y in (0.25, 1.75):
        on_wall = found[np.abs(found[:, 1] - wall_y) < 0.05]
        assert len(on_wall) == 1 and abs(on_wall[0, 0] - pose[0]) <= 2 * PARAMS.max_radius
    assert len(found) <= 3 and np.all((np.abs(found[:, 1] - 0.25) < 0.05)
                                      | (np.abs(found[:, 1] - 1.75) < 0.05)
                                      | (np.abs(found[:, 0]) < 0.05))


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


def test_a_scan_begun_before_the_first_pose_is_refused():
    # the first scan after start-up: extrapolated back, it would rest on poses this history
    # never had, and a bag replay whose history began earlier would place it elsewhere
    times, poses = np.array([1.02, 1.04]), np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]])
    early = scan_to_circles(_scan(np.ones(360)), times, poses, PARAMS)     # stamped 1.0 s
    assert not early.accepted
    assert early.reason.startswith('no pose before the scan stamp 1.000 s')
    assert '0.020 s later' in early.reason
    # from a pose at the stamp on, it is taken
    at_stamp = scan_to_circles(_scan(np.ones(360)), np.concatenate([[1.0], times]),
                               np.concatenate([[[0.0, 0.0, 0.0]], poses]), PARAMS)
    assert at_stamp.accepted


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_poses_at_depends_only_on_the_poses_that_bracket_the_times(seed):
    # a replay's pose history may begin long before the planner's: from the pose at or before
    # the earliest time on, the bits are the same (the yaw is unwrapped within that window)
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.005, 0.015, 400))
    poses = np.column_stack([np.cumsum(rng.normal(0.0, 0.01, 400)),
                             np.cumsum(rng.normal(0.0, 0.01, 400)),
                             np.cumsum(rng.normal(0.0, 0.4, 400))])   # yaw winds round
    poses[:, 2] = (poses[:, 2] + math.pi) % (2.0 * math.pi) - math.pi
    for first, query in ((200, np.linspace(times[200], times[260], 90)),
                         (200, times[200:230] + 1e-4),
                         (398, np.array([times[-1] + 0.05, times[-1] + 0.3]))):
        whole = poses_at(query, times, poses, 0.25)
        part = poses_at(query, times[first:], poses[first:], 0.25)
        assert np.array_equal(whole, part)
    # the closed form: linear between the bracketing poses, yaw along the shorter arc
    query = np.sort(rng.uniform(times[10], times[-10], 50))
    got = poses_at(query, times, poses, 0.25)
    after = np.searchsorted(times, query, 'right')
    share = (query - times[after - 1]) / (times[after] - times[after - 1])
    step = (poses[after, 2] - poses[after - 1, 2] + math.pi) % (2.0 * math.pi) - math.pi
    yaw = poses[after - 1, 2] + share * step
    np.testing.assert_allclose(np.cos(got[:, 2]), np.cos(yaw), atol=1e-12)
    np.testing.assert_allclose(np.sin(got[:, 2]), np.sin(yaw), atol=1e-12)
    np.testing.assert_allclose(got[:, :2], poses[after - 1, :2] + share[:, None]
                               * (poses[after, :2] - poses[after - 1, :2]), atol=1e-12)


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


# --- an independent oracle: the module docstring's steps, one beam and one point at a time


def _oracle_pose(t, pose_times, poses, timeout):
    """Pose at time t: bracketing poses interpolated, else the end one moved on (plain loop)."""
    k = len(pose_times)

    def short(a, b):
        return math.atan2(math.sin(b - a), math.cos(b - a))

    for j in range(k - 1):
        t0, t1 = pose_times[j], pose_times[j + 1]
        if t0 <= t < t1:
            f = (t - t0) / (t1 - t0)
            p0, p1 = poses[j], poses[j + 1]
            return (p0[0] + f * (p1[0] - p0[0]), p0[1] + f * (p1[1] - p0[1]),
                    p0[2] + f * short(p0[2], p1[2]))
    if t >= pose_times[-1]:
        end, a, b, ahead = k - 1, k - 2, k - 1, min(t - pose_times[-1], timeout)
    else:
        end, a, b, ahead = 0, 0, 1, max(t - pose_times[0], -timeout)
    p = poses[end]
    if k < 2 or pose_times[b] <= pose_times[a]:
        return tuple(p)
    span = pose_times[b] - pose_times[a]
    pa, pb = poses[a], poses[b]
    return (p[0] + ahead * (pb[0] - pa[0]) / span, p[1] + ahead * (pb[1] - pa[1]) / span,
            p[2] + ahead * short(pa[2], pb[2]) / span)


def _oracle_points(scan, pose_times, poses, params):
    """Return the valid beams as (world point, LiDAR position, range), in beam order."""
    ox, oy, oyaw = params.scan_offset
    top = min(scan.range_max, params.max_range)
    step = scan.time_increment if params.deskew else 0.0
    out = []
    for i, r in enumerate(scan.ranges):
        r = float(r)
        if not scan.range_min <= r <= top:
            continue
        bearing = oyaw + scan.angle_min + i * scan.angle_increment
        lx, ly = ox + r * math.cos(bearing), oy + r * math.sin(bearing)
        if math.hypot(lx, ly) < params.footprint_radius:
            continue
        px, py, yaw = _oracle_pose(scan.stamp + i * step, pose_times, poses,
                                   params.pose_timeout)
        c, s = math.cos(yaw), math.sin(yaw)
        out.append(((px + c * lx - s * ly, py + s * lx + c * ly),
                    (px + c * ox - s * oy, py + s * ox + c * oy), r))
    return out


def _oracle_clusters(points, params, full_turn):
    """Split the points where a gap exceeds group_distance + group_proportion * range."""
    def joined(a, b):
        return (math.dist(a[0], b[0]) <=
                params.group_distance + params.group_proportion * a[2])

    m = len(points)
    cut = [i for i in range(m - 1) if not joined(points[i], points[i + 1])]
    if full_turn and m > 2 and cut and joined(points[-1], points[0]):
        points = points[cut[0] + 1:] + points[:cut[0] + 1]
    clusters = [[points[0]]]
    for a, b in zip(points, points[1:]):
        if joined(a, b):
            clusters[-1].append(b)
        else:
            clusters.append([b])
    return clusters


def _oracle_circle(cluster, inc, params):
    """One circle behind the visible arc of a short cluster (module docstring, step 5)."""
    lo, hi = params.min_radius, params.max_radius
    (ax, ay), (bx, by) = cluster[0][0], cluster[-1][0]
    sx, sy = cluster[len(cluster) // 2][1]
    a, b = (ax - sx, ay - sy), (bx - sx, by - sy)
    seen = math.atan2(abs(a[0] * b[1] - a[1] * b[0]), a[0] * b[0] + a[1] * b[1])
    sin_half = math.sin(min(0.5 * (seen + inc), 1.2))
    near = min(p[2] for p in cluster)
    radius = min(max(near * sin_half / (1.0 - sin_half), lo), hi)
    mx, my = 0.5 * (ax + bx) - sx, 0.5 * (ay + by) - sy
    norm = max(math.hypot(mx, my), 1e-12)
    ux, uy = mx / norm, my / norm
    top = bottom = 0.0
    for (px, py), _, _ in cluster:
        vx, vy = px - sx, py - sy
        perp = min(abs(vx * uy - vy * ux), radius)
        depth = math.sqrt(radius * radius - perp * perp)
        weight = depth / radius + 1e-3
        top += weight * (vx * ux + vy * uy + depth)
        bottom += weight
    dist = top / bottom if math.isfinite(top / bottom) else near + radius
    return (sx + dist * ux, sy + dist * uy), radius


def _oracle_chain(cluster, params):
    """Pieces of equal arc length along a long cluster, one circle each."""
    arc = [0.0]
    for a, b in zip(cluster, cluster[1:]):
        arc.append(arc[-1] + math.dist(a[0], b[0]))
    pieces = max(math.ceil(arc[-1] / (2.0 * params.max_radius)), 1)
    groups = {}
    for point, s in zip(cluster, arc):
        groups.setdefault(min(math.floor(s / (arc[-1] / pieces)), pieces - 1), []).append(point)
    out = []
    for group in (groups[key] for key in sorted(groups)):
        cx = sum(p[0][0] for p in group) / len(group)
        cy = sum(p[0][1] for p in group) / len(group)
        spread = max(math.hypot(p[0][0] - cx, p[0][1] - cy) for p in group)
        out.append(((cx, cy), min(max(spread, params.min_radius), params.max_radius)))
    return out


def _oracle(scan, pose_times, poses, params):
    points = _oracle_points(scan, pose_times, poses, params)
    n, inc = len(scan.ranges), abs(scan.angle_increment)
    full_turn = inc * n >= 2 * math.pi - 1.5 * inc
    centres, radii, labels = [], [], []
    for cluster in (_oracle_clusters(points, params, full_turn) if points else []):
        if len(cluster) < params.min_points:
            continue
        if math.dist(cluster[0][0], cluster[-1][0]) <= 2.0 * params.max_radius:
            circles = [_oracle_circle(cluster, inc, params)]
        else:
            circles = _oracle_chain(cluster, params)
        label = labels[-1] + 1 if labels else 0
        for centre, radius in circles:
            centres.append(centre)
            radii.append(radius)
            labels.append(label)
    return np.reshape(centres, (-1, 2)), np.array(radii), np.array(labels, np.int64)


ROOM = np.array([[-3, -3, 3, -3], [3, -3, 3, 3], [3, 3, -3, 3], [-3, 3, -3, -3]], float)
ORACLE_PARAMS = [{}, {'deskew': False}, {'min_points': 3}, {'max_radius': 0.1},
                 {'group_distance': 0.05, 'group_proportion': 0.02}]


@pytest.mark.parametrize('seed', [*range(24), 32])
def test_circles_equal_a_plain_python_oracle_to_1e_12(seed):
    # LDS-01 and LDS-02 (NaN bins, varying beam count), 90/360/2,000 beams, negative
    # increments, a robot driving and turning during the sweep (de-skew), a walled room (chains);
    # seed 32 (90 beams, max_radius 0.1) has a chain piece that no point falls in
    rng = np.random.default_rng(seed)
    centres, radii = scene(rng, 1 + seed % 5)
    omega = rng.uniform(-2.84, 2.84)

    def pose_at(t):
        t = np.asarray(t, float)
        return np.stack([0.1 * t, -0.05 * t, omega * t], -1)

    lidar = LidarParams(model=('lds-01', 'lds-02')[seed % 2], beams=(360, 2000, 90)[seed % 3])
    scan = simulate_scan(10.0, pose_at, centres, radii, ROOM if seed % 4 == 0 else NO_WALLS,
                         lidar, rng)
    if seed % 5 == 1:
        scan = _reverse(scan)
    pose_times = np.arange(9.8, 10.4, 0.01) if seed % 3 else np.arange(9.8, 10.05, 0.01)
    poses = pose_at(pose_times)
    for changes in ORACLE_PARAMS:
        params = dataclasses.replace(PARAMS, **changes)
        got = scan_to_circles(scan, pose_times, poses, params)
        want = _oracle(scan, pose_times, poses, params)
        assert got.accepted, got.reason
        assert got.centres.shape == want[0].shape, (changes, got.centres.shape, want[0].shape)
        np.testing.assert_array_equal(got.cluster, want[2], err_msg=str(changes))
        np.testing.assert_allclose(got.centres, want[0], rtol=0, atol=1e-12,
                                   err_msg=str(changes))
        np.testing.assert_allclose(got.radii, want[1], rtol=0, atol=1e-12, err_msg=str(changes))


# --- bad input (issue 11): each kind has a clear reason; none raises or gives a NaN


@pytest.mark.parametrize('scan, words', [
    (_scan(np.ones(360), angle_increment=float('inf')), 'angle_increment = inf is not finite'),
    (_scan(np.ones(360), angle_increment=-0.0), 'angle_increment is 0'),
    (_scan(np.ones(8193)), '8193 beams exceed max_beams = 8192 (a Turtlebot3 LDS-01 sends 360'),
    (_scan(np.ones(360), stamp=6.5), 'stamp 6.500 s is +5.500 s from now, beyond max_stamp_skew'),
    (_scan(np.ones(360), stamp=-4.5), 'stamp -4.500 s is -5.500 s from now'),
    (_scan(np.r_[np.full(180, np.nan), np.full(180, -np.inf)]),
     'no valid reading in 360 beams (180 NaN, 0 +inf, 180 other outside [0.12, 3.5] m)'),
    (_scan(np.full(360, np.nan), range_max=100.0), 'no valid reading in 360 beams (360 NaN'),
    (_scan(np.ones(360), intensities=np.ones(361)), 'ranges has 360 values but intensities 361'),
    (_scan(np.ones(360), time_increment=float('nan')), 'time_increment = nan is not finite'),
    (_scan(np.ones(360), range_min=-1.0), 'need 0 <= range_min < range_max'),
])
def test_more_bad_scans_are_rejected_with_a_specific_reason(scan, words):
    result = scan_to_circles(scan, *HISTORY, PARAMS, now=1.0)
    assert not result.accepted
    assert words in result.reason, result.reason
    assert result.centres.shape == (0, 2) and result.radii.shape == (0,)


def test_non_numeric_ranges_are_a_rejection_not_an_exception():
    scan = dataclasses.replace(_scan(np.ones(3)), ranges=np.array(['a', 'b', 'c']))
    result = scan_to_circles(scan, *HISTORY, PARAMS)
    assert not result.accepted and 'ranges or intensities are not numbers' in result.reason


def test_the_beam_cap_and_the_stamp_skew_are_inclusive_limits():
    ranges = np.full(8192, np.inf)
    ranges[::512] = 1.0
    at_cap = scan_to_circles(_scan(ranges), *HISTORY, PARAMS, now=1.0)
    assert at_cap.accepted and at_cap.beams == 8192 and len(at_cap.radii) == 16
    for stamp in (-3.9, 5.9):           # 4.9 s either side of now = 1.0
        result = scan_to_circles(_scan(np.ones(360), stamp=stamp),
                                 *_static_history(np.zeros(3), stamp), PARAMS, now=1.0)
        assert result.accepted, result.reason


def test_non_finite_poses_in_the_history_are_ignored():
    rng = np.random.default_rng(3)
    pose = np.array([0.2, 0.1, 0.4])
    scan = simulate_scan(1.0, pose, np.array([[1.5, 0.5]]), np.array([0.2]), NO_WALLS,
                         LidarParams(), rng)
    times, poses = _static_history(pose, 1.0)
    clean = scan_to_circles(scan, times, poses, PARAMS)
    dirty = scan_to_circles(scan, np.r_[times, 1.1, np.nan],
                            np.vstack([poses, [np.nan, 0.0, 0.0], pose]), PARAMS)
    assert clean.accepted and dirty.accepted
    np.testing.assert_array_equal(dirty.centres, clean.centres)
    only_bad = scan_to_circles(scan, np.array([1.0]), np.array([[np.inf, 0.0, 0.0]]), PARAMS)
    assert not only_bad.accepted and only_bad.reason == 'no pose received yet'

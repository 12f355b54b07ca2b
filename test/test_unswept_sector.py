"""
A person in the sector a LiDAR sweep did not cover does not vanish for a scan.

A robot turning in place against the LDS-01's spin turns each beam back towards the first: at
2.84 rad/s a 5 Hz sweep misses 0.57 rad of the room.  The scan's circles replace the previous
scan's, so a person in that sector vanished for one scan, and her track restarted when she came
back (scan + unicycle pacing: touched while moving, issue 18).  ``scan_carry_unswept`` keeps the
previous scan's circles in that sector, moved on by their tracks.  Oracles: the world bearing of
every beam, computed here from the poses (the sector is the largest gap between them), and the
simulated person's true position.
"""

import math

import numpy as np
import pytest

from ripf_nav.core.params import PlannerParams, ScanParams
from ripf_nav.core.perception.obstacle_view import carry_unswept
from ripf_nav.core.perception.scan_circles import unswept_sector
from ripf_nav.core.session import NavigationSession, Pose2D
from ripf_nav.core.simulation.lidar import LidarParams, simulate_scan

TURN = -2.84                                  # rad/s: the Burger's limit, against the spin
START = 10.0                                  # s: the first pose
SPEED = np.array([0.0, 0.4])                  # m/s: the person's walk


def _yaw(t):
    return TURN * (np.asarray(t, float) - START)


def _gap_oracle(turn, inc, n=360, sweep=0.2):
    """Return ``(start, width)`` of the largest gap between the beams' world bearings."""
    step = sweep / n
    beam = np.arange(n)
    bearing = np.sort((turn * beam * step + beam * inc) % (2.0 * math.pi))
    gaps = np.diff(np.concatenate([bearing, [bearing[0] + 2.0 * math.pi]]))
    widest = int(np.argmax(gaps))
    # each beam is |inc| wide: the sector starts half a beam past the one before the gap
    return bearing[widest] + 0.5 * abs(inc), gaps[widest] - abs(inc)


@pytest.mark.parametrize('turn, spin', [(-2.84, 1), (2.84, -1), (-1.0, 1), (2.84, 1),
                                        (-2.84, -1), (0.0, 1), (-0.05, 1)])
def test_the_sector_is_the_largest_gap_between_the_beams(turn, spin):
    inc = spin * 2.0 * math.pi / 360
    times = np.linspace(-1.0, 1.0, 201)
    poses = np.stack([np.zeros_like(times), np.zeros_like(times), turn * times], axis=-1)
    values = {'angle_increment': inc, 'time_increment': 0.2 / 360, 'stamp': 0.0,
              'angle_min': 0.0}
    params = ScanParams(scan_offset=(0.0, 0.0, 0.0))
    got = unswept_sector(values, 360, times, poses, params)
    start, width = _gap_oracle(turn, inc)
    if width <= 2.0 * abs(inc):             # turning with the spin, at rest, or slowly
        assert got is None
        return
    x, y, got_start, got_width = got
    assert (x, y) == (0.0, 0.0)
    assert got_width == pytest.approx(width, abs=1e-9)
    assert got_width == pytest.approx(abs(turn) * 359 * 0.2 / 360, abs=1e-9)
    assert (got_start - start + math.pi) % (2.0 * math.pi) - math.pi == pytest.approx(0.0,
                                                                                      abs=1e-9)


def test_no_sector_without_deskew_or_a_full_turn():
    times = np.linspace(-1.0, 1.0, 201)
    poses = np.stack([np.zeros_like(times), np.zeros_like(times), -2.84 * times], axis=-1)
    full = {'angle_increment': math.radians(1.0), 'time_increment': 0.2 / 360, 'stamp': 0.0,
            'angle_min': 0.0}
    assert unswept_sector(full, 360, times, poses, ScanParams()) is not None
    assert unswept_sector(full, 360, times, poses, ScanParams(deskew=False)) is None
    assert unswept_sector({**full, 'time_increment': 0.0}, 360, times, poses,
                          ScanParams()) is None
    # a 270-degree LiDAR always has its gap behind: nothing is carried into it
    assert unswept_sector(full, 270, times, poses, ScanParams()) is None


def test_carry_moves_the_circles_in_the_sector_on_and_grows_them():
    previous = (np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]]), np.array([0.2, 0.2, 0.3]),
                np.array([4, 4, 9]))
    velocities = np.array([[0.0, 0.5], [0.0, 0.0], [0.0, 0.5]])
    seen = (np.array([[2.0, 2.0]]), np.array([0.1]), np.array([3]))
    # the sector from 80 to 190 degrees holds the second and third circles
    sector = (0.0, 0.0, math.radians(80.0), math.radians(110.0))
    centres, radii, cluster = carry_unswept(seen, sector, previous, velocities, 0.2, 2.0)
    np.testing.assert_allclose(centres, [[2.0, 2.0], [0.0, 1.0], [-1.0, 0.1]])
    np.testing.assert_allclose(radii, [0.1, 0.2 + 0.04, 0.3 + 0.04])
    assert cluster.tolist() == [3, 4, 5]       # each carried cluster a new one after the scan's
    # nothing to carry: the scan as it is
    for args in ((None, previous, 0.2), (sector, previous, 0.0),
                 (sector, (np.zeros((0, 2)), np.zeros(0), np.zeros(0, int)), 0.2)):
        out = carry_unswept(seen, args[0], args[1], velocities[:len(args[1][1])], args[2], 2.0)
        assert out is seen


def _person(t):
    """Her true centre at ``t``: at 1.2 m, in the sector of the sweep begun at 10.8 s."""
    middle = START + 0.9                     # the mid-sweep time of that scan
    sector_middle = float(_yaw(START + 0.8)) - 0.29
    where = 1.2 * np.array([math.cos(sector_middle), math.sin(sector_middle)])
    return where + SPEED * (np.asarray(t, float)[..., None] - middle)


def _turning_session(carry, tracker):
    """
    Turn the session's robot in place against the spin past a walking person.

    Return per scan (stamps 10.0, 10.2, ..., 11.4): the distance from her true centre at
    mid-sweep to the nearest scan circle, and that circle's track key.
    """
    session = NavigationSession(PlannerParams(use_scan=True, scan_carry_unswept=carry,
                                              scan_tracker=tracker))
    radius = np.array([0.2])
    out = []
    session.on_pose(Pose2D(0.0, 0.0, float(_yaw(START)), START), 'world', START)
    for k in range(1, 81):                                # 1.6 s of poses at 50 Hz
        t = START + 0.02 * k
        session.on_pose(Pose2D(0.0, 0.0, float(_yaw(t)), t), 'world', t)
        if k % 10 == 0:                                   # a sweep begun 0.2 s ago
            stamp = t - 0.2
            scan = simulate_scan(
                stamp, lambda times: np.stack([0.0 * times, 0.0 * times, _yaw(times)], axis=-1),
                lambda times: _person(times)[..., None, :], radius, np.zeros((0, 4)),
                LidarParams(), np.random.default_rng(k))
            assert session.on_scan(scan, 'base_scan', t) is None
            truth = _person(stamp + 0.1)
            gap = np.linalg.norm(session.scan_centres - truth, axis=1)
            nearest = int(np.argmin(gap)) if len(gap) else None
            out.append((float(gap[nearest]) if len(gap) else math.inf,
                        session.scan_keys[nearest] if len(gap) else None))
    return out


@pytest.mark.parametrize('tracker', ['difference', 'kalman'])
def test_a_person_in_the_unswept_sector_stays_where_her_track_says(tracker):
    without = _turning_session(False, tracker)
    carried = _turning_session(True, tracker)
    target = 4                                # the sweep begun at 10.8 s: she is in its gap
    # the geometry: without carrying she vanishes from that scan only
    assert without[target][0] > 1.0
    assert all(gap < 0.25 for gap, _ in without[1:target] + without[target + 1:])
    # carried, she stays within a walk of 0.05 m of where she is, on the same track
    assert carried[target][0] < 0.05
    assert carried[target][1] == carried[target - 1][1] == carried[target + 1][1]
    if tracker == 'difference':
        assert without[target + 1][1] != without[target - 1][1]    # her track restarted
    else:                                       # her Kalman track coasted through the gap
        assert without[target + 1][1] == without[target - 1][1]
    # elsewhere the scans are the same
    assert carried[:target] == without[:target]

"""Maps where no path exists: hand-built maps and a brute-force grid flood fill as oracles."""

from collections import deque
import math

import numpy as np
import pytest
from ripf_nav.core.planning.reachability import (count_reasons, GOAL_COVERED, no_path_reasons,
                                                 PATH, SEPARATED, START_COVERED)


def ring(count, distance, radius, centre=(0.0, 0.0), missing=()):
    """``count`` discs evenly on a circle round ``centre``, without the indices ``missing``."""
    angle = np.linspace(0.0, 2.0 * math.pi, count, endpoint=False)
    centres = np.stack([centre[0] + distance * np.cos(angle),
                        centre[1] + distance * np.sin(angle)], axis=-1)
    keep = [i for i in range(count) if i not in missing]
    return centres[keep], np.full(len(keep), radius)


def reason(start, goal, centres, radii, **kwargs):
    return int(no_path_reasons(np.array([start], float), np.array([goal], float),
                               np.asarray(centres, float)[None], np.asarray(radii, float)[None],
                               **kwargs)[0])


def test_a_closed_ring_round_the_start_separates_it_from_the_goal():
    # 12 discs of radius 1 on a circle of radius 3: neighbours 1.55 m apart, they overlap.
    centres, radii = ring(12, 3.0, 1.0)
    assert reason((0, 0), (10, 0), centres, radii, goal_tolerance=0.5) == SEPARATED
    # the same ring round the goal, and both inside the ring: a path
    assert reason((10, 0), (0, 0), centres, radii, goal_tolerance=0.5) == SEPARATED
    assert reason((0.5, 0), (-0.5, 0.5), centres, radii) == PATH


def test_a_gap_in_the_ring_lets_a_robot_through_only_if_it_is_narrower_than_the_gap():
    # one disc missing: its neighbours are 60 degrees apart on the circle, their centres
    # 2 * 3 * sin(30 deg) = 3 m apart, so the gap between their surfaces is 1 m wide.
    centres, radii = ring(12, 3.0, 1.0, missing=(0,))
    assert np.linalg.norm(centres[0] - centres[-1]) - 2.0 == pytest.approx(1.0)
    assert reason((0, 0), (10, 0), centres, radii, robot_radius=0.0) == PATH
    assert reason((0, 0), (10, 0), centres, radii, robot_radius=0.45) == PATH
    assert reason((0, 0), (10, 0), centres, radii, robot_radius=0.55) == SEPARATED


def test_two_nested_rings_and_a_point_between_them():
    inner, r_inner = ring(12, 3.0, 1.0)
    outer, r_outer = ring(24, 8.0, 1.5)
    centres, radii = np.concatenate([inner, outer]), np.concatenate([r_inner, r_outer])
    assert reason((0, 0), (5.5, 0), centres, radii) == SEPARATED     # inner hole / annulus
    assert reason((5.5, 0), (0, 5.5), centres, radii) == PATH        # both in the annulus
    assert reason((5.5, 0), (20, 0), centres, radii) == SEPARATED    # annulus / outside


def test_a_wall_of_discs_across_the_bounds_cuts_the_map():
    ys = np.arange(0.5, 10.0, 1.5)            # 0.5 ... 9.5, radius 1: from y < 0 to y > 10
    centres = np.stack([np.full(ys.size, 5.0), ys], axis=-1)
    radii = np.ones(ys.size)
    bounds = (0.0, 10.0, 0.0, 10.0)
    assert reason((1, 5), (9, 5), centres, radii, bounds=bounds) == SEPARATED
    assert reason((1, 5), (1, 8), centres, radii, bounds=bounds) == PATH
    # in the plane the robot walks round the wall's ends
    assert reason((1, 5), (9, 5), centres, radii) == PATH
    # without the top disc the wall stops at y = 9: a 1 m gap below the top side, which the
    # robot's centre (kept inside the bounds) crosses unless the robot radius exceeds 1 m
    assert reason((1, 5), (9, 5), centres[:-1], radii[:-1], bounds=bounds) == PATH
    assert reason((1, 5), (9, 5), centres[:-1], radii[:-1], robot_radius=0.9,
                  bounds=bounds) == PATH
    assert reason((1, 5), (9, 5), centres[:-1], radii[:-1], robot_radius=1.1,
                  bounds=bounds) == SEPARATED
    # a diagonal chain from the left side to the bottom side cuts off the corner
    diagonal = np.array([[0.0, 3.0], [1.0, 2.0], [2.0, 1.0], [3.0, 0.0]])
    assert reason((0.5, 0.5), (8, 8), diagonal, np.ones(4), bounds=bounds) == SEPARATED
    assert reason((0.5, 0.5), (8, 8), diagonal, np.ones(4)) == PATH


def test_a_disc_at_a_corner_crossing_two_sides_without_covering_the_corner():
    # centre (1.2, 1.2), radius 1.3: it crosses x = 0 and y = 0 but not the corner (0, 0)
    # (1.70 m away), so the pocket at the corner is cut off.
    centres, radii = np.array([[1.2, 1.2]]), np.array([1.3])
    bounds = (0.0, 10.0, 0.0, 10.0)
    assert reason((0.05, 0.05), (5, 5), centres, radii, bounds=bounds) == SEPARATED
    assert reason((0.05, 0.05), (5, 5), centres, radii) == PATH


def test_goal_inside_a_disc_deeper_than_the_tolerance_and_a_start_inside_a_disc():
    centres, radii = np.array([[10.0, 0.0]]), np.array([2.0])
    assert reason((0, 0), (10.5, 0), centres, radii, goal_tolerance=0.5) == GOAL_COVERED
    # 1.6 m from the centre: the tolerance disc reaches 2.1 m, out of the obstacle
    assert reason((0, 0), (11.6, 0), centres, radii, goal_tolerance=0.5) == PATH
    # the robot radius grows the obstacle
    assert reason((0, 0), (11.6, 0), centres, radii, robot_radius=0.2,
                  goal_tolerance=0.5) == GOAL_COVERED
    assert reason((9, 0), (20, 0), centres, radii) == START_COVERED


def test_a_goal_disc_covered_by_two_discs_together_is_covered():
    # neither disc holds the whole 0.5 m tolerance disc (each reaches 0.4 m past the goal),
    # together they cover it: the centres 1.2 m either side, radius 1.6 (lens half-width
    # sqrt(1.6^2 - 1.2^2) = 1.06 m > 0.5 m)
    centres, radii = np.array([[-1.2, 0.0], [1.2, 0.0]]), np.array([1.6, 1.6])
    assert reason((0, 5), (0, 0), centres, radii, goal_tolerance=0.5) == GOAL_COVERED
    assert reason((0, 5), (0, 0), centres, radii, goal_tolerance=1.2) == PATH


def test_a_covered_goal_point_whose_free_part_is_enclosed_or_not():
    # the goal point is inside disc A but its tolerance disc pokes out into a closed ring's hole
    centres, radii = ring(12, 3.0, 1.0)
    goal = (0.0, 0.0)
    hub = np.array([[0.0, 0.0]]), np.array([0.3])
    both = np.concatenate([centres, hub[0]]), np.concatenate([radii, hub[1]])
    assert reason((10, 0), goal, *both, goal_tolerance=0.5) == SEPARATED
    assert reason((0, 1.5), goal, *both, goal_tolerance=0.5) == PATH


def test_input_outside_the_bounds_is_a_clear_error():
    with pytest.raises(ValueError, match=r'start \[0.0, 0.0\] is not strictly inside bounds'):
        reason((0, 0), (5, 5), np.zeros((0, 2)), np.zeros(0), bounds=(0, 10, 0, 10))


def flood_fill_connected(start, goal, centres, radii, box, h):
    """Brute-force oracle: 4-connected free cells of a grid of spacing ``h`` over ``box``."""
    xmin, xmax, ymin, ymax = box
    xs = np.arange(xmin + h / 2, xmax, h)
    ys = np.arange(ymin + h / 2, ymax, h)
    gx, gy = np.meshgrid(xs, ys, indexing='ij')
    free = np.ones(gx.shape, bool)
    for (cx, cy), r in zip(centres, radii):
        free &= (gx - cx) ** 2 + (gy - cy) ** 2 > r * r
    width = free.shape[1]
    open_cells = free.ravel().tolist()

    def cell(p):
        return int((p[0] - xmin) // h) * width + int((p[1] - ymin) // h)

    first, last = cell(start), cell(goal)
    assert open_cells[first] and open_cells[last]
    open_cells[first] = False
    queue = deque([first])
    while queue:
        k = queue.popleft()
        if k == last:
            return True
        row, col = divmod(k, width)
        for nxt, ok in ((k + width, True), (k - width, True), (k + 1, col + 1 < width),
                        (k - 1, col > 0)):
            if ok and 0 <= nxt < len(open_cells) and open_cells[nxt]:
                open_cells[nxt] = False
                queue.append(nxt)
    return False


def free_point(rng, low, high, centres, radii, margin):
    """Return a uniform point at least ``margin`` outside every disc (None after 50 draws)."""
    for _ in range(50):
        point = rng.uniform(low, high)
        if (np.linalg.norm(centres - point, axis=-1) - radii >= margin).all():
            return point
    return None


def ring_map(rng, margin):
    """Return a jittered ring of discs round (3, 3), closed or not; start near the middle."""
    count = int(rng.integers(9, 13))
    angle = (np.arange(count) + rng.uniform(-0.25, 0.25, count)) * 2.0 * math.pi / count
    distance = rng.uniform(1.6, 2.0, count)
    centres = np.stack([3.0 + distance * np.cos(angle), 3.0 + distance * np.sin(angle)], -1)
    radii = rng.uniform(0.5, 1.1, size=count)
    return (free_point(rng, (2.5, 2.5), (3.5, 3.5), centres, radii, margin),
            free_point(rng, (0.0, 0.0), (6.0, 6.0), centres, radii, margin), centres, radii)


def chain_map(rng, margin):
    """Return a jittered chain of discs from the bottom to the top side, start left, goal right."""
    count = int(rng.integers(6, 9))
    y = np.linspace(0.0, 6.0, count) + rng.uniform(-0.3, 0.3, count)
    centres = np.stack([3.0 + rng.uniform(-0.3, 0.3, count), y], -1)
    radii = rng.uniform(0.45, 0.95, size=count)
    return (free_point(rng, (0.2, 0.2), (1.5, 5.8), centres, radii, margin),
            free_point(rng, (4.5, 0.2), (5.8, 5.8), centres, radii, margin), centres, radii)


def clear_margin(start, goal, centres, radii, bounds):
    """Smallest gap between discs, disc and side, point and disc (a grid resolves > 3 h)."""
    gaps = []
    d = np.linalg.norm(centres[:, None] - centres[None], axis=-1) - radii[:, None] - radii
    gaps.append(np.abs(d[np.triu_indices(len(radii), 1)]))   # overlapping or apart
    if bounds is not None:
        x, y = centres[:, 0], centres[:, 1]
        for side in (x - bounds[0], bounds[1] - x, y - bounds[2], bounds[3] - y):
            gaps.append(np.abs(side - radii))
    for p in (start, goal):
        gaps.append(np.linalg.norm(centres - p, axis=-1) - radii)
    return float(np.concatenate(gaps).min())


@pytest.mark.parametrize('bounded', [True, False])
def test_separation_agrees_with_a_grid_flood_fill_on_small_random_maps(bounded):
    # The grid (spacing h, 4-connected) is exact when every gap between two discs, a disc and
    # a side, a point and a disc is wider than 2 h: maps closer to tangency are skipped.
    rng = np.random.default_rng(12)
    h = 0.05
    bounds = (0.0, 6.0, 0.0, 6.0) if bounded else None
    box = bounds if bounded else (-1.5, 7.5, -1.5, 7.5)
    checked = {PATH: 0, SEPARATED: 0}
    for _ in range(400):
        start, goal, centres, radii = (chain_map if bounded else ring_map)(rng, 2 * h)
        if start is None or goal is None:
            continue
        if clear_margin(start, goal, centres, radii, bounds) < 2 * h:
            continue
        code = reason(start, goal, centres, radii, bounds=bounds)
        oracle = flood_fill_connected(start, goal, centres, radii, box, h)
        assert code in checked and (code == PATH) == oracle, (code, start, goal, centres, radii)
        checked[code] += 1
        if min(checked.values()) >= 4 and sum(checked.values()) >= 10:
            break
    assert min(checked.values()) >= 4, checked


def test_reasons_are_vectorised_over_maps_and_counted():
    centres, radii = ring(12, 3.0, 1.0)
    starts = np.array([[0.0, 0.0], [0.0, 0.0], [20.0, 0.0], [3.0, 0.0]])
    goals = np.array([[10.0, 0.0], [0.5, 0.5], [3.0, 0.1], [10.0, 0.0]])
    codes = no_path_reasons(starts, goals, np.broadcast_to(centres, (4,) + centres.shape),
                            np.broadcast_to(radii, (4, 12)), goal_tolerance=0.5)
    np.testing.assert_array_equal(codes, [SEPARATED, PATH, GOAL_COVERED, START_COVERED])
    assert count_reasons(codes) == {'path': 1, 'goal_covered': 1, 'start_covered': 1,
                                    'separated': 1}

"""
People who move like people: path obstacles turn and stop within ``person_max_accel``.

Oracles: finite differences of ``World.centres_at`` (second differences bound the acceleration,
first differences are the velocity), the closed form of a straight walk from rest to rest (a
trapezoid: a t^2 / 2, v t - v^2 / (2 a), L - a (P - t)^2 / 2 with P = L / v + v / a), the
route read from the scenario files as plain YAML, and time reversal for ``reverse``.
"""

import math

from helpers import REPO
import numpy as np
import pytest
from ripf_nav.core.simulation.bench_runs import world_variations
from ripf_nav.core.simulation.scenarios import parse_scenario, ScenarioError
from ripf_nav.core.simulation.walkers import CORNER_SHARE, PERSON_MAX_ACCEL
from ripf_nav.core.simulation.world import ObstacleMotion, point_segment_distance, World
from ripf_nav.io.scenarios import load_scenario
import yaml

MOVING = ('crossing', 'head_on', 'stopped_person', 'overtake', 'ward', 'corridor', 'doorway',
          'pacing', 'stop_ahead')
#: [m] how far a rounded corner may pass from the route's corner point (walkers' docstring)
CORNER_DEVIATION = 0.05
H = 0.02                                      # finite-difference step [s]
TIMES = np.arange(0.0, 150.0, H)              # the unicycle runs' 3000 cycles of 0.05 s


def people(name):
    """Return the scenario's walkers from its YAML: (index, route (K, 2), speed, after)."""
    data = yaml.safe_load((REPO / 'config' / 'scenarios' / f'{name}.yaml').read_text())
    out = []
    for i, entry in enumerate(data['obstacles']):
        if 'path' in entry:
            route = np.array([[entry['x'], entry['y']]] + entry['path'], float)
            if entry.get('after') == 'loop':
                route = np.vstack([route, route[:1]])
            out.append((i, route, float(entry['speed']), entry.get('after', 'stop')))
    return out


def second_difference(centres):
    return np.linalg.norm(centres[2:] - 2.0 * centres[1:-1] + centres[:-2], axis=-1) / H ** 2


@pytest.mark.parametrize('name', MOVING)
def test_every_shipped_walk_accelerates_within_the_bound(name):
    """Nominal and 8 jittered variations (speeds +-20-25 %): |x''| <= a all along 150 s."""
    scenario = load_scenario(name)
    walkers = [i for i, *_ in people(name)]
    assert walkers and scenario.person_max_accel == PERSON_MAX_ACCEL == 2.0
    for world in [scenario.world] + world_variations(scenario, 8, 0):
        centres = world.centres_at(TIMES)[:, walkers]
        assert second_difference(centres).max() <= 2.0 * (1.0 + 1e-7), name
        # the velocity is continuous and is the positions' derivative
        velocity = world.velocities_at(TIMES)[:, walkers]
        step = np.linalg.norm(np.diff(velocity, axis=0), axis=-1)
        assert step.max() <= 2.0 * H * (1.0 + 1e-7)
        numeric = (centres[2:] - centres[:-2]) / (2.0 * H)
        np.testing.assert_allclose(numeric, velocity[1:-1], atol=2.0 * H)


@pytest.mark.parametrize('name', MOVING)
def test_shipped_walks_follow_their_route_at_their_speed(name):
    """
    The route from the YAML: within CORNER_DEVIATION of it, past each corner, at the speed.

    Between corners, farther than v^2 / (2 a) (the distance to reach or lose v) plus, at a
    corner, its largest cut (CORNER_SHARE of the leg) from both ends of a leg, the speed is the
    file's.  A stop walk ends at rest on its last point; reverse turns round on both ends.
    Distances sampled every H are within v H of the closest.
    """
    scenario = load_scenario(name)
    world = scenario.world
    centres = world.centres_at(TIMES)
    speeds = np.linalg.norm(world.velocities_at(TIMES), axis=-1)
    for i, route, speed, after in people(name):
        walls = np.hstack([route[:-1], route[1:]])
        walked = centres[:, i]
        off = point_segment_distance(walked, walls).min(axis=1)
        assert off.max() <= CORNER_DEVIATION + 1e-9, (name, i, off.max())
        passed = np.linalg.norm(walked[:, None, :] - route, axis=-1).min(axis=0)
        assert passed.max() <= CORNER_DEVIATION + speed * H, (name, i, passed)
        edge = walls[:, 2:] - walls[:, :2]
        length = np.hypot(*edge.T)
        along = np.einsum('tkj,kj->tk', walked[:, None, :] - walls[:, :2], edge) / length
        reach = speed ** 2 / (2.0 * PERSON_MAX_ACCEL)
        cruising = np.zeros(len(TIMES), bool)
        corner = np.ones(len(route), bool)
        if after != 'loop':
            corner[[0, -1]] = False                      # the ends: rest, not a cut corner
        for k, leg in enumerate(length):
            low = reach + CORNER_SHARE * leg * corner[k] + 1e-6
            high = leg - reach - CORNER_SHARE * leg * corner[k + 1] - 1e-6
            on_leg = point_segment_distance(walked, walls[k:k + 1])[:, 0] < 1e-9
            cruising |= on_leg & (along[:, k] > low) & (along[:, k] < high)
        assert cruising.sum() > 20, (name, i)            # the check is not vacuous
        np.testing.assert_allclose(speeds[cruising, i], speed, rtol=1e-9)
        assert speeds[:, i].max() <= speed * (1.0 + 1e-12)
        if after == 'stop':
            np.testing.assert_allclose(walked[-1], route[-1], atol=1e-12)
            assert speeds[-1, i] == 0.0
        if after == 'reverse':
            for end in (route[0], route[-1]):
                at = np.linalg.norm(walked - end, axis=-1)
                assert at.min() <= 1e-3 and speeds[np.argmin(at), i] <= 2.0 * H * 1.01


@pytest.mark.parametrize('after', ['stop', 'reverse', 'loop'])
def test_a_straight_walk_is_the_closed_form_trapezoid(after):
    """
    3 m along x at 0.6 m/s from t = 1 s with a = 2: P = L / v + v / a = 5.15 s each way.

    ``loop`` on one point walks out and back: two stops (the route doubles back at both ends),
    the same motion as ``reverse``.
    """
    a, v, length, start = 2.0, 0.6, 3.0, 1.0
    world = World.build([[0.0, 0.0]], [0.25], [
        ObstacleMotion(path=((length, 0.0),), speed=v, after=after, start_time=start)],
        person_max_accel=a)
    period = length / v + v / a
    ramp = v / a

    def out(tau):
        return np.select([tau <= ramp, tau < period - ramp, tau < period],
                         [0.5 * a * tau ** 2, v * tau - v * v / (2.0 * a),
                          length - 0.5 * a * (period - tau) ** 2], length)

    times = np.linspace(0.0, 30.0, 3001)
    tau = np.maximum(times - start, 0.0)
    if after == 'stop':
        x = out(tau)
    else:
        phase = np.mod(tau, 2.0 * period)
        x = np.where(phase <= period, out(phase), out(2.0 * period - phase))
    centres = world.centres_at(times)[:, 0]
    np.testing.assert_allclose(centres[:, 0], x, atol=1e-9)
    np.testing.assert_allclose(centres[:, 1], 0.0, atol=1e-12)


def l_world(after, accel=PERSON_MAX_ACCEL):
    """(0, 0) -> (3, 0) -> (3, 4) at 0.5 m/s from t = 2 s: one corner of 90 degrees."""
    return World.build([[0.0, 0.0]], [0.2], [ObstacleMotion(path=((3.0, 0.0), (3.0, 4.0)),
                                                            speed=0.5, after=after,
                                                            start_time=2.0)],
                       person_max_accel=accel)


def test_a_corner_is_rounded_within_the_bound_and_the_deviation():
    """
    The 90-degree corner at 0.5 m/s: an arc of constant speed, v^2 / r <= a.

    Its centre of curvature (from three close samples) is within r / cos(45 deg) - r <=
    CORNER_DEVIATION of the corner, and the walk's speed there squared over that radius is
    at most a; with a ten times larger bound the arc is wider (r = v^2 / a) than the
    deviation allows: the deviation caps it.
    """
    for accel in (2.0, 0.2):
        world = l_world('stop', accel)
        times = np.arange(2.0, 30.0, 1e-3)
        centres = world.centres_at(times)[:, 0]
        near = np.linalg.norm(centres - (3.0, 0.0), axis=-1)
        k = int(np.argmin(near))
        p0, p1, p2 = centres[k - 20], centres[k], centres[k + 20]
        # circumradius of three points of the arc
        sides = [np.linalg.norm(p1 - p0), np.linalg.norm(p2 - p1), np.linalg.norm(p2 - p0)]
        cross = abs((p1 - p0)[0] * (p2 - p0)[1] - (p1 - p0)[1] * (p2 - p0)[0])
        radius = sides[0] * sides[1] * sides[2] / (2.0 * cross)
        speed = np.linalg.norm(world.velocities_at([times[k]])[0, 0])
        assert speed ** 2 / radius <= accel * (1.0 + 1e-6)
        assert near[k] <= CORNER_DEVIATION + 1e-5            # sampled every 1 ms
        assert radius * (math.sqrt(2.0) - 1.0) == pytest.approx(near[k], abs=1e-6)
        if accel == 2.0:      # the deviation binds: r = 0.05 / (sqrt 2 - 1), v_c = sqrt(a r)
            assert radius == pytest.approx(CORNER_DEVIATION / (math.sqrt(2.0) - 1.0), rel=1e-4)
            assert speed == pytest.approx(math.sqrt(2.0 * radius), rel=1e-6)
        else:                 # a = 0.2: r = v^2 / a = 1.25 m would cut 0.52 m; capped too
            assert speed < 0.5


def test_reverse_is_the_walk_out_played_backwards_and_loop_repeats():
    """reverse: x(P + u) = x(P - u) and period 2 P; loop: later laps repeat with a period."""
    world = l_world('reverse')
    one_way = float(world.walks.cycle[0, 1])
    u = np.linspace(0.0, one_way, 501)
    turn = 2.0 + one_way
    np.testing.assert_allclose(world.centres_at(turn + u), world.centres_at(turn - u),
                               atol=1e-12)
    np.testing.assert_allclose(world.centres_at(2.0 + 2 * one_way + u),
                               world.centres_at(2.0 + u), atol=1e-9)
    np.testing.assert_allclose(world.centres_at(turn)[0, 0], (3.0, 4.0), atol=1e-12)
    loop = l_world('loop')
    start, period = loop.walks.cycle[0]
    later = 2.0 + start + np.linspace(0.0, 3.0 * period, 901)
    np.testing.assert_allclose(loop.centres_at(later + period), loop.centres_at(later),
                               atol=1e-9)
    # the first lap starts from rest at (0, 0); later laps round the corner there
    first = loop.centres_at(2.0 + np.linspace(0.0, 0.4, 41))[:, 0]
    assert np.all(np.diff(first[:, 0]) > 0.0) and np.all(first[:, 1] == 0.0)
    lap = loop.centres_at(later)[:, 0]
    assert np.linalg.norm(lap, axis=-1).min() > 1e-3          # never back at the vertex
    assert np.linalg.norm(lap, axis=-1).min() <= CORNER_DEVIATION + 0.5 * period / 900


def test_jittered_speeds_rebuild_the_walks_and_velocity_obstacles_keep_their_closed_form():
    scenario = load_scenario('ward')
    base = scenario.world
    varied = base.jittered(np.random.default_rng(3))
    assert not np.array_equal(varied.speed, base.speed)
    nurse = 1                                   # straight, reverse: period 2 (L / v + v / a)
    v = varied.speed[nurse]
    row = list(varied.walkers).index(nurse)     # the cart stands: walkers 1, 2, 3
    assert varied.walks.cycle[row, 1] == pytest.approx(4.0 / v + v / 2.0, rel=1e-12)
    walked = varied.velocities_at(np.arange(0.0, 150.0, 0.05))
    assert np.linalg.norm(walked[:, nurse], axis=-1).max() == pytest.approx(v, rel=1e-12)
    world = World.build([[1.0, 2.0]], [0.3], [ObstacleMotion(velocity=(0.4, -0.3),
                                                             start_time=1.5)])
    np.testing.assert_allclose(world.centres_at([3.5])[0, 0], (1.8, 1.4), atol=1e-12)


def test_person_max_accel_is_a_scenario_field():
    base = {'name': 'x', 'start': {'x': 0, 'y': 0}, 'goal': {'x': 5, 'y': 0},
            'obstacles': [{'x': 1, 'y': 1, 'radius': 0.2, 'path': [[1, 4]], 'speed': 1.0}]}
    gentle = parse_scenario({**base, 'person_max_accel': 0.5}, 'gentle.yaml')
    assert gentle.person_max_accel == 0.5
    times = np.arange(0.0, 8.0, H)
    assert second_difference(gentle.world.centres_at(times)[:, 0]).max() == pytest.approx(
        0.5, rel=1e-3)
    for bad, message in ((0, 'person_max_accel = 0.0: must be > 0'),
                         ('fast', "person_max_accel = 'fast': expected a number")):
        with pytest.raises(ScenarioError, match=message):
            parse_scenario({**base, 'person_max_accel': bad}, 'bad.yaml')

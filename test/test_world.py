"""The moving world: closed-form motion, wall chains, clearances and the scenario fields."""

import math

from helpers import REPO, run_cli
import numpy as np
import pytest
from ripf_nav.core.safety.stopping import stopping_distance, StoppingParams
from ripf_nav.core.simulation.bench_runs import world_variations
from ripf_nav.core.simulation.lidar import LidarParams
from ripf_nav.core.simulation.offline_loop import COLLISION, simulate, SUCCESS
from ripf_nav.core.simulation.scenarios import parse_scenario, ScenarioError
from ripf_nav.core.simulation.sim_robot_params import SimParams
from ripf_nav.core.simulation.world import (capsule_entry, moving_disc_entry, ObstacleMotion,
                                            point_segment_distance, stack_worlds, World,
                                            WorldBatch)
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario, shipped_scenarios
import yaml

MOVING = ('crossing', 'head_on', 'stopped_person', 'overtake', 'ward', 'corridor', 'doorway',
          'pacing', 'stop_ahead')
ROBOT_RADIUS = 0.105
CORNER_DEVIATION = 0.05    # [m] a rounded corner passes this close to the route's corner

# an L-shaped route: (0, 0) -> (3, 0) -> (3, 4), length 7, at 0.5 m/s from t = 2 s
L_PATH = ((3.0, 0.0), (3.0, 4.0))


def l_world(after):
    return World.build([[0.0, 0.0]], [0.2], [ObstacleMotion(path=L_PATH, speed=0.5,
                                                            after=after, start_time=2.0)])


def test_velocity_obstacle_closed_form():
    world = World.build([[1.0, 2.0], [5.0, 5.0]], [0.3, 0.1],
                        [ObstacleMotion(velocity=(0.4, -0.3), start_time=1.5), None])
    times = np.array([0.0, 1.0, 1.5, 2.5, 11.5])
    centres = world.centres_at(times)
    tau = np.maximum(times - 1.5, 0.0)
    np.testing.assert_allclose(centres[:, 0], np.column_stack([1.0 + 0.4 * tau,
                                                               2.0 - 0.3 * tau]))
    np.testing.assert_array_equal(centres[:, 1], np.tile([5.0, 5.0], (5, 1)))
    velocities = world.velocities_at(times)
    np.testing.assert_allclose(velocities[:, 0], [[0, 0], [0, 0], [0.4, -0.3], [0.4, -0.3],
                                                  [0.4, -0.3]])
    assert world.moving and not World.build([[0, 0]], [1.0]).moving


def l_period():
    """
    Return the L route's walk from rest to rest in closed form (module walkers' rule).

    The 90-degree corner: the arc of radius r = 0.05 / (sqrt 2 - 1) (its deviation from the
    corner is the cap, below v^2 / a), cut r from each leg, at v_c = sqrt(a r); route
    L_s = 7 - 2 r + r pi / 2; time L_s / v + v / a (start and stop), plus (v - v_c)^2 / (a v)
    (slowing to v_c and back), plus the arc's r pi / 2 (1 / v_c - 1 / v).
    """
    v, a = 0.5, 2.0
    r = 0.05 / (math.sqrt(2.0) - 1.0)
    v_c = math.sqrt(a * r)
    arc = r * math.pi / 2.0
    return (7.0 - 2.0 * r + arc) / v + v / a + (v - v_c) ** 2 / (a * v) + arc * (1 / v_c - 1 / v)


@pytest.mark.parametrize('after', ['stop', 'loop', 'reverse'])
def test_path_obstacle_rests_cruises_and_turns_round_on_time(after):
    """
    Wait at (0, 0) until t = 2, then start from rest (a = 2 m/s^2).

    At t = 6 (4 s walked) on the first leg at v tau - v^2 / (2 a) = 1.9375 m; stop ends at
    rest on (3, 4), reverse is there at rest at 2 + P and back on (0, 0) at 2 + 2 P, P in
    closed form (:func:`l_period`).  Before: instant flips, at (3, 0) at t = 8 and (3, 4) at
    t = 16 (its old expectations).
    """
    world = l_world(after)
    period = l_period()
    centres = world.centres_at([0.0, 2.0, 6.0, 2.0 + period, 2.0 + 2.0 * period])[:, 0]
    np.testing.assert_allclose(centres[:3], [(0, 0), (0, 0), (1.9375, 0)], atol=1e-12)
    if after != 'loop':
        np.testing.assert_allclose(centres[3], (3, 4), atol=1e-9)
        assert np.linalg.norm(world.velocities_at([2.0 + period])[0, 0]) < 1e-9
        np.testing.assert_allclose(centres[4], (3, 4) if after == 'stop' else (0, 0),
                                   atol=1e-9)
        assert world.walks.cycle[0, 1] == (0.0 if after == 'stop' else pytest.approx(period))
        # 3.5 s of cruise before the last v / a = 0.25 s of braking (v^2 / (2 a) = 0.0625 m)
        late = world.centres_at([2.0 + period - 0.25 - 3.5])[0, 0]
        np.testing.assert_allclose(late, (3.0, 4.0 - 0.0625 - 1.75), atol=1e-9)


@pytest.mark.parametrize('after', ['stop', 'loop', 'reverse'])
def test_path_speed_equals_speed_and_matches_the_positions(after):
    """Speed 0.5 m/s farther than 0.25 m from the route's points; velocity = d/dt position."""
    world = l_world(after)
    times = np.linspace(0.0, 60.0, 12001)
    velocity = world.velocities_at(times)[:, 0]
    speed = np.linalg.norm(velocity, axis=-1)
    centres = world.centres_at(times)[:, 0]
    points = np.array([(0.0, 0.0), (3.0, 0.0), (3.0, 4.0)])
    away = np.linalg.norm(centres[:, None, :] - points, axis=-1).min(axis=1) > 0.25
    cruising = away & ((after != 'stop') | (times < 2.0 + l_period()))
    assert cruising.sum() > 1500
    np.testing.assert_allclose(speed[cruising], 0.5, rtol=1e-12)
    assert speed.max() <= 0.5 + 1e-12
    h = 1e-6
    numeric = (world.centres_at(times + h) - world.centres_at(times - h))[:, 0] / (2 * h)
    np.testing.assert_allclose(velocity, numeric, atol=2.0 * h)
    assert np.all(world.velocities_at([0.0, 1.9])[:, 0] == 0.0)


def test_wall_circles_cover_each_segment_within_max_radius():
    rng = np.random.default_rng(3)
    walls = np.concatenate([rng.uniform(-5, 5, (20, 4)), [[0, 0, 0.05, 0], [0, 0, 0, 9.3]]])
    s = np.linspace(0.0, 1.0, 301)
    for max_radius in (0.05, 0.15, 0.4):
        for wall in walls:
            world = World.build(np.zeros((0, 2)), np.zeros(0), walls=[wall])
            centres, radii = world.wall_circles(max_radius)
            assert np.all(radii <= max_radius + 1e-15) and np.all(radii > 0)
            points = wall[:2] + s[:, None] * (wall[2:] - wall[:2])
            gap = np.linalg.norm(points[:, None, :] - centres, axis=-1) - radii
            assert gap.min(axis=1).max() <= 1e-12


def brute_clearance(world, positions, times, radius):
    """Oracle: closed-form positions of velocity discs, walls sampled at 20,001 points."""
    best = []
    s = np.linspace(0, 1, 20001)[:, None]
    for p, t in zip(positions, times):
        values = []
        for c, r, v, t0 in zip(world.centres, world.radii, world.velocity, world.start_time):
            centre = c + max(t - t0, 0.0) * v
            values.append(math.hypot(*(p - centre)) - r - radius)
        for x1, y1, x2, y2 in world.walls:
            samples = np.array([x1, y1]) + s * np.array([x2 - x1, y2 - y1])
            values.append(np.min(np.hypot(*(samples - p).T)) - radius)
        best.append(min(values))
    return np.array(best)


def test_min_clearance_against_a_brute_force_oracle():
    rng = np.random.default_rng(11)
    world = World.build(rng.uniform(0, 4, (6, 2)), rng.uniform(0.1, 0.4, 6),
                        [ObstacleMotion(velocity=tuple(rng.uniform(-1, 1, 2)),
                                        start_time=float(rng.uniform(0, 3))) for _ in range(6)],
                        walls=rng.uniform(0, 4, (5, 4)))
    positions = rng.uniform(-1, 5, (200, 2))
    times = rng.uniform(0, 6, 200)
    ours = world.min_clearance(positions, times, ROBOT_RADIUS)
    np.testing.assert_allclose(ours, brute_clearance(world, positions, times, ROBOT_RADIUS),
                               atol=5e-4)
    assert np.all(World.build(np.zeros((0, 2)), np.zeros(0)).min_clearance(
        positions, times, 0.1) == np.inf)


def test_swept_entries_against_sampling():
    rng = np.random.default_rng(5)
    trials = 1000
    start = rng.uniform(0, 2, (trials, 2))
    step = rng.uniform(-0.6, 0.6, (trials, 2))
    c0 = rng.uniform(0, 2, (trials, 1, 2))
    c1 = c0 + rng.uniform(-0.6, 0.6, (trials, 1, 2))
    radius = np.full((trials, 1), 0.3)
    s = np.linspace(0, 1, 2001)
    robot = start[:, None, :] + s[None, :, None] * step[:, None, :]
    disc = c0 + s[None, :, None] * (c1 - c0)
    touching = np.linalg.norm(robot - disc, axis=-1) <= 0.3
    first = np.where(touching.any(1), s[np.argmax(touching, axis=1)], np.inf)
    ours = moving_disc_entry(start, step, c0, c1, radius)[:, 0]
    # sampling may miss a graze shorter than one sample: allow a few disagreements
    assert np.mean(np.isfinite(ours) == np.isfinite(first)) > 0.99
    assert ((first > 0) & np.isfinite(first)).sum() > 30   # contacts within the cycle
    both = np.isfinite(ours) & np.isfinite(first)
    np.testing.assert_allclose(ours[both], first[both], atol=1e-3)
    walls = rng.uniform(0, 2, (3, 4))
    distance = np.stack([point_segment_distance(robot[:, j], walls) for j in range(s.size)], 1)
    touch = distance <= 0.2
    first_wall = np.where(touch.any(1), s[np.argmax(touch, axis=1)], np.inf)
    ours_wall = capsule_entry(start, step, walls, 0.2)
    both = np.isfinite(ours_wall) & np.isfinite(first_wall)
    assert np.mean(np.isfinite(ours_wall) == np.isfinite(first_wall)) > 0.99
    np.testing.assert_allclose(ours_wall[both], first_wall[both], atol=1e-3)


def test_jittered_is_seeded_bounded_and_leaves_static_obstacles():
    world = World.build([[0, 0], [1, 1], [2, 2]], [0.2, 0.2, 0.2], [
        ObstacleMotion(path=((3, 0),), speed=0.8, start_time=1.0, jitter_start_time=2.0,
                       jitter_speed=0.25),
        ObstacleMotion(velocity=(0.0, 0.5), start_time=4.0, jitter_start_time=0.5,
                       jitter_speed=0.1),
        None])
    a = [world.jittered(np.random.default_rng(9)) for _ in range(2)]
    np.testing.assert_array_equal(a[0].start_time, a[1].start_time)
    rng = np.random.default_rng(1)
    draws = [world.jittered(rng) for _ in range(300)]
    start = np.array([w.start_time for w in draws])
    speed = np.array([w.speed[0] for w in draws])
    vy = np.array([w.velocity[1, 1] for w in draws])
    assert start[:, 0].min() == 0.0 and start[:, 0].max() <= 3.0   # 1 +- 2, clipped at 0
    assert 3.5 <= start[:, 1].min() and start[:, 1].max() <= 4.5
    assert 0.6 <= speed.min() and speed.max() <= 1.0 and speed.std() > 0.05
    assert 0.45 <= vy.min() and vy.max() <= 0.55
    assert np.all(start[:, 2] == 0.0) and all(w.velocity[2].tolist() == [0, 0] for w in draws)


BASE = {'name': 'x', 'start': {'x': 0, 'y': 0}, 'goal': {'x': 1, 'y': 1}}


def obstacle(**fields):
    return {'obstacles': [{'x': 1, 'y': 1, 'radius': 0.2, **fields}]}


@pytest.mark.parametrize('patch,message', [
    (obstacle(path=[[2, 2]], speed=-0.5), 'obstacles[0].speed = -0.5: must be > 0'),
    (obstacle(path=[[2, 2]]), 'obstacles[0].speed: missing'),
    (obstacle(path=[[2, 2]], speed=0.5, after='bounce'), "obstacles[0].after = 'bounce'"),
    (obstacle(velocity=[float('nan'), 0]), 'obstacles[0].velocity[0] = nan: must be finite'),
    (obstacle(velocity=[0.1]), 'obstacles[0].velocity = [0.1]'),
    (obstacle(velocity=[0.1, 0], path=[[2, 2]]), 'velocity and path'),
    (obstacle(velocity=[0.1, 0], speed=1.0), 'obstacles[0].speed = 1.0: only with path'),
    (obstacle(speed=1.0), 'obstacles[0].speed = 1.0: needs velocity or path'),
    (obstacle(path=[[1, 1]], speed=0.5), 'obstacles[0].path = [[1.0, 1.0]]: has zero length'),
    (obstacle(path=[], speed=0.5), 'obstacles[0].path = []'),
    (obstacle(velocity=[0, 1], start_time=-1), 'obstacles[0].start_time = -1.0: must be >= 0'),
    (obstacle(velocity=[0, 1], jitter={'speed': 1.5}), 'obstacles[0].jitter.speed = 1.5'),
    (obstacle(velocity=[0, 1], jitter={'start': 1}), 'obstacles[0].jitter.start: unknown'),
    (obstacle(velocity=[0, 1], jitter={'start_time': -2}),
     'obstacles[0].jitter.start_time = -2.0: must be >= 0'),
    ({'walls': [[0, 0, 0, 0]]}, 'walls[0] = [0.0, 0.0, 0.0, 0.0]: has zero length'),
    ({'walls': [[0, 0, 1]]}, 'walls[0] = [0, 0, 1]: expected a list of 4 numbers'),
    ({'walls': [[0, 0, 1, float('inf')]]}, 'walls[0][3] = inf: must be finite'),
    ({'walls': 'north'}, "walls = 'north'"),
])
def test_bad_moving_fields_name_file_field_and_value(patch, message):
    with pytest.raises(ScenarioError) as error:
        parse_scenario({**BASE, **patch}, 'ward.yaml')
    assert message in str(error.value) and str(error.value).startswith('ward.yaml: ')


def test_static_scenarios_have_no_motion():
    for name in ('fixed_local_minima', 'random_dense', 'gnron', 'long_range'):
        scenario = load_scenario(name)
        assert not scenario.dynamic and not scenario.world.moving


def robot_spots(scenario):
    """Start, goal and the waiting spots its file names (the ward's aisle edge)."""
    spots = [scenario.start[:2], scenario.goal]
    if scenario.name == 'ward':
        spots += [(2.7, 3.6), (4.4, 3.6), (5.4, 3.6)]
    return np.array(spots, float)


@pytest.mark.parametrize('name', MOVING)
def test_shipped_moving_scenario_never_walks_into_a_standing_robot(name):
    """
    Check the nominal world and every variation ``bench`` runs with seeds 0 and 1 (100 each).

    Over the run's whole horizon (max_cycles dt = 150 s) sampled every 0.1 s, each person
    stays clear of a robot standing at the start or the goal (or the ward's waiting spots) by
    more than it can walk in half a sample, so it cannot touch one between samples either.
    """
    scenario = load_scenario(name)
    assert name in shipped_scenarios() and scenario.dynamic and scenario.world.moving
    effective_params(scenario)
    _, sim = effective_params(scenario, overrides={'model': 'unicycle'})
    step = 0.1
    times = np.arange(0.0, sim.max_cycles * sim.dt + step, step)
    worlds = [scenario.world] + [world for seed in (0, 1)
                                 for world in world_variations(scenario, 100, seed)]
    people = stack_worlds(worlds)
    fastest = max(people.speed.max(), np.hypot(*people.velocity.T).max())
    spots = robot_spots(scenario)
    worst = np.inf
    for chunk in np.array_split(times, 4):
        centres = people.centres_at(chunk)
        gap = (np.linalg.norm(centres[:, :, None, :] - spots, axis=-1)
               - people.radii[:, None] - ROBOT_RADIUS)
        worst = min(worst, float(gap.min()))
    assert worst > 0.5 * step * fastest, (name, worst)
    assert np.any(scenario.world.jitter > 0.0)


def visibility_blocked(sensors, targets, walls):
    """Whether the segment from each sensor to each target crosses a wall: (..., ) bool."""
    p, r = sensors[..., None, :], (targets - sensors)[..., None, :]
    q, edge = walls[:, :2], walls[:, 2:] - walls[:, :2]

    def cross(u, w):
        return u[..., 0] * w[..., 1] - u[..., 1] * w[..., 0]
    den = cross(r, edge)
    with np.errstate(divide='ignore', invalid='ignore'):
        t = cross(q - p, edge) / den
        u = cross(q - p, r) / den
    return np.any((den != 0) & (t > 0) & (t < 1) & (u >= 0) & (u <= 1), axis=-1)


def test_doorway_steps_out_beyond_what_a_robot_needs_to_stop():
    """
    Check the step-out rule from the YAML.

    The person is in the LiDAR's sight, from wherever on its route the robot is, before it
    comes closer to the route than v_max x latency + the stopping distance + both radii, the
    latency being the pose's age (one mocap period), one control period and the scan's age
    (one LiDAR turn): 0.01 + 0.05 + 0.2 s.

    The oracle ray-casts from the LiDAR (Burger offset, facing the goal) at 57 points of the
    route to 16 points of the person's rim, every 2 cm of its path: the person is seen by
    everyone from the first such point seen from all route points on; before it, it may be
    unseen, and that part of the path must keep the distance.  The person starts hidden.
    """
    data = yaml.safe_load((REPO / 'config' / 'scenarios' / 'doorway.yaml').read_text())
    (person,) = data['obstacles']
    walls = np.array(data['walls'], float)
    planner, sim = effective_params(load_scenario('doorway'), overrides={'model': 'unicycle'})
    robot = SimParams()
    v_max = data['limits']['v_max']
    latency = 1.0 / robot.mocap_rate + robot.pose_latency + sim.dt + 1.0 / LidarParams().rate
    need = (v_max * latency + stopping_distance(v_max, StoppingParams()) + person['radius']
            + planner.robot_radius)
    start = np.array([data['start']['x'], data['start']['y']])
    goal = np.array([data['goal']['x'], data['goal']['y']])
    heading = math.atan2(*(goal - start)[::-1])
    offset = np.array(robot.scan_offset[:2])
    turn = np.array([[math.cos(heading), -math.sin(heading)],
                     [math.sin(heading), math.cos(heading)]])
    sensors = start + np.linspace(0.0, 1.0, 57)[:, None] * (goal - start) + turn @ offset
    first, last = np.array([person['x'], person['y']]), np.array(person['path'][-1], float)
    length = np.linalg.norm(last - first)
    path = first + np.linspace(0.0, 1.0, round(length / 0.02) + 1)[:, None] * (last - first)
    angles = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
    rim = path[:, None, :] + person['radius'] * np.stack([np.cos(angles), np.sin(angles)], -1)
    shape = (len(sensors),) + rim.shape
    blocked = visibility_blocked(np.broadcast_to(sensors[:, None, None, :], shape),
                                 np.broadcast_to(rim, shape), walls)
    hidden = blocked.all(axis=-1).any(axis=0)          # unseen from some route point
    assert hidden[0]
    seen = int(np.flatnonzero(~hidden)[0])
    route = np.array([[*start, *goal]])
    distance = point_segment_distance(path[:seen + 1], route).min()
    assert need == pytest.approx(0.4803, abs=1e-4)
    assert distance >= need, (distance, need)
    # and the person does come onto the route (the rule is not met by staying away)
    assert point_segment_distance(path, route).min() < 1e-12


@pytest.mark.parametrize('name', ['corridor', 'doorway', 'stop_ahead'])
def test_new_scenarios_people_keep_off_the_walls(name):
    """Their people's discs keep 5 cm off the walls (nominal and 30 variations of seed 0)."""
    scenario = load_scenario(name)
    times = np.arange(0.0, 150.0, 0.05)
    people = stack_worlds([scenario.world] + world_variations(scenario, 30, 0))
    centres = people.centres_at(times)
    walking = np.flatnonzero(people.kind != 0)
    gap = np.stack([point_segment_distance(centres[:, i], people.walls).min(axis=1)
                    - people.radii[i] for i in walking])
    assert gap.min() > 0.05, (name, float(gap.min()))


def test_corridor_is_1_6_m_wide_and_its_person_walks_towards_the_robot():
    data = yaml.safe_load((REPO / 'config' / 'scenarios' / 'corridor.yaml').read_text())
    walls = np.array(data['walls'], float)
    along = walls[walls[:, 1] == walls[:, 3]]          # the corridor's long walls
    assert sorted(set(along[:, 1])) == [0.0, 1.6]
    scenario = load_scenario('corridor')
    world = scenario.world
    times = np.arange(0.0, 150.0, 0.05)
    velocity = world.velocities_at(times)[:, 0]
    centres = world.centres_at(times)[:, 0]
    inside = (centres[:, 1] < 1.6) & (centres[:, 0] > 2.0) & (centres[:, 0] < 6.5)
    towards = np.sign(scenario.start[0] - scenario.goal[0])
    assert inside.sum() > 50 and np.all(np.sign(velocity[inside, 0]) == towards)


def test_ward_people_keep_off_beds_and_walls():
    """
    The ward's people keep off the beds and walls (their routes clear every segment).

    Who walks, and where, comes from the YAML file itself: the entries with a ``path`` (the
    nurse, the visitor, the carer) and the 23 wall segments; each person must sweep the box of
    its route within the 150 s (within CORNER_DEVIATION: the visitor's corners are rounded), so
    the clearance is checked along the whole route.
    """
    spec = yaml.safe_load((REPO / 'config' / 'scenarios' / 'ward.yaml').read_text())
    people = [i for i, entry in enumerate(spec['obstacles']) if 'path' in entry]
    assert len(people) == 3 and len(spec['walls']) == 23
    world = load_scenario('ward').world
    np.testing.assert_array_equal(world.walls, np.array(spec['walls'], float))
    assert np.flatnonzero(world.kind != 0).tolist() == people
    times = np.arange(0.0, 150.0, 0.05)
    centres = world.centres_at(times)
    for i in people:
        entry = spec['obstacles'][i]
        route = np.array([[entry['x'], entry['y']]] + entry['path'], float)
        walked = centres[:, i]
        np.testing.assert_allclose([walked.min(0), walked.max(0)],
                                   [route.min(0), route.max(0)], atol=CORNER_DEVIATION,
                                   err_msg=str(i))
        gap = point_segment_distance(walked, world.walls) - world.radii[i]
        assert gap.min() >= 0.0, (i, float(gap.min()))


def standing_still(pose, cycle, sim):
    return pose.copy()


def test_a_person_walking_into_a_standing_robot_is_a_collision_at_the_closed_form_time():
    """Robot stands at the origin; a disc of 0.25 m walks at it at 0.5 m/s from x = 2."""
    scenario = parse_scenario({**BASE, 'goal': {'x': 5, 'y': 5}, 'obstacles': [
        {'x': 2.0, 'y': 0.0, 'radius': 0.25, 'velocity': [-0.5, 0.0], 'start_time': 1.0}]})
    planner, sim = effective_params(scenario, overrides={'model': 'unicycle', 'dt': 0.05})
    world = WorldBatch([scenario.world])
    result = simulate(np.zeros((1, 3)), np.array([[5.0, 5.0]]), None, None, planner, sim,
                      motion=standing_still, world=world)
    assert result.outcome[0] == COLLISION
    contact = 1.0 + (2.0 - 0.25 - planner.robot_radius) / 0.5
    assert result.cycles[0] == math.ceil(contact / sim.dt - 1e-9)
    assert result.min_clearance[0] == pytest.approx(0.0, abs=1e-12)
    assert result.path_length[0] == 0.0


def test_a_static_world_runs_like_the_static_simulation():
    """fixed_local_minima through the world path: same outcome, path and cycles."""
    scenario = load_scenario('fixed_local_minima')
    centres, radii = scenario.obstacles(1)
    for model in ('point', 'unicycle'):
        planner, sim = effective_params(scenario, overrides={'model': model,
                                                             'method': 'ri-apf'})
        start, goal = np.array([scenario.start]), np.array([scenario.goal])
        plain = simulate(start, goal, centres, radii, planner, sim)
        worldly = simulate(start, goal, None, None, planner, sim,
                           world=WorldBatch([scenario.world]))
        assert plain.outcome[0] == worldly.outcome[0] == SUCCESS
        assert plain.cycles[0] == worldly.cycles[0]
        assert plain.path_length[0] == pytest.approx(worldly.path_length[0], abs=1e-9)
        # cycle-end samples can only see more clearance than the swept segments
        assert worldly.min_clearance[0] >= plain.min_clearance[0] - 1e-12


def straight_ahead(pose, cycle, sim):
    moved = pose.copy()
    moved[:, 0] += 0.05
    return moved


def test_driving_into_a_wall_is_a_collision_at_the_closed_form_cycle():
    """A robot forced along +x at 5 cm a cycle meets the wall x = 2 when x = 2 - R."""
    scenario = parse_scenario({**BASE, 'goal': {'x': 4, 'y': 0}, 'walls': [[2, -0.6, 2, 0.6]]})
    planner, sim = effective_params(scenario, overrides={'model': 'unicycle'})
    result = simulate(np.zeros((1, 3)), np.array([[4.0, 0.0]]), None, None, planner, sim,
                      motion=straight_ahead, world=WorldBatch([scenario.world]))
    assert result.outcome[0] == COLLISION
    assert result.cycles[0] == math.ceil((2.0 - planner.robot_radius) / 0.05)
    assert result.final_position[0, 0] == pytest.approx(2.0 - planner.robot_radius)


def test_a_corridor_of_walls_repels_and_is_not_touched():
    """Walls 0.5 m either side of the straight line: the planner reaches the goal clear."""
    walls = [[-0.5, 0.5, 4.5, 0.5], [-0.5, -0.5, 4.5, -0.5]]
    scenario = parse_scenario({**BASE, 'goal': {'x': 4, 'y': 0}, 'walls': walls,
                               'limits': {'v_max': 0.22, 'omega_max': 2.84}})
    planner, sim = effective_params(scenario, overrides={'model': 'unicycle', 'd_safe': 0.5,
                                                         'method': 'ri-apf'})
    world = WorldBatch([scenario.world])
    result = simulate(np.array([[0.0, 0.1, 0.0]]), np.array([[4.0, 0.0]]), None, None,
                      planner, sim, world=world)
    assert result.outcome[0] == SUCCESS
    assert 0.0 < result.min_clearance[0] <= 0.4 - planner.robot_radius
    centres, radii = world.planner_obstacles(world.centres_at(0.0), np.array([[1.0, 0.1]]))
    assert centres.shape == (1, 2, 2) and np.all(radii <= 0.15)
    np.testing.assert_allclose(centres[0, :, 0], 1.0, atol=0.15)


@pytest.mark.parametrize('name', ['crossing', 'stopped_person'])
def test_plan_cli_runs_moving_scenarios(name):
    import json
    result = run_cli('plan', '--scenario', name, '--model', 'unicycle', '--json',
                     '--method', 'ri-apf')
    assert result.returncode == 0, result.stderr
    (row,) = json.loads(result.stdout)
    assert row['outcome'] in ('success', 'collision', 'timeout')
    assert row['time_s'] == pytest.approx(row['cycles'] * 0.05)

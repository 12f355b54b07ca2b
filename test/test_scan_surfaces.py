"""
Walls seen by the LiDAR are surfaces at rest, not people walking beside the robot.

The part of a wall in a robot's view slides with the robot, so a scan cluster's mean centre
moves at about the robot's speed: tracked as it is, a wall reads as a person walking along
(0.2 m/s, above ``person_min_speed``), and the safety filter brakes and yields for it in an
empty hall.  ``scan_surface_length`` puts clusters longer than a person at rest.  Oracles: the
closed-form length of circles and chains; the ground truth of the simulated world (the wall
does not move, the person walks at her scenario speed); the filter's states in an empty hall.
"""

import numpy as np
import pytest

from ripf_nav.core.params import PlannerParams, SimulationParams
from ripf_nav.core.perception.obstacle_tracks import at_rest, TrackTable, update_tracks
from ripf_nav.core.perception.obstacle_view import SCAN_TRACKS, scan_velocities, surface_clusters
from ripf_nav.core.safety.passive_filter import SAFETY_STATES
from ripf_nav.core.session import NavigationSession, Pose2D
from ripf_nav.core.simulation.lidar import LidarParams, simulate_scan
from ripf_nav.core.simulation.offline_loop import simulate, SUCCESS
from ripf_nav.core.simulation.scan_batch import BatchScanSensor
from ripf_nav.core.simulation.scan_sensor import ScanSensor
from ripf_nav.core.simulation.scenarios import parse_scenario
from ripf_nav.core.simulation.world import WorldBatch

#: A hall 1.5 m wide and 5 m long; the robot drives 3 m along its middle.
HALL = [[0.0, 0.25, 5.0, 0.25], [0.0, 1.75, 5.0, 1.75]]


def hall(obstacles=()):
    """Return the hall scenario with ``obstacles`` (scenario YAML entries)."""
    return parse_scenario({
        'name': 'hall', 'frame_id': 'world', 'start': {'x': 0.5, 'y': 1.0, 'yaw': 0.0},
        'goal': {'x': 3.5, 'y': 1.0}, 'obstacles': list(obstacles), 'walls': HALL,
        'bounds': [0.0, 5.0, -0.5, 2.5], 'limits': {'v_max': 0.22, 'omega_max': 2.84},
        'params': {}})


def test_a_clusters_length_is_its_bounding_boxs_larger_side():
    centres = np.array([[0.0, 0.0], [3.0, 0.0], [3.4, 0.0], [3.8, 0.0], [0.0, 5.0],
                        [0.3, 5.3]])
    radii = np.array([0.25, 0.2, 0.2, 0.2, 0.1, 0.1])
    inverse = np.array([0, 1, 1, 1, 2, 2])
    # lengths: 0.5 (one circle), 1.2 (a chain along x), 0.5 (two circles at 45 degrees)
    assert surface_clusters(centres, radii, inverse, 3, 1.0).tolist() == [False, True, False]
    assert surface_clusters(centres, radii, inverse, 3, 0.45).tolist() == [True, True, True]
    assert surface_clusters(centres, radii, inverse, 3, 1.25).tolist() == [False] * 3
    assert surface_clusters(centres, radii, inverse, 3, 0.0).tolist() == [False] * 3
    # points: shorter than min_length (surfaces still longer than max_length)
    assert surface_clusters(centres, radii, inverse, 3, 0.0, 0.6).tolist() == [True, False, True]
    assert surface_clusters(centres, radii, inverse, 3, 1.0, 0.4).tolist() == [False, True, False]
    assert surface_clusters(np.zeros((0, 2)), np.zeros(0), np.zeros(0, int), 0, 1.0).shape == (0,)


def test_at_rest_zeroes_only_the_named_tracks():
    table, _, _ = update_tracks(TrackTable.empty(), 0.0, ['a', 'b'], np.zeros((2, 2)),
                                SCAN_TRACKS)
    table, velocities, _ = update_tracks(table, 0.5, ['a', 'b'],
                                         np.array([[0.5, 0.0], [0.0, 0.5]]), SCAN_TRACKS)
    assert np.all(np.abs(velocities).sum(axis=1) > 0.5)
    rest = at_rest(table, ['b'])
    assert rest.velocities[1].tolist() == [0.0, 0.0]
    assert rest.velocities[0].tolist() == table.velocities[0].tolist()
    assert at_rest(table, []) is table


def _wall_and_person_speeds(sensor_factory, surface_length, tracker='kalman'):
    """Drive 2.4 m along the hall; return the speeds read at the walls' and the person's discs."""
    scene = hall([{'x': 4.6, 'y': 1.2, 'radius': 0.25, 'path': [[0.6, 1.2]], 'speed': 0.5,
                   'start_time': 6.0, 'after': 'stop'}])
    sensor = sensor_factory(scene.world)
    sensor.follow(PlannerParams(scan_surface_length=surface_length, scan_tracker=tracker))
    wall, person = [], []
    for k in range(120):                       # 12 s at 0.2 m/s along y = 1.0
        time = 0.1 * k
        pose = np.array([0.5 + 0.2 * time, 1.0, 0.0])
        centres, radii, velocities, _ = sensor.filter_view_at(time, pose)
        speed = np.hypot(velocities[:, 0], velocities[:, 1])
        near_wall = np.minimum(np.abs(centres[:, 1] - 0.25), np.abs(centres[:, 1] - 1.75)) < 0.3
        walker = scene.world.centres_at(time)[0]
        on_person = np.linalg.norm(centres - walker, axis=1) < 0.3
        wall += speed[near_wall & ~on_person].tolist()
        if 7.5 <= time and on_person.any():
            person.append(float(speed[on_person].max()))
    return np.array(wall), np.array(person)


class OneTrial:
    """ScanSensor driven cycle by cycle, its filter view at each pose."""

    def __init__(self, world):
        self.sensor = ScanSensor(world, seed=3)

    def follow(self, params):
        self.sensor.follow(params)

    def filter_view_at(self, time, pose):
        """Return centres, radii, velocities and the time since each track walked."""
        self.sensor.observe(time, pose)
        view = self.sensor.filter_view(time)
        return view[0][0], view[1][0], view[2][0], view[6][0]


class Batch:
    """BatchScanSensor of one trial, as the bench runs it."""

    def __init__(self, world):
        self.sensor = BatchScanSensor([world], [3])

    def follow(self, params):
        self.sensor.follow(params)

    def filter_view_at(self, time, pose):
        """Return centres, radii, velocities and the time since each track walked."""
        self.sensor.observe_batch(time, pose[None], np.array([True]))
        view = self.sensor.filter_view(time)
        keep = view[1][0] > 0.0                            # not padding
        return view[0][0][keep], view[1][0][keep], view[2][0][keep], view[6][0][keep]


@pytest.mark.parametrize('tracker', ['kalman', 'difference'])
@pytest.mark.parametrize('sensor', [OneTrial, Batch], ids=['one_trial', 'batch'])
def test_walls_read_at_rest_and_a_person_keeps_her_speed(sensor, tracker):
    wall, person = _wall_and_person_speeds(sensor, 1.0, tracker)
    assert len(wall) > 500 and len(person) >= 10
    assert wall.max() == 0.0                           # the walls do not move
    assert np.median(person) > 0.35                    # she walks at 0.5 m/s
    # without the rule the walls' finite-difference tracks read the robot's own speed: the
    # reason for it; the Kalman tracks measure a long cluster's mean as uncertain as its
    # circles' spread, and its slide is not significant
    wall_before, _ = _wall_and_person_speeds(sensor, 0.0, tracker)
    if tracker == 'difference':
        assert np.percentile(wall_before, 90) > 0.1
    else:
        assert np.percentile(wall_before, 90) == 0.0


def _run_hall(surface_length, tracker):
    scene = hall()
    params = PlannerParams(scan_surface_length=surface_length, method='ri-apf',
                           scan_tracker=tracker)
    sim = SimulationParams(model='unicycle', max_cycles=600)
    centres, radii = scene.obstacles(1)
    return simulate(np.array([scene.start]), np.array([scene.goal]), centres, radii, params,
                    sim, world=WorldBatch([scene.world]), sensor=ScanSensor(scene.world, 0))


@pytest.mark.parametrize('tracker', ['kalman', 'difference'])
def test_an_empty_hall_does_not_brake_the_robot(tracker):
    result = _run_hall(1.0, tracker)
    states = dict(zip(SAFETY_STATES, result.safety_states[0].tolist()))
    assert result.outcome[0] == SUCCESS
    # the Kalman tracks: a two-circle cluster of the wall 2.4-2.9 m ahead, seen at a grazing
    # angle (0.98 m long, under scan_surface_length), slides along it at 0.29 m/s as the
    # robot drives, significantly: 2 cycles braking and 2 yielding of 277 (BENCHMARKS.md)
    allowed = 0 if tracker == 'difference' else 3
    assert states['yielding'] <= allowed and states['braking'] <= allowed
    assert result.cycles[0] * 0.05 < 3.0 / 0.22 * 1.2          # within 20 % of v_max's time
    before = _run_hall(0.0, 'difference')                    # the walls read as people
    before_states = dict(zip(SAFETY_STATES, before.safety_states[0].tolist()))
    assert before_states['yielding'] + before_states['braking'] > 20


def _session_wall_speeds(surface_length, tracker='kalman'):
    """
    Drive the node's session past a wall; return the speed its track reads at each scan.

    The wall's track is that of the circle abeam of the robot (the long cluster); the short
    fragments at the LiDAR's horizon (3.5 m) are not the wall's track.
    """
    session = NavigationSession(PlannerParams(use_scan=True, scan_tracker=tracker,
                                              scan_surface_length=surface_length))
    wall = np.array([[-2.0, 0.6, 6.0, 0.6]])
    speeds = []
    for k in range(200):                                  # 4 s of poses at 50 Hz, 0.2 m/s
        t = 10.0 + 0.02 * k
        session.on_pose(Pose2D(0.2 * (t - 10.0), 0.0, 0.0, t), 'world', t)
        if k % 10 == 9:                                   # a 5 Hz scan begun 0.18 s ago
            stamp = t - 0.18
            scan = simulate_scan(stamp, np.array([0.2 * (stamp - 10.0), 0.0, 0.0]),
                                 np.zeros((0, 2)), np.zeros(0), wall, LidarParams(),
                                 np.random.default_rng(k))
            assert session.on_scan(scan, 'base_scan', t) is None
            abeam = int(np.argmin(np.abs(session.scan_centres[:, 0] - 0.2 * (t - 10.0))))
            velocity = scan_velocities(session.scan_tracks, t, [session.scan_keys[abeam]])[0]
            speeds.append(float(np.hypot(*velocity)))
    return np.array(speeds)


def test_the_nodes_session_puts_a_wall_at_rest():
    assert _session_wall_speeds(1.0).max() == 0.0
    assert _session_wall_speeds(1.0, 'difference').max() == 0.0
    # the robot's speed, read off by finite differences
    assert _session_wall_speeds(0.0, 'difference')[5:].max() > 0.1


def _grazing_wall_speeds(sensor_factory, point_length, tracker='kalman'):
    """
    Drive 1 m towards a gap between two walls seen edge on, then stand; return the speeds.

    As at the ward's door (issue 18): two bed sides, x = 1.5 from y = 0 to 2 and from 4 to
    6, ahead of a robot that drives along y = 3.  Their hits are a beam apart, single-beam
    clusters.  Returned: the largest speed read within 0.1 m of the walls in each cycle of
    the last 8 s, while the robot stands.
    """
    scene = parse_scenario({
        'name': 'grazing', 'frame_id': 'world', 'start': {'x': 0.3, 'y': 3.0, 'yaw': 0.0},
        'goal': {'x': 3.0, 'y': 3.0}, 'obstacles': [],
        'walls': [[1.5, 0.0, 1.5, 2.0], [1.5, 4.0, 1.5, 6.0]],
        'bounds': [0.0, 4.0, 0.0, 6.0], 'limits': {'v_max': 0.22, 'omega_max': 2.84},
        'params': {}})
    sensor = sensor_factory(scene.world)
    sensor.follow(PlannerParams(scan_point_length=point_length, scan_tracker=tracker))
    standing = []
    for k in range(150):                       # 5 s at 0.2 m/s, then 10 s at rest
        time = 0.1 * k
        pose = np.array([0.3 + 0.2 * min(time, 5.0), 3.0, 0.0])
        centres, radii, velocities, _ = sensor.filter_view_at(time, pose)
        near = np.abs(centres[:, 0] - 1.5) < 0.1
        if time >= 7.0:
            speed = np.hypot(velocities[near, 0], velocities[near, 1])
            standing.append(float(speed.max()) if len(speed) else 0.0)
    return np.array(standing)


@pytest.mark.parametrize('tracker', ['kalman', 'difference'])
@pytest.mark.parametrize('sensor', [OneTrial, Batch], ids=['one_trial', 'batch'])
def test_a_wall_seen_edge_on_does_not_walk_beside_a_robot_at_rest(sensor, tracker):
    # before scan_point_length the hits' tracks handed their sliding speed on, scan after
    # scan, to a robot that had stopped (0.3 m/s for 80 s in the ward): it braked for them
    # (0.15 m/s here, in every one of the 80 cycles); with it, only the walls' ends (a few
    # beams, one missing now and then) read a speed, for at most half a second at a time
    standing = _grazing_wall_speeds(sensor, 0.1, tracker)
    assert len(standing) == 80 and np.mean(standing >= 0.05) <= 0.1, standing
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, standing > 0.0, 0])))[::2]
    assert runs.max(initial=0) <= 5, standing
    before = _grazing_wall_speeds(sensor, 0.0, tracker)
    if tracker == 'difference':
        assert before.min() > 0.1, before                    # above person_min_speed 0.05
    else:                    # single beams, 1 cm each: their slides read as walks (0.375 of
        assert np.mean(before >= 0.05) > 0.3, before     # cycles; 0.775 before rejoin)

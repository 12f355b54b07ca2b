"""
Test the recorded run's figure and animation from a real bag: a walking person and a wall.

The bag is written with :class:`ripf_nav.io.bag.BagWriter` from rclpy-serialised messages
(``/pose`` at 20 Hz, ``/obstacles`` at 10 Hz as the simulated robot publishes them: the person,
a standing cart and a wall as a ``wall_0`` chain of circles), read back with
:mod:`ripf_nav.io.bag.trajectory`, drawn and checked against closed forms of the motions
(robot along x at 0.2 m/s, person down y at 0.3 m/s) and read back as images with PIL.
"""

from geometry_msgs.msg import PoseStamped
import numpy as np
from PIL import Image
import pytest
from rclpy.serialization import serialize_message
from ripf_nav.io.bag import BagWriter, MessageDefinitions, TopicDefinition
from ripf_nav.io.bag.trajectory import recorded_obstacles, recorded_poses, RecordedObstacles
from ripf_nav.report.run_animation import animate_recorded_run
from ripf_nav.report.run_plot import (FIGURE_DPI, FIGURE_SIZE, plot_recorded_run, time_marks,
                                      TRACK_COLOURS)
from visualization_msgs.msg import Marker, MarkerArray

T0 = 100.0                 # first stamp of the run [s] (simulated time)
POSE_RATE, POSE_SECONDS = 20, 12.0
ROBOT_SPEED = 0.2          # along +x from (0, 0) [m/s]
OBSTACLE_RATE, WALK_SECONDS = 10, 10.0
PERSON_START, PERSON_SPEED, PERSON_RADIUS = (2.0, 3.0), 0.3, 0.25   # walks along -y
CART, CART_RADIUS = (4.0, 1.0), 0.3
WALL_CIRCLES = [(x, 4.0) for x in (0.5, 1.5, 2.5, 3.5, 4.5)]   # wall (0, 4) - (5, 4)


def stamp_of(seconds):
    sec = int(seconds)
    return sec, int(round((seconds - sec) * 1e9))


def cylinder(ns, index, x, y, radius, seconds):
    marker = Marker(ns=ns, id=index, type=Marker.CYLINDER, action=Marker.ADD)
    marker.header.frame_id = 'world'
    marker.header.stamp.sec, marker.header.stamp.nanosec = stamp_of(seconds)
    marker.pose.position.x, marker.pose.position.y = x, y
    marker.pose.orientation.w = 1.0
    marker.scale.x = marker.scale.y = 2.0 * radius
    return marker


def person_at(t):
    return PERSON_START[0], PERSON_START[1] - PERSON_SPEED * t


def obstacles_at(t, walking=True):
    array = MarkerArray()
    if walking:
        array.markers.append(cylinder('obstacles', 0, *person_at(t), PERSON_RADIUS, T0 + t))
    array.markers.append(cylinder('obstacles', 1, *CART, CART_RADIUS, T0 + t))
    array.markers.extend(cylinder('wall_0', k, x, y, 0.5, T0 + t)
                         for k, (x, y) in enumerate(WALL_CIRCLES))
    return array


def write_run(path, walking=True):
    """Write the synthetic run; the first obstacle list goes twice (a latched re-send)."""
    definitions = MessageDefinitions()
    with BagWriter(path) as writer:
        ids = {name: writer.add_topic(TopicDefinition(name, msgtype,
                                                      *definitions.lookup(msgtype)))
               for name, msgtype in (('/pose', 'geometry_msgs/msg/PoseStamped'),
                                     ('/obstacles', 'visualization_msgs/msg/MarkerArray'))}
        events = []
        for k in range(int(POSE_SECONDS * POSE_RATE) + 1):
            t = k / POSE_RATE
            pose = PoseStamped()
            pose.header.frame_id = 'world'
            pose.header.stamp.sec, pose.header.stamp.nanosec = stamp_of(T0 + t)
            pose.pose.position.x = ROBOT_SPEED * t
            pose.pose.orientation.w = 1.0
            events.append((t, '/pose', pose))
        for k in range(int(WALK_SECONDS * OBSTACLE_RATE) + 1):
            t = k / OBSTACLE_RATE
            events.append((t + 1e-4, '/obstacles', obstacles_at(t, walking)))
        events.append((0.05, '/obstacles', obstacles_at(0.0, walking)))
        for t, name, msg in sorted(events, key=lambda e: e[0]):
            log_time = int(round((T0 + t) * 1e9))
            writer.write(ids[name], serialize_message(msg), log_time, log_time)
    return path


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    bag = write_run(tmp_path_factory.mktemp('run') / 'bag')
    return bag, recorded_poses(bag), recorded_obstacles(bag)


def test_bag_reads_back_as_poses_tracks_and_a_wall_chain(run):
    _, (times, positions), obstacles = run
    assert len(times) == POSE_SECONDS * POSE_RATE + 1
    np.testing.assert_allclose(times, T0 + np.arange(len(times)) / POSE_RATE, atol=1e-8)
    np.testing.assert_allclose(positions[:, 0], ROBOT_SPEED * (times - T0), atol=1e-8)
    assert set(obstacles.tracks) == {'obstacles/0', 'obstacles/1'}   # the wall is no track
    person = obstacles.tracks['obstacles/0']
    assert len(person.times) == WALK_SECONDS * OBSTACLE_RATE + 1     # the re-send dropped
    assert person.moving() and not obstacles.tracks['obstacles/1'].moving()
    assert person.radius == pytest.approx(PERSON_RADIUS)
    expected = np.array([person_at(t - T0) for t in person.times])
    np.testing.assert_allclose(person.centres, expected, atol=1e-8)
    assert list(obstacles.chains) == ['wall_0']
    np.testing.assert_allclose(obstacles.chains['wall_0'][0], WALL_CIRCLES)


def brown_pixels(path):
    pixels = np.asarray(Image.open(path).convert('RGB'), int)
    brown = np.array([140, 86, 75])          # tab:brown, the first track's colour
    assert TRACK_COLOURS[0] == 'tab:brown'
    return int((np.abs(pixels - brown).max(axis=2) <= 12).sum())


def test_plot_draws_the_person_track_with_time_marks_and_the_robot_path(run, tmp_path):
    _, (times, positions), obstacles = run
    drawn = plot_recorded_run(tmp_path / 'out' / 'trajectory.png', 'walk', (0.0, 0.0, 0.0),
                              (2.4, 0.0), times, positions, obstacles, influence=0.5)
    image = Image.open(drawn.path)
    image.verify()
    assert image.format == 'PNG'
    assert image.size == (round(FIGURE_SIZE[0] * FIGURE_DPI), round(FIGURE_SIZE[1] * FIGURE_DPI))
    assert drawn.t0 == pytest.approx(T0)
    assert set(drawn.tracks) == {'obstacles/0'}
    person = drawn.tracks['obstacles/0']
    assert person.points == WALK_SECONDS * OBSTACLE_RATE + 1
    np.testing.assert_allclose(person.mark_times, [0.0, 5.0, 10.0])
    np.testing.assert_allclose(person.mark_points, [person_at(t) for t in (0.0, 5.0, 10.0)],
                               atol=1e-8)
    np.testing.assert_allclose(drawn.robot.mark_times, [0.0, 5.0, 10.0])
    np.testing.assert_allclose(drawn.robot.mark_points,
                               [(ROBOT_SPEED * t, 0.0) for t in (0.0, 5.0, 10.0)], atol=1e-8)
    assert drawn.robot.points == len(times)
    assert drawn.static == 1                 # the cart, from the bag (never moved)
    assert drawn.walls == 1                  # the chain drawn as one segment
    assert brown_pixels(drawn.path) > 100    # the person's track is on the image


def test_scenario_walls_and_static_obstacles_replace_the_bags(run, tmp_path):
    _, (times, positions), obstacles = run
    walls = np.array([[0.0, 4.0, 5.0, 4.0], [5.0, 4.0, 5.0, -1.0]])
    drawn = plot_recorded_run(tmp_path / 'scenario.png', 'walk', (0.0, 0.0), (2.4, 0.0), times,
                              positions, obstacles, centres=np.array([CART]),
                              radii=np.array([CART_RADIUS]), walls=walls)
    assert (drawn.walls, drawn.static) == (2, 1)
    static_bag = write_run(tmp_path / 'static', walking=False)
    plain = plot_recorded_run(tmp_path / 'static.png', 'static', (0.0, 0.0), (2.4, 0.0),
                              *recorded_poses(static_bag), recorded_obstacles(static_bag))
    assert plain.tracks == {} and plain.static == 1
    assert brown_pixels(plain.path) == 0     # no track drawn without a moving obstacle


def test_time_marks_lie_within_the_span_and_interpolate():
    times = np.array([101.0, 104.0, 112.0])
    positions = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 8.0]])
    marks, points = time_marks(times, positions, t0=100.0, every=5.0)
    np.testing.assert_allclose(marks, [5.0, 10.0])
    np.testing.assert_allclose(points, [[3.0, 1.0], [3.0, 6.0]])
    marks, points = time_marks(times, positions, t0=100.0, every=5.0, hold=1.0)
    np.testing.assert_allclose(marks, [0.0, 5.0, 10.0])         # 0 s: 1 s before the first
    np.testing.assert_allclose(points, [[0.0, 0.0], [3.0, 1.0], [3.0, 6.0]])
    assert time_marks(times, positions, t0=100.0, every=5.0, hold=0.99)[0][0] == 5.0
    assert time_marks(np.zeros(0), np.zeros((0, 2)), 0.0, 5.0)[0].shape == (0,)
    with pytest.raises(ValueError, match='mark_every'):
        plot_recorded_run('unused.png', '', (0, 0), (1, 0), times, positions,
                          RecordedObstacles(), mark_every=0.0)


def test_gif_has_the_frames_and_shows_the_motion(run, tmp_path):
    _, (times, positions), obstacles = run
    animation = animate_recorded_run(tmp_path / 'trajectory.gif', 'walk', (0.0, 0.0),
                                     (2.4, 0.0), times, positions, obstacles, max_frames=20,
                                     fps=10, dpi=50)
    assert animation.frames == 20
    np.testing.assert_allclose(animation.times[[0, -1]], [0.0, POSE_SECONDS])
    with Image.open(animation.path) as gif:
        assert gif.format == 'GIF'
        assert gif.n_frames == 20
        assert gif.size == (320, 240)
        assert gif.info['duration'] == 100          # 10 frames per second [ms]
        first = np.asarray(gif.convert('RGB'), int)
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert('RGB'), int)
    assert (np.abs(first - last).max(axis=2) > 30).sum() > 50   # the robot and person moved


def test_demo_plots_a_scenario_run_with_its_walls_and_only_its_static_obstacles(run, tmp_path):
    from ripf_nav.cli.demo import plot_run
    from ripf_nav.core.simulation.scenarios import parse_scenario
    bag, _, _ = run
    scenario = parse_scenario({
        'name': 'walk', 'frame_id': 'world', 'start': {'x': 0.0, 'y': 0.0, 'yaw': 0.0},
        'goal': {'x': 2.4, 'y': 0.0},
        'obstacles': [{'x': CART[0], 'y': CART[1], 'radius': CART_RADIUS},
                      {'x': PERSON_START[0], 'y': PERSON_START[1], 'radius': PERSON_RADIUS,
                       'path': [[PERSON_START[0], 0.0]], 'speed': PERSON_SPEED}],
        'walls': [[0.0, 4.0, 5.0, 4.0], [5.0, 4.0, 5.0, -1.0]]})
    png, gif = plot_run(scenario, 'ri-apf', tmp_path, bag, gif=False)
    assert gif is None and not (tmp_path / 'trajectory.gif').exists()
    assert png == tmp_path / 'trajectory.png'
    assert Image.open(png).size == (round(FIGURE_SIZE[0] * FIGURE_DPI),
                                    round(FIGURE_SIZE[1] * FIGURE_DPI))
    assert brown_pixels(png) > 100          # the person's recorded track, not a static disc

"""
Test the run's world figure (demo and ``plan --plot``) and the animation: walls, moving people.

Recorded runs (``ripf-nav demo``): the bag is written with :class:`ripf_nav.io.bag.BagWriter`
from rclpy-serialised messages (``/pose`` at 20 Hz, ``/obstacles`` at 10 Hz as the simulated
robot publishes them: the person, a standing cart and a wall as a ``wall_0`` chain of circles),
read back with :mod:`ripf_nav.io.bag.trajectory`, drawn and checked against closed forms of the
motions (robot along x at 0.2 m/s, person down y at 0.3 m/s) and read back as images with PIL.

Planned runs (``ripf-nav plan --plot``) of the ``ward`` scenario: the figure's artists are
checked against the scenario file read as plain YAML (walls, the cart) and the people's
positions at the marks' times as :class:`ripf_nav.core.simulation.world.World` gives them (and,
for two walkers, the closed form of a straight walk); the command's PNG is read back with PIL.
"""

from geometry_msgs.msg import PoseStamped
from helpers import REPO, run_cli
from matplotlib import colormaps
from matplotlib.colors import to_rgba
from matplotlib.patches import Circle
import numpy as np
from PIL import Image
import pytest
from rclpy.serialization import serialize_message
from ripf_nav.io.bag import BagWriter, MessageDefinitions, TopicDefinition
from ripf_nav.io.bag.trajectory import recorded_obstacles, recorded_poses, RecordedObstacles
from ripf_nav.io.scenarios import load_scenario
from ripf_nav.report.plotting import METHOD_COLOURS
from ripf_nav.report.run_animation import animate_recorded_run
from ripf_nav.report.run_plot import (FIGURE_DPI, FIGURE_SIZE, plot_planned_runs,
                                      plot_recorded_run, SAME_PLACE, time_marks, TRACK_ALPHA,
                                      TRACK_COLOURS, WALL_COLOUR)
from ros_helpers import cylinder_markers
import yaml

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


def person_at(t):
    return PERSON_START[0], PERSON_START[1] - PERSON_SPEED * t


def obstacles_at(t, walking=True):
    """Return the list at ``t``: the person (id 0, while ``walking``), the cart (id 1), a wall."""
    person = [(*person_at(t), PERSON_RADIUS)] if walking else []
    array = cylinder_markers(person, namespace='obstacles', stamp=T0 + t)
    array.markers.extend(cylinder_markers([(*CART, CART_RADIUS)], namespace='obstacles',
                                          stamp=T0 + t, first_id=1).markers)
    array.markers.extend(cylinder_markers([(x, y, 0.5) for x, y in WALL_CIRCLES],
                                          namespace='wall_0', stamp=T0 + t).markers)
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


# ---------------------------------------------------------------- plan --plot: the ward

WARD = REPO / 'config' / 'scenarios' / 'ward.yaml'
PLAN_DT, PLAN_SECONDS = 0.05, 20.0      # the synthetic paths: 401 samples, cycle k at k dt


def ward_file():
    """Read the scenario as plain YAML: the data, the walkers' indices, the static cart."""
    data = yaml.safe_load(WARD.read_text())
    walkers = [i for i, o in enumerate(data['obstacles']) if 'path' in o or 'velocity' in o]
    still = [o for o in data['obstacles'] if 'path' not in o and 'velocity' not in o]
    return data, walkers, still


def straight_paths():
    """Return two robot paths along +x at 0.2 m/s from the start, 0.2 m apart (closed form)."""
    data, _, _ = ward_file()
    t = np.arange(round(PLAN_SECONDS / PLAN_DT) + 1) * PLAN_DT
    x0, y0 = data['start']['x'], data['start']['y']
    return {'ri-apf': np.column_stack([x0 + 0.2 * t, np.full_like(t, y0)]),
            'i-apf': np.column_stack([x0 + 0.2 * t, np.full_like(t, y0 + 0.2)])}


def dots(ax):
    """Return every one-point 'o' line as (x, y, rgba): the time marks (and the start)."""
    return [(line.get_xdata()[0], line.get_ydata()[0], to_rgba(line.get_color()))
            for line in ax.get_lines() if line.get_marker() == 'o' and len(line.get_xdata()) == 1]


def assert_dot(ax, point, rgba):
    near = [d for d in dots(ax) if np.hypot(d[0] - point[0], d[1] - point[1]) < 1e-9]
    assert any(np.allclose(d[2], rgba) for d in near), (point, near)


def test_planned_ward_run_draws_its_walls_people_tracks_time_marks_and_both_paths(tmp_path):
    data, walkers, still = ward_file()
    scenario = load_scenario('ward')
    paths = straight_paths()
    labels = {'ri-apf': 'RI-APF: timeout', 'i-apf': 'I-APF: timeout'}
    drawn = plot_planned_runs(tmp_path / 'ward.png', 'ward', scenario, paths, PLAN_DT,
                              labels=labels, influence=0.8)
    ax = drawn.figure.axes[0]
    lines = ax.get_lines()
    # walls: one dark line per segment of the file, at its coordinates
    walls = [line for line in lines if line.get_color() == WALL_COLOUR]
    assert len(walls) == len(data['walls']) == drawn.walls == 23
    drawn_walls = sorted(tuple(np.r_[w.get_xdata(), w.get_ydata()][[0, 2, 1, 3]])
                         for w in walls)
    np.testing.assert_allclose(drawn_walls, sorted(map(tuple, data['walls'])))
    # the cart is the only filled disc (the walkers are not drawn where they start)
    discs = [p for p in ax.patches if isinstance(p, Circle) and p.get_fill()]
    assert [(tuple(d.center), d.radius) for d in discs] == [
        ((o['x'], o['y']), o['radius']) for o in still]
    assert drawn.static == 1
    # one track line per walker, where the world puts it at the cycle times
    world = scenario.world
    times = np.arange(len(paths['ri-apf'])) * PLAN_DT
    truth = world.centres_at(times)
    assert sorted(drawn.tracks) == [f'obstacles/{i}' for i in walkers] and len(walkers) == 3
    span = PLAN_SECONDS
    for colour, i in zip(TRACK_COLOURS, walkers):
        label = f"obstacles/{i} (r {data['obstacles'][i]['radius']:g} m)"
        track = [line for line in lines if line.get_label() == label]
        assert len(track) == 1 and track[0].get_color() == colour
        np.testing.assert_allclose(np.column_stack(track[0].get_data()), truth[:, i])
        # marks every 5 s: a dot at the world's position, coloured by time, and a label
        marks = np.arange(0.0, PLAN_SECONDS + 1e-9, 5.0)
        np.testing.assert_allclose(drawn.tracks[f'obstacles/{i}'].mark_times, marks)
        at_marks = world.centres_at(marks)[:, i]
        for t, point in zip(marks, at_marks):
            assert_dot(ax, point, colormaps['viridis'](t / span))
        texts = [a for a in ax.texts if a.get_color() == colour]
        labelled = {}
        for text in texts:
            listed = [float(v) for v in text.get_text().removesuffix(' s').split(', ')]
            for t in listed:
                labelled[t] = text.xy
        assert sorted(labelled) == list(marks)
        for t, point in zip(marks, at_marks):
            assert np.hypot(*(np.asarray(labelled[t]) - point)) <= SAME_PLACE
    # closed forms of two straight walks from rest at a = 2 m/s^2 (past the ramp, v^2 / (2 a)
    # behind a walk at v): the nurse up x = 3.2 at 0.5 m/s from 6 s (at rest on 5.0 m at
    # 6 + 4 / 0.5 + 0.5 / 2 = 14.25 s, back down after); the carer along y = 2.5 at -0.3 m/s
    # from x = 6.8 from 2 s
    nurse, carer = (drawn.tracks[f'obstacles/{i}'].mark_points for i in (1, 3))
    lag_nurse, lag_carer = 0.5 ** 2 / 4.0, 0.3 ** 2 / 4.0
    np.testing.assert_allclose(nurse[:3], [(3.2, 1.0), (3.2, 1.0), (3.2, 3.0 - lag_nurse)],
                               atol=1e-9)
    np.testing.assert_allclose(nurse[4], (3.2, 5.0 - 0.5 * (20.0 - 14.25) + lag_nurse),
                               atol=1e-9)
    np.testing.assert_allclose(carer, [(6.8 - max(0.3 * (t - 2.0) - lag_carer, 0.0), 2.5)
                                       for t in marks], atol=1e-9)
    # each path its own line in its method's colour; its dots unlabelled (two paths)
    for method, points in paths.items():
        line = [li for li in lines if li.get_label() == labels[method]]
        assert len(line) == 1 and line[0].get_color() == METHOD_COLOURS[method]
        np.testing.assert_allclose(np.column_stack(line[0].get_data()), points)
        for t in (0.0, 5.0, 10.0, 15.0, 20.0):
            assert_dot(ax, points[round(t / PLAN_DT)], colormaps['viridis'](t / span))
        assert not [a for a in ax.texts if a.get_color() == METHOD_COLOURS[method]]
    assert set(drawn.robots) == set(paths)
    image = Image.open(drawn.path)
    assert image.size == (round(FIGURE_SIZE[0] * FIGURE_DPI), round(FIGURE_SIZE[1] * FIGURE_DPI))


def colour_pixels(pixels, colour, alpha=1.0):
    """Count the pixels of ``colour`` drawn with opacity ``alpha`` on white (within 12)."""
    rgb = np.round((np.array(to_rgba(colour)[:3]) * alpha + 1.0 - alpha) * 255)
    return int((np.abs(pixels - rgb).max(axis=2) <= 12).sum())


def test_plan_plot_of_the_ward_shows_walls_and_each_person_track(tmp_path):
    plot = tmp_path / 'out.png'
    result = run_cli('plan', '--scenario', 'ward', '--method', 'ri-apf,i-apf', '--set',
                     'max_cycles=200', '--plot', plot, timeout=120)
    assert result.returncode == 0, result.stderr
    assert f'plot written to {plot}' in result.stdout
    with Image.open(plot) as image:
        assert image.format == 'PNG'
        size = image.size
        pixels = np.asarray(image.convert('RGB'), int)
    # before: no walls, each walker a grey disc where it starts (wall colour 232 pixels, no
    # track colour); now about 19,500 wall pixels and 420-480 of each track's line
    assert colour_pixels(pixels, WALL_COLOUR) > 5000       # 56 m of walls, 4 px wide
    for colour in TRACK_COLOURS[:3]:                       # the three walkers' tracks
        assert colour_pixels(pixels, colour, TRACK_ALPHA) > 250, colour
    for method in ('ri-apf', 'i-apf'):                     # i-apf's line covers much of ri-apf's
        assert colour_pixels(pixels, METHOD_COLOURS[method]) > 50, method
    assert size == (round(FIGURE_SIZE[0] * FIGURE_DPI), round(FIGURE_SIZE[1] * FIGURE_DPI))

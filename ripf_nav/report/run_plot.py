"""
The world figure of a run: walls, obstacles, the people's tracks and the robot's path(s).

One drawing, :func:`plot_world_run`, serves both commands that plot a run in a world:

* ``ripf-nav demo``: :func:`plot_recorded_run` draws a run read back from its bag
  (:func:`ripf_nav.io.bag.trajectory.recorded_poses` and
  :func:`~ripf_nav.io.bag.trajectory.recorded_obstacles`): the scenario's walls (or, without
  them, each recorded wall chain as the segment its circles cover), the obstacles that never
  moved, each moving obstacle's recorded track and the robot's ``/pose`` path;
* ``ripf-nav plan --plot``: :func:`plot_planned_runs` draws the offline runs of one scenario,
  one path per method, with each moving obstacle's track as the scenario's
  :class:`~ripf_nav.core.simulation.world.World` moves it (:func:`world_tracks`, cycle k at
  k dt as the offline loop sees it).

Every ``mark_every`` seconds of the run a dot and a label mark where each moving obstacle and
each robot were, in the same colour for the same time, so a reader sees who was where when.
:func:`ripf_nav.report.run_animation.animate_recorded_run` writes a recorded run as a GIF with
the same walls and discs (:func:`draw_walls`, :func:`draw_discs`).

Only :class:`matplotlib.figure.Figure` is used, never pyplot (the user's backend is left alone).

The module is over 400 lines because it is the one world drawing of both commands (the shared
artists, the recorded run's and the planned runs' front ends); split, each half would repeat
the track, mark and legend code the other needs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Mapping, Optional, Sequence, Tuple

from matplotlib import colormaps
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Circle
import numpy as np
from ripf_nav.core.simulation.scenarios import Scenario
from ripf_nav.core.simulation.world import STATIC, World
from ripf_nav.io.bag.trajectory import ObstacleTrack, RecordedObstacles
from ripf_nav.report.plotting import METHOD_COLOURS, save_figure

#: Colours of the moving obstacles' tracks, in turn; none is a method's (the robot's colour),
#: a wall's or a static obstacle's grey.
TRACK_COLOURS = ('tab:brown', 'tab:pink', 'tab:olive', 'tab:cyan', 'darkgoldenrod', 'magenta')
#: Opacity of a moving obstacle's track line (its marks, label and last circle are opaque).
TRACK_ALPHA = 0.8
#: The walls' colour and line width [points].
WALL_COLOUR, WALL_WIDTH = '0.15', 2.5
#: The static obstacles' colour.
DISC_COLOUR = '0.3'
#: Size [in] and resolution [dots per inch] of the figure (the legend sits right of the axes).
FIGURE_SIZE = (9.5, 6.0)
FIGURE_DPI = 120
#: Marks closer than this share one label [m].
SAME_PLACE = 0.05
#: A mark this close outside a track's span takes its end's position [s] (see time_marks).
MARK_HOLD = 0.5
#: A time mark counts as inside a track's time span within this much of its ends [s].
SPAN_TOLERANCE = 1e-6


@dataclass(frozen=True)
class DrawnTrack:
    """One drawn path (a moving obstacle's or a robot's) and its time marks."""

    key: str                 #: marker ``ns/id`` of an obstacle, or the robot's method
    points: int              #: samples drawn
    mark_times: np.ndarray   #: (J,) run times of the marks [s] (0 = the run's first stamp)
    mark_points: np.ndarray  #: (J, 2) where it was at those times [m]


@dataclass(frozen=True)
class RobotPath:
    """One robot path to draw: a method's positions over time."""

    method: str              #: the planner's method (the colour; the label's default)
    times: np.ndarray        #: (K,) increasing stamps [s]
    positions: np.ndarray    #: (K, 2) [m]
    label: str = ''          #: legend text; '' for the method in capitals


@dataclass(frozen=True)
class RunPlot:
    """What :func:`plot_world_run` drew."""

    path: Path                     #: the figure file
    robots: Dict[str, DrawnTrack]  #: each robot path and its marks, by method, drawing order
    tracks: Dict[str, DrawnTrack]  #: the moving obstacles, by marker key
    static: int                    #: obstacles drawn as circles (never moved)
    walls: int                     #: wall segments drawn
    t0: float                      #: the stamp of run time 0 [s]
    figure: Figure = field(repr=False, compare=False)  #: the drawn figure (its artists)

    @property
    def robot(self) -> DrawnTrack:
        """Return the first robot path (the demo draws one), or an empty one without any."""
        if self.robots:
            return next(iter(self.robots.values()))
        return DrawnTrack('robot', 0, np.zeros(0), np.zeros((0, 2)))


def time_marks(times: np.ndarray, positions: np.ndarray, t0: float, every: float,
               hold: float = 0.0) -> Tuple[np.ndarray, np.ndarray]:
    """
    Positions at run times 0, ``every``, 2 ``every``, ... within the samples' span.

    Parameters
    ----------
    times : numpy.ndarray
        ``(K,)`` increasing stamps [s].
    positions : numpy.ndarray
        ``(K, 2)`` positions at those stamps [m].
    t0 : float
        The stamp of run time 0 [s].
    every : float
        Interval of the marks [s], > 0.
    hold : float
        A mark up to this long before the first sample or after the last gets the end's
        position [s] (an obstacle list first recorded a few ticks after the first pose).

    Returns
    -------
    mark_times : numpy.ndarray
        ``(J,)`` run times [s].
    mark_points : numpy.ndarray
        ``(J, 2)`` positions linearly interpolated between the samples around them [m].

    """
    times = np.asarray(times, float)
    if len(times) == 0:
        return np.zeros(0), np.zeros((0, 2))
    first = np.ceil((times[0] - hold - t0 - SPAN_TOLERANCE) / every)
    last = np.floor((times[-1] + hold - t0 + SPAN_TOLERANCE) / every)
    marks = np.arange(max(first, 0.0), last + 1.0) * every + 0.0   # + 0.0: no '-0 s'
    stamps = np.clip(marks + t0, times[0], times[-1])
    points = np.column_stack([np.interp(stamps, times, positions[:, 0]),
                              np.interp(stamps, times, positions[:, 1])])
    return marks, points.reshape(-1, 2)


def chain_segment(centres: np.ndarray) -> np.ndarray:
    """Return ``(4,)`` x1, y1, x2, y2: the extreme centres of a chain along its main axis."""
    centres = np.asarray(centres, float).reshape(-1, 2)
    if len(centres) == 1:
        return np.concatenate([centres[0], centres[0]])
    offsets = centres - centres.mean(axis=0)
    axis = np.linalg.svd(offsets, full_matrices=False)[2][0]
    along = offsets @ axis
    return np.concatenate([centres[along.argmin()], centres[along.argmax()]])


def run_start(robot_times: np.ndarray, obstacles: RecordedObstacles) -> float:
    """Return the earliest stamp of the run (poses, obstacle tracks) [s]; 0 for an empty run."""
    firsts = [t.times[0] for t in obstacles.tracks.values() if len(t.times)]
    if len(robot_times):
        firsts.append(robot_times[0])
    return float(min(firsts)) if firsts else 0.0


def _mark(ax, mark_times, mark_points, colours, span, text_colour, labelled=True):
    """
    Draw time marks: a dot coloured by time and (``labelled``) a ``'5 s'`` label beside it.

    Successive marks at one place (a person standing) share one label, ``'20, 25, 30 s'``.
    """
    groups = []
    for t, point in zip(mark_times, mark_points):
        if groups and np.hypot(*(point - groups[-1][1])) <= SAME_PLACE:
            groups[-1][0].append(t)
        else:
            groups.append(([t], point))
    for group, (x, y) in groups:
        for t in group:
            ax.plot(x, y, 'o', color=colours(t / span), mec='k', mew=0.5, ms=5, zorder=6)
        if labelled:
            ax.annotate(', '.join(f'{t:g}' for t in group) + ' s', (x, y), xytext=(3, 3),
                        textcoords='offset points', fontsize=6, color=text_colour, zorder=7)


def wall_segments(walls: Optional[np.ndarray], obstacles: RecordedObstacles) -> np.ndarray:
    """Return the scenario's wall segments, else one per recorded chain, ``(W, 4)``."""
    if walls is not None and len(walls):
        return np.asarray(walls, float).reshape(-1, 4)
    return np.array([chain_segment(c) for c, _ in obstacles.chains.values()],
                    float).reshape(-1, 4)


def reach_radii(radii: np.ndarray, influence: float, distance_mode: str = 'center'
                ) -> np.ndarray:
    """
    Return the radius of each obstacle's reach ``(N,)`` [m]: where its repulsion starts.

    rho <= d* with rho to the centre (``center``) or to the surface (``surface``, then the
    reach is R + d*).
    """
    radii = np.asarray(radii, float).reshape(-1)
    return influence + (radii if distance_mode == 'surface' else np.zeros_like(radii))


def draw_walls(ax, segments: np.ndarray, label: Optional[str] = None, zorder: float = 2.0
               ) -> None:
    """Draw wall segments ``(W, 4)`` x1, y1, x2, y2 [m]; ``label`` on the first only."""
    for k, (x1, y1, x2, y2) in enumerate(np.asarray(segments, float).reshape(-1, 4)):
        ax.plot([x1, x2], [y1, y2], color=WALL_COLOUR, lw=WALL_WIDTH, solid_capstyle='round',
                zorder=zorder, label=label if k == 0 else None)


def draw_discs(ax, centres: np.ndarray, radii: np.ndarray,
               reach: Optional[np.ndarray] = None) -> None:
    """Draw static obstacles ``(N, 2)``, ``(N,)`` [m] and, given, their reach dashed ``(N,)``."""
    centres = np.asarray(centres, float).reshape(-1, 2)
    radii = np.asarray(radii, float).reshape(-1)
    for index, (centre, radius) in enumerate(zip(centres, radii)):
        ax.add_patch(Circle(centre, radius, color=DISC_COLOUR, zorder=2))
        if reach is not None and reach[index] > 0.0:
            ax.add_patch(Circle(centre, reach[index], fill=False, ls='--', color='0.6', lw=0.8,
                                zorder=1))


def plot_world_run(path, title: str, start: Sequence[float], goal: Sequence[float],
                   robots: Sequence[RobotPath], tracks: Sequence[ObstacleTrack] = (), *,
                   walls: Optional[np.ndarray] = None, centres: Optional[np.ndarray] = None,
                   radii: Optional[np.ndarray] = None, influence: float = 0.0,
                   distance_mode: str = 'center', goal_tolerance: float = 0.0,
                   mark_every: float = 5.0, t0: Optional[float] = None,
                   contact: Optional[Sequence[float]] = None) -> RunPlot:
    """
    Plot a run in a world: walls, obstacles, the moving obstacles' tracks and robot paths.

    Parameters
    ----------
    path : str or pathlib.Path
        Output figure (PNG, :data:`FIGURE_SIZE` at :data:`FIGURE_DPI`), its folder created.
    title : str
        Figure title.
    start, goal : sequence of float
        Start ``(x, y, ...)`` and goal ``(x, y)`` [m].
    robots : sequence of RobotPath
        The robot's path(s), one line each in its method's colour, with time marks.
    tracks : sequence of ObstacleTrack
        Obstacles over time: each that moved (:meth:`ObstacleTrack.moving`) is drawn as its
        track with time marks and a circle of its radius at its last position; one that never
        moved as a static obstacle at its last position.
    walls : numpy.ndarray, optional
        ``(W, 4)`` wall segments x1, y1, x2, y2 [m].
    centres, radii : numpy.ndarray, optional
        ``(N, 2)`` and ``(N,)`` static obstacles [m], drawn as circles.
    influence : float
        d* [m]: each static obstacle's reach is drawn dashed (:func:`reach_radii`); 0: none.
    distance_mode : str
        ``center`` or ``surface``: what rho is measured to (the reach's radius).
    goal_tolerance : float
        Radius of the goal circle [m]; 0: none.
    mark_every : float
        Interval of the time marks [s], > 0.
    t0 : float, optional
        The stamp of run time 0 [s]; default the earliest stamp of the robots and tracks.
    contact : sequence of float, optional
        ``(x, y)`` of the robot at its first contact [m]: a red x labelled ``contact``.

    Returns
    -------
    RunPlot
        The file written, the figure and what was drawn (tracks with their points and marks).

    """
    if not mark_every > 0.0:
        raise ValueError(f'mark_every {mark_every}: must be > 0')
    robots = [RobotPath(r.method, np.asarray(r.times, float),
                        np.asarray(r.positions, float).reshape(-1, 2), r.label) for r in robots]
    tracks = list(tracks)
    if t0 is None:
        firsts = [r.times[0] for r in robots if len(r.times)]
        firsts += [t.times[0] for t in tracks if len(t.times)]
        t0 = float(min(firsts)) if firsts else 0.0
    moving = [t for t in tracks if t.moving()]
    still = [t for t in tracks if not t.moving() and len(t.centres)]
    disc_centres = np.concatenate([np.asarray(centres if centres is not None else (),
                                              float).reshape(-1, 2)]
                                  + [t.centres[-1:] for t in still])
    disc_radii = np.concatenate([np.asarray(radii if radii is not None else (),
                                            float).reshape(-1), [t.radius for t in still]])
    ends = [t.times[-1] for t in moving] + [r.times[-1] for r in robots if len(r.times)]
    span = max(max(ends, default=t0) - t0, mark_every)
    colours = colormaps['viridis']
    fig = Figure(figsize=FIGURE_SIZE, layout='constrained')
    ax = fig.subplots()
    segments = np.asarray(walls if walls is not None else (), float).reshape(-1, 4)
    draw_walls(ax, segments, label='wall')
    draw_discs(ax, disc_centres, disc_radii,
               reach_radii(disc_radii, influence, distance_mode) if influence > 0.0 else None)
    drawn = {}
    for index, track in enumerate(moving):
        colour = TRACK_COLOURS[index % len(TRACK_COLOURS)]
        ax.plot(track.centres[:, 0], track.centres[:, 1], color=colour, lw=1.2, ls='-',
                alpha=TRACK_ALPHA, label=f'{track.key} (r {track.radius:g} m)', zorder=3)
        ax.add_patch(Circle(track.centres[-1], track.radius, fill=False, color=colour,
                            lw=1.0, zorder=3))
        marks, points = time_marks(track.times, track.centres, t0, mark_every, MARK_HOLD)
        _mark(ax, marks, points, colours, span, colour)
        drawn[track.key] = DrawnTrack(track.key, len(track.times), marks, points)
    drawn_robots = {}
    for robot in robots:
        colour = METHOD_COLOURS.get(robot.method, 'tab:blue')
        if len(robot.positions):
            ax.plot(robot.positions[:, 0], robot.positions[:, 1], color=colour, lw=1.6,
                    label=robot.label or robot.method.upper(), zorder=4)
            ax.plot(robot.positions[-1, 0], robot.positions[-1, 1], 'x', color=colour,
                    zorder=5)
        marks, points = time_marks(robot.times, robot.positions, t0, mark_every, MARK_HOLD)
        # several paths run close together: their marks' labels would cover each other, so
        # their dots go unlabelled (the colour bar reads their times)
        _mark(ax, marks, points, colours, span, colour, labelled=len(robots) == 1)
        drawn_robots[robot.method] = DrawnTrack(robot.method, len(robot.positions), marks,
                                                points)
    ax.plot(start[0], start[1], 'o', color='tab:green', ms=9, label='start', zorder=5)
    ax.plot(goal[0], goal[1], '*', color='gold', mec='k', ms=15, label='goal', zorder=5)
    if goal_tolerance > 0.0:
        ax.add_patch(Circle(goal, goal_tolerance, fill=False, color='k', lw=0.6))
    if contact is not None:
        ax.plot(contact[0], contact[1], 'x', color='red', ms=12, mew=2.5, label='contact',
                zorder=6)
    if drawn or any(len(r.mark_times) for r in drawn_robots.values()):
        ax.plot([], [], 'o', color=colours(0.5), mec='k', mew=0.5, ms=5,
                label=f'where at t = 0, {mark_every:g}, {2 * mark_every:g} ... s (colour: t)')
        fig.colorbar(ScalarMappable(Normalize(0.0, span), colours), ax=ax, shrink=0.6,
                     orientation='horizontal', fraction=0.05, pad=0.02, aspect=40,
                     label='run time of the dots [s]')
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_title(title)
    # a figure legend 'outside': constrained layout keeps room for it (an axes legend anchored
    # outside the axes was cut at the figure's edge, and the y label with it)
    fig.legend(loc='outside right upper', fontsize=7)
    ax.grid(alpha=0.3)
    out = save_figure(fig, path, dpi=FIGURE_DPI, bbox_inches=None)
    return RunPlot(out, drawn_robots, drawn, len(disc_radii), len(segments), t0, fig)


def plot_recorded_run(path, title: str, start: Sequence[float], goal: Sequence[float],
                      robot_times: np.ndarray, robot_positions: np.ndarray,
                      obstacles: RecordedObstacles, *, centres: Optional[np.ndarray] = None,
                      radii: Optional[np.ndarray] = None, influence: float = 0.0,
                      walls: Optional[np.ndarray] = None, method: str = 'ri-apf',
                      goal_tolerance: float = 0.0, mark_every: float = 5.0,
                      contact: Optional[Sequence[float]] = None) -> RunPlot:
    """
    Plot a run read back from its bag (``ripf-nav demo``) with :func:`plot_world_run`.

    Parameters
    ----------
    path : str or pathlib.Path
        Output figure (PNG, :data:`FIGURE_SIZE` at :data:`FIGURE_DPI`), its folder created.
    title : str
        Figure title.
    start, goal : sequence of float
        Start ``(x, y, ...)`` and goal ``(x, y)`` [m].
    robot_times, robot_positions : numpy.ndarray
        ``(K,)`` pose stamps [s] and ``(K, 2)`` positions [m] of the robot.
    obstacles : RecordedObstacles
        The bag's obstacle tracks and wall chains.  A track that never moved is drawn as a
        circle of its radius, unless ``centres`` is given.
    centres, radii : numpy.ndarray, optional
        ``(N, 2)`` and ``(N,)`` the scenario's static obstacles [m], drawn as circles instead
        of the bag's unmoving tracks.
    influence : float
        Radius of reach drawn dashed around each static obstacle (``d_safe``) [m]; 0: none.
    walls : numpy.ndarray, optional
        ``(W, 4)`` the scenario's wall segments; without them, the bag's chains.
    method : str
        The planner's method (the robot path's colour and legend).
    goal_tolerance : float
        Radius of the goal circle [m]; 0: none.
    mark_every : float
        Interval of the time marks [s], > 0.
    contact : sequence of float, optional
        ``(x, y)`` of the robot at its first contact [m], marked with a red x.

    Returns
    -------
    RunPlot
        The file written and what was drawn; run time 0 is the run's first stamp
        (:func:`run_start`).

    """
    tracks = [t for t in obstacles.tracks.values() if centres is None or t.moving()]
    robot = RobotPath(method, robot_times, robot_positions, f'{method.upper()} /pose')
    return plot_world_run(path, title, start, goal, [robot], tracks,
                          walls=wall_segments(walls, obstacles), centres=centres, radii=radii,
                          influence=influence, goal_tolerance=goal_tolerance,
                          mark_every=mark_every,
                          t0=run_start(np.asarray(robot_times, float), obstacles),
                          contact=contact)


def world_tracks(world: World, times: np.ndarray) -> Dict[str, ObstacleTrack]:
    """
    Sample each obstacle of ``world`` that has a motion at ``times`` ``(K,)`` [s].

    Keyed as the simulated robot names its markers (``obstacles/<index in the scenario>``),
    so a person has the same name and colour in ``plan --plot`` and in the demo's figure.
    """
    times = np.asarray(times, float).reshape(-1)
    positions = world.centres_at(times)
    return {f'obstacles/{i}': ObstacleTrack(f'obstacles/{i}', times, positions[:, i].copy(),
                                            float(world.radii[i]))
            for i in np.flatnonzero(world.kind != STATIC)}


def plot_planned_runs(path, title: str, scenario: Scenario, paths: Mapping[str, np.ndarray],
                      dt: float, *, centres: Optional[np.ndarray] = None,
                      radii: Optional[np.ndarray] = None,
                      labels: Optional[Mapping[str, str]] = None, influence: float = 0.0,
                      distance_mode: str = 'center', goal_tolerance: float = 0.0,
                      mark_every: float = 5.0) -> RunPlot:
    """
    Plot offline runs of one scenario (``ripf-nav plan --plot``) with :func:`plot_world_run`.

    Parameters
    ----------
    path : str or pathlib.Path
        Output figure, its folder created.
    title : str
        Figure title.
    scenario : Scenario
        Its start, goal, walls and moving obstacles (:attr:`Scenario.world`).
    paths : mapping of str to numpy.ndarray
        Method -> ``(K, 2)`` positions [m] at cycle times 0, dt, 2 dt, ... (the recorded
        ``trace['position']`` of :func:`ripf_nav.core.simulation.offline_loop.simulate`).
    dt : float
        Control period [s]: cycle k at time k dt, where the world's obstacles are drawn.
    centres, radii : numpy.ndarray, optional
        ``(N, 2)`` and ``(N,)`` the run's obstacles [m] (the scenario's fixed ones first, then
        any random ones); default the scenario's.  Those with a motion are drawn as the world
        moves them over the longest path's time, the rest as circles.
    labels : mapping of str to str, optional
        Method -> legend text (default the method in capitals).
    influence : float
        d* [m], the reach drawn dashed round the static obstacles; 0: none.
    distance_mode : str
        ``center`` or ``surface``: what rho is measured to.
    goal_tolerance : float
        Radius of the goal circle [m]; 0: none.
    mark_every : float
        Interval of the time marks [s], > 0.
    contact : sequence of float, optional
        ``(x, y)`` of the robot at its first contact [m], marked with a red x.

    Returns
    -------
    RunPlot
        The file written and what was drawn; run time 0 is cycle 0.

    """
    if not dt > 0.0:
        raise ValueError(f'dt {dt}: must be > 0')
    world = scenario.world
    centres = np.asarray(scenario.centres if centres is None else centres,
                         float).reshape(-1, 2)
    radii = np.asarray(scenario.radii if radii is None else radii, float).reshape(-1)
    static = np.ones(len(radii), bool)
    static[np.flatnonzero(world.kind != STATIC)] = False
    labels = labels or {}
    robots = [RobotPath(method, np.arange(len(points)) * dt, points, labels.get(method, ''))
              for method, points in paths.items()]
    cycles = max([len(points) for points in paths.values()], default=1)
    tracks = world_tracks(world, np.arange(cycles) * dt).values()
    return plot_world_run(path, title, scenario.start, scenario.goal, robots, tracks,
                          walls=world.walls, centres=centres[static], radii=radii[static],
                          influence=influence, distance_mode=distance_mode,
                          goal_tolerance=goal_tolerance, mark_every=mark_every, t0=0.0)

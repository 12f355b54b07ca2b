"""
The figure of one recorded run: walls, obstacles, the people's tracks and the robot's path.

:func:`plot_recorded_run` draws a run read back from its bag
(:func:`ripf_nav.io.bag.trajectory.recorded_poses` and
:func:`~ripf_nav.io.bag.trajectory.recorded_obstacles`): the scenario's walls (or, without
them, each recorded wall chain as the segment its circles cover), the obstacles that never
moved, each moving obstacle's track, the robot's ``/pose`` path, start and goal.  Every
``mark_every`` seconds of the run a dot and a label mark where each moving obstacle and the
robot were, in the same colour for the same time, so a reader sees who was where when.
:func:`animate_recorded_run` writes the same run as a GIF (matplotlib's ``PillowWriter``).

Only :class:`matplotlib.figure.Figure` is used, never pyplot (the user's backend is left alone).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Optional, Sequence, Tuple

from matplotlib import colormaps
from matplotlib.figure import Figure
from matplotlib.patches import Circle
import numpy as np
from ripf_nav.io.bag.trajectory import RecordedObstacles
from ripf_nav.report.plotting import METHOD_COLOURS, save_figure

#: Colours of the moving obstacles' tracks, in turn (the robot's is its method's).
TRACK_COLOURS = ('tab:brown', 'tab:pink', 'tab:olive', 'tab:cyan', 'tab:gray', 'tab:purple')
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
    """One drawn path (a moving obstacle's or the robot's) and its time marks."""

    key: str                 #: marker ``ns/id``, or ``'robot'``
    points: int              #: samples drawn
    mark_times: np.ndarray   #: (J,) run times of the marks [s] (0 = the run's first stamp)
    mark_points: np.ndarray  #: (J, 2) where it was at those times [m]


@dataclass(frozen=True)
class RunPlot:
    """What :func:`plot_recorded_run` drew."""

    path: Path                     #: the figure file
    robot: DrawnTrack              #: the robot's path and its marks
    tracks: Dict[str, DrawnTrack]  #: the moving obstacles, by marker key
    static: int                    #: obstacles drawn as circles (never moved)
    walls: int                     #: wall segments drawn
    t0: float                      #: the stamp of run time 0 [s]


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


def _mark(ax, mark_times, mark_points, colours, span, text_colour):
    """
    Draw time marks: a dot coloured by time and a ``'5 s'`` label beside it.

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
        ax.annotate(', '.join(f'{t:g}' for t in group) + ' s', (x, y), xytext=(3, 3),
                    textcoords='offset points', fontsize=6, color=text_colour, zorder=7)


def wall_segments(walls: Optional[np.ndarray], obstacles: RecordedObstacles) -> np.ndarray:
    """Return the scenario's wall segments, else one per recorded chain, ``(W, 4)``."""
    if walls is not None and len(walls):
        return np.asarray(walls, float).reshape(-1, 4)
    return np.array([chain_segment(c) for c, _ in obstacles.chains.values()],
                    float).reshape(-1, 4)


def plot_recorded_run(path, title: str, start: Sequence[float], goal: Sequence[float],
                      robot_times: np.ndarray, robot_positions: np.ndarray,
                      obstacles: RecordedObstacles, *, centres: Optional[np.ndarray] = None,
                      radii: Optional[np.ndarray] = None, influence: float = 0.0,
                      walls: Optional[np.ndarray] = None, method: str = 'ri-apf',
                      goal_tolerance: float = 0.0, mark_every: float = 5.0) -> RunPlot:
    """
    Plot a recorded run: walls, obstacles, the moving obstacles' tracks and the robot's path.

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
        of the bag's unmoving tracks (so a static scenario plots as
        :func:`ripf_nav.report.plotting.plot_trajectories` did).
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

    Returns
    -------
    RunPlot
        The file written and what was drawn (tracks with their points and marks).

    """
    if not mark_every > 0.0:
        raise ValueError(f'mark_every {mark_every}: must be > 0')
    robot_times = np.asarray(robot_times, float)
    robot_positions = np.asarray(robot_positions, float).reshape(-1, 2)
    t0 = run_start(robot_times, obstacles)
    moving = {k: t for k, t in obstacles.tracks.items() if t.moving()}
    ends = [t.times[-1] for t in moving.values()] + list(robot_times[-1:])
    span = max(max(ends, default=t0) - t0, mark_every)
    colours = colormaps['viridis']
    fig = Figure(figsize=FIGURE_SIZE, layout='constrained')
    ax = fig.subplots()
    segments = wall_segments(walls, obstacles)
    for k, (x1, y1, x2, y2) in enumerate(segments):
        ax.plot([x1, x2], [y1, y2], color='0.15', lw=2.5, solid_capstyle='round', zorder=2,
                label='wall' if k == 0 else None)
    if centres is None:
        still = [t for t in obstacles.tracks.values() if not t.moving()]
        centres = np.array([t.centres[-1] for t in still], float).reshape(-1, 2)
        radii = np.array([t.radius for t in still], float)
    for centre, radius in zip(np.asarray(centres, float).reshape(-1, 2), np.asarray(radii)):
        ax.add_patch(Circle(centre, radius, color='0.3', zorder=2))
        if influence > 0.0:
            ax.add_patch(Circle(centre, influence, fill=False, ls='--', color='0.6', lw=0.8,
                                zorder=1))
    drawn = {}
    for index, (key, track) in enumerate(moving.items()):
        colour = TRACK_COLOURS[index % len(TRACK_COLOURS)]
        ax.plot(track.centres[:, 0], track.centres[:, 1], color=colour, lw=1.2, ls='-',
                alpha=0.8, label=f'{key} (r {track.radius:g} m)', zorder=3)
        ax.add_patch(Circle(track.centres[-1], track.radius, fill=False, color=colour,
                            lw=1.0, zorder=3))
        marks, points = time_marks(track.times, track.centres, t0, mark_every, MARK_HOLD)
        _mark(ax, marks, points, colours, span, colour)
        drawn[key] = DrawnTrack(key, len(track.times), marks, points)
    robot_colour = METHOD_COLOURS.get(method, 'tab:blue')
    if len(robot_positions):
        ax.plot(robot_positions[:, 0], robot_positions[:, 1], color=robot_colour, lw=1.6,
                label=f'{method.upper()} /pose', zorder=4)
        ax.plot(robot_positions[-1, 0], robot_positions[-1, 1], 'x', color=robot_colour,
                zorder=5)
    marks, points = time_marks(robot_times, robot_positions, t0, mark_every, MARK_HOLD)
    _mark(ax, marks, points, colours, span, robot_colour)
    robot = DrawnTrack('robot', len(robot_positions), marks, points)
    ax.plot(start[0], start[1], 'o', color='tab:green', ms=9, label='start', zorder=5)
    ax.plot(goal[0], goal[1], '*', color='gold', mec='k', ms=15, label='goal', zorder=5)
    if goal_tolerance > 0.0:
        ax.add_patch(Circle(goal, goal_tolerance, fill=False, color='k', lw=0.6))
    if len(robot.mark_times) or drawn:
        ax.plot([], [], 'o', color=colours(0.5), mec='k', mew=0.5, ms=5,
                label=f'where at t = 0, {mark_every:g}, {2 * mark_every:g} ... s (colour: t)')
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_title(title)
    ax.legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0.0)
    ax.grid(alpha=0.3)
    out = save_figure(fig, path, dpi=FIGURE_DPI, bbox_inches=None)
    return RunPlot(out, robot, drawn, len(radii), len(segments), t0)

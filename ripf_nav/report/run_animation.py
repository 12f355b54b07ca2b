"""
The animation of one recorded run: a GIF written with matplotlib's ``PillowWriter``.

:func:`animate_recorded_run` draws the walls, the unmoving obstacles, start and goal once, then
for each frame the robot (a disc of :data:`ripf_nav.core.simulation.sim_robot_params.ROBOT_RADIUS`)
and each moving obstacle (a disc of its radius) where they were at that run time, with their trails
so far.  Frames are evenly spaced in run time (at most ``max_frames``) and play at ``fps``.
Pillow is matplotlib's own dependency, so this needs no system package (no ffmpeg);
:func:`gif_available` says whether it is importable.  A :class:`matplotlib.figure.Figure` and
``FuncAnimation`` only, never pyplot.
"""

from __future__ import annotations

from dataclasses import dataclass
import importlib.util
from pathlib import Path
from typing import Optional, Sequence

from matplotlib import rc_context
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.figure import Figure
from matplotlib.patches import Circle
import numpy as np
from ripf_nav.core.simulation.sim_robot_params import ROBOT_RADIUS
from ripf_nav.io.bag.trajectory import RecordedObstacles
from ripf_nav.report.plotting import METHOD_COLOURS
from ripf_nav.report.run_plot import (draw_discs, draw_walls, run_start, TRACK_COLOURS,
                                      wall_segments)


@dataclass(frozen=True)
class RunAnimation:
    """What :func:`animate_recorded_run` wrote."""

    path: Path            #: the GIF
    frames: int           #: frames written
    times: np.ndarray     #: (frames,) run time of each frame [s]


def gif_available() -> bool:
    """Whether Pillow (matplotlib's GIF writer) can be imported."""
    return importlib.util.find_spec('PIL') is not None


def _at(times: np.ndarray, positions: np.ndarray, stamp: float) -> np.ndarray:
    """``(2,)`` position at ``stamp`` [s], held at the ends, interpolated between samples."""
    return np.array([np.interp(stamp, times, positions[:, 0]),
                     np.interp(stamp, times, positions[:, 1])])


def animate_recorded_run(path, title: str, start: Sequence[float], goal: Sequence[float],
                         robot_times: np.ndarray, robot_positions: np.ndarray,
                         obstacles: RecordedObstacles, *, centres: Optional[np.ndarray] = None,
                         radii: Optional[np.ndarray] = None,
                         walls: Optional[np.ndarray] = None, method: str = 'ri-apf',
                         max_frames: int = 120, fps: int = 10, dpi: int = 80) -> RunAnimation:
    """
    Write a recorded run as a GIF: the robot and the moving obstacles, frame by frame.

    Parameters
    ----------
    path : str or pathlib.Path
        Output GIF, its folder created.
    title : str
        Figure title (the frame's run time is appended).
    start, goal : sequence of float
        Start and goal ``(x, y)`` [m].
    robot_times, robot_positions : numpy.ndarray
        ``(K,)`` pose stamps [s] (K >= 1) and ``(K, 2)`` positions [m] of the robot.
    obstacles : RecordedObstacles
        The bag's obstacle tracks and wall chains.
    centres, radii : numpy.ndarray, optional
        The scenario's static obstacles; default: the bag's tracks that never moved.
    walls : numpy.ndarray, optional
        ``(W, 4)`` the scenario's wall segments; default: the bag's chains.
    method : str
        The planner's method (the robot's colour).
    max_frames : int
        Most frames (>= 2); a run shorter than ``max_frames / fps`` seconds gets one frame per
        ``1 / fps`` seconds of run time.
    fps : int
        Frames per second of playback.
    dpi : int
        Resolution [dots per inch] of the 6.4 x 4.8 in frame.

    Returns
    -------
    RunAnimation
        The GIF written, its frame count and frame times.

    """
    if max_frames < 2 or fps < 1:
        raise ValueError(f'max_frames {max_frames} (>= 2), fps {fps} (>= 1)')
    robot_times = np.asarray(robot_times, float)
    robot_positions = np.asarray(robot_positions, float).reshape(-1, 2)
    if len(robot_times) == 0:
        raise ValueError('no robot poses to animate')
    t0 = run_start(robot_times, obstacles)
    moving = [t for t in obstacles.tracks.values() if t.moving()]
    end = max([t.times[-1] for t in moving] + [robot_times[-1]])
    frames = int(min(max_frames, max(2, np.ceil((end - t0) * fps) + 1)))
    stamps = np.linspace(t0, end, frames)
    fig = Figure(figsize=(6.4, 4.8))
    ax = fig.subplots()
    draw_walls(ax, wall_segments(walls, obstacles))
    if centres is None:
        still = [t for t in obstacles.tracks.values() if not t.moving()]
        centres = np.array([t.centres[-1] for t in still], float).reshape(-1, 2)
        radii = np.array([t.radius for t in still], float)
    draw_discs(ax, centres, radii)
    ax.plot(start[0], start[1], 'o', color='tab:green', ms=7)
    ax.plot(goal[0], goal[1], '*', color='gold', mec='k', ms=12)
    robot_colour = METHOD_COLOURS.get(method, 'tab:blue')
    trails, discs = [], []
    for index, track in enumerate(moving):
        colour = TRACK_COLOURS[index % len(TRACK_COLOURS)]
        ax.plot(track.centres[:, 0], track.centres[:, 1], color=colour, lw=0.6, alpha=0.25)
        trails.append(ax.plot([], [], color=colour, lw=1.2)[0])
        discs.append(ax.add_patch(Circle(track.centres[0], track.radius, color=colour,
                                         alpha=0.8)))
    robot_trail = ax.plot([], [], color=robot_colour, lw=1.6)[0]
    robot_disc = ax.add_patch(Circle(robot_positions[0], ROBOT_RADIUS, color=robot_colour))
    everything = np.concatenate([robot_positions] + [t.centres for t in moving]
                                + [np.reshape(start[:2], (1, 2)), np.reshape(goal, (1, 2))])
    lo, hi = everything.min(axis=0) - 0.5, everything.max(axis=0) + 0.5
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.grid(alpha=0.3)
    heading = ax.set_title(title, fontsize=9)

    def draw(frame: int):
        stamp = stamps[frame]
        for track, trail, disc in zip(moving, trails, discs):
            seen = track.times <= stamp
            trail.set_data(track.centres[seen, 0], track.centres[seen, 1])
            disc.set_center(_at(track.times, track.centres, stamp))
        seen = robot_times <= stamp
        robot_trail.set_data(robot_positions[seen, 0], robot_positions[seen, 1])
        robot_disc.set_center(_at(robot_times, robot_positions, stamp))
        heading.set_text(f'{title}  t = {stamp - t0:5.1f} s')
        return trails + discs + [robot_trail, robot_disc, heading]

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    animation = FuncAnimation(fig, draw, frames=frames, blit=False, repeat=False)
    with rc_context({'savefig.bbox': None}):
        animation.save(out, writer=PillowWriter(fps=fps), dpi=dpi)
    return RunAnimation(out, frames, stamps - t0)

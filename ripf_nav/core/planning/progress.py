"""
Progress towards a goal: the one measure of "stuck", for the node and for offline logic.

While navigating, the robot is stuck when it has moved less than ``distance`` within the last
``timeout``: the monitor keeps an anchor (a position and the time it was set) and moves the
anchor to the robot whenever the robot is ``distance`` or more from it, so

    stuck  <=>  t - t_anchor >= timeout,  with |p(s) - p_anchor| < distance for s in
    [t_anchor, t].

Time is an argument: the planner node passes ROS time, offline escape logic passes
``cycles * dt``.  The state is immutable; :func:`update_progress` returns a new one.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Tuple


@dataclass(frozen=True)
class Progress:
    """
    The monitor's state: where the robot last made progress, and when.

    ``anchor`` (x, y) [m], ``since`` [s] the time it was set, ``stuck`` whether the last
    update found the robot stuck.
    """

    anchor: Tuple[float, float]
    since: float
    stuck: bool = False


def start_progress(position: Tuple[float, float], t: float) -> Progress:
    """
    Start measuring progress from ``position`` at time ``t`` (a new goal).

    Parameters
    ----------
    position
        Robot position (x, y) [m].
    t
        Time [s].

    Returns
    -------
    Progress
        A monitor that is not stuck.

    """
    return Progress((float(position[0]), float(position[1])), float(t), False)


def update_progress(progress: Progress, position: Tuple[float, float], t: float,
                    distance: float, timeout: float) -> Progress:
    """
    Advance the monitor to the robot at ``position`` at time ``t``.

    Parameters
    ----------
    progress
        The state so far.
    position
        Robot position (x, y) [m].
    t
        Time [s], on the clock of ``progress.since``; a time before ``since`` (the clock
        jumped back) restarts the measure from here.
    distance
        Least distance to move [m] (``progress_distance``).
    timeout
        ... within this long [s] (``progress_timeout``).

    Returns
    -------
    Progress
        The new state; ``stuck`` is True when the robot moved less than ``distance`` in the
        last ``timeout``.

    """
    moved = math.hypot(position[0] - progress.anchor[0], position[1] - progress.anchor[1])
    if moved >= distance or t < progress.since:
        return start_progress(position, t)
    stuck = t - progress.since >= timeout
    if stuck == progress.stuck:
        return progress
    return Progress(progress.anchor, progress.since, stuck)

"""
Gated association of measurements with tracks from their near pairs, no ROS.

:mod:`ripf_nav.core.perception.kalman_tracks` pairs each scan cluster with the tracks whose
gate it is in (same trial only) and lets this module choose: a pair is matched when each is the
other's only candidate, confirmed tracks first, so two people in each other's gates start new
tracks and never merge; a split person (one track, several parts) and a split person seen
whole again (several tracks, one measurement near them alone) are the two exceptions.
"""

from __future__ import annotations

import numpy as np


def associate_pairs(measurement: np.ndarray, track: np.ndarray, confirmed: np.ndarray,
                    count: int, split: bool = False, rejoin=None) -> np.ndarray:
    """
    Match measurements to tracks from their near pairs, confirmed tracks first.

    Pair ``k`` is measurement ``measurement[k]`` (of ``count``) in track ``track[k]``'s gate,
    ``confirmed[k]`` that track's state; a pair per (measurement, track) at most.  Stage 1:
    pairs that are each other's only near candidate among confirmed tracks (with ``split``,
    also every measurement whose only one is a track near several: a split, the track appears
    once per part; with ``rejoin``, each pair's ``nu^T S^-1 nu``, also every measurement whose
    confirmed candidates are near it alone: it goes to the one of least ``rejoin``, ties to the
    lowest index, and the others coast: a split person seen whole again); stage 2: the same
    among tentative tracks for the measurements near no confirmed track.  Pairs only within
    one trial's scan (a batch of trials) give each trial's matches.  Returns ``(count,)``
    int64: each measurement's track, or -1.
    """
    measurement = np.asarray(measurement, np.int64)
    track = np.asarray(track, np.int64)
    confirmed = np.asarray(confirmed, bool)
    match = np.full(count, -1, np.int64)
    tracks = int(track.max(initial=-1)) + 1
    near_confirmed = np.zeros(count, bool)
    near_confirmed[measurement[confirmed]] = True
    for stage in (confirmed, ~confirmed & ~near_confirmed[measurement]):
        mine, theirs = measurement[stage], track[stage]
        lone = np.bincount(theirs, minlength=tracks)[theirs] == 1
        only = (np.bincount(mine, minlength=count)[mine] == 1) & (lone | split)
        match[mine[only]] = theirs[only]
        if rejoin is not None and stage is confirmed:
            shared = np.bincount(mine, ~lone, minlength=count)[mine] == 0
            chosen = np.flatnonzero(shared & ~only)
            chosen = chosen[np.lexsort((theirs[chosen], np.asarray(rejoin)[stage][chosen],
                                        mine[chosen]))]
            first = chosen[np.diff(mine[chosen], prepend=-1) != 0]
            match[mine[first]] = theirs[first]
    return match

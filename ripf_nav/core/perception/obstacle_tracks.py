"""
Obstacle tracks: velocities of moving obstacles from successive obstacle lists, without ROS.

An ``obstacles`` message (a MarkerArray) is the whole current list; a marker's ``ns`` and
``id`` name its track, as the key ``f'{ns}/{id}'`` (:func:`ripf_nav.io.messages.marker_key`).
Scan clusters have no names: :func:`track_circles` names them between scans where the
association is unambiguous (:func:`associate`), then runs the same :func:`update_tracks`.

How the node uses it (one call per received list, time from the header stamps)::

    table = TrackTable.empty()
    table, velocities, events = update_tracks(table, stamps, keys, centres, TrackParams())
    for event in events:
        log(event)                     # a restarted track, a key used twice

Per track, with ``dt`` the stamp difference to the track's previous message (never receipt
time) and ``a`` the track's *anchor*, its position when it last moved:

1. ``dt <= 0`` (a repeated or older stamp): nothing changes; older than ``track_timeout``
   (a clock that went back, a restarted simulation) starts the track over.
2. Implied speed ``max(0, |c - p| - still_distance) / dt`` above ``max_track_speed`` (``p``
   the previous position): the id was reused elsewhere, or the jump is too fast to believe;
   the track starts over at zero velocity and walked at this stamp (issue 18's bad input: a
   person standing where measured, whose disc the safety filter grows for
   ``person_memory``), and an event says so.
3. Moved (``|c - a| > still_distance``): the finite difference ``u = (c - a) / T`` over the
   time ``T`` since the anchor, its speed clipped to ``max_track_speed`` (it exceeds it by
   at most ``still_distance / dt``: a faster jump restarted the track), feeds a first-order
   filter of time constant ``tau = velocity_filter``::

       v <- v_d + (1 - exp(-T / tau)) (u - v_d),      a <- c,

   with ``v_d`` the decayed velocity of step 4 at this stamp.  For an obstacle at constant
   velocity ``u`` seen from stamp ``t0`` on, every step moves, and the filter's error is
   exactly ``|u| exp(-(t - t0) / tau)`` whatever the stamps' jitter.
4. Not moved: the anchor stays (a slow obstacle's displacement accumulates until it counts),
   and the velocity decays with the time since the anchor, after a hold of ``track_hold``::

       v(t) = v exp(-max(0, t - t_anchor - track_hold) / track_decay),

   so a person who stops is not predicted to walk on.  :func:`velocities_at` evaluates the
   same decay at any time, for a list that stopped coming.

A new key starts at zero velocity; a track not seen for ``track_timeout`` is forgotten.

The module is over 400 lines because the filter, the association of scan clusters and their
naming share one table and one set of input checks; about half of it is docstrings.
"""

from __future__ import annotations

from collections import Counter
import dataclasses
from dataclasses import dataclass
import math
from typing import List, Optional, Sequence, Tuple

import numpy as np

from ripf_nav.core.schema import parameter, validate_fields


@dataclass(frozen=True)
class TrackParams:
    """
    Track filter and gates (defaults for marker lists at 10 Hz; reasons beside each).

    People walk at 0.5-1.5 m/s; marker lists arrive at 10 Hz (0.1 s, jittered).
    ``velocity_filter`` 0.3 s averages about three finite differences (motion-capture noise of
    1 mm gives 0.014 m/s per difference) and reaches 95 % of a step in velocity in 0.9 s
    (9 lists).  ``track_hold`` 0.2 s is two list periods, so a list that comes late does not
    decay a walker; with ``track_decay`` 0.3 s a stopped walker's 1 m/s is below 0.05 m/s
    1.1 s after its last step.  ``still_distance`` 5 mm is above motion-capture noise, below
    a walker's 50 mm per list.  ``max_track_speed`` 3 m/s is twice a brisk walk, while an id
    reused a metre away in one list implies 10 m/s.  ``association_gate`` 0.4 m: a walker at
    1.5 m/s moves 0.3 m between 5 Hz scans, plus a few cm of cluster-centre noise.
    ``track_timeout`` 1 s is ten lists.  Scan tracks: :meth:`for_scans`.
    """

    velocity_filter: float = parameter(0.3, 'Time constant of the filter of the finite-'
                                       'difference velocity (0: unfiltered)', 's', 0.0, 60.0)
    track_hold: float = parameter(0.2, 'A track that stopped moving keeps its velocity this '
                                  'long, then it decays', 's', 0.0, 60.0)
    track_decay: float = parameter(0.3, 'Time constant of the decay to zero of the velocity '
                                   'of a stopped track', 's', 1e-3, 600.0)
    still_distance: float = parameter(0.005, 'A track moved when it is further than this from '
                                      'where it last moved (above position noise)', 'm',
                                      0.0, 10.0)
    max_track_speed: float = parameter(3.0, 'An implied speed above this means the id was '
                                       'reused elsewhere: the track starts over', 'm/s',
                                       0.01, 1e4)
    association_gate: float = parameter(0.4, 'Scan clusters: largest distance between a '
                                        'cluster and its match in the previous scan', 'm',
                                        0.0, 100.0)
    track_timeout: float = parameter(1.0, 'Tracks not seen for this long are forgotten', 's',
                                     1e-3, 3600.0)
    walker_speed: float = parameter(0.2, 'A track at least this fast reads as a walking person '
                                    '(mark_walkers: the safety filter keeps her a person for '
                                    'person_memory)', 'm/s', 0.0, 100.0)

    def __post_init__(self) -> None:
        validate_fields(self)

    @staticmethod
    def for_scans() -> 'TrackParams':
        """
        Return the parameters chosen for scan clusters by ``benchmarks/scan_tracks.py``.

        Cluster centres move by centimetres between scans: with ``still_distance`` 5 cm and
        ``velocity_filter`` 0.5 s static posts read no speed (the defaults: 0.07 m/s).
        """
        return TrackParams(still_distance=0.05, velocity_filter=0.5)


@dataclass(frozen=True, eq=False)
class TrackTable:
    """
    Tracks, one row each; immutable (every update returns a new table).

    ``keys`` names each row; ``positions`` ``(N, 2)`` [m] and ``stamps`` ``(N,)`` [s] are the
    last message's; ``anchors`` ``(N, 2)`` [m] and ``last_change`` ``(N,)`` [s] where and when
    the track last moved; ``velocities`` ``(N, 2)`` [m/s] the filtered velocity at
    ``last_change`` (before decay: :func:`velocities_at`); ``serial`` counts the names
    :func:`track_circles` has given; ``walked_at`` ``(N,)`` [s] when the track last read as a
    walking person (:func:`mark_walkers`; None: never, for every row).
    """

    keys: Tuple[str, ...]
    positions: np.ndarray
    stamps: np.ndarray
    anchors: np.ndarray
    last_change: np.ndarray
    velocities: np.ndarray
    serial: int = 0
    walked_at: Optional[np.ndarray] = None

    @staticmethod
    def empty() -> 'TrackTable':
        """Return a table without tracks."""
        return TrackTable((), np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)), np.zeros(0),
                          np.zeros((0, 2)))

    def __len__(self) -> int:
        return len(self.keys)

    def walked(self) -> np.ndarray:
        """Return ``walked_at`` as an array (-inf: never walked)."""
        if self.walked_at is None:
            return np.full(len(self.keys), -math.inf)
        return self.walked_at


def _decay(elapsed: np.ndarray, params: TrackParams) -> np.ndarray:
    """Decay factor of a velocity ``elapsed`` seconds after its track last moved (step 4)."""
    late = np.maximum(np.asarray(elapsed, float) - params.track_hold, 0.0)
    return np.exp(-late / params.track_decay)


def velocities_at(table: TrackTable, now: float, params: TrackParams,
                  keys: Optional[Sequence[str]] = None) -> np.ndarray:
    """
    Return track velocities at time ``now``, decayed as in step 4 of the module docstring.

    Parameters
    ----------
    table
        The tracks.
    now
        Time [s] on the stamps' clock.
    params
        ``track_hold`` and ``track_decay``.
    keys
        Tracks to return, in this order (an unknown key: zero); None: every track.

    Returns
    -------
    numpy.ndarray
        ``(N, 2)`` [m/s] in the order of ``keys`` (None: the table's).

    """
    now = _finite('now', now)
    velocities = table.velocities * _decay(now - table.last_change, params)[:, None]
    if keys is None:
        return velocities
    index = {key: i for i, key in enumerate(table.keys)}
    rows = np.array([index.get(key, -1) for key in keys], np.int64)
    out = np.zeros((len(rows), 2))
    out[rows >= 0] = velocities[rows[rows >= 0]]
    return out


def _finite(name: str, value, shape: tuple = ()):
    """Return a finite float (``shape`` ``()``) or array (``(None, 2)``: any row count)."""
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'{name} = {value!r} is not a number') from None
    if shape and shape[0] is None:
        shape = (len(array) if array.ndim == 2 else 0 if array.size == 0 else -1,) + shape[1:]
    if array.size == 0 and shape and shape[0] == 0:
        array = array.reshape(shape)
    if array.shape != shape:
        raise ValueError(f'{name} has shape {array.shape}, expected {shape}')
    bad = ~np.isfinite(array)
    if bad.any() and not shape:
        raise ValueError(f'{name} = {float(array)!r} is not finite')
    if bad.any():
        row = int(np.argwhere(bad)[0][0])
        raise ValueError(f'{name}[{row}] = {array[row].tolist()} is not finite')
    return array if shape else float(array)


def update_tracks(table: TrackTable, stamp, keys: Sequence[str], centres: np.ndarray,
                  params: TrackParams) -> Tuple[TrackTable, np.ndarray, Tuple[str, ...]]:
    """
    Update the tracks with one obstacle list (the module docstring's steps 1-4).

    Parameters
    ----------
    table
        Tracks so far (:meth:`TrackTable.empty` at first).
    stamp
        Header stamp [s] of the list, a float, or ``(N,)`` one per obstacle.
    keys
        ``N`` track names (``f'{ns}/{id}'``); a key used more than once in one list is not
        tracked (zero velocity, an event).
    centres
        ``(N, 2)`` obstacle centres [m].
    params
        The filter and its gates.

    Returns
    -------
    table : TrackTable
        The new tracks: this list's obstacles, then the others seen within ``track_timeout``.
    velocities : numpy.ndarray
        ``(N, 2)`` [m/s] in the order of ``keys``: finite, speeds at most ``max_track_speed``.
    events : tuple of str
        One line per restarted track or repeated key, for the log.

    Raises
    ------
    ValueError
        A stamp or centre is not finite, or the sizes differ; the message names the field.

    """
    keys = tuple(keys)
    if not all(isinstance(key, str) for key in keys):
        raise ValueError('keys must be strings')
    n = len(keys)
    centres = _finite('centres', centres, (n, 2))
    scalar = np.isscalar(stamp) or np.ndim(stamp) == 0       # one stamp, or one per obstacle
    stamps = np.full(n, _finite('stamp', stamp)) if scalar else _finite('stamp', stamp, (n,))
    counts = Counter(keys)
    repeated = np.array([counts[key] > 1 for key in keys], bool)
    events: List[str] = [f'track {key} not tracked: the key appears {count} times in one list'
                         for key, count in sorted(counts.items()) if count > 1]
    index = {key: i for i, key in enumerate(table.keys)}
    row = np.array([index.get(key, -1) for key in keys], np.int64)
    known = (row >= 0) & ~repeated
    old = np.where(known, row, 0)

    t_prev = np.where(known, table.stamps[old] if len(table) else 0.0, 0.0)
    dt = stamps - t_prev
    keep = known & (dt <= 0.0) & (dt >= -params.track_timeout)      # step 1: nothing changes
    back = known & (dt < -params.track_timeout)
    fresh = known & (dt > 0.0) & (dt <= params.track_timeout)
    jump = np.hypot(*(centres - table.positions[old]).T) if len(table) else np.zeros(n)
    implied = np.maximum(jump - params.still_distance, 0.0) / np.where(fresh, dt, 1.0)
    reused = fresh & (implied > params.max_track_speed)               # step 2
    events += [f'track {keys[i]} restarted: implied speed {implied[i]:.1f} m/s > '
               f'{params.max_track_speed!r}' for i in np.flatnonzero(reused)]
    events += [f'track {keys[i]} restarted: stamp {-dt[i]:.3f} s older than its last'
               for i in np.flatnonzero(back)]
    going = fresh & ~reused

    anchors = np.where(going[:, None], table.anchors[old] if len(table) else 0.0, centres)
    changed = np.where(going, table.last_change[old] if len(table) else 0.0, stamps)
    velocity = np.where(going[:, None], table.velocities[old] if len(table) else 0.0, 0.0)
    since = stamps - changed
    decayed = velocity * _decay(since, params)[:, None]
    step = centres - anchors
    moved = going & (np.hypot(*step.T) > params.still_distance)      # step 3
    span = np.where(moved, since, 1.0)
    measured = step / span[:, None]
    speed = np.hypot(*measured.T)
    measured *= np.minimum(1.0, params.max_track_speed / np.maximum(speed, 1e-300))[:, None]
    if params.velocity_filter > 0.0:
        gain = -np.expm1(-span / params.velocity_filter)
    else:
        gain = np.ones(n)
    filtered = decayed + gain[:, None] * (measured - decayed)
    velocity = np.where(moved[:, None], filtered, velocity)
    anchors = np.where(moved[:, None], centres, anchors)
    changed = np.where(moved, stamps, changed)
    positions = centres.copy()
    if keep.any():                                                    # step 1 rows: as they were
        k = old[keep]
        positions[keep], stamps = table.positions[k], stamps.copy()
        stamps[keep], anchors[keep] = table.stamps[k], table.anchors[k]
        changed[keep], velocity[keep] = table.last_change[k], table.velocities[k]
    out = velocity * _decay(stamps - changed, params)[:, None]
    out[repeated] = 0.0

    now = float(stamps.max()) if n else -math.inf
    listed = set(keys)
    absent = np.array([key not in listed for key in table.keys], bool).reshape(-1)
    rest = np.flatnonzero(absent & ((n == 0) | (np.abs(now - table.stamps)
                                                <= params.track_timeout)))
    mine = np.flatnonzero(~repeated)
    # a reused id (a jump too fast to believe): a person standing where measured, walked now
    walked = np.where(reused, stamps, np.where(keep | going, table.walked()[old] if len(table)
                                               else -math.inf, -math.inf))
    new_table = TrackTable(
        tuple(keys[i] for i in mine) + tuple(table.keys[i] for i in rest),
        np.concatenate([positions[mine], table.positions[rest]]).reshape(-1, 2),
        np.concatenate([stamps[mine], table.stamps[rest]]),
        np.concatenate([anchors[mine], table.anchors[rest]]).reshape(-1, 2),
        np.concatenate([changed[mine], table.last_change[rest]]),
        np.concatenate([velocity[mine], table.velocities[rest]]).reshape(-1, 2),
        table.serial, np.concatenate([walked[mine], table.walked()[rest]]))
    return new_table, out, tuple(events)


def associate(previous_centres: np.ndarray, centres: np.ndarray, gate: float) -> np.ndarray:
    """
    Match each cluster to one of the previous scan's, only where that is unambiguous.

    With ``d(i, j) = |centres[i] - previous_centres[j]|``, cluster ``i`` is matched to ``j``
    exactly when ``j`` is the only previous cluster with ``d(i, j) <= gate`` and ``i`` is the
    only cluster with ``d(i, j) <= gate``.  Then ``j`` is also the nearest neighbour of ``i``
    and ``i`` of ``j`` (mutual nearest neighbours), with no second candidate within the gate
    on either side; a tie is two candidates.  Every other cluster is unmatched (``-1``) and
    starts a new track.  To follow moving clusters pass the previous centres moved on by their
    velocities to this scan's time (:func:`track_circles` does).

    Parameters
    ----------
    previous_centres
        ``(M, 2)`` [m].
    centres
        ``(N, 2)`` [m].
    gate
        Largest matching distance [m], finite and >= 0.

    Returns
    -------
    numpy.ndarray
        ``(N,)`` int64: the index into ``previous_centres`` of each cluster's match, or -1.

    Raises
    ------
    ValueError
        A centre or the gate is not finite (the message names it).

    """
    gate = _finite('gate', gate)
    if gate < 0.0:
        raise ValueError(f'gate = {gate!r} must be >= 0')
    previous = _finite('previous_centres', previous_centres, (None, 2))
    current = _finite('centres', centres, (None, 2))
    match = np.full(len(current), -1, np.int64)
    if len(previous) == 0 or len(current) == 0:
        return match
    near = np.hypot(*(current[:, None, :] - previous[None, :, :]).transpose(2, 0, 1)) <= gate
    only = (near.sum(axis=1) == 1)[:, None] & (near.sum(axis=0) == 1)[None, :] & near
    rows, cols = np.nonzero(only)
    match[rows] = cols
    return match


def track_circles(table: TrackTable, stamp: float, centres: np.ndarray, params: TrackParams,
                  prefix: str = 'scan', inherit: bool = True
                  ) -> Tuple[TrackTable, Tuple[str, ...], np.ndarray, Tuple[str, ...]]:
    """
    Name one scan's clusters by association with the previous scan's, then update the tracks.

    The previous scan's tracks (keys ``prefix/<n>``) are moved on to ``stamp`` with their
    velocities (:func:`velocities_at`) and matched by :func:`associate` within
    ``params.association_gate``; a matched cluster keeps its track's key, the others get new
    keys ``prefix/<serial>``.  Unmatched tracks of the previous scan are dropped (a scan's
    clusters replace the previous scan's); tracks with other keys are left to
    :func:`update_tracks`.

    Parameters
    ----------
    table
        Tracks so far (marker tracks may share it).
    stamp
        Scan stamp [s].
    centres
        ``(N, 2)`` cluster centres [m] (e.g. one circle per cluster).
    params
        Filter and gates; see :class:`TrackParams` for scan values.
    prefix
        Key prefix of scan tracks.
    inherit
        A track an ambiguous association starts takes its nearest moving predecessor's
        velocity (:func:`inherit_velocities`); False: zero, as before issue 18.

    Returns
    -------
    table : TrackTable
        The new tracks.
    keys : tuple of str
        The key of each cluster.
    velocities : numpy.ndarray
        ``(N, 2)`` [m/s].
    events : tuple of str
        As :func:`update_tracks`.

    """
    stamp = _finite('stamp', stamp)
    current = _finite('centres', centres, (None, 2))
    mine = np.array([key.startswith(prefix + '/') for key in table.keys], bool)
    lead = np.clip(stamp - table.stamps, 0.0, None)[:, None]
    predicted = table.positions + velocities_at(table, stamp, params) * lead
    prior = np.flatnonzero(mine)
    match = associate(predicted[prior], current, params.association_gate)
    serial = table.serial
    keys = []
    for j in match:
        if j >= 0:
            keys.append(table.keys[prior[j]])
        else:
            keys.append(f'{prefix}/{serial}')
            serial += 1
    kept = set(keys)
    stay = np.array([not m or key in kept for m, key in zip(mine, table.keys)], bool)
    base = TrackTable(tuple(k for k, s in zip(table.keys, stay) if s), table.positions[stay],
                      table.stamps[stay], table.anchors[stay], table.last_change[stay],
                      table.velocities[stay], serial, table.walked()[stay])
    new_table, velocities, events = update_tracks(base, stamp, keys, current, params)
    if inherit:
        new_table = inherit_velocities(new_table, match < 0, current, predicted[prior],
                                       velocities_at(table, stamp, params)[prior],
                                       np.zeros(len(match), np.int64),
                                       np.zeros(len(prior), np.int64), stamp, params,
                                       table.walked()[prior])
        started = match < 0
        velocities = velocities.copy()
        velocities[started] = new_table.velocities[:len(keys)][started]
    return new_table, tuple(keys), velocities, events


def inherit_velocities(table: TrackTable, started: np.ndarray, centres: np.ndarray,
                       prior_centres: np.ndarray, prior_velocities: np.ndarray,
                       groups: np.ndarray, prior_groups: np.ndarray, stamp: float,
                       params: TrackParams, prior_walked: Optional[np.ndarray] = None
                       ) -> TrackTable:
    """
    Give each track a cluster started its nearest moving predecessor's velocity.

    An ambiguous association (a person's cluster split in two, or two clusters within the
    gate of her track) starts new tracks at zero velocity: she would read as standing still
    for the scans a new track needs to measure her.  A started track (``started``, the first
    rows of ``table`` in cluster order) with a predecessor of the same group (trial) moving
    (non-zero velocity at ``stamp``) whose predicted centre ``prior_centres`` lies within
    ``association_gate`` of the cluster's ``centres`` takes the nearest such velocity,
    measured from here on (anchored at the cluster, ``last_change`` = ``stamp``), and the
    predecessor's ``walked_at`` (``prior_walked``, when given): the same person.  A new track
    with no moving predecessor nearby (a post, a wall coming into view) keeps its zero.
    """
    started = np.flatnonzero(started)
    moving = np.flatnonzero(prior_velocities.any(axis=1))
    if not len(started) or not len(moving):
        return table
    gap = np.linalg.norm(centres[started][:, None, :] - prior_centres[moving][None, :, :],
                         axis=-1)
    gap = np.where(groups[started][:, None] == prior_groups[moving][None, :], gap, np.inf)
    nearest = np.argmin(gap, axis=1)
    near = gap[np.arange(len(started)), nearest] <= params.association_gate
    if not near.any():
        return table
    rows = started[near]
    velocities = table.velocities.copy()
    velocities[rows] = prior_velocities[moving[nearest[near]]]
    anchors, changed = table.anchors.copy(), table.last_change.copy()
    anchors[rows], changed[rows] = table.positions[rows], stamp
    walked = table.walked_at
    if prior_walked is not None:
        walked = table.walked().copy()
        walked[rows] = np.maximum(walked[rows], prior_walked[moving[nearest[near]]])
    return dataclasses.replace(table, anchors=anchors, last_change=changed,
                               velocities=velocities, walked_at=walked)


def at_rest(table: TrackTable, keys: Sequence[str]) -> TrackTable:
    """Return ``table`` with the velocity of the tracks named ``keys`` set to zero."""
    wanted = set(keys)
    rest = np.array([key in wanted for key in table.keys], bool)
    if not rest.any():
        return table
    return dataclasses.replace(table, velocities=np.where(rest[:, None], 0.0, table.velocities))


def walked_times(table: TrackTable, keys: Sequence[str]) -> np.ndarray:
    """Return when the tracks named ``keys`` last walked [s] (-inf: never, or an unknown key)."""
    keys = tuple(keys)
    walked = table.walked()
    if keys == table.keys:
        return walked
    index = {key: i for i, key in enumerate(table.keys)}
    return np.array([walked[index[key]] if key in index else -math.inf for key in keys],
                    float)


def mark_walkers(table: TrackTable, stamp: float, params: TrackParams) -> TrackTable:
    """
    Return ``table`` with ``walked_at`` = ``stamp`` where a track reads as a walking person.

    A track whose velocity at ``stamp`` (:func:`velocities_at`) is at least
    ``params.walker_speed``.  Scan tracks are marked after the surfaces and points are put at
    rest (a wall's sliding view is not a walker); a person who then slows, turns round or
    merges with a wall's cluster keeps the time she last walked.
    """
    if not len(table):
        return table
    velocity = velocities_at(table, stamp, params)
    walking = np.hypot(velocity[:, 0], velocity[:, 1]) >= params.walker_speed
    if not walking.any():
        return table
    return dataclasses.replace(table, walked_at=np.where(walking, stamp, table.walked()))
